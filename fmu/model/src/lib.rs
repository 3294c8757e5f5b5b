//! The planetary inverted pendulum FMU without its C ABI: the instance (eq. 22 with the
//! rig-like friction and saturation terms, `plant_models::Pendulum` integrated by
//! `plant_models::Rk4`, so the FMU and the native plant agree to rounding), its variable table
//! and the modelDescription.xml of each FMI version. `pendulum-fmu` exports it through
//! `hil-fmu-export`; the bench and the tests link this crate, which defines no C symbols.
//!
//! | module | what |
//! |---|---|
//! | [`model`] | the instance: parameters, state, RK4 steps, events, snapshots ([`PendulumInstance`]) |
//! | [`mod@variables`] | the variable table: value references, causality, units, start values |
//! | [`xml`] | modelDescription.xml for both versions |
#![warn(missing_docs)]

pub mod model;
pub mod variables;
pub mod xml;

pub use model::{variables, PendulumInstance, PendulumVariable, VARIABLES};
