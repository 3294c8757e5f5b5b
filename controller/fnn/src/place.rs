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
/// of φ. Allocation-free; for n = 2 in closed form ([`ackermann_2x2`]), bit for bit the same.
pub fn ackermann<const N: usize>(
    a: &SMatrix<f64, N, N>,
    b: &SVector<f64, N>,
    characteristic: &[f64; N],
) -> Result<SMatrix<f64, 1, N>, PlaceError> {
    if N == 2 {
        let (a, b, c) = (a.as_slice(), b.as_slice(), characteristic.as_slice());
        let k = ackermann_2x2([a[0], a[1], a[2], a[3]], [b[0], b[1]], [c[0], c[1]])?;
        return Ok(SMatrix::from_column_slice(&k));
    }
    ackermann_matrices(a, b, characteristic)
}

/// [`ackermann`] with nalgebra's matrices, for any n: the reference of the closed form.
fn ackermann_matrices<const N: usize>(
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

/// Ackermann's formula for n = 2 on scalars, A column-major: C = [B, AB], its inverse by the
/// adjugate, φ(A) = (A + c₁I)A + c₀I. Each product and sum is the one nalgebra makes in the
/// matrix form, in the same order, zeros of the identity included (they fix the signs of
/// zero), so K is the same bit for bit.
pub fn ackermann_2x2(a: [f64; 4], b: [f64; 2], c: [f64; 2]) -> Result<[f64; 2], PlaceError> {
    if !(a.iter().chain(&b).all(|v| v.is_finite())) {
        return Err(PlaceError::NotFinite);
    }
    let ab = [a[0] * b[0] + a[2] * b[1], a[1] * b[0] + a[3] * b[1]];
    let determinant = b[0] * ab[1] - b[1] * ab[0];
    if determinant == 0.0 {
        return Err(PlaceError::Uncontrollable);
    }
    // Column-major C⁻¹ = [ab₁, −b₁; −ab₀, b₀]/det; K needs only its last row.
    let last_row = [-b[1] / determinant, b[0] / determinant];
    let column_sum = |m: &[f64; 4], j: usize| (0.0 + m[2 * j].abs()) + m[2 * j + 1].abs();
    let norm1 = |m: &[f64; 4]| 0.0f64.max(column_sum(m, 0)).max(column_sum(m, 1));
    let ctrb = [b[0], b[1], ab[0], ab[1]];
    if !clearly_conditioned(
        norm1(&ctrb),
        norm1(&[ab[1], b[1], ab[0], b[0]]),
        determinant,
    ) {
        let inverse = [
            ab[1] / determinant,
            last_row[0],
            -ab[0] / determinant,
            last_row[1],
        ];
        let condition = norm1(&ctrb) * norm1(&inverse);
        if !condition.is_finite() || condition > MAX_CONDITION {
            return Err(PlaceError::IllConditioned { condition });
        }
    }
    // Horner: φ = I·A + I·c₁, then φ·A + I·c₀; I's zeros multiply as nalgebra's do.
    let times_a = |m: [f64; 4]| {
        [
            m[0] * a[0] + m[2] * a[1],
            m[1] * a[0] + m[3] * a[1],
            m[0] * a[2] + m[2] * a[3],
            m[1] * a[2] + m[3] * a[3],
        ]
    };
    let plus_identity = |m: [f64; 4], c: f64| [m[0] + c, m[1] + 0.0 * c, m[2] + 0.0 * c, m[3] + c];
    let phi = plus_identity(
        times_a(plus_identity(times_a([1.0, 0.0, 0.0, 1.0]), c[1])),
        c[0],
    );
    Ok([
        last_row[0] * phi[0] + last_row[1] * phi[1],
        last_row[0] * phi[2] + last_row[1] * phi[3],
    ])
}

/// Whether ‖C‖₁‖C⁻¹‖₁ = `ctrb_norm` · `adjugate_norm` / |det| is surely at most
/// [`MAX_CONDITION`] as [`ackermann_2x2`] rounds it, without its divisions: every operand is
/// normal and far from overflow, and the product clears the bound by 1e-12, far beyond the few
/// roundings (2⁻⁵³ each) either way of computing it. Otherwise the caller computes it exactly.
fn clearly_conditioned(ctrb_norm: f64, adjugate_norm: f64, determinant: f64) -> bool {
    let normal = |v: f64| (1e-150..1e150).contains(&v);
    let det = determinant.abs();
    normal(ctrb_norm)
        && normal(adjugate_norm)
        && normal(det)
        && ctrb_norm * adjugate_norm <= MAX_CONDITION * (1.0 - 1e-12) * det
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

    /// Ok K's bits, or the error as it prints (the condition number to its last digit).
    fn outcome(k: Result<[f64; 2], PlaceError>) -> Result<[u64; 2], String> {
        k.map(|k| k.map(f64::to_bits)).map_err(|e| format!("{e:?}"))
    }

    #[test]
    fn the_closed_form_equals_the_matrices_bit_for_bit() {
        let c = DesiredPoles::real(&[-2.0, -1.5])
            .characteristic::<2>()
            .unwrap();
        let mut cases: Vec<([f64; 4], [f64; 2])> = crate::test_values(7, 6 * 4000)
            .chunks_exact(6)
            .map(|v| ([v[0], v[1], v[2], v[3]], [v[4], v[5]]))
            .collect();
        cases.extend([
            ([0.0, 1.0, 0.0, 0.0], [0.0, 1.0]),      // uncontrollable: AB ∥ B
            ([-1.0, 0.0, 0.0, -2.0], [1.0, 0.0]),    // the same, diagonal A
            ([0.0, 1.0, 87.3, 0.0], [2213.9, 0.0]),  // Table 3-1's rule 1
            ([0.0, 1.0, 1e-9, 0.0], [1.0, 1e-9]),    // ill-conditioned
            ([-0.0, 1.0, -0.0, -0.0], [1.0, -0.0]),  // signed zeros
            ([f64::NAN, 1.0, 0.0, 0.0], [1.0, 0.0]), // not finite
            ([0.0, 1.0, 0.0, 0.0], [f64::INFINITY, 0.0]),
        ]);
        // C = diag(1, s) has condition 1/s: the refusal bound 1e12 straddled ulp by ulp and
        // beyond the 1e-12 margin of the check without divisions.
        let near_bound = |k: i32| 1e-12 * (1.0 + f64::from(k) * f64::EPSILON);
        let spread = |k: i32| 1e-12 * (1.0 + f64::from(k) * 1e-13);
        for s in (-2000..=2000).flat_map(|k| [near_bound(k), spread(k)]) {
            cases.push(([0.0, s, 0.0, 0.0], [1.0, 0.0]));
            cases.push(([0.0, -1.0 / s, 0.0, 0.0], [-s, 0.0]));
        }
        let (mut placed, mut refused) = (0, 0);
        for (a, b) in cases {
            let closed = ackermann_2x2(a, b, c);
            let matrices = ackermann_matrices(
                &SMatrix::<f64, 2, 2>::from_column_slice(&a),
                &SVector::<f64, 2>::from_column_slice(&b),
                &c,
            )
            .map(|k| [k[0], k[1]]);
            match closed {
                Ok(_) => placed += 1,
                Err(_) => refused += 1,
            }
            assert_eq!(outcome(closed), outcome(matrices), "A = {a:?}, B = {b:?}");
        }
        assert!(
            placed > 5000 && refused > 5000,
            "{placed} placed, {refused} refused"
        );
    }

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
