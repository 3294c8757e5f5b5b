//! Least-squares initialization, eq. (5)-(7), and Table 3-1's structure.

use fnn::fuzzy::FuzzyGrid;
use fnn::identify::{least_squares, IdentifyError, Kinematic, Measurement};
use hil::setup::InitialSource;
use hil::ResolvedScenario;
use hil_tests::Rng;
use nalgebra::{SMatrix, SVector};

#[test]
fn recovers_a_linear_plants_exact_matrices() {
    let mut rng = Rng::new(3);
    let a = SMatrix::<f64, 3, 3>::from_fn(|_, _| rng.uniform(-2.0, 2.0));
    let b = SMatrix::<f64, 3, 1>::from_fn(|_, _| rng.uniform(-2.0, 2.0));
    let data: Vec<Measurement<3, 1>> = (0..400)
        .map(|_| {
            let x = SVector::<f64, 3>::from_fn(|_, _| rng.uniform(-1.5, 1.5));
            let u = SVector::<f64, 1>::from_element(rng.uniform(-1.0, 1.0));
            Measurement {
                x,
                u,
                xdot: a * x + b * u,
            }
        })
        .collect();
    let grid = FuzzyGrid::new(vec![vec![-1.0, 1.0], vec![-1.0, 0.0, 1.0], vec![0.0]]).unwrap();
    let fits = least_squares(&grid, &data, &[]).unwrap();
    assert_eq!(fits.len(), 6);
    for fit in fits {
        assert!((fit.model.a - a).abs().max() < 1e-10 && (fit.model.b - b).abs().max() < 1e-10);
        assert!(fit.residual_rms.max() < 1e-10);
    }
}

#[test]
fn singular_data_names_the_rule() {
    // u ≡ 0 gives no information about B.
    let data: Vec<Measurement<2, 1>> = (0..100)
        .map(|k| {
            let x = SVector::<f64, 2>::new((k as f64 * 0.1).sin(), (k as f64 * 0.1).cos());
            Measurement {
                x,
                u: SVector::<f64, 1>::zeros(),
                xdot: x,
            }
        })
        .collect();
    let grid = FuzzyGrid::new(vec![vec![-1.0, 1.0], vec![-1.0, 1.0]]).unwrap();
    let err = least_squares(&grid, &data, &[]).unwrap_err();
    assert!(
        matches!(
            err,
            IdentifyError::InsufficientExcitation {
                rule: 1,
                rank: 2,
                needed: 3,
                ..
            }
        ),
        "{err:?}"
    );
    let message = err.to_string();
    assert!(
        message.contains("rule 1") && message.contains("[-1.0, -1.0]"),
        "{message}"
    );
}

#[test]
fn a_rule_without_samples_is_an_error() {
    let data: Vec<Measurement<1, 1>> = (0..50)
        .map(|k| {
            let x = SVector::<f64, 1>::from_element(-2.0 - (k as f64 * 0.3).sin().abs());
            let u = SVector::<f64, 1>::from_element((k as f64 * 0.7).cos());
            Measurement { x, u, xdot: -x + u }
        })
        .collect();
    let grid = FuzzyGrid::new(vec![vec![-1.0, 0.0, 1.0]]).unwrap();
    match least_squares(&grid, &data, &[]) {
        Err(IdentifyError::InsufficientExcitation {
            rule: 2,
            samples: 0,
            ..
        }) => {}
        other => panic!("expected rule 2 to lack data, got {other:?}"),
    }
}

#[test]
fn pendulum_least_squares_has_table_3_1_structure() {
    let resolved = ResolvedScenario::load("pendulum-ls").unwrap();
    let InitialSource::LeastSquares { fits, samples } = &resolved.initial else {
        panic!("pendulum-ls identifies W(0)")
    };
    assert!(*samples >= 3, "at least n + m samples");
    assert_eq!(fits.len(), 4, "four rules as in Table 3-1");
    let grid = FuzzyGrid::new(resolved.config.operating_points.clone()).unwrap();
    let points: Vec<Vec<f64>> = (0..4).map(|i| grid.operating_point(i)).collect();
    assert_eq!(
        points,
        vec![
            vec![-2.0, -0.17],
            vec![-2.0, 0.17],
            vec![2.0, -0.17],
            vec![2.0, 0.17]
        ]
    );
    for fit in fits {
        // Rows (a11 a21) (a12 a22) (b1 b2): the kinematic column is exactly 1, 0, 0.
        assert_eq!((fit.w[0][1], fit.w[1][1], fit.w[2][1]), (1.0, 0.0, 0.0));
        // b1 is the input gain of eq. (22), a12 the linearized gravity term (≤ a, since sin θ/θ ≤ 1).
        assert!(
            (fit.w[2][0] / 2214.3 - 1.0).abs() < 0.05,
            "b1 = {}",
            fit.w[2][0]
        );
        assert!(
            fit.w[1][0] > 100.0 && fit.w[1][0] <= 149.3003 + 1e-6,
            "a12 = {}",
            fit.w[1][0]
        );
    }
}

#[test]
fn kinematic_rows_are_fixed_not_estimated() {
    let data: Vec<Measurement<2, 1>> = (0..200)
        .map(|k| {
            let t = k as f64 * 0.05;
            let x = SVector::<f64, 2>::new(t.sin(), (1.3 * t).cos());
            let u = SVector::<f64, 1>::from_element((0.7 * t).sin());
            // A noisy second row that least squares alone would not fit as [1, 0].
            Measurement {
                x,
                u,
                xdot: SVector::<f64, 2>::new(-x[1] + 2.0 * u[0], x[0] + 0.01 * (9.0 * t).sin()),
            }
        })
        .collect();
    let grid = FuzzyGrid::new(vec![vec![0.0], vec![0.0]]).unwrap();
    let fit = &least_squares(&grid, &data, &[Kinematic { row: 1, state: 0 }]).unwrap()[0];
    assert_eq!(
        (
            fit.model.a[(1, 0)],
            fit.model.a[(1, 1)],
            fit.model.b[(1, 0)]
        ),
        (1.0, 0.0, 0.0)
    );
    assert!((fit.model.a[(0, 1)] + 1.0).abs() < 1e-9 && (fit.model.b[(0, 0)] - 2.0).abs() < 1e-9);
}
