//! The interface the loop drives, whatever the controller: one [`Observation`] in, one command
//! out ([`LoopController::step`]), with the counters and the stage timeline a run reports.
//! Implemented by [`crate::adapt::AdaptiveController`] and [`crate::swing_up::Staged`].

use crate::stage::{StageReport, SwingUpFailure};

/// Why a step produced no command; the caller holds the last good one.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum StepError {
    #[error("non-finite {field} in the sample")]
    NonFiniteInput { field: &'static str },
    #[error("sample has {given} states, controller expects {expected}")]
    Dimension { given: usize, expected: usize },
    #[error("the control law produced a non-finite command")]
    NonFiniteCommand,
}

/// One sample as the controller sees it.
#[derive(Debug, Clone, Copy)]
pub struct Observation<'a> {
    /// Run time of the sample, s.
    pub t: f64,
    pub x: &'a [f64],
    pub xdot: &'a [f64],
    /// The input the plant applied over the last period.
    pub u_applied: f64,
    /// Reference state and its derivative (zeros for regulation).
    pub x_ref: &'a [f64],
    pub xdot_ref: &'a [f64],
}

/// Counters a run reports.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
pub struct ControllerStats {
    pub samples: u64,
    pub trainings: u64,
    pub placements: u64,
    pub placement_failures: u64,
    pub rejected_samples: u64,
    pub rejected_commands: u64,
}

/// The controller behind a state-dimension-free interface, for runtime dispatch.
pub trait LoopController: Send {
    /// One sample in, one command out. Allocation-free.
    fn step(&mut self, obs: &Observation<'_>) -> Result<f64, StepError>;
    fn states(&self) -> usize;
    fn rules(&self) -> usize;
    fn mu(&self) -> &[f64];
    fn gain(&self) -> &[f64];
    /// ‖ε‖ = ‖ẋ_f − ẋ‖ at the last sample.
    fn model_error(&self) -> f64;
    fn stats(&self) -> ControllerStats;
    fn last_command(&self) -> f64;
    /// W_i of every rule, row by row (Table 3-1 layout).
    fn weights(&self) -> Vec<Vec<Vec<f64>>>;
    /// The state the control law last used, where it differs from the sample (estimated).
    fn estimate(&self) -> &[f64] {
        &[]
    }
    /// The stage timeline of a two-stage (swing-up) run.
    fn stages(&self) -> Option<StageReport> {
        None
    }
    /// Set once the controller has ended the run (stage 1 out of time).
    fn aborted(&self) -> Option<SwingUpFailure> {
        self.stages().and_then(|report| report.failure)
    }
}
