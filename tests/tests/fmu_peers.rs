//! The exported pendulum FMU checked by real peer tools from PyPI: FMPy (validate, simulate) and
//! libcosimpy (a co-simulation master), against plant-sim's native model at the same step.

use std::path::Path;
use std::process::Command;

use hil_tests::{scratch_dir, venv_python as python};
use plant_sim::{Pendulum, Rk4};

fn run_peer(tool: &str, fmu: &Path, out: &Path, theta0: f64, amplitude: f64) -> Vec<[f64; 3]> {
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("peers/run_fmu.py");
    let result = Command::new(python())
        .arg(script)
        .arg(tool)
        .arg(fmu)
        .arg(out)
        .args(["0.001", "1.0", &theta0.to_string(), &amplitude.to_string()])
        .output()
        .unwrap();
    assert!(
        result.status.success(),
        "{tool}: {}",
        String::from_utf8_lossy(&result.stderr)
    );
    std::fs::read_to_string(out)
        .unwrap()
        .lines()
        .skip(1)
        .map(|l| {
            let v: Vec<f64> = l.split(',').map(|x| x.parse().unwrap()).collect();
            [v[0], v[1], v[2]]
        })
        .collect()
}

/// plant-sim's native pendulum at the same step and input: (t, θ, θ̇) after each step.
fn native(theta0: f64, amplitude: f64, steps: usize) -> Vec<[f64; 3]> {
    let plant = Pendulum::thesis();
    let mut rk = Rk4::new(1);
    let mut x = [0.0, theta0];
    let mut rows = vec![[0.0, x[1], x[0]]];
    for k in 0..steps {
        let t = k as f64 * 1e-3;
        rk.advance(&plant, t, &mut x, &[amplitude * t.sin()], 1e-3);
        rows.push([(k + 1) as f64 * 1e-3, x[1], x[0]]);
    }
    rows
}

fn assert_matches_native(tool: &str, rows: &[[f64; 3]], theta0: f64, amplitude: f64) {
    let reference = native(theta0, amplitude, 1001);
    assert!(rows.len() >= 1000, "{tool}: {} rows", rows.len());
    let mut worst = 0.0f64;
    for row in rows {
        let k = (row[0] / 1e-3).round() as usize;
        let r = reference[k];
        assert!((r[0] - row[0]).abs() < 1e-9);
        worst = worst.max((r[1] - row[1]).abs()).max((r[2] - row[2]).abs());
    }
    assert!(
        worst <= 1e-9,
        "{tool}: largest difference from the native model {worst:e}"
    );
}

#[test]
fn fmpy_validates_the_fmi2_fmu() {
    let dir = scratch_dir("fmu-validate");
    let fmu = hil_tests::build_fmus(Some(&dir));
    let fmpy = python().with_file_name("fmpy");
    let out = Command::new(fmpy)
        .arg("validate")
        .arg(&fmu)
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success() && text.contains("No problems found"),
        "{text}{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

#[test]
fn fmpy_cosimulation_matches_the_native_model() {
    let dir = scratch_dir("fmu-fmpy");
    let fmu = hil_tests::build_fmus(Some(&dir));
    for (theta0, amplitude) in [(0.1, 0.001), (-0.05, 0.0)] {
        let rows = run_peer("fmpy", &fmu, &dir.join("fmpy.csv"), theta0, amplitude);
        assert_matches_native("FMPy", &rows, theta0, amplitude);
    }
}

#[test]
fn libcosim_cosimulation_matches_the_native_model() {
    let dir = scratch_dir("fmu-cosim");
    let fmu = hil_tests::build_fmus(Some(&dir));
    let rows = run_peer("cosim", &fmu, &dir.join("cosim.csv"), 0.1, 0.001);
    assert_matches_native("libcosim", &rows, 0.1, 0.001);
}

#[test]
fn fmi3_model_description_comes_from_the_same_table() {
    let xml = pendulum_fmu::xml::fmi3();
    for v in &pendulum_fmu::VARIABLES {
        assert!(
            xml.contains(&format!(
                r#"<Float64 name="{}" valueReference="{}""#,
                v.name, v.value_reference
            )),
            "{}",
            v.name
        );
    }
    assert!(xml.contains(r#"fmiVersion="3.0""#) && xml.contains(&pendulum_fmu::xml::token()));
}

#[test]
fn model_description_comes_from_the_variable_table() {
    let xml = pendulum_fmu::xml::fmi2();
    for v in pendulum_fmu::VARIABLES
        .iter()
        .filter(|v| v.causality != pendulum_fmu::model::Causality::Independent)
    {
        assert!(
            xml.contains(&format!(
                r#"name="{}" valueReference="{}""#,
                v.name, v.value_reference
            )),
            "{}",
            v.name
        );
    }
    assert!(xml.contains(&pendulum_fmu::xml::token()));
    assert!(
        xml.contains(r#"canHandleVariableCommunicationStepSize="true""#)
            && xml.contains(r#"canGetAndSetFMUstate="true""#)
    );
}
