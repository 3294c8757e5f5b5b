//! An FMU archive unpacked into a folder of this process's own, removed when it drops; folders
//! that a killed plant-sim left behind are removed by the next one.

use std::io::Read;
use std::path::{Path, PathBuf};

use crate::model_description::{DescriptionError, ModelDescription};

/// Every unpacked FMU's folder is `<temp>/fnn-hil-fmu-<pid>-<random>`.
const PREFIX: &str = "fnn-hil-fmu-";
/// The largest unpacked size accepted. What the headers claim is checked before a byte is
/// written, and the bytes actually written are counted against it, whatever the headers say.
pub const MAX_UNPACKED_BYTES: u64 = 4 << 30;

/// The largest modelDescription.xml read (the largest FMUs' are a few MB).
pub const MAX_DESCRIPTION_BYTES: u64 = 256 << 20;

/// Why an FMU archive cannot be unpacked.
#[derive(Debug, thiserror::Error)]
pub enum ArchiveError {
    /// Unreadable, or not a zip archive.
    #[error("{0}")]
    Zip(String),
    /// Larger than [`MAX_UNPACKED_BYTES`] unpacked.
    #[error("it unpacks to {0} bytes, more than the {MAX_UNPACKED_BYTES} accepted")]
    TooLarge(u64),
    /// A member wrote more than its share of [`MAX_UNPACKED_BYTES`] (its header lied).
    #[error(
        "member {member} unpacks past the {limit} bytes accepted (its header claims {claimed}): \
         refused, nothing of it kept"
    )]
    MemberTooLarge {
        /// The member's name in the archive.
        member: String,
        /// What its header claims, bytes.
        claimed: u64,
        /// The bytes that were left for it.
        limit: u64,
    },
    /// A member whose path leaves the folder, or a symbolic link.
    #[error("member {0} is a symbolic link or points outside the archive: refused")]
    UnsafeMember(String),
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
        (&mut entry)
            .take(MAX_DESCRIPTION_BYTES)
            .read_to_string(&mut xml)?;
        xml
    };
    let description = ModelDescription::parse(&xml)?;
    let dir = tempfile::Builder::new()
        .prefix(&format!("{PREFIX}{}-", std::process::id()))
        .tempdir()?;
    extract_bounded(&mut archive, dir.path(), MAX_UNPACKED_BYTES)?;
    Ok(Unpacked { dir, description })
}

/// Extracts every member under `dir`, counting the bytes actually written against `limit`:
/// a member that would pass it is named and refused, whatever its header claimed.
fn extract_bounded(
    archive: &mut zip::ZipArchive<std::fs::File>,
    dir: &Path,
    limit: u64,
) -> Result<u64, ArchiveError> {
    let zip_error = |e: zip::result::ZipError| ArchiveError::Zip(e.to_string());
    let mut written = 0u64;
    for i in 0..archive.len() {
        let mut entry = archive.by_index(i).map_err(zip_error)?;
        let member = entry.name().to_owned();
        let relative = match entry.enclosed_name() {
            Some(p) if !entry.is_symlink() => p,
            _ => return Err(ArchiveError::UnsafeMember(member)),
        };
        let target = dir.join(relative);
        if entry.is_dir() {
            std::fs::create_dir_all(&target)?;
            continue;
        }
        if let Some(parent) = target.parent() {
            std::fs::create_dir_all(parent)?;
        }
        let left = limit - written;
        let claimed = entry.size();
        let mut out = std::fs::File::create(&target)?;
        let copied = std::io::copy(&mut (&mut entry).take(left + 1), &mut out)?;
        if copied > left {
            drop(out);
            let _ = std::fs::remove_file(&target);
            return Err(ArchiveError::MemberTooLarge {
                member,
                claimed,
                limit: left,
            });
        }
        written += copied;
    }
    Ok(written)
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
    use std::io::Write;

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

    #[test]
    fn the_bytes_written_are_counted_whatever_the_headers_claim_and_the_member_is_named() {
        let temp = tempfile::tempdir().unwrap();
        let path = temp.path().join("c.fmu");
        let mut zip = zip::ZipWriter::new(std::fs::File::create(&path).unwrap());
        let options = zip::write::SimpleFileOptions::default();
        zip.start_file("modelDescription.xml", options).unwrap();
        zip.write_all(b"<x/>").unwrap();
        zip.start_file("binaries/linux64/big.so", options).unwrap();
        zip.write_all(&vec![0u8; 10_000]).unwrap();
        zip.finish().unwrap();
        let out = temp.path().join("out");
        std::fs::create_dir_all(&out).unwrap();
        let file = std::fs::File::open(&path).unwrap();
        let mut archive = zip::ZipArchive::new(file).unwrap();
        let err = extract_bounded(&mut archive, &out, 5_000).unwrap_err();
        assert!(
            matches!(&err, ArchiveError::MemberTooLarge { member, .. } if member == "binaries/linux64/big.so"),
            "{err}"
        );
        assert!(
            !out.join("binaries/linux64/big.so").exists(),
            "nothing of it kept"
        );
        let file = std::fs::File::open(&path).unwrap();
        let mut archive = zip::ZipArchive::new(file).unwrap();
        assert_eq!(extract_bounded(&mut archive, &out, 20_000).unwrap(), 10_004);
    }
}
