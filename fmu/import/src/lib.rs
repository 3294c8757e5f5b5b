//! FMI 2.0 and 3.0 FMUs through their C ABI, for any role in a loop: plant-sim's plant FMUs and
//! the controller's controller FMUs open them here. The `fmi` crate drives the binary interface;
//! [`model_description`] reads the XML tolerantly (fmi 0.8's schema refuses valid FMUs),
//! [`archive`] unpacks within bounds, [`fmu_log`] keeps what the FMU logs for the messages.
//!
//! | module | what |
//! |---|---|
//! | [`open`](mod@open) | unpack, choose the interface, instantiate ([`OpenError`]) |
//! | [`variable`] | a mapped variable checked for type and causality ([`VariableError`]) |
//! | [`backend`] | the version-specific calls behind one [`Backend`] trait |
//! | [`error`] | one error enum per call: [`CallError`], [`StepError`] |
//! | [`model_exchange`] | a Model Exchange FMU integrated by the importer (RK4, events) |
//! | [`archive`] | bounded unpacking, stale folders removed |
//! | [`model_description`] | modelDescription.xml, read tolerantly |
//! | [`fmu_log`] | the FMU's log messages, kept bounded for error messages, mirrored to a log file |
//! | [`watchdog`] | the limit on one FMU call (a hung call ends the process, named) |

pub mod archive;
pub mod backend;
pub mod error;
mod float32;
pub mod fmu_log;
pub mod model_description;
pub mod model_exchange;
pub mod open;
pub mod variable;
pub mod watchdog;

pub use backend::Backend;
pub use error::{CallError, StepError};
pub use model_exchange::{EventLog, Integration, KEPT_EVENT_TIMES};
pub use open::{default_fmu_dir, open, resolve_path, Chosen, OpenError, Opened};
pub use variable::{lookup, Kind, VariableError};
