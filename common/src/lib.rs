//! What the controller and plant processes and `hil` share:
//!
//! | module | what |
//! |---|---|
//! | [`scenario`] | the scenario format (TOML), checked key by key |
//! | [`link`], [`ipc_root`], [`signals`] | the wire ABI v1 (from `hil-wire`, which foreign Rust clients take alone) |
//! | [`latency`] | the HDR histograms of compute, transport and sampling delay |
//! | [`bounds`] | every numeric input's documented range |
//! | [`files`] | atomic writes and the run folder's lock |
//! | [`sched`] | SCHED_FIFO for the loop's processes |
//! | [`realtime`] | pinning, SCHED_FIFO, locked memory: what each process asked for and got |
//! | [`float`] | NaN and ±∞ in the bench's JSON (from `hil-core`) |
//! | [`exit`] | the exit codes all three binaries share |
#![warn(missing_docs)]

pub mod bounds;
pub mod files;
pub mod latency;
pub mod realtime;
pub mod scenario;
pub mod sched;

pub use hil_core::float;
pub use hil_wire::{ipc_root, link, signals};

// The wire's ABI v1 capacities are the bench's: one sample holds any plant the bench runs.
const _: () = assert!(hil_wire::MAX_STATES == hil_core::MAX_STATES);
const _: () = assert!(hil_wire::MAX_INPUTS == hil_core::MAX_INPUTS);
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
