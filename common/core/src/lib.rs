//! What every layer of the bench shares, with no dependencies of its own:
//!
//! - the capacities ([`MAX_STATES`], [`MAX_INPUTS`]) for every layer; `hil-wire` carries the
//!   same numbers as ABI v1, and `hil-common` asserts at compile time that they agree;
//! - [`fmu_choice`]: how an FMU is run (its interface, a Model Exchange FMU's integrator);
//! - [`float`] (feature `serde`, on by default): the JSON spelling of NaN and ±∞ the bench's
//!   files use.
//!
//! ```
//! assert!(hil_core::MAX_STATES >= 4 && hil_core::MAX_INPUTS >= 1);
//! ```
#![warn(missing_docs)]

#[cfg(feature = "serde")]
pub mod float;
pub mod fmu_choice;

/// Largest state dimension of the bench: a plant's, the controller's and the link's.
pub const MAX_STATES: usize = 8;

/// Largest input count a command carries.
pub const MAX_INPUTS: usize = 4;
