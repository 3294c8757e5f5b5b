//! Defending the loop (issue 14): `--cpus` pins both processes (the kernel's own affinity list
//! shows it while they run), memory is locked and prefaulted, SCHED_FIFO is taken, the report
//! says what was applied or refused, and every real-time run carries a host baseline that
//! `host_late_forecast` is computed from.

use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use hil_tests::{hil_bin, run_hil, scratch_dir};
use serde_json::Value;

/// A field of `/proc/PID/status` (e.g. `Cpus_allowed_list`), trimmed.
fn status_field(pid: i32, field: &str) -> Option<String> {
    let text = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
    let line = text.lines().find(|l| l.starts_with(&format!("{field}:")))?;
    Some(line.split_once(':')?.1.trim().to_owned())
}

/// Waits for the `process` of the run in `out` and reads `fields` of its status once it has
/// answered samples (a row in trajectory.csv past the header).
fn status_while_running(process: &str, out: &Path, fields: &[&str]) -> Vec<String> {
    let started = Instant::now();
    loop {
        assert!(
            started.elapsed() < Duration::from_secs(30),
            "no {process} running in {}",
            out.display()
        );
        let rows =
            std::fs::read_to_string(out.join("trajectory.csv")).map_or(0, |t| t.lines().count());
        if let Some(pid) = hil_tests::pid_of(process, out).filter(|_| rows > 10) {
            let read: Option<Vec<String>> = fields.iter().map(|f| status_field(pid, f)).collect();
            if let Some(values) = read {
                return values;
            }
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// The plant's recorder thread's `Cpus_allowed_list` while the run in `out` records.
fn recorder_cpus_while_running(out: &Path) -> String {
    let started = Instant::now();
    loop {
        assert!(started.elapsed() < Duration::from_secs(30), "no recorder");
        let rows =
            std::fs::read_to_string(out.join("trajectory.csv")).map_or(0, |t| t.lines().count());
        if let Some(pid) = hil_tests::pid_of("plant-sim", out).filter(|_| rows > 10) {
            let tasks = std::fs::read_dir(format!("/proc/{pid}/task"))
                .into_iter()
                .flatten();
            for task in tasks.flatten() {
                let comm = std::fs::read_to_string(task.path().join("comm")).unwrap_or_default();
                let tid = task
                    .file_name()
                    .to_string_lossy()
                    .parse::<i32>()
                    .unwrap_or(0);
                if comm.trim() == "recorder" {
                    if let Some(cpus) = status_field(tid, "Cpus_allowed_list") {
                        return cpus;
                    }
                }
            }
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// The host's online CPUs but `busy`, as a kernel CPU list; `fallback` when none is left.
fn others(busy: &[usize], fallback: &str) -> Vec<usize> {
    let rest: Vec<usize> = hil_common::realtime::online_cpus()
        .into_iter()
        .filter(|c| !busy.contains(c))
        .collect();
    match rest.is_empty() {
        true => hil_common::realtime::parse_cpu_list(fallback).unwrap(),
        false => rest,
    }
}

/// The kB of a status field such as `VmLck:   17000 kB`.
fn kib(value: &str) -> u64 {
    value.trim_end_matches("kB").trim().parse().unwrap()
}

/// What a process's realtime entry must say about its memory lock, whichever way this host
/// decides: locked and prefaulted where the lock is allowed, refused with the reason otherwise.
fn assert_memory(side: &Value, lock_allowed: bool) {
    if lock_allowed {
        assert_eq!(side["memory_locked"], true, "{side}");
        let prefaulted =
            hil_common::realtime::PREFAULT_STACK_BYTES + hil_common::realtime::PREFAULT_HEAP_BYTES;
        assert_eq!(side["prefaulted_bytes"], prefaulted as u64);
    } else {
        assert_eq!(side["memory_locked"], false, "{side}");
        assert!(
            side["refused"].to_string().contains("RLIMIT_MEMLOCK"),
            "{side}"
        );
    }
}

#[test]
#[allow(
    clippy::too_many_lines,
    reason = "an end-to-end scenario read top to bottom: each step's assertion beside the step"
)]
fn cpus_pin_both_processes_lock_their_memory_and_the_run_carries_its_host_baseline() {
    let dir = scratch_dir("realtime-pinned");
    let out = dir.join("run");
    let o = out.to_str().unwrap();
    let child = Command::new(hil_bin())
        .args(["run", "pendulum", "--cpus", "1,0"])
        .args([
            "--rt-priority",
            "10",
            "--wake",
            "event",
            "--max-fraction",
            "1e6",
        ])
        .args(["--json", "--out", o])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let fields = ["Cpus_allowed_list", "VmLck"];
    let recorder = recorder_cpus_while_running(&out);
    let plant = status_while_running("plant-sim", &out, &fields);
    let controller = status_while_running("controller", &out, &fields);
    let output = child.wait_with_output().unwrap();
    let r: Value = serde_json::from_slice(&output.stdout)
        .unwrap_or_else(|e| panic!("{e}: {}", String::from_utf8_lossy(&output.stderr)));
    assert_eq!(r["plant_exit"], "completed", "{r}");
    // The kernel's own view while the loop ran. The recorder keeps off both loops' CPUs when
    // the host has others, and stays on the plant's when not (a 2-CPU host).
    assert_eq!(plant[0], "1");
    assert_eq!(controller[0], "0");
    let recorder = hil_common::realtime::parse_cpu_list(&recorder).unwrap();
    assert_eq!(recorder, others(&[1, 0], "1"));
    let lock_allowed = hil_common::realtime::has_ipc_lock()
        || hil_common::realtime::memlock_limit() == Some(libc::RLIM_INFINITY);
    if lock_allowed {
        let heap_kib = (hil_common::realtime::PREFAULT_HEAP_BYTES / 1024) as u64;
        assert!(kib(&plant[1]) >= heap_kib, "plant VmLck {}", plant[1]);
        assert!(
            kib(&controller[1]) >= heap_kib,
            "controller VmLck {}",
            controller[1]
        );
    }
    // What the report says each process got.
    let rt = &r["realtime"];
    for (side, cpu) in [("plant", 1), ("controller", 0)] {
        let s = &rt[side];
        assert_eq!(s["cpu"], cpu, "{side}: {s}");
        assert_eq!(s["rt_priority"], 10, "{side}: {s}");
        assert_memory(s, lock_allowed);
    }
    // The host baseline: 1 s of the plant's wake-ups on its CPU and priority, before the run.
    let b = &r["host_baseline"];
    assert_eq!(b["wakeups"], 1000, "{b}");
    assert_eq!(b["cpu"], 1);
    assert_eq!(b["rt_priority"], 10);
    assert_eq!(b["deadline_s"].as_f64().unwrap(), 950e-6);
    // The controller's CPU at the same instants: a period late on either counts once.
    let c = &b["controller"];
    assert_eq!(c["cpu"], 0, "{b}");
    let (plant_late, controller_late) = (b["late"].as_u64().unwrap(), c["late"].as_u64().unwrap());
    let late = b["late_either"].as_u64().unwrap();
    assert!(
        late >= plant_late.max(controller_late) && late <= plant_late + controller_late,
        "{b}"
    );
    let fraction = b["late_fraction"].as_f64().unwrap();
    assert_eq!(fraction, late as f64 / 1000.0);
    // The same measurement just after the processes ended; the expectation pools both over
    // their periods.
    let a = &r["host_baseline_after"];
    assert_eq!(a["wakeups"], 1000, "{a}");
    assert_eq!(
        (a["cpu"].clone(), a["controller"]["cpu"].clone()),
        (1.into(), 0.into())
    );
    let late_after = a["late_either"].as_u64().unwrap();
    let samples = r["samples"].as_u64().unwrap();
    let f = &r["host_late_forecast"];
    assert_eq!(
        (f["late"].clone(), f["periods"].clone()),
        ((late + late_after).into(), 2000.into())
    );
    let expected = f["expected"].as_f64().unwrap();
    let pooled = (late + late_after) as f64 / 2000.0 * samples as f64;
    assert!(
        (expected - pooled).abs() < 1e-9 * samples as f64,
        "{expected} {pooled}"
    );
    // The exact 95 % interval of the pooled count, scaled: it holds the expectation.
    let (low, high) = (f["low"].as_f64().unwrap(), f["high"].as_f64().unwrap());
    assert!(
        low <= expected && expected < high && high >= 3.688 * samples as f64 / 2000.0,
        "{f}"
    );
    // The host's share is every miss the controller's own compute did not make. The built-in
    // controller computes in microseconds: only a stall inside its step makes one its own.
    let misses = r["deadline_misses"].as_u64().unwrap();
    let by_compute = r["misses_by_compute"].as_u64().unwrap();
    assert!(by_compute <= 1 + misses / 10, "{r}");
    assert_eq!(
        r["host_late_expected"].as_f64().unwrap(),
        (misses - by_compute) as f64
    );
    let p50 = b["latency_ns"]["p50"].as_u64().unwrap();
    assert!(p50 > 0 && p50 <= b["latency_ns"]["max"].as_u64().unwrap());
    // The file the figures come from is the run's own.
    let file: Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("host_baseline.json")).unwrap())
            .unwrap();
    assert_eq!(&file, b);
    assert!(r["files"].to_string().contains("host_baseline.json"));
    let after_path = out.join("host_baseline_after.json");
    let after_file: Value =
        serde_json::from_str(&std::fs::read_to_string(&after_path).unwrap()).unwrap();
    assert_eq!(&after_file, a);
    assert!(r["files"].to_string().contains("host_baseline_after.json"));
    // `hil check` re-derives the expectation from the baseline and finds the report consistent:
    // its verdict is the run's (a stall on a loaded host may fail the outcome, never the check).
    // The check applies the limits it is given (the run's here), never the report's own.
    let limit = r["limits"]["max_fraction"].to_string();
    let check = run_hil(&["check", o, "--max-fraction", &limit]);
    let verdict = if r["pass"] == true { 0 } else { 1 };
    assert_eq!(
        check.status.code(),
        Some(verdict),
        "{}",
        String::from_utf8_lossy(&check.stderr)
    );
    // A baseline edited after the run, or gone, is not the run's.
    let mut forged_after = after_file.clone();
    forged_after["wakeups"] = 999.into();
    std::fs::write(&after_path, forged_after.to_string()).unwrap();
    let check = run_hil(&["check", o]);
    assert_eq!(check.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&check.stderr).contains("host_baseline_after.json"));
    std::fs::write(&after_path, after_file.to_string()).unwrap();
    let mut forged = file.clone();
    forged["late"] = (late + 1).into();
    let path = out.join("host_baseline.json");
    std::fs::write(&path, forged.to_string()).unwrap();
    let check = run_hil(&["check", o]);
    assert_eq!(check.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&check.stderr).contains("host_baseline"));
    std::fs::remove_file(&path).unwrap();
    let check = run_hil(&["check", o]);
    assert_eq!(check.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&check.stderr).contains("is missing"));
}

/// Both loops on CPU 0: the recorder moves to the host's other CPUs, away from them.
#[test]
fn the_recorder_keeps_off_the_loops_cpus_when_the_host_has_others() {
    let dir = scratch_dir("realtime-recorder");
    let out = dir.join("run");
    let child = Command::new(hil_bin())
        .args(["run", "pendulum", "--cpus", "0,0", "--duration", "3"])
        // No warm-up: both loops spin on one CPU, and on a loaded host their streak of 100
        // answers in time never came (3,013 of 9,744 in time); the test is the recorder's CPU.
        .args(["--warmup-periods", "0"])
        .args([
            "--max-fraction",
            "1e6",
            "--json",
            "--out",
            out.to_str().unwrap(),
        ])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let recorder = recorder_cpus_while_running(&out);
    let plant = status_while_running("plant-sim", &out, &["Cpus_allowed_list"]);
    let output = child.wait_with_output().unwrap();
    let r: Value = serde_json::from_slice(&output.stdout)
        .unwrap_or_else(|e| panic!("{e}: {}", String::from_utf8_lossy(&output.stderr)));
    assert_eq!(r["plant_exit"], "completed", "{r}");
    assert_eq!(plant[0], "0");
    let recorder = hil_common::realtime::parse_cpu_list(&recorder).unwrap();
    assert_eq!(recorder, others(&[0], "0"));
    // Every row still reached the file.
    assert_eq!(r["rows_dropped"], 0);
}

#[test]
fn a_foreign_controller_is_pinned_before_its_command_starts_and_the_report_prints_it_all() {
    let dir = scratch_dir("realtime-foreign");
    let out = dir.join("run");
    // The user's command shows the affinity it was started with, then runs the Python client.
    let python = hil_tests::python_pole_placement(-20.0, "");
    let cmd = format!("grep Cpus_allowed_list /proc/self/status; exec {python}");
    // As the project's real-time tests run (event wake-ups, SCHED_FIFO, once more if the host
    // sent samples late): a loaded host starved the client otherwise.
    let result = hil_tests::run_real_time(&[
        "run",
        "pendulum",
        "--duration",
        "4",
        "--cpus",
        "0,1",
        "--controller-cmd",
        &cmd,
        "--allowed-delay",
        "0.02",
        "--out",
        out.to_str().unwrap(),
    ]);
    let stdout = String::from_utf8_lossy(&result.stdout);
    let log = std::fs::read_to_string(out.join("controller.log")).unwrap();
    assert!(log.contains("Cpus_allowed_list:\t1"), "{log}");
    assert!(stdout.contains("controller process: CPU 1"), "{stdout}");
    assert!(
        stdout.contains("plant process: CPU 0, SCHED_FIFO 10"),
        "{stdout}"
    );
    assert!(
        stdout.contains("host baseline (1 s before the run): plant (CPU 0)")
            && stdout.contains("controller (CPU 1)"),
        "{stdout}"
    );
    assert!(
        stdout.contains("misses from the host alone (95 % "),
        "{stdout}"
    );
    let r: Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("report.json")).unwrap()).unwrap();
    assert_eq!(r["realtime"]["controller"]["cpu"], 1);
    assert_eq!(r["plant_exit"], "completed", "{r}");
}

#[test]
fn a_lockstep_run_takes_no_baseline_and_bad_host_options_exit_2() {
    let dir = scratch_dir("realtime-lockstep");
    let out = dir.join("run");
    let r = hil_tests::ok_json(&hil_tests::run_json(
        Path::new("pendulum"),
        "--lockstep",
        &out,
    ));
    assert_eq!(r["host_baseline"], Value::Null);
    assert_eq!(r["host_baseline_after"], Value::Null);
    assert_eq!(r["host_late_expected"], Value::Null);
    assert_eq!(r["host_late_forecast"], Value::Null);
    assert_eq!(r["realtime"]["plant"]["cpu"], Value::Null);
    assert_eq!(r["realtime"]["plant"]["memory_locked"], false);
    assert!(!out.join("host_baseline.json").exists());
    assert!(!out.join("host_baseline_after.json").exists());
    let online = std::thread::available_parallelism().unwrap().get();
    let absent = online.to_string();
    let cases: [(&[&str], &str); 5] = [
        (&["--cpus", &format!("0,{absent}")], "is not online"),
        (&["--cpus", "0"], "two CPU numbers"),
        (&["--cpus", "0,1,1"], "two CPU numbers"),
        (&["--host-baseline", "61"], "--host-baseline"),
        (&["--host-baseline", "NaN"], "--host-baseline"),
    ];
    for (flags, says) in cases {
        let mut args = vec!["run", "pendulum", "--duration", "1"];
        args.extend_from_slice(flags);
        let o = dir.join("bad");
        args.extend(["--out", o.to_str().unwrap()]);
        let result = run_hil(&args);
        let stderr = String::from_utf8_lossy(&result.stderr);
        assert_eq!(result.status.code(), Some(2), "{flags:?}: {stderr}");
        assert!(stderr.contains(says), "{flags:?}: {stderr}");
    }
}
