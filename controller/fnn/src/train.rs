//! Dynamic optimal training of the weighting matrices, eq. (13)-(20).

use nalgebra::SVector;

use crate::identify::Kinematic;
use crate::model::{cost_of, Fnn, LocalModel};

/// How one training step is shared among the rules.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum StepWeighting {
    /// The thesis: every W_i takes the same step, eq. (20).
    #[default]
    Uniform,
    /// Each W_i steps along its own gradient ∂J/∂W_i = μ_i R E/(mn).
    Membership,
}

impl StepWeighting {
    /// The names the weightings go by in scenarios and on command lines.
    pub const NAMES: [&'static str; 2] = ["uniform", "membership"];
}

impl std::str::FromStr for StepWeighting {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "uniform" => Ok(Self::Uniform),
            "membership" => Ok(Self::Membership),
            other => Err(format!(
                "no step weighting `{other}` (uniform or membership)"
            )),
        }
    }
}

/// Stopping rule and variant of the training.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct TrainConfig {
    /// Relative change of W_i below which iteration stops (the thesis's e2).
    pub e2: f64,
    /// Iterations per training pass at most.
    pub max_iterations: usize,
    /// Uniform (eq. 20) or membership-weighted steps.
    pub weighting: StepWeighting,
}

impl Default for TrainConfig {
    fn default() -> Self {
        Self {
            e2: 1e-6,
            max_iterations: 4,
            weighting: StepWeighting::Uniform,
        }
    }
}

/// What one call of [`train`] did.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TrainOutcome {
    /// Iterations run.
    pub iterations: usize,
    /// J before, eq. (13).
    pub cost_before: f64,
    /// J after.
    pub cost_after: f64,
}

/// Coefficients of J_{k+1} − J_k = aβ² + bβ, eq. (16)-(18), for the uniform step.
pub fn cost_change_coefficients<const N: usize, const M: usize>(
    x: &SVector<f64, N>,
    u: &SVector<f64, M>,
    error: &SVector<f64, N>,
) -> (f64, f64) {
    let mn = (M * N) as f64;
    let rtr = x.norm_squared() + u.norm_squared();
    let eet = error.norm_squared();
    let a = 0.5 * mn.powi(-3) * rtr * eet * rtr;
    let b = -mn.powi(-2) * rtr * eet;
    (a, b)
}

/// Optimal learning rate, eq. (19): β_opt = −b/(2a) = mn/(RᵀR).
pub fn optimal_rate<const N: usize, const M: usize>(
    x: &SVector<f64, N>,
    u: &SVector<f64, M>,
) -> f64 {
    let rtr = x.norm_squared() + u.norm_squared();
    if rtr > 0.0 {
        (M * N) as f64 / rtr
    } else {
        0.0
    }
}

/// One update W_i ← W_i − β_i R E/(mn), eq. (20), with β_i = β (uniform) or β μ_i
/// (membership). Rows fixed by kinematics are left alone. Returns max_i ‖ΔW_i‖/‖W_i‖.
pub fn step<const N: usize, const M: usize>(
    fnn: &mut Fnn<N, M>,
    x: &SVector<f64, N>,
    u: &SVector<f64, M>,
    xdot: &SVector<f64, N>,
    beta: f64,
    weighting: StepWeighting,
    kinematic: &[Kinematic],
) -> f64 {
    let residual = fnn.output(x, u) - xdot;
    step_from_residual(fnn, x, u, residual, beta, weighting, kinematic).0
}

/// [`step`] from the residual ẋ_f − ẋ at the current weights, when the caller has it; also
/// returns the inference (A_f, B_f) at the updated weights, summed as [`Fnn::inferred`] does.
fn step_from_residual<const N: usize, const M: usize>(
    fnn: &mut Fnn<N, M>,
    x: &SVector<f64, N>,
    u: &SVector<f64, M>,
    error: SVector<f64, N>,
    beta: f64,
    weighting: StepWeighting,
    kinematic: &[Kinematic],
) -> (f64, LocalModel<N, M>) {
    // Rows fixed by kinematics carry no error. Selected row by row, not stored through the row
    // index: a store to an unknown row made the loads after it replay (21 ns a step).
    let error = SVector::<f64, N>::from_fn(|i, _| match kinematic.iter().any(|k| k.row == i) {
        true => 0.0,
        false => error[i],
    });
    if N == 2 && M == 1 {
        return second_order_step(fnn, x.as_slice(), u[0], error.as_slice(), beta, weighting);
    }
    matrices_step(fnn, x, u, &error, beta, weighting)
}

/// [`step_from_residual`] with nalgebra's matrices, for any n and m: the reference of
/// [`second_order_step`].
fn matrices_step<const N: usize, const M: usize>(
    fnn: &mut Fnn<N, M>,
    x: &SVector<f64, N>,
    u: &SVector<f64, M>,
    error: &SVector<f64, N>,
    beta: f64,
    weighting: StepWeighting,
) -> (f64, LocalModel<N, M>) {
    let scale = beta / (M * N) as f64;
    let delta_a = error * x.transpose() * scale;
    let delta_b = error * u.transpose() * scale;
    let delta_norm = (delta_a.norm_squared() + delta_b.norm_squared()).sqrt();
    let Fnn { rules, mu, .. } = fnn;
    let mut inferred = LocalModel::zeros();
    if weighting == StepWeighting::Uniform {
        // The same ΔW for every rule: max_i ‖ΔW‖/‖W_i‖ = ‖ΔW‖/√(min_i ‖W_i‖²), exactly
        // (sqrt and division are correctly rounded and monotone), with one sqrt per step.
        let (smallest_sq, degenerate) = smallest_norm_sq(rules);
        for (rule, &mu_i) in rules.iter_mut().zip(mu.iter()) {
            rule.a -= delta_a;
            rule.b -= delta_b;
            inferred.add_weighted(rule, mu_i);
        }
        return (
            uniform_change(degenerate, delta_norm, smallest_sq),
            inferred,
        );
    }
    let mut largest = 0.0f64;
    for (rule, &mu_i) in rules.iter_mut().zip(mu.iter()) {
        let norm_before = rule.norm();
        rule.a -= delta_a * mu_i;
        rule.b -= delta_b * mu_i;
        inferred.add_weighted(rule, mu_i);
        largest = largest_change(largest, mu_i * delta_norm, norm_before);
    }
    (largest, inferred)
}

/// [`step_from_residual`] for n = 2, m = 1 on scalars, after the kinematic rows are zeroed:
/// nalgebra's products and column-by-column norms in its order, so bit for bit the same.
fn second_order_step<const N: usize, const M: usize>(
    fnn: &mut Fnn<N, M>,
    x: &[f64],
    u: f64,
    e: &[f64],
    beta: f64,
    weighting: StepWeighting,
) -> (f64, LocalModel<N, M>) {
    let scale = beta / 2.0;
    let delta_a = [
        e[0] * x[0] * scale,
        e[1] * x[0] * scale,
        e[0] * x[1] * scale,
        e[1] * x[1] * scale,
    ];
    let delta_b = [e[0] * u * scale, e[1] * u * scale];
    let columns_sq = (delta_a[0] * delta_a[0] + delta_a[1] * delta_a[1])
        + (delta_a[2] * delta_a[2] + delta_a[3] * delta_a[3]);
    let delta_norm = (columns_sq + (delta_b[0] * delta_b[0] + delta_b[1] * delta_b[1])).sqrt();
    let Fnn { rules, mu, .. } = fnn;
    let mut inferred = LocalModel::zeros();
    let mut subtract = |rule: &mut LocalModel<N, M>, weight: Option<f64>, mu_i: f64| {
        let (a, b) = (rule.a.as_mut_slice(), rule.b.as_mut_slice());
        for i in 0..4 {
            a[i] -= weight.map_or(delta_a[i], |w| delta_a[i] * w);
        }
        for i in 0..2 {
            b[i] -= weight.map_or(delta_b[i], |w| delta_b[i] * w);
        }
        inferred.add_weighted(rule, mu_i);
    };
    let change = if weighting == StepWeighting::Uniform {
        let (smallest_sq, degenerate) = smallest_norm_sq(rules);
        for (rule, &mu_i) in rules.iter_mut().zip(mu.iter()) {
            subtract(rule, None, mu_i);
        }
        uniform_change(degenerate, delta_norm, smallest_sq)
    } else {
        let mut largest = 0.0f64;
        for (rule, &mu_i) in rules.iter_mut().zip(mu.iter()) {
            let norm_before = rule.norm();
            subtract(rule, Some(mu_i), mu_i);
            largest = largest_change(largest, mu_i * delta_norm, norm_before);
        }
        largest
    };
    (change, inferred)
}

/// min_i ‖W_i‖² over the non-zero W_i, and whether some W_i is zero.
fn smallest_norm_sq<const N: usize, const M: usize>(rules: &[LocalModel<N, M>]) -> (f64, bool) {
    rules
        .iter()
        .fold((f64::INFINITY, false), |(smallest, degenerate), rule| {
            let norm_sq = rule.norm_squared();
            match norm_sq > 0.0 {
                true => (smallest.min(norm_sq), degenerate),
                false => (smallest, true),
            }
        })
}

/// max_i ‖ΔW‖/‖W_i‖ of a uniform step from the smallest ‖W_i‖²: infinite for a zero W_i that
/// moves, and a NaN ratio counts as no change (as `f64::max` does).
fn uniform_change(degenerate: bool, delta_norm: f64, smallest_sq: f64) -> f64 {
    if degenerate && delta_norm > 0.0 {
        f64::INFINITY
    } else if smallest_sq.is_finite() {
        0.0f64.max(delta_norm / smallest_sq.sqrt())
    } else {
        0.0
    }
}

/// The running max_i μ_i‖ΔW‖/‖W_i‖ of a membership-weighted step, with rule i's `change` and
/// its norm before the step.
fn largest_change(largest: f64, change: f64, norm_before: f64) -> f64 {
    if norm_before > 0.0 {
        largest.max(change / norm_before)
    } else if change > 0.0 {
        f64::INFINITY
    } else {
        largest
    }
}

/// Trains on one measurement (x, u, ẋ) at the optimal rate until the relative change of every
/// W_i is below e2, eq. (19)-(20) and design step (5). Firing strengths must be current.
pub fn train<const N: usize, const M: usize>(
    fnn: &mut Fnn<N, M>,
    x: &SVector<f64, N>,
    u: &SVector<f64, M>,
    xdot: &SVector<f64, N>,
    config: &TrainConfig,
    kinematic: &[Kinematic],
) -> TrainOutcome {
    let residual = fnn.output(x, u) - xdot;
    let (iterations, trained) = train_from_residual(fnn, x, u, xdot, residual, config, kinematic);
    TrainOutcome {
        iterations,
        cost_before: cost_of::<N, M>(&residual),
        cost_after: trained.map_or(cost_of::<N, M>(&residual), |f| {
            cost_of::<N, M>(&(f.output(x, u) - xdot))
        }),
    }
}

/// [`train`] from the residual ẋ_f − ẋ at the current weights, without the cost figures: the
/// per-sample path, which has the residual from the model error. Returns the iterations run
/// and, if any ran, the inference (A_f, B_f) at the trained weights ([`Fnn::inferred`]'s value).
pub fn train_from_residual<const N: usize, const M: usize>(
    fnn: &mut Fnn<N, M>,
    x: &SVector<f64, N>,
    u: &SVector<f64, M>,
    xdot: &SVector<f64, N>,
    residual: SVector<f64, N>,
    config: &TrainConfig,
    kinematic: &[Kinematic],
) -> (usize, Option<LocalModel<N, M>>) {
    let mut beta = optimal_rate(x, u);
    if config.weighting == StepWeighting::Membership {
        let sum_sq: f64 = fnn.mu().iter().map(|m| m * m).sum();
        beta = if sum_sq > 0.0 { beta / sum_sq } else { 0.0 };
    }
    let mut iterations = 0;
    let mut trained: Option<LocalModel<N, M>> = None;
    while iterations < config.max_iterations && beta > 0.0 {
        iterations += 1;
        // ẋ_f − ẋ as Fnn::output gives it, from the inference the last step returned.
        let error = trained.map_or(residual, |f| f.output(x, u) - xdot);
        let (change, inferred) =
            step_from_residual(fnn, x, u, error, beta, config.weighting, kinematic);
        trained = Some(inferred);
        if change < config.e2 {
            break;
        }
    }
    (iterations, trained)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fuzzy::FuzzyGrid;
    use nalgebra::SMatrix;

    /// A 2×2-grid FNN of four rules with weights from `v` (six each).
    fn fnn_of(v: &[f64]) -> Fnn<2, 1> {
        let grid = FuzzyGrid::new(vec![vec![-2.0, 2.0], vec![-0.17, 0.17]]).unwrap();
        let rules = v
            .chunks_exact(6)
            .map(|w| LocalModel {
                a: SMatrix::from_column_slice(&w[..4]),
                b: SMatrix::from_column_slice(&w[4..]),
            })
            .collect();
        Fnn::new(grid, rules).unwrap()
    }

    fn bits(m: &LocalModel<2, 1>) -> Vec<u64> {
        m.a.iter().chain(m.b.iter()).map(|v| v.to_bits()).collect()
    }

    #[test]
    fn the_second_order_step_equals_the_matrices_bit_for_bit() {
        let values = crate::test_values(11, 2000 * 31);
        let mut moved = 0;
        for (case, v) in values.chunks_exact(31).enumerate() {
            let x = SVector::<f64, 2>::new(v[24] * 1e-2, v[25] * 1e-3);
            let u = SVector::<f64, 1>::new(v[26] * 1e-3);
            let error = SVector::<f64, 2>::new(v[27], v[28]);
            let beta = optimal_rate(&x, &u).max(v[29].abs());
            let weighting = [StepWeighting::Uniform, StepWeighting::Membership][case % 2];
            let mut scalars = fnn_of(&v[..24]);
            scalars.fire(&x);
            let mut matrices = scalars.clone();
            let (change, inferred) = second_order_step(
                &mut scalars,
                x.as_slice(),
                u[0],
                error.as_slice(),
                beta,
                weighting,
            );
            let (expected_change, expected) =
                matrices_step(&mut matrices, &x, &u, &error, beta, weighting);
            assert_eq!(change.to_bits(), expected_change.to_bits(), "case {case}");
            moved += usize::from(change.is_finite() && change > 0.0);
            assert_eq!(bits(&inferred), bits(&expected), "case {case}");
            let rules = |f: &Fnn<2, 1>| f.rules().iter().flat_map(bits).collect::<Vec<_>>();
            assert_eq!(rules(&scalars), rules(&matrices), "case {case}");
            // The scalar output and norm are nalgebra's too.
            let model = scalars.inferred();
            let output = model.a * x + model.b * u;
            let norm = model.a.norm_squared() + model.b.norm_squared();
            let out_bits = |o: SVector<f64, 2>| o.map(f64::to_bits);
            assert_eq!(
                out_bits(model.output(&x, &u)),
                out_bits(output),
                "case {case}"
            );
            assert_eq!(
                model.norm_squared().to_bits(),
                norm.to_bits(),
                "case {case}"
            );
        }
        assert!(moved > 1000, "only {moved} of 2000 steps moved the weights");
    }
}
