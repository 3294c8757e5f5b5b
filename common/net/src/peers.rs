//! The link's two ends over a zenoh peer session (the `zenoh` feature).

use std::time::Duration;

use hil_wire::link::{Command, PlantSample, RunInfo, WireBytes};
use zenoh::handlers::{FifoChannel, FifoChannelHandler};
use zenoh::pubsub::{Publisher, Subscriber};
use zenoh::sample::{Sample, SampleKind};
use zenoh::Wait;

use crate::{abi_of, info_from_json, info_json, Keys, Malformed, NetError, NetOptions, Presence};

/// How long closing a session may take. zenoh's own default is 10 s, spent in full over a
/// link that is down: the process (a remote controller after a cut link) would outlive its
/// run by that long, its report unwritten.
pub const CLOSE_TIMEOUT: Duration = Duration::from_millis(500);

/// Closes `session`, waiting at most [`CLOSE_TIMEOUT`]: the close goes on in a thread of its
/// own, which holds the last handle (zenoh's close timeout is not public), and ends with the
/// process if it is still waiting then.
fn close(session: &zenoh::Session) {
    let (done, closed) = std::sync::mpsc::channel();
    let session = session.clone();
    let closing = std::thread::Builder::new()
        .name("zenoh-close".into())
        .spawn(move || {
            let _ = session.close().wait();
            let _ = done.send(());
        });
    if closing.is_ok() {
        let _ = closed.recv_timeout(CLOSE_TIMEOUT);
    }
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

/// A publisher of one payload type. Payloads go out as fixed-size arrays: zenoh 1.10 wraps every
/// payload in an `Arc` (its `ZSlice`), one allocation per put, and a `&[u8]` would be copied
/// into a `Vec` first, a second (tests/tests/alloc.rs counts them).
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

/// The plant's end: publishes samples, takes commands, answers run-information queries, and
/// watches the controller's token.
pub struct PlantNet {
    publisher: Publisher<'static>,
    commands: Subscriber<FifoChannelHandler<Sample>>,
    controller: Liveness,
    _info: zenoh::query::Queryable<()>,
    _token: zenoh::liveliness::LivelinessToken,
    session: zenoh::Session,
    /// Payloads of the wrong size on the command key, skipped.
    pub malformed: Malformed,
}

impl Drop for PlantNet {
    fn drop(&mut self) {
        close(&self.session);
    }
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
        let mut bytes = [0u8; PlantSample::SIZE];
        bytes.copy_from_slice(sample.as_wire());
        self.publisher
            .put(bytes)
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

impl Drop for ControllerNet {
    fn drop(&mut self) {
        close(&self.session);
    }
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
        let mut bytes = [0u8; Command::SIZE];
        bytes.copy_from_slice(command.as_wire());
        self.publisher
            .put(bytes)
            .wait()
            .map_err(NetError::zenoh("publish command"))
    }
}
