//! The rig experiment as a two-process HIL run (lock-step): native plant and FMU, the weak
//! swing-up ending the run with its reason, and the delay sweep's figures side by side.

use std::path::Path;

use hil_tests::{builtin_text, ok_json, run_hil, run_lockstep, scratch_dir};
use serde_json::Value;

fn assert_caught_and_held(report: &Value) {
    let handover = report["handover_s"].as_f64().expect("handover_s");
    assert!(handover <= 20.0, "hand-over at {handover} s");
    let stages = &report["stages"];
    assert_eq!(stages["stage"], "balance");
    assert!(stages["swings"].as_u64().unwrap() >= 3);
    assert!(stages["handover_angle_deg"].as_f64().unwrap().abs() < 10.0);
    let hold = stages["hold_max_abs_deg"].as_f64().unwrap();
    assert!(hold < 2.0, "max |θ| {hold}° over the last 10 s");
    assert_eq!(stages["hold_window_s"][1].as_f64().unwrap(), 30.0);
    assert_eq!(stages["held"], true);
    assert_eq!(report["outcome"]["stabilized"], true);
    assert_eq!(report["pass"], true, "{}", report["reasons"]);
    // The delay figures of a HIL run are there too. The whole experiment tolerates less delay
    // than balancing alone, and caps what the run may consume.
    let budget = &report["budget"];
    let two_stage = budget["two_stage_max_delay_s"].as_f64().unwrap();
    let h = report["period_s"].as_f64().unwrap();
    assert!(two_stage < budget["simulated_max_delay_s"].as_f64().unwrap());
    assert_eq!(
        budget["allowed_delay_s"].as_f64().unwrap(),
        two_stage + 0.5 * h
    );
    assert!(report["consumed_fraction"].as_f64().unwrap() < 1.0);
    assert!(report["latency_ns"]["total"]["count"].as_u64().unwrap() > 29_000);
}

#[test]
fn lockstep_rig_run_swings_up_and_holds_on_the_native_plant() {
    let out = scratch_dir("rig-hil");
    let report = ok_json(&run_lockstep("rig", &out));
    assert_caught_and_held(&report);
    assert!(report["plant"].as_str().unwrap().contains("native"));
    // The plant recorded what the encoder gave the controller beside the true θ.
    let header = hil_tests::hil_header(&out.join("trajectory.csv"));
    assert!(header.contains("theta_measured"), "{header}");
    assert!(out.join("trajectory.png").is_file() || out.join("trajectory.svg").is_file());
}

#[test]
fn lockstep_rig_run_swings_up_and_holds_on_the_fmu() {
    let out = scratch_dir("rig-fmu-hil");
    let report = ok_json(&run_lockstep("rig-fmu", &out));
    assert_caught_and_held(&report);
    assert!(report["plant"].as_str().unwrap().contains("FMU"));
}

#[test]
fn a_weak_swing_up_ends_the_hil_run_with_its_reason() {
    let dir = scratch_dir("rig-weak-hil");
    let text = builtin_text("rig").replace("v_max = 3.0     # volts", "v_max = 1.0     # volts");
    let path = dir.join("weak.toml");
    std::fs::write(&path, text).unwrap();
    let out = dir.join("run");
    let result = run_lockstep(path.to_str().unwrap(), &out);
    let report = hil_tests::json_exiting(&result, 1);
    assert_eq!(report["plant_exit"], "controller-ended");
    let failure = report["failure"].as_str().unwrap();
    assert!(failure.contains("swing-up did not reach"), "{failure}");
    assert_eq!(report["stages"]["stage"], "failed");
    let duration = report["duration_s"].as_f64().unwrap();
    assert!((19.9..20.1).contains(&duration), "ended at {duration} s");
    assert!(report["reasons"][0].as_str().unwrap().contains("swing-up"));
    // Recordings are flushed.
    assert!(out.join("trajectory.csv").is_file() && out.join("controller.json").is_file());
}

#[test]
fn sweep_delay_rig_reports_live_simulated_analytic_indirect_and_direct_together() {
    let out = scratch_dir("rig-sweep");
    let r = ok_json(&run_hil(&[
        "sweep-delay",
        "rig",
        "--lockstep",
        "--two-stage",
        "--json",
        "--out",
        out.to_str().unwrap(),
    ]));
    let f = |k: &str| r[k].as_f64().unwrap_or_else(|| panic!("{k}: {}", r[k]));
    let (live, sim, tol) = (
        f("hil_max_delay_s"),
        f("simulated_max_delay_s"),
        f("tolerance_s"),
    );
    // Lock-step: transport does not act, so the live loop is the simulated one.
    assert!(
        (live - sim).abs() <= tol + 1e-5,
        "live {live} vs simulated {sim}"
    );
    assert!((f("indirect_computational_delay_s") - (sim - live)).abs() < 1e-12);
    let dm = f("analytic_delay_margin_s");
    let identified = f("identified_delay_margin_s");
    assert!(dm > 0.02 && dm < 0.025 && identified > 0.02 && identified < 0.026);
    assert!(f("measured_latency_p999_s") > 0.0 && f("measured_latency_p50_s") > 0.0);
    assert_eq!(r["thesis"]["rig_max_delay_s"], 0.019);
    assert_eq!(r["thesis"]["indirect_computational_delay_s"], 0.003);
    // --two-stage: the whole experiment live at the offline scan's edge and at Fig. 3-26 to
    // 3-28's delays. Lock-step is deterministic, so each live verdict is the offline one.
    let runs = r["two_stage_live"].as_array().unwrap();
    let edge = f("two_stage_max_delay_s");
    let at = |d: f64| {
        runs.iter()
            .find(|c| (c["delay_s"].as_f64().unwrap() - d).abs() < 1e-9)
            .unwrap_or_else(|| panic!("no live run at {d} s"))
    };
    assert_eq!(at(edge)["held"], true);
    assert_eq!(at(edge + 5e-4)["held"], false);
    for (d, thesis) in [(0.014, true), (0.019, true), (0.020, false)] {
        assert_eq!(at(d)["thesis_held"], thesis);
    }
    for c in runs {
        assert_eq!(c["held"], c["offline_held"], "at {} s", c["delay_s"]);
        assert!(Path::new(c["dir"].as_str().unwrap())
            .join("report.json")
            .exists());
    }
    let plain = run_hil(&["sweep-delay", "pendulum", "--lockstep", "--two-stage"]);
    assert_eq!(plain.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&plain.stderr).contains("[swing_up]"));
}
