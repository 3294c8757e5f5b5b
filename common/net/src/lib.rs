#![warn(missing_docs)]
//! The plant–controller link across hosts: wire ABI v1 payloads (the same bytes as over
//! iceoryx2, [`hil_common::link::WireBytes`]) over a zenoh peer session (docs/network.md).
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

use std::time::Duration;

use hil_common::link::{Command, PlantSample, RunInfo, WireBytes, INFO_KEYS};
use zenoh::handlers::{FifoChannel, FifoChannelHandler};
use zenoh::pubsub::{Publisher, Subscriber};
use zenoh::sample::{Sample, SampleKind};
use zenoh::Wait;

pub use cli::{NetArgs, Transport};
pub use session::{NetOptions, Tls, UserPassword};

/// Failures of the link over zenoh, named by what was being done.
#[derive(Debug, thiserror::Error)]
pub enum NetError {
    /// The options do not describe a session.
    #[error("network options: {0}")]
    Options(String),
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

/// Tracks a peer's liveliness token from a liveliness subscriber.
struct Liveness {
    subscriber: Subscriber<FifoChannelHandler<Sample>>,
    state: Presence,
}

impl Liveness {
    fn watch(session: &zenoh::Session, key: &str) -> Result<Self, NetError> {
        let subscriber = session
            .liveliness()
            .declare_subscriber(key)
            .history(true)
            .with(FifoChannel::new(64))
            .wait()
            .map_err(NetError::zenoh("watch liveliness"))?;
        Ok(Self {
            subscriber,
            state: Presence::Absent,
        })
    }

    /// The latest state, after every change queued so far.
    fn poll(&mut self) -> Presence {
        while let Ok(Some(sample)) = self.subscriber.try_recv() {
            self.state = match sample.kind() {
                SampleKind::Put => Presence::Alive(abi_of(sample.key_expr().as_str())),
                SampleKind::Delete => Presence::Gone,
            };
        }
        self.state
    }
}

/// The ABI version a controller token's key ends with (`.../abi-1`).
fn abi_of(key: &str) -> Option<u32> {
    key.rsplit('/').next()?.strip_prefix("abi-")?.parse().ok()
}

/// A subscriber whose samples wait in a bounded queue (a slow reader drops the oldest).
fn queue(
    session: &zenoh::Session,
    key: &str,
) -> Result<Subscriber<FifoChannelHandler<Sample>>, NetError> {
    session
        .declare_subscriber(key)
        .with(FifoChannel::new(16))
        .wait()
        .map_err(NetError::zenoh("declare subscriber"))
}

fn publisher(session: &zenoh::Session, key: &str) -> Result<Publisher<'static>, NetError> {
    session
        .declare_publisher(key.to_owned())
        .express(true)
        .wait()
        .map_err(NetError::zenoh("declare publisher"))
}

/// The payload of the next queued sample, if it is a valid `T` (others are skipped, counted).
fn next<T: WireBytes>(
    subscriber: &Subscriber<FifoChannelHandler<Sample>>,
    malformed: &mut Malformed,
) -> Result<Option<T>, NetError> {
    while let Some(sample) = subscriber.try_recv().map_err(NetError::zenoh("receive"))? {
        let bytes = sample.payload().to_bytes();
        match T::from_wire(&bytes) {
            Some(value) => return Ok(Some(value)),
            None => {
                malformed.count += 1;
                malformed.last_len = bytes.len();
            }
        }
    }
    Ok(None)
}

/// Payloads of the wrong size skipped on a key: how many, and the last one's size.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Malformed {
    /// Payloads skipped.
    pub count: u64,
    /// The last one's size, bytes.
    pub last_len: usize,
}

/// The plant's end: publishes samples, takes commands, answers run-information queries, and
/// watches the controller's token.
pub struct PlantNet {
    // Declared before the session: they undeclare before it closes.
    publisher: Publisher<'static>,
    commands: Subscriber<FifoChannelHandler<Sample>>,
    controller: Liveness,
    _info: zenoh::query::Queryable<()>,
    _token: zenoh::liveliness::LivelinessToken,
    session: zenoh::Session,
    /// Payloads of the wrong size on the command key, skipped.
    pub malformed: Malformed,
}

impl PlantNet {
    /// Opens the session and declares the plant's side of run `run_id`.
    pub fn open(options: &NetOptions, run_id: &str, info: &RunInfo) -> Result<Self, NetError> {
        let session = options.open()?;
        let keys = Keys::new(run_id);
        let text = info_json(info);
        let info_key = keys.info.clone();
        let queryable = session
            .declare_queryable(&keys.info)
            .callback(move |query| {
                let _ = query.reply(info_key.clone(), text.clone()).wait();
            })
            .wait()
            .map_err(NetError::zenoh("declare the run information"))?;
        let commands = queue(&session, &keys.command)?;
        let controller = Liveness::watch(&session, &format!("{}/**", keys.controller_alive))?;
        let token = session
            .liveliness()
            .declare_token(&keys.plant_alive)
            .wait()
            .map_err(NetError::zenoh("declare the plant's token"))?;
        Ok(Self {
            publisher: publisher(&session, &keys.sample)?,
            commands,
            controller,
            _info: queryable,
            _token: token,
            session,
            malformed: Malformed::default(),
        })
    }

    /// The controller's liveness.
    pub fn controller(&mut self) -> Presence {
        self.controller.poll()
    }

    /// Whether a subscriber to the samples is known (a sample sent now reaches it).
    pub fn subscribed(&self) -> bool {
        self.publisher
            .matching_status()
            .wait()
            .is_ok_and(|m| m.matching())
    }

    /// Publishes a sample.
    pub fn send(&self, sample: &PlantSample) -> Result<(), NetError> {
        self.publisher
            .put(sample.as_wire())
            .wait()
            .map_err(NetError::zenoh("publish sample"))
    }

    /// The next command, if one is queued.
    pub fn receive(&mut self) -> Result<Option<Command>, NetError> {
        next(&self.commands, &mut self.malformed)
    }

    /// This session's zenoh id.
    pub fn id(&self) -> String {
        self.session.zid().to_string()
    }
}

/// The controller's end: takes samples, publishes commands, reads the run information, and
/// watches the plant's token.
pub struct ControllerNet {
    publisher: Publisher<'static>,
    samples: Subscriber<FifoChannelHandler<Sample>>,
    plant: Liveness,
    _token: zenoh::liveliness::LivelinessToken,
    session: zenoh::Session,
    keys: Keys,
    /// Payloads of the wrong size on the sample key, skipped.
    pub malformed: Malformed,
}

impl ControllerNet {
    /// Opens the session and declares the controller's side of run `run_id`, speaking ABI `abi`.
    pub fn open(options: &NetOptions, run_id: &str, abi: u32) -> Result<Self, NetError> {
        let session = options.open()?;
        let keys = Keys::new(run_id);
        let samples = queue(&session, &keys.sample)?;
        let plant = Liveness::watch(&session, &keys.plant_alive)?;
        let token = session
            .liveliness()
            .declare_token(format!("{}/abi-{abi}", keys.controller_alive))
            .wait()
            .map_err(NetError::zenoh("declare the controller's token"))?;
        Ok(Self {
            publisher: publisher(&session, &keys.command)?,
            samples,
            plant,
            _token: token,
            session,
            keys,
            malformed: Malformed::default(),
        })
    }

    /// The plant's run information, if it answers within `timeout`.
    pub fn run_info(&self, timeout: Duration) -> Result<Option<RunInfo>, NetError> {
        let replies = self
            .session
            .get(&self.keys.info)
            .timeout(timeout)
            .wait()
            .map_err(NetError::zenoh("query the run information"))?;
        while let Ok(reply) = replies.recv() {
            if let Ok(sample) = reply.result() {
                let text = sample.payload().to_bytes();
                return Ok(info_from_json(&text));
            }
        }
        Ok(None)
    }

    /// The plant's liveness.
    pub fn plant(&mut self) -> Presence {
        self.plant.poll()
    }

    /// The next sample, if one is queued.
    pub fn receive(&mut self) -> Result<Option<PlantSample>, NetError> {
        next(&self.samples, &mut self.malformed)
    }

    /// The next sample, waiting up to `timeout` (event wake-up: a blocking receive).
    pub fn receive_timeout(&mut self, timeout: Duration) -> Result<Option<PlantSample>, NetError> {
        if let Some(s) = self.receive()? {
            return Ok(Some(s));
        }
        match self
            .samples
            .recv_timeout(timeout)
            .map_err(NetError::zenoh("wait for a sample"))?
        {
            Some(sample) => {
                let bytes = sample.payload().to_bytes();
                match PlantSample::from_wire(&bytes) {
                    Some(s) => Ok(Some(s)),
                    None => {
                        self.malformed.count += 1;
                        self.malformed.last_len = bytes.len();
                        Ok(None)
                    }
                }
            }
            None => Ok(None),
        }
    }

    /// Publishes a command.
    pub fn send(&self, command: &Command) -> Result<(), NetError> {
        self.publisher
            .put(command.as_wire())
            .wait()
            .map_err(NetError::zenoh("publish command"))
    }
}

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

#[cfg(test)]
mod tests {
    use super::*;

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
