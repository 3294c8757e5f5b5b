//! FMI 2.0 Co-Simulation FMUs as HIL plants, loaded through the `fmi` crate.

use std::path::Path;

use fmi::fmi2::import::Fmi2Import;
use fmi::fmi2::instance::{CoSimulation, Common, InstanceCS};
use fmi::schema::fmi2::Causality;
use fmi::traits::FmiImport;

use crate::stepper::{StepError, Stepper};
use crate::MAX_STATES;

/// Why an FMU cannot serve as a plant.
#[derive(Debug, thiserror::Error)]
pub enum FmuError {
    #[error("cannot open FMU {path}: {detail}")]
    Open { path: String, detail: String },
    #[error("FMU {path} is FMI {version}; plant-sim loads FMI 2.0 Co-Simulation FMUs")]
    Version { path: String, version: String },
    #[error("FMU {path} has no Co-Simulation interface (Model Exchange only)")]
    NotCoSimulation { path: String },
    #[error("FMU {path} has no binary for this platform: {detail}")]
    NoBinary { path: String, detail: String },
    #[error("FMU {path}: variable `{name}` {problem}")]
    Variable {
        path: String,
        name: String,
        problem: String,
    },
    #[error("FMU {path}: {call} failed: {detail}")]
    Call {
        path: String,
        call: &'static str,
        detail: String,
    },
}

/// An FMI 2.0 CS instance with the controller's signal mapping.
pub struct Fmu2Plant {
    // Field order matters: the instance must drop before the import deletes its files.
    instance: InstanceCS,
    _import: Fmi2Import,
    path: String,
    names: Vec<String>,
    state_refs: Vec<u32>,
    derivative_refs: Vec<Option<u32>>,
    input_ref: u32,
    initial_refs: Vec<u32>,
    parameter_refs: Vec<u32>,
    parameter_values: Vec<f64>,
    previous: Option<(f64, [f64; MAX_STATES])>,
}

/// The variable mapping an FMU plant needs.
#[derive(Debug, Clone)]
pub struct Mapping<'a> {
    pub states: &'a [String],
    pub derivatives: &'a [String],
    pub input: &'a str,
    pub initial_state_vars: &'a [String],
    pub initial_state: &'a [f64],
    pub parameters: &'a [(String, f64)],
}

impl Fmu2Plant {
    /// Opens, maps, instantiates and initializes the FMU at t = 0.
    pub fn open(path: &Path, mapping: &Mapping<'_>) -> Result<Self, FmuError> {
        let shown = path.display().to_string();
        let peek = fmi::import::peek_descr_path(path).map_err(|e| FmuError::Open {
            path: shown.clone(),
            detail: e.to_string(),
        })?;
        if !peek.fmi_version.starts_with("2.") {
            return Err(FmuError::Version {
                path: shown,
                version: peek.fmi_version,
            });
        }
        let import: Fmi2Import = fmi::import::from_path(path).map_err(|e| FmuError::Open {
            path: shown.clone(),
            detail: e.to_string(),
        })?;
        let md = import.model_description();
        let Some(cs) = md.co_simulation.as_ref() else {
            return Err(FmuError::NotCoSimulation { path: shown });
        };
        let library =
            import
                .archive_path()
                .join(import.shared_lib_path(&cs.model_identifier).map_err(|e| {
                    FmuError::NoBinary {
                        path: shown.clone(),
                        detail: e.to_string(),
                    }
                })?);
        if !library.is_file() {
            return Err(FmuError::NoBinary {
                path: shown,
                detail: format!(
                    "{} is not in the archive",
                    library
                        .strip_prefix(import.archive_path())
                        .unwrap_or(&library)
                        .display()
                ),
            });
        }
        let lookup = |name: &str, wanted: &[Causality], role: &str| -> Result<u32, FmuError> {
            let v = md
                .model_variables
                .variables
                .iter()
                .find(|v| v.name == name)
                .ok_or_else(|| FmuError::Variable {
                    path: shown.clone(),
                    name: name.to_owned(),
                    problem: "does not exist".into(),
                })?;
            if !wanted.contains(&v.causality) {
                return Err(FmuError::Variable {
                    path: shown.clone(),
                    name: name.to_owned(),
                    problem: format!(
                        "has causality {:?}, but as {role} it must be {wanted:?}",
                        v.causality
                    ),
                });
            }
            Ok(v.value_reference)
        };
        let readable = [Causality::Output, Causality::Local];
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
        let input_ref = lookup(mapping.input, &[Causality::Input], "the input")?;
        let settable = [
            Causality::Parameter,
            Causality::Input,
            Causality::Local,
            Causality::Output,
        ];
        let initial_refs = mapping
            .initial_state_vars
            .iter()
            .map(|n| lookup(n, &settable, "an initial state"))
            .collect::<Result<Vec<_>, _>>()?;
        let parameter_refs = mapping
            .parameters
            .iter()
            .map(|(n, _)| lookup(n, &[Causality::Parameter, Causality::Input], "a parameter"))
            .collect::<Result<Vec<_>, _>>()?;
        let instance =
            import
                .instantiate_cs("plant", false, false)
                .map_err(|e| FmuError::Call {
                    path: shown.clone(),
                    call: "fmi2Instantiate",
                    detail: e.to_string(),
                })?;
        let values: Vec<f64> = mapping.parameters.iter().map(|(_, v)| *v).collect();
        let mut plant = Self {
            instance,
            _import: import,
            path: shown,
            names: mapping.states.to_vec(),
            state_refs,
            derivative_refs,
            input_ref,
            initial_refs,
            parameter_refs,
            parameter_values: values,
            previous: None,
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

    /// Parameters, initial state, then initialization mode at time `t`.
    fn initialize(&mut self, t: f64, x0: &[f64]) -> Result<(), StepError> {
        self.instance
            .setup_experiment(None, t, None)
            .map_err(|e| self.refused("fmi2SetupExperiment", t, e))?;
        if !self.parameter_refs.is_empty() {
            self.instance
                .set_real(&self.parameter_refs, &self.parameter_values)
                .map_err(|e| self.refused("fmi2SetReal (parameters)", t, e))?;
        }
        if !self.initial_refs.is_empty() {
            self.instance
                .set_real(&self.initial_refs, x0)
                .map_err(|e| self.refused("fmi2SetReal (initial state)", t, e))?;
        }
        Common::enter_initialization_mode(&mut self.instance)
            .map_err(|e| self.refused("fmi2EnterInitializationMode", t, e))?;
        Common::exit_initialization_mode(&mut self.instance)
            .map_err(|e| self.refused("fmi2ExitInitializationMode", t, e))?;
        self.previous = None;
        Ok(())
    }

    fn refused(&self, call: &'static str, t: f64, e: fmi::fmi2::Fmi2Error) -> StepError {
        let _ = &self.path;
        StepError::Fmu {
            call,
            t,
            detail: format!("{e:?}"),
        }
    }
}

impl Stepper for Fmu2Plant {
    fn states(&self) -> usize {
        self.state_refs.len()
    }

    fn state_names(&self) -> Vec<String> {
        self.names.clone()
    }

    fn read_state(&mut self, x: &mut [f64]) -> Result<(), StepError> {
        let n = self.state_refs.len();
        self.instance
            .get_real(&self.state_refs, &mut x[..n])
            .map_err(|e| self.refused("fmi2GetReal", f64::NAN, e))?;
        Ok(())
    }

    fn read_derivatives(&mut self, t: f64, u: f64, xdot: &mut [f64]) -> Result<(), StepError> {
        let n = self.state_refs.len();
        self.instance
            .set_real(&[self.input_ref], &[u])
            .map_err(|e| self.refused("fmi2SetReal", t, e))?;
        let mut x = [0.0; MAX_STATES];
        self.read_state(&mut x)?;
        for j in 0..n {
            xdot[j] = match self.derivative_refs[j] {
                Some(vr) => {
                    let mut v = [0.0];
                    self.instance
                        .get_real(&[vr], &mut v)
                        .map_err(|e| self.refused("fmi2GetReal", t, e))?;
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
        self.instance
            .set_real(&[self.input_ref], &[u])
            .map_err(|e| self.refused("fmi2SetReal", t, e))?;
        self.instance
            .do_step(t, dt, true)
            .map_err(|e| self.refused("fmi2DoStep", t, e))?;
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
        Common::reset(&mut self.instance).map_err(|e| self.refused("fmi2Reset", t, e))?;
        self.initialize(t, x0)
    }

    fn describe(&self) -> String {
        let estimated: Vec<&str> = self
            .derivative_refs
            .iter()
            .zip(&self.names)
            .filter(|(d, _)| d.is_none())
            .map(|(_, n)| n.as_str())
            .collect();
        if estimated.is_empty() {
            format!("FMI 2.0 Co-Simulation FMU {}", self.path)
        } else {
            format!(
                "FMI 2.0 Co-Simulation FMU {} (derivatives of {} by backward finite difference)",
                self.path,
                estimated.join(", ")
            )
        }
    }
}

/// Where `hil fmu build` packs FMUs: `<target>/fmu`, beside the running binary's profile folder.
pub fn default_fmu_dir() -> std::path::PathBuf {
    let exe = std::env::current_exe().unwrap_or_default();
    exe.parent()
        .and_then(Path::parent)
        .map(Path::to_path_buf)
        .unwrap_or_default()
        .join("fmu")
}

/// Resolves a scenario's FMU path: `${fmu_dir}` is [`default_fmu_dir`]; a relative path is taken
/// from the scenario file's folder (from the working directory for built-in scenarios).
pub fn resolve_path(spec_path: &str, scenario_source: &str) -> std::path::PathBuf {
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
