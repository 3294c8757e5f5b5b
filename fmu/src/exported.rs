//! The pendulum behind the C entry points: [`PendulumInstance`] as a [`Slave`], a [`ModelExchange`]
//! and [`Snapshots`], which `hil-fmu-export` turns into every `fmi2*` and `fmi3*` symbol.

use std::path::Path;

use hil_fmu_export::instance::FmiStatus;
use hil_fmu_export::{Discrete, ModelExchange, Slave, Snapshots};

use crate::model::{PendulumInstance, Phase, Snapshot, INDICATORS};
use crate::xml;

/// `fmi2Discard` / `fmi3Discard`: a refused step leaves the instance usable.
const DISCARD: FmiStatus = 2;

/// One instance of the pendulum FMU.
pub struct PendulumFmu(pub PendulumInstance);

impl Slave for PendulumFmu {
    const REFUSED_STEP: FmiStatus = DISCARD;
    // The test-only twin answers Float32 calls, so a test can declare some variables Float32.
    const FLOAT32_CONVERTED: bool = cfg!(fault_injection);

    /// An instance, after checking the GUID (FMI 2) or instantiation token (FMI 3).
    fn instantiate(name: &str, token: &str, _resources: Option<&Path>) -> Result<Self, String> {
        let expected = xml::token();
        if token != expected {
            return Err(format!(
                "GUID or instantiation token {token} does not match this binary's {expected}"
            ));
        }
        Ok(Self(PendulumInstance::new(name)))
    }

    fn enter_initialization(&mut self, start_time: f64) -> Result<(), String> {
        self.0.enter_initialization(start_time);
        Ok(())
    }

    fn exit_initialization(&mut self) -> Result<(), String> {
        self.0.exit_initialization().map_err(|e| e.to_string())
    }

    fn get(&self, vr: u32) -> Result<f64, String> {
        self.0.get(vr).map_err(|e| e.to_string())
    }

    fn set(&mut self, vr: u32, value: f64) -> Result<(), String> {
        self.0.set(vr, value).map_err(|e| e.to_string())
    }

    /// RK4 over the communication step, cut at events.
    fn do_step(&mut self, t: f64, h: f64) -> Result<(), String> {
        self.0.do_step(t, h).map_err(|e| e.to_string())
    }

    fn reset(&mut self) -> Result<(), String> {
        self.0.reset();
        Ok(())
    }

    fn terminate(&mut self) -> Result<(), String> {
        self.0.phase = Phase::Terminated;
        Ok(())
    }
}

impl ModelExchange for PendulumFmu {
    /// [θ, θ̇].
    const STATES: usize = 2;
    /// The end stops' three.
    const INDICATORS: usize = INDICATORS.len();

    fn set_time(&mut self, t: f64) -> Result<(), String> {
        self.0.time = t;
        Ok(())
    }

    fn states(&self, x: &mut [f64]) {
        x.copy_from_slice(&self.0.continuous_states());
    }

    fn set_states(&mut self, x: &[f64]) -> Result<(), String> {
        let x: [f64; 2] = x.try_into().map_err(|_| "two continuous states")?;
        self.0.set_continuous_states(x).map_err(|e| e.to_string())
    }

    /// [θ̇, θ̈], eq. (22).
    fn derivatives(&self, dx: &mut [f64]) {
        dx.copy_from_slice(&self.0.state_derivatives());
    }

    fn indicators(&self, z: &mut [f64]) {
        z.copy_from_slice(&self.0.event_indicators());
    }

    /// A rebound, a hold or release at a stop, the kick.
    fn update_discrete_states(&mut self) -> Discrete {
        let states_changed = self.0.update_discrete_states();
        Discrete {
            states_changed,
            next_event_time: self.0.next_time_event(),
        }
    }
}

impl Snapshots for PendulumFmu {
    type State = Snapshot;
    const SERIALIZED_BYTES: usize = Snapshot::BYTES;

    fn snapshot(&self) -> Snapshot {
        self.0.snapshot()
    }

    fn restore(&mut self, state: &Snapshot) {
        self.0.restore(state);
    }

    fn to_bytes(state: &Snapshot) -> Vec<u8> {
        state.to_bytes()
    }

    fn from_bytes(bytes: &[u8]) -> Option<Snapshot> {
        Snapshot::from_bytes(bytes)
    }
}

hil_fmu_export::export_model!(PendulumFmu);
