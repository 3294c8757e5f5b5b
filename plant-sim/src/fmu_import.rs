//! FMI 2.0 and 3.0 Co-Simulation FMUs as HIL plants, loaded through the `fmi` crate.

use std::path::{Path, PathBuf};

use fmi::fmi2::import::Fmi2Import;
use fmi::fmi2::instance::{CoSimulation as _, Common as Common2, InstanceCS as Instance2};
use fmi::fmi3::import::Fmi3Import;
use fmi::fmi3::instance::InstanceCS as Instance3;
use fmi::fmi3::{CoSimulation as _, Common as Common3, Fmi3Model as _, GetSet as _};
use fmi::schema::fmi3::AbstractVariableTrait as _;
use fmi::traits::FmiImport;

use crate::stepper::{StepError, Stepper};
use crate::MAX_STATES;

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
    #[error("FMU {path} has no Co-Simulation interface (Model Exchange only)")]
    NotCoSimulation {
        /// The FMU.
        path: String,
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

/// (name, value reference, causality) of every Real/Float64 variable.
type VariableTable = Vec<(String, u32, Kind)>;

/// The FMI-version-specific calls.
trait Backend {
    fn version(&self) -> &'static str;
    fn set(&mut self, vrs: &[u32], values: &[f64]) -> Result<(), String>;
    fn get(&mut self, vrs: &[u32], values: &mut [f64]) -> Result<(), String>;
    /// Before parameters are set (FMI 2: fmi2SetupExperiment).
    fn begin(&mut self, t: f64) -> Result<(), String>;
    /// Enter and exit initialization mode at `t`.
    fn initialize(&mut self, t: f64) -> Result<(), String>;
    fn reset(&mut self) -> Result<(), String>;
    fn step(&mut self, t: f64, dt: f64) -> Result<(), String>;
}

// Field order matters in both: the instance must drop before the import deletes its files.
struct Fmi2 {
    instance: Instance2,
    _import: Fmi2Import,
}

struct Fmi3 {
    instance: Instance3,
    _import: Fmi3Import,
}

fn text<E: std::fmt::Debug>(e: E) -> String {
    format!("{e:?}")
}

impl Backend for Fmi2 {
    fn version(&self) -> &'static str {
        "FMI 2.0"
    }
    fn set(&mut self, vrs: &[u32], values: &[f64]) -> Result<(), String> {
        self.instance.set_real(vrs, values).map(drop).map_err(text)
    }
    fn get(&mut self, vrs: &[u32], values: &mut [f64]) -> Result<(), String> {
        self.instance.get_real(vrs, values).map(drop).map_err(text)
    }
    fn begin(&mut self, t: f64) -> Result<(), String> {
        self.instance
            .setup_experiment(None, t, None)
            .map(drop)
            .map_err(text)
    }
    fn initialize(&mut self, _t: f64) -> Result<(), String> {
        Common2::enter_initialization_mode(&mut self.instance).map_err(text)?;
        Common2::exit_initialization_mode(&mut self.instance)
            .map(drop)
            .map_err(text)
    }
    fn reset(&mut self) -> Result<(), String> {
        Common2::reset(&mut self.instance).map(drop).map_err(text)
    }
    fn step(&mut self, t: f64, dt: f64) -> Result<(), String> {
        self.instance.do_step(t, dt, true).map(drop).map_err(text)
    }
}

impl Backend for Fmi3 {
    fn version(&self) -> &'static str {
        "FMI 3.0"
    }
    fn set(&mut self, vrs: &[u32], values: &[f64]) -> Result<(), String> {
        self.instance
            .set_float64(vrs, values)
            .map(drop)
            .map_err(text)
    }
    fn get(&mut self, vrs: &[u32], values: &mut [f64]) -> Result<(), String> {
        self.instance
            .get_float64(vrs, values)
            .map(drop)
            .map_err(text)
    }
    fn begin(&mut self, _t: f64) -> Result<(), String> {
        Ok(())
    }
    fn initialize(&mut self, t: f64) -> Result<(), String> {
        Common3::enter_initialization_mode(&mut self.instance, None, t, None).map_err(text)?;
        Common3::exit_initialization_mode(&mut self.instance)
            .map(drop)
            .map_err(text)
    }
    fn reset(&mut self) -> Result<(), String> {
        Common3::reset(&mut self.instance).map(drop).map_err(text)
    }
    fn step(&mut self, t: f64, dt: f64) -> Result<(), String> {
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
            .map_err(text)?;
        if terminate {
            return Err("the FMU asked to terminate".into());
        }
        Ok(())
    }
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

impl FmuPlant {
    /// Opens, maps, instantiates and initializes the FMU at t = 0.
    pub fn open(path: &Path, mapping: &Mapping<'_>) -> Result<Self, FmuError> {
        let shown = path.display().to_string();
        // The project's own FMUs are packed by `hil fmu build`: say so when one is missing.
        let hint = if !path.exists() && path.starts_with(default_fmu_dir()) {
            " (the project's FMUs are packed by `hil fmu build`; `make run` and `make test` do it)"
        } else {
            ""
        };
        let open_err = |e: fmi::Error| FmuError::Open {
            path: shown.clone(),
            detail: format!("{e}{hint}"),
        };
        let peek = fmi::import::peek_descr_path(path).map_err(open_err)?;
        let variable_steps;
        let (backend, variables): (Box<dyn Backend>, VariableTable) =
            if peek.fmi_version.starts_with("2.") {
                let import: Fmi2Import = fmi::import::from_path(path).map_err(open_err)?;
                let md = import.model_description();
                let cs = md.co_simulation.as_ref().ok_or(FmuError::NotCoSimulation {
                    path: shown.clone(),
                })?;
                check_binary(
                    &shown,
                    import.archive_path(),
                    import.shared_lib_path(&cs.model_identifier),
                )?;
                variable_steps = cs
                    .can_handle_variable_communication_step_size
                    .unwrap_or(false);
                use fmi::schema::fmi2::Causality as C;
                let variables = md
                    .model_variables
                    .variables
                    .iter()
                    .map(|v| {
                        let kind = match v.causality {
                            C::Parameter => Kind::Parameter,
                            C::Input => Kind::Input,
                            C::Output => Kind::Output,
                            C::Local => Kind::Local,
                            _ => Kind::Other,
                        };
                        (v.name.clone(), v.value_reference, kind)
                    })
                    .collect();
                let instance =
                    import
                        .instantiate_cs("plant", false, false)
                        .map_err(|e| FmuError::Call {
                            path: shown.clone(),
                            call: "fmi2Instantiate",
                            detail: e.to_string(),
                        })?;
                (
                    Box::new(Fmi2 {
                        instance,
                        _import: import,
                    }),
                    variables,
                )
            } else if peek.fmi_version.starts_with("3.") {
                let import: Fmi3Import = fmi::import::from_path(path).map_err(open_err)?;
                let md = import.model_description();
                let cs = md.co_simulation.as_ref().ok_or(FmuError::NotCoSimulation {
                    path: shown.clone(),
                })?;
                check_binary(
                    &shown,
                    import.archive_path(),
                    import.shared_lib_path(&cs.model_identifier),
                )?;
                variable_steps = cs
                    .can_handle_variable_communication_step_size
                    .unwrap_or(false);
                use fmi::schema::fmi3::Causality as C;
                let variables = md
                    .model_variables
                    .float64()
                    .iter()
                    .map(|v| {
                        let kind = match v.causality() {
                            C::Parameter => Kind::Parameter,
                            C::Input => Kind::Input,
                            C::Output => Kind::Output,
                            C::Local => Kind::Local,
                            _ => Kind::Other,
                        };
                        (v.name().to_owned(), v.value_reference(), kind)
                    })
                    .collect();
                let instance = import
                    .instantiate_cs("plant", false, false, false, false, &[])
                    .map_err(|e| FmuError::Call {
                        path: shown.clone(),
                        call: "fmi3InstantiateCoSimulation",
                        detail: e.to_string(),
                    })?;
                (
                    Box::new(Fmi3 {
                        instance,
                        _import: import,
                    }),
                    variables,
                )
            } else {
                return Err(FmuError::Version {
                    path: shown,
                    version: peek.fmi_version,
                });
            };
        let lookup = |name: &str, wanted: &[Kind], role: &str| -> Result<u32, FmuError> {
            let (_, vr, kind) = variables
                .iter()
                .find(|(n, _, _)| n == name)
                .ok_or_else(|| FmuError::Variable {
                    path: shown.clone(),
                    name: name.to_owned(),
                    problem: "does not exist (as a Real/Float64 variable)".into(),
                })?;
            if !wanted.contains(kind) {
                return Err(FmuError::Variable {
                    path: shown.clone(),
                    name: name.to_owned(),
                    problem: format!(
                        "has causality {kind:?}, but as {role} it must be one of {wanted:?}"
                    ),
                });
            }
            Ok(*vr)
        };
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
        let mut plant = Self {
            backend,
            path: shown,
            names: mapping.states.to_vec(),
            state_refs,
            derivative_refs,
            input_ref,
            initial_refs,
            parameter_refs,
            parameter_values: mapping.parameters.iter().map(|(_, v)| *v).collect(),
            previous: None,
            variable_steps,
        };
        plant
            .initialize(0.0, mapping.initial_state)
            .map_err(|e| FmuError::Call {
                path: plant.path.clone(),
                call: "initialization",
                detail: e.to_string(),
            })?;
        Ok(plant)
    }

    fn set_input(&mut self, t: f64, u: f64) -> Result<(), StepError> {
        match self.input_ref {
            Some(vr) => self
                .backend
                .set(&[vr], &[u])
                .map_err(|detail| StepError::Fmu {
                    call: "set input",
                    t,
                    detail,
                }),
            None => Ok(()),
        }
    }

    /// Parameters, initial state, then initialization mode at time `t`.
    fn initialize(&mut self, t: f64, x0: &[f64]) -> Result<(), StepError> {
        let fail = |call: &'static str| move |detail: String| StepError::Fmu { call, t, detail };
        self.backend.begin(t).map_err(fail("setup"))?;
        if !self.parameter_refs.is_empty() {
            self.backend
                .set(&self.parameter_refs, &self.parameter_values)
                .map_err(fail("set parameters"))?;
        }
        if !self.initial_refs.is_empty() {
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
        self.backend
            .get(&self.state_refs, &mut x[..n])
            .map_err(|detail| StepError::Fmu {
                call: "get states",
                t: f64::NAN,
                detail,
            })
    }

    fn read_derivatives(&mut self, t: f64, u: f64, xdot: &mut [f64]) -> Result<(), StepError> {
        let n = self.state_refs.len();
        self.set_input(t, u)?;
        let mut x = [0.0; MAX_STATES];
        self.read_state(&mut x)?;
        for j in 0..n {
            xdot[j] = match self.derivative_refs[j] {
                Some(vr) => {
                    let mut v = [0.0];
                    self.backend
                        .get(&[vr], &mut v)
                        .map_err(|detail| StepError::Fmu {
                            call: "get derivative",
                            t,
                            detail,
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
        let call = if self.backend.version() == "FMI 2.0" {
            "fmi2DoStep"
        } else {
            "fmi3DoStep"
        };
        self.set_input(t, u)?;
        self.backend
            .step(t, dt)
            .map_err(|detail| StepError::Fmu { call, t, detail })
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
        self.backend.reset().map_err(|detail| StepError::Fmu {
            call: "reset",
            t,
            detail,
        })?;
        self.initialize(t, x0)
    }

    fn has_input(&self) -> bool {
        self.input_ref.is_some()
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
        let mut base = format!("{} Co-Simulation FMU {}", self.backend.version(), self.path);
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
