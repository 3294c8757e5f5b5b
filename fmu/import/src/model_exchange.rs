//! FMI 2.0 and 3.0 Model Exchange FMUs, integrated by plant-sim: `run.substeps` steps per period
//! of RK4 (the same [`Rk4`] the native plants use, so an ME FMU of a native model matches it bit
//! for bit) or forward Euler. Events, as the FMI standards lay them out:
//! - time events: a step ends at the FMU's next event time;
//! - state events: after each step the event indicators are read; a change of domain is located
//!   by bisection on the step ([`plant_models::event`]) and handled at most the scenario's
//!   `event_tolerance_s` after the crossing;
//! - step events: `completedIntegratorStep` asks for one;
//! - an input that moves an indicator across (checked at each period's start).
//!
//! Each event runs the event iteration and takes the states the FMU re-initialized.

use std::cell::RefCell;

use fmi::fmi2::instance::{Common as Common2, ModelExchange as Me2};
use fmi::fmi3::{Common as Common3, GetSet as GetSet3, ModelExchange as Me3};
use fmi::EventFlags;
use hil_core::fmu_choice::MeSolver;
use plant_models::event::{crossed, locate, MAX_INDICATORS};
use plant_models::{Plant, Rk4};
use serde::{Deserialize, Serialize};

use crate::error::{status, CallError, StepError};
use crate::Backend;
use plant_models::MAX_STATES;

/// Event times a run keeps, per kind; later ones are counted only.
pub const KEPT_EVENT_TIMES: usize = 1000;

/// The events of a Model Exchange run (`events` in plant.json and an open-loop report.json).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct EventLog {
    /// State events (an event indicator changed domain).
    pub state_events: u64,
    /// Time events (the FMU's next event time reached).
    pub time_events: u64,
    /// Step events (asked for by completedIntegratorStep).
    pub step_events: u64,
    /// Events where an input set between periods moved an indicator across.
    pub input_events: u64,
    /// When the first [`KEPT_EVENT_TIMES`] state events were handled, s.
    #[serde(with = "hil_core::float")]
    pub state_event_times_s: Vec<f64>,
    /// When the first [`KEPT_EVENT_TIMES`] time events were handled, s.
    #[serde(with = "hil_core::float")]
    pub time_event_times_s: Vec<f64>,
}

/// What caused an event.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Cause {
    State,
    Time,
    Step,
    Input,
}

impl EventLog {
    fn with_room() -> Self {
        Self {
            state_event_times_s: Vec::with_capacity(KEPT_EVENT_TIMES),
            time_event_times_s: Vec::with_capacity(KEPT_EVENT_TIMES),
            ..Self::default()
        }
    }

    /// Counts an event at `t`; no allocation (the time lists are pre-sized).
    fn count(&mut self, cause: Cause, t: f64) {
        let keep = |times: &mut Vec<f64>| {
            if times.len() < times.capacity() {
                times.push(t);
            }
        };
        match cause {
            Cause::State => {
                self.state_events += 1;
                keep(&mut self.state_event_times_s);
            }
            Cause::Time => {
                self.time_events += 1;
                keep(&mut self.time_event_times_s);
            }
            Cause::Step => self.step_events += 1,
            Cause::Input => self.input_events += 1,
        }
    }
}

/// The calls the integrator makes, for the FMI 2.0 and 3.0 ME instances of the fmi crate.
pub(crate) trait MeInstance {
    /// "FMI 2.0" or "FMI 3.0".
    const VERSION: &'static str;
    fn set_real(&mut self, vrs: &[u32], values: &[f64]) -> Result<(), CallError>;
    fn get_real(&mut self, vrs: &[u32], values: &mut [f64]) -> Result<(), CallError>;
    /// FMI 3.0 Float32 (FMI 2.0 has none).
    fn set_f32(&mut self, _vrs: &[u32], _values: &[f32]) -> Result<(), CallError> {
        Err(CallError::NoFloat32)
    }
    /// See [`MeInstance::set_f32`].
    fn get_f32(&mut self, _vrs: &[u32], _values: &mut [f32]) -> Result<(), CallError> {
        Err(CallError::NoFloat32)
    }
    /// Before parameters are set (FMI 2: fmi2SetupExperiment).
    fn begin(&mut self, t: f64) -> Result<(), CallError>;
    /// Enter and exit initialization mode at `t`.
    fn initialize(&mut self, t: f64) -> Result<(), CallError>;
    fn reset(&mut self) -> Result<(), CallError>;
    fn new_discrete_states(&mut self, flags: &mut EventFlags) -> Result<(), CallError>;
    fn enter_event_mode(&mut self) -> Result<(), CallError>;
    fn enter_continuous_time_mode(&mut self) -> Result<(), CallError>;
    fn set_time(&mut self, t: f64) -> Result<(), CallError>;
    fn set_states(&mut self, x: &[f64]) -> Result<(), CallError>;
    fn get_states(&mut self, x: &mut [f64]) -> Result<(), CallError>;
    fn derivatives(&mut self, dx: &mut [f64]) -> Result<(), CallError>;
    fn event_indicators(&mut self, z: &mut [f64]) -> Result<(), CallError>;
    /// (enter event mode, terminate).
    fn completed_step(&mut self) -> Result<(bool, bool), CallError>;
}

/// `name(args) => Trait::call;` lines: MeInstance methods that call `Trait::call(self, args)`
/// and keep only its error, as text.
macro_rules! forward {
    ($($name:ident($($arg:ident: $ty:ty),*) => $($call:ident)::+;)*) => {
        $(fn $name(&mut self, $($arg: $ty),*) -> Result<(), CallError> {
            $($call)::+(self, $($arg),*).map(drop).map_err(status)
        })*
    };
}

impl MeInstance for fmi::fmi2::instance::InstanceME {
    const VERSION: &'static str = "FMI 2.0";
    forward! {
        set_real(vrs: &[u32], values: &[f64]) => Common2::set_real;
        get_real(vrs: &[u32], values: &mut [f64]) => Common2::get_real;
        reset() => Common2::reset;
        new_discrete_states(flags: &mut EventFlags) => Me2::new_discrete_states;
        enter_event_mode() => Me2::enter_event_mode;
        enter_continuous_time_mode() => Me2::enter_continuous_time_mode;
        set_time(t: f64) => Me2::set_time;
        set_states(x: &[f64]) => Me2::set_continuous_states;
        get_states(x: &mut [f64]) => Me2::get_continuous_states;
        derivatives(dx: &mut [f64]) => Me2::get_derivatives;
    }
    fn begin(&mut self, t: f64) -> Result<(), CallError> {
        Common2::setup_experiment(self, None, t, None)
            .map(drop)
            .map_err(status)
    }
    fn initialize(&mut self, _t: f64) -> Result<(), CallError> {
        Common2::enter_initialization_mode(self).map_err(status)?;
        Common2::exit_initialization_mode(self)
            .map(drop)
            .map_err(status)
    }
    fn event_indicators(&mut self, z: &mut [f64]) -> Result<(), CallError> {
        match Me2::get_event_indicators(self, z).map_err(status)? {
            true => Ok(()),
            false => Err(CallError::Discarded("fmi2GetEventIndicators")),
        }
    }
    fn completed_step(&mut self) -> Result<(bool, bool), CallError> {
        let (mut event, mut terminate) = (false, false);
        Me2::completed_integrator_step(self, true, &mut event, &mut terminate).map_err(status)?;
        Ok((event, terminate))
    }
}

impl MeInstance for fmi::fmi3::instance::InstanceME {
    const VERSION: &'static str = "FMI 3.0";
    forward! {
        set_real(vrs: &[u32], values: &[f64]) => GetSet3::set_float64;
        get_real(vrs: &[u32], values: &mut [f64]) => GetSet3::get_float64;
        set_f32(vrs: &[u32], values: &[f32]) => GetSet3::set_float32;
        get_f32(vrs: &[u32], values: &mut [f32]) => GetSet3::get_float32;
        reset() => Common3::reset;
        new_discrete_states(flags: &mut EventFlags) => Common3::update_discrete_states;
        enter_event_mode() => Common3::enter_event_mode;
        enter_continuous_time_mode() => Me3::enter_continuous_time_mode;
        set_time(t: f64) => Me3::set_time;
        set_states(x: &[f64]) => Me3::set_continuous_states;
        get_states(x: &mut [f64]) => Me3::get_continuous_states;
        derivatives(dx: &mut [f64]) => Me3::get_continuous_state_derivatives;
    }
    fn begin(&mut self, _t: f64) -> Result<(), CallError> {
        Ok(())
    }
    fn initialize(&mut self, t: f64) -> Result<(), CallError> {
        Common3::enter_initialization_mode(self, None, t, None).map_err(status)?;
        Common3::exit_initialization_mode(self)
            .map(drop)
            .map_err(status)
    }
    fn event_indicators(&mut self, z: &mut [f64]) -> Result<(), CallError> {
        match Me3::get_event_indicators(self, z).map_err(status)? {
            true => Ok(()),
            false => Err(CallError::Discarded("fmi3GetEventIndicators")),
        }
    }
    fn completed_step(&mut self) -> Result<(bool, bool), CallError> {
        let (mut event, mut terminate) = (false, false);
        Me3::completed_integrator_step(self, true, &mut event, &mut terminate).map_err(status)?;
        Ok((event, terminate))
    }
}

/// How the integrator runs: the solver, its steps per period, the event tolerance.
#[derive(Debug, Clone, Copy)]
pub struct Integration {
    /// The integrator.
    pub solver: MeSolver,
    /// Integrator sub-steps per period.
    pub substeps: u32,
    /// How late a state event may be handled, s.
    pub event_tolerance_s: f64,
}

impl Default for Integration {
    /// RK4, one sub-step, the models' event tolerance (unused by Co-Simulation).
    fn default() -> Self {
        Self {
            solver: MeSolver::default(),
            substeps: 1,
            event_tolerance_s: plant_models::event::EVENT_TOLERANCE_S,
        }
    }
}

/// A Model Exchange FMU larger than the integrator takes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum TooLarge {
    /// Its continuous states.
    #[error("{0} continuous states, more than the {MAX_STATES} plant-sim integrates")]
    States(usize),
    /// Its event indicators.
    #[error("{0} event indicators, more than the {MAX_INDICATORS} plant-sim locates")]
    Indicators(usize),
}

/// An ME instance and the integrator over its continuous states.
pub(crate) struct Me<I: MeInstance, Imp> {
    instance: RefCell<I>,
    rk: Rk4,
    integration: Integration,
    /// Continuous states (the ModelStructure's derivatives).
    nx: usize,
    x: [f64; MAX_STATES],
    /// Event indicators, and their values after the last step or event.
    nz: usize,
    z: [f64; MAX_INDICATORS],
    /// The FMU's next time event.
    next_time_event: Option<f64>,
    events: EventLog,
    /// Its Float32 variables, converted.
    float32: crate::float32::Float32Refs,
    /// The first error an FMU call inside the integrator returned.
    failed: RefCell<Option<CallError>>,
    // Drops after the instance: it deletes the unpacked files.
    _import: Imp,
}

/// Most events handled inside one integrator step before the run is refused (an FMU that
/// keeps asking for events at the same time).
const MAX_EVENTS_PER_STEP: u32 = 10_000;

impl<I: MeInstance, Imp> Me<I, Imp> {
    /// An instance of `import` with `nx` continuous states and `nz` event indicators.
    pub(crate) fn new(
        import: Imp,
        instance: I,
        (nx, nz): (usize, usize),
        integration: Integration,
    ) -> Result<Self, TooLarge> {
        if nx > MAX_STATES {
            return Err(TooLarge::States(nx));
        }
        if nz > MAX_INDICATORS {
            return Err(TooLarge::Indicators(nz));
        }
        Ok(Self {
            instance: RefCell::new(instance),
            rk: Rk4::new(1),
            integration: Integration {
                substeps: integration.substeps.max(1),
                ..integration
            },
            nx,
            x: [0.0; MAX_STATES],
            nz,
            z: [1.0; MAX_INDICATORS],
            next_time_event: None,
            events: EventLog::with_room(),
            float32: Default::default(),
            failed: RefCell::new(None),
            _import: import,
        })
    }

    /// The same, reading and writing `float32`'s variables through fmi3Get/SetFloat32.
    pub(crate) fn with_float32(self, float32: crate::float32::Float32Refs) -> Self {
        Self { float32, ..self }
    }

    /// The event iteration: new discrete states until none is needed, then continuous time;
    /// keeps the next time event.
    fn event_iteration(&mut self) -> Result<(), StepError> {
        let instance = self.instance.get_mut();
        let mut flags = EventFlags::default();
        for _ in 0..100 {
            flags.reset();
            instance.new_discrete_states(&mut flags)?;
            if flags.terminate_simulation {
                return Err(StepError::Terminated);
            }
            if !flags.discrete_states_need_update {
                self.next_time_event = flags.next_event_time;
                instance.enter_continuous_time_mode()?;
                return Ok(());
            }
        }
        Err(StepError::Unsettled(100))
    }

    /// Handles an event at `t`: event mode, the iteration, then the states and indicators the
    /// FMU holds after it.
    fn event(&mut self, cause: Cause, t: f64) -> Result<(), StepError> {
        self.events.count(cause, t);
        self.instance.get_mut().enter_event_mode()?;
        self.event_iteration()?;
        let instance = self.instance.get_mut();
        instance.get_states(&mut self.x[..self.nx])?;
        Ok(instance.event_indicators(&mut self.z[..self.nz])?)
    }

    /// The states `len` after `t0`, from `x0`, by one step of the solver.
    fn integrate(
        &mut self,
        x0: &[f64; MAX_STATES],
        t0: f64,
        len: f64,
    ) -> Result<[f64; MAX_STATES], CallError> {
        let mut x = *x0;
        let derivatives = Derivatives {
            instance: &self.instance,
            failed: &self.failed,
            nx: self.nx,
        };
        match self.integration.solver {
            MeSolver::Rk4 => self
                .rk
                .advance(&derivatives, t0, &mut x[..self.nx], &[], len),
            MeSolver::Euler => {
                let mut dx = [0.0; MAX_STATES];
                derivatives.derivatives(t0, &x0[..self.nx], &[], &mut dx[..self.nx]);
                for (xi, di) in x.iter_mut().zip(&dx).take(self.nx) {
                    *xi += len * di;
                }
            }
        }
        match self.failed.get_mut().take() {
            Some(e) => Err(e),
            None => Ok(x),
        }
    }

    /// The event indicators at (t, x), into `z`.
    fn indicators(
        &mut self,
        t: f64,
        x: &[f64; MAX_STATES],
        z: &mut [f64; MAX_INDICATORS],
    ) -> Result<(), CallError> {
        let instance = self.instance.get_mut();
        instance.set_time(t)?;
        instance.set_states(&x[..self.nx])?;
        instance.event_indicators(&mut z[..self.nz])
    }

    /// One solver step from (t0, x) over `len`, cut at the first state event inside it.
    /// Returns the length integrated and whether it ended at a state event.
    fn step_to_event(&mut self, t0: f64, len: f64) -> Result<(f64, bool), StepError> {
        let x0 = self.x;
        let mut x = self.integrate(&x0, t0, len)?;
        let mut z = [1.0; MAX_INDICATORS];
        if self.nz == 0 {
            self.x = x;
            return Ok((len, false));
        }
        self.indicators(t0 + len, &x, &mut z)?;
        let before = self.z;
        let nz = self.nz;
        if !crossed(&before[..nz], &z[..nz]) {
            (self.x, self.z) = (x, z);
            return Ok((len, false));
        }
        let tol = self.integration.event_tolerance_s;
        let hit = locate(len, tol, |l| {
            let x = self.integrate(&x0, t0, l)?;
            self.indicators(t0 + l, &x, &mut z)?;
            Ok::<_, CallError>(crossed(&before[..nz], &z[..nz]))
        })?;
        x = self.integrate(&x0, t0, hit)?;
        self.indicators(t0 + hit, &x, &mut z)?;
        (self.x, self.z) = (x, z);
        Ok((hit, true))
    }

    /// One sub-step from `t0` to `end` (`whole` of length `h`), cut at events.
    fn sub_step(&mut self, mut t0: f64, end: f64, h: f64) -> Result<(), StepError> {
        let mut whole = true;
        for _ in 0..MAX_EVENTS_PER_STEP {
            let time_event = self
                .next_time_event
                .filter(|&te| te < end || on_time(te, end));
            let len = match time_event {
                Some(te) if !on_time(te, end) => (te - t0).max(0.0),
                _ if whole => h,
                _ => end - t0,
            };
            let (done, state_event) = self.step_to_event(t0, len)?;
            whole = false;
            t0 = match (state_event, time_event) {
                (false, None) => end,
                // At the step's end: the event at its own time (never before it, which the
                // FMU may not take as due), the state at the end.
                (false, Some(te)) if on_time(te, end) => te.max(end),
                (false, Some(te)) => te.max(t0),
                (true, _) => t0 + done,
            };
            let instance = self.instance.get_mut();
            instance.set_time(t0)?;
            instance.set_states(&self.x[..self.nx])?;
            let (step_event, terminate) = instance.completed_step()?;
            if terminate {
                return Err(StepError::Terminated);
            }
            let cause = match (state_event, time_event, step_event) {
                (true, _, _) => Some(Cause::State),
                (false, Some(_), _) => Some(Cause::Time),
                (false, None, true) => Some(Cause::Step),
                _ => None,
            };
            if let Some(cause) = cause {
                self.event(cause, t0)?;
            }
            if t0 >= end {
                return Ok(());
            }
        }
        Err(StepError::TooManyEvents {
            max: MAX_EVENTS_PER_STEP,
            t: t0,
        })
    }
}

/// Whether a time event at `te` falls on the step end `end`, within the rounding of sums of
/// steps (16 ulps of the end): it is then handled at the end, so the sample there is the
/// post-event one, as in Co-Simulation and FMPy, whichever way k·h rounded.
fn on_time(te: f64, end: f64) -> bool {
    (te - end).abs() <= 16.0 * f64::EPSILON * end.abs().max(f64::MIN_POSITIVE)
}

/// The FMU's derivative function as a [`Plant`], for [`Rk4`]: the instance, and where the
/// first failed call goes.
struct Derivatives<'a, I: MeInstance> {
    instance: &'a RefCell<I>,
    failed: &'a RefCell<Option<CallError>>,
    nx: usize,
}

// SAFETY: a `Derivatives` lives on the stack of one `Me::step` call, and `Rk4::advance` calls it
// on that thread only; `Plant`'s Send + Sync bound is for models shared across sweeps, which
// this never is.
unsafe impl<I: MeInstance> Send for Derivatives<'_, I> {}
// SAFETY: as for Send above: never shared across threads.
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
    fn set(&mut self, vrs: &[u32], values: &[f64]) -> Result<(), CallError> {
        let instance = &self.instance;
        self.float32.set(
            vrs,
            values,
            |v, x| instance.borrow_mut().set_real(v, x),
            |v, x| instance.borrow_mut().set_f32(v, x),
        )
    }
    fn get(&mut self, vrs: &[u32], values: &mut [f64]) -> Result<(), CallError> {
        let instance = &self.instance;
        self.float32.get(
            vrs,
            values,
            |v, x| instance.borrow_mut().get_real(v, x),
            |v, x| instance.borrow_mut().get_f32(v, x),
        )
    }
    fn begin(&mut self, t: f64) -> Result<(), CallError> {
        self.instance.get_mut().begin(t)
    }
    fn initialize(&mut self, t: f64) -> Result<(), StepError> {
        self.instance.get_mut().initialize(t)?;
        self.event_iteration()?;
        let instance = self.instance.get_mut();
        instance.set_time(t)?;
        instance.get_states(&mut self.x[..self.nx])?;
        Ok(instance.event_indicators(&mut self.z[..self.nz])?)
    }
    fn reset(&mut self) -> Result<(), CallError> {
        self.next_time_event = None;
        self.instance.get_mut().reset()
    }
    fn step(&mut self, t: f64, dt: f64) -> Result<(), StepError> {
        if self.nz > 0 {
            let mut z = [1.0; MAX_INDICATORS];
            self.instance
                .get_mut()
                .event_indicators(&mut z[..self.nz])?;
            if crossed(&self.z[..self.nz], &z[..self.nz]) {
                self.event(Cause::Input, t)?;
            }
        }
        let substeps = self.integration.substeps;
        let h = dt / f64::from(substeps);
        for s in 0..substeps {
            let t0 = t + h * f64::from(s);
            let end = if s + 1 == substeps {
                t + dt
            } else {
                t + h * f64::from(s + 1)
            };
            self.sub_step(t0, end, h)?;
        }
        Ok(())
    }
    fn events(&self) -> Option<&EventLog> {
        Some(&self.events)
    }
}
