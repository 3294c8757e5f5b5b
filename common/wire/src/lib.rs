//! Wire ABI v1: what a controller written outside the bench needs to speak to the plant.
//!
//! | module | what |
//! |---|---|
//! | [`link`] | the `#[repr(C)]` payloads, status codes, per-run service names, the ABI version |
//! | [`ipc_root`] | the bench's own iceoryx2 namespace per user (root folder, prefix, owner-only) |
//! | [`signals`] | SIGINT/SIGTERM as a stop request the loops poll |
//! | [`atomic`] | atomic file replacement (the namespace's config) |
//!
//! docs/wire.md specifies the same ABI for clients in other languages.
#![warn(missing_docs)]

pub mod atomic;
pub mod ipc_root;
pub mod link;
pub mod signals;

/// Largest state dimension a sample carries (ABI v1: a field's array length).
pub const MAX_STATES: usize = 8;

/// Largest input count a command carries (ABI v1).
pub const MAX_INPUTS: usize = 4;
