//! The human report: [`Report`]'s `Display`, what `hil run` and `hil check` print.

use std::fmt;
use std::path::Path;

use super::{BudgetSource, RealtimeReport, Report, LOCKSTEP};

impl fmt::Display for Report {
    fn fmt(&self, out: &mut fmt::Formatter<'_>) -> fmt::Result {
        for section in [counts, parts, latency, budget, consumed, verdict] {
            section(out, self)?;
        }
        Ok(())
    }
}

/// The run line, the plant's counts, the warm-up, the host and the processes.
fn counts(out: &mut fmt::Formatter<'_>, report: &Report) -> fmt::Result {
    writeln!(
        out,
        "HIL run {} ({}, wake {}), period {} s, {} samples, injected delay {} s",
        report.scenario,
        report.mode,
        report.wake,
        report.period_s,
        report.counts.samples,
        report.inject_delay_s
    )?;
    let host_share = whose_misses(report);
    writeln!(
        out,
        "  plant exit: {:?}; deadline misses {}{host_share}, late {}, rejected {}, held {}",
        report.plant_exit,
        report.counts.deadline_misses,
        report.counts.late_commands,
        report.counts.rejected_commands,
        report.counts.held_by_controller
    )?;
    open_loop(out, report)?;
    if let (Some(b), Some(forecast)) = (&report.host_baseline, &report.host_late_forecast) {
        baseline(out, b, report.host_baseline_after.as_ref(), forecast)?;
    }
    realtime(out, &report.realtime)?;
    Ok(())
}

/// The machine, the plant, the link and its faults, FMU events, the swap.
fn parts(out: &mut fmt::Formatter<'_>, report: &Report) -> fmt::Result {
    if !report.machine.is_empty() {
        writeln!(out, "  machine: {}", report.machine)?;
    }
    writeln!(out, "  plant: {}", report.plant)?;
    let t = &report.transport;
    match t.endpoints.is_empty() {
        true => writeln!(out, "  link: {}", t.kind.name())?,
        false => writeln!(
            out,
            "  link: {} ({}{})",
            t.kind.name(),
            t.endpoints.join(", "),
            if t.authenticated {
                ", authenticated"
            } else {
                ""
            }
        )?,
    }
    if let Some(name) = &t.peer_name {
        writeln!(out, "  controller named: CN={name}")?;
    }
    if t.refused > 0 {
        writeln!(
            out,
            "  refused: {} TLS connection(s), the last: {}",
            t.refused,
            t.last_refused.as_deref().unwrap_or("?")
        )?;
    }
    if let Some(w) = &report.transport_warning {
        writeln!(out, "  warning: {w}")?;
    }
    if let Some(f) = &report.link_faults {
        writeln!(
            out,
            "  injected link faults: {} dropped, {} lost in outages, {} delayed",
            f.dropped, f.lost_in_outage, f.delayed
        )?;
    }
    if let Some(e) = &report.fmu_events {
        writeln!(
            out,
            "  FMU events: {} state, {} time, {} step, {} at an input change",
            e.state_events, e.time_events, e.step_events, e.input_events
        )?;
    }
    if let Some(s) = &report.swap {
        writeln!(out,
            "  swap at t = {:.3} s to {} ({}): hand-over {:.1} µs, {} deadline miss(es) in that period",
            s.at_s, s.to, s.plant, s.handover_us, s.misses_in_swap_period
        )?;
    }
    Ok(())
}

/// The latency table, µs.
fn latency(out: &mut fmt::Formatter<'_>, report: &Report) -> fmt::Result {
    let us = |ns: u64| ns as f64 / 1000.0;
    writeln!(
        out,
        "  latency (µs)        p50      p90      p99    p99.9   p99.99      max"
    )?;
    let l = &report.latency_ns;
    for (name, f) in [
        ("total", l.total),
        ("compute", l.compute),
        ("transport", l.transport),
        ("period jitter", l.jitter),
        ("every sample", l.applied),
    ] {
        writeln!(
            out,
            "    {name:<14} {:>8.2} {:>8.2} {:>8.2} {:>8.2} {:>8.2} {:>8.2}",
            us(f.p50),
            us(f.p90),
            us(f.p99),
            us(f.p999),
            us(f.p9999),
            us(f.max)
        )?;
    }
    Ok(())
}

/// The delay budget and where it came from.
fn budget(out: &mut fmt::Formatter<'_>, report: &Report) -> fmt::Result {
    let b = &report.budget;
    match b.source {
        BudgetSource::FnnDesign => writeln!(out, "  delay budget")?,
        BudgetSource::ExternalGain => {
            writeln!(out, "  delay budget (the scenario's [external] gain)")?
        }
        BudgetSource::Stated => writeln!(out, "  delay budget (stated: --allowed-delay)")?,
        BudgetSource::SweepDelay => writeln!(
            out,
            "  delay budget (lock-step sweep-delay: {})",
            b.budget_file.as_deref().unwrap_or("?")
        )?,
    }
    if let Some(d) = b.swept_max_delay_s {
        writeln!(
            out,
            "    live maximum delay, lockstep {:>10.6} s (+ h/2 = {:.6} s)",
            d,
            d + report.sampling_delay_s
        )?;
    }
    let analytic_known =
        b.source != BudgetSource::SweepDelay || b.analytic_delay_margin_s.is_some();
    if b.source != BudgetSource::Stated && analytic_known {
        writeln!(
            out,
            "    analytic delay margin        {:>10.6} s",
            b.analytic_delay_margin_s.unwrap_or(f64::INFINITY)
        )?;
    }
    if b.source == BudgetSource::FnnDesign {
        writeln!(
            out,
            "    simulated maximum delay      {:>10.6} s (+ h/2 = {:.6} s)",
            b.simulated_max_delay_s,
            b.simulated_max_delay_s + report.sampling_delay_s
        )?;
    }
    if let Some(d) = b.two_stage_max_delay_s {
        writeln!(
            out,
            "    whole two-stage experiment   {:>10.6} s (+ h/2 = {:.6} s; swing-up, catch, hold)",
            d,
            d + report.sampling_delay_s
        )?;
    }
    writeln!(
        out,
        "    allowed                      {:>10.6} s",
        b.allowed_delay_s
    )?;
    Ok(())
}

/// What the loop consumed of the budget.
fn consumed(out: &mut fmt::Formatter<'_>, report: &Report) -> fmt::Result {
    writeln!(out, "  consumed")?;
    writeln!(
        out,
        "    sampling (ZOH, h/2)          {:>10.6} s",
        report.sampling_delay_s
    )?;
    writeln!(
        out,
        "    injected                     {:>10.6} s",
        report.inject_delay_s
    )?;
    match report.mode == LOCKSTEP {
        true => writeln!(out,
            "    compute p99.9 + link p50     {:>10.6} s (wall answers p99.9: {:.6} s, not acting in lock-step)",
            report.transport_delay_s, report.answer_latency_p999_s
        )?,
        false => writeln!(out,
            "    every sample's delay (p99.9) {:>10.6} s (answers that arrived: {:.6} s)",
            report.transport_delay_s, report.answer_latency_p999_s
        )?,
    }
    writeln!(out,
        "    total                        {:>10.6} s = {:.2}% of the budget (worst sample {:.2}%), {:.6} s left",
        report.consumed_delay_s,
        100.0 * report.consumed_fraction,
        100.0 * report.consumed_fraction_worst,
        report.remaining_margin_s
    )?;
    Ok(())
}

/// The stages, the outcome and the verdict, and where the recordings are.
fn verdict(out: &mut fmt::Formatter<'_>, report: &Report) -> fmt::Result {
    if let Some(s) = &report.stages {
        write!(out, "{s}")?;
    }
    writeln!(
        out,
        "  outcome: {} ({}; measure {:?})",
        if report.outcome.stabilized {
            "stabilized"
        } else {
            "NOT stabilized"
        },
        report.outcome.criterion,
        report.outcome.measure
    )?;
    if report.pass {
        writeln!(out, "  PASS")?;
    } else {
        for r in &report.reasons {
            writeln!(out, "  FAIL: {r}")?;
        }
    }
    if let Some(dir) = report.files.last().and_then(|f| Path::new(f).parent()) {
        writeln!(out, "  recordings in {}", dir.display())?;
    }
    Ok(())
}

/// Whose the misses were: the host's (of them, those it sent late) and the controller's compute.
fn whose_misses(report: &Report) -> String {
    match report.host_late_expected {
        Some(host) if report.counts.deadline_misses > 0 => format!(
            " ({host} the host's, {} of them sent after their own deadline; {} the controller's \
             own compute)",
            report.counts.misses_published_late, report.counts.misses_by_compute
        ),
        _ if report.counts.misses_published_late > 0 => format!(
            " ({} sent after their own deadline: the host ran the plant late)",
            report.counts.misses_published_late
        ),
        _ => String::new(),
    }
}

/// The host baseline's line: each side's wake-ups, and the misses they forecast.
fn baseline(
    out: &mut fmt::Formatter<'_>,
    b: &crate::host_check::HostBaseline,
    after: Option<&crate::host_check::HostBaseline>,
    f: &crate::report::Forecast,
) -> fmt::Result {
    let us = |ns: u64| ns as f64 / 1000.0;
    let cpu = |c: Option<usize>| c.map_or(String::new(), |c| format!(" (CPU {c})"));
    let side = |name: &str, cpu_text: String, p: &hil_common::latency::Percentiles| {
        format!(
            "{name}{cpu_text} wake-up p99 {:.1} µs, p99.9 {:.1} µs, max {:.1} µs",
            us(p.p99),
            us(p.p999),
            us(p.max)
        )
    };
    let mut sides = vec![side("plant", cpu(b.cpu), &b.latency_ns)];
    if let Some(c) = &b.controller {
        sides.push(side("controller", cpu(c.cpu), &c.latency_ns));
    }
    let late = |b: &crate::host_check::HostBaseline| b.late_either.unwrap_or(b.late);
    let after_text = after.map_or(String::new(), |a| {
        format!(
            " ({} s after it: {} of {})",
            a.duration_s,
            late(a),
            a.wakeups
        )
    });
    writeln!(
        out,
        "  host baseline ({} s before the run): {}; {} of {} periods late{after_text}: a \
         forecast of {:.1} misses from the host alone (95 % {:.1} to {:.1})",
        b.duration_s,
        sides.join("; "),
        late(b),
        b.wakeups,
        f.expected,
        f.low,
        f.high
    )?;
    Ok(())
}

/// The processes' pinning, priority and memory lock, and what was refused.
fn realtime(out: &mut fmt::Formatter<'_>, r: &RealtimeReport) -> fmt::Result {
    let sides = [
        ("plant", Some(&r.plant)),
        ("controller", r.controller.as_ref()),
    ];
    for (side, applied) in sides {
        let Some(a) = applied else { continue };
        writeln!(out, "  {side} process: {}", a.summary())?;
        for refused in &a.refused {
            writeln!(out, "    refused: {refused}")?;
        }
        for warning in &a.warnings {
            writeln!(out, "    warning: {warning}")?;
        }
    }
    Ok(())
}

/// The warm-up and the samples run without a fresh command.
fn open_loop(out: &mut fmt::Formatter<'_>, report: &Report) -> fmt::Result {
    if let Some(w) = &report.counts.warmup {
        writeln!(out,
            "  warm-up: {} samples in {:.3} s before t = 0 ({} answered in time, {} in a row asked for)",
            w.samples, w.wall_s, w.answered_in_time, w.required_periods
        )?;
    }
    let o = &report.counts.open_loop;
    writeln!(
        out,
        "  longest stretch without a fresh command: {} samples ({:.6} s) from t = {:.4} s{}",
        o.longest_samples,
        o.longest_s,
        o.from_s,
        match o.unbounded {
            0 => String::new(),
            n => format!("; {n} sample(s) with no command at all"),
        }
    )?;
    if report.counts.malformed_commands > 0 {
        writeln!(
            out,
            "  malformed commands skipped: {}",
            report.counts.malformed_commands
        )?;
    }
    if report.counts.intrusions.count > 0 {
        writeln!(
            out,
            "  intrusions: {} commands from publisher {:x}, refused",
            report.counts.intrusions.count,
            report.counts.intrusions.last_publisher.unwrap_or(0)
        )?;
    }
    for l in &report.limits_loosened {
        writeln!(out, "  limit loosened: {l}")?;
    }
    Ok(())
}
