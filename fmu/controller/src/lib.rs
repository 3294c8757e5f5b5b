//! The thesis's adaptive fuzzy-neural-network controller (least-squares or table W(0), optimal-rate
//! training, pole placement: the [`fnn`] crate) as an FMI 2.0 and 3.0 Co-Simulation FMU. One
//! shared library exports both ABIs through [`hil_fmu_export`]; `hil fmu build` packs it with the
//! controller configuration of a scenario in `resources/controller.json` ([`ExportSpec`]).
//!
//! Each `doStep(t, h)` is one sample: the inputs (the state x, its derivative ẋ and the applied
//! command) are the controller's [`fnn::Observation`] at `t`, and the output `u` is its answer,
//! the same call the built-in controller makes.
//!
//! | module | what |
//! |---|---|
//! | [`spec`] | what the FMU is built from, its variables and token |
//! | [`xml`] | modelDescription.xml for both versions |
//! | [`slave`] | the instance behind both ABIs |

pub mod slave;
pub mod spec;
pub mod xml;

pub use spec::{ControllerVariable, ExportSpec, Role};

hil_fmu_export::export_co_simulation!(slave::FnnSlave);
