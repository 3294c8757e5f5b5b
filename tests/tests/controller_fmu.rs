//! A controller FMU in the controller's place (issue 31): a fixed-gain pole-placement controller
//! written in C apart from the FNN code (tests/fixtures/fixed-gain-fmu), compiled and packed
//! here, run offline and live, and its failures.

use std::path::{Path, PathBuf};
use std::process::Command;

use hil_tests::{assert_exit, run_hil};

/// The FNN design gain K of the pendulum (placed for the thesis's poles), which the FMU is given.
const K: [f64; 2] = [0.0015806349636453957, 0.06878033690105224];

/// Compiles the C controller and packs it as an FMI 2.0 Co-Simulation FMU in `dir`.
fn fixed_gain_fmu(dir: &Path) -> PathBuf {
    let fixture = Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/fixed-gain-fmu");
    let library = dir.join("fixed_gain.so");
    let cc = std::env::var("CC").unwrap_or_else(|_| "cc".into());
    let out = Command::new(cc)
        .args(["-shared", "-fPIC", "-O2", "-o"])
        .arg(&library)
        .arg(fixture.join("fixed_gain.c"))
        .arg("-lm")
        .output()
        .expect("a C compiler");
    assert_exit(&out, 0);
    let fmu = dir.join("fixed_gain.fmu");
    let mut zip = zip::ZipWriter::new(std::fs::File::create(&fmu).unwrap());
    let options = zip::write::SimpleFileOptions::default();
    let members = [
        ("modelDescription.xml", fixture.join("modelDescription.xml")),
        ("binaries/linux64/fixed_gain.so", library),
    ];
    for (name, path) in members {
        zip.start_file(name, options).unwrap();
        std::io::copy(&mut std::fs::File::open(path).unwrap(), &mut zip).unwrap();
    }
    zip.finish().unwrap();
    fmu
}

/// The pendulum scenario with the FMU mapped in `[controller.fmu]`, its `extra` parameters set,
/// and the margin's horizon set.
fn scenario(dir: &Path, fmu: &Path, extra: &str, horizon_s: f64) -> PathBuf {
    let base = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios/pendulum.toml"),
    )
    .unwrap();
    let text = format!(
        "{}\n[controller.fmu]\npath = \"{}\"\nstates = [\"x_rate\", \"x_angle\"]\noutput = \"u\"\n\
         parameters = {{ k_rate = {:?}, k_angle = {:?}{extra} }}\n",
        base.replace("horizon_s = 200.0", &format!("horizon_s = {horizon_s:?}")),
        fmu.display(),
        K[0],
        K[1],
    );
    let path = dir.join(format!("fixed-gain-{}.toml", extra.len()));
    std::fs::write(&path, text).unwrap();
    path
}

fn json(out: &std::process::Output) -> serde_json::Value {
    serde_json::from_slice(&out.stdout).unwrap_or_else(|e| {
        panic!("{e}: {}", String::from_utf8_lossy(&out.stderr));
    })
}

/// Offline: the FMU's gain by finite differences is the K it was given; its simulated maximum
/// delay is the analytic margin of that K minus h/2, within the bisection's tolerance.
#[test]
fn a_c_controller_fmu_has_the_margin_its_gain_predicts() {
    let dir = tempfile::tempdir().unwrap();
    let fmu = fixed_gain_fmu(dir.path());
    let toml = scenario(dir.path(), &fmu, "", 200.0);
    let out = run_hil(&["margin", toml.to_str().unwrap(), "--json"]);
    assert_exit(&out, 0);
    let b = json(&out);
    assert_eq!(b["design_gain_source"], "finite-differences");
    for (j, k) in K.iter().enumerate() {
        let fd = b["design_gain"][j].as_f64().unwrap();
        assert!((fd - k).abs() <= 1e-9 * k.abs(), "K[{j}] {fd} vs {k}");
    }
    let analytic = b["analytic_delay_margin_s"].as_f64().unwrap();
    let (lo, hi) = (
        b["simulated_max_delay_s"].as_f64().unwrap(),
        b["simulated_first_unstable_s"].as_f64().unwrap(),
    );
    let predicted = analytic - 0.001 / 2.0;
    let tolerance = 1e-5;
    assert!(
        lo - tolerance <= predicted && predicted <= hi + tolerance,
        "analytic − h/2 = {predicted} outside [{lo}, {hi}] ± {tolerance}"
    );
    // The same FMU given by flag, against the built-in scenario: the same gain.
    let out = run_hil(&[
        "simulate",
        "pendulum",
        "--controller-fmu",
        fmu.to_str().unwrap(),
        "--out",
        dir.path().join("sim").to_str().unwrap(),
        "--json",
    ]);
    // Its defaults map the FMU's two inputs and one output; its own K (1, 10) is not the
    // thesis's, and the loop is judged as any other.
    assert!(matches!(out.status.code(), Some(0 | 1)), "{out:?}");
    assert_eq!(json(&out)["placements"], 0);
}

/// Live, in lock-step and in real time: the C controller balances the pendulum, and its step is
/// timed into compute_ns.
#[test]
fn a_c_controller_fmu_balances_the_pendulum_in_both_modes() {
    let dir = tempfile::tempdir().unwrap();
    let fmu = fixed_gain_fmu(dir.path());
    let toml = scenario(dir.path(), &fmu, "", 200.0);
    for mode in [&["--lockstep"][..], &[]] {
        let out_dir = dir.path().join(format!("run{}", mode.len()));
        let mut args = vec!["run", toml.to_str().unwrap(), "--json", "--out"];
        args.push(out_dir.to_str().unwrap());
        args.extend_from_slice(mode);
        let out = run_hil(&args);
        let report = json(&out);
        assert_eq!(report["outcome"]["stabilized"], true, "{report}");
        let compute = &report["latency_ns"]["compute"];
        assert_eq!(compute["count"], report["samples"], "{compute}");
        assert!(
            compute["p50"].as_f64().is_some_and(|c| c > 0.0),
            "{compute}"
        );
        let check = run_hil(&["check", out_dir.to_str().unwrap()]);
        assert_exit(&check, if out.status.success() { 0 } else { 1 });
    }
}

/// A step that fails ends the run with exit 4 and the FMU's message, offline and live; a mapping
/// of the wrong causality or a missing output is bad input (exit 2), naming the variable.
#[test]
fn bad_controller_fmus_end_with_a_clear_exit_code() {
    let dir = tempfile::tempdir().unwrap();
    let fmu = fixed_gain_fmu(dir.path());
    let failing = scenario(dir.path(), &fmu, ", fault = 2, fault_at = 2.0", 1.0);
    let out = run_hil(&["margin", failing.to_str().unwrap()]);
    assert_exit(&out, 0);
    let run_dir = dir.path().join("failing");
    let args = ["run", failing.to_str().unwrap(), "--lockstep", "--out"];
    let out = run_hil(&[&args[..], &[run_dir.to_str().unwrap()]].concat());
    // The budget's runs end at the margin horizon (1 s), before the fault at 2 s.
    assert_exit(&out, 4);
    let text = String::from_utf8_lossy(&out.stdout) + String::from_utf8_lossy(&out.stderr);
    assert!(text.contains("injected step failure"), "{text}");
    let fails_at_once = scenario(dir.path(), &fmu, ", fault = 2", 1.0);
    let sim_dir = dir.path().join("sim");
    let out = run_hil(&[
        "simulate",
        fails_at_once.to_str().unwrap(),
        "--out",
        sim_dir.to_str().unwrap(),
    ]);
    assert_exit(&out, 4);
    let text = std::fs::read_to_string(&failing).unwrap();
    for (mapping, named) in [
        ("output = \"u\"", "output = \"k_rate\""),
        ("output = \"u\"", "output = \"nothing\""),
    ] {
        let bad = dir.path().join("bad.toml");
        std::fs::write(&bad, text.replace(mapping, named)).unwrap();
        let out = run_hil(&["simulate", bad.to_str().unwrap()]);
        assert_exit(&out, 2);
        let stderr = String::from_utf8_lossy(&out.stderr);
        let name = named.split('"').nth(1).unwrap();
        assert!(stderr.contains(&format!("`{name}`")), "{stderr}");
    }
}
