//! FMI 2.0 Model Exchange FMUs, integrated by plant-sim's own RK4 (`run.substeps` sub-steps per
//! period, the same [`Rk4`] the native plants use, so an ME FMU of a native model matches it bit
//! for bit). After each sub-step `fmi2CompletedIntegratorStep`; a step event runs the event
//! iteration. FMUs with event indicators (state events) or time events are refused at load:
//! locating them is not built yet.

use std::cell::RefCell;

use fmi::fmi2::import::Fmi2Import;
use fmi::fmi2::instance::{Common as _, InstanceME, ModelExchange as _};
use fmi::EventFlags;
use plant_models::{Plant, Rk4};

use super::{text, Backend};
use crate::MAX_STATES;

/// An FMI 2.0 ME instance and the integrator over its continuous states.
pub(super) struct Fmi2Me {
    instance: RefCell<InstanceME>,
    rk: Rk4,
    substeps: u32,
    /// Continuous states (the ModelStructure's derivatives).
    nx: usize,
    x: [f64; MAX_STATES],
    /// The first error an FMU call inside the integrator returned.
    failed: RefCell<Option<String>>,
    // Drops after the instance: it deletes the unpacked files.
    _import: Fmi2Import,
}

impl Fmi2Me {
    /// An instance of `import` with `nx` continuous states, `substeps` RK4 steps per period.
    pub(super) fn new(
        import: Fmi2Import,
        instance: InstanceME,
        nx: usize,
        substeps: u32,
    ) -> Result<Self, String> {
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
            instance.new_discrete_states(&mut flags).map_err(text)?;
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
                instance.enter_continuous_time_mode().map_err(text)?;
                return Ok(());
            }
        }
        Err("the event iteration did not end in 100 rounds".into())
    }
}

/// The FMU's derivative function as a [`Plant`], for [`Rk4`].
struct Derivatives<'a> {
    fmu: &'a Fmi2Me,
}

// SAFETY: a `Derivatives` lives on the stack of one `Fmi2Me::step` call, and `Rk4::advance`
// calls it on that thread only; `Plant`'s Send + Sync bound is for models shared across sweeps,
// which this never is.
unsafe impl Send for Derivatives<'_> {}
unsafe impl Sync for Derivatives<'_> {}

impl Plant for Derivatives<'_> {
    fn states(&self) -> usize {
        self.fmu.nx
    }
    fn inputs(&self) -> usize {
        0
    }
    fn state_names(&self) -> &[&'static str] {
        &[]
    }
    fn derivatives(&self, t: f64, x: &[f64], _u: &[f64], dx: &mut [f64]) {
        let mut instance = self.fmu.instance.borrow_mut();
        let result = instance
            .set_time(t)
            .and_then(|_| instance.set_continuous_states(x))
            .and_then(|_| instance.get_derivatives(dx));
        if let Err(e) = result {
            self.fmu.failed.borrow_mut().get_or_insert(text(e));
            dx.fill(f64::NAN);
        }
    }
}

impl Backend for Fmi2Me {
    fn version(&self) -> &'static str {
        "FMI 2.0"
    }
    fn set(&mut self, vrs: &[u32], values: &[f64]) -> Result<(), String> {
        self.instance
            .get_mut()
            .set_real(vrs, values)
            .map(drop)
            .map_err(text)
    }
    fn get(&mut self, vrs: &[u32], values: &mut [f64]) -> Result<(), String> {
        self.instance
            .get_mut()
            .get_real(vrs, values)
            .map(drop)
            .map_err(text)
    }
    fn begin(&mut self, t: f64) -> Result<(), String> {
        self.instance
            .get_mut()
            .setup_experiment(None, t, None)
            .map(drop)
            .map_err(text)
    }
    fn initialize(&mut self, t: f64) -> Result<(), String> {
        let instance = self.instance.get_mut();
        instance.enter_initialization_mode().map_err(text)?;
        instance.exit_initialization_mode().map_err(text)?;
        self.event_iteration()?;
        let instance = self.instance.get_mut();
        instance.set_time(t).map_err(text)?;
        instance
            .get_continuous_states(&mut self.x[..self.nx])
            .map(drop)
            .map_err(text)
    }
    fn reset(&mut self) -> Result<(), String> {
        self.instance.get_mut().reset().map(drop).map_err(text)
    }
    fn step(&mut self, t: f64, dt: f64) -> Result<(), String> {
        let h = dt / f64::from(self.substeps);
        let mut x = self.x;
        for s in 0..self.substeps {
            let t0 = t + h * f64::from(s);
            let mut rk = std::mem::replace(&mut self.rk, Rk4::new(1));
            rk.advance(&Derivatives { fmu: self }, t0, &mut x[..self.nx], &[], h);
            self.rk = rk;
            if let Some(e) = self.failed.get_mut().take() {
                return Err(e);
            }
            let instance = self.instance.get_mut();
            instance.set_time(t0 + h).map_err(text)?;
            instance
                .set_continuous_states(&x[..self.nx])
                .map_err(text)?;
            let (mut event, mut terminate) = (false, false);
            instance
                .completed_integrator_step(true, &mut event, &mut terminate)
                .map_err(text)?;
            if terminate {
                return Err("the FMU asked to terminate".into());
            }
            if event {
                instance.enter_event_mode().map_err(text)?;
                self.event_iteration()?;
                self.instance
                    .get_mut()
                    .get_continuous_states(&mut x[..self.nx])
                    .map_err(text)?;
            }
        }
        self.x = x;
        Ok(())
    }
}
