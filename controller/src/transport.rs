//! The controller's end of the link: iceoryx2 shared memory on one host, or a zenoh session
//! across hosts ([`hil_net::ControllerNet`]). The same wire ABI v1 payloads cross either.

use std::time::{Duration, Instant};

use hil_common::link::{self, Command, Peer, PlantSample, RunInfo, Services};
use hil_common::signals;
use iceoryx2::port::{listener::Listener, publisher::Publisher, subscriber::Subscriber};
use iceoryx2::prelude::ipc;

use hil_common::link::LinkError;
use hil_net::NetError;
use serde::{Deserialize, Serialize};

/// How the controller waits for the next sample.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Wake {
    /// Busy-poll the subscriber.
    #[default]
    Spin,
    /// Block on the plant's wake event between samples.
    Event,
}

impl Wake {
    /// The names `--wake` takes.
    pub const NAMES: [&'static str; 2] = ["spin", "event"];

    /// The name `--wake` takes and reports print.
    pub fn name(self) -> &'static str {
        match self {
            Wake::Spin => "spin",
            Wake::Event => "event",
        }
    }
}

impl std::str::FromStr for Wake {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "spin" => Ok(Wake::Spin),
            "event" => Ok(Wake::Event),
            other => Err(format!("no wake-up mode `{other}` (spin or event)")),
        }
    }
}

/// Why the link did not open.
#[derive(Debug, thiserror::Error)]
pub enum TransportError {
    /// The iceoryx2 link failed.
    #[error(transparent)]
    Link(#[from] LinkError),
    /// The zenoh link failed.
    #[error(transparent)]
    Net(#[from] NetError),
}

/// Waiting for the plant: for which run, in which wake-up mode, how long.
#[derive(Debug, Clone, Copy)]
pub struct Waiting<'a> {
    /// The run id.
    pub run_id: &'a str,
    /// The wake-up mode (event mode opens a listener).
    pub wake: Wake,
    /// How long the plant may take to appear.
    pub startup_timeout: Duration,
}

/// What ended the wait for the plant before it came.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Waited {
    /// SIGINT or SIGTERM.
    Interrupted,
    /// The start-up timeout passed.
    NeverStarted,
}

/// How long an event wake-up blocks before the loop checks signals and the plant's liveness.
const EVENT_WAIT: Duration = Duration::from_millis(5);

/// The iceoryx2 ports of the controller.
pub struct IpcLink {
    // The ports before the node they were made from.
    subscriber: Subscriber<ipc::Service, PlantSample, ()>,
    publisher: Publisher<ipc::Service, Command, ()>,
    listener: Option<Listener<ipc::Service>>,
    _declared: link::InfoService,
    _announced: link::InfoService,
    _node: link::IpcNode,
    plant_node: String,
}

/// The controller's end of one run's link.
pub enum ControllerLink {
    /// Shared memory.
    Ipc(Box<IpcLink>),
    /// A zenoh session.
    Net(Box<hil_net::ControllerNet>),
}

impl ControllerLink {
    /// Opens the link and waits for the plant's run information; `Err(exit)` when the plant
    /// never came or a signal arrived first.
    pub fn open(
        net: Option<&hil_net::NetOptions>,
        waiting: &Waiting<'_>,
    ) -> Result<Result<(Self, RunInfo), Waited>, TransportError> {
        match net {
            None => open_ipc(waiting),
            Some(net) => open_net(net, waiting),
        }
    }

    /// The next sample: at once (spin), or after waiting up to a few milliseconds (event).
    pub fn next(&mut self, wake: Wake) -> Result<Option<PlantSample>, TransportError> {
        match self {
            Self::Ipc(l) => {
                if let Some(s) = l
                    .subscriber
                    .receive()
                    .map_err(link::ipc("receive sample"))?
                {
                    return Ok(Some(*s));
                }
                if let (Wake::Event, Some(listener)) = (wake, &l.listener) {
                    listener
                        .timed_wait(|_| {}, EVENT_WAIT)
                        .map_err(link::ipc("wait for wake event"))?;
                }
                Ok(None)
            }
            Self::Net(n) => match wake {
                Wake::Spin => n.receive().map_err(TransportError::from),
                Wake::Event => n.receive_timeout(EVENT_WAIT).map_err(TransportError::from),
            },
        }
    }

    /// Publishes a command.
    pub fn send(&mut self, command: Command) -> Result<(), TransportError> {
        match self {
            Self::Ipc(l) => l
                .publisher
                .send_copy(command)
                .map(drop)
                .map_err(|e| link::ipc("send command")(e).into()),
            Self::Net(n) => n.send(&command).map_err(TransportError::from),
        }
    }

    /// The plant's liveness.
    pub fn plant(&mut self) -> Peer {
        match self {
            Self::Ipc(l) => link::peer_state(&l.plant_node),
            Self::Net(n) => match n.plant() {
                hil_net::Presence::Alive(_) => Peer::Alive,
                hil_net::Presence::Gone => Peer::Dead,
                hil_net::Presence::Absent => Peer::Absent,
            },
        }
    }
}

/// Polls `read` for the plant's run information until it comes, a signal, or the timeout.
fn wait_for_info(
    waiting: &Waiting<'_>,
    mut read: impl FnMut() -> Result<Option<RunInfo>, TransportError>,
) -> Result<Result<RunInfo, Waited>, TransportError> {
    let started = Instant::now();
    loop {
        if signals::stop_requested() {
            return Ok(Err(Waited::Interrupted));
        }
        if let Some(info) = read()? {
            return Ok(Ok(info));
        }
        if started.elapsed() >= waiting.startup_timeout {
            return Ok(Err(Waited::NeverStarted));
        }
        std::thread::sleep(Duration::from_millis(1));
    }
}

type Opened = Result<Result<(ControllerLink, RunInfo), Waited>, TransportError>;

fn open_ipc(waiting: &Waiting<'_>) -> Opened {
    let services = Services::new(waiting.run_id);
    let node = link::node(&services.controller_node(), waiting.startup_timeout)?;
    let declared = link::declare_controller(&node, &services, link::ABI_VERSION)?;
    let info = match wait_for_info(waiting, || Ok(link::read_run_info(&node, &services)?))? {
        Ok(info) => info,
        Err(exit) => return Ok(Err(exit)),
    };
    let subscriber = link::sample_service(&node, &services)?
        .subscriber_builder()
        .create()
        .map_err(link::ipc("create sample subscriber"))?;
    let publisher = link::command_service(&node, &services)?
        .publisher_builder()
        .create()
        .map_err(link::ipc("create command publisher"))?;
    let announced = link::announce_publisher(&node, &services, publisher.id().value())?;
    let listener = match waiting.wake {
        Wake::Event => Some(
            link::wake_service(&node, &services)?
                .listener_builder()
                .create()
                .map_err(link::ipc("create wake listener"))?,
        ),
        Wake::Spin => None,
    };
    let link = IpcLink {
        subscriber,
        publisher,
        listener,
        _declared: declared,
        _announced: announced,
        _node: node,
        plant_node: services.plant_node(),
    };
    Ok(Ok((ControllerLink::Ipc(Box::new(link)), info)))
}

fn open_net(net: &hil_net::NetOptions, waiting: &Waiting<'_>) -> Opened {
    let link = hil_net::ControllerNet::open(net, waiting.run_id, link::ABI_VERSION)?;
    let query = Duration::from_millis(200);
    match wait_for_info(waiting, || Ok(link.run_info(query)?))? {
        Ok(info) => Ok(Ok((ControllerLink::Net(Box::new(link)), info))),
        Err(exit) => Ok(Err(exit)),
    }
}
