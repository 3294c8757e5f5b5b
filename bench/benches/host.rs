//! `hil host-check` against cyclictest (rt-tests), in the same run (issue 14).
//!
//! Method: 5 rounds; in each, on each CPU in turn, 10 s of wake-ups every 100 µs on absolute
//! CLOCK_MONOTONIC timers, memory locked: `cyclictest -p90 -m -t1 -a CPU -i100 -D10 -q -h
//! 100000` (its histogram gives its percentiles), `hil host-check --method sleep --rt-priority
//! 90` (the same clock_nanosleep cyclictest uses), then cyclictest again; then the same at the
//! default policy. Printed: each one's p50, p99, p99.9 and max; at p99 host-check over the
//! cyclictest before it, over the mean of the two around it, and the second cyclictest over the
//! first (the host's own noise floor); and in how many rounds each fell within 1.2× (issue 32:
//! 4 of 5 on each CPU). Then the plant's own method (`--method sleep-spin`) beside
//! it. Needs cyclictest (`make bench` installs rt-tests); the row says so when it is missing.
//!
//! Then the loop beside its host baseline: `hil run pendulum` for 10 s at 1 kHz and 10 kHz
//! (controller spinning, default policy), unpinned and with `--cpus 0,1` (pinned, memory locked).
//! 5 runs each. Printed: deadline misses; `host_late_expected`, the host's share from the run's
//! own timing, and `misses_by_compute`; misses over the host's share (issue 32: within 1.5× in 4
//! of 5); those the plant sent late; and the 1 s baselines' forecast with its 95 % interval.

use std::process::Command;

fn hil() -> std::path::PathBuf {
    let exe = std::env::current_exe().unwrap();
    let bin = exe.parent().and_then(|d| d.parent()).unwrap().join("hil");
    assert!(
        bin.is_file(),
        "{} missing: cargo build --profile fat --workspace --bins (make bench does)",
        bin.display()
    );
    bin
}

/// (p50, p99, p99.9, max) of `hil host-check` on `cpu`, µs, at SCHED_FIFO `policy`.
fn host_check(cpu: usize, method: &str, policy: Option<u8>) -> [f64; 4] {
    let priority = policy.map(|p| p.to_string());
    let fifo = priority.iter().flat_map(|p| ["--rt-priority", p.as_str()]);
    let out = Command::new(hil())
        .args([
            "host-check",
            "--period",
            "0.0001",
            "--duration",
            "10",
            "--json",
        ])
        .args([
            "--miss-budget",
            "1e12",
            "--method",
            method,
            "--cpus",
            &cpu.to_string(),
        ])
        .args(fifo)
        .output()
        .unwrap();
    let r: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let l = &r["cpus"][0]["latency_ns"];
    ["p50", "p99", "p999", "max"].map(|q| l[q].as_f64().unwrap() / 1e3)
}

/// (p50, p99, p99.9, max) of cyclictest on `cpu`, µs, from its 1 µs histogram, at SCHED_FIFO
/// `policy`.
fn cyclictest(cpu: usize, policy: Option<u8>) -> Option<[f64; 4]> {
    let priority = policy.map(|p| format!("-p{p}"));
    let out = Command::new("cyclictest")
        .args(priority)
        .args([
            "-m",
            "-t1",
            "-a",
            &cpu.to_string(),
            "-i100",
            "-D10",
            "-q",
            "-h",
            "100000",
        ])
        .output()
        .ok()?;
    let text = String::from_utf8_lossy(&out.stdout);
    let mut counts: Vec<(f64, u64)> = Vec::new();
    let mut max = 0.0;
    for line in text.lines() {
        if let Some(m) = line.strip_prefix("# Max Latencies:") {
            max = m.split_whitespace().next()?.parse().ok()?;
        }
        let mut parts = line.split_whitespace();
        let (Some(us), Some(n)) = (parts.next(), parts.next()) else {
            continue;
        };
        if let (Ok(us), Ok(n)) = (us.parse::<f64>(), n.parse::<u64>()) {
            counts.push((us, n));
        }
    }
    let total: u64 = counts.iter().map(|c| c.1).sum();
    if total == 0 {
        return None;
    }
    let at = |q: f64| {
        let mut seen = 0;
        for (us, n) in &counts {
            seen += n;
            if seen as f64 >= q * total as f64 {
                return *us;
            }
        }
        max
    };
    Some([at(0.5), at(0.99), at(0.999), max])
}

/// One 10 s pendulum run at `period_s` with `extra` flags: its report.
fn loop_run(period_s: f64, extra: &[&str], index: usize) -> serde_json::Value {
    let out = std::env::temp_dir().join(format!("hil-bench-host-{}-{index}", std::process::id()));
    let period = period_s.to_string();
    let result = Command::new(hil())
        .args(["run", "pendulum", "--period", &period, "--duration", "10"])
        .args(["--max-fraction", "1e6", "--json", "--overwrite", "--out"])
        .arg(&out)
        .args(extra)
        .output()
        .unwrap();
    let report = serde_json::from_slice(&result.stdout).unwrap_or_else(|e| {
        panic!("{e}: {}", String::from_utf8_lossy(&result.stderr));
    });
    let _ = std::fs::remove_dir_all(&out);
    report
}

/// The loop's misses against the host's share its own timing gives, and against what its host
/// baseline forecast: 5 runs per setup.
fn loop_beside_baseline() {
    println!("pendulum, 10 s, controller spinning, 5 runs each: misses against the host's share");
    println!(
        "  {:<18} {:>7} {:>6} {:>8} {:>7} {:>6} {:>22}",
        "run", "misses", "host's", "compute", "ratio", "sent", "forecast (95 %)"
    );
    let mut index = 0;
    for (rate, period_s) in [("1 kHz", 1e-3), ("10 kHz", 1e-4)] {
        for (name, extra) in [
            ("unpinned", &[][..]),
            ("--cpus 0,1", &["--cpus", "0,1"][..]),
        ] {
            let (mut within, mut inside) = (0, 0);
            for _ in 0..5 {
                index += 1;
                let r = loop_run(period_s, extra, index);
                let misses = r["deadline_misses"].as_u64().unwrap() as f64;
                let host = r["host_late_expected"].as_f64().unwrap();
                let f = &r["host_late_forecast"];
                let [expected, low, high] =
                    ["expected", "low", "high"].map(|k| f[k].as_f64().unwrap_or(f64::NAN));
                let ratio = misses.max(1.0) / host.max(1.0);
                within += usize::from((1.0 / 1.5..=1.5).contains(&ratio));
                inside += usize::from((low..=high).contains(&misses));
                println!(
                    "  {:<18} {:>7} {:>6} {:>8} {:>7.2} {:>6} {:>8.1} ({:.1} to {:.1})",
                    format!("{rate}, {name}"),
                    misses,
                    host,
                    r["misses_by_compute"],
                    ratio,
                    r["misses_published_late"],
                    expected,
                    low,
                    high
                );
            }
            println!(
                "  {rate}, {name}: misses within 1.5x of the host's share in {within} of 5; \
                 inside the baseline forecast's 95 % interval in {inside} of 5"
            );
        }
    }
}

/// In how many rounds each ratio fell within 1.2×, per CPU.
#[derive(Default, Clone, Copy)]
struct Within {
    first: usize,
    bracket: usize,
    itself: usize,
}

/// 5 rounds, each CPU in turn: cyclictest, `hil host-check --method sleep`, cyclictest again,
/// 10 s each at 100 µs, under SCHED_FIFO `policy` (None: the default policy); then the plant's
/// sleep-spin. The second cyclictest against the first is the host's own noise floor: how well
/// cyclictest agrees with itself ten seconds later.
fn host_check_beside_cyclictest(cpus: usize, policy: Option<u8>) {
    let name = policy.map_or("SCHED_OTHER".into(), |p| format!("SCHED_FIFO {p}"));
    println!("wake-up latency every 100 µs, 10 s per CPU, {name}, 5 rounds interleaved (µs)");
    let mut within = vec![Within::default(); cpus];
    for round in 1..=5 {
        for (cpu, within) in within.iter_mut().enumerate() {
            if !host_check_round(round, cpu, policy, within) {
                return;
            }
        }
    }
    for (cpu, w) in within.iter().enumerate() {
        println!(
            "  cpu {cpu}: p99 within 1.2x in 5 rounds ({name}): host-check / the cyclictest \
             before it {}, host-check / the mean of the two around it {}, cyclictest / itself \
             10 s later {}",
            w.first, w.bracket, w.itself
        );
        row(
            &format!("cpu {cpu}: hil host-check --method sleep-spin"),
            host_check(cpu, "sleep-spin", policy),
        );
    }
}

fn row(name: &str, f: [f64; 4]) {
    println!(
        "  {name:<48} p50 {:>6.1} p99 {:>6.1} p99.9 {:>7.1} max {:>7.1}",
        f[0], f[1], f[2], f[3]
    )
}

/// One round on one CPU: cyclictest, host-check, cyclictest; `false` if cyclictest is missing.
fn host_check_round(round: usize, cpu: usize, policy: Option<u8>, within: &mut Within) -> bool {
    let missing = || println!("  cpu {cpu}: cyclictest not measured (apt-get install rt-tests)");
    let Some(before) = cyclictest(cpu, policy) else {
        missing();
        return false;
    };
    row(&format!("{round}: cpu {cpu}, cyclictest -m -i100"), before);
    let ours = host_check(cpu, "sleep", policy);
    row(
        &format!("{round}: cpu {cpu}, hil host-check --method sleep"),
        ours,
    );
    let Some(after) = cyclictest(cpu, policy) else {
        missing();
        return false;
    };
    row(&format!("{round}: cpu {cpu}, cyclictest again"), after);
    let ratios = [
        ours[1] / before[1],
        2.0 * ours[1] / (before[1] + after[1]),
        after[1] / before[1],
    ];
    let close = ratios.map(|r| usize::from((1.0 / 1.2..=1.2).contains(&r)));
    within.first += close[0];
    within.bracket += close[1];
    within.itself += close[2];
    println!(
        "  {round}: cpu {cpu}, p99 ratios: host-check / cyclictest before {:.2}, / the mean of \
         both {:.2}; cyclictest after / before {:.2}",
        ratios[0], ratios[1], ratios[2]
    );
    true
}

fn main() {
    println!("machine: {}", hil_common::realtime::cpu_model());
    if std::env::args().any(|a| a == "--list") {
        return;
    }
    // `cargo bench --bench host -- --host-check-only` skips the loop runs.
    if !std::env::args().any(|a| a == "--host-check-only") {
        loop_beside_baseline();
    }
    // `-- --loops-only` skips the host-check rounds.
    if std::env::args().any(|a| a == "--loops-only") {
        return;
    }
    let cpus = std::thread::available_parallelism().map_or(1, |n| n.get());
    for policy in [Some(90), None] {
        host_check_beside_cyclictest(cpus, policy);
    }
}
