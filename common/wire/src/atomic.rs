//! Atomic file replacement: a reader sees the old file or the new one, and a full disk gives an
//! error, never a zero-byte file. The wire needs it for its namespace's config; `hil-common`'s
//! `files` re-exports it for every file a run writes.

use std::io::Write;
use std::path::{Path, PathBuf};

/// The temporary name `path` is written under before the rename: hidden, and with the same
/// extension (plot backends choose the format by it).
pub fn temporary_name(path: &Path) -> PathBuf {
    let name = path.file_name().map_or_else(Default::default, |n| {
        let mut s = std::ffi::OsString::from(format!(".{}.tmp.", std::process::id()));
        s.push(n);
        s
    });
    path.with_file_name(name)
}

/// Writes `bytes` to `path` atomically: temporary file, fsync, rename.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    write_through(path, bytes, 0o666)
}

/// [`write_atomic`] for a file that holds a secret: created owner-only (mode 0600) before a
/// byte is written.
pub fn write_private(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    write_through(path, bytes, 0o600)
}

/// The temporary file created new with `mode` (less the umask), written, synced, renamed.
fn write_through(path: &Path, bytes: &[u8], mode: u32) -> std::io::Result<()> {
    use std::os::unix::fs::OpenOptionsExt;
    let tmp = temporary_name(path);
    let written = (|| {
        let _ = std::fs::remove_file(&tmp);
        let mut file = std::fs::OpenOptions::new()
            .write(true)
            .create_new(true)
            .mode(mode)
            .open(&tmp)?;
        file.write_all(bytes)?;
        file.sync_all()
    })();
    match written.and_then(|()| std::fs::rename(&tmp, path)) {
        Ok(()) => Ok(()),
        Err(e) => {
            let _ = std::fs::remove_file(&tmp);
            Err(e)
        }
    }
}
