//! `[controller] fmu`: a controller FMU in the controller's place, and the mapping of the
//! sample's fields onto its variables (docs/fmu.md, "Controllers as FMUs").

use std::collections::BTreeMap;

use serde::{Deserialize, Deserializer, Serialize};

use super::FmuInterface;

/// A controller FMU and its mapping. In a scenario either `fmu = "path"` (every mapping at its
/// default) or a `[controller.fmu]` table.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ControllerFmuSpec {
    /// The FMU (`${fmu_dir}` and paths relative to the scenario's folder as for plants).
    pub path: String,
    /// The FMU inputs the sample's states feed, in the loop's state order ("" feeds none).
    /// Empty: the bench's convention if the FMU follows it (inputs `x_<state>`, and where present
    /// `xdot_<state>` and `u_applied`, as `hil fmu build`'s controller FMU has), else the FMU's
    /// Real inputs, in the order it declares them, one per state.
    #[serde(default)]
    pub states: Vec<String>,
    /// The FMU inputs the sample's derivatives ẋ feed ("" feeds none); empty: none.
    #[serde(default)]
    pub derivatives: Vec<String>,
    /// The FMU inputs the reference state x_r feeds ("" feeds none); empty: none.
    #[serde(default)]
    pub reference: Vec<String>,
    /// The FMU input the command the plant applied over the last period feeds; "" none.
    #[serde(default)]
    pub applied: String,
    /// The FMU input the sample's time feeds; "" none.
    #[serde(default)]
    pub time: String,
    /// The FMU output that is the command u; "" the FMU's only Real output.
    #[serde(default)]
    pub output: String,
    /// Parameters set before initialization, by name.
    #[serde(default)]
    pub parameters: BTreeMap<String, f64>,
    /// `co-simulation` or `auto` (Co-Simulation; a controller FMU is not integrated).
    #[serde(default)]
    pub interface: FmuInterface,
    /// The communication step, s: the run's period, filled in by the bench.
    #[serde(default)]
    pub period_s: f64,
    /// The loop's state names, filled in by the bench (for the naming convention).
    #[serde(default)]
    pub state_names: Vec<String>,
    /// Seconds one call into the FMU (its setup, or a period's set, `doStep` and get) may take
    /// before the process is ended, naming the call (a hung FMU cannot be cancelled). Absent:
    /// [`DEFAULT_CALL_LIMIT_S`] offline, and in `hil run` ten periods but at least 1 s (within
    /// the plant's 1 s "stopped answering"). From 1 ms to 1 h.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub call_limit_s: Option<f64>,
}

/// The default limit of one controller-FMU call offline (`hil simulate`, `margin`, `sweep`), s.
pub const DEFAULT_CALL_LIMIT_S: f64 = 10.0;

/// The range `call_limit_s` takes, s.
pub const CALL_LIMIT_RANGE_S: (f64, f64) = (1e-3, 3600.0);

/// The default limit of one controller-FMU call in a live run of period `period_s`: ten
/// periods, but at least 1 s.
pub fn live_call_limit_s(period_s: f64) -> f64 {
    (10.0 * period_s).max(1.0)
}

impl ControllerFmuSpec {
    /// The FMU at `path`, every mapping at its default.
    pub fn at(path: impl Into<String>) -> Self {
        Self {
            path: path.into(),
            states: Vec::new(),
            derivatives: Vec::new(),
            reference: Vec::new(),
            applied: String::new(),
            time: String::new(),
            output: String::new(),
            parameters: BTreeMap::new(),
            interface: FmuInterface::Auto,
            period_s: 0.0,
            state_names: Vec::new(),
            call_limit_s: None,
        }
    }
}

impl ControllerFmuSpec {
    /// The call limit this spec gives, checked: finite and within [`CALL_LIMIT_RANGE_S`].
    pub fn call_limit(&self) -> Result<std::time::Duration, String> {
        let limit = self.call_limit_s.unwrap_or(DEFAULT_CALL_LIMIT_S);
        let (low, high) = CALL_LIMIT_RANGE_S;
        match limit.is_finite() && (low..=high).contains(&limit) {
            true => Ok(std::time::Duration::from_secs_f64(limit)),
            false => Err(format!(
                "[controller.fmu] call_limit_s = {limit} is outside {low} s to {high} s"
            )),
        }
    }
}

/// `fmu = "path"` or a table.
#[derive(Deserialize)]
#[serde(untagged)]
enum Given {
    Path(String),
    Table(Box<ControllerFmuSpec>),
}

/// Reads `[controller] fmu` in either form.
pub(super) fn either<'de, D: Deserializer<'de>>(
    d: D,
) -> Result<Option<ControllerFmuSpec>, D::Error> {
    Ok(match Option::<Given>::deserialize(d)? {
        None => None,
        Some(Given::Path(path)) => Some(ControllerFmuSpec::at(path)),
        Some(Given::Table(spec)) => Some(*spec),
    })
}
