#![warn(missing_docs)]
//! The plant–controller link across hosts: wire ABI v1 payloads (the same bytes as over
//! iceoryx2, [`hil_wire::link::WireBytes`]) over a zenoh peer session (docs/network.md).
//!
//! | key expression | what |
//! |---|---|
//! | `fnn-hil/RUN/sample` | the plant's samples (328 bytes each) |
//! | `fnn-hil/RUN/command` | the controller's commands (56 bytes each) |
//! | `fnn-hil/RUN/info` | a queryable answering with the plant's run information (JSON) |
//! | `fnn-hil/RUN/alive/plant` | the plant's liveliness token |
//! | `fnn-hil/RUN/alive/controller/abi-V` | the controller's, declaring its wire ABI V |
//!
//! [`PlantNet`] and [`ControllerNet`] are the two ends; [`NetOptions`] opens the session.

pub mod cli;
pub mod session;

use hil_wire::link::{RunInfo, INFO_KEYS};

pub use cli::{NetArgs, Transport};
pub use session::{NetOptions, Tls, UserPassword};

/// Failures of the link over zenoh, named by what was being done.
#[derive(Debug, thiserror::Error)]
pub enum NetError {
    /// The options do not describe a session.
    #[error("network options: {0}")]
    Options(String),
    /// This build has no zenoh (built without the `zenoh` feature, as `make run` builds).
    #[error(
        "this build has no zenoh link: build with the default features \
         (cargo build --release --workspace, as make test does)"
    )]
    Unavailable,
    /// A zenoh call failed.
    #[error("zenoh: {what}: {detail}")]
    Zenoh {
        /// What was being done.
        what: &'static str,
        /// zenoh's error.
        detail: String,
    },
}

impl NetError {
    /// Wraps a zenoh error with what was being attempted.
    pub fn zenoh<E: std::fmt::Display>(what: &'static str) -> impl FnOnce(E) -> NetError {
        move |e| NetError::Zenoh {
            what,
            detail: e.to_string(),
        }
    }
}

/// A loopback endpoint on a port free right now (`tcp/127.0.0.1:PORT`), for a zenoh run on
/// one host.
pub fn loopback_endpoint() -> std::io::Result<String> {
    let port = std::net::TcpListener::bind("127.0.0.1:0")?
        .local_addr()?
        .port();
    Ok(format!("tcp/127.0.0.1:{port}"))
}

/// The key expressions of run `run_id`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Keys {
    /// The plant's samples.
    pub sample: String,
    /// The controller's commands.
    pub command: String,
    /// The run information queryable.
    pub info: String,
    /// The plant's liveliness token.
    pub plant_alive: String,
    /// The prefix of the controller's liveliness token (`/abi-V` follows).
    pub controller_alive: String,
}

impl Keys {
    /// The keys of run `run_id` (the iceoryx2 service names, as key expressions).
    pub fn new(run_id: &str) -> Self {
        let base = format!("fnn-hil/{run_id}");
        Self {
            sample: format!("{base}/sample"),
            command: format!("{base}/command"),
            info: format!("{base}/info"),
            plant_alive: format!("{base}/alive/plant"),
            controller_alive: format!("{base}/alive/controller"),
        }
    }
}

/// A peer's liveness, as its liveliness token shows it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Presence {
    /// No token seen yet.
    Absent,
    /// The token is declared (the controller's carries its wire ABI).
    Alive(Option<u32>),
    /// The token was undeclared: the peer ended, died or was cut off.
    Gone,
}

/// The ABI version a controller token's key ends with (`.../abi-1`).
#[cfg_attr(not(feature = "zenoh"), allow(dead_code))]
fn abi_of(key: &str) -> Option<u32> {
    key.rsplit('/').next()?.strip_prefix("abi-")?.parse().ok()
}

/// Payloads of the wrong size skipped on a key: how many, and the last one's size.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Malformed {
    /// Payloads skipped.
    pub count: u64,
    /// The last one's size, bytes.
    pub last_len: usize,
}

#[cfg(feature = "zenoh")]
mod peers;
#[cfg(not(feature = "zenoh"))]
#[path = "absent.rs"]
mod peers;
pub use peers::{ControllerNet, PlantNet};

/// The run information as the queryable's JSON object of [`INFO_KEYS`] to strings.
pub fn info_json(info: &RunInfo) -> String {
    let map: serde_json::Map<String, serde_json::Value> = INFO_KEYS
        .iter()
        .zip(info.values())
        .map(|(k, v)| (k.to_string(), serde_json::Value::String(v)))
        .collect();
    serde_json::Value::Object(map).to_string()
}

/// [`info_json`] read back; None for text that is not one.
pub fn info_from_json(text: &[u8]) -> Option<RunInfo> {
    let value: serde_json::Value = serde_json::from_slice(text).ok()?;
    let object = value.as_object()?;
    RunInfo::from_attributes(|k| object.get(k)?.as_str().map(str::to_owned))
}

#[cfg(all(test, feature = "zenoh"))]
mod tests {
    use super::*;
    use hil_wire::link::{Command, PlantSample};
    use std::time::Duration;

    #[test]
    fn run_information_and_token_keys_read_back() {
        let info = RunInfo {
            abi_version: 1,
            scenario: "pendulum".into(),
            states: vec!["theta_dot".into(), "theta".into()],
            inputs: vec!["u".into()],
            period_s: 1e-3,
            lockstep: false,
            notify: true,
            measured_state: None,
        };
        assert_eq!(info_from_json(info_json(&info).as_bytes()), Some(info));
        assert_eq!(abi_of("fnn-hil/r1/alive/controller/abi-1"), Some(1));
        assert_eq!(abi_of("fnn-hil/r1/alive/controller"), None);
        assert_eq!(Keys::new("r1").sample, "fnn-hil/r1/sample");
    }

    #[test]
    fn a_sample_and_its_command_cross_a_loopback_session() {
        let port = 17000 + (std::process::id() % 2000) as u16;
        let listen = NetOptions {
            listen: vec![format!("tcp/127.0.0.1:{port}")],
            ..NetOptions::default()
        };
        let connect = NetOptions {
            connect: vec![format!("tcp/127.0.0.1:{port}")],
            ..NetOptions::default()
        };
        let info = RunInfo {
            abi_version: 1,
            scenario: "s".into(),
            states: vec!["x".into()],
            inputs: vec!["u".into()],
            period_s: 1e-3,
            lockstep: true,
            notify: false,
            measured_state: None,
        };
        let mut plant = PlantNet::open(&listen, "t1", &info).unwrap();
        let mut controller = ControllerNet::open(&connect, "t1", 1).unwrap();
        let deadline = std::time::Instant::now() + Duration::from_secs(5);
        while plant.controller() != Presence::Alive(Some(1)) {
            assert!(std::time::Instant::now() < deadline, "no controller token");
            std::thread::sleep(Duration::from_millis(5));
        }
        assert_eq!(
            controller.run_info(Duration::from_secs(2)).unwrap(),
            Some(info)
        );
        let sample = PlantSample {
            seq: 42,
            ..PlantSample::default()
        };
        let got = loop {
            plant.send(&sample).unwrap();
            if let Some(s) = controller
                .receive_timeout(Duration::from_millis(50))
                .unwrap()
            {
                break s;
            }
            assert!(std::time::Instant::now() < deadline, "no sample");
        };
        assert_eq!(got.seq, 42);
        controller
            .send(&Command {
                seq: 42,
                ..Command::default()
            })
            .unwrap();
        let command = loop {
            if let Some(c) = plant.receive().unwrap() {
                break c;
            }
            assert!(std::time::Instant::now() < deadline, "no command");
            std::thread::sleep(Duration::from_millis(1));
        };
        assert_eq!(command.seq, 42);
        drop(controller);
        while plant.controller() != Presence::Gone {
            assert!(std::time::Instant::now() < deadline, "the token stayed");
            std::thread::sleep(Duration::from_millis(5));
        }
    }
}
