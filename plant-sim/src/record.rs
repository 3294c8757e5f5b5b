//! Streamed recordings of a HIL run. The plant loop hands each sample's row to a writer thread
//! through a wait-free single-producer ring ([`rtrb`]): no I/O, lock or allocation on the hot
//! path, and a full ring is counted, not waited on. The thread appends the rows to
//! trajectory.csv and replaces the `.hgrm` histograms on disk every [`FLUSH_EVERY`], so a plant
//! killed mid-run leaves everything up to at most that long before the kill. Memory is flat in
//! the run's length.
//!
//! In real time the thread shares a CPU with a loop that spins, so it works in short bursts
//! ([`BURST_ROWS`] rows, one histogram file), each well inside a 10 kHz period's slack, and
//! gives the CPU back between them ([`BURST_PAUSE`]). Draining 100 rows at once took about
//! 170 µs, and writing the four histograms about 0.7 ms of CPU: each cost the loop samples.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::os::unix::thread::JoinHandleExt;
use std::path::{Path, PathBuf};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use hil_common::files;
use hil_common::latency::{Latency, Percentiles};
use serde::{Deserialize, Serialize};

/// How often the writer makes what it has durable.
pub const FLUSH_EVERY: Duration = Duration::from_millis(100);
/// How often a real-time writer replaces the histograms (one file per burst).
pub const SNAPSHOT_EVERY_REAL_TIME: Duration = Duration::from_secs(1);
/// Rows a real-time writer formats in one burst (about 1.3 µs each).
pub const BURST_ROWS: usize = 16;
/// The pause between a real-time writer's bursts while rows wait.
pub const BURST_PAUSE: Duration = Duration::from_micros(100);
/// The writer's sleep once the ring is empty.
const IDLE_PAUSE: Duration = Duration::from_millis(10);
/// Most columns a row can hold (t, 8 states, 8 references and the per-sample bookkeeping).
pub const MAX_COLUMNS: usize = 40;
/// Rows the ring holds at least: 16 s at 1 kHz; the writer drains it every 10 ms.
pub const RING_ROWS: usize = 16_384;
/// Rows the ring holds at most (about 24 MB): 3.3 s at 20 kHz.
pub const RING_ROWS_MAX: usize = 65_536;
/// What the ring holds in time, where [`RING_ROWS_MAX`] allows: the kernel's RT throttling
/// period (1 s) over, with room. Under SCHED_FIFO loops on every CPU the writer runs only in
/// the throttling slack, once a second.
pub const RING_SECONDS: f64 = 3.0;

/// The ring's rows for a sample period: [`RING_SECONDS`] of rows, within [`RING_ROWS`] and
/// [`RING_ROWS_MAX`].
pub fn ring_rows(period_s: f64) -> usize {
    let rows = (RING_SECONDS / period_s).ceil();
    (rows.min(RING_ROWS_MAX as f64) as usize).max(RING_ROWS)
}
/// The first line of trajectory.csv: what it is and which run wrote it.
pub const CSV_TAG: &str = "# fnn-hil trajectory v1, run_id=";

/// Histograms of the run, ns.
#[derive(Debug, Clone, Default)]
pub struct Latencies {
    /// Sample publication to command arrival, plant clock.
    pub total: Latency,
    /// As the controller measured it.
    pub compute: Latency,
    /// total − compute.
    pub transport: Latency,
    /// |actual − scheduled| publication time (real-time mode only).
    pub jitter: Latency,
    /// The delay each sample lived with ([`crate::command_age`]); an infinite one saturates
    /// at the histogram's 60 s bound.
    pub applied: Latency,
}

#[derive(Debug, Clone, Copy, Serialize, Deserialize)]
/// Percentiles of the four delays of a run.
pub struct LatencySummary {
    /// Publication to command arrival.
    pub total: Percentiles,
    /// The controller's compute, as it reports it.
    pub compute: Percentiles,
    /// Total minus compute: the link's share.
    pub transport: Percentiles,
    /// Lateness of each publication against its schedule (real time).
    pub jitter: Percentiles,
    /// Every sample's delay: its latency, or the age of the command applied in its place
    /// (absent from reports written before it was carried).
    #[serde(default)]
    pub applied: Percentiles,
}

/// One sample's latencies: the answer's (publication to arrival, and the controller's own
/// compute time) when one came, and the publication jitter in real time.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct SampleLatency {
    /// Total and compute of the answer, if one came (ns).
    pub answer_ns: Option<(u64, u64)>,
    /// Publication lateness, real time only (ns).
    pub jitter_ns: Option<u64>,
    /// The sample's delay ([`crate::command_age`]), ns; `u64::MAX` for an infinite one.
    pub applied_ns: Option<u64>,
}

impl Latencies {
    /// Records one sample (allocation-free).
    pub fn record(&mut self, sample: &SampleLatency) {
        if let Some((total, compute)) = sample.answer_ns {
            self.total.record(total);
            self.compute.record(compute);
            self.transport.record(total.saturating_sub(compute));
        }
        if let Some(j) = sample.jitter_ns {
            self.jitter.record(j);
        }
        if let Some(a) = sample.applied_ns {
            self.applied.record(a);
        }
    }

    /// Percentiles of every histogram.
    pub fn summary(&self) -> LatencySummary {
        LatencySummary {
            total: self.total.percentiles(),
            compute: self.compute.percentiles(),
            transport: self.transport.percentiles(),
            jitter: self.jitter.percentiles(),
            applied: self.applied.percentiles(),
        }
    }

    /// The histograms by file name: `latency_{name}.hgrm`.
    pub const FILES: [&'static str; 5] = ["total", "compute", "transport", "jitter", "applied"];

    /// Writes `latency_{total,compute,transport,jitter}.hgrm` into `dir`, each atomically.
    pub fn write_hgrm(&self, dir: &Path, run_id: &str) -> std::io::Result<()> {
        (0..Self::FILES.len()).try_for_each(|i| self.write_one_hgrm(i, dir, run_id))
    }

    /// Writes the `i`-th of [`Self::write_hgrm`]'s files.
    fn write_one_hgrm(&self, i: usize, dir: &Path, run_id: &str) -> std::io::Result<()> {
        let h = [
            &self.total,
            &self.compute,
            &self.transport,
            &self.jitter,
            &self.applied,
        ][i];
        let mut text = Vec::new();
        h.write_hgrm_to(&mut text, run_id)?;
        files::write_atomic(&dir.join(format!("latency_{}.hgrm", Self::FILES[i])), &text)
    }
}

/// One recorded sample.
#[derive(Debug, Clone, Copy)]
pub struct Row {
    len: usize,
    values: [f64; MAX_COLUMNS],
    latency: SampleLatency,
}

impl Row {
    /// A row of `values` (at most [`MAX_COLUMNS`]) with the sample's latencies.
    pub fn new(values: &[f64], latency: SampleLatency) -> Self {
        let len = values.len().min(MAX_COLUMNS);
        let mut row = Self {
            len,
            values: [0.0; MAX_COLUMNS],
            latency,
        };
        row.values[..len].copy_from_slice(&values[..len]);
        row
    }

    /// The row's values.
    pub fn values(&self) -> &[f64] {
        &self.values[..self.len]
    }
}

/// The plant loop's end of the ring.
pub struct RowSink {
    producer: rtrb::Producer<Row>,
    dropped: u64,
    wait_when_full: bool,
}

impl RowSink {
    /// Hands a row to the writer. In real time a full ring drops the row and counts it (never
    /// waits); in lock-step, which has no deadline to keep, it waits for room instead.
    pub fn push(&mut self, row: Row) {
        let mut row = row;
        loop {
            match self.producer.push(row) {
                Ok(()) => return,
                Err(rtrb::PushError::Full(back)) => {
                    if !self.wait_when_full || self.producer.is_abandoned() {
                        self.dropped += 1;
                        return;
                    }
                    row = back;
                    std::thread::yield_now();
                }
            }
        }
    }

    /// Rows lost to a full ring.
    pub fn dropped(&self) -> u64 {
        self.dropped
    }
}

/// The writer thread; [`Recorder::finish`] waits for it to drain and flush.
pub struct Recorder {
    thread: JoinHandle<std::io::Result<u64>>,
}

/// Why the recordings could not be started or finished.
#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    #[error("cannot create {path}: {source}")]
    /// A recording file could not be created.
    Create {
        /// The file.
        path: String,
        /// The OS error.
        source: std::io::Error,
    },
    #[error("{0} columns, above the {MAX_COLUMNS} a row holds")]
    /// The row is wider than a ring row holds.
    TooManyColumns(usize),
    #[error("writing the recordings failed: {0}")]
    /// Writing failed (disk full, I/O error).
    Write(std::io::Error),
    #[error("the recording thread panicked")]
    /// The writer thread panicked.
    Panicked,
}

impl Recorder {
    /// Creates `dir/trajectory.csv` (tag line, then the header) and starts the writer; the
    /// sink waits for room when the ring is full if `wait_when_full` (lock-step runs), and the
    /// writer works in short bursts otherwise (real time).
    pub fn start(
        dir: &Path,
        run_id: &str,
        columns: &[String],
        wait_when_full: bool,
        period_s: f64,
    ) -> Result<(Self, RowSink), RecordError> {
        if columns.len() > MAX_COLUMNS {
            return Err(RecordError::TooManyColumns(columns.len()));
        }
        let path = dir.join("trajectory.csv");
        let create = |source| RecordError::Create {
            path: path.display().to_string(),
            source,
        };
        let mut csv = BufWriter::new(File::create(&path).map_err(create)?);
        writeln!(csv, "{CSV_TAG}{run_id}").map_err(create)?;
        writeln!(csv, "{}", columns.join(",")).map_err(create)?;
        csv.flush().map_err(create)?;
        let capacity = ring_rows(period_s);
        let (producer, consumer) = rtrb::RingBuffer::new(capacity);
        let writer = Writer {
            csv,
            dir: dir.to_path_buf(),
            run_id: run_id.to_owned(),
            latencies: Latencies::default(),
            paced: !wait_when_full,
            capacity,
        };
        let thread = std::thread::Builder::new()
            .name("recorder".into())
            .spawn(move || {
                // Not the loop's SCHED_FIFO: spinning at one priority, the loop gave a writer
                // of its own priority too little of its CPU (15,553 of 100,001 rows lost at
                // 10 kHz); under the default policy it gets the idle time and the RT
                // throttling slack.
                hil_common::sched::set_thread_default();
                writer.run(consumer)
            })
            .map_err(create)?;
        Ok((
            Self { thread },
            RowSink {
                producer,
                dropped: 0,
                wait_when_full,
            },
        ))
    }

    /// Moves the writer thread off `cpus` (the loops' pinned CPUs) onto the host's other online
    /// CPUs, when it has any. With none left, or `cpus` empty, it stays where it was born (the
    /// plant loop's CPU when pinned), where its short bursts keep out of the way; a refused
    /// move leaves it there too.
    pub fn keep_off(&self, cpus: &[usize]) {
        let others: Vec<usize> = hil_common::realtime::online_cpus()
            .into_iter()
            .filter(|c| !cpus.contains(c))
            .collect();
        if !cpus.is_empty() && !others.is_empty() {
            let _ = hil_common::realtime::set_thread_affinity(self.thread.as_pthread_t(), &others);
        }
    }

    /// Closes the ring and waits until every row is on disk; returns the rows written.
    pub fn finish(self, sink: RowSink) -> Result<u64, RecordError> {
        drop(sink);
        match self.thread.join() {
            Ok(result) => result.map_err(RecordError::Write),
            Err(_) => Err(RecordError::Panicked),
        }
    }
}

struct Writer {
    csv: BufWriter<File>,
    dir: PathBuf,
    run_id: String,
    latencies: Latencies,
    /// Real time: short bursts and pauses, histograms one file at a time.
    paced: bool,
    /// The ring's rows.
    capacity: usize,
}

/// When the next flush and histogram files are due.
struct Due {
    flush: Instant,
    snapshot: Instant,
    /// Histogram files still to write in this snapshot.
    files_left: usize,
    /// Rows written since the last flush, and since the last snapshot began.
    unflushed: bool,
    unsnapshotted: bool,
}

impl Writer {
    fn run(mut self, mut rows: rtrb::Consumer<Row>) -> std::io::Result<u64> {
        let mut written = 0u64;
        let start = Instant::now();
        let mut due = Due {
            flush: start + FLUSH_EVERY,
            snapshot: start + self.snapshot_every(),
            files_left: 0,
            unflushed: false,
            unsnapshotted: false,
        };
        loop {
            let closed = rows.is_abandoned();
            let behind = rows.slots() > self.capacity / 2;
            let budget = if self.paced && !closed && !behind {
                BURST_ROWS
            } else {
                usize::MAX
            };
            let drained = self.drain(&mut rows, budget)?;
            written += drained as u64;
            due.unflushed |= drained > 0;
            due.unsnapshotted |= drained > 0;
            if closed {
                self.csv.flush()?;
                return Ok(written);
            }
            let wrote_file = self.flush_when_due(&mut due)?;
            let pause = if drained == budget || wrote_file {
                BURST_PAUSE
            } else if !self.paced && drained >= self.capacity / 2 {
                Duration::ZERO
            } else {
                IDLE_PAUSE
            };
            std::thread::sleep(pause);
        }
    }

    fn snapshot_every(&self) -> Duration {
        if self.paced {
            SNAPSHOT_EVERY_REAL_TIME
        } else {
            FLUSH_EVERY
        }
    }

    /// Writes up to `budget` rows; returns how many.
    fn drain(&mut self, rows: &mut rtrb::Consumer<Row>, budget: usize) -> std::io::Result<usize> {
        let mut drained = 0;
        while drained < budget {
            let Ok(row) = rows.pop() else { break };
            self.write_row(&row)?;
            drained += 1;
        }
        Ok(drained)
    }

    /// Flushes the CSV when due, and writes the histograms when due (all of them, or in real
    /// time one file per call); returns whether a histogram file was written.
    fn flush_when_due(&mut self, due: &mut Due) -> std::io::Result<bool> {
        let now = Instant::now();
        if due.unflushed && now >= due.flush {
            self.csv.flush()?;
            due.flush = now + FLUSH_EVERY;
            due.unflushed = false;
        }
        if due.unsnapshotted && due.files_left == 0 && now >= due.snapshot {
            due.files_left = Latencies::FILES.len();
            due.snapshot = now + self.snapshot_every();
            due.unsnapshotted = false;
        }
        if due.files_left == 0 {
            return Ok(false);
        }
        let files = if self.paced { 1 } else { due.files_left };
        for _ in 0..files {
            let i = Latencies::FILES.len() - due.files_left;
            self.latencies.write_one_hgrm(i, &self.dir, &self.run_id)?;
            due.files_left -= 1;
        }
        Ok(true)
    }

    fn write_row(&mut self, row: &Row) -> std::io::Result<()> {
        for (i, v) in row.values().iter().enumerate() {
            if i > 0 {
                self.csv.write_all(b",")?;
            }
            write_compact(&mut self.csv, *v)?;
        }
        self.csv.write_all(b"\n")?;
        self.latencies.record(&row.latency);
        Ok(())
    }
}

/// Writes `v` in its shortest round-trip form, positional or with an exponent, whichever is
/// shorter (positional on a tie): `0.001` is `1e-3`, `1.5e-300` stays short. Allocation-free.
pub fn write_compact<W: Write + ?Sized>(out: &mut W, v: f64) -> std::io::Result<()> {
    let mut positional = [0u8; 400];
    let mut exponent = [0u8; 40];
    let p = formatted(&mut positional, format_args!("{v}"));
    let e = formatted(&mut exponent, format_args!("{v:e}"));
    match e.len() < p.len() {
        true => out.write_all(e),
        false => out.write_all(p),
    }
}

/// `args` formatted into `buffer` (every f64 fits: at most 330 positional characters).
fn formatted<'a>(buffer: &'a mut [u8], args: std::fmt::Arguments<'_>) -> &'a [u8] {
    let capacity = buffer.len();
    let mut cursor = &mut buffer[..];
    let _ = cursor.write_fmt(args);
    let left = cursor.len();
    &buffer[..capacity - left]
}

#[cfg(test)]
mod tests {
    #[test]
    fn the_ring_holds_three_seconds_of_rows_within_its_bounds() {
        assert_eq!(ring_rows(1e-3), RING_ROWS);
        assert_eq!(ring_rows(1e-4), 30_000);
        assert_eq!(ring_rows(1e-5), RING_ROWS_MAX);
        assert_eq!(ring_rows(0.5), RING_ROWS);
    }

    use super::*;

    #[test]
    fn compact_floats_round_trip_and_stay_short() {
        let cases = [
            0.0,
            -0.0,
            1.0,
            0.001,
            2000.0,
            123_456.0,
            1.5e-300,
            f64::MIN_POSITIVE,
            5e-324,
            f64::MAX,
            -1.234_567_890_123_456_7e-17,
            std::f64::consts::PI,
            f64::NAN,
            f64::INFINITY,
            f64::NEG_INFINITY,
        ];
        for v in cases {
            let mut text = Vec::new();
            write_compact(&mut text, v).unwrap();
            let text = String::from_utf8(text).unwrap();
            assert!(text.len() <= 25, "{v:e}: {text}");
            let back: f64 = text.parse().unwrap();
            assert!(
                back.to_bits() == v.to_bits() || (v.is_nan() && back.is_nan()),
                "{text}"
            );
        }
        let short = |v: f64| {
            let mut t = Vec::new();
            write_compact(&mut t, v).unwrap();
            String::from_utf8(t).unwrap()
        };
        assert_eq!(short(0.001), "1e-3");
        assert_eq!(short(2000.0), "2e3");
        assert_eq!(short(0.5), "0.5");
        assert_eq!(short(123_456.0), "123456");
        assert_eq!(short(f64::NAN), "NaN");
        assert_eq!(short(f64::INFINITY), "inf");
    }

    #[test]
    fn rows_reach_the_file_in_order_and_the_histograms_count_them() {
        let dir = std::env::temp_dir().join(format!("hil-record-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let columns: Vec<String> = ["t", "x", "latency_ns"].map(String::from).to_vec();
        let (recorder, mut sink) = Recorder::start(&dir, "run-1", &columns, true, 1e-3).unwrap();
        for k in 0..(3 * RING_ROWS as u64) {
            let latency = SampleLatency {
                answer_ns: Some((2000 + k, 300)),
                jitter_ns: None,
                applied_ns: None,
            };
            sink.push(Row::new(&[k as f64, f64::NAN, 2000.0 + k as f64], latency));
        }
        assert_eq!(recorder.finish(sink).unwrap(), 3 * RING_ROWS as u64);
        let text = std::fs::read_to_string(dir.join("trajectory.csv")).unwrap();
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(lines[0], "# fnn-hil trajectory v1, run_id=run-1");
        assert_eq!(lines[1], "t,x,latency_ns");
        assert_eq!(lines[2], "0,NaN,2e3");
        assert_eq!(lines.len(), 2 + 3 * RING_ROWS);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    fn writer(dir: &Path, paced: bool) -> Writer {
        Writer {
            csv: BufWriter::new(File::create(dir.join("trajectory.csv")).unwrap()),
            dir: dir.to_path_buf(),
            run_id: "run-2".into(),
            latencies: Latencies::default(),
            paced,
            capacity: RING_ROWS,
        }
    }

    fn hgrm_files(dir: &Path) -> usize {
        Latencies::FILES
            .iter()
            .filter(|n| dir.join(format!("latency_{n}.hgrm")).exists())
            .count()
    }

    #[test]
    fn a_real_time_writer_works_in_bursts_of_rows_and_of_single_histogram_files() {
        for paced in [true, false] {
            let dir = std::env::temp_dir()
                .join(format!("hil-record-burst-{}-{paced}", std::process::id()));
            std::fs::create_dir_all(&dir).unwrap();
            let mut w = writer(&dir, paced);
            let (mut producer, mut consumer) = rtrb::RingBuffer::new(64);
            for k in 0..40 {
                producer
                    .push(Row::new(&[k as f64], SampleLatency::default()))
                    .unwrap();
            }
            assert_eq!(w.drain(&mut consumer, BURST_ROWS).unwrap(), BURST_ROWS);
            assert_eq!(consumer.slots(), 40 - BURST_ROWS);
            let past = Instant::now() - Duration::from_secs(1);
            let mut due = Due {
                flush: past,
                snapshot: past,
                files_left: 0,
                unflushed: true,
                unsnapshotted: true,
            };
            // Real time: one histogram file per call, the rest on the next calls; lock-step:
            // all of them at once.
            let files = Latencies::FILES.len();
            let per_call = if paced { 1 } else { files };
            for call in 1..=files / per_call {
                assert!(w.flush_when_due(&mut due).unwrap());
                assert_eq!(hgrm_files(&dir), call * per_call, "paced {paced}");
            }
            assert!(!w.flush_when_due(&mut due).unwrap(), "no snapshot left");
            assert_eq!(due.files_left, 0);
            assert_eq!(w.drain(&mut consumer, usize::MAX).unwrap(), 40 - BURST_ROWS);
            std::fs::remove_dir_all(&dir).unwrap();
        }
    }
}
