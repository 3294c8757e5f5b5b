//! The third budget source of a foreign controller: `hil sweep-delay --lockstep --controller-cmd`
//! measures the live maximum delay of the Python pole-placement example, writes budget.json, and
//! `hil run --budget FILE` holds a run against it; a file of another scenario, period or
//! controller, or one edited by hand, is refused.

use std::path::{Path, PathBuf};

use hil_tests::{python_pole_placement, run_hil, scratch_dir, PENDULUM_A as A, PENDULUM_B as B};

const POLE: f64 = -10.0;

/// K = [−2p/b, (p² + a)/b] for the double pole p, as the example computes it.
fn gain() -> [f64; 2] {
    [-2.0 * POLE / B, (POLE * POLE + A) / B]
}

/// The pendulum with the example's gain as its `[external] gain`.
fn scenario(dir: &Path) -> PathBuf {
    let path = dir.join("pendulum-external.toml");
    let [k1, k2] = gain();
    let base = hil_tests::builtin_text("pendulum");
    std::fs::write(
        &path,
        format!("{base}\n[external]\ngain = [{k1:?}, {k2:?}]\n"),
    )
    .unwrap();
    path
}

fn text_of(out: &std::process::Output) -> String {
    String::from_utf8_lossy(&out.stdout).into_owned() + &String::from_utf8_lossy(&out.stderr)
}

/// `hil run SCENARIO --lockstep --duration 2 --budget FILE --controller-cmd CMD EXTRA`.
fn run_with_budget(
    scenario: &Path,
    budget: &Path,
    cmd: &str,
    out: &Path,
    extra: &[&str],
) -> std::process::Output {
    let mut args = vec![
        "run",
        scenario.to_str().unwrap(),
        "--lockstep",
        "--duration",
        "2",
        "--budget",
        budget.to_str().unwrap(),
        "--controller-cmd",
        cmd,
        "--out",
        out.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    run_hil(&args)
}

#[test]
fn a_lockstep_sweep_of_the_python_controller_gives_its_margin_less_half_a_period() {
    let dir = scratch_dir("budget-file");
    let scenario = scenario(&dir);
    let sweep_dir = dir.join("sweep");
    let cmd = python_pole_placement(POLE, "");
    let out = run_hil(&[
        "sweep-delay",
        scenario.to_str().unwrap(),
        "--lockstep",
        "--tolerance",
        "1e-4",
        // 12 windows of the gain's crossover (4π/ω = 0.79 s): as sharp as 40 s here.
        "--horizon",
        "10",
        "--controller-cmd",
        &cmd,
        "--out",
        sweep_dir.to_str().unwrap(),
        "--json",
    ]);
    assert_eq!(out.status.code(), Some(0), "{}", text_of(&out));
    let sweep: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let margin = sweep["analytic_delay_margin_s"].as_f64().unwrap();
    assert!(
        (margin - hil_tests::closed_form_margin(A, B, gain())).abs() < 1e-9,
        "{margin} against {}",
        hil_tests::closed_form_margin(A, B, gain())
    );
    let live = sweep["hil_max_delay_s"].as_f64().unwrap();
    let h = 0.001;
    assert!(
        (live - (margin - h / 2.0)).abs() < 1e-3,
        "live maximum {live} s against margin − h/2 = {} s",
        margin - h / 2.0
    );
    assert!(sweep["simulated_max_delay_s"].is_null());
    assert_eq!(sweep["controller_cmd"], cmd.as_str());

    let budget_path = sweep_dir.join("budget.json");
    let file: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&budget_path).unwrap()).unwrap();
    assert_eq!(file["swept_max_delay_s"].as_f64(), Some(live));
    assert_eq!(file["allowed_delay_s"].as_f64(), Some(live + h / 2.0));

    // The run held against it (the sweep's folder names its budget.json too).
    let run_dir = dir.join("run");
    let out = run_with_budget(&scenario, &sweep_dir, &cmd, &run_dir, &[]);
    assert_eq!(out.status.code(), Some(0), "{}", text_of(&out));
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(run_dir.join("report.json")).unwrap())
            .unwrap();
    assert_eq!(report["budget"]["source"], "sweep-delay");
    assert_eq!(report["budget"]["swept_max_delay_s"].as_f64(), Some(live));
    assert_eq!(
        report["budget"]["allowed_delay_s"].as_f64(),
        Some(live + h / 2.0)
    );
    assert_eq!(report["pass"], true);
    let check = run_hil(&["check", run_dir.to_str().unwrap()]);
    assert_eq!(check.status.code(), Some(0), "{}", text_of(&check));

    refusals(&dir, &scenario, &budget_path, &cmd);
}

/// Each mismatch is refused with exit 2, naming what differs, before anything runs.
fn refusals(dir: &Path, scenario: &Path, budget: &Path, cmd: &str) {
    let refused = |out: std::process::Output, run_dir: &Path, needle: &str| {
        let text = text_of(&out);
        assert_eq!(out.status.code(), Some(2), "{text}");
        assert!(text.contains(needle), "no {needle:?} in: {text}");
        assert!(!run_dir.join("report.json").exists());
    };
    let run_dir = dir.join("refused");
    let other = python_pole_placement(-12.0, "");
    let out = run_with_budget(scenario, budget, &other, &run_dir, &[]);
    refused(out, &run_dir, "measured for controller");
    let out = run_with_budget(scenario, budget, cmd, &run_dir, &["--period", "0.002"]);
    refused(out, &run_dir, "measured for period 0.001 s");

    let edited = dir.join("edited.toml");
    let text = std::fs::read_to_string(scenario).unwrap();
    std::fs::write(&edited, text.replace("b = 2214.3", "b = 2000.0")).unwrap();
    let out = run_with_budget(&edited, budget, cmd, &run_dir, &[]);
    refused(out, &run_dir, "measured for scenario");

    let file = std::fs::read_to_string(budget).unwrap();
    let allowed = serde_json::from_str::<serde_json::Value>(&file).unwrap()["allowed_delay_s"]
        .as_f64()
        .unwrap();
    let tampered = dir.join("tampered.json");
    let raised = file.replace(&format!("{allowed:?}"), "0.5");
    assert_ne!(raised, file);
    std::fs::write(&tampered, raised).unwrap();
    let out = run_with_budget(scenario, &tampered, cmd, &run_dir, &[]);
    refused(
        out,
        &run_dir,
        "allowed_delay_s is 0.5, but swept_max_delay_s + period_s / 2",
    );
}

#[test]
fn a_named_budget_holds_the_controller_whatever_its_flags_and_only_under_its_name() {
    let dir = scratch_dir("budget-named");
    let scenario = scenario(&dir);
    let sweep_dir = dir.join("sweep");
    let cmd = python_pole_placement(POLE, "");
    let out = run_hil(&[
        "sweep-delay",
        scenario.to_str().unwrap(),
        "--lockstep",
        "--horizon",
        "10",
        "--controller-cmd",
        &cmd,
        "--controller-name",
        "pole-10",
        "--out",
        sweep_dir.to_str().unwrap(),
    ]);
    assert_eq!(out.status.code(), Some(0), "{}", text_of(&out));
    let file: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(sweep_dir.join("budget.json")).unwrap())
            .unwrap();
    assert_eq!(file["controller_name"], "pole-10");
    // The same controller with one more flag: held by its name.
    let flagged = python_pole_placement(POLE, "--slow-ms 0");
    assert_ne!(flagged, cmd);
    let named = ["--controller-name", "pole-10"];
    let out = run_with_budget(&scenario, &sweep_dir, &flagged, &dir.join("named"), &named);
    assert_eq!(out.status.code(), Some(0), "{}", text_of(&out));
    // Without the name, or under another, it is refused before anything runs.
    for (extra, needle) in [
        (&[][..], "none (give --controller-name)"),
        (&["--controller-name", "pole-12"][..], "\"pole-12\""),
    ] {
        let run_dir = dir.join("refused");
        let out = run_with_budget(&scenario, &sweep_dir, &flagged, &run_dir, extra);
        assert_eq!(out.status.code(), Some(2), "{}", text_of(&out));
        assert!(
            text_of(&out).contains(needle),
            "{needle}: {}",
            text_of(&out)
        );
    }
    let bad = run_hil(&[
        "run",
        "pendulum",
        "--controller-cmd",
        &cmd,
        "--controller-name",
        "a b",
    ]);
    assert_eq!(bad.status.code(), Some(2));
}
