//! The controller process: subscribe to plant samples, step the adaptive controller, publish the
//! command with its measured compute time. Two wake-up modes: spin (lowest latency) and event
//! (sleeps on an iceoryx2 listener between samples, no busy core).

use std::time::{Duration, Instant};

use hil_common::link::{self, Command, LinkError, Peer, PlantSample, Status, MAX_INPUTS};
use hil_common::signals;
use serde::{Deserialize, Serialize};

use fnn::stage::StageReport;
use fnn::{BuildError, ControllerStats, LoopController, Observation};

use crate::transport::{ControllerLink, Waited, Waiting};

pub use crate::transport::Wake;

/// Process settings.
#[derive(Debug, Clone)]
pub struct NodeOptions {
    /// Run id shared with the plant (it names the services).
    pub run_id: String,
    /// How to wait for the next sample.
    pub wake: Wake,
    /// Without samples for this long, ask iceoryx2 whether the plant is still alive.
    pub idle_check: Duration,
    /// Give up if the plant never appears within this time.
    pub startup_timeout: Duration,
    /// zenoh instead of iceoryx2: the session's endpoints and credentials.
    pub net: Option<hil_net::NetOptions>,
    /// Spinning, yield the CPU every 256 empty polls (so a plant sharing the core runs). False
    /// for a process pinned on an isolated CPU, or pinned to a CPU other than the plant's.
    pub yield_when_spinning: bool,
}

/// Why the controller stopped.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Exit {
    /// The plant sent its last sample.
    PlantEnded,
    /// The plant process died (iceoryx2 dead-node detection) or vanished.
    PlantLost,
    /// The plant never appeared.
    PlantNeverStarted,
    /// SIGINT or SIGTERM.
    Interrupted,
    /// The controller ended the run (stage 1 out of time); see `failure`.
    Aborted,
    /// The controller itself failed (a controller FMU's step); see `failure`.
    Failed,
}

/// What the controller process reports at exit.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct NodeReport {
    /// The run this report belongs to.
    pub run_id: String,
    /// The wake-up mode the controller ran in.
    pub wake: Wake,
    /// Why it stopped.
    pub exit: Exit,
    /// Samples answered.
    pub samples: u64,
    /// The controller's counters at exit.
    pub stats: ControllerStats,
    /// The state-feedback gain K at exit.
    #[serde(with = "hil_common::float")]
    pub final_gain: Vec<f64>,
    /// Two-stage runs: the stage timeline as the controller saw it.
    pub stages: Option<StageReport>,
    /// Why the controller ended the run, when it did.
    pub failure: Option<String>,
    /// The pinning, SCHED_FIFO and memory lock the process asked for and got.
    #[serde(default)]
    pub realtime: hil_common::realtime::Applied,
}

/// Failures of the controller process.
#[derive(Debug, thiserror::Error)]
pub enum NodeError {
    /// The iceoryx2 link failed.
    #[error(transparent)]
    Link(#[from] LinkError),
    /// The zenoh link failed.
    #[error(transparent)]
    Net(#[from] hil_net::NetError),
    /// The configuration does not build a controller.
    #[error("controller configuration: {0}")]
    Build(#[from] BuildError),
    /// The controller FMU cannot take the controller's place.
    #[error(transparent)]
    Fmu(#[from] crate::fmu::ControllerFmuError),
    /// The plant speaks another wire ABI version.
    #[error(
        "the plant speaks wire ABI v{plant}, this controller v{}",
        link::ABI_VERSION
    )]
    Abi {
        /// The plant's version.
        plant: u32,
    },
    /// The plant's samples carry another state count than the controller's.
    #[error("the plant sends {given} states but the controller has {expected}")]
    Dimension {
        /// States in the sample.
        given: usize,
        /// States of the controller.
        expected: usize,
    },
}

impl From<crate::transport::TransportError> for NodeError {
    fn from(e: crate::transport::TransportError) -> Self {
        match e {
            crate::transport::TransportError::Link(e) => NodeError::Link(e),
            crate::transport::TransportError::Net(e) => NodeError::Net(e),
        }
    }
}

/// Runs the controller until the plant ends, dies, or a signal arrives.
pub fn run(
    mut controller: Box<dyn LoopController>,
    options: &NodeOptions,
) -> Result<NodeReport, NodeError> {
    let n = controller.states();
    let mut link = match open_link(options, n)? {
        Ok(link) => link,
        Err(exit) => return Ok(report(options, exit, 0, controller.as_ref())),
    };
    let started = Instant::now();
    let mut last_sample = Instant::now();
    let mut seen_plant = false;
    let mut samples = 0u64;
    let mut spins = 0u32;
    let exit = loop {
        if signals::stop_requested() {
            break Exit::Interrupted;
        }
        let Some(s) = link.next(options.wake)? else {
            if options.wake == Wake::Spin {
                std::hint::spin_loop();
                spins = spins.wrapping_add(1);
                if options.yield_when_spinning && spins.is_multiple_of(256) {
                    // Lets the plant run when both share a core; returns at once otherwise.
                    std::thread::yield_now();
                }
                if !spins.is_multiple_of(4096) {
                    continue;
                }
            }
            let idle = last_sample.elapsed();
            if seen_plant && idle >= options.idle_check {
                match link.plant() {
                    Peer::Alive => last_sample = Instant::now(),
                    Peer::Dead | Peer::Absent => break Exit::PlantLost,
                }
            } else if !seen_plant && started.elapsed() >= options.startup_timeout {
                break Exit::PlantNeverStarted;
            }
            continue;
        };
        if s.states as usize != n {
            return Err(NodeError::Dimension {
                given: s.states as usize,
                expected: n,
            });
        }
        seen_plant = true;
        if s.is_warmup() {
            // Outside the experiment: answered at once, the adaptive state untouched.
            link.send(warmup_answer(s.seq, controller.last_command()))?;
            last_sample = Instant::now();
            continue;
        }
        let (command, aborted) = answer(controller.as_mut(), &s, n);
        if controller.failure().is_some() {
            break Exit::Failed;
        }
        let end = s.is_end();
        link.send(command)?;
        samples += 1;
        last_sample = Instant::now();
        if aborted {
            break Exit::Aborted;
        }
        if end {
            break Exit::PlantEnded;
        }
    };
    Ok(report(options, exit, samples, controller.as_ref()))
}

/// Waits for the plant and opens the link; Ok(Err(exit)) when the plant never came or a signal
/// arrived first. Refuses a plant of another ABI or state count.
fn open_link(options: &NodeOptions, n: usize) -> Result<Result<ControllerLink, Exit>, NodeError> {
    let waiting = Waiting {
        run_id: &options.run_id,
        wake: options.wake,
        startup_timeout: options.startup_timeout,
    };
    let (link, info) = match ControllerLink::open(options.net.as_ref(), &waiting)? {
        Ok(opened) => opened,
        Err(Waited::Interrupted) => return Ok(Err(Exit::Interrupted)),
        Err(Waited::NeverStarted) => return Ok(Err(Exit::PlantNeverStarted)),
    };
    if info.abi_version != link::ABI_VERSION {
        return Err(NodeError::Abi {
            plant: info.abi_version,
        });
    }
    if info.states.len() != n {
        return Err(NodeError::Dimension {
            given: info.states.len(),
            expected: n,
        });
    }
    Ok(Ok(link))
}

/// The controller's step on one sample, timed: the command (held, or aborting, when the step
/// failed or gave up) and whether the controller aborted.
fn answer(controller: &mut dyn LoopController, s: &PlantSample, n: usize) -> (Command, bool) {
    let start = Instant::now();
    let obs = Observation {
        t: s.sim_time,
        x: &s.x[..n],
        xdot: &s.xdot[..n],
        u_applied: s.u_applied[0],
        x_ref: &s.x_ref[..n],
        xdot_ref: &s.xdot_ref[..n],
    };
    let (u, held) = controller.answer(&obs);
    let mut status = if held { Status::Held } else { Status::Ok };
    let aborted = controller.aborted().is_some();
    if aborted {
        status = Status::Abort;
    }
    let compute_ns = start.elapsed().as_nanos() as u64;
    let mut command = Command {
        seq: s.seq,
        compute_ns,
        u: [0.0; MAX_INPUTS],
        inputs: 1,
        status: status.code(),
    };
    command.u[0] = u;
    (command, aborted)
}

/// The exit report.
/// The answer to a warm-up sample: the command the controller would hold, status OK.
fn warmup_answer(seq: u64, u: f64) -> Command {
    let mut command = Command {
        seq,
        inputs: 1,
        ..Command::default()
    };
    command.u[0] = u;
    command
}

fn report(
    options: &NodeOptions,
    exit: Exit,
    samples: u64,
    controller: &dyn fnn::LoopController,
) -> NodeReport {
    NodeReport {
        run_id: options.run_id.clone(),
        wake: options.wake,
        exit,
        samples,
        stats: controller.stats(),
        final_gain: controller.gain().to_vec(),
        stages: controller.stages(),
        failure: controller
            .aborted()
            .map(|f| f.to_string())
            .or_else(|| controller.failure().map(str::to_owned)),
        realtime: Default::default(),
    }
}
