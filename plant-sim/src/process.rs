//! The plant process around [`crate::node::run`]: one [`PlantRunConfig`] in, checked against the
//! scenario, the plant (and any swap target) opened, the run made, its recordings written. The
//! `plant-sim` binary is a thin main over [`run`].

use std::time::Duration;

use hil_common::scenario::PlantSpec;
use hil_common::{bounds, exit, files, Scenario};

use crate::config::{PlantRunConfig, SwapConfig};
use crate::node::{self, PlantOptions, PlantReport, Swap};
use crate::Stepper;

/// How long before the next sample a command must arrive to count as on time.
pub const DEADLINE_GUARD: Duration = Duration::from_micros(50);

/// Why the process could not run, each with its exit code ([`ProcessError::exit_code`]).
#[derive(Debug, thiserror::Error)]
pub enum ProcessError {
    /// The configuration, scenario or plant is unusable (exit 2).
    #[error("{0}")]
    BadInput(String),
    /// The run folder or the link failed (exit 3).
    #[error("{0}")]
    Io(String),
}

impl ProcessError {
    /// The documented exit code.
    pub fn exit_code(&self) -> u8 {
        match self {
            ProcessError::BadInput(_) => exit::BAD_INPUT,
            ProcessError::Io(_) => exit::IO,
        }
    }
}

/// What a process run did.
#[derive(Debug)]
pub enum Finished {
    /// The closed-loop run, ended as its report says (recordings written).
    Closed(Box<PlantReport>),
    /// The open-loop run: this many samples of this plant (trajectory.csv written).
    OpenLoop {
        /// Samples recorded.
        samples: usize,
        /// What ran.
        plant: String,
    },
}

fn bad(message: impl std::fmt::Display) -> ProcessError {
    ProcessError::BadInput(message.to_string())
}

/// The file in the run folder a plant FMU's log messages go to, one a line.
pub const FMU_LOG: &str = "plant-fmu.log";

/// Runs the plant process this configuration describes.
pub fn run(config: &PlantRunConfig) -> Result<Finished, ProcessError> {
    let scenario = Scenario::load(&config.scenario).map_err(bad)?;
    let mut options = options(config, &scenario)?;
    let limit = scenario.run.call_timeout_s.map_or_else(
        || crate::watchdog::default_limit(config.lockstep || config.open_loop, options.period_s),
        Duration::from_secs_f64,
    );
    let watchdog = crate::watchdog::Watchdog::start(limit, config.out.clone());
    options.watchdog = Some(watchdog.clone());
    crate::plant_end::install(&watchdog, &config.out);
    let initial_state = config
        .initial_state
        .clone()
        .unwrap_or_else(|| scenario.run.initial_state.clone());
    if initial_state.len() != scenario.states() {
        return Err(bad(format!(
            "initial state has {} values, the plant has {} states",
            initial_state.len(),
            scenario.states()
        )));
    }
    if matches!(scenario.plant, hil_common::scenario::PlantSpec::Fmu(_)) || config.swap.is_some() {
        let log = config.out.join(FMU_LOG);
        if let Err(e) = hil_fmu_import::fmu_log::mirror_to(&log) {
            eprintln!("plant-sim: warning: the FMU's log is not kept in {FMU_LOG}: {e}");
        }
    }
    watchdog.enter(crate::watchdog::PlantCall::Instantiate, 0.0);
    let opened = crate::spec::stepper(&scenario, &initial_state);
    watchdog.leave();
    let mut plant = opened.map_err(bad)?;
    if config.open_loop {
        return open_loop(config, &scenario, plant.as_mut(), &options);
    }
    if !plant.has_input() {
        return Err(bad(
            "the plant has no input (plant.input is empty): it can only run --open-loop",
        ));
    }
    watchdog.enter(crate::watchdog::PlantCall::Instantiate, 0.0);
    let swap = config
        .swap
        .as_ref()
        .map(|sw| swap_target(&scenario, sw))
        .transpose();
    watchdog.leave();
    let swap = swap.map_err(bad)?;
    let realtime = config.defence().apply(false);
    for refused in &realtime.refused {
        eprintln!("plant-sim: warning: refused: {refused}");
    }
    let out = &config.out;
    std::fs::create_dir_all(out)
        .map_err(|e| ProcessError::Io(format!("cannot create {}: {e}", out.display())))?;
    let (mut report, latencies) =
        node::run(plant.as_mut(), swap, &options).map_err(|e| match e {
            e @ node::PlantError::Handshake(_) => ProcessError::BadInput(e.to_string()),
            e => ProcessError::Io(e.to_string()),
        })?;
    report.realtime = realtime;
    node::write_outputs(out, &report, &latencies).map_err(|e| {
        ProcessError::Io(format!("cannot write recordings to {}: {e}", out.display()))
    })?;
    Ok(Finished::Closed(Box::new(report)))
}

/// The plant loop's options: the configuration's timing checked against its documented ranges,
/// the scenario's reference and sensor.
fn options(config: &PlantRunConfig, scenario: &Scenario) -> Result<PlantOptions, ProcessError> {
    if config
        .rt_priority
        .is_some_and(|p| !hil_common::sched::PRIORITY_RANGE.contains(&p))
    {
        return Err(bad("rt_priority: expected 1 to 99"));
    }
    hil_common::realtime::check_cpu("cpu", config.cpu).map_err(bad)?;
    hil_common::realtime::check_cpu("controller_cpu", config.controller_cpu).map_err(bad)?;
    let period_s = config.period_s.unwrap_or(scenario.run.period_s);
    let duration_s = config.duration_s.unwrap_or(scenario.run.duration_s);
    let timing = bounds::TimingInputs {
        period_s,
        duration_s,
        inject_delay_s: config.inject_delay_s,
        swap_at_s: config.swap.as_ref().map(|s| s.at_s),
    };
    timing.check(&bounds::TimingFlags::CLI).map_err(bad)?;
    config.faults.check().map_err(bad)?;
    if let Some(net) = &config.net {
        net.check().map_err(bad)?;
    }
    bounds::run_id("--run-id", &config.run_id).map_err(bad)?;
    let startup_timeout =
        bounds::timeout("--startup-timeout", config.startup_timeout_s, 0.1).map_err(bad)?;
    let unresponsive_after = bounds::timeout(
        "--unresponsive-after",
        config.unresponsive_after_s,
        bounds::UNRESPONSIVE_MIN_S,
    )
    .map_err(bad)?;
    Ok(PlantOptions {
        run_id: config.run_id.clone(),
        scenario: scenario.name.clone(),
        lockstep: config.lockstep,
        period_s,
        duration_s,
        inject_delay_s: config.inject_delay_s,
        notify: config.notify,
        reference: crate::spec::reference(scenario.reference.as_ref()),
        startup_timeout,
        loss_check_after: Duration::from_millis(20),
        unresponsive_after,
        deadline_guard: DEADLINE_GUARD,
        sensor: scenario.sensor.as_ref().map(|s| match config.ideal_sensor {
            true => s.ideal(),
            false => s.clone(),
        }),
        out: config.out.clone(),
        // Unpinned, the scheduler places the recorder; pinned, it keeps off the loops' CPUs.
        loop_cpus: match config.cpu {
            Some(cpu) => std::iter::once(cpu).chain(config.controller_cpu).collect(),
            None => Vec::new(),
        },
        net: config.net.clone(),
        faults: config.faults.clone(),
        watchdog: None,
        replay: replay_timing(config)?,
        warmup_periods: match config.warmup_periods {
            n @ 0..=crate::config::MAX_WARMUP_PERIODS => n,
            n => {
                return Err(bad(format!(
                    "warmup_periods: expected 0 to {}, got {n}",
                    crate::config::MAX_WARMUP_PERIODS
                )))
            }
        },
    })
}

/// The recorded timing a replay re-imposes: lock-step only, and without injected faults (the
/// recording holds their effect).
fn replay_timing(
    config: &PlantRunConfig,
) -> Result<Option<std::sync::Arc<crate::replay::Timing>>, ProcessError> {
    let Some(path) = &config.replay_timing else {
        return Ok(None);
    };
    if !config.lockstep || config.open_loop || config.faults.any() {
        return Err(bad(
            "replay_timing: needs a lock-step closed-loop run without injected faults",
        ));
    }
    let timing = crate::replay::Timing::read(path).map_err(bad)?;
    Ok(Some(std::sync::Arc::new(timing)))
}

/// What an open-loop run writes beside trajectory.csv: `{"events": EventLog or null}`.
pub const EVENTS_FILE: &str = "events.json";

/// The open-loop run: the scenario's [open_loop] input drives the plant; trajectory.csv and
/// events.json.
fn open_loop(
    config: &PlantRunConfig,
    scenario: &Scenario,
    plant: &mut dyn Stepper,
    options: &PlantOptions,
) -> Result<Finished, ProcessError> {
    let spec = scenario.open_loop.clone();
    let signal = move |t: f64| spec.as_ref().map_or(0.0, |s| s.at(t));
    let out = &config.out;
    let io = |e: std::io::Error| ProcessError::Io(format!("cannot write {}: {e}", out.display()));
    std::fs::create_dir_all(out).map_err(io)?;
    let file = std::fs::File::create(out.join("trajectory.csv")).map_err(io)?;
    let mut csv = std::io::BufWriter::new(file);
    let samples = node::open_loop(
        plant,
        &signal,
        options.period_s,
        options.duration_s,
        options.watchdog.as_ref(),
        &mut csv,
    )
    .map_err(|e| match e {
        node::OpenLoopError::Step(e) => bad(format!("the plant failed in the open-loop run: {e}")),
        node::OpenLoopError::Ended(_) => bad(e),
        node::OpenLoopError::Io(e) => io(e),
    })?;
    let events = serde_json::json!({ "events": plant.events() });
    let text = serde_json::to_string_pretty(&events).expect("events serialize");
    files::write_atomic(&out.join(EVENTS_FILE), (text + "\n").as_bytes()).map_err(io)?;
    Ok(Finished::OpenLoop {
        samples: samples as usize,
        plant: plant.describe(),
    })
}

/// The plant to swap to, opened before the run: a scenario, or a bare .fmu mapped like the running
/// FMU scenario.
pub fn swap_target(scenario: &Scenario, swap: &SwapConfig) -> Result<Swap, String> {
    let to = &swap.to;
    let target = if to.ends_with(".fmu") {
        let PlantSpec::Fmu(f) = &scenario.plant else {
            return Err(
                "--swap-to a bare .fmu needs an FMU scenario for its variable mapping; \
                        give a scenario instead"
                    .into(),
            );
        };
        let spec = hil_common::scenario::FmuSpec {
            path: to.clone(),
            ..f.clone()
        };
        // Opened at its own start: the swap hands it the state.
        crate::spec::open_fmu(&spec, "", &[], scenario.run.substeps)
    } else {
        let s = Scenario::load(to).map_err(|e| e.to_string())?;
        if s.states() != scenario.states() {
            return Err(format!(
                "--swap-to {to} has {} states, the running plant {}",
                s.states(),
                scenario.states()
            ));
        }
        crate::spec::stepper(&s, &[])
    };
    let target = target.map_err(|e| e.to_string())?;
    if !target.takes_state() {
        return Err(format!(
            "--swap-to {to} maps no plant.initial_state variables: the state cannot be handed \
             over at the swap"
        ));
    }
    if !target.has_input() {
        return Err(format!(
            "--swap-to {to} has no input: after the swap the controller's commands would go nowhere"
        ));
    }
    Ok(Swap {
        at_s: swap.at_s,
        to: target,
        label: to.clone(),
    })
}
