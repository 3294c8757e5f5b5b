//! A zenoh peer session from the bench's options: explicit endpoints, multicast scouting off (a
//! run never meets a stranger's), optional mutual TLS and user/password authentication.

use std::path::PathBuf;

use serde::{Deserialize, Serialize};
#[cfg(feature = "zenoh")]
use zenoh::Wait;

use crate::NetError;

/// Mutual TLS: this side's certificate and key, and the CA both sides' certificates are signed
/// by. Endpoints are then `tls/HOST:PORT`.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Tls {
    /// This side's certificate (PEM).
    pub cert: PathBuf,
    /// Its private key (PEM).
    pub key: PathBuf,
    /// The CA certificate that signed both sides' (PEM).
    pub ca: PathBuf,
    /// The common name (CN) the other side's certificate must carry: a peer with any other
    /// certificate, even one the CA signed, is refused at the handshake and counted. None:
    /// any certificate the CA signed.
    #[serde(default)]
    pub peer_name: Option<String>,
}

/// zenoh's user/password authentication: this side's credentials, and on the listening side
/// the file of accepted `user:password` lines.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct UserPassword {
    /// This side's user name.
    pub user: String,
    /// This side's password.
    pub password: String,
    /// The accepted credentials, one `user:password` a line (the listening side).
    #[serde(default)]
    pub dictionary: Option<PathBuf>,
}

/// How a process joins the link over zenoh.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct NetOptions {
    /// Endpoints to listen on, e.g. `tcp/0.0.0.0:7447`.
    #[serde(default)]
    pub listen: Vec<String>,
    /// Endpoints to connect to, e.g. `tcp/10.0.0.1:7447`.
    #[serde(default)]
    pub connect: Vec<String>,
    /// Mutual TLS.
    #[serde(default)]
    pub tls: Option<Tls>,
    /// User/password authentication.
    #[serde(default)]
    pub user_password: Option<UserPassword>,
    /// Accept an endpoint off this host that neither TLS nor user/password guards
    /// (`--insecure`): without it such a run is refused.
    #[serde(default)]
    pub insecure: bool,
}

/// Whether `endpoint` (`tcp/HOST:PORT`...) stays on this host: 127.0.0.0/8, `[::1]`, `localhost`.
pub fn is_loopback(endpoint: &str) -> bool {
    let address = endpoint.split_once('/').map_or("", |(_, rest)| rest);
    let host = address.rsplit_once(':').map_or(address, |(host, _)| host);
    match host.parse::<std::net::Ipv4Addr>() {
        Ok(ip) => ip.is_loopback(),
        Err(_) => host == "[::1]" || host == "localhost",
    }
}

impl NetOptions {
    /// Whether the peer must prove who it is on every endpoint: user/password (zenoh asks it on
    /// every link), or mutual TLS with every endpoint `tls/` ([`Self::check`] refuses a plain
    /// one beside TLS).
    pub fn authenticated(&self) -> bool {
        let all_tls = self.endpoint_list().all(|e| e.starts_with("tls/"));
        self.user_password.is_some() || (self.tls.is_some() && all_tls)
    }

    fn endpoint_list(&self) -> impl Iterator<Item = &String> {
        self.listen.iter().chain(&self.connect)
    }

    /// Refuses what would let a stranger in: a plain endpoint beside TLS, and an endpoint off
    /// this host that no credential guards (unless `insecure`).
    fn check_guarded(&self) -> Result<(), NetError> {
        if self.tls.is_some() && self.user_password.is_none() {
            if let Some(plain) = self.endpoint_list().find(|e| !e.starts_with("tls/")) {
                return Err(NetError::Options(format!(
                    "endpoint `{plain}` is plain beside TLS: a peer without a certificate \
                     could use it; make every endpoint tls/HOST:PORT (or add --user/--password)"
                )));
            }
        }
        let open = self.endpoint_list().find(|e| !is_loopback(e));
        match open {
            Some(e) if !self.authenticated() && !self.insecure => Err(NetError::Options(format!(
                "endpoint `{e}` leaves this host and no credential guards it: any peer that \
                 reaches it could drive the plant; add --tls-cert/--tls-key/--tls-ca or \
                 --user/--password, or --insecure to accept that"
            ))),
            _ => Ok(()),
        }
    }

    /// Every endpoint, listened on and connected to, for reports.
    pub fn endpoints(&self) -> Vec<String> {
        self.listen
            .iter()
            .map(|e| format!("listen {e}"))
            .chain(self.connect.iter().map(|e| format!("connect {e}")))
            .collect()
    }

    /// Checks the endpoints' form and that each file exists.
    pub fn check(&self) -> Result<(), NetError> {
        if self.listen.is_empty() && self.connect.is_empty() {
            return Err(NetError::Options(
                "zenoh needs --listen or --connect endpoints (e.g. tcp/127.0.0.1:7447)".into(),
            ));
        }
        for e in self.listen.iter().chain(&self.connect) {
            let proto = e.split('/').next().unwrap_or_default();
            if !matches!(proto, "tcp" | "udp" | "tls") || !e.contains(':') {
                return Err(NetError::Options(format!(
                    "endpoint `{e}`: expected tcp/HOST:PORT, udp/HOST:PORT or tls/HOST:PORT"
                )));
            }
            if proto == "tls" && self.tls.is_none() {
                return Err(NetError::Options(format!(
                    "endpoint `{e}` needs --tls-cert, --tls-key and --tls-ca"
                )));
            }
        }
        self.check_guarded()?;
        let files = self.tls.iter().flat_map(|t| [&t.cert, &t.key, &t.ca]);
        let dictionary = self.user_password.iter().flat_map(|u| u.dictionary.iter());
        for path in files.chain(dictionary) {
            if !path.is_file() {
                return Err(NetError::Options(format!(
                    "{} does not exist",
                    path.display()
                )));
            }
        }
        Ok(())
    }

    /// The zenoh configuration: peer mode, these endpoints, scouting off, the credentials.
    #[cfg(feature = "zenoh")]
    pub fn config(&self) -> Result<zenoh::Config, NetError> {
        self.check()?;
        let mut c = zenoh::Config::default();
        let json = |v: &dyn erased::Json| v.json();
        let mut set = |key: &str, value: String| {
            c.insert_json5(key, &value)
                .map_err(|e| NetError::Options(format!("zenoh config {key}: {e}")))
        };
        set("mode", json(&"peer"))?;
        set("listen/endpoints", json(&self.listen))?;
        set("connect/endpoints", json(&self.connect))?;
        set("scouting/multicast/enabled", "false".into())?;
        set("scouting/gossip/enabled", "false".into())?;
        // Keep trying a listener that is not up yet (the other host may start later).
        set("connect/timeout_ms", "-1".into())?;
        set("connect/exit_on_failure", "false".into())?;
        // A peer cut off is dropped after 1 s of silence (zenoh's default is 10 s).
        set("transport/link/tx/lease", "1000".into())?;
        set("transport/link/tx/keep_alive", "4".into())?;
        if let Some(t) = &self.tls {
            let path = |p: &PathBuf| json(&p.display().to_string());
            set("transport/link/tls/root_ca_certificate", path(&t.ca))?;
            set("transport/link/tls/listen_certificate", path(&t.cert))?;
            set("transport/link/tls/listen_private_key", path(&t.key))?;
            set("transport/link/tls/connect_certificate", path(&t.cert))?;
            set("transport/link/tls/connect_private_key", path(&t.key))?;
            set("transport/link/tls/enable_mtls", "true".into())?;
            set("transport/link/tls/verify_name_on_connect", "false".into())?;
        }
        if let Some(u) = &self.user_password {
            set("transport/auth/usrpwd/user", json(&u.user))?;
            set("transport/auth/usrpwd/password", json(&u.password))?;
            if let Some(d) = &u.dictionary {
                set(
                    "transport/auth/usrpwd/dictionary_file",
                    json(&d.display().to_string()),
                )?;
            }
        }
        Ok(c)
    }

    /// Opens the peer session, zenoh's own log on stderr (see [`init_logging`]); a TLS peer
    /// without [`Tls::peer_name`] is refused from now on.
    #[cfg(feature = "zenoh")]
    pub fn open(&self) -> Result<zenoh::Session, NetError> {
        init_logging();
        let config = self.config()?;
        let name = self.tls.as_ref().and_then(|t| t.peer_name.clone());
        zenoh_link_tls::peer_check::expect_peer_name(name);
        zenoh::open(config)
            .wait()
            .map_err(|e| NetError::zenoh("open the zenoh session")(e))
    }
}

/// TLS connections this process refused so far (a failed handshake, a peer of another name),
/// and the last one's reason.
pub fn refused() -> (u64, Option<String>) {
    #[cfg(feature = "zenoh")]
    return zenoh_link_tls::peer_check::refused();
    #[cfg(not(feature = "zenoh"))]
    (0, None)
}

/// The common name (CN) of the PEM certificate in `path`, if it has one.
pub fn common_name(path: &std::path::Path) -> Result<Option<String>, NetError> {
    let bad = |why: String| NetError::Options(format!("certificate {}: {why}", path.display()));
    let pem = std::fs::read(path).map_err(|e| bad(e.to_string()))?;
    #[cfg(feature = "zenoh")]
    {
        let (_, pem) = x509_parser::pem::parse_x509_pem(&pem).map_err(|e| bad(e.to_string()))?;
        let cert = pem.parse_x509().map_err(|e| bad(e.to_string()))?;
        let cn = cert.subject().iter_common_name().next();
        Ok(cn.and_then(|cn| cn.as_str().ok()).map(str::to_owned))
    }
    #[cfg(not(feature = "zenoh"))]
    {
        let _ = pem;
        Err(NetError::Unavailable)
    }
}

/// zenoh's log filter: warnings, without the two every peer session without gossip prints, and
/// each session the listening side accepts or refuses (a wrong password: "Invalid password").
pub const LOG_FILTER: &str = "warn,zenoh::net::runtime::orchestrator=error,\
                              zenoh::net::routing::hat=error,zenoh_link_tls::utils=error,\
                              zenoh_link_tls::peer_check=warn,\
                              zenoh_transport::unicast::establishment::accept=debug";

/// zenoh's own log on stderr ([`LOG_FILTER`]; `RUST_LOG` overrides it), once per process:
/// refused connections (a wrong certificate, a failed handshake) show there, and the run goes
/// on.
#[cfg(feature = "zenoh")]
pub fn init_logging() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        let filter = tracing_subscriber::EnvFilter::try_from_default_env()
            .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new(LOG_FILTER));
        let _ = tracing_subscriber::fmt()
            .with_env_filter(filter)
            .with_writer(std::io::stderr)
            .with_ansi(false)
            .try_init();
    });
}

#[cfg(feature = "zenoh")]
mod erased {
    /// A value as JSON text, for `insert_json5`.
    pub trait Json {
        fn json(&self) -> String;
    }
    impl<T: serde::Serialize> Json for T {
        fn json(&self) -> String {
            serde_json::to_string(self).expect("plain values serialize")
        }
    }
}

#[cfg(all(test, feature = "zenoh"))]
mod tests {
    use super::*;

    #[test]
    fn endpoints_and_files_are_checked_before_zenoh_sees_them() {
        let none = NetOptions::default();
        assert!(none
            .check()
            .unwrap_err()
            .to_string()
            .contains("--listen or --connect"));
        let bad = NetOptions {
            listen: vec!["http://x".into()],
            ..NetOptions::default()
        };
        assert!(bad
            .check()
            .unwrap_err()
            .to_string()
            .contains("tcp/HOST:PORT"));
        let tls_without = NetOptions {
            connect: vec!["tls/10.0.0.1:7447".into()],
            ..NetOptions::default()
        };
        assert!(tls_without
            .check()
            .unwrap_err()
            .to_string()
            .contains("--tls-cert"));
        let missing = NetOptions {
            connect: vec!["tls/10.0.0.1:7447".into()],
            tls: Some(Tls {
                cert: "/nonexistent/c.pem".into(),
                key: "/nonexistent/k.pem".into(),
                ca: "/nonexistent/ca.pem".into(),
                peer_name: None,
            }),
            ..NetOptions::default()
        };
        assert!(missing
            .check()
            .unwrap_err()
            .to_string()
            .contains("does not exist"));
        let good = NetOptions {
            listen: vec!["tcp/127.0.0.1:7447".into()],
            ..NetOptions::default()
        };
        assert!(good.config().is_ok());
        assert_eq!(good.endpoints(), vec!["listen tcp/127.0.0.1:7447"]);
    }

    #[test]
    fn a_plain_endpoint_beside_tls_and_an_unguarded_one_off_host_are_refused() {
        let dir = tempfile::tempdir().unwrap();
        let file = |name: &str| {
            let p = dir.path().join(name);
            std::fs::write(&p, "pem").unwrap();
            p
        };
        let tls = Tls {
            cert: file("c.pem"),
            key: file("k.pem"),
            ca: file("ca.pem"),
            peer_name: None,
        };
        let mixed = NetOptions {
            listen: vec!["tls/10.0.0.1:7447".into(), "tcp/10.0.0.1:7448".into()],
            tls: Some(tls.clone()),
            ..NetOptions::default()
        };
        let said = mixed.check().unwrap_err().to_string();
        assert!(
            said.contains("`tcp/10.0.0.1:7448` is plain beside TLS"),
            "{said}"
        );
        assert!(!mixed.authenticated());
        let all_tls = NetOptions {
            listen: vec!["tls/10.0.0.1:7447".into()],
            tls: Some(tls),
            ..NetOptions::default()
        };
        assert!(all_tls.check().is_ok() && all_tls.authenticated());
        let open = NetOptions {
            listen: vec!["tcp/10.0.0.1:7447".into()],
            ..NetOptions::default()
        };
        let said = open.check().unwrap_err().to_string();
        assert!(said.contains("--insecure"), "{said}");
        let accepted = NetOptions {
            insecure: true,
            ..open
        };
        assert!(accepted.check().is_ok() && !accepted.authenticated());
        assert!(is_loopback("tcp/127.0.0.1:7447") && is_loopback("udp/[::1]:7447"));
        assert!(!is_loopback("tcp/127.evil.example:7447"));
        assert!(!is_loopback("tcp/10.0.0.1:7447") && !is_loopback("tcp/localhost.evil:1"));
    }
}
