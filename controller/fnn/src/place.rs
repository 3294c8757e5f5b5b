//! Pole placement for SISO (A, B) by Ackermann's formula.

use nalgebra::{SMatrix, SVector};

/// Desired closed-loop poles: real poles plus complex-conjugate pairs (re, im).
#[derive(Debug, Clone, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct DesiredPoles {
    /// Real poles.
    pub real: Vec<f64>,
    /// Complex-conjugate pairs (re, im), each two poles.
    pub pairs: Vec<(f64, f64)>,
}

impl DesiredPoles {
    /// Real poles only.
    pub fn real(poles: &[f64]) -> Self {
        Self {
            real: poles.to_vec(),
            pairs: Vec::new(),
        }
    }

    /// How many poles (a pair counts two).
    pub fn count(&self) -> usize {
        self.real.len() + 2 * self.pairs.len()
    }

    /// Monic characteristic polynomial Π (s − p), coefficients from s⁰ up to s^(n−1).
    pub fn characteristic<const N: usize>(&self) -> Result<[f64; N], PlaceError> {
        if self.count() != N {
            return Err(PlaceError::PoleCount {
                given: self.count(),
                states: N,
            });
        }
        let mut poly = vec![1.0]; // ascending powers
        let mut multiply = |factor: &[f64]| {
            let mut next = vec![0.0; poly.len() + factor.len() - 1];
            for (i, p) in poly.iter().enumerate() {
                for (j, f) in factor.iter().enumerate() {
                    next[i + j] += p * f;
                }
            }
            poly = next;
        };
        for &p in &self.real {
            multiply(&[-p, 1.0]);
        }
        for &(re, im) in &self.pairs {
            multiply(&[re * re + im * im, -2.0 * re, 1.0]);
        }
        let mut coeffs = [0.0; N];
        coeffs.copy_from_slice(&poly[..N]);
        Ok(coeffs)
    }
}

/// Why a gain could not be placed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PlaceError {
    #[error("{given} desired poles for {states} states")]
    /// The pole count is not the state count.
    PoleCount {
        /// Poles given.
        given: usize,
        /// States.
        states: usize,
    },
    #[error("(A, B) is uncontrollable: the controllability matrix is singular")]
    /// The controllability matrix is singular.
    Uncontrollable,
    #[error("(A, B) is ill-conditioned: controllability matrix condition ≈ {condition:.3e}")]
    /// The controllability matrix is too ill-conditioned to invert.
    IllConditioned {
        /// Its condition number.
        condition: f64,
    },
    #[error("(A, B) has non-finite entries")]
    /// (A, B) has non-finite entries.
    NotFinite,
}

/// Condition number (1-norm estimate) above which a placement is refused.
pub const MAX_CONDITION: f64 = 1e12;

fn norm1<const N: usize>(m: &SMatrix<f64, N, N>) -> f64 {
    m.column_iter().map(|c| c.abs().sum()).fold(0.0, f64::max)
}

/// Ackermann's formula K = e_nᵀ C⁻¹ φ(A), C = [B, AB, …, A^(n−1)B]; eig(A − BK) are the roots
/// of φ. Allocation-free.
pub fn ackermann<const N: usize>(
    a: &SMatrix<f64, N, N>,
    b: &SVector<f64, N>,
    characteristic: &[f64; N],
) -> Result<SMatrix<f64, 1, N>, PlaceError> {
    if !(a.iter().chain(b.iter()).all(|v| v.is_finite())) {
        return Err(PlaceError::NotFinite);
    }
    let mut ctrb = SMatrix::<f64, N, N>::zeros();
    let mut column = *b;
    for j in 0..N {
        ctrb.set_column(j, &column);
        column = a * column;
    }
    let inverse = ctrb.try_inverse().ok_or(PlaceError::Uncontrollable)?;
    let condition = norm1(&ctrb) * norm1(&inverse);
    let last_row = inverse.row(N - 1).into_owned();
    if !condition.is_finite() || condition > MAX_CONDITION {
        return Err(PlaceError::IllConditioned { condition });
    }
    // φ(A) = A^n + c_{n-1} A^{n-1} + … + c_0 I by Horner's rule.
    let mut phi = SMatrix::<f64, N, N>::identity();
    for j in (0..N).rev() {
        phi = phi * a + SMatrix::<f64, N, N>::identity() * characteristic[j];
    }
    Ok(last_row * phi)
}

/// Places poles each time the model changes; when a placement fails it keeps the last good K
/// and counts the event.
#[derive(Debug, Clone)]
pub struct Placer<const N: usize> {
    characteristic: [f64; N],
    gain: SMatrix<f64, 1, N>,
    has_gain: bool,
    failures: u64,
    placements: u64,
}

impl<const N: usize> Placer<N> {
    /// A placer for these poles (N of them).
    pub fn new(poles: &DesiredPoles) -> Result<Self, PlaceError> {
        Ok(Self {
            characteristic: poles.characteristic::<N>()?,
            gain: SMatrix::zeros(),
            has_gain: false,
            failures: 0,
            placements: 0,
        })
    }

    /// Redesigns K for (A, B); on failure the previous K stays. Returns the current K.
    pub fn update(
        &mut self,
        a: &SMatrix<f64, N, N>,
        b: &SVector<f64, N>,
    ) -> Result<&SMatrix<f64, 1, N>, PlaceError> {
        match ackermann(a, b, &self.characteristic) {
            Ok(k) => {
                self.gain = k;
                self.has_gain = true;
                self.placements += 1;
                Ok(&self.gain)
            }
            Err(e) => {
                self.failures += 1;
                Err(e)
            }
        }
    }

    /// The gain last placed.
    pub fn gain(&self) -> &SMatrix<f64, 1, N> {
        &self.gain
    }

    /// Whether any placement succeeded yet.
    pub fn has_gain(&self) -> bool {
        self.has_gain
    }

    /// Placements refused (uncontrollable or ill-conditioned) so far.
    pub fn failures(&self) -> u64 {
        self.failures
    }

    /// Placements made so far.
    pub fn placements(&self) -> u64 {
        self.placements
    }
}

/// [`ackermann`] for a state count known only at run time (row-major A, B as a column).
pub fn place_rows(a: &[f64], b: &[f64], poles: &DesiredPoles) -> Result<Vec<f64>, PlaceError> {
    let n = b.len();
    crate::with_states!(n, N => {
        let a = SMatrix::<f64, N, N>::from_row_slice(a);
        let b = SVector::<f64, N>::from_column_slice(b);
        ackermann(&a, &b, &poles.characteristic::<N>()?).map(|k| k.iter().copied().collect())
    }, else Err(PlaceError::PoleCount { given: poles.count(), states: n }))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn uncontrollable_pair_keeps_last_gain() {
        let mut placer = Placer::<2>::new(&DesiredPoles::real(&[-2.0, -1.5])).unwrap();
        let a = SMatrix::<f64, 2, 2>::new(0.0, 1.0, 0.0, 0.0);
        let b = SVector::<f64, 2>::new(0.0, 1.0);
        let good = *placer.update(&a, &b).unwrap();
        let stuck = SMatrix::<f64, 2, 2>::new(-1.0, 0.0, 0.0, -2.0);
        let bad_b = SVector::<f64, 2>::new(1.0, 0.0);
        assert!(placer.update(&stuck, &bad_b).is_err());
        assert_eq!(placer.gain(), &good);
        assert_eq!(placer.failures(), 1);
    }

    #[test]
    fn complex_pairs_give_the_right_polynomial() {
        let poles = DesiredPoles {
            real: vec![-1.0],
            pairs: vec![(-1.0, 2.0)],
        };
        // (s + 1)(s² + 2s + 5) = s³ + 3s² + 7s + 5
        assert_eq!(poles.characteristic::<3>().unwrap(), [5.0, 7.0, 3.0]);
    }
}
