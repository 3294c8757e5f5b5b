//! The verdict in the formats CI systems read (docs/timing.md#gating-a-ci-build-on-the-delay-budget):
//! `hil check --junit FILE` writes one JUnit test case per gate ([`crate::report::gates`]), each
//! failing one carrying its reason, as GitLab, Jenkins and GitHub's test reporters read it; and
//! with `GITHUB_STEP_SUMMARY` set, `hil run` and `hil check` append a Markdown summary to it.

use std::fmt::Write as _;
use std::io::Write as _;
use std::path::Path;

use crate::report::{Gate, Report};

/// The `<testsuite>` name, and the classname prefix of its cases.
pub const SUITE: &str = "hil check";

/// `text` with the XML specials escaped (as HTML's), and the control characters XML 1.0 forbids
/// dropped.
fn xml(text: &str) -> String {
    let allowed = |c: &char| !c.is_control() || matches!(c, '\t' | '\n' | '\r');
    crate::sweep::html::escape(&text.chars().filter(allowed).collect::<String>())
}

/// The JUnit XML of a judged run: one `<testcase>` per gate.
pub fn junit(report: &Report, gates: &[Gate]) -> String {
    let failures = gates.iter().filter(|g| !g.failures.is_empty()).count();
    let mut x = String::from("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n");
    let (n, name) = (gates.len(), xml(&format!("{SUITE} {}", report.run_id)));
    let _ = writeln!(
        x,
        "<testsuites name=\"{SUITE}\" tests=\"{n}\" failures=\"{failures}\" errors=\"0\">"
    );
    let _ = writeln!(
        x,
        "  <testsuite name=\"{name}\" tests=\"{n}\" failures=\"{failures}\" errors=\"0\" \
         skipped=\"0\">"
    );
    x.push_str("    <properties>\n");
    for (key, value) in [
        ("run_id", report.run_id.as_str()),
        ("scenario", report.scenario.as_str()),
        ("mode", report.mode.as_str()),
        ("machine", report.machine.as_str()),
    ] {
        let _ = writeln!(
            x,
            "      <property name=\"{key}\" value=\"{}\"/>",
            xml(value)
        );
    }
    x.push_str("    </properties>\n");
    let class = xml(&format!("hil.{}", report.scenario));
    for g in gates {
        let _ = writeln!(
            x,
            "    <testcase classname=\"{class}\" name=\"{}\">",
            g.name
        );
        if !g.failures.is_empty() {
            let reason = xml(&g.failures.join("; "));
            let _ = writeln!(
                x,
                "      <failure message=\"{reason}\" type=\"gate\">{reason}</failure>"
            );
        }
        let _ = writeln!(x, "      <system-out>{}</system-out>", xml(&g.measured));
        x.push_str("    </testcase>\n");
    }
    x.push_str("  </testsuite>\n</testsuites>\n");
    x
}

/// The JUnit XML of a run folder that could not be judged: one erroring test case.
pub fn junit_error(path: &Path, error: &str) -> String {
    let (path, error) = (xml(&path.display().to_string()), xml(error));
    format!(
        "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n\
         <testsuites name=\"{SUITE}\" tests=\"1\" failures=\"0\" errors=\"1\">\n  \
         <testsuite name=\"{SUITE} {path}\" tests=\"1\" failures=\"0\" errors=\"1\" skipped=\"0\">\n    \
         <testcase classname=\"hil\" name=\"run-folder\">\n      \
         <error message=\"{error}\" type=\"bad-input\">{error}</error>\n    \
         </testcase>\n  </testsuite>\n</testsuites>\n"
    )
}

/// A bar of the consumed fraction in text: 20 cells, full past 100 %.
fn bar(fraction: f64) -> String {
    let cells = match fraction.is_finite() {
        true => (fraction.clamp(0.0, 1.0) * 20.0).round() as usize,
        false => 20,
    };
    "█".repeat(cells) + &"░".repeat(20 - cells)
}

/// The Markdown summary of a judged run: the verdict, the budget bar (text, and a link to the
/// run folder's budget.png), and the gates' table.
pub fn markdown(report: &Report, gates: &[Gate], run_dir: &Path) -> String {
    let verdict = if report.pass { "PASS" } else { "FAIL" };
    let mut m = String::new();
    let _ = writeln!(
        m,
        "### fnn-hil {}: {} ({}, run {})\n",
        report.scenario, verdict, report.mode, report.run_id
    );
    let _ = writeln!(
        m,
        "`{}` {:.2}% of the delay budget: {:.6} s of {:.6} s\n",
        bar(report.consumed_fraction),
        100.0 * report.consumed_fraction,
        report.consumed_delay_s,
        report.budget.allowed_delay_s
    );
    let png = run_dir.join("budget.png");
    if png.is_file() {
        let _ = writeln!(m, "[![the budget bar]({0})]({0})\n", png.display());
    }
    m.push_str("| gate | result | measured |\n|---|---|---|\n");
    for g in gates {
        let result = match g.failures.is_empty() {
            true => "pass".to_owned(),
            false => format!("**FAIL**: {}", g.failures.join("; ")),
        };
        let cell = |s: &str| s.replace('|', "\\|").replace('\n', " ");
        let _ = writeln!(
            m,
            "| {} | {} | {} |",
            g.name,
            cell(&result),
            cell(&g.measured)
        );
    }
    m.push('\n');
    m
}

/// Appends `text` to the file `GITHUB_STEP_SUMMARY` names, if it is set; a failure is a warning.
pub fn append_step_summary(text: &str) {
    let Some(path) = std::env::var_os("GITHUB_STEP_SUMMARY").filter(|p| !p.is_empty()) else {
        return;
    };
    let appended = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(&path)
        .and_then(|mut f| f.write_all(text.as_bytes()));
    if let Err(e) = appended {
        eprintln!(
            "warning: cannot append the summary to GITHUB_STEP_SUMMARY ({}): {e}",
            Path::new(&path).display()
        );
    }
}

/// The gates of a judged report, with its own limits.
pub fn gates_of(report: &Report) -> Vec<Gate> {
    crate::report::gates(report, &crate::report::derive(report), report.limits)
}
