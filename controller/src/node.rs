//! The controller process: subscribe to plant samples, step the adaptive controller, publish the
//! command with its measured compute time. Two wake-up modes: spin (lowest latency) and event
//! (sleeps on an iceoryx2 listener between samples, no busy core).

use std::time::{Duration, Instant};

use hil_common::link::{self, Command, LinkError, Peer, PlantSample, Services, Status, MAX_INPUTS};
use hil_common::signals;
use serde::{Deserialize, Serialize};

use fnn::stage::StageReport;
use fnn::{BuildError, ControllerConfig, ControllerStats, Observation};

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
}

/// Failures of the controller process.
#[derive(Debug, thiserror::Error)]
pub enum NodeError {
    /// The iceoryx2 link failed.
    #[error(transparent)]
    Link(#[from] LinkError),
    /// The configuration does not build a controller.
    #[error("controller configuration: {0}")]
    Build(#[from] BuildError),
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

/// Runs the controller until the plant ends, dies, or a signal arrives.
pub fn run(config: &ControllerConfig, options: &NodeOptions) -> Result<NodeReport, NodeError> {
    let services = Services::new(&options.run_id);
    let mut controller = fnn::build(config)?;
    let n = controller.states();
    let node = link::node(&services.controller_node())?;
    let _declared = link::declare_controller(&node, &services, link::ABI_VERSION)?;
    let info = match wait_for_plant(&node, &services, options)? {
        Ok(info) => info,
        Err(exit) => return Ok(report(options, exit, 0, controller.as_ref())),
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
    let subscriber = link::sample_service(&node, &services)?
        .subscriber_builder()
        .create()
        .map_err(link::ipc("create sample subscriber"))?;
    let publisher = link::command_service(&node, &services)?
        .publisher_builder()
        .create()
        .map_err(link::ipc("create command publisher"))?;
    let listener = match options.wake {
        Wake::Event => Some(
            link::wake_service(&node, &services)?
                .listener_builder()
                .create()
                .map_err(link::ipc("create wake listener"))?,
        ),
        Wake::Spin => None,
    };
    let plant_node = services.plant_node();
    let started = Instant::now();
    let mut last_sample = Instant::now();
    let mut seen_plant = false;
    let mut samples = 0u64;
    let mut spins = 0u32;
    let exit = loop {
        if signals::stop_requested() {
            break Exit::Interrupted;
        }
        let received = subscriber.receive().map_err(link::ipc("receive sample"))?;
        let Some(sample) = received else {
            if let Some(listener) = &listener {
                listener
                    .timed_wait(|_| {}, Duration::from_millis(5))
                    .map_err(link::ipc("wait for wake event"))?;
            } else {
                std::hint::spin_loop();
                spins = spins.wrapping_add(1);
                if spins.is_multiple_of(256) {
                    // Lets the plant run when both share a core; returns at once otherwise.
                    std::thread::yield_now();
                }
                if !spins.is_multiple_of(4096) {
                    continue;
                }
            }
            let idle = last_sample.elapsed();
            if seen_plant && idle >= options.idle_check {
                match link::peer_state(&plant_node) {
                    Peer::Alive => last_sample = Instant::now(),
                    Peer::Dead | Peer::Absent => break Exit::PlantLost,
                }
            } else if !seen_plant && started.elapsed() >= options.startup_timeout {
                break Exit::PlantNeverStarted;
            }
            continue;
        };
        let s: &PlantSample = &sample;
        if s.states as usize != n {
            return Err(NodeError::Dimension {
                given: s.states as usize,
                expected: n,
            });
        }
        seen_plant = true;
        let start = Instant::now();
        let obs = Observation {
            t: s.sim_time,
            x: &s.x[..n],
            xdot: &s.xdot[..n],
            u_applied: s.u_applied[0],
            x_ref: &s.x_ref[..n],
            xdot_ref: &s.xdot_ref[..n],
        };
        let (u, mut status) = match controller.step(&obs) {
            Ok(u) => (u, Status::Ok),
            Err(_) => (controller.last_command(), Status::Held),
        };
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
        let end = s.is_end();
        drop(sample);
        publisher
            .send_copy(command)
            .map_err(link::ipc("send command"))?;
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

/// Waits for the plant's run information (docs/wire.md), a signal or the start-up timeout.
fn wait_for_plant(
    node: &link::IpcNode,
    services: &Services,
    options: &NodeOptions,
) -> Result<Result<link::RunInfo, Exit>, NodeError> {
    let started = Instant::now();
    loop {
        if signals::stop_requested() {
            return Ok(Err(Exit::Interrupted));
        }
        if let Some(info) = link::read_run_info(node, services)? {
            return Ok(Ok(info));
        }
        if started.elapsed() >= options.startup_timeout {
            return Ok(Err(Exit::PlantNeverStarted));
        }
        std::thread::sleep(Duration::from_millis(1));
    }
}

/// The exit report.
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
        failure: controller.aborted().map(|f| f.to_string()),
    }
}
