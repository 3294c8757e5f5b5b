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
    mut error: SVector<f64, N>,
    beta: f64,
    weighting: StepWeighting,
    kinematic: &[Kinematic],
) -> (f64, LocalModel<N, M>) {
    for k in kinematic {
        error[k.row] = 0.0;
    }
    let scale = beta / (M * N) as f64;
    let delta_a = error * x.transpose() * scale;
    let delta_b = error * u.transpose() * scale;
    let delta_norm = (delta_a.norm_squared() + delta_b.norm_squared()).sqrt();
    let Fnn { rules, mu, .. } = fnn;
    let mut inferred = LocalModel::zeros();
    if weighting == StepWeighting::Uniform {
        // The same ΔW for every rule: max_i ‖ΔW‖/‖W_i‖ = ‖ΔW‖/√(min_i ‖W_i‖²), exactly
        // (sqrt and division are correctly rounded and monotone), with one sqrt per step.
        let mut smallest_sq = f64::INFINITY;
        let mut degenerate = false;
        for (rule, &mu_i) in rules.iter_mut().zip(mu.iter()) {
            let norm_sq = rule.norm_squared();
            if norm_sq > 0.0 {
                smallest_sq = smallest_sq.min(norm_sq);
            } else {
                degenerate = true;
            }
            rule.a -= delta_a;
            rule.b -= delta_b;
            inferred.add_weighted(rule, mu_i);
        }
        let change = if degenerate && delta_norm > 0.0 {
            f64::INFINITY
        } else if smallest_sq.is_finite() {
            // As f64::max below: a NaN ratio counts as no change.
            0.0f64.max(delta_norm / smallest_sq.sqrt())
        } else {
            0.0
        };
        return (change, inferred);
    }
    let mut largest = 0.0f64;
    for (rule, &mu_i) in rules.iter_mut().zip(mu.iter()) {
        let norm_before = rule.norm();
        rule.a -= delta_a * mu_i;
        rule.b -= delta_b * mu_i;
        inferred.add_weighted(rule, mu_i);
        let change = mu_i * delta_norm;
        if norm_before > 0.0 {
            largest = largest.max(change / norm_before);
        } else if change > 0.0 {
            largest = f64::INFINITY;
        }
    }
    (largest, inferred)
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
