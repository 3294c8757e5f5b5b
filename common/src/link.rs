//! The plant–controller link: fixed-capacity `#[repr(C)]` payloads and per-run service names.

use iceoryx2::node::NodeView;
use iceoryx2::prelude::*;

/// Largest state and input counts a sample carries.
pub use hil_core::{MAX_INPUTS, MAX_STATES};

/// Sample flag: the plant ends the run after this sample; the controller should exit.
pub const FLAG_END: u32 = 1;

/// One period's measurement, published by the plant (which owns the clock).
#[repr(C)]
#[derive(Debug, Clone, Copy, ZeroCopySend)]
pub struct PlantSample {
    /// Sample index k; the command that answers it echoes it.
    pub seq: u64,
    /// Plant monotonic clock at publication, ns since the plant's start.
    pub sent_ns: u64,
    /// Simulation time of the sample, s.
    pub sim_time: f64,
    /// States n in `x`, `xdot`, `x_ref`, `xdot_ref` (the rest is padding).
    pub states: u32,
    /// Inputs m in `u_applied`.
    pub inputs: u32,
    /// Flags: [`FLAG_END`] on the run's last sample.
    pub flags: u32,
    /// Zero; keeps the arrays 8-byte aligned.
    pub reserved: u32,
    /// The measured state (NaN where a sensor leaves a state unmeasured).
    pub x: [f64; MAX_STATES],
    /// Its derivative ẋ (NaN where unmeasured).
    pub xdot: [f64; MAX_STATES],
    /// The input the plant applied over the last period (used for training, SPEC 4.1).
    pub u_applied: [f64; MAX_INPUTS],
    /// Reference state and derivative at `sim_time` (zeros for regulation).
    pub x_ref: [f64; MAX_STATES],
    /// ẋ_r at `sim_time`.
    pub xdot_ref: [f64; MAX_STATES],
}

impl Default for PlantSample {
    fn default() -> Self {
        Self {
            seq: 0,
            sent_ns: 0,
            sim_time: 0.0,
            states: 0,
            inputs: 0,
            flags: 0,
            reserved: 0,
            x: [0.0; MAX_STATES],
            xdot: [0.0; MAX_STATES],
            u_applied: [0.0; MAX_INPUTS],
            x_ref: [0.0; MAX_STATES],
            xdot_ref: [0.0; MAX_STATES],
        }
    }
}

/// Command status as the controller reports it.
pub const STATUS_OK: u32 = 0;
/// The controller rejected the sample (non-finite values) or its own command; `u` repeats the
/// last good command.
pub const STATUS_HELD: u32 = 1;

/// The controller ends the run after this command (a two-stage run whose swing-up ran out of
/// time); its report says why.
pub const STATUS_ABORT: u32 = 2;

/// The controller's answer to one sample.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, ZeroCopySend)]
pub struct Command {
    /// Sequence number of the sample this answers.
    pub seq: u64,
    /// Controller compute time for this sample, ns (its own clock: a duration, not a timestamp).
    pub compute_ns: u64,
    /// The command, `inputs` of them.
    pub u: [f64; MAX_INPUTS],
    /// Inputs m in `u`.
    pub inputs: u32,
    /// Status code: [`STATUS_OK`], [`STATUS_HELD`] or [`STATUS_ABORT`].
    pub status: u32,
}

/// A command's status, the typed view of [`Command::status`]: the wire keeps a plain integer,
/// so a foreign writer can send any value; one the bench does not know is `Unknown`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Status {
    /// See [`STATUS_OK`].
    Ok,
    /// See [`STATUS_HELD`].
    Held,
    /// See [`STATUS_ABORT`].
    Abort,
    /// A code the bench does not know.
    Unknown(u32),
}

impl Status {
    /// The integer on the wire.
    pub fn code(self) -> u32 {
        match self {
            Status::Ok => STATUS_OK,
            Status::Held => STATUS_HELD,
            Status::Abort => STATUS_ABORT,
            Status::Unknown(v) => v,
        }
    }
}

impl Command {
    /// The typed status.
    pub fn status(&self) -> Status {
        match self.status {
            STATUS_OK => Status::Ok,
            STATUS_HELD => Status::Held,
            STATUS_ABORT => Status::Abort,
            other => Status::Unknown(other),
        }
    }
}

impl PlantSample {
    /// The plant ends the run after this sample.
    pub fn is_end(&self) -> bool {
        self.flags & FLAG_END != 0
    }
}

/// Service names of one run: two runs with different ids never see each other.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Services {
    /// The run id.
    pub run_id: String,
    /// Publish-subscribe service of the plant's samples.
    pub sample: String,
    /// Publish-subscribe service of the controller's commands.
    pub command: String,
    /// Event service the plant notifies after each sample (controller's event wake-up mode).
    pub wake: String,
}

impl Services {
    /// The service names of run `run_id`.
    pub fn new(run_id: &str) -> Self {
        Self {
            run_id: run_id.to_owned(),
            sample: format!("fnn-hil/{run_id}/sample"),
            command: format!("fnn-hil/{run_id}/command"),
            wake: format!("fnn-hil/{run_id}/wake"),
        }
    }

    /// The plant process's iceoryx2 node name.
    pub fn plant_node(&self) -> String {
        format!("plant/{}", self.run_id)
    }

    /// The controller process's iceoryx2 node name.
    pub fn controller_node(&self) -> String {
        format!("controller/{}", self.run_id)
    }
}

/// A fresh run id: process id and wall-clock nanoseconds.
pub fn new_run_id() -> String {
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos());
    format!("{}-{:x}", std::process::id(), nanos & 0xffff_ffff_ffff)
}

/// Link failures, named by what was being done.
#[derive(Debug, thiserror::Error)]
pub enum LinkError {
    /// An iceoryx2 call failed.
    #[error("iceoryx2: {what}: {detail}")]
    Ipc {
        /// What was being done.
        what: &'static str,
        /// iceoryx2's error.
        detail: String,
    },
}

/// Wraps an iceoryx2 error with what was being attempted.
pub fn ipc<E: std::fmt::Debug>(what: &'static str) -> impl FnOnce(E) -> LinkError {
    move |e| LinkError::Ipc {
        what,
        detail: format!("{e:?}"),
    }
}

/// iceoryx2 logs errors only, unless `IOX2_LOG_LEVEL` says otherwise.
pub fn init_logging() {
    set_log_level_from_env_or(LogLevel::Error);
}

/// Creates a node named `name` with iceoryx2's signal handling disabled (see [`crate::signals`]).
pub fn node(name: &str) -> Result<Node<ipc::Service>, LinkError> {
    let name = NodeName::new(name).map_err(ipc("node name"))?;
    NodeBuilder::new()
        .name(&name)
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<ipc::Service>()
        .map_err(ipc("create node"))
}

/// Removes what dead nodes (e.g. a SIGKILLed run) left in shared memory; returns how many.
pub fn remove_stale_nodes() -> usize {
    let mut dead = Vec::new();
    let _ = Node::<ipc::Service>::list(Config::global_config(), |state| {
        if let NodeState::Dead(view) = state {
            dead.push(view);
        }
        CallbackProgression::Continue
    });
    dead.into_iter()
        .filter(|view| view.clone().try_remove_stale_resources().is_ok())
        .count()
}

/// Liveness of the node called `name`, by iceoryx2's dead-node detection.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Peer {
    /// The node is registered and its process runs.
    Alive,
    /// The node's process died (stale node).
    Dead,
    /// No such node.
    Absent,
}

/// Looks `name` up in the node list; a dead node's resources are removed on the way.
pub fn peer_state(name: &str) -> Peer {
    let named = |details: &Option<iceoryx2::node::NodeDetails>| {
        details.as_ref().is_some_and(|d| d.name().as_str() == name)
    };
    let mut found = Peer::Absent;
    let _ = Node::<ipc::Service>::list(Config::global_config(), |state| {
        match &state {
            NodeState::Alive(view) if named(view.details()) => found = Peer::Alive,
            NodeState::Dead(view) if named(view.details()) => {
                found = Peer::Dead;
                let _ = view.clone().try_remove_stale_resources();
            }
            _ => return CallbackProgression::Continue,
        }
        CallbackProgression::Stop
    });
    found
}

/// Pub-sub service settings both sides must agree on.
pub fn sample_service(
    node: &Node<ipc::Service>,
    services: &Services,
) -> Result<
    iceoryx2::service::port_factory::publish_subscribe::PortFactory<ipc::Service, PlantSample, ()>,
    LinkError,
> {
    let name = ServiceName::new(&services.sample).map_err(ipc("sample service name"))?;
    node.service_builder(&name)
        .publish_subscribe::<PlantSample>()
        .max_publishers(1)
        .max_subscribers(2)
        .history_size(0)
        .subscriber_max_buffer_size(4)
        .open_or_create()
        .map_err(ipc("open sample service"))
}

/// Opens (or creates) the command service with the QoS both sides must use.
pub fn command_service(
    node: &Node<ipc::Service>,
    services: &Services,
) -> Result<
    iceoryx2::service::port_factory::publish_subscribe::PortFactory<ipc::Service, Command, ()>,
    LinkError,
> {
    let name = ServiceName::new(&services.command).map_err(ipc("command service name"))?;
    node.service_builder(&name)
        .publish_subscribe::<Command>()
        .max_publishers(1)
        .max_subscribers(2)
        .history_size(0)
        .subscriber_max_buffer_size(4)
        .open_or_create()
        .map_err(ipc("open command service"))
}

/// Opens (or creates) the event service the plant notifies after each sample.
pub fn wake_service(
    node: &Node<ipc::Service>,
    services: &Services,
) -> Result<iceoryx2::service::port_factory::event::PortFactory<ipc::Service>, LinkError> {
    let name = ServiceName::new(&services.wake).map_err(ipc("wake service name"))?;
    node.service_builder(&name)
        .event()
        .open_or_create()
        .map_err(ipc("open wake service"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_status_integer_reads_back_as_itself() {
        for (code, status) in [
            (0, Status::Ok),
            (1, Status::Held),
            (2, Status::Abort),
            (7, Status::Unknown(7)),
        ] {
            let command = Command {
                status: code,
                ..Command::default()
            };
            assert_eq!(command.status(), status);
            assert_eq!(status.code(), code);
        }
        let end = PlantSample {
            flags: FLAG_END | 4,
            ..PlantSample::default()
        };
        assert!(end.is_end() && !PlantSample::default().is_end());
    }
}
