//! `hil run --open-loop`: the plant process alone, its input held or scripted, every mapped
//! state and derivative recorded. How a user checks a third-party FMU before wiring it in.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

use hil_common::Scenario;
use serde::Serialize;

use crate::live::{self, RunError};
use crate::plot::{self, Panel};

/// `report.json` of an open-loop run.
#[derive(Debug, Clone, Serialize)]
pub struct OpenLoopReport {
    /// The scenario.
    pub scenario: String,
    /// "open-loop".
    pub mode: &'static str,
    /// Samples recorded.
    pub samples: usize,
    /// The CSV's columns.
    pub columns: Vec<String>,
    /// The last row.
    pub final_values: Vec<f64>,
    /// A Model Exchange FMU's events (null for other plants), as plant-sim wrote them.
    pub events: Option<plant_sim::fmu_import::EventLog>,
    /// The first sample whose state or derivative is NaN or infinite, as the closed loop judges
    /// a divergence: its time and column (null when every value stayed finite).
    pub diverged: Option<Diverged>,
    /// The files written.
    pub files: Vec<String>,
}

/// Where an open-loop run's plant went non-finite.
#[derive(Debug, Clone, Serialize)]
pub struct Diverged {
    /// The sample's time, s.
    #[serde(with = "hil_common::float")]
    pub t: f64,
    /// The first column found non-finite there.
    pub column: String,
}

/// The first row with a non-finite state or derivative (every column but `t` and `u`).
fn first_divergence(traj: &crate::simulate::Trajectory) -> Option<Diverged> {
    let width = traj.columns.len().max(1);
    traj.values.chunks(width).find_map(|row| {
        let bad = (1..width).find(|&c| traj.columns[c] != "u" && !row[c].is_finite())?;
        Some(Diverged {
            t: row[0],
            column: traj.columns[bad].clone(),
        })
    })
}

/// Runs `plant-sim --open-loop` to its end; Ok is its events file.
fn run_plant(
    scenario_arg: &str,
    duration_s: Option<f64>,
    period_s: Option<f64>,
    out: &Path,
) -> Result<PathBuf, RunError> {
    let plant_bin = live::sibling("plant-sim")?;
    let config = plant_sim::config::PlantRunConfig {
        duration_s,
        period_s,
        open_loop: true,
        ..plant_sim::config::PlantRunConfig::new(scenario_arg, "open-loop", out.to_path_buf())
    };
    let events_path = out.join(plant_sim::process::EVENTS_FILE);
    // This run's events only: plant-sim writes the file anew.
    let _ = std::fs::remove_file(&events_path);
    let _ = std::fs::remove_file(out.join(plant_sim::watchdog::WATCHDOG_FILE));
    let _ = std::fs::remove_file(out.join(plant_sim::plant_end::FILE));
    let config_path = out.join("plant-config.json");
    let text = serde_json::to_string_pretty(&config).expect("run config serializes");
    hil_common::files::write_atomic(&config_path, text.as_bytes()).map_err(|source| {
        RunError::Io {
            what: format!("write {}", config_path.display()),
            source,
        }
    })?;
    let mut cmd = Command::new(&plant_bin);
    cmd.arg("--config").arg(&config_path);
    let status = cmd
        .stdin(Stdio::null())
        .status()
        .map_err(|source| RunError::Io {
            what: format!("start {}", plant_bin.display()),
            source,
        })?;
    if !status.success() {
        if let Ok(said) = live::last_words(out) {
            return Err(RunError::PlantHung(said.trim().to_owned()));
        }
    }
    if !status.success() {
        return Err(RunError::BadInput(format!(
            "the open-loop plant run failed (exit code {:?}, see its message above)",
            status.code()
        )));
    }
    Ok(events_path)
}

/// Runs `plant-sim --open-loop` for the scenario and writes its CSV, plots and report.json.
pub fn run(
    scenario: &Scenario,
    scenario_arg: &str,
    duration_s: Option<f64>,
    period_s: Option<f64>,
    out: &Path,
) -> Result<OpenLoopReport, RunError> {
    std::fs::create_dir_all(out).map_err(|source| RunError::Io {
        what: format!("create {}", out.display()),
        source,
    })?;
    let events_path = run_plant(scenario_arg, duration_s, period_s, out)?;
    let csv = out.join("trajectory.csv");
    let traj = live::read_csv(&csv)?;
    let mut files = vec![csv.display().to_string()];
    let panels: Vec<Panel<'_>> = traj
        .columns
        .iter()
        .skip(1)
        .map(|c| Panel {
            title: c.clone(),
            solid: c,
            dashed: None,
        })
        .collect();
    match plot::trajectory(
        out,
        "trajectory",
        &format!("{} open loop", scenario.name),
        &traj,
        &panels,
    ) {
        Ok(f) => files.extend(f),
        Err(e) => eprintln!("warning: {e}"),
    }
    let events = read_events(&events_path)?;
    files.push(events_path.display().to_string());
    let rows = traj.rows();
    let width = traj.columns.len();
    let report = OpenLoopReport {
        scenario: scenario.name.clone(),
        mode: "open-loop",
        samples: rows,
        columns: traj.columns.clone(),
        final_values: traj.values[(rows.saturating_sub(1)) * width..].to_vec(),
        events,
        diverged: first_divergence(&traj),
        files: {
            let path: PathBuf = out.join("report.json");
            files.push(path.display().to_string());
            files
        },
    };
    let text = serde_json::to_string_pretty(&report).expect("report serializes");
    hil_common::files::write_atomic(&out.join("report.json"), (text + "\n").as_bytes()).map_err(
        |source| RunError::Io {
            what: "write report.json".into(),
            source,
        },
    )?;
    Ok(report)
}

/// The events plant-sim recorded in this run's events.json.
fn read_events(path: &Path) -> Result<Option<plant_sim::fmu_import::EventLog>, RunError> {
    #[derive(serde::Deserialize)]
    struct File {
        events: Option<plant_sim::fmu_import::EventLog>,
    }
    let text = std::fs::read_to_string(path).map_err(|source| RunError::Io {
        what: format!("read {}", path.display()),
        source,
    })?;
    serde_json::from_str::<File>(&text)
        .map(|f| f.events)
        .map_err(|e| RunError::BadInput(format!("{} is not plant-sim's: {e}", path.display())))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_first_non_finite_state_or_derivative_is_the_divergence_and_u_is_not_judged() {
        let traj = crate::simulate::Trajectory {
            columns: ["t", "x", "d_x", "u"].map(String::from).to_vec(),
            values: vec![
                0.0,
                1.0,
                0.0,
                f64::NAN, // u is the input, not judged
                0.1,
                2.0,
                f64::INFINITY,
                0.0, //
                0.2,
                f64::NAN,
                f64::NAN,
                0.0,
            ],
        };
        let d = first_divergence(&traj).unwrap();
        assert_eq!((d.t, d.column.as_str()), (0.1, "d_x"));
        let fine = crate::simulate::Trajectory {
            values: vec![0.0, 1.0, 0.0, f64::NAN],
            ..traj
        };
        assert!(first_divergence(&fine).is_none());
    }
}
