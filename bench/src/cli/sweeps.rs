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
    pub(super) vary: Vec<crate::robustness::Vary>,
    pub(super) measure: Option<crate::robustness::Measure>,
    pub(super) at_delay: Option<f64>,
    pub(super) timing_from: Option<PathBuf>,
    pub(super) samples: Option<crate::robustness::Sampling>,
    pub(super) shard: Option<crate::robustness::Shard>,
}

/// The sweep to run: defined by the flags, or with --resume read from the folder (the flags
/// given must then agree with it).
pub(super) fn sweep_options(
    request: SweepRequest,
    resume: Option<PathBuf>,
    out: Option<PathBuf>,
    jobs: usize,
) -> Result<crate::robustness::SweepOptions, crate::robustness::SweepError> {
    use crate::robustness::{read_definition, Definition, SweepError, SweepOptions};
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
            request
                .measure
                .unwrap_or(crate::robustness::Measure::MaxDelay),
            request.at_delay.unwrap_or(0.0),
            request.samples,
        )?;
        if let Some(dir) = &request.timing_from {
            definition.timing_from = Some(crate::robustness::TimingFrom::of(dir)?);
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
    options: crate::robustness::SweepOptions,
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
    match crate::robustness::sweep(&options) {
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
    let gathered = match crate::robustness::merge::gather(dirs) {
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
    match crate::robustness::merge::write(gathered, out) {
        Ok((report, file)) => publish_sweep(&report, &file.definition, out, json),
        Err(e) => sweep_failed(e),
    }
}

/// Why a sweep has no report, and its exit code.
pub(super) fn sweep_failed(e: crate::robustness::SweepError) -> ExitCode {
    use crate::robustness::SweepError;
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
    report: &crate::robustness::SweepReport,
    definition: &crate::robustness::Definition,
    out: &std::path::Path,
    json: bool,
) -> ExitCode {
    let files = match crate::robustness::publish(report, definition, out) {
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
        false => crate::robustness::print(report, &files),
    }
    ExitCode::from(exit::OK)
}

pub(super) fn sweep(
    scenario: &str,
    out: Option<PathBuf>,
    overwrite: bool,
    json: bool,
    mut options: crate::sweep::SweepOptions,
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
    let prepared = match crate::sweep::prepare(&resolved, &options) {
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
    match crate::sweep::sweep_prepared(&resolved, &options, prepared) {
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
                crate::sweep::print(&report);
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
    report: &crate::sweep::SweepReport,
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
