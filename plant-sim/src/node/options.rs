//! What the plant process is told to run ([`PlantOptions`]) and how a run can fail
//! ([`PlantError`]).

use std::path::PathBuf;
use std::time::Duration;

use hil_common::scenario::SensorSpec;

use super::*;

/// How to run the plant.
#[derive(Debug, Clone)]
pub struct PlantOptions {
    /// Run id shared with the controller (it names the services).
    pub run_id: String,
    /// The scenario's name, as the run information tells the controller.
    pub scenario: String,
    /// Wait for each command and do not pace (deterministic, for CI).
    pub lockstep: bool,
    /// Sample period h, s.
    pub period_s: f64,
    /// Run length, s.
    pub duration_s: f64,
    /// Extra transport delay on the command, emulating the thesis's "Integer Delay".
    pub inject_delay_s: f64,
    /// Notify the controller's wake event after each sample (its event mode).
    pub notify: bool,
    /// The tracking reference the samples carry.
    pub reference: Option<SineReference>,
    /// Give up if the controller's ports do not appear within this.
    pub startup_timeout: Duration,
    /// Missing commands for this long trigger an iceoryx2 liveness check of the controller.
    pub loss_check_after: Duration,
    /// A live controller silent for this long is given up as unresponsive.
    pub unresponsive_after: Duration,
    /// A command must arrive this long before the next sample to count as on time.
    pub deadline_guard: Duration,
    /// The rig's sensor: the controller receives the measured state only.
    pub sensor: Option<SensorSpec>,
    /// The run folder the recordings stream to.
    pub out: PathBuf,
    /// The CPUs the loops are pinned to: the recorder runs on the others, if the host has any.
    pub loop_cpus: Vec<usize>,
    /// zenoh instead of iceoryx2: the session's endpoints and credentials.
    pub net: Option<hil_net::NetOptions>,
    /// Network faults injected on the arriving commands.
    pub faults: LinkFaults,
    /// Real time: warm-up periods the controller must answer in time, in a row, before t = 0.
    pub warmup_periods: u64,
    /// The watchdog on every plant call (None: unwatched).
    pub watchdog: Option<crate::watchdog::Watchdog>,
    /// Lock-step: the recorded timing to re-impose (`hil replay`).
    pub replay: Option<std::sync::Arc<crate::replay::Timing>>,
}

impl PlantOptions {
    /// What this run was asked to be.
    pub fn planned(&self) -> Planned {
        Planned {
            run_id: self.run_id.clone(),
            lockstep: self.lockstep,
            period_s: self.period_s,
            inject_delay_s: self.inject_delay_s,
            duration_s: self.duration_s,
            replayed: self.replay.is_some(),
        }
    }
}

/// Failures of the plant process.
#[derive(Debug, thiserror::Error)]
pub enum PlantError {
    #[error(transparent)]
    /// The link failed.
    Link(#[from] LinkError),
    #[error(transparent)]
    /// The zenoh link failed.
    Net(#[from] hil_net::NetError),
    #[error(transparent)]
    /// The recordings failed.
    Record(#[from] RecordError),
    /// The controller declared another wire ABI, payload type name or size (before any port
    /// was opened); the message names both sides' values.
    #[error("{0}")]
    Handshake(String),
}
