//! The instance state both ABIs wrap: parameters, state, RK4 steps, events, snapshots. The
//! variable table is in [`mod@crate::variables`] (re-exported here).

use plant_models::event::{crossed, locate, EVENT_TOLERANCE_S};
use plant_models::{Pendulum, Plant, Rk4};

pub use crate::variables::*;

/// Life-cycle state (FMI 2.0 and 3.0 share it).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Phase {
    /// Created, not yet initialized.
    Instantiated,
    /// Between enter and exit initialization mode.
    Initialization,
    /// Stepping.
    Stepping,
    /// Terminated.
    Terminated,
}

/// What an FMU state snapshot holds.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Snapshot {
    /// Every variable's value, by value reference.
    pub values: [f64; COUNT],
    /// Simulation time, s.
    pub time: f64,
    /// [θ̇, θ], as in the instance.
    pub x: [f64; 2],
    /// −1 held at the lower stop, +1 at the upper, 0 free.
    pub held: i8,
    /// The test-only time event has happened.
    pub kicked: bool,
    /// Where in the FMI state machine.
    pub phase: Phase,
}

/// One FMU instance.
#[derive(Debug, Clone)]
pub struct PendulumInstance {
    /// The instance name the importer gave.
    pub name: String,
    /// Parameter and input values by value reference (outputs are computed).
    pub values: [f64; COUNT],
    /// Simulation time, s.
    pub time: f64,
    /// [θ̇, θ], plant-sim's state order.
    pub x: [f64; 2],
    /// −1 held at the lower stop, +1 at the upper, 0 free.
    pub held: i8,
    /// The test-only time event has happened.
    pub kicked: bool,
    /// Where in the FMI state machine.
    pub phase: Phase,
    rk: Rk4,
}

/// Why a call is refused.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Refusal {
    /// No variable has this value reference.
    UnknownReference(u32),
    /// The variable may not be set now (its causality or the phase).
    NotSettable(&'static str),
    /// A communication step the FMU refuses.
    BadStep(String),
    /// A non-finite value for this variable.
    NotFinite(&'static str),
    /// A value outside the variable's range (the variable, the range).
    OutOfRange(&'static str, &'static str),
    /// The start state lies beyond the end stops.
    StartBeyondStop,
}

impl std::fmt::Display for Refusal {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Refusal::UnknownReference(vr) => write!(f, "unknown value reference {vr}"),
            Refusal::NotSettable(name) => write!(f, "variable {name} cannot be set now"),
            Refusal::BadStep(why) => write!(f, "doStep refused: {why}"),
            Refusal::NotFinite(name) => write!(f, "{name} is not finite"),
            Refusal::OutOfRange(name, range) => write!(f, "{name} must be {range}"),
            Refusal::StartBeyondStop => {
                write!(f, "theta_start lies beyond the end stops at +-theta_max")
            }
        }
    }
}

impl PendulumInstance {
    /// An instance named `name`, at the start values.
    pub fn new(name: &str) -> Self {
        let mut values = [0.0; COUNT];
        for v in &VARIABLES {
            values[v.value_reference as usize] = v.start.unwrap_or(0.0);
        }
        Self {
            name: name.to_owned(),
            values,
            time: 0.0,
            x: [0.0; 2],
            held: 0,
            kicked: false,
            phase: Phase::Instantiated,
            rk: Rk4::new(1),
        }
    }

    /// The pendulum the parameters describe.
    pub fn pendulum(&self) -> Pendulum {
        let u_max = self.values[U_MAX as usize];
        Pendulum {
            a: self.values[A as usize],
            b: self.values[B as usize],
            c: self.values[C as usize],
            u_max: (u_max > 0.0).then_some(u_max),
        }
    }

    /// Initialization: the state takes its start parameters.
    pub fn enter_initialization(&mut self, start_time: f64) {
        self.time = start_time;
        self.held = 0;
        self.kicked = false;
        self.x = [
            self.values[THETA_DOT_START as usize],
            self.values[THETA_START as usize],
        ];
        self.phase = Phase::Initialization;
    }

    /// Leaves initialization mode: the start values become the state. Refused for a start
    /// beyond the end stops.
    pub fn exit_initialization(&mut self) -> Result<(), Refusal> {
        self.x = [
            self.values[THETA_DOT_START as usize],
            self.values[THETA_START as usize],
        ];
        let stop = self.values[THETA_MAX as usize];
        if stop > 0.0 && self.x[1].abs() > stop {
            return Err(Refusal::StartBeyondStop);
        }
        self.phase = Phase::Stepping;
        Ok(())
    }

    /// The value of `vr`.
    pub fn get(&self, vr: u32) -> Result<f64, Refusal> {
        match vr {
            THETA => Ok(self.x[1]),
            THETA_DOT => Ok(self.x[0]),
            TIME => Ok(self.time),
            THETA_DDOT => Ok(self.state_derivatives()[1]),
            STOP_UPPER | STOP_LOWER | STOP_RELEASE => {
                Ok(self.event_indicators()[(vr - STOP_UPPER) as usize])
            }
            _ => variables()
                .get(vr as usize)
                .map(|_| self.values[vr as usize])
                .ok_or(Refusal::UnknownReference(vr)),
        }
    }

    /// Sets `vr`, if its causality and the phase allow.
    pub fn set(&mut self, vr: u32, value: f64) -> Result<(), Refusal> {
        let variable = variables()
            .get(vr as usize)
            .ok_or(Refusal::UnknownReference(vr))?;
        let allowed = match variable.causality {
            PendulumCausality::Output
            | PendulumCausality::Independent
            | PendulumCausality::Local => false,
            PendulumCausality::Input => true,
            PendulumCausality::Parameter => {
                matches!(self.phase, Phase::Instantiated | Phase::Initialization)
            }
        };
        if !allowed {
            return Err(Refusal::NotSettable(variable.name));
        }
        if !value.is_finite() {
            return Err(Refusal::NotFinite(variable.name));
        }
        match vr {
            THETA_MAX if value < 0.0 => return Err(Refusal::OutOfRange(variable.name, ">= 0")),
            RESTITUTION if !(0.0..=1.0).contains(&value) => {
                return Err(Refusal::OutOfRange(variable.name, "in [0, 1]"))
            }
            _ => {}
        }
        self.values[vr as usize] = value;
        Ok(())
    }

    /// [`PendulumInstance::get`] for each value reference.
    pub fn get_many(&self, vrs: &[u32], values: &mut [f64]) -> Result<(), Refusal> {
        for (vr, value) in vrs.iter().zip(values.iter_mut()) {
            *value = self.get(*vr)?;
        }
        Ok(())
    }

    /// [`PendulumInstance::set`] for each value reference.
    pub fn set_many(&mut self, vrs: &[u32], values: &[f64]) -> Result<(), Refusal> {
        for (vr, value) in vrs.iter().zip(values) {
            self.set(*vr, *value)?;
        }
        Ok(())
    }

    /// Model Exchange: the continuous states in the FMU's order, [θ, θ̇] (the ModelStructure's
    /// derivatives θ̇, θ̈ are theirs).
    pub fn continuous_states(&self) -> [f64; 2] {
        [self.x[1], self.x[0]]
    }

    /// Model Exchange: sets [θ, θ̇].
    pub fn set_continuous_states(&mut self, x: [f64; 2]) -> Result<(), Refusal> {
        if !x.iter().all(|v| v.is_finite()) {
            return Err(Refusal::NotFinite("a continuous state"));
        }
        self.x = [x[1], x[0]];
        Ok(())
    }

    /// Model Exchange: [θ̇, θ̈] at the current time, state and input, eq. (22); 0 while held
    /// at a stop.
    pub fn state_derivatives(&self) -> [f64; 2] {
        let mut dx = [0.0; 2];
        self.stopped()
            .derivatives(self.time, &self.x, &[self.values[U as usize]], &mut dx);
        [dx[1], dx[0]]
    }

    /// The pendulum against its stops, as the integrator sees it.
    fn stopped(&self) -> Stopped {
        Stopped {
            pendulum: self.pendulum(),
            held: self.held != 0,
        }
    }

    /// θ̈ of the free pendulum in state `x` ([θ̇, θ]) at the current input.
    fn free_acceleration(&self, x: &[f64; 2]) -> f64 {
        let mut dx = [0.0; 2];
        self.pendulum()
            .derivatives(self.time, x, &[self.values[U as usize]], &mut dx);
        dx[0]
    }

    /// The event indicators in state `x` ([θ̇, θ]): θ_max − θ and θ + θ_max while free, the
    /// free θ̈ pointing into the stop while held; 1 where inactive.
    pub fn indicators_at(&self, x: &[f64; 2]) -> [f64; 3] {
        let stop = self.values[THETA_MAX as usize];
        match (stop > 0.0, self.held) {
            (false, _) => [1.0; 3],
            (true, 0) => [stop - x[1], x[1] + stop, 1.0],
            (true, side) => [1.0, 1.0, f64::from(side) * self.free_acceleration(x)],
        }
    }

    /// [`PendulumInstance::indicators_at`] the current state.
    pub fn event_indicators(&self) -> [f64; 3] {
        self.indicators_at(&self.x)
    }

    /// The test-only time event still to come, s.
    pub fn next_time_event(&self) -> Option<f64> {
        let at = self.values[KICK_AT as usize];
        (cfg!(fault_injection) && at > 0.0 && !self.kicked).then_some(at)
    }

    /// Fault injection: the test-only FMU ends its host, by `exit(3)` or SIGSEGV, in a step
    /// that ends after `exit_at` or `crash_at`.
    fn end_host_if_due(&self, step_end: f64) {
        let due = |at: f64| cfg!(fault_injection) && at > 0.0 && step_end > at + 1e-12;
        if due(self.values[EXIT_AT as usize]) {
            std::process::exit(3);
        }
        if due(self.values[CRASH_AT as usize]) {
            extern "C" {
                fn raise(signal: i32) -> i32;
            }
            const SIGSEGV: i32 = 11;
            // SAFETY: raise(3) takes any signal number; the default action ends the process.
            unsafe { raise(SIGSEGV) };
        }
    }

    /// The event at the current time and state: the kick when due, a release from a stop, a
    /// rebound (θ̇ → −e θ̇) or a hold at a stop reached. True when the states changed.
    pub fn update_discrete_states(&mut self) -> bool {
        let mut changed = false;
        if let Some(at) = self.next_time_event() {
            if self.time >= at - EVENT_TOLERANCE_S {
                self.x[0] += self.values[KICK as usize];
                self.kicked = true;
                changed = true;
            }
        }
        let stop = self.values[THETA_MAX as usize];
        if stop <= 0.0 {
            return changed;
        }
        if self.held != 0 {
            if f64::from(self.held) * self.free_acceleration(&self.x) <= 0.0 {
                self.held = 0;
            }
            return changed;
        }
        let side: i8 = match (self.x[1], self.x[0]) {
            (theta, speed) if theta >= stop && speed > 0.0 => 1,
            (theta, speed) if theta <= -stop && speed < 0.0 => -1,
            _ => return changed,
        };
        let rebound = -self.values[RESTITUTION as usize] * self.x[0];
        // Just inside the stop, so the indicator is back above 0: leaving it is no new event.
        self.x[1] = f64::from(side) * stop * (1.0 - 4.0 * f64::EPSILON);
        self.x[0] = rebound;
        if rebound.abs() < HOLD_SPEED && f64::from(side) * self.free_acceleration(&self.x) > 0.0 {
            self.x[0] = 0.0;
            self.held = side;
        }
        true
    }

    /// Advances from `time` by `h` with the input held, in RK4 steps no longer than `step`.
    pub fn do_step(&mut self, current: f64, h: f64) -> Result<(), Refusal> {
        if self.phase != Phase::Stepping {
            return Err(Refusal::BadStep("not initialized".into()));
        }
        if h.is_nan() || h <= 0.0 || h.is_infinite() {
            return Err(Refusal::BadStep(format!(
                "communication step {h} must be positive"
            )));
        }
        if (current - self.time).abs() > 1e-9 * current.abs().max(1.0) {
            return Err(Refusal::BadStep(format!(
                "currentCommunicationPoint {current} is not the FMU's time {}",
                self.time
            )));
        }
        let hang_at = self.values[HANG_AT as usize];
        if cfg!(fault_injection) && hang_at > 0.0 && current + h > hang_at + 1e-12 {
            loop {
                std::thread::sleep(std::time::Duration::from_secs(1));
            }
        }
        self.end_host_if_due(current + h);
        let fail_at = self.values[FAIL_AT as usize];
        if cfg!(fault_injection) && fail_at > 0.0 && current + h > fail_at + 1e-12 {
            return Err(Refusal::BadStep(format!(
                "fault injected by fail_at = {fail_at} s"
            )));
        }
        let step = self.values[STEP as usize];
        let substeps = if step > 0.0 {
            (h / step - 1e-9).ceil().max(1.0) as u32
        } else {
            1
        };
        if self.rk.substeps() != substeps {
            self.rk = Rk4::new(substeps);
        }
        if self.values[THETA_MAX as usize] > 0.0 || self.next_time_event().is_some() {
            self.advance_with_events(current, h, substeps);
        } else {
            let plant = self.pendulum();
            let u = self.values[U as usize];
            self.rk.advance(&plant, current, &mut self.x, &[u], h);
        }
        self.time = current + h;
        Ok(())
    }

    /// Co-Simulation with events: each RK4 sub-step is cut at a time event and at a state
    /// event, located by bisection to within [`EVENT_TOLERANCE_S`], and the event handled there.
    fn advance_with_events(&mut self, t0: f64, h: f64, substeps: u32) {
        self.update_discrete_states();
        let step = h / f64::from(substeps);
        let mut rk = Rk4::new(1);
        let u = [self.values[U as usize]];
        for s in 0..substeps {
            let end = t0 + step * f64::from(s + 1);
            let mut t = t0 + step * f64::from(s);
            // Each round ends at `end` or at an event: a bounded number per sub-step, since a
            // hold ends the bouncing.
            for _ in 0..10_000 {
                if t >= end {
                    break;
                }
                let time_event = self.next_time_event().filter(|&at| at > t && at < end);
                let (start, before, plant) = (self.x, self.event_indicators(), self.stopped());
                let mut advanced = |len: f64| {
                    let mut x = start;
                    rk.advance(&plant, t, &mut x, &u, len);
                    x
                };
                let mut len = time_event.unwrap_or(end) - t;
                let mut x = advanced(len);
                let state_event = crossed(&before, &self.indicators_at(&x));
                if state_event {
                    len = locate(len, EVENT_TOLERANCE_S, |l| {
                        Ok::<_, ()>(crossed(&before, &self.indicators_at(&advanced(l))))
                    })
                    .unwrap_or(len);
                    x = advanced(len);
                }
                self.x = x;
                t = match (state_event, time_event) {
                    (false, None) => end,
                    (false, Some(at)) => at,
                    (true, _) => t + len,
                };
                self.time = t;
                self.update_discrete_states();
            }
        }
    }

    /// The instance's state, for FMU-state get.
    pub fn snapshot(&self) -> Snapshot {
        Snapshot {
            values: self.values,
            time: self.time,
            x: self.x,
            held: self.held,
            kicked: self.kicked,
            phase: self.phase,
        }
    }

    /// Restores a snapshot.
    pub fn restore(&mut self, s: &Snapshot) {
        self.values = s.values;
        self.time = s.time;
        self.x = s.x;
        self.held = s.held;
        self.kicked = s.kicked;
        self.phase = s.phase;
    }

    /// Back to the start values (fmi2Reset, fmi3Reset).
    pub fn reset(&mut self) {
        *self = Self::new(&self.name);
    }
}

impl Snapshot {
    /// Length of the serialized form: the values, time and state as f64, then the held,
    /// kicked and phase bytes.
    pub const BYTES: usize = 8 * (COUNT + 1 + 2) + 3;

    /// The serialized form.
    pub fn to_bytes(&self) -> Vec<u8> {
        let mut out = Vec::with_capacity(Self::BYTES);
        for v in self
            .values
            .iter()
            .chain([self.time].iter())
            .chain(self.x.iter())
        {
            out.extend_from_slice(&v.to_le_bytes());
        }
        out.extend_from_slice(&[self.held as u8, u8::from(self.kicked), self.phase as u8]);
        out
    }

    /// A snapshot from its serialized form; None for bytes of another length or phase.
    pub fn from_bytes(bytes: &[u8]) -> Option<Self> {
        if bytes.len() != Self::BYTES {
            return None;
        }
        let f = |i: usize| f64::from_le_bytes(bytes[8 * i..8 * i + 8].try_into().expect("8 bytes"));
        let mut values = [0.0; COUNT];
        for (i, v) in values.iter_mut().enumerate() {
            *v = f(i);
        }
        let held = match bytes[Self::BYTES - 3] as i8 {
            h @ -1..=1 => h,
            _ => return None,
        };
        let kicked = match bytes[Self::BYTES - 2] {
            0 => false,
            1 => true,
            _ => return None,
        };
        let phase = match bytes[Self::BYTES - 1] {
            0 => Phase::Instantiated,
            1 => Phase::Initialization,
            2 => Phase::Stepping,
            3 => Phase::Terminated,
            _ => return None,
        };
        Some(Self {
            values,
            time: f(COUNT),
            x: [f(COUNT + 1), f(COUNT + 2)],
            held,
            kicked,
            phase,
        })
    }
}

/// The pendulum against its end stops: held at one, it stays there (θ̇ = θ̈ = 0).
struct Stopped {
    pendulum: Pendulum,
    held: bool,
}

impl Plant for Stopped {
    fn states(&self) -> usize {
        2
    }
    fn inputs(&self) -> usize {
        1
    }
    fn state_names(&self) -> &[&'static str] {
        self.pendulum.state_names()
    }
    fn derivatives(&self, t: f64, x: &[f64], u: &[f64], dx: &mut [f64]) {
        if self.held {
            dx.fill(0.0);
        } else {
            self.pendulum.derivatives(t, x, u, dx);
        }
    }
}
