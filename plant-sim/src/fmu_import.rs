//! FMI 2.0 and 3.0 FMUs as HIL plants: [`FmuPlant`] maps an FMU opened by [`hil_fmu_import`] onto
//! the loop's states, input and initial state, and steps it as a [`Stepper`].

use std::path::Path;

use hil_fmu_import::model_description::{FmiVersion, ModelDescription};
use hil_fmu_import::{lookup, Backend, Chosen, Integration, Kind, OpenError, VariableError};

pub use hil_fmu_import::{
    archive, default_fmu_dir, fmu_log, model_description, resolve_path, EventLog, KEPT_EVENT_TIMES,
};

use crate::stepper::{Stepper, StepperError};
use crate::MAX_STATES;

/// Why an FMU cannot serve as a plant.
#[derive(Debug, thiserror::Error)]
pub enum FmuError {
    /// The FMU cannot be opened.
    #[error(transparent)]
    Open(#[from] OpenError),
    /// A mapped variable is missing or unusable.
    #[error(transparent)]
    Variable(#[from] VariableError),
    /// run.initial_state cannot be set and is not where the FMU starts by itself.
    #[error(
        "FMU {path} starts in {has:?} by its own start values, not in run.initial_state \
         {wanted:?}, and plant.initial_state names no variables to set it: name them, or make \
         run.initial_state the FMU's start"
    )]
    StartState {
        /// The FMU.
        path: String,
        /// Its start state.
        has: Vec<f64>,
        /// run.initial_state.
        wanted: Vec<f64>,
    },
    #[error("FMU {path}: {call} failed: {detail}")]
    /// An FMI call during initialization failed.
    Call {
        /// The FMU.
        path: String,
        /// The FMI function.
        call: &'static str,
        /// Its status and message.
        detail: String,
    },
}

/// The variable mapping an FMU plant needs.
#[derive(Debug, Clone)]
pub struct Mapping<'a> {
    /// The FMU's variables that are the loop's states, in the loop's order.
    pub states: &'a [String],
    /// Their derivatives ("" where the FMU gives none: estimated).
    pub derivatives: &'a [String],
    /// "" for an FMU without inputs (open loop only).
    pub input: &'a str,
    /// The parameters that set the initial state.
    pub initial_state_vars: &'a [String],
    /// The initial state, one value per `initial_state_vars`.
    pub initial_state: &'a [f64],
    /// Parameters to set before initialization.
    pub parameters: &'a [(String, f64)],
    /// Which interface to run.
    pub interface: hil_common::scenario::FmuInterface,
    /// Model Exchange: integrator sub-steps per period.
    pub substeps: u32,
    /// Model Exchange: the integrator.
    pub solver: hil_common::scenario::MeSolver,
    /// Model Exchange: how late a state event may be handled, s.
    pub event_tolerance_s: f64,
}

/// A Co-Simulation FMU with the controller's signal mapping.
pub struct FmuPlant {
    backend: Box<dyn Backend>,
    path: String,
    names: Vec<String>,
    state_refs: Vec<u32>,
    derivative_refs: Vec<Option<u32>>,
    input_ref: Option<u32>,
    initial_refs: Vec<u32>,
    parameter_refs: Vec<u32>,
    parameter_values: Vec<f64>,
    previous: Option<(f64, [f64; MAX_STATES])>,
    variable_steps: bool,
    /// Each state's unit, as the FMU declares it.
    units: Vec<Option<String>>,
    /// "Co-Simulation", or "Model Exchange (...)".
    interface: String,
    /// What a step calls, for messages: fmi2DoStep, fmi3DoStep or the ME integration.
    step_call: &'static str,
    /// The mapped input's and derivatives' names, for messages.
    input_name: String,
    derivative_names: Vec<String>,
    /// The time of the last call that had one, for messages of calls that have none.
    last_t: f64,
}

/// An FMU's refusal of `call` at `t`, naming the FMU and `what` was touched, with what the FMU
/// logged.
#[cold]
#[inline(never)]
fn refusal(
    path: &str,
    call: &'static str,
    t: f64,
    what: &str,
    detail: impl std::fmt::Display,
) -> StepperError {
    StepperError::Fmu {
        call,
        t,
        detail: fmu_log::with_fmu_log(format!("FMU {path}, {what}: {detail}")),
    }
}

/// The value references a mapping names, each checked for its kind and causality.
struct Refs {
    states: Vec<u32>,
    derivatives: Vec<Option<u32>>,
    input: Option<u32>,
    initial: Vec<u32>,
    parameters: Vec<u32>,
}

impl Refs {
    /// Looks every mapped name up in the model description; Err names the first that is not
    /// there or not of a kind its role accepts.
    fn mapped(md: &ModelDescription, shown: &str, mapping: &Mapping<'_>) -> Result<Self, FmuError> {
        let lookup =
            |name: &str, wanted: &[Kind], role: &str| lookup(md, shown, name, wanted, role);
        let readable = [Kind::Output, Kind::Local];
        let settable = [Kind::Parameter, Kind::Input, Kind::Local, Kind::Output];
        let state_refs = mapping
            .states
            .iter()
            .map(|n| lookup(n, &readable, "a state"))
            .collect::<Result<Vec<_>, _>>()?;
        let derivative_refs = mapping
            .derivatives
            .iter()
            .map(|n| {
                if n.is_empty() {
                    Ok(None)
                } else {
                    lookup(n, &readable, "a derivative").map(Some)
                }
            })
            .collect::<Result<Vec<_>, _>>()?;
        let input_ref = if mapping.input.is_empty() {
            None
        } else {
            Some(lookup(mapping.input, &[Kind::Input], "the input")?)
        };
        let initial_refs = mapping
            .initial_state_vars
            .iter()
            .map(|n| lookup(n, &settable, "an initial state"))
            .collect::<Result<Vec<_>, _>>()?;
        let parameter_refs = mapping
            .parameters
            .iter()
            .map(|(n, _)| lookup(n, &[Kind::Parameter, Kind::Input], "a parameter"))
            .collect::<Result<Vec<_>, _>>()?;
        Ok(Self {
            states: state_refs,
            derivatives: derivative_refs,
            input: input_ref,
            initial: initial_refs,
            parameters: parameter_refs,
        })
    }
}

impl FmuPlant {
    /// Opens, maps, instantiates and initializes the FMU at t = 0.
    pub fn open(path: &Path, mapping: &Mapping<'_>) -> Result<Self, FmuError> {
        let shown = path.display().to_string();
        let integration = Integration {
            solver: mapping.solver,
            substeps: mapping.substeps,
            event_tolerance_s: mapping.event_tolerance_s,
        };
        let opened = hil_fmu_import::open(path, mapping.interface, integration, "plant")?;
        let (backend, md, chosen) = (opened.backend, opened.description, opened.interface);
        let (variable_steps, interface) = match &chosen {
            Chosen::CoSimulation(cs) => (cs.variable_step, "Co-Simulation".to_owned()),
            Chosen::ModelExchange(_) => (
                true,
                format!(
                    "Model Exchange (plant-sim {}, {} sub-step(s) per period, {} event \
                     indicator(s))",
                    mapping.solver.name(),
                    mapping.substeps.max(1),
                    md.event_indicators
                ),
            ),
        };
        let refs = Refs::mapped(&md, &shown, mapping)?;
        let mut plant = Self {
            backend,
            path: shown,
            names: mapping.states.to_vec(),
            state_refs: refs.states,
            derivative_refs: refs.derivatives,
            input_ref: refs.input,
            initial_refs: refs.initial,
            parameter_refs: refs.parameters,
            parameter_values: mapping.parameters.iter().map(|(_, v)| *v).collect(),
            previous: None,
            variable_steps,
            step_call: match (md.version, interface.starts_with("Model")) {
                (_, true) => "the Model Exchange integration",
                (FmiVersion::Fmi2, false) => "fmi2DoStep",
                (FmiVersion::Fmi3, false) => "fmi3DoStep",
            },
            interface,
            units: mapping
                .states
                .iter()
                .map(|n| md.variable(n).and_then(|v| v.unit.clone()))
                .collect(),
            last_t: 0.0,
            input_name: mapping.input.to_owned(),
            derivative_names: mapping.derivatives.to_vec(),
        };
        plant
            .initialize(0.0, mapping.initial_state)
            .map_err(|e| FmuError::Call {
                path: plant.path.clone(),
                call: "initialization",
                detail: e.to_string(),
            })?;
        if plant.initial_refs.is_empty() && !mapping.initial_state.is_empty() {
            plant.check_start(mapping.initial_state)?;
        }
        Ok(plant)
    }

    /// Err unless an FMU whose start state cannot be set starts in `wanted` by itself.
    fn check_start(&mut self, wanted: &[f64]) -> Result<(), FmuError> {
        let mut x = [0.0; MAX_STATES];
        self.read_state(&mut x).map_err(|e| FmuError::Call {
            path: self.path.clone(),
            call: "get states",
            detail: e.to_string(),
        })?;
        let has = &x[..wanted.len()];
        let same = has
            .iter()
            .zip(wanted)
            .all(|(a, b)| (a - b).abs() <= 1e-12 * a.abs().max(b.abs()).max(1.0));
        if same {
            return Ok(());
        }
        Err(FmuError::StartState {
            path: self.path.clone(),
            has: has.to_vec(),
            wanted: wanted.to_vec(),
        })
    }

    fn set_input(&mut self, t: f64, u: f64) -> Result<(), StepperError> {
        match self.input_ref {
            Some(vr) => self.backend.set(&[vr], &[u]).map_err(|detail| {
                let what = format!("input {} = {u}", self.input_name);
                refusal(&self.path, "set input", t, &what, detail)
            }),
            None => Ok(()),
        }
    }

    /// Parameters, initial state, then initialization mode at time `t`.
    fn initialize(&mut self, t: f64, x0: &[f64]) -> Result<(), StepperError> {
        self.last_t = t;
        let path = self.path.clone();
        let fail = |call: &'static str| {
            let path = path.clone();
            move |detail: hil_fmu_import::StepError| {
                refusal(&path, call, t, "initialization", detail)
            }
        };
        let called = |e: hil_fmu_import::CallError| hil_fmu_import::StepError::Call(e);
        self.backend
            .begin(t)
            .map_err(called)
            .map_err(fail("setup"))?;
        if !self.parameter_refs.is_empty() {
            self.backend
                .set(&self.parameter_refs, &self.parameter_values)
                .map_err(called)
                .map_err(fail("set parameters"))?;
        }
        if !self.initial_refs.is_empty() && !x0.is_empty() {
            self.backend
                .set(&self.initial_refs, x0)
                .map_err(called)
                .map_err(fail("set initial state"))?;
        }
        self.backend
            .initialize(t)
            .map_err(fail("initialization mode"))?;
        self.previous = None;
        Ok(())
    }
}

impl Stepper for FmuPlant {
    fn states(&self) -> usize {
        self.state_refs.len()
    }

    fn state_names(&self) -> Vec<String> {
        self.names.clone()
    }

    fn read_state(&mut self, x: &mut [f64]) -> Result<(), StepperError> {
        let n = self.state_refs.len();
        let t = self.last_t;
        let names = &self.names;
        self.backend
            .get(&self.state_refs, &mut x[..n])
            .map_err(|detail| {
                let what = format!("states {} ({})", names.join(", "), self.backend.version());
                refusal(&self.path, "get states", t, &what, detail)
            })
    }

    fn read_derivatives(&mut self, t: f64, u: f64, xdot: &mut [f64]) -> Result<(), StepperError> {
        let n = self.state_refs.len();
        self.last_t = t;
        self.set_input(t, u)?;
        let mut x = [0.0; MAX_STATES];
        self.read_state(&mut x)?;
        for j in 0..n {
            xdot[j] = match self.derivative_refs[j] {
                Some(vr) => {
                    let mut v = [0.0];
                    self.backend.get(&[vr], &mut v).map_err(|detail| {
                        let what = format!("derivative {}", self.derivative_names[j]);
                        refusal(&self.path, "get derivative", t, &what, detail)
                    })?;
                    v[0]
                }
                None => match &self.previous {
                    Some((t0, x0)) if t > *t0 => (x[j] - x0[j]) / (t - t0),
                    _ => 0.0,
                },
            };
        }
        self.previous = Some((t, x));
        Ok(())
    }

    fn step(&mut self, t: f64, dt: f64, u: f64) -> Result<(), StepperError> {
        let call = self.step_call;
        self.set_input(t, u)?;
        self.last_t = t;
        self.backend
            .step(t, dt)
            .map_err(|detail| refusal(&self.path, call, t, &format!("a step of {dt} s"), detail))?;
        self.last_t = t + dt;
        Ok(())
    }

    fn restart(&mut self, t: f64, x0: &[f64]) -> Result<(), StepperError> {
        if self.initial_refs.is_empty() {
            return Err(StepperError::Fmu {
                call: "restart",
                t,
                detail:
                    "the scenario names no plant.initial_state variables to hand the state over"
                        .into(),
            });
        }
        self.backend
            .reset()
            .map_err(|detail| refusal(&self.path, "reset", t, "the swap's restart", detail))?;
        self.initialize(t, x0)
    }

    fn has_input(&self) -> bool {
        self.input_ref.is_some()
    }

    fn events(&self) -> Option<EventLog> {
        self.backend.events().cloned()
    }

    fn takes_state(&self) -> bool {
        !self.initial_refs.is_empty()
    }

    fn splits_periods(&self) -> bool {
        self.variable_steps
    }

    fn may_hang(&self) -> bool {
        true
    }

    fn describe(&self) -> String {
        let estimated: Vec<&str> = self
            .derivative_refs
            .iter()
            .zip(&self.names)
            .filter(|(d, _)| d.is_none())
            .map(|(_, n)| n.as_str())
            .collect();
        let states: Vec<String> = self
            .names
            .iter()
            .zip(&self.units)
            .map(|(n, u)| match u {
                Some(u) => format!("{n} [{u}]"),
                None => n.clone(),
            })
            .collect();
        let mut base = format!(
            "{} {} FMU {}, states {}",
            self.backend.version(),
            self.interface,
            self.path,
            states.join(", ")
        );
        if !self.variable_steps {
            base.push_str(" (fixed communication step: commands act from the next sample, period splitting disabled)");
        }
        if estimated.is_empty() {
            base
        } else {
            format!(
                "{base} (derivatives of {} by backward finite difference)",
                estimated.join(", ")
            )
        }
    }
}
