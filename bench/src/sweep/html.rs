//! `sweep.html`: one self-contained page (no script, no network) with the map, the table, and
//! each point's scenario delta.

use std::fmt::Write;
use std::path::Path;

use super::{label, value_text, Measure, PointResult, SweepReport};

/// Escapes text for HTML.
pub fn escape(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    for c in text.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&#39;"),
            c => out.push(c),
        }
    }
    out
}

/// The scenario's own value of a dotted key, as text ("unset" where it has none).
fn base_value(base: Option<&toml::Table>, key: &str) -> String {
    if key == "delay" {
        return "the run's --at-delay".into();
    }
    base.and_then(|t| super::point::get_key(t, key))
        .map_or("unset".into(), value_text)
}

/// Points the table lists; sweep.csv has them all.
const TABLE_ROWS: usize = 2000;

/// The page. The map is `out/sweep.svg`, inlined; a map that could not be drawn is said so.
pub fn page(report: &SweepReport, base: Option<&toml::Table>, out: &Path) -> String {
    let svg = std::fs::read_to_string(out.join("sweep.svg"))
        .map(|s| {
            s.trim_start_matches("<?xml version=\"1.0\" encoding=\"UTF-8\"?>")
                .to_owned()
        })
        .unwrap_or_else(|e| {
            format!(
                "<p>The map could not be drawn: {}</p>",
                escape(&e.to_string())
            )
        });
    let mut html = String::new();
    let title = format!(
        "hil sweep {} over {}",
        report.scenario,
        report.keys.join(", ")
    );
    let _ = write!(
        html,
        "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">\
         <title>{t}</title><style>{STYLE}</style></head><body>\n<h1>{t}</h1>\n",
        t = escape(&title)
    );
    let _ = writeln!(html, "{}", summary(report));
    let _ = writeln!(html, "<figure>{svg}</figure>");
    let _ = writeln!(html, "<h2>The points</h2>\n{}", delta_header(report, base));
    let _ = writeln!(html, "{}", table(report));
    html.push_str("</body></html>\n");
    html
}

const STYLE: &str = "body{font-family:sans-serif;margin:2em;color:#222}\
table{border-collapse:collapse;font-size:13px}td,th{border:1px solid #ccc;padding:2px 6px;\
text-align:right}th{background:#eee}tr.fails td{background:#fde0dc}tr.holds td{background:#e3f4e1}\
tr.none td{background:#eee}td.delta{text-align:left}figure{margin:1em 0}";

fn summary(report: &SweepReport) -> String {
    let holds = report
        .points
        .iter()
        .filter(|p| p.holds(report.at_delay_s) == Some(true))
        .count();
    let part = report
        .shard
        .map_or(String::new(), |s| format!(" (shard {s})"));
    let drawn = report.samples.map_or("a grid".into(), |s| {
        format!("{} Monte-Carlo draws, seed {}", s.count, s.seed)
    });
    format!(
        "<p>{} of {} points{part}, {drawn}, measure <b>{}</b> at {} s. The loop holds at {holds} \
         of them; {} have no figure.</p>",
        report.points.len(),
        report.total_points,
        escape(&format!("{:?}", report.measure)),
        report.at_delay_s,
        report.failures
    )
}

fn delta_header(report: &SweepReport, base: Option<&toml::Table>) -> String {
    let keys: Vec<String> = report
        .keys
        .iter()
        .map(|k| {
            format!(
                "<code>{}</code> (scenario: {})",
                escape(k),
                escape(&base_value(base, k))
            )
        })
        .collect();
    format!(
        "<p>Each point is the scenario with these keys set: {}.</p>",
        keys.join(", ")
    )
}

fn columns(measure: Measure) -> &'static [&'static str] {
    match measure {
        Measure::MaxDelay => &[
            "analytic margin, s",
            "simulated max delay, s",
            "first unstable, s",
        ],
        Measure::Growth => &["growth rate, 1/s", "stable"],
        Measure::Outcome => &["stabilized", "criterion", "measure / tolerance"],
    }
}

fn cells(measure: Measure, p: &PointResult) -> Vec<String> {
    let n = |v: Option<f64>| v.map_or("–".into(), |x| format!("{x:.6}"));
    let b = |v: Option<bool>| v.map_or("–".into(), |x| x.to_string());
    match measure {
        Measure::MaxDelay => vec![
            n(p.analytic_delay_margin_s),
            n(p.simulated_max_delay_s),
            n(p.simulated_first_unstable_s),
        ],
        Measure::Growth => vec![n(p.growth_rate_per_s), b(p.stable)],
        Measure::Outcome => vec![
            b(p.stabilized),
            p.outcome_kind.map_or("–".into(), |k| format!("{k:?}")),
            n(p.outcome_ratio),
        ],
    }
}

fn table(report: &SweepReport) -> String {
    let mut t = String::from("<table><tr><th>index</th><th>scenario delta</th>");
    for c in columns(report.measure) {
        let _ = write!(t, "<th>{c}</th>");
    }
    t.push_str("<th>verdict</th><th>failure</th></tr>\n");
    for p in report.points.iter().take(TABLE_ROWS) {
        let (class, verdict) = match p.holds(report.at_delay_s) {
            Some(true) => ("holds", "holds"),
            Some(false) => ("fails", "fails"),
            None => ("none", "no figure"),
        };
        let _ = write!(
            t,
            "<tr class=\"{class}\"><td>{}</td><td class=\"delta\">{}</td>",
            p.index,
            escape(&label(&report.keys, &p.values))
        );
        for c in cells(report.measure, p) {
            let _ = write!(t, "<td>{}</td>", escape(&c));
        }
        let failure = p.failure.as_deref().unwrap_or("");
        let _ = writeln!(
            t,
            "<td>{verdict}</td><td class=\"delta\">{}</td></tr>",
            escape(failure)
        );
    }
    t.push_str("</table>");
    if report.points.len() > TABLE_ROWS {
        let _ = write!(
            t,
            "<p>… {} more points in sweep.csv.</p>",
            report.points.len() - TABLE_ROWS
        );
    }
    t
}
