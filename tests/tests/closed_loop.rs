//! The adaptive loop on the native plants: balance, tracking and the training-input choice.

use fnn::adapt::TrainInput;
use fnn::train::StepWeighting;
use hil::simulate::{record, LoopOptions};
use hil::ResolvedScenario;

/// max |θ| over t ≥ `from`.
fn max_abs_after(
    resolved: &ResolvedScenario,
    options: &LoopOptions,
    column: &str,
    from: f64,
) -> (f64, bool) {
    let (traj, outcome, _) = record(resolved, options);
    let t: Vec<f64> = traj.column("t").unwrap().collect();
    let v: Vec<f64> = traj.column(column).unwrap().collect();
    let peak = t
        .iter()
        .zip(&v)
        .filter(|(t, _)| **t >= from)
        .fold(0.0f64, |m, (_, v)| m.max(v.abs()));
    (peak, outcome.diverged)
}

#[test]
fn pendulum_is_balanced_from_both_thesis_starts_with_both_initializations() {
    for scenario in ["pendulum", "pendulum-ls"] {
        let resolved = ResolvedScenario::load(scenario).unwrap();
        for start in [[-2.0, 0.17], [1.0, 0.17]] {
            let options = LoopOptions {
                initial_state: start.to_vec(),
                duration_s: 10.0,
                ..LoopOptions::from_bench(&resolved, 0.0)
            };
            let (peak, diverged) = max_abs_after(&resolved, &options, "theta", 8.0);
            assert!(
                !diverged && peak < 1e-3,
                "{scenario} from {start:?}: max |θ| after 8 s = {peak}"
            );
        }
    }
}

#[test]
fn msd_tracks_sin_t() {
    let resolved = ResolvedScenario::load("msd").unwrap();
    let options = LoopOptions::from_bench(&resolved, 0.0);
    assert_eq!(options.initial_state, vec![0.2, 0.2]);
    let (traj, outcome, _) = record(&resolved, &options);
    let summary = hil::offline::summarize(&resolved, &options, &traj);
    assert!(!outcome.diverged);
    assert_eq!(summary.tracking_window_s, Some([10.0, 20.0]));
    let rms = summary.tracking_rms_error.unwrap();
    assert!(rms <= 0.02, "position RMS error over [10, 20] s = {rms}");
}

#[test]
fn training_on_the_applied_input_does_not_drift_under_delay() {
    // SPEC 4.1: with 5 ms of delay, training on the controller's own command drifts the model
    // until the loop diverges; training on the input the plant applied does not, over 60 s+.
    let mut resolved = ResolvedScenario::load("pendulum").unwrap();
    let options = LoopOptions {
        duration_s: 90.0,
        ..LoopOptions::from_bench(&resolved, 0.005)
    };
    let (applied_peak, applied_diverged) = max_abs_after(&resolved, &options, "theta", 60.0);
    assert!(
        !applied_diverged && applied_peak < 1e-3,
        "applied input: max |θ| over [60, 90] s = {applied_peak}"
    );
    resolved.config.train_input = TrainInput::Commanded;
    let (commanded_peak, commanded_diverged) = max_abs_after(&resolved, &options, "theta", 0.0);
    assert!(
        commanded_diverged || commanded_peak > 1.0,
        "own command: max |θ| = {commanded_peak}, expected a drift to failure"
    );
}

#[test]
fn transport_delay_shifts_the_applied_input() {
    let resolved = ResolvedScenario::load("pendulum").unwrap();
    let options = LoopOptions {
        duration_s: 0.2,
        ..LoopOptions::from_bench(&resolved, 0.010)
    };
    let (traj, _, _) = record(&resolved, &options);
    let u: Vec<f64> = traj.column("u").unwrap().collect();
    let applied: Vec<f64> = traj.column("u_applied").unwrap().collect();
    // A 10 ms delay at a 1 ms period: the sample at k carries the command of sample k − 10.
    for k in 10..u.len() {
        assert_eq!(applied[k], u[k - 10], "sample {k}");
    }
    assert!(applied[..10].iter().all(|&a| a == 0.0));
}

/// RMS position error of the MSD over its tracking window, with the given step and delay.
fn msd_tracking_rms(weighting: StepWeighting, delay_s: f64) -> f64 {
    let mut resolved = ResolvedScenario::load("msd").unwrap();
    resolved.config.train.weighting = weighting;
    let options = LoopOptions::from_bench(&resolved, delay_s);
    let (traj, outcome, _) = record(&resolved, &options);
    assert!(!outcome.diverged, "{weighting:?} at {delay_s} s diverged");
    hil::offline::summarize(&resolved, &options, &traj)
        .tracking_rms_error
        .unwrap()
}

#[test]
fn the_membership_weighted_step_tracks_the_msd_closer() {
    // SPEC 2: each W_i stepping along its own gradient ∂J/∂W_i, against eq. (20)'s common step.
    for delay in [0.0, 0.01, 0.02] {
        let uniform = msd_tracking_rms(StepWeighting::Uniform, delay);
        let membership = msd_tracking_rms(StepWeighting::Membership, delay);
        assert!(
            membership < 0.75 * uniform,
            "delay {delay} s: RMS {membership} (membership) vs {uniform} (uniform)"
        );
    }
}

#[test]
fn the_membership_weighted_step_leaves_the_pendulum_delay_margin_alone() {
    // At the equilibrium all four μ_i are 1/4, and β μ_i / Σμ_j² = β: the small-signal loop,
    // and so the simulated maximum delay, is the same as with eq. (20).
    let mut resolved = ResolvedScenario::load("pendulum-ls").unwrap();
    let uniform = hil::budget::establish(&resolved).unwrap();
    resolved.config.train.weighting = StepWeighting::Membership;
    let membership = hil::budget::establish(&resolved).unwrap();
    assert_eq!(membership.step_weighting, StepWeighting::Membership);
    assert!(
        (membership.simulated_max_delay_s - uniform.simulated_max_delay_s).abs()
            <= resolved.margin.tolerance_s,
        "{} vs {}",
        membership.simulated_max_delay_s,
        uniform.simulated_max_delay_s
    );
}
