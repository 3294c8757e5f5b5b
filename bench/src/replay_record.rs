//! What a run folder carries for `hil replay` (docs/replay.md): `replay.json`, [`Record`]. Written
//! by `hil run` before its processes start; read by [`crate::replay`].

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::ResolvedScenario;

/// The replay record's file in a run folder.
pub const RECORD_FILE: &str = "replay.json";
/// The format this release writes and reads.
pub const FORMAT: u32 = 1;
/// The timing file a replay hands its plant.
pub const TIMING_FILE: &str = "replay-timing.csv";
/// The replay's result, in its folder.
pub const RESULT_FILE: &str = "replayed.json";

/// What `hil run` records for a replay (`replay.json`).
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Record {
    /// [`FORMAT`] when written.
    pub replay_format: u32,
    /// The scenario file the plant read (a built-in's copy in the run folder).
    pub scenario: String,
    /// Its SHA-256.
    pub scenario_sha256: String,
    /// Every FMU or scenario file the plant opened besides (the plant's FMU, a swap target).
    pub files: Vec<Digest>,
    /// The `[sensor]`'s noise seed, where the scenario has a sensor.
    pub sensor_seed: Option<u64>,
    /// How the controller ran.
    pub controller: RecordedController,
}

/// A file and its SHA-256.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Digest {
    /// The path as the run resolved it.
    pub path: String,
    /// Hex SHA-256 of its bytes.
    pub sha256: String,
}

/// How a recorded run's controller ran.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case")]
pub enum RecordedController {
    /// The project's controller (also through `--controller-via`).
    BuiltIn,
    /// `--controller-cmd`: the command, and the name it ran under.
    Foreign {
        /// The shell command.
        command: String,
        /// `--controller-name`.
        name: Option<String>,
    },
    /// `--controller remote`: started by hand; a replay needs `--controller-cmd`.
    Remote,
}

/// Why replay.json could not be written.
#[derive(Debug, thiserror::Error)]
pub enum ReplayRecordError {
    /// A file the run opens cannot be read (exit 2).
    #[error("{0}")]
    Read(String),
    /// replay.json could not be written (exit 3).
    #[error("cannot write replay.json: {0}")]
    Write(std::io::Error),
}

/// Hex SHA-256 of a file's bytes ([`crate::signature::digest_of`]).
pub fn sha256_of(path: &Path) -> Result<String, String> {
    crate::signature::digest_of(path).map_err(|e| e.to_string())
}

/// Writes `replay.json` into `dir` for a run about to start: the scenario file the plant reads
/// (`scenario_arg`), the swap target, how the controller runs.
pub fn write_record(
    dir: &Path,
    resolved: &ResolvedScenario,
    scenario_arg: &str,
    swap_to: Option<&str>,
    controller: RecordedController,
) -> Result<(), ReplayRecordError> {
    let s = &resolved.scenario;
    let digest = |path: PathBuf| -> Result<Digest, ReplayRecordError> {
        Ok(Digest {
            sha256: sha256_of(&path).map_err(ReplayRecordError::Read)?,
            path: path.display().to_string(),
        })
    };
    let fmu_of = |scenario: &hil_common::Scenario, source: &str| match &scenario.plant {
        hil_common::scenario::PlantSpec::Fmu(f) => {
            Some(plant_sim::fmu_import::resolve_path(&f.path, source))
        }
        _ => None,
    };
    let mut opened: Vec<PathBuf> = fmu_of(s, scenario_arg).into_iter().collect();
    if let Some(to) = swap_to {
        if Path::new(to).is_file() {
            opened.push(PathBuf::from(to));
        }
        // A swap to a scenario opens its FMU too (validated before the run).
        if let Ok(target) = hil_common::Scenario::load(to) {
            opened.extend(fmu_of(&target, to));
        }
    }
    let files = opened
        .into_iter()
        .map(digest)
        .collect::<Result<Vec<_>, _>>()?;
    let record = Record {
        replay_format: FORMAT,
        scenario: scenario_arg.to_owned(),
        scenario_sha256: sha256_of(Path::new(scenario_arg)).unwrap_or_default(),
        files,
        sensor_seed: s.sensor.as_ref().map(|s| s.seed),
        controller,
    };
    let text = serde_json::to_string_pretty(&record).expect("record serializes") + "\n";
    hil_common::files::write_atomic(&dir.join(RECORD_FILE), text.as_bytes())
        .map_err(ReplayRecordError::Write)
}
