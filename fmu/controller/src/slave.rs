//! The instance behind both ABIs ([`FnnSlave`]): the configuration read from the resources, the
//! parameters laid over it at initialization, one controller step per `doStep`.

use std::path::Path;

use fnn::{LoopController, Observation};
use hil_fmu_export::Slave;

use crate::spec::{token, ControllerVariable, ExportSpec, Role};

/// One controller FMU instance.
pub struct FnnSlave {
    spec: ExportSpec,
    variables: Vec<ControllerVariable>,
    /// The configuration with the parameters set so far.
    config: fnn::ControllerConfig,
    /// Built at the end of initialization.
    controller: Option<Box<dyn LoopController>>,
    x: Vec<f64>,
    xdot: Vec<f64>,
    zeros: Vec<f64>,
    applied: f64,
    u: f64,
}

impl FnnSlave {
    /// An instance of `spec`, before initialization.
    pub fn new(spec: ExportSpec) -> Self {
        let n = spec.state_names.len();
        Self {
            variables: spec.variables(),
            config: spec.controller.clone(),
            spec,
            controller: None,
            x: vec![0.0; n],
            xdot: vec![0.0; n],
            zeros: vec![0.0; n],
            applied: 0.0,
            u: 0.0,
        }
    }

    fn role(&self, vr: u32) -> Result<Role, String> {
        self.variables
            .get(vr as usize)
            .map(|v| v.role)
            .ok_or_else(|| format!("unknown value reference {vr}"))
    }

    /// Sets a parameter of the configuration, checked for its range.
    fn set_parameter(&mut self, role: Role, value: f64) -> Result<(), String> {
        let whole = value >= 1.0 && value.fract() == 0.0 && value <= f64::from(u32::MAX);
        match role {
            Role::Threshold if value >= 0.0 => self.config.threshold = value,
            Role::E2 if value > 0.0 => self.config.train.e2 = value,
            Role::MaxIterations if whole => self.config.train.max_iterations = value as usize,
            Role::TrainEvery if whole => self.config.train_every = value as u32,
            Role::Pole(k) if value < 0.0 => self.config.poles.real[k] = value,
            Role::Pole(_) => return Err(format!("a pole must be negative, not {value}")),
            Role::Threshold => return Err(format!("threshold must be >= 0, not {value}")),
            Role::E2 => return Err(format!("e2 must be > 0, not {value}")),
            _ => return Err(format!("must be a whole number >= 1, not {value}")),
        }
        Ok(())
    }
}

impl Slave for FnnSlave {
    fn instantiate(_name: &str, given: &str, resources: Option<&Path>) -> Result<Self, String> {
        let dir = resources.ok_or("no resource location: resources/controller.json is needed")?;
        let file = dir.join("controller.json");
        let bytes =
            std::fs::read(&file).map_err(|e| format!("cannot read {}: {e}", file.display()))?;
        let expected = token(&bytes);
        if given != expected {
            return Err(format!(
                "token {given} does not match {expected} of {}",
                file.display()
            ));
        }
        let spec: ExportSpec = serde_json::from_slice(&bytes)
            .map_err(|e| format!("{} is not a controller description: {e}", file.display()))?;
        Ok(Self::new(spec))
    }

    fn enter_initialization(&mut self, _start_time: f64) -> Result<(), String> {
        Ok(())
    }

    fn exit_initialization(&mut self) -> Result<(), String> {
        let controller =
            fnn::build(&self.config).map_err(|e| format!("the controller does not build: {e}"))?;
        self.u = controller.last_command();
        self.controller = Some(controller);
        Ok(())
    }

    fn get(&self, vr: u32) -> Result<f64, String> {
        Ok(match self.role(vr)? {
            Role::State(j) => self.x[j],
            Role::Derivative(j) => self.xdot[j],
            Role::Applied => self.applied,
            Role::Command => self.u,
            role => ExportSpec::parameter(&self.config, role).unwrap_or(f64::NAN),
        })
    }

    fn set(&mut self, vr: u32, value: f64) -> Result<(), String> {
        let role = self.role(vr)?;
        let name = &self.variables[vr as usize].name;
        if !value.is_finite() {
            return Err(format!("{name} = {value} is not finite"));
        }
        match role {
            Role::State(j) => self.x[j] = value,
            Role::Derivative(j) => self.xdot[j] = value,
            Role::Applied => self.applied = value,
            Role::Command => return Err("u is an output".into()),
            _ if self.controller.is_some() => {
                return Err(format!(
                    "{name} is a fixed parameter: set it before initialization"
                ))
            }
            _ => {
                let name = name.clone();
                self.set_parameter(role, value)
                    .map_err(|e| format!("{name}: {e}"))?;
            }
        }
        Ok(())
    }

    fn do_step(&mut self, t: f64, h: f64) -> Result<(), String> {
        if !(h.is_finite() && h > 0.0) {
            return Err(format!("communication step {h} s is not positive"));
        }
        let Some(controller) = self.controller.as_mut() else {
            return Err("doStep before initialization".into());
        };
        let obs = Observation {
            t,
            x: &self.x,
            xdot: &self.xdot,
            u_applied: self.applied,
            x_ref: &self.zeros,
            xdot_ref: &self.zeros,
        };
        // The built-in controller's own call: a refused sample holds the last command.
        self.u = controller.answer(&obs).0;
        Ok(())
    }

    fn reset(&mut self) -> Result<(), String> {
        *self = Self::new(self.spec.clone());
        Ok(())
    }
}
