//! What a run left: the plant's report (its plant.json, or one rebuilt from the rows of a plant
//! that died), the controller's, each checked to be this run's.

use super::*;

/// The plant's report: its plant.json, or, when it died without one, what its rows give.
pub(super) fn plant_side(
    resolved: &ResolvedScenario,
    options: &RunOptions,
    run: &Claimed,
    status: &ExitStatus,
) -> Result<(PlantReport, Recorded), RunError> {
    let out = run.dir.path();
    let plant_json = out.join("plant.json");
    let csv = out.join("trajectory.csv");
    match std::fs::read_to_string(&plant_json) {
        Ok(text) => {
            let report: PlantReport = serde_json::from_str(&text)
                .map_err(|e| RunError::BadInput(format!("{}: {e}", plant_json.display())))?;
            of_this_run(&plant_json, &report.run_id, run)?;
            let large =
                std::fs::metadata(&csv).is_ok_and(|m| m.len() > recorded::SPARSE_ABOVE_BYTES);
            if large {
                // The stop's time must not grow with the run: the plant's own totals, and
                // the rows the outcome and plots need; `hil check` counts every row.
                let recorded = recorded::read_sparse(&csv, &run.run_id, &keep(resolved, options))?;
                return Ok((report, recorded));
            }
            let (recorded, rows) = recorded::read_run(&csv, &run.run_id, &keep(resolved, options))?;
            recorded::cross_check(&report, &rows)?;
            Ok((report, recorded))
        }
        Err(_) if status.code() == Some(i32::from(exit::BAD_INPUT)) && !csv.exists() => {
            Err(RunError::PlantRejectedInput)
        }
        Err(_) if status.code() == Some(i32::from(exit::IO)) => Err(RunError::PlantIo),
        Err(_) => {
            let (recorded, rows) =
                match recorded::read_run(&csv, &run.run_id, &keep(resolved, options)) {
                    Ok(read) => read,
                    Err(RecordedError::Io { .. }) => {
                        let empty = empty_recording(resolved);
                        let rows = recorded::bookkeeping(
                            &empty.trajectory,
                            options.period_s.unwrap_or(resolved.scenario.run.period_s),
                        );
                        (empty, rows)
                    }
                    Err(e) => return Err(e.into()),
                };
            let how = match last_words(out) {
                Ok(said) => format!(
                    "the plant process was ended ({}): {}",
                    ended(status),
                    said.trim()
                ),
                Err(_) => format!(
                    "the plant process died ({}) without its report",
                    ended(status)
                ),
            };
            let template = planned_plant_report(resolved, options, run);
            let (report, latencies) =
                recorded::lost_plant_report(template, &recorded.trajectory, rows, how);
            latencies
                .write_hgrm(out, &run.run_id)
                .map_err(io("write the recovered histograms"))?;
            Ok((report, recorded))
        }
    }
}

/// What the plant process said of its own end: its watchdog ended a hung call, or its FMU
/// called `exit` or crashed inside one.
pub fn last_words(out: &Path) -> std::io::Result<String> {
    std::fs::read_to_string(out.join(plant_sim::watchdog::WATCHDOG_FILE))
        .or_else(|_| std::fs::read_to_string(out.join(plant_sim::plant_end::FILE)))
}

/// Rows `hil run` holds in memory at most; a longer run keeps its judged windows whole and an
/// even sample of the rest (plots draw at most 8000 points a series anyway).
pub const ROWS_IN_MEMORY: usize = 1_000_000;

/// What of the trajectory the outcome and the plots need: the settle or hold window at the end,
/// the tracking window.
pub(super) fn keep(resolved: &ResolvedScenario, options: &RunOptions) -> recorded::Keep {
    let s = &resolved.scenario;
    recorded::Keep {
        period_s: options.period_s.unwrap_or(s.run.period_s),
        max_rows: ROWS_IN_MEMORY,
        tail_s: s.run.settle_window_s.max(crate::timeline::HOLD_S) + s.run.period_s,
        window: s.reference.as_ref().and_then(|r| r.error_window_s),
    }
}

/// An empty trajectory with the plant's columns, for a plant that wrote nothing.
pub(super) fn empty_recording(resolved: &ResolvedScenario) -> Recorded {
    let columns = plant_sim::node::columns(&resolved.state_names(), false, None);
    Recorded {
        trajectory: Trajectory {
            columns,
            values: Vec::new(),
        },
        run_id: None,
        truncated_tail: false,
    }
}

/// The plant report as planned before any sample: what a lost or never-started run starts from.
pub(super) fn planned_plant_report(
    resolved: &ResolvedScenario,
    options: &RunOptions,
    run: &Claimed,
) -> PlantReport {
    let s = &resolved.scenario;
    let planned = plant_sim::node::Planned {
        run_id: run.run_id.clone(),
        lockstep: options.lockstep,
        period_s: options.period_s.unwrap_or(s.run.period_s),
        inject_delay_s: options.inject_delay_s,
        duration_s: options.duration_s.unwrap_or(s.run.duration_s),
        replayed: options.replay_timing.is_some(),
    };
    let mut report = PlantReport::new(planned, s.name.clone(), resolved.state_names());
    report.exit = PlantExit::Interrupted;
    report
}

/// The controller's report, if it wrote one for this run.
pub(super) fn controller_side(
    run: &Claimed,
) -> Result<Option<controller::node::NodeReport>, RunError> {
    let path = run.dir.path().join("controller.json");
    // Absent when the controller died; present but unreadable is a defect worth saying.
    let Ok(text) = std::fs::read_to_string(&path) else {
        return Ok(None);
    };
    let report: controller::node::NodeReport = serde_json::from_str(&text)
        .map_err(|e| RunError::BadInput(format!("{}: {e}", path.display())))?;
    of_this_run(&path, &report.run_id, run)?;
    Ok(Some(report))
}

/// Err unless a file read back carries this run's id.
pub(super) fn of_this_run(path: &Path, found: &str, run: &Claimed) -> Result<(), RunError> {
    if found == run.run_id {
        return Ok(());
    }
    Err(RecordedError::OtherRun {
        path: path.display().to_string(),
        found: found.to_owned(),
        expected: run.run_id.clone(),
    }
    .into())
}
