//! `hil run` (and `--open-loop`) and `hil check`: the flags made run options, the run, its exit code.

use super::*;

/// `hil run`'s flags.
#[derive(clap::Args)]
pub(super) struct RunArgs {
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
    /// period, CPU and priority (host_baseline.json, `host_late_forecast`); 0 for none; up to 60.
    #[arg(long, value_name = "S", default_value_t = live::DEFAULT_HOST_BASELINE_S)]
    host_baseline: f64,
    /// Run this command as the controller instead of the built-in one (through `sh -c`; wire
    /// ABI v1, docs/wire.md). It is told the run in HIL_* environment variables; its output
    /// goes to controller.log. Needs a delay budget: --allowed-delay or `[external] gain`.
    #[arg(long, value_name = "CMD")]
    controller_cmd: Option<String>,
    /// Run this controller FMU (FMI 2.0 / 3.0 Co-Simulation) in the built-in controller's
    /// process, in the FNN's place; mapped by the scenario's [controller.fmu] table or by default
    /// (docs/fmu.md, "Controllers as FMUs").
    #[arg(long, value_name = "FMU", conflicts_with_all = ["controller_cmd", "controller"])]
    controller_fmu: Option<PathBuf>,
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
pub(super) fn parse_cpu_pair(text: &str) -> Result<[usize; 2], String> {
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
pub(super) fn controller_name(name: &str) -> Result<String, String> {
    match hil_common::bounds::is_scenario_name(name) {
        true => Ok(name.to_owned()),
        false => Err("expected 1 to 64 of A-Z a-z 0-9 _ . -".into()),
    }
}

pub(super) fn plant_net(args: &hil_net::NetArgs) -> Result<Option<hil_net::NetOptions>, String> {
    let mut args = args.clone();
    if args.transport == hil_net::Transport::Zenoh
        && args.listen.is_empty()
        && args.connect.is_empty()
    {
        args.listen = vec![hil_net::loopback_endpoint().map_err(|e| e.to_string())?];
    }
    args.options().map_err(|e| e.to_string())
}

pub(super) fn run_exit_code(report: &live::Report) -> u8 {
    live::exit_code(report)
}

/// `hil run`: validate, claim the folder, compute the budget, run, report.
pub(super) fn run(args: RunArgs) -> ExitCode {
    if args.open_loop {
        return run_open_loop(
            &args.scenario,
            args.duration,
            args.period,
            args.out,
            args.json,
        );
    }
    let resolved = match ResolvedScenario::load_with(&args.scenario, args.controller_fmu.as_deref())
    {
        Ok(b) => b,
        Err(e) => return bad_input(e),
    };
    let (options, sign_key) = match run_options(&args, &resolved) {
        Ok(checked) => checked,
        Err(e) => return bad_input(e),
    };
    if options.rt_priority.is_some() {
        let spins = options.wake == Wake::Spin;
        if let Some(w) = hil_common::realtime::throttling_warning(spins) {
            eprintln!("warning: --rt-priority with --wake spin: {w}");
        }
    }
    let period_s = options.period_s.unwrap_or(resolved.scenario.run.period_s);
    if let Some(w) = live::short_deadline_warning(period_s, options.wake, options.lockstep) {
        eprintln!("warning: {w}");
    }
    // A budget file's or a foreign controller's budget is checked before anything is claimed.
    let foreign = match (&args.budget, &options.controller_cmd) {
        (Some(file), _) => live::file_budget(&resolved, &options, file).map(Some),
        (None, Some(_)) => live::foreign_budget(&resolved, args.allowed_delay).map(Some),
        (None, None) => Ok(None),
    };
    let claimed = match foreign.and_then(|foreign| {
        live::validate(&resolved, &options)
            .and_then(|()| live::claim(&options))
            .map(|claimed| (foreign, claimed))
    }) {
        Ok(c) => c,
        Err(e) => return failed(&e),
    };
    let (foreign, claimed) = claimed;
    let result = run_claimed(&resolved, foreign, &options, &claimed);
    let result = result.and_then(|report| match &sign_key {
        Some(key) => crate::signature::sign(claimed.dir.path(), key)
            .map(|()| report)
            .map_err(|e| live::RunError::Io {
                what: "sign the run folder".into(),
                source: std::io::Error::other(e.to_string()),
            }),
        None => Ok(report),
    });
    match result {
        Ok(report) => publish_run(&report, claimed.dir.path(), args.json),
        Err(e) => failed(&e),
    }
}

/// The run's options from its flags, and the signing key: Err names the first bad flag.
fn run_options(
    args: &RunArgs,
    resolved: &ResolvedScenario,
) -> Result<(RunOptions, Option<crate::signature::SignKey>), String> {
    let options = RunOptions {
        lockstep: args.lockstep,
        duration_s: args.duration,
        period_s: args.period,
        inject_delay_s: args.inject_delay,
        initial_state: None,
        wake: args.wake,
        out: args
            .out
            .clone()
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
        swap: args.swap_at.zip(args.swap_to.clone()),
        ideal_sensor: false,
        rt_priority: args.rt_priority,
        cpus: args.cpus,
        lock_memory: args.lock_memory,
        host_baseline_s: args.host_baseline,
        controller_cmd: args.controller_cmd.clone(),
        controller_name: args.controller_name.clone(),
        net: plant_net(&args.net)?,
        faults: args.faults.faults(),
        controller_via: args.controller_via.clone(),
        controller_connect: args.controller_connect.clone(),
        remote_controller: args.controller == "remote",
        controller_identity: args
            .controller_tls_cert
            .clone()
            .zip(args.controller_tls_key.clone())
            .map(|(cert, key)| crate::live::identity::ControllerIdentity { cert, key }),
        warmup_periods: args.warmup_periods,
        replay_timing: None,
    };
    open_loop_limit(args.max_open_loop).map_err(|e| e.to_string())?;
    let sign_key = args
        .sign_key
        .as_deref()
        .map(crate::signature::SignKey::read)
        .transpose()
        .map_err(|e| e.to_string())?;
    options.faults.check().map_err(|e| e.to_string())?;
    Ok((options, sign_key))
}

/// The budget (the foreign one, or the built-in controller's), then the run; a stop during
/// the budget gives the interrupted report.
fn run_claimed(
    resolved: &ResolvedScenario,
    foreign: Option<BudgetReport>,
    options: &RunOptions,
    claimed: &live::Claimed,
) -> Result<live::Report, live::RunError> {
    let budget = match foreign {
        Some(b) => Ok(b),
        None => live::budget_for(resolved, options.period_s).map(|b| BudgetReport::from_budget(&b)),
    };
    match budget {
        Ok(budget) if !signals::stop_requested() => live::run(resolved, &budget, options, claimed),
        Ok(_) | Err(live::RunError::Budget(crate::budget::BudgetError::Interrupted)) => {
            live::interrupted_before_start(resolved, options, claimed)
        }
        Err(e) => Err(e),
    }
}

/// The step summary, the report on stdout (JSON or human), the exit code.
fn publish_run(report: &live::Report, dir: &std::path::Path, json: bool) -> ExitCode {
    let gates = crate::ci_report::gates_of(report);
    let summary = crate::ci_report::markdown(report, &gates, dir);
    crate::ci_report::append_step_summary(&summary);
    if json {
        println!(
            "{}",
            serde_json::to_string_pretty(report).expect("report serializes")
        );
    } else {
        live::print(report);
    }
    ExitCode::from(run_exit_code(report))
}

pub(super) fn failed(e: &live::RunError) -> ExitCode {
    eprintln!("error: {e}");
    ExitCode::from(e.exit_code())
}

/// `--max-open-loop S`: finite, in (0, 1e7].
pub(super) fn open_loop_limit(s: Option<f64>) -> Result<(), hil_common::bounds::BoundsError> {
    crate::rejudge::Asked {
        max_open_loop_s: s,
        ..Default::default()
    }
    .check()
}

/// Writes `--junit FILE` (atomically); false, said, when it cannot.
fn write_junit(file: &std::path::Path, xml: &str) -> bool {
    match hil_common::files::write_atomic(file, xml.as_bytes()) {
        Ok(()) => true,
        Err(e) => {
            eprintln!("error: cannot write {}: {e}", file.display());
            false
        }
    }
}

/// The run folder a `hil check` path names (the folder, or report.json's).
fn run_folder(path: &std::path::Path) -> &std::path::Path {
    match path.is_dir() {
        true => path,
        false => path.parent().unwrap_or(path),
    }
}

pub(super) fn check(
    path: &std::path::Path,
    asked: crate::rejudge::Asked,
    full: bool,
    key: Option<&std::path::Path>,
    junit: Option<&std::path::Path>,
) -> ExitCode {
    let judged = match crate::rejudge::rejudge(path, asked, key) {
        Ok(j) => j,
        Err(e) => {
            if let Some(file) = junit {
                write_junit(file, &crate::ci_report::junit_error(path, &e.to_string()));
            }
            return bad_input(e);
        }
    };
    let gates = crate::ci_report::gates_of(&judged.report);
    if let Some(file) = junit {
        if !write_junit(file, &crate::ci_report::junit(&judged.report, &gates)) {
            return ExitCode::from(exit::IO);
        }
    }
    crate::ci_report::append_step_summary(&crate::ci_report::markdown(
        &judged.report,
        &gates,
        run_folder(path),
    ));
    for note in &judged.notes {
        println!("{note}");
    }
    let (report, limits) = (&judged.report, judged.limits);
    if full {
        live::print(report);
    }
    println!(
        "{}: consumed {:.6} s of the allowed {:.6} s ({:.2}%, limit {:.2}%), {} deadline misses \
         ({} the host's, {} sent late by it; limit {})",
        judged.path.display(),
        report.consumed_delay_s,
        report.budget.allowed_delay_s,
        100.0 * report.consumed_fraction,
        100.0 * limits.max_fraction,
        report.counts.deadline_misses,
        report
            .host_late_expected
            .map_or("none".into(), |h| h.to_string()),
        report.counts.misses_published_late,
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

pub(super) fn run_open_loop(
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
    match crate::open_loop::run(&scenario, &argument, duration, period, &out) {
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

// `hil check`'s flags (the variant's doc is its help).
#[derive(clap::Args)]
pub(super) struct CheckArgs {
    /// A run's report.json, or the run's folder.
    pub(super) report: PathBuf,
    /// Largest allowed consumed_delay_s / allowed_delay_s (default 1; never the limit the
    /// report itself carries).
    #[arg(long)]
    pub(super) max_fraction: Option<f64>,
    /// Largest allowed number of deadline misses (default: no limit).
    #[arg(long)]
    pub(super) max_misses: Option<u64>,
    /// Largest allowed number of rejected (non-finite) commands (default 0).
    #[arg(long, value_name = "N", default_value_t = 0)]
    pub(super) max_rejected: u64,
    /// Longest allowed stretch without a fresh command, seconds (default: the allowed delay).
    #[arg(long, value_name = "S")]
    pub(super) max_open_loop: Option<f64>,
    /// Print the whole stored report, as `hil run` printed it, before the verdict.
    #[arg(long)]
    pub(super) full: bool,
    /// Verify the folder's signature.json (hil run --sign-key) with this key file first:
    /// exit 2 if any file, the file list or the HMAC disagrees.
    #[arg(long, value_name = "FILE")]
    pub(super) key: Option<PathBuf>,
    /// Also write the verdict as JUnit XML: one test case per gate, a failing one with its
    /// reason (a folder that cannot be judged: one erroring case).
    #[arg(long, value_name = "FILE")]
    pub(super) junit: Option<PathBuf>,
}

impl CheckArgs {
    pub(super) fn execute(self) -> ExitCode {
        let asked = crate::rejudge::Asked {
            max_fraction: self.max_fraction,
            max_misses: self.max_misses,
            max_rejected: self.max_rejected,
            max_open_loop_s: self.max_open_loop,
        };
        check(
            &self.report,
            asked,
            self.full,
            self.key.as_deref(),
            self.junit.as_deref(),
        )
    }
}
