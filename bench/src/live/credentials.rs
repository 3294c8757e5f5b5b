//! zenoh on one host is private by default (issue 27, docs/network.md): a run whose endpoints
//! all stay on this host, with no credentials given and a controller `hil run` starts itself,
//! gets a user and password of its own. The plant accepts only them (`zenoh-users.txt`, mode
//! 0600, removed when the run ends); the controller gets them in its owner-only config, a
//! foreign one in `HIL_ZENOH_USER` and `HIL_ZENOH_PASSWORD`. Another local user who reaches the
//! loopback port is refused at the handshake.

use std::io::Read;
use std::path::{Path, PathBuf};

use super::{io, RunError, RunOptions};

/// The dictionary's name in the run folder.
pub const DICTIONARY: &str = "zenoh-users.txt";

/// The user name of per-run credentials.
pub const USER: &str = "hil-run";

/// `options` with per-run credentials when the run qualifies (None: it keeps its own, or has
/// none to give: iceoryx2, credentials given, an endpoint off this host, a remote controller).
pub fn per_run(options: &RunOptions, dir: &Path) -> Result<Option<RunOptions>, RunError> {
    let Some(net) = &options.net else {
        return Ok(None);
    };
    let local = net
        .listen
        .iter()
        .chain(&net.connect)
        .chain(&options.controller_connect)
        .all(|e| hil_net::session::is_loopback(e));
    let own_controller = !options.remote_controller && options.controller_via.is_none();
    if net.tls.is_some() || net.user_password.is_some() || !local || !own_controller {
        return Ok(None);
    }
    let password = random_hex()?;
    let dictionary = dir.join(DICTIONARY);
    hil_common::files::write_private(&dictionary, format!("{USER}:{password}\n").as_bytes())
        .map_err(io(format!("write {}", dictionary.display())))?;
    let mut private = options.clone();
    private.net = Some(hil_net::NetOptions {
        user_password: Some(hil_net::UserPassword {
            user: USER.into(),
            password,
            dictionary: Some(dictionary),
        }),
        ..net.clone()
    });
    Ok(Some(private))
}

/// Removes the dictionary a run was given (the password is of no use after it).
pub fn forget(dir: &Path) {
    let _ = std::fs::remove_file(dir.join(DICTIONARY));
}

/// Whether `options` carry a secret its config files must keep owner-only.
pub fn has_secret(net: Option<&hil_net::NetOptions>) -> bool {
    net.is_some_and(|n| n.user_password.is_some())
}

/// 128 random bits from the kernel, in hex.
fn random_hex() -> Result<String, RunError> {
    let mut bytes = [0u8; 16];
    let path = PathBuf::from("/dev/urandom");
    std::fs::File::open(&path)
        .and_then(|mut f| f.read_exact(&mut bytes))
        .map_err(io(
            "read /dev/urandom for the run's zenoh password".to_owned()
        ))?;
    Ok(bytes.iter().map(|b| format!("{b:02x}")).collect())
}
