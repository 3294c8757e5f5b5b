//! `plant-sim`: the plant process of a HIL run. Thin: the loop is `plant_sim::node`.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

use clap::Parser;
use hil_common::scenario::PlantSpec;
use hil_common::{bounds, exit, signals, Scenario};
use plant_sim::node::{self, PlantExit, PlantOptions};

/// Plant process: owns the clock, publishes a sample every period, applies the controller's commands.
#[derive(Parser)]
#[command(
    version,
    after_help = "Exit codes: 0 completed; 1 the controller ended the run (swing-up out of time; \
recordings flushed) or the plant diverged (a state went non-finite; recordings flushed); 2 bad input; 3 IPC or write failure; 4 the controller died, stopped answering or never started (recordings flushed); 130 interrupted (recordings flushed)."
)]
struct Args {
    /// Built-in scenario name or TOML file.
    scenario: String,
    /// Run id shared with the controller process.
    #[arg(long)]
    run_id: String,
    /// Output folder for trajectory.csv, latency_*.hgrm and plant.json.
    #[arg(long)]
    out: PathBuf,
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
    #[arg(long, default_value_t = 10.0)]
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
    #[arg(long, default_value_t = 1.0)]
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

fn main() -> ExitCode {
    signals::install();
    hil_common::link::init_logging();
    let args = Args::parse();
    let scenario = match Scenario::load(&args.scenario) {
        Ok(s) => s,
        Err(e) => return bad_input(e),
    };
    let period_s = args.period.unwrap_or(scenario.run.period_s);
    let duration_s = args.duration.unwrap_or(scenario.run.duration_s);
    let timing = bounds::Timing {
        period_s,
        duration_s,
        inject_delay_s: args.inject_delay,
        swap_at_s: args.swap_at,
    };
    let checked = timing
        .check(&bounds::TimingFlags::CLI)
        .and_then(|()| bounds::run_id("--run-id", &args.run_id))
        .and_then(|()| bounds::timeout("--startup-timeout", args.startup_timeout, 0.1))
        .and_then(|startup| {
            let silent = bounds::timeout(
                "--unresponsive-after",
                args.unresponsive_after,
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
    let swap = match (&args.swap_to, args.swap_at) {
        (None, None) => None,
        (Some(to), Some(at_s)) => {
            let target = if to.ends_with(".fmu") {
                match &scenario.plant {
                    PlantSpec::Fmu(f) => {
                        let spec = hil_common::scenario::FmuSpec { path: to.clone(), ..f.clone() };
                        plant_sim::spec::open_fmu(&spec, "", &initial_state)
                    }
                    _ => return bad_input("--swap-to a bare .fmu needs an FMU scenario for its variable mapping; give a scenario instead"),
                }
            } else {
                match Scenario::load(to) {
                    Ok(s) if s.states() == scenario.states() => {
                        plant_sim::spec::stepper(&s, &initial_state)
                    }
                    Ok(s) => {
                        return bad_input(format!(
                            "--swap-to {to} has {} states, the running plant {}",
                            s.states(),
                            scenario.states()
                        ))
                    }
                    Err(e) => return bad_input(e),
                }
            };
            match target {
                Ok(p) => Some(node::Swap {
                    at_s,
                    to: p,
                    label: to.clone(),
                }),
                Err(e) => return bad_input(e),
            }
        }
        _ => return bad_input("--swap-at and --swap-to go together"),
    };
    let options = PlantOptions {
        run_id: args.run_id,
        lockstep: args.lockstep,
        period_s,
        duration_s,
        inject_delay_s: args.inject_delay,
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
