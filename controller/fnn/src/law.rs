//! The interface the loop drives, whatever the controller: one [`Observation`] in, one command
//! out ([`LoopController::step`]), with the counters and the stage timeline a run reports.
//! Implemented by [`crate::adapt::AdaptiveController`] and [`crate::swing_up::Staged`].

use crate::stage::{StageReport, SwingUpFailure};

/// Why a step produced no command; the caller holds the last good one.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum LawError {
    #[error("non-finite {field} in the sample")]
    /// The sample holds NaN or infinity where the law needs a number.
    NonFiniteInput {
        /// Which field.
        field: &'static str,
    },
    #[error("sample has {given} states, controller expects {expected}")]
    /// The sample's state count is not the controller's.
    Dimension {
        /// States in the sample.
        given: usize,
        /// States of the controller.
        expected: usize,
    },
    #[error("the control law produced a non-finite command")]
    /// The law's command is NaN or infinite.
    NonFiniteCommand,
    #[error("the controller failed (see its failure)")]
    /// The controller cannot go on (a controller FMU's failed step): the run ends.
    Failed,
}

/// One sample as the controller sees it.
#[derive(Debug, Clone, Copy)]
pub struct Observation<'a> {
    /// Run time of the sample, s.
    pub t: f64,
    /// The state as measured (NaN where a sensor leaves it unmeasured).
    pub x: &'a [f64],
    /// Its derivative ẋ.
    pub xdot: &'a [f64],
    /// The input the plant applied over the last period.
    pub u_applied: f64,
    /// Reference state and its derivative (zeros for regulation).
    pub x_ref: &'a [f64],
    /// ẋ_r.
    pub xdot_ref: &'a [f64],
}

/// Counters a run reports.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
pub struct ControllerStats {
    /// Samples stepped.
    pub samples: u64,
    /// Training passes (eq. 13-20).
    pub trainings: u64,
    /// Pole placements.
    pub placements: u64,
    /// Placements refused (uncontrollable or ill-conditioned model).
    pub placement_failures: u64,
    /// Samples refused (non-finite or wrong dimension).
    pub rejected_samples: u64,
    /// Commands refused (non-finite); the last good one was held.
    pub rejected_commands: u64,
}

/// The controller behind a state-dimension-free interface, for runtime dispatch.
pub trait LoopController: Send {
    /// One sample in, one command out. Allocation-free.
    fn step(&mut self, obs: &Observation<'_>) -> Result<f64, LawError>;
    /// State dimension n.
    fn states(&self) -> usize;
    /// Rule count.
    fn rules(&self) -> usize;
    /// Firing strengths μ_i at the last sample.
    fn mu(&self) -> &[f64];
    /// The gain K, row-major.
    fn gain(&self) -> &[f64];
    /// ‖ε‖ = ‖ẋ_f − ẋ‖ at the last sample.
    fn model_error(&self) -> f64;
    /// The counters so far.
    fn stats(&self) -> ControllerStats;
    /// The last command given (held when a step fails).
    fn last_command(&self) -> f64;
    /// One sample's answer, the same in every loop (offline and live): the step's command, or
    /// the last command held (`true`) when the step refuses the sample or its command.
    fn answer(&mut self, obs: &Observation<'_>) -> (f64, bool) {
        match self.step(obs) {
            Ok(u) => (u, false),
            Err(_) => (self.last_command(), true),
        }
    }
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
    /// Why the controller cannot go on (a controller FMU's step failed); the run ends with it.
    fn failure(&self) -> Option<&str> {
        None
    }
}
