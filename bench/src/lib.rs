//! The `hil` tool's library: scenario set-up, the offline closed loop, the delay-margin search
//! and the recordings (CSV, plots, JSON summaries).

pub mod budget;
pub mod fmu_build;
pub mod live;
pub mod offline;
pub mod open_loop;
pub mod plot;
pub mod recorded;
pub mod report;
pub mod setup;
pub mod simulate;
pub mod step_experiment;
pub mod sweep;
pub mod timeline;

pub use setup::{ResolvedScenario, SetupError};
pub use simulate::{LoopOptions, LoopOutcome, Trajectory};
