//! The `hil` tool's library: scenario set-up, the offline closed loop, the delay-margin search
//! and the recordings (CSV, plots, JSON summaries).

pub mod fmu_build;
pub mod identify;
pub mod live;
pub mod margin;
pub mod offline;
pub mod open_loop;
pub mod plot;
pub mod recorded;
pub mod report;
pub mod setup;
pub mod simulate;
pub mod sweep;
pub mod swing_up;

pub use setup::{Bench, SetupError};
pub use simulate::{LoopOptions, LoopOutcome, Trajectory};
