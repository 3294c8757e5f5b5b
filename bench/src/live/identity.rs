//! Peers are named (issue 27, docs/network.md "Who gets in"): with mutual TLS each side has
//! its own certificate, and each checks the other's common name. The plant asks for the name
//! `--tls-peer-name` gives; the built-in controller gets its own certificate
//! (`--controller-tls-cert`, `--controller-tls-key`), never the plant's, and asks for the
//! plant certificate's name in turn.

use std::path::PathBuf;

use super::{RunError, RunOptions};

/// The built-in controller's own certificate and key (PEM).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ControllerIdentity {
    /// Its certificate, signed by the plant's CA.
    pub cert: PathBuf,
    /// Its private key.
    pub key: PathBuf,
}

fn bad(message: String) -> RunError {
    RunError::BadInput(message)
}

/// Refuses identities that cannot work, before any process starts: a named peer the built-in
/// controller could not be, or a controller certificate without TLS.
pub fn check(options: &RunOptions) -> Result<(), RunError> {
    let tls = options.net.as_ref().and_then(|n| n.tls.as_ref());
    let builtin = options.controller_cmd.is_none() && !options.remote_controller;
    match (tls, &options.controller_identity) {
        (None, Some(_)) => Err(bad(
            "--controller-tls-cert needs mutual TLS: --transport zenoh with --tls-cert, \
             --tls-key and --tls-ca"
                .into(),
        )),
        (Some(t), None) if builtin && t.peer_name.is_some() => Err(bad(format!(
            "--tls-peer-name {} asks the controller for a certificate of its own: give the \
             built-in controller one with --controller-tls-cert and --controller-tls-key",
            t.peer_name.as_deref().unwrap_or_default()
        ))),
        (Some(t), Some(id)) => {
            let named = hil_net::session::common_name(&id.cert).map_err(|e| bad(e.to_string()))?;
            match &t.peer_name {
                Some(asked) if named.as_deref() != Some(asked.as_str()) => Err(bad(format!(
                    "--controller-tls-cert {} names {}, but --tls-peer-name asks for {asked}",
                    id.cert.display(),
                    named.map_or_else(|| "no common name".into(), |n| format!("CN={n}"))
                ))),
                _ => Ok(()),
            }
        }
        _ => Ok(()),
    }
}

/// The controller's TLS settings: its own certificate (when given) asking for the plant's
/// name, else the plant's certificate as before.
pub fn controller_tls(plant: &hil_net::Tls, id: Option<&ControllerIdentity>) -> hil_net::Tls {
    match id {
        Some(id) => hil_net::Tls {
            cert: id.cert.clone(),
            key: id.key.clone(),
            ca: plant.ca.clone(),
            peer_name: hil_net::session::common_name(&plant.cert).ok().flatten(),
        },
        None => hil_net::Tls {
            peer_name: None,
            ..plant.clone()
        },
    }
}

/// The report's warning for a TLS run that takes any certificate the CA signed.
pub fn unnamed_warning(transport: &plant_sim::node::TransportReport) -> Option<String> {
    let tls = transport.endpoints.iter().any(|e| e.contains("tls/"));
    (tls && transport.peer_name.is_none()).then(|| {
        "the plant took any certificate its CA signed for the controller: give --tls-peer-name \
         (and the built-in controller its own --controller-tls-cert) so a stranger's certificate \
         is refused"
            .to_owned()
    })
}
