//! Opening an FMU: unpack, pick the interface, check the binary, instantiate it through the
//! `fmi` crate ([`open`]). Shared by plant FMUs (plant-sim) and controller FMUs (the controller).

use std::path::{Path, PathBuf};

use fmi::fmi2::import::Fmi2Import;
use fmi::fmi3::import::Fmi3Import;
use fmi::fmi3::Fmi3Model as _;
use fmi::traits::FmiImport;
use hil_core::fmu_choice::FmuInterface;
use plant_models::event::MAX_INDICATORS;

use crate::backend::{Backend, Fmi2, Fmi3};
use crate::model_description::{FmiVersion, Interface, ModelDescription};
use crate::{archive, float32, fmu_log, model_exchange};

/// Why an FMU cannot be opened (unpacked, its interface chosen, instantiated).
#[derive(Debug, thiserror::Error)]
pub enum OpenError {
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

/// An opened FMU: its instance behind a [`Backend`] and its model description.
pub struct Opened {
    /// The instance, instantiated and not yet initialized.
    pub backend: Box<dyn Backend>,
    /// The model description, as read.
    pub description: ModelDescription,
    /// The interface instantiated.
    pub interface: Chosen,
}

/// Opens the FMU at `path`: unpacks it, chooses the interface `wanted` names, and instantiates
/// it as `instance_name` (Model Exchange integrated as `integration` says).
pub fn open(
    path: &Path,
    wanted: FmuInterface,
    integration: model_exchange::Integration,
    instance_name: &str,
) -> Result<Opened, OpenError> {
    fmu_log::install();
    let shown = path.display().to_string();
    let unpacked = archive::unpack(path).map_err(|e| OpenError::Open {
        path: shown.clone(),
        detail: format!("{e}{}", missing_hint(path)),
    })?;
    let description = unpacked.description.clone();
    let interface = chosen(&description, &shown, wanted)?;
    let backend = instantiate(&shown, unpacked, &interface, integration, instance_name)?;
    Ok(Opened {
        backend,
        description,
        interface,
    })
}

/// The library an import would load, checked to exist in the archive.
fn check_binary(
    path: &str,
    root: &Path,
    relative: Result<PathBuf, fmi::Error>,
) -> Result<(), OpenError> {
    let relative = relative.map_err(|e| OpenError::NoBinary {
        path: path.to_owned(),
        detail: e.to_string(),
    })?;
    if root.join(&relative).is_file() {
        Ok(())
    } else {
        Err(OpenError::NoBinary {
            path: path.to_owned(),
            detail: format!("{} is not in the archive", relative.display()),
        })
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

/// The interface an FMU plant runs.
/// The interface an FMU runs.
pub enum Chosen {
    /// Co-Simulation.
    CoSimulation(Interface),
    /// Model Exchange, integrated by the importer.
    ModelExchange(Interface),
}

/// The interface `wanted` names, or for `auto` Co-Simulation if the FMU has it, else Model
/// Exchange; refused if the FMU lacks it or has what the importer cannot integrate.
fn chosen(md: &ModelDescription, path: &str, wanted: FmuInterface) -> Result<Chosen, OpenError> {
    let refuse = |detail: String| OpenError::Open {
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
        _ => Err(OpenError::NotCoSimulation {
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
) -> Result<Imp, OpenError> {
    let xml = unpacked.description.for_fmi_crate();
    let import = Imp::new(unpacked.dir, &xml).map_err(|e| OpenError::Open {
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
    instance_name: &str,
) -> Result<Box<dyn Backend>, OpenError> {
    let version = unpacked.description.version;
    let float32 = float32::Float32Refs::of(&unpacked.description);
    let sizes = (
        unpacked.description.continuous_states,
        unpacked.description.event_indicators,
    );
    let call_err = |call: &'static str| {
        move |e: fmi::Error| OpenError::Call {
            path: path.to_owned(),
            call,
            detail: fmu_log::with_fmu_log(e.to_string()),
        }
    };
    let too_many = |detail: String| OpenError::Open {
        path: path.to_owned(),
        detail,
    };
    Ok(match (chosen, version) {
        (Chosen::CoSimulation(cs), FmiVersion::Fmi2) => {
            let import: Fmi2Import = imported(path, unpacked, &cs.model_identifier)?;
            let instance = import
                .instantiate_cs(instance_name, false, false)
                .map_err(call_err("fmi2Instantiate"))?;
            Box::new(Fmi2 {
                instance,
                _import: import,
            })
        }
        (Chosen::CoSimulation(cs), FmiVersion::Fmi3) => {
            let import: Fmi3Import = imported(path, unpacked, &cs.model_identifier)?;
            let instance = import
                .instantiate_cs(instance_name, false, false, false, false, &[])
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
                .instantiate_me(instance_name, false, false)
                .map_err(call_err("fmi2Instantiate"))?;
            Box::new(
                model_exchange::Me::new(import, instance, sizes, integration)
                    .map_err(|e| too_many(e.to_string()))?,
            )
        }
        (Chosen::ModelExchange(me), FmiVersion::Fmi3) => {
            let import: Fmi3Import = imported(path, unpacked, &me.model_identifier)?;
            let instance = import
                .instantiate_me(instance_name, false, false)
                .map_err(call_err("fmi3InstantiateModelExchange"))?;
            let me = model_exchange::Me::new(import, instance, sizes, integration);
            Box::new(
                me.map_err(|e| too_many(e.to_string()))?
                    .with_float32(float32),
            )
        }
    })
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
