//! What the controller and plant processes and `hil` share:
//!
//! | module | what |
//! |---|---|
//! | [`scenario`] | the scenario format (TOML), checked key by key |
//! | [`ipc_root`] | the bench's own iceoryx2 namespace per user (root folder, prefix, owner-only) |
//! | [`link`] | the link's `#[repr(C)]` payloads, status codes and per-run service names |
//! | [`latency`] | the HDR histograms of compute, transport and sampling delay |
//! | [`bounds`] | every numeric input's documented range |
//! | [`files`] | atomic writes and the run folder's lock |
//! | [`sched`] | SCHED_FIFO for the loop's processes |
//! | [`realtime`] | pinning, SCHED_FIFO, locked memory: what each process asked for and got |
//! | [`signals`] | SIGINT/SIGTERM as a stop request |
//! | [`float`] | NaN and ±∞ in the bench's JSON (from `hil-core`) |
//! | [`exit`] | the exit codes all three binaries share |
#![warn(missing_docs)]

pub mod bounds;
pub mod files;
pub mod ipc_root;
pub mod latency;
pub mod link;
pub mod realtime;
pub mod scenario;
pub mod sched;
pub mod signals;

pub use hil_core::float;
pub use scenario::{Scenario, ScenarioError};

/// Exit codes shared by `hil`, `plant-sim` and `controller`.
pub mod exit {
    /// The run passed (or the command did what was asked).
    pub const OK: u8 = 0;
    /// The run completed but failed its check: budget, misses, or the loop did not stabilize.
    pub const CHECK_FAILED: u8 = 1;
    /// Bad input: scenario, flags, report file, missing binary.
    pub const BAD_INPUT: u8 = 2;
    /// Recordings could not be written, or the IPC layer failed.
    pub const IO: u8 = 3;
    /// The peer process died or stopped answering; recordings up to the loss were flushed.
    pub const PEER_LOST: u8 = 4;
    /// Interrupted by SIGINT/SIGTERM; recordings were flushed.
    pub const INTERRUPTED: u8 = 130;
}
