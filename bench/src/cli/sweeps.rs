//! `hil sweep-delay`, `hil sweep` and `hil sweep-merge`: sweep requests made options, run, published.

use super::*;

/// A scenario's name for a folder: a built-in's name, or a file's stem.
pub(super) fn scenario_stem(scenario: &str) -> String {
    std::path::Path::new(scenario)
        .file_stem()
        .map_or("scenario".into(), |s| s.to_string_lossy().into_owned())
}

/// `hil sweep`'s flags that define the sweep.
pub(super) struct SweepRequest {
    pub(super) scenario: Option<String>,
    pub(super) vary: Vec<crate::sweep::Vary>,
    pub(super) measure: Option<crate::sweep::Measure>,
    pub(super) at_delay: Option<f64>,
    pub(super) timing_from: Option<PathBuf>,
    pub(super) samples: Option<crate::sweep::Sampling>,
    pub(super) shard: Option<crate::sweep::Shard>,
}

/// The sweep to run: defined by the flags, or with --resume read from the folder (the flags
/// given must then agree with it).
pub(super) fn sweep_options(
    request: SweepRequest,
    resume: Option<PathBuf>,
    out: Option<PathBuf>,
    jobs: usize,
) -> Result<crate::sweep::SweepOptions, crate::sweep::SweepError> {
    use crate::sweep::{read_definition, Definition, SweepError, SweepOptions};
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
        let mut definition = Definition::new(
            &scenario,
            request.vary,
            request.measure.unwrap_or(crate::sweep::Measure::MaxDelay),
            request.at_delay.unwrap_or(0.0),
            request.samples,
        )?;
        if let Some(dir) = &request.timing_from {
            definition.timing_from = Some(crate::sweep::TimingFrom::of(dir)?);
        }
        return Ok(options(definition, request.shard, out, false));
    };
    let stored = read_definition(&dir)?;
    let d = &stored.definition;
    let differs = request.scenario.as_ref().is_some_and(|s| *s != d.scenario)
        || (!request.vary.is_empty() && request.vary != d.vary)
        || request.shard.is_some_and(|s| Some(s) != stored.shard)
        || request.measure.is_some_and(|m| m != d.measure)
        || request.at_delay.is_some_and(|a| a != d.at_delay_s)
        || request.timing_from.as_ref().is_some_and(|t| {
            Some(t.display().to_string()) != d.timing_from.as_ref().map(|f| f.run_dir.clone())
        })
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
pub(super) fn robustness(
    options: crate::sweep::SweepOptions,
    overwrite: bool,
    json: bool,
) -> ExitCode {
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
    match crate::sweep::sweep(&options) {
        Ok(report) => publish_sweep(&report, &options.definition, &options.out, json),
        Err(e) => sweep_failed(e),
    }
}

/// `hil sweep-merge`: the shards joined, then published as one sweep.
pub(super) fn sweep_merge(
    dirs: &[PathBuf],
    out: &std::path::Path,
    overwrite: bool,
    json: bool,
) -> ExitCode {
    // The inputs are read and checked whole before the folder is claimed (and emptied).
    let gathered = match crate::sweep::merge::gather(dirs) {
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
    match crate::sweep::merge::write(gathered, out) {
        Ok((report, file)) => publish_sweep(&report, &file.definition, out, json),
        Err(e) => sweep_failed(e),
    }
}

/// Why a sweep has no report, and its exit code.
pub(super) fn sweep_failed(e: crate::sweep::SweepError) -> ExitCode {
    use crate::sweep::SweepError;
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
pub(super) fn publish_sweep(
    report: &crate::sweep::SweepReport,
    definition: &crate::sweep::Definition,
    out: &std::path::Path,
    json: bool,
) -> ExitCode {
    let files = match crate::sweep::publish(report, definition, out) {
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
        false => crate::sweep::print(report, &files),
    }
    ExitCode::from(exit::OK)
}

/// `hil sweep-delay`: `scenario` with its controller FMU if one is given.
pub(super) fn sweep(
    (scenario, controller_fmu): (&str, Option<&std::path::Path>),
    out: Option<PathBuf>,
    overwrite: bool,
    json: bool,
    mut options: crate::sweep_delay::DelaySweepOptions,
) -> ExitCode {
    let (horizon, tolerance) = (options.horizon_s, options.tolerance_s);
    use hil_common::bounds::{positive_up_to, within, DELAY_MAX_S, HORIZON_MAX_S, TOLERANCE_MIN_S};
    let checked = positive_up_to("--horizon", horizon, HORIZON_MAX_S)
        .and_then(|_| within("--tolerance", tolerance, TOLERANCE_MIN_S, DELAY_MAX_S));
    if let Err(e) = checked {
        return bad_input(e);
    }
    let resolved = match ResolvedScenario::load_with(scenario, controller_fmu) {
        Ok(b) => b,
        Err(e) => return bad_input(e),
    };
    options.out = out
        .unwrap_or_else(|| offline::default_out_dir(&format!("sweep-{}", resolved.scenario.name)));
    // Every input is checked before the folder is claimed: --overwrite empties it only then.
    let prepared = match crate::sweep_delay::prepare(&resolved, &options) {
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
    match crate::sweep_delay::sweep_prepared(&resolved, &options, prepared) {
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
                crate::sweep_delay::print(&report);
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
pub(super) fn write_budget_file(
    resolved: &ResolvedScenario,
    report: &crate::sweep_delay::DelaySweepReport,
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

// `hil sweep`'s flags (the variant's doc is its help).
#[derive(clap::Args)]
pub(super) struct SweepArgs {
    /// Built-in scenario name or a TOML file (with --resume: optional, must match).
    #[arg(required_unless_present = "resume")]
    pub(super) scenario: Option<String>,
    /// A key and its values, e.g. plant.a=100:200:11 (repeat it: two make a grid).
    #[arg(long, required_unless_present = "resume", value_name = "KEY=SPEC")]
    pub(super) vary: Vec<crate::sweep::Vary>,
    /// max-delay (bisection, beside the point's analytic margin; the default), growth or
    /// outcome (both at --at-delay).
    #[arg(long, value_enum)]
    pub(super) measure: Option<crate::sweep::Measure>,
    /// The delay `growth` and `outcome` are judged at, seconds (default 0).
    #[arg(long)]
    pub(super) at_delay: Option<f64>,
    /// With --measure outcome: every point runs under this recorded real-time run's
    /// timing (each command at its recorded arrival, each recorded miss held; docs/replay.md),
    /// on top of --at-delay.
    #[arg(long, value_name = "RUN_DIR")]
    pub(super) timing_from: Option<PathBuf>,
    /// Draw N Monte-Carlo points from the keys' ranges (lo:hi, lo:hi:log) and lists instead
    /// of the grid.
    #[arg(long, value_name = "N")]
    pub(super) samples: Option<usize>,
    /// The seed of the draws: point i depends on (seed, i) only.
    #[arg(long, default_value_t = 0, requires = "samples")]
    pub(super) seed: u64,
    /// Compute only the points whose index is K-1 modulo N (join the parts with hil
    /// sweep-merge).
    #[arg(long, value_name = "K/N")]
    pub(super) shard: Option<crate::sweep::Shard>,
    /// Finish the interrupted sweep in DIR: its definition is read from there and its
    /// finished points are kept.
    #[arg(long, value_name = "DIR", conflicts_with_all = ["out", "overwrite"])]
    pub(super) resume: Option<PathBuf>,
    /// Worker threads (default: all cores).
    #[arg(long, default_value_t = 0)]
    pub(super) jobs: usize,
    /// Output folder (default: runs/robustness-<scenario>-<UTC time>); new or empty.
    #[arg(long)]
    pub(super) out: Option<PathBuf>,
    /// Empty a non-empty --out folder first instead of refusing it.
    #[arg(long)]
    pub(super) overwrite: bool,
    #[arg(long)]
    pub(super) json: bool,
}

impl SweepArgs {
    pub(super) fn execute(self) -> ExitCode {
        let request = SweepRequest {
            scenario: self.scenario,
            vary: self.vary,
            measure: self.measure,
            at_delay: self.at_delay,
            timing_from: self.timing_from,
            samples: self.samples.map(|count| crate::sweep::Sampling {
                count,
                seed: self.seed,
            }),
            shard: self.shard,
        };
        match sweep_options(request, self.resume, self.out, self.jobs) {
            Ok(options) => robustness(options, self.overwrite, self.json),
            Err(e) => bad_input(e),
        }
    }
}

// `hil sweep-merge`'s flags (the variant's doc is its help).
#[derive(clap::Args)]
pub(super) struct SweepMergeArgs {
    /// The sweep folders.
    #[arg(required = true)]
    pub(super) dirs: Vec<PathBuf>,
    /// Output folder; new or empty.
    #[arg(long)]
    pub(super) out: PathBuf,
    /// Empty a non-empty --out folder first instead of refusing it.
    #[arg(long)]
    pub(super) overwrite: bool,
    #[arg(long)]
    pub(super) json: bool,
}

impl SweepMergeArgs {
    pub(super) fn execute(self) -> ExitCode {
        sweep_merge(&self.dirs, &self.out, self.overwrite, self.json)
    }
}

// `hil sweep-delay`'s flags (the variant's doc is its help).
#[derive(clap::Args)]
pub(super) struct SweepDelayArgs {
    #[arg(default_value = "pendulum")]
    pub(super) scenario: String,
    /// Probe in lock-step instead of real time (fast; then transport does not act on the loop).
    #[arg(long)]
    pub(super) lockstep: bool,
    #[arg(long, default_value = "spin", value_parser = parser::<Wake>(Wake::NAMES))]
    pub(super) wake: Wake,
    /// Seconds of each probe.
    #[arg(long, default_value_t = 40.0)]
    pub(super) horizon: f64,
    /// Stop when the bracket is this narrow, seconds.
    #[arg(long, default_value_t = 5e-5)]
    pub(super) tolerance: f64,
    /// Output folder for the probes (default: runs/sweep-<scenario>-<UTC time>).
    #[arg(long)]
    pub(super) out: Option<PathBuf>,
    #[arg(long)]
    pub(super) json: bool,
    /// Two-stage scenarios: also run the whole experiment (swing-up, catch, hold) live at the
    /// offline scan's edge and at the thesis's 14, 19 and 20 ms.
    #[arg(long)]
    pub(super) two_stage: bool,
    /// Empty a non-empty --out folder first instead of refusing it.
    #[arg(long)]
    pub(super) overwrite: bool,
    /// Sweep this command as the controller instead of the built-in one (as `hil run
    /// --controller-cmd`). A lock-step sweep writes budget.json for `hil run --budget`.
    #[arg(long, value_name = "CMD")]
    pub(super) controller_cmd: Option<String>,
    /// A stable name for the --controller-cmd controller: a budget file swept with a name is
    /// matched by it, not by the exact command line, so flags can change without a new sweep
    /// (the user vouches that it is the same controller). 1-64 of [A-Za-z0-9_.-].
    #[arg(long, value_name = "NAME", requires = "controller_cmd", value_parser = controller_name)]
    pub(super) controller_name: Option<String>,
    /// Sweep this controller FMU in the built-in controller's place (as `hil run
    /// --controller-fmu`): its live maximum delay beside `hil margin --controller-fmu`.
    #[arg(long, value_name = "FMU", conflicts_with = "controller_cmd")]
    pub(super) controller_fmu: Option<PathBuf>,
    #[command(flatten)]
    pub(super) net: Box<hil_net::NetArgs>,
}

impl SweepDelayArgs {
    pub(super) fn execute(self) -> ExitCode {
        let net = match plant_net(&self.net) {
            Ok(net) => net,
            Err(e) => return bad_input(e),
        };
        let options = crate::sweep_delay::DelaySweepOptions {
            lockstep: self.lockstep,
            wake: self.wake,
            horizon_s: self.horizon,
            tolerance_s: self.tolerance,
            out: PathBuf::new(),
            progress: !self.json,
            two_stage: self.two_stage,
            controller_cmd: self.controller_cmd,
            controller_name: self.controller_name,
            net,
        };
        let scenario = (self.scenario.as_str(), self.controller_fmu.as_deref());
        sweep(scenario, self.out, self.overwrite, self.json, options)
    }
}
