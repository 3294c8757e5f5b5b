//! The variable table and the instance state both ABIs wrap.

use plant_models::{Pendulum, Plant, Rk4};

/// Causality of a variable.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Causality {
    /// The simulation time.
    Independent,
    /// Set before initialization.
    Parameter,
    /// Set between steps.
    Input,
    /// Read after each step.
    Output,
}

/// One model variable: the single source of the modelDescription and of get/set.
#[derive(Debug, Clone, Copy)]
pub struct Variable {
    /// Name in modelDescription.xml.
    pub name: &'static str,
    /// Value reference.
    pub value_reference: u32,
    /// What the variable is to the importer.
    pub causality: Causality,
    /// Start value, if any.
    pub start: Option<f64>,
    /// SI unit.
    pub unit: &'static str,
    /// One line for modelDescription.xml.
    pub description: &'static str,
}

/// θ, rad.
pub const THETA: u32 = 0;
/// θ̇, rad/s.
pub const THETA_DOT: u32 = 1;
/// θ̈, rad/s².
pub const THETA_DDOT: u32 = 2;
/// The input u.
pub const U: u32 = 3;
/// Gravity term a of eq. (22).
pub const A: u32 = 4;
/// Input gain b of eq. (22).
pub const B: u32 = 5;
/// Viscous friction c.
pub const C: u32 = 6;
/// Input saturation |u| ≤ u_max (0: none).
pub const U_MAX: u32 = 7;
/// θ(0).
pub const THETA_START: u32 = 8;
/// θ̇(0).
pub const THETA_DOT_START: u32 = 9;
/// Largest RK4 step inside a communication step, s.
pub const STEP: u32 = 10;
/// The simulation time, s.
pub const TIME: u32 = 11;
/// Fault injection: `doStep` fails from this time on (0: never). Only the test-only FMU
/// (`fmu/faulty`, built with `cfg(fault_injection)`) publishes and reads it.
pub const FAIL_AT: u32 = 12;

/// How many of [`VARIABLES`] the public FMU publishes: all but `fail_at`.
pub const PUBLIC_COUNT: usize = 12;

/// How many of [`VARIABLES`] this build publishes.
pub const PUBLISHED: usize = if cfg!(fault_injection) {
    VARIABLES.len()
} else {
    PUBLIC_COUNT
};

/// The variables this build publishes, in value-reference order: the modelDescription's, and
/// the only ones get and set accept.
pub fn variables() -> &'static [Variable] {
    &VARIABLES[..PUBLISHED]
}

const fn var(
    name: &'static str,
    value_reference: u32,
    causality: Causality,
    start: Option<f64>,
    unit: &'static str,
    description: &'static str,
) -> Variable {
    Variable {
        name,
        value_reference,
        causality,
        start,
        unit,
        description,
    }
}

/// Every variable, in value-reference order; [`variables`] is what a build publishes.
pub const VARIABLES: [Variable; 13] = [
    var(
        "theta",
        THETA,
        Causality::Output,
        None,
        "rad",
        "pendulum angle from upright",
    ),
    var(
        "theta_dot",
        THETA_DOT,
        Causality::Output,
        None,
        "rad/s",
        "angular velocity",
    ),
    var(
        "theta_ddot",
        THETA_DDOT,
        Causality::Output,
        None,
        "rad/s2",
        "angular acceleration at the current input",
    ),
    var(
        "u",
        U,
        Causality::Input,
        Some(0.0),
        "N.m",
        "input: motor torque (eq. 22); volts for a rig-like b = k_v",
    ),
    var(
        "a",
        A,
        Causality::Parameter,
        Some(149.3003),
        "1/s2",
        "gravity term of eq. (22)",
    ),
    var(
        "b",
        B,
        Causality::Parameter,
        Some(2214.3),
        "rad/(N.m.s2)",
        "input gain of eq. (22) (k_v for volts)",
    ),
    var(
        "c",
        C,
        Causality::Parameter,
        Some(0.0),
        "1/s",
        "viscous friction",
    ),
    var(
        "u_max",
        U_MAX,
        Causality::Parameter,
        Some(0.0),
        "N.m",
        "input saturation |u| <= u_max (0: none)",
    ),
    var(
        "theta_start",
        THETA_START,
        Causality::Parameter,
        Some(0.0),
        "rad",
        "initial angle",
    ),
    var(
        "theta_dot_start",
        THETA_DOT_START,
        Causality::Parameter,
        Some(0.0),
        "rad/s",
        "initial angular velocity",
    ),
    var(
        "step",
        STEP,
        Causality::Parameter,
        Some(1e-3),
        "s",
        "largest internal RK4 step",
    ),
    var(
        "time",
        TIME,
        Causality::Independent,
        None,
        "s",
        "simulation time",
    ),
    var(
        "fail_at",
        FAIL_AT,
        Causality::Parameter,
        Some(0.0),
        "s",
        "fault injection: doStep fails from this time on (0: never)",
    ),
];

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
    pub values: [f64; 13],
    /// Simulation time, s.
    pub time: f64,
    /// [θ̇, θ], as in the instance.
    pub x: [f64; 2],
    /// Where in the FMI state machine.
    pub phase: Phase,
}

/// One FMU instance.
#[derive(Debug, Clone)]
pub struct Instance {
    /// The instance name the importer gave.
    pub name: String,
    /// Parameter and input values by value reference (outputs are computed).
    pub values: [f64; 13],
    /// Simulation time, s.
    pub time: f64,
    /// [θ̇, θ], plant-sim's state order.
    pub x: [f64; 2],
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
}

impl std::fmt::Display for Refusal {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Refusal::UnknownReference(vr) => write!(f, "unknown value reference {vr}"),
            Refusal::NotSettable(name) => write!(f, "variable {name} cannot be set now"),
            Refusal::BadStep(why) => write!(f, "doStep refused: {why}"),
            Refusal::NotFinite(name) => write!(f, "{name} is not finite"),
        }
    }
}

impl Instance {
    /// An instance named `name`, at the start values.
    pub fn new(name: &str) -> Self {
        let mut values = [0.0; 13];
        for v in &VARIABLES {
            values[v.value_reference as usize] = v.start.unwrap_or(0.0);
        }
        Self {
            name: name.to_owned(),
            values,
            time: 0.0,
            x: [0.0; 2],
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
        self.x = [
            self.values[THETA_DOT_START as usize],
            self.values[THETA_START as usize],
        ];
        self.phase = Phase::Initialization;
    }

    /// Leaves initialization mode: the start values become the state.
    pub fn exit_initialization(&mut self) {
        self.x = [
            self.values[THETA_DOT_START as usize],
            self.values[THETA_START as usize],
        ];
        self.phase = Phase::Stepping;
    }

    /// The value of `vr`.
    pub fn get(&self, vr: u32) -> Result<f64, Refusal> {
        match vr {
            THETA => Ok(self.x[1]),
            THETA_DOT => Ok(self.x[0]),
            TIME => Ok(self.time),
            THETA_DDOT => {
                let mut dx = [0.0; 2];
                self.pendulum().derivatives(
                    self.time,
                    &self.x,
                    &[self.values[U as usize]],
                    &mut dx,
                );
                Ok(dx[0])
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
            Causality::Output | Causality::Independent => false,
            Causality::Input => true,
            Causality::Parameter => {
                matches!(self.phase, Phase::Instantiated | Phase::Initialization)
            }
        };
        if !allowed {
            return Err(Refusal::NotSettable(variable.name));
        }
        if !value.is_finite() {
            return Err(Refusal::NotFinite(variable.name));
        }
        self.values[vr as usize] = value;
        Ok(())
    }

    /// [`Instance::get`] for each value reference.
    pub fn get_many(&self, vrs: &[u32], values: &mut [f64]) -> Result<(), Refusal> {
        for (vr, value) in vrs.iter().zip(values.iter_mut()) {
            *value = self.get(*vr)?;
        }
        Ok(())
    }

    /// [`Instance::set`] for each value reference.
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

    /// Model Exchange: [θ̇, θ̈] at the current time, state and input, eq. (22).
    pub fn state_derivatives(&self) -> [f64; 2] {
        let mut dx = [0.0; 2];
        self.pendulum()
            .derivatives(self.time, &self.x, &[self.values[U as usize]], &mut dx);
        [dx[1], dx[0]]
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
        let plant = self.pendulum();
        let u = self.values[U as usize];
        self.rk.advance(&plant, current, &mut self.x, &[u], h);
        self.time = current + h;
        Ok(())
    }

    /// The instance's state, for FMU-state get.
    pub fn snapshot(&self) -> Snapshot {
        Snapshot {
            values: self.values,
            time: self.time,
            x: self.x,
            phase: self.phase,
        }
    }

    /// Restores a snapshot.
    pub fn restore(&mut self, s: &Snapshot) {
        self.values = s.values;
        self.time = s.time;
        self.x = s.x;
        self.phase = s.phase;
    }

    /// Back to the start values (fmi2Reset, fmi3Reset).
    pub fn reset(&mut self) {
        *self = Self::new(&self.name);
    }
}

impl Snapshot {
    /// Length of the serialized form: 16 values, then the phase byte.
    pub const BYTES: usize = 8 * (13 + 1 + 2) + 1;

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
        out.push(self.phase as u8);
        out
    }

    /// A snapshot from its serialized form; None for bytes of another length or phase.
    pub fn from_bytes(bytes: &[u8]) -> Option<Self> {
        if bytes.len() != Self::BYTES {
            return None;
        }
        let f = |i: usize| f64::from_le_bytes(bytes[8 * i..8 * i + 8].try_into().expect("8 bytes"));
        let mut values = [0.0; 13];
        for (i, v) in values.iter_mut().enumerate() {
            *v = f(i);
        }
        let phase = match bytes[Self::BYTES - 1] {
            0 => Phase::Instantiated,
            1 => Phase::Initialization,
            2 => Phase::Stepping,
            3 => Phase::Terminated,
            _ => return None,
        };
        Some(Self {
            values,
            time: f(12),
            x: [f(13), f(14)],
            phase,
        })
    }
}
