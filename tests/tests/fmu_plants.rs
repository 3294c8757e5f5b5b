//! FMU plants in plant-sim: the swap matrix as two-process runs, and every bad-FMU case.

use std::path::Path;
use std::process::Command;

use hil_tests::fmu::{fmu_parts, repack, scenario_with};
use hil_tests::{bin, built_fmu, ok_json, run_hil as hil, run_real_time, scratch_dir, venv_python};
use serde_json::Value;

#[test]
fn the_same_controller_balances_native_fmu_and_heavy_plants() {
    built_fmu();
    for scenario in [
        "pendulum",
        "pendulum-fmu",
        "pendulum-fmu3",
        "pendulum-heavy",
    ] {
        let out = scratch_dir(scenario);
        let result = hil(&[
            "run",
            scenario,
            "--lockstep",
            "--json",
            "--out",
            out.to_str().unwrap(),
        ]);
        assert_eq!(
            result.status.code(),
            Some(0),
            "{scenario}: {}",
            String::from_utf8_lossy(&result.stderr)
        );
        let r: Value = serde_json::from_slice(&result.stdout).unwrap();
        assert_eq!(r["outcome"]["stabilized"], true, "{scenario}");
        let plant: Value =
            serde_json::from_str(&std::fs::read_to_string(out.join("plant.json")).unwrap())
                .unwrap();
        let described = plant["plant"].as_str().unwrap();
        assert_eq!(
            described.contains("Co-Simulation FMU"),
            scenario != "pendulum",
            "{described}"
        );
        assert_eq!(
            described.contains("FMI 3.0"),
            scenario == "pendulum-fmu3",
            "{described}"
        );
    }
}

#[test]
fn the_fmu_plant_matches_the_native_plant_in_lockstep() {
    built_fmu();
    let (a, b) = (scratch_dir("native"), scratch_dir("fmu"));
    let rows = |scenario: &str, dir: &Path| {
        let path = dir.join(format!("{scenario}.toml"));
        std::fs::write(&path, hil_tests::builtin_text(scenario)).unwrap();
        hil_tests::fmu::lockstep_rows(&path, &dir.join("run"))
    };
    let (native, fmu) = (rows("pendulum", &a), rows("pendulum-fmu", &b));
    assert_eq!(native.len(), fmu.len());
    for (n, f) in native.iter().zip(&fmu) {
        for (x, y) in n[..3].iter().zip(&f[..3]) {
            assert!((x - y).abs() <= 1e-9, "native {n:?} vs FMU {f:?}");
        }
    }
}

#[test]
fn real_time_fmu_run_stabilizes() {
    built_fmu();
    let out = scratch_dir("fmu-realtime");
    let result = run_real_time(&[
        "run",
        "pendulum-fmu",
        "--duration",
        "6",
        "--json",
        "--out",
        out.to_str().unwrap(),
    ]);
    let r = ok_json(&result);
    assert_eq!(r["outcome"]["stabilized"], true);
}

#[test]
fn failing_do_step_mid_run_ends_cleanly_with_recordings() {
    let dir = scratch_dir("dostep");
    // The public FMU has no fault injection: the test-only twin of fmu/faulty does.
    let fmu = hil_tests::faulty_fmu();
    let scenario = scenario_with(&dir, &fmu, |t| {
        t.replace("b = 2214.3\n", "b = 2214.3\nfail_at = 0.5\n")
    });
    let out = dir.join("run");
    let result = hil(&[
        "run",
        scenario.to_str().unwrap(),
        "--lockstep",
        "--json",
        "--out",
        out.to_str().unwrap(),
    ]);
    let r = hil_tests::json_exiting(&result, 2);
    assert_eq!(r["plant_exit"], "plant-failed");
    let plant: Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("plant.json")).unwrap()).unwrap();
    // The call, the FMU, the time and what the FMU itself logged about it.
    let failure = plant["failure"].as_str().unwrap();
    for needle in [
        "fmi2DoStep at t = 0.5 s",
        "pendulum-faulty-fmi2.fmu",
        "the FMU logged",
        "fault injected by fail_at = 0.5 s",
    ] {
        assert!(failure.contains(needle), "{needle:?} not in {failure}");
    }
    let rows = hil_tests::hil_rows(&out.join("trajectory.csv"));
    assert_eq!(
        rows.len(),
        501,
        "every sample up to the failing step (t = 0 to 0.5 s) is recorded"
    );
    let last_t = rows.last().unwrap()[0];
    assert!((last_t - 0.5).abs() < 1e-9);
}

#[test]
fn live_swap_hands_the_state_over_exactly() {
    built_fmu();
    let (plain, swapped) = (scratch_dir("no-swap"), scratch_dir("swap"));
    let base = hil(&[
        "run",
        "pendulum",
        "--lockstep",
        "--out",
        plain.to_str().unwrap(),
    ]);
    assert_eq!(base.status.code(), Some(0));
    let result = hil(&[
        "run",
        "pendulum",
        "--lockstep",
        "--swap-at",
        "3",
        "--swap-to",
        "pendulum-fmu",
        "--json",
        "--out",
        swapped.to_str().unwrap(),
    ]);
    let r = ok_json(&result);
    assert_eq!(r["swap"]["at_s"], 3.0);
    assert_eq!(r["swap"]["to"], "pendulum-fmu");
    assert!(r["swap"]["plant"].as_str().unwrap().contains("FMU"));
    assert_eq!(r["swap"]["misses_in_swap_period"], 0);
    // The FMU runs the same model: the swapped run follows the unswapped one.
    let read = |d: &Path| -> Vec<Vec<f64>> {
        hil_tests::hil_rows(&d.join("trajectory.csv"))
            .into_iter()
            .map(|r| r[..3].to_vec())
            .collect()
    };
    for (a, b) in read(&plain).iter().zip(read(&swapped).iter()) {
        assert!(
            (a[1] - b[1]).abs() <= 1e-9 && (a[2] - b[2]).abs() <= 1e-9,
            "{a:?} vs {b:?}"
        );
    }
}

#[test]
fn live_swap_to_a_heavier_pendulum_stays_balanced_in_real_time() {
    built_fmu();
    let out = scratch_dir("swap-heavy");
    let result = run_real_time(&[
        "run",
        "pendulum-fmu",
        "--duration",
        "8",
        "--swap-at",
        "2",
        "--swap-to",
        "pendulum-heavy",
        "--json",
        "--out",
        out.to_str().unwrap(),
    ]);
    let r = ok_json(&result);
    assert_eq!(r["outcome"]["stabilized"], true);
    assert_eq!(r["swap"]["at_s"], 2.0);
    assert_eq!(r["swap"]["to"], "pendulum-heavy");
    // How long the hand-over takes is measured (and benchmarked), not asserted: a noisy host
    // can stall any single period. Here it must only be recorded, and its misses counted.
    let handover_us = r["swap"]["handover_us"].as_f64().unwrap();
    assert!(
        handover_us.is_finite() && handover_us > 0.0,
        "{}",
        r["swap"]
    );
    assert!(
        r["swap"]["misses_in_swap_period"].as_u64().unwrap()
            <= r["deadline_misses"].as_u64().unwrap()
    );
}

#[test]
fn bad_swap_requests_exit_2() {
    let out = scratch_dir("bad-swap");
    let missing = hil(&[
        "run",
        "pendulum",
        "--lockstep",
        "--swap-at",
        "1",
        "--swap-to",
        "no-such-plant",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(missing.status.code(), Some(2));
    let bare = hil(&[
        "run",
        "pendulum",
        "--lockstep",
        "--swap-at",
        "1",
        "--swap-to",
        "x.fmu",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(bare.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&bare.stderr).contains("needs an FMU scenario"));
    let half = hil(&["run", "pendulum", "--swap-at", "1"]);
    assert_eq!(half.status.code(), Some(2), "--swap-at needs --swap-to");
}

#[test]
fn swap_targets_that_cannot_take_the_state_or_the_commands_are_refused_before_the_run() {
    let fmu = built_fmu();
    let dir = scratch_dir("swap-targets");
    let no_state = scenario_with(&dir, &fmu, |t| {
        t.replace(
            "initial_state = [\"theta_dot_start\", \"theta_start\"]\n",
            "",
        )
    });
    let no_state =
        std::fs::rename(&no_state, dir.join("no-state.toml")).map(|()| dir.join("no-state.toml"));
    let no_input = scenario_with(&dir, &fmu, |t| t.replace("input = \"u\"", "input = \"\""));
    for (target, said) in [
        (no_state.unwrap(), "maps no plant.initial_state variables"),
        (no_input, "has no input"),
    ] {
        let out = dir.join("run");
        let result = hil(&[
            "run",
            "pendulum-fmu",
            "--lockstep",
            "--swap-at",
            "1",
            "--swap-to",
            target.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--overwrite",
        ]);
        let stderr = String::from_utf8_lossy(&result.stderr);
        assert_eq!(result.status.code(), Some(2), "{stderr}");
        assert!(stderr.contains(said), "{said:?} not in {stderr}");
        assert!(!out.join("trajectory.csv").exists(), "the run started");
    }
}

#[test]
#[allow(
    clippy::too_many_lines,
    reason = "an end-to-end scenario read top to bottom: each step's assertion beside the step"
)]
fn open_loop_run_of_an_fmu_matches_fmpy() {
    let fmu = built_fmu();
    let dir = scratch_dir("open-loop");
    let scenario = dir.join("open-loop.toml");
    std::fs::write(
        &scenario,
        format!(
            r#"name = "fmu-open-loop"
[plant]
model = "fmu"
path = "{}"
states = ["theta_dot", "theta"]
derivatives = ["theta_ddot", ""]
input = "u"
initial_state = ["theta_dot_start", "theta_start"]
twin = "pendulum"
[run]
period_s = 0.001
duration_s = 1.0
initial_state = [0.0, 0.1]
[open_loop]
signal = "sine"
amplitude = 0.001
"#,
            fmu.display()
        ),
    )
    .unwrap();
    let out = dir.join("run");
    let result = hil(&[
        "run",
        scenario.to_str().unwrap(),
        "--open-loop",
        "--json",
        "--out",
        out.to_str().unwrap(),
    ]);
    let r = ok_json(&result);
    assert_eq!(r["mode"], "open-loop");
    assert_eq!(r["samples"], 1001);
    assert!(
        String::from_utf8_lossy(&result.stderr).contains("backward finite difference"),
        "the estimated derivative is said"
    );
    // FMPy on the same FMU with the same input.
    let python = venv_python();
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("peers/run_fmu.py");
    let fmpy_csv = dir.join("fmpy.csv");
    let peer = Command::new(python)
        .arg(script)
        .args(["fmpy"])
        .arg(&fmu)
        .arg(&fmpy_csv)
        .args(["0.001", "1.0", "0.1", "0.001"])
        .output()
        .unwrap();
    hil_tests::assert_exit(&peer, 0);
    let parse = |p: &Path| -> Vec<Vec<f64>> {
        std::fs::read_to_string(p)
            .unwrap()
            .lines()
            .skip(1)
            .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
            .collect()
    };
    let ours = parse(&out.join("trajectory.csv"));
    let theirs = parse(&fmpy_csv);
    assert_eq!(ours.len(), theirs.len());
    for (o, f) in ours.iter().zip(&theirs) {
        // ours: t, theta_dot, theta, ...; FMPy: t, theta, theta_dot.
        assert!(
            (o[0] - f[0]).abs() < 1e-9
                && (o[2] - f[1]).abs() <= 1e-9
                && (o[1] - f[2]).abs() <= 1e-9,
            "{o:?} vs {f:?}"
        );
    }
    // Without a [controller] the scenario is open loop only.
    let closed = hil(&[
        "run",
        scenario.to_str().unwrap(),
        "--lockstep",
        "--out",
        dir.join("closed").to_str().unwrap(),
    ]);
    assert_eq!(closed.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&closed.stderr).contains("needs a [controller] section"));
}

#[test]
fn fixed_step_fmu_disables_period_splitting_and_says_so() {
    let dir = scratch_dir("fixed-step");
    let (xml, lib) = fmu_parts();
    let fixed = xml.replace(
        r#"canHandleVariableCommunicationStepSize="true""#,
        r#"canHandleVariableCommunicationStepSize="false""#,
    );
    assert_ne!(fixed, xml);
    let fmu = dir.join("fixed.fmu");
    repack(
        &fmu,
        &[
            ("modelDescription.xml", fixed.into_bytes()),
            ("binaries/linux64/pendulum_fmu.so", lib),
        ],
    );
    let scenario = scenario_with(&dir, &fmu, |t| t);
    let out = dir.join("run");
    let result = run_real_time(&[
        "run",
        scenario.to_str().unwrap(),
        "--duration",
        "8",
        "--json",
        "--out",
        out.to_str().unwrap(),
    ]);
    let r = ok_json(&result);
    assert!(
        r["plant"]
            .as_str()
            .unwrap()
            .contains("period splitting disabled"),
        "{}",
        r["plant"]
    );
    assert_eq!(r["outcome"]["stabilized"], true);
}

#[test]
#[allow(
    clippy::too_many_lines,
    reason = "an end-to-end scenario read top to bottom: each step's assertion beside the step"
)]
fn open_loop_accepts_an_fmu_without_inputs() {
    // A second FMU: the pendulum library packed with a modelDescription that offers no input.
    let dir = scratch_dir("no-inputs");
    let (xml, lib) = fmu_parts();
    let no_input: String = xml
        .lines()
        .filter(|l| !l.contains(r#"causality="input""#))
        .collect::<Vec<_>>()
        .join("\n");
    assert!(!no_input.contains(r#"causality="input""#));
    let fmu = dir.join("free.fmu");
    repack(
        &fmu,
        &[
            ("modelDescription.xml", no_input.into_bytes()),
            ("binaries/linux64/pendulum_fmu.so", lib),
        ],
    );
    let scenario = dir.join("free.toml");
    std::fs::write(
        &scenario,
        format!(
            "name = \"free-swing\"\n[plant]\nmodel = \"fmu\"\npath = \"{}\"\nstates = [\"theta_dot\", \"theta\"]\nderivatives = [\"theta_ddot\", \"theta_dot\"]\ninitial_state = [\"theta_dot_start\", \"theta_start\"]\ntwin = \"pendulum\"\n[run]\nperiod_s = 0.001\nduration_s = 0.2\ninitial_state = [0.0, 0.01]\n[open_loop]\n",
            fmu.display()
        ),
    )
    .unwrap();
    let out = dir.join("run");
    let result = hil(&[
        "run",
        scenario.to_str().unwrap(),
        "--open-loop",
        "--json",
        "--out",
        out.to_str().unwrap(),
    ]);
    hil_tests::assert_exit(&result, 0);
    // The unforced inverted pendulum falls: θ grows like cosh(√a t) from 0.01 rad (0.2 s keeps it small).
    let rows: Vec<Vec<f64>> = std::fs::read_to_string(out.join("trajectory.csv"))
        .unwrap()
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
        .collect();
    let last = rows.last().unwrap();
    let expected = 0.01 * (149.3003f64.sqrt() * 0.2).cosh();
    assert!(
        (last[2] / expected - 1.0).abs() < 0.01,
        "θ(0.2) = {} vs linearized {expected}",
        last[2]
    );
    // FMPy simulates the same input-free FMU to the same trajectory (and validates it).
    let python = venv_python();
    let validate = Command::new(python.with_file_name("fmpy"))
        .arg("validate")
        .arg(&fmu)
        .output()
        .unwrap();
    assert!(String::from_utf8_lossy(&validate.stdout).contains("No problems found"));
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("peers/run_fmu.py");
    let fmpy_csv = dir.join("fmpy.csv");
    let peer = Command::new(&python)
        .arg(script)
        .arg("fmpy")
        .arg(&fmu)
        .arg(&fmpy_csv)
        .args(["0.001", "0.2", "0.01", "0.0"])
        .output()
        .unwrap();
    hil_tests::assert_exit(&peer, 0);
    let theirs: Vec<Vec<f64>> = std::fs::read_to_string(&fmpy_csv)
        .unwrap()
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
        .collect();
    assert_eq!(theirs.len(), rows.len());
    for (o, f) in rows.iter().zip(&theirs) {
        assert!(
            (o[2] - f[1]).abs() <= 1e-9 && (o[1] - f[2]).abs() <= 1e-9,
            "{o:?} vs FMPy {f:?}"
        );
    }
    // Closed loop needs an input: refused with a clear message.
    let plant = Command::new(bin("plant-sim"))
        .arg(&scenario)
        .args(["--run-id", "no-input", "--out"])
        .arg(dir.join("closed"))
        .output()
        .unwrap();
    assert_eq!(plant.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&plant.stderr).contains("only run --open-loop"));
}

/// The faulty FMU hung in `doStep` from t = 0.5 s, with a 1 s call limit.
fn hung_scenario(dir: &std::path::Path, open_loop: bool) -> std::path::PathBuf {
    let fmu = hil_tests::faulty_fmu();
    scenario_with(dir, &fmu, |t| {
        let t = t
            .replace("b = 2214.3\n", "b = 2214.3\nhang_at = 0.5\n")
            .replace("[run]\n", "[run]\ncall_timeout_s = 1.0\n");
        match open_loop {
            true => t + "\n[open_loop]\nsignal = \"hold\"\n",
            false => t,
        }
    })
}

#[test]
fn a_hung_do_step_ends_the_run_in_bounded_time_in_every_mode_naming_the_call() {
    for mode in ["--lockstep", "real-time", "--open-loop", "simulate"] {
        let dir = scratch_dir(&format!("hung-{}", mode.trim_start_matches('-')));
        let scenario = hung_scenario(&dir, mode == "--open-loop");
        let out = dir.join("run");
        let (s, o) = (scenario.to_str().unwrap(), out.to_str().unwrap());
        let started = std::time::Instant::now();
        let result = match mode {
            "real-time" => hil_tests::run_real_time(&["run", s, "--out", o]),
            // Offline the FMU runs inside hil, under the same limit.
            "simulate" => hil(&["simulate", s, "--out", o]),
            m => hil(&["run", s, m, "--out", o]),
        };
        let took = started.elapsed();
        let text = String::from_utf8_lossy(&result.stdout).into_owned()
            + &String::from_utf8_lossy(&result.stderr);
        assert_eq!(result.status.code(), Some(4), "{mode}: {text}");
        assert!(
            took < std::time::Duration::from_secs(30),
            "{mode}: {took:?}"
        );
        assert!(
            text.contains("doStep") && text.contains("at t = 0.5 s did not return within 1 s"),
            "{mode}: {text}"
        );
        if mode == "simulate" {
            continue;
        }
        // Every row up to the hung step reached the disk.
        let csv = out.join("trajectory.csv");
        let rows = match mode {
            "--open-loop" => hil_tests::csv_rows(&csv),
            _ => hil_tests::hil_rows(&csv),
        };
        let last = rows.last().map_or(f64::NAN, |r| r[0]);
        assert!((last - 0.5).abs() < 1e-9, "{mode}: last row at {last}");
        if mode != "--open-loop" {
            let report: Value =
                serde_json::from_str(&std::fs::read_to_string(out.join("report.json")).unwrap())
                    .unwrap();
            assert_eq!(report["plant_exit"], "plant-lost", "{mode}");
            assert!(
                report["failure"].as_str().unwrap().contains("doStep"),
                "{mode}"
            );
        }
    }
}

#[test]
fn an_fmu_that_exits_or_crashes_is_named_as_the_fmus_end_and_every_row_before_it_is_kept() {
    let fmu = hil_tests::faulty_fmu();
    for (fault, said) in [
        ("exit_at", "called exit(3)"),
        ("crash_at", "crashed (signal 11, SIGSEGV)"),
    ] {
        for mode in ["--lockstep", "real-time", "--open-loop"] {
            let dir = scratch_dir(&format!("{fault}-{}", mode.trim_start_matches('-')));
            let scenario = scenario_with(&dir, &fmu, |t| {
                let t = t.replace("b = 2214.3\n", &format!("b = 2214.3\n{fault} = 0.5\n"));
                match mode {
                    "--open-loop" => t + "\n[open_loop]\nsignal = \"hold\"\n",
                    _ => t,
                }
            });
            let out = dir.join("run");
            let (s, o) = (scenario.to_str().unwrap(), out.to_str().unwrap());
            let result = match mode {
                "real-time" => run_real_time(&["run", s, "--out", o]),
                m => hil(&["run", s, m, "--out", o]),
            };
            let text = String::from_utf8_lossy(&result.stdout).into_owned()
                + &String::from_utf8_lossy(&result.stderr);
            let what = format!("{fault}, {mode}");
            assert_eq!(result.status.code(), Some(4), "{what}: {text}");
            assert!(
                text.contains(&format!("the plant's FMU {said} inside the plant's step"))
                    && text.contains("at t = 0.5 s"),
                "{what}: {text}"
            );
            assert!(
                !text.contains("could not write its recordings"),
                "{what}: {text}"
            );
            let csv = out.join("trajectory.csv");
            let rows = match mode {
                "--open-loop" => hil_tests::csv_rows(&csv),
                _ => hil_tests::hil_rows(&csv),
            };
            let last = rows.last().map_or(f64::NAN, |r| r[0]);
            assert!((last - 0.5).abs() < 1e-9, "{what}: last row at {last}");
            assert_eq!(rows.len(), 501, "{what}: every row before the step");
            if mode != "--open-loop" {
                let report: Value = serde_json::from_str(
                    &std::fs::read_to_string(out.join("report.json")).unwrap(),
                )
                .unwrap();
                assert_eq!(report["plant_exit"], "plant-lost", "{what}");
                assert!(
                    report["failure"].as_str().unwrap().contains(said),
                    "{what}: {report}"
                );
            }
        }
    }
}
