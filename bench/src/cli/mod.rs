//! `hil`'s command line: the flags (clap) and, per command, the calls into the library and
//! what they print. Each command is an `Args` struct with an `execute`; [`main`] dispatches. `src/bin/hil.rs` is a thin main over [`main`].
//!
//! | module | commands |
//! |---|---|
//! | this one | the command tree, `fmu build` |
//! | `run` | `run` (also `--open-loop`), `check` |
//! | `host` | `host-check` |
//! | `replay` | `replay`, `export` |
//! | `offline_runs` | `simulate`, `margin`, `identify` |
//! | `sweeps` | `sweep-delay`, `sweep`, `sweep-merge` |

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};

use crate::budget::{self, Budget};
use crate::live::{self, Limits, RunOptions};
use crate::offline;
use crate::report::BudgetReport;
use crate::simulate::LoopOptions;
use crate::ResolvedScenario;
use controller::node::Wake;
use fnn::train::StepWeighting;
use hil_common::{exit, signals};

mod host;
mod offline_runs;
mod replay;
mod run;
mod sweeps;

use host::*;
use offline_runs::*;
use replay::*;
use run::*;
use sweeps::*;

const EXIT_CODES: &str =
    "Exit codes: 0 success or pass; 1 a check failed (budget, misses, rejected commands, open-loop \
time, outcome; the loop diverged in simulate; margin established no budget); 2 bad input \
(scenario, flags, a run folder whose files disagree); 3 IPC or recordings could not be written; \
4 the plant or the controller died, stopped answering, never started or never closed the loop; \
130 interrupted (SIGINT or SIGTERM).";

#[derive(Parser)]
#[command(name = "hil", version, about = "Hardware-in-the-loop bench for the adaptive TS-type FNN controller", after_help = EXIT_CODES)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

const SWEEP_EXIT_CODES: &str = "Exit codes: 0 done (points without a figure are listed in \
sweep.csv's failure column); 2 bad input (flags, a point's scenario, an --out folder not empty, a \
--resume folder or merge input of another sweep, an incomplete merge); 3 a file could not be \
written; 130 interrupted (the finished points stay in sweep.csv: --resume DIR finishes it).";

const RUN_EXIT_CODES: &str = "Exit codes: 0 pass; 1 the run failed its check (budget, misses, \
rejected commands, open-loop time, outcome, the controller's own exit) or the plant diverged; 2 bad input (scenario, flags, an --out folder in use or not \
empty, files of another run); 3 IPC or recordings could not be written; 4 the plant or the \
controller died, stopped answering, never started or never closed the loop in the warm-up \
(report.json from what reached disk); 130 \
interrupted (report.json marked interrupted).";

#[derive(Subcommand)]
enum Command {
    /// Run the closed loop offline in one process, with an optional transport delay on u.
    #[command(after_help = EXIT_CODES)]
    Simulate(SimulateArgs),
    /// Two-process HIL run over iceoryx2: plant-sim and controller as OS processes, every sample's
    /// delay measured and held against the loop's delay budget.
    #[command(after_help = RUN_EXIT_CODES)]
    Run(Box<RunArgs>),
    /// Re-run a recorded real-time run in lock-step under its recorded timing and compare it
    /// with the recording bit for bit; or ask "what if" with the timing made worse.
    #[command(after_help = REPLAY_EXIT_CODES)]
    Replay(Box<ReplayArgs>),
    /// Write a run folder in a format other tools open: `--mcap FILE` for Foxglove and the MCAP
    /// tools. Exit 0 written, 2 not a run folder (or FILE exists), 3 FILE could not be written.
    Export(ExportArgs),
    /// CI delay-margin gate on a report.json: exit 0 on pass, 1 on a violation, 2 on bad input.
    #[command(after_help = EXIT_CODES)]
    Check(CheckArgs),
    /// Largest injected delay the live two-process loop survives, by bisection, beside the
    /// simulated maximum and the thesis's indirect estimate of the computational delay.
    #[command(name = "sweep-delay", after_help = EXIT_CODES)]
    SweepDelay(Box<SweepDelayArgs>),
    /// Robustness map: the scenario at every point of a grid over its keys (`--vary KEY=SPEC`,
    /// SPEC `lo:hi:n`, `lo:hi:n:log` or `v1,v2,...`; KEY a dotted scenario key or `delay`), or
    /// of Monte-Carlo draws (`--samples`), each judged by the measure; points in parallel, each
    /// appended to sweep.csv as it ends; sweep.json, sweep.svg/png and sweep.html at the end.
    #[command(after_help = SWEEP_EXIT_CODES)]
    Sweep(Box<SweepArgs>),
    /// Join the folders of one sweep's shards (or partial runs) into its whole map: every point
    /// must be in one of them.
    #[command(name = "sweep-merge", after_help = SWEEP_EXIT_CODES)]
    SweepMerge(SweepMergeArgs),
    /// Qualify this machine for a loop period: wake-up latency per CPU on absolute timers
    /// (cyclictest-style), the periods per hour the host alone would make late, and the host's
    /// setup. Exit 0 if the period is servable within the miss budget, 1 if not.
    #[command(name = "host-check", after_help = EXIT_CODES)]
    HostCheck(HostCheckArgs),
    /// Identify the initial FNN model as the scenario says (the rig's step experiment or a sine
    /// excitation) and print each rule's least-squares fit and residuals beside Table 3-2.
    #[command(after_help = EXIT_CODES)]
    Identify(IdentifyArgs),
    /// FMU tools.
    Fmu {
        #[command(subcommand)]
        action: FmuAction,
    },
    /// Delay budget: analytic delay margin and simulated maximum delay beside the thesis's figures.
    #[command(after_help = EXIT_CODES)]
    Margin(MarginArgs),
}

/// A clap parser for a library enum that lists its names (the libraries know no clap).
fn parser<T>(names: [&'static str; 2]) -> impl clap::builder::TypedValueParser<Value = T>
where
    T: std::str::FromStr + Clone + Send + Sync + 'static,
{
    use clap::builder::TypedValueParser as _;
    clap::builder::PossibleValuesParser::new(names)
        .try_map(|s: String| s.parse::<T>().map_err(|_| "not one of the listed names"))
}

/// Loads a scenario, with the training step overridden or a controller FMU in place if asked.
fn load_bench(
    scenario: &str,
    choice: &offline_runs::ControllerChoice,
) -> Result<ResolvedScenario, String> {
    let fmu = choice.controller_fmu.as_deref();
    let mut resolved = ResolvedScenario::load_with(scenario, fmu).map_err(|e| e.to_string())?;
    if let Some(w) = choice.step_weighting {
        resolved.config.train.weighting = w;
    }
    Ok(resolved)
}

#[derive(Subcommand)]
enum FmuAction {
    /// Pack the pendulum FMUs (FMI 2.0 and 3.0 Co-Simulation) from the built library and the
    /// generated modelDescription.xml, into target/fmu/ unless --out says otherwise.
    Build {
        #[arg(long)]
        out: Option<PathBuf>,
        /// Also pack the test-only FMUs (pendulum-faulty-fmi2/3.fmu: `fail_at` fault injection),
        /// which the public ones do not have.
        #[arg(long)]
        test_fmus: bool,
    },
}

fn bad_input(message: impl std::fmt::Display) -> ExitCode {
    eprintln!("error: {message}");
    ExitCode::from(exit::BAD_INPUT)
}

/// `hil`'s main: parses the command line and runs the command.
pub fn main() -> ExitCode {
    // `hil ... | head` ends quietly, as Unix tools do, instead of panicking on a closed stdout.
    // SAFETY: restoring the default disposition of SIGPIPE before any thread starts.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    signals::install();
    hil_common::link::init_logging();
    match Cli::parse().command {
        Command::Run(args) => run(*args),
        Command::Replay(args) => replay(*args),
        Command::Export(args) => export(args),
        Command::Fmu {
            action: FmuAction::Build { out, test_fmus },
        } => fmu_build(out, test_fmus),
        Command::Identify(args) => args.execute(),
        Command::Check(args) => args.execute(),
        Command::HostCheck(args) => args.execute(),
        Command::Sweep(args) => args.execute(),
        Command::SweepMerge(args) => args.execute(),
        Command::SweepDelay(args) => args.execute(),
        Command::Simulate(args) => args.execute(),
        Command::Margin(args) => args.execute(),
    }
}

/// `hil fmu build`: packs the project's FMUs.
fn fmu_build(out: Option<PathBuf>, test_fmus: bool) -> ExitCode {
    let dir = out.unwrap_or_else(crate::fmu_build::default_dir);
    let built = crate::fmu_build::build(&dir).and_then(|mut paths| {
        if test_fmus {
            paths.extend(crate::fmu_build::build_test_fmus(&dir)?);
        }
        Ok(paths)
    });
    match built {
        Ok(paths) => {
            for p in paths {
                println!("wrote {}", p.display());
            }
            ExitCode::SUCCESS
        }
        Err(e @ crate::fmu_build::FmuBuildError::MissingLibrary { .. }) => bad_input(e),
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(exit::IO)
        }
    }
}
