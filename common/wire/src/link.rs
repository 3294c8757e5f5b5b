//! The plant–controller link, wire ABI v1 (docs/wire.md): fixed-capacity `#[repr(C)]` payloads
//! with explicit, versioned iceoryx2 type names, and per-run service names.

use iceoryx2::node::NodeView;
use iceoryx2::prelude::*;
use iceoryx2::service::attribute::{AttributeKey, AttributeSpecifier, AttributeValue};

/// Largest state and input counts a sample carries.
pub use crate::{MAX_INPUTS, MAX_STATES};

/// The wire ABI's version. The payloads' iceoryx2 type names carry it ([`SAMPLE_TYPE_NAME`],
/// [`COMMAND_TYPE_NAME`]), and the plant states it in its run information (docs/wire.md).
pub const ABI_VERSION: u32 = 1;

/// iceoryx2 type name of [`PlantSample`]: what a foreign client's payload type must be called.
pub const SAMPLE_TYPE_NAME: &str = "fnn_hil::PlantSample.v1";

/// iceoryx2 type name of [`Command`].
pub const COMMAND_TYPE_NAME: &str = "fnn_hil::Command.v1";

/// Sample flag: the plant ends the run after this sample; the controller should exit.
pub const FLAG_END: u32 = 1;

/// Sample flag: a warm-up sample before t = 0, outside the experiment (docs/wire.md). Answer it
/// like any other; its command is never applied, and a controller that learns should not learn
/// from it.
pub const FLAG_WARMUP: u32 = 2;

/// The `seq` bit of a warm-up sample: warm-up sample `w` has `seq = WARMUP_SEQ | w`, so its
/// answers never match an experiment sample's.
pub const WARMUP_SEQ: u64 = 1 << 63;

/// One period's measurement, published by the plant (which owns the clock). 328 bytes.
#[repr(C)]
#[derive(Debug, Clone, Copy, ZeroCopySend)]
#[type_name("fnn_hil::PlantSample.v1")]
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

/// The controller's answer to one sample. 56 bytes.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, ZeroCopySend)]
#[type_name("fnn_hil::Command.v1")]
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

    /// A warm-up sample, before t = 0 ([`FLAG_WARMUP`]).
    pub fn is_warmup(&self) -> bool {
        self.flags & FLAG_WARMUP != 0
    }
}

/// Wire ABI v1 as bytes: the `#[repr(C)]` layout, native (little-endian) byte order, what
/// crosses shared memory and, over zenoh, the network (docs/wire.md).
pub trait WireBytes: Copy + Default {
    /// Bytes on the wire.
    const SIZE: usize;

    /// The payload's bytes.
    fn as_wire(&self) -> &[u8] {
        // SAFETY: Self is a #[repr(C)] struct of u64, u32 and f64 fields without padding (the
        // size tests below pin it), so all SIZE bytes are initialized.
        unsafe { std::slice::from_raw_parts((self as *const Self).cast::<u8>(), Self::SIZE) }
    }

    /// The payload these bytes carry; None unless exactly [`WireBytes::SIZE`] long.
    fn from_wire(bytes: &[u8]) -> Option<Self> {
        if bytes.len() != Self::SIZE {
            return None;
        }
        let mut value = Self::default();
        // SAFETY: as above; every bit pattern is a valid u64, u32 or f64.
        unsafe {
            std::ptr::copy_nonoverlapping(
                bytes.as_ptr(),
                (&mut value as *mut Self).cast::<u8>(),
                Self::SIZE,
            )
        };
        Some(value)
    }
}

impl WireBytes for PlantSample {
    const SIZE: usize = std::mem::size_of::<PlantSample>();
}

impl WireBytes for Command {
    const SIZE: usize = std::mem::size_of::<Command>();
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
    /// Event service whose attributes carry the plant's [`RunInfo`].
    pub info: String,
    /// Event service whose attributes carry the controller's ABI declaration.
    pub controller_info: String,
    /// Event service whose `publisher_id` attribute names the controller's command publisher.
    pub controller_publisher: String,
}

impl Services {
    /// The service names of run `run_id`.
    pub fn new(run_id: &str) -> Self {
        Self {
            run_id: run_id.to_owned(),
            sample: format!("fnn-hil/{run_id}/sample"),
            command: format!("fnn-hil/{run_id}/command"),
            wake: format!("fnn-hil/{run_id}/wake"),
            info: format!("fnn-hil/{run_id}/info"),
            controller_info: format!("fnn-hil/{run_id}/controller-info"),
            controller_publisher: format!("fnn-hil/{run_id}/controller-publisher"),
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

/// Creates a node named `name` in the bench's namespace ([`crate::ipc_root`]), with
/// iceoryx2's signal handling disabled (see [`crate::signals`]). iceoryx2's shared state must
/// open within `startup`: a damaged management segment is otherwise reopened forever.
pub fn node(name: &str, startup: std::time::Duration) -> Result<Node<ipc::Service>, LinkError> {
    let root = crate::ipc_root::root().map_err(|detail| LinkError::Ipc {
        what: "set up the bench's iceoryx2 namespace",
        detail,
    })?;
    let name = NodeName::new(name).map_err(ipc("node name"))?;
    opens_within(&root.config, startup)?;
    let node = builder(&root.config)
        .name(&name)
        .create::<ipc::Service>()
        .map_err(ipc("create node"))?;
    crate::ipc_root::seal(root);
    Ok(node)
}

fn builder(config: &Config) -> NodeBuilder {
    NodeBuilder::new()
        .config(config)
        .signal_handling_mode(SignalHandlingMode::Disabled)
}

/// A throwaway node, in a thread of its own: iceoryx2's shared state opens within `limit`.
fn opens_within(config: &Config, limit: std::time::Duration) -> Result<(), LinkError> {
    let (done, opened) = std::sync::mpsc::channel();
    let prefix = config.global.prefix.to_string();
    let config = config.clone();
    std::thread::Builder::new()
        .name("iceoryx2-open".into())
        .spawn(move || {
            let node = builder(&config).create::<ipc::Service>();
            let _ = done.send(node.map(drop).map_err(|e| format!("{e:?}")));
        })
        .map_err(ipc("start the opening thread"))?;
    match opened.recv_timeout(limit) {
        Ok(Ok(())) => Ok(()),
        Ok(Err(detail)) => Err(LinkError::Ipc {
            what: "create node",
            detail,
        }),
        Err(_) => Err(LinkError::Ipc {
            what: "open iceoryx2's shared state",
            detail: format!(
                "not opened within the startup timeout ({} s): its management segment under \
                 /dev/shm (prefix {}) is damaged or held; remove the files with that \
                 prefix or set {} to another configuration",
                limit.as_secs_f64(),
                prefix,
                crate::ipc_root::CONFIG_ENV
            ),
        }),
    }
}

/// The configuration nodes are listed with: the bench's namespace, or iceoryx2's default if
/// it cannot be set up (the listing then finds none of the bench's nodes).
fn list_config() -> &'static Config {
    crate::ipc_root::root().map_or_else(|_| Config::global_config(), |r| &r.config)
}

/// Removes what dead nodes (e.g. a SIGKILLed run) left in shared memory; returns how many.
pub fn remove_stale_nodes() -> usize {
    let mut dead = Vec::new();
    let _ = Node::<ipc::Service>::list(list_config(), |state| {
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
    let _ = Node::<ipc::Service>::list(list_config(), |state| {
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

/// What the plant tells any controller about its run before the first sample: the attributes
/// of the `fnn-hil/RUN/info` event service, which the plant alone creates (docs/wire.md).
#[derive(Debug, Clone, PartialEq)]
pub struct RunInfo {
    /// The plant's wire ABI ([`ABI_VERSION`]).
    pub abi_version: u32,
    /// The scenario's name.
    pub scenario: String,
    /// State names, in the order of `x`.
    pub states: Vec<String>,
    /// Input names, in the order of `u`.
    pub inputs: Vec<String>,
    /// Sample period h, s.
    pub period_s: f64,
    /// Lock-step (the plant waits for each command) or real time.
    pub lockstep: bool,
    /// The plant notifies the wake event after each sample.
    pub notify: bool,
    /// The one state a sensor measures (the others arrive as NaN), if the scenario has one.
    pub measured_state: Option<usize>,
}

/// An empty value on the wire (iceoryx2 refuses empty attribute values).
const NONE: &str = "-";

/// The keys of a [`RunInfo`], in the order of [`RunInfo::values`].
pub const INFO_KEYS: [&str; 8] = [
    "abi_version",
    "scenario",
    "states",
    "inputs",
    "period_s",
    "mode",
    "notify",
    "measured_state",
];

impl RunInfo {
    /// The attribute values, in the order of [`INFO_KEYS`] ("-" for an empty one).
    pub fn values(&self) -> [String; 8] {
        [
            self.abi_version.to_string(),
            self.scenario.clone(),
            self.states.join(","),
            self.inputs.join(","),
            format!("{:e}", self.period_s),
            (if self.lockstep {
                "lockstep"
            } else {
                "real-time"
            })
            .to_owned(),
            self.notify.to_string(),
            self.measured_state.map_or(String::new(), |i| i.to_string()),
        ]
        .map(|v| if v.is_empty() { NONE.to_owned() } else { v })
    }

    /// Reads the attributes back; `None` for a key that is missing or malformed.
    pub fn from_attributes(get: impl Fn(&str) -> Option<String>) -> Option<Self> {
        let get = |key: &str| get(key).filter(|v| v != NONE);
        let list = |v: String| -> Vec<String> {
            v.split(',')
                .filter(|s| !s.is_empty())
                .map(String::from)
                .collect()
        };
        Some(Self {
            abi_version: get("abi_version")?.parse().ok()?,
            scenario: get("scenario").unwrap_or_default(),
            states: list(get("states").unwrap_or_default()),
            inputs: list(get("inputs").unwrap_or_default()),
            period_s: get("period_s")?.parse().ok()?,
            lockstep: get("mode")? == "lockstep",
            notify: get("notify")? == "true",
            measured_state: get("measured_state").and_then(|v| v.parse().ok()),
        })
    }
}

/// An iceoryx2 node of the link (either process's).
pub type IpcNode = Node<ipc::Service>;

/// The event service that carries a [`RunInfo`] or a controller's declaration.
pub type InfoService = iceoryx2::service::port_factory::event::PortFactory<ipc::Service>;

/// Creates `fnn-hil/RUN/info` with the run's information (the plant, once, before its data
/// services). Values longer than iceoryx2's 256 bytes are cut.
pub fn publish_run_info(
    node: &Node<ipc::Service>,
    services: &Services,
    info: &RunInfo,
) -> Result<InfoService, LinkError> {
    let mut attributes = AttributeSpecifier::new();
    for (key, value) in INFO_KEYS.iter().zip(info.values()) {
        let key = AttributeKey::try_from(*key).map_err(ipc("run info key"))?;
        let value =
            AttributeValue::try_from(truncated(&value, 255)).map_err(ipc("run info value"))?;
        attributes = attributes.define(&key, &value).map_err(ipc("run info"))?;
    }
    let name = ServiceName::new(&services.info).map_err(ipc("info service name"))?;
    node.service_builder(&name)
        .event()
        .create_with_attributes(&attributes)
        .map_err(ipc("create run info service"))
}

/// The plant's [`RunInfo`], once its info service exists (`Ok(None)` before).
pub fn read_run_info(
    node: &Node<ipc::Service>,
    services: &Services,
) -> Result<Option<RunInfo>, LinkError> {
    let Some(factory) = open_info(node, &services.info)? else {
        return Ok(None);
    };
    let attributes = factory.attributes();
    let get = |key: &str| {
        let key = AttributeKey::try_from(key).ok()?;
        attributes.key_value(&key, 0).map(|v| v.to_string())
    };
    RunInfo::from_attributes(get)
        .map(Some)
        .ok_or_else(|| LinkError::Ipc {
            what: "read run info",
            detail: "the info service lacks abi_version, period_s, mode or notify".into(),
        })
}

/// The keys a controller may declare in `fnn-hil/RUN/controller-info` (docs/wire.md): its ABI
/// version, and its payloads' iceoryx2 type names and sizes.
pub const DECLARATION_KEYS: [&str; 5] = [
    "abi_version",
    "sample_type_name",
    "sample_size",
    "command_type_name",
    "command_size",
];

/// This side's values of [`DECLARATION_KEYS`] for ABI version `abi_version`.
fn declaration(abi_version: u32) -> [String; 5] {
    [
        abi_version.to_string(),
        SAMPLE_TYPE_NAME.into(),
        std::mem::size_of::<PlantSample>().to_string(),
        COMMAND_TYPE_NAME.into(),
        std::mem::size_of::<Command>().to_string(),
    ]
}

/// Creates `fnn-hil/RUN/controller-info`, declaring the controller's wire ABI, payload type
/// names and sizes to the plant.
pub fn declare_controller(
    node: &Node<ipc::Service>,
    services: &Services,
    abi_version: u32,
) -> Result<InfoService, LinkError> {
    let mut attributes = AttributeSpecifier::new();
    for (key, value) in DECLARATION_KEYS.iter().zip(declaration(abi_version)) {
        let key = AttributeKey::try_from(*key).map_err(ipc("declaration key"))?;
        let value = AttributeValue::try_from(value.as_str()).map_err(ipc("declaration value"))?;
        attributes = attributes
            .define(&key, &value)
            .map_err(ipc("declaration"))?;
    }
    let name = ServiceName::new(&services.controller_info).map_err(ipc("declaration name"))?;
    node.service_builder(&name)
        .event()
        .create_with_attributes(&attributes)
        .map_err(ipc("create controller declaration"))
}

/// Announces the controller's command publisher to the plant: `fnn-hil/RUN/controller-publisher`
/// with attribute `publisher_id`, the publisher's iceoryx2 id in hex. The plant applies commands
/// from that publisher alone and counts any other's as an intrusion (docs/wire.md).
pub fn announce_publisher(
    node: &Node<ipc::Service>,
    services: &Services,
    publisher_id: u128,
) -> Result<InfoService, LinkError> {
    let key = AttributeKey::try_from(PUBLISHER_ID_KEY).map_err(ipc("publisher id key"))?;
    let value = AttributeValue::try_from(format!("{publisher_id:x}").as_str())
        .map_err(ipc("publisher id value"))?;
    let attributes = AttributeSpecifier::new()
        .define(&key, &value)
        .map_err(ipc("publisher id"))?;
    let name = ServiceName::new(&services.controller_publisher).map_err(ipc("publisher name"))?;
    node.service_builder(&name)
        .event()
        .create_with_attributes(&attributes)
        .map_err(ipc("announce the command publisher"))
}

/// The attribute of [`announce_publisher`].
pub const PUBLISHER_ID_KEY: &str = "publisher_id";

/// The command publisher the controller announced, if it has (Err when it announced something
/// that is not a hex id).
pub fn announced_publisher(
    node: &Node<ipc::Service>,
    services: &Services,
) -> Result<Option<u128>, String> {
    let Ok(Some(factory)) = open_info(node, &services.controller_publisher) else {
        return Ok(None);
    };
    let key = AttributeKey::try_from(PUBLISHER_ID_KEY).map_err(|e| format!("{e:?}"))?;
    let Some(value) = factory
        .attributes()
        .key_value(&key, 0)
        .map(|v| v.to_string())
    else {
        return Err(format!(
            "{} has no {PUBLISHER_ID_KEY}",
            services.controller_publisher
        ));
    };
    u128::from_str_radix(&value, 16)
        .map(Some)
        .map_err(|_| format!("the controller announced publisher_id {value:?}, not a hex id"))
}

/// What a controller declared that differs from this side, each naming both values ("the
/// controller declares command_size 64, this plant 56"); None when it declared nothing that
/// differs (a foreign controller need declare nothing: then the type names alone hold it).
pub fn declared_mismatch(node: &Node<ipc::Service>, services: &Services) -> Option<String> {
    let factory = open_info(node, &services.controller_info).ok()??;
    let attributes = factory.attributes();
    let ours = declaration(ABI_VERSION);
    let differ: Vec<String> = DECLARATION_KEYS
        .iter()
        .zip(&ours)
        .filter_map(|(key, mine)| {
            let k = AttributeKey::try_from(*key).ok()?;
            let theirs = attributes.key_value(&k, 0)?.to_string();
            (theirs != *mine).then(|| match *key {
                "abi_version" => format!("speaks wire ABI v{theirs}, this plant v{mine}"),
                _ => format!("declares {key} {theirs}, this plant {mine}"),
            })
        })
        .collect();
    (!differ.is_empty()).then(|| format!("the controller {}", differ.join("; ")))
}

/// `s` cut to at most `max` bytes, at a character boundary.
fn truncated(s: &str, max: usize) -> &str {
    let mut end = s.len().min(max);
    while !s.is_char_boundary(end) {
        end -= 1;
    }
    &s[..end]
}

fn open_info(node: &Node<ipc::Service>, service: &str) -> Result<Option<InfoService>, LinkError> {
    let name = ServiceName::new(service).map_err(ipc("info service name"))?;
    match node.service_builder(&name).event().open() {
        Ok(factory) => Ok(Some(factory)),
        Err(iceoryx2::service::builder::event::EventOpenError::DoesNotExist) => Ok(None),
        Err(e) => Err(ipc("open info service")(e)),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn payloads_cross_as_their_documented_bytes() {
        assert_eq!((PlantSample::SIZE, Command::SIZE), (328, 56));
        let mut sample = PlantSample {
            seq: 7,
            sim_time: 0.25,
            states: 2,
            ..PlantSample::default()
        };
        sample.x[1] = -1.5;
        let bytes = sample.as_wire();
        assert_eq!(&bytes[..8], &7u64.to_le_bytes());
        assert_eq!(&bytes[16..24], &0.25f64.to_le_bytes());
        let back = PlantSample::from_wire(bytes).unwrap();
        assert_eq!((back.seq, back.x[1], back.states), (7, -1.5, 2));
        assert!(Command::from_wire(&bytes[..55]).is_none());
    }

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
