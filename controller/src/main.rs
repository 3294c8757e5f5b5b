//! `controller`: the controller process of a HIL run. Thin: the loop is `controller::node`.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

use anyhow::Context;
use clap::builder::TypedValueParser as _;
use clap::Parser;
use controller::node::{self, Exit, NodeOptions, Wake};
use controller::ControllerConfig;
use hil_common::{exit, signals};

/// Adaptive TS-type FNN controller process: answers each plant sample with a command over iceoryx2.
#[derive(Parser)]
#[command(
    version,
    after_help = "Exit codes: 0 the plant ended the run; 1 the controller ended it (swing-up out of \
time); 2 bad input; 3 IPC failure; 4 the plant died or never started; 130 interrupted."
)]
struct Args {
    /// Controller configuration (JSON, as `hil run` writes it to controller-config.json).
    #[arg(long)]
    config: PathBuf,
    /// Run id shared with the plant process.
    #[arg(long)]
    run_id: String,
    /// Wake-up mode.
    #[arg(long, default_value = "spin", value_parser = clap::builder::PossibleValuesParser::new(Wake::NAMES).try_map(|s| s.parse::<Wake>()))]
    wake: Wake,
    /// Write the exit report here (JSON).
    #[arg(long)]
    report: Option<PathBuf>,
    /// Run under SCHED_FIFO at this priority (1-99); refused without root or CAP_SYS_NICE, with a
    /// warning.
    #[arg(long, value_parser = clap::value_parser!(u8).range(1..=99))]
    rt_priority: Option<u8>,
    /// Seconds to wait for the plant to appear.
    #[arg(long, default_value_t = 10.0)]
    startup_timeout: f64,
}

fn load(path: &PathBuf) -> anyhow::Result<ControllerConfig> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
    serde_json::from_str(&text)
        .with_context(|| format!("{} is not a controller configuration", path.display()))
}

fn main() -> ExitCode {
    signals::install();
    hil_common::link::init_logging();
    let args = Args::parse();
    let config = match load(&args.config) {
        Ok(c) => c,
        Err(e) => {
            eprintln!("controller: error: {e:#}");
            return ExitCode::from(exit::BAD_INPUT);
        }
    };
    let startup_timeout = hil_common::bounds::run_id("--run-id", &args.run_id)
        .and_then(|()| hil_common::bounds::timeout("--startup-timeout", args.startup_timeout, 0.1));
    let startup_timeout = match startup_timeout {
        Ok(t) => t,
        Err(e) => {
            eprintln!("controller: error: {e}");
            return ExitCode::from(exit::BAD_INPUT);
        }
    };
    if let Some(Err(e)) = args.rt_priority.map(hil_common::sched::set_fifo) {
        eprintln!("controller: warning: {e}");
    }
    let options = NodeOptions {
        run_id: args.run_id,
        wake: args.wake,
        idle_check: Duration::from_millis(100),
        startup_timeout,
    };
    let report = match node::run(&config, &options) {
        Ok(r) => r,
        Err(node::NodeError::Build(e)) => {
            eprintln!("controller: error: {e}");
            return ExitCode::from(exit::BAD_INPUT);
        }
        Err(e) => {
            eprintln!("controller: error: {e}");
            return ExitCode::from(exit::IO);
        }
    };
    if let Some(path) = &args.report {
        let text = serde_json::to_string_pretty(&report).expect("report serializes");
        if let Err(e) = hil_common::files::write_atomic(path, (text + "\n").as_bytes()) {
            eprintln!("controller: error: cannot write {}: {e}", path.display());
            return ExitCode::from(exit::IO);
        }
    }
    match report.exit {
        Exit::PlantEnded => ExitCode::from(exit::OK),
        Exit::PlantLost => {
            eprintln!("controller: the plant process is gone (iceoryx2 dead-node detection); exiting after {} samples", report.samples);
            ExitCode::from(exit::PEER_LOST)
        }
        Exit::PlantNeverStarted => {
            eprintln!(
                "controller: no plant appeared for run {} within {} s",
                options.run_id, args.startup_timeout
            );
            ExitCode::from(exit::PEER_LOST)
        }
        Exit::Aborted => {
            eprintln!(
                "controller: ended the run: {}",
                report.failure.as_deref().unwrap_or("stage 1 failed")
            );
            ExitCode::from(exit::CHECK_FAILED)
        }
        Exit::Interrupted => {
            eprintln!("controller: interrupted after {} samples", report.samples);
            ExitCode::from(exit::INTERRUPTED)
        }
    }
}
