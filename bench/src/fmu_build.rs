//! `hil fmu build`: packs the pendulum FMU from the built shared library and the generated
//! modelDescription.xml.

use std::io::Write;
use std::path::{Path, PathBuf};

use pendulum_fmu_model::xml::Flavor;
use zip::write::SimpleFileOptions;

/// Why the FMU could not be packed.
#[derive(Debug, thiserror::Error)]
pub enum FmuBuildError {
    #[error("{path} is missing: build the workspace first (cargo build --release --workspace)")]
    /// The FMU's shared library is not built.
    MissingLibrary {
        /// Where it was looked for.
        path: String,
    },
    #[error("the controller FMU's scenario: {message}")]
    /// The scenario the controller FMU is built from does not resolve.
    Scenario {
        /// Why.
        message: String,
    },
    #[error("cannot write {path}: {message}")]
    /// The .fmu could not be written.
    Write {
        /// The .fmu.
        path: String,
        /// Why.
        message: String,
    },
}

/// The public FMU's shared library next to the running executable.
pub fn library_path() -> PathBuf {
    library_of(&pendulum_fmu_model::xml::PUBLIC)
}

/// A flavor's shared library next to the running executable.
fn library_of(flavor: &Flavor) -> PathBuf {
    library_named(flavor.model_identifier)
}

/// `lib<identifier>.so` next to the running executable.
fn library_named(identifier: &str) -> PathBuf {
    let exe = std::env::current_exe().unwrap_or_default();
    exe.parent()
        .map(Path::to_path_buf)
        .unwrap_or_default()
        .join(format!("lib{identifier}.so"))
}

/// `<target>/fmu`, beside the profile folders.
pub fn default_dir() -> PathBuf {
    plant_sim::fmu_import::default_fmu_dir()
}

/// FMI version of a packed FMU.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Fmi {
    /// FMI 2.0.
    V2,
    /// FMI 3.0.
    V3,
}

/// Writes a Co-Simulation FMU: the generated modelDescription.xml and the library, which
/// exports both the FMI 2.0 and the FMI 3.0 functions. The archive is packed in memory and
/// replaces `path` atomically, so a run opening the FMU while another build packs it reads the
/// old archive or the new one, never a truncated one.
fn pack(flavor: &Flavor, library: &[u8], fmi: Fmi, path: &Path) -> Result<(), FmuBuildError> {
    let xml = match fmi {
        Fmi::V2 => pendulum_fmu_model::xml::fmi2_of(flavor),
        Fmi::V3 => pendulum_fmu_model::xml::fmi3_of(flavor),
    };
    let members = Members {
        xml: &xml,
        identifier: flavor.model_identifier,
        library,
        resources: &[],
    };
    write_fmu(&members, fmi, path)
}

/// What an FMU archive holds.
struct Members<'a> {
    xml: &'a str,
    identifier: &'a str,
    library: &'a [u8],
    resources: &'a [(&'a str, &'a [u8])],
}

/// Packs `members` in memory and replaces `path` atomically.
fn write_fmu(members: &Members<'_>, fmi: Fmi, path: &Path) -> Result<(), FmuBuildError> {
    let err = |e: &dyn std::fmt::Display| FmuBuildError::Write {
        path: path.display().to_string(),
        message: e.to_string(),
    };
    let mut zip = zip::ZipWriter::new(std::io::Cursor::new(Vec::new()));
    let options = SimpleFileOptions::default().unix_permissions(0o755);
    let platform = match fmi {
        Fmi::V2 => "linux64",
        Fmi::V3 => "x86_64-linux",
    };
    let library = format!("binaries/{platform}/{}.so", members.identifier);
    let resources = members
        .resources
        .iter()
        .map(|(name, bytes)| (format!("resources/{name}"), *bytes));
    let files = [
        ("modelDescription.xml".to_owned(), members.xml.as_bytes()),
        (library, members.library),
    ];
    for (name, bytes) in files.into_iter().chain(resources) {
        zip.start_file(name, options).map_err(|e| err(&e))?;
        zip.write_all(bytes).map_err(|e| err(&e))?;
    }
    let archive = zip.finish().map_err(|e| err(&e))?.into_inner();
    hil_common::files::write_atomic(path, &archive).map_err(|e| err(&e))
}

/// Packs `pendulum-fmi2.fmu` and `pendulum-fmi3.fmu`, and the FNN controller's
/// `fnn-controller-fmi2.fmu` and `fnn-controller-fmi3.fmu`, into `dir`; returns the written paths.
pub fn build(dir: &Path) -> Result<Vec<PathBuf>, FmuBuildError> {
    let mut written = build_flavor(&pendulum_fmu_model::xml::PUBLIC, "pendulum", dir)?;
    written.extend(build_controller("pendulum", dir)?);
    Ok(written)
}

/// The controller FMU's description of a scenario: its resolved controller, state names and
/// units (the pendulum FMU's).
pub fn controller_spec(scenario: &str) -> Result<fnn_fmu::ExportSpec, FmuBuildError> {
    let resolved =
        crate::setup::ResolvedScenario::load(scenario).map_err(|e| FmuBuildError::Scenario {
            message: e.to_string(),
        })?;
    let names = resolved.state_names();
    let units = names
        .iter()
        .map(|n| {
            let unit = pendulum_fmu_model::VARIABLES
                .iter()
                .find(|v| v.name == n.as_str());
            unit.map_or("", |v| v.unit).to_owned()
        })
        .collect();
    let command = pendulum_fmu_model::VARIABLES.iter().find(|v| v.name == "u");
    Ok(fnn_fmu::ExportSpec {
        scenario: resolved.scenario.name.clone(),
        state_names: names,
        state_units: units,
        command_unit: command.map_or("", |v| v.unit).to_owned(),
        controller: resolved.config.clone(),
    })
}

/// Packs `fnn-controller-fmi2.fmu` and `-fmi3.fmu`: the FNN of `scenario` as a Co-Simulation FMU.
pub fn build_controller(scenario: &str, dir: &Path) -> Result<Vec<PathBuf>, FmuBuildError> {
    let spec = controller_spec(scenario)?;
    let json = serde_json::to_vec_pretty(&spec).expect("the description serializes");
    let token = fnn_fmu::spec::token(&json);
    let lib = library_named(fnn_fmu::xml::MODEL_IDENTIFIER);
    let library = std::fs::read(&lib).map_err(|_| FmuBuildError::MissingLibrary {
        path: lib.display().to_string(),
    })?;
    let mut written = Vec::new();
    for (fmi, version) in [(Fmi::V2, "fmi2"), (Fmi::V3, "fmi3")] {
        let path = dir.join(format!("fnn-controller-{version}.fmu"));
        let xml = match fmi {
            Fmi::V2 => fnn_fmu::xml::fmi2(&spec, &token),
            Fmi::V3 => fnn_fmu::xml::fmi3(&spec, &token),
        };
        let members = Members {
            xml: &xml,
            identifier: fnn_fmu::xml::MODEL_IDENTIFIER,
            library: &library,
            resources: &[("controller.json", &json)],
        };
        write_fmu(&members, fmi, &path)?;
        written.push(path);
    }
    Ok(written)
}

/// Packs the test-only FMUs of `fmu/faulty` (`fail_at` fault injection) into `dir` as
/// `pendulum-faulty-fmi2.fmu` and `pendulum-faulty-fmi3.fmu`.
pub fn build_test_fmus(dir: &Path) -> Result<Vec<PathBuf>, FmuBuildError> {
    build_flavor(&pendulum_fmu_model::xml::FAULTY, "pendulum-faulty", dir)
}

fn build_flavor(flavor: &Flavor, stem: &str, dir: &Path) -> Result<Vec<PathBuf>, FmuBuildError> {
    let lib = library_of(flavor);
    let library = std::fs::read(&lib).map_err(|_| FmuBuildError::MissingLibrary {
        path: lib.display().to_string(),
    })?;
    std::fs::create_dir_all(dir).map_err(|e| FmuBuildError::Write {
        path: dir.display().to_string(),
        message: e.to_string(),
    })?;
    let mut written = Vec::new();
    for (fmi, version) in [(Fmi::V2, "fmi2"), (Fmi::V3, "fmi3")] {
        let path = dir.join(format!("{stem}-{version}.fmu"));
        pack(flavor, &library, fmi, &path)?;
        written.push(path);
    }
    Ok(written)
}
