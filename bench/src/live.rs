//! `hil run`: the controller and the plant as two OS processes over iceoryx2, and the report that
//! holds the measured delay against the loop's delay budget.
//!
//! A run owns its folder ([`RunDir`]): every file in it carries the run id, and the report is
//! built only from the files this run wrote. A plant that dies still gets a report, from the rows
//! that reached disk; a verdict is re-derived from the raw figures ([`derive()`]), also by
//! `hil check`.

use crate::replay_record::RecordedController;
use std::os::unix::process::CommandExt;

use std::path::{Path, PathBuf};

use std::process::{Child, Command, ExitStatus, Stdio};

use std::time::{Duration, Instant};

mod credentials;

mod assemble;
mod collect;
pub mod identity;
mod options;
mod processes;

use assemble::{assemble, finish};
use collect::*;
pub use collect::{last_words, ROWS_IN_MEMORY};
pub use options::{RunError, RunOptions};
use processes::*;

use controller::node::Wake;

use controller::run_config::{ControllerRunConfig, ProcessConfig};

use hil_common::files::{self, RunDir};

use hil_common::{exit, link, signals};

use plant_sim::config::{PlantRunConfig, SwapConfig};

use plant_sim::node::{PlantExit, PlantReport};

use crate::budget::{self, Budget};

use crate::recorded::{self, Recorded, RecordedError};

use crate::simulate::Trajectory;

use crate::ResolvedScenario;

pub use crate::report::{
    check_consistency, derive, judge, judged_outcome, outcome, print, two_stage_outcome,
    BudgetReport, Derived, Limits, Outcome, OutcomeKind, Report,
};

/// Default of [`RunOptions::host_baseline_s`], s.
pub const DEFAULT_HOST_BASELINE_S: f64 = 1.0;

/// How long the plant waits for a controller started by hand (`--controller remote`), s.
pub const REMOTE_STARTUP_S: f64 = 300.0;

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
pub fn budget_for(resolved: &ResolvedScenario, period_s: Option<f64>) -> Result<Budget, RunError> {
    let rebuilt = match period_s {
        Some(p) if (p - resolved.scenario.run.period_s).abs() > 1e-15 => {
            let mut scenario = resolved.scenario.clone();
            scenario.run.period_s = p;
            Some(ResolvedScenario {
                scenario,
                ..resolved.fork()
            })
        }
        _ => None,
    };
    Ok(budget::establish(rebuilt.as_ref().unwrap_or(resolved))?)
}

/// A run's id and the folder it owns for its whole life.
#[derive(Debug)]
pub struct Claimed {
    /// The run id both processes share.
    pub run_id: String,
    /// The folder, locked for the run's life.
    pub dir: RunDir,
}

/// Takes `options.out` for a new run: refused if another run holds it, or if it is not empty
/// unless `options.overwrite`.
pub fn claim(options: &RunOptions) -> Result<Claimed, RunError> {
    let run_id = link::new_run_id();
    let dir = RunDir::claim(&options.out, &run_id, options.overwrite)?;
    Ok(Claimed { run_id, dir })
}

/// Checks the run's timing against the scenario and the documented ranges (exit 2).
pub fn validate(resolved: &ResolvedScenario, options: &RunOptions) -> Result<(), RunError> {
    let s = &resolved.scenario;
    let duration = options.duration_s.unwrap_or(s.run.duration_s);
    let timing = hil_common::bounds::TimingInputs {
        period_s: options.period_s.unwrap_or(s.run.period_s),
        duration_s: duration,
        inject_delay_s: options.inject_delay_s,
        swap_at_s: options.swap.as_ref().map(|(at, _)| *at),
    };
    let bad = |e: hil_common::bounds::BoundsError| RunError::BadInput(e.to_string());
    timing
        .check(&hil_common::bounds::TimingFlags::CLI)
        .map_err(bad)?;
    hil_common::bounds::within(
        "--max-fraction",
        options.limits.max_fraction,
        f64::MIN_POSITIVE,
        f64::MAX,
    )
    .map_err(bad)?;
    check_host_options(options)?;
    identity::check(options)?;
    let too_short = |key: &str, needs: f64| {
        RunError::BadInput(format!(
            "--duration {duration} s is shorter than {key} ({needs} s) of {}: the outcome would \
             be judged on an empty window",
            s.name
        ))
    };
    if s.reference.is_none() && s.run.settle_window_s > duration {
        return Err(too_short("run.settle_window_s", s.run.settle_window_s));
    }
    if let Some([_, to]) = s.reference.as_ref().and_then(|r| r.error_window_s) {
        if to > duration {
            return Err(too_short("the end of reference.error_window_s", to));
        }
    }
    // The swap target opened as the plant will open it, before any budget or process: it must
    // take the state and the commands.
    if let Some((at_s, to)) = &options.swap {
        let swap = plant_sim::config::SwapConfig {
            at_s: *at_s,
            to: to.clone(),
        };
        plant_sim::process::swap_target(s, &swap).map_err(RunError::BadInput)?;
    }
    Ok(())
}

/// `--cpus` names online CPUs, `--host-baseline` is in [0, 60] s.
fn check_host_options(options: &RunOptions) -> Result<(), RunError> {
    let online = std::thread::available_parallelism().map_or(1, |n| n.get());
    if let Some(cpu) = options.cpus.iter().flatten().find(|&&c| c >= online) {
        return Err(RunError::BadInput(format!(
            "--cpus: CPU {cpu} is not online (0 to {})",
            online - 1
        )));
    }
    let b = options.host_baseline_s;
    if !(0.0..=crate::host_check::MAX_BASELINE_S).contains(&b) {
        return Err(RunError::BadInput(format!(
            "--host-baseline: expected 0 to {} s, got {}",
            crate::host_check::MAX_BASELINE_S,
            hil_common::bounds::num(b)
        )));
    }
    Ok(())
}

/// Reads a CSV written by the plant (optional tag line, header, numbers).
pub fn read_csv(path: &Path) -> Result<Trajectory, RunError> {
    Ok(recorded::read_csv(path)?.trajectory)
}

/// The children's command lines.
struct Children {
    controller: Command,
    plant: Command,
    /// The controller is the user's command.
    foreign: bool,
    /// The controller leads its own process group (a command line run through `sh -c`).
    group: bool,
}

/// The delay budget of a foreign controller: the stated delay, else the analytic margin of the
/// scenario's `[external] gain`; refused without either.
pub fn foreign_budget(
    resolved: &ResolvedScenario,
    allowed_delay_s: Option<f64>,
) -> Result<BudgetReport, RunError> {
    if let Some(d) = allowed_delay_s {
        hil_common::bounds::positive_up_to("--allowed-delay", d, hil_common::bounds::DELAY_MAX_S)
            .map_err(|e| RunError::BadInput(e.to_string()))?;
        return Ok(BudgetReport::stated(d));
    }
    let Some(external) = &resolved.scenario.external else {
        return Err(RunError::BadInput(
            "a controller from --controller-cmd needs a delay budget the bench can trust: an \
             [external] gain = [...] in the scenario (its analytic delay margin), --budget FILE \
             (from hil sweep-delay --lockstep --controller-cmd ...), or --allowed-delay S"
                .into(),
        ));
    };
    let design = budget::design_loop(resolved)?;
    let n = resolved.states();
    let margin = fnn::delay_margin(
        &nalgebra::DMatrix::from_row_slice(n, n, &design.a),
        &nalgebra::DVector::from_column_slice(&design.b),
        &nalgebra::DVector::from_column_slice(&external.gain),
    )
    .map_err(budget::BudgetError::from)?;
    Ok(BudgetReport::external_gain(&margin))
}

/// The budget of a `hil sweep-delay --lockstep` budget file (or a sweep folder holding one),
/// refused unless it was measured for this scenario, period and controller.
pub fn file_budget(
    resolved: &ResolvedScenario,
    options: &RunOptions,
    path: &Path,
) -> Result<BudgetReport, RunError> {
    let path = match path.is_dir() {
        true => path.join("budget.json"),
        false => path.to_path_buf(),
    };
    let bad = |e: crate::budget_file::BudgetFileError| RunError::BadInput(e.to_string());
    let file = crate::budget_file::BudgetFile::load(&path).map_err(bad)?;
    let identity = crate::budget_file::RunIdentity {
        resolved,
        period_s: options.period_s.unwrap_or(resolved.scenario.run.period_s),
        controller_cmd: options.controller_cmd.as_deref(),
        controller_name: options.controller_name.as_deref(),
    };
    file.matches(&path, &identity).map_err(bad)?;
    Ok(BudgetReport::swept(&file, &path))
}

/// The controller's session: connected to `connect`, or else to each endpoint the plant
/// listens on (a wildcard address through loopback), with the plant's credentials.
pub fn controller_session(
    plant: &hil_net::NetOptions,
    connect: &[String],
    id: Option<&identity::ControllerIdentity>,
) -> hil_net::NetOptions {
    let listened = plant.listen.iter().map(|e| {
        e.replace("/0.0.0.0:", "/127.0.0.1:")
            .replace("/[::]:", "/[::1]:")
    });
    hil_net::NetOptions {
        listen: Vec::new(),
        connect: match connect.is_empty() {
            true => listened.collect(),
            false => connect.to_vec(),
        },
        tls: plant.tls.as_ref().map(|t| identity::controller_tls(t, id)),
        ..plant.clone()
    }
}

/// The controller's run configuration (`controller-config.json`) for these options.
fn controller_config(
    options: &RunOptions,
    run: &Claimed,
    resolved: &ResolvedScenario,
) -> ControllerRunConfig {
    ControllerRunConfig {
        controller: resolved.config.clone(),
        fmu: resolved.controller_fmu.clone().map(|mut spec| {
            spec.period_s = options.period_s.unwrap_or(spec.period_s);
            let live = hil_common::scenario::live_call_limit_s(spec.period_s);
            spec.call_limit_s.get_or_insert(live);
            spec
        }),
        process: Some(ProcessConfig {
            wake: options.wake,
            report: Some(run.dir.path().join("controller.json")),
            rt_priority: options.rt_priority,
            cpu: options.cpus.map(|c| c[1]),
            lock_memory: options.locks_memory(),
            plant_cpu: options.cpus.map(|c| c[0]),
            net: options.net.as_ref().map(|n| {
                controller_session(
                    n,
                    &options.controller_connect,
                    options.controller_identity.as_ref(),
                )
            }),
            ..ProcessConfig::new(run.run_id.clone())
        }),
    }
}

/// The plant's run configuration (`plant-config.json`) for these options.
fn plant_config(options: &RunOptions, run: &Claimed, scenario_arg: &str) -> PlantRunConfig {
    PlantRunConfig {
        lockstep: options.lockstep,
        duration_s: options.duration_s,
        period_s: options.period_s,
        inject_delay_s: options.inject_delay_s,
        initial_state: options.initial_state.clone(),
        notify: options.wake == Wake::Event,
        swap: options.swap.as_ref().map(|(at_s, to)| SwapConfig {
            at_s: *at_s,
            to: to.clone(),
        }),
        ideal_sensor: options.ideal_sensor,
        rt_priority: options.rt_priority,
        cpu: options.cpus.map(|c| c[0]),
        controller_cpu: options.cpus.map(|c| c[1]),
        lock_memory: options.locks_memory(),
        net: options.net.clone(),
        faults: options.faults.clone(),
        warmup_periods: options.warmup_periods,
        replay_timing: options.replay_timing.clone(),
        startup_timeout_s: match options.remote_controller {
            true => REMOTE_STARTUP_S,
            false => plant_sim::config::default_startup_timeout(),
        },
        ..PlantRunConfig::new(
            scenario_arg,
            run.run_id.clone(),
            run.dir.path().to_path_buf(),
        )
    }
}

/// For a built-in, writes a copy of the scenario; returns the scenario argument for the plant.
fn write_inputs(resolved: &ResolvedScenario, run: &Claimed) -> Result<String, RunError> {
    let out = run.dir.path();
    if Path::new(&resolved.scenario.source).is_file() {
        return Ok(resolved.scenario.source.clone());
    }
    let builtin = hil_common::scenario::BUILTINS
        .iter()
        .find(|(n, _)| *n == resolved.scenario.name);
    match builtin {
        Some((_, text)) => {
            let path = out.join("scenario.toml");
            let tagged = format!("# run_id = {}\n{text}", run.run_id);
            files::write_atomic(&path, tagged.as_bytes()).map_err(io("write scenario copy"))?;
            Ok(path.display().to_string())
        }
        None => Ok(resolved.scenario.name.clone()),
    }
}

/// `replay.json` for the run about to start ([`crate::replay_record`]).
fn write_replay_record(
    resolved: &ResolvedScenario,
    options: &RunOptions,
    run: &Claimed,
    scenario_arg: &str,
) -> Result<(), RunError> {
    let controller = match (&options.controller_cmd, options.remote_controller) {
        (Some(command), _) => RecordedController::Foreign {
            command: command.clone(),
            name: options.controller_name.clone(),
        },
        (None, true) => RecordedController::Remote,
        (None, false) => RecordedController::BuiltIn,
    };
    let swap_to = options.swap.as_ref().map(|(_, to)| to.as_str());
    crate::replay_record::write_record(run.dir.path(), resolved, scenario_arg, swap_to, controller)
        .map_err(|e| match e {
            crate::replay_record::ReplayRecordError::Read(m) => RunError::BadInput(m),
            crate::replay_record::ReplayRecordError::Write(source) => RunError::Io {
                what: "write replay.json".into(),
                source,
            },
        })
}

/// Runs the two processes in the claimed folder and writes report.json, plots and the plant's
/// recordings there.
pub fn run(
    resolved: &ResolvedScenario,
    budget: &BudgetReport,
    options: &RunOptions,
    run: &Claimed,
) -> Result<Report, RunError> {
    link::remove_stale_nodes();
    let scenario_arg = write_inputs(resolved, run)?;
    write_replay_record(resolved, options, run, &scenario_arg)?;
    let baseline = host_baseline(resolved, options, run, "host_baseline.json")?;
    if let Some(warning) = baseline
        .as_ref()
        .and_then(|b| busy_host(b, options.warmup_periods))
    {
        eprintln!("warning: {warning}");
    }
    if hil_common::signals::stop_requested() {
        return stopped_before_start(resolved, budget.clone(), options, run, baseline);
    }
    let private = credentials::per_run(options, run.dir.path())?;
    let options = private.as_ref().unwrap_or(options);
    // The run's password goes with the run, however the processes end or fail to start.
    let supervised =
        children(options, run, resolved, &scenario_arg).and_then(|c| supervise(c, options, run));
    credentials::forget(run.dir.path());
    let supervised = match supervised {
        Err(e @ RunError::ControllerRejectedInput) => {
            // Nothing ran: the folder is left empty for the corrected run.
            let _ = run.dir.clear();
            return Err(e);
        }
        other => other?,
    };
    let after = if baseline.is_some() && !hil_common::signals::stop_requested() {
        host_baseline(resolved, options, run, "host_baseline_after.json")?
    } else {
        None
    };
    let plant_status = supervised.plant;
    let (plant_report, recorded) = match plant_side(resolved, options, run, &plant_status) {
        Err(RunError::PlantRejectedInput) => {
            // Nothing ran: the folder is left empty for the corrected run.
            let _ = run.dir.clear();
            return Err(RunError::PlantRejectedInput);
        }
        other => other?,
    };
    let controller_report = controller_side(run)?;
    let mut report = assemble(
        resolved,
        budget.clone(),
        options,
        plant_report,
        &recorded.trajectory,
        controller_report.as_ref(),
    );
    report.host_late_forecast =
        crate::report::host_late_forecast(baseline.as_ref(), after.as_ref(), report.counts.samples);
    report.host_baseline = baseline;
    report.host_baseline_after = after;
    report.controller_exit_code = supervised.controller.and_then(|s| s.code());
    report.controller_end = Some(supervised.controller_end.clone());
    if let Some(status) = supervised.exited_before_start {
        report.plant_exit = PlantExit::ControllerNeverStarted;
        report.failure = Some(format!(
            "the controller ended ({}) before the loop began",
            ended(&status)
        ));
    }
    report.controller_json = controller_report.is_some();
    if let Some(hung) = controller_watchdog(run, controller_report.is_some()) {
        let said = report.failure.take().map_or(String::new(), |f| f + "; ");
        report.failure = Some(format!("{said}{hung}"));
    }
    if supervised.foreign_realtime.is_some() {
        report.realtime.controller = supervised.foreign_realtime;
    }
    report.plant_exit_code = plant_status.code();
    if options.controller_cmd.is_some() && report.plant_exit != PlantExit::Completed {
        if let Some(tail) = log_tail(run, 5) {
            let said = report.failure.take().map_or(String::new(), |f| f + "; ");
            report.failure = Some(format!("{said}the controller's log ends: {tail}"));
        }
    }
    judge(&mut report, options.limits);
    finish(resolved, options, run, &recorded.trajectory, report)
}

/// What the controller's watchdog said of a controller-FMU call that hung, if it ended the
/// controller (which then wrote no report).
fn controller_watchdog(run: &Claimed, reported: bool) -> Option<String> {
    let file = run.dir.path().join(controller::fmu::WATCHDOG_FILE);
    let said = std::fs::read_to_string(file).ok().filter(|_| !reported)?;
    Some(said.trim().to_owned())
}

/// A real-time run's host baseline, on the plant's and the controller's CPUs and priority,
/// written to `file` in the run folder (none for lock-step runs or `--host-baseline 0`).
fn host_baseline(
    resolved: &ResolvedScenario,
    options: &RunOptions,
    run: &Claimed,
    file: &str,
) -> Result<Option<crate::host_check::HostBaseline>, RunError> {
    if options.lockstep || options.host_baseline_s <= 0.0 {
        return Ok(None);
    }
    let period_s = options.period_s.unwrap_or(resolved.scenario.run.period_s);
    let baseline = crate::host_check::baseline(
        period_s,
        options.host_baseline_s,
        [options.cpus.map(|c| c[0]), options.cpus.map(|c| c[1])],
        options.rt_priority,
    );
    write_config(&run.dir.path().join(file), &baseline, false)?;
    Ok(Some(baseline))
}

/// Above this late fraction in the baseline before the run, `hil run` warns before it starts.
pub const BUSY_HOST_FRACTION: f64 = 0.01;

/// The warning for a host whose baseline made at least [`BUSY_HOST_FRACTION`] of its periods
/// late: the run will miss about as many, and the warm-up's streak may never close.
pub fn busy_host(b: &crate::host_check::HostBaseline, warmup_periods: u64) -> Option<String> {
    let streak = (1.0 - b.late_fraction).powf(warmup_periods as f64);
    (b.late_fraction >= BUSY_HOST_FRACTION).then(|| {
        format!(
            "the host made {:.1} % of {} s periods late in the baseline before the run: expect \
             about that share of misses, and a warm-up of {warmup_periods} periods in a row has \
             a {:.2e} chance per try of closing (--warmup-periods, --period, or free the CPUs; \
             docs/timing.md)",
            100.0 * b.late_fraction,
            b.period_s,
            streak
        )
    })
}

/// Below this much time from a sample to its deadline, an event wake-up is warned about.
pub const EVENT_WAKE_MIN_DEADLINE_S: f64 = 100e-6;

/// The warning for `--wake event` at a period whose deadline comes less than
/// [`EVENT_WAKE_MIN_DEADLINE_S`] after each sample: waking the controller by an event costs tens
/// of µs on a VM, so a share of the samples will miss (docs/timing.md).
pub fn short_deadline_warning(period_s: f64, wake: Wake, lockstep: bool) -> Option<String> {
    let deadline_s = crate::host_check::deadline_of(period_s);
    (!lockstep && wake == Wake::Event && deadline_s < EVENT_WAKE_MIN_DEADLINE_S).then(|| {
        format!(
            "--wake event at a {period_s} s period leaves {:.0} µs from each sample to its \
             deadline, and waking the controller by an event costs tens of µs (on the 2-CPU test \
             VM 16 to 32 % of 10 kHz samples missed): use --wake spin or a longer period \
             (docs/timing.md)",
            deadline_s * 1e6
        )
    })
}

/// Validates, claims `options.out` and runs (what a sweep's probes do).
pub fn run_in(
    resolved: &ResolvedScenario,
    budget: &BudgetReport,
    options: &RunOptions,
) -> Result<Report, RunError> {
    validate(resolved, options)?;
    let claimed = claim(options)?;
    run(resolved, budget, options, &claimed)
}

/// The report of a run stopped before its processes started (Ctrl-C while the budget was
/// computed): interrupted, nothing measured, never a pass.
pub fn interrupted_before_start(
    resolved: &ResolvedScenario,
    options: &RunOptions,
    run: &Claimed,
) -> Result<Report, RunError> {
    stopped_before_start(resolved, BudgetReport::unknown(), options, run, None)
}

/// [`interrupted_before_start`] with what was measured before the stop: the budget, and the
/// host baseline (Ctrl-C during it: the processes are never started).
fn stopped_before_start(
    resolved: &ResolvedScenario,
    budget: BudgetReport,
    options: &RunOptions,
    run: &Claimed,
    baseline: Option<crate::host_check::HostBaseline>,
) -> Result<Report, RunError> {
    let mut plant = planned_plant_report(resolved, options, run);
    plant.failure = Some("interrupted before the run started".into());
    let traj = empty_recording(resolved).trajectory;
    let mut report = assemble(resolved, budget, options, plant, &traj, None);
    report.host_late_forecast = crate::report::host_late_forecast(baseline.as_ref(), None, 0);
    report.host_baseline = baseline;
    judge(&mut report, options.limits);
    finish(resolved, options, run, &traj, report)
}

/// `hil run`'s exit code for a report (its `--help` lists them).
pub fn exit_code(report: &Report) -> u8 {
    use plant_sim::node::PlantExit;
    match report.plant_exit {
        PlantExit::Interrupted => exit::INTERRUPTED,
        PlantExit::PlantFailed | PlantExit::AbiMismatch => exit::BAD_INPUT,
        PlantExit::ControllerLost
        | PlantExit::ControllerUnresponsive
        | PlantExit::ControllerNeverStarted
        | PlantExit::ControllerNeverReady
        | PlantExit::PlantLost => exit::PEER_LOST,
        PlantExit::Completed if report.pass => exit::OK,
        PlantExit::Completed | PlantExit::ControllerEnded | PlantExit::PlantDiverged => {
            exit::CHECK_FAILED
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_busy_baseline_warns_with_its_share_and_the_warm_ups_chance() {
        let baseline = |late: u64| crate::host_check::HostBaseline {
            duration_s: 1.0,
            period_s: 1e-4,
            deadline_s: 5e-5,
            cpu: None,
            rt_priority: None,
            wakeups: 10_000,
            late,
            late_fraction: late as f64 / 10_000.0,
            latency_ns: Default::default(),
            controller: None,
            late_either: Some(late),
        };
        assert_eq!(busy_host(&baseline(99), 100), None);
        let said = busy_host(&baseline(1_600), 100).unwrap();
        // 16 % late: 100 in a row has a chance of 0.84^100 = 2.68e-8 per try.
        assert!(said.contains("16.0 % of 0.0001 s periods late"), "{said}");
        assert!(said.contains("2.68e-8 chance"), "{said}");
    }

    #[test]
    fn event_wake_ups_are_warned_about_below_100_us_to_the_deadline_only() {
        let said = short_deadline_warning(1e-4, Wake::Event, false).unwrap();
        assert!(said.contains("leaves 50 µs"), "{said}");
        assert_eq!(short_deadline_warning(2e-4, Wake::Event, false), None);
        assert_eq!(short_deadline_warning(1e-4, Wake::Spin, false), None);
        assert_eq!(short_deadline_warning(1e-4, Wake::Event, true), None);
    }
}
