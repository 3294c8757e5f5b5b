//! The test-only twin of `pendulum-fmu`: the same sources, compiled with `cfg(fault_injection)`
//! (build.rs), so it publishes `fail_at` (doStep fails from that time on) and its library is
//! `pendulum_fmu_faulty`. The public FMU has no such variable. `hil fmu build --test-fmus` packs
//! it as `pendulum-faulty-fmi2.fmu` and `pendulum-faulty-fmi3.fmu`.
#![warn(missing_docs)]
// Every unsafe block of the C ABI says why it holds (issue 28).
#![warn(clippy::undocumented_unsafe_blocks)]

#[path = "../../src/fmi2.rs"]
pub mod fmi2;
#[path = "../../src/fmi2_me.rs"]
pub mod fmi2_me;
#[path = "../../src/fmi3.rs"]
pub mod fmi3;
#[path = "../../src/fmi3_me.rs"]
pub mod fmi3_me;
#[path = "../../src/model.rs"]
pub mod model;
#[path = "../../src/snapshot.rs"]
pub mod snapshot;
#[path = "../../src/state_arrays.rs"]
pub mod state_arrays;
#[path = "../../src/variables.rs"]
pub mod variables;
#[path = "../../src/xml.rs"]
pub mod xml;

pub use model::{variables, Instance, Variable, VARIABLES};
