//! On-line adaptive TS-type fuzzy neural network (FNN) controller.
//!
//! Module names follow the thesis: [`fuzzy`] memberships (eq. 1-3), [`model`] inference
//! (eq. 2, 11, 12), [`identify`] least-squares start (eq. 5-7), [`train`] dynamic optimal
//! training (eq. 13-20), [`place`] pole placement, [`adapt`] the adaptive rule of section 2.3 and
//! [`margin`] the analytic delay margin the thesis left as future work; [`sense`] estimates the
//! rig's unmeasured states from its encoder and [`swing_up`] is stage 1 of the rig experiment.
//!
//! The per-sample path ([`adapt::AdaptiveController::step`]) allocates nothing.

pub mod adapt;
pub mod fuzzy;
pub mod identify;
pub mod margin;
pub mod model;
pub mod node;
pub mod place;
pub mod sense;
pub mod swing_up;
pub mod train;

pub use adapt::{AdaptiveController, ControlLaw, ControllerConfig, LoopController, StepError};
pub use fuzzy::FuzzyGrid;
pub use identify::{IdentifyError, Kinematic, Measurement};
pub use margin::{delay_margin, DelayMargin};
pub use model::{Fnn, LocalModel};
pub use place::{DesiredPoles, PlaceError, Placer};
pub use train::{StepWeighting, TrainConfig};

/// Largest state dimension the runtime dispatch in [`adapt::build`] supports (the bench's one
/// bound).
pub use hil_common::link::MAX_STATES;
