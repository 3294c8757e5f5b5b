//! Tamper-evidence for a run folder (issue 27, docs/report.md). `hil run --sign-key FILE`
//! writes `signature.json`: the SHA-256 of every file the run wrote and an HMAC-SHA256 under
//! the user's key over that list. `hil check --key FILE` refuses (exit 2) a folder whose files,
//! list or HMAC disagree: without the key nobody can write a folder that passes, however
//! consistently its figures were recomputed.

use std::collections::BTreeMap;
use std::io::Read;
use std::path::{Path, PathBuf};

use hmac::{Hmac, KeyInit, Mac};
use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};

/// The file [`sign`] writes into the run folder.
pub const FILE: &str = "signature.json";

/// Files a signature leaves out: itself and the folder's lock.
const UNSIGNED: [&str; 2] = [FILE, ".hil-run.lock"];

/// A key of 16 bytes to 64 KiB, read from a file (its bytes as they are).
pub struct SignKey(Vec<u8>);

impl std::fmt::Debug for SignKey {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "SignKey({} bytes)", self.0.len())
    }
}

/// What a signature or its check found wrong.
#[derive(Debug, thiserror::Error)]
pub enum SignatureError {
    /// The key file is unreadable, or too short or long.
    #[error("{path}: {reason}")]
    Key {
        /// The key file.
        path: PathBuf,
        /// What is wrong with it.
        reason: String,
    },
    /// A file of the folder could not be read or written.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
    /// No signature.json.
    #[error("the folder is not signed: no {FILE} (hil run --sign-key writes one)")]
    Unsigned,
    /// signature.json is not one this bench writes.
    #[error("{FILE} is not a signature: {0}")]
    Malformed(String),
    /// A file the signature does not list.
    #[error("{0} is in the folder but not in the signature")]
    Unlisted(String),
    /// A listed file that is gone.
    #[error("{0} is in the signature but not in the folder")]
    Absent(String),
    /// A listed file whose bytes changed.
    #[error("{0} changed after the run signed it")]
    Changed(String),
    /// The HMAC over the list is not this key's.
    #[error("the HMAC does not hold: another key, or the file list was rewritten")]
    Mac,
}

impl SignKey {
    /// Reads the key file.
    pub fn read(path: &Path) -> Result<Self, SignatureError> {
        let key = |reason: String| SignatureError::Key {
            path: path.into(),
            reason,
        };
        let mut bytes = Vec::new();
        std::fs::File::open(path)
            .and_then(|f| f.take(65_537).read_to_end(&mut bytes))
            .map_err(|e| key(e.to_string()))?;
        match bytes.len() {
            16..=65_536 => Ok(Self(bytes)),
            n => Err(key(format!("a key is 16 bytes to 64 KiB, this one {n}"))),
        }
    }

    fn mac(&self) -> Hmac<Sha256> {
        <Hmac<Sha256> as KeyInit>::new_from_slice(&self.0).expect("HMAC takes any key length")
    }
}

/// `signature.json`.
#[derive(Debug, Serialize, Deserialize)]
struct Signature {
    /// 1.
    version: u32,
    /// "HMAC-SHA256".
    algorithm: String,
    /// Each file's SHA-256 (hex), by its path inside the folder.
    files: BTreeMap<String, String>,
    /// HMAC-SHA256 (hex) of [`manifest`].
    hmac: String,
}

/// Signs every file in `dir` (after the run wrote its last one).
pub fn sign(dir: &Path, key: &SignKey) -> Result<(), SignatureError> {
    let files = digests(dir)?;
    let mut mac = key.mac();
    mac.update(manifest(&files).as_bytes());
    let signature = Signature {
        version: 1,
        algorithm: "HMAC-SHA256".into(),
        files,
        hmac: hex(&mac.finalize().into_bytes()),
    };
    let text = serde_json::to_string_pretty(&signature).expect("signature serializes");
    let path = dir.join(FILE);
    hil_common::files::write_atomic(&path, text.as_bytes())
        .map_err(|source| SignatureError::Io { path, source })
}

/// Checks `dir` against its signature: the number of files it holds.
pub fn verify(dir: &Path, key: &SignKey) -> Result<usize, SignatureError> {
    let path = dir.join(FILE);
    let text = match std::fs::read_to_string(&path) {
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Err(SignatureError::Unsigned),
        other => other.map_err(|source| SignatureError::Io { path, source })?,
    };
    let signature: Signature =
        serde_json::from_str(&text).map_err(|e| SignatureError::Malformed(e.to_string()))?;
    if signature.version != 1 || signature.algorithm != "HMAC-SHA256" {
        return Err(SignatureError::Malformed(format!(
            "version {} {}, this bench reads 1 HMAC-SHA256",
            signature.version, signature.algorithm
        )));
    }
    let tag = unhex(&signature.hmac).ok_or(SignatureError::Mac)?;
    let mut mac = key.mac();
    mac.update(manifest(&signature.files).as_bytes());
    mac.verify_slice(&tag).map_err(|_| SignatureError::Mac)?;
    let found = digests(dir)?;
    if let Some(name) = found.keys().find(|n| !signature.files.contains_key(*n)) {
        return Err(SignatureError::Unlisted(name.clone()));
    }
    for (name, digest) in &signature.files {
        match found.get(name) {
            None => return Err(SignatureError::Absent(name.clone())),
            Some(d) if d != digest => return Err(SignatureError::Changed(name.clone())),
            Some(_) => {}
        }
    }
    Ok(found.len())
}

/// One `SHA256  PATH` line per file, sorted by path: what the HMAC covers.
fn manifest(files: &BTreeMap<String, String>) -> String {
    files.iter().map(|(n, d)| format!("{d}  {n}\n")).collect()
}

/// Every regular file under `dir` (its subfolders too) but [`UNSIGNED`], hashed.
fn digests(dir: &Path) -> Result<BTreeMap<String, String>, SignatureError> {
    let mut out = BTreeMap::new();
    let mut pending = vec![dir.to_path_buf()];
    while let Some(folder) = pending.pop() {
        let io = |path: &Path| {
            let path = path.to_path_buf();
            move |source| SignatureError::Io { path, source }
        };
        for entry in std::fs::read_dir(&folder).map_err(io(&folder))? {
            let entry = entry.map_err(io(&folder))?;
            let path = entry.path();
            let kind = entry.file_type().map_err(io(&path))?;
            let name = path
                .strip_prefix(dir)
                .unwrap_or(&path)
                .display()
                .to_string();
            if kind.is_dir() {
                pending.push(path);
            } else if !UNSIGNED.contains(&name.as_str()) {
                out.insert(name, digest_of(&path)?);
            }
        }
    }
    Ok(out)
}

/// Hex SHA-256 of a file, read in 64 KiB blocks.
pub fn digest_of(path: &Path) -> Result<String, SignatureError> {
    let io = |source| SignatureError::Io {
        path: path.into(),
        source,
    };
    let mut file = std::fs::File::open(path).map_err(io)?;
    let mut hasher = Sha256::new();
    let mut buffer = vec![0u8; 1 << 16];
    loop {
        match file.read(&mut buffer).map_err(io)? {
            0 => return Ok(hex(&hasher.finalize())),
            n => hasher.update(&buffer[..n]),
        }
    }
}

fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

fn unhex(text: &str) -> Option<Vec<u8>> {
    (0..text.len())
        .step_by(2)
        .map(|i| u8::from_str_radix(text.get(i..i + 2)?, 16).ok())
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn key(dir: &Path, bytes: &[u8]) -> SignKey {
        let path = dir.join("key");
        std::fs::write(&path, bytes).unwrap();
        SignKey::read(&path).unwrap()
    }

    #[test]
    fn a_signed_folder_verifies_and_any_change_is_named() {
        let dir = tempfile::tempdir().unwrap();
        let run = dir.path().join("run");
        std::fs::create_dir_all(run.join("sub")).unwrap();
        std::fs::write(run.join("report.json"), "{}").unwrap();
        std::fs::write(run.join("sub/plot.svg"), "<svg/>").unwrap();
        let k = key(dir.path(), b"0123456789abcdef");
        sign(&run, &k).unwrap();
        assert_eq!(verify(&run, &k).unwrap(), 2);
        let other = key(dir.path(), b"fedcba9876543210");
        assert!(matches!(verify(&run, &other), Err(SignatureError::Mac)));
        std::fs::write(run.join("report.json"), "{ }").unwrap();
        assert!(matches!(verify(&run, &k), Err(SignatureError::Changed(n)) if n == "report.json"));
        std::fs::write(run.join("report.json"), "{}").unwrap();
        std::fs::write(run.join("extra.csv"), "x").unwrap();
        assert!(matches!(verify(&run, &k), Err(SignatureError::Unlisted(n)) if n == "extra.csv"));
        std::fs::remove_file(run.join("extra.csv")).unwrap();
        std::fs::remove_file(run.join("sub/plot.svg")).unwrap();
        assert!(matches!(verify(&run, &k), Err(SignatureError::Absent(n)) if n == "sub/plot.svg"));
        std::fs::remove_file(run.join(FILE)).unwrap();
        assert!(matches!(verify(&run, &k), Err(SignatureError::Unsigned)));
        let short = dir.path().join("short");
        std::fs::write(&short, b"tiny").unwrap();
        assert!(SignKey::read(&short)
            .unwrap_err()
            .to_string()
            .contains("16 bytes"));
    }
}
