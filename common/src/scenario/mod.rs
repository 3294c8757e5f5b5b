//! Scenario files: plant, controller, run and margin-search settings, read from TOML.
//!
//! Built-in names (`pendulum`, `msd`) resolve to the files shipped in `scenarios/`; anything else
//! is a path. Unknown keys are errors, and every error names the file, the key and what was
//! expected.

use std::path::Path;

use serde::Deserialize;

mod controller_fmu;
mod validate;

pub use controller_fmu::{
    live_call_limit_s, ControllerFmuSpec, CALL_LIMIT_RANGE_S, DEFAULT_CALL_LIMIT_S,
};

/// Built-in scenarios: name and file text (the shipped `scenarios/*.toml`).
pub const BUILTINS: &[(&str, &str)] = &[
    ("pendulum", include_str!("../../../scenarios/pendulum.toml")),
    (
        "pendulum-ls",
        include_str!("../../../scenarios/pendulum-ls.toml"),
    ),
    ("msd", include_str!("../../../scenarios/msd.toml")),
    (
        "pendulum-fmu",
        include_str!("../../../scenarios/pendulum-fmu.toml"),
    ),
    (
        "pendulum-heavy",
        include_str!("../../../scenarios/pendulum-heavy.toml"),
    ),
    (
        "pendulum-fmu3",
        include_str!("../../../scenarios/pendulum-fmu3.toml"),
    ),
    ("rig", include_str!("../../../scenarios/rig.toml")),
    ("rig-fmu", include_str!("../../../scenarios/rig-fmu.toml")),
];

/// Why a scenario cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum ScenarioError {
    #[error("scenario `{name}` is neither a built-in ({builtins}) nor a readable file: {source}")]
    /// Neither a built-in name nor a readable file.
    NotFound {
        /// The name or path given.
        name: String,
        /// The built-in names.
        builtins: String,
        /// Why the file could not be read.
        source: std::io::Error,
    },
    /// Not valid TOML for a scenario.
    #[error("{file}: {message}")]
    Parse {
        /// The file (or built-in name).
        file: String,
        /// The TOML parser's message, naming the key.
        message: String,
    },
    #[error("{file}: key `{key}`: expected {expected}")]
    /// A key's value is outside its documented range, or keys disagree.
    Invalid {
        /// The file (or built-in name).
        file: String,
        /// The dotted key, e.g. `plant.b`.
        key: String,
        /// What was expected, and what was given.
        expected: String,
    },
}

#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
/// One scenario file: plant, controller, run settings, and what is checked.
pub struct Scenario {
    /// The name reports and run folders carry.
    pub name: String,
    #[serde(default)]
    /// One line for reports.
    pub description: String,
    /// The plant `[plant]`.
    pub plant: PlantSpec,
    /// The closed loop; absent for a plant checked open loop only.
    #[serde(default)]
    pub controller: Option<ControllerSpec>,
    /// Period, duration, initial state `[run]`.
    pub run: RunSpec,
    #[serde(default)]
    /// The tracking reference `[reference]` (none: regulation).
    pub reference: Option<ReferenceSpec>,
    /// The delay-margin search (needed for the delay budget of closed-loop runs).
    #[serde(default)]
    pub margin: Option<MarginSpec>,
    /// The input of an open-loop run (`hil run --open-loop`).
    #[serde(default)]
    pub open_loop: Option<OpenLoopSpec>,
    /// A rig-like sensor on one state: encoder quantization and seeded Gaussian noise.
    #[serde(default)]
    pub sensor: Option<SensorSpec>,
    /// Stage 1 of the rig experiment (thesis 3.2): energy-pumping swing-up from hanging.
    #[serde(default)]
    pub swing_up: Option<SwingUpSpec>,
    /// A controller from outside the project, linear state feedback u = −K x: its gain, for the
    /// analytic delay margin of `hil run --controller-cmd` (docs/wire.md).
    #[serde(default)]
    pub external: Option<ExternalSpec>,
    /// Where the scenario came from, for messages.
    #[serde(skip)]
    pub source: String,
    /// SHA-256 of the scenario's text, hex: what a budget file is tied to.
    #[serde(skip)]
    pub sha256: String,
}

pub use hil_core::fmu_choice::{FmuInterface, MeSolver};

/// `[external]`: what the bench knows of a foreign controller.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ExternalSpec {
    /// The state-feedback gain K of u = −K x, one entry per state, in the state order.
    pub gain: Vec<f64>,
}

#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(tag = "model", rename_all = "kebab-case")]
/// The plant a scenario runs, by `model`.
pub enum PlantSpec {
    /// θ̈ = a sin θ − c θ̇ + b sat(u), eq. (21)-(22).
    Pendulum(PendulumSpec),
    /// ẍ = −c3 ẋ³ − k1 x − k3 x³ + u, Example 1.
    Msd(MsdSpec),
    /// An FMI 2.0 or 3.0 Co-Simulation FMU, loaded through the FMI ABI.
    Fmu(FmuSpec),
}

fn default_event_tolerance() -> f64 {
    1e-10
}

/// An FMU plant and how the controller's signals map to its variables.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FmuSpec {
    /// The .fmu file; `${fmu_dir}` is where `hil fmu build` packs (target/fmu), a relative path
    /// is taken from the scenario file's folder.
    pub path: String,
    /// Output variables holding the controller's states, in its order.
    pub states: Vec<String>,
    /// Output variables holding each state's derivative; "" estimates it by a backward finite
    /// difference over the last period (reported).
    pub derivatives: Vec<String>,
    /// The input variable the command drives ("" for an FMU without inputs, open loop only).
    #[serde(default)]
    pub input: String,
    /// Which interface to run: `co-simulation`, `model-exchange` (plant-sim's RK4 with
    /// `run.substeps`), or `auto` (Co-Simulation if the FMU has it).
    #[serde(default)]
    pub interface: FmuInterface,
    /// Model Exchange: `rk4` (default) or `euler`, with `run.substeps` steps per period.
    #[serde(default)]
    pub solver: MeSolver,
    /// Model Exchange: a state event is handled at most this long after its crossing, s, in
    /// [1e-15, 1e-3]; default 1e-10.
    #[serde(default = "default_event_tolerance")]
    pub event_tolerance_s: f64,
    /// Variables (parameters or start values) that take `run.initial_state`, one per state.
    #[serde(default)]
    pub initial_state: Vec<String>,
    /// Values set before initialization, by variable name.
    #[serde(default)]
    pub parameters: std::collections::BTreeMap<String, f64>,
    /// A native scenario of the same plant, for the delay budget and any least-squares
    /// excitation (the controller itself only sees the FMU).
    pub twin: String,
}

#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
/// The planetary inverted pendulum, `model = "pendulum"`.
pub struct PendulumSpec {
    /// Gravity term a (s⁻²) of eq. (22); give a and b, or `physical`.
    pub a: Option<f64>,
    /// Input gain b of eq. (22); on the rig-like plant the voltage gain k_v (rad/s² per volt).
    #[serde(alias = "k_v")]
    pub b: Option<f64>,
    /// Eq. (21) parameters instead of a and b.
    pub physical: Option<PhysicalSpec>,
    /// Viscous friction c (s⁻¹).
    #[serde(default)]
    pub friction: f64,
    /// Input saturation |u| ≤ u_max (`v_max` on the rig-like plant).
    #[serde(alias = "v_max")]
    pub u_max: Option<f64>,
}

/// What the controller measures of a state: the rig's encoder (thesis 3.4). Only `state` is
/// measured; the controller estimates the others (`[controller.estimator]`).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SensorSpec {
    /// Index of the measured state (the pendulum's θ is state 1).
    pub state: usize,
    /// Encoder counts per revolution; 0 measures without quantization.
    #[serde(default)]
    pub encoder_counts: u32,
    /// Standard deviation of additive Gaussian noise, in the state's unit.
    #[serde(default)]
    pub noise_std: f64,
    /// Noise seed: the same seed repeats the same run.
    #[serde(default = "default_seed")]
    pub seed: u64,
}

fn default_seed() -> u64 {
    1
}

impl SensorSpec {
    /// The same single measured state, without quantization or noise (for small-signal runs).
    pub fn ideal(&self) -> Self {
        Self {
            encoder_counts: 0,
            noise_std: 0.0,
            ..self.clone()
        }
    }
}

/// Energy-pumping swing-up, SPEC 3: V = V_max·sign(θ̇) while E = ½θ̇² + â(cos θ − 1) < E*,
/// E* = â(cos θ_arrive − 1) (0 by default: upright energy).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SwingUpSpec {
    /// Pump amplitude (volts); the plant saturates beyond its own `v_max`.
    pub v_max: f64,
    /// Stage 2 takes over once |θ| is below this.
    #[serde(default = "default_handover")]
    pub handover_deg: f64,
    /// The pump stops at the energy of rest this far from upright (0: upright energy).
    #[serde(default)]
    pub arrive_deg: f64,
    /// Stage 1 that has not reached the hand-over window by then ends the run.
    #[serde(default = "default_swing_limit")]
    pub time_limit_s: f64,
    /// Index of the angle (from upright) and of its rate.
    #[serde(default = "one_usize")]
    pub angle_state: usize,
    #[serde(default)]
    /// Index of the angular rate.
    pub rate_state: usize,
}

fn default_handover() -> f64 {
    10.0
}
fn default_swing_limit() -> f64 {
    20.0
}
fn one_usize() -> usize {
    1
}

#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
/// Eq. (21)'s physical parameters, `[plant.physical]`.
pub struct PhysicalSpec {
    /// Pendulum mass m0 (kg).
    pub m0: f64,
    /// Planetary gear mass m1 (kg).
    pub m1: f64,
    /// Planetary gear radius r1 (m).
    pub r1: f64,
    /// Fixed-star gear radius r2 (m).
    pub r2: f64,
    /// Pendulum length l (m).
    pub l: f64,
    /// Planetary gear inertia I1 (kg·m²).
    pub i1: f64,
    /// Fixed-star gear inertia I2 (kg·m²).
    pub i2: f64,
    /// Defaults to −r2/r1.
    pub e: Option<f64>,
    #[serde(default = "default_g")]
    /// Gravity (m/s²), 9.8 by default.
    pub g: f64,
}

fn default_g() -> f64 {
    9.8
}

impl PhysicalSpec {
    /// The eq. (21) parameters, e = −r2/r1 unless given.
    pub fn parameters(&self) -> plant_models::PhysicalParameters {
        plant_models::PhysicalParameters {
            m0: self.m0,
            m1: self.m1,
            r1: self.r1,
            r2: self.r2,
            l: self.l,
            i1: self.i1,
            i2: self.i2,
            e: self.e.unwrap_or(-self.r2 / self.r1),
            g: self.g,
        }
    }
}

#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
/// The mass-spring-damper of Example 1, `model = "msd"`.
pub struct MsdSpec {
    #[serde(default = "msd_c3")]
    /// c3 of −c3 ẋ³.
    pub damping_cubic: f64,
    #[serde(default = "msd_k1")]
    /// k1 of −k1 x.
    pub stiffness: f64,
    #[serde(default = "msd_k3")]
    /// k3 of −k3 x³.
    pub stiffness_cubic: f64,
}

fn msd_c3() -> f64 {
    0.1
}
fn msd_k1() -> f64 {
    0.02
}
fn msd_k3() -> f64 {
    0.67
}

#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
/// The controller `[controller]`: poles, operating points, W(0) and training.
pub struct ControllerSpec {
    /// Desired real closed-loop poles.
    pub poles: Vec<f64>,
    /// Complex-conjugate pole pairs as [re, im].
    #[serde(default)]
    pub pole_pairs: Vec<[f64; 2]>,
    /// Nominal operating points, one list per state (premise variables are the states).
    pub operating_points: Vec<Vec<f64>>,
    /// Known derivative-chain rows as [row, state]: ẋ_row = x_state exactly.
    #[serde(default)]
    pub kinematic: Vec<[usize; 2]>,
    /// Where W(0) comes from.
    pub initial: InitialSpec,
    /// Retrain when ‖ε‖ exceeds this.
    #[serde(default)]
    pub threshold: f64,
    /// ... and ‖[x; u]‖ exceeds this (a dead zone against measurement noise; 0: the thesis).
    #[serde(default)]
    pub min_regressor_norm: f64,
    /// Retraining period in samples (the pulse generator).
    #[serde(default = "one")]
    pub train_every: u32,
    /// Relative-change threshold e2 of the training iteration.
    #[serde(default = "default_e2")]
    pub e2: f64,
    #[serde(default = "default_iterations")]
    /// Training iterations per sample at most.
    pub max_iterations: usize,
    #[serde(default)]
    /// The training step: uniform (eq. 20) or membership-weighted.
    pub step_weighting: StepWeightingSpec,
    #[serde(default)]
    /// Which input the training pairs with ẋ.
    pub train_input: TrainInputSpec,
    /// False freezes W(0).
    #[serde(default = "yes")]
    pub adapt: bool,
    /// Command limit |u| ≤ u_limit.
    pub u_limit: Option<f64>,
    /// Estimate the unmeasured states from the `[sensor]` state.
    #[serde(default)]
    pub estimator: Option<EstimatorSpec>,
    /// A controller FMU in the FNN's place (`fmu = "path"` or a `[controller.fmu]` table); the
    /// FNN fields above still design the offline baseline.
    #[serde(default, deserialize_with = "controller_fmu::either")]
    pub fmu: Option<ControllerFmuSpec>,
}

/// Fading-memory (critically damped α-β-γ) estimator of position, rate and acceleration.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EstimatorSpec {
    /// Bandwidth ω of the triple pole e^(−ωh): higher follows faster and passes more noise.
    pub bandwidth_rad_s: f64,
}

fn one() -> u32 {
    1
}
fn yes() -> bool {
    true
}
fn default_e2() -> f64 {
    1e-6
}
fn default_iterations() -> usize {
    4
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "kebab-case")]
/// `controller.step_weighting`.
pub enum StepWeightingSpec {
    #[default]
    /// Eq. (20)'s one step for every rule.
    Uniform,
    /// Each rule's step weighted by its membership (∂J/∂W_i).
    Membership,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "kebab-case")]
/// `controller.train_input`.
pub enum TrainInputSpec {
    #[default]
    /// The input the plant reports it applied.
    Applied,
    /// The controller's own last command.
    Commanded,
}

#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(rename_all = "kebab-case", deny_unknown_fields)]
/// `controller.initial`: a table, or least squares from an experiment.
pub enum InitialSpec {
    /// W_i(0) per rule, rows as in Table 3-1 (n rows of Aᵀ, then Bᵀ).
    Table(Vec<Vec<Vec<f64>>>),
    /// μ-weighted least squares from an open-loop excitation of the plant.
    LeastSquares(ExcitationSpec),
    /// Least squares from the rig's step experiment (thesis 3.4): ±volts steps applied as the
    /// falling pendulum passes each trigger angle, rates from the measured angle.
    Steps(StepSpec),
}

/// The step experiment of thesis 3.4.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StepSpec {
    /// Step amplitude; each trigger is run with +volts and −volts.
    pub volts: f64,
    /// The step is applied as |θ| passes each of these angles, on both sides of upright.
    #[serde(default = "default_triggers")]
    pub trigger_deg: Vec<f64>,
    /// The pendulum is released at rest this much nearer upright than the trigger.
    #[serde(default = "default_release_before")]
    pub release_before_deg: f64,
    /// Seconds recorded after each step (the record also ends when |θ| > `bound_deg`).
    pub window_s: f64,
    #[serde(default = "default_step_bound")]
    /// A step record also ends when |θ| exceeds this, degrees.
    pub bound_deg: f64,
    /// Half-width (samples) of the local quadratic fit that differentiates the measured angle.
    #[serde(default = "default_half_width")]
    pub smoothing_half_width: usize,
}

fn default_triggers() -> Vec<f64> {
    vec![10.0, 15.0, 20.0]
}
fn default_release_before() -> f64 {
    5.0
}
fn default_step_bound() -> f64 {
    40.0
}
fn default_half_width() -> usize {
    10
}

#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
/// The sine excitation of `initial.least-squares`.
pub struct ExcitationSpec {
    /// u(t) = amplitude · sin(omega t).
    pub amplitude: f64,
    #[serde(default = "unit_omega")]
    /// omega, rad/s.
    pub omega_rad_s: f64,
    /// Seconds of excitation.
    pub duration_s: f64,
    /// The plant's state at the start of the excitation.
    pub initial_state: Vec<f64>,
    /// Stop collecting once any |x_j| exceeds this bound (an unstable plant leaves the region).
    #[serde(default)]
    pub state_bound: Vec<f64>,
}

fn unit_omega() -> f64 {
    1.0
}

#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
/// `[run]`: the loop's timing and start.
pub struct RunSpec {
    #[serde(default = "default_period")]
    /// Sample period h, s.
    pub period_s: f64,
    /// The longest one plant call (an FMU's doStep, derivatives, instantiation) may take, s
    /// (default: 10 periods but at least 1 s in real time, 10 s otherwise; at most 3600).
    #[serde(default)]
    pub call_timeout_s: Option<f64>,
    /// Run length, s.
    pub duration_s: f64,
    /// x(0).
    pub initial_state: Vec<f64>,
    /// RK4 sub-steps per period.
    #[serde(default = "one")]
    pub substeps: u32,
    /// A regulation run "stabilized" when, over its last `settle_window_s`, every |x_j| divided
    /// by its largest operating point stays below this.
    #[serde(default = "default_settle_tolerance")]
    pub settle_tolerance: f64,
    #[serde(default = "default_settle_window")]
    /// The window the settling check looks at, s.
    pub settle_window_s: f64,
}

fn default_settle_tolerance() -> f64 {
    0.05
}
fn default_settle_window() -> f64 {
    1.0
}

fn default_period() -> f64 {
    0.001
}

/// The input of an open-loop run: held at `offset`, a step of `amplitude` at `at_s`, or
/// `offset + amplitude · sin(omega t)`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OpenLoopSpec {
    #[serde(default)]
    /// Hold, step or sine.
    pub signal: OpenLoopSignal,
    #[serde(default)]
    /// The held value.
    pub offset: f64,
    #[serde(default)]
    /// The step's height, or the sine's amplitude.
    pub amplitude: f64,
    #[serde(default)]
    /// The step's time, s.
    pub at_s: f64,
    #[serde(default = "unit_omega")]
    /// The sine's omega, rad/s.
    pub omega_rad_s: f64,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "kebab-case")]
/// `open_loop.signal`.
pub enum OpenLoopSignal {
    #[default]
    /// u = offset.
    Hold,
    /// u = offset, plus amplitude from `at_s` on.
    Step,
    /// u = offset + amplitude · sin(omega t).
    Sine,
}

impl OpenLoopSpec {
    /// u(t).
    pub fn at(&self, t: f64) -> f64 {
        match self.signal {
            OpenLoopSignal::Hold => self.offset,
            OpenLoopSignal::Step => self.offset + if t >= self.at_s { self.amplitude } else { 0.0 },
            OpenLoopSignal::Sine => self.offset + self.amplitude * (self.omega_rad_s * t).sin(),
        }
    }
}

/// r(t) = amplitude · sin(omega t) on one state, its derivative on another.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ReferenceSpec {
    #[serde(default = "unit")]
    /// Amplitude of r(t).
    pub amplitude: f64,
    #[serde(default = "unit_omega")]
    /// omega, rad/s.
    pub omega_rad_s: f64,
    /// The state that follows r.
    pub position_state: usize,
    /// The state that follows ṙ.
    pub velocity_state: usize,
    /// RMS tracking error window [from, to] in seconds for the summary.
    #[serde(default)]
    pub error_window_s: Option<[f64; 2]>,
    /// A run "tracks" when that RMS error is at most this.
    #[serde(default = "default_tracking_tolerance")]
    pub tolerance: f64,
}

fn default_tracking_tolerance() -> f64 {
    0.02
}

fn unit() -> f64 {
    1.0
}

#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
/// `[margin]`: the delay-margin search.
pub struct MarginSpec {
    /// Small state the equilibrium is perturbed by for the small-signal stability test.
    pub perturbation: Vec<f64>,
    /// Simulated seconds of each small-signal run.
    #[serde(default = "default_horizon")]
    pub horizon_s: f64,
    /// Bisection stops when the bracket is this narrow.
    #[serde(default = "default_tolerance")]
    pub tolerance_s: f64,
    /// Upper end of the first bracket (doubled until unstable).
    pub search_max_s: f64,
    /// The thesis's last stable and first unstable delays (simulation).
    pub thesis_stable_s: Option<f64>,
    /// See `thesis_stable_s`.
    pub thesis_unstable_s: Option<f64>,
}

fn default_horizon() -> f64 {
    200.0
}
fn default_tolerance() -> f64 {
    1e-5
}

/// The dotted key of the first NaN or infinite number in `table` (TOML writes them `nan`, `inf`).
fn first_non_finite(table: &toml::Table, prefix: &str) -> Option<(String, f64)> {
    table.iter().find_map(|(name, value)| {
        let key = if prefix.is_empty() {
            name.clone()
        } else {
            format!("{prefix}.{name}")
        };
        non_finite_in(value, key)
    })
}

fn non_finite_in(value: &toml::Value, key: String) -> Option<(String, f64)> {
    match value {
        toml::Value::Float(v) if !v.is_finite() => Some((key, *v)),
        toml::Value::Table(t) => first_non_finite(t, &key),
        toml::Value::Array(items) => items
            .iter()
            .enumerate()
            .find_map(|(i, item)| non_finite_in(item, format!("{key}[{i}]"))),
        _ => None,
    }
}

/// SHA-256 of `bytes`, lower-case hex.
pub fn sha256_hex(bytes: &[u8]) -> String {
    use sha2::Digest;
    sha2::Sha256::digest(bytes)
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

/// True for a number > 0 (false for NaN).
fn is_positive(v: f64) -> bool {
    v > 0.0
}

/// True for a number < 0 (false for NaN).
fn is_negative(v: f64) -> bool {
    v < 0.0
}

impl Scenario {
    /// Resolves a built-in name or reads a file.
    pub fn load(name_or_path: &str) -> Result<Self, ScenarioError> {
        if let Some((name, text)) = BUILTINS.iter().find(|(name, _)| *name == name_or_path) {
            return Self::parse(
                text,
                &format!("built-in scenario `{name}` (scenarios/{name}.toml)"),
            );
        }
        let text = std::fs::read_to_string(Path::new(name_or_path)).map_err(|source| {
            ScenarioError::NotFound {
                name: name_or_path.to_owned(),
                builtins: BUILTINS
                    .iter()
                    .map(|(n, _)| *n)
                    .collect::<Vec<_>>()
                    .join(", "),
                source,
            }
        })?;
        Self::parse(&text, name_or_path)
    }

    /// Parses and validates scenario text; `file` names it in errors.
    pub fn parse(text: &str, file: &str) -> Result<Self, ScenarioError> {
        let parse_error = |e: toml::de::Error| ScenarioError::Parse {
            file: file.to_owned(),
            message: e.to_string().trim_end().to_owned(),
        };
        let table: toml::Table = toml::from_str(text).map_err(parse_error)?;
        if let Some((key, value)) = first_non_finite(&table, "") {
            return Err(ScenarioError::Invalid {
                file: file.to_owned(),
                key,
                expected: format!("a finite number, got {value}"),
            });
        }
        let mut scenario: Scenario = toml::from_str(text).map_err(parse_error)?;
        scenario.source = file.to_owned();
        scenario.sha256 = sha256_hex(text.as_bytes());
        scenario.validate()?;
        Ok(scenario)
    }

    fn invalid(&self, key: impl Into<String>, expected: impl Into<String>) -> ScenarioError {
        ScenarioError::Invalid {
            file: self.source.clone(),
            key: key.into(),
            expected: expected.into(),
        }
    }

    fn bounds(&self, e: crate::bounds::BoundsError) -> ScenarioError {
        self.invalid(e.key, format!("{}, got {}", e.expected, e.got))
    }

    /// State count the plant implies.
    pub fn states(&self) -> usize {
        match &self.plant {
            PlantSpec::Pendulum(_) | PlantSpec::Msd(_) => 2,
            PlantSpec::Fmu(f) => f.states.len(),
        }
    }
}

#[cfg(test)]
mod tests;
