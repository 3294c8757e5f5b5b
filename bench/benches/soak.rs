//! Soak: one long real-time pendulum run (`hil run pendulum --wake event`, 1 h by default), and
//! the resident memory of the plant and controller processes read from /proc during it.
//!
//! Method: start the run, find its `plant-sim` and `controller` children, read VmRSS every 10 s.
//! The baseline is each process's RSS at 1 min, read in the same run; the figure is its RSS at
//! the end (the last reading before the plant's final sample) as a ratio to that. A recorder that
//! held rows in memory would grow by ~100 MB per hour at 1 kHz; streamed, the ratio is ~1.
//!
//! `make soak` runs it. `SOAK_S` sets the run length (seconds, ≥ 120), `HIL_BIN` the `hil`
//! binary (default target/fat/hil).

use std::path::PathBuf;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

fn rss_kib(pid: u32) -> Option<u64> {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
    status
        .lines()
        .find(|l| l.starts_with("VmRSS:"))?
        .split_whitespace()
        .nth(1)?
        .parse()
        .ok()
}

fn child_named(parent: u32, name: &str) -> Option<u32> {
    std::fs::read_dir("/proc").ok()?.flatten().find_map(|e| {
        let pid: u32 = e.file_name().to_string_lossy().parse().ok()?;
        let stat = std::fs::read_to_string(e.path().join("stat")).ok()?;
        let close = stat.rfind(')')?;
        let comm = &stat[stat.find('(')? + 1..close];
        let ppid: u32 = stat[close + 2..].split_whitespace().nth(1)?.parse().ok()?;
        (ppid == parent && comm == name).then_some(pid)
    })
}

#[allow(
    clippy::too_many_lines,
    reason = "the soak run and its printed figures, read top to bottom"
)]
fn main() {
    println!("machine: {}", hil_common::realtime::cpu_model());
    if std::env::args().any(|a| a == "--list") {
        return;
    }
    let seconds: u64 = std::env::var("SOAK_S")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(3600)
        .max(120);
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..");
    let hil = std::env::var_os("HIL_BIN")
        .map(PathBuf::from)
        .unwrap_or_else(|| root.join("target/fat/hil"));
    let out = std::env::temp_dir().join(format!("hil-soak-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    let mut run = Command::new(&hil)
        .args([
            "run",
            "pendulum",
            "--wake",
            "event",
            "--max-fraction",
            "1e6",
        ])
        .args(["--duration", &seconds.to_string(), "--out"])
        .arg(&out)
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .spawn()
        .unwrap_or_else(|e| panic!("start {}: {e}", hil.display()));
    let start = Instant::now();
    let pids = loop {
        let found = (
            child_named(run.id(), "plant-sim"),
            child_named(run.id(), "controller"),
        );
        if let (Some(p), Some(c)) = found {
            break (p, c);
        }
        assert!(start.elapsed() < Duration::from_secs(60), "no children");
        std::thread::sleep(Duration::from_millis(20));
    };
    let started = Instant::now();
    let mut at_1min = None;
    let mut last = (0, 0);
    println!(
        "soak: {seconds} s real-time pendulum run, plant pid {}, controller pid {}",
        pids.0, pids.1
    );
    println!(
        "{:>8} {:>14} {:>16}",
        "t (s)", "plant RSS KiB", "controller RSS KiB"
    );
    loop {
        std::thread::sleep(Duration::from_secs(10));
        let (Some(p), Some(c)) = (rss_kib(pids.0), rss_kib(pids.1)) else {
            break;
        };
        let t = started.elapsed().as_secs();
        if t + 15 >= seconds {
            // The plant is about to end and finish its files; keep the last steady reading.
            break;
        }
        last = (p, c);
        if at_1min.is_none() && t >= 60 {
            at_1min = Some((p, c));
        }
        if t % 300 < 10 {
            println!("{t:>8} {p:>14} {c:>16}");
        }
    }
    let status = run.wait().expect("hil run");
    let base = at_1min.expect("the run lasted at least a minute");
    println!("{:>8} {:>14} {:>16}", "end", last.0, last.1);
    println!(
        "plant RSS at the end / at 1 min: {:.4} ({} / {} KiB); controller: {:.4} ({} / {} KiB)",
        last.0 as f64 / base.0 as f64,
        last.0,
        base.0,
        last.1 as f64 / base.1 as f64,
        last.1,
        base.1
    );
    let report = std::fs::read_to_string(out.join("report.json")).unwrap_or_default();
    let rows = std::fs::read_to_string(out.join("plant.json"))
        .ok()
        .and_then(|t| serde_json::from_str::<serde_json::Value>(&t).ok())
        .map(|v| (v["rows_written"].clone(), v["rows_dropped"].clone()));
    println!(
        "hil run exit {:?}; rows written/dropped {rows:?}; report {} bytes",
        status.code(),
        report.len()
    );
    let _ = std::fs::remove_dir_all(&out);
}
