//! Dynamic optimal training, eq. (13)-(20).

use fnn::fuzzy::FuzzyGrid;
use fnn::model::{Fnn, LocalModel};
use fnn::train::{self, cost_change_coefficients, optimal_rate, StepWeighting, TrainConfig};
use hil_tests::Rng;
use nalgebra::{SMatrix, SVector};

fn random_fnn(rng: &mut Rng) -> Fnn<2, 1> {
    let grid = FuzzyGrid::new(vec![vec![-2.0, 2.0], vec![-0.17, 0.17]]).unwrap();
    let rules = (0..4)
        .map(|_| LocalModel {
            a: SMatrix::<f64, 2, 2>::from_fn(|_, _| rng.uniform(-5.0, 5.0)),
            b: SMatrix::<f64, 2, 1>::from_fn(|_, _| rng.uniform(-5.0, 5.0)),
        })
        .collect();
    Fnn::new(grid, rules).unwrap()
}

struct Case {
    fnn: Fnn<2, 1>,
    x: SVector<f64, 2>,
    u: SVector<f64, 1>,
    xdot: SVector<f64, 2>,
}

fn cases() -> Vec<Case> {
    let mut rng = Rng::new(42);
    (0..50)
        .map(|_| {
            let mut fnn = random_fnn(&mut rng);
            let x = SVector::<f64, 2>::new(rng.uniform(-3.0, 3.0), rng.uniform(-0.3, 0.3));
            fnn.fire(&x);
            Case {
                fnn,
                x,
                u: SVector::<f64, 1>::from_element(rng.uniform(-1.0, 1.0)),
                xdot: SVector::<f64, 2>::new(rng.uniform(-9.0, 9.0), rng.uniform(-9.0, 9.0)),
            }
        })
        .collect()
}

fn cost_after(case: &Case, beta: f64, weighting: StepWeighting) -> f64 {
    let mut fnn = case.fnn.clone();
    train::step(&mut fnn, &case.x, &case.u, &case.xdot, beta, weighting, &[]);
    fnn.cost(&case.x, &case.u, &case.xdot)
}

#[test]
fn optimal_rate_is_mn_over_rtr_and_the_vertex_of_eq16() {
    for case in cases() {
        let error = case.fnn.output(&case.x, &case.u) - case.xdot;
        let (a, b) = cost_change_coefficients(&case.x, &case.u, &error);
        assert!(a > 0.0 && b < 0.0, "eq. 17-18 signs: a = {a}, b = {b}");
        let beta = optimal_rate(&case.x, &case.u);
        let rtr = case.x.norm_squared() + case.u.norm_squared();
        assert!(
            (beta - 2.0 / rtr).abs() <= 1e-12 * beta,
            "mn/RᵀR with m = 1, n = 2"
        );
        assert!(
            (beta - (-b / (2.0 * a))).abs() <= 1e-9 * beta,
            "β_opt = −b/(2a)"
        );
        // eq. (16) predicts the cost change of an actual step exactly.
        let j0 = case.fnn.cost(&case.x, &case.u, &case.xdot);
        let trial = 0.37 * beta;
        let predicted = a * trial * trial + b * trial;
        assert!(
            (cost_after(&case, trial, StepWeighting::Uniform) - j0 - predicted).abs()
                <= 1e-9 * j0.max(1.0)
        );
    }
}

#[test]
fn one_optimal_step_zeroes_the_cost_on_that_sample() {
    for case in cases() {
        let beta = optimal_rate(&case.x, &case.u);
        let j0 = case.fnn.cost(&case.x, &case.u, &case.xdot);
        assert!(cost_after(&case, beta, StepWeighting::Uniform) <= 1e-20 * j0.max(1.0));
    }
}

#[test]
fn cost_falls_inside_twice_the_optimal_rate_and_grows_beyond() {
    for case in cases() {
        let beta = optimal_rate(&case.x, &case.u);
        let j0 = case.fnn.cost(&case.x, &case.u, &case.xdot);
        for f in [0.05, 0.3, 0.8, 1.2, 1.7, 1.95] {
            assert!(
                cost_after(&case, f * beta, StepWeighting::Uniform) < j0,
                "β = {f} β_opt must lower J"
            );
        }
        for f in [2.05, 2.5, 4.0] {
            assert!(
                cost_after(&case, f * beta, StepWeighting::Uniform) > j0,
                "β = {f} β_opt must raise J"
            );
        }
    }
}

#[test]
fn membership_weighted_training_also_fits_the_sample() {
    for case in cases() {
        let mut fnn = case.fnn.clone();
        let config = TrainConfig {
            weighting: StepWeighting::Membership,
            ..TrainConfig::default()
        };
        let outcome = train::train(&mut fnn, &case.x, &case.u, &case.xdot, &config, &[]);
        assert!(
            outcome.cost_after <= 1e-18 * outcome.cost_before.max(1.0),
            "{outcome:?}"
        );
        // Rules that do not fire are left unchanged by the weighted step.
        for (i, (before, after)) in case.fnn.rules().iter().zip(fnn.rules()).enumerate() {
            if case.fnn.mu()[i] == 0.0 {
                assert_eq!(before, after);
            }
        }
    }
}

#[test]
fn iteration_stops_at_the_relative_change_threshold() {
    let case = &cases()[0];
    let mut fnn = case.fnn.clone();
    let outcome = train::train(
        &mut fnn,
        &case.x,
        &case.u,
        &case.xdot,
        &TrainConfig {
            max_iterations: 50,
            ..TrainConfig::default()
        },
        &[],
    );
    // The first step fits the sample exactly, so the second changes W by less than e2.
    assert_eq!(outcome.iterations, 2, "{outcome:?}");
}
