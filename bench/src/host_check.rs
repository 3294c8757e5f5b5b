//! `hil host-check`: qualifies this machine for a loop period before a run trusts it (issue 14).
//!
//! On each CPU asked for, a thread pinned there wakes on absolute timers every period for the
//! duration and records how late it woke, cyclictest-style. Two methods: `sleep-spin`, the
//! plant's own (sleep to 200 µs before the target, then spin), and `sleep`, an absolute
//! `clock_nanosleep` as cyclictest does. The verdict is the plant's: a wake-up later than the
//! period's deadline (the period less min(50 µs, period/2), as plant-sim's guard) is a period the
//! host alone would have made late; scaled to an hour, it is held against a miss budget.
//!
//! Beside it, the host's setup: isolated CPUs, `nohz_full`, RT throttling, frequency governors,
//! SMT siblings, whether memory can be locked, the clock source.

use std::time::Duration;

use hil_common::bounds::num;
use hil_common::latency::{Latency, Percentiles};
use serde::Serialize;

/// How the waiting thread sleeps.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum Method {
    /// plant-sim's: sleep to 200 µs before the target, then spin.
    SleepSpin,
    /// cyclictest's: `clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME)`, periods a stall ran
    /// past skipped. (The plant's way keeps them: each is a period the plant serves late.)
    Sleep,
}

/// What to measure.
#[derive(Debug, Clone)]
pub struct HostCheckOptions {
    /// The loop period to qualify for, s.
    pub period_s: f64,
    /// How long to measure on each CPU, s.
    pub duration_s: f64,
    /// The CPUs to measure on (all online ones when empty).
    pub cpus: Vec<usize>,
    /// How the threads wait.
    pub method: Method,
    /// Late periods per hour the period may have and still be servable.
    pub miss_budget_per_hour: f64,
    /// SCHED_FIFO priority of the measuring threads (cyclictest's `-p`); None: the default
    /// policy.
    pub rt_priority: Option<u8>,
}

/// One CPU's wake-up latencies.
#[derive(Debug, Clone, Serialize)]
pub struct CpuFigures {
    /// The CPU.
    pub cpu: usize,
    /// Wake-ups measured.
    pub wakeups: u64,
    /// Wake-ups later than the period's deadline.
    pub late: u64,
    /// Percentiles of the lateness, ns.
    pub latency_ns: Percentiles,
    /// Whether the thread could be pinned there.
    pub pinned: bool,
    /// The SCHED_FIFO priority it measured at (None: the default policy, asked or refused).
    pub rt_priority: Option<u8>,
}

/// What the host is set up for.
#[derive(Debug, Clone, Serialize)]
pub struct HostSetup {
    /// `/sys/devices/system/cpu/isolated` ("" when none).
    pub isolated_cpus: String,
    /// `/sys/devices/system/cpu/nohz_full` ("" or "(null)" when none).
    pub nohz_full: String,
    /// `sched_rt_runtime_us` of `sched_rt_period_us` (-1: no RT throttling).
    pub rt_runtime_us: Option<i64>,
    /// See `rt_runtime_us`.
    pub rt_period_us: Option<i64>,
    /// Each CPU's frequency governor ("unknown" where cpufreq is absent).
    pub governors: Vec<String>,
    /// SMT sibling groups (`thread_siblings_list` of each core, once).
    pub smt_siblings: Vec<String>,
    /// Whether `mlockall` succeeded (then undone).
    pub memory_lockable: bool,
    /// `RLIMIT_MEMLOCK`, bytes (None: unlimited).
    pub memlock_limit_bytes: Option<u64>,
    /// The clock source.
    pub clock_source: String,
}

/// `hil host-check --json`.
#[derive(Debug, Clone, Serialize)]
pub struct HostCheck {
    /// The period qualified, s.
    pub period_s: f64,
    /// The deadline inside it a wake-up must meet, s.
    pub deadline_s: f64,
    /// Seconds measured per CPU.
    pub duration_s: f64,
    /// How the threads waited.
    pub method: Method,
    /// Each CPU's figures.
    pub cpus: Vec<CpuFigures>,
    /// Wake-ups later than the deadline over all wake-ups (all CPUs).
    pub late_fraction: f64,
    /// `late_fraction` scaled to an hour of periods: what the host alone would make late.
    pub late_periods_per_hour: f64,
    /// The miss budget it was held against, late periods per hour.
    pub miss_budget_per_hour: f64,
    /// The SCHED_FIFO priority asked for (`--rt-priority`).
    pub rt_priority: Option<u8>,
    /// Whether idle CPUs were held in their shallowest state while it measured
    /// (`/dev/cpu_dma_latency` at 0, as cyclictest does; root only).
    pub zero_wake_latency: bool,
    /// Why not, when it was refused.
    pub zero_wake_latency_refused: Option<String>,
    /// `late_periods_per_hour ≤ miss_budget_per_hour`.
    pub servable: bool,
    /// The host's setup.
    pub host: HostSetup,
}

/// plant-sim's deadline guard: a command must arrive this long before the next sample.
const GUARD_S: f64 = 50e-6;

/// The deadline inside a period of `period_s`, as plant-sim sets it.
pub fn deadline_of(period_s: f64) -> f64 {
    period_s - GUARD_S.min(period_s / 2.0)
}

/// Late periods per hour at `late` of `wakeups` late, and whether that is within `budget`.
pub fn verdict(late: u64, wakeups: u64, period_s: f64, budget: f64) -> (f64, f64, bool) {
    let fraction = match wakeups {
        0 => 1.0,
        n => late as f64 / n as f64,
    };
    let per_hour = fraction * 3600.0 / period_s;
    (fraction, per_hour, wakeups > 0 && per_hour <= budget)
}

/// Measures on every CPU asked for (one after another, so they do not disturb each other) and
/// judges the period.
pub fn run(options: &HostCheckOptions) -> HostCheck {
    let cpus = match options.cpus.is_empty() {
        true => (0..online_cpus()).collect(),
        false => options.cpus.clone(),
    };
    let deadline = deadline_of(options.period_s);
    let held = hil_common::realtime::ZeroWakeLatency::request();
    let figures: Vec<CpuFigures> = cpus
        .iter()
        .map(|&cpu| measure(cpu, options, deadline))
        .collect();
    let (zero_wake_latency, zero_wake_latency_refused) = match held {
        Ok(_) => (true, None),
        Err(why) => (false, Some(why)),
    };
    let late: u64 = figures.iter().map(|f| f.late).sum();
    let wakeups: u64 = figures.iter().map(|f| f.wakeups).sum();
    let (late_fraction, late_periods_per_hour, servable) = verdict(
        late,
        wakeups,
        options.period_s,
        options.miss_budget_per_hour,
    );
    HostCheck {
        period_s: options.period_s,
        deadline_s: deadline,
        duration_s: options.duration_s,
        method: options.method,
        cpus: figures,
        late_fraction,
        late_periods_per_hour,
        miss_budget_per_hour: options.miss_budget_per_hour,
        rt_priority: options.rt_priority,
        zero_wake_latency,
        zero_wake_latency_refused,
        servable,
        host: host_setup(),
    }
}

fn online_cpus() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get())
}

/// Nanoseconds of CLOCK_MONOTONIC.
fn now_ns() -> i64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: clock_gettime into a valid timespec.
    unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts) };
    ts.tv_sec * 1_000_000_000 + ts.tv_nsec
}

/// Waits until CLOCK_MONOTONIC reaches `target` ns by `method`.
fn wait_until(target: i64, method: Method) {
    let sleep_to = match method {
        Method::Sleep => target,
        Method::SleepSpin => target - 200_000,
    };
    let ts = libc::timespec {
        tv_sec: sleep_to / 1_000_000_000,
        tv_nsec: sleep_to % 1_000_000_000,
    };
    // SAFETY: an absolute sleep on CLOCK_MONOTONIC; an early return (signal) is fine, the spin
    // or the next period covers it.
    unsafe {
        libc::clock_nanosleep(
            libc::CLOCK_MONOTONIC,
            libc::TIMER_ABSTIME,
            &ts,
            std::ptr::null_mut(),
        )
    };
    if method == Method::SleepSpin {
        while now_ns() < target {
            std::hint::spin_loop();
        }
    }
}

/// One CPU: a pinned thread wakes every period for the duration.
fn measure(cpu: usize, options: &HostCheckOptions, deadline_s: f64) -> CpuFigures {
    let wakeups = (options.duration_s / options.period_s).round() as u64;
    let how = Wakeups {
        cpu: Some(cpu),
        period_s: options.period_s,
        wakeups,
        method: options.method,
        deadline_s,
        rt_priority: options.rt_priority,
    };
    let (latency, late, pinned, fifo) = how.measure();
    CpuFigures {
        cpu,
        // Fewer than asked when Ctrl-C stopped it.
        wakeups: latency.percentiles().count,
        late,
        latency_ns: latency.percentiles(),
        pinned,
        rt_priority: options.rt_priority.filter(|_| fifo),
    }
}

/// How a measuring thread wakes.
struct Wakeups {
    /// Pinned here (None: wherever the scheduler puts it, as an unpinned plant runs).
    cpu: Option<usize>,
    period_s: f64,
    wakeups: u64,
    method: Method,
    deadline_s: f64,
    /// SCHED_FIFO for the measuring thread (as the plant's).
    rt_priority: Option<u8>,
}

/// What one measuring thread saw: its lateness histogram, its late wake-ups (one bit each, by
/// period), and whether it was pinned as asked.
struct Seen {
    latency: Latency,
    late: u64,
    late_bits: Vec<u64>,
    pinned: bool,
    /// SCHED_FIFO was asked for and taken.
    fifo: bool,
}

impl Wakeups {
    /// The lateness histogram, the wake-ups later than the deadline, whether the thread was
    /// pinned as asked, and whether it took SCHED_FIFO.
    fn measure(&self) -> (Latency, u64, bool, bool) {
        let seen = std::thread::scope(|scope| {
            scope
                .spawn(move || self.wake(None))
                .join()
                .expect("the measuring thread does not panic")
        });
        // SAFETY: undoes the measuring thread's mlockall.
        unsafe { libc::munlockall() };
        (seen.latency, seen.late, seen.pinned, seen.fifo)
    }

    /// The measuring thread's body: wakes every period from a period after its setup on, or
    /// with `together`, from the instant the first of the threads sharing it set once all were
    /// set up (absolute times: they wake for the same periods).
    fn wake(&self, together: Option<(&std::sync::Barrier, &std::sync::OnceLock<i64>)>) -> Seen {
        let period_ns = (self.period_s * 1e9).round() as i64;
        let deadline_ns = (self.deadline_s * 1e9) as u64;
        let pinned = self
            .cpu
            .is_none_or(|c| hil_common::realtime::pin_current_thread(c).is_ok());
        let fifo = self
            .rt_priority
            .is_some_and(|p| hil_common::sched::set_fifo(p).is_ok());
        // As cyclictest: no timer slack (the default lets the kernel delay a wake-up by up to
        // 50 µs to batch it with others), memory locked.
        // SAFETY: prctl and mlockall on this thread and process.
        unsafe {
            libc::prctl(libc::PR_SET_TIMERSLACK, 1);
            libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE);
        }
        let mut seen = Seen {
            latency: Latency::default(),
            late: 0,
            late_bits: vec![0; (self.wakeups as usize).div_ceil(64)],
            pinned,
            fifo,
        };
        let first = || now_ns() + period_ns;
        let mut target = match together {
            Some((all_set, start)) => {
                all_set.wait();
                *start.get_or_init(first)
            }
            None => first(),
        };
        for k in 0..self.wakeups as usize {
            if hil_common::signals::stop_requested() {
                // Ctrl-C: the figures so far, at once (up to an hour per CPU asked).
                break;
            }
            wait_until(target, self.method);
            let now = now_ns();
            let lateness = (now - target).max(0) as u64;
            seen.latency.record(lateness);
            if lateness > deadline_ns {
                seen.late += 1;
                seen.late_bits[k / 64] |= 1 << (k % 64);
            }
            target += period_ns;
            if self.method == Method::Sleep {
                // cyclictest's rule: periods a stall ran past are skipped.
                while target <= now {
                    target += period_ns;
                }
            }
        }
        seen
    }
}

/// The host baseline every real-time `hil run` takes just before its processes start: the
/// plant's way of waiting (sleep-spin), at its period and priority, on the plant's CPU and, at
/// the same instants, on the controller's (`host_baseline.json`). A period counts as late from
/// the host when either CPU woke past the deadline: either process late loses the sample.
#[derive(Debug, Clone, PartialEq, Serialize, serde::Deserialize)]
pub struct HostBaseline {
    /// Seconds measured.
    pub duration_s: f64,
    /// The run's period, s.
    pub period_s: f64,
    /// The deadline a wake-up had to meet, s into the period (the plant's).
    pub deadline_s: f64,
    /// The plant's CPU, measured on (None: unpinned, as the plant ran).
    pub cpu: Option<usize>,
    /// The SCHED_FIFO priority measured at (the plant's).
    pub rt_priority: Option<u8>,
    /// Periods measured.
    pub wakeups: u64,
    /// Of those, the plant CPU's wake-ups later than the deadline.
    pub late: u64,
    /// Periods late on either CPU, over `wakeups`: what `host_late_expected` scales.
    pub late_fraction: f64,
    /// Percentiles of the plant CPU's wake-up lateness, ns.
    pub latency_ns: Percentiles,
    /// The controller's side, measured at the same instants (absent in baselines of earlier
    /// versions, which measured the plant's CPU alone).
    #[serde(default)]
    pub controller: Option<SideBaseline>,
    /// Periods late on either CPU.
    #[serde(default)]
    pub late_either: Option<u64>,
}

/// One side of the baseline: its CPU's wake-ups.
#[derive(Debug, Clone, PartialEq, Serialize, serde::Deserialize)]
pub struct SideBaseline {
    /// The CPU (None: unpinned).
    pub cpu: Option<usize>,
    /// Wake-ups later than the deadline.
    pub late: u64,
    /// Percentiles of the wake-up lateness, ns.
    pub latency_ns: Percentiles,
}

/// The longest host baseline a run may ask for, s.
pub const MAX_BASELINE_S: f64 = 60.0;

/// Measures `duration_s` of wake-ups at `period_s` on the plant's and the controller's CPUs at
/// once (`cpus`; None: unpinned).
pub fn baseline(
    period_s: f64,
    duration_s: f64,
    cpus: [Option<usize>; 2],
    rt_priority: Option<u8>,
) -> HostBaseline {
    let deadline_s = deadline_of(period_s);
    let how = |cpu| Wakeups {
        cpu,
        period_s,
        wakeups: ((duration_s / period_s).round() as u64).max(1),
        method: Method::SleepSpin,
        deadline_s,
        rt_priority,
    };
    let (plant, controller) = (how(cpus[0]), how(cpus[1]));
    let (all_set, start) = (std::sync::Barrier::new(2), std::sync::OnceLock::new());
    let together = Some((&all_set, &start));
    let (p, c) = std::thread::scope(|scope| {
        let other = scope.spawn(|| controller.wake(together));
        let mine = scope.spawn(|| plant.wake(together));
        let joined = |h: std::thread::ScopedJoinHandle<'_, Seen>| {
            h.join().expect("the measuring thread does not panic")
        };
        (joined(mine), joined(other))
    });
    // SAFETY: undoes the measuring threads' mlockall.
    unsafe { libc::munlockall() };
    let measured = p
        .latency
        .percentiles()
        .count
        .min(c.latency.percentiles().count);
    let either = late_either(&p.late_bits, &c.late_bits, measured as usize);
    HostBaseline {
        duration_s,
        period_s,
        deadline_s,
        cpu: cpus[0],
        rt_priority,
        wakeups: measured,
        late: p.late,
        late_fraction: either as f64 / measured.max(1) as f64,
        latency_ns: p.latency.percentiles(),
        controller: Some(SideBaseline {
            cpu: cpus[1],
            late: c.late,
            latency_ns: c.latency.percentiles(),
        }),
        late_either: Some(either),
    }
}

/// Periods below `periods` whose bit is set in either set.
fn late_either(a: &[u64], b: &[u64], periods: usize) -> u64 {
    let words = a.iter().zip(b).take(periods.div_ceil(64));
    words
        .enumerate()
        .map(|(w, (x, y))| {
            let kept = periods - 64 * w;
            let mask = if kept >= 64 {
                u64::MAX
            } else {
                (1u64 << kept) - 1
            };
            u64::from(((x | y) & mask).count_ones())
        })
        .sum()
}

fn read(path: &str) -> Option<String> {
    std::fs::read_to_string(path)
        .ok()
        .map(|s| s.trim().to_owned())
}

/// The host's setup, from /sys and /proc.
pub fn host_setup() -> HostSetup {
    let cpus = online_cpus();
    let per_cpu = |leaf: &str| -> Vec<String> {
        (0..cpus)
            .map(|c| read(&format!("/sys/devices/system/cpu/cpu{c}/{leaf}")))
            .map(|v| v.unwrap_or_else(|| "unknown".into()))
            .collect()
    };
    let mut siblings = per_cpu("topology/thread_siblings_list");
    siblings.dedup();
    siblings.sort();
    siblings.dedup();
    let (memory_lockable, memlock_limit_bytes) = memory_lock();
    HostSetup {
        isolated_cpus: read("/sys/devices/system/cpu/isolated").unwrap_or_default(),
        nohz_full: read("/sys/devices/system/cpu/nohz_full").unwrap_or_default(),
        rt_runtime_us: read("/proc/sys/kernel/sched_rt_runtime_us").and_then(|v| v.parse().ok()),
        rt_period_us: read("/proc/sys/kernel/sched_rt_period_us").and_then(|v| v.parse().ok()),
        governors: per_cpu("cpufreq/scaling_governor"),
        smt_siblings: siblings,
        memory_lockable,
        memlock_limit_bytes,
        clock_source: read("/sys/devices/system/clocksource/clocksource0/current_clocksource")
            .unwrap_or_else(|| "unknown".into()),
    }
}

/// Whether `mlockall` works here (undone at once), and RLIMIT_MEMLOCK (None: unlimited).
fn memory_lock() -> (bool, Option<u64>) {
    let limit = hil_common::realtime::memlock_limit().filter(|&l| l != libc::RLIM_INFINITY);
    // SAFETY: mlockall/munlockall on this process.
    let locked = unsafe { libc::mlockall(libc::MCL_CURRENT) == 0 };
    if locked {
        // SAFETY: undoes the lock just taken.
        unsafe { libc::munlockall() };
    }
    (locked, limit)
}

/// The human report.
pub fn print(c: &HostCheck) {
    println!(
        "host check for a {} s period ({}, {}), {} s per CPU; deadline {:.1} µs into each period",
        c.period_s,
        match c.method {
            Method::SleepSpin => "sleep-spin",
            Method::Sleep => "sleep",
        },
        c.rt_priority
            .map_or("default policy".into(), |p| format!("SCHED_FIFO {p}")),
        c.duration_s,
        c.deadline_s * 1e6
    );
    println!("  cpu   wake-ups  late    p50 µs   p99 µs  p99.9 µs    max µs");
    for f in &c.cpus {
        let l = &f.latency_ns;
        let us = |ns: u64| ns as f64 / 1e3;
        println!(
            "  {:>3} {:>10} {:>5} {:>9.1} {:>8.1} {:>9.1} {:>9.1}{}",
            f.cpu,
            f.wakeups,
            f.late,
            us(l.p50),
            us(l.p99),
            us(l.p999),
            us(l.max),
            match (f.pinned, c.rt_priority.is_some() && f.rt_priority.is_none()) {
                (true, false) => "",
                (false, false) => "  (not pinned)",
                (true, true) => "  (SCHED_FIFO refused)",
                (false, true) => "  (not pinned, SCHED_FIFO refused)",
            }
        );
    }
    let h = &c.host;
    println!(
        "  host: isolated CPUs [{}], nohz_full [{}], RT throttling {}, governors {:?}, SMT {:?}, \
         memory lockable {}, clock source {}",
        h.isolated_cpus,
        h.nohz_full,
        match (h.rt_runtime_us, h.rt_period_us) {
            (Some(-1), _) => "off".to_owned(),
            (Some(r), Some(p)) => format!("{r} µs of every {p} µs"),
            _ => "unknown".to_owned(),
        },
        h.governors,
        h.smt_siblings,
        h.memory_lockable,
        h.clock_source
    );
    match &c.zero_wake_latency_refused {
        None => println!(
            "  idle CPUs held in their shallowest state (cpu_dma_latency 0, as cyclictest)"
        ),
        Some(why) => println!("  idle CPUs not held in their shallowest state: {why}"),
    }
    println!(
        "  {}: {:.1} periods per hour late from the host alone ({:.4} % of wake-ups), budget {:.1}",
        if c.servable {
            "SERVABLE"
        } else {
            "NOT SERVABLE"
        },
        c.late_periods_per_hour,
        100.0 * c.late_fraction,
        c.miss_budget_per_hour
    );
}

/// The default duration per CPU, s.
pub const DEFAULT_DURATION_S: f64 = 10.0;

/// The default miss budget: one period in 10 000 late, at 1 kHz 360 per hour.
pub fn default_miss_budget(period_s: f64) -> f64 {
    1e-4 * 3600.0 / period_s
}

/// Guards a sleep of the measuring threads against an absurd request.
pub fn check(options: &HostCheckOptions) -> Result<(), String> {
    let p = options.period_s;
    if !(1e-5..1.0).contains(&p) {
        return Err(format!(
            "--period: expected a period in [1e-5, 1) s, got {}",
            num(p)
        ));
    }
    let d = options.duration_s;
    if !(d.is_finite() && d >= 2.0 * p && d <= 3600.0) {
        return Err(format!(
            "--duration: expected two periods to 3600 s, got {}",
            num(d)
        ));
    }
    let online = online_cpus();
    if let Some(c) = options.cpus.iter().find(|c| **c >= online) {
        return Err(format!(
            "--cpus: CPU {c} is not online (0 to {})",
            online - 1
        ));
    }
    let b = options.miss_budget_per_hour;
    if !(b.is_finite() && b >= 0.0) {
        return Err(format!(
            "--miss-budget: expected late periods per hour ≥ 0, got {}",
            num(b)
        ));
    }
    let _ = Duration::from_secs_f64(d);
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_period_late_on_either_cpu_counts_once() {
        let a = [0b1011u64, u64::MAX];
        let b = [0b0110u64, 1];
        // Periods 0-3 late on one or both (4), then of the second word only the first 3 periods
        // are measured.
        assert_eq!(late_either(&a, &b, 67), 4 + 3);
        assert_eq!(late_either(&a, &b, 64), 4);
        assert_eq!(late_either(&a, &b, 2), 2);
    }

    #[test]
    fn the_verdict_scales_the_late_fraction_to_an_hour() {
        // 3 late of 10 000 at 1 kHz: 3e-4 × 3.6e6 = 1080 per hour.
        let (f, per_hour, ok) = verdict(3, 10_000, 1e-3, 360.0);
        assert_eq!(f, 3e-4);
        assert!((per_hour - 1080.0).abs() < 1e-9 && !ok);
        assert!(
            verdict(0, 10_000, 1e-3, 0.0).2,
            "no late wake-up is servable on any budget"
        );
        assert!(!verdict(0, 0, 1e-3, 1e9).2, "no measurement is no verdict");
        assert_eq!(deadline_of(1e-3), 950e-6);
        assert_eq!(deadline_of(1e-4), 50e-6);
        assert!((default_miss_budget(1e-3) - 360.0).abs() < 1e-9);
    }
}
