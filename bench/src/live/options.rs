//! What `hil run` is asked to do ([`RunOptions`]) and how a run can fail ([`RunError`], with
//! its documented exit code).

use super::*;

/// How to run.
#[derive(Debug, Clone)]
pub struct RunOptions {
    /// Wait for each command instead of pacing in real time.
    pub lockstep: bool,
    /// Run length, s (default: the scenario's).
    pub duration_s: Option<f64>,
    /// Sample period, s (default: the scenario's).
    pub period_s: Option<f64>,
    /// Delay injected on every command, s.
    pub inject_delay_s: f64,
    /// Start state (default: the scenario's).
    pub initial_state: Option<Vec<f64>>,
    /// The controller's wake-up mode.
    pub wake: Wake,
    /// The run folder.
    pub out: PathBuf,
    /// Empty a non-empty `out` first instead of refusing it.
    pub overwrite: bool,
    /// The CI gate's limits.
    pub limits: Limits,
    /// Skip plots (sweeps run many times).
    pub plots: bool,
    /// Print the children's messages.
    pub quiet: bool,
    /// Swap the plant live at this time to this scenario or FMU.
    pub swap: Option<(f64, String)>,
    /// Keep the `[sensor]`'s single measured state but drop its quantization and noise.
    pub ideal_sensor: bool,
    /// SCHED_FIFO priority for both processes (None: the default policy).
    pub rt_priority: Option<u8>,
    /// Pin the plant and the controller to these CPUs (`--cpus PLANT,CONTROLLER`); locks their
    /// memory too.
    pub cpus: Option<[usize; 2]>,
    /// Lock and prefault both processes' memory (`--lock-memory`).
    pub lock_memory: bool,
    /// Seconds of host baseline before a real-time run (0: none).
    pub host_baseline_s: f64,
    /// Run this shell command as the controller instead of the built-in one (wire ABI v1,
    /// docs/wire.md); its output goes to controller.log.
    pub controller_cmd: Option<String>,
    /// The stable name a budget file is matched by instead of the command (`--controller-name`).
    pub controller_name: Option<String>,
    /// zenoh instead of iceoryx2: the plant's session (the built-in controller connects to
    /// what it listens on).
    pub net: Option<hil_net::NetOptions>,
    /// Network faults injected at the plant on the arriving commands.
    pub faults: plant_sim::link_faults::LinkFaults,
    /// Start the built-in controller through this command prefix (`ip netns exec B`, `ssh B`);
    /// its files must land in the run folder at the same path.
    pub controller_via: Option<String>,
    /// zenoh: the endpoints the controller connects to (default: what the plant listens on, a
    /// wildcard address through loopback).
    pub controller_connect: Vec<String>,
    /// Start no controller: wait up to [`REMOTE_STARTUP_S`] for one started by hand.
    pub remote_controller: bool,
    /// zenoh TLS: the built-in controller's own certificate ([`identity`]).
    pub controller_identity: Option<identity::ControllerIdentity>,
    /// Real time: warm-up periods the controller must answer in time, in a row, before t = 0.
    pub warmup_periods: u64,
    /// Lock-step under this recorded timing (`hil replay`, [`crate::replay`]).
    pub replay_timing: Option<PathBuf>,
}

impl RunOptions {
    /// Whether the processes lock their memory: asked for, or implied by `--cpus`.
    pub fn locks_memory(&self) -> bool {
        self.lock_memory || self.cpus.is_some()
    }
}

/// Why a run could not be done or judged.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    #[error("{0}")]
    /// A flag, scenario or file is unusable.
    BadInput(String),
    #[error("{0}")]
    /// The plant's watchdog ended a plant call that did not return, or its FMU called `exit` or
    /// crashed inside one (exit 4).
    PlantHung(String),
    #[error("{what}: {source}")]
    /// A file could not be read or written.
    Io {
        /// What was being done.
        what: String,
        /// The OS error.
        source: std::io::Error,
    },
    #[error(transparent)]
    /// The delay budget could not be established.
    Budget(#[from] budget::BudgetError),
    #[error(transparent)]
    /// The run folder could not be claimed.
    Claim(#[from] files::ClaimError),
    #[error(transparent)]
    /// The run's files are unreadable or not this run's.
    Recorded(#[from] RecordedError),
    #[error("the plant process rejected its input (see its message above)")]
    /// The plant refused its configuration (it said why).
    PlantRejectedInput,
    #[error("the controller process rejected its configuration (see its message above)")]
    /// The controller refused its configuration (it said why).
    ControllerRejectedInput,
    #[error(
        "the plant process could not write its recordings or open the link (see its message \
         above); no report"
    )]
    /// The plant could not write or open the link.
    PlantIo,
}

impl RunError {
    /// The documented exit code.
    pub fn exit_code(&self) -> u8 {
        match self {
            RunError::BadInput(_)
            | RunError::PlantRejectedInput
            | RunError::ControllerRejectedInput => exit::BAD_INPUT,
            RunError::Budget(budget::BudgetError::Interrupted) => exit::INTERRUPTED,
            RunError::Budget(budget::BudgetError::Controller { .. }) => exit::PEER_LOST,
            RunError::PlantHung(_) => exit::PEER_LOST,
            RunError::Budget(_) => exit::CHECK_FAILED,
            RunError::Claim(e) if e.is_io() => exit::IO,
            RunError::Claim(_) => exit::BAD_INPUT,
            RunError::Recorded(RecordedError::Io { .. }) => exit::IO,
            RunError::Recorded(_) => exit::BAD_INPUT,
            RunError::Io { .. } | RunError::PlantIo => exit::IO,
        }
    }
}
