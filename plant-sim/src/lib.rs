//! The plant process of a HIL run and what it steps, above the dependency-free models of
//! `plant-models` (re-exported here):
//!
//! | module | what |
//! |---|---|
//! | [`stepper`] | [`Stepper`]: a plant the loop advances, native ([`Native`]) or an FMU |
//! | [`fmu_import`] | the FMI 2/3 Co-Simulation importer (FMUs of other tools, and the project's own) |
//! | [`spec`] | a scenario's plant and reference made concrete |
//! | [`sensor`] | the rig's encoder with seeded noise (thesis 3.4) |
//! | [`sampling`] | the one per-sample plant path, generic over the [`sampling::Seam`] (offline call or link) |
//! | [`node`] | the link seam: publish, wait for the command, count, record; the plant's report |
//! | [`command_age`] | the delay each sample lived with: its latency, or the age of the command held in its place |
//! | [`record`] | the wait-free hand-off of rows to the writer thread; trajectory.csv and the histograms |
//! | [`process`] | the process around the loop: configuration checked, plant opened, run, recordings written |
//! | [`config`] | [`config::PlantRunConfig`], what one plant process is told (plant-config.json) |
//! | [`link_faults`] | network faults injected at the plant: dropped commands, jitter delay, outages |
//! | [`watchdog`] | the limit on one plant call (a hung FMU ends the run with exit 4) |
//! | [`plant_end`] | an FMU's own `exit` or crash inside a plant call, named as the FMU's |
//! | [`replay`] | a recorded run's timing re-imposed on a lock-step run; the samples a controller answered |
//!
//! Plants are written as ẋ = f(t, x, u) over slices, so native models and FMUs sit behind one
//! trait. Nothing on the per-sample path allocates, locks or does I/O.
#![warn(missing_docs)]

pub mod command_age;
pub mod config;
pub mod fmu_import;
pub mod link_faults;
pub mod node;
pub mod plant_end;
pub mod process;
pub mod record;
pub mod replay;
pub mod sampling;
pub mod sensor;
pub mod spec;
pub mod stepper;
pub mod watchdog;

pub use plant_models::{delay, msd, pendulum, reference, rk4};
pub use plant_models::{
    DelayLine, MassSpringDamper, Pendulum, PhysicalParameters, Plant, Rk4, SineReference,
    MAX_STATES,
};
pub use sensor::Sensor;
pub use stepper::{Native, Stepper, StepperError};
