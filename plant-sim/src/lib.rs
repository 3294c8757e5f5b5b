//! Plant models and a fixed-step RK4 integrator with sub-steps.
//!
//! Plants are written as ẋ = f(t, x, u) over slices so that native models and (later) FMUs sit
//! behind one trait. Nothing on the stepping path allocates.

pub mod config;
pub mod fmu_import;
pub mod node;
pub mod record;
pub mod sampling;
pub mod sensor;
pub mod spec;
pub mod stepper;

pub use plant_models::{delay, msd, pendulum, reference, rk4};
pub use plant_models::{
    DelayLine, MassSpringDamper, Pendulum, PhysicalParameters, Plant, Rk4, SineReference,
    MAX_STATES,
};
pub use sensor::Sensor;
pub use stepper::{Native, StepError, Stepper};
