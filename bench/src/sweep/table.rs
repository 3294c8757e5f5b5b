//! `sweep.csv`: one row per finished point, appended and flushed as it finishes, and read back
//! by `--resume` and `hil sweep-merge`.

use std::io::Write;
use std::path::Path;
use std::sync::Mutex;

use super::point::{value_text, PointResult};
use super::{Definition, Measure, Points, SweepError};
use crate::report::OutcomeKind;

/// The measure's columns, after the keys.
fn measure_columns(measure: Measure) -> &'static [&'static str] {
    match measure {
        Measure::MaxDelay => &[
            "analytic_delay_margin_s",
            "simulated_max_delay_s",
            "simulated_first_unstable_s",
            "two_stage_max_delay_s",
        ],
        Measure::Growth => &["growth_rate_per_s", "stable"],
        Measure::Outcome => &["stabilized", "outcome_kind", "outcome_ratio", "diverged"],
    }
}

/// `index`, the keys in `--vary` order, the measure's columns, `failure`.
pub fn header(definition: &Definition) -> Vec<String> {
    let mut h = vec!["index".to_owned()];
    h.extend(definition.keys());
    h.extend(
        measure_columns(definition.measure)
            .iter()
            .map(|c| c.to_string()),
    );
    h.push("failure".into());
    h
}

fn number(v: Option<f64>) -> String {
    v.map_or(String::new(), |x| format!("{x:e}"))
}

fn flag(v: Option<bool>) -> String {
    v.map_or(String::new(), |b| b.to_string())
}

fn kind_text(k: OutcomeKind) -> &'static str {
    match k {
        OutcomeKind::Regulation => "regulation",
        OutcomeKind::Tracking => "tracking",
        OutcomeKind::TwoStage => "two-stage",
    }
}

/// One point's row.
pub fn row(measure: Measure, r: &PointResult) -> Vec<String> {
    let mut row = vec![r.index.to_string()];
    row.extend(r.values.iter().map(value_text));
    match measure {
        Measure::MaxDelay => row.extend([
            number(r.analytic_delay_margin_s),
            number(r.simulated_max_delay_s),
            number(r.simulated_first_unstable_s),
            number(r.two_stage_max_delay_s),
        ]),
        Measure::Growth => row.extend([number(r.growth_rate_per_s), flag(r.stable)]),
        Measure::Outcome => row.extend([
            flag(r.stabilized),
            r.outcome_kind
                .map_or(String::new(), |k| kind_text(k).into()),
            number(r.outcome_ratio),
            flag(r.diverged),
        ]),
    }
    row.push(r.failure.clone().unwrap_or_default());
    row
}

/// The open sweep.csv, shared by the workers.
pub struct Table {
    writer: Mutex<csv::Writer<std::fs::File>>,
    measure: Measure,
}

fn io(what: String) -> impl FnOnce(std::io::Error) -> SweepError {
    move |source| SweepError::Io { what, source }
}

impl Table {
    /// A new sweep.csv with its header.
    pub fn create(out: &Path, definition: &Definition) -> Result<Self, SweepError> {
        let path = out.join("sweep.csv");
        let file =
            std::fs::File::create(&path).map_err(io(format!("create {}", path.display())))?;
        let table = Self {
            writer: Mutex::new(csv::Writer::from_writer(file)),
            measure: definition.measure,
        };
        table.write(&header(definition))?;
        Ok(table)
    }

    /// The existing sweep.csv, opened to append (after [`read`] cut any torn last line).
    pub fn append_to(out: &Path, definition: &Definition) -> Result<Self, SweepError> {
        let path = out.join("sweep.csv");
        let file = std::fs::OpenOptions::new()
            .append(true)
            .open(&path)
            .map_err(io(format!("open {}", path.display())))?;
        Ok(Self {
            writer: Mutex::new(csv::Writer::from_writer(file)),
            measure: definition.measure,
        })
    }

    /// Appends one point's row and flushes it to the file.
    pub fn push(&self, r: &PointResult) -> Result<(), SweepError> {
        self.write(&row(self.measure, r))
    }

    fn write(&self, fields: &[String]) -> Result<(), SweepError> {
        let mut w = self.writer.lock().unwrap_or_else(|p| p.into_inner());
        let written = w.write_record(fields).map_err(std::io::Error::from);
        written
            .and_then(|()| w.flush())
            .map_err(io("append to sweep.csv".into()))
    }
}

/// The finished points of `out/sweep.csv`. A last line without its newline (the process was
/// killed while writing it) is ignored, and with `repair` cut from the file; anything else that does not belong to
/// `definition` is an error.
pub fn read(
    out: &Path,
    definition: &Definition,
    repair: bool,
) -> Result<Vec<PointResult>, SweepError> {
    let path = out.join("sweep.csv");
    let corrupt = |why: String| SweepError::BadInput(format!("{}: {why}", path.display()));
    let bytes = std::fs::read(&path).map_err(io(format!("read {}", path.display())))?;
    let whole = bytes.iter().rposition(|b| *b == b'\n').map_or(0, |i| i + 1);
    if whole < bytes.len() && repair {
        let file = std::fs::OpenOptions::new()
            .write(true)
            .open(&path)
            .and_then(|f| f.set_len(whole as u64).map(|()| f))
            .and_then(|mut f| f.flush());
        file.map_err(io(format!("cut the torn last line of {}", path.display())))?;
    }
    let mut reader = csv::ReaderBuilder::new()
        .has_headers(true)
        .from_reader(&bytes[..whole]);
    let found: Vec<String> = reader
        .headers()
        .map_err(|e| corrupt(e.to_string()))?
        .iter()
        .map(str::to_owned)
        .collect();
    if found != header(definition) {
        return Err(corrupt(format!(
            "its columns {found:?} are not this sweep's {:?}",
            header(definition)
        )));
    }
    let points = definition.points()?;
    let mut results = Vec::new();
    for (line, record) in reader.records().enumerate() {
        let record = record.map_err(|e| corrupt(e.to_string()))?;
        let fields: Vec<&str> = record.iter().collect();
        let r = parse_row(definition, &points, &fields)
            .map_err(|why| corrupt(format!("row {}: {why}", line + 1)))?;
        results.push(r);
    }
    Ok(results)
}

/// A row back into its point, checked against the definition's own values for that index.
fn parse_row(
    definition: &Definition,
    points: &Points,
    fields: &[&str],
) -> Result<PointResult, String> {
    let keys = definition.vary.len();
    let index: usize = fields[0]
        .parse()
        .map_err(|_| format!("index `{}` is not a whole number", fields[0]))?;
    if index >= points.len() {
        return Err(format!("index {index} is beyond the sweep's points"));
    }
    let values = points.at(index);
    let written: Vec<String> = values.iter().map(value_text).collect();
    if written
        .iter()
        .map(String::as_str)
        .ne(fields[1..=keys].iter().copied())
    {
        return Err(format!(
            "point {index} has values {:?}, this sweep's are {written:?}",
            &fields[1..=keys]
        ));
    }
    let rest = &fields[keys + 1..];
    let num = |s: &str| -> Result<Option<f64>, String> {
        match s {
            "" => Ok(None),
            s => s
                .parse()
                .map(Some)
                .map_err(|_| format!("`{s}` is not a number")),
        }
    };
    let boolean = |s: &str| -> Result<Option<bool>, String> {
        match s {
            "" => Ok(None),
            s => s
                .parse()
                .map(Some)
                .map_err(|_| format!("`{s}` is not true/false")),
        }
    };
    let mut r = super::point::PointResult {
        failure: Some(rest[rest.len() - 1])
            .filter(|f| !f.is_empty())
            .map(str::to_owned),
        ..super::point::PointResult::empty(index, values)
    };
    match definition.measure {
        Measure::MaxDelay => {
            r.analytic_delay_margin_s = num(rest[0])?;
            r.simulated_max_delay_s = num(rest[1])?;
            r.simulated_first_unstable_s = num(rest[2])?;
            r.two_stage_max_delay_s = num(rest[3])?;
        }
        Measure::Growth => {
            r.growth_rate_per_s = num(rest[0])?;
            r.stable = boolean(rest[1])?;
        }
        Measure::Outcome => {
            r.stabilized = boolean(rest[0])?;
            r.outcome_kind = match rest[1] {
                "" => None,
                k => Some(
                    [
                        OutcomeKind::Regulation,
                        OutcomeKind::Tracking,
                        OutcomeKind::TwoStage,
                    ]
                    .into_iter()
                    .find(|o| kind_text(*o) == k)
                    .ok_or_else(|| format!("`{k}` is not an outcome kind"))?,
                ),
            };
            r.outcome_ratio = num(rest[2])?;
            r.diverged = boolean(rest[3])?;
        }
    }
    Ok(r)
}
