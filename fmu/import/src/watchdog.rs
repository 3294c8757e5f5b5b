//! A watchdog on the calls into an FMU: a call (`doStep`, a derivative read, instantiation)
//! that does not return within its limit is handed to the owner's [`OnOverrun`], which names it
//! and ends the process. A call hung inside a foreign library cannot be cancelled in its thread;
//! the process has to go. plant-sim watches its plant FMU with it, the controller its controller
//! FMU, `hil` an FMU it runs offline.
//!
//! The caller's side is two relaxed stores a call and no clock read: it bumps a counter and says
//! which call it is in; the watchdog thread samples them and sees a call that has not moved.
//! The thread ends when the last handle is dropped.
//!
//! ```
//! use std::time::Duration;
//! use hil_fmu_import::watchdog::{Overrun, CallWatchdog};
//! let watchdog = CallWatchdog::start(Duration::from_secs(10), &["idle", "the step"], |o: Overrun| {
//!     eprintln!("{}", o.message("FMU"));
//!     std::process::exit(4)
//! });
//! watchdog.enter(1, 0.25);
//! assert_eq!(watchdog.in_call(), Some(("the step", 0.25)));
//! watchdog.leave();
//! assert_eq!(watchdog.in_call(), None);
//! ```

use std::sync::atomic::{AtomicBool, AtomicU64, AtomicU8, Ordering};
use std::sync::Arc;
use std::thread::Thread;
use std::time::{Duration, Instant};

/// The call code of "not inside a call"; `names[0]` names it.
pub const IDLE: u8 = 0;

/// A call that did not return within its limit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Overrun {
    /// The call, as the owner's table names it.
    pub call: &'static str,
    /// The sample time the call was entered for, s.
    pub t: f64,
    /// The limit it ran past.
    pub limit: Duration,
}

impl Overrun {
    /// "`call` at t = … s did not return within … s (the `whose` call limit) …": the message
    /// every owner gives.
    pub fn message(&self, whose: &str) -> String {
        format!(
            "{} at t = {} s did not return within {} s (the {whose} call limit): the process is \
             ended, since a call hung in an FMU cannot be cancelled",
            self.call,
            self.t,
            self.limit.as_secs_f64()
        )
    }
}

/// What the owner does with an overrun: say it, keep what it can, end the process. Should it
/// return, the process is ended with exit code 4 (the bench's "peer lost").
pub trait OnOverrun: FnOnce(Overrun) + Send + 'static {}
impl<F: FnOnce(Overrun) + Send + 'static> OnOverrun for F {}

struct Shared {
    calls: AtomicU64,
    current: AtomicU8,
    time_bits: AtomicU64,
    /// The watchdog is ending the process (or the owner is gone): no call is the FMU's now.
    ending: AtomicBool,
    stopped: AtomicBool,
    names: &'static [&'static str],
}

/// Stops the thread when the last handle goes.
struct Owner {
    shared: Arc<Shared>,
    thread: Option<Thread>,
}

impl Drop for Owner {
    fn drop(&mut self) {
        self.shared.stopped.store(true, Ordering::Relaxed);
        if let Some(thread) = &self.thread {
            thread.unpark();
        }
    }
}

/// The caller's handle on one watched FMU.
#[derive(Clone)]
pub struct CallWatchdog {
    owner: Arc<Owner>,
}

impl std::fmt::Debug for CallWatchdog {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("CallWatchdog")
    }
}

impl CallWatchdog {
    /// Starts the watchdog thread: a call that stays in progress for `limit` is handed to
    /// `on_overrun`. `names[code]` names call `code` ([`IDLE`] is 0).
    pub fn start(
        limit: Duration,
        names: &'static [&'static str],
        on_overrun: impl OnOverrun,
    ) -> Self {
        let shared = Arc::new(Shared {
            calls: AtomicU64::new(0),
            current: AtomicU8::new(IDLE),
            time_bits: AtomicU64::new(0),
            ending: AtomicBool::new(false),
            stopped: AtomicBool::new(false),
            names,
        });
        let watched = Arc::clone(&shared);
        let thread = std::thread::Builder::new()
            .name("fmu-watchdog".into())
            .spawn(move || watch(&watched, limit, on_overrun))
            .ok()
            .map(|handle| handle.thread().clone());
        Self {
            owner: Arc::new(Owner { shared, thread }),
        }
    }

    /// The caller enters call `code` for the sample at `t`.
    #[inline]
    pub fn enter(&self, code: u8, t: f64) {
        let s = &self.owner.shared;
        s.time_bits.store(t.to_bits(), Ordering::Relaxed);
        s.calls.fetch_add(1, Ordering::Relaxed);
        s.current.store(code, Ordering::Relaxed);
    }

    /// The call returned.
    #[inline]
    pub fn leave(&self) {
        self.owner.shared.current.store(IDLE, Ordering::Relaxed);
    }

    /// The call in progress and its sample time, unless none is or the watchdog is ending the
    /// process. Lock-free: an exit handler or a signal handler may ask.
    pub fn in_call(&self) -> Option<(&'static str, f64)> {
        let s = &self.owner.shared;
        let code = s.current.load(Ordering::Relaxed);
        if code == IDLE || s.ending.load(Ordering::Relaxed) {
            return None;
        }
        let t = f64::from_bits(s.time_bits.load(Ordering::Relaxed));
        Some((name(s.names, code), t))
    }
}

fn name(names: &'static [&'static str], code: u8) -> &'static str {
    names.get(usize::from(code)).copied().unwrap_or("a call")
}

/// Samples the caller's call every `limit / 8` (1 ms to 100 ms); the same call seen in progress
/// for `limit` is an overrun.
fn watch(shared: &Shared, limit: Duration, on_overrun: impl OnOverrun) {
    let tick = (limit / 8).clamp(Duration::from_millis(1), Duration::from_millis(100));
    let mut seen = (u64::MAX, Instant::now());
    while !shared.stopped.load(Ordering::Relaxed) {
        std::thread::park_timeout(tick);
        let code = shared.current.load(Ordering::Relaxed);
        let count = shared.calls.load(Ordering::Relaxed);
        if code == IDLE || count != seen.0 {
            seen = (count, Instant::now());
            continue;
        }
        if seen.1.elapsed() >= limit && !shared.stopped.load(Ordering::Relaxed) {
            shared.ending.store(true, Ordering::Relaxed);
            on_overrun(Overrun {
                call: name(shared.names, code),
                t: f64::from_bits(shared.time_bits.load(Ordering::Relaxed)),
                limit,
            });
            std::process::exit(4);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::mpsc;

    const NAMES: &[&str] = &["idle", "the step"];

    #[test]
    fn a_call_past_its_limit_is_handed_over_with_its_name_and_time() {
        let (tx, rx) = mpsc::channel();
        let watchdog = CallWatchdog::start(Duration::from_millis(40), NAMES, move |o: Overrun| {
            tx.send(o).unwrap();
            // Stand in for the owner's exit: keep the thread from ending the test process.
            loop {
                std::thread::park();
            }
        });
        for i in 0..20 {
            watchdog.enter(1, f64::from(i));
            watchdog.leave();
            std::thread::sleep(Duration::from_millis(5));
        }
        assert!(rx.try_recv().is_err(), "calls that return are not overruns");
        watchdog.enter(1, 2.5);
        let o = rx.recv_timeout(Duration::from_secs(10)).unwrap();
        assert_eq!(
            (o.call, o.t, o.limit),
            ("the step", 2.5, Duration::from_millis(40))
        );
        assert_eq!(watchdog.in_call(), None, "ending: no call is the FMU's");
        assert!(o
            .message("controller FMU")
            .starts_with("the step at t = 2.5 s did not return within 0.04 s (the controller FMU"));
    }

    #[test]
    fn the_thread_ends_with_the_last_handle() {
        let (tx, rx) = mpsc::channel::<()>();
        let watchdog = CallWatchdog::start(Duration::from_secs(3600), NAMES, move |_| drop(tx));
        let thread = watchdog.owner.thread.clone().unwrap();
        let copy = watchdog.clone();
        drop(watchdog);
        drop(copy);
        // The handler (and so the sender) is dropped with the thread's closure.
        assert_eq!(
            rx.recv_timeout(Duration::from_secs(10)),
            Err(mpsc::RecvTimeoutError::Disconnected),
            "{thread:?} still running"
        );
    }
}
