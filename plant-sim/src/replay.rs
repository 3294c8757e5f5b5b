//! A recorded real-time run's timing, re-imposed on a lock-step run (`hil replay`,
//! docs/replay.md). The controller still answers every sample; whether its command acts, and
//! how long after the sample's publication, comes from the recording, row by row.
//!
//! The timing file is what `hil replay` hands the plant: a tag line with the samples to run,
//! then one row per sample k = 0, 1, … with the [`COLUMNS`] of the recorded trajectory.csv
//! (after any what-if change).

use std::io::{BufRead, BufReader, Write};
use std::path::Path;

/// The tag line's start; the samples to run follow it (`steps=N`).
pub const TAG: &str = "# fnn-hil replay timing v1, steps=";
/// The columns, in order.
pub const COLUMNS: [&str; 8] = [
    "sent",
    "arrived",
    "latency_ns",
    "compute_ns",
    "jitter_ns",
    "late",
    "published_late",
    "cut_short",
];
/// Most rows a timing file may hold (40 bytes each in memory): 2,000 s at 10 kHz.
pub const MAX_ROWS: usize = 20_000_000;
/// Largest latency a row may carry, ns (the longest run, 10^7 s).
const MAX_NS: f64 = 1e16;

/// One sample's recorded fate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Timed {
    /// The controller answered the sample in the run, in time or late: the replay hands it to
    /// the controller. One it never answered (skipped: its queue overflowed) is not sent.
    pub sent: bool,
    /// The command came in time: it acts [`Timed::latency_ns`] after the sample's publication.
    pub arrived: bool,
    /// Publication to arrival, ns (NaN: nothing arrived).
    pub latency_ns: f64,
    /// The controller's compute as it reported it, ns (NaN: nothing arrived).
    pub compute_ns: f64,
    /// Lateness of the publication against its schedule, ns (NaN in lock-step).
    pub jitter_ns: f64,
    /// Late answers counted on this row.
    pub late: u64,
    /// The host sent the sample after its deadline (a miss that is the host's).
    pub published_late: bool,
    /// The run ended in this sample's wait (a signal, a lost controller): no answer, no miss.
    pub cut_short: bool,
}

/// A run's timing: the samples to run and each one's [`Timed`].
#[derive(Debug, Clone, PartialEq)]
pub struct Timing {
    /// Sample index of the run's last sample (the run reads samples 0 to `steps`).
    pub steps: u64,
    /// Row k is sample k's; a sample past the last row has none (the recording ended there).
    pub rows: Vec<Timed>,
}

impl Timing {
    /// Sample `k`'s timing, if the recording has it.
    pub fn at(&self, k: u64) -> Option<&Timed> {
        usize::try_from(k).ok().and_then(|k| self.rows.get(k))
    }

    /// Writes the timing file.
    pub fn write(&self, path: &Path) -> std::io::Result<()> {
        let mut out = std::io::BufWriter::new(std::fs::File::create(path)?);
        writeln!(out, "{TAG}{}", self.steps)?;
        writeln!(out, "{}", COLUMNS.join(","))?;
        for r in &self.rows {
            let (s, a, p) = (
                u8::from(r.sent),
                u8::from(r.arrived),
                u8::from(r.published_late),
            );
            let (l, c, j, x) = (
                r.latency_ns,
                r.compute_ns,
                r.jitter_ns,
                u8::from(r.cut_short),
            );
            writeln!(out, "{s},{a},{l},{c},{j},{},{p},{x}", r.late)?;
        }
        out.into_inner().map_err(|e| e.into_error())?.sync_all()
    }

    /// Reads a timing file, each value checked; the error names the line and the column.
    pub fn read(path: &Path) -> Result<Self, String> {
        let shown = path.display();
        let file = std::fs::File::open(path).map_err(|e| format!("cannot open {shown}: {e}"))?;
        let mut lines = BufReader::new(file).lines();
        let mut next = |what: &str| match lines.next() {
            Some(Ok(line)) => Ok(Some(line)),
            Some(Err(e)) => Err(format!("cannot read {shown}: {e}")),
            None if what.is_empty() => Ok(None),
            None => Err(format!("{shown} ends before its {what}")),
        };
        let tag = next("tag line")?.unwrap_or_default();
        let steps = tag
            .strip_prefix(TAG)
            .and_then(|s| s.parse::<u64>().ok())
            .filter(|s| *s <= MAX_ROWS as u64)
            .ok_or_else(|| format!("{shown} is no replay timing file (expected `{TAG}N`)"))?;
        if next("header")?.as_deref() != Some(COLUMNS.join(",").as_str()) {
            return Err(format!(
                "{shown}: expected the header {}",
                COLUMNS.join(",")
            ));
        }
        let mut rows = Vec::new();
        while let Some(line) = next("")? {
            if rows.len() == MAX_ROWS {
                return Err(format!("{shown} holds more than {MAX_ROWS} rows"));
            }
            let row =
                parse_row(&line).map_err(|e| format!("{shown} line {}: {e}", rows.len() + 3))?;
            rows.push(row);
        }
        Ok(Self { steps, rows })
    }
}

/// One row: each cell in its documented range.
fn parse_row(line: &str) -> Result<Timed, String> {
    let cells: Vec<&str> = line.split(',').collect();
    if cells.len() != COLUMNS.len() {
        return Err(format!(
            "expected {} cells, got {}",
            COLUMNS.len(),
            cells.len()
        ));
    }
    let flag = |i: usize| match cells[i] {
        "0" => Ok(false),
        "1" => Ok(true),
        v => Err(format!("{}: expected 0 or 1, got `{v}`", COLUMNS[i])),
    };
    let ns = |i: usize| match cells[i].parse::<f64>() {
        Ok(v) if v.is_nan() || (0.0..=MAX_NS).contains(&v) => Ok(v),
        _ => Err(format!(
            "{}: expected NaN or 0 to {MAX_NS:e} ns, got `{}`",
            COLUMNS[i], cells[i]
        )),
    };
    let row = Timed {
        sent: flag(0)?,
        arrived: flag(1)?,
        latency_ns: ns(2)?,
        compute_ns: ns(3)?,
        jitter_ns: ns(4)?,
        late: cells[5]
            .parse::<u64>()
            .map_err(|_| format!("late: expected a count, got `{}`", cells[5]))?,
        published_late: flag(6)?,
        cut_short: flag(7)?,
    };
    match (
        row.arrived && row.latency_ns.is_nan(),
        row.arrived && !row.sent,
    ) {
        (true, _) => Err("arrived without a latency_ns".into()),
        (_, true) => Err("arrived but not sent".into()),
        _ => Ok(row),
    }
}

/// The first line of unanswered.csv, which lists the samples of a real-time run whose answer
/// never reached the plant, in time, late or lost to an injected fault: the controller skipped
/// them (or answered after the run). A replay does not hand them to the controller.
pub const UNANSWERED_TAG: &str = "# fnn-hil unanswered v1, run_id=";

/// Which samples of a run the controller answered: one bit each, allocated once before the
/// first sample (setting one allocates nothing).
#[derive(Debug, Clone, Default)]
pub struct AnswerLog {
    bits: Vec<u64>,
    samples: u64,
}

impl AnswerLog {
    /// Room for samples 0 to `steps`.
    pub fn new(steps: u64) -> Self {
        let words = usize::try_from(steps / 64 + 1).unwrap_or(0);
        Self {
            bits: vec![0; words],
            samples: 0,
        }
    }

    /// Sample `k`'s answer arrived; a `k` beyond the room is ignored.
    #[inline]
    pub fn set(&mut self, k: u64) {
        if let Some(w) = usize::try_from(k / 64)
            .ok()
            .and_then(|i| self.bits.get_mut(i))
        {
            *w |= 1 << (k % 64);
        }
    }

    /// Sample `k` was run (its row recorded).
    #[inline]
    pub fn ran(&mut self, k: u64) {
        self.samples = self.samples.max(k + 1);
    }

    /// Whether sample `k`'s answer arrived.
    pub fn get(&self, k: u64) -> bool {
        usize::try_from(k / 64)
            .ok()
            .and_then(|i| self.bits.get(i))
            .is_some_and(|w| w & (1 << (k % 64)) != 0)
    }

    /// unanswered.csv's text: the tag, the header, the samples run but never answered.
    pub fn unanswered_csv(&self, run_id: &str) -> String {
        let mut text = format!("{UNANSWERED_TAG}{run_id}\nsample\n");
        for k in (0..self.samples).filter(|k| !self.get(*k)) {
            text.push_str(&k.to_string());
            text.push('\n');
        }
        text
    }
}

/// Reads unanswered.csv of `run_id`: the samples never answered.
pub fn read_unanswered(path: &Path, run_id: &str) -> Result<Vec<u64>, String> {
    let shown = path.display();
    let text = std::fs::read_to_string(path).map_err(|e| format!("{shown}: {e}"))?;
    let mut lines = text.lines();
    match lines.next().and_then(|l| l.strip_prefix(UNANSWERED_TAG)) {
        Some(id) if id == run_id => {}
        Some(id) => return Err(format!("{shown} was written by run {id}, not {run_id}")),
        None => {
            return Err(format!(
                "{shown} is no unanswered.csv (expected `{UNANSWERED_TAG}`)"
            ))
        }
    }
    if lines.next() != Some("sample") {
        return Err(format!("{shown}: expected the header `sample`"));
    }
    lines
        .enumerate()
        .map(|(i, l)| {
            l.parse::<u64>()
                .map_err(|_| format!("{shown} line {}: `{l}` is no sample index", i + 3))
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_timing_file_round_trips_and_names_a_bad_cell() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("timing.csv");
        let row = |arrived, latency_ns: f64| Timed {
            sent: true,
            arrived,
            latency_ns,
            compute_ns: 210.0,
            jitter_ns: if arrived { 3.0 } else { f64::NAN },
            late: u64::from(!arrived),
            published_late: false,
            cut_short: false,
        };
        let timing = Timing {
            steps: 2,
            rows: vec![row(true, 12_345.0), row(false, f64::NAN)],
        };
        timing.write(&path).unwrap();
        let back = Timing::read(&path).unwrap();
        assert_eq!(back.steps, 2);
        assert_eq!(back.rows[0], timing.rows[0]);
        assert!(back.rows[1].latency_ns.is_nan() && !back.rows[1].arrived);
        assert_eq!(back.at(2), None);
        let text = std::fs::read_to_string(&path).unwrap();
        std::fs::write(&path, text.replace("1,1,12345,", "1,1,-4,")).unwrap();
        let err = Timing::read(&path).unwrap_err();
        assert!(err.contains("line 3: latency_ns"), "{err}");
        std::fs::write(&path, "trajectory\n").unwrap();
        assert!(Timing::read(&path)
            .unwrap_err()
            .contains("no replay timing file"));
    }
}
