//! The bench's own iceoryx2 namespace: a root folder and a file prefix per user, so another
//! local user can neither read a run's shared memory nor break later runs by damaging
//! iceoryx2's shared state (docs/wire.md, "iceoryx2's configuration").
//!
//! Every process of a run loads the same iceoryx2 configuration: the file [`CONFIG_ENV`] names,
//! or, without it, this user's default ([`private_default`]), which `hil run` writes and hands
//! to the controllers it starts. [`SHARED`] asks for iceoryx2's own shared default instead.

use std::os::unix::fs::{MetadataExt, PermissionsExt};
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use iceoryx2::config::Config;

/// The environment variable naming the iceoryx2 configuration file of a run.
pub const CONFIG_ENV: &str = "HIL_IOX2_CONFIG";

/// [`CONFIG_ENV`]'s value for iceoryx2's own default configuration, shared by every user.
pub const SHARED: &str = "shared";

/// The configuration file in this user's private folder.
pub const CONFIG_FILE: &str = "iceoryx2.toml";

/// Why the namespace could not be set up.
#[derive(Debug, thiserror::Error)]
pub enum RootError {
    /// The private folder is missing, not this user's, or open to others.
    #[error("iceoryx2's private folder {path}: {why}")]
    Folder {
        /// The folder.
        path: PathBuf,
        /// What is wrong with it.
        why: String,
    },
    /// The configuration file cannot be read or written.
    #[error("iceoryx2's configuration {path}: {why}")]
    Config {
        /// The file.
        path: PathBuf,
        /// What failed.
        why: String,
    },
    /// A shared-memory file with the bench's prefix belongs to another user.
    #[error(
        "/dev/shm/{file} has this user's iceoryx2 prefix but belongs to uid {owner}: another \
         user made it to break the bench's runs; have root remove it, or set {CONFIG_ENV} to \
         another configuration"
    )]
    Squatted {
        /// The file's name under /dev/shm.
        file: String,
        /// Its owner.
        owner: u32,
    },
}

/// Where this process's configuration comes from.
#[derive(Debug, Clone)]
pub struct Root {
    /// The configuration every node and listing uses.
    pub config: Config,
    /// The file it was loaded from or written to, for the processes `hil run` starts; None for
    /// [`SHARED`].
    pub file: Option<PathBuf>,
    /// This user's private namespace (its prefix is sealed after each node).
    pub private: bool,
}

static ROOT: OnceLock<Result<Root, String>> = OnceLock::new();

/// This process's namespace, set up once: [`CONFIG_ENV`]'s file, [`SHARED`], or this user's.
pub fn root() -> Result<&'static Root, String> {
    ROOT.get_or_init(|| resolve().map_err(|e| e.to_string()))
        .as_ref()
        .map_err(Clone::clone)
}

fn resolve() -> Result<Root, RootError> {
    match std::env::var_os(CONFIG_ENV) {
        Some(v) if v == SHARED => Ok(Root {
            config: Config::global_config().clone(),
            file: None,
            private: false,
        }),
        Some(v) if !v.is_empty() => {
            let path = PathBuf::from(v);
            let config = load(&path)?;
            let private = config.global.prefix.to_string() == private_prefix();
            Ok(Root {
                config,
                file: Some(path),
                private,
            })
        }
        _ => private_default(),
    }
}

/// This user's namespace: root `FOLDER/iceoryx2/`, prefix `iox2_hil<uid>_`, written to
/// `FOLDER/iceoryx2.toml`; FOLDER is [`private_folder`].
pub fn private_default() -> Result<Root, RootError> {
    let folder = private_folder()?;
    let path = folder.join(CONFIG_FILE);
    let text = format!(
        "# fnn-hil: this user's iceoryx2 namespace (docs/wire.md). Load it in a foreign \
         controller: {CONFIG_ENV}.\n[global]\nroot-path = \"{}/iceoryx2/\"\nprefix = \"{}\"\n",
        folder.display(),
        private_prefix()
    );
    if std::fs::read_to_string(&path).ok().as_deref() != Some(text.as_str()) {
        crate::atomic::write_private(&path, text.as_bytes()).map_err(|e| RootError::Config {
            path: path.clone(),
            why: e.to_string(),
        })?;
    }
    let config = load(&path)?;
    refuse_squatters(&private_prefix())?;
    Ok(Root {
        config,
        file: Some(path),
        private: true,
    })
}

/// This process's real user id.
fn uid() -> u32 {
    // SAFETY: getuid takes no argument, cannot fail and touches no memory of ours.
    unsafe { libc::getuid() }
}

/// The prefix of this user's shared-memory files.
pub fn private_prefix() -> String {
    format!("iox2_hil{}_", uid())
}

/// `$XDG_RUNTIME_DIR/fnn-hil` where the session has one, else `/tmp/fnn-hil-<uid>`: created
/// mode 0700, and refused unless it is a real folder of this user's that no one else can open.
pub fn private_folder() -> Result<PathBuf, RootError> {
    let uid = uid();
    let folder = match std::env::var_os("XDG_RUNTIME_DIR") {
        Some(dir) if Path::new(&dir).is_absolute() => PathBuf::from(dir).join("fnn-hil"),
        _ => PathBuf::from(format!("/tmp/fnn-hil-{uid}")),
    };
    let refused = |why: String| RootError::Folder {
        path: folder.clone(),
        why,
    };
    if let Err(e) = std::fs::create_dir(&folder) {
        if e.kind() != std::io::ErrorKind::AlreadyExists {
            return Err(refused(e.to_string()));
        }
    }
    let meta = std::fs::symlink_metadata(&folder).map_err(|e| refused(e.to_string()))?;
    if !meta.is_dir() {
        return Err(refused(
            "not a folder (a symbolic link or file is in its place)".into(),
        ));
    }
    if meta.uid() != uid {
        return Err(refused(format!(
            "belongs to uid {}, not this user ({uid}): another user made it",
            meta.uid()
        )));
    }
    if meta.mode() & 0o077 != 0 {
        std::fs::set_permissions(&folder, std::fs::Permissions::from_mode(0o700))
            .map_err(|e| refused(format!("cannot make it owner-only: {e}")))?;
    }
    Ok(folder)
}

fn load(path: &Path) -> Result<Config, RootError> {
    let failed = |why: String| RootError::Config {
        path: path.to_path_buf(),
        why,
    };
    let text = std::fs::read_to_string(path).map_err(|e| failed(e.to_string()))?;
    toml::from_str(&text).map_err(|e| failed(e.to_string()))
}

/// Refuses a shared-memory file with `prefix` that another user owns.
fn refuse_squatters(prefix: &str) -> Result<(), RootError> {
    let uid = uid();
    let Ok(entries) = std::fs::read_dir("/dev/shm") else {
        return Ok(());
    };
    for entry in entries.flatten() {
        let name = entry.file_name().to_string_lossy().into_owned();
        if !name.starts_with(prefix) {
            continue;
        }
        if let Ok(meta) = entry.metadata() {
            if meta.uid() != uid {
                return Err(RootError::Squatted {
                    file: name,
                    owner: meta.uid(),
                });
            }
        }
    }
    Ok(())
}

/// Makes this user's shared-memory files owner-only: iceoryx2 opens its management segment
/// to every user (0666) so that users can share a namespace; a private one needs no such
/// access. Called after each node is created.
pub fn seal(root: &Root) {
    if !root.private {
        return;
    }
    let prefix = root.config.global.prefix.to_string();
    let Ok(entries) = std::fs::read_dir("/dev/shm") else {
        return;
    };
    for entry in entries.flatten() {
        let name = entry.file_name();
        let open_to_others = entry
            .metadata()
            .is_ok_and(|m| m.mode() & 0o077 != 0 && m.uid() == uid());
        if name.to_string_lossy().starts_with(&prefix) && open_to_others {
            let _ = std::fs::set_permissions(entry.path(), std::fs::Permissions::from_mode(0o600));
        }
    }
}
