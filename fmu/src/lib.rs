//! The planetary inverted pendulum (eq. 22 with the rig-like friction and saturation terms) as a
//! Co-Simulation FMU. The model is `plant_models::Pendulum` integrated by `plant_models::Rk4`, so the
//! FMU and the native plant agree to rounding. One shared library exports the FMI 2.0 (`fmi2*`)
//! and FMI 3.0 (`fmi3*`) C ABIs; the modelDescription.xml of each is generated from
//! [`variables()`], the table the code reads and writes through. The test-only twin in
//! `fmu/faulty` compiles these sources with `cfg(fault_injection)`: it also publishes `fail_at`.
//!
//! | module | what |
//! |---|---|
//! | [`model`] | the instance: parameters, state, RK4 steps ([`Instance`]) |
//! | [`fmi2`] | the FMI 2.0 C ABI: common and Co-Simulation functions |
//! | [`fmi2_me`] | the FMI 2.0 Model Exchange functions |
//! | [`fmi3`] | the FMI 3.0 C ABI: common and Co-Simulation functions |
//! | [`fmi3_me`] | the FMI 3.0 Model Exchange functions |
//! | [`snapshot`] | FMU state get/set/serialize |
//! | [`state_arrays`] | the importer's continuous-state arrays, for both ME ABIs |
//! | [`mod@variables`] | the variable table: value references, causality, units, start values |
//! | [`xml`] | modelDescription.xml for both versions |
#![warn(missing_docs)]
// Every unsafe block of the C ABI says why it holds (issue 28).
#![warn(clippy::undocumented_unsafe_blocks)]

pub mod fmi2;
pub mod fmi2_me;
pub mod fmi3;
pub mod fmi3_me;
pub mod model;
pub mod snapshot;
pub mod state_arrays;
pub mod variables;
pub mod xml;

pub use model::{variables, Instance, Variable, VARIABLES};
