//! The network flags every process of the link takes (`plant-sim`, `controller`, `hil run`,
//! `hil sweep-delay`): `--transport`, the endpoints and the credentials.

use std::path::PathBuf;

use serde::{Deserialize, Serialize};

use crate::{NetError, NetOptions, Tls, UserPassword};

/// Which link carries the samples and commands.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum Transport {
    /// Shared memory on one host (the default).
    #[default]
    Iceoryx2,
    /// A zenoh peer session: across hosts, or loopback.
    Zenoh,
}

impl Transport {
    /// Its flag value.
    pub fn name(self) -> &'static str {
        match self {
            Transport::Iceoryx2 => "iceoryx2",
            Transport::Zenoh => "zenoh",
        }
    }
}

/// `--transport` and, for zenoh, the endpoints and credentials.
#[derive(Debug, Clone, Default, clap::Args)]
pub struct NetArgs {
    /// The link: iceoryx2 (shared memory, one host) or zenoh (the network).
    #[arg(long, value_enum, default_value_t = Transport::Iceoryx2)]
    pub transport: Transport,
    /// zenoh: listen on this endpoint (tcp/HOST:PORT, udp/..., tls/...); repeatable.
    #[arg(long)]
    pub listen: Vec<String>,
    /// zenoh: connect to this endpoint; repeatable.
    #[arg(long)]
    pub connect: Vec<String>,
    /// zenoh mutual TLS: this side's certificate (PEM), with --tls-key and --tls-ca.
    #[arg(long, requires_all = ["tls_key", "tls_ca"])]
    pub tls_cert: Option<PathBuf>,
    /// zenoh mutual TLS: this side's private key (PEM).
    #[arg(long, requires = "tls_cert")]
    pub tls_key: Option<PathBuf>,
    /// zenoh mutual TLS: the CA that signed both sides' certificates (PEM).
    #[arg(long, requires = "tls_cert")]
    pub tls_ca: Option<PathBuf>,
    /// zenoh mutual TLS: the common name (CN) the other side's certificate must carry; any
    /// other certificate, even one the CA signed, is refused at the handshake and counted.
    #[arg(long, requires = "tls_cert")]
    pub tls_peer_name: Option<String>,
    /// zenoh user/password authentication: this side's user, with --password.
    #[arg(long, requires = "password")]
    pub user: Option<String>,
    /// zenoh user/password authentication: this side's password.
    #[arg(long, requires = "user")]
    pub password: Option<String>,
    /// zenoh user/password authentication: the accepted `user:password` lines (listening side).
    #[arg(long, requires = "user")]
    pub user_dictionary: Option<PathBuf>,
    /// zenoh: accept an endpoint off this host without TLS or user/password (refused without
    /// it: any peer that reaches it could drive the plant).
    #[arg(long)]
    pub insecure: bool,
}

impl NetArgs {
    /// The zenoh options, None for iceoryx2; refused when network flags come without zenoh.
    pub fn options(&self) -> Result<Option<NetOptions>, NetError> {
        let options = NetOptions {
            listen: self.listen.clone(),
            connect: self.connect.clone(),
            tls: self.tls_cert.as_ref().map(|cert| Tls {
                cert: cert.clone(),
                key: self.tls_key.clone().unwrap_or_default(),
                ca: self.tls_ca.clone().unwrap_or_default(),
                peer_name: self.tls_peer_name.clone(),
            }),
            user_password: self.user.as_ref().map(|user| UserPassword {
                user: user.clone(),
                password: self.password.clone().unwrap_or_default(),
                dictionary: self.user_dictionary.clone(),
            }),
            insecure: self.insecure,
        };
        match self.transport {
            Transport::Zenoh if !cfg!(feature = "zenoh") => Err(NetError::Unavailable),
            Transport::Zenoh => options.check().map(|()| Some(options)),
            Transport::Iceoryx2 if options == NetOptions::default() => Ok(None),
            Transport::Iceoryx2 => Err(NetError::Options(
                "--listen, --connect, --tls-* and --user are zenoh's: add --transport zenoh".into(),
            )),
        }
    }
}
