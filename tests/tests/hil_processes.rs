//! Two-process HIL runs with real plant-sim and controller processes over iceoryx2.

use std::os::unix::process::CommandExt;
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use hil_common::link::{self, Command as LinkCommand, Services, FLAG_END};
use hil_tests::{bin, hil_bin, ok_json, run_hil, run_real_time, scratch_dir};
use serde_json::Value;

fn read_json(path: &Path) -> Value {
    serde_json::from_str(
        &std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display())),
    )
    .unwrap()
}

fn csv_rows(path: &Path) -> Vec<Vec<f64>> {
    hil_tests::hil_rows(path)
}

fn kill(pid: u32, signal: i32) {
    // SAFETY: kill(2) on a child we spawned.
    unsafe {
        libc::kill(pid as libc::pid_t, signal);
    }
}

fn controller_config(dir: &Path) -> std::path::PathBuf {
    let resolved = hil::ResolvedScenario::load("pendulum").unwrap();
    let path = dir.join("controller-config.json");
    std::fs::write(&path, serde_json::to_string(&resolved.config).unwrap()).unwrap();
    path
}

/// Starts a real-time pendulum controller and plant by hand, joined by a fresh run id; both
/// stderr streams piped.
fn spawn_real_time_pair(out: &Path, duration_s: &str) -> (Child, Child) {
    let run_id = link::new_run_id();
    let config = controller_config(out);
    let controller = Command::new(bin("controller"))
        .arg("--config")
        .arg(&config)
        .args(["--run-id", &run_id])
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let plant = Command::new(bin("plant-sim"))
        .args([
            "pendulum",
            "--run-id",
            &run_id,
            "--duration",
            duration_s,
            // These tests time their faults from the plant's start, with both loops spinning at
            // the default policy: a warm-up (tested in every_sample.rs) that a loaded host keeps
            // from closing would move or prevent them.
            "--warmup-periods",
            "0",
            "--out",
        ])
        .arg(out)
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    (controller, plant)
}

fn assert_parts_add_up(report: &Value) {
    let mean = |k: &str| report["latency_ns"][k]["mean"].as_f64().unwrap();
    let (total, compute, transport) = (mean("total"), mean("compute"), mean("transport"));
    // Histogram buckets keep 3 significant digits: the means agree to about 0.1%.
    assert!(
        (total - compute - transport).abs() <= 2e-3 * total + 2.0,
        "total {total} vs compute {compute} + transport {transport}"
    );
    for k in ["total", "compute", "transport"] {
        let l = &report["latency_ns"][k];
        assert!(
            l["p50"].as_u64().unwrap() <= l["p99"].as_u64().unwrap()
                && l["p99"].as_u64().unwrap() <= l["p999"].as_u64().unwrap()
        );
        assert!(l["p999"].as_u64().unwrap() <= l["max"].as_u64().unwrap());
    }
    assert!(
        report["latency_ns"]["compute"]["p50"].as_u64().unwrap()
            <= report["latency_ns"]["total"]["p50"].as_u64().unwrap()
    );
}

#[test]
fn lockstep_run_stabilizes_and_every_sample_is_answered() {
    let out = scratch_dir("lockstep");
    let result = run_hil(&[
        "run",
        "pendulum",
        "--lockstep",
        "--json",
        "--out",
        out.to_str().unwrap(),
    ]);
    let r = ok_json(&result);
    assert_eq!(r["samples"], 10_001);
    assert_eq!(r["answered"], r["samples"]);
    assert_eq!(r["deadline_misses"], 0);
    assert_eq!(r["outcome"]["stabilized"], true);
    assert_eq!(r["pass"], true);
    assert_parts_add_up(&r);
    // The budget is the foundation's: analytic margin and simulated maximum.
    let b = &r["budget"];
    assert!((b["analytic_delay_margin_s"].as_f64().unwrap() / 0.022968 - 1.0).abs() < 1e-4);
    assert!((0.022..0.023).contains(&b["simulated_max_delay_s"].as_f64().unwrap()));
    let allowed = b["allowed_delay_s"].as_f64().unwrap();
    let consumed = r["consumed_delay_s"].as_f64().unwrap();
    // Lock-step counts the controller's compute p99.9 and the link's median (docs/concepts.md);
    // the wall answers' p99.9 stays beside it.
    let l = &r["latency_ns"];
    let ns = |k: &str, p: &str| l[k][p].as_f64().unwrap() * 1e-9;
    let expected = 0.0005 + ns("compute", "p999") + ns("transport", "p50");
    assert_eq!(
        r["answer_latency_p999_s"].as_f64().unwrap(),
        ns("total", "p999")
    );
    assert!(
        (consumed - expected).abs() < 1e-12
            && (r["sampling_delay_s"].as_f64().unwrap() - 0.0005).abs() < 1e-15
    );
    assert!((r["consumed_fraction"].as_f64().unwrap() - consumed / allowed).abs() < 1e-12);
    // The plant's recordings match the report, and every output is there.
    let rows = csv_rows(&out.join("trajectory.csv"));
    assert_eq!(rows.len(), 10_001);
    for f in [
        "report.json",
        "latency_total.hgrm",
        "latency_compute.hgrm",
        "latency_transport.hgrm",
        "latency_jitter.hgrm",
        "trajectory.svg",
        "trajectory.png",
        "latency.svg",
        "latency.png",
        "budget.svg",
        "budget.png",
    ] {
        assert!(out.join(f).is_file(), "{f} missing");
    }
    let hgrm = std::fs::read_to_string(out.join("latency_total.hgrm")).unwrap();
    assert!(hgrm.contains("Percentile") && hgrm.contains("#[Max"));
    // The budget picture is drawn from the report's own figures.
    let svg = std::fs::read_to_string(out.join("budget.svg")).unwrap();
    assert!(
        svg.contains(&format!("allowed {allowed:.6} s")),
        "allowed line"
    );
    let fraction = 100.0 * r["consumed_fraction"].as_f64().unwrap();
    assert!(
        svg.contains(&format!("{fraction:.2}% of the allowed")),
        "title"
    );
}

#[test]
fn real_time_run_stabilizes_with_every_sample_accounted_for() {
    let out = scratch_dir("realtime");
    let result = run_real_time(&[
        "run",
        "pendulum",
        "--duration",
        "6",
        "--json",
        "--out",
        out.to_str().unwrap(),
    ]);
    let r = ok_json(&result);
    assert_eq!(r["mode"], "real-time");
    assert_eq!(r["samples"], 6001);
    assert_eq!(r["outcome"]["stabilized"], true);
    let (samples, answered, misses) = (
        r["samples"].as_u64().unwrap(),
        r["answered"].as_u64().unwrap(),
        r["deadline_misses"].as_u64().unwrap(),
    );
    assert_eq!(
        answered + misses,
        samples,
        "every sample is answered or counted as missed"
    );
    assert!(r["misses_published_late"].as_u64().unwrap() <= misses);
    assert_eq!(
        r["latency_ns"]["jitter"]["count"].as_u64().unwrap(),
        samples
    );
    assert_parts_add_up(&r);
    // Wall time matches the schedule: the plant paced 6 s.
    let plant = read_json(&out.join("plant.json"));
    let wall = plant["wall_time_s"].as_f64().unwrap();
    assert!((5.9..7.0).contains(&wall), "wall time {wall}");
}

#[test]
fn event_wake_mode_runs() {
    let out = scratch_dir("event");
    let result = run_real_time(&[
        "run",
        "pendulum",
        "--duration",
        "2",
        "--wake",
        "event",
        "--json",
        "--out",
        out.to_str().unwrap(),
    ]);
    let r: Value = serde_json::from_slice(&result.stdout).unwrap();
    assert_eq!(r["wake"], "event");
    assert_eq!(r["plant_exit"], "completed");
    assert!(r["answered"].as_u64().unwrap() > 1000, "{r}");
}

#[test]
fn check_gates_a_real_report() {
    let out = scratch_dir("check");
    let result = run_hil(&[
        "run",
        "pendulum",
        "--lockstep",
        "--duration",
        "8",
        "--out",
        out.to_str().unwrap(),
    ]);
    hil_tests::assert_exit(&result, 0);
    let report = out.join("report.json");
    let tight = run_hil(&["check", report.to_str().unwrap(), "--max-fraction", "0.001"]);
    assert_eq!(tight.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&tight.stdout).contains("above --max-fraction 0.001"));
    let sane = run_hil(&[
        "check",
        report.to_str().unwrap(),
        "--max-fraction",
        "0.5",
        "--max-misses",
        "0",
    ]);
    assert_eq!(
        sane.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&sane.stdout)
    );
    // A run's folder stands for its report; --full reprints the whole stored report first.
    let full = run_hil(&["check", out.to_str().unwrap(), "--full"]);
    assert_eq!(full.status.code(), Some(0));
    let text = String::from_utf8_lossy(&full.stdout);
    for part in [
        "latency (µs)",
        "delay budget",
        "consumed",
        "outcome: stabilized",
    ] {
        assert!(text.contains(part), "{part} missing from:\n{text}");
    }
    // The gate on hil run itself.
    let gated = run_hil(&[
        "run",
        "pendulum",
        "--lockstep",
        "--duration",
        "8",
        "--max-fraction",
        "0.001",
        "--out",
        out.join("gated").to_str().unwrap(),
    ]);
    assert_eq!(gated.status.code(), Some(1));
    let junk = out.join("junk.json");
    std::fs::write(&junk, "{\"samples\": 3}").unwrap();
    assert_eq!(
        run_hil(&["check", junk.to_str().unwrap()]).status.code(),
        Some(2)
    );
    assert_eq!(
        run_hil(&["check", "/nonexistent/report.json"])
            .status
            .code(),
        Some(2)
    );
}

#[test]
fn a_stalled_plant_process_has_its_misses_put_down_to_the_host() {
    let out = scratch_dir("stalled-plant");
    let (mut controller, mut plant) = spawn_real_time_pair(&out, "3");
    std::thread::sleep(Duration::from_millis(1200));
    // What a preempting host does to the plant, only longer: 40 periods without the CPU.
    kill(plant.id(), libc::SIGSTOP);
    std::thread::sleep(Duration::from_millis(40));
    kill(plant.id(), libc::SIGCONT);
    let status = plant.wait().unwrap();
    let _ = controller.wait();
    assert_eq!(status.code(), Some(0), "plant exit code");
    let report = read_json(&out.join("plant.json"));
    let (misses, host) = (
        report["deadline_misses"].as_u64().unwrap(),
        report["misses_published_late"].as_u64().unwrap(),
    );
    // The samples overdue after the stall go out back to back, each past its own deadline.
    assert!(
        (30..=misses).contains(&host),
        "{host} of {misses} misses put down to the host after a 40 ms stall"
    );
    assert_eq!(report["exit"], "completed");
}

#[test]
fn killed_controller_is_detected_and_the_plant_flushes() {
    let out = scratch_dir("kill-controller");
    let (mut controller, mut plant) = spawn_real_time_pair(&out, "30");
    std::thread::sleep(Duration::from_millis(1500));
    kill(controller.id(), libc::SIGKILL);
    let killed = Instant::now();
    let _ = controller.wait();
    let status = plant.wait().unwrap();
    let elapsed = killed.elapsed();
    assert_eq!(status.code(), Some(4), "plant exit code");
    // iceoryx2's dead-node detection, before the 1 s silence limit would call it unresponsive
    // (2 periods + ~20 ms on a quiet host; 150-650 ms seen with two test suites beside it).
    assert!(
        elapsed < Duration::from_secs(1),
        "plant took {elapsed:?} to give up (the silence limit is 1 s)"
    );
    let report = read_json(&out.join("plant.json"));
    assert_eq!(report["exit"], "controller-lost");
    let lost_at = report["lost_at_s"].as_f64().unwrap();
    assert!((1.0..3.0).contains(&lost_at), "lost at {lost_at}");
    let rows = csv_rows(&out.join("trajectory.csv"));
    assert_eq!(rows.len() as u64, report["samples"].as_u64().unwrap());
    for (k, row) in rows.iter().enumerate() {
        assert!(
            (row[0] - k as f64 * 1e-3).abs() < 1e-9,
            "row {k} at t = {}",
            row[0]
        );
    }
    assert!((rows.last().unwrap()[0] - lost_at).abs() < 1e-9);
    // The next run needs no manual clean-up.
    let next = run_hil(&[
        "run",
        "pendulum",
        "--lockstep",
        "--duration",
        "8",
        "--out",
        out.join("next").to_str().unwrap(),
    ]);
    hil_tests::assert_exit(&next, 0);
}

#[test]
fn dead_plant_makes_the_controller_exit_cleanly() {
    let out = scratch_dir("kill-plant");
    let (controller, mut plant) = spawn_real_time_pair(&out, "30");
    std::thread::sleep(Duration::from_millis(1000));
    kill(plant.id(), libc::SIGKILL);
    let killed = Instant::now();
    let _ = plant.wait();
    let result = controller.wait_with_output().unwrap();
    assert!(
        killed.elapsed() < Duration::from_secs(2),
        "controller took {:?}",
        killed.elapsed()
    );
    assert_eq!(result.status.code(), Some(4));
    let stderr = String::from_utf8_lossy(&result.stderr);
    assert!(
        stderr.contains("plant process is gone") && !stderr.contains("panicked"),
        "{stderr}"
    );
}

#[test]
fn ctrl_c_flushes_all_recordings() {
    let out = scratch_dir("ctrl-c");
    // Like a terminal's Ctrl-C: SIGINT to the whole process group.
    let child = Command::new(hil_bin())
        // No warm-up: the signal is timed from the start (see the kill tests).
        .args([
            "run",
            "pendulum",
            "--duration",
            "30",
            "--warmup-periods",
            "0",
            "--out",
        ])
        .arg(&out)
        .process_group(0)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_millis(2500));
    // SAFETY: signal our own child's process group.
    unsafe {
        libc::kill(-(child.id() as libc::pid_t), libc::SIGINT);
    }
    let result = child.wait_with_output().unwrap();
    hil_tests::assert_exit(&result, 130);
    let report = read_json(&out.join("report.json"));
    assert_eq!(report["plant_exit"], "interrupted");
    let samples = report["samples"].as_u64().unwrap();
    assert!(samples > 200 && samples < 30_000, "{samples} samples");
    assert_eq!(csv_rows(&out.join("trajectory.csv")).len() as u64, samples);
    assert!(out.join("latency_total.hgrm").is_file());
    // The baseline before the run is kept; none is taken after a stopped run.
    assert_eq!(report["host_baseline"]["wakeups"], 1000);
    assert!(report["host_baseline_after"].is_null());
    assert!(!out.join("host_baseline_after.json").exists());
}

#[test]
fn two_runs_at_once_do_not_interfere() {
    let a = scratch_dir("parallel-a");
    let b = scratch_dir("parallel-b");
    let spawn = |dir: &Path| {
        Command::new(hil_bin())
            .args([
                "run",
                "pendulum",
                "--lockstep",
                "--duration",
                "8",
                "--json",
                "--out",
            ])
            .arg(dir)
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap()
    };
    let (first, second) = (spawn(&a), spawn(&b));
    let (first, second) = (
        first.wait_with_output().unwrap(),
        second.wait_with_output().unwrap(),
    );
    let mut ids = Vec::new();
    for result in [first, second] {
        let r = hil_tests::json_exiting(&result, 0);
        assert_eq!(r["samples"], 8001);
        assert_eq!(r["answered"], 8001);
        assert_eq!(r["late_commands"], 0);
        ids.push(r["run_id"].as_str().unwrap().to_owned());
    }
    assert_ne!(ids[0], ids[1]);
}

#[test]
fn non_finite_commands_are_rejected_and_the_last_good_one_held() {
    // A hand-rolled controller on the real link sends NaN and Inf on every third sample.
    let out = scratch_dir("nan");
    let run_id = link::new_run_id();
    let mut plant = Command::new(bin("plant-sim"))
        .args([
            "pendulum",
            "--lockstep",
            "--run-id",
            &run_id,
            "--duration",
            "0.5",
            "--out",
        ])
        .arg(&out)
        .spawn()
        .unwrap();
    let services = Services::new(&run_id);
    let node = link::node(
        &services.controller_node(),
        std::time::Duration::from_secs(10),
    )
    .unwrap();
    let samples = link::sample_service(&node, &services)
        .unwrap()
        .subscriber_builder()
        .create()
        .unwrap();
    let commands = link::command_service(&node, &services)
        .unwrap()
        .publisher_builder()
        .create()
        .unwrap();
    let (mut sent_bad, start) = (0u64, Instant::now());
    loop {
        assert!(
            start.elapsed() < Duration::from_secs(20),
            "plant never finished"
        );
        let Some(sample) = samples.receive().unwrap() else {
            std::thread::yield_now();
            continue;
        };
        let mut command = LinkCommand {
            seq: sample.seq,
            inputs: 1,
            ..LinkCommand::default()
        };
        command.u[0] = match sample.seq % 3 {
            0 => f64::NAN,
            1 => f64::INFINITY,
            _ => 1e-4,
        };
        sent_bad += u64::from(sample.seq % 3 != 2);
        let end = sample.flags & FLAG_END != 0;
        drop(sample);
        commands.send_copy(command).unwrap();
        if end {
            break;
        }
    }
    assert_eq!(plant.wait().unwrap().code(), Some(0));
    let report = read_json(&out.join("plant.json"));
    assert_eq!(report["rejected_commands"].as_u64().unwrap(), sent_bad);
    for row in csv_rows(&out.join("trajectory.csv")) {
        assert!(
            row[3].is_finite(),
            "applied input must stay finite: {row:?}"
        );
        assert!(row[1].is_finite() && row[2].is_finite());
    }
}

#[test]
fn sweep_delay_finds_the_live_maximum_beside_the_simulated_one() {
    let out = scratch_dir("sweep");
    let result = run_hil(&[
        "sweep-delay",
        "pendulum",
        "--lockstep",
        "--horizon",
        "60",
        "--tolerance",
        "1e-4",
        "--json",
        "--out",
        out.to_str().unwrap(),
    ]);
    let r = ok_json(&result);
    let live = r["hil_max_delay_s"].as_f64().unwrap();
    let sim = r["simulated_max_delay_s"].as_f64().unwrap();
    assert!((0.022..0.023).contains(&live), "live maximum {live}");
    assert!(r["hil_first_unstable_s"].as_f64().unwrap() - live <= 1e-4 + 1e-12);
    // Thesis Ch. 4: simulated − live; in lock-step the transport does not act, so it is within
    // the bisection's resolution.
    let indirect = r["indirect_computational_delay_s"].as_f64().unwrap();
    assert!(
        (indirect - (sim - live)).abs() < 1e-12 && indirect.abs() <= 1e-4 + 1e-12,
        "{indirect}"
    );
    assert!(r["measured_latency_p50_s"].as_f64().unwrap() > 0.0);
    assert!(r["probes"].as_array().unwrap().len() >= 4);
    assert!(out.join("sweep.json").is_file());
    // Too short a probe cannot be judged: a clear error, not a wrong answer.
    let short = run_hil(&[
        "sweep-delay",
        "pendulum",
        "--lockstep",
        "--horizon",
        "5",
        "--out",
        out.join("short").to_str().unwrap(),
    ]);
    assert_eq!(short.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&short.stderr).contains("too short"));
}

#[test]
fn bad_run_input_exits_2() {
    let out = scratch_dir("bad-run");
    let missing = run_hil(&["run", "no-such-scenario", "--out", out.to_str().unwrap()]);
    assert_eq!(missing.status.code(), Some(2));
    let negative = run_hil(&[
        "run",
        "pendulum",
        "--inject-delay",
        "-1",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(negative.status.code(), Some(2));
    let plant = Command::new(bin("plant-sim"))
        .args(["pendulum", "--run-id", "x", "--period", "2", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert_eq!(plant.status.code(), Some(2));
    let config = out.join("broken.json");
    std::fs::write(&config, "{ not json").unwrap();
    let controller = Command::new(bin("controller"))
        .arg("--config")
        .arg(&config)
        .args(["--run-id", "x"])
        .output()
        .unwrap();
    assert_eq!(controller.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&controller.stderr).contains("not a controller configuration"));
}
