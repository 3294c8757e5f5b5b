//! Least-squares initialization of the local models, eq. (5)-(7), weighted by μ_i.

use nalgebra::{DMatrix, SMatrix, SVector};

use crate::fuzzy::FuzzyGrid;
use crate::model::LocalModel;

/// A known derivative-chain row: ẋ_row = x_state exactly (Tables 3-1 and 3-2 show 1 and 0 there).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct Kinematic {
    /// The row of A (the derivative ẋ_row).
    pub row: usize,
    /// The state it equals.
    pub state: usize,
}

impl Kinematic {
    /// Writes the known row into a local model.
    pub fn impose<const N: usize, const M: usize>(&self, model: &mut LocalModel<N, M>) {
        for j in 0..N {
            model.a[(self.row, j)] = if j == self.state { 1.0 } else { 0.0 };
        }
        for j in 0..M {
            model.b[(self.row, j)] = 0.0;
        }
    }
}

/// One excitation sample (x_k, u_k, ẋ_k): a row of Θ and of Y, eq. (6)-(7).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Measurement<const N: usize, const M: usize> {
    /// The state x.
    pub x: SVector<f64, N>,
    /// The input u.
    pub u: SVector<f64, M>,
    /// The measured derivative ẋ.
    pub xdot: SVector<f64, N>,
}

/// Why least squares cannot produce a model.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum IdentifyError {
    #[error(
        "not enough excitation for rule {rule} at {point:?}: {samples} samples fire it (weight {weight:.3}), \
         the weighted regressor has rank {rank} of {needed}; excite the plant near this operating point or \
         remove the point"
    )]
    /// A rule's weighted regressor is rank-deficient.
    InsufficientExcitation {
        /// The rule, from 1.
        rule: usize,
        /// Its operating point.
        point: Vec<f64>,
        /// Samples that fire it.
        samples: usize,
        /// Their total membership weight.
        weight: f64,
        /// The weighted regressor's rank.
        rank: usize,
        /// The rank a fit needs (n + m).
        needed: usize,
    },
    #[error("the excitation data hold no samples")]
    /// No samples.
    NoData,
    #[error("sample {index} is not finite")]
    /// A sample holds NaN or infinity.
    NotFinite {
        /// The sample.
        index: usize,
    },
    #[error("the grid has {premises} premise variables but the states are {states}")]
    /// The grid's premise count is not the state count.
    PremiseCount {
        /// Premise variables of the grid.
        premises: usize,
        /// States of the data.
        states: usize,
    },
    #[error("kinematic row {row} -> state {state} is outside the {states} states")]
    /// A kinematic row names a state outside the plant.
    KinematicOutOfRange {
        /// The row.
        row: usize,
        /// The state.
        state: usize,
        /// The state count.
        states: usize,
    },
}

/// The fit of one rule, with its residual.
#[derive(Debug, Clone, PartialEq)]
pub struct RuleFit<const N: usize, const M: usize> {
    /// The fitted (A_i, B_i).
    pub model: LocalModel<N, M>,
    /// μ-weighted RMS of Θ W_i − Y over the samples, per state derivative.
    pub residual_rms: SVector<f64, N>,
    /// Samples that fire the rule.
    pub samples: usize,
    /// Their total membership weight.
    pub weight: f64,
}

/// Relative singular-value floor below which the weighted regressor counts as rank deficient.
const RANK_TOLERANCE: f64 = 1e-9;

/// W_i(0) = (Θᵀ Λ_i Θ)⁻¹ Θᵀ Λ_i Y for each rule, Λ_i = diag(μ_i(x_k)), eq. (5). Rows named in
/// `kinematic` are fixed instead of estimated.
#[allow(
    clippy::too_many_lines,
    reason = "the weighted least-squares fit of eq. (5) per rule, with its rank test, as one algorithm"
)]
pub fn least_squares<const N: usize, const M: usize>(
    grid: &FuzzyGrid,
    data: &[Measurement<N, M>],
    kinematic: &[Kinematic],
) -> Result<Vec<RuleFit<N, M>>, IdentifyError> {
    if grid.premises() != N {
        return Err(IdentifyError::PremiseCount {
            premises: grid.premises(),
            states: N,
        });
    }
    if let Some(k) = kinematic.iter().find(|k| k.row >= N || k.state >= N) {
        return Err(IdentifyError::KinematicOutOfRange {
            row: k.row,
            state: k.state,
            states: N,
        });
    }
    if data.is_empty() {
        return Err(IdentifyError::NoData);
    }
    if let Some(index) = data.iter().position(|d| {
        !(d.x
            .iter()
            .chain(d.u.iter())
            .chain(d.xdot.iter())
            .all(|v| v.is_finite()))
    }) {
        return Err(IdentifyError::NotFinite { index });
    }
    let p = N + M;
    let rules = grid.rules();
    let mut mu = vec![0.0; rules];
    let mut memberships = vec![0.0; grid.points()];
    let mut normal = vec![DMatrix::<f64>::zeros(p, p); rules];
    let mut rhs = vec![DMatrix::<f64>::zeros(p, N); rules];
    let mut counts = vec![0usize; rules];
    let mut weights = vec![0.0; rules];
    // Column scaling keeps the rank test meaningful when states and inputs differ by decades.
    let mut scale = vec![0.0f64; p];
    for d in data {
        for (s, v) in scale.iter_mut().zip(d.x.iter().chain(d.u.iter())) {
            *s = s.max(v.abs());
        }
    }
    let scale: Vec<f64> = scale
        .into_iter()
        .map(|s| if s > 0.0 { s } else { 1.0 })
        .collect();
    for d in data {
        grid.firing_strengths(d.x.as_slice(), &mut memberships, &mut mu);
        let r = DMatrix::from_iterator(
            p,
            1,
            d.x.iter().chain(d.u.iter()).zip(&scale).map(|(v, s)| v / s),
        );
        let y = DMatrix::from_iterator(1, N, d.xdot.iter().copied());
        for i in 0..rules {
            if mu[i] > 0.0 {
                normal[i] += &r * r.transpose() * mu[i];
                rhs[i] += &r * &y * mu[i];
                counts[i] += 1;
                weights[i] += mu[i];
            }
        }
    }
    let mut fits = Vec::with_capacity(rules);
    for i in 0..rules {
        let svd = normal[i].clone().svd(true, true);
        let largest = svd.singular_values.max();
        let rank = svd
            .singular_values
            .iter()
            .filter(|&&s| s > RANK_TOLERANCE * largest && s > 0.0)
            .count();
        if rank < p || counts[i] < p {
            return Err(IdentifyError::InsufficientExcitation {
                rule: i + 1,
                point: grid.operating_point(i),
                samples: counts[i],
                weight: weights[i],
                rank,
                needed: p,
            });
        }
        let w_scaled = svd
            .solve(&rhs[i], 0.0)
            .expect("SVD was computed with both factors");
        let mut model = LocalModel::<N, M> {
            a: SMatrix::from_fn(|row, col| w_scaled[(col, row)] / scale[col]),
            b: SMatrix::from_fn(|row, col| w_scaled[(N + col, row)] / scale[N + col]),
        };
        for k in kinematic {
            k.impose(&mut model);
        }
        fits.push(RuleFit {
            residual_rms: SVector::zeros(),
            model,
            samples: counts[i],
            weight: weights[i],
        });
    }
    for d in data {
        grid.firing_strengths(d.x.as_slice(), &mut memberships, &mut mu);
        for (fit, &m) in fits.iter_mut().zip(&mu) {
            let e = fit.model.a * d.x + fit.model.b * d.u - d.xdot;
            fit.residual_rms += e.component_mul(&e) * m;
        }
    }
    for fit in &mut fits {
        fit.residual_rms = (fit.residual_rms / fit.weight).map(f64::sqrt);
    }
    Ok(fits)
}

/// A rule's fit with dimension-free types, for callers that learn n at run time.
#[derive(Debug, Clone, PartialEq)]
pub struct RuleFitRows {
    /// W_i(0) row by row (Table 3-1 layout).
    pub w: Vec<Vec<f64>>,
    /// μ-weighted RMS residual per state derivative.
    pub residual_rms: Vec<f64>,
    /// Samples that fire the rule.
    pub samples: usize,
    /// Their total membership weight.
    pub weight: f64,
}

/// [`least_squares`] for one input and a state count known only at run time. Each sample is
/// (x, u, ẋ).
pub fn least_squares_rows(
    grid: &FuzzyGrid,
    data: &[(Vec<f64>, f64, Vec<f64>)],
    kinematic: &[Kinematic],
) -> Result<Vec<RuleFitRows>, IdentifyError> {
    let states = grid.premises();
    crate::with_states!(states, N => {
        let typed: Vec<Measurement<N, 1>> = data
            .iter()
            .map(|(x, u, xdot)| Measurement {
                x: SVector::from_iterator(x.iter().copied()),
                u: SVector::<f64, 1>::from_element(*u),
                xdot: SVector::from_iterator(xdot.iter().copied()),
            })
            .collect();
        least_squares::<N, 1>(grid, &typed, kinematic).map(|fits| {
            fits.into_iter()
                .map(|f| RuleFitRows {
                    w: f.model.w_rows(),
                    residual_rms: f.residual_rms.iter().copied().collect(),
                    samples: f.samples,
                    weight: f.weight,
                })
                .collect()
        })
    }, else Err(IdentifyError::PremiseCount { premises: states, states: crate::MAX_STATES }))
}

/// Position, rate and acceleration of a sampled signal by a local quadratic fit over 2m + 1
/// samples (Savitzky-Golay): the rig's θ̇ and θ̈ from its measured θ (thesis 3.4, step (2)).
/// Only the samples with a full window, m..len−m, get an estimate.
pub fn differentiate(readings: &[f64], period_s: f64, half_width: usize) -> Vec<[f64; 3]> {
    let m = half_width as i64;
    if readings.len() < 2 * half_width + 1 || half_width == 0 {
        return Vec::new();
    }
    let count = (2 * m + 1) as f64;
    let s2: f64 = (-m..=m).map(|j| (j * j) as f64).sum();
    let mean_j2 = s2 / count;
    let s4: f64 = (-m..=m).map(|j| ((j * j) as f64 - mean_j2).powi(2)).sum();
    (half_width..readings.len() - half_width)
        .map(|k| {
            let window = &readings[k - half_width..=k + half_width];
            let (mut sum, mut first, mut second) = (0.0, 0.0, 0.0);
            for (y, j) in window.iter().zip(-m..=m) {
                let j = j as f64;
                sum += y;
                first += j * y;
                second += (j * j - mean_j2) * y;
            }
            let c1 = first / s2;
            let c2 = second / s4;
            let c0 = sum / count - c2 * mean_j2;
            [c0, c1 / period_s, 2.0 * c2 / (period_s * period_s)]
        })
        .collect()
}

#[cfg(test)]
mod differentiate_tests {
    use super::differentiate;

    #[test]
    fn a_parabola_is_differentiated_exactly() {
        let h = 1e-3;
        let y: Vec<f64> = (0..100)
            .map(|k| {
                let t = k as f64 * h;
                0.2 - 3.0 * t + 40.0 * t * t
            })
            .collect();
        let d = differentiate(&y, h, 7);
        assert_eq!(d.len(), 100 - 14);
        for (i, [p, v, a]) in d.iter().enumerate() {
            let t = (i + 7) as f64 * h;
            assert!((p - (0.2 - 3.0 * t + 40.0 * t * t)).abs() < 1e-12);
            assert!((v - (-3.0 + 80.0 * t)).abs() < 1e-9, "{v}");
            assert!((a - 80.0).abs() < 1e-6, "{a}");
        }
    }
}
