//! `plant-sim`: the plant process of a HIL run. Thin: the loop is `plant_sim::node`.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

use clap::Parser;
use hil_common::scenario::PlantSpec;
use hil_common::{bounds, exit, signals, Scenario};
use plant_sim::config::{self, RunConfig, SwapConfig};
use plant_sim::node::{self, PlantExit, PlantOptions};

/// Plant process: owns the clock, publishes a sample every period, applies the controller's commands.
#[derive(Parser)]
#[command(
    version,
    after_help = "Exit codes: 0 completed; 1 the controller ended the run (swing-up out of time; \
recordings flushed) or the plant diverged (a state went non-finite; recordings flushed); 2 bad input; 3 IPC or write failure; 4 the controller died, stopped answering or never started (recordings flushed); 130 interrupted (recordings flushed)."
)]
struct Args {
    /// The whole run as a JSON run configuration (what `hil run` writes to plant-config.json);
    /// the other arguments are then not given.
    #[arg(long, conflicts_with_all = ["scenario", "run_id", "out"])]
    config: Option<PathBuf>,
    /// Built-in scenario name or TOML file.
    #[arg(required_unless_present = "config")]
    scenario: Option<String>,
    /// Run id shared with the controller process.
    #[arg(long, required_unless_present = "config")]
    run_id: Option<String>,
    /// Output folder for trajectory.csv, latency_*.hgrm and plant.json.
    #[arg(long, required_unless_present = "config")]
    out: Option<PathBuf>,
    /// Wait for each command instead of pacing in real time.
    #[arg(long)]
    lockstep: bool,
    #[arg(long)]
    duration: Option<f64>,
    #[arg(long)]
    period: Option<f64>,
    /// Extra delay on every command, seconds.
    #[arg(long, default_value_t = 0.0)]
    inject_delay: f64,
    /// Start from this state instead of the scenario's (comma-separated).
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
    initial_state: Option<Vec<f64>>,
    /// Notify the controller's wake event after each sample (for `controller --wake event`).
    #[arg(long)]
    notify: bool,
    /// Seconds to wait for the controller's ports.
    #[arg(long, default_value_t = config::default_startup_timeout())]
    startup_timeout: f64,
    /// Replace the plant live at the sample boundary nearest this time, handing the state over.
    #[arg(long)]
    swap_at: Option<f64>,
    /// The plant to swap to: a scenario (name or file) or, for an FMU scenario, a .fmu path.
    #[arg(long)]
    swap_to: Option<String>,
    /// No controller: drive the plant with the scenario's [open_loop] input (held at 0 without
    /// one) and record every mapped state and derivative.
    #[arg(long)]
    open_loop: bool,
    /// Seconds a live controller may stay silent before the run is given up.
    #[arg(long, default_value_t = config::default_unresponsive_after())]
    unresponsive_after: f64,
    /// Run under SCHED_FIFO at this priority (1-99); refused without root or CAP_SYS_NICE, with a
    /// warning.
    #[arg(long, value_parser = clap::value_parser!(u8).range(1..=99))]
    rt_priority: Option<u8>,
    /// Keep the scenario's [sensor] (one measured state) but without quantization and noise:
    /// the small-signal delay search needs a noise-free reading.
    #[arg(long)]
    ideal_sensor: bool,
}

fn bad_input(message: impl std::fmt::Display) -> ExitCode {
    eprintln!("plant-sim: error: {message}");
    ExitCode::from(exit::BAD_INPUT)
}

/// The plant to swap to, opened before the run: a scenario, or a bare .fmu mapped like the running
/// FMU scenario.
fn swap_target(
    scenario: &Scenario,
    swap: &SwapConfig,
    initial_state: &[f64],
) -> Result<node::Swap, String> {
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
        plant_sim::spec::open_fmu(&spec, "", initial_state)
    } else {
        let s = Scenario::load(to).map_err(|e| e.to_string())?;
        if s.states() != scenario.states() {
            return Err(format!(
                "--swap-to {to} has {} states, the running plant {}",
                s.states(),
                scenario.states()
            ));
        }
        plant_sim::spec::stepper(&s, initial_state)
    };
    Ok(node::Swap {
        at_s: swap.at_s,
        to: target.map_err(|e| e.to_string())?,
        label: to.clone(),
    })
}

/// The run configuration: from `--config`, or from the flags.
fn run_config(args: Args) -> Result<RunConfig, String> {
    if let Some(path) = &args.config {
        let text = std::fs::read_to_string(path)
            .map_err(|e| format!("cannot read {}: {e}", path.display()))?;
        return serde_json::from_str(&text)
            .map_err(|e| format!("{} is not a plant run configuration: {e}", path.display()));
    }
    let swap = match (args.swap_at, args.swap_to) {
        (None, None) => None,
        (Some(at_s), Some(to)) => Some(SwapConfig { at_s, to }),
        _ => return Err("--swap-at and --swap-to go together".into()),
    };
    let missing = "given unless --config (clap checks)";
    Ok(RunConfig {
        scenario: args.scenario.expect(missing),
        run_id: args.run_id.expect(missing),
        out: args.out.expect(missing),
        lockstep: args.lockstep,
        duration_s: args.duration,
        period_s: args.period,
        inject_delay_s: args.inject_delay,
        initial_state: args.initial_state,
        notify: args.notify,
        startup_timeout_s: args.startup_timeout,
        unresponsive_after_s: args.unresponsive_after,
        swap,
        open_loop: args.open_loop,
        ideal_sensor: args.ideal_sensor,
        rt_priority: args.rt_priority,
    })
}

fn main() -> ExitCode {
    signals::install();
    hil_common::link::init_logging();
    let args = match run_config(Args::parse()) {
        Ok(config) => config,
        Err(e) => return bad_input(e),
    };
    if args
        .rt_priority
        .is_some_and(|p| !hil_common::sched::PRIORITY_RANGE.contains(&p))
    {
        return bad_input("rt_priority: expected 1 to 99");
    }
    let scenario = match Scenario::load(&args.scenario) {
        Ok(s) => s,
        Err(e) => return bad_input(e),
    };
    let period_s = args.period_s.unwrap_or(scenario.run.period_s);
    let duration_s = args.duration_s.unwrap_or(scenario.run.duration_s);
    let timing = bounds::Timing {
        period_s,
        duration_s,
        inject_delay_s: args.inject_delay_s,
        swap_at_s: args.swap.as_ref().map(|s| s.at_s),
    };
    let checked = timing
        .check(&bounds::TimingFlags::CLI)
        .and_then(|()| bounds::run_id("--run-id", &args.run_id))
        .and_then(|()| bounds::timeout("--startup-timeout", args.startup_timeout_s, 0.1))
        .and_then(|startup| {
            let silent = bounds::timeout(
                "--unresponsive-after",
                args.unresponsive_after_s,
                bounds::UNRESPONSIVE_MIN_S,
            )?;
            Ok((startup, silent))
        });
    let (startup_timeout, unresponsive_after) = match checked {
        Ok(t) => t,
        Err(e) => return bad_input(e),
    };
    let initial_state = args
        .initial_state
        .clone()
        .unwrap_or_else(|| scenario.run.initial_state.clone());
    if initial_state.len() != scenario.states() {
        return bad_input(format!(
            "initial state has {} values, the plant has {} states",
            initial_state.len(),
            scenario.states()
        ));
    }
    let mut plant = match plant_sim::spec::stepper(&scenario, &initial_state) {
        Ok(p) => p,
        Err(e) => return bad_input(e),
    };
    if args.open_loop {
        let spec = scenario.open_loop.clone();
        let signal = move |t: f64| spec.as_ref().map_or(0.0, |s| s.at(t));
        return match node::open_loop(plant.as_mut(), &signal, period_s, duration_s) {
            Ok(recording) => {
                let written = std::fs::create_dir_all(&args.out)
                    .and_then(|()| recording.write_csv(&args.out.join("trajectory.csv")));
                match written {
                    Ok(()) => {
                        eprintln!(
                            "plant-sim: open loop, {} samples of {}",
                            recording.values.len() / recording.columns.len(),
                            plant.describe()
                        );
                        ExitCode::from(exit::OK)
                    }
                    Err(e) => {
                        eprintln!("plant-sim: error: cannot write {}: {e}", args.out.display());
                        ExitCode::from(exit::IO)
                    }
                }
            }
            Err(e) => {
                eprintln!("plant-sim: the plant failed in the open-loop run: {e}");
                ExitCode::from(exit::BAD_INPUT)
            }
        };
    }
    if !plant.has_input() {
        return bad_input(
            "the plant has no input (plant.input is empty): it can only run --open-loop",
        );
    }
    let swap = match args
        .swap
        .as_ref()
        .map(|sw| swap_target(&scenario, sw, &initial_state))
    {
        None => None,
        Some(Ok(target)) => Some(target),
        Some(Err(e)) => return bad_input(e),
    };
    let options = PlantOptions {
        run_id: args.run_id,
        lockstep: args.lockstep,
        period_s,
        duration_s,
        inject_delay_s: args.inject_delay_s,
        notify: args.notify,
        reference: plant_sim::spec::reference(scenario.reference.as_ref()),
        startup_timeout,
        loss_check_after: Duration::from_millis(20),
        unresponsive_after,
        deadline_guard: Duration::from_micros(50),
        sensor: scenario.sensor.as_ref().map(|s| {
            if args.ideal_sensor {
                s.ideal()
            } else {
                s.clone()
            }
        }),
        out: args.out.clone(),
    };
    if let Some(Err(e)) = args.rt_priority.map(hil_common::sched::set_fifo) {
        eprintln!("plant-sim: warning: {e}");
    }
    if let Err(e) = std::fs::create_dir_all(&args.out) {
        eprintln!(
            "plant-sim: error: cannot create {}: {e}",
            args.out.display()
        );
        return ExitCode::from(exit::IO);
    }
    let (report, latencies) = match node::run(plant.as_mut(), swap, &options) {
        Ok(r) => r,
        Err(e) => {
            eprintln!("plant-sim: error: {e}");
            return ExitCode::from(exit::IO);
        }
    };
    if let Err(e) = node::write_outputs(&args.out, &report, &latencies) {
        eprintln!(
            "plant-sim: error: cannot write recordings to {}: {e}",
            args.out.display()
        );
        return ExitCode::from(exit::IO);
    }
    match report.exit {
        PlantExit::Completed => ExitCode::from(exit::OK),
        PlantExit::PlantFailed => {
            eprintln!(
                "plant-sim: the plant failed at t = {:.3} s: {}; recordings flushed to {}",
                report.sim_time_s,
                report.failure.as_deref().unwrap_or("unknown"),
                args.out.display()
            );
            ExitCode::from(exit::BAD_INPUT)
        }
        PlantExit::PlantDiverged => {
            eprintln!(
                "plant-sim: {}; recordings flushed to {}",
                report.failure.as_deref().unwrap_or("the plant diverged"),
                args.out.display()
            );
            ExitCode::from(exit::CHECK_FAILED)
        }
        PlantExit::ControllerEnded => {
            eprintln!(
                "plant-sim: the controller ended the run at t = {:.3} s (see controller.json); recordings flushed to {}",
                report.sim_time_s,
                args.out.display()
            );
            ExitCode::from(exit::CHECK_FAILED)
        }
        PlantExit::Interrupted => {
            eprintln!(
                "plant-sim: interrupted at t = {:.3} s; recordings flushed to {}",
                report.sim_time_s,
                args.out.display()
            );
            ExitCode::from(exit::INTERRUPTED)
        }
        lost => {
            eprintln!(
                "plant-sim: {} at t = {:.3} s after {} deadline misses; output held, recordings flushed to {}",
                match lost {
                    PlantExit::ControllerLost => "controller process lost",
                    PlantExit::ControllerUnresponsive => "controller stopped answering",
                    _ => "controller never started",
                },
                report.lost_at_s.unwrap_or(report.sim_time_s),
                report.deadline_misses,
                args.out.display()
            );
            ExitCode::from(exit::PEER_LOST)
        }
    }
}
