//! What the controller and plant processes share: the scenario format (and, for HIL runs, the
//! sample types and service names).

pub mod scenario;

pub use scenario::{Scenario, ScenarioError};
