//! `hil sweep-delay`: the thesis's trial-and-error experiment on the live two-process loop.
//! Bisection on the injected delay finds the largest delay the live loop survives (same
//! small-signal criterion as `hil margin`), beside the simulated maximum, and derives the
//! thesis's indirect estimate of the computational delay (simulated max − live max, Ch. 4).

use std::path::PathBuf;

use controller::node::Wake;
use indicatif::{ProgressBar, ProgressStyle};
use serde::Serialize;

use crate::budget::{self, Budget, EnvelopeTracker, Verdict};
use crate::live::{self, Limits, RunError, RunOptions};
use crate::report::BudgetReport;
use crate::ResolvedScenario;

/// Sweep settings.
#[derive(Debug, Clone)]
pub struct SweepOptions {
    /// Lock-step probes instead of real time.
    pub lockstep: bool,
    /// The controller's wake-up mode.
    pub wake: Wake,
    /// Seconds of each live probe.
    pub horizon_s: f64,
    /// Bisection stops at this bracket width.
    pub tolerance_s: f64,
    /// The sweep folder (a run folder per probe).
    pub out: PathBuf,
    /// Show a progress bar.
    pub progress: bool,
    /// Two-stage scenarios: also run the whole experiment live at the offline scan's edge and at
    /// the thesis's Fig. 3-26 to 3-28 delays.
    pub two_stage: bool,
}

/// One live probe.
#[derive(Debug, Clone, Serialize)]
pub struct Probe {
    #[serde(flatten)]
    /// The probe's small-signal verdict.
    pub verdict: Verdict,
    /// Samples published.
    pub samples: u64,
    /// Deadline misses.
    pub deadline_misses: u64,
    /// Median and p99.9 sample-to-command latency of the probe, s.
    pub latency_p50_s: f64,
    /// See `latency_p50_s`.
    pub latency_p999_s: f64,
    /// The probe's run folder.
    pub dir: String,
}

/// What `hil sweep-delay` reports.
#[derive(Debug, Clone, Serialize)]
pub struct SweepReport {
    /// The scenario.
    pub scenario: String,
    /// "lockstep" or "real-time".
    pub mode: String,
    /// Largest injected delay the live loop survived (lower end of the final bracket).
    pub hil_max_delay_s: f64,
    /// Smallest injected delay the live loop did not survive.
    pub hil_first_unstable_s: f64,
    /// The offline loop's maximum, s.
    pub simulated_max_delay_s: f64,
    /// The design loop's analytic margin, s.
    pub analytic_delay_margin_s: Option<f64>,
    /// The analytic margin of the controller's initial (identified) model, W(0) at x = 0.
    pub identified_delay_margin_s: Option<f64>,
    /// Two-stage scenarios: the whole experiment's (swing-up, catch, hold) largest delay, offline.
    pub two_stage_max_delay_s: Option<f64>,
    /// The thesis's own figures for the rig experiment (Fig. 3-26 to 3-28, Ch. 4), beside ours.
    pub thesis: Option<ThesisDelays>,
    /// Thesis Ch. 4: simulated maximum − live maximum.
    pub indirect_computational_delay_s: f64,
    /// Directly measured sample-to-command latency (median over probes of each probe's p50 and
    /// p99.9) and the zero-order-hold share h/2.
    pub measured_latency_p50_s: f64,
    /// See `measured_latency_p50_s`.
    pub measured_latency_p999_s: f64,
    /// h/2, s.
    pub sampling_delay_s: f64,
    /// Bisection bracket width, s.
    pub tolerance_s: f64,
    /// Seconds of each probe.
    pub horizon_s: f64,
    /// The stability criterion, in words.
    pub criterion: &'static str,
    /// Every live probe.
    pub probes: Vec<Probe>,
    /// With `--two-stage`: the whole experiment (swing-up, catch, hold) run live, per delay.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub two_stage_live: Vec<LiveCatch>,
}

/// One live run of the whole two-stage experiment at an injected delay, beside the offline
/// scan's verdict at the same delay and the thesis's where it reported one.
#[derive(Debug, Clone, Serialize)]
pub struct LiveCatch {
    #[serde(flatten)]
    /// The run's outcome.
    pub run: crate::timeline::CatchRun,
    /// Deadline misses.
    pub deadline_misses: u64,
    /// The offline scan's verdict at this delay (None off its grid or range).
    pub offline_held: Option<bool>,
    /// Fig. 3-26 to 3-28: held at 0.014 s and 0.019 s, not at 0.020 s.
    pub thesis_held: Option<bool>,
    /// The run folder.
    pub dir: String,
}

/// The thesis's whole-experiment trials on the DS1104 rig (Fig. 3-26 to 3-28).
pub const THESIS_RIG_TRIALS: [(f64, bool); 3] = [(0.014, true), (0.019, true), (0.020, false)];

/// Thesis 3.4 and Ch. 4: simulation maximum, rig maximum (DS1104) and their difference.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct ThesisDelays {
    /// The thesis's simulated maximum, s.
    pub simulated_max_delay_s: f64,
    /// The rig's largest delay that held, s.
    pub rig_max_delay_s: f64,
    /// The rig's first delay that failed, s.
    pub rig_first_unstable_s: f64,
    /// Simulated minus rig maximum, s.
    pub indirect_computational_delay_s: f64,
}

/// The published figures (not computed: what ours are compared with).
pub const THESIS_RIG: ThesisDelays = ThesisDelays {
    simulated_max_delay_s: 0.022,
    rig_max_delay_s: 0.019,
    rig_first_unstable_s: 0.020,
    indirect_computational_delay_s: 0.003,
};

fn median(mut v: Vec<f64>) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// A quiet, unplotted HIL run of the scenario as it stands, at `delay_s` of injected delay.
fn sweep_run(options: &SweepOptions, out: PathBuf, delay_s: f64) -> RunOptions {
    RunOptions {
        lockstep: options.lockstep,
        duration_s: None,
        period_s: None,
        inject_delay_s: delay_s,
        initial_state: None,
        wake: options.wake,
        out,
        overwrite: true,
        limits: Limits::default(),
        plots: false,
        quiet: true,
        swap: None,
        ideal_sensor: false,
        rt_priority: None,
        controller_cmd: None,
    }
}

/// One live run at `delay_s` from the margin perturbation, judged by its envelope.
fn probe(
    resolved: &ResolvedScenario,
    budget: &Budget,
    options: &SweepOptions,
    delay_s: f64,
    index: usize,
) -> Result<Probe, RunError> {
    let dir = options.out.join(format!("probe-{index:02}-{delay_s:.6}"));
    let run = RunOptions {
        duration_s: Some(options.horizon_s),
        initial_state: Some(resolved.margin.perturbation.clone()),
        ideal_sensor: true,
        ..sweep_run(options, dir.clone(), delay_s)
    };
    let report = live::run_in(resolved, &BudgetReport::from_budget(budget), &run)?;
    if report.plant_exit != plant_sim::node::PlantExit::Completed {
        return Err(RunError::BadInput(format!(
            "probe at {delay_s} s ended early: {:?} (see {})",
            report.plant_exit,
            dir.display()
        )));
    }
    let traj = live::read_csv(&dir.join("trajectory.csv"))?;
    let names = resolved.state_names();
    let columns: Vec<Vec<f64>> = names
        .iter()
        .map(|n| traj.column(n).map(Iterator::collect).unwrap_or_default())
        .collect();
    let t: Vec<f64> = traj.column("t").map(Iterator::collect).unwrap_or_default();
    let mut tracker = EnvelopeTracker::new(
        resolved,
        &resolved.margin.perturbation,
        options.horizon_s,
        budget.window_s,
    );
    let mut x = vec![0.0; names.len()];
    for (k, &tk) in t.iter().enumerate() {
        for (j, c) in columns.iter().enumerate() {
            x[j] = c[k];
        }
        if !tracker.observe(tk, &x) {
            break;
        }
    }
    Ok(Probe {
        verdict: tracker.envelope.verdict(delay_s),
        samples: report.samples,
        deadline_misses: report.deadline_misses,
        latency_p50_s: report.latency_ns.total.p50 as f64 * 1e-9,
        latency_p999_s: report.latency_ns.total.p999 as f64 * 1e-9,
        dir: dir.display().to_string(),
    })
}

/// Bisection on the injected delay around the simulated maximum.
pub fn sweep(resolved: &ResolvedScenario, options: &SweepOptions) -> Result<SweepReport, RunError> {
    if options.two_stage && resolved.config.swing_up.is_none() {
        return Err(RunError::BadInput(format!(
            "--two-stage needs a scenario with a [swing_up] stage; {} has none",
            resolved.scenario.name
        )));
    }
    let budget = budget::establish(resolved)?;
    if options.horizon_s < budget::MIN_WINDOWS * budget.window_s {
        return Err(RunError::BadInput(format!(
            "--horizon {} s is too short: the growth-rate fit needs {} envelope windows of {:.3} s, i.e. at least {:.1} s",
            options.horizon_s,
            budget::MIN_WINDOWS,
            budget.window_s,
            budget::MIN_WINDOWS * budget.window_s
        )));
    }
    let sim = budget.simulated_max_delay_s;
    let h = budget.period_s;
    let bar = if options.progress {
        ProgressBar::new(12)
    } else {
        ProgressBar::hidden()
    };
    bar.set_style(
        ProgressStyle::with_template("{spinner} [{elapsed_precise}] probe {pos}/{len} {msg}")
            .expect("static template"),
    );
    let mut probes: Vec<Probe> = Vec::new();
    let run_probe = |delay: f64, probes: &mut Vec<Probe>| -> Result<bool, RunError> {
        bar.set_message(format!("injected delay {delay:.6} s"));
        let p = probe(resolved, &budget, options, delay, probes.len())?;
        bar.inc(1);
        let stable = p.verdict.stable;
        bar.println(format!(
            "  {delay:.6} s: {} (growth {:+.3e} /s, {} misses)",
            if stable { "stable" } else { "unstable" },
            p.verdict.growth_rate_per_s,
            p.deadline_misses
        ));
        probes.push(p);
        Ok(stable)
    };
    // Start from a bracket around the simulated maximum; widen it until it holds.
    let (mut lo, mut hi) = ((sim - 4.0 * h).max(0.0), sim + 2.0 * h);
    while !run_probe(lo, &mut probes)? {
        if lo == 0.0 {
            bar.finish_and_clear();
            return Err(RunError::BadInput(
                "the live loop is unstable even without injected delay".into(),
            ));
        }
        hi = lo;
        lo = (lo - 8.0 * h).max(0.0);
    }
    while run_probe(hi, &mut probes)? {
        lo = hi;
        hi += 8.0 * h;
    }
    let rounds = ((hi - lo) / options.tolerance_s).log2().ceil().max(0.0) as u64;
    bar.set_length(probes.len() as u64 + rounds);
    while hi - lo > options.tolerance_s {
        let mid = 0.5 * (lo + hi);
        if run_probe(mid, &mut probes)? {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    bar.finish_and_clear();
    let scan = budget.two_stage.as_ref();
    let two_stage_live = match (scan, options.two_stage) {
        (Some(scan), true) => live_catches(resolved, &budget, options, scan)?,
        _ => Vec::new(),
    };
    Ok(SweepReport {
        scenario: resolved.scenario.name.clone(),
        mode: if options.lockstep {
            "lockstep".into()
        } else {
            "real-time".into()
        },
        hil_max_delay_s: lo,
        hil_first_unstable_s: hi,
        simulated_max_delay_s: sim,
        analytic_delay_margin_s: budget.analytic_delay_margin_s,
        identified_delay_margin_s: budget
            .initial_is_identified
            .then_some(budget.identified_delay_margin_s)
            .flatten(),
        thesis: resolved.scenario.swing_up.is_some().then_some(THESIS_RIG),
        two_stage_max_delay_s: scan.map(|c| c.max_delay_s),
        indirect_computational_delay_s: sim - lo,
        measured_latency_p50_s: median(probes.iter().map(|p| p.latency_p50_s).collect()),
        measured_latency_p999_s: median(probes.iter().map(|p| p.latency_p999_s).collect()),
        sampling_delay_s: h / 2.0,
        tolerance_s: options.tolerance_s,
        horizon_s: options.horizon_s,
        criterion: budget::CRITERION,
        probes,
        two_stage_live,
    })
}

/// Runs the whole experiment live at the scan's edge (last held, first failing) and at the
/// thesis's trial delays.
fn live_catches(
    resolved: &ResolvedScenario,
    budget: &Budget,
    options: &SweepOptions,
    scan: &crate::timeline::CatchSearch,
) -> Result<Vec<LiveCatch>, RunError> {
    let mut delays: Vec<f64> = std::iter::once(scan.max_delay_s)
        .chain(scan.first_failing_s)
        .chain(THESIS_RIG_TRIALS.iter().map(|(d, _)| *d))
        .collect();
    delays.sort_by(f64::total_cmp);
    delays.dedup_by(|a, b| (*a - *b).abs() < 1e-12);
    let mut out = Vec::with_capacity(delays.len());
    for (i, &delay_s) in delays.iter().enumerate() {
        let dir = options.out.join(format!("two-stage-{i:02}-{delay_s:.6}"));
        let run = sweep_run(options, dir.clone(), delay_s);
        let report = live::run_in(resolved, &BudgetReport::from_budget(budget), &run)?;
        let offline_held = scan
            .evaluations
            .iter()
            .find(|r| (r.delay_s - delay_s).abs() < 1e-9)
            .map(|r| r.held);
        let thesis_held = THESIS_RIG_TRIALS
            .iter()
            .find(|(d, _)| (d - delay_s).abs() < 1e-12)
            .map(|(_, held)| *held);
        let entry = LiveCatch {
            run: crate::timeline::CatchRun::from_timeline(delay_s, report.stages.as_ref()),
            deadline_misses: report.deadline_misses,
            offline_held,
            thesis_held,
            dir: dir.display().to_string(),
        };
        if options.progress {
            println!(
                "  whole experiment at {delay_s:.6} s: {}",
                if entry.run.held { "held" } else { "not held" }
            );
        }
        out.push(entry);
    }
    Ok(out)
}

/// The human report.
pub fn print(r: &SweepReport) {
    println!(
        "delay sweep of {} on the live two-process loop ({}), {} probes of {} s",
        r.scenario,
        r.mode,
        r.probes.len(),
        r.horizon_s
    );
    println!(
        "  {:<44} {:>10.6} s (first unstable {:.6} s, tolerance {} s)",
        "live HIL maximum injected delay", r.hil_max_delay_s, r.hil_first_unstable_s, r.tolerance_s
    );
    println!(
        "  {:<44} {:>10.6} s",
        "simulated maximum delay", r.simulated_max_delay_s
    );
    if let Some(dm) = r.analytic_delay_margin_s {
        println!("  {:<44} {:>10.6} s", "analytic delay margin", dm);
    }
    if let Some(d) = r.two_stage_max_delay_s {
        println!(
            "  {:<44} {:>10.6} s (offline scan, step {} s)",
            "two-stage run (swing-up, catch, hold)",
            d,
            crate::timeline::CATCH_STEP_S
        );
    }
    if let Some(dm) = r.identified_delay_margin_s {
        println!(
            "  {:<44} {:>10.6} s",
            "analytic delay margin, identified model", dm
        );
    }
    println!(
        "  {:<44} {:>10.6} s",
        "indirect estimate (simulated − live, Ch. 4)", r.indirect_computational_delay_s
    );
    println!(
        "  {:<44} {:>10.6} s p50, {:.6} s p99.9",
        "direct: measured sample→command latency",
        r.measured_latency_p50_s,
        r.measured_latency_p999_s
    );
    println!(
        "  {:<44} {:>10.6} s (not in either estimate: both loops sample)",
        "sampling share h/2", r.sampling_delay_s
    );
    if let Some(t) = &r.thesis {
        println!(
            "  thesis (DS1104 rig): simulated {:.3} s, rig {:.3} s stable / {:.3} s not, indirect {:.3} s",
            t.simulated_max_delay_s,
            t.rig_max_delay_s,
            t.rig_first_unstable_s,
            t.indirect_computational_delay_s
        );
    }
    if !r.two_stage_live.is_empty() {
        println!("  whole experiment live (swing-up, catch, hold; Fig. 3-26 to 3-28):");
        let verdict = |held: Option<bool>| match held {
            Some(true) => "held",
            Some(false) => "not held",
            None => "—",
        };
        for c in &r.two_stage_live {
            println!(
                "    {:.6} s: {:<8} (max |θ| over the last {} s {:.3}°{}; offline {}, thesis {})",
                c.run.delay_s,
                verdict(Some(c.run.held)),
                crate::timeline::HOLD_S,
                c.run.hold_max_abs_deg,
                c.run
                    .fell_at_s
                    .map_or(String::new(), |t| format!(", fell at {t:.2} s")),
                verdict(c.offline_held),
                verdict(c.thesis_held)
            );
        }
    }
}
