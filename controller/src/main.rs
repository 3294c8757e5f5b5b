//! `controller`: the controller process of a HIL run. Thin: the loop is `controller::node`.

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Duration;

use anyhow::Context;
use clap::builder::TypedValueParser as _;
use clap::Parser;
use controller::node::{self, Exit, NodeOptions, NodeReport, Wake};
use controller::run_config::{ControllerRunConfig, ProcessConfig};
use hil_common::{exit, signals};

/// Adaptive TS-type FNN controller process: answers each plant sample with a command over iceoryx2.
#[derive(Parser)]
#[command(
    version,
    after_help = "Exit codes: 0 the plant ended the run; 1 the controller ended it (swing-up out of \
time); 2 bad input; 3 IPC failure; 4 the plant died or never started; 130 interrupted."
)]
struct Args {
    /// Controller configuration (JSON, as `hil run` writes it to controller-config.json). Its
    /// `process` table, when present, gives the settings below; a flag overrides it.
    #[arg(long)]
    config: PathBuf,
    /// Run id shared with the plant process (required unless the configuration gives it).
    #[arg(long)]
    run_id: Option<String>,
    /// Wake-up mode [default: spin].
    #[arg(long, value_parser = clap::builder::PossibleValuesParser::new(Wake::NAMES).try_map(|s| s.parse::<Wake>()))]
    wake: Option<Wake>,
    /// Write the exit report here (JSON).
    #[arg(long)]
    report: Option<PathBuf>,
    /// Run under SCHED_FIFO at this priority (1-99); refused without root or CAP_SYS_NICE, with a
    /// warning.
    #[arg(long, value_parser = clap::value_parser!(u8).range(1..=99))]
    rt_priority: Option<u8>,
    /// Pin the process (all its threads) to this CPU; refused with a warning where the kernel
    /// will not. Pinned alone on an isolated CPU, a spinning controller never yields.
    #[arg(long, value_parser = clap::value_parser!(u16).range(0..=1023))]
    cpu: Option<u16>,
    /// mlockall and prefault the stack and heap before the first sample; refused with a warning
    /// unless the memory-lock limit is unlimited or the process holds CAP_IPC_LOCK.
    #[arg(long)]
    lock_memory: bool,
    /// The CPU the plant is pinned to: pinned to another one (--cpu), the controller stops
    /// yielding its CPU while it spins, as there is no plant to yield to.
    #[arg(long, value_parser = clap::value_parser!(u16).range(0..=1023))]
    plant_cpu: Option<u16>,
    /// Seconds to wait for the plant to appear [default: 10].
    #[arg(long)]
    startup_timeout: Option<f64>,
    #[command(flatten)]
    net: hil_net::NetArgs,
}

fn load(path: &Path) -> anyhow::Result<ControllerRunConfig> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
    serde_json::from_str(&text)
        .with_context(|| format!("{} is not a controller configuration", path.display()))
}

/// The file's process settings with the flags laid over them, checked.
fn settle(args: Args, file: Option<ProcessConfig>) -> anyhow::Result<ProcessConfig> {
    let net = args.net.options()?;
    let theirs = file.as_ref().map(|p| p.run_id.clone());
    let run_id = args.run_id.clone().or(theirs.clone());
    let run_id =
        run_id.context("--run-id is required (the configuration has no process.run_id)")?;
    let mut process = file.unwrap_or_else(|| ProcessConfig::new(run_id.clone()));
    process.run_id = run_id;
    process.wake = args.wake.unwrap_or(process.wake);
    keep_out_of_another_run(&args, &mut process, theirs.as_deref());
    process.report = args.report.or(process.report);
    process.rt_priority = args.rt_priority.or(process.rt_priority);
    process.cpu = args.cpu.map(usize::from).or(process.cpu);
    process.lock_memory |= args.lock_memory;
    process.plant_cpu = args.plant_cpu.map(usize::from).or(process.plant_cpu);
    process.startup_timeout_s = args.startup_timeout.unwrap_or(process.startup_timeout_s);
    process.net = net.or(process.net);
    hil_common::bounds::run_id("--run-id", &process.run_id)?;
    hil_common::bounds::timeout("--startup-timeout", process.startup_timeout_s, 0.1)?;
    if let Some(p) = process.rt_priority.filter(|p| !(1..=99).contains(p)) {
        anyhow::bail!("process.rt_priority: expected 1 to 99, got {p}");
    }
    for (key, cpu) in [
        ("process.cpu", process.cpu),
        ("process.plant_cpu", process.plant_cpu),
    ] {
        hil_common::realtime::check_cpu(key, cpu).map_err(anyhow::Error::msg)?;
    }
    Ok(process)
}

/// A controller started by hand for another run than its configuration's does not write its
/// report into that run's folder (it would overwrite that run's controller.json): without
/// `--report` it writes none, and says so.
fn keep_out_of_another_run(args: &Args, process: &mut ProcessConfig, theirs: Option<&str>) {
    let (Some(theirs), Some(ours), None) = (theirs, &args.run_id, &args.report) else {
        return;
    };
    if theirs != ours {
        if let Some(path) = process.report.take() {
            eprintln!(
                "controller: --run-id {ours} is not the configuration's run {theirs}: not writing \
                 into that run's {}; give --report for this one",
                path.display()
            );
        }
    }
}

fn main() -> ExitCode {
    signals::install();
    hil_common::link::init_logging();
    let args = Args::parse();
    let config_path = args.config.clone();
    let (config, process) = match load(&config_path).and_then(|mut c| {
        let process = settle(args, c.process.take())?;
        Ok((c, process))
    }) {
        Ok(c) => c,
        Err(e) => {
            eprintln!("controller: error: {e:#}");
            return ExitCode::from(exit::BAD_INPUT);
        }
    };
    let realtime = process.defence().apply(process.wake == Wake::Spin);
    for refused in &realtime.refused {
        eprintln!("controller: warning: refused: {refused}");
    }
    let options = NodeOptions {
        run_id: process.run_id.clone(),
        wake: process.wake,
        idle_check: Duration::from_millis(100),
        startup_timeout: Duration::from_secs_f64(process.startup_timeout_s),
        net: process.net.clone(),
        yield_when_spinning: yields(&realtime, process.plant_cpu),
    };
    let run_dir = process.report.as_deref().and_then(std::path::Path::parent);
    let mut report = match config.build(run_dir).and_then(|c| node::run(c, &options)) {
        Ok(r) => r,
        Err(
            e @ (node::NodeError::Build(_) | node::NodeError::Fmu(_) | node::NodeError::Abi { .. }),
        ) => {
            eprintln!("controller: error: {e}");
            return ExitCode::from(exit::BAD_INPUT);
        }
        Err(e) => {
            eprintln!("controller: error: {e}");
            return ExitCode::from(exit::IO);
        }
    };
    report.realtime = realtime;
    if let Some(path) = &process.report {
        let text = serde_json::to_string_pretty(&report).expect("report serializes");
        if let Err(e) = hil_common::files::write_atomic(path, (text + "\n").as_bytes()) {
            eprintln!("controller: error: cannot write {}: {e}", path.display());
            return ExitCode::from(exit::IO);
        }
    }
    exit_for(&report, &process)
}

/// Whether a spinning controller yields its CPU now and then: unless it owns an isolated CPU,
/// or is pinned to a CPU other than the plant's (then there is no plant to yield to).
fn yields(realtime: &hil_common::realtime::Applied, plant_cpu: Option<usize>) -> bool {
    let apart = realtime.cpu.is_some() && plant_cpu.is_some() && realtime.cpu != plant_cpu;
    !(realtime.owns_its_cpu() || apart)
}

/// The exit code and last words for how the run ended.
fn exit_for(report: &NodeReport, process: &ProcessConfig) -> ExitCode {
    match report.exit {
        Exit::PlantEnded => ExitCode::from(exit::OK),
        Exit::PlantLost => {
            eprintln!("controller: the plant process is gone (iceoryx2 dead-node detection, or its zenoh liveliness token); exiting after {} samples", report.samples);
            ExitCode::from(exit::PEER_LOST)
        }
        Exit::PlantNeverStarted => {
            eprintln!(
                "controller: no plant appeared for run {} within {} s",
                process.run_id, process.startup_timeout_s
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
        Exit::Failed => {
            eprintln!(
                "controller: failed: {}",
                report.failure.as_deref().unwrap_or("the controller failed")
            );
            ExitCode::from(exit::PEER_LOST)
        }
        Exit::Interrupted => {
            eprintln!("controller: interrupted after {} samples", report.samples);
            ExitCode::from(exit::INTERRUPTED)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::yields;
    use hil_common::realtime::Applied;

    #[test]
    fn a_spinner_yields_unless_it_owns_its_cpu_or_is_pinned_apart_from_the_plant() {
        let pinned = |cpu, cpu_isolated| Applied {
            cpu: Some(cpu),
            cpu_isolated,
            ..Applied::default()
        };
        assert!(yields(&Applied::default(), None), "unpinned");
        assert!(
            yields(&Applied::default(), Some(0)),
            "unpinned, the plant pinned"
        );
        assert!(yields(&pinned(1, false), None), "the plant may be anywhere");
        assert!(
            yields(&pinned(1, false), Some(1)),
            "sharing the plant's CPU"
        );
        assert!(!yields(&pinned(1, false), Some(0)), "pinned apart");
        assert!(!yields(&pinned(1, true), None), "alone on an isolated CPU");
    }
}
