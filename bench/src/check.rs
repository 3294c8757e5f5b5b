//! `hil check`'s reading of the raw data: the report's counters, delays and stretch rebuilt
//! from trajectory.csv's rows, one pass in bounded memory, and every disagreement named.
//! Without a secret this is consistency, not proof: a forger who rewrites every file
//! consistently is caught only by a signature (docs/report.md says what is checked).

use std::path::Path;

use crate::recorded::{self, RowBookkeeping, RowCounter};
use crate::report::Report;

/// Rebuilds the bookkeeping from `dir`'s trajectory.csv and refuses a report that disagrees
/// with it: rows = samples in sequence (row k at t = k·h, no gap, duplicate or reordering),
/// the counters, the answers' and every sample's delay histograms, the longest stretch
/// without a fresh command, and each row's recorded delay against its flags and latencies.
pub fn against_rows(report: &Report, dir: &Path) -> Result<RowBookkeeping, String> {
    let csv = dir.join("trajectory.csv");
    if report.counts.samples == 0 && !csv.exists() {
        // Nothing ran (stopped before the processes started): no row to re-derive.
        return Ok(RowBookkeeping::default());
    }
    let file = std::fs::File::open(&csv).map_err(|e| {
        format!(
            "{}: {e}: the raw data the verdict is re-derived from is missing",
            csv.display()
        )
    })?;
    let shown = csv.display().to_string();
    let mut counter: Option<RowCounter> = None;
    let mut out_of_sequence: Option<(u64, f64)> = None;
    let mut k = 0u64;
    let h = report.period_s;
    let header = recorded::visit_csv(std::io::BufReader::new(file), &shown, |columns, row| {
        if out_of_sequence.is_none() && row[0].to_bits() != (k as f64 * h).to_bits() {
            out_of_sequence = Some((k, row[0]));
        }
        k += 1;
        counter
            .get_or_insert_with(|| RowCounter::new(columns, h))
            .add(row);
    })
    .map_err(|e| e.to_string())?;
    if header.run_id.as_deref() != Some(report.run_id.as_str()) {
        return Err(format!("{shown} is not run {}'s trajectory", report.run_id));
    }
    let rows = counter.map_or_else(
        || RowCounter::new(&header.columns, h).finish(),
        RowCounter::finish,
    );
    let mut problems = Vec::new();
    if let Some((k, t)) = out_of_sequence {
        problems.push(format!(
            "row {k} is at t = {t}, not k·h = {}: rows missing, duplicated or reordered",
            k as f64 * h
        ));
    }
    if header.truncated_tail {
        problems.push("its last row is cut short".into());
    }
    problems.extend(counters_disagree(report, &rows));
    problems.extend(delays_disagree(report, &rows));
    match problems.is_empty() {
        true => Ok(rows),
        false => Err(format!(
            "{shown} disagrees with the report: {}",
            problems.join("; ")
        )),
    }
}

/// The report's counters against the rows' (all of them, unless rows were lost).
fn counters_disagree(report: &Report, rows: &RowBookkeeping) -> Vec<String> {
    if report.rows_dropped > 0 {
        return match rows.counts.samples + report.rows_dropped == report.counts.samples {
            true => Vec::new(),
            false => vec![format!(
                "{} rows + {} dropped is not samples {}",
                rows.counts.samples, report.rows_dropped, report.counts.samples
            )],
        };
    }
    [
        ("samples", report.counts.samples, rows.counts.samples),
        ("answered", report.counts.answered, rows.counts.answered),
        (
            "deadline_misses",
            report.counts.deadline_misses,
            rows.counts.deadline_misses,
        ),
        (
            "misses_published_late",
            report.counts.misses_published_late,
            rows.counts.misses_published_late,
        ),
        (
            "late_commands",
            report.counts.late_commands,
            rows.counts.late_commands,
        ),
        (
            "misses_by_compute",
            report.counts.misses_by_compute,
            rows.counts.misses_by_compute,
        ),
        (
            "rejected_commands",
            report.counts.rejected_commands,
            rows.counts.rejected_commands,
        ),
        (
            "held_by_controller",
            report.counts.held_by_controller,
            rows.counts.held_by_controller,
        ),
        ("cut_short", report.counts.cut_short, rows.counts.cut_short),
    ]
    .into_iter()
    .filter(|(_, stored, counted)| stored != counted)
    .map(|(name, stored, counted)| format!("{name} is {stored}, the rows count {counted}"))
    .collect()
}

/// The delay histograms and the stretch against the rows'.
fn delays_disagree(report: &Report, rows: &RowBookkeeping) -> Vec<String> {
    let mut problems = Vec::new();
    if report.rows_dropped > 0 {
        // Lost rows shift every later row's index: nothing below can be re-derived.
        return problems;
    }
    if rows.delay_mismatches > 0 {
        problems.push(format!(
            "{} rows' delay_ns differ from what their flags and latencies give (first: row {})",
            rows.delay_mismatches,
            rows.first_delay_mismatch.unwrap_or(0)
        ));
    }
    let summary = rows.latencies.summary();
    for (name, stored, rebuilt) in [
        (
            "latency_ns.applied",
            report.latency_ns.applied,
            summary.applied,
        ),
        ("latency_ns.total", report.latency_ns.total, summary.total),
        (
            "latency_ns.transport",
            report.latency_ns.transport,
            summary.transport,
        ),
        (
            "latency_ns.compute",
            report.latency_ns.compute,
            summary.compute,
        ),
    ] {
        let key = |p: &hil_common::latency::Percentiles| (p.count, p.p50, p.p99, p.p999, p.max);
        if key(&stored) != key(&rebuilt) {
            problems.push(format!(
                "{name} (count, p50, p99, p99.9, max) is {:?}, the rows give {:?}",
                key(&stored),
                key(&rebuilt)
            ));
        }
    }
    let (a, b) = (&report.counts.open_loop, &rows.counts.open_loop);
    if (a.longest_samples, a.unbounded) != (b.longest_samples, b.unbounded)
        || a.from_s.to_bits() != b.from_s.to_bits()
    {
        problems.push(format!(
            "open_loop is {} samples from {} s ({} unbounded), the rows give {} from {} s ({})",
            a.longest_samples, a.from_s, a.unbounded, b.longest_samples, b.from_s, b.unbounded
        ));
    }
    problems
}

/// The report against plant.json, the plant process's own account: the mode, period and
/// injected delay it ran with, how it ended, and its counters. A completed run holds every
/// sample of its planned duration.
pub fn against_plant(report: &Report, dir: &Path) -> Result<(), String> {
    use plant_sim::node::PlantReport;
    let path = dir.join("plant.json");
    let plant: PlantReport = match std::fs::read_to_string(&path) {
        Ok(text) => serde_json::from_str(&text)
            .map_err(|e| format!("{}: not a plant report: {e}", path.display()))?,
        Err(_) if report.counts.samples == 0 => return Ok(()),
        Err(e) => {
            return Err(format!(
                "{}: {e}: the plant's own account is missing",
                path.display()
            ))
        }
    };
    let problems = plant_disagreements(report, &plant);
    match problems.is_empty() {
        true => Ok(()),
        false => Err(format!(
            "{} disagrees with the report: {}",
            path.display(),
            problems.join("; ")
        )),
    }
}

/// What the report says that plant.json, the plant's own account, does not.
fn plant_disagreements(report: &Report, plant: &plant_sim::node::PlantReport) -> Vec<String> {
    use plant_sim::node::PlantExit;
    let mode = crate::report::mode(plant.lockstep, plant.replayed);
    let mut problems = Vec::new();
    let mut differ = |name: &str, ours: String, theirs: String| {
        if ours != theirs {
            problems.push(format!("{name} is {ours}, plant.json says {theirs}"));
        }
    };
    differ("mode", report.mode.clone(), mode.into());
    differ(
        "period_s",
        report.period_s.to_string(),
        plant.period_s.to_string(),
    );
    differ(
        "inject_delay_s",
        report.inject_delay_s.to_string(),
        plant.inject_delay_s.to_string(),
    );
    for (name, ours, theirs) in [
        ("samples", report.counts.samples, plant.counts.samples),
        ("answered", report.counts.answered, plant.counts.answered),
        (
            "deadline_misses",
            report.counts.deadline_misses,
            plant.counts.deadline_misses,
        ),
        (
            "misses_published_late",
            report.counts.misses_published_late,
            plant.counts.misses_published_late,
        ),
        (
            "late_commands",
            report.counts.late_commands,
            plant.counts.late_commands,
        ),
        (
            "misses_by_compute",
            report.counts.misses_by_compute,
            plant.counts.misses_by_compute,
        ),
        (
            "rejected_commands",
            report.counts.rejected_commands,
            plant.counts.rejected_commands,
        ),
        (
            "held_by_controller",
            report.counts.held_by_controller,
            plant.counts.held_by_controller,
        ),
        ("cut_short", report.counts.cut_short, plant.counts.cut_short),
        (
            "intrusions.count",
            report.counts.intrusions.count,
            plant.counts.intrusions.count,
        ),
    ] {
        differ(name, ours.to_string(), theirs.to_string());
    }
    let completed = PlantExit::Completed;
    if report.plant_exit == completed && plant.exit != completed {
        differ(
            "plant_exit",
            format!("{completed:?}"),
            format!("{:?}", plant.exit),
        );
    }
    let planned = (plant.planned_duration_s / plant.period_s).round() as u64 + 1;
    if report.plant_exit == completed && report.counts.samples != planned {
        problems.push(format!(
            "a completed run of {} s at h = {} s has {planned} samples, the report {}",
            plant.planned_duration_s, plant.period_s, report.counts.samples
        ));
    }
    problems
}
