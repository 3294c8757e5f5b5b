//! `report.json` and its verdict: the report's types, the outcome judged from the trajectory,
//! and the verdict re-derived from the raw figures ([`derive()`], [`check_consistency`], [`judge`])
//! that both `hil run` and `hil check` apply; and the human report ([`print()`]).

use plant_sim::node::{LatencySummary, PlantExit};
use serde::{Deserialize, Serialize};

use crate::budget::Budget;
use crate::recorded;
use crate::simulate::Trajectory;
use crate::timeline::StageTimeline;
use crate::ResolvedScenario;

mod derive;
mod gates;
mod human;

pub use derive::{check_consistency, counted_delay_s, derive, Derived};
pub use gates::{gates, Gate};

/// The CI gate's limits.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Limits {
    /// consumed_delay_s / allowed_delay_s must not exceed this.
    #[serde(with = "hil_common::float")]
    pub max_fraction: f64,
    /// Deadline misses allowed (None: any).
    pub max_misses: Option<u64>,
    /// Rejected (non-finite) commands allowed (default 0).
    #[serde(default)]
    pub max_rejected: u64,
    /// The longest stretch without a fresh command allowed, s (None: the budget's allowed
    /// delay).
    #[serde(default, with = "hil_common::float")]
    pub max_open_loop_s: Option<f64>,
}

impl Default for Limits {
    fn default() -> Self {
        Self {
            max_fraction: 1.0,
            max_misses: None,
            max_rejected: 0,
            max_open_loop_s: None,
        }
    }
}

impl Limits {
    /// The limits looser than their defaults, in words (the report lists them).
    pub fn loosened(&self) -> Vec<String> {
        let d = Self::default();
        let mut said = Vec::new();
        if self.max_fraction > d.max_fraction {
            said.push(format!(
                "--max-fraction {} (default {})",
                self.max_fraction, d.max_fraction
            ));
        }
        if self.max_rejected > d.max_rejected {
            said.push(format!("--max-rejected {} (default 0)", self.max_rejected));
        }
        if let Some(s) = self.max_open_loop_s {
            said.push(format!(
                "--max-open-loop {s} s (default: the allowed delay)"
            ));
        }
        said
    }
}

/// Which controller a run started: the verdict asks each for what it can give.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ControllerStarted {
    /// The project's controller: it must exit 0 and write its controller.json.
    #[default]
    BuiltIn,
    /// A `--controller-cmd` process: it must exit 0.
    Foreign,
    /// Started by hand elsewhere (`--controller remote`): nothing of it is seen on this host.
    Remote,
}

/// The histograms' upper bound, ns: an infinite delay saturates there.
pub const DELAY_BOUND_NS: u64 = 60_000_000_000;

/// A recorded delay in seconds: infinite at the histograms' bound.
fn delay_s(ns: u64) -> f64 {
    match ns >= DELAY_BOUND_NS {
        true => f64::INFINITY,
        false => ns as f64 * 1e-9,
    }
}

/// The loop's delay budget as the report states it.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct BudgetReport {
    #[serde(with = "hil_common::float")]
    /// The design loop's analytic delay margin, s.
    pub analytic_delay_margin_s: Option<f64>,
    #[serde(with = "hil_common::float")]
    /// The adaptive loop's simulated maximum delay, s.
    pub simulated_max_delay_s: f64,
    /// min(analytic margin, simulated maximum + h/2): the total delay, sampling included, the
    /// loop tolerates.
    #[serde(with = "hil_common::float")]
    pub allowed_delay_s: f64,
    #[serde(with = "hil_common::float")]
    /// Gain-crossover frequency, rad/s.
    pub crossover_rad_s: Option<f64>,
    #[serde(with = "hil_common::float")]
    /// Phase margin, rad.
    pub phase_margin_rad: Option<f64>,
    /// Two-stage scenarios: the whole experiment's scanned maximum (swing-up, catch, hold). The
    /// allowed delay is then capped by it + h/2 too, since that is what such a run does.
    #[serde(default, with = "hil_common::float")]
    pub two_stage_max_delay_s: Option<f64>,
    /// Where the allowed delay comes from.
    #[serde(default)]
    pub source: BudgetSource,
    /// `stated`: the delay the user gave (`--allowed-delay`), s.
    #[serde(default, with = "hil_common::float")]
    pub stated_delay_s: Option<f64>,
    /// `sweep-delay`: the lock-step live maximum delay of the budget file, s.
    #[serde(default, with = "hil_common::float")]
    pub swept_max_delay_s: Option<f64>,
    /// `sweep-delay`: the budget file (`hil run --budget FILE`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub budget_file: Option<String>,
}

/// Where a run's allowed delay comes from (docs/report.md).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum BudgetSource {
    /// The built-in FNN controller: its design loop's analytic margin and the adaptive loop's
    /// simulated maximum delay (`hil margin`).
    #[default]
    FnnDesign,
    /// A foreign controller with a stated linear gain (`[external] gain`): the analytic delay
    /// margin of u = −K x on the scenario's linearized plant.
    ExternalGain,
    /// A foreign controller: the delay the user stated (`--allowed-delay`).
    Stated,
    /// The lock-step live maximum delay of `hil sweep-delay`'s budget file (`--budget FILE`),
    /// plus h/2.
    SweepDelay,
}

impl BudgetReport {
    /// The allowed delay `delay_s` the user stated.
    pub fn stated(delay_s: f64) -> Self {
        Self {
            source: BudgetSource::Stated,
            stated_delay_s: Some(delay_s),
            allowed_delay_s: delay_s,
            ..Self::unknown()
        }
    }

    /// The budget of a `hil sweep-delay --lockstep` budget file, read from `path`.
    pub fn swept(file: &crate::budget_file::BudgetFile, path: &std::path::Path) -> Self {
        Self {
            source: BudgetSource::SweepDelay,
            swept_max_delay_s: Some(file.swept_max_delay_s),
            analytic_delay_margin_s: file.analytic_delay_margin_s,
            budget_file: Some(path.display().to_string()),
            allowed_delay_s: file.allowed_delay(),
            ..Self::unknown()
        }
    }

    /// The analytic margin of a foreign controller's stated gain.
    pub fn external_gain(margin: &fnn::DelayMargin) -> Self {
        let critical = margin.critical;
        Self {
            source: BudgetSource::ExternalGain,
            analytic_delay_margin_s: margin.delay_margin_s(),
            crossover_rad_s: critical.map(|c| c.omega_rad_s),
            phase_margin_rad: critical.map(|c| c.phase_margin_rad),
            allowed_delay_s: margin.delay_margin_s().unwrap_or(f64::NAN),
            ..Self::unknown()
        }
    }

    /// The budget `hil margin` established.
    pub fn from_budget(b: &Budget) -> Self {
        let mut report = Self {
            analytic_delay_margin_s: b.analytic_delay_margin_s,
            simulated_max_delay_s: b.simulated_max_delay_s,
            allowed_delay_s: f64::NAN,
            crossover_rad_s: b.crossover_rad_s,
            phase_margin_rad: b.phase_margin_rad,
            two_stage_max_delay_s: b.two_stage.as_ref().map(|c| c.max_delay_s),
            source: BudgetSource::FnnDesign,
            stated_delay_s: None,
            swept_max_delay_s: None,
            budget_file: None,
        };
        report.allowed_delay_s = report.allowed(b.sampling_delay_s);
        report
    }

    /// No budget (the run was interrupted before it was computed): every figure NaN.
    pub fn unknown() -> Self {
        Self {
            analytic_delay_margin_s: None,
            simulated_max_delay_s: f64::NAN,
            allowed_delay_s: f64::NAN,
            crossover_rad_s: None,
            phase_margin_rad: None,
            two_stage_max_delay_s: None,
            source: BudgetSource::FnnDesign,
            stated_delay_s: None,
            swept_max_delay_s: None,
            budget_file: None,
        }
    }

    /// The allowed delay from the raw figures: for the FNN, min(analytic margin, simulated
    /// maximum + h/2, two-stage maximum + h/2); for a stated gain its analytic margin; else the
    /// stated delay.
    pub fn allowed(&self, sampling_delay_s: f64) -> f64 {
        match self.source {
            BudgetSource::FnnDesign => {}
            BudgetSource::ExternalGain => return self.analytic_delay_margin_s.unwrap_or(f64::NAN),
            BudgetSource::Stated => return self.stated_delay_s.unwrap_or(f64::NAN),
            BudgetSource::SweepDelay => {
                return self.swept_max_delay_s.unwrap_or(f64::NAN) + sampling_delay_s
            }
        }
        let simulated = self.simulated_max_delay_s + sampling_delay_s;
        let allowed = self
            .analytic_delay_margin_s
            .map_or(simulated, |dm| dm.min(simulated));
        self.two_stage_max_delay_s
            .map_or(allowed, |d| allowed.min(d + sampling_delay_s))
    }
}

/// Which criterion an outcome is judged by.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum OutcomeKind {
    /// Every max |x_j| over the settle window divided by `scale[j]` is below `tolerance`.
    Regulation,
    /// The RMS position error (`measure[0]`) is at most `tolerance`.
    Tracking,
    /// Hand-over in time, then max |θ| over the hold window (`measure[0]`, degrees) below
    /// `tolerance`.
    TwoStage,
}

/// Whether the plant ended where it should.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Outcome {
    /// The criterion held.
    pub stabilized: bool,
    /// Regulation, tracking or two-stage.
    pub kind: OutcomeKind,
    /// The criterion, in words.
    pub criterion: String,
    #[serde(with = "hil_common::float")]
    /// The state at the last row.
    pub final_state: Vec<f64>,
    /// Regulation: max |x_j| over the settle window (NaN when the window holds no row or a
    /// state went NaN). Tracking: RMS position error. Two-stage: max |θ| in the hold window.
    #[serde(with = "hil_common::float")]
    pub measure: Vec<f64>,
    /// Regulation: each state's largest operating point (the measure's unit).
    #[serde(with = "hil_common::float")]
    pub scale: Vec<f64>,
    #[serde(with = "hil_common::float")]
    /// The bound the measure is held to.
    pub tolerance: f64,
}

impl Outcome {
    /// The criterion applied to `measure`, for a run that completed.
    pub fn holds(&self, completed: bool, stages: Option<&StageTimeline>) -> bool {
        let tol = self.tolerance;
        let met = match self.kind {
            OutcomeKind::Regulation => {
                self.measure.len() == self.scale.len()
                    && !self.measure.is_empty()
                    && self
                        .measure
                        .iter()
                        .zip(&self.scale)
                        .all(|(m, s)| m / s < tol)
            }
            OutcomeKind::Tracking => self.measure.first().is_some_and(|m| *m <= tol),
            OutcomeKind::TwoStage => stages.is_some_and(|s| {
                let in_time = s.handover_s.is_some_and(|h| h <= s.stage1_time_limit_s);
                let balanced = s.stage == fnn::swing_up::Stage::Balance;
                in_time && balanced && self.measure.first().is_some_and(|m| *m < tol)
            }),
        };
        completed && met
    }
}

/// What the plant and controller processes asked for against the host and got.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct RealtimeReport {
    /// The plant's (from plant.json).
    pub plant: hil_common::realtime::Applied,
    /// The controller's (from controller.json; absent for a foreign or lost controller).
    pub controller: Option<hil_common::realtime::Applied>,
}

/// The misses that are the host's, from the run's own timing: every deadline miss but those the
/// controller's own compute made late. None outside real time.
pub fn host_late_expected(mode: &str, misses: u64, by_compute: u64) -> Option<f64> {
    (mode == REAL_TIME).then(|| misses.saturating_sub(by_compute) as f64)
}

/// The host's share of a run that ended as `exit`: none when the controller died or stopped
/// answering, since the samples it never answered are misses no compute time was reported for
/// (they are the controller's, not the host's); else [`host_late_expected`].
pub fn host_share_of(mode: &str, exit: PlantExit, misses: u64, by_compute: u64) -> Option<f64> {
    match exit {
        PlantExit::ControllerLost | PlantExit::ControllerUnresponsive => None,
        _ => host_late_expected(mode, misses, by_compute),
    }
}

/// A forecast of misses from the host baselines: the expected count and its 95 % interval.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Forecast {
    /// Late periods of the baselines, pooled.
    pub late: u64,
    /// Periods the baselines measured.
    pub periods: u64,
    /// late / periods × samples.
    #[serde(with = "hil_common::float")]
    pub expected: f64,
    /// The exact (Garwood) 95 % Poisson interval of `late`, scaled the same way.
    #[serde(with = "hil_common::float")]
    pub low: f64,
    /// Its upper end.
    #[serde(with = "hil_common::float")]
    pub high: f64,
}

/// Misses the host alone would make over `samples`, forecast from the baseline before the run
/// pooled with the one after it: late periods over periods, scaled, with the interval a count
/// of so few late periods allows (docs/timing.md, "Whose miss").
pub fn host_late_forecast(
    before: Option<&crate::host_check::HostBaseline>,
    after: Option<&crate::host_check::HostBaseline>,
    samples: u64,
) -> Option<Forecast> {
    let late_of =
        |b: &crate::host_check::HostBaseline| (b.late_fraction * b.wakeups as f64).round() as u64;
    let b = before?;
    let (late, periods) = after.map_or((late_of(b), b.wakeups), |a| {
        (late_of(b) + late_of(a), b.wakeups + a.wakeups)
    });
    let scale = samples as f64 / periods.max(1) as f64;
    let (low, high) = crate::poisson::interval95(late);
    Some(Forecast {
        late,
        periods,
        expected: late as f64 * scale,
        low: low * scale,
        high: high * scale,
    })
}

/// The version of the report's rules this build writes (docs/report.md). 1: a run whose
/// controller was lost has no host share. Reports before it carry none (0).
pub const REPORT_VERSION: u32 = 1;

/// `report.json`.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Report {
    /// The rules it was written by ([`REPORT_VERSION`]; 0 in older reports).
    #[serde(default)]
    pub report_version: u32,
    /// The scenario.
    pub scenario: String,
    /// The run id every file carries.
    pub run_id: String,
    /// "lockstep" or "real-time".
    pub mode: String,
    /// The controller's wake-up mode.
    pub wake: String,
    #[serde(with = "hil_common::float")]
    /// Sample period h, s.
    pub period_s: f64,
    #[serde(with = "hil_common::float")]
    /// Run length, s.
    pub duration_s: f64,
    #[serde(with = "hil_common::float")]
    /// Delay injected on every command, s.
    pub inject_delay_s: f64,
    /// What became of every sample, from plant.json (flattened: `samples`, `answered`,
    /// `deadline_misses`... stay top-level fields).
    #[serde(flatten)]
    pub counts: plant_sim::node::SampleCounts,
    /// How the plant's run ended.
    pub plant_exit: PlantExit,
    /// What the plant was (native model or FMU).
    pub plant: String,
    /// The live swap, if any: when, to what, the hand-over time and deadlines it cost.
    pub swap: Option<plant_sim::node::SwapReport>,
    /// The controller process's exit code.
    pub controller_exit_code: Option<i32>,
    /// How the controller process ended: on its own, or stopped or killed by `hil` after the
    /// plant ended (docs/report.md); None in reports of older versions.
    #[serde(default)]
    pub controller_end: Option<String>,
    /// Which controller the run started.
    #[serde(default)]
    pub controller_started: ControllerStarted,
    /// The built-in controller wrote its controller.json for this run.
    #[serde(default)]
    pub controller_json: bool,
    /// The plant process's exit code (None: killed by a signal, or never started).
    #[serde(default)]
    pub plant_exit_code: Option<i32>,
    #[serde(with = "hil_common::float")]
    /// When the controller was lost, s.
    pub lost_at_s: Option<f64>,
    /// The four delays' percentiles, ns.
    pub latency_ns: LatencySummary,
    /// Zero-order hold: h/2.
    #[serde(with = "hil_common::float")]
    pub sampling_delay_s: f64,
    /// The delay counted against the budget beyond sampling and injection ([`counted_delay_s`]):
    /// in real time the p99.9 of every sample's delay (`latency_ns.applied`: its latency, or the
    /// age of the command applied in its place); in lock-step the controller's compute p99.9
    /// plus the link's transport p50 (docs/concepts.md).
    #[serde(with = "hil_common::float")]
    pub transport_delay_s: f64,
    /// The p99.9 of the answers that arrived (`latency_ns.total`), a second figure: what the
    /// link and controller took when they answered at all.
    #[serde(default, with = "hil_common::float")]
    pub answer_latency_p999_s: f64,
    /// sampling + injected + p99.9 of every sample's delay.
    #[serde(with = "hil_common::float")]
    pub consumed_delay_s: f64,
    /// The delay budget.
    pub budget: BudgetReport,
    #[serde(with = "hil_common::float")]
    /// consumed / allowed.
    pub consumed_fraction: f64,
    /// allowed − consumed.
    #[serde(with = "hil_common::float")]
    pub remaining_margin_s: f64,
    /// The same with the worst latency instead of p99.9.
    #[serde(with = "hil_common::float")]
    pub consumed_fraction_worst: f64,
    /// Whether the plant ended where it should.
    pub outcome: Outcome,
    /// Two-stage runs: the instant stage 2 took over, and the whole stage timeline.
    #[serde(default, with = "hil_common::float")]
    pub handover_s: Option<f64>,
    #[serde(default)]
    /// The stage timeline.
    pub stages: Option<StageTimeline>,
    /// Why the run ended early, if the controller or plant said.
    #[serde(default)]
    pub failure: Option<String>,
    /// Rows the plant's writer lost to a full ring (0 in a sound run).
    #[serde(default)]
    pub rows_dropped: u64,
    /// The link that ran (iceoryx2, or zenoh with its endpoints), from plant.json.
    #[serde(default)]
    pub transport: plant_sim::node::TransportReport,
    /// A zenoh link across hosts without authentication: said in the report.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub transport_warning: Option<String>,
    /// Network faults injected and what they did, from plant.json.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub link_faults: Option<plant_sim::link_faults::FaultCounts>,
    /// A Model Exchange FMU plant's events (absent for other plants), from plant.json.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fmu_events: Option<plant_sim::fmu_import::EventLog>,
    /// The SCHED_FIFO priority asked for both processes (`--rt-priority`).
    #[serde(default)]
    pub rt_priority: Option<u8>,
    /// The machine the run was measured on: CPU model, online CPUs, AVX-512
    /// (`hil_common::realtime::cpu_model`).
    #[serde(default)]
    pub machine: String,
    /// What each process asked for against the host and got (`--cpus`, `--lock-memory`,
    /// `--rt-priority`).
    #[serde(default)]
    pub realtime: RealtimeReport,
    /// The host's own wake-up latency, measured just before a real-time run
    /// (`host_baseline.json`; absent for lock-step runs and `--host-baseline 0`).
    #[serde(default)]
    pub host_baseline: Option<crate::host_check::HostBaseline>,
    /// The same measurement just after the processes ended (`host_baseline_after.json`; absent
    /// when the run was stopped, and in reports of earlier versions).
    #[serde(default)]
    pub host_baseline_after: Option<crate::host_check::HostBaseline>,
    /// The deadline misses that are the host's, from this run's own timing (real time only):
    /// every miss but those the controller's own compute made late, `deadline_misses −
    /// misses_by_compute` ([`host_late_expected`]). Reports of earlier versions held the
    /// baseline's forecast here; theirs is checked as such.
    #[serde(default, with = "hil_common::float")]
    pub host_late_expected: Option<f64>,
    /// What the host baselines forecast for the run's samples, with its 95 % interval
    /// ([`host_late_forecast`]; absent without a baseline).
    #[serde(default)]
    pub host_late_forecast: Option<Forecast>,
    /// The gate's limits.
    pub limits: Limits,
    /// The limits looser than their defaults, in words.
    #[serde(default)]
    pub limits_loosened: Vec<String>,
    /// The verdict.
    pub pass: bool,
    /// Why it failed, one line each.
    pub reasons: Vec<String>,
    /// The files the report was built from.
    pub files: Vec<String>,
}

/// Judges the recorded trajectory: regulation settles, tracking tracks. A window without rows,
/// or a state that went NaN, gives a NaN measure, which never holds.
pub fn outcome(resolved: &ResolvedScenario, traj: &Trajectory, completed: bool) -> Outcome {
    let names = resolved.state_names();
    let t: Vec<f64> = traj.column("t").map(Iterator::collect).unwrap_or_default();
    let end = t.last().copied().unwrap_or(0.0);
    let column =
        |name: &str| -> Vec<f64> { traj.column(name).map(Iterator::collect).unwrap_or_default() };
    let final_state: Vec<f64> = names
        .iter()
        .map(|n| column(n).last().copied().unwrap_or(f64::NAN))
        .collect();
    let s = &resolved.scenario;
    let mut outcome = match &s.reference {
        None => {
            let from = end - s.run.settle_window_s;
            let in_window = t.iter().filter(|t| **t >= from).count();
            let measure: Vec<f64> = names
                .iter()
                .map(|n| {
                    let values = column(n);
                    let windowed = values.iter().zip(&t).filter(|(_, t)| **t >= from);
                    match in_window {
                        0 => f64::NAN,
                        _ => recorded::max_abs(windowed.map(|(v, _)| *v)),
                    }
                })
                .collect();
            Outcome {
                stabilized: false,
                kind: OutcomeKind::Regulation,
                criterion: format!(
                    "regulation: over the last {} s every |x_j| / (largest operating point) < {}",
                    s.run.settle_window_s, s.run.settle_tolerance
                ),
                final_state,
                measure,
                scale: resolved.state_scale(),
                tolerance: s.run.settle_tolerance,
            }
        }
        Some(r) => {
            let name = &names[r.position_state];
            let pos = column(name);
            let reference = column(&format!("{name}_ref"));
            let [from, to] = r.error_window_s.unwrap_or([0.0, end]);
            let (sum, count) = pos
                .iter()
                .zip(&reference)
                .zip(&t)
                .filter(|(_, t)| **t >= from && **t <= to)
                .fold((0.0, 0usize), |(a, c), ((p, q), _)| {
                    (a + (p - q).powi(2), c + 1)
                });
            let rms = match count {
                0 => f64::NAN,
                _ => (sum / count as f64).sqrt(),
            };
            Outcome {
                stabilized: false,
                kind: OutcomeKind::Tracking,
                criterion: format!(
                    "tracking: RMS position error over [{from}, {to}] s ≤ {}",
                    r.tolerance
                ),
                final_state,
                measure: vec![rms],
                scale: Vec::new(),
                tolerance: r.tolerance,
            }
        }
    };
    outcome.stabilized = outcome.holds(completed, None);
    outcome
}

/// The run's outcome as `hil run` judges it: [`outcome`], or for a staged controller the
/// whole two-stage experiment ([`two_stage_outcome`]).
pub fn judged_outcome(
    resolved: &ResolvedScenario,
    traj: &Trajectory,
    completed: bool,
    stages: Option<&fnn::swing_up::StageReport>,
) -> (Outcome, Option<StageTimeline>) {
    let judged = outcome(resolved, traj, completed);
    let timeline = stages.and_then(|r| crate::timeline::timeline_of(resolved, traj, r));
    match &timeline {
        Some(t) => (
            two_stage_outcome(t, judged.final_state, completed),
            timeline,
        ),
        None => (judged, None),
    }
}

/// The outcome of a two-stage run: swing-up within its limit, then |θ| held in the band.
pub fn two_stage_outcome(
    timeline: &StageTimeline,
    final_state: Vec<f64>,
    completed: bool,
) -> Outcome {
    let mut outcome = Outcome {
        stabilized: false,
        kind: OutcomeKind::TwoStage,
        criterion: format!(
            "two-stage: hand-over (|θ| < {}°) within {} s, then |θ| < {}° over the last {} s",
            timeline.handover_window_deg,
            timeline.stage1_time_limit_s,
            timeline.hold_band_deg,
            crate::timeline::HOLD_S
        ),
        final_state,
        measure: vec![timeline.hold_max_abs_deg],
        scale: Vec::new(),
        tolerance: timeline.hold_band_deg,
    };
    outcome.stabilized = outcome.holds(completed, Some(timeline));
    outcome
}

/// `Report::mode` of a real-time run.
pub const REAL_TIME: &str = "real-time";
/// `Report::mode` of a lock-step run.
pub const LOCKSTEP: &str = "lockstep";
/// `Report::mode` of a replayed run (`hil replay`): lock-step under a recorded run's timing,
/// judged as the real-time run it replays.
pub const REPLAY: &str = "replay";

/// `Report::mode` for a plant report's flags.
pub fn mode(lockstep: bool, replayed: bool) -> &'static str {
    match (lockstep, replayed) {
        (true, true) => REPLAY,
        (true, false) => LOCKSTEP,
        (false, _) => REAL_TIME,
    }
}

/// Applies the limits to the re-derived figures: pass iff the plant completed, the loop met its
/// outcome, the consumed fraction is within `max_fraction` and misses within `max_misses`.
pub fn judge(report: &mut Report, limits: Limits) {
    let d = derive(report);
    report.sampling_delay_s = d.sampling_delay_s;
    report.transport_delay_s = d.transport_delay_s;
    report.answer_latency_p999_s = d.answer_latency_p999_s;
    report.consumed_delay_s = d.consumed_delay_s;
    report.budget.allowed_delay_s = d.allowed_delay_s;
    report.consumed_fraction = d.consumed_fraction;
    report.consumed_fraction_worst = d.consumed_fraction_worst;
    report.remaining_margin_s = d.remaining_margin_s;
    report.outcome.stabilized = d.stabilized;
    report.limits = limits;
    report.limits_loosened = limits.loosened();
    let gates = gates(report, &d, limits);
    report.reasons = gates.into_iter().flat_map(|g| g.failures).collect();
    report.pass = report.reasons.is_empty();
}

/// The human report, on stdout (the text is [`Report`]'s `Display`, in `human`).
pub fn print(report: &Report) {
    print!("{report}");
}
