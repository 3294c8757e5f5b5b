//! A plant the HIL loop can step: a native model under RK4, or an FMU.

use std::ops::Deref;

use crate::{Plant, Rk4, MAX_STATES};

/// Why a plant could not advance or be read.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum StepperError {
    #[error("the FMU refused {call} at t = {t} s: {detail}")]
    /// An FMU refused a call.
    Fmu {
        /// The FMI function.
        call: &'static str,
        /// Simulation time of the call, s.
        t: f64,
        /// The FMU's status and message.
        detail: String,
    },
}

/// A plant advanced in time by the HIL loop, input held over each call.
pub trait Stepper {
    /// State dimension n.
    fn states(&self) -> usize;
    /// State names, in the loop's order.
    fn state_names(&self) -> Vec<String>;
    /// The current state.
    fn read_state(&mut self, x: &mut [f64]) -> Result<(), StepperError>;
    /// ẋ at the current state with input `u` held (a finite difference where the plant gives
    /// none).
    fn read_derivatives(&mut self, t: f64, u: f64, xdot: &mut [f64]) -> Result<(), StepperError>;
    /// Advances from `t` by `dt` with `u` held.
    fn step(&mut self, t: f64, dt: f64, u: f64) -> Result<(), StepperError>;
    /// Restarts the plant at time `t` in state `x0` (a live swap hands the state over).
    fn restart(&mut self, t: f64, x0: &[f64]) -> Result<(), StepperError>;
    /// One line for reports: what runs, and any estimated derivatives.
    fn describe(&self) -> String;
    /// A foreign plant (an FMU), whose calls may hang and are watched.
    fn may_hang(&self) -> bool {
        false
    }
    /// Whether a command can drive it (an FMU without inputs runs open loop only).
    fn has_input(&self) -> bool {
        true
    }
    /// Whether a period may be integrated in parts (an FMU that cannot vary its communication
    /// step says no: commands then act from the next sample).
    fn splits_periods(&self) -> bool {
        true
    }
    /// Whether [`Stepper::restart`] can take a state (an FMU needs `plant.initial_state`
    /// variables to set it through).
    fn takes_state(&self) -> bool {
        true
    }
    /// The events a Model Exchange FMU handled so far (None for other plants).
    fn events(&self) -> Option<hil_fmu_import::EventLog> {
        None
    }
}

/// A native [`Plant`] integrated by [`Rk4`], owning the plant (`Box`) or borrowing it (`&dyn`).
pub struct Native<P: Deref<Target = dyn Plant> = Box<dyn Plant>> {
    plant: P,
    /// The plant's state count, asked once.
    n: usize,
    rk: Rk4,
    x: [f64; MAX_STATES],
}

impl<P: Deref<Target = dyn Plant>> Native<P> {
    /// A native plant at `initial_state`, `substeps` RK4 steps per call.
    pub fn new(plant: P, substeps: u32, initial_state: &[f64]) -> Self {
        let mut x = [0.0; MAX_STATES];
        x[..initial_state.len()].copy_from_slice(initial_state);
        Self {
            n: plant.states(),
            plant,
            rk: Rk4::new(substeps),
            x,
        }
    }
}

impl<P: Deref<Target = dyn Plant>> Stepper for Native<P> {
    fn states(&self) -> usize {
        self.n
    }

    fn state_names(&self) -> Vec<String> {
        self.plant
            .state_names()
            .iter()
            .map(|s| s.to_string())
            .collect()
    }

    fn read_state(&mut self, x: &mut [f64]) -> Result<(), StepperError> {
        let n = self.n;
        x[..n].copy_from_slice(&self.x[..n]);
        Ok(())
    }

    fn read_derivatives(&mut self, t: f64, u: f64, xdot: &mut [f64]) -> Result<(), StepperError> {
        let n = self.n;
        self.plant
            .derivatives(t, &self.x[..n], &[u], &mut xdot[..n]);
        Ok(())
    }

    fn step(&mut self, t: f64, dt: f64, u: f64) -> Result<(), StepperError> {
        let n = self.n;
        self.rk.advance(&*self.plant, t, &mut self.x[..n], &[u], dt);
        Ok(())
    }

    fn restart(&mut self, _t: f64, x0: &[f64]) -> Result<(), StepperError> {
        self.x[..x0.len()].copy_from_slice(x0);
        Ok(())
    }

    fn describe(&self) -> String {
        format!(
            "native model, RK4 with {} sub-step(s) per call",
            self.rk.substeps()
        )
    }
}
