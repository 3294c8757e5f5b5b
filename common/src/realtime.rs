//! Defending the loop from the host (issue 14): each process pins itself to a CPU, takes
//! SCHED_FIFO, locks and prefaults its memory before the first sample, and says what it got.
//!
//! Every step is asked for (the defaults leave a shared laptop alone) and none is fatal: a
//! refusal (no CAP_SYS_NICE, a memory-lock limit, a CPU that is not online) is recorded in
//! [`Applied::refused`] and the run goes on without it.
//!
//! ```
//! use hil_common::realtime::Defence;
//! // Nothing asked: nothing applied, nothing refused.
//! let applied = Defence::default().apply(false);
//! assert_eq!(applied.cpu, None);
//! assert!(applied.refused.is_empty());
//! ```

use serde::{Deserialize, Serialize};

/// What a process is asked to do before its first sample.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Defence {
    /// Pin the process (every thread it starts later) to this CPU.
    pub cpu: Option<usize>,
    /// SCHED_FIFO at this priority (1 to 99).
    pub rt_priority: Option<u8>,
    /// `mlockall(MCL_CURRENT | MCL_FUTURE)`, then prefault the stack and heap.
    pub lock_memory: bool,
}

/// What a process got: reported in plant.json, controller.json and report.json.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct Applied {
    /// The CPU the process is pinned to.
    pub cpu: Option<usize>,
    /// Whether that CPU is isolated from the scheduler (`isolcpus`).
    pub cpu_isolated: bool,
    /// The SCHED_FIFO priority in force.
    pub rt_priority: Option<u8>,
    /// Whether all memory, present and future, is locked.
    pub memory_locked: bool,
    /// Stack and heap touched before the first sample, bytes.
    pub prefaulted_bytes: u64,
    /// What was asked and refused, and why.
    pub refused: Vec<String>,
    /// What was granted but can still hurt the loop.
    pub warnings: Vec<String>,
}

/// Stack touched by the prefault, bytes (the main thread has 8 MiB).
pub const PREFAULT_STACK_BYTES: usize = 512 * 1024;
/// Heap touched and kept by the prefault, bytes.
pub const PREFAULT_HEAP_BYTES: usize = 16 * 1024 * 1024;

impl Defence {
    /// Applies each step asked for, in order: pin, SCHED_FIFO, lock and prefault. `spins`: the
    /// process polls without sleeping (then RT throttling is warned of).
    pub fn apply(&self, spins: bool) -> Applied {
        let mut applied = Applied::default();
        if let Some(cpu) = self.cpu {
            match pin_current_thread(cpu) {
                Ok(()) => {
                    applied.cpu = Some(cpu);
                    applied.cpu_isolated = isolated_cpus().contains(&cpu);
                }
                Err(e) => applied.refused.push(format!("pin to CPU {cpu}: {e}")),
            }
        }
        if let Some(priority) = self.rt_priority {
            match crate::sched::set_fifo(priority) {
                Ok(()) => {
                    applied.rt_priority = Some(priority);
                    applied.warnings.extend(throttling_warning(spins));
                }
                Err(e) => applied.refused.push(e.to_string()),
            }
        }
        if self.lock_memory {
            match lock_memory() {
                Ok(bytes) => {
                    applied.memory_locked = true;
                    applied.prefaulted_bytes = bytes;
                }
                Err(e) => applied.refused.push(e),
            }
        }
        applied
    }
}

impl Defence {
    /// What another process (`pid`, a controller `hil` started with this asked of it) got,
    /// read back from the kernel: its affinity and policy. Memory locking is its own to report.
    pub fn observed(&self, pid: i32) -> Applied {
        let mut applied = Applied::default();
        if let Some(cpu) = self.cpu {
            match affinity_of(pid) {
                Some(cpus) if cpus == [cpu] => {
                    applied.cpu = Some(cpu);
                    applied.cpu_isolated = isolated_cpus().contains(&cpu);
                }
                got => applied.refused.push(format!(
                    "pin to CPU {cpu}: the process runs on CPUs {got:?} (is the CPU online and in \
                     its cpuset?)"
                )),
            }
        }
        if let Some(priority) = self.rt_priority {
            match fifo_priority_of(pid) {
                Some(p) if p == priority => applied.rt_priority = Some(p),
                got => applied.refused.push(format!(
                    "SCHED_FIFO priority {priority} refused (the process runs at {got:?}; needs \
                     root or CAP_SYS_NICE); running with the default policy"
                )),
            }
        }
        applied
    }
}

/// The CPUs process `pid` may run on.
fn affinity_of(pid: i32) -> Option<Vec<usize>> {
    // SAFETY: a zeroed cpu_set_t filled by sched_getaffinity, passed with its size.
    unsafe {
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        if libc::sched_getaffinity(pid, std::mem::size_of::<libc::cpu_set_t>(), &mut set) != 0 {
            return None;
        }
        Some(
            (0..=MAX_CPU)
                .filter(|c| libc::CPU_ISSET(*c, &set))
                .collect(),
        )
    }
}

/// Process `pid`'s SCHED_FIFO priority, None under another policy.
fn fifo_priority_of(pid: i32) -> Option<u8> {
    // SAFETY: plain queries of another process's policy into a stack parameter block.
    unsafe {
        if libc::sched_getscheduler(pid) != libc::SCHED_FIFO {
            return None;
        }
        let mut param: libc::sched_param = std::mem::zeroed();
        if libc::sched_getparam(pid, &mut param) != 0 {
            return None;
        }
        u8::try_from(param.sched_priority).ok()
    }
}

impl Applied {
    /// Whether a polling loop may keep its CPU without ever yielding: pinned alone on an
    /// isolated CPU, where there is nothing to yield to.
    pub fn owns_its_cpu(&self) -> bool {
        self.cpu.is_some() && self.cpu_isolated
    }

    /// One line for the printed report, e.g. "CPU 1 (isolated), SCHED_FIFO 10, memory locked".
    pub fn summary(&self) -> String {
        let mut parts = Vec::new();
        if let Some(cpu) = self.cpu {
            let isolated = if self.cpu_isolated { " (isolated)" } else { "" };
            parts.push(format!("CPU {cpu}{isolated}"));
        }
        if let Some(p) = self.rt_priority {
            parts.push(format!("SCHED_FIFO {p}"));
        }
        if self.memory_locked {
            parts.push(format!(
                "memory locked ({} MiB prefaulted)",
                self.prefaulted_bytes >> 20
            ));
        }
        if parts.is_empty() {
            parts.push("default policy, unpinned, memory not locked".into());
        }
        parts.join(", ")
    }
}

/// The RT-throttling warning for a spinning SCHED_FIFO loop, if throttling is on.
pub fn throttling_warning(spins: bool) -> Option<String> {
    let runtime = read_i64("/proc/sys/kernel/sched_rt_runtime_us")?;
    let period = read_i64("/proc/sys/kernel/sched_rt_period_us")?;
    (spins && runtime >= 0 && runtime < period).then(|| {
        format!(
            "RT throttling is on (sched_rt_runtime_us {runtime} of {period}): a spinning \
             SCHED_FIFO loop loses its CPU for {} ms every {} ms; use --wake event, or \
             sysctl kernel.sched_rt_runtime_us=-1 on a dedicated host",
            (period - runtime) / 1000,
            period / 1000
        )
    })
}

fn read_i64(path: &str) -> Option<i64> {
    std::fs::read_to_string(path).ok()?.trim().parse().ok()
}

/// The machine a figure was measured on, as a benchmark prints it: the CPU's model name from
/// /proc/cpuinfo, the online CPUs, whether it has AVX-512 (issue 32: the same code ran 1.6 to
/// 2.2 times slower on a 2-core EPYC without it than on a Xeon with it), and the kernel release.
pub fn cpu_model() -> String {
    let info = std::fs::read_to_string("/proc/cpuinfo").unwrap_or_default();
    let kernel = std::fs::read_to_string("/proc/sys/kernel/osrelease").unwrap_or_default();
    match kernel.trim() {
        "" => cpu_model_of(&info, online_cpus().len()),
        release => format!(
            "{}, Linux {release}",
            cpu_model_of(&info, online_cpus().len())
        ),
    }
}

/// [`cpu_model`] of a /proc/cpuinfo text.
pub fn cpu_model_of(info: &str, cpus: usize) -> String {
    let field = |key: &str| {
        info.lines()
            .find(|l| l.split(':').next().is_some_and(|k| k.trim() == key))
            .and_then(|l| l.split_once(':'))
            .map(|(_, v)| v.trim().to_owned())
    };
    let model = field("model name").unwrap_or_else(|| "unknown CPU".into());
    let avx512 = field("flags").is_some_and(|f| f.split_whitespace().any(|x| x == "avx512f"));
    let avx = match avx512 {
        true => "AVX-512",
        false => "no AVX-512",
    };
    format!("{model}, {cpus} CPU(s) online, {avx}")
}

/// The CPUs `/sys/devices/system/cpu/isolated` lists (none when it is empty or absent).
pub fn isolated_cpus() -> Vec<usize> {
    std::fs::read_to_string("/sys/devices/system/cpu/isolated")
        .ok()
        .and_then(|t| parse_cpu_list(t.trim()).ok())
        .unwrap_or_default()
}

/// The CPUs `/sys/devices/system/cpu/online` lists (none when it cannot be read).
pub fn online_cpus() -> Vec<usize> {
    std::fs::read_to_string("/sys/devices/system/cpu/online")
        .ok()
        .and_then(|t| parse_cpu_list(t.trim()).ok())
        .unwrap_or_default()
}

/// `pthread_setaffinity_np` of `thread` (alive, or not yet joined) to `cpus`; numbers above
/// [`MAX_CPU`] are left out.
pub fn set_thread_affinity(thread: libc::pthread_t, cpus: &[usize]) -> std::io::Result<()> {
    // SAFETY: a zeroed cpu_set_t with bits below CPU_SETSIZE set, passed with its size, for a
    // thread whose handle the caller holds.
    let status = unsafe {
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        for &cpu in cpus.iter().filter(|&&c| c <= MAX_CPU) {
            libc::CPU_SET(cpu, &mut set);
        }
        libc::pthread_setaffinity_np(thread, std::mem::size_of::<libc::cpu_set_t>(), &set)
    };
    match status {
        0 => Ok(()),
        e => Err(std::io::Error::from_raw_os_error(e)),
    }
}

/// Largest CPU number a list may name (the kernel's `CPU_SETSIZE`).
pub const MAX_CPU: usize = 1023;

/// `key`'s CPU number, when one is given, is at most [`MAX_CPU`]; the message names `key`.
///
/// ```
/// use hil_common::realtime::check_cpu;
/// assert!(check_cpu("cpu", Some(3)).is_ok() && check_cpu("cpu", None).is_ok());
/// assert_eq!(check_cpu("plant_cpu", Some(4096)).unwrap_err(), "plant_cpu: expected 0 to 1023, got 4096");
/// ```
pub fn check_cpu(key: &str, cpu: Option<usize>) -> Result<(), String> {
    match cpu.filter(|&c| c > MAX_CPU) {
        Some(c) => Err(format!("{key}: expected 0 to {MAX_CPU}, got {c}")),
        None => Ok(()),
    }
}

/// A kernel CPU list ("0-2,5"; "" is none) as CPU numbers, each at most [`MAX_CPU`].
pub fn parse_cpu_list(text: &str) -> Result<Vec<usize>, String> {
    let mut cpus = Vec::new();
    for part in text.split(',').map(str::trim).filter(|p| !p.is_empty()) {
        let number = |s: &str| {
            s.trim()
                .parse::<usize>()
                .ok()
                .filter(|&c| c <= MAX_CPU)
                .ok_or_else(|| format!("`{s}` is not a CPU number from 0 to {MAX_CPU}"))
        };
        let (first, last) = match part.split_once('-') {
            Some((a, b)) => (number(a)?, number(b)?),
            None => (number(part)?, number(part)?),
        };
        if first > last {
            return Err(format!("`{part}`: the range runs backwards"));
        }
        cpus.extend(first..=last);
    }
    Ok(cpus)
}

/// Pins the calling thread, and every thread it starts later, to `cpu`.
pub fn pin_current_thread(cpu: usize) -> Result<(), String> {
    if cpu > MAX_CPU {
        return Err(format!("CPU numbers run from 0 to {MAX_CPU}"));
    }
    set_affinity(cpu).map_err(|e| format!("{e} (is the CPU online and in this process's cpuset?)"))
}

/// `sched_setaffinity` of the calling thread to `cpu` (≤ [`MAX_CPU`]). Allocates nothing, so a
/// forked child may call it before exec.
pub fn set_affinity(cpu: usize) -> std::io::Result<()> {
    // SAFETY: a zeroed cpu_set_t with one bit set (CPU_SET ignores cpu ≥ CPU_SETSIZE), passed
    // with its size.
    let status = unsafe {
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        libc::CPU_SET(cpu, &mut set);
        libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set)
    };
    match status {
        0 => Ok(()),
        _ => Err(std::io::Error::last_os_error()),
    }
}

/// Locks all memory, present and future, then touches the stack and a heap reserve that the
/// allocator keeps; returns the bytes prefaulted. Refused, with the reason, unless the memory
/// lock limit is unlimited: under a finite limit, `MCL_FUTURE` makes a later allocation fail.
fn lock_memory() -> Result<u64, String> {
    let limit = memlock_limit();
    if limit != Some(libc::RLIM_INFINITY) && !has_ipc_lock() {
        let shown = limit.map_or("unknown".into(), |l| format!("{} KiB", l / 1024));
        return Err(format!(
            "lock memory: RLIMIT_MEMLOCK is {shown} and CAP_IPC_LOCK is not held (run as \
             root, or `ulimit -l unlimited`): locking under a limit would make a later \
             allocation fail"
        ));
    }
    // SAFETY: mlockall on this process; mallopt with documented glibc parameters.
    unsafe {
        if libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) != 0 {
            return Err(format!("mlockall: {}", std::io::Error::last_os_error()));
        }
        // Freed heap stays mapped (and locked) for the loop to reuse.
        libc::mallopt(libc::M_TRIM_THRESHOLD, -1);
        libc::mallopt(libc::M_MMAP_MAX, 0);
    }
    prefault_stack();
    let heap = vec![1u8; PREFAULT_HEAP_BYTES];
    std::hint::black_box(&heap);
    drop(heap);
    Ok((PREFAULT_STACK_BYTES + PREFAULT_HEAP_BYTES) as u64)
}

/// Touches [`PREFAULT_STACK_BYTES`] of stack below the caller.
#[inline(never)]
fn prefault_stack() {
    let mut stack = [0u8; PREFAULT_STACK_BYTES];
    for page in stack.chunks_mut(4096) {
        page[0] = 1;
    }
    std::hint::black_box(&stack);
}

/// Whether this process holds CAP_IPC_LOCK (then no memory-lock limit applies).
pub fn has_ipc_lock() -> bool {
    const CAP_IPC_LOCK: u32 = 14;
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            let hex = s
                .lines()
                .find_map(|l| l.strip_prefix("CapEff:"))?
                .trim()
                .to_owned();
            u64::from_str_radix(&hex, 16).ok()
        })
        .is_some_and(|caps| caps >> CAP_IPC_LOCK & 1 == 1)
}

/// `RLIMIT_MEMLOCK`'s soft limit, bytes (`RLIM_INFINITY` when unlimited).
pub fn memlock_limit() -> Option<u64> {
    let mut limit = libc::rlimit {
        rlim_cur: 0,
        rlim_max: 0,
    };
    // SAFETY: getrlimit into a valid struct.
    let status = unsafe { libc::getrlimit(libc::RLIMIT_MEMLOCK, &mut limit) };
    (status == 0).then_some(limit.rlim_cur)
}

/// A PM QoS request of 0 µs wake-up latency (`/dev/cpu_dma_latency`, as cyclictest makes by
/// default): while it is held, idle CPUs stay in their shallowest idle state, so a sleeping thread
/// wakes without leaving a deep C-state (on a VM, without the halt and its exit). Dropping it
/// ends the request.
pub struct ZeroWakeLatency(
    #[allow(dead_code, reason = "held open: closing ends the request")] std::fs::File,
);

impl ZeroWakeLatency {
    /// Takes the request; the reason it was refused otherwise (root only).
    pub fn request() -> Result<Self, String> {
        use std::io::Write;
        let path = "/dev/cpu_dma_latency";
        let mut file = std::fs::OpenOptions::new()
            .write(true)
            .open(path)
            .map_err(|e| format!("{path}: {e}"))?;
        file.write_all(&0i32.to_ne_bytes())
            .map_err(|e| format!("{path}: {e}"))?;
        Ok(Self(file))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_cpu_is_named_with_its_avx512() {
        let info = "processor\t: 0\nmodel name\t: AMD EPYC\nflags\t\t: fpu sse avx2\n";
        assert_eq!(
            cpu_model_of(info, 2),
            "AMD EPYC, 2 CPU(s) online, no AVX-512"
        );
        let xeon = "model name : Intel Xeon\nflags : avx2 avx512f\n";
        assert_eq!(
            cpu_model_of(xeon, 2),
            "Intel Xeon, 2 CPU(s) online, AVX-512"
        );
    }

    #[test]
    fn cpu_lists_read_as_the_kernel_writes_them() {
        assert_eq!(parse_cpu_list("0-2,5").unwrap(), vec![0, 1, 2, 5]);
        assert_eq!(parse_cpu_list("").unwrap(), Vec::<usize>::new());
        assert_eq!(parse_cpu_list("3").unwrap(), vec![3]);
        assert!(parse_cpu_list("2-1").unwrap_err().contains("backwards"));
        assert!(parse_cpu_list("x").is_err());
        assert!(parse_cpu_list("5000").unwrap_err().contains("1023"));
    }

    #[test]
    fn a_cpu_that_does_not_exist_is_refused_and_the_process_goes_on() {
        let applied = Defence {
            cpu: Some(MAX_CPU),
            ..Defence::default()
        }
        .apply(false);
        assert_eq!(applied.cpu, None);
        assert!(applied.refused[0].contains("CPU 1023"), "{applied:?}");
    }

    #[test]
    fn the_summary_names_what_was_applied() {
        let applied = Applied {
            cpu: Some(1),
            cpu_isolated: true,
            rt_priority: Some(10),
            memory_locked: true,
            prefaulted_bytes: 16 << 20,
            ..Applied::default()
        };
        assert_eq!(
            applied.summary(),
            "CPU 1 (isolated), SCHED_FIFO 10, memory locked (16 MiB prefaulted)"
        );
        assert!(applied.owns_its_cpu());
        assert_eq!(
            Applied::default().summary(),
            "default policy, unpinned, memory not locked"
        );
    }
}
