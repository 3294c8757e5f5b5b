//! The delay budget: the analytic delay margin of the design loop and the largest delay the
//! full nonlinear adaptive loop survives, found by bisection on a small-signal growth rate.

pub use crate::controller_gain::GainSource;
use fnn::margin::{delay_margin, DelayMargin, MarginError};
use fnn::place::{place_rows, PlaceError};
use nalgebra::{DMatrix, DVector};
use serde::Serialize;
use std::sync::atomic::{AtomicBool, Ordering};

use crate::bisection::{self, Bisection, Search, SearchError, Stop};
use crate::simulate::{run_loop, run_stepper_loop, LoopOptions};
use crate::ResolvedScenario;

/// The stability criterion, as printed in reports.
pub const CRITERION: &str = "small-signal envelope growth: perturb the equilibrium by margin.perturbation, \
run the full nonlinear adaptive loop (training and pole placement on) for margin.horizon_s, take the peak \
normalized |x| per window of 4π/ω_c, fit ln(peak) against time over the last three quarters; stable iff the \
fitted growth rate is < 0";

/// Why the budget cannot be computed.
#[derive(Debug, Clone, thiserror::Error)]
pub enum BudgetError {
    #[error("pole placement on the linearized plant failed: {0}")]
    /// Pole placement on the linearized plant failed.
    Place(#[from] PlaceError),
    #[error(transparent)]
    /// The analytic margin could not be computed.
    Margin(#[from] MarginError),
    #[error("the loop is unstable even without delay (growth rate {growth:.3e} /s); no delay budget exists")]
    /// Unstable without any delay.
    UnstableWithoutDelay {
        /// The growth rate at zero delay, 1/s.
        growth: f64,
    },
    #[error("the loop stayed stable up to {delay} s; no finite maximum delay found")]
    /// Stable up to the search's end.
    NoInstability {
        /// The largest delay tried, s.
        delay: f64,
    },
    #[error("the controller failed at delay {delay_s} s: {message}")]
    /// The controller (a controller FMU) failed a step in a small-signal run.
    Controller {
        /// The delay of the run, s.
        delay_s: f64,
        /// Why.
        message: String,
    },
    #[error(transparent)]
    /// A finite-difference probe of the controller FMU failed.
    ControllerGain(#[from] crate::controller_gain::GainError),
    #[error("interrupted while the delay budget was computed")]
    /// SIGINT or SIGTERM between probes.
    Interrupted,
    #[error("the plant failed at delay {delay_s} s: {message}")]
    /// The scenario's plant (an FMU) failed a small-signal run.
    Plant {
        /// The delay of the failed run, s.
        delay_s: f64,
        /// The plant's message.
        message: String,
    },
}

/// The plant the small-signal runs drive.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Subject {
    /// The native model, an FMU scenario's design twin (`hil margin`).
    #[default]
    Native,
    /// The scenario's own plant: for an FMU scenario its FMU, loaded in this process.
    ScenarioPlant,
}

/// The design loop: the plant linearized at the equilibrium and the K placed for it.
#[derive(Debug, Clone, Serialize)]
pub struct DesignLoop {
    /// Row-major A.
    pub a: Vec<f64>,
    /// B, a column.
    pub b: Vec<f64>,
    /// The gain K placed for (A, B), or a controller FMU's.
    pub gain: Vec<f64>,
    /// Where a controller FMU's K came from (None: placed for the FNN).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub gain_source: Option<GainSource>,
    #[serde(skip)]
    /// The analytic delay margin of this loop.
    pub margin: DelayMargin,
}

/// Analytic delay margin of u = −K x on the plant linearized at x = 0, u = 0: K placed for the
/// FNN, or a controller FMU's ([`GainSource`]).
pub fn design_loop(resolved: &ResolvedScenario) -> Result<DesignLoop, BudgetError> {
    let n = resolved.states();
    let (a, b) = resolved.plant.linearize(&vec![0.0; n], &[0.0]);
    if resolved.controller_fmu.is_none() {
        return placed_loop(resolved, a, b);
    }
    let (gain, source) = match &resolved.scenario.external {
        Some(e) => (e.gain.clone(), GainSource::External),
        None => crate::controller_gain::linearized(resolved)?,
    };
    gain_loop(a, b, gain, Some(source))
}

/// The delay margin of u = −K x on (A, B).
fn gain_loop(
    a: Vec<f64>,
    b: Vec<f64>,
    gain: Vec<f64>,
    gain_source: Option<GainSource>,
) -> Result<DesignLoop, BudgetError> {
    let n = b.len();
    let margin = delay_margin(
        &DMatrix::from_row_slice(n, n, &a),
        &DVector::from_column_slice(&b),
        &DVector::from_column_slice(&gain),
    )?;
    Ok(DesignLoop {
        a,
        b,
        gain,
        gain_source,
        margin,
    })
}

/// K placed for (A, B) and the delay margin of u = −K x on that model.
fn placed_loop(
    resolved: &ResolvedScenario,
    a: Vec<f64>,
    b: Vec<f64>,
) -> Result<DesignLoop, BudgetError> {
    let gain = place_rows(&a, &b, &resolved.config.poles)?;
    gain_loop(a, b, gain, None)
}

/// The loop as the controller designs it at the start: the FNN's W(0) inferred at x = 0
/// (A_f, B_f of eq. 2) and the K placed for it; its margin is the identified model's.
pub fn identified_loop(resolved: &ResolvedScenario) -> Result<DesignLoop, BudgetError> {
    let n = resolved.states();
    let grid = fnn::FuzzyGrid::new(resolved.config.operating_points.clone())
        .expect("grid checked in ResolvedScenario::new");
    let mut mu = vec![0.0; grid.rules()];
    grid.firing_strengths(&vec![0.0; n], &mut vec![0.0; grid.points()], &mut mu);
    let (mut a, mut b) = (vec![0.0; n * n], vec![0.0; n]);
    for (w, m) in resolved.config.initial_w.iter().zip(&mu) {
        for i in 0..n {
            for j in 0..n {
                a[i * n + j] += m * w[j][i];
            }
            b[i] += m * w[n][i];
        }
    }
    placed_loop(resolved, a, b)
}

/// One small-signal run at a given delay.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Verdict {
    /// The delay of this run, s.
    pub delay_s: f64,
    /// Fitted growth rate of the envelope (1/s); +inf when the run blew up.
    pub growth_rate_per_s: f64,
    /// Judged stable (the envelope decayed).
    pub stable: bool,
    /// What the run did.
    pub outcome: GrowthOutcome,
}

/// What the small-signal run did.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum GrowthOutcome {
    /// The envelope decayed (fitted growth < 0).
    Decayed,
    /// The envelope grew (fitted growth ≥ 0).
    Grew,
    /// The response left the small-signal region (|x| > 100× the perturbation) or diverged.
    LeftSmallSignal,
    /// The response decayed to numerical zero.
    Vanished,
    /// Too few windows to fit a growth rate (horizon shorter than a few windows).
    Inconclusive,
}

/// Peak normalized |x| per window, and the fitted exponential growth rate.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Envelope {
    /// Window length, s.
    pub window_s: f64,
    /// Peak normalized |x| in each window.
    pub peaks: Vec<f64>,
    /// The response left the small-signal region or diverged.
    pub exploded: bool,
    /// The response decayed to numerical zero.
    pub vanished: bool,
}

impl Envelope {
    /// Slope of ln(peak) against time over the last three quarters of the windows.
    pub fn growth_rate(&self) -> f64 {
        if self.exploded {
            return f64::INFINITY;
        }
        if self.vanished {
            return f64::NEG_INFINITY;
        }
        let skip = (self.peaks.len() / 4).max(1);
        let points: Vec<(f64, f64)> = self
            .peaks
            .iter()
            .enumerate()
            .skip(skip)
            .map(|(i, p)| ((i as f64 + 0.5) * self.window_s, p.ln()))
            .collect();
        if points.len() < 2 {
            return f64::NAN;
        }
        let count = points.len() as f64;
        let (mt, my) = points
            .iter()
            .fold((0.0, 0.0), |(a, b), (t, y)| (a + t / count, b + y / count));
        let (sty, stt) = points.iter().fold((0.0, 0.0), |(a, b), (t, y)| {
            (a + (t - mt) * (y - my), b + (t - mt).powi(2))
        });
        sty / stt
    }
}

/// A growth-rate fit needs at least this many envelope windows in the horizon.
pub const MIN_WINDOWS: f64 = 4.0;

/// Growth beyond this multiple of the perturbation leaves the small-signal region: unstable.
pub const SMALL_SIGNAL_LIMIT: f64 = 100.0;

/// Builds an [`Envelope`] sample by sample; `observe` returns false once the verdict is settled
/// (blown up or decayed to numerical zero).
pub struct EnvelopeTracker {
    scale: Vec<f64>,
    start: f64,
    current: f64,
    window_end: f64,
    /// The envelope so far.
    pub envelope: Envelope,
}

impl EnvelopeTracker {
    /// A tracker for a run from `initial_state`, windows of `window_s`, normalized by the scenario's operating points.
    pub fn new(
        resolved: &ResolvedScenario,
        initial_state: &[f64],
        horizon_s: f64,
        window_s: f64,
    ) -> Self {
        let scale = resolved.state_scale();
        let windows = (horizon_s / window_s).floor().max(1.0) as usize;
        let mut tracker = Self {
            scale,
            start: 0.0,
            current: 0.0,
            window_end: window_s,
            envelope: Envelope {
                window_s,
                peaks: Vec::with_capacity(windows + 1),
                ..Envelope::default()
            },
        };
        tracker.start = tracker.norm(initial_state);
        tracker
    }

    fn norm(&self, x: &[f64]) -> f64 {
        x.iter()
            .zip(&self.scale)
            .map(|(v, s)| (v / s).powi(2))
            .sum::<f64>()
            .sqrt()
    }

    /// Takes the sample at `t`; false once the run can stop (blown up or vanished).
    pub fn observe(&mut self, t: f64, x: &[f64]) -> bool {
        let r = self.norm(x);
        let env = &mut self.envelope;
        if t >= self.window_end {
            env.peaks.push(self.current);
            self.current = 0.0;
            self.window_end += env.window_s;
        }
        self.current = self.current.max(r);
        if r.is_nan() || r >= SMALL_SIGNAL_LIMIT * self.start {
            env.exploded = true;
            return false;
        }
        if env.peaks.len() >= 2 && r < 1e-9 * self.start && self.current < 1e-9 * self.start {
            env.vanished = true;
            return false;
        }
        true
    }
}

/// Runs the regulation loop from `initial_state` and tracks its envelope.
pub fn envelope(
    resolved: &ResolvedScenario,
    delay_s: f64,
    initial_state: &[f64],
    horizon_s: f64,
    window_s: f64,
) -> Envelope {
    envelope_on(
        resolved,
        Subject::Native,
        delay_s,
        initial_state,
        horizon_s,
        window_s,
    )
    .expect("a native plant does not fail a step")
}

/// [`envelope`] on the chosen plant; an FMU that fails a step gives `Plant`.
pub fn envelope_on(
    resolved: &ResolvedScenario,
    subject: Subject,
    delay_s: f64,
    initial_state: &[f64],
    horizon_s: f64,
    window_s: f64,
) -> Result<Envelope, BudgetError> {
    let run = SmallSignalRun {
        delay_s,
        initial_state,
        horizon_s,
        window_s,
    };
    envelope_until(resolved, subject, &run, &AtomicBool::new(false))
}

/// One small-signal run's settings.
struct SmallSignalRun<'a> {
    delay_s: f64,
    initial_state: &'a [f64],
    horizon_s: f64,
    window_s: f64,
}

/// [`envelope_on`], stopping early once `cancel` is set (the envelope is then cut short).
fn envelope_until(
    resolved: &ResolvedScenario,
    subject: Subject,
    run: &SmallSignalRun<'_>,
    cancel: &AtomicBool,
) -> Result<Envelope, BudgetError> {
    let SmallSignalRun {
        delay_s,
        initial_state,
        horizon_s,
        window_s,
    } = *run;
    let options = LoopOptions {
        duration_s: horizon_s,
        initial_state: initial_state.to_vec(),
        reference: None,
        // Small-signal: the sensor's single reading stays, its noise floor would hide the decay.
        sensor: resolved.scenario.sensor.as_ref().map(|s| s.ideal()),
        ..LoopOptions::from_bench(resolved, delay_s)
    };
    let mut tracker = EnvelopeTracker::new(resolved, initial_state, horizon_s, window_s);
    let mut controller = resolved.controller().map_err(|e| BudgetError::Controller {
        delay_s,
        message: e.to_string(),
    })?;
    let observe = |s: &crate::simulate::LoopSample<'_>| {
        tracker.observe(s.t, s.x) && !cancel.load(Ordering::Relaxed)
    };
    let plant_error = |message: String| BudgetError::Plant { delay_s, message };
    let outcome = match (subject, &resolved.scenario.plant) {
        (Subject::ScenarioPlant, hil_common::scenario::PlantSpec::Fmu(_)) => {
            let mut fmu = plant_sim::spec::stepper(&resolved.scenario, initial_state)
                .map_err(|e| plant_error(e.to_string()))?;
            run_stepper_loop(fmu.as_mut(), controller.as_mut(), &options, observe)
                .map_err(|e| plant_error(e.to_string()))?
        }
        _ => run_loop(
            resolved.plant.as_ref(),
            controller.as_mut(),
            &options,
            observe,
        ),
    };
    if let Some(message) = controller.failure() {
        return Err(BudgetError::Controller {
            delay_s,
            message: message.to_owned(),
        });
    }
    let mut env = tracker.envelope;
    env.exploded |= outcome.diverged;
    Ok(env)
}

impl Envelope {
    /// The verdict this envelope gives at `delay_s`.
    pub fn verdict(&self, delay_s: f64) -> Verdict {
        let growth = self.growth_rate();
        let outcome = if self.exploded {
            GrowthOutcome::LeftSmallSignal
        } else if self.vanished {
            GrowthOutcome::Vanished
        } else if growth.is_nan() {
            GrowthOutcome::Inconclusive
        } else if growth < 0.0 {
            GrowthOutcome::Decayed
        } else {
            GrowthOutcome::Grew
        };
        Verdict {
            delay_s,
            growth_rate_per_s: growth,
            stable: matches!(outcome, GrowthOutcome::Decayed | GrowthOutcome::Vanished),
            outcome,
        }
    }
}

/// Small-signal verdict at `delay_s`.
pub fn judge(resolved: &ResolvedScenario, delay_s: f64, window_s: f64) -> Verdict {
    judge_on(resolved, Subject::Native, delay_s, window_s).expect("a native plant does not fail")
}

/// [`judge`] on the chosen plant.
pub fn judge_on(
    resolved: &ResolvedScenario,
    subject: Subject,
    delay_s: f64,
    window_s: f64,
) -> Result<Verdict, BudgetError> {
    judge_cancellable(
        resolved,
        subject,
        delay_s,
        window_s,
        &AtomicBool::new(false),
    )
}

/// [`judge_on`], given up once `cancel` is set (the verdict is then meaningless).
pub(crate) fn judge_cancellable(
    resolved: &ResolvedScenario,
    subject: Subject,
    delay_s: f64,
    window_s: f64,
    cancel: &AtomicBool,
) -> Result<Verdict, BudgetError> {
    let m = &resolved.margin;
    let run = SmallSignalRun {
        delay_s,
        initial_state: &m.perturbation,
        horizon_s: m.horizon_s,
        window_s,
    };
    Ok(envelope_until(resolved, subject, &run, cancel)?.verdict(delay_s))
}

pub use crate::bisection::PROBES_PER_ROUND;

impl bisection::Judged for Verdict {
    fn stable(&self) -> bool {
        self.stable
    }
}

/// The bisection of the simulated maximum delay from `first`, each worker judging on its own
/// fork of the scenario, ahead of the rounds when `speculate`.
fn search(
    resolved: &ResolvedScenario,
    subject: Subject,
    window_s: f64,
    first: Search,
    speculate: bool,
) -> Result<Bisection<Verdict>, BudgetError> {
    let judges: Vec<_> = (0..PROBES_PER_ROUND)
        .map(|_| {
            let fork = resolved.fork();
            move |delay, cancel: &AtomicBool| {
                judge_cancellable(&fork, subject, delay, window_s, cancel)
            }
        })
        .collect();
    bisection::bisect(judges, first, speculate).map_err(|e| match e {
        SearchError::Probe(e) => e,
        SearchError::Stopped(Stop::UnstableWithoutDelay, evaluations) => {
            BudgetError::UnstableWithoutDelay {
                growth: evaluations[0].growth_rate_per_s,
            }
        }
        SearchError::Stopped(Stop::NoInstability { lo }, _) => {
            BudgetError::NoInstability { delay: lo }
        }
        SearchError::Interrupted => BudgetError::Interrupted,
    })
}

/// Whether judging ahead of the bisection uses cores that would idle: not on one core, and not
/// inside a rayon pool (a robustness map's points already fill the cores).
fn speculation_pays() -> bool {
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    cores >= PROBES_PER_ROUND && rayon::current_thread_index().is_none()
}

/// Everything `hil margin` reports.
#[derive(Debug, Clone, Serialize)]
pub struct Budget {
    /// The scenario.
    pub scenario: String,
    /// The analytic delay margin of the design loop, s.
    pub analytic_delay_margin_s: Option<f64>,
    /// Its gain-crossover frequency, rad/s.
    pub crossover_rad_s: Option<f64>,
    /// Its phase margin, rad.
    pub phase_margin_rad: Option<f64>,
    /// The design loop's K.
    pub design_gain: Vec<f64>,
    /// A controller FMU's K: `external` (`[external] gain`) or `finite-differences`; absent for
    /// the FNN, whose K is placed.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub design_gain_source: Option<GainSource>,
    /// The same for the controller's initial model (W(0) at x = 0, e.g. identified from steps).
    pub identified_delay_margin_s: Option<f64>,
    /// K placed for the initial model.
    pub identified_gain: Vec<f64>,
    /// W(0) came from least squares (not a table typed in).
    pub initial_is_identified: bool,
    /// Largest delay judged stable by the simulation (lower end of the final bracket).
    pub simulated_max_delay_s: f64,
    /// Smallest delay judged unstable (upper end of the final bracket).
    pub simulated_first_unstable_s: f64,
    /// Sample period h, s.
    pub period_s: f64,
    /// Zero-order-hold share, h/2.
    pub sampling_delay_s: f64,
    /// The stability criterion, in words.
    pub criterion: &'static str,
    /// How each training step was shared among the rules in the simulated loop.
    pub step_weighting: fnn::train::StepWeighting,
    /// Envelope window, s.
    pub window_s: f64,
    /// Simulated seconds of each small-signal run.
    pub horizon_s: f64,
    /// The thesis's last stable delay (simulation), s.
    pub thesis_stable_s: Option<f64>,
    /// The thesis's first unstable delay, s.
    pub thesis_unstable_s: Option<f64>,
    /// Whether the simulated maximum lies in the thesis's [stable, unstable) bracket.
    pub within_thesis_bracket: Option<bool>,
    /// Every small-signal run of the bisection.
    pub evaluations: Vec<Verdict>,
    /// Two-stage scenarios: the whole experiment's large-signal scan (none otherwise).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub two_stage: Option<crate::timeline::CatchSearch>,
}

/// The window of the envelope: two periods of the design loop's crossover oscillation.
pub fn window_for(design: &DesignLoop, horizon_s: f64) -> f64 {
    window_for_crossover(design.margin.critical.map(|c| c.omega_rad_s), horizon_s)
}

/// The same for a loop whose gain-crossover frequency is `omega_rad_s` (1 rad/s if none).
pub fn window_for_crossover(omega_rad_s: Option<f64>, horizon_s: f64) -> f64 {
    let longest = horizon_s / 8.0;
    // A horizon under 4 s caps the window below 0.5 s rather than inverting the bounds.
    (4.0 * std::f64::consts::PI / omega_rad_s.unwrap_or(1.0)).clamp(0.5f64.min(longest), longest)
}

/// Analytic margin plus bisection of the simulated maximum delay to `margin.tolerance_s`, and for
/// a two-stage scenario the scan of the whole experiment up to the first unstable delay.
pub fn establish(resolved: &ResolvedScenario) -> Result<Budget, BudgetError> {
    establish_on(resolved, Subject::Native)
}

/// [`establish`] with the small-signal runs on the chosen plant (the analytic margin is always
/// the design loop's).
pub fn establish_on(resolved: &ResolvedScenario, subject: Subject) -> Result<Budget, BudgetError> {
    let design = design_loop(resolved)?;
    let identified = identified_loop(resolved);
    let m = &resolved.margin;
    let window = window_for(&design, m.horizon_s);
    let first = Search::Start {
        max: m.search_max_s,
        tolerance: m.tolerance_s,
    };
    let Bisection {
        evaluations,
        lo,
        hi,
    } = search(resolved, subject, window, first, speculation_pays())?;
    let critical = design.margin.critical;
    let within = match (m.thesis_stable_s, m.thesis_unstable_s) {
        (Some(s), Some(u)) => Some(lo >= s && lo < u),
        _ => None,
    };
    Ok(Budget {
        scenario: resolved.scenario.name.clone(),
        analytic_delay_margin_s: critical.map(|c| c.delay_margin_s),
        crossover_rad_s: critical.map(|c| c.omega_rad_s),
        phase_margin_rad: critical.map(|c| c.phase_margin_rad),
        design_gain: design.gain,
        design_gain_source: design.gain_source,
        identified_delay_margin_s: identified
            .as_ref()
            .ok()
            .and_then(|d| d.margin.critical)
            .map(|c| c.delay_margin_s),
        identified_gain: identified.map(|d| d.gain).unwrap_or_default(),
        initial_is_identified: !matches!(resolved.initial, crate::setup::InitialSource::Table),
        simulated_max_delay_s: lo,
        simulated_first_unstable_s: hi,
        period_s: resolved.scenario.run.period_s,
        sampling_delay_s: resolved.scenario.run.period_s / 2.0,
        criterion: CRITERION,
        step_weighting: resolved.config.train.weighting,
        window_s: window,
        horizon_s: m.horizon_s,
        thesis_stable_s: m.thesis_stable_s,
        thesis_unstable_s: m.thesis_unstable_s,
        within_thesis_bracket: within,
        evaluations,
        two_stage: crate::timeline::catch_search(resolved, crate::timeline::CATCH_STEP_S, hi),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// With and without judging ahead, the pendulum's search lists the same verdicts, bit for
    /// bit, in the order of the rounds run one after the other, and ends on the same bracket.
    #[test]
    fn judging_ahead_changes_nothing_in_the_pendulum_search() {
        let resolved = ResolvedScenario::load("pendulum").unwrap();
        let window = window_for(&design_loop(&resolved).unwrap(), resolved.margin.horizon_s);
        let first = Search::Start {
            max: resolved.margin.search_max_s,
            tolerance: resolved.margin.tolerance_s,
        };
        let run = |speculate| search(&resolved, Subject::Native, window, first, speculate).unwrap();
        let (ahead, in_turn) = (run(true), run(false));
        let bits = |b: &Bisection<Verdict>| {
            let verdicts = b.evaluations.iter().map(|v| {
                let figures = (v.delay_s.to_bits(), v.growth_rate_per_s.to_bits());
                (figures, v.stable, v.outcome)
            });
            (verdicts.collect::<Vec<_>>(), b.lo.to_bits(), b.hi.to_bits())
        };
        assert_eq!(bits(&ahead), bits(&in_turn));
        let delays: Vec<f64> = ahead.evaluations.iter().map(|v| v.delay_s).collect();
        let stable: Vec<bool> = ahead.evaluations.iter().map(|v| v.stable).collect();
        assert_eq!(
            bisection::tests::in_turn(first, |d| stable
                [delays.iter().position(|&x| x == d).unwrap()]),
            Ok((delays.clone(), ahead.lo, ahead.hi))
        );
        assert_eq!(ahead.evaluations.len(), 18);
        assert_eq!(ahead.lo, 0.022473708276177413);
    }
}
