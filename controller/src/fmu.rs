//! A controller FMU in the controller's place ([`FmuController`]): each sample sets the mapped
//! inputs (states, derivatives, reference, time), steps the FMU over the period and reads `u`.
//! FMI 2.0 and 3.0 Co-Simulation, through the same importer as plant FMUs.

use std::path::{Path, PathBuf};

use fnn::{ControllerStats, LawError, LoopController, Observation};
use hil_common::scenario::{ControllerFmuSpec, FmuInterface};
use hil_fmu_import::model_description::{Causality, ModelDescription, VariableType};
use hil_fmu_import::watchdog::{CallWatchdog, Overrun};
use hil_fmu_import::StepError as FmuStepError;
use hil_fmu_import::{fmu_log, lookup, Backend, Integration, Kind, OpenError, VariableError};

/// The file the watchdog leaves in the run folder before it ends the process.
pub const WATCHDOG_FILE: &str = "controller-watchdog.txt";

/// The exit code of a process the watchdog ended (the bench's "peer lost").
pub const WATCHDOG_EXIT: i32 = 4;

/// The watched calls, by code.
const CALLS: &[&str] = &[
    "no call",
    "the controller FMU's setup and initialization",
    "the controller FMU's period (set the inputs, doStep, get u)",
];
const SETUP: u8 = 1;
const PERIOD: u8 = 2;

/// Most inputs a controller FMU is fed: states, derivatives, reference and time.
const MAX_FED: usize = 3 * hil_common::link::MAX_STATES + 1;

/// Why a controller FMU cannot take the controller's place.
#[derive(Debug, thiserror::Error)]
pub enum ControllerFmuError {
    /// The FMU cannot be opened.
    #[error(transparent)]
    Open(#[from] OpenError),
    /// A mapped variable is missing or of the wrong type or causality.
    #[error(transparent)]
    Variable(#[from] VariableError),
    /// The mapping does not fit the loop or the FMU.
    #[error("controller FMU {path}: {problem}")]
    Mapping {
        /// The FMU.
        path: String,
        /// What does not fit.
        problem: String,
    },
    /// Setting the parameters or initializing failed.
    #[error("controller FMU {path}: {call} failed: {detail}")]
    Call {
        /// The FMU.
        path: String,
        /// The FMI call.
        call: &'static str,
        /// Its status and what the FMU logged.
        detail: String,
    },
}

/// Which sample field feeds an FMU input.
#[derive(Debug, Clone, Copy)]
enum Feed {
    State(usize),
    Derivative(usize),
    Reference(usize),
    Applied,
    Time,
}

/// The value references a mapping names, checked.
struct Mapped {
    fed: Vec<(u32, Feed)>,
    output: u32,
    parameters: Vec<(u32, f64)>,
}

/// A controller FMU, stepped once per sample.
pub struct FmuController {
    backend: Box<dyn Backend>,
    path: String,
    states: usize,
    fed_refs: Vec<u32>,
    feeds: Vec<Feed>,
    values: [f64; MAX_FED],
    output: u32,
    period: f64,
    time: f64,
    last_u: f64,
    stats: ControllerStats,
    failed: Option<String>,
    watchdog: CallWatchdog,
    /// The FMU declares directional derivatives.
    directional: bool,
    /// The FMU takes a variable communication step.
    variable_step: bool,
}

// SAFETY: the instance is only ever called from the thread that holds the controller, one call
// at a time; FMI 2.0 and 3.0 allow an instance's calls from any one thread at a time.
unsafe impl Send for FmuController {}

/// The Real inputs (or outputs) an FMU declares, in its order.
fn reals(md: &ModelDescription, causality: Causality) -> Vec<String> {
    md.variables
        .iter()
        .filter(|v| v.causality == causality && !v.array)
        .filter(|v| matches!(v.kind, VariableType::Float64 | VariableType::Float32))
        .map(|v| v.name.clone())
        .collect()
}

/// `spec` with an empty state mapping filled by the bench's convention, if the FMU follows it:
/// `x_<state>` inputs for every state, and `xdot_<state>` and `u_applied` where it has them.
fn conventional(md: &ModelDescription, spec: &ControllerFmuSpec) -> ControllerFmuSpec {
    let inputs = reals(md, Causality::Input);
    let has = |name: &String| inputs.contains(name);
    let named = |prefix: &str| -> Vec<String> {
        spec.state_names
            .iter()
            .map(|s| format!("{prefix}{s}"))
            .collect()
    };
    let (states, derivatives) = (named("x_"), named("xdot_"));
    if !spec.states.is_empty() || states.is_empty() || !states.iter().all(has) {
        return spec.clone();
    }
    let mut filled = spec.clone();
    filled.states = states;
    if spec.derivatives.is_empty() && derivatives.iter().all(has) {
        filled.derivatives = derivatives;
    }
    if spec.applied.is_empty() && has(&"u_applied".to_owned()) {
        filled.applied = "u_applied".into();
    }
    filled
}

impl Mapped {
    /// Looks every mapped name up; the defaults are the FMU's Real inputs (one per state) and its
    /// only Real output.
    fn of(
        md: &ModelDescription,
        path: &str,
        spec: &ControllerFmuSpec,
        states: usize,
    ) -> Result<Self, ControllerFmuError> {
        let mapping = |problem: String| ControllerFmuError::Mapping {
            path: path.to_owned(),
            problem,
        };
        let spec = &conventional(md, spec);
        let inputs = if spec.states.is_empty() {
            reals(md, Causality::Input)
        } else {
            spec.states.clone()
        };
        if inputs.len() != states {
            return Err(mapping(format!(
                "the loop has {states} states, but {} FMU inputs are mapped to them ({}); map \
                 one per state in [controller.fmu] states (\"\" for none)",
                inputs.len(),
                inputs.join(", ")
            )));
        }
        let mut fed = Vec::new();
        let mut feed = |names: &[String], make: fn(usize) -> Feed, role| {
            if !names.is_empty() && names.len() != states {
                return Err(mapping(format!(
                    "{role} maps {} names for {states} states",
                    names.len()
                )));
            }
            for (j, name) in names.iter().enumerate().filter(|(_, n)| !n.is_empty()) {
                fed.push((lookup(md, path, name, &[Kind::Input], "an input")?, make(j)));
            }
            Ok(())
        };
        feed(&inputs, Feed::State, "states")?;
        feed(&spec.derivatives, Feed::Derivative, "derivatives")?;
        feed(&spec.reference, Feed::Reference, "reference")?;
        if !spec.applied.is_empty() {
            let vr = lookup(md, path, &spec.applied, &[Kind::Input], "an input")?;
            fed.push((vr, Feed::Applied));
        }
        if !spec.time.is_empty() {
            fed.push((
                lookup(md, path, &spec.time, &[Kind::Input], "an input")?,
                Feed::Time,
            ));
        }
        Ok(Self {
            fed,
            output: Self::output(md, path, spec)?,
            parameters: spec
                .parameters
                .iter()
                .map(|(n, v)| Ok((lookup(md, path, n, &[Kind::Parameter], "a parameter")?, *v)))
                .collect::<Result<_, ControllerFmuError>>()?,
        })
    }

    /// The output that is `u`: the named one, or the FMU's only Real output.
    fn output(
        md: &ModelDescription,
        path: &str,
        spec: &ControllerFmuSpec,
    ) -> Result<u32, ControllerFmuError> {
        if !spec.output.is_empty() {
            return Ok(lookup(
                md,
                path,
                &spec.output,
                &[Kind::Output],
                "the command",
            )?);
        }
        match reals(md, Causality::Output).as_slice() {
            [only] => Ok(lookup(md, path, only, &[Kind::Output], "the command")?),
            outputs => Err(ControllerFmuError::Mapping {
                path: path.to_owned(),
                problem: format!(
                    "it has {} Real outputs ({}); name the command in [controller.fmu] output",
                    outputs.len(),
                    outputs.join(", ")
                ),
            }),
        }
    }
}

/// Says which call hung (on stderr and in `file`, if given) and ends the process.
fn overrun(o: Overrun, path: &str, file: Option<&Path>) {
    let message = format!("controller FMU {path}: {}", o.message("controller FMU"));
    eprintln!("controller: {message}");
    if let Some(file) = file {
        let _ = hil_common::files::write_atomic(file, (message + "\n").as_bytes());
    }
    std::process::exit(WATCHDOG_EXIT)
}

impl FmuController {
    /// Opens, maps and initializes the FMU at t = 0 for a loop of `states` states, watched:
    /// a call past the spec's limit ends the process with [`WATCHDOG_EXIT`].
    pub fn open(
        path: &Path,
        spec: &ControllerFmuSpec,
        states: usize,
    ) -> Result<Self, ControllerFmuError> {
        Self::open_watched(path, spec, states, None)
    }

    /// As [`open`](Self::open); an overrun also leaves its message in `watchdog_file`.
    pub fn open_watched(
        path: &Path,
        spec: &ControllerFmuSpec,
        states: usize,
        watchdog_file: Option<PathBuf>,
    ) -> Result<Self, ControllerFmuError> {
        let shown = path.display().to_string();
        let limit = spec
            .call_limit()
            .map_err(|problem| ControllerFmuError::Mapping {
                path: shown.clone(),
                problem,
            })?;
        let watched = shown.clone();
        let watchdog = CallWatchdog::start(limit, CALLS, move |o| {
            overrun(o, &watched, watchdog_file.as_deref());
        });
        watchdog.enter(SETUP, 0.0);
        let opened = Self::opened(path, spec, states, &shown, watchdog);
        if let Ok(c) = &opened {
            c.watchdog.leave();
        }
        opened
    }

    fn opened(
        path: &Path,
        spec: &ControllerFmuSpec,
        states: usize,
        shown: &str,
        watchdog: CallWatchdog,
    ) -> Result<Self, ControllerFmuError> {
        let shown = shown.to_owned();
        if spec.interface == FmuInterface::ModelExchange {
            return Err(ControllerFmuError::Mapping {
                path: shown,
                problem: "a controller FMU runs as Co-Simulation; interface = \"model-exchange\" \
                          is for plants"
                    .into(),
            });
        }
        if !(spec.period_s.is_finite() && spec.period_s > 0.0) {
            return Err(ControllerFmuError::Mapping {
                path: shown,
                problem: format!("the period {} s is not positive", spec.period_s),
            });
        }
        let opened = hil_fmu_import::open(
            path,
            FmuInterface::CoSimulation,
            Integration::default(),
            "controller",
        )?;
        let mapped = Mapped::of(&opened.description, &shown, spec, states)?;
        let cs = opened.description.co_simulation.as_ref();
        let mut controller = Self {
            backend: opened.backend,
            path: shown,
            states,
            fed_refs: mapped.fed.iter().map(|(vr, _)| *vr).collect(),
            feeds: mapped.fed.iter().map(|(_, f)| *f).collect(),
            values: [0.0; MAX_FED],
            output: mapped.output,
            period: spec.period_s,
            time: 0.0,
            last_u: 0.0,
            stats: ControllerStats::default(),
            failed: None,
            watchdog,
            directional: cs.is_some_and(|cs| cs.directional_derivatives),
            variable_step: cs.is_some_and(|cs| cs.variable_step),
        };
        controller.initialize(&mapped.parameters)?;
        Ok(controller)
    }

    fn initialize(&mut self, parameters: &[(u32, f64)]) -> Result<(), ControllerFmuError> {
        let fail = |call: &'static str, path: &str| {
            let path = path.to_owned();
            move |detail: FmuStepError| ControllerFmuError::Call {
                path,
                call,
                detail: fmu_log::with_fmu_log(detail.to_string()),
            }
        };
        let begin = self.backend.begin(0.0).map_err(FmuStepError::from);
        begin.map_err(fail("setup", &self.path))?;
        let (refs, values): (Vec<u32>, Vec<f64>) = parameters.iter().copied().unzip();
        if !refs.is_empty() {
            let set = self.backend.set(&refs, &values).map_err(FmuStepError::from);
            set.map_err(fail("set parameters", &self.path))?;
        }
        let init = self.backend.initialize(0.0);
        init.map_err(fail("initialization mode", &self.path))?;
        let mut u = [0.0];
        let read = self
            .backend
            .get(&[self.output], &mut u)
            .map_err(FmuStepError::from);
        read.map_err(fail("get the command", &self.path))?;
        self.last_u = if u[0].is_finite() { u[0] } else { 0.0 };
        Ok(())
    }

    /// K of u = −K x at the initialized point from the FMU's own directional derivatives,
    /// K_j = −∂u/∂x_j (0 for a state mapped to no input); None if the FMU declares none or the
    /// importer cannot ask for them (FMI 3.0).
    pub fn directional_gain(&mut self) -> Option<Result<Vec<f64>, String>> {
        if !self.directional {
            return None;
        }
        let mut gain = vec![0.0; self.states];
        self.watchdog.enter(SETUP, self.time);
        let asked = self.each_state_derivative(&mut gain);
        self.watchdog.leave();
        asked.map(|r| r.map(|()| gain))
    }

    fn each_state_derivative(&mut self, gain: &mut [f64]) -> Option<Result<(), String>> {
        for (vr, feed) in self.fed_refs.iter().zip(&self.feeds) {
            let Feed::State(j) = *feed else { continue };
            match self.backend.directional_derivative(self.output, *vr)? {
                Ok(d) if d.is_finite() => gain[j] = -d,
                Ok(d) => return Some(Err(format!("its directional derivative ∂u/∂x_{j} is {d}"))),
                Err(e) => {
                    let detail = fmu_log::with_fmu_log(e.to_string());
                    return Some(Err(format!(
                        "fmi2GetDirectionalDerivative failed: {detail}"
                    )));
                }
            }
        }
        Some(Ok(()))
    }

    /// The sample's mapped fields into the input buffer; Err for a non-finite one.
    fn gather(&mut self, obs: &Observation<'_>) -> Result<(), LawError> {
        for (value, feed) in self.values.iter_mut().zip(&self.feeds) {
            let (v, field) = match *feed {
                Feed::State(j) => (obs.x[j], "x"),
                Feed::Derivative(j) => (obs.xdot[j], "xdot"),
                Feed::Reference(j) => (obs.x_ref[j], "x_ref"),
                Feed::Applied => (obs.u_applied, "u_applied"),
                Feed::Time => (obs.t, "t"),
            };
            if !v.is_finite() {
                return Err(LawError::NonFiniteInput { field });
            }
            *value = v;
        }
        Ok(())
    }

    /// Sets the inputs, steps the FMU up to the end of this sample's period, reads `u`.
    fn exchange(&mut self, t: f64) -> Result<f64, FmuStepError> {
        let n = self.fed_refs.len();
        if n > 0 {
            self.backend.set(&self.fed_refs, &self.values[..n])?;
        }
        // Whole periods, the last one the sample's own. The periods a real-time run skipped
        // before it are stepped over in one call when the FMU takes a variable step (a slow
        // step would otherwise multiply into the next sample's), else one at a time.
        let behind = ((t + self.period - self.time) / self.period)
            .round()
            .max(1.0) as u64;
        let skipped = behind - 1;
        if skipped > 0 && self.variable_step {
            let gap = skipped as f64 * self.period;
            self.backend.step(self.time, gap)?;
            self.time += gap;
        } else {
            for _ in 0..skipped {
                self.backend.step(self.time, self.period)?;
                self.time += self.period;
            }
        }
        self.backend.step(self.time, self.period)?;
        self.time += self.period;
        let mut u = [0.0];
        self.backend.get(&[self.output], &mut u)?;
        Ok(u[0])
    }
}

impl LoopController for FmuController {
    fn step(&mut self, obs: &Observation<'_>) -> Result<f64, LawError> {
        if self.failed.is_some() {
            return Err(LawError::Failed);
        }
        if obs.x.len() != self.states {
            self.stats.rejected_samples += 1;
            return Err(LawError::Dimension {
                given: obs.x.len(),
                expected: self.states,
            });
        }
        if let Err(e) = self.gather(obs) {
            self.stats.rejected_samples += 1;
            return Err(e);
        }
        self.stats.samples += 1;
        self.watchdog.enter(PERIOD, obs.t);
        let exchanged = self.exchange(obs.t);
        self.watchdog.leave();
        match exchanged {
            Ok(u) if u.is_finite() => {
                self.last_u = u;
                Ok(u)
            }
            Ok(_) => {
                self.stats.rejected_commands += 1;
                Err(LawError::NonFiniteCommand)
            }
            Err(detail) => {
                let detail = fmu_log::with_fmu_log(detail.to_string());
                let at = format!(
                    "controller FMU {} at t = {} s: doStep failed: {detail}",
                    self.path, obs.t
                );
                self.failed = Some(at);
                Err(LawError::Failed)
            }
        }
    }
    fn states(&self) -> usize {
        self.states
    }
    fn rules(&self) -> usize {
        0
    }
    fn mu(&self) -> &[f64] {
        &[]
    }
    fn gain(&self) -> &[f64] {
        &[]
    }
    fn model_error(&self) -> f64 {
        0.0
    }
    fn stats(&self) -> ControllerStats {
        self.stats
    }
    fn last_command(&self) -> f64 {
        self.last_u
    }
    fn weights(&self) -> Vec<Vec<Vec<f64>>> {
        Vec::new()
    }
    fn failure(&self) -> Option<&str> {
        self.failed.as_deref()
    }
}
