//! What the plant process reports (`plant.json`): how the run ended, its counters, the link
//! it used, the swap, the warm-up and the open-loop stretches.

use serde::{Deserialize, Serialize};

use super::{Intrusions, Latencies, LatencySummary};
use crate::command_age::CommandAge;
use crate::link_faults::FaultCounts;

/// Why the plant stopped.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum PlantExit {
    /// The duration ran out.
    Completed,
    /// The controller process died (iceoryx2 dead-node detection) or vanished.
    ControllerLost,
    /// The controller is alive but stopped answering.
    ControllerUnresponsive,
    /// The controller's ports never appeared.
    ControllerNeverStarted,
    /// SIGINT or SIGTERM.
    Interrupted,
    /// The plant itself failed (an FMU refused a step); see `failure`.
    PlantFailed,
    /// The controller ended the run (a swing-up out of time); its report says why.
    ControllerEnded,
    /// A plant state or derivative went NaN or infinite; `failure` gives the time and state.
    PlantDiverged,
    /// The plant process died without its report (`hil run` says so from what reached disk).
    PlantLost,
    /// The controller declared another wire ABI version; `failure` names both.
    AbiMismatch,
    /// The controller never answered the warm-up in time for the periods asked for, within the
    /// startup timeout; `failure` says how far it got.
    ControllerNeverReady,
}

pub use crate::sampling::Swap;

/// What the swap did.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct SwapReport {
    /// The sample boundary of the swap.
    #[serde(with = "hil_common::float")]
    pub at_s: f64,
    /// The scenario or FMU swapped to.
    pub to: String,
    /// What it is (native model or FMU).
    pub plant: String,
    /// Time to hand the state over (reset and re-initialize the new plant), µs.
    #[serde(with = "hil_common::float")]
    pub handover_us: f64,
    /// Deadline misses before the swap.
    pub misses_before: u64,
    /// Deadline misses in the period of the swap.
    pub misses_in_swap_period: u64,
}

/// What became of every sample of a run, as plant.json counts it and report.json carries it
/// (flattened into both, so the fields keep their names and places).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct SampleCounts {
    /// Samples published.
    pub samples: u64,
    /// Samples answered in time.
    pub answered: u64,
    /// Samples whose command did not arrive by its deadline.
    pub deadline_misses: u64,
    /// Of those, samples that went out at or after their own deadline: the host ran the plant
    /// late, so no command could have made it.
    #[serde(default)]
    pub misses_published_late: u64,
    /// Commands that arrived after their deadline (discarded).
    pub late_commands: u64,
    /// The misses that are the controller's compute: those of samples whose answer reported
    /// more compute than the time left before the deadline once published, and of the samples
    /// published while it computed. The others are the host's (`host_late_expected` in
    /// report.json). 0 in lock-step and in a replay.
    #[serde(default)]
    pub misses_by_compute: u64,
    /// Non-finite commands (rejected, last good one held).
    pub rejected_commands: u64,
    /// Commands the controller marked as held (it rejected its input).
    pub held_by_controller: u64,
    /// Samples whose wait a lost controller or a signal cut short (neither answered nor
    /// missed; at most 1): answered + deadline_misses + cut_short = samples.
    #[serde(default)]
    pub cut_short: u64,
    /// The longest stretch of samples without a fresh command (missed, late, rejected, held).
    #[serde(default)]
    pub open_loop: OpenLoop,
    /// The warm-up before t = 0 (absent in lock-step and with 0 warm-up periods).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub warmup: Option<Warmup>,
    /// zenoh: payloads of the wrong size on the command key, skipped.
    #[serde(default)]
    pub malformed_commands: u64,
    /// iceoryx2: commands from a publisher other than the controller's, refused.
    #[serde(default)]
    pub intrusions: Intrusions,
}

/// What the plant process reports (`plant.json`).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct PlantReport {
    /// The run this report belongs to.
    pub run_id: String,
    /// Lock-step (true) or real time.
    pub lockstep: bool,
    /// Lock-step under a recorded run's timing (`hil replay`): the latencies are the recording's.
    #[serde(default)]
    pub replayed: bool,
    #[serde(with = "hil_common::float")]
    /// Sample period h, s.
    pub period_s: f64,
    #[serde(with = "hil_common::float")]
    /// Delay injected on every command, s.
    pub inject_delay_s: f64,
    #[serde(with = "hil_common::float")]
    /// The run length asked for, s.
    pub planned_duration_s: f64,
    /// How the run ended.
    pub exit: PlantExit,
    /// What became of every sample: answered, missed, late, rejected, held, cut short.
    #[serde(flatten)]
    pub counts: SampleCounts,
    /// Simulation time at which the controller was lost.
    #[serde(with = "hil_common::float")]
    pub lost_at_s: Option<f64>,
    /// What failed, for `plant-failed`.
    pub failure: Option<String>,
    /// What the plant is (native model or FMU, estimated derivatives).
    pub plant: String,
    /// The live swap, if one happened.
    pub swap: Option<SwapReport>,
    #[serde(with = "hil_common::float")]
    /// Simulation time of the last sample, s.
    pub sim_time_s: f64,
    #[serde(with = "hil_common::float")]
    /// Wall time from the first sample to the end, s.
    pub wall_time_s: f64,
    /// The plant's state names, in the link's order.
    pub state_names: Vec<String>,
    #[serde(with = "hil_common::float")]
    /// The state at the last sample.
    pub final_state: Vec<f64>,
    /// Percentiles of the four delays, ns.
    pub latency_ns: LatencySummary,
    /// Rows that reached trajectory.csv.
    #[serde(default)]
    pub rows_written: u64,
    /// Rows lost because the writer fell 16 s behind (the ring was full); 0 in a sound run.
    #[serde(default)]
    pub rows_dropped: u64,
    /// The link: `iceoryx2`, or `zenoh` with its endpoints.
    #[serde(default)]
    pub transport: TransportReport,
    /// The network faults injected and what they did (absent when none were asked for).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub link_faults: Option<FaultCounts>,
    /// The events a Model Exchange FMU that started the run handled (absent for other plants).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub events: Option<crate::fmu_import::EventLog>,
    /// The pinning, SCHED_FIFO and memory lock the process asked for and got.
    #[serde(default)]
    pub realtime: hil_common::realtime::Applied,
}

/// The longest stretch of samples the plant ran without a fresh command.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct OpenLoop {
    /// Samples in the stretch.
    pub longest_samples: u64,
    /// The same in time: samples × h, s.
    #[serde(with = "hil_common::float")]
    pub longest_s: f64,
    /// The time of its first sample, s.
    #[serde(with = "hil_common::float")]
    pub from_s: f64,
    /// Samples whose delay was infinite (no command acted on them).
    #[serde(default)]
    pub unbounded: u64,
}

impl OpenLoop {
    /// The stretch `age` found, in a run of period `period_s`.
    pub fn of(age: &CommandAge, period_s: f64) -> Self {
        let (samples, from) = age.longest;
        Self {
            longest_samples: samples,
            longest_s: samples as f64 * period_s,
            from_s: from as f64 * period_s,
            unbounded: age.unbounded,
        }
    }
}

/// The warm-up before t = 0: samples outside the experiment's time until the controller has
/// answered `required_periods` in a row in time (warmup.csv holds each one).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Warmup {
    /// Periods in a row asked for.
    pub required_periods: u64,
    /// Warm-up samples sent.
    pub samples: u64,
    /// Of those, answered in time.
    pub answered_in_time: u64,
    /// The longest run of in-time answers.
    pub best_streak: u64,
    /// Liveness checks of the controller (node listings, each about a 10 kHz period): only
    /// after a missed answer, at most every 20 ms, so none breaks a streak of answers in time.
    #[serde(default)]
    pub liveness_checks: u64,
    /// Wall time from the first warm-up sample to t = 0 (or to giving up), s.
    #[serde(with = "hil_common::float")]
    pub wall_s: f64,
    /// The loop closed and the experiment started.
    pub ready: bool,
}

/// Which link a run used.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct TransportReport {
    /// `iceoryx2` or `zenoh`.
    pub kind: hil_net::Transport,
    /// zenoh: the endpoints (`listen tcp/...`, `connect tcp/...`).
    #[serde(default)]
    pub endpoints: Vec<String>,
    /// zenoh: whether the peer had to authenticate (mutual TLS or user/password).
    #[serde(default)]
    pub authenticated: bool,
    /// zenoh TLS: the common name the controller's certificate had to carry (None: any the CA
    /// signed).
    #[serde(default)]
    pub peer_name: Option<String>,
    /// zenoh TLS: connections refused during the run (a failed handshake, another name).
    #[serde(default)]
    pub refused: u64,
    /// The last refusal's reason.
    #[serde(default)]
    pub last_refused: Option<String>,
}

impl TransportReport {
    /// The report of a link opened with `net` (None: iceoryx2).
    pub fn of(net: Option<&hil_net::NetOptions>) -> Self {
        match net {
            None => Self::default(),
            Some(n) => Self {
                kind: hil_net::Transport::Zenoh,
                endpoints: n.endpoints(),
                authenticated: n.authenticated(),
                peer_name: n.tls.as_ref().and_then(|t| t.peer_name.clone()),
                ..Self::default()
            },
        }
    }
}

/// What a run was asked to be, before any sample.
#[derive(Debug, Clone)]
pub struct Planned {
    /// Run id.
    pub run_id: String,
    /// Lock-step or real time.
    pub lockstep: bool,
    /// Sample period, s.
    pub period_s: f64,
    /// Injected delay, s.
    pub inject_delay_s: f64,
    /// Run length, s.
    pub duration_s: f64,
    /// Lock-step under a recorded run's timing (`hil replay`).
    pub replayed: bool,
}

impl PlantReport {
    /// The report of a run that has not started yet (exit `completed` until it ends otherwise).
    pub fn new(planned: Planned, plant: String, state_names: Vec<String>) -> Self {
        Self {
            run_id: planned.run_id,
            lockstep: planned.lockstep,
            replayed: planned.replayed,
            period_s: planned.period_s,
            inject_delay_s: planned.inject_delay_s,
            planned_duration_s: planned.duration_s,
            exit: PlantExit::Completed,
            counts: SampleCounts::default(),
            lost_at_s: None,
            failure: None,
            plant,
            swap: None,
            sim_time_s: 0.0,
            wall_time_s: 0.0,
            final_state: Vec::with_capacity(state_names.len()),
            state_names,
            latency_ns: Latencies::default().summary(),
            rows_written: 0,
            rows_dropped: 0,
            transport: TransportReport::default(),
            link_faults: None,
            events: None,
            realtime: Default::default(),
        }
    }
}
