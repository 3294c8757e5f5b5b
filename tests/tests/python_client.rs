//! The Python client of controller/python (installed into the project's .venv by `make deps`):
//! its ctypes payloads are the Rust layout field by field, and its pole-placement example
//! balances the pendulum in lock-step through `hil run --controller-cmd`.

use std::mem::{offset_of, size_of};

use hil_common::link::{Command, PlantSample};
use hil_tests::{run_hil, scratch_dir, venv_python};

/// The client's `layout()` as JSON: every field's (name, offset, size) per payload.
fn python_layout() -> serde_json::Value {
    let out = std::process::Command::new(venv_python())
        .args([
            "-c",
            "import fnn_hil_client as c, json; print(json.dumps(c.layout()))",
        ])
        .output()
        .expect("run the venv's Python");
    assert!(
        out.status.success(),
        "fnn_hil_client is not importable (make deps installs it): {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap()
}

#[test]
fn the_python_payloads_are_the_rust_layout() {
    let layout = python_layout();
    let rust_sample = [
        ("seq", offset_of!(PlantSample, seq), 8),
        ("sent_ns", offset_of!(PlantSample, sent_ns), 8),
        ("sim_time", offset_of!(PlantSample, sim_time), 8),
        ("states", offset_of!(PlantSample, states), 4),
        ("inputs", offset_of!(PlantSample, inputs), 4),
        ("flags", offset_of!(PlantSample, flags), 4),
        ("reserved", offset_of!(PlantSample, reserved), 4),
        ("x", offset_of!(PlantSample, x), 64),
        ("xdot", offset_of!(PlantSample, xdot), 64),
        ("u_applied", offset_of!(PlantSample, u_applied), 32),
        ("x_ref", offset_of!(PlantSample, x_ref), 64),
        ("xdot_ref", offset_of!(PlantSample, xdot_ref), 64),
    ];
    let rust_command = [
        ("seq", offset_of!(Command, seq), 8),
        ("compute_ns", offset_of!(Command, compute_ns), 8),
        ("u", offset_of!(Command, u), 32),
        ("inputs", offset_of!(Command, inputs), 4),
        ("status", offset_of!(Command, status), 4),
    ];
    for (name, rust, size) in [
        ("PlantSample", &rust_sample[..], size_of::<PlantSample>()),
        ("Command", &rust_command[..], size_of::<Command>()),
    ] {
        let python: Vec<(String, usize, usize)> =
            serde_json::from_value(layout[name].clone()).unwrap();
        let rust: Vec<(String, usize, usize)> = rust
            .iter()
            .map(|(n, o, s)| (n.to_string(), *o, *s))
            .collect();
        assert_eq!(python, rust, "{name}");
        assert_eq!(layout[format!("{name}.size")], size, "{name} size");
    }
}

#[test]
fn the_python_pole_placement_example_balances_the_pendulum_in_lockstep() {
    let dir = scratch_dir("python-client");
    let cmd = hil_tests::python_pole_placement(-10.0, "");
    let out = run_hil(&[
        "run",
        "pendulum",
        "--lockstep",
        "--duration",
        "3",
        "--allowed-delay",
        "0.02",
        "--controller-cmd",
        &cmd,
        "--out",
        dir.to_str().unwrap(),
    ]);
    let text =
        String::from_utf8_lossy(&out.stdout).into_owned() + &String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(0), "{text}");
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("report.json")).unwrap()).unwrap();
    assert_eq!(report["pass"], true);
    assert_eq!(report["outcome"]["stabilized"], true);
    assert_eq!(report["answered"], report["samples"]);
    // Python's own step time, as it measured it.
    assert!(report["latency_ns"]["compute"]["p50"].as_u64().unwrap() > 0);
    let log = std::fs::read_to_string(dir.join("controller.log")).unwrap();
    assert!(log.contains("answered 3001 samples"), "{log}");
}

#[test]
fn the_python_pole_placement_example_balances_the_pendulum_in_real_time_asleep_between_samples() {
    let dir = scratch_dir("python-real-time");
    let cmd = hil_tests::python_pole_placement(-10.0, "");
    let out_dir = dir.join("run");
    // run_real_time: event wake-ups, so the client sleeps on the plant's wake event.
    let out = hil_tests::run_real_time(&[
        "run",
        "pendulum",
        "--duration",
        "4",
        "--allowed-delay",
        "0.02",
        "--controller-cmd",
        &cmd,
        "--out",
        out_dir.to_str().unwrap(),
    ]);
    let text =
        String::from_utf8_lossy(&out.stdout).into_owned() + &String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(0), "{text}");
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out_dir.join("report.json")).unwrap())
            .unwrap();
    assert_eq!(report["mode"], "real-time");
    assert_eq!(report["wake"], "event");
    assert_eq!(report["outcome"]["stabilized"], true);
    assert!(report["latency_ns"]["compute"]["p50"].as_u64().unwrap() > 0);
    let (cpu, wall) = hil_tests::cpu_and_wall(&out_dir.join("controller.log"));
    assert!(cpu < 0.5 * wall, "the client spun: CPU {cpu} s of {wall} s");
}

/// `hil run pendulum FLAGS --controller-cmd CMD --out DIR/run`: exit code, report, output.
fn run_python(
    dir: &std::path::Path,
    flags: &[&str],
    cmd: &str,
) -> (Option<i32>, serde_json::Value, String) {
    let out_dir = dir.join("run");
    let mut all = vec!["run", "pendulum"];
    all.extend_from_slice(flags);
    all.extend(["--controller-cmd", cmd, "--out", out_dir.to_str().unwrap()]);
    let out = run_hil(&all);
    let text =
        String::from_utf8_lossy(&out.stdout).into_owned() + &String::from_utf8_lossy(&out.stderr);
    let report = std::fs::read_to_string(out_dir.join("report.json"))
        .map(|t| serde_json::from_str(&t).unwrap())
        .unwrap_or(serde_json::Value::Null);
    (out.status.code(), report, text)
}

#[test]
fn a_python_controller_made_slow_fails_the_budget_gate() {
    // 3 ms of sleep a step against a stated 2 ms: the CI job catches the slower controller.
    let dir = scratch_dir("python-slow");
    let flags = [
        "--lockstep",
        "--duration",
        "1.2",
        "--allowed-delay",
        "0.002",
    ];
    let cmd = hil_tests::python_pole_placement(-10.0, "--slow-ms 3");
    let (code, report, text) = run_python(&dir, &flags, &cmd);
    assert_eq!(code, Some(1), "{text}");
    hil_tests::assert_too_slow_for_its_budget(&report, 3);
}

#[test]
fn commands_with_the_wrong_sequence_number_are_counted_late_and_never_applied() {
    // A client that answers sample k as k + 1000: in real time every command is late.
    let dir = scratch_dir("python-wrong-seq");
    let script = dir.join("wrong_seq.py");
    std::fs::write(
        &script,
        // No `continue` in the loop: CPython 3.11 skips the `finally` when SIGINT (the run's
        // end) lands on a `continue` (reproduced with a bare loop), and the count is lost.
        "import sys\n\
         from fnn_hil_client import Link, FLAG_END\n\
         def main():\n\
         \x20   link, sent = Link.from_env(), 0\n\
         \x20   try:\n\
         \x20       while True:\n\
         \x20           s = link.receive()\n\
         \x20           if s is not None:\n\
         \x20               link.send(s.seq + 1000, [0.0], 1)\n\
         \x20               sent += 1\n\
         \x20               if s.flags & FLAG_END:\n\
         \x20                   break\n\
         \x20   finally:\n\
         \x20       print(f'sent {sent}', file=sys.stderr)\n\
         main()\n",
    )
    .unwrap();
    // Without the warm-up: a client that never answers in time would never start the clock.
    let flags = [
        "--duration",
        "1.5",
        "--allowed-delay",
        "0.02",
        "--warmup-periods",
        "0",
    ];
    let cmd = format!("{} {}", venv_python().display(), script.display());
    let (code, report, text) = run_python(&dir, &flags, &cmd);
    // Never answered in time: the run fails its gate (exit 1), or, once 1 s has passed without
    // a good command, the plant gives the controller up as unresponsive (exit 4).
    assert!(matches!(code, Some(1) | Some(4)), "{text}");
    assert_eq!(report["pass"], false);
    let samples = report["samples"].as_u64().unwrap();
    assert_eq!(report["answered"], 0, "{text}");
    let misses = report["deadline_misses"].as_u64().unwrap();
    assert!(
        misses + 1 >= samples,
        "{misses} misses of {samples} samples"
    );
    // Every command the client sent reached the plant and was counted late, but for the few
    // still in flight when the run ended (the client lags by up to the 4 samples its
    // subscriber buffers).
    let log = std::fs::read_to_string(dir.join("run/controller.log")).unwrap();
    let sent: u64 = log
        .lines()
        .find_map(|l| l.strip_prefix("sent "))
        .and_then(|n| n.trim().parse().ok())
        .unwrap_or_else(|| panic!("no count in {log}"));
    let late = report["late_commands"].as_u64().unwrap();
    assert!(
        sent > 100 && (sent - 5..=sent).contains(&late),
        "{late} late of {sent} sent"
    );
}

#[test]
fn a_python_controller_sending_nan_has_those_commands_rejected_and_the_last_good_one_held() {
    let dir = scratch_dir("python-nan");
    let script = dir.join("nan.py");
    std::fs::write(
        &script,
        "import math, sys\n\
         from fnn_hil_client import Link\n\
         bad = 0\n\
         def step(x, xdot, x_ref, xdot_ref, t):\n\
         \x20   global bad\n\
         \x20   if round(t * 1000) % 3 == 0:\n\
         \x20       bad += 1\n\
         \x20       return [math.nan]\n\
         \x20   return [-(0.009032 * x[0] + 0.112587 * x[1])]\n\
         Link.from_env().serve(step)\n\
         print(f'nan {bad}', file=sys.stderr)\n",
    )
    .unwrap();
    let cmd = format!("{} {}", venv_python().display(), script.display());
    // Rejected commands fail the gate by default; this test loosens it to judge the hold.
    let flags = [
        "--lockstep",
        "--duration",
        "2",
        "--allowed-delay",
        "0.02",
        "--max-rejected",
        "667",
    ];
    let (code, report, text) = run_python(&dir, &flags, &cmd);
    let log = std::fs::read_to_string(dir.join("run/controller.log")).unwrap();
    let bad: u64 = log
        .lines()
        .find_map(|l| l.strip_prefix("nan "))
        .and_then(|n| n.trim().parse().ok())
        .unwrap_or_else(|| panic!("no count in {log}"));
    assert_eq!(bad, 667, "{log}");
    assert_eq!(report["rejected_commands"], bad, "{text}");
    // The plant held the last good command: every applied input is finite and the pendulum
    // still balances on two good commands in three.
    assert_eq!(code, Some(0), "{text}");
    assert_eq!(report["outcome"]["stabilized"], true);
    for row in hil_tests::hil_rows(&dir.join("run/trajectory.csv")) {
        assert!(
            row[3].is_finite(),
            "applied input must stay finite: {row:?}"
        );
    }
}
