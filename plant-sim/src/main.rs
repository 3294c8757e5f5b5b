//! `plant-sim`: the plant process of a HIL run. Thin: the loop is `plant_sim::node`.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use clap::Parser;
use hil_common::{exit, signals};
use plant_sim::config::{self, PlantRunConfig, SwapConfig};
use plant_sim::node::{PlantExit, PlantReport};
use plant_sim::process::{self, Finished};

/// Plant process: owns the clock, publishes a sample every period, applies the controller's commands.
#[derive(Parser)]
#[command(
    version,
    after_help = "Exit codes: 0 completed; 1 the controller ended the run (swing-up out of time; \
recordings flushed) or the plant diverged (a state went non-finite; recordings flushed); 2 bad input; 3 IPC or write failure; 4 the controller died, stopped answering or never started, or a plant call hung (recordings flushed); 5 the plant's FMU called exit() inside a plant call (plant-fmu-ended.txt; recordings flushed; a crash inside one ends by its signal, also said there); 130 interrupted (recordings flushed)."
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
    /// Pin the process (all its threads) to this CPU; refused with a warning where the kernel
    /// will not.
    #[arg(long, value_parser = clap::value_parser!(u16).range(0..=1023))]
    cpu: Option<u16>,
    /// The CPU the controller is pinned to: with --cpu, the plant's recorder thread moves to
    /// the host's other CPUs, if it has any (otherwise it stays on the plant's).
    #[arg(long, value_parser = clap::value_parser!(u16).range(0..=1023))]
    controller_cpu: Option<u16>,
    /// mlockall and prefault the stack and heap before the first sample; refused with a warning
    /// unless the memory-lock limit is unlimited or the process holds CAP_IPC_LOCK.
    #[arg(long)]
    lock_memory: bool,
    /// Keep the scenario's [sensor] (one measured state) but without quantization and noise:
    /// the small-signal delay search needs a noise-free reading.
    #[arg(long)]
    ideal_sensor: bool,
    #[command(flatten)]
    net: hil_net::NetArgs,
    #[command(flatten)]
    faults: plant_sim::link_faults::FaultArgs,
    /// Real time: periods the controller must answer in time, in a row, before t = 0 (0 to
    /// 1000000; 0 starts the clock as soon as the controller subscribes).
    #[arg(long, default_value_t = config::default_warmup_periods(),
          value_parser = clap::value_parser!(u64).range(0..=config::MAX_WARMUP_PERIODS))]
    warmup_periods: u64,
    /// With --lockstep: re-impose this recorded timing file (`hil replay` writes it).
    #[arg(long, value_name = "FILE", requires = "lockstep")]
    replay_timing: Option<PathBuf>,
}

/// The run configuration: from `--config`, or from the flags.
fn run_config(args: Args) -> Result<PlantRunConfig, String> {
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
    Ok(PlantRunConfig {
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
        cpu: args.cpu.map(usize::from),
        controller_cpu: args.controller_cpu.map(usize::from),
        lock_memory: args.lock_memory,
        net: args.net.options().map_err(|e| e.to_string())?,
        faults: args.faults.faults(),
        warmup_periods: args.warmup_periods,
        replay_timing: args.replay_timing,
    })
}

fn main() -> ExitCode {
    signals::install();
    hil_common::link::init_logging();
    let config = match run_config(Args::parse()) {
        Ok(config) => config,
        Err(e) => {
            eprintln!("plant-sim: error: {e}");
            return ExitCode::from(exit::BAD_INPUT);
        }
    };
    match process::run(&config) {
        Ok(Finished::Closed(report)) => exit_for(&report, &config.out),
        Ok(Finished::OpenLoop { samples, plant }) => {
            eprintln!("plant-sim: open loop, {samples} samples of {plant}");
            ExitCode::from(exit::OK)
        }
        Err(e) => {
            eprintln!("plant-sim: error: {e}");
            ExitCode::from(e.exit_code())
        }
    }
}

/// The exit code and last words for how the closed-loop run ended.
fn exit_for(report: &PlantReport, out: &Path) -> ExitCode {
    let out = out.display();
    match report.exit {
        PlantExit::Completed => ExitCode::from(exit::OK),
        PlantExit::PlantFailed => {
            eprintln!(
                "plant-sim: the plant failed at t = {:.3} s: {}; recordings flushed to {out}",
                report.sim_time_s,
                report.failure.as_deref().unwrap_or("unknown"),
            );
            ExitCode::from(exit::BAD_INPUT)
        }
        PlantExit::AbiMismatch => {
            eprintln!(
                "plant-sim: {}; no experiment sample was sent",
                report.failure.as_deref().unwrap_or("wire ABI mismatch")
            );
            ExitCode::from(exit::BAD_INPUT)
        }
        PlantExit::PlantDiverged => {
            eprintln!(
                "plant-sim: {}; recordings flushed to {out}",
                report.failure.as_deref().unwrap_or("the plant diverged"),
            );
            ExitCode::from(exit::CHECK_FAILED)
        }
        PlantExit::ControllerEnded => {
            eprintln!(
                "plant-sim: the controller ended the run at t = {:.3} s (see controller.json); recordings flushed to {out}",
                report.sim_time_s,
            );
            ExitCode::from(exit::CHECK_FAILED)
        }
        PlantExit::Interrupted => {
            eprintln!(
                "plant-sim: interrupted at t = {:.3} s; recordings flushed to {out}",
                report.sim_time_s,
            );
            ExitCode::from(exit::INTERRUPTED)
        }
        PlantExit::ControllerNeverReady => {
            eprintln!(
                "plant-sim: controller-never-ready: {}; recordings flushed to {out}",
                report.failure.as_deref().unwrap_or("the loop never closed"),
            );
            ExitCode::from(exit::PEER_LOST)
        }
        lost => {
            eprintln!(
                "plant-sim: {} at t = {:.3} s after {} deadline misses; output held, recordings flushed to {out}",
                match lost {
                    PlantExit::ControllerLost => "controller process lost",
                    PlantExit::ControllerUnresponsive => "controller stopped answering",
                    _ => "controller never started",
                },
                report.lost_at_s.unwrap_or(report.sim_time_s),
                report.counts.deadline_misses,
            );
            ExitCode::from(exit::PEER_LOST)
        }
    }
}
