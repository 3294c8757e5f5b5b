//! The verdict as data: one [`Gate`] per check, each with the reasons it failed, which
//! [`super::judge`], JUnit and the step summary read.

use plant_sim::node::PlantExit;

use super::{ControllerStarted, Derived, Limits, Report};

/// An optional figure in a line: the number, or "none".
fn optional(v: Option<f64>) -> String {
    v.map_or("none".into(), |v| format!("{v:.6}"))
}

/// One gate of the verdict: its name, what it measured, and why it failed (empty: it held).
#[derive(Debug, Clone, PartialEq)]
pub struct Gate {
    /// The gate's name (`hil check --junit` names its test case so).
    pub name: &'static str,
    /// What it measured, in a line.
    pub measured: String,
    /// Why it failed; empty when it held.
    pub failures: Vec<String>,
}

impl Gate {
    fn new(name: &'static str, measured: String, failures: Vec<String>) -> Self {
        Self {
            name,
            measured,
            failures,
        }
    }
}

/// Every gate of the verdict, in order, from the derived figures and the limits.
pub fn gates(report: &Report, d: &Derived, limits: Limits) -> Vec<Gate> {
    let (open_loop, rejected) = open_loop_reasons(report, d, limits);
    let open = format!(
        "longest stretch without a fresh command {:.6} s",
        report.counts.open_loop.longest_s
    );
    let rejected_measured = format!(
        "{} rejected commands (limit {})",
        report.counts.rejected_commands, limits.max_rejected
    );
    let controller = format!("{:?}", report.controller_started);
    vec![
        completed_gate(report),
        outcome_gate(report, d),
        budget_gate(d, limits),
        budget_source_gate(report, d),
        misses_gate(report, limits),
        host_gate(report),
        Gate::new("rejected", rejected_measured, rejected),
        Gate::new("open-loop", open, open_loop),
        Gate::new("controller", controller, controller_reasons(report)),
        rows_gate(report),
    ]
}

/// The plant ran to its end.
fn completed_gate(report: &Report) -> Gate {
    let failures = match (&report.plant_exit, &report.failure) {
        (PlantExit::Completed, _) => Vec::new(),
        (exit, Some(f)) => vec![format!("the run did not complete: {exit:?}: {f}")],
        (exit, None) => vec![format!("the run did not complete: {exit:?}")],
    };
    Gate::new(
        "completed",
        format!("plant exit {:?}", report.plant_exit),
        failures,
    )
}

/// The scenario's outcome criterion held.
fn outcome_gate(report: &Report, d: &Derived) -> Gate {
    let criterion = report.outcome.criterion.clone();
    let failures = match d.stabilized {
        true => Vec::new(),
        false => vec![format!("the loop did not meet its outcome ({criterion})")],
    };
    Gate::new("outcome", criterion, failures)
}

/// The consumed delay within `--max-fraction` of the allowed delay.
fn budget_gate(d: &Derived, limits: Limits) -> Gate {
    let fraction = d.consumed_fraction;
    let failures = match fraction.is_nan() || fraction > limits.max_fraction {
        true => vec![format!(
            "consumed delay {:.6} s is {:.4} of the allowed {:.6} s, above --max-fraction {}",
            d.consumed_delay_s, fraction, d.allowed_delay_s, limits.max_fraction
        )],
        false => Vec::new(),
    };
    let measured = format!(
        "consumed {:.6} s of the allowed {:.6} s ({:.2}%, limit {:.2}%)",
        d.consumed_delay_s,
        d.allowed_delay_s,
        100.0 * fraction,
        100.0 * limits.max_fraction
    );
    Gate::new("budget-fraction", measured, failures)
}

/// Where the allowed delay came from; it must be one.
fn budget_source_gate(report: &Report, d: &Derived) -> Gate {
    let source = serde_json::to_value(report.budget.source)
        .ok()
        .and_then(|v| v.as_str().map(String::from))
        .unwrap_or_default();
    let measured = format!(
        "{source}: allowed {:.6} s (analytic margin {} s, simulated maximum {} s)",
        d.allowed_delay_s,
        optional(report.budget.analytic_delay_margin_s),
        optional(Some(report.budget.simulated_max_delay_s).filter(|v| v.is_finite()))
    );
    let failures = match d.allowed_delay_s > 0.0 {
        true => Vec::new(),
        false => vec!["the run has no delay budget to hold the delay against".into()],
    };
    Gate::new("budget-source", measured, failures)
}

/// Deadline misses within `--max-misses`.
fn misses_gate(report: &Report, limits: Limits) -> Gate {
    let failures = match limits.max_misses {
        Some(max) if report.counts.deadline_misses > max => vec![format!(
            "{} deadline misses, above --max-misses {max} ({} of them sent after their own \
             deadline: the host ran the plant late)",
            report.counts.deadline_misses, report.counts.misses_published_late
        )],
        _ => Vec::new(),
    };
    let measured = format!(
        "{} deadline misses of {} samples (limit {})",
        report.counts.deadline_misses,
        report.counts.samples,
        limits.max_misses.map_or("none".into(), |m| m.to_string())
    );
    Gate::new("misses", measured, failures)
}

/// The misses the host caused, beside what its baseline forecast (said, not gated).
fn host_gate(report: &Report) -> Gate {
    let host = report
        .host_late_expected
        .map_or("none (not real time)".into(), |h| format!("{h}"));
    let forecast = report
        .host_late_forecast
        .map_or("none (no baseline)".into(), |f| {
            format!("{:.1} (95 % {:.1} to {:.1})", f.expected, f.low, f.high)
        });
    let measured = format!(
        "{host} of {} misses the host's ({} sent late by it, {} the controller's compute); the \
         host baseline forecast {forecast}",
        report.counts.deadline_misses,
        report.counts.misses_published_late,
        report.counts.misses_by_compute
    );
    Gate::new("host", measured, Vec::new())
}

/// Every recorded row reached disk.
fn rows_gate(report: &Report) -> Gate {
    let failures = match report.rows_dropped {
        0 => Vec::new(),
        n => vec![format!(
            "{n} recorded rows were lost (the writer fell behind): the run's data is incomplete"
        )],
    };
    Gate::new(
        "recordings",
        format!("{} rows lost", report.rows_dropped),
        failures,
    )
}

/// The gates on samples the plant ran without a fresh command: rejected commands, and the
/// longest stretch against the allowed delay (or `--max-open-loop`).
fn open_loop_reasons(report: &Report, d: &Derived, limits: Limits) -> (Vec<String>, Vec<String>) {
    let mut rejected = Vec::new();
    if report.counts.rejected_commands > limits.max_rejected {
        rejected.push(format!(
            "{} rejected (non-finite) commands, above --max-rejected {}",
            report.counts.rejected_commands, limits.max_rejected
        ));
    }
    let limit = limits.max_open_loop_s.unwrap_or(d.allowed_delay_s);
    let open = &report.counts.open_loop;
    let mut reasons = Vec::new();
    if limit.is_nan() || open.longest_s > limit {
        reasons.push(format!(
            "{} samples ({:.6} s) from t = {:.4} s ran without a fresh command, longer than {} \
             {limit:.6} s",
            open.longest_samples,
            open.longest_s,
            open.from_s,
            match limits.max_open_loop_s {
                Some(_) => "--max-open-loop",
                None => "the allowed delay",
            }
        ));
    }
    (reasons, rejected)
}

/// The controller the run started must have ended cleanly: exit 0, and for the built-in one
/// its controller.json (an impostor that answered in its place leaves neither).
fn controller_reasons(report: &Report) -> Vec<String> {
    let mut reasons = Vec::new();
    let i = &report.counts.intrusions;
    if i.count > 0 {
        reasons.push(format!(
            "{} commands came from a publisher that is not the controller's ({:x}, {}): an \
             intruder answered in its place",
            i.count,
            i.controller_publisher.unwrap_or(0),
            match i.announced {
                true => "as it announced",
                false => "the first to answer",
            }
        ));
    }
    if report.controller_started == ControllerStarted::Remote {
        return reasons;
    }
    if report.controller_exit_code != Some(0) {
        reasons.push(format!(
            "the controller the run started did not exit cleanly ({})",
            report
                .controller_exit_code
                .map_or("killed by a signal or never reaped".into(), |c| format!(
                    "exit code {c}"
                ))
        ));
    }
    if report.controller_started == ControllerStarted::BuiltIn && !report.controller_json {
        reasons.push("the built-in controller wrote no controller.json for this run".into());
    }
    reasons
}
