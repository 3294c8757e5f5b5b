//! What the FMU is built from ([`ExportSpec`], `resources/controller.json`), the variables it
//! derives ([`ExportSpec::variables`]) and its token (the file's hash, so a binary never runs
//! another file's description).

use fnn::ControllerConfig;
use serde::{Deserialize, Serialize};

/// The file `hil fmu build` writes to `resources/controller.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ExportSpec {
    /// The scenario the configuration came from.
    pub scenario: String,
    /// The loop's state names, in its order.
    pub state_names: Vec<String>,
    /// Their units ("" for none).
    pub state_units: Vec<String>,
    /// The command's unit.
    pub command_unit: String,
    /// The controller, as `hil run` gives it to the built-in controller.
    pub controller: ControllerConfig,
}

/// What a variable is to the controller.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Role {
    /// Input: state j.
    State(usize),
    /// Input: the derivative of state j.
    Derivative(usize),
    /// Input: the command the plant applied over the last period.
    Applied,
    /// Output: the command.
    Command,
    /// Parameter: retrain only when ‖ε‖ exceeds it.
    Threshold,
    /// Parameter: the training's error goal e2 (eq. 13-20).
    E2,
    /// Parameter: the training's iteration limit.
    MaxIterations,
    /// Parameter: retrain every this many samples.
    TrainEvery,
    /// Parameter: desired real closed-loop pole k.
    Pole(usize),
}

/// One variable of the FMU.
#[derive(Debug, Clone, PartialEq)]
pub struct ControllerVariable {
    /// Its name.
    pub name: String,
    /// Its value reference (its index).
    pub value_reference: u32,
    /// What it is.
    pub role: Role,
    /// Its unit ("" none).
    pub unit: String,
    /// Its description.
    pub description: String,
}

impl ExportSpec {
    /// The variables, value reference = index: states, derivatives, applied, u, parameters.
    pub fn variables(&self) -> Vec<ControllerVariable> {
        let n = self.state_names.len();
        let unit = |j: usize| self.state_units.get(j).cloned().unwrap_or_default();
        let mut roles: Vec<(String, Role, String, String)> = Vec::new();
        for (j, name) in self.state_names.iter().enumerate() {
            roles.push((
                format!("x_{name}"),
                Role::State(j),
                unit(j),
                format!("state {name}"),
            ));
        }
        for (j, name) in self.state_names.iter().enumerate() {
            let u = per_second(&unit(j));
            roles.push((
                format!("xdot_{name}"),
                Role::Derivative(j),
                u,
                format!("d{name}/dt"),
            ));
        }
        let c = self.command_unit.clone();
        roles.push((
            "u_applied".into(),
            Role::Applied,
            c.clone(),
            "the command applied over the last period".into(),
        ));
        roles.push((
            "u".into(),
            Role::Command,
            c,
            "the controller's command".into(),
        ));
        roles.push((
            "threshold".into(),
            Role::Threshold,
            String::new(),
            "retrain only when the model error exceeds this".into(),
        ));
        roles.push((
            "e2".into(),
            Role::E2,
            String::new(),
            "training error goal (eq. 13-20)".into(),
        ));
        roles.push((
            "max_iterations".into(),
            Role::MaxIterations,
            String::new(),
            "training iteration limit".into(),
        ));
        roles.push((
            "train_every".into(),
            Role::TrainEvery,
            String::new(),
            "retraining period, samples".into(),
        ));
        for k in 0..self.controller.poles.real.len() {
            roles.push((
                format!("pole_{}", k + 1),
                Role::Pole(k),
                "1/s".into(),
                "desired closed-loop pole".into(),
            ));
        }
        debug_assert!(roles.len() >= 2 * n + 2);
        roles
            .into_iter()
            .enumerate()
            .map(|(i, (name, role, unit, description))| ControllerVariable {
                name,
                value_reference: i as u32,
                role,
                unit,
                description,
            })
            .collect()
    }

    /// The value of a parameter in this configuration (None for inputs and the output).
    pub fn parameter(config: &ControllerConfig, role: Role) -> Option<f64> {
        Some(match role {
            Role::Threshold => config.threshold,
            Role::E2 => config.train.e2,
            Role::MaxIterations => config.train.max_iterations as f64,
            Role::TrainEvery => f64::from(config.train_every),
            Role::Pole(k) => config.poles.real[k],
            _ => return None,
        })
    }
}

/// `unit/s`, "1/s" for a unitless state.
fn per_second(unit: &str) -> String {
    match unit {
        "" => "1/s".into(),
        u if u.ends_with("/s") => format!("{u}2"),
        u => format!("{u}/s"),
    }
}

/// The token of a `resources/controller.json`: FNV-1a 64 of its bytes.
pub fn token(json: &[u8]) -> String {
    let hash = json.iter().fold(0xcbf2_9ce4_8422_2325u64, |h, b| {
        (h ^ u64::from(*b)).wrapping_mul(0x0100_0000_01b3)
    });
    format!("{{fnn-fmu-{hash:016x}}}")
}
