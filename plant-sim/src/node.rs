//! The plant process of a HIL run. It owns the clock: every period it publishes a sample, waits
//! for the answering command until the period's deadline, applies it from the instant it arrives
//! (plus any injected delay), and integrates the period in parts. Every latency is a difference
//! of the plant's own timestamps, so the processes need no clock sync.

use std::path::Path;
use std::time::{Duration, Instant};

use hil_common::files;
use hil_common::link::{
    Command, LinkError, Peer, PlantSample, RunInfo, Status, ABI_VERSION, FLAG_END, WARMUP_SEQ,
};
use hil_common::signals;

use crate::command_age::{Answered, CommandAge, RowFate};
use crate::link_faults::{Fate, Injector, LinkFaults};
use crate::record::{RecordError, Recorder, Row, RowSink, SampleLatency, MAX_COLUMNS};
use crate::sampling::{self, Answer, End, PathOptions, PlantPath, Plants, Sample, Seam};
use crate::{Sensor, SineReference, Stepper};

pub use crate::record::{Latencies, LatencySummary};

mod open_loop;
mod options;
mod origin;
mod plant_link;
mod report;
mod slack;
mod warmup;

pub use open_loop::{open_loop, OpenLoopError};
pub use options::{PlantError, PlantOptions};
use plant_link::PlantLink;
pub use report::*;
use slack::Slack;

pub use origin::Intrusions;
use warmup::write_warmup;
pub use warmup::WARMUP_TAG;

/// Sleeps until shortly before `target`, then spins to it.
fn wait_until(target: Instant) {
    let now = Instant::now();
    let spin = Duration::from_micros(200);
    if target > now + spin {
        std::thread::sleep(target - now - spin);
    }
    while Instant::now() < target {
        std::hint::spin_loop();
    }
}

/// trajectory.csv's columns: t, the states, their references, then per sample: the input
/// applied and commanded, the answer's latency and compute time, whether it missed, the
/// publication jitter, late and rejected commands, a controller hold, and a sample the host sent
/// late; the `[sensor]`'s reading last.
pub fn columns(names: &[String], reference: bool, measured: Option<usize>) -> Vec<String> {
    let mut columns = vec!["t".to_owned()];
    columns.extend(names.iter().cloned());
    if reference {
        columns.extend(names.iter().map(|s| format!("{s}_ref")));
    }
    columns.extend(BOOKKEEPING.map(String::from));
    if let Some(i) = measured {
        columns.push(format!("{}_measured", names[i]));
    }
    columns
}

/// The per-sample columns after the states and references.
pub const BOOKKEEPING: [&str; 12] = [
    "u_applied",
    "u_command",
    "latency_ns",
    "compute_ns",
    "missed",
    "jitter_ns",
    "late",
    "rejected",
    "held",
    "published_late",
    "delay_ns",
    "misses_by_compute",
];

/// What one period's wait for the command found.
#[derive(Debug, Clone, Copy, Default)]
struct Arrival {
    /// The command that arrived in time.
    command: Option<Command>,
    /// Its (or a late one's) latency: publication to arrival, and the controller's compute.
    latency_ns: Option<(u64, u64)>,
    arrival: Option<Instant>,
    late: u64,
    /// The misses the late answers put on the controller's compute ([`Slack`]).
    misses_by_compute: u64,
    /// A replay: the recorded run ended in this sample's wait (a signal, a lost controller), so
    /// it is no miss.
    cut_short: bool,
}

/// What a period's answer does to the plant ([`Live::apply`]).
#[derive(Debug, Clone, Copy)]
struct Applied {
    /// The row's command: NaN if none arrived in time or it was rejected.
    command: f64,
    /// A non-finite command, refused.
    rejected: bool,
    /// The controller held its last command (status held).
    held: bool,
    /// The command for the delay line and when in the period it arrived, s (0 in lock-step).
    queued: Option<(f64, f64)>,
}

impl Applied {
    /// No command this period.
    const NONE: Self = Self {
        command: f64::NAN,
        rejected: false,
        held: false,
        queued: None,
    };
}

/// What one sample's exchange found, kept for its row.
#[derive(Debug, Clone, Copy, Default)]
struct Exchanged {
    arrival: Arrival,
    jitter_ns: Option<u64>,
    published_late: bool,
    /// The row's command: NaN if none arrived in time or it was rejected.
    command: f64,
    /// Counted as a deadline miss (not when a signal or a lost controller ended the wait).
    missed: bool,
    rejected: bool,
    held: bool,
    /// The delay the plant lived with ([`crate::command_age`]), ns.
    delay_ns: f64,
}

/// The link seam: the controller is another process, the clock is the plant's (real time) or
/// the command's arrival (lock-step).
struct Live<'a> {
    options: &'a PlantOptions,
    link: PlantLink,
    report: PlantReport,
    latencies: Latencies,
    sink: RowSink,
    origin: Instant,
    silent_since: Option<Instant>,
    last_check: Instant,
    n: usize,
    scheduled: Instant,
    current: Exchanged,
    faults: Option<Injector>,
    age: CommandAge,
    warmup_rows: Vec<[f64; 3]>,
    answered: crate::replay::AnswerLog,
    slack: Slack,
}

/// The run information the plant publishes for its controller.
fn run_info(options: &PlantOptions, names: &[String]) -> RunInfo {
    RunInfo {
        abi_version: ABI_VERSION,
        scenario: options.scenario.clone(),
        states: names.to_vec(),
        inputs: vec!["u".into()],
        period_s: options.period_s,
        lockstep: options.lockstep,
        notify: options.notify,
        measured_state: options.sensor.as_ref().map(|s| s.state),
    }
}

/// Ends the run: the counts into the report, the warm-up and unanswered files, the recorder
/// flushed; then the loop's own error, if it had one.
fn close(
    live: Live<'_>,
    recorder: Recorder,
    first: &mut dyn Stepper,
    looped: Result<(), PlantError>,
) -> Result<(PlantReport, Latencies), PlantError> {
    let options = live.options;
    let Live {
        mut report,
        latencies,
        sink,
        origin,
        faults,
        age,
        warmup_rows,
        link,
        answered,
        ..
    } = live;
    report.link_faults = faults.map(|f| f.counts);
    report.counts.open_loop = OpenLoop::of(&age, options.period_s);
    report.counts.malformed_commands = link.malformed_commands();
    report.counts.intrusions = link.intrusions();
    (report.transport.refused, report.transport.last_refused) = match options.net {
        Some(_) => hil_net::session::refused(),
        None => (0, None),
    };
    if report.counts.warmup.is_some() {
        write_warmup(&options.out, &options.run_id, &warmup_rows)?;
    }
    let unanswered = answered.unanswered_csv(&options.run_id);
    files::write_atomic(&options.out.join("unanswered.csv"), unanswered.as_bytes())
        .map_err(|e| PlantError::Record(RecordError::Write(e)))?;
    report.rows_dropped = sink.dropped();
    let rows = recorder.finish(sink)?;
    looped?;
    report.rows_written = rows;
    report.events = first.events();
    report.wall_time_s = origin.elapsed().as_secs_f64();
    report.latency_ns = latencies.summary();
    Ok((report, latencies))
}

/// Runs the plant side of a HIL run until the duration, a loss, a divergence or a signal. The
/// recordings stream to `options.out` as the run goes.
pub fn run(
    first: &mut dyn Stepper,
    swap: Option<Swap>,
    options: &PlantOptions,
) -> Result<(PlantReport, Latencies), PlantError> {
    let names = first.state_names();
    let info = run_info(options, &names);
    let link = PlantLink::open(options, &info)?;
    let mut path = plant_path(options);
    let columns = columns(&names, path.tracking(), path.measured());
    let (recorder, sink) = Recorder::start(
        &options.out,
        &options.run_id,
        &columns,
        options.lockstep,
        options.period_s,
    )?;
    recorder.keep_off(&options.loop_cpus);
    let now = Instant::now();
    let mut live = Live {
        options,
        report: PlantReport::new(options.planned(), first.describe(), names),
        link,
        latencies: Latencies::default(),
        sink,
        origin: now,
        silent_since: None,
        last_check: now,
        n: first.states(),
        scheduled: now,
        current: Exchanged::default(),
        faults: options.faults.any().then(|| Injector::new(&options.faults)),
        age: CommandAge::new(options.period_s),
        warmup_rows: Vec::new(),
        answered: crate::replay::AnswerLog::new(
            (options.duration_s / options.period_s).round() as u64
        ),
        slack: Slack::new(
            Duration::from_secs_f64(options.period_s),
            options.deadline_guard,
            options.lockstep || options.replay.is_some(),
        ),
    };
    live.report.transport = TransportReport::of(options.net.as_ref());
    let looped = match live.link.wait_for_controller(options.startup_timeout) {
        Some((exit, mismatch)) => {
            live.report.exit = exit;
            live.report.failure = mismatch;
            Ok(())
        }
        None => live.warm_up(first).and_then(|ready| match ready {
            true => live.periods(first, swap, &mut path),
            false => Ok(()),
        }),
    };
    live.drain_late_answers();
    live.end_for_given_up();
    close(live, recorder, first, looped)
}

/// The plant side's per-sample path for these options. In real time a command may arrive up to
/// a period after its sample, so the delay line holds one period more.
fn plant_path(options: &PlantOptions) -> PlantPath {
    let slack = if options.lockstep { 0.0 } else { 1.0 };
    PlantPath::new(PathOptions {
        period_s: options.period_s,
        delay_s: options.inject_delay_s,
        max_wait_s: options.inject_delay_s + slack * options.period_s,
        divergence_bound: Some(f64::INFINITY),
        reference: options.reference,
        sensor: options.sensor.as_ref().map(Sensor::new),
    })
}

impl Live<'_> {
    /// Every period until the end (the shared [`sampling::run`]), then how it ended.
    fn periods(
        &mut self,
        first: &mut dyn Stepper,
        mut swap: Option<Swap>,
        path: &mut PlantPath,
    ) -> Result<(), PlantError> {
        let planned = (self.options.duration_s / self.options.period_s).round() as u64;
        let steps = self
            .options
            .replay
            .as_ref()
            .map_or(planned, |r| r.steps.min(planned));
        self.origin = Instant::now();
        self.last_check = self.origin;
        let mut plants = Plants::new(first, swap.as_mut());
        match sampling::run(&mut plants, path, self, steps)? {
            End::Ran { .. } | End::Stopped { .. } => Ok(()),
            End::Diverged { k, message } => {
                self.report.sim_time_s = k as f64 * self.options.period_s;
                self.report.final_state.clear();
                self.report
                    .final_state
                    .extend_from_slice(path.state(self.n));
                self.end_early(k, PlantExit::PlantDiverged, message)
            }
            End::PlantFailed { k, error } => {
                self.end_early(k, PlantExit::PlantFailed, error.to_string())
            }
            End::SwapFailed { k, message } => self.end_early(k, PlantExit::PlantFailed, message),
        }
    }

    /// Ends the run before its time: says why, and tells the controller with an end sample.
    fn end_early(&mut self, k: u64, exit: PlantExit, failure: String) -> Result<(), PlantError> {
        self.report.exit = exit;
        self.report.failure = Some(failure);
        let end = self.end_sample(k, k as f64 * self.options.period_s);
        self.link.send(end)
    }

    /// The end-of-run sample: `FLAG_END` and zeros, at sample `k`, time `t`.
    fn end_sample(&self, k: u64, t: f64) -> PlantSample {
        PlantSample {
            seq: k,
            sent_ns: self.origin.elapsed().as_nanos() as u64,
            sim_time: t,
            states: self.n as u32,
            inputs: 1,
            flags: FLAG_END,
            ..PlantSample::default()
        }
    }

    /// Real time: counts the answers that come in the moments after the last sample (a
    /// controller behind the clock answers samples after the run's own wait for them ended), so
    /// unanswered.csv lists only the samples the controller skipped.
    fn drain_late_answers(&mut self) {
        if self.options.lockstep {
            return;
        }
        let until = Instant::now() + Duration::from_millis(20);
        while Instant::now() < until {
            match self.link.receive() {
                Ok(Some(c)) if c.seq & WARMUP_SEQ == 0 => self.answered.set(c.seq),
                Ok(Some(_)) => {}
                Ok(None) => std::thread::sleep(Duration::from_micros(200)),
                Err(_) => return,
            }
        }
    }

    /// Sends the end-of-run sample to a controller the plant gave up on (lost, unresponsive,
    /// never ready, interrupted), as wire.md says; best effort, since the peer may be gone.
    fn end_for_given_up(&mut self) {
        use PlantExit::*;
        if !matches!(
            self.report.exit,
            ControllerLost | ControllerUnresponsive | ControllerNeverReady | Interrupted
        ) {
            return;
        }
        let end = self.end_sample(self.report.counts.samples, self.report.sim_time_s);
        let _ = self.link.send(end);
    }

    /// The link's payload for a sample: what the controller receives.
    fn payload(&self, s: &Sample<'_>) -> PlantSample {
        let n = self.n;
        let mut payload = PlantSample {
            seq: s.k,
            sim_time: s.t,
            states: n as u32,
            inputs: 1,
            flags: if s.last { FLAG_END } else { 0 },
            ..PlantSample::default()
        };
        payload.x_ref[..n].copy_from_slice(s.x_ref);
        payload.xdot_ref[..n].copy_from_slice(s.xdot_ref);
        payload.x[..n].copy_from_slice(s.x_seen);
        payload.xdot[..n].copy_from_slice(s.xdot_seen);
        payload.u_applied[0] = s.applied;
        payload
    }
}

impl Seam for Live<'_> {
    type Error = PlantError;

    fn due(&mut self, _k: u64, t: f64) -> Result<bool, PlantError> {
        self.scheduled = self.origin + Duration::from_secs_f64(t);
        if !self.options.lockstep {
            wait_until(self.scheduled);
        }
        Ok(!self.stop_requested())
    }

    /// Publishes the sample, waits for its command until the deadline, and counts the outcome.
    fn exchange(&mut self, s: &Sample<'_>) -> Result<Answer, PlantError> {
        let options = self.options;
        let mut payload = self.payload(s);
        let sent = Instant::now();
        payload.sent_ns = (sent - self.origin).as_nanos() as u64;
        // A replay: this sample's recorded timing (None past the recording), looked up once.
        let replay = options.replay.as_deref().map(|r| r.at(s.k));
        // The last sample is always sent: it tells the controller the run ended.
        let skipped = !s.last && replay.flatten().is_some_and(|t| !t.sent);
        if !skipped {
            self.link.send(payload)?;
        }
        self.report.counts.samples += 1;
        let period = Duration::from_secs_f64(options.period_s);
        let realtime = !options.lockstep;
        let scheduled = self.scheduled;
        let jitter_ns =
            realtime.then(|| sent.saturating_duration_since(scheduled).as_nanos() as u64);
        let deadline =
            realtime.then(|| scheduled + period - options.deadline_guard.min(period / 2));
        let misses = self.report.counts.deadline_misses;
        self.slack.published(s.k, jitter_ns.unwrap_or(0), misses);
        let mut arrival = match skipped {
            // The controller never answered it in the run: it is not handed the sample now.
            true => Arrival::default(),
            false => self.wait(s.k, s.t, sent, deadline)?,
        };
        let mut published_late = deadline.is_some_and(|d| sent >= d);
        let mut jitter_ns = jitter_ns;
        if let Some(timed) = replay {
            (arrival, jitter_ns, published_late) = replayed(timed, arrival, sent);
        }
        let misses = self.report.counts.deadline_misses;
        let Applied {
            command,
            rejected,
            held,
            queued,
        } = self.apply(&arrival, sent, published_late);
        let missed = self.report.counts.deadline_misses > misses;
        let answered = RowFate {
            missed,
            latency_ns: arrival.latency_ns.map(|(latency, _)| latency),
            command,
            rejected,
            held,
        }
        .answered();
        self.report.counts.cut_short += u64::from(answered == Answered::CutShort);
        self.current = Exchanged {
            missed,
            arrival,
            jitter_ns,
            published_late,
            command,
            rejected,
            held,
            delay_ns: self.age.next(s.k, answered),
        };
        let unrecorded = replay.is_some_and(|t| t.is_none());
        Ok(Answer {
            command: queued,
            stop: self.report.exit != PlantExit::Completed || unrecorded,
        })
    }

    /// Streams the row (the head, then [`BOOKKEEPING`], then the sensor's reading).
    fn record(&mut self, s: &Sample<'_>, _: &Answer, head: &[f64]) -> Result<(), PlantError> {
        let c = self.current;
        let latency = SampleLatency {
            answer_ns: c.arrival.latency_ns,
            jitter_ns: c.jitter_ns,
            applied_ns: Some(CommandAge::as_ns(c.delay_ns)),
        };
        self.latencies.record(&latency);
        let mut values = [0.0; MAX_COLUMNS];
        values[..head.len()].copy_from_slice(head);
        let (latency_ns, compute_ns) = c
            .arrival
            .latency_ns
            .map_or((f64::NAN, f64::NAN), |(l, c)| (l as f64, c as f64));
        let flag = |b: bool| f64::from(u8::from(b));
        let missed = c.missed;
        let tail = [
            s.applied,
            c.command,
            latency_ns,
            compute_ns,
            flag(missed),
            c.jitter_ns.map_or(f64::NAN, |j| j as f64),
            c.arrival.late as f64,
            flag(c.rejected),
            flag(c.held),
            flag(c.published_late && missed),
            c.delay_ns,
            c.arrival.misses_by_compute as f64,
        ];
        let mut at = head.len();
        values[at..at + tail.len()].copy_from_slice(&tail);
        at += tail.len();
        if let Some(i) = s.measured {
            values[at] = s.x_seen[i];
            at += 1;
        }
        self.sink.push(Row::new(&values[..at], latency));
        self.answered.ran(s.k);
        self.report.sim_time_s = s.t;
        self.report.final_state.clear();
        self.report.final_state.extend_from_slice(s.x);
        let misses = self.report.counts.deadline_misses;
        if let Some(sw) = self.report.swap.as_mut().filter(|sw| sw.at_s == s.t) {
            sw.misses_in_swap_period = misses - sw.misses_before;
        }
        Ok(())
    }

    fn period_end(&self, _k: u64, t: f64, h: f64) -> sampling::PeriodEnd {
        sampling::PeriodEnd::At(t + h)
    }

    fn plant_call(&mut self, call: crate::watchdog::PlantCall, t: f64) {
        if let Some(w) = &self.options.watchdog {
            w.enter(call, t);
        }
    }

    fn plant_returned(&mut self) {
        if let Some(w) = &self.options.watchdog {
            w.leave();
        }
    }

    fn stop_requested(&mut self) -> bool {
        let stop = signals::stop_requested();
        if stop {
            self.report.exit = PlantExit::Interrupted;
        }
        stop
    }

    fn swapped(&mut self, t: f64, swap: &Swap, handover: Duration) {
        self.report.swap = Some(SwapReport {
            at_s: t,
            to: swap.label.clone(),
            plant: swap.to.describe(),
            handover_us: handover.as_secs_f64() * 1e6,
            misses_before: self.report.counts.deadline_misses,
            misses_in_swap_period: 0,
        });
    }
}

impl Live<'_> {
    /// Spins until sample `k`'s command arrives, the deadline passes, a signal comes, or the
    /// controller is found lost.
    fn wait(
        &mut self,
        k: u64,
        t: f64,
        sent: Instant,
        deadline: Option<Instant>,
    ) -> Result<Arrival, PlantError> {
        let mut answer = Arrival::default();
        let mut spins = 0u32;
        loop {
            if let Some(c) = self.link.receive()? {
                if c.seq != k {
                    // A warm-up answer that came after t = 0 is no experiment sample's.
                    let experiment = c.seq & WARMUP_SEQ == 0;
                    answer.late += u64::from(experiment);
                    if experiment {
                        self.answered.set(c.seq);
                        let misses = self.report.counts.deadline_misses;
                        answer.misses_by_compute +=
                            self.slack.blamed(c.seq, k, c.compute_ns, misses);
                    }
                    continue;
                }
                self.answered.set(k);
                let Some(now) = self.injected(t, deadline) else {
                    return Ok(answer);
                };
                answer.latency_ns = Some(((now - sent).as_nanos() as u64, c.compute_ns));
                if deadline.is_some_and(|d| now > d) {
                    // Answered, but too late to act on: measured, counted, not applied.
                    answer.late += 1;
                    let misses = self.report.counts.deadline_misses;
                    answer.misses_by_compute += self.slack.blamed(k, k, c.compute_ns, misses);
                } else {
                    answer.command = Some(c);
                    answer.arrival = Some(now);
                }
                return Ok(answer);
            }
            std::hint::spin_loop();
            spins = spins.wrapping_add(1);
            if spins.is_multiple_of(256) {
                // Lets the controller run when both share a core; returns at once otherwise.
                std::thread::yield_now();
            }
            if !spins.is_multiple_of(1024) {
                continue;
            }
            let now = Instant::now();
            let past_deadline = deadline.is_some_and(|d| now >= d) || signals::stop_requested();
            // Asked past the deadline too (for death only: late answers are signs of life): on
            // a host that wakes the plant past its deadlines, a dead controller would otherwise
            // never be noticed.
            if let Some(exit) = self.controller_lost(now, sent, past_deadline) {
                self.report.exit = exit;
                self.report.lost_at_s = Some(t);
                return Ok(answer);
            }
            if past_deadline {
                return Ok(answer);
            }
        }
    }

    /// When the command that just arrived for the sample at `t` counts as arrived: now, later
    /// by an injected jitter delay (waited out unless past the deadline), or never (lost).
    fn injected(&mut self, t: f64, deadline: Option<Instant>) -> Option<Instant> {
        let now = Instant::now();
        match self.faults.as_mut().map_or(Fate::Pass, |f| f.fate(t)) {
            Fate::Pass => Some(now),
            Fate::Lost => None,
            Fate::Delayed(extra) => {
                let release = now + Duration::from_secs_f64(extra);
                if deadline.is_none_or(|d| release <= d) {
                    wait_until(release);
                }
                Some(release)
            }
        }
    }

    /// A silent controller: asks the link whether it is still alive (fault path only); only
    /// whether it died when `death_only`.
    fn controller_lost(
        &mut self,
        now: Instant,
        sent: Instant,
        death_only: bool,
    ) -> Option<PlantExit> {
        let since = self.silent_since.unwrap_or(sent);
        let options = self.options;
        if now - since < options.loss_check_after
            || now - self.last_check < Duration::from_millis(10)
        {
            return None;
        }
        self.last_check = now;
        match self.link.controller() {
            Peer::Dead | Peer::Absent => Some(PlantExit::ControllerLost),
            Peer::Alive if !death_only && now - since >= options.unresponsive_after => {
                Some(PlantExit::ControllerUnresponsive)
            }
            Peer::Alive => None,
        }
    }

    /// Counts the answer: a miss, a late or rejected command, a hold, an abort; returns what it
    /// does to the plant.
    fn apply(&mut self, answer: &Arrival, sent: Instant, published_late: bool) -> Applied {
        let report = &mut self.report;
        report.counts.late_commands += answer.late;
        report.counts.misses_by_compute += answer.misses_by_compute;
        let (Some(c), Some(arrival)) = (answer.command, answer.arrival) else {
            if report.exit == PlantExit::Completed
                && !signals::stop_requested()
                && !answer.cut_short
            {
                report.counts.deadline_misses += 1;
                report.counts.misses_published_late += u64::from(published_late);
            }
            self.silent_since.get_or_insert(sent);
            return Applied::NONE;
        };
        self.silent_since = None;
        report.counts.answered += 1;
        let held = c.status() == Status::Held;
        report.counts.held_by_controller += u64::from(held);
        if c.status() == Status::Abort {
            report.exit = PlantExit::ControllerEnded;
            report.failure = Some("the controller ended the run (see controller.json)".into());
        }
        if !c.u[0].is_finite() {
            report.counts.rejected_commands += 1;
            return Applied {
                rejected: true,
                held,
                ..Applied::NONE
            };
        }
        let arrived_after = match self.options.lockstep && self.options.replay.is_none() {
            true => 0.0,
            false => (arrival - sent).as_secs_f64(),
        };
        Applied {
            command: c.u[0],
            rejected: false,
            held,
            queued: Some((c.u[0], arrived_after)),
        }
    }
}

/// What the recording says of a replayed sample, over what the lock-step wait received: the
/// command counts only if it arrived in time then, and then at its recorded latency (exact to
/// the nanosecond the row holds). A sample past the recording gets nothing.
fn replayed(
    timed: Option<&crate::replay::Timed>,
    received: Arrival,
    sent: Instant,
) -> (Arrival, Option<u64>, bool) {
    let Some(t) = timed else {
        return (Arrival::default(), None, false);
    };
    let ns = |v: f64| (!v.is_nan()).then_some(v as u64);
    let latency_ns = ns(t.latency_ns).map(|l| (l, ns(t.compute_ns).unwrap_or(0)));
    let arrival = match (t.arrived, latency_ns) {
        (true, Some((l, _))) => Arrival {
            command: received.command,
            latency_ns,
            arrival: received.command.map(|_| sent + Duration::from_nanos(l)),
            late: t.late,
            misses_by_compute: 0,
            cut_short: false,
        },
        _ => Arrival {
            latency_ns,
            late: t.late,
            cut_short: t.cut_short,
            ..Arrival::default()
        },
    };
    (arrival, ns(t.jitter_ns), t.published_late)
}

/// Writes the final histograms and plant.json into `dir` (each atomically). trajectory.csv has
/// streamed there during the run.
pub fn write_outputs(
    dir: &Path,
    report: &PlantReport,
    latencies: &Latencies,
) -> std::io::Result<()> {
    latencies.write_hgrm(dir, &report.run_id)?;
    let text = serde_json::to_string_pretty(report).expect("report serializes");
    files::write_atomic(&dir.join("plant.json"), (text + "\n").as_bytes())
}
