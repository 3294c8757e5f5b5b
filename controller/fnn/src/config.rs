//! What a controller is built from ([`ControllerConfig`], as `controller-config.json` holds it),
//! and why a configuration builds none ([`BuildError`]).

use crate::fuzzy::GridError;
use crate::identify::Kinematic;
use crate::model::ModelError;
use crate::place::{DesiredPoles, PlaceError};
use crate::sense::EstimatorConfig;
use crate::swing_up::SwingUpConfig;
use crate::train::TrainConfig;

/// Which input the training pairs with the measured ẋ as eq. (8)'s u.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
pub enum TrainInput {
    /// The input the plant reports it applied over the last period (default; does not drift
    /// under delay).
    #[default]
    Applied,
    /// The controller's own last command (drifts under delay; kept for comparison).
    Commanded,
}

/// Control law.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
pub enum ControlLaw {
    /// u = −K x.
    #[default]
    Regulation,
    /// u = u_s − K (x − x_r), u_s = B_f⁺ (ẋ_r − A_f x_r).
    Tracking,
}

/// Everything the controller needs, independent of the state dimension.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ControllerConfig {
    /// Nominal operating points per state (premise variables are the states).
    pub operating_points: Vec<Vec<f64>>,
    /// W_i(0) per rule, row by row as in Table 3-1.
    pub initial_w: Vec<Vec<Vec<f64>>>,
    /// Rows of A known exactly (ẋ_row = x_state); training leaves them.
    pub kinematic: Vec<Kinematic>,
    /// The desired closed-loop poles.
    pub poles: DesiredPoles,
    /// The training iteration (eq. 13-20).
    pub train: TrainConfig,
    /// Retrain only when ‖ε‖ exceeds this.
    pub threshold: f64,
    /// Dead zone on the regressor: retrain only when ‖R‖ = ‖[x; u]‖ exceeds this. Eq. (19)'s
    /// rate mn/(RᵀR) makes one update ε/‖R‖ large, so with noisy measurements a tiny R near
    /// the equilibrium turns noise into big jumps of W. 0 (default) is the thesis's rule.
    #[serde(default)]
    pub min_regressor_norm: f64,
    /// Retraining period in samples (the thesis's pulse generator).
    pub train_every: u32,
    /// False freezes the model at W(0) (no training, one placement).
    pub adapt: bool,
    /// Which input the training pairs with ẋ.
    pub train_input: TrainInput,
    /// Regulation or tracking.
    pub law: ControlLaw,
    /// Symmetric command limit |u| ≤ u_limit.
    pub u_limit: Option<f64>,
    /// Estimate the unmeasured states from one measured angle (the rig's encoder).
    #[serde(default)]
    pub estimator: Option<EstimatorConfig>,
    /// Stage 1: swing up from hanging before this controller takes over.
    #[serde(default)]
    pub swing_up: Option<SwingUpConfig>,
}

/// Why a controller cannot be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum BuildError {
    #[error(transparent)]
    /// The operating points make no grid.
    Grid(#[from] GridError),
    #[error(transparent)]
    /// W(0) does not fit the grid.
    Model(#[from] ModelError),
    #[error(transparent)]
    /// The poles cannot be placed.
    Place(#[from] PlaceError),
    #[error(
        "rule {rule}: W(0) must have {rows} rows of {cols} values (n rows of Aᵀ then one of Bᵀ)"
    )]
    /// A rule's W(0) has the wrong shape.
    WeightShape {
        /// The rule, from 1.
        rule: usize,
        /// Rows expected (n + 1).
        rows: usize,
        /// Values per row expected (n).
        cols: usize,
    },
    #[error("{states} states: the controller supports 1 to {max}")]
    /// No dispatch for this many states.
    StateCount {
        /// States asked for.
        states: usize,
        /// The largest supported.
        max: usize,
    },
    #[error("kinematic row {row} -> state {state} is outside the {states} states")]
    /// A kinematic row names a state outside the plant.
    Kinematic {
        /// The row.
        row: usize,
        /// The state.
        state: usize,
        /// The state count.
        states: usize,
    },
    #[error("train_every must be at least 1")]
    /// `train_every` is 0.
    TrainPeriod,
}
