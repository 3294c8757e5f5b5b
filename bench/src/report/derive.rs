//! The verdict's figures re-derived from the raw ones ([`derive`]), and a stored report held
//! against them ([`check_consistency`]): what `hil run` writes and `hil check` re-judges.

use plant_sim::node::PlantExit;

use super::{delay_s, host_late_expected, host_late_forecast, Report, LOCKSTEP};

/// The figures a verdict rests on, re-derived from the raw ones: the period, the injected delay,
/// the latency percentiles, the budget's parts and the outcome's measure.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Derived {
    /// h/2, s.
    pub sampling_delay_s: f64,
    /// p99.9 of every sample's delay, s (infinite when unanswered samples reach it).
    pub transport_delay_s: f64,
    /// p99.9 of the answers that arrived, s.
    pub answer_latency_p999_s: f64,
    /// sampling + injected + transport, s.
    pub consumed_delay_s: f64,
    /// min(analytic, simulated + h/2), s.
    pub allowed_delay_s: f64,
    /// consumed / allowed.
    pub consumed_fraction: f64,
    /// The same with the worst latency.
    pub consumed_fraction_worst: f64,
    /// allowed − consumed, s.
    pub remaining_margin_s: f64,
    /// The outcome's criterion held.
    pub stabilized: bool,
}

/// Derives the verdict's figures from the report's raw ones.
pub fn derive(report: &Report) -> Derived {
    let sampling = report.period_s / 2.0;
    let (transport, worst) = counted_delay_s(report);
    let consumed = sampling + report.inject_delay_s + transport;
    let allowed = report.budget.allowed(sampling);
    let completed = report.plant_exit == PlantExit::Completed;
    Derived {
        sampling_delay_s: sampling,
        transport_delay_s: transport,
        answer_latency_p999_s: report.latency_ns.total.p999 as f64 * 1e-9,
        consumed_delay_s: consumed,
        allowed_delay_s: allowed,
        consumed_fraction: consumed / allowed,
        consumed_fraction_worst: (sampling + report.inject_delay_s + worst) / allowed,
        remaining_margin_s: allowed - consumed,
        stabilized: report.outcome.holds(completed, report.stages.as_ref()),
    }
}

/// The delay counted beyond sampling and injection, at p99.9 and at its worst (docs/concepts.md).
///
/// - Real time: every sample's delay (`latency_ns.applied`), infinite when a sample went
///   unanswered.
/// - Lock-step: the plant waits for each answer, so no wall latency acts on it. What counts is
///   what real time would add: the controller's own compute at p99.9 (max) plus the link's
///   typical transport (`latency_ns.transport.p50`). A busy host's stalls between the two
///   processes stay in `answer_latency_p999_s`, beside the verdict.
pub fn counted_delay_s(report: &Report) -> (f64, f64) {
    let l = &report.latency_ns;
    let link = delay_s(l.transport.p50);
    let (p999, max) = match report.mode == LOCKSTEP {
        true => (
            delay_s(l.compute.p999) + link,
            delay_s(l.compute.max) + link,
        ),
        false => (delay_s(l.applied.p999), delay_s(l.applied.max)),
    };
    match report.counts.open_loop.unbounded > 0 {
        true => (p999, f64::INFINITY),
        false => (p999, max),
    }
}

/// Err naming every stored figure that disagrees with what the raw ones give.
pub fn check_consistency(report: &Report) -> Result<(), String> {
    let mut problems = figure_problems(report, &derive(report));
    problems.extend(count_problems(report));
    match problems.is_empty() {
        true => Ok(()),
        false => Err(format!("inconsistent report: {}", problems.join("; "))),
    }
}

/// Equal, or both NaN, or within 1e-9 relative (figures re-derived in another order).
fn same(a: f64, b: f64) -> bool {
    (a.is_nan() && b.is_nan()) || a == b || (a - b).abs() <= 1e-9 * a.abs().max(b.abs())
}

/// The stored verdict figures against the re-derived ones.
fn figure_problems(report: &Report, d: &Derived) -> Vec<String> {
    let mut problems = Vec::new();
    for (name, stored, derived, how) in [
        (
            "sampling_delay_s",
            report.sampling_delay_s,
            d.sampling_delay_s,
            "period_s / 2",
        ),
        (
            "transport_delay_s",
            report.transport_delay_s,
            d.transport_delay_s,
            match report.mode == LOCKSTEP {
                true => "latency_ns.compute.p999 + latency_ns.transport.p50",
                false => "latency_ns.applied.p999",
            },
        ),
        (
            "answer_latency_p999_s",
            report.answer_latency_p999_s,
            d.answer_latency_p999_s,
            "latency_ns.total.p999",
        ),
        (
            "consumed_delay_s",
            report.consumed_delay_s,
            d.consumed_delay_s,
            "sampling + injected + transport",
        ),
        (
            "budget.allowed_delay_s",
            report.budget.allowed_delay_s,
            d.allowed_delay_s,
            "min(analytic margin, simulated maximum + h/2)",
        ),
        (
            "consumed_fraction",
            report.consumed_fraction,
            d.consumed_fraction,
            "consumed / allowed",
        ),
        (
            "consumed_fraction_worst",
            report.consumed_fraction_worst,
            d.consumed_fraction_worst,
            "worst sample / allowed",
        ),
        (
            "remaining_margin_s",
            report.remaining_margin_s,
            d.remaining_margin_s,
            "allowed − consumed",
        ),
    ] {
        if !same(stored, derived) {
            problems.push(format!("{name} is {stored} but {how} gives {derived}"));
        }
    }
    if report.outcome.stabilized != d.stabilized {
        problems.push(format!(
            "outcome.stabilized is {} but the measure {:?} against tolerance {} gives {}",
            report.outcome.stabilized,
            report.outcome.measure,
            report.outcome.tolerance,
            d.stabilized
        ));
    }
    problems
}

/// The host's expectation and the sample counts against their parts.
fn count_problems(report: &Report) -> Vec<String> {
    let mut problems = Vec::new();
    problems.extend(host_problems(report));
    if report.counts.answered + report.counts.deadline_misses + report.counts.cut_short
        != report.counts.samples
    {
        problems.push(format!(
            "answered {} + deadline_misses {} + cut_short {} is not samples {}",
            report.counts.answered,
            report.counts.deadline_misses,
            report.counts.cut_short,
            report.counts.samples
        ));
    }
    if report.counts.samples > 0 && report.latency_ns.applied.count != report.counts.samples {
        problems.push(format!(
            "latency_ns.applied counts {} samples of {}: every sample's delay is in the verdict \
             (a report written before it was carried cannot be re-judged: run it again)",
            report.latency_ns.applied.count, report.counts.samples
        ));
    }
    problems
}

/// The host's share and the baselines' forecast against the counts and baselines they come
/// from. A report of an earlier version (a baseline, no forecast) held the forecast's expected
/// count as `host_late_expected`.
fn host_problems(report: &Report) -> Vec<String> {
    let mut problems = Vec::new();
    let forecast = host_late_forecast(
        report.host_baseline.as_ref(),
        report.host_baseline_after.as_ref(),
        report.counts.samples,
    );
    let earlier_version = report.host_baseline.is_some() && report.host_late_forecast.is_none();
    let host = match earlier_version {
        true => forecast.map(|f| f.expected),
        false => host_late_expected(
            &report.mode,
            report.counts.deadline_misses,
            report.counts.misses_by_compute,
        ),
    };
    let agrees = |a: Option<f64>, b: Option<f64>| match (a, b) {
        (Some(a), Some(b)) => same(a, b),
        (a, b) => a.is_none() && b.is_none(),
    };
    // Version 1 gives a run whose controller was lost no host share. Unversioned reports gave
    // the plain difference, or (written on 2026-12-25) already none: either stays accepted.
    let lost = super::host_share_of(
        &report.mode,
        report.plant_exit,
        report.counts.deadline_misses,
        report.counts.misses_by_compute,
    );
    let accepted = match report.report_version {
        0 => agrees(report.host_late_expected, host) || agrees(report.host_late_expected, lost),
        _ => agrees(report.host_late_expected, lost),
    };
    if !accepted {
        let host = if report.report_version == 0 {
            host
        } else {
            lost
        };
        problems.push(format!(
            "host_late_expected is {:?} but deadline_misses {} − misses_by_compute {} gives \
             {host:?}",
            report.host_late_expected,
            report.counts.deadline_misses,
            report.counts.misses_by_compute
        ));
    }
    let stored = report.host_late_forecast;
    let forecast_agrees = earlier_version
        || match (stored, forecast) {
            (Some(a), Some(b)) => {
                (a.late, a.periods) == (b.late, b.periods)
                    && [(a.expected, b.expected), (a.low, b.low), (a.high, b.high)]
                        .iter()
                        .all(|(x, y)| same(*x, *y))
            }
            (a, b) => a.is_none() && b.is_none(),
        };
    if !forecast_agrees {
        problems.push(format!(
            "host_late_forecast is {stored:?} but the host baselines give {forecast:?}"
        ));
    }
    problems
}
