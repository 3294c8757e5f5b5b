//! The test-only twin of `pendulum-fmu`: the same sources, compiled with `cfg(fault_injection)`
//! (build.rs), so it publishes `fail_at` (doStep fails from that time on) and its library is
//! `pendulum_fmu_faulty`. The public FMU has no such variable. `hil fmu build --test-fmus` packs
//! it as `pendulum-faulty-fmi2.fmu` and `pendulum-faulty-fmi3.fmu`.
#![warn(missing_docs)]

#[path = "../../src/exported.rs"]
pub mod exported;
#[path = "../../model/src/model.rs"]
pub mod model;
#[path = "../../model/src/variables.rs"]
pub mod variables;
#[path = "../../model/src/xml.rs"]
pub mod xml;

pub use model::{variables, PendulumInstance, PendulumVariable, VARIABLES};
