//! `hil run`: the controller and the plant as two OS processes over iceoryx2, and the report that
//! holds the measured delay against the loop's delay budget.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use controller::node::Wake;
use hil_common::latency::Percentiles;
use hil_common::{exit, link, signals};
use plant_sim::node::{LatencySummary, PlantExit, PlantReport};
use serde::{Deserialize, Serialize};

use crate::margin::{self, Budget};
use crate::plot::{self, Panel};
use crate::simulate::Trajectory;
use crate::swing_up::StageTimeline;
use crate::Bench;

/// How to run.
#[derive(Debug, Clone)]
pub struct RunOptions {
    pub lockstep: bool,
    pub duration_s: Option<f64>,
    pub period_s: Option<f64>,
    pub inject_delay_s: f64,
    pub initial_state: Option<Vec<f64>>,
    pub wake: Wake,
    pub out: PathBuf,
    pub limits: Limits,
    /// Skip plots (sweeps run many times).
    pub plots: bool,
    /// Print the children's messages.
    pub quiet: bool,
    /// Swap the plant live at this time to this scenario or FMU.
    pub swap: Option<(f64, String)>,
    /// Keep the [sensor]'s single measured state but drop its quantization and noise.
    pub ideal_sensor: bool,
}

/// The CI gate's limits.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Limits {
    /// consumed_delay_s / allowed_delay_s must not exceed this.
    pub max_fraction: f64,
    /// Deadline misses allowed (None: any).
    pub max_misses: Option<u64>,
}

impl Default for Limits {
    fn default() -> Self {
        Self {
            max_fraction: 1.0,
            max_misses: None,
        }
    }
}

/// Per-latency percentiles in the report.
#[derive(Debug, Clone, Copy, Serialize, Deserialize)]
pub struct LatencyFigures {
    pub count: u64,
    pub mean: f64,
    pub p50: u64,
    pub p90: u64,
    pub p99: u64,
    pub p999: u64,
    pub p9999: u64,
    pub max: u64,
}

impl From<Percentiles> for LatencyFigures {
    fn from(p: Percentiles) -> Self {
        Self {
            count: p.count,
            mean: p.mean,
            p50: p.p50,
            p90: p.p90,
            p99: p.p99,
            p999: p.p999,
            p9999: p.p9999,
            max: p.max,
        }
    }
}

#[derive(Debug, Clone, Copy, Serialize, Deserialize)]
pub struct LatencyReport {
    pub total: LatencyFigures,
    pub compute: LatencyFigures,
    pub transport: LatencyFigures,
    pub jitter: LatencyFigures,
}

impl From<LatencySummary> for LatencyReport {
    fn from(s: LatencySummary) -> Self {
        Self {
            total: s.total.into(),
            compute: s.compute.into(),
            transport: s.transport.into(),
            jitter: s.jitter.into(),
        }
    }
}

/// The loop's delay budget as the report states it.
#[derive(Debug, Clone, Copy, Serialize, Deserialize)]
pub struct BudgetReport {
    pub analytic_delay_margin_s: Option<f64>,
    pub simulated_max_delay_s: f64,
    /// min(analytic margin, simulated maximum + h/2): the total delay, sampling included, the
    /// loop tolerates.
    pub allowed_delay_s: f64,
    pub crossover_rad_s: Option<f64>,
    pub phase_margin_rad: Option<f64>,
    /// Two-stage scenarios: the whole experiment's scanned maximum (swing-up, catch, hold). The
    /// allowed delay is then capped by it + h/2 too, since that is what such a run does.
    #[serde(default)]
    pub two_stage_max_delay_s: Option<f64>,
}

impl BudgetReport {
    pub fn from_budget(b: &Budget) -> Self {
        let simulated_total = b.simulated_max_delay_s + b.sampling_delay_s;
        let two_stage = b.two_stage.as_ref().map(|c| c.max_delay_s);
        let allowed = b
            .analytic_delay_margin_s
            .map_or(simulated_total, |dm| dm.min(simulated_total));
        Self {
            analytic_delay_margin_s: b.analytic_delay_margin_s,
            simulated_max_delay_s: b.simulated_max_delay_s,
            allowed_delay_s: two_stage.map_or(allowed, |d| allowed.min(d + b.sampling_delay_s)),
            crossover_rad_s: b.crossover_rad_s,
            phase_margin_rad: b.phase_margin_rad,
            two_stage_max_delay_s: two_stage,
        }
    }
}

/// Whether the plant ended where it should.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Outcome {
    pub stabilized: bool,
    pub criterion: String,
    pub final_state: Vec<f64>,
    /// Regulation: max |x_j| over the settle window. Tracking: RMS position error.
    pub measure: Vec<f64>,
}

/// `report.json`.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Report {
    pub scenario: String,
    pub run_id: String,
    pub mode: String,
    pub wake: String,
    pub period_s: f64,
    pub duration_s: f64,
    pub inject_delay_s: f64,
    pub samples: u64,
    pub answered: u64,
    pub deadline_misses: u64,
    /// Misses whose sample the plant itself sent after the deadline (host scheduling).
    #[serde(default)]
    pub misses_published_late: u64,
    pub late_commands: u64,
    pub rejected_commands: u64,
    pub held_by_controller: u64,
    pub plant_exit: PlantExit,
    /// What the plant was (native model or FMU).
    pub plant: String,
    /// The live swap, if any: when, to what, the hand-over time and deadlines it cost.
    pub swap: Option<plant_sim::node::SwapReport>,
    pub controller_exit_code: Option<i32>,
    pub lost_at_s: Option<f64>,
    pub latency_ns: LatencyReport,
    /// Zero-order hold: h/2.
    pub sampling_delay_s: f64,
    /// The sample-to-command latency counted against the budget (its p99.9).
    pub transport_delay_s: f64,
    /// sampling + injected + p99.9 sample-to-command latency.
    pub consumed_delay_s: f64,
    pub budget: BudgetReport,
    pub consumed_fraction: f64,
    /// allowed − consumed.
    pub remaining_margin_s: f64,
    /// The same with the worst latency instead of p99.9.
    pub consumed_fraction_worst: f64,
    pub outcome: Outcome,
    /// Two-stage runs: the instant stage 2 took over, and the whole stage timeline.
    #[serde(default)]
    pub handover_s: Option<f64>,
    #[serde(default)]
    pub stages: Option<StageTimeline>,
    /// Why the run ended early, if the controller or plant said.
    #[serde(default)]
    pub failure: Option<String>,
    pub limits: Limits,
    pub pass: bool,
    pub reasons: Vec<String>,
    pub files: Vec<String>,
}

/// Why a run could not be done or judged.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    #[error("{0}")]
    BadInput(String),
    #[error("{what}: {source}")]
    Io {
        what: String,
        source: std::io::Error,
    },
    #[error(transparent)]
    Budget(#[from] margin::BudgetError),
    #[error("the plant process failed (exit code {code:?}) without a report")]
    PlantFailed { code: Option<i32> },
}

impl RunError {
    pub fn exit_code(&self) -> u8 {
        match self {
            RunError::BadInput(_) => exit::BAD_INPUT,
            RunError::Budget(_) => exit::CHECK_FAILED,
            RunError::Io { .. } | RunError::PlantFailed { .. } => exit::IO,
        }
    }
}

fn io(what: impl Into<String>) -> impl FnOnce(std::io::Error) -> RunError {
    let what = what.into();
    move |source| RunError::Io { what, source }
}

/// The sibling binaries `plant-sim` and `controller` next to the running executable.
pub fn sibling(name: &str) -> Result<PathBuf, RunError> {
    let exe = std::env::current_exe().map_err(io("locate the running executable"))?;
    let dir = exe.parent().map(Path::to_path_buf).unwrap_or_default();
    for candidate in [dir.join(name), dir.join("..").join(name)] {
        if candidate.is_file() {
            return Ok(candidate);
        }
    }
    Err(RunError::BadInput(format!(
        "cannot find the `{name}` binary next to {}: build all binaries (cargo build --release --workspace --bins)",
        exe.display()
    )))
}

/// The budget at the run's period; for a two-stage scenario with the whole experiment's scan.
pub fn budget_for(bench: &Bench, period_s: Option<f64>) -> Result<Budget, RunError> {
    let rebuilt = match period_s {
        Some(p) if (p - bench.scenario.run.period_s).abs() > 1e-15 => {
            let mut scenario = bench.scenario.clone();
            scenario.run.period_s = p;
            Some(Bench {
                scenario,
                ..bench.fork()
            })
        }
        _ => None,
    };
    Ok(margin::budget(rebuilt.as_ref().unwrap_or(bench))?)
}

fn wait_child(child: &mut Child, limit: Duration) -> Option<std::process::ExitStatus> {
    let start = Instant::now();
    loop {
        if let Ok(Some(status)) = child.try_wait() {
            return Some(status);
        }
        if start.elapsed() >= limit {
            return None;
        }
        std::thread::sleep(Duration::from_millis(5));
    }
}

fn interrupt(child: &Child) {
    // SAFETY: plain kill(2) on our own child's pid.
    unsafe {
        libc::kill(child.id() as libc::pid_t, libc::SIGINT);
    }
}

/// Reads a CSV written by the plant (header, numbers).
pub fn read_csv(path: &Path) -> Result<Trajectory, RunError> {
    let text = std::fs::read_to_string(path).map_err(io(format!("read {}", path.display())))?;
    let mut lines = text.lines();
    let columns: Vec<String> = lines
        .next()
        .unwrap_or_default()
        .split(',')
        .map(String::from)
        .collect();
    let mut values = Vec::new();
    for line in lines {
        values.extend(
            line.split(',')
                .map(|v| v.parse::<f64>().unwrap_or(f64::NAN)),
        );
    }
    Ok(Trajectory { columns, values })
}

/// Judges the recorded trajectory: regulation settles, tracking tracks.
pub fn outcome(bench: &Bench, traj: &Trajectory, completed: bool) -> Outcome {
    let names = bench.state_names();
    let t: Vec<f64> = traj.column("t").map(Iterator::collect).unwrap_or_default();
    let end = t.last().copied().unwrap_or(0.0);
    let column =
        |name: &str| -> Vec<f64> { traj.column(name).map(Iterator::collect).unwrap_or_default() };
    let final_state: Vec<f64> = names
        .iter()
        .map(|n| column(n).last().copied().unwrap_or(f64::NAN))
        .collect();
    let s = &bench.scenario;
    match &s.reference {
        None => {
            let scale = bench.state_scale();
            let from = end - s.run.settle_window_s;
            let measure: Vec<f64> = names
                .iter()
                .map(|n| {
                    column(n)
                        .iter()
                        .zip(&t)
                        .filter(|(_, t)| **t >= from)
                        .fold(0.0f64, |m, (v, _)| m.max(v.abs()))
                })
                .collect();
            let settled = measure
                .iter()
                .zip(&scale)
                .all(|(m, sc)| m / sc < s.run.settle_tolerance);
            Outcome {
                stabilized: completed && settled,
                criterion: format!(
                    "regulation: over the last {} s every |x_j| / (largest operating point) < {}",
                    s.run.settle_window_s, s.run.settle_tolerance
                ),
                final_state,
                measure,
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
            let rms = if count > 0 {
                (sum / count as f64).sqrt()
            } else {
                f64::INFINITY
            };
            Outcome {
                stabilized: completed && rms <= r.tolerance,
                criterion: format!(
                    "tracking: RMS position error over [{from}, {to}] s ≤ {}",
                    r.tolerance
                ),
                final_state,
                measure: vec![rms],
            }
        }
    }
}

/// The outcome of a two-stage run: swing-up within its limit, then |θ| held in the band.
pub fn two_stage_outcome(
    timeline: &StageTimeline,
    final_state: Vec<f64>,
    completed: bool,
) -> Outcome {
    Outcome {
        stabilized: completed && timeline.held,
        criterion: format!(
            "two-stage: hand-over (|θ| < {}°) within {} s, then |θ| < {}° over the last {} s",
            timeline.handover_window_deg,
            timeline.stage1_time_limit_s,
            timeline.hold_band_deg,
            crate::swing_up::HOLD_S
        ),
        final_state,
        measure: vec![timeline.hold_max_abs_deg],
    }
}

/// Applies the limits: pass iff the plant completed, the loop stabilized, the consumed fraction
/// is within `max_fraction` and misses within `max_misses`.
pub fn judge(report: &mut Report, limits: Limits) {
    report.limits = limits;
    let mut reasons = Vec::new();
    if report.plant_exit != PlantExit::Completed {
        reasons.push(match &report.failure {
            Some(f) => format!("the run did not complete: {:?}: {f}", report.plant_exit),
            None => format!("the run did not complete: {:?}", report.plant_exit),
        });
    }
    if !report.outcome.stabilized {
        reasons.push(format!(
            "the loop did not meet its outcome ({})",
            report.outcome.criterion
        ));
    }
    if report.consumed_fraction.is_nan() || report.consumed_fraction > limits.max_fraction {
        reasons.push(format!(
            "consumed delay {:.6} s is {:.4} of the allowed {:.6} s, above --max-fraction {}",
            report.consumed_delay_s,
            report.consumed_fraction,
            report.budget.allowed_delay_s,
            limits.max_fraction
        ));
    }
    if let Some(max) = limits.max_misses {
        if report.deadline_misses > max {
            reasons.push(format!(
                "{} deadline misses, above --max-misses {max} ({} of them sent after their own \
                 deadline: the host ran the plant late)",
                report.deadline_misses, report.misses_published_late
            ));
        }
    }
    report.pass = reasons.is_empty();
    report.reasons = reasons;
}

/// Runs the two processes and writes report.json, plots and the plant's recordings to `out`.
pub fn run(bench: &Bench, budget: &Budget, options: &RunOptions) -> Result<Report, RunError> {
    let out = &options.out;
    std::fs::create_dir_all(out).map_err(io(format!("create {}", out.display())))?;
    let config_path = out.join("controller-config.json");
    let text = serde_json::to_string_pretty(&bench.config).expect("config serializes");
    std::fs::write(&config_path, text).map_err(io(format!("write {}", config_path.display())))?;
    let plant_bin = sibling("plant-sim")?;
    let controller_bin = sibling("controller")?;
    link::remove_stale_nodes();
    let run_id = link::new_run_id();
    let scenario_path = out.join("scenario.toml");
    let scenario_arg = if Path::new(&bench.scenario.source).is_file() {
        bench.scenario.source.clone()
    } else {
        let builtin = hil_common::scenario::BUILTINS
            .iter()
            .find(|(n, _)| *n == bench.scenario.name)
            .map(|(_, t)| *t);
        match builtin {
            Some(text) => {
                std::fs::write(&scenario_path, text).map_err(io("write scenario copy"))?;
                scenario_path.display().to_string()
            }
            None => bench.scenario.name.clone(),
        }
    };
    let stderr = || {
        if options.quiet {
            Stdio::null()
        } else {
            Stdio::inherit()
        }
    };
    let mut controller = Command::new(&controller_bin)
        .arg("--config")
        .arg(&config_path)
        .args([
            "--run-id",
            &run_id,
            "--wake",
            if options.wake == Wake::Event {
                "event"
            } else {
                "spin"
            },
        ])
        .arg("--report")
        .arg(out.join("controller.json"))
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(stderr())
        .spawn()
        .map_err(io(format!("start {}", controller_bin.display())))?;
    let mut plant_cmd = Command::new(&plant_bin);
    plant_cmd
        .arg(&scenario_arg)
        .args(["--run-id", &run_id])
        .arg("--out")
        .arg(out);
    if options.lockstep {
        plant_cmd.arg("--lockstep");
    }
    if options.ideal_sensor {
        plant_cmd.arg("--ideal-sensor");
    }
    if options.wake == Wake::Event {
        plant_cmd.arg("--notify");
    }
    if let Some(d) = options.duration_s {
        plant_cmd.arg("--duration").arg(d.to_string());
    }
    if let Some(p) = options.period_s {
        plant_cmd.arg("--period").arg(p.to_string());
    }
    if let Some(x0) = &options.initial_state {
        let joined: Vec<String> = x0.iter().map(f64::to_string).collect();
        plant_cmd.arg(format!("--initial-state={}", joined.join(",")));
    }
    plant_cmd
        .arg("--inject-delay")
        .arg(options.inject_delay_s.to_string());
    if let Some((at, to)) = &options.swap {
        plant_cmd
            .arg("--swap-at")
            .arg(at.to_string())
            .arg("--swap-to")
            .arg(to);
    }
    let mut plant = match plant_cmd
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(stderr())
        .spawn()
    {
        Ok(p) => p,
        Err(e) => {
            let _ = controller.kill();
            let _ = controller.wait();
            return Err(io(format!("start {}", plant_bin.display()))(e));
        }
    };
    // Wait for the plant; pass a stop request on to both children.
    let mut forwarded = false;
    let plant_status = loop {
        if let Ok(Some(status)) = plant.try_wait() {
            break status;
        }
        if signals::stop_requested() && !forwarded {
            interrupt(&plant);
            interrupt(&controller);
            forwarded = true;
        }
        std::thread::sleep(Duration::from_millis(5));
    };
    let controller_status = match wait_child(&mut controller, Duration::from_secs(3)) {
        Some(s) => Some(s),
        None => {
            interrupt(&controller);
            wait_child(&mut controller, Duration::from_secs(2)).or_else(|| {
                let _ = controller.kill();
                controller.wait().ok()
            })
        }
    };
    let plant_json = out.join("plant.json");
    let plant_report: PlantReport = match std::fs::read_to_string(&plant_json) {
        Ok(text) => serde_json::from_str(&text)
            .map_err(|e| RunError::BadInput(format!("{}: {e}", plant_json.display())))?,
        Err(_) if plant_status.code() == Some(i32::from(exit::BAD_INPUT)) => {
            return Err(RunError::BadInput(
                "the plant process rejected its input (see its message above)".into(),
            ))
        }
        Err(_) => {
            return Err(RunError::PlantFailed {
                code: plant_status.code(),
            })
        }
    };
    let traj = read_csv(&out.join("trajectory.csv"))?;
    let completed = plant_report.exit == PlantExit::Completed;
    let mut outcome = outcome(bench, &traj, completed);
    let controller_json = out.join("controller.json");
    // Absent when the controller died; present but unreadable is a defect worth saying.
    let controller_report: Option<controller::node::NodeReport> =
        match std::fs::read_to_string(&controller_json) {
            Ok(text) => {
                Some(serde_json::from_str(&text).map_err(|e| {
                    RunError::BadInput(format!("{}: {e}", controller_json.display()))
                })?)
            }
            Err(_) => None,
        };
    let stages = controller_report
        .as_ref()
        .and_then(|r| r.stages)
        .and_then(|report| crate::swing_up::timeline_of(bench, &traj, &report));
    if let Some(timeline) = &stages {
        outcome = two_stage_outcome(timeline, outcome.final_state, completed);
    }
    let failure = controller_report
        .as_ref()
        .and_then(|r| r.failure.clone())
        .or_else(|| plant_report.failure.clone());
    let period = plant_report.period_s;
    let latency: LatencyReport = plant_report.latency_ns.into();
    let sampling = period / 2.0;
    let transport = latency.total.p999 as f64 * 1e-9;
    let consumed = sampling + plant_report.inject_delay_s + transport;
    let budget_report = BudgetReport::from_budget(budget);
    let allowed = budget_report.allowed_delay_s;
    let worst = sampling + plant_report.inject_delay_s + latency.total.max as f64 * 1e-9;
    let mut report = Report {
        scenario: bench.scenario.name.clone(),
        run_id,
        mode: if plant_report.lockstep {
            "lockstep".into()
        } else {
            "real-time".into()
        },
        wake: if options.wake == Wake::Event {
            "event".into()
        } else {
            "spin".into()
        },
        period_s: period,
        duration_s: plant_report.sim_time_s,
        inject_delay_s: plant_report.inject_delay_s,
        samples: plant_report.samples,
        answered: plant_report.answered,
        deadline_misses: plant_report.deadline_misses,
        misses_published_late: plant_report.misses_published_late,
        late_commands: plant_report.late_commands,
        rejected_commands: plant_report.rejected_commands,
        held_by_controller: plant_report.held_by_controller,
        plant_exit: plant_report.exit,
        plant: plant_report.plant.clone(),
        swap: plant_report.swap.clone(),
        controller_exit_code: controller_status.and_then(|s| s.code()),
        lost_at_s: plant_report.lost_at_s,
        latency_ns: latency,
        sampling_delay_s: sampling,
        transport_delay_s: transport,
        consumed_delay_s: consumed,
        budget: budget_report,
        consumed_fraction: consumed / allowed,
        remaining_margin_s: allowed - consumed,
        consumed_fraction_worst: worst / allowed,
        outcome,
        handover_s: stages.as_ref().and_then(|s| s.handover_s),
        stages,
        failure,
        limits: options.limits,
        pass: false,
        reasons: Vec::new(),
        files: Vec::new(),
    };
    judge(&mut report, options.limits);
    for f in [
        "trajectory.csv",
        "latency_total.hgrm",
        "latency_compute.hgrm",
        "latency_transport.hgrm",
        "latency_jitter.hgrm",
        "plant.json",
        "controller.json",
    ] {
        if out.join(f).is_file() {
            report.files.push(out.join(f).display().to_string());
        }
    }
    if options.plots {
        let names = bench.state_names();
        let mut panels = if report.stages.is_some() {
            crate::swing_up::stage_panels()
        } else {
            Vec::new()
        };
        panels.extend(plot::state_panels(
            &names,
            bench.scenario.reference.is_some(),
        ));
        let traj = match (&report.stages, bench.config.swing_up) {
            (Some(_), Some(sw)) => {
                crate::swing_up::with_stage_columns(&traj, &names[sw.angle], report.handover_s)
            }
            _ => traj,
        };
        panels.push(Panel {
            title: "u applied".into(),
            solid: "u_applied",
            dashed: None,
        });
        let title = format!(
            "{} HIL ({}), injected delay {:.4} s",
            report.scenario, report.mode, report.inject_delay_s
        );
        let mut notes = Vec::new();
        match plot::trajectory(out, "trajectory", &title, &traj, &panels) {
            Ok(files) => report.files.extend(files),
            Err(e) => notes.push(e.to_string()),
        }
        match plot::latency(out, "latency", &report) {
            Ok(files) => report.files.extend(files),
            Err(e) => notes.push(e.to_string()),
        }
        match plot::budget(out, "budget", &report) {
            Ok(files) => report.files.extend(files),
            Err(e) => notes.push(e.to_string()),
        }
        for n in notes {
            eprintln!("warning: {n}");
        }
    }
    let path = out.join("report.json");
    report.files.push(path.display().to_string());
    let text = serde_json::to_string_pretty(&report).expect("report serializes");
    std::fs::write(&path, text + "\n").map_err(io(format!("write {}", path.display())))?;
    Ok(report)
}

/// The human report.
pub fn print(report: &Report) {
    let us = |ns: u64| ns as f64 / 1000.0;
    println!(
        "HIL run {} ({}, wake {}), period {} s, {} samples, injected delay {} s",
        report.scenario,
        report.mode,
        report.wake,
        report.period_s,
        report.samples,
        report.inject_delay_s
    );
    let host_share = if report.misses_published_late > 0 {
        format!(
            " ({} sent after their own deadline: the host ran the plant late)",
            report.misses_published_late
        )
    } else {
        String::new()
    };
    println!(
        "  plant exit: {:?}; deadline misses {}{host_share}, late {}, rejected {}",
        report.plant_exit, report.deadline_misses, report.late_commands, report.rejected_commands
    );
    println!("  plant: {}", report.plant);
    if let Some(s) = &report.swap {
        println!(
            "  swap at t = {:.3} s to {} ({}): hand-over {:.1} µs, {} deadline miss(es) in that period",
            s.at_s, s.to, s.plant, s.handover_us, s.misses_in_swap_period
        );
    }
    println!("  latency (µs)        p50      p90      p99    p99.9   p99.99      max");
    let l = &report.latency_ns;
    for (name, f) in [
        ("total", l.total),
        ("compute", l.compute),
        ("transport", l.transport),
        ("period jitter", l.jitter),
    ] {
        println!(
            "    {name:<14} {:>8.2} {:>8.2} {:>8.2} {:>8.2} {:>8.2} {:>8.2}",
            us(f.p50),
            us(f.p90),
            us(f.p99),
            us(f.p999),
            us(f.p9999),
            us(f.max)
        );
    }
    let b = &report.budget;
    println!("  delay budget");
    println!(
        "    analytic delay margin        {:>10.6} s",
        b.analytic_delay_margin_s.unwrap_or(f64::INFINITY)
    );
    println!(
        "    simulated maximum delay      {:>10.6} s (+ h/2 = {:.6} s)",
        b.simulated_max_delay_s,
        b.simulated_max_delay_s + report.sampling_delay_s
    );
    if let Some(d) = b.two_stage_max_delay_s {
        println!(
            "    whole two-stage experiment   {:>10.6} s (+ h/2 = {:.6} s; swing-up, catch, hold)",
            d,
            d + report.sampling_delay_s
        );
    }
    println!(
        "    allowed                      {:>10.6} s",
        b.allowed_delay_s
    );
    println!("  consumed");
    println!(
        "    sampling (ZOH, h/2)          {:>10.6} s",
        report.sampling_delay_s
    );
    println!(
        "    injected                     {:>10.6} s",
        report.inject_delay_s
    );
    println!(
        "    sample→command (p99.9)       {:>10.6} s",
        report.transport_delay_s
    );
    println!(
        "    total                        {:>10.6} s = {:.2}% of the budget (worst sample {:.2}%), {:.6} s left",
        report.consumed_delay_s,
        100.0 * report.consumed_fraction,
        100.0 * report.consumed_fraction_worst,
        report.remaining_margin_s
    );
    if let Some(s) = &report.stages {
        crate::swing_up::print_timeline(s);
    }
    println!(
        "  outcome: {} ({}; measure {:?})",
        if report.outcome.stabilized {
            "stabilized"
        } else {
            "NOT stabilized"
        },
        report.outcome.criterion,
        report.outcome.measure
    );
    if report.pass {
        println!("  PASS");
    } else {
        for r in &report.reasons {
            println!("  FAIL: {r}");
        }
    }
    if let Some(dir) = report.files.last().and_then(|f| Path::new(f).parent()) {
        println!("  recordings in {}", dir.display());
    }
}
