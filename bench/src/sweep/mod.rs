//! `hil sweep`: robustness maps (issue 15). Each point of a grid over scenario keys (or of a
//! Monte-Carlo draw) is the scenario with those keys set, judged by a measure: the simulated
//! maximum delay beside the analytic margin of that point's plant (`max-delay`), the small-signal
//! growth rate at a delay (`growth`), or the whole run's outcome at a delay (`outcome`).
//!
//! A point is a pure function of (scenario, point), so points run in parallel (rayon) and in any
//! order, each finished point is appended to `sweep.csv` at once, `--resume` finishes an
//! interrupted sweep, and `--shard K/N` computes an exact, disjoint part that
//! [`merge::merge`] joins.
//!
//! ```
//! use hil::sweep::Spec;
//! assert_eq!(Spec::parse("0:1:3").unwrap().values().unwrap(), vec![0.0.into(), 0.5.into(), 1.0.into()]);
//! assert_eq!(Spec::parse("1:100:3:log").unwrap().values().unwrap()[1], 10.0.into());
//! assert_eq!(Spec::parse("120,149.3").unwrap().values().unwrap().len(), 2);
//! ```

mod axes;
pub mod html;
pub mod map;
pub mod merge;
mod point;
mod table;

use std::path::{Path, PathBuf};

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

pub use axes::{Points, Sampling, Shard, Spec, Vary, MAX_POINTS};
pub use point::{label, value_text, PointResult};

/// Why a sweep cannot be run.
#[derive(Debug, thiserror::Error)]
pub enum SweepError {
    /// A `--vary`, `--at-delay`, `--resume` folder or merge input is unusable.
    #[error("{0}")]
    BadInput(String),
    /// A point's scenario is refused (the message names the key and the point).
    #[error("point {point}: {message}")]
    Point {
        /// The point's `KEY=VALUE` list.
        point: String,
        /// Why.
        message: String,
    },
    /// SIGINT or SIGTERM: the points finished before it are in sweep.csv.
    #[error("interrupted: the points finished before the signal are in sweep.csv (hil sweep --resume DIR finishes it)")]
    Interrupted,
    /// A file could not be read or written.
    #[error("{what}: {source}")]
    Io {
        /// What was being done.
        what: String,
        /// The OS error.
        source: std::io::Error,
    },
}

fn bad(message: impl Into<String>) -> SweepError {
    SweepError::BadInput(message.into())
}

fn io(what: String) -> impl FnOnce(std::io::Error) -> SweepError {
    move |source| SweepError::Io { what, source }
}

/// What each point measures.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum Measure {
    /// The simulated maximum delay (bisection), beside the point's analytic margin.
    MaxDelay,
    /// The small-signal growth rate at `--at-delay` (negative: the loop holds).
    Growth,
    /// The whole run at `--at-delay`, judged as `hil run` judges it (regulation, tracking, or
    /// a two-stage scenario's whole experiment).
    Outcome,
}

/// The version of `sweep-definition.json`.
pub const DEFINITION_VERSION: u32 = 1;

/// What a sweep computes: the same for every shard of it and for its resumption.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Definition {
    /// [`DEFINITION_VERSION`].
    pub version: u32,
    /// The scenario (built-in name or file).
    pub scenario: String,
    /// FNV-1a 64 of the scenario's TOML text: an edited scenario file is not the same sweep.
    pub scenario_digest: String,
    /// The keys varied, `KEY=SPEC`.
    pub vary: Vec<Vary>,
    /// What each point measures.
    pub measure: Measure,
    /// The delay `growth` and `outcome` are judged at, s (a `delay` key overrides it).
    pub at_delay_s: f64,
    /// Monte-Carlo draws instead of the grid.
    pub samples: Option<Sampling>,
    /// `outcome` only: a recorded real-time run's timing as every point's delay model
    /// (`--timing-from RUN_DIR`; docs/replay.md).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub timing_from: Option<TimingFrom>,
}

/// A recorded run's timing and the period it was recorded at.
#[derive(Debug, Clone)]
pub struct RecordedTiming {
    /// Per sample: arrived, when.
    pub timing: std::sync::Arc<plant_sim::replay::Timing>,
    /// The run's period, s: a point of another period cannot take it.
    pub period_s: f64,
}

/// The recorded run a sweep takes its timing from.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TimingFrom {
    /// The run folder.
    pub run_dir: String,
    /// Its run id (another run in that folder is not the same sweep).
    pub run_id: String,
}

impl TimingFrom {
    /// The run's recorded timing, checked as `hil replay` checks the folder.
    pub fn load(&self) -> Result<RecordedTiming, SweepError> {
        let recording = crate::replay::Recording::open(Path::new(&self.run_dir))
            .map_err(|e| bad(format!("--timing-from {}: {e}", self.run_dir)))?;
        if recording.plant.run_id != self.run_id {
            return Err(bad(format!(
                "--timing-from {} now holds run {}, not {}: it is not the same sweep",
                self.run_dir, recording.plant.run_id, self.run_id
            )));
        }
        let timing = recording
            .timing(&crate::replay::WhatIf::default())
            .map_err(|e| bad(e.to_string()))?;
        Ok(RecordedTiming {
            timing: std::sync::Arc::new(timing),
            period_s: recording.plant.period_s,
        })
    }

    /// The recorded run's period and last sample, for the points to be checked against.
    pub fn of(run_dir: &Path) -> Result<Self, SweepError> {
        let recording = crate::replay::Recording::open(run_dir)
            .map_err(|e| bad(format!("--timing-from {}: {e}", run_dir.display())))?;
        Ok(Self {
            run_dir: run_dir.display().to_string(),
            run_id: recording.plant.run_id,
        })
    }
}

/// `sweep-definition.json`: the definition and the shard this folder holds.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DefinitionFile {
    /// The sweep.
    #[serde(flatten)]
    pub definition: Definition,
    /// The part this folder computes (None: all of it).
    pub shard: Option<Shard>,
}

impl Definition {
    /// The sweep of `scenario`, its text read now; the keys and values are checked.
    pub fn new(
        scenario: &str,
        vary: Vec<Vary>,
        measure: Measure,
        at_delay_s: f64,
        samples: Option<Sampling>,
    ) -> Result<Self, SweepError> {
        let definition = Self {
            version: DEFINITION_VERSION,
            scenario: scenario.to_owned(),
            scenario_digest: digest(&scenario_text(scenario)?),
            vary,
            measure,
            at_delay_s,
            samples,
            timing_from: None,
        };
        definition.check()?;
        Ok(definition)
    }

    fn check(&self) -> Result<(), SweepError> {
        if self.version != DEFINITION_VERSION {
            return Err(bad(format!(
                "sweep definition version {} (this hil reads {DEFINITION_VERSION})",
                self.version
            )));
        }
        if self.vary.is_empty() {
            return Err(bad("nothing to sweep: give at least one --vary KEY=SPEC"));
        }
        let keys = self.keys();
        if let Some(k) = keys
            .iter()
            .enumerate()
            .find(|(i, k)| keys[..*i].contains(k))
        {
            return Err(bad(format!("--vary {}: the key is varied twice", k.1)));
        }
        hil_common::bounds::within(
            "--at-delay",
            self.at_delay_s,
            0.0,
            hil_common::bounds::DELAY_MAX_S,
        )
        .map_err(|e| bad(e.to_string()))?;
        if self.timing_from.is_some() && self.measure != Measure::Outcome {
            return Err(bad(
                "--timing-from: needs --measure outcome (a whole run under the recorded timing)",
            ));
        }
        self.points().map(|_| ())
    }

    /// The keys, in `--vary` order.
    pub fn keys(&self) -> Vec<String> {
        self.vary.iter().map(|v| v.key.clone()).collect()
    }

    /// The points.
    pub fn points(&self) -> Result<Points, SweepError> {
        Points::new(&self.vary, self.samples)
    }

    /// The scenario's TOML, checked against the digest it was defined with.
    pub fn base(&self) -> Result<toml::Table, SweepError> {
        let text = scenario_text(&self.scenario)?;
        if digest(&text) != self.scenario_digest {
            return Err(bad(format!(
                "{} changed since this sweep was defined: it is not the same sweep",
                self.scenario
            )));
        }
        toml::from_str(&text).map_err(|e| bad(format!("{}: {e}", self.scenario)))
    }

    fn probe<'a>(
        &'a self,
        base: &'a toml::Table,
        keys: &'a [String],
        timing: Option<&'a RecordedTiming>,
    ) -> point::Probe<'a> {
        point::Probe {
            timing,
            base,
            source: &self.scenario,
            keys,
            measure: self.measure,
            at_delay_s: self.at_delay_s,
            round_integers: self.samples.is_some(),
        }
    }
}

/// FNV-1a, 64 bits, as 16 hex digits.
fn digest(text: &str) -> String {
    let hash = text.bytes().fold(0xcbf2_9ce4_8422_2325u64, |h, b| {
        (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3)
    });
    format!("{hash:016x}")
}

/// The scenario's TOML text (a built-in's, or the file's).
fn scenario_text(name_or_path: &str) -> Result<String, SweepError> {
    if let Some((_, text)) = hil_common::scenario::BUILTINS
        .iter()
        .find(|(name, _)| *name == name_or_path)
    {
        return Ok((*text).to_owned());
    }
    std::fs::read_to_string(name_or_path)
        .map_err(|e| bad(format!("cannot read scenario {name_or_path}: {e}")))
}

/// The file name of the definition in a sweep's folder.
pub const DEFINITION_FILE: &str = "sweep-definition.json";

/// Reads `dir/sweep-definition.json`.
pub fn read_definition(dir: &Path) -> Result<DefinitionFile, SweepError> {
    let path = dir.join(DEFINITION_FILE);
    let text = std::fs::read_to_string(&path).map_err(|e| {
        bad(format!(
            "{}: {e} (is it a hil sweep folder?)",
            path.display()
        ))
    })?;
    let file: DefinitionFile =
        serde_json::from_str(&text).map_err(|e| bad(format!("{}: {e}", path.display())))?;
    file.definition.check()?;
    Ok(file)
}

fn write_definition(dir: &Path, file: &DefinitionFile) -> Result<(), SweepError> {
    let path = dir.join(DEFINITION_FILE);
    let text = serde_json::to_string_pretty(file).expect("definition serializes") + "\n";
    hil_common::files::write_atomic(&path, text.as_bytes())
        .map_err(io(format!("write {}", path.display())))
}

/// A sweep to run (or resume).
#[derive(Debug, Clone)]
pub struct SweepOptions {
    /// What it computes.
    pub definition: Definition,
    /// The part this machine computes.
    pub shard: Option<Shard>,
    /// Worker threads (0: all cores).
    pub jobs: usize,
    /// The folder sweep.csv goes to.
    pub out: PathBuf,
    /// `out` holds this sweep's earlier, interrupted run: skip its finished points.
    pub resume: bool,
    /// Draw a progress bar on stderr (when it is a terminal).
    pub progress: bool,
}

/// `sweep.json`.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct SweepReport {
    /// The scenario swept.
    pub scenario: String,
    /// The keys, in `--vary` order.
    pub keys: Vec<String>,
    /// The measure.
    pub measure: Measure,
    /// The delay `growth` and `outcome` are judged at, s.
    pub at_delay_s: f64,
    /// Monte-Carlo draws, if the points are drawn.
    pub samples: Option<Sampling>,
    /// The part of the sweep this report holds (None: all of it).
    pub shard: Option<Shard>,
    /// Points in the whole sweep.
    pub total_points: usize,
    /// Points without a figure (see each one's `failure`).
    pub failures: usize,
    /// Every point computed, in index order.
    pub points: Vec<PointResult>,
}

impl SweepReport {
    fn new(file: &DefinitionFile, total_points: usize, mut points: Vec<PointResult>) -> Self {
        points.sort_by_key(|r| r.index);
        let d = &file.definition;
        Self {
            scenario: d.scenario.clone(),
            keys: d.keys(),
            measure: d.measure,
            at_delay_s: d.at_delay_s,
            samples: d.samples,
            shard: file.shard,
            total_points,
            failures: points.iter().filter(|p| p.failure.is_some()).count(),
            points,
        }
    }
}

/// Runs the points of the shard not yet in `out/sweep.csv` on `jobs` threads, appending each
/// as it finishes.
pub fn sweep(options: &SweepOptions) -> Result<SweepReport, SweepError> {
    let definition = &options.definition;
    definition.check()?;
    let file = DefinitionFile {
        definition: definition.clone(),
        shard: options.shard,
    };
    let base = definition.base()?;
    let points = definition.points()?;
    let keys = definition.keys();
    let timing = definition
        .timing_from
        .as_ref()
        .map(TimingFrom::load)
        .transpose()?;
    let probe = definition.probe(&base, &keys, timing.as_ref());
    let owned: Vec<usize> = (0..points.len())
        .filter(|i| options.shard.is_none_or(|s| s.owns(*i)))
        .collect();
    for &i in &owned {
        probe.parsed(&points.at(i))?;
    }
    let (done, table) = match options.resume {
        true => resume(&options.out, &file)?,
        false => {
            write_definition(&options.out, &file)?;
            (Vec::new(), table::Table::create(&options.out, definition)?)
        }
    };
    let finished: std::collections::HashSet<usize> = done.iter().map(|r| r.index).collect();
    let todo: Vec<usize> = owned
        .into_iter()
        .filter(|i| !finished.contains(i))
        .collect();
    let bar = progress_bar(options.progress, todo.len());
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(options.jobs)
        .build()
        .map_err(|e| bad(format!("--jobs: {e}")))?;
    let fresh = pool.install(|| {
        todo.into_par_iter()
            .map(|i| {
                let r = probe.measure(i, points.at(i))?;
                table.push(&r)?;
                bar.inc(1);
                Ok(r)
            })
            .collect::<Result<Vec<_>, SweepError>>()
    });
    bar.finish_and_clear();
    let mut all = done;
    all.extend(fresh?);
    Ok(SweepReport::new(&file, points.len(), all))
}

/// The finished points of an earlier run of the same sweep in `out`, and its CSV to append to.
fn resume(
    out: &Path,
    file: &DefinitionFile,
) -> Result<(Vec<PointResult>, table::Table), SweepError> {
    let stored = read_definition(out)?;
    if stored != *file {
        return Err(bad(format!(
            "--resume {}: that folder holds another sweep ({}, {:?}, shard {:?}), not this one",
            out.display(),
            stored.definition.scenario,
            stored.definition.keys(),
            stored.shard.map(|s| s.to_string())
        )));
    }
    let done = table::read(out, &file.definition, true)?;
    let mut seen = std::collections::HashSet::new();
    for r in &done {
        if !seen.insert(r.index) || file.shard.is_some_and(|s| !s.owns(r.index)) {
            return Err(bad(format!(
                "{}: point {} is written twice or is not this shard's",
                out.join("sweep.csv").display(),
                r.index
            )));
        }
    }
    Ok((done, table::Table::append_to(out, &file.definition)?))
}

fn progress_bar(show: bool, len: usize) -> ProgressBar {
    if !show {
        return ProgressBar::hidden();
    }
    let bar = ProgressBar::with_draw_target(Some(len as u64), ProgressDrawTarget::stderr());
    bar.set_style(
        ProgressStyle::with_template(
            "{bar:30} {pos}/{len} points [{elapsed_precise}, {per_sec}, ETA {eta}]",
        )
        .expect("static template"),
    );
    bar
}

/// Writes sweep.json, the map (sweep.svg and sweep.png) and sweep.html into `out`. Returns the
/// files written and the warnings (a plot that could not be drawn is not fatal).
pub fn publish(
    report: &SweepReport,
    definition: &Definition,
    out: &Path,
) -> Result<(Vec<PathBuf>, Vec<String>), SweepError> {
    let json = out.join("sweep.json");
    let text = serde_json::to_string_pretty(report).expect("sweep report serializes") + "\n";
    hil_common::files::write_atomic(&json, text.as_bytes())
        .map_err(io(format!("write {}", json.display())))?;
    let mut files = vec![json];
    let mut warnings = Vec::new();
    match map::draw(report, out) {
        Ok(mut drawn) => files.append(&mut drawn),
        Err(e) => warnings.push(e.to_string()),
    }
    let base = definition.base().ok();
    let page = html::page(report, base.as_ref(), out);
    let path = out.join("sweep.html");
    hil_common::files::write_atomic(&path, page.as_bytes())
        .map_err(io(format!("write {}", path.display())))?;
    files.push(path);
    Ok((files, warnings))
}

/// The human table: each point's values and measure.
pub fn print(report: &SweepReport, files: &[PathBuf]) {
    let part = report
        .shard
        .map_or(String::new(), |s| format!(", shard {s}"));
    println!(
        "hil sweep {} over {} ({} of {} points{part}, {:?})",
        report.scenario,
        report.keys.join(", "),
        report.points.len(),
        report.total_points,
        report.measure
    );
    let fig = |v: Option<f64>| v.map_or("-".into(), |x| format!("{x:.6}"));
    for p in report.points.iter().take(PRINTED_POINTS) {
        let at = label(&report.keys, &p.values);
        let figure = match report.measure {
            Measure::MaxDelay => format!(
                "analytic margin {} s, simulated max delay {} s",
                fig(p.analytic_delay_margin_s),
                fig(p.simulated_max_delay_s)
            ),
            Measure::Growth => format!("growth {} /s", fig(p.growth_rate_per_s)),
            Measure::Outcome => format!("outcome ratio {}", fig(p.outcome_ratio)),
        };
        let verdict = match p.holds(report.at_delay_s) {
            Some(true) => "holds",
            Some(false) => "fails",
            None => "no figure",
        };
        println!("  {at:<40} {figure} ({verdict})");
        if let Some(f) = &p.failure {
            println!("  {:<40} {f}", "");
        }
    }
    if report.points.len() > PRINTED_POINTS {
        println!(
            "  ... {} more in sweep.csv",
            report.points.len() - PRINTED_POINTS
        );
    }
    if report.failures > 0 {
        println!(
            "  {} points have no figure (their `failure`)",
            report.failures
        );
    }
    for f in files {
        println!("  {}", f.display());
    }
}

/// Points the printed table shows; sweep.csv has them all.
const PRINTED_POINTS: usize = 50;
