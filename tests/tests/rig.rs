//! The rig experiment offline (thesis 3.4, SPEC 1.1 and 3): identification from step commands,
//! swing-up from hanging and the FNN catching the pendulum near upright.

use hil::offline::{self, Summary};
use hil::setup::InitialSource;
use hil::simulate::LoopOptions;
use hil::ResolvedScenario;
use hil_common::scenario::{PlantSpec, Scenario};
use hil_tests::{builtin_text, scratch_dir};

fn rig_with(edits: &[(&str, &str)]) -> ResolvedScenario {
    let mut source = builtin_text("rig");
    for (from, to) in edits {
        assert!(source.contains(from), "{from}");
        source = source.replacen(from, to, 1);
    }
    let scenario = Scenario::parse(&source, "rig (edited)").unwrap_or_else(|e| panic!("{e}"));
    ResolvedScenario::new(scenario).unwrap_or_else(|e| panic!("{e}"))
}

fn simulate(resolved: &ResolvedScenario, label: &str) -> Summary {
    let options = LoopOptions::from_bench(resolved, 0.0);
    offline::simulate(resolved, &options, &scratch_dir(label))
        .unwrap()
        .0
}

#[test]
fn steps_recover_kv_within_10_percent_and_a_within_15_percent_near_upright() {
    let resolved = ResolvedScenario::load("rig").unwrap();
    let PlantSpec::Pendulum(plant) = &resolved.scenario.plant else {
        panic!("rig is a native pendulum");
    };
    let (a, k_v) = (plant.a.unwrap(), plant.b.unwrap());
    let InitialSource::Steps(fit) = &resolved.initial else {
        panic!("rig identifies W(0) from steps");
    };
    // Table 3-2 structure: 4 rules at [±2, ±0.2], θ̇ varying slowest.
    let grid = fnn::FuzzyGrid::new(resolved.config.operating_points.clone()).unwrap();
    let points: Vec<Vec<f64>> = (0..grid.rules()).map(|i| grid.operating_point(i)).collect();
    let table_points: Vec<Vec<f64>> = hil::step_experiment::TABLE_3_2
        .iter()
        .map(|(p, _)| p.to_vec())
        .collect();
    assert_eq!(points, table_points);
    // Thesis 3.4: ±10 V at 10°, 15° and 20°, on both sides.
    assert_eq!(fit.records.len(), 3 * 2 * 2);
    for (i, rule) in fit.fits.iter().enumerate() {
        let (a_fit, k_fit) = (rule.w[1][0], rule.w[2][0]);
        assert!(
            (k_fit / k_v - 1.0).abs() < 0.10,
            "rule {}: k_v {k_fit} vs {k_v}",
            i + 1
        );
        assert!(
            (a_fit / a - 1.0).abs() < 0.15,
            "rule {}: a {a_fit} vs {a}",
            i + 1
        );
        assert_eq!(rule.w[0][1], 1.0, "kinematic row d/dt θ = θ̇ is fixed");
        assert!(
            rule.residual_rms[0].is_finite() && rule.residual_rms[0] > 0.0,
            "noisy data leave a residual"
        );
    }
    // The swing-up and the estimator use the identified figures, not the plant's.
    let sw = resolved.config.swing_up.unwrap();
    let mean_a = fit.fits.iter().map(|f| f.w[1][0]).sum::<f64>() / fit.fits.len() as f64;
    assert_eq!(sw.gravity, mean_a);
    assert_ne!(sw.gravity, a);
}

#[test]
fn the_same_seed_identifies_the_same_model_and_another_seed_another() {
    let first = ResolvedScenario::load("rig").unwrap().config.initial_w;
    let again = ResolvedScenario::load("rig").unwrap().config.initial_w;
    let other = rig_with(&[("seed = 1", "seed = 2")]).config.initial_w;
    assert_eq!(first, again);
    assert_ne!(first, other);
}

#[test]
fn too_little_step_data_is_a_clear_error_not_a_bad_model() {
    let source = builtin_text("rig").replace("window_s = 0.3", "window_s = 0.005");
    let scenario = Scenario::parse(&source, "short-steps.toml").unwrap();
    let err = ResolvedScenario::new(scenario)
        .err()
        .expect("setup must fail")
        .to_string();
    assert!(
        err.contains("short-steps.toml") && err.contains("not enough excitation"),
        "{err}"
    );
}

fn assert_two_stage(summary: &Summary, window_deg: f64) {
    let s = summary
        .stages
        .as_ref()
        .expect("a two-stage run has a timeline");
    let handover = summary.handover_s.expect("stage 2 took over");
    assert_eq!(s.handover_s, Some(handover));
    assert!(handover <= 20.0, "hand-over at {handover} s");
    assert!(
        s.swings >= 3,
        "several swings from hanging, got {} half-swings",
        s.swings
    );
    assert!(s.handover_angle_deg.unwrap().abs() < window_deg);
    assert!(
        s.hold_window_s[1] - s.hold_window_s[0] >= 10.0 - 1e-9,
        "{:?}",
        s.hold_window_s
    );
    assert!(
        s.hold_max_abs_deg < 2.0 && s.held,
        "max |θ| {}° over {:?}",
        s.hold_max_abs_deg,
        s.hold_window_s
    );
    assert!(s.settle_s.unwrap() > handover && s.fell_at_s.is_none());
    assert!(summary.failure.is_none() && !summary.diverged);
}

#[test]
fn swing_up_from_hanging_hands_over_at_10_degrees_and_the_fnn_holds() {
    let resolved = ResolvedScenario::load("rig").unwrap();
    assert_eq!(resolved.scenario.run.initial_state[1], std::f64::consts::PI);
    let summary = simulate(&resolved, "rig10");
    assert_two_stage(&summary, 10.0);
    assert_eq!(summary.stages.unwrap().handover_window_deg, 10.0);
}

#[test]
fn offline_on_the_fmu_the_rig_run_is_the_native_one() {
    // `hil simulate rig-fmu` loads the FMU in-process through the FMI ABI.
    let fmu = simulate(&ResolvedScenario::load("rig-fmu").unwrap(), "rig-fmu");
    assert!(fmu.plant.contains("FMI 2.0"), "{}", fmu.plant);
    assert_two_stage(&fmu, 10.0);
    let native = simulate(&ResolvedScenario::load("rig").unwrap(), "rig-native");
    assert_eq!(fmu.handover_s, native.handover_s);
    for (a, b) in fmu.final_state.iter().zip(&native.final_state) {
        assert!((a - b).abs() < 1e-9, "{a} vs {b}");
    }
}

#[test]
fn hand_over_at_15_degrees_also_holds_as_in_fig_3_24() {
    let resolved = rig_with(&[("handover_deg = 10.0", "handover_deg = 15.0")]);
    let summary = simulate(&resolved, "rig15");
    assert_two_stage(&summary, 15.0);
    let s = summary.stages.unwrap();
    assert!(
        s.handover_angle_deg.unwrap().abs() > 10.0,
        "caught between 10° and 15°"
    );
}

#[test]
fn a_swing_up_too_weak_to_reach_the_window_fails_with_that_reason() {
    let resolved = rig_with(&[("v_max = 3.0     # volts", "v_max = 1.0     # volts")]);
    let summary = simulate(&resolved, "rig-weak");
    let s = summary.stages.as_ref().unwrap();
    assert_eq!(s.stage, fnn::swing_up::Stage::Failed);
    let failure = summary.failure.as_deref().expect("a failure reason");
    assert!(
        failure.contains("swing-up did not reach |θ| < 10.0° within 20 s")
            && failure.contains("authority"),
        "{failure}"
    );
    // The run ends at the stage-1 limit, not at the scenario's 30 s.
    let last_t = summary.samples as f64 * summary.period_s;
    assert!((19.9..20.1).contains(&last_t), "ended at {last_t} s");
    assert!(!s.held && summary.handover_s.is_none());
}

#[test]
fn hil_identify_prints_the_fit_beside_table_3_2() {
    let text = hil_tests::run_hil(&["identify", "rig"]);
    assert_eq!(text.status.code(), Some(0));
    let out = String::from_utf8_lossy(&text.stdout);
    assert_eq!(out.matches("Table 3-2").count(), 4, "{out}");
    assert_eq!(out.matches("residual").count(), 5, "{out}");
    let json = hil_tests::ok_json(&hil_tests::run_hil(&["identify", "rig", "--json"]));
    let rules = json["rules"].as_array().unwrap();
    assert_eq!(rules.len(), 4);
    for rule in rules {
        assert_eq!(rule["thesis_w"].as_array().unwrap().len(), 3);
        assert!(rule["residual_rms"][0].as_f64().unwrap() > 0.0);
    }
    assert_eq!(json["steps"].as_array().unwrap().len(), 12);
    let table = hil_tests::run_hil(&["identify", "pendulum"]);
    assert_eq!(table.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&table.stderr).contains("nothing to identify"));
}

#[test]
fn the_whole_experiment_tolerates_less_delay_than_balancing_alone() {
    // hil margin rig: the large-signal scan (swing-up, catch, hold) beside the small-signal search.
    let b = hil_tests::ok_json(&hil_tests::run_hil(&["margin", "rig", "--json"]));
    let small_signal = b["simulated_max_delay_s"].as_f64().unwrap();
    let scan = &b["two_stage"];
    let catch = scan["max_delay_s"].as_f64().unwrap();
    let first_failing = scan["first_failing_s"].as_f64().unwrap();
    assert!(
        catch > 0.0 && catch < small_signal,
        "{catch} vs {small_signal}"
    );
    assert!((first_failing - catch - scan["step_s"].as_f64().unwrap()).abs() < 1e-12);
    let runs = scan["evaluations"].as_array().unwrap();
    assert!(runs
        .iter()
        .filter(|r| r["delay_s"].as_f64().unwrap() <= catch)
        .all(|r| r["held"] == true));
    // Without a swing-up there is no such scan.
    let plain = hil_tests::ok_json(&hil_tests::run_hil(&["margin", "pendulum", "--json"]));
    assert!(plain.get("two_stage").is_none());
}

#[test]
fn the_experiment_holds_for_other_noise_seeds_too() {
    for seed in 2..=6 {
        let resolved = rig_with(&[("seed = 1", &format!("seed = {seed}"))]);
        let summary = simulate(&resolved, "rig-seed");
        assert_two_stage(&summary, 10.0);
    }
}

#[test]
fn a_gentler_arrival_lets_the_whole_experiment_take_more_delay() {
    // The pump aims at rest 8° from upright instead of upright energy: the pendulum enters the
    // 10° window slower, and the catch survives more delay (the thesis's rig: 14-19 ms).
    let spec = rig_with(&[]);
    let gentle = rig_with(&[(
        "handover_deg = 10.0",
        "handover_deg = 10.0\narrive_deg = 8.0",
    )]);
    let (fast, slow) = (simulate(&spec, "rig-spec"), simulate(&gentle, "rig-gentle"));
    assert_two_stage(&slow, 10.0);
    let rate = |s: &Summary| {
        s.stages
            .as_ref()
            .unwrap()
            .handover_rate_rad_s
            .unwrap()
            .abs()
    };
    assert!(
        rate(&slow) < 0.75 * rate(&fast),
        "hand-over at {} rad/s vs {} rad/s",
        rate(&slow),
        rate(&fast)
    );
    let up_to = 0.0235;
    let step = hil::timeline::CATCH_STEP_S;
    let spec_max = hil::timeline::catch_search(&spec, step, up_to)
        .unwrap()
        .max_delay_s;
    let gentle_max = hil::timeline::catch_search(&gentle, step, up_to)
        .unwrap()
        .max_delay_s;
    assert!(
        gentle_max >= spec_max + 0.004 && gentle_max >= 0.014,
        "whole experiment: {gentle_max} s with arrive_deg = 8 vs {spec_max} s"
    );
    // The window must stay reachable.
    let source = builtin_text("rig").replacen(
        "handover_deg = 10.0",
        "handover_deg = 10.0\narrive_deg = 12.0",
        1,
    );
    let error = Scenario::parse(&source, "rig (edited)")
        .unwrap_err()
        .to_string();
    assert!(error.contains("swing_up.arrive_deg"), "{error}");
}
