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
fn fmpy_validates_every_fmu_the_project_packs() {
    let dir = scratch_dir("fmu-validate");
    hil_tests::build_fmus(Some(&dir));
    let faulty = hil_tests::faulty_fmu();
    let fmpy = python().with_file_name("fmpy");
    let packed = [
        "pendulum-fmi2.fmu",
        "pendulum-fmi3.fmu",
        "fnn-controller-fmi2.fmu",
        "fnn-controller-fmi3.fmu",
    ]
    .map(|n| dir.join(n));
    let test_only = [
        faulty.clone(),
        faulty.with_file_name("pendulum-faulty-fmi3.fmu"),
    ];
    for fmu in packed.iter().chain(&test_only) {
        let out = Command::new(&fmpy)
            .arg("validate")
            .arg(fmu)
            .output()
            .unwrap();
        let text = String::from_utf8_lossy(&out.stdout);
        assert!(
            out.status.success() && text.contains("No problems found"),
            "{}: {text}{}",
            fmu.display(),
            String::from_utf8_lossy(&out.stderr)
        );
    }
}

/// FMPy's reading of an FMU: units, output and derivative dependencies, variable names.
const DECLARED: &str = r#"
import json, sys
from fmpy import read_model_description
md = read_model_description(sys.argv[1])
names = lambda vs: [v.name for v in vs]
print(json.dumps({
    "variables": [v.name for v in md.modelVariables],
    "units": {v.name: v.unit or (v.declaredType.unit if v.declaredType else None)
              for v in md.modelVariables},
    "outputs": {o.variable.name: names(o.dependencies) for o in md.outputs},
    "derivatives": {d.variable.name: names(d.dependencies) for d in md.derivatives},
    "initial": {u.variable.name: names(u.dependencies) for u in md.initialUnknowns},
}))
"#;

#[test]
fn the_exported_fmu_declares_its_units_and_dependencies_and_no_test_hook() {
    let dir = scratch_dir("fmu-declared");
    hil_tests::build_fmus(Some(&dir));
    for version in ["fmi2", "fmi3"] {
        let fmu = dir.join(format!("pendulum-{version}.fmu"));
        let text = hil_tests::stdout_of(Command::new(python()).args(["-c", DECLARED]).arg(&fmu));
        let md: serde_json::Value = serde_json::from_str(&text).unwrap();
        let names: Vec<&str> = md["variables"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_str().unwrap())
            .collect();
        assert!(!names.contains(&"fail_at"), "{version}: {names:?}");
        for (variable, unit) in [
            ("theta", "rad"),
            ("theta_dot", "rad/s"),
            ("theta_ddot", "rad/s2"),
            ("u", "N.m"),
        ] {
            assert_eq!(md["units"][variable], unit, "{version} {variable}");
        }
        // θ and θ̇ do not depend on u directly (no algebraic loop through them); θ̈ does.
        let deps = |section: &str, v: &str| md[section][v].clone();
        assert_eq!(
            deps("outputs", "theta"),
            serde_json::json!(["theta"]),
            "{version}"
        );
        assert_eq!(
            deps("outputs", "theta_dot"),
            serde_json::json!(["theta_dot"]),
            "{version}"
        );
        let accel = serde_json::json!(["theta", "theta_dot", "u"]);
        assert_eq!(deps("outputs", "theta_ddot"), accel, "{version}");
        assert_eq!(deps("derivatives", "theta_ddot"), accel, "{version}");
        assert_eq!(
            deps("derivatives", "theta_dot"),
            serde_json::json!(["theta_dot"]),
            "{version}"
        );
        assert_eq!(
            deps("initial", "theta"),
            serde_json::json!(["theta_start"]),
            "{version}"
        );
    }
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

/// The native pendulum from θ0 with u = 0, RK4 at `h` for 0.3 s: θ at every 0.01 s.
fn native_theta(theta0: f64, h: f64) -> Vec<f64> {
    let plant = Pendulum::thesis();
    let mut rk = Rk4::new(1);
    let mut x = [0.0, theta0];
    let per_output = (0.01 / h).round() as usize;
    let mut out = vec![theta0];
    for k in 0..30 * per_output {
        rk.advance(&plant, k as f64 * h, &mut x, &[0.0], h);
        if (k + 1) % per_output == 0 {
            out.push(x[1]);
        }
    }
    out
}

#[test]
fn fmpy_model_exchange_of_the_exported_fmu_matches_the_native_model() {
    // FMPy integrates the FMU's Model Exchange interface with CVode (relative tolerance 1e-12);
    // the native RK4's own error is bounded by comparing h and h/2 (Richardson: the h/2
    // result is off by about a fifteenth of their difference).
    let dir = scratch_dir("fmu-me");
    hil_tests::build_fmus(Some(&dir));
    for version in ["fmi2", "fmi3"] {
        let fmu = dir.join(format!("pendulum-{version}.fmu"));
        let rows = run_peer("fmpy-me", &fmu, &dir.join("me.csv"), 0.1, 0.0);
        let worst = within_rk4_error(&rows);
        eprintln!("FMPy ME ({version}) vs native: worst {worst:.3} of the bound");
    }
}

/// The largest |FMPy − native| / bound over 0.3 s; panics past the bound.
fn within_rk4_error(rows: &[[f64; 3]]) -> f64 {
    let (coarse, fine) = (native_theta(0.1, 1e-4), native_theta(0.1, 5e-5));
    // run_peer samples every 1 ms to 1 s: compare at every 10 ms to 0.3 s.
    let sampled: Vec<&[f64; 3]> = rows.iter().step_by(10).take(fine.len()).collect();
    assert_eq!(sampled.len(), fine.len());
    let mut worst = 0.0f64;
    for (k, row) in sampled.into_iter().enumerate() {
        assert!((row[0] - k as f64 * 0.01).abs() < 1e-9, "{row:?}");
        let rk4_error = (coarse[k] - fine[k]).abs() / 15.0;
        let bound = 10.0 * rk4_error + 1e-9 * fine[k].abs().max(1.0);
        let diff = (row[1] - fine[k]).abs();
        worst = worst.max(diff / bound);
        assert!(
            diff <= bound,
            "t = {}: FMPy ME {} vs native {} (bound {bound:e})",
            row[0],
            row[1],
            fine[k]
        );
    }
    worst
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
    let xml = pendulum_fmu_model::xml::fmi3();
    for v in pendulum_fmu_model::variables() {
        assert!(
            xml.contains(&format!(
                r#"<Float64 name="{}" valueReference="{}""#,
                v.name, v.value_reference
            )),
            "{}",
            v.name
        );
    }
    assert!(xml.contains(r#"fmiVersion="3.0""#) && xml.contains(&pendulum_fmu_model::xml::token()));
}

#[test]
fn model_description_comes_from_the_variable_table() {
    let xml = pendulum_fmu_model::xml::fmi2();
    for v in pendulum_fmu_model::variables()
        .iter()
        .filter(|v| v.causality != pendulum_fmu_model::model::PendulumCausality::Independent)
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
    assert!(xml.contains(&pendulum_fmu_model::xml::token()));
    assert!(
        xml.contains(r#"canHandleVariableCommunicationStepSize="true""#)
            && xml.contains(r#"canGetAndSetFMUstate="true""#)
    );
}
