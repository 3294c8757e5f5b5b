//! The plant's end of one run's link: iceoryx2 shared memory ([`IpcLink`]) or a zenoh session,
//! behind one [`PlantLink`]: wait for the controller, send a sample, take a command, and the
//! link's own counters (intrusions, malformed commands).

use std::time::{Duration, Instant};

use hil_common::link::{
    self, Command, LinkError, Peer, PlantSample, RunInfo, Services, ABI_VERSION,
};
use hil_common::signals;
use iceoryx2::port::{notifier::Notifier, publisher::Publisher, subscriber::Subscriber};
use iceoryx2::prelude::{ipc, Node, PortFactory};

use super::origin::{self, Intrusions};
use super::{PlantError, PlantExit, PlantOptions};

type SampleService =
    iceoryx2::service::port_factory::publish_subscribe::PortFactory<ipc::Service, PlantSample, ()>;
type CommandService =
    iceoryx2::service::port_factory::publish_subscribe::PortFactory<ipc::Service, Command, ()>;

/// The plant's end of one run's link: iceoryx2 shared memory, or a zenoh session.
pub(super) enum PlantLink {
    Ipc(Box<IpcLink>),
    Net(Box<hil_net::PlantNet>),
}

impl PlantLink {
    pub(super) fn open(options: &PlantOptions, info: &RunInfo) -> Result<Self, PlantError> {
        match &options.net {
            None => IpcLink::open(options, info).map(|l| Self::Ipc(Box::new(l))),
            Some(net) => Ok(Self::Net(Box::new(hil_net::PlantNet::open(
                net,
                &options.run_id,
                info,
            )?))),
        }
    }

    /// Waits for the controller (see [`IpcLink::wait_for_controller`]); over zenoh, for its
    /// liveliness token and its subscription to the samples.
    pub(super) fn wait_for_controller(
        &mut self,
        timeout: Duration,
    ) -> Option<(PlantExit, Option<String>)> {
        let net = match self {
            Self::Ipc(link) => return link.wait_for_controller(timeout),
            Self::Net(net) => net,
        };
        let since = Instant::now();
        loop {
            if signals::stop_requested() {
                return Some((PlantExit::Interrupted, None));
            }
            match net.controller() {
                hil_net::Presence::Alive(Some(v)) if v != ABI_VERSION => {
                    let said =
                        format!("the controller speaks wire ABI v{v}, this plant v{ABI_VERSION}");
                    return Some((PlantExit::AbiMismatch, Some(said)));
                }
                hil_net::Presence::Alive(_) if net.subscribed() => return None,
                _ => {}
            }
            if since.elapsed() >= timeout {
                return Some((PlantExit::ControllerNeverStarted, None));
            }
            std::thread::sleep(Duration::from_millis(1));
        }
    }

    pub(super) fn send(&mut self, payload: PlantSample) -> Result<(), PlantError> {
        match self {
            Self::Ipc(link) => link.send(payload).map_err(PlantError::from),
            Self::Net(net) => net.send(&payload).map_err(PlantError::from),
        }
    }

    pub(super) fn receive(&mut self) -> Result<Option<Command>, PlantError> {
        match self {
            Self::Ipc(link) => link.receive(),
            Self::Net(net) => net.receive().map_err(PlantError::from),
        }
    }

    /// iceoryx2: the commands refused for coming from another publisher than the controller's.
    pub(super) fn intrusions(&self) -> Intrusions {
        match self {
            Self::Ipc(link) => link.origin.intrusions(),
            Self::Net(_) => Intrusions::default(),
        }
    }

    /// zenoh: the wrong-size commands skipped so far (none over iceoryx2, whose types are
    /// checked at connection).
    pub(super) fn malformed_commands(&self) -> u64 {
        match self {
            Self::Ipc(_) => 0,
            Self::Net(net) => net.malformed.count,
        }
    }

    /// zenoh: a command of the wrong size, named against this plant's (iceoryx2 refuses such a
    /// connection itself, and a declared one is named at the handshake).
    pub(super) fn size_mismatch(&self) -> Option<String> {
        match self {
            Self::Net(net) if net.malformed.count > 0 => Some(format!(
                "the controller sends {}-byte commands, this plant expects {} ({})",
                net.malformed.last_len,
                std::mem::size_of::<Command>(),
                link::COMMAND_TYPE_NAME
            )),
            _ => None,
        }
    }

    /// The controller's liveness: iceoryx2's dead-node detection, or its zenoh token.
    pub(super) fn controller(&mut self) -> Peer {
        match self {
            Self::Ipc(link) => link::peer_state(&link.controller_node),
            Self::Net(net) => match net.controller() {
                hil_net::Presence::Alive(_) => Peer::Alive,
                hil_net::Presence::Gone => Peer::Dead,
                hil_net::Presence::Absent => Peer::Absent,
            },
        }
    }
}

/// How long the plant waits, once the controller's ports are up, for its announced publisher.
const ANNOUNCE_GRACE: Duration = Duration::from_millis(100);

/// The plant's end of one run's iceoryx2 link.
pub(super) struct IpcLink {
    _node: Node<ipc::Service>,
    _info: link::InfoService,
    services: Services,
    samples: SampleService,
    commands: CommandService,
    publisher: Publisher<ipc::Service, PlantSample, ()>,
    subscriber: Subscriber<ipc::Service, Command, ()>,
    notifier: Option<Notifier<ipc::Service>>,
    controller_node: String,
    origin: origin::Origin,
}

impl IpcLink {
    fn open(options: &PlantOptions, info: &RunInfo) -> Result<Self, PlantError> {
        let services = Services::new(&options.run_id);
        let node = link::node(&services.plant_node(), options.startup_timeout)?;
        let info = link::publish_run_info(&node, &services, info)?;
        if let Some(mismatch) = link::declared_mismatch(&node, &services) {
            return Err(PlantError::Handshake(mismatch));
        }
        let samples = link::sample_service(&node, &services)?;
        let commands = link::command_service(&node, &services)?;
        let publisher = samples
            .publisher_builder()
            .create()
            .map_err(link::ipc("create sample publisher"))?;
        let subscriber = commands
            .subscriber_builder()
            .create()
            .map_err(link::ipc("create command subscriber"))?;
        let notifier = match options.notify {
            true => Some(
                link::wake_service(&node, &services)?
                    .notifier_builder()
                    .create()
                    .map_err(link::ipc("create wake notifier"))?,
            ),
            false => None,
        };
        Ok(Self {
            _node: node,
            _info: info,
            controller_node: services.controller_node(),
            services,
            samples,
            commands,
            publisher,
            subscriber,
            notifier,
            origin: origin::Origin::default(),
        })
    }

    /// Pins the publisher the controller announces right after it creates it (given
    /// [`ANNOUNCE_GRACE`]; a controller that announces none has its first answer pinned).
    fn expect_announced(&mut self) -> Option<(PlantExit, Option<String>)> {
        let since = Instant::now();
        let announced = loop {
            match link::announced_publisher(&self._node, &self.services) {
                Err(e) => return Some((PlantExit::AbiMismatch, Some(e))),
                Ok(Some(id)) => break Some(id),
                Ok(None) if since.elapsed() >= ANNOUNCE_GRACE => break None,
                Ok(None) => std::thread::sleep(Duration::from_millis(1)),
            }
        };
        self.origin = origin::Origin::expecting(announced);
        None
    }

    /// The next command from the controller's own publisher; any other's is counted and
    /// dropped.
    fn receive(&mut self) -> Result<Option<Command>, PlantError> {
        loop {
            let Some(c) = self
                .subscriber
                .receive()
                .map_err(link::ipc("receive command"))?
            else {
                return Ok(None);
            };
            if self.origin.admits(c.origin().value()) {
                return Ok(Some(*c));
            }
        }
    }

    /// Waits for both of the controller's ports (no history is kept), a signal, the timeout, or
    /// a controller that declares another wire ABI (its version is returned).
    fn wait_for_controller(&mut self, timeout: Duration) -> Option<(PlantExit, Option<String>)> {
        let since = Instant::now();
        loop {
            if signals::stop_requested() {
                return Some((PlantExit::Interrupted, None));
            }
            if let Some(mismatch) = link::declared_mismatch(&self._node, &self.services) {
                return Some((PlantExit::AbiMismatch, Some(mismatch)));
            }
            let subscribed = self.samples.dynamic_config().number_of_subscribers() >= 1;
            let publishing = self.commands.dynamic_config().number_of_publishers() >= 1;
            if subscribed && publishing {
                return self.expect_announced();
            }
            if since.elapsed() >= timeout {
                return Some((PlantExit::ControllerNeverStarted, None));
            }
            std::thread::sleep(Duration::from_millis(1));
        }
    }

    fn send(&self, payload: PlantSample) -> Result<(), LinkError> {
        let sample = self
            .publisher
            .loan_uninit()
            .map_err(link::ipc("loan sample"))?;
        sample
            .write_payload(payload)
            .send()
            .map_err(link::ipc("send sample"))?;
        if let Some(notifier) = &self.notifier {
            notifier.notify().map_err(link::ipc("notify controller"))?;
        }
        Ok(())
    }
}
