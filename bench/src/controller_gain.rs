//! A controller FMU's gain K at the equilibrium, for the analytic margin when the scenario gives
//! no `[external] gain`: the FMU's own directional derivatives K_j = −∂u/∂x_j where it provides
//! them (FMI 2.0), else central finite differences of its command,
//! K_j = −(u(+δ e_j) − u(−δ e_j)) / 2δ, each probe one step of a fresh instance at t = 0.

use fnn::Observation;
use serde::Serialize;

use crate::setup::ResolvedScenario;

/// Where a controller FMU's gain K for the analytic margin came from (the FNN's is placed).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum GainSource {
    /// The scenario's `[external] gain`.
    External,
    /// The FMU's own directional derivatives ∂u/∂x_j at the equilibrium (FMI 2.0
    /// `providesDirectionalDerivative`).
    DirectionalDerivatives,
    /// Central finite differences of the FMU's command at the equilibrium.
    FiniteDifferences,
}

/// A finite-difference probe of the controller FMU failed.
#[derive(Debug, Clone, thiserror::Error)]
#[error("the controller FMU's gain by finite differences failed at state {state}: {message}")]
pub struct GainError {
    /// The state probed, from 0.
    pub state: usize,
    /// Why.
    pub message: String,
}

/// δ per state, relative to the state's scale (its largest operating point).
const RELATIVE_STEP: f64 = 1e-6;

/// K of u = −K x, one entry per state, and where it came from.
pub fn linearized(resolved: &ResolvedScenario) -> Result<(Vec<f64>, GainSource), GainError> {
    let opened = resolved.controller_fmu_instance().map_err(|e| GainError {
        state: 0,
        message: e.to_string(),
    })?;
    if let Some(mut fmu) = opened {
        if let Some(gain) = fmu.directional_gain() {
            let gain = gain.map_err(|message| GainError { state: 0, message })?;
            return Ok((gain, GainSource::DirectionalDerivatives));
        }
    }
    Ok((finite_differences(resolved)?, GainSource::FiniteDifferences))
}

/// K by central finite differences.
fn finite_differences(resolved: &ResolvedScenario) -> Result<Vec<f64>, GainError> {
    let scale = resolved.state_scale();
    (0..resolved.states())
        .map(|j| {
            let d = RELATIVE_STEP * scale[j];
            Ok(-(probe(resolved, j, d)? - probe(resolved, j, -d)?) / (2.0 * d))
        })
        .collect()
}

/// The command of a fresh controller at x = d e_j, ẋ = 0.
fn probe(resolved: &ResolvedScenario, j: usize, d: f64) -> Result<f64, GainError> {
    let zeros = vec![0.0; resolved.states()];
    let mut x = zeros.clone();
    x[j] = d;
    let obs = Observation {
        t: 0.0,
        x: &x,
        xdot: &zeros,
        u_applied: 0.0,
        x_ref: &zeros,
        xdot_ref: &zeros,
    };
    let mut controller = resolved.controller().map_err(|e| GainError {
        state: j,
        message: e.to_string(),
    })?;
    controller.step(&obs).map_err(|e| GainError {
        state: j,
        message: controller
            .failure()
            .map_or_else(|| e.to_string(), str::to_owned),
    })
}
