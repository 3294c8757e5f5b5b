//! The variable table both ABIs read and write through, and from which both
//! modelDescription.xml files are generated: value references, causality, units, start values.

/// PendulumCausality of a variable.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PendulumCausality {
    /// The simulation time.
    Independent,
    /// Set before initialization.
    Parameter,
    /// Set between steps.
    Input,
    /// Read after each step.
    Output,
    /// Computed inside the model (the event indicators).
    Local,
}

/// One model variable: the single source of the modelDescription and of get/set.
#[derive(Debug, Clone, Copy)]
pub struct PendulumVariable {
    /// Name in modelDescription.xml.
    pub name: &'static str,
    /// Value reference.
    pub value_reference: u32,
    /// What the variable is to the importer.
    pub causality: PendulumCausality,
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
/// The end stops at ±θ_max, rad (0: none).
pub const THETA_MAX: u32 = 12;
/// Coefficient of restitution at the stops, 0 to 1.
pub const RESTITUTION: u32 = 13;
/// Event indicator θ_max − θ (the upper stop).
pub const STOP_UPPER: u32 = 14;
/// Event indicator θ + θ_max (the lower stop).
pub const STOP_LOWER: u32 = 15;
/// Event indicator of the release from a stop: the free θ̈ pointing into it.
pub const STOP_RELEASE: u32 = 16;
/// Fault injection: `doStep` fails from this time on (0: never). Only the test-only FMU
/// (`fmu/faulty`, built with `cfg(fault_injection)`) publishes and reads it, and the two below.
pub const FAIL_AT: u32 = 17;
/// Test-only time event: at this time θ̇ jumps by [`KICK`] (0: never).
pub const KICK_AT: u32 = 18;
/// Test-only: the jump of θ̇ at [`KICK_AT`], rad/s.
pub const KICK: u32 = 19;
/// Fault injection: `doStep` never returns from this time on (0: never), a hung FMU.
pub const HANG_AT: u32 = 20;
/// Fault injection: `doStep` calls `exit(3)` from this time on (0: never), an FMU that ends
/// its host.
pub const EXIT_AT: u32 = 21;
/// Fault injection: `doStep` raises SIGSEGV from this time on (0: never), a crashing FMU.
pub const CRASH_AT: u32 = 22;

/// How many of [`VARIABLES`] the public FMU publishes: all but the test hooks.
pub const PUBLIC_COUNT: usize = 17;

/// Every variable's slot in [`crate::model::PendulumInstance::values`].
pub const COUNT: usize = VARIABLES.len();

/// The event indicators, in their FMI order.
pub const INDICATORS: [u32; 3] = [STOP_UPPER, STOP_LOWER, STOP_RELEASE];

/// A rebound slower than this, rad/s, with the pendulum pushed into the stop, holds it there
/// (no endless chatter of ever smaller bounces).
pub const HOLD_SPEED: f64 = 1e-3;

/// How many of [`VARIABLES`] this build publishes.
pub const PUBLISHED: usize = if cfg!(fault_injection) {
    VARIABLES.len()
} else {
    PUBLIC_COUNT
};

/// The variables this build publishes, in value-reference order: the modelDescription's, and
/// the only ones get and set accept.
pub fn variables() -> &'static [PendulumVariable] {
    &VARIABLES[..PUBLISHED]
}

const fn var(
    name: &'static str,
    value_reference: u32,
    causality: PendulumCausality,
    start: Option<f64>,
    unit: &'static str,
    description: &'static str,
) -> PendulumVariable {
    PendulumVariable {
        name,
        value_reference,
        causality,
        start,
        unit,
        description,
    }
}

/// Every variable, in value-reference order; [`variables`] is what a build publishes.
pub const VARIABLES: [PendulumVariable; 23] = [
    var(
        "theta",
        THETA,
        PendulumCausality::Output,
        None,
        "rad",
        "pendulum angle from upright",
    ),
    var(
        "theta_dot",
        THETA_DOT,
        PendulumCausality::Output,
        None,
        "rad/s",
        "angular velocity",
    ),
    var(
        "theta_ddot",
        THETA_DDOT,
        PendulumCausality::Output,
        None,
        "rad/s2",
        "angular acceleration at the current input",
    ),
    var(
        "u",
        U,
        PendulumCausality::Input,
        Some(0.0),
        "N.m",
        "input: motor torque (eq. 22); volts for a rig-like b = k_v",
    ),
    var(
        "a",
        A,
        PendulumCausality::Parameter,
        Some(149.3003),
        "1/s2",
        "gravity term of eq. (22)",
    ),
    var(
        "b",
        B,
        PendulumCausality::Parameter,
        Some(2214.3),
        "rad/(N.m.s2)",
        "input gain of eq. (22) (k_v for volts)",
    ),
    var(
        "c",
        C,
        PendulumCausality::Parameter,
        Some(0.0),
        "1/s",
        "viscous friction",
    ),
    var(
        "u_max",
        U_MAX,
        PendulumCausality::Parameter,
        Some(0.0),
        "N.m",
        "input saturation |u| <= u_max (0: none)",
    ),
    var(
        "theta_start",
        THETA_START,
        PendulumCausality::Parameter,
        Some(0.0),
        "rad",
        "initial angle",
    ),
    var(
        "theta_dot_start",
        THETA_DOT_START,
        PendulumCausality::Parameter,
        Some(0.0),
        "rad/s",
        "initial angular velocity",
    ),
    var(
        "step",
        STEP,
        PendulumCausality::Parameter,
        Some(1e-3),
        "s",
        "largest internal RK4 step",
    ),
    var(
        "time",
        TIME,
        PendulumCausality::Independent,
        None,
        "s",
        "simulation time",
    ),
    var(
        "theta_max",
        THETA_MAX,
        PendulumCausality::Parameter,
        Some(0.0),
        "rad",
        "end stops at +-theta_max, state events (0: none)",
    ),
    var(
        "restitution",
        RESTITUTION,
        PendulumCausality::Parameter,
        Some(0.5),
        "1",
        "coefficient of restitution at the end stops, 0 to 1",
    ),
    var(
        "stop_upper",
        STOP_UPPER,
        PendulumCausality::Local,
        None,
        "rad",
        "event indicator theta_max - theta",
    ),
    var(
        "stop_lower",
        STOP_LOWER,
        PendulumCausality::Local,
        None,
        "rad",
        "event indicator theta + theta_max",
    ),
    var(
        "stop_release",
        STOP_RELEASE,
        PendulumCausality::Local,
        None,
        "rad/s2",
        "event indicator of the release from a stop",
    ),
    var(
        "fail_at",
        FAIL_AT,
        PendulumCausality::Parameter,
        Some(0.0),
        "s",
        "fault injection: doStep fails from this time on (0: never)",
    ),
    var(
        "kick_at",
        KICK_AT,
        PendulumCausality::Parameter,
        Some(0.0),
        "s",
        "test-only time event: theta_dot jumps by kick at this time (0: never)",
    ),
    var(
        "kick",
        KICK,
        PendulumCausality::Parameter,
        Some(0.0),
        "rad/s",
        "test-only: the jump of theta_dot at kick_at",
    ),
    var(
        "hang_at",
        HANG_AT,
        PendulumCausality::Parameter,
        Some(0.0),
        "s",
        "fault injection: doStep never returns from this time on (0: never)",
    ),
    var(
        "exit_at",
        EXIT_AT,
        PendulumCausality::Parameter,
        Some(0.0),
        "s",
        "fault injection: doStep calls exit(3) from this time on (0: never)",
    ),
    var(
        "crash_at",
        CRASH_AT,
        PendulumCausality::Parameter,
        Some(0.0),
        "s",
        "fault injection: doStep raises SIGSEGV from this time on (0: never)",
    ),
];
