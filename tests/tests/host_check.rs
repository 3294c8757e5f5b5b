//! `hil host-check` (issue 14): wake-up latency per CPU, the verdict re-derived from its own
//! figures, the host's setup, and its input checks.

use hil_tests::run_hil;

#[test]
fn host_check_measures_every_cpu_and_its_verdict_follows_from_its_figures() {
    let result = run_hil(&[
        "host-check",
        "--period",
        "0.001",
        "--duration",
        "0.5",
        "--miss-budget",
        "1e12",
        "--json",
    ]);
    let r = hil_tests::json_exiting(&result, 0);
    let cpus = r["cpus"].as_array().unwrap();
    let online = std::thread::available_parallelism().unwrap().get();
    assert_eq!(cpus.len(), online);
    let (mut late, mut wakeups) = (0, 0);
    for c in cpus {
        assert_eq!(c["wakeups"], 500, "{c}");
        assert_eq!(c["pinned"], true);
        let p50 = c["latency_ns"]["p50"].as_u64().unwrap();
        let max = c["latency_ns"]["max"].as_u64().unwrap();
        assert!(p50 <= max);
        late += c["late"].as_u64().unwrap();
        wakeups += c["wakeups"].as_u64().unwrap();
    }
    // The verdict from the figures: late wake-ups over all, scaled to an hour of 1 ms periods.
    let fraction = late as f64 / wakeups as f64;
    assert_eq!(r["late_fraction"].as_f64().unwrap(), fraction);
    let per_hour = r["late_periods_per_hour"].as_f64().unwrap();
    assert!((per_hour - fraction * 3.6e6).abs() <= 1e-9 * per_hour.max(1.0));
    assert_eq!(r["servable"], true);
    assert_eq!(r["deadline_s"].as_f64().unwrap(), 950e-6);
    let host = &r["host"];
    assert!(host["clock_source"].as_str().is_some_and(|s| !s.is_empty()));
    assert_eq!(host["governors"].as_array().unwrap().len(), online);
    let runtime = std::fs::read_to_string("/proc/sys/kernel/sched_rt_runtime_us").unwrap();
    assert_eq!(
        host["rt_runtime_us"].as_i64().unwrap(),
        runtime.trim().parse::<i64>().unwrap()
    );
}

#[test]
fn a_budget_of_zero_fails_a_host_that_made_any_period_late_and_bad_input_exits_2() {
    let result = run_hil(&[
        "host-check",
        "--period",
        "0.0001",
        "--duration",
        "0.2",
        "--miss-budget",
        "0",
        "--json",
    ]);
    let r: serde_json::Value = serde_json::from_slice(&result.stdout).unwrap();
    let late: u64 = r["cpus"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| c["late"].as_u64().unwrap())
        .sum();
    let expected = if late == 0 { 0 } else { 1 };
    assert_eq!(result.status.code(), Some(expected), "{late} late: {r}");
    for bad in [
        &["host-check", "--period", "2"][..],
        &["host-check", "--duration", "0"],
        &["host-check", "--cpus", "99"],
        &["host-check", "--miss-budget=-1"],
    ] {
        let out = run_hil(bad);
        assert_eq!(out.status.code(), Some(2), "{bad:?}");
        assert!(
            String::from_utf8_lossy(&out.stderr).contains("error: --"),
            "{bad:?}"
        );
    }
    // A huge value is quoted as the user would write it, not as 300 digits.
    let out = run_hil(&["host-check", "--period", "1e300"]);
    assert_eq!(out.status.code(), Some(2));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.trim_end().ends_with("got 1e300"), "{stderr}");
}

#[test]
fn ctrl_c_stops_an_hour_long_check_at_once_with_the_figures_so_far() {
    let child = std::process::Command::new(hil_tests::hil_bin())
        .args(["host-check", "--duration", "3600", "--cpus", "0", "--json"])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(std::time::Duration::from_millis(500));
    let started = std::time::Instant::now();
    // SAFETY: kill(2) on the child's pid.
    unsafe { libc::kill(child.id() as i32, libc::SIGINT) };
    let output = child.wait_with_output().unwrap();
    assert!(started.elapsed() < std::time::Duration::from_secs(5));
    assert_eq!(output.status.code(), Some(130));
    let r: serde_json::Value = serde_json::from_slice(&output.stdout).unwrap();
    let measured = r["cpus"][0]["wakeups"].as_u64().unwrap();
    assert!(measured > 0 && measured < 3_600_000, "{measured} wake-ups");
    assert_eq!(r["cpus"][0]["latency_ns"]["count"].as_u64(), Some(measured));
}

/// The policy a thread of `pid` runs under, from `/proc/PID/task/*/sched` (`policy : N`).
fn fifo_threads(pid: u32) -> usize {
    let tasks = std::fs::read_dir(format!("/proc/{pid}/task"))
        .into_iter()
        .flatten();
    tasks
        .flatten()
        .filter_map(|t| std::fs::read_to_string(t.path().join("sched")).ok())
        .filter(|s| {
            s.lines()
                .any(|l| l.split_whitespace().collect::<Vec<_>>() == ["policy", ":", "1"])
        })
        .count()
}

#[test]
fn rt_priority_measures_under_sched_fifo_and_says_so_per_cpu() {
    let child = std::process::Command::new(hil_tests::hil_bin())
        .args([
            "host-check",
            "--duration",
            "1",
            "--cpus",
            "0",
            "--rt-priority",
            "20",
        ])
        .args(["--miss-budget", "1e12", "--json"])
        .stdout(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    // While it measures, its measuring thread is SCHED_FIFO (policy 1) when the host allows it.
    std::thread::sleep(std::time::Duration::from_millis(400));
    let fifo_seen = fifo_threads(child.id());
    let output = child.wait_with_output().unwrap();
    let r: serde_json::Value = serde_json::from_slice(&output.stdout).unwrap();
    assert_eq!(r["rt_priority"], 20, "{r}");
    let applied = &r["cpus"][0]["rt_priority"];
    // SAFETY: geteuid has no preconditions.
    if unsafe { libc::geteuid() } == 0 {
        assert_eq!(applied, 20, "{r}");
        assert_eq!(fifo_seen, 1, "one measuring thread under SCHED_FIFO");
    } else {
        assert!(applied == 20 || applied.is_null(), "{r}");
    }
    for bad in ["0", "100"] {
        let out = run_hil(&["host-check", "--rt-priority", bad]);
        assert_eq!(out.status.code(), Some(2), "{bad}");
    }
}
