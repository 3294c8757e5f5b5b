//! FMI 2.0 and 3.0 Model Exchange FMUs, integrated by plant-sim's own RK4 (`run.substeps` sub-steps per
//! period, the same [`Rk4`] the native plants use, so an ME FMU of a native model matches it bit
//! for bit). After each sub-step `fmi2CompletedIntegratorStep`; a step event runs the event
//! iteration. FMUs with event indicators (state events) or time events are refused at load:
//! locating them is not built yet.

use std::cell::RefCell;

use fmi::EventFlags;
use plant_models::{Plant, Rk4};

use super::{text, Backend};
use crate::MAX_STATES;

/// The calls the integrator makes, for the FMI 2.0 and 3.0 ME instances of the fmi crate.
pub(super) trait MeInstance {
    /// "FMI 2.0" or "FMI 3.0".
    const VERSION: &'static str;
    fn set_real(&mut self, vrs: &[u32], values: &[f64]) -> Result<(), String>;
    fn get_real(&mut self, vrs: &[u32], values: &mut [f64]) -> Result<(), String>;
    /// Before parameters are set (FMI 2: fmi2SetupExperiment).
    fn begin(&mut self, t: f64) -> Result<(), String>;
    /// Enter and exit initialization mode at `t`.
    fn initialize(&mut self, t: f64) -> Result<(), String>;
    fn reset(&mut self) -> Result<(), String>;
    fn new_discrete_states(&mut self, flags: &mut EventFlags) -> Result<(), String>;
    fn enter_event_mode(&mut self) -> Result<(), String>;
    fn enter_continuous_time_mode(&mut self) -> Result<(), String>;
    fn set_time(&mut self, t: f64) -> Result<(), String>;
    fn set_states(&mut self, x: &[f64]) -> Result<(), String>;
    fn get_states(&mut self, x: &mut [f64]) -> Result<(), String>;
    fn derivatives(&mut self, dx: &mut [f64]) -> Result<(), String>;
    /// (enter event mode, terminate).
    fn completed_step(&mut self) -> Result<(bool, bool), String>;
}

impl MeInstance for fmi::fmi2::instance::InstanceME {
    const VERSION: &'static str = "FMI 2.0";
    fn set_real(&mut self, vrs: &[u32], values: &[f64]) -> Result<(), String> {
        use fmi::fmi2::instance::Common;
        Common::set_real(self, vrs, values).map(drop).map_err(text)
    }
    fn get_real(&mut self, vrs: &[u32], values: &mut [f64]) -> Result<(), String> {
        use fmi::fmi2::instance::Common;
        Common::get_real(self, vrs, values).map(drop).map_err(text)
    }
    fn begin(&mut self, t: f64) -> Result<(), String> {
        use fmi::fmi2::instance::Common;
        self.setup_experiment(None, t, None).map(drop).map_err(text)
    }
    fn initialize(&mut self, _t: f64) -> Result<(), String> {
        use fmi::fmi2::instance::Common;
        self.enter_initialization_mode().map_err(text)?;
        self.exit_initialization_mode().map(drop).map_err(text)
    }
    fn reset(&mut self) -> Result<(), String> {
        use fmi::fmi2::instance::Common;
        Common::reset(self).map(drop).map_err(text)
    }
    fn new_discrete_states(&mut self, flags: &mut EventFlags) -> Result<(), String> {
        use fmi::fmi2::instance::ModelExchange;
        ModelExchange::new_discrete_states(self, flags)
            .map(drop)
            .map_err(text)
    }
    fn enter_event_mode(&mut self) -> Result<(), String> {
        use fmi::fmi2::instance::ModelExchange;
        ModelExchange::enter_event_mode(self)
            .map(drop)
            .map_err(text)
    }
    fn enter_continuous_time_mode(&mut self) -> Result<(), String> {
        use fmi::fmi2::instance::ModelExchange;
        ModelExchange::enter_continuous_time_mode(self)
            .map(drop)
            .map_err(text)
    }
    fn set_time(&mut self, t: f64) -> Result<(), String> {
        use fmi::fmi2::instance::ModelExchange;
        ModelExchange::set_time(self, t).map(drop).map_err(text)
    }
    fn set_states(&mut self, x: &[f64]) -> Result<(), String> {
        use fmi::fmi2::instance::ModelExchange;
        ModelExchange::set_continuous_states(self, x)
            .map(drop)
            .map_err(text)
    }
    fn get_states(&mut self, x: &mut [f64]) -> Result<(), String> {
        use fmi::fmi2::instance::ModelExchange;
        ModelExchange::get_continuous_states(self, x)
            .map(drop)
            .map_err(text)
    }
    fn derivatives(&mut self, dx: &mut [f64]) -> Result<(), String> {
        use fmi::fmi2::instance::ModelExchange;
        ModelExchange::get_derivatives(self, dx)
            .map(drop)
            .map_err(text)
    }
    fn completed_step(&mut self) -> Result<(bool, bool), String> {
        use fmi::fmi2::instance::ModelExchange;
        let (mut event, mut terminate) = (false, false);
        ModelExchange::completed_integrator_step(self, true, &mut event, &mut terminate)
            .map_err(text)?;
        Ok((event, terminate))
    }
}

impl MeInstance for fmi::fmi3::instance::InstanceME {
    const VERSION: &'static str = "FMI 3.0";
    fn set_real(&mut self, vrs: &[u32], values: &[f64]) -> Result<(), String> {
        use fmi::fmi3::GetSet;
        self.set_float64(vrs, values).map(drop).map_err(text)
    }
    fn get_real(&mut self, vrs: &[u32], values: &mut [f64]) -> Result<(), String> {
        use fmi::fmi3::GetSet;
        self.get_float64(vrs, values).map(drop).map_err(text)
    }
    fn begin(&mut self, _t: f64) -> Result<(), String> {
        Ok(())
    }
    fn initialize(&mut self, t: f64) -> Result<(), String> {
        use fmi::fmi3::Common;
        self.enter_initialization_mode(None, t, None)
            .map_err(text)?;
        self.exit_initialization_mode().map(drop).map_err(text)
    }
    fn reset(&mut self) -> Result<(), String> {
        use fmi::fmi3::Common;
        Common::reset(self).map(drop).map_err(text)
    }
    fn new_discrete_states(&mut self, flags: &mut EventFlags) -> Result<(), String> {
        use fmi::fmi3::Common;
        self.update_discrete_states(flags).map(drop).map_err(text)
    }
    fn enter_event_mode(&mut self) -> Result<(), String> {
        use fmi::fmi3::Common;
        Common::enter_event_mode(self).map(drop).map_err(text)
    }
    fn enter_continuous_time_mode(&mut self) -> Result<(), String> {
        use fmi::fmi3::ModelExchange;
        ModelExchange::enter_continuous_time_mode(self)
            .map(drop)
            .map_err(text)
    }
    fn set_time(&mut self, t: f64) -> Result<(), String> {
        use fmi::fmi3::ModelExchange;
        ModelExchange::set_time(self, t).map(drop).map_err(text)
    }
    fn set_states(&mut self, x: &[f64]) -> Result<(), String> {
        use fmi::fmi3::ModelExchange;
        ModelExchange::set_continuous_states(self, x)
            .map(drop)
            .map_err(text)
    }
    fn get_states(&mut self, x: &mut [f64]) -> Result<(), String> {
        use fmi::fmi3::ModelExchange;
        ModelExchange::get_continuous_states(self, x)
            .map(drop)
            .map_err(text)
    }
    fn derivatives(&mut self, dx: &mut [f64]) -> Result<(), String> {
        use fmi::fmi3::ModelExchange;
        self.get_continuous_state_derivatives(dx)
            .map(drop)
            .map_err(text)
    }
    fn completed_step(&mut self) -> Result<(bool, bool), String> {
        use fmi::fmi3::ModelExchange;
        let (mut event, mut terminate) = (false, false);
        ModelExchange::completed_integrator_step(self, true, &mut event, &mut terminate)
            .map_err(text)?;
        Ok((event, terminate))
    }
}

/// An ME instance and the integrator over its continuous states.
pub(super) struct Me<I: MeInstance, Imp> {
    instance: RefCell<I>,
    rk: Rk4,
    substeps: u32,
    /// Continuous states (the ModelStructure's derivatives).
    nx: usize,
    x: [f64; MAX_STATES],
    /// The first error an FMU call inside the integrator returned.
    failed: RefCell<Option<String>>,
    // Drops after the instance: it deletes the unpacked files.
    _import: Imp,
}

impl<I: MeInstance, Imp> Me<I, Imp> {
    /// An instance of `import` with `nx` continuous states, `substeps` RK4 steps per period.
    pub(super) fn new(import: Imp, instance: I, nx: usize, substeps: u32) -> Result<Self, String> {
        if nx > MAX_STATES {
            return Err(format!(
                "{nx} continuous states, more than the {MAX_STATES} plant-sim integrates"
            ));
        }
        Ok(Self {
            instance: RefCell::new(instance),
            rk: Rk4::new(1),
            substeps: substeps.max(1),
            nx,
            x: [0.0; MAX_STATES],
            failed: RefCell::new(None),
            _import: import,
        })
    }

    /// The event iteration: new discrete states until none is needed, then continuous time.
    fn event_iteration(&mut self) -> Result<(), String> {
        let instance = self.instance.get_mut();
        let mut flags = EventFlags::default();
        for _ in 0..100 {
            flags.reset();
            instance.new_discrete_states(&mut flags)?;
            if flags.terminate_simulation {
                return Err("the FMU asked to terminate".into());
            }
            if !flags.discrete_states_need_update {
                if let Some(t) = flags.next_event_time {
                    return Err(format!(
                        "the FMU has a time event at t = {t} s; Model Exchange time events are \
                         not handled yet"
                    ));
                }
                instance.enter_continuous_time_mode()?;
                return Ok(());
            }
        }
        Err("the event iteration did not end in 100 rounds".into())
    }
}

/// The FMU's derivative function as a [`Plant`], for [`Rk4`]: the instance, and where the
/// first failed call goes.
struct Derivatives<'a, I: MeInstance> {
    instance: &'a RefCell<I>,
    failed: &'a RefCell<Option<String>>,
    nx: usize,
}

// SAFETY: a `Derivatives` lives on the stack of one `Me::step` call, and `Rk4::advance` calls it
// on that thread only; `Plant`'s Send + Sync bound is for models shared across sweeps, which
// this never is.
unsafe impl<I: MeInstance> Send for Derivatives<'_, I> {}
unsafe impl<I: MeInstance> Sync for Derivatives<'_, I> {}

impl<I: MeInstance> Plant for Derivatives<'_, I> {
    fn states(&self) -> usize {
        self.nx
    }
    fn inputs(&self) -> usize {
        0
    }
    fn state_names(&self) -> &[&'static str] {
        &[]
    }
    fn derivatives(&self, t: f64, x: &[f64], _u: &[f64], dx: &mut [f64]) {
        let mut instance = self.instance.borrow_mut();
        let result = instance
            .set_time(t)
            .and_then(|()| instance.set_states(x))
            .and_then(|()| instance.derivatives(dx));
        if let Err(e) = result {
            self.failed.borrow_mut().get_or_insert(e);
            dx.fill(f64::NAN);
        }
    }
}

impl<I: MeInstance, Imp> Backend for Me<I, Imp> {
    fn version(&self) -> &'static str {
        I::VERSION
    }
    fn set(&mut self, vrs: &[u32], values: &[f64]) -> Result<(), String> {
        self.instance.get_mut().set_real(vrs, values)
    }
    fn get(&mut self, vrs: &[u32], values: &mut [f64]) -> Result<(), String> {
        self.instance.get_mut().get_real(vrs, values)
    }
    fn begin(&mut self, t: f64) -> Result<(), String> {
        self.instance.get_mut().begin(t)
    }
    fn initialize(&mut self, t: f64) -> Result<(), String> {
        self.instance.get_mut().initialize(t)?;
        self.event_iteration()?;
        let instance = self.instance.get_mut();
        instance.set_time(t)?;
        instance.get_states(&mut self.x[..self.nx])
    }
    fn reset(&mut self) -> Result<(), String> {
        self.instance.get_mut().reset()
    }
    fn step(&mut self, t: f64, dt: f64) -> Result<(), String> {
        let h = dt / f64::from(self.substeps);
        let mut x = self.x;
        for s in 0..self.substeps {
            let t0 = t + h * f64::from(s);
            let derivatives = Derivatives {
                instance: &self.instance,
                failed: &self.failed,
                nx: self.nx,
            };
            self.rk.advance(&derivatives, t0, &mut x[..self.nx], &[], h);
            if let Some(e) = self.failed.get_mut().take() {
                return Err(e);
            }
            let instance = self.instance.get_mut();
            instance.set_time(t0 + h)?;
            instance.set_states(&x[..self.nx])?;
            let (event, terminate) = instance.completed_step()?;
            if terminate {
                return Err("the FMU asked to terminate".into());
            }
            if event {
                instance.enter_event_mode()?;
                self.event_iteration()?;
                self.instance.get_mut().get_states(&mut x[..self.nx])?;
            }
        }
        self.x = x;
        Ok(())
    }
}
