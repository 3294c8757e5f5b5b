//! FMI 2.0 and 3.0 Co-Simulation FMUs as HIL plants. The `fmi` crate drives the binary
//! interface; [`model_description`] reads the XML tolerantly (fmi 0.8's schema refuses valid
//! FMUs), [`archive`] unpacks, [`fmu_log`] keeps what the FMU logs for the messages.

use std::path::{Path, PathBuf};

use fmi::fmi2::import::Fmi2Import;
use fmi::fmi2::instance::{CoSimulation as _, Common as Common2, InstanceCS as Instance2};
use fmi::fmi3::import::Fmi3Import;
use fmi::fmi3::instance::InstanceCS as Instance3;
use fmi::fmi3::{CoSimulation as _, Common as Common3, Fmi3Model as _, GetSet as _};
use fmi::traits::FmiImport;

pub mod archive;
mod backend;
mod float32;
pub mod fmu_log;
pub mod model_description;
mod model_exchange;

pub(crate) use backend::Backend;
use backend::{Fmi2, Fmi3};
use hil_common::scenario::FmuInterface;
use model_description::{Causality, FmiVersion, ModelDescription, VariableType};
pub use model_exchange::{EventLog, KEPT_EVENT_TIMES};

use crate::stepper::{StepError, Stepper};
use crate::MAX_STATES;
use plant_models::event::MAX_INDICATORS;

/// Why an FMU cannot serve as a plant.
#[derive(Debug, thiserror::Error)]
pub enum FmuError {
    /// The archive or its modelDescription.xml could not be read.
    #[error("cannot open FMU {path}: {detail}")]
    Open {
        /// The FMU.
        path: String,
        /// Why.
        detail: String,
    },
    /// Neither FMI 2.0 nor 3.0.
    #[error("FMU {path} is FMI {version}; plant-sim loads FMI 2.0 and 3.0 Co-Simulation FMUs")]
    Version {
        /// The FMU.
        path: String,
        /// The FMI version it declares.
        version: String,
    },
    /// No Co-Simulation interface.
    #[error(
        "FMU {path} has no Co-Simulation interface ({has}); plant-sim imports Co-Simulation FMUs"
    )]
    NotCoSimulation {
        /// The FMU.
        path: String,
        /// The interfaces it has, by their names in the standard.
        has: String,
    },
    /// No shared library for this platform.
    #[error("FMU {path} has no binary for this platform: {detail}")]
    NoBinary {
        /// The FMU.
        path: String,
        /// What was looked for.
        detail: String,
    },
    #[error("FMU {path}: variable `{name}` {problem}")]
    /// A mapped variable is missing or unusable.
    Variable {
        /// The FMU.
        path: String,
        /// The variable.
        name: String,
        /// What is wrong with it.
        problem: String,
    },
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
    /// An FMI call failed.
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

/// What a mapping needs to know of a variable's causality.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Kind {
    Parameter,
    Input,
    Output,
    Local,
    Other,
}

impl From<Causality> for Kind {
    fn from(c: Causality) -> Self {
        match c {
            Causality::Parameter | Causality::StructuralParameter => Self::Parameter,
            Causality::Input => Self::Input,
            Causality::Output => Self::Output,
            Causality::Local => Self::Local,
            Causality::CalculatedParameter | Causality::Independent => Self::Other,
        }
    }
}

pub(crate) fn text<E: std::fmt::Debug>(e: E) -> String {
    format!("{e:?}")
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

/// The library an import would load, checked to exist in the archive.
fn check_binary(
    path: &str,
    root: &Path,
    relative: Result<PathBuf, fmi::Error>,
) -> Result<(), FmuError> {
    let relative = relative.map_err(|e| FmuError::NoBinary {
        path: path.to_owned(),
        detail: e.to_string(),
    })?;
    if root.join(&relative).is_file() {
        Ok(())
    } else {
        Err(FmuError::NoBinary {
            path: path.to_owned(),
            detail: format!("{} is not in the archive", relative.display()),
        })
    }
}

/// An FMU's refusal of `call` at `t`, naming the FMU and `what` was touched, with what the FMU
/// logged.
#[cold]
#[inline(never)]
fn refusal(path: &str, call: &'static str, t: f64, what: &str, detail: String) -> StepError {
    StepError::Fmu {
        call,
        t,
        detail: fmu_log::with_fmu_log(format!("FMU {path}, {what}: {detail}")),
    }
}

/// " (the project's FMUs are packed by `hil fmu build` ...)" for a missing project FMU.
fn missing_hint(path: &Path) -> &'static str {
    if !path.exists() && path.starts_with(default_fmu_dir()) {
        " (the project's FMUs are packed by `hil fmu build`; `make run` and `make test` do it)"
    } else {
        ""
    }
}

/// The interfaces an FMU has, named as the standard names them.
fn interfaces(md: &ModelDescription) -> String {
    let has: Vec<&str> = [
        (md.model_exchange.is_some(), "Model Exchange only"),
        (md.scheduled_execution.is_some(), "Scheduled Execution only"),
    ]
    .iter()
    .filter(|(present, _)| *present)
    .map(|(_, name)| *name)
    .collect();
    match has.len() {
        0 => "no interface at all".into(),
        1 => has[0].into(),
        _ => "Model Exchange and Scheduled Execution only".into(),
    }
}

/// The variable `name`, checked to be a scalar Real/Float64 (or FMI 3 Float32, converted) of a
/// causality in `wanted`.
fn lookup(
    md: &ModelDescription,
    path: &str,
    name: &str,
    wanted: &[Kind],
    role: &str,
) -> Result<u32, FmuError> {
    let refuse = |problem: String| FmuError::Variable {
        path: path.to_owned(),
        name: name.to_owned(),
        problem,
    };
    let v = md
        .variable(name)
        .ok_or_else(|| refuse("does not exist".into()))?;
    let real = VariableType::Float64.name(md.version);
    if v.array {
        return Err(refuse(format!(
            "is an array ({}); as {role} map a scalar {real} variable",
            v.kind.name(md.version)
        )));
    }
    if !matches!(v.kind, VariableType::Float64 | VariableType::Float32) {
        let kind = v.kind.name(md.version);
        let article = if kind.starts_with(['A', 'E', 'I', 'O', 'U']) {
            "an"
        } else {
            "a"
        };
        return Err(refuse(format!(
            "is {article} {kind} variable; as {role} it must be a {real}"
        )));
    }
    let is_state = role == "a state" || role == "a derivative";
    if is_state && !v.continuous {
        return Err(refuse(format!(
            "is not continuous; as {role} it must be a continuous {real}"
        )));
    }
    let kind = Kind::from(v.causality);
    if !wanted.contains(&kind) {
        return Err(refuse(format!(
            "has causality {kind:?}, but as {role} it must be one of {wanted:?}"
        )));
    }
    Ok(v.value_reference)
}

/// The interface an FMU plant runs.
enum Chosen {
    CoSimulation(model_description::Interface),
    ModelExchange(model_description::Interface),
}

/// The interface `wanted` names, or for `auto` Co-Simulation if the FMU has it, else Model
/// Exchange; refused if the FMU lacks it or has what the importer cannot integrate.
fn chosen(md: &ModelDescription, path: &str, wanted: FmuInterface) -> Result<Chosen, FmuError> {
    let refuse = |detail: String| FmuError::Open {
        path: path.to_owned(),
        detail,
    };
    let (cs, me) = (md.co_simulation.clone(), md.model_exchange.clone());
    match (wanted, cs, me) {
        (FmuInterface::CoSimulation | FmuInterface::Auto, Some(cs), _) => {
            Ok(Chosen::CoSimulation(cs))
        }
        (FmuInterface::ModelExchange | FmuInterface::Auto, _, Some(me)) => {
            if md.event_indicators > MAX_INDICATORS {
                return Err(refuse(format!(
                    "its Model Exchange interface has {} event indicators, more than the {} \
                     plant-sim locates",
                    md.event_indicators, MAX_INDICATORS
                )));
            }
            Ok(Chosen::ModelExchange(me))
        }
        (FmuInterface::ModelExchange, _, None) => Err(refuse(
            "plant.interface = \"model-exchange\", but the FMU has no Model Exchange interface"
                .into(),
        )),
        _ => Err(FmuError::NotCoSimulation {
            path: path.to_owned(),
            has: interfaces(md),
        }),
    }
}

/// The unpacked FMU's import by the `fmi` crate, its library checked to be there.
fn imported<Imp: FmiImport>(
    path: &str,
    unpacked: archive::Unpacked,
    model_identifier: &str,
) -> Result<Imp, FmuError> {
    let xml = unpacked.description.for_fmi_crate();
    let import = Imp::new(unpacked.dir, &xml).map_err(|e| FmuError::Open {
        path: path.to_owned(),
        detail: e.to_string(),
    })?;
    check_binary(
        path,
        import.archive_path(),
        import.shared_lib_path(model_identifier),
    )?;
    Ok(import)
}

/// The `fmi` crate's instance of the chosen interface: Co-Simulation, or Model Exchange
/// integrated by plant-sim with `substeps` RK4 steps per period.
fn instantiate(
    path: &str,
    unpacked: archive::Unpacked,
    chosen: &Chosen,
    integration: model_exchange::Integration,
) -> Result<Box<dyn Backend>, FmuError> {
    let version = unpacked.description.version;
    let float32 = float32::Float32Refs::of(&unpacked.description);
    let sizes = (
        unpacked.description.continuous_states,
        unpacked.description.event_indicators,
    );
    let call_err = |call: &'static str| {
        move |e: fmi::Error| FmuError::Call {
            path: path.to_owned(),
            call,
            detail: fmu_log::with_fmu_log(e.to_string()),
        }
    };
    let too_many = |detail: String| FmuError::Open {
        path: path.to_owned(),
        detail,
    };
    Ok(match (chosen, version) {
        (Chosen::CoSimulation(cs), FmiVersion::Fmi2) => {
            let import: Fmi2Import = imported(path, unpacked, &cs.model_identifier)?;
            let instance = import
                .instantiate_cs("plant", false, false)
                .map_err(call_err("fmi2Instantiate"))?;
            Box::new(Fmi2 {
                instance,
                _import: import,
            })
        }
        (Chosen::CoSimulation(cs), FmiVersion::Fmi3) => {
            let import: Fmi3Import = imported(path, unpacked, &cs.model_identifier)?;
            let instance = import
                .instantiate_cs("plant", false, false, false, false, &[])
                .map_err(call_err("fmi3InstantiateCoSimulation"))?;
            Box::new(Fmi3 {
                instance,
                float32: float32.clone(),
                _import: import,
            })
        }
        (Chosen::ModelExchange(me), FmiVersion::Fmi2) => {
            let import: Fmi2Import = imported(path, unpacked, &me.model_identifier)?;
            let instance = import
                .instantiate_me("plant", false, false)
                .map_err(call_err("fmi2Instantiate"))?;
            Box::new(
                model_exchange::Me::new(import, instance, sizes, integration).map_err(too_many)?,
            )
        }
        (Chosen::ModelExchange(me), FmiVersion::Fmi3) => {
            let import: Fmi3Import = imported(path, unpacked, &me.model_identifier)?;
            let instance = import
                .instantiate_me("plant", false, false)
                .map_err(call_err("fmi3InstantiateModelExchange"))?;
            let me = model_exchange::Me::new(import, instance, sizes, integration);
            Box::new(me.map_err(too_many)?.with_float32(float32))
        }
    })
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
        fmu_log::install();
        let shown = path.display().to_string();
        let unpacked = archive::unpack(path).map_err(|e| FmuError::Open {
            path: shown.clone(),
            detail: format!("{e}{}", missing_hint(path)),
        })?;
        let md = unpacked.description.clone();
        let chosen = chosen(&md, &shown, mapping.interface)?;
        let integration = model_exchange::Integration {
            solver: mapping.solver,
            substeps: mapping.substeps,
            event_tolerance_s: mapping.event_tolerance_s,
        };
        let backend = instantiate(&shown, unpacked, &chosen, integration)?;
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

    fn set_input(&mut self, t: f64, u: f64) -> Result<(), StepError> {
        match self.input_ref {
            Some(vr) => self.backend.set(&[vr], &[u]).map_err(|detail| {
                let what = format!("input {} = {u}", self.input_name);
                refusal(&self.path, "set input", t, &what, detail)
            }),
            None => Ok(()),
        }
    }

    /// Parameters, initial state, then initialization mode at time `t`.
    fn initialize(&mut self, t: f64, x0: &[f64]) -> Result<(), StepError> {
        self.last_t = t;
        let path = self.path.clone();
        let fail = |call: &'static str| {
            let path = path.clone();
            move |detail: String| refusal(&path, call, t, "initialization", detail)
        };
        self.backend.begin(t).map_err(fail("setup"))?;
        if !self.parameter_refs.is_empty() {
            self.backend
                .set(&self.parameter_refs, &self.parameter_values)
                .map_err(fail("set parameters"))?;
        }
        if !self.initial_refs.is_empty() && !x0.is_empty() {
            self.backend
                .set(&self.initial_refs, x0)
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

    fn read_state(&mut self, x: &mut [f64]) -> Result<(), StepError> {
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

    fn read_derivatives(&mut self, t: f64, u: f64, xdot: &mut [f64]) -> Result<(), StepError> {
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

    fn step(&mut self, t: f64, dt: f64, u: f64) -> Result<(), StepError> {
        let call = self.step_call;
        self.set_input(t, u)?;
        self.last_t = t;
        self.backend
            .step(t, dt)
            .map_err(|detail| refusal(&self.path, call, t, &format!("a step of {dt} s"), detail))?;
        self.last_t = t + dt;
        Ok(())
    }

    fn restart(&mut self, t: f64, x0: &[f64]) -> Result<(), StepError> {
        if self.initial_refs.is_empty() {
            return Err(StepError::Fmu {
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

/// Where `hil fmu build` packs FMUs: `<target>/fmu`, beside the running binary's profile folder
/// (`$HIL_FMU_DIR` overrides).
pub fn default_fmu_dir() -> PathBuf {
    if let Some(dir) = std::env::var_os("HIL_FMU_DIR") {
        return PathBuf::from(dir);
    }
    let exe = std::env::current_exe().unwrap_or_default();
    let mut dir = exe.parent().map(Path::to_path_buf).unwrap_or_default();
    // Test executables live one level deeper, in target/<profile>/deps.
    if dir.file_name().is_some_and(|n| n == "deps") {
        dir.pop();
    }
    dir.parent()
        .map(Path::to_path_buf)
        .unwrap_or_default()
        .join("fmu")
}

/// Resolves a scenario's FMU path: `${fmu_dir}` is [`default_fmu_dir`]; a relative path is taken
/// from the scenario file's folder (from the working directory for built-in scenarios).
pub fn resolve_path(spec_path: &str, scenario_source: &str) -> PathBuf {
    let expanded = spec_path.replace("${fmu_dir}", &default_fmu_dir().display().to_string());
    let path = Path::new(&expanded);
    if path.is_absolute() {
        return path.to_path_buf();
    }
    let source = Path::new(scenario_source);
    match source.parent() {
        Some(dir) if source.is_file() => dir.join(path),
        _ => path.to_path_buf(),
    }
}
