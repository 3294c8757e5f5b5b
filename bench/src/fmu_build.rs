//! `hil fmu build`: packs the pendulum FMU from the built shared library and the generated
//! modelDescription.xml.

use std::io::Write;
use std::path::{Path, PathBuf};

use pendulum_fmu::xml::Flavor;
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
    library_of(&pendulum_fmu::xml::PUBLIC)
}

/// A flavor's shared library next to the running executable.
fn library_of(flavor: &Flavor) -> PathBuf {
    let exe = std::env::current_exe().unwrap_or_default();
    exe.parent()
        .map(Path::to_path_buf)
        .unwrap_or_default()
        .join(format!("lib{}.so", flavor.model_identifier))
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
    let err = |e: &dyn std::fmt::Display| FmuBuildError::Write {
        path: path.display().to_string(),
        message: e.to_string(),
    };
    let mut zip = zip::ZipWriter::new(std::io::Cursor::new(Vec::new()));
    let options = SimpleFileOptions::default().unix_permissions(0o755);
    let (xml, platform) = match fmi {
        Fmi::V2 => (pendulum_fmu::xml::fmi2_of(flavor), "linux64"),
        Fmi::V3 => (pendulum_fmu::xml::fmi3_of(flavor), "x86_64-linux"),
    };
    zip.start_file("modelDescription.xml", options)
        .map_err(|e| err(&e))?;
    zip.write_all(xml.as_bytes()).map_err(|e| err(&e))?;
    zip.start_file(
        format!("binaries/{platform}/{}.so", flavor.model_identifier),
        options,
    )
    .map_err(|e| err(&e))?;
    zip.write_all(library).map_err(|e| err(&e))?;
    let archive = zip.finish().map_err(|e| err(&e))?.into_inner();
    hil_common::files::write_atomic(path, &archive).map_err(|e| err(&e))
}

/// Packs `pendulum-fmi2.fmu` and `pendulum-fmi3.fmu` into `dir`; returns the written paths.
pub fn build(dir: &Path) -> Result<Vec<PathBuf>, FmuBuildError> {
    build_flavor(&pendulum_fmu::xml::PUBLIC, "pendulum", dir)
}

/// Packs the test-only FMUs of `fmu/faulty` (`fail_at` fault injection) into `dir` as
/// `pendulum-faulty-fmi2.fmu` and `pendulum-faulty-fmi3.fmu`.
pub fn build_test_fmus(dir: &Path) -> Result<Vec<PathBuf>, FmuBuildError> {
    build_flavor(&pendulum_fmu::xml::FAULTY, "pendulum-faulty", dir)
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
