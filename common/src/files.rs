//! Files a run writes: atomic replacement, and the run folder a run owns.
//!
//! Every file a reader might catch half-written (report.json, plant.json, controller.json, the
//! plots, the streamed histograms) is written to a temporary name in the same folder, synced and
//! renamed over the target, so a reader sees the old file or the new one, and a full disk gives an
//! error, never a zero-byte file.

use std::fs::{File, OpenOptions};
use std::io::{Read, Seek, Write};
use std::os::fd::AsRawFd;
use std::path::{Path, PathBuf};

/// The lock file inside a run folder; the run holding it owns the folder.
pub const LOCK_FILE: &str = ".hil-run.lock";

pub use hil_wire::atomic::{temporary_name, write_atomic, write_private};

/// Renders into the temporary name with `render`, then renames it to `path` (for writers that
/// take a path, such as plot backends).
pub fn render_atomic<E>(
    path: &Path,
    render: impl FnOnce(&Path) -> Result<(), E>,
) -> Result<(), RenderError<E>> {
    let tmp = temporary_name(path);
    if let Err(e) = render(&tmp) {
        let _ = std::fs::remove_file(&tmp);
        return Err(RenderError::Render(e));
    }
    let synced = File::open(&tmp).and_then(|f| f.sync_all());
    match synced.and_then(|()| std::fs::rename(&tmp, path)) {
        Ok(()) => Ok(()),
        Err(e) => {
            let _ = std::fs::remove_file(&tmp);
            Err(RenderError::Io(e))
        }
    }
}

/// Why [`render_atomic`] failed.
#[derive(Debug, thiserror::Error)]
pub enum RenderError<E> {
    #[error("{0}")]
    /// Rendering the contents failed.
    Render(E),
    #[error("{0}")]
    /// Writing or renaming failed.
    Io(std::io::Error),
}

/// Why a run folder cannot be taken.
#[derive(Debug, thiserror::Error)]
pub enum ClaimError {
    /// Another run holds the folder's lock.
    #[error("{dir} is in use by another run ({holder}); wait for it or choose another --out")]
    InUse {
        /// The folder.
        dir: String,
        /// The holder's run id and pid.
        holder: String,
    },
    #[error(
        "{dir} is not empty ({first} and {more} more): a run owns its folder; choose an empty \
         --out or pass --overwrite to empty it first"
    )]
    /// The folder holds files and `--overwrite` was not given.
    NotEmpty {
        /// The folder.
        dir: String,
        /// Its first entry.
        first: String,
        /// How many more.
        more: usize,
    },
    /// The path is a symbolic link to nothing.
    #[error("{dir} is a symbolic link to nothing: give a folder, or remove the link")]
    DanglingLink {
        /// The path.
        dir: String,
    },
    /// The path is a file.
    #[error("{dir} exists and is not a folder")]
    NotADirectory {
        /// The path.
        dir: String,
    },
    #[error("{what} {dir}: {source}")]
    /// A file-system call failed.
    Io {
        /// What was being done.
        what: &'static str,
        /// The folder.
        dir: String,
        /// The OS error.
        source: std::io::Error,
    },
}

impl ClaimError {
    /// True when the folder could not be read or written (exit 3), false for refusals (exit 2).
    pub fn is_io(&self) -> bool {
        matches!(self, ClaimError::Io { .. })
    }
}

/// A run folder this process owns until it drops: an exclusive `flock` on [`LOCK_FILE`], whose
/// text names the owner (run id and pid) for anyone refused.
#[derive(Debug)]
pub struct RunDir {
    path: PathBuf,
    _lock: File,
}

impl RunDir {
    /// Takes `dir` for run `run_id`: created if missing; refused if another run holds it, or if
    /// it holds anything unless `overwrite`, which empties it first.
    pub fn claim(dir: &Path, run_id: &str, overwrite: bool) -> Result<Self, ClaimError> {
        let shown = dir.display().to_string();
        let io = |what| {
            let dir = shown.clone();
            move |source| ClaimError::Io { what, dir, source }
        };
        if dir.is_symlink() && !dir.exists() {
            return Err(ClaimError::DanglingLink { dir: shown });
        }
        if dir.exists() && !dir.is_dir() {
            return Err(ClaimError::NotADirectory { dir: shown });
        }
        std::fs::create_dir_all(dir).map_err(io("create"))?;
        let lock_path = dir.join(LOCK_FILE);
        let lock_was_there = lock_path.exists();
        let mut lock = OpenOptions::new()
            .read(true)
            .write(true)
            .create(true)
            .truncate(false)
            .open(&lock_path)
            .map_err(io("open the lock of"))?;
        // SAFETY: flock(2) on a descriptor this function owns.
        let locked = unsafe { libc::flock(lock.as_raw_fd(), libc::LOCK_EX | libc::LOCK_NB) } == 0;
        if !locked {
            let mut holder = String::new();
            let _ = lock.read_to_string(&mut holder);
            let holder = holder.lines().next().unwrap_or("unknown").to_owned();
            return Err(ClaimError::InUse { dir: shown, holder });
        }
        let others = entries_besides_lock(dir).map_err(io("list"))?;
        if let Some(first) = others.first() {
            if !overwrite {
                // A refused run leaves nothing behind, not even its lock.
                if !lock_was_there {
                    let _ = std::fs::remove_file(&lock_path);
                }
                return Err(ClaimError::NotEmpty {
                    dir: shown,
                    first: first.display().to_string(),
                    more: others.len() - 1,
                });
            }
            remove_all(&others).map_err(io("empty"))?;
        }
        let owner = format!("run {run_id}, pid {}\n", std::process::id());
        lock.set_len(0).map_err(io("write the lock of"))?;
        lock.rewind().map_err(io("write the lock of"))?;
        lock.write_all(owner.as_bytes())
            .map_err(io("write the lock of"))?;
        Ok(Self {
            path: dir.to_path_buf(),
            _lock: lock,
        })
    }

    /// The claimed folder.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Removes everything this run wrote (a run refused before it started leaves nothing).
    pub fn clear(&self) -> std::io::Result<()> {
        remove_all(&entries_besides_lock(&self.path)?)
    }
}

fn remove_all(entries: &[PathBuf]) -> std::io::Result<()> {
    for entry in entries {
        if entry.is_dir() && !entry.is_symlink() {
            std::fs::remove_dir_all(entry)?;
        } else {
            std::fs::remove_file(entry)?;
        }
    }
    Ok(())
}

fn entries_besides_lock(dir: &Path) -> std::io::Result<Vec<PathBuf>> {
    let mut entries = Vec::new();
    for entry in std::fs::read_dir(dir)? {
        let entry = entry?;
        if entry.file_name() != LOCK_FILE {
            entries.push(entry.path());
        }
    }
    entries.sort();
    Ok(entries)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scratch(label: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("hil-files-{label}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        dir
    }

    #[test]
    fn a_folder_is_owned_by_one_run_and_refused_when_not_empty() {
        let dir = scratch("claim");
        let first = RunDir::claim(&dir, "run-a", false).unwrap();
        let err = RunDir::claim(&dir, "run-b", true).unwrap_err().to_string();
        assert!(err.contains("in use") && err.contains("run run-a"), "{err}");
        std::fs::write(dir.join("report.json"), "{}").unwrap();
        drop(first);
        let err = RunDir::claim(&dir, "run-b", false).unwrap_err();
        assert!(
            !err.is_io() && err.to_string().contains("report.json"),
            "{err}"
        );
        let _second = RunDir::claim(&dir, "run-b", true).unwrap();
        assert!(!dir.join("report.json").exists());
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_refused_folder_keeps_no_lock_and_a_dangling_link_is_refused() {
        let dir = scratch("refused");
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(dir.join("mine.txt"), "user's file").unwrap();
        let err = RunDir::claim(&dir, "run-c", false).unwrap_err();
        assert!(!err.is_io(), "{err}");
        assert!(!dir.join(LOCK_FILE).exists(), "the refusal left its lock");
        assert_eq!(
            std::fs::read_to_string(dir.join("mine.txt")).unwrap(),
            "user's file"
        );
        let link = dir.join("link");
        std::os::unix::fs::symlink(dir.join("nowhere"), &link).unwrap();
        let err = RunDir::claim(&link, "run-d", false).unwrap_err();
        assert!(
            !err.is_io() && err.to_string().contains("symbolic link"),
            "{err}"
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn atomic_writes_replace_whole_files_and_leave_no_temporaries() {
        let dir = scratch("atomic");
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("report.json");
        write_atomic(&path, b"one").unwrap();
        write_atomic(&path, b"two").unwrap();
        assert_eq!(std::fs::read_to_string(&path).unwrap(), "two");
        assert_eq!(std::fs::read_dir(&dir).unwrap().count(), 1);
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
