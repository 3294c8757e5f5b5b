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
    /// The files written.
    pub files: Vec<String>,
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
    let plant_bin = live::sibling("plant-sim")?;
    let config = plant_sim::config::RunConfig {
        duration_s,
        period_s,
        open_loop: true,
        ..plant_sim::config::RunConfig::new(scenario_arg, "open-loop", out.to_path_buf())
    };
    let events_path = out.join(plant_sim::process::EVENTS_FILE);
    // This run's events only: plant-sim writes the file anew.
    let _ = std::fs::remove_file(&events_path);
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
        return Err(RunError::BadInput(format!(
            "the open-loop plant run failed (exit code {:?}, see its message above)",
            status.code()
        )));
    }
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
