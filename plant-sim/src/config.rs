//! What a plant process is told: one typed run configuration. `hil run` writes it as
//! `plant-config.json` and starts `plant-sim --config plant-config.json`; run by hand, the
//! command-line flags fill the same struct.

use std::path::PathBuf;

use serde::{Deserialize, Serialize};

/// One plant run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlantRunConfig {
    /// Built-in scenario name or TOML file.
    pub scenario: String,
    /// Run id shared with the controller process.
    pub run_id: String,
    /// Output folder for trajectory.csv, latency_*.hgrm and plant.json.
    pub out: PathBuf,
    /// Wait for each command instead of pacing in real time.
    #[serde(default)]
    pub lockstep: bool,
    /// Run length and period, s (default: the scenario's).
    #[serde(default, with = "hil_common::float")]
    pub duration_s: Option<f64>,
    #[serde(default, with = "hil_common::float")]
    /// Sample period, s (default: the scenario's).
    pub period_s: Option<f64>,
    /// Extra delay on every command, s.
    #[serde(default, with = "hil_common::float")]
    pub inject_delay_s: f64,
    /// Start from this state instead of the scenario's.
    #[serde(default)]
    pub initial_state: Option<Vec<f64>>,
    /// Notify the controller's wake event after each sample (its event mode).
    #[serde(default)]
    pub notify: bool,
    /// Seconds to wait for the controller's ports.
    #[serde(default = "default_startup_timeout", with = "hil_common::float")]
    pub startup_timeout_s: f64,
    /// Seconds a live controller may stay silent before the run is given up.
    #[serde(default = "default_unresponsive_after", with = "hil_common::float")]
    pub unresponsive_after_s: f64,
    /// Replace the plant live at this time with this scenario or FMU.
    #[serde(default)]
    pub swap: Option<SwapConfig>,
    /// No controller: the scenario's `[open_loop]` input drives the plant.
    #[serde(default)]
    pub open_loop: bool,
    /// Keep the `[sensor]`'s single measured state, without quantization and noise.
    #[serde(default)]
    pub ideal_sensor: bool,
    /// SCHED_FIFO priority (1-99).
    #[serde(default)]
    pub rt_priority: Option<u8>,
    /// Pin the process to this CPU.
    #[serde(default)]
    pub cpu: Option<usize>,
    /// The controller's CPU (`hil run --cpus`): with `cpu`, what the recorder keeps off when
    /// the host has other CPUs.
    #[serde(default)]
    pub controller_cpu: Option<usize>,
    /// Lock and prefault all memory before the first sample.
    #[serde(default)]
    pub lock_memory: bool,
    /// zenoh instead of iceoryx2: endpoints and credentials (absent: iceoryx2).
    #[serde(default)]
    pub net: Option<hil_net::NetOptions>,
    /// Network faults injected on the arriving commands.
    #[serde(default)]
    pub faults: crate::link_faults::LinkFaults,
    /// Real time: consecutive warm-up periods the controller must answer in time before t = 0
    /// (0 to [`MAX_WARMUP_PERIODS`]; 0 starts the clock on the controller's subscription).
    #[serde(default = "default_warmup_periods")]
    pub warmup_periods: u64,
    /// Lock-step only: re-impose this recorded timing file ([`crate::replay`], `hil replay`).
    #[serde(default)]
    pub replay_timing: Option<PathBuf>,
}

/// Default of `warmup_periods`.
pub fn default_warmup_periods() -> u64 {
    100
}

/// The most warm-up periods a run may ask for.
pub const MAX_WARMUP_PERIODS: u64 = 1_000_000;

/// A live swap.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SwapConfig {
    #[serde(with = "hil_common::float")]
    /// Run time of the swap, s.
    pub at_s: f64,
    /// A scenario (name or file) or, for an FMU scenario, a .fmu path.
    pub to: String,
}

/// Default of `startup_timeout_s`, s.
pub fn default_startup_timeout() -> f64 {
    10.0
}

/// Default of `unresponsive_after_s`, s.
pub fn default_unresponsive_after() -> f64 {
    1.0
}

impl PlantRunConfig {
    /// What the process is asked to do against the host before its first sample.
    pub fn defence(&self) -> hil_common::realtime::Defence {
        hil_common::realtime::Defence {
            cpu: self.cpu,
            rt_priority: self.rt_priority,
            lock_memory: self.lock_memory,
        }
    }

    /// The configuration of a run of `scenario` with every option at its default.
    pub fn new(scenario: impl Into<String>, run_id: impl Into<String>, out: PathBuf) -> Self {
        Self {
            scenario: scenario.into(),
            run_id: run_id.into(),
            out,
            lockstep: false,
            duration_s: None,
            period_s: None,
            inject_delay_s: 0.0,
            initial_state: None,
            notify: false,
            startup_timeout_s: default_startup_timeout(),
            unresponsive_after_s: default_unresponsive_after(),
            swap: None,
            open_loop: false,
            ideal_sensor: false,
            rt_priority: None,
            cpu: None,
            controller_cpu: None,
            lock_memory: false,
            net: None,
            warmup_periods: default_warmup_periods(),
            faults: Default::default(),
            replay_timing: None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_config_round_trips_and_refuses_unknown_keys() {
        let mut config = PlantRunConfig::new("pendulum", "r1", PathBuf::from("/tmp/x"));
        config.swap = Some(SwapConfig {
            at_s: 2.0,
            to: "pendulum-fmu".into(),
        });
        config.inject_delay_s = f64::NAN;
        let text = serde_json::to_string(&config).unwrap();
        let back: PlantRunConfig = serde_json::from_str(&text).unwrap();
        assert!(back.inject_delay_s.is_nan());
        assert_eq!(back.swap, config.swap);
        let minimal: PlantRunConfig =
            serde_json::from_str(r#"{"scenario":"msd","run_id":"r","out":"o"}"#).unwrap();
        assert_eq!(minimal.startup_timeout_s, 10.0);
        let err = serde_json::from_str::<PlantRunConfig>(
            r#"{"scenario":"msd","run_id":"r","out":"o","period":1}"#,
        )
        .unwrap_err();
        assert!(err.to_string().contains("unknown field `period`"), "{err}");
    }
}
