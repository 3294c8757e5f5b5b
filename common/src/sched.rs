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

/// The nice value a helper thread takes when [`set_thread_default`] moves it off SCHED_FIFO: the
/// highest, so that it comes first among the default-policy threads (a user's busy loops, a
/// build) for the CPU time the loop leaves.
pub const HELPER_NICE: i32 = -20;

/// Puts the calling thread back under the default policy (SCHED_OTHER): a helper thread of a
/// SCHED_FIFO process (it inherits the policy) that must not take the loop's CPU from it, and
/// runs on idle time and the slack the kernel keeps for the default policy instead (RT
/// throttling, or the fair server's 50 ms a second since Linux 6.12). Moved off SCHED_FIFO, it
/// also takes [`HELPER_NICE`]: at nice 0 two busy loops on the plant's CPU took half that slack,
/// and the recorder lost 17,613 rows of a 10 kHz run. Errors are ignored: the thread then keeps
/// what it had.
pub fn set_thread_default() {
    // SAFETY: sched_getscheduler on the calling thread (pid 0) reads its policy.
    let was_fifo = unsafe { libc::sched_getscheduler(0) } == libc::SCHED_FIFO;
    let param = libc::sched_param { sched_priority: 0 };
    // SAFETY: sched_setscheduler on the calling thread (pid 0) with a valid parameter block.
    unsafe { libc::sched_setscheduler(0, libc::SCHED_OTHER, &param) };
    if was_fifo {
        // SAFETY: gettid has no preconditions; setpriority on that thread id sets its nice value.
        unsafe {
            libc::setpriority(
                libc::PRIO_PROCESS,
                libc::gettid() as libc::id_t,
                HELPER_NICE,
            )
        };
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn thread_nice() -> i32 {
        // SAFETY: gettid has no preconditions; getpriority on that thread id reads its nice.
        unsafe { libc::getpriority(libc::PRIO_PROCESS, libc::gettid() as libc::id_t) }
    }

    fn thread_policy() -> i32 {
        // SAFETY: sched_getscheduler on the calling thread (pid 0) reads its policy.
        unsafe { libc::sched_getscheduler(0) }
    }

    #[test]
    fn a_helper_moved_off_sched_fifo_takes_the_default_policy_first_in_line() {
        let (policy, nice, fifo) = std::thread::spawn(|| {
            let fifo = set_fifo(1).is_ok();
            set_thread_default();
            (thread_policy(), thread_nice(), fifo)
        })
        .join()
        .unwrap();
        assert_eq!(policy, libc::SCHED_OTHER);
        // Without CAP_SYS_NICE the thread never was FIFO, and keeps its nice value.
        let expected = if fifo { HELPER_NICE } else { thread_nice() };
        assert_eq!(nice, expected, "fifo granted: {fifo}");
    }

    #[test]
    fn a_default_policy_thread_keeps_its_nice_value() {
        let before = thread_nice();
        let after = std::thread::spawn(|| {
            set_thread_default();
            thread_nice()
        })
        .join()
        .unwrap();
        assert_eq!(after, before);
    }
}
