//! `hil replay` (docs/replay.md): a recorded real-time run re-run in lock-step under its own
//! recorded timing, sample by sample, and compared with the recording bit for bit; or the same
//! timing made worse ([`WhatIf`]) to ask whether the run would still have held.
//!
//! `hil run` leaves what a replay needs in the run folder: `replay.json` ([`Record`]: the format,
//! the scenario and FMU files with their SHA-256, the sensor's seed, how the controller ran),
//! beside plant-config.json, report.json, plant.json and trajectory.csv. The replay writes the
//! timing the plant re-imposes (`replay-timing.csv`, [`plant_sim::replay`]), runs the two
//! processes in lock-step over iceoryx2, and writes `replayed.json` ([`Replayed`]).

use std::path::{Path, PathBuf};

use hil_common::exit;
use plant_sim::command_age::{Answered, RowFate};
use plant_sim::config::PlantRunConfig;
use plant_sim::node::{PlantExit, PlantReport};
use plant_sim::replay::{Timed, Timing};
use rand::{Rng, SeedableRng};
use serde::{Deserialize, Serialize};

use crate::live::{self, RunError, RunOptions};
use crate::recorded;
use crate::report::Report;
use crate::simulate::Trajectory;
use crate::ResolvedScenario;

pub use crate::replay_record::*;

/// Why a replay could not be made (exit 2, or the run's own code).
#[derive(Debug, thiserror::Error)]
pub enum ReplayError {
    /// The run folder or a flag is unusable: the message names what.
    #[error("{0}")]
    BadInput(String),
    /// The replayed run failed to start or to be collected.
    #[error(transparent)]
    Run(#[from] RunError),
}

impl ReplayError {
    /// The documented exit code.
    pub fn exit_code(&self) -> u8 {
        match self {
            ReplayError::BadInput(_) => exit::BAD_INPUT,
            ReplayError::Run(e) => e.exit_code(),
        }
    }
}

fn bad(message: impl Into<String>) -> ReplayError {
    ReplayError::BadInput(message.into())
}

/// The recorded timing made worse, to ask "what if" (all at their defaults: a plain replay).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct WhatIf {
    /// Every recorded latency times this (0 to 1000); a command it pushes past its deadline is
    /// late, one it brings before the deadline arrives.
    #[serde(with = "hil_common::float")]
    pub scale_latency: f64,
    /// Every applied command acts this much later, s, on the plant's delay line (as
    /// `--inject-delay`; 0 to 10): it makes no command late.
    #[serde(with = "hil_common::float")]
    pub add_delay_s: f64,
    /// Each command that arrived is lost with this probability (0 to 1), drawn from `seed`.
    #[serde(with = "hil_common::float")]
    pub drop_extra: f64,
    /// The seed of the extra drops.
    pub seed: u64,
}

impl Default for WhatIf {
    fn default() -> Self {
        Self {
            scale_latency: 1.0,
            add_delay_s: 0.0,
            drop_extra: 0.0,
            seed: 0,
        }
    }
}

impl WhatIf {
    /// No change: the replay must reproduce the recording.
    pub fn is_plain(&self) -> bool {
        self.scale_latency == 1.0 && self.add_delay_s == 0.0 && self.drop_extra == 0.0
    }

    /// Each value finite and in its documented range.
    pub fn check(&self) -> Result<(), String> {
        let within = |name: &str, v: f64, hi: f64| match v.is_finite() && (0.0..=hi).contains(&v) {
            true => Ok(()),
            false => Err(format!("{name}: expected 0 to {hi}, got {v}")),
        };
        within("--scale-latency", self.scale_latency, 1000.0)?;
        within("--add-delay", self.add_delay_s, 10.0)?;
        within("--drop-extra", self.drop_extra, 1.0)
    }

    /// What was changed, for the report; empty for a plain replay.
    pub fn changes(&self) -> Vec<String> {
        let mut said = Vec::new();
        if self.scale_latency != 1.0 {
            said.push(format!("every latency × {}", self.scale_latency));
        }
        if self.add_delay_s != 0.0 {
            said.push(format!("every command {} s later", self.add_delay_s));
        }
        if self.drop_extra != 0.0 {
            let (p, seed) = (self.drop_extra, self.seed);
            said.push(format!(
                "each arrived command lost with p = {p} (seed {seed})"
            ));
        }
        said
    }
}

/// A run folder opened for replay: every file it needs, each checked to be this run's.
#[derive(Debug)]
pub struct Recording {
    /// The folder.
    pub dir: PathBuf,
    /// `replay.json`.
    pub record: Record,
    /// `plant-config.json`: how the plant was started.
    pub plant_config: PlantRunConfig,
    /// `report.json`: the budget, limits and verdict.
    pub report: Report,
    /// `plant.json`: the plant's own account.
    pub plant: PlantReport,
    /// trajectory.csv, every row.
    pub trajectory: Trajectory,
    /// unanswered.csv: the samples the controller never answered (skipped).
    pub unanswered: Vec<u64>,
}

fn read_json<T: serde::de::DeserializeOwned>(
    dir: &Path,
    name: &str,
    what: &str,
) -> Result<T, ReplayError> {
    let path = dir.join(name);
    let text = std::fs::read_to_string(&path).map_err(|e| {
        bad(format!(
            "{}: {e}: the run folder has no {what}",
            path.display()
        ))
    })?;
    serde_json::from_str(&text).map_err(|e| bad(format!("{}: not {what}: {e}", path.display())))
}

impl Recording {
    /// Opens `dir`: refused, naming the file, if anything a replay needs is missing, of another
    /// format or another run, changed since the run, or incomplete.
    pub fn open(dir: &Path) -> Result<Self, ReplayError> {
        let record_path = dir.join(RECORD_FILE);
        if !record_path.is_file() {
            return Err(bad(format!(
                "{}: missing: the run was recorded without replay data (a release before replay \
                 format {FORMAT}, or not a run folder); run it again with this hil",
                record_path.display()
            )));
        }
        let format: serde_json::Value = read_json(dir, RECORD_FILE, "a replay record")?;
        match format.get("replay_format").and_then(|v| v.as_u64()) {
            Some(f) if f == u64::from(FORMAT) => {}
            found => {
                return Err(bad(format!(
                    "{}: replay format {}, this hil replays format {FORMAT}",
                    record_path.display(),
                    found.map_or("missing".into(), |f| f.to_string())
                )))
            }
        }
        let record: Record = read_json(dir, RECORD_FILE, "a replay record")?;
        let plant_config: PlantRunConfig =
            read_json(dir, "plant-config.json", "plant configuration")?;
        let report: Report = read_json(dir, "report.json", "run report")?;
        let plant: PlantReport = read_json(dir, "plant.json", "plant report")?;
        let unanswered =
            plant_sim::replay::read_unanswered(&dir.join("unanswered.csv"), &plant.run_id)
                .map_err(bad)?;
        let recording = Self {
            unanswered,
            trajectory: trajectory(dir, &plant)?,
            dir: dir.to_path_buf(),
            record,
            plant_config,
            report,
            plant,
        };
        recording.check()?;
        Ok(recording)
    }

    /// The files agree with each other and with the disk as it is now.
    fn check(&self) -> Result<(), ReplayError> {
        let (plant, report) = (&self.plant, &self.report);
        if plant.run_id != report.run_id || plant.run_id != self.plant_config.run_id {
            return Err(bad(format!(
                "{}: plant.json, report.json and plant-config.json name other runs",
                self.dir.display()
            )));
        }
        if plant.lockstep && !plant.replayed {
            return Err(bad(
                "a lock-step run carries no real-time timing to replay: run it again",
            ));
        }
        if plant.rows_dropped > 0 {
            return Err(bad(format!(
                "trajectory.csv misses {} rows the recorder lost: the recording is incomplete",
                plant.rows_dropped
            )));
        }
        let record = &self.record;
        let scenario = Path::new(&record.scenario);
        match sha256_of(scenario) {
            Ok(sha) if sha == record.scenario_sha256 => {}
            Ok(_) => {
                return Err(bad(format!(
                    "{}: changed since the run",
                    scenario.display()
                )))
            }
            Err(e) => return Err(bad(e)),
        }
        for f in &record.files {
            match sha256_of(Path::new(&f.path)) {
                Ok(sha) if sha == f.sha256 => {}
                Ok(_) => return Err(bad(format!("{}: changed since the run", f.path))),
                Err(e) => return Err(bad(e)),
            }
        }
        let sensor = hil_common::Scenario::load(&record.scenario)
            .map_err(|e| bad(e.to_string()))?
            .sensor;
        match (sensor.map(|s| s.seed), record.sensor_seed) {
            (None, _) => Ok(()),
            (Some(_), None) => Err(bad(format!(
                "{}: names no sensor_seed for the scenario's [sensor]",
                self.dir.join(RECORD_FILE).display()
            ))),
            (Some(a), Some(b)) if a == b => Ok(()),
            (Some(a), Some(b)) => Err(bad(format!(
                "the scenario's [sensor] seed is {a}, the run's was {b}"
            ))),
        }
    }

    /// The timing the plant re-imposes: the recording's, changed as `what_if` says.
    pub fn timing(&self, what_if: &WhatIf) -> Result<Timing, ReplayError> {
        let column = |name: &str| -> Result<Vec<f64>, ReplayError> {
            self.trajectory
                .column(name)
                .map(Iterator::collect)
                .ok_or_else(|| bad(format!("trajectory.csv has no `{name}` column")))
        };
        // The recorded columns in TIMING_COLUMNS' order (delay_ns is recomputed, not imposed).
        let [latency, compute, missed, jitter, late, published_late] =
            std::array::from_fn(|i| column(TIMING_COLUMNS[i]));
        let (latency, compute, missed) = (latency?, compute?, missed?);
        let (jitter, late, published_late) = (jitter?, late?, published_late?);
        let [command, rejected, held] = ["u_command", "rejected", "held"].map(column);
        let (command, rejected, held) = (command?, rejected?, held?);
        let period = self.plant.period_s;
        let guard = plant_sim::process::DEADLINE_GUARD.as_secs_f64();
        let deadline_ns = 1e9 * (period - guard.min(period / 2.0));
        let mut drops = rand_pcg::Pcg64Mcg::seed_from_u64(what_if.seed);
        let rows = (0..latency.len())
            .map(|k| {
                let cut_short = RowFate {
                    missed: missed[k] != 0.0,
                    latency_ns: (!latency[k].is_nan()).then_some(latency[k] as u64),
                    command: command[k],
                    rejected: rejected[k] != 0.0,
                    held: held[k] != 0.0,
                }
                .answered()
                    == Answered::CutShort;
                let recorded = Timed {
                    sent: self.unanswered.binary_search(&(k as u64)).is_err(),
                    arrived: missed[k] == 0.0 && !latency[k].is_nan() && !cut_short,
                    latency_ns: latency[k],
                    compute_ns: compute[k],
                    jitter_ns: jitter[k],
                    late: late[k] as u64,
                    published_late: published_late[k] == 1.0,
                    cut_short,
                };
                worse(recorded, what_if, deadline_ns, &mut drops)
            })
            .collect();
        let ended_before_read = matches!(
            self.plant.exit,
            PlantExit::PlantDiverged | PlantExit::PlantFailed
        );
        let rows_len = self.trajectory.rows() as u64;
        Ok(Timing {
            steps: match ended_before_read {
                true => rows_len,
                false => rows_len.saturating_sub(1),
            },
            rows,
        })
    }
}

/// One sample's recorded timing made worse. A sample's own late answer is counted on its row.
fn worse(t: Timed, what_if: &WhatIf, deadline_ns: f64, drops: &mut impl Rng) -> Timed {
    let mut t = t;
    if what_if.scale_latency != 1.0 && !t.latency_ns.is_nan() {
        let was = t.arrived;
        t.latency_ns = (t.latency_ns * what_if.scale_latency).round();
        let from_schedule = t.latency_ns
            + if t.jitter_ns.is_nan() {
                0.0
            } else {
                t.jitter_ns
            };
        t.arrived = from_schedule <= deadline_ns;
        match (was, t.arrived) {
            (true, false) => t.late += 1,
            (false, true) => t.late = t.late.saturating_sub(1),
            _ => {}
        }
    }
    if what_if.drop_extra > 0.0 && t.arrived && drops.random::<f64>() < what_if.drop_extra {
        t.arrived = false;
        t.latency_ns = f64::NAN;
        t.compute_ns = f64::NAN;
    }
    t
}

/// trajectory.csv, checked to be this run's and whole: a row for every sample plant.json counts.
fn trajectory(dir: &Path, plant: &PlantReport) -> Result<Trajectory, ReplayError> {
    let path = dir.join("trajectory.csv");
    let read = recorded::read_trajectory(&path, &plant.run_id).map_err(|e| bad(e.to_string()))?;
    let rows = read.trajectory.rows() as u64;
    if read.truncated_tail || rows != plant.counts.samples {
        return Err(bad(format!(
            "{}: truncated: {rows} whole rows of the {} samples plant.json counts",
            path.display(),
            plant.counts.samples
        )));
    }
    if rows == 0 {
        return Err(bad(format!(
            "{}: no sample: the run ended ({:?}) before t = 0, in its warm-up, so it has no \
             timing to replay",
            path.display(),
            plant.exit
        )));
    }
    Ok(read.trajectory)
}

/// Where the replay first left the recording.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Difference {
    /// The sample (row) index.
    pub sample: u64,
    /// Its run time, s (NaN where one trajectory has no such row).
    #[serde(with = "hil_common::float")]
    pub t: f64,
    /// The first column that differs, or `rows` when one trajectory ends first.
    pub column: String,
    /// The recording's value.
    #[serde(with = "hil_common::float")]
    pub recorded: f64,
    /// The replay's value.
    #[serde(with = "hil_common::float")]
    pub replayed: f64,
    /// |replayed − recorded|.
    #[serde(with = "hil_common::float")]
    pub difference: f64,
}

/// The columns a what-if changes by design: the timing it imposes ([`WhatIf`]).
pub const TIMING_COLUMNS: [&str; 7] = [
    "latency_ns",
    "compute_ns",
    "missed",
    "jitter_ns",
    "late",
    "published_late",
    "delay_ns",
];

/// The first row and column where two trajectories differ, bit for bit (NaN equals NaN),
/// leaving out the columns named in `skip`.
pub fn first_difference(
    recorded: &Trajectory,
    replayed: &Trajectory,
    skip: &[&str],
) -> Option<Difference> {
    if recorded.columns != replayed.columns {
        return Some(Difference {
            sample: 0,
            t: 0.0,
            column: format!(
                "the header: {} against {}",
                recorded.columns.join(","),
                replayed.columns.join(",")
            ),
            recorded: f64::NAN,
            replayed: f64::NAN,
            difference: f64::NAN,
        });
    }
    let width = recorded.columns.len();
    let rows = recorded.rows().min(replayed.rows());
    for k in 0..rows {
        let (a, b) = (
            &recorded.values[k * width..(k + 1) * width],
            &replayed.values[k * width..(k + 1) * width],
        );
        let same = |x: f64, y: f64| x.to_bits() == y.to_bits() || (x.is_nan() && y.is_nan());
        let compared = |c: &usize| !skip.contains(&recorded.columns[*c].as_str());
        if let Some(c) = (0..width).filter(compared).find(|&c| !same(a[c], b[c])) {
            return Some(Difference {
                sample: k as u64,
                t: a[0],
                column: recorded.columns[c].clone(),
                recorded: a[c],
                replayed: b[c],
                difference: (b[c] - a[c]).abs(),
            });
        }
    }
    (recorded.rows() != replayed.rows()).then(|| Difference {
        sample: rows as u64,
        t: f64::NAN,
        column: "rows".into(),
        recorded: recorded.rows() as f64,
        replayed: replayed.rows() as f64,
        difference: (recorded.rows() as f64 - replayed.rows() as f64).abs(),
    })
}

/// What `hil replay` found (`replayed.json`).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Replayed {
    /// The recorded run's folder and id.
    pub source: String,
    /// Its run id.
    pub source_run_id: String,
    /// The replay's own run id.
    pub run_id: String,
    /// What was changed ([`WhatIf::changes`]; empty: a plain replay).
    pub changes: Vec<String>,
    /// The changes as numbers.
    pub what_if: WhatIf,
    /// A plain replay equalled the recording in every column of every row, and ended as it did.
    pub reproduced: bool,
    /// Where the replay first left the recording (None: nowhere).
    pub first_difference: Option<Difference>,
    /// Rows of each.
    pub rows_recorded: u64,
    /// Rows of the replay.
    pub rows_replayed: u64,
    /// The recording's consumed fraction of the delay budget.
    #[serde(with = "hil_common::float")]
    pub recorded_fraction: f64,
    /// The replay's.
    #[serde(with = "hil_common::float")]
    pub replayed_fraction: f64,
    /// The recording's verdict.
    pub recorded_pass: bool,
    /// How the recorded plant ended.
    pub recorded_exit: PlantExit,
    /// The replay's verdict and exit (its report.json beside).
    pub replayed_pass: bool,
    /// How the replayed plant ended.
    pub replayed_exit: PlantExit,
    /// Why the replayed run failed its gates, if it did.
    pub replayed_reasons: Vec<String>,
}

impl Replayed {
    /// Exit code: a plain replay 0 reproduced, 1 diverged; a what-if the replayed run's own.
    pub fn exit_code(&self, report: &Report) -> u8 {
        match self.what_if.is_plain() {
            true if self.reproduced => exit::OK,
            true => exit::CHECK_FAILED,
            false => live::exit_code(report),
        }
    }
}

/// Whether the replay ended as the recording: the same way where the plant or the controller
/// ended the run; where the run was ended from outside (a signal, a lost peer), by ending at the
/// same sample, which the rows show.
fn same_end(recorded: PlantExit, replayed: PlantExit) -> bool {
    use PlantExit::*;
    match recorded {
        Completed | PlantDiverged | PlantFailed | ControllerEnded => recorded == replayed,
        _ => true,
    }
}

/// What `hil replay` is asked.
#[derive(Debug, Clone)]
pub struct ReplayOptions {
    /// The recorded run's folder.
    pub run_dir: PathBuf,
    /// The replay's folder (new or empty).
    pub out: PathBuf,
    /// Empty a non-empty `out` first.
    pub overwrite: bool,
    /// Run this controller instead of the recorded one (a remote run's needs one).
    pub controller_cmd: Option<String>,
    /// The timing made worse.
    pub what_if: WhatIf,
    /// Keep the children's messages off the terminal.
    pub quiet: bool,
}

/// The replayed run's options: the recorded plant's, in lock-step over iceoryx2 on this host,
/// under `timing`.
fn run_options(
    rec: &Recording,
    options: &ReplayOptions,
    timing: PathBuf,
) -> Result<RunOptions, ReplayError> {
    let c = &rec.plant_config;
    let controller_cmd = match (&options.controller_cmd, &rec.record.controller) {
        (Some(cmd), _) => Some(cmd.clone()),
        (None, RecordedController::Foreign { command, .. }) => Some(command.clone()),
        (None, RecordedController::BuiltIn) => None,
        (None, RecordedController::Remote) => {
            return Err(bad(
                "the run's controller was started by hand (--controller remote): give \
                 --controller-cmd to replay it",
            ))
        }
    };
    let controller_name = match &rec.record.controller {
        RecordedController::Foreign { name, .. } if options.controller_cmd.is_none() => {
            name.clone()
        }
        _ => None,
    };
    Ok(RunOptions {
        lockstep: true,
        duration_s: Some(rec.plant.planned_duration_s),
        period_s: Some(rec.plant.period_s),
        inject_delay_s: c.inject_delay_s + options.what_if.add_delay_s,
        initial_state: c.initial_state.clone(),
        wake: controller::node::Wake::Spin,
        out: options.out.clone(),
        overwrite: options.overwrite,
        limits: rec.report.limits,
        plots: true,
        quiet: options.quiet,
        swap: c.swap.as_ref().map(|s| (s.at_s, s.to.clone())),
        ideal_sensor: c.ideal_sensor,
        rt_priority: None,
        cpus: None,
        lock_memory: false,
        host_baseline_s: 0.0,
        controller_cmd,
        controller_name,
        net: None,
        faults: Default::default(),
        controller_via: None,
        controller_connect: Vec::new(),
        remote_controller: false,
        controller_identity: None,
        warmup_periods: 0,
        replay_timing: Some(timing),
    })
}

/// Replays the recorded run: the result (also written as `replayed.json`) and the replay's report.
pub fn replay(options: &ReplayOptions) -> Result<(Replayed, Report), ReplayError> {
    options.what_if.check().map_err(bad)?;
    let rec = Recording::open(&options.run_dir)?;
    let resolved = ResolvedScenario::load(&rec.record.scenario).map_err(|e| bad(e.to_string()))?;
    let timing = rec.timing(&options.what_if)?;
    // The timing file goes in the claimed folder; the run options name it there.
    let mut run = run_options(&rec, options, PathBuf::new())?;
    let claimed = live::claim(&run)?;
    let timing_path = claimed.dir.path().join(TIMING_FILE);
    timing.write(&timing_path).map_err(|source| RunError::Io {
        what: format!("write {TIMING_FILE}"),
        source,
    })?;
    run.replay_timing = Some(timing_path);
    live::validate(&resolved, &run)?;
    let report = live::run(&resolved, &rec.report.budget, &run, &claimed)?;
    let replayed_path = claimed.dir.path().join("trajectory.csv");
    let replayed = recorded::read_trajectory(&replayed_path, &claimed.run_id)
        .map_err(RunError::Recorded)?
        .trajectory;
    let plain = options.what_if.is_plain();
    let skip: &[&str] = if plain { &[] } else { &TIMING_COLUMNS };
    let difference = first_difference(&rec.trajectory, &replayed, skip);
    let result = Replayed {
        source: rec.dir.display().to_string(),
        source_run_id: rec.plant.run_id.clone(),
        run_id: claimed.run_id.clone(),
        changes: options.what_if.changes(),
        what_if: options.what_if,
        reproduced: plain && difference.is_none() && same_end(rec.plant.exit, report.plant_exit),
        first_difference: difference,
        rows_recorded: rec.trajectory.rows() as u64,
        rows_replayed: replayed.rows() as u64,
        recorded_fraction: rec.report.consumed_fraction,
        replayed_fraction: report.consumed_fraction,
        recorded_pass: rec.report.pass,
        recorded_exit: rec.plant.exit,
        replayed_pass: report.pass,
        replayed_exit: report.plant_exit,
        replayed_reasons: report.reasons.clone(),
    };
    let text = serde_json::to_string_pretty(&result).expect("result serializes") + "\n";
    hil_common::files::write_atomic(&claimed.dir.path().join(RESULT_FILE), text.as_bytes())
        .map_err(|source| RunError::Io {
            what: format!("write {RESULT_FILE}"),
            source,
        })?;
    Ok((result, report))
}
