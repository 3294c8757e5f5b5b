//! `hil`'s command line: the flags (clap) and, per command, the calls into the library and
//! what they print. `src/bin/hil.rs` is a thin main over [`main`].
//!
//! | module | commands |
//! |---|---|
//! | this one | the command tree, `fmu build`, `host-check` |
//! | `run` | `run` (also `--open-loop`), `check` |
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

mod offline_runs;
mod replay;
mod run;
mod sweeps;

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
    Simulate {
        /// Built-in scenario name (pendulum, pendulum-ls, msd) or a TOML file.
        #[arg(default_value = "pendulum")]
        scenario: String,
        /// Transport delay on the command, seconds.
        #[arg(long, default_value_t = 0.0)]
        delay: f64,
        /// Run length, seconds (default: the scenario's).
        #[arg(long)]
        duration: Option<f64>,
        /// Output folder (default: runs/simulate-<scenario>-<timestamp>).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Print the summary as JSON.
        #[arg(long)]
        json: bool,
        /// Override the scenario's training step: uniform (eq. 20) or membership (∂J/∂W_i).
        #[arg(long, value_parser = parser::<StepWeighting>(StepWeighting::NAMES))]
        step_weighting: Option<StepWeighting>,
    },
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
    Check {
        /// A run's report.json, or the run's folder.
        report: PathBuf,
        /// Largest allowed consumed_delay_s / allowed_delay_s (default 1; never the limit the
        /// report itself carries).
        #[arg(long)]
        max_fraction: Option<f64>,
        /// Largest allowed number of deadline misses (default: no limit).
        #[arg(long)]
        max_misses: Option<u64>,
        /// Largest allowed number of rejected (non-finite) commands (default 0).
        #[arg(long, value_name = "N", default_value_t = 0)]
        max_rejected: u64,
        /// Longest allowed stretch without a fresh command, seconds (default: the allowed delay).
        #[arg(long, value_name = "S")]
        max_open_loop: Option<f64>,
        /// Print the whole stored report, as `hil run` printed it, before the verdict.
        #[arg(long)]
        full: bool,
        /// Verify the folder's signature.json (hil run --sign-key) with this key file first:
        /// exit 2 if any file, the file list or the HMAC disagrees.
        #[arg(long, value_name = "FILE")]
        key: Option<PathBuf>,
        /// Also write the verdict as JUnit XML: one test case per gate, a failing one with its
        /// reason (a folder that cannot be judged: one erroring case).
        #[arg(long, value_name = "FILE")]
        junit: Option<PathBuf>,
    },
    /// Largest injected delay the live two-process loop survives, by bisection, beside the
    /// simulated maximum and the thesis's indirect estimate of the computational delay.
    #[command(name = "sweep-delay", after_help = EXIT_CODES)]
    SweepDelay {
        #[arg(default_value = "pendulum")]
        scenario: String,
        /// Probe in lock-step instead of real time (fast; then transport does not act on the loop).
        #[arg(long)]
        lockstep: bool,
        #[arg(long, default_value = "spin", value_parser = parser::<Wake>(Wake::NAMES))]
        wake: Wake,
        /// Seconds of each probe.
        #[arg(long, default_value_t = 40.0)]
        horizon: f64,
        /// Stop when the bracket is this narrow, seconds.
        #[arg(long, default_value_t = 5e-5)]
        tolerance: f64,
        /// Output folder for the probes (default: runs/sweep-<scenario>-<UTC time>).
        #[arg(long)]
        out: Option<PathBuf>,
        #[arg(long)]
        json: bool,
        /// Two-stage scenarios: also run the whole experiment (swing-up, catch, hold) live at the
        /// offline scan's edge and at the thesis's 14, 19 and 20 ms.
        #[arg(long)]
        two_stage: bool,
        /// Empty a non-empty --out folder first instead of refusing it.
        #[arg(long)]
        overwrite: bool,
        /// Sweep this command as the controller instead of the built-in one (as `hil run
        /// --controller-cmd`). A lock-step sweep writes budget.json for `hil run --budget`.
        #[arg(long, value_name = "CMD")]
        controller_cmd: Option<String>,
        /// A stable name for the --controller-cmd controller: a budget file swept with a name is
        /// matched by it, not by the exact command line, so flags can change without a new sweep
        /// (the user vouches that it is the same controller). 1-64 of [A-Za-z0-9_.-].
        #[arg(long, value_name = "NAME", requires = "controller_cmd", value_parser = controller_name)]
        controller_name: Option<String>,
        #[command(flatten)]
        net: Box<hil_net::NetArgs>,
    },
    /// Robustness map: the scenario at every point of a grid over its keys (`--vary KEY=SPEC`,
    /// SPEC `lo:hi:n`, `lo:hi:n:log` or `v1,v2,...`; KEY a dotted scenario key or `delay`), or
    /// of Monte-Carlo draws (`--samples`), each judged by the measure; points in parallel, each
    /// appended to sweep.csv as it ends; sweep.json, sweep.svg/png and sweep.html at the end.
    #[command(after_help = SWEEP_EXIT_CODES)]
    Sweep {
        /// Built-in scenario name or a TOML file (with --resume: optional, must match).
        #[arg(required_unless_present = "resume")]
        scenario: Option<String>,
        /// A key and its values, e.g. plant.a=100:200:11 (repeat it: two make a grid).
        #[arg(long, required_unless_present = "resume", value_name = "KEY=SPEC")]
        vary: Vec<crate::robustness::Vary>,
        /// max-delay (bisection, beside the point's analytic margin; the default), growth or
        /// outcome (both at --at-delay).
        #[arg(long, value_enum)]
        measure: Option<crate::robustness::Measure>,
        /// The delay `growth` and `outcome` are judged at, seconds (default 0).
        #[arg(long)]
        at_delay: Option<f64>,
        /// With --measure outcome: every point runs under this recorded real-time run's
        /// timing (each command at its recorded arrival, each recorded miss held; docs/replay.md),
        /// on top of --at-delay.
        #[arg(long, value_name = "RUN_DIR")]
        timing_from: Option<PathBuf>,
        /// Draw N Monte-Carlo points from the keys' ranges (lo:hi, lo:hi:log) and lists instead
        /// of the grid.
        #[arg(long, value_name = "N")]
        samples: Option<usize>,
        /// The seed of the draws: point i depends on (seed, i) only.
        #[arg(long, default_value_t = 0, requires = "samples")]
        seed: u64,
        /// Compute only the points whose index is K-1 modulo N (join the parts with hil
        /// sweep-merge).
        #[arg(long, value_name = "K/N")]
        shard: Option<crate::robustness::Shard>,
        /// Finish the interrupted sweep in DIR: its definition is read from there and its
        /// finished points are kept.
        #[arg(long, value_name = "DIR", conflicts_with_all = ["out", "overwrite"])]
        resume: Option<PathBuf>,
        /// Worker threads (default: all cores).
        #[arg(long, default_value_t = 0)]
        jobs: usize,
        /// Output folder (default: runs/robustness-<scenario>-<UTC time>); new or empty.
        #[arg(long)]
        out: Option<PathBuf>,
        /// Empty a non-empty --out folder first instead of refusing it.
        #[arg(long)]
        overwrite: bool,
        #[arg(long)]
        json: bool,
    },
    /// Join the folders of one sweep's shards (or partial runs) into its whole map: every point
    /// must be in one of them.
    #[command(name = "sweep-merge", after_help = SWEEP_EXIT_CODES)]
    SweepMerge {
        /// The sweep folders.
        #[arg(required = true)]
        dirs: Vec<PathBuf>,
        /// Output folder; new or empty.
        #[arg(long)]
        out: PathBuf,
        /// Empty a non-empty --out folder first instead of refusing it.
        #[arg(long)]
        overwrite: bool,
        #[arg(long)]
        json: bool,
    },
    /// Qualify this machine for a loop period: wake-up latency per CPU on absolute timers
    /// (cyclictest-style), the periods per hour the host alone would make late, and the host's
    /// setup. Exit 0 if the period is servable within the miss budget, 1 if not.
    #[command(name = "host-check", after_help = EXIT_CODES)]
    HostCheck {
        /// The loop period, seconds (in [1e-5, 1)).
        #[arg(long, default_value_t = 1e-3)]
        period: f64,
        /// Seconds to measure on each CPU (two periods to 3600).
        #[arg(long, default_value_t = crate::host_check::DEFAULT_DURATION_S)]
        duration: f64,
        /// CPUs to measure on, e.g. 0,1 (default: every online CPU).
        #[arg(long, value_delimiter = ',')]
        cpus: Vec<usize>,
        /// sleep-spin (the plant's own wait) or sleep (cyclictest's clock_nanosleep).
        #[arg(long, value_enum, default_value = "sleep-spin")]
        method: crate::host_check::Method,
        /// Late periods per hour allowed (default: one in 10 000 periods).
        #[arg(long)]
        miss_budget: Option<f64>,
        #[arg(long)]
        json: bool,
    },
    /// Identify the initial FNN model as the scenario says (the rig's step experiment or a sine
    /// excitation) and print each rule's least-squares fit and residuals beside Table 3-2.
    #[command(after_help = EXIT_CODES)]
    Identify {
        #[arg(default_value = "rig")]
        scenario: String,
        #[arg(long)]
        json: bool,
    },
    /// FMU tools.
    Fmu {
        #[command(subcommand)]
        action: FmuAction,
    },
    /// Delay budget: analytic delay margin and simulated maximum delay beside the thesis's figures.
    #[command(after_help = EXIT_CODES)]
    Margin {
        #[arg(default_value = "pendulum")]
        scenario: String,
        /// Print the result as JSON.
        #[arg(long)]
        json: bool,
        /// Override the scenario's training step: uniform (eq. 20) or membership (∂J/∂W_i).
        #[arg(long, value_parser = parser::<StepWeighting>(StepWeighting::NAMES))]
        step_weighting: Option<StepWeighting>,
    },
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

/// Loads a scenario, with the training step overridden if asked.
fn load_bench(
    scenario: &str,
    weighting: Option<StepWeighting>,
) -> Result<ResolvedScenario, String> {
    let mut resolved = ResolvedScenario::load(scenario).map_err(|e| e.to_string())?;
    if let Some(w) = weighting {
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

/// `hil host-check`: measure, print or emit JSON, exit by the verdict.
fn host_check(options: crate::host_check::HostCheckOptions, json: bool) -> ExitCode {
    if let Err(e) = crate::host_check::check(&options) {
        return bad_input(e);
    }
    let check = crate::host_check::run(&options);
    match json {
        true => println!(
            "{}",
            serde_json::to_string_pretty(&check).expect("serializes")
        ),
        false => crate::host_check::print(&check),
    }
    if signals::stop_requested() {
        eprintln!("interrupted: the figures cover only the wake-ups measured before the signal");
        return ExitCode::from(exit::INTERRUPTED);
    }
    ExitCode::from(if check.servable {
        exit::OK
    } else {
        exit::CHECK_FAILED
    })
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
    let cli = Cli::parse();
    match cli.command {
        Command::Run(args) => run(*args),
        Command::Replay(args) => replay(*args),
        Command::Export(args) => export(args),
        Command::Fmu {
            action: FmuAction::Build { out, test_fmus },
        } => fmu_build(out, test_fmus),
        Command::Identify { scenario, json } => identify(&scenario, json),
        Command::Check {
            report,
            max_fraction,
            max_misses,
            max_rejected,
            max_open_loop,
            full,
            key,
            junit,
        } => check(
            &report,
            crate::rejudge::Asked {
                max_fraction,
                max_misses,
                max_rejected,
                max_open_loop_s: max_open_loop,
            },
            full,
            key.as_deref(),
            junit.as_deref(),
        ),
        Command::HostCheck {
            period,
            duration,
            cpus,
            method,
            miss_budget,
            json,
        } => host_check(
            crate::host_check::HostCheckOptions {
                period_s: period,
                duration_s: duration,
                cpus,
                method,
                miss_budget_per_hour: miss_budget
                    .unwrap_or_else(|| crate::host_check::default_miss_budget(period)),
            },
            json,
        ),
        Command::Sweep {
            scenario,
            vary,
            measure,
            at_delay,
            timing_from,
            samples,
            seed,
            shard,
            resume,
            jobs,
            out,
            overwrite,
            json,
        } => {
            let request = SweepRequest {
                scenario,
                vary,
                measure,
                at_delay,
                timing_from,
                samples: samples.map(|count| crate::robustness::Sampling { count, seed }),
                shard,
            };
            match sweep_options(request, resume, out, jobs) {
                Ok(options) => robustness(options, overwrite, json),
                Err(e) => bad_input(e),
            }
        }
        Command::SweepMerge {
            dirs,
            out,
            overwrite,
            json,
        } => sweep_merge(&dirs, &out, overwrite, json),
        Command::SweepDelay {
            scenario,
            lockstep,
            wake,
            horizon,
            tolerance,
            out,
            json,
            two_stage,
            overwrite,
            controller_cmd,
            controller_name,
            net,
        } => sweep(
            &scenario,
            out,
            overwrite,
            json,
            crate::sweep::SweepOptions {
                lockstep,
                wake,
                horizon_s: horizon,
                tolerance_s: tolerance,
                out: PathBuf::new(),
                progress: !json,
                two_stage,
                controller_cmd,
                controller_name,
                net: match plant_net(&net) {
                    Ok(net) => net,
                    Err(e) => return bad_input(e),
                },
            },
        ),
        Command::Simulate {
            scenario,
            delay,
            duration,
            out,
            json,
            step_weighting,
        } => simulate(&scenario, delay, duration, out, json, step_weighting),
        Command::Margin {
            scenario,
            json,
            step_weighting,
        } => margin_command(&scenario, json, step_weighting),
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
