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
    let example = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../controller/python/examples/pole_placement.py"
    );
    let cmd = format!(
        "{} {example} --a 149.3003 --b 2214.3 --poles=-10,-10",
        venv_python().display()
    );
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
