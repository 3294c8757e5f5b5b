//! The FMI-version-specific calls of a Co-Simulation plant: one [`Backend`] trait, an FMI 2.0
//! and an FMI 3.0 implementation over the `fmi` crate.

use fmi::fmi2::import::Fmi2Import;
use fmi::fmi2::instance::{CoSimulation as _, Common as Common2, InstanceCS as Instance2};
use fmi::fmi3::import::Fmi3Import;
use fmi::fmi3::instance::InstanceCS as Instance3;
use fmi::fmi3::{CoSimulation as _, Common as Common3, GetSet as _};

use crate::error::{status, CallError, StepError};
use crate::{float32, EventLog};

/// The FMI-version-specific calls.
pub trait Backend {
    /// "FMI 2.0" or "FMI 3.0".
    fn version(&self) -> &'static str;
    /// Sets Real/Float64 variables (Float32 ones converted).
    fn set(&mut self, vrs: &[u32], values: &[f64]) -> Result<(), CallError>;
    /// Reads Real/Float64 variables (Float32 ones converted).
    fn get(&mut self, vrs: &[u32], values: &mut [f64]) -> Result<(), CallError>;
    /// Before parameters are set (FMI 2: fmi2SetupExperiment).
    fn begin(&mut self, t: f64) -> Result<(), CallError>;
    /// Enter and exit initialization mode at `t`.
    fn initialize(&mut self, t: f64) -> Result<(), StepError>;
    /// Back to the instantiated state.
    fn reset(&mut self) -> Result<(), CallError>;
    /// One communication step (Model Exchange: the integration) from `t` to `t + dt`.
    fn step(&mut self, t: f64, dt: f64) -> Result<(), StepError>;
    /// The events handled so far (Model Exchange).
    fn events(&self) -> Option<&EventLog> {
        None
    }
    /// ∂`unknown`/∂`known` at the current point, by the FMU's own directional derivative; None
    /// where the importer cannot ask (FMI 3.0: the `fmi` crate does not expose
    /// `fmi3GetDirectionalDerivative`; Model Exchange).
    fn directional_derivative(
        &mut self,
        _unknown: u32,
        _known: u32,
    ) -> Option<Result<f64, CallError>> {
        None
    }
}

// Field order matters in both: the instance must drop before the import deletes its files.
pub(crate) struct Fmi2 {
    pub(crate) instance: Instance2,
    pub(crate) _import: Fmi2Import,
}

pub(crate) struct Fmi3 {
    pub(crate) instance: Instance3,
    pub(crate) float32: float32::Float32Refs,
    pub(crate) _import: Fmi3Import,
}

impl Backend for Fmi2 {
    fn version(&self) -> &'static str {
        "FMI 2.0"
    }
    fn set(&mut self, vrs: &[u32], values: &[f64]) -> Result<(), CallError> {
        self.instance
            .set_real(vrs, values)
            .map(drop)
            .map_err(status)
    }
    fn get(&mut self, vrs: &[u32], values: &mut [f64]) -> Result<(), CallError> {
        self.instance
            .get_real(vrs, values)
            .map(drop)
            .map_err(status)
    }
    fn begin(&mut self, t: f64) -> Result<(), CallError> {
        self.instance
            .setup_experiment(None, t, None)
            .map(drop)
            .map_err(status)
    }
    fn initialize(&mut self, _t: f64) -> Result<(), StepError> {
        Common2::enter_initialization_mode(&mut self.instance).map_err(status)?;
        Common2::exit_initialization_mode(&mut self.instance).map_err(status)?;
        Ok(())
    }
    fn reset(&mut self) -> Result<(), CallError> {
        Common2::reset(&mut self.instance).map(drop).map_err(status)
    }
    fn step(&mut self, t: f64, dt: f64) -> Result<(), StepError> {
        self.instance.do_step(t, dt, true).map_err(status)?;
        Ok(())
    }
    fn directional_derivative(
        &mut self,
        unknown: u32,
        known: u32,
    ) -> Option<Result<f64, CallError>> {
        let mut out = [0.0];
        let asked = Common2::get_directional_derivative(
            &self.instance,
            &[unknown],
            &[known],
            &[1.0],
            &mut out,
        );
        Some(asked.map(|_| out[0]).map_err(status))
    }
}

impl Backend for Fmi3 {
    fn version(&self) -> &'static str {
        "FMI 3.0"
    }
    fn set(&mut self, vrs: &[u32], values: &[f64]) -> Result<(), CallError> {
        let instance = std::cell::RefCell::new(&mut self.instance);
        self.float32.set(
            vrs,
            values,
            |v, x| {
                instance
                    .borrow_mut()
                    .set_float64(v, x)
                    .map(drop)
                    .map_err(status)
            },
            |v, x| {
                instance
                    .borrow_mut()
                    .set_float32(v, x)
                    .map(drop)
                    .map_err(status)
            },
        )
    }
    fn get(&mut self, vrs: &[u32], values: &mut [f64]) -> Result<(), CallError> {
        let instance = std::cell::RefCell::new(&mut self.instance);
        self.float32.get(
            vrs,
            values,
            |v, x| {
                instance
                    .borrow_mut()
                    .get_float64(v, x)
                    .map(drop)
                    .map_err(status)
            },
            |v, x| {
                instance
                    .borrow_mut()
                    .get_float32(v, x)
                    .map(drop)
                    .map_err(status)
            },
        )
    }
    fn begin(&mut self, _t: f64) -> Result<(), CallError> {
        Ok(())
    }
    fn initialize(&mut self, t: f64) -> Result<(), StepError> {
        Common3::enter_initialization_mode(&mut self.instance, None, t, None).map_err(status)?;
        Common3::exit_initialization_mode(&mut self.instance).map_err(status)?;
        Ok(())
    }
    fn reset(&mut self) -> Result<(), CallError> {
        Common3::reset(&mut self.instance).map(drop).map_err(status)
    }
    fn step(&mut self, t: f64, dt: f64) -> Result<(), StepError> {
        let (mut event, mut terminate, mut early, mut last) = (false, false, false, 0.0);
        self.instance
            .do_step(
                t,
                dt,
                true,
                &mut event,
                &mut terminate,
                &mut early,
                &mut last,
            )
            .map_err(status)?;
        if terminate {
            return Err(StepError::Terminated);
        }
        Ok(())
    }
}
