//! A watchdog on every plant call: an FMU's `doStep`, derivative read or instantiation that
//! does not return within its limit ends the process, naming the call. A call hung inside a
//! foreign library cannot be cancelled in its thread, so the process goes, after leaving the
//! recorder a moment to write the rows that reached it (docs/fmu.md, "Calls that hang").
//!
//! The loop's side is two relaxed stores a call and no clock read: it bumps a counter and says
//! which call it is in; the watchdog thread samples them and sees a call that has not moved.

use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, AtomicU64, AtomicU8, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// What the plant is doing, as the watchdog names it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u8)]
pub enum PlantCall {
    /// Not inside a plant call.
    Idle = 0,
    /// Opening and initializing the plant (an FMU's instantiation, initialization mode).
    Instantiate = 1,
    /// Reading the state and its derivative (an FMU's getters, Model Exchange derivatives).
    Read = 2,
    /// Advancing the plant a period (an FMU's doStep, or its Model Exchange integration).
    Step = 3,
}

impl PlantCall {
    fn name(code: u8) -> &'static str {
        match code {
            1 => "the plant's instantiation and initialization",
            2 => "the plant's state and derivative read",
            _ => "the plant's step (doStep, or the Model Exchange integration)",
        }
    }
}

/// The file the watchdog leaves in the run folder before it ends the process.
pub const WATCHDOG_FILE: &str = "plant-watchdog.txt";

/// The exit code of a process the watchdog ended (the bench's "peer lost").
pub const WATCHDOG_EXIT: i32 = 4;

struct Shared {
    calls: AtomicU64,
    current: AtomicU8,
    time_bits: AtomicU64,
    /// The watchdog itself is ending the process: not the plant's end.
    ending: AtomicBool,
}

/// The loop's handle; the watchdog thread runs until the process ends.
#[derive(Clone)]
pub struct Watchdog {
    shared: Arc<Shared>,
}

impl std::fmt::Debug for Watchdog {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("Watchdog")
    }
}

impl Watchdog {
    /// Starts the watchdog thread: a call that stays in progress for `limit` ends the
    /// process, after writing [`WATCHDOG_FILE`] into `out`.
    pub fn start(limit: Duration, out: PathBuf) -> Self {
        let shared = Arc::new(Shared {
            calls: AtomicU64::new(0),
            current: AtomicU8::new(PlantCall::Idle as u8),
            time_bits: AtomicU64::new(0),
            ending: AtomicBool::new(false),
        });
        let watched = Arc::clone(&shared);
        let _ = std::thread::Builder::new()
            .name("watchdog".into())
            .spawn(move || watch(&watched, limit, &out));
        Self { shared }
    }

    /// The loop enters `call` for the sample at `t`.
    #[inline]
    pub fn enter(&self, call: PlantCall, t: f64) {
        let s = &self.shared;
        s.time_bits.store(t.to_bits(), Ordering::Relaxed);
        s.calls.fetch_add(1, Ordering::Relaxed);
        s.current.store(call as u8, Ordering::Relaxed);
    }

    /// The call returned.
    #[inline]
    pub fn leave(&self) {
        self.shared
            .current
            .store(PlantCall::Idle as u8, Ordering::Relaxed);
    }

    /// The plant call in progress and its sample time, unless none is or the watchdog is
    /// ending the process. Lock-free: an exit handler or a signal handler may ask.
    pub fn in_call(&self) -> Option<(&'static str, f64)> {
        let s = &self.shared;
        let call = s.current.load(Ordering::Relaxed);
        if call == PlantCall::Idle as u8 || s.ending.load(Ordering::Relaxed) {
            return None;
        }
        let t = f64::from_bits(s.time_bits.load(Ordering::Relaxed));
        Some((PlantCall::name(call), t))
    }
}

/// Samples the loop's call every `limit / 8` (1 ms to 100 ms); the same call seen in progress
/// for `limit` ends the process.
fn watch(shared: &Shared, limit: Duration, out: &std::path::Path) {
    let tick = (limit / 8).clamp(Duration::from_millis(1), Duration::from_millis(100));
    let mut seen = (u64::MAX, Instant::now());
    loop {
        std::thread::sleep(tick);
        let call = shared.current.load(Ordering::Relaxed);
        let count = shared.calls.load(Ordering::Relaxed);
        if call == PlantCall::Idle as u8 || count != seen.0 {
            seen = (count, Instant::now());
            continue;
        }
        if seen.1.elapsed() >= limit {
            let t = f64::from_bits(shared.time_bits.load(Ordering::Relaxed));
            shared.ending.store(true, Ordering::Relaxed);
            overrun(PlantCall::name(call), t, limit, out);
        }
    }
}

/// Says which call hung, leaves the recorder time to write what reached it, and ends.
fn overrun(call: &str, t: f64, limit: Duration, out: &std::path::Path) -> ! {
    let message = format!(
        "{call} at t = {t} s did not return within {} s (the plant call limit): the process is \
         ended, since a call hung in the FMU cannot be cancelled",
        limit.as_secs_f64()
    );
    eprintln!("plant-sim: {message}");
    let _ = hil_common::files::write_atomic(&out.join(WATCHDOG_FILE), (message + "\n").as_bytes());
    // The recorder makes its rows durable every 100 ms.
    std::thread::sleep(crate::record::FLUSH_EVERY * 3);
    std::process::exit(WATCHDOG_EXIT)
}

/// The default limit of one plant call: ten periods, but at least 1 s, in real time (a loaded
/// host stalls a thread for milliseconds); 10 s in lock-step and open loop.
pub fn default_limit(lockstep_or_open_loop: bool, period_s: f64) -> Duration {
    match lockstep_or_open_loop {
        true => Duration::from_secs(10),
        false => Duration::from_secs_f64((10.0 * period_s).max(1.0)),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_default_limit_is_ten_periods_but_at_least_a_second_in_real_time() {
        assert_eq!(default_limit(false, 1e-3), Duration::from_secs(1));
        assert_eq!(default_limit(false, 0.5), Duration::from_secs(5));
        assert_eq!(default_limit(true, 1e-3), Duration::from_secs(10));
    }
}
