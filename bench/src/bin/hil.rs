//! `hil`: the bench's command line. Thin: all work is in the `hil` library.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};

use controller::node::Wake;
use fnn::train::StepWeighting;
use hil::budget::{self, Budget};
use hil::live::{self, Limits, RunOptions};
use hil::offline;
use hil::report::BudgetReport;
use hil::simulate::LoopOptions;
use hil::ResolvedScenario;
use hil_common::{exit, signals};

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

/// `hil run`'s flags.
#[derive(clap::Args)]
struct RunArgs {
    #[arg(default_value = "pendulum")]
    scenario: String,
    /// Wait for each command instead of pacing in real time (deterministic, for CI).
    #[arg(long)]
    lockstep: bool,
    /// Run length, seconds (default: the scenario's; at least two periods, at most 1e7).
    #[arg(long)]
    duration: Option<f64>,
    /// Sampling period, seconds (default: the scenario's; in [1e-5, 1)).
    #[arg(long)]
    period: Option<f64>,
    /// Extra delay on every command at the plant, seconds (the thesis's "Integer Delay"; in
    /// [0, min(10, duration)]).
    #[arg(long, default_value_t = 0.0)]
    inject_delay: f64,
    /// Controller wake-up: spin (lowest latency) or event (no busy core).
    #[arg(long, default_value = "spin", value_parser = parser::<Wake>(Wake::NAMES))]
    wake: Wake,
    /// Output folder (default: runs/<scenario>-<UTC time>); it must be empty or new.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Empty a non-empty --out folder first instead of refusing it.
    #[arg(long)]
    overwrite: bool,
    /// Fail when the consumed delay exceeds this fraction of the allowed delay.
    #[arg(long, default_value_t = 1.0)]
    max_fraction: f64,
    /// Fail when there are more deadline misses than this.
    #[arg(long)]
    max_misses: Option<u64>,
    /// Fail when more commands than this were rejected (non-finite; default 0).
    #[arg(long, value_name = "N", default_value_t = 0)]
    max_rejected: u64,
    /// Fail when a stretch of samples without a fresh command (missed, late, rejected, held)
    /// lasts longer than this, seconds (default: the budget's allowed delay; in (0, 1e7]).
    #[arg(long, value_name = "S")]
    max_open_loop: Option<f64>,
    /// Real time: periods the controller must answer in time, in a row, before t = 0 (the
    /// warm-up; 0 to 1000000, 0 starts the clock when the controller subscribes).
    #[arg(long, value_name = "N", default_value_t = plant_sim::config::default_warmup_periods(),
          value_parser = clap::value_parser!(u64).range(0..=plant_sim::config::MAX_WARMUP_PERIODS))]
    warmup_periods: u64,
    /// Replace the plant live at this time (s, inside the run), handing the state over at a
    /// sample boundary.
    #[arg(long, requires = "swap_to")]
    swap_at: Option<f64>,
    /// What to swap to: a scenario (name or TOML) or, for an FMU scenario, a .fmu file.
    #[arg(long, requires = "swap_at")]
    swap_to: Option<String>,
    /// No controller: drive the plant with the scenario's [open_loop] input and record every
    /// mapped state and derivative (check an FMU before wiring it into a loop).
    #[arg(long)]
    open_loop: bool,
    /// Run plant and controller under SCHED_FIFO at this priority (1-99; needs root or
    /// CAP_SYS_NICE). Use it with --wake event: a spinning loop is throttled by the kernel.
    #[arg(long, value_parser = clap::value_parser!(u8).range(1..=99))]
    rt_priority: Option<u8>,
    /// Pin the plant and the controller to these two CPUs (`sched_setaffinity`), e.g. `0,1`;
    /// implies --lock-memory. Pinned alone on an isolated CPU, a spinning controller never
    /// yields. A --controller-cmd controller is pinned before its command starts.
    #[arg(long, value_name = "PLANT,CONTROLLER", value_parser = parse_cpu_pair)]
    cpus: Option<[usize; 2]>,
    /// Lock (mlockall) and prefault both processes' stack and heap before the first sample;
    /// refused, and said so, unless the memory-lock limit is unlimited or they hold
    /// CAP_IPC_LOCK.
    #[arg(long)]
    lock_memory: bool,
    /// Seconds of host baseline before a real-time run: the plant's wake-ups alone, at its
    /// period, CPU and priority (host_baseline.json, `host_late_expected`); 0 for none; up to 60.
    #[arg(long, value_name = "S", default_value_t = live::DEFAULT_HOST_BASELINE_S)]
    host_baseline: f64,
    /// Run this command as the controller instead of the built-in one (through `sh -c`; wire
    /// ABI v1, docs/wire.md). It is told the run in HIL_* environment variables; its output
    /// goes to controller.log. Needs a delay budget: --allowed-delay or `[external] gain`.
    #[arg(long, value_name = "CMD")]
    controller_cmd: Option<String>,
    /// A stable name for the --controller-cmd controller: a budget file swept with a name is
    /// matched by it, not by the exact command line, so flags can change without a new sweep
    /// (the user vouches that it is the same controller). 1-64 of [A-Za-z0-9_.-].
    #[arg(long, value_name = "NAME", requires = "controller_cmd", value_parser = controller_name)]
    controller_name: Option<String>,
    /// The delay budget of a --controller-cmd controller, seconds, as the user states it.
    #[arg(
        long,
        value_name = "S",
        requires = "controller_cmd",
        conflicts_with = "budget"
    )]
    allowed_delay: Option<f64>,
    /// The delay budget measured by `hil sweep-delay --lockstep` (its budget.json, or the sweep's
    /// folder) for this scenario, period and controller.
    #[arg(long, value_name = "FILE")]
    budget: Option<PathBuf>,
    /// Print report.json instead of the human report.
    #[arg(long)]
    json: bool,
    /// Sign the run folder with this key file (16 bytes to 64 KiB): signature.json holds every
    /// file's SHA-256 and an HMAC-SHA256 over them; `hil check --key FILE` verifies it.
    #[arg(long, value_name = "FILE")]
    sign_key: Option<PathBuf>,
    /// Start the built-in controller through this command prefix, e.g. `ip netns exec B` or
    /// `ssh B` (with --transport zenoh; the run folder must be the same path there).
    #[arg(long, value_name = "PREFIX", conflicts_with = "controller_cmd")]
    controller_via: Option<String>,
    /// `remote`: start no controller; the plant waits up to 300 s for one started by hand (the
    /// command to run is printed). `built-in` (the default) starts the project's.
    #[arg(long, value_parser = ["built-in", "remote"], default_value = "built-in",
          conflicts_with_all = ["controller_cmd", "controller_via"])]
    controller: String,
    /// zenoh: the endpoint the controller connects to, e.g. tcp/10.0.0.1:7447 when the plant
    /// listens on tcp/0.0.0.0:7447 (default: the plant's --listen endpoints); repeatable.
    #[arg(long, value_name = "ENDPOINT")]
    controller_connect: Vec<String>,
    /// zenoh mutual TLS: the built-in controller's own certificate (PEM, signed by --tls-ca),
    /// with --controller-tls-key; it then asks the plant for its certificate's name. Without
    /// it the controller gets the plant's certificate.
    #[arg(long, value_name = "FILE", requires = "controller_tls_key")]
    controller_tls_cert: Option<PathBuf>,
    /// zenoh mutual TLS: the built-in controller's private key (PEM).
    #[arg(long, value_name = "FILE", requires = "controller_tls_cert")]
    controller_tls_key: Option<PathBuf>,
    #[command(flatten)]
    net: hil_net::NetArgs,
    #[command(flatten)]
    faults: plant_sim::link_faults::FaultArgs,
}

/// `--cpus PLANT,CONTROLLER`: two CPU numbers.
fn parse_cpu_pair(text: &str) -> Result<[usize; 2], String> {
    match hil_common::realtime::parse_cpu_list(text)?[..] {
        [plant, controller] if text.matches(',').count() == 1 => Ok([plant, controller]),
        _ => Err(format!(
            "expected two CPU numbers, the plant's and the controller's (e.g. 0,1), got `{text}`"
        )),
    }
}

/// The plant's zenoh session from the flags: a loopback port of its own when zenoh is asked
/// for without endpoints.
/// `--controller-name`: 1-64 of [A-Za-z0-9_.-], as scenario names.
fn controller_name(name: &str) -> Result<String, String> {
    match hil_common::bounds::is_scenario_name(name) {
        true => Ok(name.to_owned()),
        false => Err("expected 1 to 64 of A-Z a-z 0-9 _ . -".into()),
    }
}

fn plant_net(args: &hil_net::NetArgs) -> Result<Option<hil_net::NetOptions>, String> {
    let mut args = args.clone();
    if args.transport == hil_net::Transport::Zenoh
        && args.listen.is_empty()
        && args.connect.is_empty()
    {
        args.listen = vec![hil_net::loopback_endpoint().map_err(|e| e.to_string())?];
    }
    args.options().map_err(|e| e.to_string())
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
        vary: Vec<hil::robustness::Vary>,
        /// max-delay (bisection, beside the point's analytic margin; the default), growth or
        /// outcome (both at --at-delay).
        #[arg(long, value_enum)]
        measure: Option<hil::robustness::Measure>,
        /// The delay `growth` and `outcome` are judged at, seconds (default 0).
        #[arg(long)]
        at_delay: Option<f64>,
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
        shard: Option<hil::robustness::Shard>,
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
        #[arg(long, default_value_t = hil::host_check::DEFAULT_DURATION_S)]
        duration: f64,
        /// CPUs to measure on, e.g. 0,1 (default: every online CPU).
        #[arg(long, value_delimiter = ',')]
        cpus: Vec<usize>,
        /// sleep-spin (the plant's own wait) or sleep (cyclictest's clock_nanosleep).
        #[arg(long, value_enum, default_value = "sleep-spin")]
        method: hil::host_check::Method,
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
fn host_check(options: hil::host_check::HostCheckOptions, json: bool) -> ExitCode {
    if let Err(e) = hil::host_check::check(&options) {
        return bad_input(e);
    }
    let check = hil::host_check::run(&options);
    match json {
        true => println!(
            "{}",
            serde_json::to_string_pretty(&check).expect("serializes")
        ),
        false => hil::host_check::print(&check),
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

fn main() -> ExitCode {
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
        } => check(
            &report,
            hil::rejudge::Asked {
                max_fraction,
                max_misses,
                max_rejected,
                max_open_loop_s: max_open_loop,
            },
            full,
            key.as_deref(),
        ),
        Command::HostCheck {
            period,
            duration,
            cpus,
            method,
            miss_budget,
            json,
        } => host_check(
            hil::host_check::HostCheckOptions {
                period_s: period,
                duration_s: duration,
                cpus,
                method,
                miss_budget_per_hour: miss_budget
                    .unwrap_or_else(|| hil::host_check::default_miss_budget(period)),
            },
            json,
        ),
        Command::Sweep {
            scenario,
            vary,
            measure,
            at_delay,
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
                samples: samples.map(|count| hil::robustness::Sampling { count, seed }),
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
            hil::sweep::SweepOptions {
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
    let dir = out.unwrap_or_else(hil::fmu_build::default_dir);
    let built = hil::fmu_build::build(&dir).and_then(|mut paths| {
        if test_fmus {
            paths.extend(hil::fmu_build::build_test_fmus(&dir)?);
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
        Err(e @ hil::fmu_build::FmuBuildError::MissingLibrary { .. }) => bad_input(e),
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(exit::IO)
        }
    }
}

/// `hil simulate`: one offline closed-loop run.
fn simulate(
    scenario: &str,
    delay: f64,
    duration: Option<f64>,
    out: Option<PathBuf>,
    json: bool,
    step_weighting: Option<StepWeighting>,
) -> ExitCode {
    let delay_max = hil_common::bounds::DELAY_MAX_S;
    if let Err(e) = hil_common::bounds::within("--delay", delay, 0.0, delay_max) {
        return bad_input(e);
    }
    let resolved = match load_bench(scenario, step_weighting) {
        Ok(b) => b,
        Err(e) => return bad_input(e),
    };
    let mut options = LoopOptions::from_bench(&resolved, delay);
    if let Some(d) = duration {
        options.duration_s = d;
    }
    let timing = hil_common::bounds::Timing {
        period_s: resolved.scenario.run.period_s,
        duration_s: options.duration_s,
        inject_delay_s: delay,
        swap_at_s: None,
    };
    let flags = hil_common::bounds::TimingFlags {
        inject_delay: "--delay",
        ..hil_common::bounds::TimingFlags::CLI
    };
    if let Err(e) = timing.check(&flags) {
        return bad_input(e);
    }
    let samples_max = hil_common::bounds::OFFLINE_SAMPLES_MAX;
    if options.duration_s / resolved.scenario.run.period_s > samples_max {
        return bad_input(format!(
            "--duration: hil simulate keeps its trajectory in memory, at most {} periods \
             ({} s at this period); `hil run --lockstep` streams longer runs to disk",
            hil_common::bounds::num(samples_max),
            hil_common::bounds::num(samples_max * resolved.scenario.run.period_s)
        ));
    }
    let out = out.unwrap_or_else(|| {
        offline::default_out_dir(&format!("simulate-{}", resolved.scenario.name))
    });
    let (summary, warnings) = match offline::simulate(&resolved, &options, &out) {
        Ok(r) => r,
        Err(e @ offline::OutputError::Plant(_)) => return bad_input(e),
        Err(e) => {
            eprintln!("error: {e}");
            return ExitCode::from(exit::IO);
        }
    };
    for w in warnings {
        eprintln!("warning: {w}");
    }
    if json {
        println!(
            "{}",
            serde_json::to_string_pretty(&summary).expect("summary serializes")
        );
    } else {
        print_summary(&summary);
    }
    if summary.diverged || summary.failure.is_some() {
        ExitCode::from(exit::CHECK_FAILED)
    } else {
        ExitCode::SUCCESS
    }
}

/// `hil margin`: the delay budget.
fn margin_command(scenario: &str, json: bool, step_weighting: Option<StepWeighting>) -> ExitCode {
    let resolved = match load_bench(scenario, step_weighting) {
        Ok(b) => b,
        Err(e) => return bad_input(e),
    };
    match budget::establish(&resolved) {
        Ok(budget) => {
            if json {
                println!(
                    "{}",
                    serde_json::to_string_pretty(&budget).expect("budget serializes")
                );
            } else {
                print_budget(&budget);
            }
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("error: {e}");
            match e {
                budget::BudgetError::Interrupted => ExitCode::from(exit::INTERRUPTED),
                _ => ExitCode::from(exit::CHECK_FAILED),
            }
        }
    }
}

fn print_summary(s: &offline::Summary) {
    println!(
        "scenario {}  delay {:.4} s  period {} s  {} samples  plant: {}",
        s.scenario, s.delay_s, s.period_s, s.samples, s.plant
    );
    println!(
        "  outcome: {}",
        if s.diverged {
            "DIVERGED"
        } else if s.failure.is_some() {
            "ended early"
        } else {
            "completed"
        }
    );
    for (i, name) in s.state_names.iter().enumerate() {
        println!(
            "  {name:>10}: start {:+.4}  final {:+.3e}  max|.| last 1 s {:.3e}",
            s.initial_state[i], s.final_state[i], s.last_second_max_abs[i]
        );
    }
    if let Some(t) = s.settled_1e3_s {
        println!("  settled below 1e-3 from t = {t:.3} s");
    }
    if let (Some(e), Some(w)) = (s.tracking_rms_error, s.tracking_window_s) {
        println!("  tracking RMS error over [{}, {}] s: {e:.3e}", w[0], w[1]);
    }
    println!(
        "  trainings {}  placements {}  refused placements {}  held commands {}",
        s.trainings, s.placements, s.placement_failures, s.held_commands
    );
    println!("  final K = {:?}", s.final_gain);
    if let Some(st) = &s.stages {
        hil::timeline::print_timeline(st);
    }
    for f in &s.files {
        println!("  wrote {f}");
    }
}

fn fmt_opt(v: Option<f64>, digits: usize) -> String {
    v.map_or("none".into(), |v| format!("{v:.digits$}"))
}

fn print_budget(b: &Budget) {
    println!("delay budget of scenario {}", b.scenario);
    println!(
        "  design gain K = {:?} (plant linearized at the equilibrium)",
        b.design_gain
    );
    println!("  {:<38} {:>12}", "", "delay (s)");
    println!(
        "  {:<38} {:>12}  (crossover {} rad/s, PM {} rad)",
        "analytic delay margin PM/ω",
        fmt_opt(b.analytic_delay_margin_s, 6),
        fmt_opt(b.crossover_rad_s, 4),
        fmt_opt(b.phase_margin_rad, 5)
    );
    if b.initial_is_identified {
        println!(
            "  {:<38} {:>12}  (K = {:?} placed on W(0) at x = 0)",
            "analytic margin, identified model",
            fmt_opt(b.identified_delay_margin_s, 6),
            b.identified_gain
        );
    }
    println!(
        "  {:<38} {:>12.6}  (first unstable {:.6}, period {} s adds ≈ h/2 = {} s)",
        "simulated max delay (adaptive loop)",
        b.simulated_max_delay_s,
        b.simulated_first_unstable_s,
        b.period_s,
        b.sampling_delay_s
    );
    if let (Some(s), Some(u)) = (b.thesis_stable_s, b.thesis_unstable_s) {
        println!("  {:<38} {:>12}  stable, {u} unstable", "thesis (trial)", s);
        println!(
            "  simulated maximum inside the thesis bracket: {}",
            if b.within_thesis_bracket == Some(true) {
                "yes"
            } else {
                "NO"
            }
        );
    }
    println!("  criterion: {}", b.criterion);
    println!(
        "  {} small-signal runs of {} s, window {:.3} s, training step {}",
        b.evaluations.len(),
        b.horizon_s,
        b.window_s,
        match b.step_weighting {
            StepWeighting::Uniform => "uniform (eq. 20)",
            StepWeighting::Membership => "membership-weighted",
        }
    );
    if let Some(c) = &b.two_stage {
        println!(
            "  {:<38} {:>12.6}  (first failing {}; scan of {} offline runs of the whole experiment, step {} s)",
            "two-stage run (swing-up, catch, hold)",
            c.max_delay_s,
            fmt_opt(c.first_failing_s, 6),
            c.evaluations.len(),
            c.step_s
        );
        if !c.held_above_first_failure_s.is_empty() {
            println!(
                "  {:<38} {:?}",
                "  (ragged edge: held again at)", c.held_above_first_failure_s
            );
        }
        println!("  criterion: {}", c.criterion);
    }
}

fn identify(scenario: &str, json: bool) -> ExitCode {
    let resolved = match ResolvedScenario::load(scenario) {
        Ok(b) => b,
        Err(e) => return bad_input(e),
    };
    let Some(identification) = offline::identification(&resolved) else {
        return bad_input(format!(
            "scenario {} takes W(0) from a table: nothing to identify (use controller.initial.steps \
             or controller.initial.least-squares)",
            resolved.scenario.name
        ));
    };
    if json {
        println!(
            "{}",
            serde_json::to_string_pretty(&identification).expect("identification serializes")
        );
    } else {
        offline::print_identification(&resolved.scenario.name, &identification);
    }
    ExitCode::SUCCESS
}

fn run_exit_code(report: &live::Report) -> u8 {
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

/// `hil run`: validate, claim the folder, compute the budget, run, report.
fn run(args: RunArgs) -> ExitCode {
    if args.open_loop {
        return run_open_loop(
            &args.scenario,
            args.duration,
            args.period,
            args.out,
            args.json,
        );
    }
    let resolved = match ResolvedScenario::load(&args.scenario) {
        Ok(b) => b,
        Err(e) => return bad_input(e),
    };
    let options = RunOptions {
        lockstep: args.lockstep,
        duration_s: args.duration,
        period_s: args.period,
        inject_delay_s: args.inject_delay,
        initial_state: None,
        wake: args.wake,
        out: args
            .out
            .unwrap_or_else(|| offline::default_out_dir(&resolved.scenario.name)),
        overwrite: args.overwrite,
        limits: Limits {
            max_fraction: args.max_fraction,
            max_misses: args.max_misses,
            max_rejected: args.max_rejected,
            max_open_loop_s: args.max_open_loop,
        },
        plots: true,
        quiet: false,
        swap: args.swap_at.zip(args.swap_to),
        ideal_sensor: false,
        rt_priority: args.rt_priority,
        cpus: args.cpus,
        lock_memory: args.lock_memory,
        host_baseline_s: args.host_baseline,
        controller_cmd: args.controller_cmd.clone(),
        controller_name: args.controller_name.clone(),
        net: match plant_net(&args.net) {
            Ok(net) => net,
            Err(e) => return bad_input(e),
        },
        faults: args.faults.faults(),
        controller_via: args.controller_via.clone(),
        controller_connect: args.controller_connect.clone(),
        remote_controller: args.controller == "remote",
        controller_identity: args
            .controller_tls_cert
            .clone()
            .zip(args.controller_tls_key.clone())
            .map(|(cert, key)| hil::live::identity::ControllerIdentity { cert, key }),
        warmup_periods: args.warmup_periods,
    };
    if let Err(e) = open_loop_limit(args.max_open_loop) {
        return bad_input(e);
    }
    let sign_key = match args.sign_key.as_deref().map(hil::signature::SignKey::read) {
        Some(Err(e)) => return bad_input(e),
        key => key.and_then(Result::ok),
    };
    if let Err(e) = options.faults.check() {
        return bad_input(e);
    }
    if options.rt_priority.is_some() {
        let spins = options.wake == Wake::Spin;
        if let Some(w) = hil_common::realtime::throttling_warning(spins) {
            eprintln!("warning: --rt-priority with --wake spin: {w}");
        }
    }
    // A budget file's or a foreign controller's budget is checked before anything is claimed.
    let foreign = match (&args.budget, &options.controller_cmd) {
        (Some(file), _) => match live::file_budget(&resolved, &options, file) {
            Ok(b) => Some(b),
            Err(e) => return failed(&e),
        },
        (None, Some(_)) => match live::foreign_budget(&resolved, args.allowed_delay) {
            Ok(b) => Some(b),
            Err(e) => return failed(&e),
        },
        (None, None) => None,
    };
    let claimed = match live::validate(&resolved, &options).and_then(|()| live::claim(&options)) {
        Ok(c) => c,
        Err(e) => return failed(&e),
    };
    let budget = match foreign {
        Some(b) => Ok(b),
        None => {
            live::budget_for(&resolved, options.period_s).map(|b| BudgetReport::from_budget(&b))
        }
    };
    let result = match budget {
        Ok(budget) if !signals::stop_requested() => {
            live::run(&resolved, &budget, &options, &claimed)
        }
        Ok(_) | Err(live::RunError::Budget(hil::budget::BudgetError::Interrupted)) => {
            live::interrupted_before_start(&resolved, &options, &claimed)
        }
        Err(e) => Err(e),
    };
    let result = result.and_then(|report| match &sign_key {
        Some(key) => hil::signature::sign(claimed.dir.path(), key)
            .map(|()| report)
            .map_err(|e| live::RunError::Io {
                what: "sign the run folder".into(),
                source: std::io::Error::other(e.to_string()),
            }),
        None => Ok(report),
    });
    match result {
        Ok(report) => {
            if args.json {
                println!(
                    "{}",
                    serde_json::to_string_pretty(&report).expect("report serializes")
                );
            } else {
                live::print(&report);
            }
            ExitCode::from(run_exit_code(&report))
        }
        Err(e) => failed(&e),
    }
}

fn failed(e: &live::RunError) -> ExitCode {
    eprintln!("error: {e}");
    ExitCode::from(e.exit_code())
}

/// `--max-open-loop S`: finite, in (0, 1e7].
fn open_loop_limit(s: Option<f64>) -> Result<(), String> {
    hil::rejudge::Asked {
        max_open_loop_s: s,
        ..Default::default()
    }
    .check()
}

fn check(
    path: &std::path::Path,
    asked: hil::rejudge::Asked,
    full: bool,
    key: Option<&std::path::Path>,
) -> ExitCode {
    let judged = match hil::rejudge::rejudge(path, asked, key) {
        Ok(j) => j,
        Err(e) => return bad_input(e),
    };
    for note in &judged.notes {
        println!("{note}");
    }
    let (report, limits) = (&judged.report, judged.limits);
    if full {
        live::print(report);
    }
    println!(
        "{}: consumed {:.6} s of the allowed {:.6} s ({:.2}%, limit {:.2}%), {} deadline misses \
         ({} sent late by the host; limit {})",
        judged.path.display(),
        report.consumed_delay_s,
        report.budget.allowed_delay_s,
        100.0 * report.consumed_fraction,
        100.0 * limits.max_fraction,
        report.deadline_misses,
        report.misses_published_late,
        limits.max_misses.map_or("none".into(), |m| m.to_string())
    );
    if report.pass {
        println!("PASS");
        ExitCode::from(exit::OK)
    } else {
        for r in &report.reasons {
            println!("FAIL: {r}");
        }
        ExitCode::from(exit::CHECK_FAILED)
    }
}

/// A scenario's name for a folder: a built-in's name, or a file's stem.
fn scenario_stem(scenario: &str) -> String {
    std::path::Path::new(scenario)
        .file_stem()
        .map_or("scenario".into(), |s| s.to_string_lossy().into_owned())
}

/// `hil sweep`'s flags that define the sweep.
struct SweepRequest {
    scenario: Option<String>,
    vary: Vec<hil::robustness::Vary>,
    measure: Option<hil::robustness::Measure>,
    at_delay: Option<f64>,
    samples: Option<hil::robustness::Sampling>,
    shard: Option<hil::robustness::Shard>,
}

/// The sweep to run: defined by the flags, or with --resume read from the folder (the flags
/// given must then agree with it).
fn sweep_options(
    request: SweepRequest,
    resume: Option<PathBuf>,
    out: Option<PathBuf>,
    jobs: usize,
) -> Result<hil::robustness::SweepOptions, hil::robustness::SweepError> {
    use hil::robustness::{read_definition, Definition, SweepError, SweepOptions};
    let options = |definition, shard, out, resume| SweepOptions {
        definition,
        shard,
        jobs,
        out,
        resume,
        progress: true,
    };
    let Some(dir) = resume else {
        let scenario = request.scenario.expect("clap requires it without --resume");
        let out = out.unwrap_or_else(|| {
            offline::default_out_dir(&format!("robustness-{}", scenario_stem(&scenario)))
        });
        let definition = Definition::new(
            &scenario,
            request.vary,
            request
                .measure
                .unwrap_or(hil::robustness::Measure::MaxDelay),
            request.at_delay.unwrap_or(0.0),
            request.samples,
        )?;
        return Ok(options(definition, request.shard, out, false));
    };
    let stored = read_definition(&dir)?;
    let d = &stored.definition;
    let differs = request.scenario.as_ref().is_some_and(|s| *s != d.scenario)
        || (!request.vary.is_empty() && request.vary != d.vary)
        || request.shard.is_some_and(|s| Some(s) != stored.shard)
        || request.measure.is_some_and(|m| m != d.measure)
        || request.at_delay.is_some_and(|a| a != d.at_delay_s)
        || request.samples.is_some_and(|s| Some(s) != d.samples);
    if differs {
        return Err(SweepError::BadInput(format!(
            "--resume {}: it holds the sweep of {} over {:?} (shard {:?}); the flags given \
             define another",
            dir.display(),
            d.scenario,
            d.keys(),
            stored.shard.map(|s| s.to_string())
        )));
    }
    Ok(options(stored.definition.clone(), stored.shard, dir, true))
}

/// `hil sweep`: the map, sweep.csv streamed, sweep.json, the pictures and sweep.html at the end.
fn robustness(options: hil::robustness::SweepOptions, overwrite: bool, json: bool) -> ExitCode {
    let label = format!("sweep of {}", options.definition.scenario);
    let _owned = match options.resume {
        true => None,
        false => match hil_common::files::RunDir::claim(&options.out, &label, overwrite) {
            Ok(dir) => Some(dir),
            Err(e) if e.is_io() => {
                eprintln!("error: {e}");
                return ExitCode::from(exit::IO);
            }
            Err(e) => return bad_input(e),
        },
    };
    match hil::robustness::sweep(&options) {
        Ok(report) => publish_sweep(&report, &options.definition, &options.out, json),
        Err(e) => sweep_failed(e),
    }
}

/// `hil sweep-merge`: the shards joined, then published as one sweep.
fn sweep_merge(dirs: &[PathBuf], out: &std::path::Path, overwrite: bool, json: bool) -> ExitCode {
    // The inputs are read and checked whole before the folder is claimed (and emptied).
    let gathered = match hil::robustness::merge::gather(dirs) {
        Ok(g) => g,
        Err(e) => return sweep_failed(e),
    };
    let _owned = match hil_common::files::RunDir::claim(out, "sweep merge", overwrite) {
        Ok(dir) => dir,
        Err(e) if e.is_io() => {
            eprintln!("error: {e}");
            return ExitCode::from(exit::IO);
        }
        Err(e) => return bad_input(e),
    };
    match hil::robustness::merge::write(gathered, out) {
        Ok((report, file)) => publish_sweep(&report, &file.definition, out, json),
        Err(e) => sweep_failed(e),
    }
}

/// Why a sweep has no report, and its exit code.
fn sweep_failed(e: hil::robustness::SweepError) -> ExitCode {
    use hil::robustness::SweepError;
    match e {
        SweepError::Io { .. } => {
            eprintln!("error: {e}");
            ExitCode::from(exit::IO)
        }
        SweepError::Interrupted => {
            eprintln!("{e}");
            ExitCode::from(exit::INTERRUPTED)
        }
        e => bad_input(e),
    }
}

/// Writes the sweep's report files and prints it.
fn publish_sweep(
    report: &hil::robustness::SweepReport,
    definition: &hil::robustness::Definition,
    out: &std::path::Path,
    json: bool,
) -> ExitCode {
    let files = match hil::robustness::publish(report, definition, out) {
        Ok((files, warnings)) => {
            warnings.iter().for_each(|w| eprintln!("warning: {w}"));
            files
        }
        Err(e) => {
            eprintln!("error: {e}");
            return ExitCode::from(exit::IO);
        }
    };
    match json {
        true => println!(
            "{}",
            serde_json::to_string_pretty(report).expect("sweep report serializes")
        ),
        false => hil::robustness::print(report, &files),
    }
    ExitCode::from(exit::OK)
}

fn sweep(
    scenario: &str,
    out: Option<PathBuf>,
    overwrite: bool,
    json: bool,
    mut options: hil::sweep::SweepOptions,
) -> ExitCode {
    let (horizon, tolerance) = (options.horizon_s, options.tolerance_s);
    use hil_common::bounds::{positive_up_to, within, DELAY_MAX_S, HORIZON_MAX_S, TOLERANCE_MIN_S};
    let checked = positive_up_to("--horizon", horizon, HORIZON_MAX_S)
        .and_then(|_| within("--tolerance", tolerance, TOLERANCE_MIN_S, DELAY_MAX_S));
    if let Err(e) = checked {
        return bad_input(e);
    }
    let resolved = match ResolvedScenario::load(scenario) {
        Ok(b) => b,
        Err(e) => return bad_input(e),
    };
    options.out = out
        .unwrap_or_else(|| offline::default_out_dir(&format!("sweep-{}", resolved.scenario.name)));
    // Every input is checked before the folder is claimed: --overwrite empties it only then.
    let prepared = match hil::sweep::prepare(&resolved, &options) {
        Ok(p) => p,
        Err(e) => return failed(&e),
    };
    let _owned = match hil_common::files::RunDir::claim(
        &options.out,
        &format!("sweep-delay of {scenario}"),
        overwrite,
    ) {
        Ok(dir) => dir,
        Err(e) if e.is_io() => {
            eprintln!("error: {e}");
            return ExitCode::from(exit::IO);
        }
        Err(e) => return bad_input(e),
    };
    match hil::sweep::sweep_prepared(&resolved, &options, prepared) {
        Ok(report) => {
            let path = options.out.join("sweep.json");
            let text = serde_json::to_string_pretty(&report).expect("sweep report serializes");
            if let Err(e) = hil_common::files::write_atomic(&path, (text.clone() + "\n").as_bytes())
            {
                eprintln!("error: cannot write {}: {e}", path.display());
                return ExitCode::from(exit::IO);
            }
            let budget = match write_budget_file(&resolved, &report, &path) {
                Ok(b) => b,
                Err(e) => {
                    eprintln!("error: {e:#}");
                    return ExitCode::from(exit::IO);
                }
            };
            if json {
                println!("{text}");
            } else {
                hil::sweep::print(&report);
                println!("  wrote {}", path.display());
                match budget {
                    Some(b) => println!("  wrote {} (for hil run --budget)", b.display()),
                    None => println!(
                        "  no budget.json: a budget comes from a --lockstep sweep (in real time \
                         the live maximum already has the transport taken out)"
                    ),
                }
            }
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(e.exit_code())
        }
    }
}

/// A lock-step sweep's budget.json beside its sweep.json; None for a real-time sweep.
fn write_budget_file(
    resolved: &ResolvedScenario,
    report: &hil::sweep::SweepReport,
    sweep_json: &std::path::Path,
) -> anyhow::Result<Option<PathBuf>> {
    use anyhow::Context;
    let Some(file) = report
        .budget_file(resolved, sweep_json)
        .context("cannot read the FMU to fingerprint it")?
    else {
        return Ok(None);
    };
    let path = sweep_json.with_file_name("budget.json");
    let text = serde_json::to_string_pretty(&file).expect("budget file serializes") + "\n";
    hil_common::files::write_atomic(&path, text.as_bytes())
        .with_context(|| format!("cannot write {}", path.display()))?;
    Ok(Some(path))
}

fn run_open_loop(
    scenario_arg: &str,
    duration: Option<f64>,
    period: Option<f64>,
    out: Option<PathBuf>,
    json: bool,
) -> ExitCode {
    let scenario = match hil_common::Scenario::load(scenario_arg) {
        Ok(s) => s,
        Err(e) => return bad_input(e),
    };
    let argument = if std::path::Path::new(scenario_arg).is_file() {
        scenario_arg.to_owned()
    } else {
        scenario.name.clone()
    };
    let out =
        out.unwrap_or_else(|| offline::default_out_dir(&format!("open-loop-{}", scenario.name)));
    match hil::open_loop::run(&scenario, &argument, duration, period, &out) {
        Ok(report) => {
            if json {
                println!(
                    "{}",
                    serde_json::to_string_pretty(&report).expect("report serializes")
                );
            } else {
                println!(
                    "open-loop run of {}: {} samples",
                    report.scenario, report.samples
                );
                for (c, v) in report.columns.iter().zip(&report.final_values) {
                    println!("  final {c:<14} {v:+.6e}");
                }
                for f in &report.files {
                    println!("  wrote {f}");
                }
            }
            match &report.diverged {
                None => ExitCode::SUCCESS,
                Some(d) => {
                    eprintln!(
                        "the plant diverged: {} is not finite at t = {} s (recordings kept)",
                        d.column, d.t
                    );
                    ExitCode::from(exit::CHECK_FAILED)
                }
            }
        }
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(e.exit_code())
        }
    }
}
