//! An FMU archive unpacked into a folder of this process's own, removed when it drops; folders
//! that a killed plant-sim left behind are removed by the next one.

use std::io::Read;
use std::path::{Path, PathBuf};

use super::model_description::{DescriptionError, ModelDescription};

/// Every unpacked FMU's folder is `<temp>/fnn-hil-fmu-<pid>-<random>`.
const PREFIX: &str = "fnn-hil-fmu-";
/// The largest unpacked size accepted: a zip bomb is refused before a byte is written.
pub const MAX_UNPACKED_BYTES: u64 = 4 << 30;

/// Why an FMU archive cannot be unpacked.
#[derive(Debug, thiserror::Error)]
pub enum ArchiveError {
    /// Unreadable, or not a zip archive.
    #[error("{0}")]
    Zip(String),
    /// Larger than [`MAX_UNPACKED_BYTES`] unpacked.
    #[error("it unpacks to {0} bytes, more than the {MAX_UNPACKED_BYTES} accepted")]
    TooLarge(u64),
    /// No modelDescription.xml at its root.
    #[error("it has no modelDescription.xml at its root")]
    NoDescription,
    /// The modelDescription.xml is unusable.
    #[error(transparent)]
    Description(#[from] DescriptionError),
    /// The folder could not be made or written.
    #[error("cannot unpack it: {0}")]
    Io(#[from] std::io::Error),
}

/// An unpacked FMU.
pub struct Unpacked {
    /// The folder (deleted on drop).
    pub dir: tempfile::TempDir,
    /// Its modelDescription.xml as read.
    pub description: ModelDescription,
}

/// Unpacks `path` into a fresh folder, after removing the folders of dead plant-sims.
pub fn unpack(path: &Path) -> Result<Unpacked, ArchiveError> {
    remove_stale(&std::env::temp_dir());
    let zip_error = |e: zip::result::ZipError| ArchiveError::Zip(e.to_string());
    let file = std::fs::File::open(path)?;
    let mut archive = zip::ZipArchive::new(file).map_err(zip_error)?;
    let mut total = 0u64;
    for i in 0..archive.len() {
        total = total.saturating_add(archive.by_index_raw(i).map_err(zip_error)?.size());
    }
    if total > MAX_UNPACKED_BYTES {
        return Err(ArchiveError::TooLarge(total));
    }
    let xml = {
        let mut entry = archive
            .by_name("modelDescription.xml")
            .map_err(|_| ArchiveError::NoDescription)?;
        let mut xml = String::new();
        entry.read_to_string(&mut xml)?;
        xml
    };
    let description = ModelDescription::parse(&xml)?;
    let dir = tempfile::Builder::new()
        .prefix(&format!("{PREFIX}{}-", std::process::id()))
        .tempdir()?;
    archive.extract(dir.path()).map_err(zip_error)?;
    Ok(Unpacked { dir, description })
}

/// Removes `<temp>/fnn-hil-fmu-<pid>-*` folders whose process is gone (a SIGKILLed run's).
pub fn remove_stale(temp: &Path) -> Vec<PathBuf> {
    let Ok(entries) = std::fs::read_dir(temp) else {
        return Vec::new();
    };
    let mut removed = Vec::new();
    for entry in entries.flatten() {
        let name = entry.file_name();
        let Some(pid) = name
            .to_str()
            .and_then(|n| n.strip_prefix(PREFIX))
            .and_then(|rest| rest.split('-').next())
            .and_then(|pid| pid.parse::<u32>().ok())
        else {
            continue;
        };
        let alive = Path::new(&format!("/proc/{pid}")).exists();
        if !alive && std::fs::remove_dir_all(entry.path()).is_ok() {
            removed.push(entry.path());
        }
    }
    removed
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_the_folders_of_dead_processes_are_removed() {
        let temp = tempfile::tempdir().unwrap();
        // PIDs above the kernel's pid_max (4194304 at most) are never alive.
        let dead = temp.path().join(format!("{PREFIX}4999999-abc"));
        let mine = temp
            .path()
            .join(format!("{PREFIX}{}-abc", std::process::id()));
        let other = temp.path().join("fnn-hil-other-1-abc");
        for d in [&dead, &mine, &other] {
            std::fs::create_dir_all(d.join("binaries")).unwrap();
        }
        assert_eq!(remove_stale(temp.path()), vec![dead.clone()]);
        assert!(!dead.exists() && mine.exists() && other.exists());
    }

    #[test]
    fn an_archive_without_a_description_or_not_a_zip_is_refused() {
        let temp = tempfile::tempdir().unwrap();
        let not_zip = temp.path().join("a.fmu");
        std::fs::write(&not_zip, b"not a zip").unwrap();
        assert!(matches!(unpack(&not_zip), Err(ArchiveError::Zip(_))));
        let empty = temp.path().join("b.fmu");
        let mut zip = zip::ZipWriter::new(std::fs::File::create(&empty).unwrap());
        zip.start_file("other.txt", zip::write::SimpleFileOptions::default())
            .unwrap();
        zip.finish().unwrap();
        assert!(matches!(unpack(&empty), Err(ArchiveError::NoDescription)));
    }
}
