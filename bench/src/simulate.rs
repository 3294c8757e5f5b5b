//! The offline closed loop: plant, zero-order hold at period h, a transport delay on u and the
//! adaptive controller, all in one process.

use fnn::swing_up::SwingUpFailure;
use fnn::LoopController;
use fnn::Observation;
use hil_common::scenario::SensorSpec;
use plant_sim::sampling::{self, Answer, End, PathOptions, PlantPath, Plants, Seam};
use plant_sim::watchdog::Watchdog;
use plant_sim::{Native, Plant, Sensor, Stepper, StepperError};

use crate::ResolvedScenario;

pub use plant_sim::SineReference as Reference;

/// How to run the loop.
#[derive(Debug, Clone, PartialEq)]
pub struct LoopOptions {
    /// Sample period h, s.
    pub period_s: f64,
    /// Run length, s.
    pub duration_s: f64,
    /// x(0).
    pub initial_state: Vec<f64>,
    /// Transport delay on the command (the thesis's "Transport Delay" block).
    pub delay_s: f64,
    /// The tracking reference.
    pub reference: Option<Reference>,
    /// RK4 sub-steps per period.
    pub substeps: u32,
    /// |x_j| beyond this ends the run as diverged.
    pub divergence_bound: f64,
    /// The rig's sensor: the controller then sees one measured state only.
    pub sensor: Option<SensorSpec>,
    /// A recorded run's timing as the delay model (`hil sweep --timing-from`): each command
    /// acts at its recorded arrival offset, a recorded miss holds the last one.
    pub timing: Option<std::sync::Arc<plant_sim::replay::Timing>>,
    /// The limit of one call into a plant FMU ([`OFFLINE_CALL_LIMIT`] unless the scenario's
    /// `[run] call_timeout_s`): a call past it ends the process with exit 4, naming it.
    pub call_limit: std::time::Duration,
}

/// The default limit of one plant-FMU call offline, as in lock-step.
pub const OFFLINE_CALL_LIMIT: std::time::Duration = std::time::Duration::from_secs(10);

impl LoopOptions {
    /// The scenario's own run settings with the given delay.
    pub fn from_bench(resolved: &ResolvedScenario, delay_s: f64) -> Self {
        let s = &resolved.scenario;
        Self {
            period_s: s.run.period_s,
            duration_s: s.run.duration_s,
            initial_state: s.run.initial_state.clone(),
            delay_s,
            reference: plant_sim::spec::reference(s.reference.as_ref()),
            substeps: s.run.substeps,
            divergence_bound: 1e6,
            sensor: s.sensor.clone(),
            timing: None,
            call_limit: s
                .run
                .call_timeout_s
                .map_or(OFFLINE_CALL_LIMIT, std::time::Duration::from_secs_f64),
        }
    }
}

/// One sample of the loop as an observer sees it.
#[derive(Clone, Copy)]
pub struct LoopSample<'a> {
    /// Run time, s.
    pub t: f64,
    /// The true state.
    pub x: &'a [f64],
    /// The reference state.
    pub x_ref: &'a [f64],
    /// t, the states and (when tracking) the references: the head of the sample's row.
    pub head: &'a [f64],
    /// The command given (held when the controller refused the sample).
    pub command: f64,
    /// The input that acted over the last period.
    pub applied: f64,
    /// The controller, for its internals (μ, K, ε).
    pub controller: &'a dyn LoopController,
}

/// How the run ended.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LoopOutcome {
    /// Samples run.
    pub samples: u64,
    /// The state went non-finite or beyond the bound.
    pub diverged: bool,
    /// Samples whose command was rejected (held the last good one).
    pub held_commands: u64,
    /// Time of the last sample, s.
    pub final_time: f64,
    /// The controller ended the run (stage 1 out of time).
    pub aborted: Option<SwingUpFailure>,
}

/// Runs the closed loop, calling `observe` at every sample. The loop itself allocates only the
/// delay line, once, before the first sample.
pub fn run_loop(
    plant: &(dyn Plant + 'static),
    controller: &mut dyn LoopController,
    options: &LoopOptions,
    observe: impl FnMut(&LoopSample<'_>) -> bool,
) -> LoopOutcome {
    let mut native = Native::new(plant, options.substeps, &options.initial_state);
    run_stepper_loop(&mut native, controller, options, observe)
        .expect("a native plant does not fail a step")
}

/// The in-process seam: the controller is a call, the clock is the sample count.
struct InProcess<'c, F> {
    controller: &'c mut dyn LoopController,
    observe: F,
    held_commands: u64,
    keep_going: bool,
    aborted: Option<SwingUpFailure>,
    timing: Option<&'c plant_sim::replay::Timing>,
    watchdog: Option<Watchdog>,
}

/// A watchdog on a plant FMU run inside `hil`: a hung call ends `hil` with exit 4, named.
fn plant_watchdog(limit: std::time::Duration) -> Watchdog {
    Watchdog::with(limit, |o| {
        eprintln!("hil: {}", o.message("plant"));
        std::process::exit(i32::from(hil_common::exit::PEER_LOST))
    })
}

impl<F: FnMut(&LoopSample<'_>) -> bool> Seam for InProcess<'_, F> {
    type Error = std::convert::Infallible;

    fn due(&mut self, _k: u64, _t: f64) -> Result<bool, Self::Error> {
        Ok(true)
    }

    /// Steps the controller; a refused sample holds the last good command.
    fn exchange(&mut self, s: &sampling::Sample<'_>) -> Result<Answer, Self::Error> {
        let timed = self.timing.map(|t| t.at(s.k));
        if timed.flatten().is_some_and(|r| !r.sent) {
            // The recorded controller skipped this sample: it is not stepped on it either.
            return Ok(Answer::default());
        }
        let obs = Observation {
            t: s.t,
            x: s.x_seen,
            xdot: s.xdot_seen,
            u_applied: s.applied,
            x_ref: s.x_ref,
            xdot_ref: s.xdot_ref,
        };
        let (command, held) = self.controller.answer(&obs);
        self.held_commands += u64::from(held);
        let arrived_after = match timed {
            None => Some(0.0),
            Some(Some(r)) if r.arrived => {
                Some(std::time::Duration::from_nanos(r.latency_ns as u64).as_secs_f64())
            }
            Some(_) => None,
        };
        Ok(Answer {
            command: arrived_after.map(|after| (command, after)),
            stop: false,
        })
    }

    fn record(
        &mut self,
        s: &sampling::Sample<'_>,
        answer: &Answer,
        head: &[f64],
    ) -> Result<(), Self::Error> {
        self.keep_going = (self.observe)(&LoopSample {
            t: s.t,
            x: s.x,
            x_ref: s.x_ref,
            head,
            command: answer.command.map_or(f64::NAN, |(u, _)| u),
            applied: s.applied,
            controller: &*self.controller,
        });
        if let Some(failure) = self.controller.aborted() {
            self.aborted = Some(failure);
            self.keep_going = false;
        }
        if self.controller.failure().is_some() {
            // A controller FMU's step failed: the run ends here, as a live run does.
            self.keep_going = false;
        }
        Ok(())
    }

    fn stop_requested(&mut self) -> bool {
        !self.keep_going
    }

    #[inline]
    fn plant_call(&mut self, call: plant_sim::watchdog::PlantCall, t: f64) {
        if let Some(w) = &self.watchdog {
            w.enter(call, t);
        }
    }

    #[inline]
    fn plant_returned(&mut self) {
        if let Some(w) = &self.watchdog {
            w.leave();
        }
    }
}

/// The same loop over any [`Stepper`] (an FMU loaded in this process, for `hil simulate` of an
/// FMU scenario), already in `options.initial_state`. A command acts from its sample on, as in a
/// lock-step HIL run: the per-sample path is the HIL run's own ([`sampling::run`]).
pub fn run_stepper_loop<P: Stepper + ?Sized>(
    plant: &mut P,
    controller: &mut dyn LoopController,
    options: &LoopOptions,
    observe: impl FnMut(&LoopSample<'_>) -> bool,
) -> Result<LoopOutcome, StepperError> {
    let h = options.period_s;
    let steps = (options.duration_s / h).round() as u64;
    let mut path = PlantPath::new(PathOptions {
        period_s: h,
        delay_s: options.delay_s,
        // A recorded command may arrive up to a period after its sample.
        max_wait_s: options.delay_s + if options.timing.is_some() { h } else { 0.0 },
        divergence_bound: Some(options.divergence_bound),
        reference: options.reference,
        sensor: options.sensor.as_ref().map(Sensor::new),
    });
    let mut seam = InProcess {
        controller,
        observe,
        held_commands: 0,
        keep_going: true,
        aborted: None,
        timing: options.timing.as_deref(),
        watchdog: plant.may_hang().then(|| plant_watchdog(options.call_limit)),
    };
    let Ok(end) = sampling::run(&mut Plants::new(plant, None), &mut path, &mut seam, steps);
    let (samples, diverged) = match end {
        End::Ran { last } => (last + 1, false),
        End::Stopped { k } => (k, false),
        End::Diverged { k, .. } => (k, true),
        End::PlantFailed { error, .. } => return Err(error),
        End::SwapFailed { k, message } => {
            return Err(StepperError::Fmu {
                call: "swap",
                t: k as f64 * h,
                detail: message,
            })
        }
    };
    Ok(LoopOutcome {
        samples,
        diverged,
        held_commands: seam.held_commands,
        final_time: samples.saturating_sub(1) as f64 * h,
        aborted: seam.aborted,
    })
}

/// A recorded run: one row per sample.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Trajectory {
    /// Column names.
    pub columns: Vec<String>,
    /// Row-major values, `columns.len()` per row.
    pub values: Vec<f64>,
}

impl Trajectory {
    /// Rows.
    pub fn rows(&self) -> usize {
        if self.columns.is_empty() {
            0
        } else {
            self.values.len() / self.columns.len()
        }
    }

    /// The values of column `name`, row by row.
    pub fn column(&self, name: &str) -> Option<impl Iterator<Item = f64> + '_> {
        let width = self.columns.len();
        let index = self.columns.iter().position(|c| c == name)?;
        Some(self.values.iter().skip(index).step_by(width).copied())
    }

    /// The same trajectory with one more column.
    pub fn with_column(&self, name: &str, column: &[f64]) -> Self {
        let width = self.columns.len();
        let mut columns = self.columns.clone();
        columns.push(name.to_owned());
        let mut values = Vec::with_capacity(self.values.len() + column.len());
        for (row, v) in self.values.chunks(width.max(1)).zip(column) {
            values.extend_from_slice(row);
            values.push(*v);
        }
        Self { columns, values }
    }

    /// Writes the CSV (header, then one line per sample).
    pub fn write_csv(&self, out: &mut impl std::io::Write) -> std::io::Result<()> {
        writeln!(out, "{}", self.columns.join(","))?;
        for row in self.values.chunks(self.columns.len()) {
            let mut first = true;
            for v in row {
                if !first {
                    out.write_all(b",")?;
                }
                first = false;
                write!(out, "{v}")?;
            }
            out.write_all(b"\n")?;
        }
        Ok(())
    }
}

/// Runs the scenario's loop on its native (design) plant and records time, states, reference,
/// u, applied u, μ_i, K and ‖ε‖.
pub fn record(
    resolved: &ResolvedScenario,
    options: &LoopOptions,
) -> (Trajectory, LoopOutcome, Box<dyn LoopController>) {
    let mut native = Native::new(
        resolved.plant.as_ref(),
        options.substeps,
        &options.initial_state,
    );
    record_on(resolved, &mut native, options).expect("a native plant does not fail a step")
}

/// An offline run of a scenario's own plant.
pub struct SimulatedRun {
    /// Its rows.
    pub trajectory: Trajectory,
    /// How the loop ended.
    pub outcome: LoopOutcome,
    /// The controller after the run (its statistics, its stages).
    pub controller: Box<dyn LoopController>,
    /// The plant that ran ("native model", or the FMU's description).
    pub plant: String,
}

/// [`record`] on the scenario's own plant: an FMU scenario's FMU, loaded in this process
/// through the FMI ABI, or the native model. An FMU that cannot open or fails a step gives
/// its message.
pub fn record_scenario(
    resolved: &ResolvedScenario,
    options: &LoopOptions,
) -> Result<SimulatedRun, String> {
    match &resolved.scenario.plant {
        hil_common::scenario::PlantSpec::Fmu(_) => {
            let mut fmu = plant_sim::spec::stepper(&resolved.scenario, &options.initial_state)
                .map_err(|e| e.to_string())?;
            let (trajectory, outcome, controller) =
                record_on(resolved, fmu.as_mut(), options).map_err(|e| e.to_string())?;
            Ok(SimulatedRun {
                trajectory,
                outcome,
                controller,
                plant: fmu.describe(),
            })
        }
        _ => {
            let (trajectory, outcome, controller) = record(resolved, options);
            Ok(SimulatedRun {
                trajectory,
                outcome,
                controller,
                plant: "native model".to_owned(),
            })
        }
    }
}

/// [`record`] on the given plant (an FMU scenario's FMU for `hil simulate`).
pub fn record_on<P: Stepper + ?Sized>(
    resolved: &ResolvedScenario,
    plant: &mut P,
    options: &LoopOptions,
) -> Result<(Trajectory, LoopOutcome, Box<dyn LoopController>), StepperError> {
    let mut controller = resolved.controller().map_err(|e| StepperError::Fmu {
        call: "open (the controller FMU)",
        t: 0.0,
        detail: e.to_string(),
    })?;
    let names = resolved.state_names();
    let mut columns = vec!["t".to_owned()];
    columns.extend(names.iter().map(|s| s.to_string()));
    if options.reference.is_some() {
        columns.extend(names.iter().map(|s| format!("{s}_ref")));
    }
    columns.push("u".into());
    columns.push("u_applied".into());
    columns.extend((1..=controller.rules()).map(|i| format!("mu_{i}")));
    columns.extend((1..=controller.states()).map(|j| format!("k_{j}")));
    columns.push("model_error".into());
    let swing = resolved.config.swing_up;
    let estimating = resolved.config.estimator.is_some();
    if estimating {
        columns.extend(names.iter().map(|s| format!("{s}_est")));
    }
    if swing.is_some() {
        columns.push("stage".into());
    }
    let rows = (options.duration_s / options.period_s).round() as usize + 1;
    let mut values = Vec::with_capacity(rows * columns.len());
    let outcome = run_stepper_loop(plant, controller.as_mut(), options, |s| {
        values.extend_from_slice(s.head);
        values.push(s.command);
        values.push(s.applied);
        values.extend_from_slice(s.controller.mu());
        values.extend_from_slice(s.controller.gain());
        values.push(s.controller.model_error());
        if estimating {
            let est = s.controller.estimate();
            if est.len() == s.x.len() {
                values.extend_from_slice(est);
            } else {
                values.extend(std::iter::repeat_n(f64::NAN, s.x.len()));
            }
        }
        if swing.is_some() {
            values.push(match s.controller.stages().map(|r| r.stage) {
                Some(fnn::swing_up::Stage::Balance) => 1.0,
                Some(fnn::swing_up::Stage::Failed) => 2.0,
                _ => 0.0,
            });
        }
        true
    })?;
    Ok((Trajectory { columns, values }, outcome, controller))
}
