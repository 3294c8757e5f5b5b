//! The warm-up before t = 0 (docs/concepts.md): in real time the plant sends warm-up samples
//! of the initial state each period until the controller has answered enough of them in a row
//! in time; only then does the experiment's clock start. Nothing here is on the per-sample path.

use std::path::Path;
use std::time::{Duration, Instant};

use hil_common::files;
use hil_common::link::{Peer, PlantSample, FLAG_WARMUP, WARMUP_SEQ};
use hil_common::signals;

use super::{wait_until, Live, PlantError, PlantExit, Warmup};
use crate::record::RecordError;
use crate::Stepper;

/// How often the warm-up looks for a controller that died, at most.
const LIVENESS_EVERY: Duration = Duration::from_millis(20);

/// The warm-up: real-time samples before t = 0, outside the experiment.
impl Live<'_> {
    /// Sends warm-up samples of the initial state each period until the controller has answered
    /// `warmup_periods` of them in a row in time, then starts the clock. Returns whether the
    /// experiment may start (lock-step and 0 periods start at once: in lock-step every sample
    /// waits for its answer, so the loop is closed from t = 0 by construction).
    pub(super) fn warm_up(&mut self, first: &mut dyn Stepper) -> Result<bool, PlantError> {
        let need = self.options.warmup_periods;
        if self.options.lockstep || need == 0 {
            return Ok(true);
        }
        let mut payload = self.warmup_payload(first);
        let h = self.options.period_s;
        let period = Duration::from_secs_f64(h);
        let guard = self.options.deadline_guard.min(period / 2);
        let capacity = (self.options.startup_timeout.as_secs_f64() / h).min(1e6) as usize + 1;
        self.warmup_rows.reserve(capacity);
        let start = Instant::now();
        let mut w = Warmup {
            required_periods: need,
            ..Warmup::default()
        };
        let mut streak = 0;
        let mut last_check = start;
        let end = loop {
            let scheduled = start + Duration::from_secs_f64(w.samples as f64 * h);
            wait_until(scheduled);
            if signals::stop_requested() {
                break Some(PlantExit::Interrupted);
            }
            payload.seq = WARMUP_SEQ | w.samples;
            let sent = Instant::now();
            payload.sent_ns = (sent - start).as_nanos() as u64;
            self.link.send(payload)?;
            let latency = self.warmup_answer(payload.seq, sent, scheduled + period - guard)?;
            let in_time = latency.is_some();
            let row = [
                w.samples as f64,
                latency.map_or(f64::NAN, |l| l as f64),
                f64::from(u8::from(in_time)),
            ];
            if self.warmup_rows.len() < capacity {
                self.warmup_rows.push(row);
            }
            w.samples += 1;
            streak = if in_time { streak + 1 } else { 0 };
            w.answered_in_time += u64::from(in_time);
            w.best_streak = w.best_streak.max(streak);
            if streak >= need {
                break None;
            }
            // An answer in time proves the controller alive. The node listing is not free
            // (about a 10 kHz period): only after a missed answer, and at most every
            // LIVENESS_EVERY, or it would break every streak it lands in.
            if !in_time && last_check.elapsed() >= LIVENESS_EVERY {
                last_check = Instant::now();
                w.liveness_checks += 1;
                if matches!(self.link.controller(), Peer::Dead) {
                    break Some(PlantExit::ControllerLost);
                }
            }
            if let Some(mismatch) = self.link.size_mismatch() {
                self.report.failure = Some(mismatch);
                break Some(PlantExit::AbiMismatch);
            }
            if start.elapsed() >= self.options.startup_timeout {
                break Some(PlantExit::ControllerNeverReady);
            }
        };
        w.wall_s = start.elapsed().as_secs_f64();
        w.ready = end.is_none();
        self.report.counts.warmup = Some(w);
        let Some(exit) = end else { return Ok(true) };
        self.report.exit = exit;
        if exit == PlantExit::ControllerNeverReady {
            self.report.failure = Some(format!(
                "the controller never closed the loop: {} of {} warm-up samples answered in time, \
                 at best {} in a row of the {need} asked for, within the startup timeout of {:.1} s{}",
                w.answered_in_time,
                w.samples,
                w.best_streak,
                self.options.startup_timeout.as_secs_f64(),
                busy_host_hint(&w)
            ));
        }
        Ok(false)
    }

    /// The warm-up sample: the initial state at t = 0 under u = 0, as the sensor would give it
    /// (noise-free, so the experiment's noise sequence is untouched), with the reference at 0.
    fn warmup_payload(&self, first: &mut dyn Stepper) -> PlantSample {
        let n = self.n;
        let mut payload = PlantSample {
            states: n as u32,
            inputs: 1,
            flags: FLAG_WARMUP,
            ..PlantSample::default()
        };
        let _ = first.read_state(&mut payload.x[..n]);
        let _ = first.read_derivatives(0.0, 0.0, &mut payload.xdot[..n]);
        if let Some(i) = self.options.sensor.as_ref().map(|s| s.state) {
            for j in (0..n).filter(|j| *j != i) {
                payload.x[j] = f64::NAN;
            }
            payload.xdot[..n].fill(f64::NAN);
        }
        if let Some(r) = &self.options.reference {
            r.at(0.0, &mut payload.x_ref[..n], &mut payload.xdot_ref[..n]);
        }
        payload
    }

    /// Spins until the answer to warm-up sample `seq` arrives (its latency) or the deadline
    /// passes (None); any other command is a straggler and is dropped.
    fn warmup_answer(
        &mut self,
        seq: u64,
        sent: Instant,
        deadline: Instant,
    ) -> Result<Option<u64>, PlantError> {
        let mut spins = 0u32;
        loop {
            if let Some(c) = self.link.receive()? {
                let now = Instant::now();
                if c.seq == seq && now <= deadline {
                    return Ok(Some((now - sent).as_nanos() as u64));
                }
                continue;
            }
            std::hint::spin_loop();
            spins = spins.wrapping_add(1);
            if spins.is_multiple_of(256) {
                std::thread::yield_now();
                if Instant::now() >= deadline || signals::stop_requested() {
                    return Ok(None);
                }
            }
        }
    }
}

/// Writes warmup.csv: one row per warm-up sample (its index, its answer's latency or NaN, and
/// whether that answer came in time), tagged with the run id like trajectory.csv.
pub(super) fn write_warmup(dir: &Path, run_id: &str, rows: &[[f64; 3]]) -> Result<(), PlantError> {
    let mut text = format!("{WARMUP_TAG}{run_id}\nwarmup_sample,latency_ns,in_time\n");
    for [w, latency, in_time] in rows {
        text.push_str(&format!("{w},{latency},{in_time}\n"));
    }
    files::write_atomic(&dir.join("warmup.csv"), text.as_bytes())
        .map_err(|e| PlantError::Record(RecordError::Write(e)))
}

/// The first line of warmup.csv.
pub const WARMUP_TAG: &str = "# fnn-hil warm-up v1, run_id=";

/// What to change when the controller answered most warm-up samples but never enough in a row:
/// the host made too many periods late for the streak (`--warmup-periods` sets it).
fn busy_host_hint(w: &Warmup) -> &'static str {
    match 2 * w.answered_in_time > w.samples {
        true => {
            "; the controller answers, but the host makes too many periods late for the streak: \
             lower --warmup-periods, or free the CPUs (docs/timing.md)"
        }
        false => "",
    }
}
