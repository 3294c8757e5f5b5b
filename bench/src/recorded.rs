//! What a run left on disk, read back: trajectory.csv with the run id on its first line, and the
//! plant's bookkeeping re-derived from its rows, both to cross-check plant.json and to report a
//! plant that died before writing it.

use std::io::{BufRead, BufReader, Read};

use std::path::Path;

use hil_common::bounds::one_line;
use plant_sim::command_age::{Answered, CommandAge, RowFate};
use plant_sim::node::OpenLoop;
use plant_sim::node::{PlantExit, PlantReport};
use plant_sim::record::{Latencies, SampleLatency, CSV_TAG};

use crate::simulate::Trajectory;

/// Why a recorded file cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum RecordedError {
    #[error("cannot read {path}: {source}")]
    /// The file cannot be read.
    Io {
        /// The file.
        path: String,
        /// The OS error.
        source: std::io::Error,
    },
    #[error("{path} line {line}: {problem}")]
    /// A line is not what the format says (unparsable cell, wrong width).
    Malformed {
        /// The file.
        path: String,
        /// The line, from 1.
        line: usize,
        /// What is wrong.
        problem: String,
    },
    #[error("{path} was written by run {found}, not by this run ({expected})")]
    /// The file carries another run's id.
    OtherRun {
        /// The file.
        path: String,
        /// The id it carries.
        found: String,
        /// This run's id.
        expected: String,
    },
    #[error("inconsistent run files: {0}")]
    /// The files disagree with each other.
    Inconsistent(String),
}

/// A trajectory and what reading it found.
#[derive(Debug, Clone)]
pub struct Recorded {
    /// The rows kept.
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
pub fn parse_csv(reader: impl BufRead, shown: &str) -> Result<Recorded, RecordedError> {
    let mut values = Vec::new();
    let header = visit_csv(reader, shown, |_, row| values.extend_from_slice(row))?;
    Ok(Recorded {
        trajectory: Trajectory {
            columns: header.columns,
            values,
        },
        run_id: header.run_id,
        truncated_tail: header.truncated_tail,
    })
}

/// What a CSV's first lines and its end said.
#[derive(Debug, Clone)]
pub struct Header {
    /// Column names.
    pub columns: Vec<String>,
    /// The tag line's run id.
    pub run_id: Option<String>,
    /// The last line was cut short (a killed writer); it is left out.
    pub truncated_tail: bool,
}

/// Reads the CSV row by row, handing each whole row (with the header's columns) to `on_row`;
/// memory is one line.
pub fn visit_csv(
    mut reader: impl BufRead,
    shown: &str,
    mut on_row: impl FnMut(&[String], &[f64]),
) -> Result<Header, RecordedError> {
    let malformed = |line: usize, problem: String| RecordedError::Malformed {
        path: shown.to_owned(),
        line,
        problem,
    };
    let mut number = 0usize;
    let mut text = String::new();
    // The next line and whether it ended in a newline (every line the plant finished does).
    let mut next = |text: &mut String| -> Result<Option<(usize, bool)>, RecordedError> {
        text.clear();
        number += 1;
        match reader.read_line(text) {
            Ok(0) => Ok(None),
            Ok(_) => {
                let whole = text.ends_with('\n');
                let len = text.trim_end_matches(['\n', '\r']).len();
                text.truncate(len);
                Ok(Some((number, whole)))
            }
            Err(e) => Err(malformed(number, e.to_string())),
        }
    };
    next(&mut text)?.ok_or_else(|| malformed(1, "empty file".into()))?;
    let run_id = match text.strip_prefix(CSV_TAG) {
        Some(id) => {
            let id = id.trim().to_owned();
            next(&mut text)?.ok_or_else(|| malformed(2, "no header".into()))?;
            Some(id)
        }
        None => None,
    };
    let columns: Vec<String> = text.split(',').map(String::from).collect();
    let width = columns.len();
    let mut row = Vec::with_capacity(width);
    let mut truncated_tail = false;
    while let Some((line, whole)) = next(&mut text)? {
        if !whole {
            // A kill mid-write cut the last row short.
            truncated_tail = true;
            break;
        }
        row.clear();
        for (c, cell) in text.split(',').enumerate() {
            let v = cell.parse::<f64>().map_err(|_| {
                let column = columns.get(c).map_or("beyond the header", String::as_str);
                malformed(
                    line,
                    format!("column {column}: `{}` is not a number", one_line(cell)),
                )
            })?;
            row.push(v);
        }
        if row.len() != width {
            return Err(malformed(
                line,
                format!("{} cells, the header has {width}", row.len()),
            ));
        }
        on_row(&columns, &row);
    }
    Ok(Header {
        columns,
        run_id,
        truncated_tail,
    })
}

/// What of a long trajectory `hil run` keeps in memory: every row of a run up to `max_rows`;
/// beyond that every row from `tail_s` before the end and inside `window`, and an even sample
/// of the rest (for the plots).
#[derive(Debug, Clone, Copy)]
pub struct Keep {
    /// Rows kept in memory at most.
    pub max_rows: usize,
    /// Every row this long before the end is kept, s.
    pub tail_s: f64,
    /// Every row in this window is kept, s.
    pub window: Option<[f64; 2]>,
    /// The run's sample period, s (each sample's delay is re-derived with it).
    pub period_s: f64,
}

/// Reads `run_id`'s trajectory in bounded memory (two passes for a long one): the counts and
/// histograms from every row, the rows as `keep` says.
pub fn read_run(
    path: &Path,
    run_id: &str,
    keep: &Keep,
) -> Result<(Recorded, RowBookkeeping), RecordedError> {
    let shown = path.display().to_string();
    let open = || {
        std::fs::File::open(path)
            .map(BufReader::new)
            .map_err(|source| RecordedError::Io {
                path: shown.clone(),
                source,
            })
    };
    let mut counter: Option<RowCounter> = None;
    let header = visit_csv(open()?, &shown, |columns, row| {
        counter
            .get_or_insert_with(|| RowCounter::new(columns, keep.period_s))
            .add(row)
    })?;
    of_run(path, &header, run_id)?;
    let rows = counter.map_or_else(
        || RowCounter::new(&header.columns, keep.period_s).finish(),
        RowCounter::finish,
    );
    let total = rows.counts.samples as usize;
    let end = rows.last_t.unwrap_or(0.0);
    let stride = total.div_ceil(keep.max_rows.max(1)).max(1);
    let mut values = Vec::new();
    let mut index = 0usize;
    let kept = |i: usize, t: f64| {
        stride == 1
            || i.is_multiple_of(stride)
            || t >= end - keep.tail_s
            || keep.window.is_some_and(|[a, b]| t >= a && t <= b)
    };
    visit_csv(open()?, &shown, |_, row| {
        if kept(index, row[0]) {
            values.extend_from_slice(row);
        }
        index += 1;
    })?;
    let recorded = Recorded {
        trajectory: Trajectory {
            columns: header.columns,
            values,
        },
        run_id: header.run_id,
        truncated_tail: header.truncated_tail,
    };
    Ok((recorded, rows))
}

/// Bytes of trajectory.csv above which `hil run` reads it sparsely ([`read_sparse`]), so that
/// the time from a stop to the report does not grow with the run.
pub const SPARSE_ABOVE_BYTES: u64 = 16 << 20;

/// Rows a sparse read samples evenly before the kept tail (the plots draw fewer).
const SPARSE_SAMPLES: u64 = 10_000;

/// Reads `run_id`'s trajectory without reading every row: every row of the last `keep.tail_s`
/// and of `keep.window`, found by bisection on the rows' times, and an even sample of the
/// rest, by seeking. Its time is bounded by what it keeps, not by the file's length. Counting
/// every row is `hil check`'s ([`crate::check::against_rows`]).
pub fn read_sparse(path: &Path, run_id: &str, keep: &Keep) -> Result<Recorded, RecordedError> {
    let mut file = Rows::open(path)?;
    let header = file.header()?;
    of_run(path, &header, run_id)?;
    let width = header.columns.len();
    let size = file.size;
    let Some((_, last)) = file.last_row(width)? else {
        let empty = Trajectory {
            columns: header.columns,
            values: Vec::new(),
        };
        return Ok(Recorded {
            trajectory: empty,
            run_id: header.run_id,
            truncated_tail: false,
        });
    };
    let tail_from = file.first_at_or_after(last[0] - keep.tail_s, width)?;
    let mut rows: Vec<Vec<f64>> = Vec::new();
    let span = tail_from.saturating_sub(file.data_start);
    for i in 0..SPARSE_SAMPLES.min(span / 64) {
        let at = file.data_start + span * i / SPARSE_SAMPLES.min(span / 64).max(1);
        if let Some((_, row)) = file.row_at(at, width)? {
            rows.push(row);
        }
    }
    if let Some([a, b]) = keep.window {
        let from = file.first_at_or_after(a, width)?;
        rows.extend(file.rows_from(from, width, |t| t <= b)?);
    }
    rows.extend(file.rows_from(tail_from, width, |_| true)?);
    rows.sort_by(|x, y| x[0].total_cmp(&y[0]));
    rows.dedup_by(|x, y| x[0].to_bits() == y[0].to_bits());
    let truncated_tail = file.ends_cut(size)?;
    Ok(Recorded {
        trajectory: Trajectory {
            columns: header.columns,
            values: rows.concat(),
        },
        run_id: header.run_id,
        truncated_tail,
    })
}

/// trajectory.csv opened for seeks: whole rows at byte offsets.
struct Rows {
    file: BufReader<std::fs::File>,
    shown: String,
    size: u64,
    data_start: u64,
}

impl Rows {
    fn open(path: &Path) -> Result<Self, RecordedError> {
        let shown = path.display().to_string();
        let io = |source| RecordedError::Io {
            path: shown.clone(),
            source,
        };
        let file = std::fs::File::open(path).map_err(io)?;
        let size = file.metadata().map_err(io)?.len();
        Ok(Self {
            // Rows are read one at a time at scattered offsets: a small buffer.
            file: BufReader::with_capacity(1024, file),
            shown,
            size,
            data_start: 0,
        })
    }

    fn malformed(&self, problem: String) -> RecordedError {
        RecordedError::Malformed {
            path: self.shown.clone(),
            line: 0,
            problem,
        }
    }

    /// The tag line and the header; the rows start after them.
    fn header(&mut self) -> Result<Header, RecordedError> {
        let mut head = Vec::new();
        let mut line = String::new();
        for _ in 0..2 {
            line.clear();
            self.data_start += self.read_line(&mut line)? as u64;
            head.push(line.trim_end().to_owned());
        }
        let run_id = head[0].strip_prefix(CSV_TAG).map(|id| id.trim().to_owned());
        let columns = match run_id {
            Some(_) => head[1].split(',').map(String::from).collect(),
            None => return Err(self.malformed("no tag line".into())),
        };
        Ok(Header {
            columns,
            run_id,
            truncated_tail: false,
        })
    }

    /// The first whole row starting at or after `at`, with its offset.
    fn row_at(&mut self, at: u64, width: usize) -> Result<Option<(u64, Vec<f64>)>, RecordedError> {
        let at = at.max(self.data_start);
        let mut start = at;
        let mut line = String::new();
        // Seek to `at`; unless a row starts there, skip to the next one.
        let on_boundary = at == self.data_start || self.byte_at(at - 1)? == b'\n';
        if at == self.data_start {
            self.seek(at)?;
        }
        if !on_boundary {
            start += self.read_line(&mut line)? as u64;
        }
        line.clear();
        let n = self.read_line(&mut line)?;
        if n == 0 || !line.ends_with('\n') {
            return Ok(None);
        }
        let row = parse_row(line.trim_end(), width).map_err(|p| self.malformed(p))?;
        Ok(Some((start, row)))
    }

    /// Positions the reader at byte `at`.
    fn seek(&mut self, at: u64) -> Result<(), RecordedError> {
        use std::io::Seek;
        self.file
            .seek(std::io::SeekFrom::Start(at))
            .map(|_| ())
            .map_err(|e| self.malformed(e.to_string()))
    }

    /// The byte at `at`; the reader is left just after it.
    fn byte_at(&mut self, at: u64) -> Result<u8, RecordedError> {
        self.seek(at)?;
        let mut byte = [0u8; 1];
        self.file
            .read_exact(&mut byte)
            .map_err(|e| self.malformed(e.to_string()))?;
        Ok(byte[0])
    }

    /// The next line, newline included; its length in bytes.
    fn read_line(&mut self, line: &mut String) -> Result<usize, RecordedError> {
        self.file
            .read_line(line)
            .map_err(|e| self.malformed(e.to_string()))
    }

    /// The last whole row, with its offset.
    fn last_row(&mut self, width: usize) -> Result<Option<(u64, Vec<f64>)>, RecordedError> {
        let mut back = 4096u64;
        loop {
            let from = self.size.saturating_sub(back).max(self.data_start);
            let mut at = from;
            let mut last = None;
            while let Some((start, row)) = self.row_at(at, width)? {
                at = start + 1;
                last = Some((start, row));
            }
            if last.is_some() || from == self.data_start {
                return Ok(last);
            }
            back *= 4;
        }
    }

    /// The offset of the first row at or after time `t` (bisection on offsets: rows are in
    /// time order), or the end.
    fn first_at_or_after(&mut self, t: f64, width: usize) -> Result<u64, RecordedError> {
        let (mut lo, mut hi) = (self.data_start, self.size);
        while lo < hi {
            let mid = lo + (hi - lo) / 2;
            match self.row_at(mid, width)? {
                Some((start, row)) if row[0] < t => lo = start + 1,
                _ => hi = mid,
            }
        }
        Ok(self
            .row_at(lo, width)?
            .map_or(self.size, |(start, _)| start))
    }

    /// Every whole row from `at` on while `more(t)`, read in sequence.
    fn rows_from(
        &mut self,
        at: u64,
        width: usize,
        more: impl Fn(f64) -> bool,
    ) -> Result<Vec<Vec<f64>>, RecordedError> {
        let mut rows = Vec::new();
        let Some((_, first)) = self.row_at(at, width)? else {
            return Ok(rows);
        };
        let mut row = Some(first);
        let mut line = String::new();
        while let Some(r) = row.take() {
            if !more(r[0]) {
                break;
            }
            rows.push(r);
            line.clear();
            let n = self.read_line(&mut line)?;
            if n > 0 && line.ends_with('\n') {
                row = Some(parse_row(line.trim_end(), width).map_err(|p| self.malformed(p))?);
            }
        }
        Ok(rows)
    }

    /// Whether the file ends in a row cut short (no final newline).
    fn ends_cut(&mut self, size: u64) -> Result<bool, RecordedError> {
        Ok(size > self.data_start && self.byte_at(size - 1)? != b'\n')
    }
}

/// One row's cells, `width` of them.
fn parse_row(line: &str, width: usize) -> Result<Vec<f64>, String> {
    let row: Vec<f64> = line
        .split(',')
        .map(|c| {
            c.parse::<f64>()
                .map_err(|_| format!("`{}` is not a number", one_line(c)))
        })
        .collect::<Result<_, _>>()?;
    match row.len() == width {
        true => Ok(row),
        false => Err(format!("{} cells, the header has {width}", row.len())),
    }
}

fn of_run(path: &Path, header: &Header, run_id: &str) -> Result<(), RecordedError> {
    match &header.run_id {
        Some(found) if found == run_id => Ok(()),
        found => Err(RecordedError::OtherRun {
            path: path.display().to_string(),
            found: found
                .clone()
                .unwrap_or_else(|| "unknown (no tag line)".into()),
            expected: run_id.to_owned(),
        }),
    }
}

/// Checks the tag line alone: the file is `run_id`'s trajectory.
pub fn check_run_id(path: &Path, run_id: &str) -> Result<(), RecordedError> {
    let file = std::fs::File::open(path).map_err(|source| RecordedError::Io {
        path: path.display().to_string(),
        source,
    })?;
    let mut first = String::new();
    let _ = BufReader::new(file).take(4096).read_line(&mut first);
    let header = Header {
        columns: Vec::new(),
        run_id: first.strip_prefix(CSV_TAG).map(|id| id.trim().to_owned()),
        truncated_tail: false,
    };
    of_run(path, &header, run_id)
}

/// Reads the trajectory `run_id` wrote, refusing one another run wrote.
pub fn read_trajectory(path: &Path, run_id: &str) -> Result<Recorded, RecordedError> {
    let recorded = read_csv(path)?;
    let header = Header {
        columns: Vec::new(),
        run_id: recorded.run_id.clone(),
        truncated_tail: recorded.truncated_tail,
    };
    of_run(path, &header, run_id)?;
    Ok(recorded)
}

/// The plant's counters and histograms as its rows give them.
#[derive(Debug, Clone, Default)]
pub struct RowBookkeeping {
    /// The counts the rows give (`samples` is the rows; the warm-up, malformed commands and
    /// intrusions are not in the rows and stay at their defaults).
    pub counts: plant_sim::node::SampleCounts,
    /// Rows whose recorded `delay_ns` differs from the one their flags and latencies give,
    /// and the first of them.
    pub delay_mismatches: u64,
    /// The first row (from 0) whose `delay_ns` disagrees.
    pub first_delay_mismatch: Option<u64>,
    /// The histograms rebuilt from the rows.
    pub latencies: Latencies,
    /// The last row's time.
    pub last_t: Option<f64>,
}

/// Counts a plant trajectory's rows one at a time: each sample's miss, late, rejected and held
/// flags and its latencies.
pub struct RowCounter {
    at: [Option<usize>; 12],
    rows: RowBookkeeping,
    age: CommandAge,
    period_s: f64,
}

const COUNTED: [&str; 12] = [
    "t",
    "missed",
    "latency_ns",
    "compute_ns",
    "jitter_ns",
    "published_late",
    "late",
    "rejected",
    "held",
    "delay_ns",
    "misses_by_compute",
    "u_command",
];

impl RowCounter {
    /// A counter for rows of these columns (the plant's trajectory.csv) of a run of period
    /// `period_s`.
    pub fn new(columns: &[String], period_s: f64) -> Self {
        let mut at = COUNTED.map(|name| columns.iter().position(|c| c == name));
        at[0] = at[0].or(Some(0));
        Self {
            at,
            rows: RowBookkeeping::default(),
            age: CommandAge::new(period_s),
            period_s,
        }
    }

    /// Counts one row.
    pub fn add(&mut self, row: &[f64]) {
        let at = self.at;
        let get = |i: usize| at[i].and_then(|c| row.get(c).copied());
        let as_ns = |v: Option<f64>| v.filter(|v| v.is_finite() && *v >= 0.0).map(|v| v as u64);
        let flag = |v: Option<f64>| v.filter(|v| v.is_finite()).map_or(0, |v| v as u64);
        let r = &mut self.rows;
        let k = r.counts.samples;
        r.counts.samples += 1;
        r.last_t = get(0);
        let missed = get(1).is_some_and(|m| m != 0.0);
        let latency = as_ns(get(2));
        let answered = RowFate {
            missed,
            latency_ns: latency,
            // Without the column, the latency alone decides.
            command: get(11).unwrap_or(0.0),
            rejected: flag(get(7)) > 0,
            held: flag(get(8)) > 0,
        }
        .answered();
        let cut = answered == Answered::CutShort;
        r.counts.deadline_misses += u64::from(missed);
        r.counts.cut_short += u64::from(cut);
        r.counts.answered += u64::from(!missed && !cut);
        let delay = self.age.next(k, answered);
        if let Some(recorded) = get(9) {
            if recorded.to_bits() != delay.to_bits() {
                r.delay_mismatches += 1;
                r.first_delay_mismatch.get_or_insert(k);
            }
        }
        r.latencies.record(&SampleLatency {
            answer_ns: latency.zip(as_ns(get(3))),
            jitter_ns: as_ns(get(4)),
            applied_ns: Some(CommandAge::as_ns(delay)),
        });
        r.counts.misses_published_late += flag(get(5));
        r.counts.late_commands += flag(get(6));
        r.counts.rejected_commands += flag(get(7));
        r.counts.held_by_controller += flag(get(8));
        r.counts.misses_by_compute += flag(get(10));
    }

    /// The counts.
    pub fn finish(mut self) -> RowBookkeeping {
        self.rows.counts.open_loop = OpenLoop::of(&self.age, self.period_s);
        self.rows
    }
}

/// Counts every row of a trajectory of period `period_s` (see [`RowCounter`]).
pub fn bookkeeping(traj: &Trajectory, period_s: f64) -> RowBookkeeping {
    let mut counter = RowCounter::new(&traj.columns, period_s);
    for row in traj.values.chunks(traj.columns.len().max(1)) {
        counter.add(row);
    }
    counter.finish()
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
        same("samples", report.counts.samples, rows.counts.samples);
        same(
            "deadline_misses",
            report.counts.deadline_misses,
            rows.counts.deadline_misses,
        );
        same(
            "late_commands",
            report.counts.late_commands,
            rows.counts.late_commands,
        );
        same(
            "rejected_commands",
            report.counts.rejected_commands,
            rows.counts.rejected_commands,
        );
    }
    same("rows_written", report.rows_written, rows.counts.samples);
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
    let counts = plant_sim::node::SampleCounts {
        warmup: template.counts.warmup,
        malformed_commands: template.counts.malformed_commands,
        intrusions: template.counts.intrusions,
        ..rows.counts
    };
    let report = PlantReport {
        exit: PlantExit::PlantLost,
        counts,
        lost_at_s: rows.last_t,
        failure: Some(format!(
            "{how}; this report is built from the {} rows that reached trajectory.csv",
            rows.counts.samples
        )),
        sim_time_s: rows.last_t.unwrap_or(0.0),
        final_state,
        latency_ns: rows.latencies.summary(),
        rows_written: rows.counts.samples,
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
mod tests;
