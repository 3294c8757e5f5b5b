//! What one controller process is told: the algorithm's [`ControllerConfig`] and, beside it, the
//! process's own settings. `hil run` writes both to `controller-config.json` and starts
//! `controller --config controller-config.json`; a file written by hand may leave `process`
//! out, and the command-line flags then give it (a flag also overrides the file).
//!
//! ```
//! use controller::run_config::ProcessConfig;
//! let process: ProcessConfig = serde_json::from_str(r#"{"run_id": "r1", "wake": "event"}"#).unwrap();
//! assert_eq!((process.wake.name(), process.startup_timeout_s), ("event", 10.0));
//! ```

use std::path::{Path, PathBuf};

use fnn::ControllerConfig;
use serde::{Deserialize, Serialize};

use crate::node::Wake;

/// The file in the run folder a controller FMU's log messages go to, one a line.
pub const FMU_LOG: &str = "controller-fmu.log";

/// One controller run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ControllerRunConfig {
    /// The controller's algorithm configuration (its fields sit at the top level of the file).
    #[serde(flatten)]
    pub controller: ControllerConfig,
    /// A controller FMU in the FNN's place (the FNN configuration still gives the state count).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fmu: Option<hil_common::scenario::ControllerFmuSpec>,
    /// The process's settings; absent from a file written by hand.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub process: Option<ProcessConfig>,
}

impl ControllerRunConfig {
    /// The controller this configuration names: its controller FMU, else the FNN. A controller
    /// FMU's log goes to [`FMU_LOG`] in `run_dir` (the report's folder), where its watchdog
    /// also leaves [`WATCHDOG_FILE`](crate::fmu::WATCHDOG_FILE) if a call hangs.
    pub fn build(
        &self,
        run_dir: Option<&Path>,
    ) -> Result<Box<dyn fnn::LoopController>, crate::node::NodeError> {
        let fnn = fnn::build(&self.controller)?;
        let Some(spec) = &self.fmu else {
            return Ok(fnn);
        };
        if let Some(dir) = run_dir {
            if let Err(e) = hil_fmu_import::fmu_log::mirror_to(&dir.join(FMU_LOG)) {
                eprintln!("controller: warning: the FMU's log is not kept in {FMU_LOG}: {e}");
            }
        }
        let watchdog_file = run_dir.map(|d| d.join(crate::fmu::WATCHDOG_FILE));
        let fmu = crate::fmu::FmuController::open_watched(
            spec.path.as_ref(),
            spec,
            fnn.states(),
            watchdog_file,
        )?;
        Ok(Box::new(fmu))
    }
}

/// The process's settings, the ones the `controller` flags also give.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ProcessConfig {
    /// Run id shared with the plant process.
    pub run_id: String,
    /// How the controller waits for the next sample.
    #[serde(default)]
    pub wake: Wake,
    /// Write the exit report here (JSON).
    #[serde(default)]
    pub report: Option<PathBuf>,
    /// SCHED_FIFO priority (1-99).
    #[serde(default)]
    pub rt_priority: Option<u8>,
    /// Pin the process to this CPU.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cpu: Option<usize>,
    /// Lock and prefault all memory before the first sample.
    #[serde(default)]
    pub lock_memory: bool,
    /// The CPU the plant is pinned to, if any: a spinner pinned to another CPU has no plant to
    /// yield to.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub plant_cpu: Option<usize>,
    /// Seconds to wait for the plant to appear.
    #[serde(default = "default_startup_timeout", with = "hil_common::float")]
    pub startup_timeout_s: f64,
    /// zenoh instead of iceoryx2: endpoints and credentials (absent: iceoryx2).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub net: Option<hil_net::NetOptions>,
}

/// Default of [`ProcessConfig::startup_timeout_s`] and of `--startup-timeout`, s.
pub const DEFAULT_STARTUP_TIMEOUT_S: f64 = 10.0;

fn default_startup_timeout() -> f64 {
    DEFAULT_STARTUP_TIMEOUT_S
}

impl ProcessConfig {
    /// What the process is asked to do against the host before its first sample.
    pub fn defence(&self) -> hil_common::realtime::Defence {
        hil_common::realtime::Defence {
            cpu: self.cpu,
            rt_priority: self.rt_priority,
            lock_memory: self.lock_memory,
        }
    }

    /// Settings for `run_id` with every other field at its default.
    pub fn new(run_id: impl Into<String>) -> Self {
        Self {
            run_id: run_id.into(),
            wake: Wake::default(),
            report: None,
            rt_priority: None,
            cpu: None,
            lock_memory: false,
            plant_cpu: None,
            startup_timeout_s: DEFAULT_STARTUP_TIMEOUT_S,
            net: None,
        }
    }
}
