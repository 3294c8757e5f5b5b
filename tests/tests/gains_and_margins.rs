//! Pole placement and the analytic delay margin against SPEC.md section 4.

use fnn::margin::{delay_margin, loop_gain};
use fnn::place::{place_rows, DesiredPoles};
use hil::budget::design_loop;
use hil::ResolvedScenario;
use hil_tests::Rng;
use nalgebra::{Complex, DMatrix, DVector};

fn rel(x: f64, reference: f64) -> f64 {
    ((x - reference) / reference).abs()
}

#[test]
fn pendulum_gain_for_poles_minus_2_and_minus_1_5() {
    let design = design_loop(&ResolvedScenario::load("pendulum").unwrap()).unwrap();
    assert!(
        rel(design.gain[0], 0.0015806) < 5e-5,
        "k_theta_dot = {}",
        design.gain[0]
    );
    assert!(
        rel(design.gain[1], 0.068780) < 5e-5,
        "k_theta = {}",
        design.gain[1]
    );
}

#[test]
fn msd_gain_for_poles_minus_2_and_minus_1_5() {
    let design = design_loop(&ResolvedScenario::load("msd").unwrap()).unwrap();
    assert!(
        (design.gain[0] - 3.5).abs() < 1e-9 && (design.gain[1] - 2.98).abs() < 1e-9,
        "{:?}",
        design.gain
    );
}

#[test]
fn closed_loop_eigenvalues_are_the_requested_poles() {
    let mut rng = Rng::new(7);
    for n in 1..=4 {
        for _ in 0..40 {
            let a: Vec<f64> = (0..n * n).map(|_| rng.uniform(-2.0, 2.0)).collect();
            let b: Vec<f64> = (0..n).map(|_| rng.uniform(-2.0, 2.0)).collect();
            let mut poles: Vec<f64> = (0..n)
                .map(|i| -0.5 - i as f64 * 0.7 - rng.uniform(0.0, 0.3))
                .collect();
            let gain = match place_rows(&a, &b, &DesiredPoles::real(&poles)) {
                Ok(k) => k,
                Err(_) => continue, // an ill-conditioned draw is refused, which place's own tests cover
            };
            let am = DMatrix::from_row_slice(n, n, &a);
            let closed =
                am - DVector::from_column_slice(&b) * DVector::from_column_slice(&gain).transpose();
            let mut eig: Vec<f64> = closed.complex_eigenvalues().iter().map(|e| e.re).collect();
            let imag: f64 = closed
                .complex_eigenvalues()
                .iter()
                .map(|e| e.im.abs())
                .fold(0.0, f64::max);
            eig.sort_by(f64::total_cmp);
            poles.sort_by(f64::total_cmp);
            for (e, p) in eig.iter().zip(&poles) {
                assert!(
                    (e - p).abs() < 1e-9 && imag < 1e-9,
                    "n={n}: eig {eig:?} vs poles {poles:?}"
                );
            }
        }
    }
}

#[test]
fn complex_pole_pairs_are_placed() {
    let a = [0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 1.0, -2.0, 0.5];
    let b = [0.0, 0.0, 1.0];
    let poles = DesiredPoles {
        real: vec![-3.0],
        pairs: vec![(-1.0, 2.0)],
    };
    let gain = place_rows(&a, &b, &poles).unwrap();
    let closed = DMatrix::from_row_slice(3, 3, &a)
        - DVector::from_column_slice(&b) * DVector::from_column_slice(&gain).transpose();
    let eig = closed.complex_eigenvalues();
    for want in [
        Complex::new(-3.0, 0.0),
        Complex::new(-1.0, 2.0),
        Complex::new(-1.0, -2.0),
    ] {
        assert!(
            eig.iter().any(|e| (e - want).norm() < 1e-9),
            "{eig:?} lacks {want}"
        );
    }
}

/// At τ = DM the characteristic equation 1 + L(jω) e^{−jωτ} = 0 holds at the crossover.
fn assert_is_a_root(resolved: &str) {
    let design = design_loop(&ResolvedScenario::load(resolved).unwrap()).unwrap();
    let c = design.margin.critical.unwrap();
    let n = design.gain.len();
    let l = loop_gain(
        &DMatrix::from_row_slice(n, n, &design.a),
        &DVector::from_column_slice(&design.b),
        &DVector::from_column_slice(&design.gain),
        c.omega_rad_s,
    )
    .unwrap();
    let residual =
        Complex::new(1.0, 0.0) + l * Complex::from_polar(1.0, -c.omega_rad_s * c.delay_margin_s);
    assert!(
        residual.norm() < 1e-9,
        "{resolved}: |1 + L e^(-jwt)| = {}",
        residual.norm()
    );
}

#[test]
fn pendulum_delay_margin() {
    let design = design_loop(&ResolvedScenario::load("pendulum").unwrap()).unwrap();
    let c = design.margin.critical.expect("a gain crossover");
    assert!(design.margin.closed_loop_stable);
    assert!(
        rel(c.delay_margin_s, 0.022968) < 1e-4,
        "DM = {}",
        c.delay_margin_s
    );
    assert!(
        rel(c.omega_rad_s, 1.768) < 1e-3,
        "crossover = {}",
        c.omega_rad_s
    );
    assert!(
        rel(c.phase_margin_rad, 0.0406) < 2e-3,
        "PM = {}",
        c.phase_margin_rad
    );
    assert_is_a_root("pendulum");
}

#[test]
fn msd_delay_margin() {
    let design = design_loop(&ResolvedScenario::load("msd").unwrap()).unwrap();
    let c = design.margin.critical.expect("a gain crossover");
    assert!(
        rel(c.delay_margin_s, 0.37165) < 1e-4,
        "DM = {}",
        c.delay_margin_s
    );
    assert!(
        rel(c.omega_rad_s, 3.602) < 1e-3,
        "crossover = {}",
        c.omega_rad_s
    );
    assert!(
        rel(c.phase_margin_rad, 1.339) < 1e-3,
        "PM = {}",
        c.phase_margin_rad
    );
    assert_is_a_root("msd");
}

#[test]
fn no_crossing_means_no_margin() {
    // ẋ = −x + u with u = −0.5 x: |L(jω)| = 0.5/|jω + 1| < 1 everywhere.
    let m = delay_margin(
        &DMatrix::from_element(1, 1, -1.0),
        &DVector::from_element(1, 1.0),
        &DVector::from_element(1, 0.5),
    )
    .unwrap();
    assert!(m.critical.is_none() && m.crossings.is_empty());
    assert!(m.closed_loop_stable);
}

#[test]
fn smallest_margin_over_several_crossings() {
    // A lightly damped mode makes |L| cross 1 three times; the margin is the smallest PM/ω.
    let a = DMatrix::from_row_slice(2, 2, &[0.0, 1.0, -100.0, -0.2]);
    let b = DVector::from_column_slice(&[0.0, 1.0]);
    let k = DVector::from_column_slice(&[-95.0, 1.0]);
    let m = delay_margin(&a, &b, &k).unwrap();
    assert!(m.crossings.len() >= 2, "{:?}", m.crossings);
    let smallest = m
        .crossings
        .iter()
        .map(|c| c.delay_margin_s)
        .fold(f64::INFINITY, f64::min);
    assert_eq!(m.delay_margin_s(), Some(smallest));
}
