//! What a run left on disk, read back: trajectory.csv with the run id on its first line, and the
//! plant's bookkeeping re-derived from its rows, both to cross-check plant.json and to report a
//! plant that died before writing it.

use std::io::{BufRead, BufReader};

use std::path::Path;

use hil_common::bounds::one_line;
use plant_sim::node::{PlantExit, PlantReport};
use plant_sim::record::{Latencies, SampleLatency, CSV_TAG};

use crate::simulate::Trajectory;

/// Why a recorded file cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum RecordedError {
    #[error("cannot read {path}: {source}")]
    Io {
        path: String,
        source: std::io::Error,
    },
    #[error("{path} line {line}: {problem}")]
    Malformed {
        path: String,
        line: usize,
        problem: String,
    },
    #[error("{path} was written by run {found}, not by this run ({expected})")]
    OtherRun {
        path: String,
        found: String,
        expected: String,
    },
    #[error("inconsistent run files: {0}")]
    Inconsistent(String),
}

/// A trajectory and what reading it found.
#[derive(Debug, Clone)]
pub struct Recorded {
    pub trajectory: Trajectory,
    /// The run id on the tag line (None for an untagged CSV, e.g. an open-loop run's).
    pub run_id: Option<String>,
    /// A last row cut short (the writer was killed mid-line) and left out.
    pub truncated_tail: bool,
}

/// Reads a CSV written by the plant: an optional tag line, the header, then numbers (`NaN` and
/// `inf` included). A cell that is no number is an error, never a silent NaN; a short last row
/// (a kill mid-write) is left out and said.
pub fn read_csv(path: &Path) -> Result<Recorded, RecordedError> {
    let shown = path.display().to_string();
    let file = std::fs::File::open(path).map_err(|source| RecordedError::Io {
        path: shown.clone(),
        source,
    })?;
    parse_csv(BufReader::new(file), &shown)
}

/// [`read_csv`] on any reader; `shown` names it in errors.
pub fn parse_csv(mut reader: impl BufRead, shown: &str) -> Result<Recorded, RecordedError> {
    let malformed = |line: usize, problem: String| RecordedError::Malformed {
        path: shown.to_owned(),
        line,
        problem,
    };
    let mut number = 0usize;
    // The next line and whether it ended in a newline (every line the plant finished does).
    let mut next = || -> Result<Option<(usize, String, bool)>, RecordedError> {
        let mut text = String::new();
        number += 1;
        match reader.read_line(&mut text) {
            Ok(0) => Ok(None),
            Ok(_) => {
                let whole = text.ends_with('\n');
                let trimmed = text.trim_end_matches(['\n', '\r']).to_owned();
                Ok(Some((number, trimmed, whole)))
            }
            Err(e) => Err(malformed(number, e.to_string())),
        }
    };
    let mut first = next()?.ok_or_else(|| malformed(1, "empty file".into()))?;
    let run_id = match first.1.strip_prefix(CSV_TAG) {
        Some(id) => {
            let id = id.trim().to_owned();
            first = next()?.ok_or_else(|| malformed(2, "no header".into()))?;
            Some(id)
        }
        None => None,
    };
    let columns: Vec<String> = first.1.split(',').map(String::from).collect();
    let width = columns.len();
    let mut values = Vec::new();
    let mut truncated_tail = false;
    while let Some((line, text, whole)) = next()? {
        if !whole {
            // A kill mid-write cut the last row short.
            truncated_tail = true;
            break;
        }
        let cells: Vec<&str> = text.split(',').collect();
        if cells.len() != width {
            return Err(malformed(
                line,
                format!("{} cells, the header has {width}", cells.len()),
            ));
        }
        for (c, cell) in cells.iter().enumerate() {
            let v = cell.parse::<f64>().map_err(|_| {
                malformed(
                    line,
                    format!(
                        "column {}: `{}` is not a number",
                        columns[c],
                        one_line(cell)
                    ),
                )
            })?;
            values.push(v);
        }
    }
    Ok(Recorded {
        trajectory: Trajectory { columns, values },
        run_id,
        truncated_tail,
    })
}

/// Reads the trajectory `run_id` wrote, refusing one another run wrote.
pub fn read_trajectory(path: &Path, run_id: &str) -> Result<Recorded, RecordedError> {
    let recorded = read_csv(path)?;
    match &recorded.run_id {
        Some(found) if found == run_id => Ok(recorded),
        found => Err(RecordedError::OtherRun {
            path: path.display().to_string(),
            found: found
                .clone()
                .unwrap_or_else(|| "unknown (no tag line)".into()),
            expected: run_id.to_owned(),
        }),
    }
}

/// The plant's counters and histograms as its rows give them.
#[derive(Debug, Clone, Default)]
pub struct RowBookkeeping {
    pub samples: u64,
    pub answered: u64,
    pub deadline_misses: u64,
    pub misses_published_late: u64,
    pub late_commands: u64,
    pub rejected_commands: u64,
    pub held_by_controller: u64,
    pub latencies: Latencies,
    pub last_t: Option<f64>,
}

/// Counts a plant trajectory's rows: each sample's miss, late, rejected and held flags and its
/// latencies.
pub fn bookkeeping(traj: &Trajectory) -> RowBookkeeping {
    let column = |name: &str| -> Vec<f64> {
        traj.column(name)
            .map(Iterator::collect)
            .unwrap_or_else(|| vec![0.0; traj.rows()])
    };
    let sum = |name: &str| column(name).iter().filter(|v| v.is_finite()).sum::<f64>() as u64;
    let missed = column("missed");
    let (latency, compute, jitter) = (
        column("latency_ns"),
        column("compute_ns"),
        column("jitter_ns"),
    );
    let mut latencies = Latencies::default();
    for i in 0..traj.rows() {
        let as_ns = |v: f64| (v.is_finite() && v >= 0.0).then_some(v as u64);
        latencies.record(&SampleLatency {
            answer_ns: as_ns(latency[i]).zip(as_ns(compute[i])),
            jitter_ns: as_ns(jitter[i]),
        });
    }
    let samples = traj.rows() as u64;
    let deadline_misses = missed.iter().filter(|m| **m != 0.0).count() as u64;
    RowBookkeeping {
        samples,
        answered: samples - deadline_misses,
        deadline_misses,
        misses_published_late: sum("published_late"),
        late_commands: sum("late"),
        rejected_commands: sum("rejected"),
        held_by_controller: sum("held"),
        latencies,
        last_t: traj.column("t").and_then(Iterator::last),
    }
}

/// Checks plant.json against the rows that reached disk.
pub fn cross_check(report: &PlantReport, rows: &RowBookkeeping) -> Result<(), RecordedError> {
    let mut problems = Vec::new();
    let mut same = |name: &str, stored: u64, counted: u64| {
        if stored != counted {
            problems.push(format!(
                "plant.json says {name} = {stored}, trajectory.csv counts {counted}"
            ));
        }
    };
    if report.rows_dropped == 0 {
        same("samples", report.samples, rows.samples);
        same(
            "deadline_misses",
            report.deadline_misses,
            rows.deadline_misses,
        );
        same("late_commands", report.late_commands, rows.late_commands);
        same(
            "rejected_commands",
            report.rejected_commands,
            rows.rejected_commands,
        );
    }
    same("rows_written", report.rows_written, rows.samples);
    match problems.is_empty() {
        true => Ok(()),
        false => Err(RecordedError::Inconsistent(problems.join("; "))),
    }
}

/// The plant's report rebuilt from its rows, for a plant process that died without writing
/// plant.json: exit `plant-lost`, the failure saying how it ended.
pub fn lost_plant_report(
    template: PlantReport,
    traj: &Trajectory,
    rows: RowBookkeeping,
    how: String,
) -> (PlantReport, Latencies) {
    let names = template.state_names.clone();
    let final_state = names
        .iter()
        .map(|n| traj.column(n).and_then(Iterator::last).unwrap_or(f64::NAN))
        .collect();
    let report = PlantReport {
        exit: PlantExit::PlantLost,
        samples: rows.samples,
        answered: rows.answered,
        deadline_misses: rows.deadline_misses,
        misses_published_late: rows.misses_published_late,
        late_commands: rows.late_commands,
        rejected_commands: rows.rejected_commands,
        held_by_controller: rows.held_by_controller,
        lost_at_s: rows.last_t,
        failure: Some(format!(
            "{how}; this report is built from the {} rows that reached trajectory.csv",
            rows.samples
        )),
        sim_time_s: rows.last_t.unwrap_or(0.0),
        final_state,
        latency_ns: rows.latencies.summary(),
        rows_written: rows.samples,
        ..template
    };
    (report, rows.latencies)
}

/// The largest |v| of `values`; NaN if any is NaN (a diverged state never looks settled).
pub fn max_abs(values: impl Iterator<Item = f64>) -> f64 {
    values.fold(0.0f64, |m, v| {
        if m.is_nan() || v.is_nan() {
            f64::NAN
        } else {
            m.max(v.abs())
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn write(text: &str) -> std::path::PathBuf {
        let path = std::env::temp_dir().join(format!(
            "hil-recorded-{}-{}.csv",
            std::process::id(),
            text.len()
        ));
        std::fs::write(&path, text).unwrap();
        path
    }

    #[test]
    fn tagged_rows_are_read_and_a_cut_last_row_is_left_out() {
        let path = write("# fnn-hil trajectory v1, run_id=r1\nt,x\n0,1\n0.001,NaN\n0.002,");
        let r = read_trajectory(&path, "r1").unwrap();
        assert_eq!(r.trajectory.rows(), 2);
        assert!(r.truncated_tail);
        assert!(r.trajectory.values[3].is_nan());
        let err = read_trajectory(&path, "r2").unwrap_err().to_string();
        assert!(err.contains("run r1") && err.contains("r2"), "{err}");
        std::fs::remove_file(path).unwrap();
    }

    #[test]
    fn a_cell_that_is_no_number_is_an_error_naming_line_and_column() {
        let path = write("t,x\n0,1\n0.001,abc\n0.002,3\n");
        let err = read_csv(&path).unwrap_err().to_string();
        assert!(err.contains("line 3") && err.contains("column x"), "{err}");
        std::fs::remove_file(path).unwrap();
    }

    #[test]
    fn max_abs_propagates_nan() {
        assert!(max_abs([1.0, f64::NAN, 2.0].into_iter()).is_nan());
        assert_eq!(max_abs([1.0, -3.0].into_iter()), 3.0);
    }
}
