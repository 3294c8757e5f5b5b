//! `hil sweep-delay`: the thesis's trial-and-error experiment on the live two-process loop.
//! Bisection on the injected delay finds the largest delay the live loop survives (same
//! small-signal criterion as `hil margin`), beside the simulated maximum, and derives the
//! thesis's indirect estimate of the computational delay (simulated max − live max, Ch. 4).

use std::path::PathBuf;

use controller::node::Wake;
use indicatif::{ProgressBar, ProgressStyle};
use serde::Serialize;

use crate::budget::{self, Budget, EnvelopeTracker, Verdict};
use crate::budget_file::{self, BudgetFile};
use crate::live::{self, Limits, RunError, RunOptions};
use crate::report::BudgetReport;
use crate::ResolvedScenario;

/// Sweep settings.
#[derive(Debug, Clone)]
pub struct DelaySweepOptions {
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
    /// Sweep this foreign controller (`--controller-cmd`) instead of the built-in one.
    pub controller_cmd: Option<String>,
    /// The stable name the budget file is tied to instead of the command (`--controller-name`).
    pub controller_name: Option<String>,
    /// zenoh instead of iceoryx2: the plant's session.
    pub net: Option<hil_net::NetOptions>,
}

/// One live probe.
#[derive(Debug, Clone, Serialize)]
pub struct DelayProbe {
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
pub struct DelaySweepReport {
    /// The scenario.
    pub scenario: String,
    /// The foreign controller swept (`--controller-cmd`); none for the built-in one.
    pub controller_cmd: Option<String>,
    /// Its `--controller-name`, if given.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub controller_name: Option<String>,
    /// "lockstep" or "real-time".
    pub mode: String,
    /// Largest injected delay the live loop survived (lower end of the final bracket).
    pub hil_max_delay_s: f64,
    /// Smallest injected delay the live loop did not survive.
    pub hil_first_unstable_s: f64,
    /// The offline loop's maximum, s (null for a foreign controller: it cannot run offline).
    pub simulated_max_delay_s: f64,
    /// The design loop's analytic margin, s; for a foreign controller that of its
    /// `[external] gain`.
    pub analytic_delay_margin_s: Option<f64>,
    /// The analytic margin of the controller's initial (identified) model, W(0) at x = 0.
    pub identified_delay_margin_s: Option<f64>,
    /// Two-stage scenarios: the whole experiment's (swing-up, catch, hold) largest delay, offline.
    pub two_stage_max_delay_s: Option<f64>,
    /// The thesis's own figures for the rig experiment (Fig. 3-26 to 3-28, Ch. 4), beside ours.
    pub thesis: Option<ThesisDelays>,
    /// Thesis Ch. 4: simulated maximum − live maximum (null for a foreign controller).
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
    pub probes: Vec<DelayProbe>,
    /// With `--two-stage`: the whole experiment (swing-up, catch, hold) run live, per delay.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub two_stage_live: Vec<LiveCatch>,
}

impl DelaySweepReport {
    /// The budget of a lock-step sweep; None for a real-time one.
    pub fn budget_file(
        &self,
        resolved: &ResolvedScenario,
        sweep_run: &std::path::Path,
    ) -> Result<Option<BudgetFile>, std::io::Error> {
        let report = self;
        if report.mode != "lockstep" {
            return Ok(None);
        }
        let period_s = 2.0 * report.sampling_delay_s;
        Ok(Some(BudgetFile {
            kind: budget_file::KIND.into(),
            version: budget_file::VERSION,
            scenario: resolved.scenario.name.clone(),
            scenario_sha256: resolved.scenario.sha256.clone(),
            plant_sha256: budget_file::plant_sha256(resolved)?,
            controller_fmu_sha256: budget_file::controller_fmu_sha256(resolved)?,
            period_s,
            controller_cmd: report.controller_cmd.clone(),
            controller_name: report.controller_name.clone(),
            mode: report.mode.clone(),
            swept_max_delay_s: report.hil_max_delay_s,
            first_unstable_s: report.hil_first_unstable_s,
            tolerance_s: report.tolerance_s,
            sampling_delay_s: report.sampling_delay_s,
            allowed_delay_s: report.hil_max_delay_s + report.sampling_delay_s,
            analytic_delay_margin_s: report.analytic_delay_margin_s,
            probes: report.probes.len(),
            sweep_run: sweep_run.display().to_string(),
        }))
    }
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
fn sweep_run(options: &DelaySweepOptions, out: PathBuf, delay_s: f64) -> RunOptions {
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
        cpus: None,
        lock_memory: false,
        // A probe is judged by its envelope; a host baseline each would only lengthen it.
        host_baseline_s: 0.0,
        controller_cmd: options.controller_cmd.clone(),
        controller_name: options.controller_name.clone(),
        net: options.net.clone(),
        faults: Default::default(),
        controller_via: None,
        controller_connect: Vec::new(),
        remote_controller: false,
        controller_identity: None,
        warmup_periods: plant_sim::config::default_warmup_periods(),
        replay_timing: None,
    }
}

/// What a sweep starts from and reports beside the live maximum.
struct Prior {
    /// The built-in controller's budget (none for a foreign controller).
    fnn: Option<Budget>,
    /// The budget the probes' reports carry.
    report: BudgetReport,
    /// Envelope window, s.
    window_s: f64,
    /// Sample period h, s.
    period_s: f64,
    /// Where the live maximum is expected: the simulated maximum, else the analytic margin
    /// − h/2; none for a foreign controller with no `[external] gain`.
    expected_s: Option<f64>,
}

impl Prior {
    fn of(resolved: &ResolvedScenario, options: &DelaySweepOptions) -> Result<Self, RunError> {
        if options.controller_cmd.is_none() {
            let budget = budget::establish(resolved)?;
            return Ok(Self {
                report: BudgetReport::from_budget(&budget),
                window_s: budget.window_s,
                period_s: budget.period_s,
                expected_s: Some(budget.simulated_max_delay_s),
                fnn: Some(budget),
            });
        }
        let period_s = resolved.scenario.run.period_s;
        let gain = match resolved.scenario.external {
            Some(_) => Some(live::foreign_budget(resolved, None)?),
            None => None,
        };
        let omega = match &gain {
            Some(g) => g.crossover_rad_s,
            None => budget::design_loop(resolved)?
                .margin
                .critical
                .map(|c| c.omega_rad_s),
        };
        let expected_s = gain
            .as_ref()
            .and_then(|g| g.analytic_delay_margin_s)
            .map(|dm| (dm - period_s / 2.0).max(0.0));
        Ok(Self {
            fnn: None,
            window_s: budget::window_for_crossover(omega, resolved.margin.horizon_s),
            period_s,
            expected_s,
            report: gain.unwrap_or_else(|| BudgetReport {
                source: crate::report::BudgetSource::SweepDelay,
                ..BudgetReport::unknown()
            }),
        })
    }
}

/// One live run at `delay_s` from the margin perturbation, judged by its envelope.
fn probe(
    resolved: &ResolvedScenario,
    prior: &Prior,
    options: &DelaySweepOptions,
    delay_s: f64,
    index: usize,
) -> Result<DelayProbe, RunError> {
    let dir = options.out.join(format!("probe-{index:02}-{delay_s:.6}"));
    let run = RunOptions {
        duration_s: Some(options.horizon_s),
        initial_state: Some(resolved.margin.perturbation.clone()),
        ideal_sensor: true,
        ..sweep_run(options, dir.clone(), delay_s)
    };
    let report = live::run_in(resolved, &prior.report, &run)?;
    if report.plant_exit != plant_sim::node::PlantExit::Completed {
        return Err(RunError::BadInput(format!(
            "probe at {delay_s} s ended early: {:?}{} (see {})",
            report.plant_exit,
            report
                .failure
                .as_ref()
                .map_or(String::new(), |f| format!(": {f}")),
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
        prior.window_s,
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
    Ok(DelayProbe {
        verdict: tracker.envelope.verdict(delay_s),
        samples: report.counts.samples,
        deadline_misses: report.counts.deadline_misses,
        latency_p50_s: report.latency_ns.total.p50 as f64 * 1e-9,
        latency_p999_s: report.latency_ns.total.p999 as f64 * 1e-9,
        dir: dir.display().to_string(),
    })
}

/// Err for flag combinations a sweep cannot do, and for a horizon too short for the criterion.
fn check_options(
    resolved: &ResolvedScenario,
    options: &DelaySweepOptions,
    window_s: f64,
) -> Result<(), RunError> {
    if options.two_stage && resolved.config.swing_up.is_none() {
        return Err(RunError::BadInput(format!(
            "--two-stage needs a scenario with a [swing_up] stage; {} has none",
            resolved.scenario.name
        )));
    }
    if options.two_stage && options.controller_cmd.is_some() {
        return Err(RunError::BadInput(
            "--two-stage judges the built-in controller's stages; it cannot go with \
             --controller-cmd"
                .into(),
        ));
    }
    if options.horizon_s < budget::MIN_WINDOWS * window_s {
        return Err(RunError::BadInput(format!(
            "--horizon {} s is too short: the growth-rate fit needs {} envelope windows of {:.3} s, i.e. at least {:.1} s",
            options.horizon_s,
            budget::MIN_WINDOWS,
            window_s,
            budget::MIN_WINDOWS * window_s
        )));
    }
    Ok(())
}

/// The bisection's bracket: [lo, hi] with lo stable and hi not, within `tolerance_s`.
struct Bracket {
    lo: f64,
    hi: f64,
}

/// Brackets the live maximum and bisects it; `stable(delay)` runs one probe.
fn bisect(
    prior: &Prior,
    options: &DelaySweepOptions,
    max_delay_s: f64,
    mut stable: impl FnMut(f64) -> Result<bool, RunError>,
    mut planned: impl FnMut(u64),
) -> Result<Bracket, RunError> {
    let h = prior.period_s;
    // Around the expected maximum, widened by 8h until it holds; with no expectation from
    // 8h upwards, doubling.
    let (mut lo, mut hi) = match prior.expected_s {
        Some(e) => ((e - 4.0 * h).max(0.0), e + 2.0 * h),
        None => (0.0, 8.0 * h),
    };
    while !stable(lo)? {
        if lo == 0.0 {
            return Err(RunError::BadInput(
                "the live loop is unstable even without injected delay".into(),
            ));
        }
        hi = lo;
        lo = (lo - 8.0 * h).max(0.0);
    }
    while hi <= max_delay_s && stable(hi)? {
        lo = hi;
        hi = if prior.expected_s.is_some() {
            hi + 8.0 * h
        } else {
            2.0 * hi
        };
    }
    if hi > max_delay_s {
        return Err(RunError::BadInput(format!(
            "the live loop survived every injected delay up to {lo:.6} s; a probe of {} s \
             cannot bound it (raise --horizon)",
            options.horizon_s
        )));
    }
    planned(((hi - lo) / options.tolerance_s).log2().ceil().max(0.0) as u64);
    while hi - lo > options.tolerance_s {
        let mid = 0.5 * (lo + hi);
        if stable(mid)? {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    Ok(Bracket { lo, hi })
}

/// Bisection on the injected delay around the expected maximum.
pub fn sweep(
    resolved: &ResolvedScenario,
    options: &DelaySweepOptions,
) -> Result<DelaySweepReport, RunError> {
    let prepared = prepare(resolved, options)?;
    sweep_prepared(resolved, options, prepared)
}

/// A sweep's inputs checked and its prior budget computed, before any folder is touched.
pub struct Prepared(Prior);

/// Checks the sweep's flags against the scenario and computes what it starts from: every bad
/// input is refused here, before `hil sweep-delay` claims (and with `--overwrite` empties) its
/// folder.
pub fn prepare(
    resolved: &ResolvedScenario,
    options: &DelaySweepOptions,
) -> Result<Prepared, RunError> {
    if options.two_stage && options.controller_cmd.is_some() {
        check_options(resolved, options, 0.0)?;
    }
    let prior = Prior::of(resolved, options)?;
    check_options(resolved, options, prior.window_s)?;
    Ok(Prepared(prior))
}

/// [`sweep`] from its [`prepare`]d inputs.
pub fn sweep_prepared(
    resolved: &ResolvedScenario,
    options: &DelaySweepOptions,
    Prepared(prior): Prepared,
) -> Result<DelaySweepReport, RunError> {
    let h = prior.period_s;
    let bar = if options.progress {
        ProgressBar::new(12)
    } else {
        ProgressBar::hidden()
    };
    bar.set_style(
        ProgressStyle::with_template("{spinner} [{elapsed_precise}] probe {pos}/{len} {msg}")
            .expect("static template"),
    );
    let probes = std::cell::RefCell::new(Vec::<DelayProbe>::new());
    let run_probe = |delay: f64| -> Result<bool, RunError> {
        bar.set_message(format!("injected delay {delay:.6} s"));
        let index = probes.borrow().len();
        let p = probe(resolved, &prior, options, delay, index)?;
        bar.inc(1);
        let stable = p.verdict.stable;
        bar.println(format!(
            "  {delay:.6} s: {} (growth {:+.3e} /s, {} misses)",
            if stable { "stable" } else { "unstable" },
            p.verdict.growth_rate_per_s,
            p.deadline_misses
        ));
        probes.borrow_mut().push(p);
        Ok(stable)
    };
    // A probe's delay must leave most of its horizon to judge.
    let max_delay_s = (options.horizon_s / 2.0).min(hil_common::bounds::DELAY_MAX_S);
    let planned = |rounds: u64| bar.set_length(probes.borrow().len() as u64 + rounds);
    let bracket = bisect(&prior, options, max_delay_s, run_probe, planned);
    bar.finish_and_clear();
    let Bracket { lo, hi } = bracket?;
    let probes = probes.into_inner();
    let scan = prior.fnn.as_ref().and_then(|b| b.two_stage.as_ref());
    let two_stage_live = match (scan, options.two_stage) {
        (Some(scan), true) => live_catches(resolved, &prior.report, options, scan)?,
        _ => Vec::new(),
    };
    let fnn = prior.fnn.as_ref();
    let sim = fnn.map_or(f64::NAN, |b| b.simulated_max_delay_s);
    Ok(DelaySweepReport {
        scenario: resolved.scenario.name.clone(),
        controller_cmd: options.controller_cmd.clone(),
        controller_name: options.controller_name.clone(),
        mode: if options.lockstep {
            "lockstep".into()
        } else {
            "real-time".into()
        },
        hil_max_delay_s: lo,
        hil_first_unstable_s: hi,
        simulated_max_delay_s: sim,
        analytic_delay_margin_s: prior.report.analytic_delay_margin_s,
        identified_delay_margin_s: fnn
            .filter(|b| b.initial_is_identified)
            .and_then(|b| b.identified_delay_margin_s),
        thesis: (fnn.is_some() && resolved.scenario.swing_up.is_some()).then_some(THESIS_RIG),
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
    budget: &BudgetReport,
    options: &DelaySweepOptions,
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
        let report = live::run_in(resolved, budget, &run)?;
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
            deadline_misses: report.counts.deadline_misses,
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
pub fn print(r: &DelaySweepReport) {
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
    if let Some(cmd) = &r.controller_cmd {
        println!("  controller: {cmd}");
    }
    if r.simulated_max_delay_s.is_finite() {
        println!(
            "  {:<44} {:>10.6} s",
            "simulated maximum delay", r.simulated_max_delay_s
        );
    }
    if let Some(dm) = r.analytic_delay_margin_s {
        let what = match r.controller_cmd {
            Some(_) => "analytic delay margin of [external] gain",
            None => "analytic delay margin",
        };
        println!(
            "  {what:<44} {dm:>10.6} s (− h/2 = {:.6} s)",
            dm - r.sampling_delay_s
        );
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
    if r.indirect_computational_delay_s.is_finite() {
        println!(
            "  {:<44} {:>10.6} s",
            "indirect estimate (simulated − live, Ch. 4)", r.indirect_computational_delay_s
        );
    }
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
    print_beside_the_thesis(r);
}

/// The thesis's rig figures and the whole two-stage experiment live, beside the sweep's.
fn print_beside_the_thesis(r: &DelaySweepReport) {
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
