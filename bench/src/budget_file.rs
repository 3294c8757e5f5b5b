//! The budget file (docs/report.md): the live maximum delay `hil sweep-delay --lockstep` measured
//! for a controller, tied to the scenario, period and controller command it was measured on, for
//! a later `hil run --budget FILE`.
//!
//! The run re-derives the allowed delay from the raw figures (`swept_max_delay_s + h/2`) and
//! refuses a file that is inconsistent, out of range, or of another scenario, period or
//! controller.
//!
//! ```
//! use hil::budget_file::BudgetFile;
//! let text = r#"{"kind": "fnn-hil budget", "version": 1, "scenario": "pendulum",
//!   "scenario_sha256": "00", "period_s": 0.001, "controller_cmd": "python3 ctl.py",
//!   "mode": "lockstep", "swept_max_delay_s": 0.02, "first_unstable_s": 0.0201,
//!   "tolerance_s": 1e-4, "sampling_delay_s": 0.0005, "allowed_delay_s": 0.0205,
//!   "analytic_delay_margin_s": null, "probes": 9, "sweep_run": "sweep.json"}"#;
//! let file = BudgetFile::parse(text, "budget.json").unwrap();
//! assert_eq!(file.allowed_delay(), 0.0205);
//! ```

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::ResolvedScenario;
use hil_common::bounds::{self, DELAY_MAX_S};

/// `kind` of every budget file.
pub const KIND: &str = "fnn-hil budget";
/// The budget file format this build writes and reads.
pub const VERSION: u32 = 1;
/// A budget file is a few hundred bytes; anything past this is not one.
const MAX_BYTES: u64 = 1 << 16;

/// A controller's measured delay budget.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BudgetFile {
    /// Always [`KIND`].
    pub kind: String,
    /// [`VERSION`].
    pub version: u32,
    /// The scenario's name.
    pub scenario: String,
    /// SHA-256 of the scenario's text: an edited scenario needs a new sweep.
    pub scenario_sha256: String,
    /// SHA-256 of an FMU plant's file.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub plant_sha256: Option<String>,
    /// SHA-256 of the controller FMU swept in the FNN's place, if one was.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub controller_fmu_sha256: Option<String>,
    /// Sample period h, s.
    pub period_s: f64,
    /// The `--controller-cmd` swept; none for the built-in controller.
    pub controller_cmd: Option<String>,
    /// The sweep's `--controller-name`: when set, a run is matched by this name, not by its
    /// command line (the user vouches that the name is the same controller).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub controller_name: Option<String>,
    /// Always "lockstep": a real-time maximum already has the transport taken out.
    pub mode: String,
    /// The largest injected delay the live loop survived, s.
    pub swept_max_delay_s: f64,
    /// The smallest injected delay it did not survive, s.
    pub first_unstable_s: f64,
    /// The bisection's bracket width, s.
    pub tolerance_s: f64,
    /// h/2, s.
    pub sampling_delay_s: f64,
    /// swept_max_delay_s + h/2: the total delay the loop tolerates, s.
    pub allowed_delay_s: f64,
    /// The analytic margin of the scenario's `[external] gain` or FNN design, beside it, s.
    pub analytic_delay_margin_s: Option<f64>,
    /// Live probes of the sweep.
    pub probes: usize,
    /// The sweep's report.
    pub sweep_run: String,
}

/// Why a budget file cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum BudgetFileError {
    /// Unreadable.
    #[error("cannot read the budget file {path}: {source}")]
    Read {
        /// The file.
        path: String,
        /// The OS error.
        source: std::io::Error,
    },
    /// Not a budget file of this format.
    #[error("{path} is not a budget file (hil sweep-delay --lockstep writes one): {message}")]
    Parse {
        /// The file.
        path: String,
        /// What was wrong.
        message: String,
    },
    /// A figure is out of range or disagrees with the others.
    #[error("the budget file {path} is unusable: {message}")]
    Invalid {
        /// The file.
        path: String,
        /// What was wrong.
        message: String,
    },
    /// Measured on something else than this run.
    #[error(
        "the budget file {path} was measured for {what} {file_value}, this run has {run_value}: \
         run hil sweep-delay --lockstep again for it"
    )]
    Mismatch {
        /// The file.
        path: String,
        /// Which property.
        what: &'static str,
        /// The file's.
        file_value: String,
        /// This run's.
        run_value: String,
    },
}

/// What a run is, for matching against a budget file.
pub struct RunIdentity<'a> {
    /// The scenario.
    pub resolved: &'a ResolvedScenario,
    /// The run's sample period, s.
    pub period_s: f64,
    /// Its `--controller-cmd`.
    pub controller_cmd: Option<&'a str>,
    /// Its `--controller-name`.
    pub controller_name: Option<&'a str>,
}

impl BudgetFile {
    /// Reads and validates `path`.
    pub fn load(path: &Path) -> Result<Self, BudgetFileError> {
        use std::io::Read;
        let name = path.display().to_string();
        let read = |source| BudgetFileError::Read {
            path: name.clone(),
            source,
        };
        let mut text = String::new();
        std::fs::File::open(path)
            .map_err(read)?
            .take(MAX_BYTES + 1)
            .read_to_string(&mut text)
            .map_err(read)?;
        if text.len() as u64 > MAX_BYTES {
            return Err(BudgetFileError::Parse {
                path: name,
                message: format!("larger than {MAX_BYTES} bytes"),
            });
        }
        Self::parse(&text, &name)
    }

    /// Parses and validates budget-file text; `path` names it in errors.
    pub fn parse(text: &str, path: &str) -> Result<Self, BudgetFileError> {
        let parse = |message: String| BudgetFileError::Parse {
            path: path.into(),
            message,
        };
        let file: Self = serde_json::from_str(text).map_err(|e| parse(e.to_string()))?;
        if file.kind != KIND {
            return Err(parse(format!("kind is {:?}, not {KIND:?}", file.kind)));
        }
        if file.version != VERSION {
            return Err(parse(format!(
                "format version {}, this build reads version {VERSION}",
                file.version
            )));
        }
        file.validate()
            .map_err(|message| BudgetFileError::Invalid {
                path: path.into(),
                message,
            })?;
        Ok(file)
    }

    /// Every figure in range and the derived ones re-derived from the raw ones.
    fn validate(&self) -> Result<(), String> {
        let e = |e: bounds::BoundsError| e.to_string();
        bounds::within("period_s", self.period_s, 1e-5, 1.0).map_err(e)?;
        bounds::within(
            "swept_max_delay_s",
            self.swept_max_delay_s,
            0.0,
            DELAY_MAX_S,
        )
        .map_err(e)?;
        bounds::within("tolerance_s", self.tolerance_s, 1e-9, DELAY_MAX_S).map_err(e)?;
        if !(self.first_unstable_s > self.swept_max_delay_s
            && self.first_unstable_s - self.swept_max_delay_s <= self.tolerance_s * (1.0 + 1e-9))
        {
            return Err(format!(
                "first_unstable_s {} is not within tolerance_s {} above swept_max_delay_s {}",
                self.first_unstable_s, self.tolerance_s, self.swept_max_delay_s
            ));
        }
        if self.mode != "lockstep" {
            return Err(format!(
                "mode {:?}: only a lock-step sweep gives a budget (a real-time maximum already \
                 has the transport taken out)",
                self.mode
            ));
        }
        let same = |a: f64, b: f64| (a - b).abs() <= 1e-12 * b.abs().max(1.0);
        for (key, stored, derived, how) in [
            (
                "sampling_delay_s",
                self.sampling_delay_s,
                self.period_s / 2.0,
                "period_s / 2",
            ),
            (
                "allowed_delay_s",
                self.allowed_delay_s,
                self.allowed_delay(),
                "swept_max_delay_s + period_s / 2",
            ),
        ] {
            if !same(stored, derived) {
                return Err(format!("{key} is {stored}, but {how} is {derived}"));
            }
        }
        Ok(())
    }

    /// The allowed delay from the raw figures: swept maximum + h/2.
    pub fn allowed_delay(&self) -> f64 {
        self.swept_max_delay_s + self.period_s / 2.0
    }

    /// Err unless the file was measured on this run's scenario, plant, period and controller.
    pub fn matches(&self, path: &Path, run: &RunIdentity) -> Result<(), BudgetFileError> {
        let mismatch = |what, file_value: String, run_value: String| BudgetFileError::Mismatch {
            path: path.display().to_string(),
            what,
            file_value,
            run_value,
        };
        let scenario = &run.resolved.scenario;
        if self.scenario != scenario.name || self.scenario_sha256 != scenario.sha256 {
            return Err(mismatch(
                "scenario",
                format!("{} (sha256 {})", self.scenario, self.scenario_sha256),
                format!("{} (sha256 {})", scenario.name, scenario.sha256),
            ));
        }
        let files = [
            (
                "plant",
                "the FMU",
                "no FMU",
                &self.plant_sha256,
                plant_sha256 as Hash,
            ),
            (
                "controller FMU",
                "the controller FMU",
                "no controller FMU",
                &self.controller_fmu_sha256,
                controller_fmu_sha256,
            ),
        ];
        for (what, path, none, in_file, hash) in files {
            let in_run = hash(run.resolved).map_err(|source| BudgetFileError::Read {
                path: path.into(),
                source,
            })?;
            if *in_file != in_run {
                let show = |s: &Option<String>| s.clone().unwrap_or_else(|| none.into());
                return Err(mismatch(what, show(in_file), show(&in_run)));
            }
        }
        if (self.period_s - run.period_s).abs() > 1e-15 {
            return Err(mismatch(
                "period",
                format!("{} s", self.period_s),
                format!("{} s", run.period_s),
            ));
        }
        if let Some(name) = &self.controller_name {
            return match run.controller_name == Some(name.as_str()) {
                true => Ok(()),
                false => Err(mismatch(
                    "controller name",
                    format!("{name:?}"),
                    run.controller_name
                        .map_or("none (give --controller-name)".into(), |n| format!("{n:?}")),
                )),
            };
        }
        if self.controller_cmd.as_deref() != run.controller_cmd {
            let show =
                |c: Option<&str>| c.map_or("the built-in controller".into(), |c| format!("{c:?}"));
            return Err(mismatch(
                "controller",
                show(self.controller_cmd.as_deref()),
                show(run.controller_cmd),
            ));
        }
        Ok(())
    }
}

/// The SHA-256 of one of a run's files, None where it has none.
type Hash = fn(&ResolvedScenario) -> Result<Option<String>, std::io::Error>;

/// SHA-256 of the controller FMU's file; None without one.
pub fn controller_fmu_sha256(
    resolved: &ResolvedScenario,
) -> Result<Option<String>, std::io::Error> {
    match &resolved.controller_fmu {
        Some(spec) => {
            let bytes = std::fs::read(&spec.path)?;
            Ok(Some(hil_common::scenario::sha256_hex(&bytes)))
        }
        None => Ok(None),
    }
}

/// SHA-256 of an FMU plant's file; None for a native plant.
pub fn plant_sha256(resolved: &ResolvedScenario) -> Result<Option<String>, std::io::Error> {
    match &resolved.scenario.plant {
        hil_common::scenario::PlantSpec::Fmu(fmu) => {
            let bytes = std::fs::read(plant_sim::fmu_import::resolve_path(
                &fmu.path,
                &resolved.scenario.source,
            ))?;
            Ok(Some(hil_common::scenario::sha256_hex(&bytes)))
        }
        _ => Ok(None),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const GOOD: &str = r#"{"kind": "fnn-hil budget", "version": 1, "scenario": "pendulum",
      "scenario_sha256": "00", "period_s": 0.001, "controller_cmd": "python3 ctl.py",
      "mode": "lockstep", "swept_max_delay_s": 0.02, "first_unstable_s": 0.0201,
      "tolerance_s": 1e-4, "sampling_delay_s": 0.0005, "allowed_delay_s": 0.0205,
      "analytic_delay_margin_s": null, "probes": 9, "sweep_run": "sweep.json"}"#;

    fn error_of(from: &str, to: &str) -> String {
        let text = GOOD.replace(from, to);
        assert_ne!(text, GOOD, "{from} not in the good file");
        BudgetFile::parse(&text, "b.json").unwrap_err().to_string()
    }

    #[test]
    fn the_allowed_delay_is_the_swept_maximum_plus_half_a_period() {
        let file = BudgetFile::parse(GOOD, "b.json").unwrap();
        assert_eq!(file.allowed_delay(), 0.02 + 0.0005);
    }

    #[test]
    fn figures_out_of_range_or_inconsistent_are_refused() {
        for (from, to, said) in [
            (r#""version": 1"#, r#""version": 2"#, "format version 2"),
            (
                r#""kind": "fnn-hil budget""#,
                r#""kind": "x""#,
                "kind is \"x\"",
            ),
            (
                r#""probes": 9"#,
                r#""probes": 9, "extra": 1"#,
                "unknown field `extra`",
            ),
            (
                r#""period_s": 0.001"#,
                r#""period_s": 1e400"#,
                "number out of range",
            ),
            (
                r#""swept_max_delay_s": 0.02"#,
                r#""swept_max_delay_s": -0.02"#,
                "swept_max_delay_s",
            ),
            (
                r#""first_unstable_s": 0.0201"#,
                r#""first_unstable_s": 0.03"#,
                "within tolerance_s",
            ),
            (
                r#""first_unstable_s": 0.0201"#,
                r#""first_unstable_s": 0.01"#,
                "within tolerance_s",
            ),
            (
                r#""mode": "lockstep""#,
                r#""mode": "real-time""#,
                "only a lock-step sweep",
            ),
            (
                r#""allowed_delay_s": 0.0205"#,
                r#""allowed_delay_s": 0.03"#,
                "allowed_delay_s is 0.03",
            ),
            (
                r#""sampling_delay_s": 0.0005"#,
                r#""sampling_delay_s": 0.001"#,
                "period_s / 2 is",
            ),
            (
                r#""tolerance_s": 1e-4"#,
                r#""tolerance_s": 0"#,
                "tolerance_s",
            ),
        ] {
            let e = error_of(from, to);
            assert!(e.contains(said), "{to}: {e}");
        }
    }

    #[test]
    fn a_file_too_large_to_be_a_budget_is_refused_unread() {
        let dir = std::env::temp_dir().join(format!("budget-file-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("big.json");
        std::fs::write(&path, vec![b' '; MAX_BYTES as usize + 10]).unwrap();
        let e = BudgetFile::load(&path).unwrap_err().to_string();
        std::fs::remove_dir_all(&dir).unwrap();
        assert!(e.contains("larger than"), "{e}");
    }
}
