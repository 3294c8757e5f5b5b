//! A watchdog on every plant call: an FMU's `doStep`, derivative read or instantiation that
//! does not return within its limit ends the process, naming the call. A call hung inside a
//! foreign library cannot be cancelled in its thread, so the process goes, after leaving the
//! recorder a moment to write the rows that reached it (docs/fmu.md, "Calls that hang").
//!
//! The watch itself is the FMU importer's ([`hil_fmu_import::watchdog`]): two relaxed stores a
//! call on the loop's side, no clock read.

use std::path::PathBuf;
use std::time::Duration;

use hil_fmu_import::watchdog::Overrun;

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

/// The file the watchdog leaves in the run folder before it ends the process.
pub const WATCHDOG_FILE: &str = "plant-watchdog.txt";

/// The exit code of a process the watchdog ended (the bench's "peer lost").
pub const WATCHDOG_EXIT: i32 = 4;

/// The names of the [`PlantCall`] codes, as the watchdog gives them.
const NAMES: &[&str] = &[
    "no plant call",
    "the plant's instantiation and initialization",
    "the plant's state and derivative read",
    "the plant's step (doStep, or the Model Exchange integration)",
];

/// The loop's handle on the FMU importer's watchdog, in plant calls.
#[derive(Debug, Clone)]
pub struct Watchdog(hil_fmu_import::watchdog::CallWatchdog);

impl Watchdog {
    /// Starts the watchdog thread: a call that stays in progress for `limit` ends the
    /// process, after writing [`WATCHDOG_FILE`] into `out`.
    pub fn start(limit: Duration, out: PathBuf) -> Self {
        Self::with(limit, move |o| overrun(o, &out))
    }

    /// A watchdog whose overrun goes to `on_overrun` (an FMU run offline, inside `hil`).
    pub fn with(limit: Duration, on_overrun: impl hil_fmu_import::watchdog::OnOverrun) -> Self {
        Self(hil_fmu_import::watchdog::CallWatchdog::start(
            limit, NAMES, on_overrun,
        ))
    }

    /// The loop enters `call` for the sample at `t`.
    #[inline]
    pub fn enter(&self, call: PlantCall, t: f64) {
        self.0.enter(call as u8, t);
    }

    /// The call returned.
    #[inline]
    pub fn leave(&self) {
        self.0.leave();
    }

    /// The plant call in progress and its sample time, unless none is or the watchdog is
    /// ending the process. Lock-free: an exit handler or a signal handler may ask.
    pub fn in_call(&self) -> Option<(&'static str, f64)> {
        self.0.in_call()
    }
}

/// Says which call hung, leaves the recorder time to write what reached it, and ends.
fn overrun(o: Overrun, out: &std::path::Path) {
    let message = o.message("plant");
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
