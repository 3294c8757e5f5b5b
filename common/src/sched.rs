//! Real-time scheduling of the loop's processes: SCHED_FIFO at a given priority.
//!
//! A loop that sleeps between samples (`--wake event`) at SCHED_FIFO wakes within microseconds
//! even while a build loads every core; one that spins is throttled by the kernel's RT limit
//! (`sched_rt_runtime_us`, 950 ms per second), so the README advises event wake-ups with it.

/// Lowest and highest SCHED_FIFO priority Linux accepts.
pub const PRIORITY_RANGE: std::ops::RangeInclusive<u8> = 1..=99;

/// Why the policy could not be set.
#[derive(Debug, thiserror::Error)]
#[error("SCHED_FIFO priority {priority} refused: {source} (needs root or CAP_SYS_NICE); running with the default policy")]
pub struct SchedError {
    /// The priority asked for.
    pub priority: u8,
    /// The OS error.
    pub source: std::io::Error,
}

/// Puts the calling process (every thread it starts later) under SCHED_FIFO at `priority`.
pub fn set_fifo(priority: u8) -> Result<(), SchedError> {
    let param = libc::sched_param {
        sched_priority: i32::from(priority),
    };
    // SAFETY: sched_setscheduler on this process with a valid parameter block.
    let status = unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO, &param) };
    match status {
        0 => Ok(()),
        _ => Err(SchedError {
            priority,
            source: std::io::Error::last_os_error(),
        }),
    }
}

/// Puts the calling thread back under the default policy (SCHED_OTHER): a helper thread of a
/// SCHED_FIFO process (it inherits the policy) that must not take the loop's CPU from it, and
/// runs on idle time and the kernel's RT throttling slack instead. Errors are ignored: the
/// thread then keeps what it had.
pub fn set_thread_default() {
    let param = libc::sched_param { sched_priority: 0 };
    // SAFETY: sched_setscheduler on the calling thread (pid 0) with a valid parameter block.
    unsafe { libc::sched_setscheduler(0, libc::SCHED_OTHER, &param) };
}
