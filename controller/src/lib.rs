//! The controller process of a HIL run, a thin layer over the algorithms of the [`fnn`] crate:
//!
//! - [`fmu`]: a controller FMU in the FNN's place ([`fmu::FmuController`]);
//! - [`node`]: subscribe to the plant's samples, step the controller, publish each command with
//!   its measured compute time; the exit report;
//! - [`run_config`]: what one controller process is told ([`run_config::ControllerRunConfig`]), as `hil
//!   run` writes it to controller-config.json;
//! - [`transport`]: the link, iceoryx2 on one host or zenoh across hosts.
//!
//! The binary (`controller`) is a thin main over this.
#![warn(missing_docs)]

pub mod fmu;
pub mod node;
pub mod run_config;
pub mod transport;
