//! `hil fmu build`: packs the pendulum FMU from the built shared library and the generated
//! modelDescription.xml.

use std::io::Write;
use std::path::{Path, PathBuf};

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

/// The shared library next to the running executable.
pub fn library_path() -> PathBuf {
    let exe = std::env::current_exe().unwrap_or_default();
    exe.parent()
        .map(Path::to_path_buf)
        .unwrap_or_default()
        .join("libpendulum_fmu.so")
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
/// exports both the FMI 2.0 and the FMI 3.0 functions.
fn pack(library: &[u8], fmi: Fmi, path: &Path) -> Result<(), FmuBuildError> {
    let err = |e: &dyn std::fmt::Display| FmuBuildError::Write {
        path: path.display().to_string(),
        message: e.to_string(),
    };
    let file = std::fs::File::create(path).map_err(|e| err(&e))?;
    let mut zip = zip::ZipWriter::new(file);
    let options = SimpleFileOptions::default().unix_permissions(0o755);
    let (xml, platform) = match fmi {
        Fmi::V2 => (pendulum_fmu::xml::fmi2(), "linux64"),
        Fmi::V3 => (pendulum_fmu::xml::fmi3(), "x86_64-linux"),
    };
    zip.start_file("modelDescription.xml", options)
        .map_err(|e| err(&e))?;
    zip.write_all(xml.as_bytes()).map_err(|e| err(&e))?;
    zip.start_file(
        format!(
            "binaries/{platform}/{}.so",
            pendulum_fmu::xml::MODEL_IDENTIFIER
        ),
        options,
    )
    .map_err(|e| err(&e))?;
    zip.write_all(library).map_err(|e| err(&e))?;
    zip.finish().map_err(|e| err(&e))?;
    Ok(())
}

/// Packs `pendulum-fmi2.fmu` and `pendulum-fmi3.fmu` into `dir`; returns the written paths.
pub fn build(dir: &Path) -> Result<Vec<PathBuf>, FmuBuildError> {
    let lib = library_path();
    let library = std::fs::read(&lib).map_err(|_| FmuBuildError::MissingLibrary {
        path: lib.display().to_string(),
    })?;
    std::fs::create_dir_all(dir).map_err(|e| FmuBuildError::Write {
        path: dir.display().to_string(),
        message: e.to_string(),
    })?;
    let mut written = Vec::new();
    for (fmi, name) in [
        (Fmi::V2, "pendulum-fmi2.fmu"),
        (Fmi::V3, "pendulum-fmi3.fmu"),
    ] {
        let path = dir.join(name);
        pack(&library, fmi, &path)?;
        written.push(path);
    }
    Ok(written)
}
