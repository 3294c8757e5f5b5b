//! `hil check`: a stored run folder judged again (docs/report.md). The signature (with a key),
//! the report's own consistency, the files beside it ([`crate::check`]), then the verdict under
//! the command line's limits or their documented defaults, never the report's.

use std::path::{Path, PathBuf};

use hil_common::bounds::BoundsError;

use crate::recorded::RecordedError;
use crate::report::{check_consistency, judge, Limits, Report};
use crate::signature::SignatureError;

/// Why `hil check` refuses a run folder rather than judge it (exit 2); each names the file.
#[derive(Debug, thiserror::Error)]
pub enum CheckError {
    /// A limit on the command line is out of range.
    #[error(transparent)]
    Limit(#[from] BoundsError),
    /// The key cannot be read.
    #[error(transparent)]
    Key(SignatureError),
    /// The folder's signature does not hold for the key.
    #[error("{}: the signature does not hold: {source}", dir.display())]
    Signature {
        /// The run folder.
        dir: PathBuf,
        /// Which file and why.
        source: SignatureError,
    },
    /// report.json cannot be read.
    #[error("cannot read {}: {source}", path.display())]
    Unreadable {
        /// The report.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// report.json is no report of this version.
    #[error("{} is not a hil run report: {source}{hint}", path.display())]
    NotAReport {
        /// The report.
        path: PathBuf,
        /// The parse error.
        source: serde_json::Error,
        /// What to do about it, where known.
        hint: &'static str,
    },
    /// plant.json is another run's.
    #[error(
        "{} is of run {found}, the report of run {run_id}: files from another run",
        plant.display()
    )]
    ForeignPlant {
        /// plant.json.
        plant: PathBuf,
        /// The run it names ("unknown" when none).
        found: String,
        /// The report's run.
        run_id: String,
    },
    /// trajectory.csv is unreadable or another run's.
    #[error(transparent)]
    Rows(#[from] RecordedError),
    /// A host baseline file and the report disagree.
    #[error("{0}")]
    Baseline(String),
    /// The report's figures disagree with one another.
    #[error("{}: {detail}", path.display())]
    Inconsistent {
        /// The report.
        path: PathBuf,
        /// What disagrees.
        detail: String,
    },
    /// The report disagrees with the rows or with plant.json.
    #[error("{0}")]
    Disagrees(String),
}

/// `hil check`'s limits as given on its command line (None: the documented default).
#[derive(Debug, Clone, Copy, Default)]
pub struct Asked {
    /// `--max-fraction` (default 1).
    pub max_fraction: Option<f64>,
    /// `--max-misses` (default: none).
    pub max_misses: Option<u64>,
    /// `--max-rejected` (default 0).
    pub max_rejected: u64,
    /// `--max-open-loop` (default: the allowed delay).
    pub max_open_loop_s: Option<f64>,
}

impl Asked {
    /// The limits applied: these, or their defaults.
    pub fn limits(self) -> Limits {
        Limits {
            max_fraction: self.max_fraction.unwrap_or(Limits::default().max_fraction),
            max_misses: self.max_misses,
            max_rejected: self.max_rejected,
            max_open_loop_s: self.max_open_loop_s,
        }
    }

    /// Each given limit is finite and in range.
    pub fn check(self) -> Result<(), BoundsError> {
        if let Some(f) = self.max_fraction {
            hil_common::bounds::within("--max-fraction", f, f64::MIN_POSITIVE, f64::MAX)?;
        }
        if let Some(s) = self.max_open_loop_s {
            hil_common::bounds::within("--max-open-loop", s, f64::MIN_POSITIVE, 1e7)?;
        }
        Ok(())
    }
}

/// A folder judged again.
#[derive(Debug)]
pub struct Rejudged {
    /// The report, its verdict re-derived under `limits`.
    pub report: Report,
    /// The limits applied.
    pub limits: Limits,
    /// What the check says besides the verdict (a signature, limits that differ from the run's).
    pub notes: Vec<String>,
    /// The report's path.
    pub path: PathBuf,
}

/// Judges the run at `path` (its report.json, or the folder holding it) again; Err (exit 2)
/// names what is missing, unreadable or inconsistent.
pub fn rejudge(path: &Path, asked: Asked, key: Option<&Path>) -> Result<Rejudged, CheckError> {
    asked.check()?;
    let path = match path.is_dir() {
        true => path.join("report.json"),
        false => path.to_path_buf(),
    };
    let dir = path.parent().unwrap_or(Path::new("."));
    let mut notes = Vec::new();
    signed(dir, key, &mut notes)?;
    let mut report = load(&path)?;
    same_run(&path, &report.run_id)?;
    same_baseline(&path, &report).map_err(CheckError::Baseline)?;
    check_consistency(&report).map_err(|detail| CheckError::Inconsistent {
        path: path.clone(),
        detail,
    })?;
    crate::check::against_rows(&report, dir).map_err(CheckError::Disagrees)?;
    crate::check::against_plant(&report, dir).map_err(CheckError::Disagrees)?;
    let limits = asked.limits();
    if report.limits != limits {
        notes.push(format!(
            "note: the run was judged with {:?}; this check applies {limits:?}",
            report.limits
        ));
    }
    judge(&mut report, limits);
    Ok(Rejudged {
        report,
        limits,
        notes,
        path,
    })
}

/// report.json, read and parsed.
fn load(path: &Path) -> Result<Report, CheckError> {
    let text = std::fs::read_to_string(path).map_err(|source| CheckError::Unreadable {
        path: path.into(),
        source,
    })?;
    serde_json::from_str(&text).map_err(|source| CheckError::NotAReport {
        path: path.into(),
        hint: match source.to_string().contains("missing field") {
            true => {
                " (a report without the figures its verdict is re-derived from, such as \
                 outcome.kind and outcome.tolerance, cannot be re-judged: run it again)"
            }
            false => "",
        },
        source,
    })
}

/// `hil check --key`: the folder's signature verified, or a note that it has one unverified.
fn signed(dir: &Path, key: Option<&Path>, notes: &mut Vec<String>) -> Result<(), CheckError> {
    let Some(key) = key else {
        if dir.join(crate::signature::FILE).is_file() {
            notes.push("note: the folder is signed; --key FILE verifies it".into());
        }
        return Ok(());
    };
    let key = crate::signature::SignKey::read(key).map_err(CheckError::Key)?;
    let files = crate::signature::verify(dir, &key).map_err(|source| CheckError::Signature {
        dir: dir.into(),
        source,
    })?;
    notes.push(format!("signature: {files} files as the run signed them"));
    Ok(())
}

/// The plant.json and trajectory.csv beside a report, where present, are of the report's run.
fn same_run(report: &Path, run_id: &str) -> Result<(), CheckError> {
    let dir = report.parent().unwrap_or(Path::new("."));
    let plant = dir.join("plant.json");
    if let Ok(text) = std::fs::read_to_string(&plant) {
        let found = serde_json::from_str::<serde_json::Value>(&text)
            .ok()
            .and_then(|v| v.get("run_id")?.as_str().map(String::from));
        if found.as_deref() != Some(run_id) {
            return Err(CheckError::ForeignPlant {
                plant,
                found: found.unwrap_or_else(|| "unknown".into()),
                run_id: run_id.into(),
            });
        }
    }
    let csv = dir.join("trajectory.csv");
    if csv.is_file() {
        crate::recorded::check_run_id(&csv, run_id)?;
    }
    Ok(())
}

/// The report's host baselines are the host_baseline.json and host_baseline_after.json beside
/// it, and each file is there iff the report has that baseline.
fn same_baseline(report_path: &Path, report: &Report) -> Result<(), String> {
    let dir = report_path.parent().unwrap_or(Path::new("."));
    same_baseline_file(&dir.join("host_baseline.json"), &report.host_baseline)?;
    same_baseline_file(
        &dir.join("host_baseline_after.json"),
        &report.host_baseline_after,
    )
}

/// `file` holds `baseline`, or is absent when it is None.
fn same_baseline_file(
    file: &Path,
    baseline: &Option<crate::host_check::HostBaseline>,
) -> Result<(), String> {
    let on_disk = match std::fs::read_to_string(file) {
        Ok(text) => Some(
            serde_json::from_str::<crate::host_check::HostBaseline>(&text)
                .map_err(|e| format!("{}: {e}", file.display()))?,
        ),
        Err(_) => None,
    };
    match (baseline, on_disk) {
        (None, None) => Ok(()),
        (Some(r), Some(f)) if *r == f => Ok(()),
        (Some(_), None) => Err(format!(
            "the report has a host baseline but {} is missing",
            file.display()
        )),
        _ => Err(format!(
            "the report's host baseline is not the one in {}",
            file.display()
        )),
    }
}
