//! Analytic delay margin of the design loop, the bound thesis section 2.4 leaves as future work.

use nalgebra::{Complex, DMatrix, DVector};

/// One gain crossover |L(jω)| = 1 of L(s) = K (sI − A)⁻¹ B.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Crossing {
    /// Crossover frequency ω, rad/s.
    pub omega_rad_s: f64,
    /// π + ∠L(jω), wrapped to [0, 2π).
    pub phase_margin_rad: f64,
    /// Phase margin / crossover frequency.
    pub delay_margin_s: f64,
}

/// The delay margin and every crossing it was taken from.
#[derive(Debug, Clone, PartialEq)]
pub struct DelayMargin {
    /// The smallest over all crossings; `None` when |L| never crosses 1 (no finite delay
    /// destabilizes through the loop gain).
    pub critical: Option<Crossing>,
    /// Every crossing, by frequency.
    pub crossings: Vec<Crossing>,
    /// Whether A − BK is Hurwitz (the margin means something only then).
    pub closed_loop_stable: bool,
}

impl DelayMargin {
    /// The delay margin, s: the critical crossing's.
    pub fn delay_margin_s(&self) -> Option<f64> {
        self.critical.map(|c| c.delay_margin_s)
    }
}

/// Why the margin cannot be computed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MarginError {
    #[error("A is {rows}x{cols}, B has {b} rows and K has {k} columns: dimensions disagree")]
    /// The matrices' dimensions disagree.
    Dimension {
        /// Rows of A.
        rows: usize,
        /// Columns of A.
        cols: usize,
        /// Rows of B.
        b: usize,
        /// Columns of K.
        k: usize,
    },
    #[error("the loop has a pole on the imaginary axis at ω = {omega} rad/s")]
    /// The open loop has a pole on the imaginary axis.
    PoleOnAxis {
        /// Where, rad/s.
        omega: f64,
    },
}

const OMEGA_MIN: f64 = 1e-6;
const OMEGA_MAX: f64 = 1e6;
const POINTS_PER_DECADE: usize = 400;

/// L(jω) = K (jωI − A)⁻¹ B.
pub fn loop_gain(
    a: &DMatrix<f64>,
    b: &DVector<f64>,
    k: &DVector<f64>,
    omega: f64,
) -> Option<Complex<f64>> {
    let n = a.nrows();
    let m = DMatrix::<Complex<f64>>::from_fn(n, n, |i, j| {
        let diag = if i == j {
            Complex::new(0.0, omega)
        } else {
            Complex::new(0.0, 0.0)
        };
        diag - Complex::new(a[(i, j)], 0.0)
    });
    let rhs = DVector::<Complex<f64>>::from_fn(n, |i, _| Complex::new(b[i], 0.0));
    let v = m.lu().solve(&rhs)?;
    Some(v.iter().zip(k.iter()).map(|(vi, ki)| vi * *ki).sum())
}

/// Delay margin of u = −K x on ẋ = A x + B u: PM/ω_c, the smallest over all gain crossings.
pub fn delay_margin(
    a: &DMatrix<f64>,
    b: &DVector<f64>,
    k: &DVector<f64>,
) -> Result<DelayMargin, MarginError> {
    let n = a.nrows();
    if a.ncols() != n || b.len() != n || k.len() != n {
        return Err(MarginError::Dimension {
            rows: n,
            cols: a.ncols(),
            b: b.len(),
            k: k.len(),
        });
    }
    let excess = |omega: f64| -> Result<f64, MarginError> {
        loop_gain(a, b, k, omega)
            .map(|l| l.norm().ln())
            .ok_or(MarginError::PoleOnAxis { omega })
    };
    let decades = (OMEGA_MAX / OMEGA_MIN).log10();
    let points = (decades * POINTS_PER_DECADE as f64) as usize;
    let omega_at = |i: usize| OMEGA_MIN * 10f64.powf(decades * i as f64 / points as f64);
    let mut crossings = Vec::new();
    let mut prev_omega = omega_at(0);
    let mut prev = excess(prev_omega)?;
    for i in 1..=points {
        let omega = omega_at(i);
        let value = excess(omega)?;
        if prev == 0.0 || prev.signum() != value.signum() {
            let (mut lo, mut hi, lo_value) = (prev_omega, omega, prev);
            for _ in 0..200 {
                let mid = (lo * hi).sqrt();
                if excess(mid)?.signum() == lo_value.signum() && lo_value != 0.0 {
                    lo = mid;
                } else {
                    hi = mid;
                }
                if hi / lo - 1.0 < 1e-15 {
                    break;
                }
            }
            let omega_c = (lo * hi).sqrt();
            let l =
                loop_gain(a, b, k, omega_c).ok_or(MarginError::PoleOnAxis { omega: omega_c })?;
            let phase_margin_rad =
                (std::f64::consts::PI + l.arg()).rem_euclid(2.0 * std::f64::consts::PI);
            crossings.push(Crossing {
                omega_rad_s: omega_c,
                phase_margin_rad,
                delay_margin_s: phase_margin_rad / omega_c,
            });
        }
        prev = value;
        prev_omega = omega;
    }
    let critical = crossings
        .iter()
        .copied()
        .min_by(|x, y| x.delay_margin_s.total_cmp(&y.delay_margin_s));
    let closed = a - b * k.transpose();
    let closed_loop_stable = closed.complex_eigenvalues().iter().all(|e| e.re < 0.0);
    Ok(DelayMargin {
        critical,
        crossings,
        closed_loop_stable,
    })
}
