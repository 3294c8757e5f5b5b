//! One sample period of the plant side, written once for `hil simulate`, the lock-step run and the
//! real-time run.
//!
//! Every period [`run`] waits for the sample's instant, swaps the plant if one is due, reads the
//! state and its derivative under the applied input, stops on a non-finite or runaway state,
//! takes the reference and the sensor's reading, hands the [`Sample`] over, records the row, queues
//! the answer on the delay line (thesis Fig. 3-5's transport delay), and integrates to the
//! next sample in parts split at the command's arrival.
//!
//! [`Seam`] is all that differs between the three: what the clock is, how the command arrives (an
//! in-process call, or the link to the controller process), and the columns the row ends with.
//! [`run`] is generic over it, so each seam is monomorphized; it allocates nothing per sample.

use std::time::{Duration, Instant};

use crate::{DelayLine, Sensor, SineReference, Stepper, StepperError, MAX_STATES};

/// One sample as the plant side hands it over.
#[derive(Debug, Clone, Copy)]
pub struct Sample<'a> {
    /// Sample index (the link's sequence number).
    pub k: u64,
    /// Run time, s.
    pub t: f64,
    /// The plant's true state and its derivative under [`Sample::applied`].
    pub x: &'a [f64],
    /// ẋ at [`Sample::x`].
    pub xdot: &'a [f64],
    /// What the controller receives of x: the sensor's reading, NaN for unmeasured states.
    pub x_seen: &'a [f64],
    /// What the controller receives of ẋ.
    pub xdot_seen: &'a [f64],
    /// Reference state and derivative (zeros for regulation).
    pub x_ref: &'a [f64],
    /// ẋ_r.
    pub xdot_ref: &'a [f64],
    /// The input that acted on the plant over the last period.
    pub applied: f64,
    /// The run's final sample.
    pub last: bool,
    /// The sensor's state, where a sensor measures one.
    pub measured: Option<usize>,
}

/// The controller's answer to one sample, as the seam received it.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Answer {
    /// The command to queue and how long after the sample's publication it arrived, s (0 in
    /// lock-step and offline). `None`: nothing to apply (missed, late or rejected).
    pub command: Option<(f64, f64)>,
    /// End the run after this sample.
    pub stop: bool,
}

/// How a sample reaches the controller and its command comes back, and what the clock is.
pub trait Seam {
    /// Why the seam failed (an IPC error); the plant's own failures end the run as [`End`]s.
    type Error;
    /// The clock: returns once sample `k` (run time `t`) is due, `false` to stop before it.
    fn due(&mut self, k: u64, t: f64) -> Result<bool, Self::Error>;
    /// Hands the sample over and returns the controller's answer.
    fn exchange(&mut self, sample: &Sample<'_>) -> Result<Answer, Self::Error>;
    /// Records the sample's row: `head` holds t, the states and (when tracking) the references;
    /// the seam adds its own columns after them. `command` is what was queued.
    fn record(
        &mut self,
        sample: &Sample<'_>,
        answer: &Answer,
        head: &[f64],
    ) -> Result<(), Self::Error>;
    /// Checked after each row: `true` ends the run before the next period is integrated.
    fn stop_requested(&mut self) -> bool {
        false
    }
    /// Where the period after sample `k` (at `t`) ends: at the clock's count of samples,
    /// (k + 1)·h, by default. The HIL run's plant adds a period to the sample's time instead
    /// (t + h), and the open-loop runs step by h itself; each keeps its own so that
    /// trajectories stay bit-identical across releases.
    fn period_end(&self, k: u64, _t: f64, h: f64) -> PeriodEnd {
        PeriodEnd::At((k + 1) as f64 * h)
    }
    /// The input the seam sets for sample `k` itself (an open-loop signal), or `None`, the
    /// default, for the delay line's. The row reads under it, and it holds over the period.
    fn input(&mut self, _k: u64, _t: f64) -> Option<f64> {
        None
    }
    /// A plant was swapped in at `t`; the hand-over took `handover`.
    fn swapped(&mut self, _t: f64, _swap: &Swap, _handover: Duration) {}
    /// The path enters a plant call for the sample at `t` (the plant process's watchdog).
    #[inline]
    fn plant_call(&mut self, _call: crate::watchdog::PlantCall, _t: f64) {}
    /// The plant call returned.
    #[inline]
    fn plant_returned(&mut self) {}
}

/// Where a period ends.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum PeriodEnd {
    /// At this run time, s.
    At(f64),
    /// After exactly this long, s.
    After(f64),
}

/// A plant to swap in at a sample boundary.
pub struct Swap {
    /// Run time of the swap, s (the sample boundary nearest to it).
    pub at_s: f64,
    /// The plant that takes over.
    pub to: Box<dyn Stepper>,
    /// What the user named (scenario or FMU).
    pub label: String,
}

/// How the run ended.
#[derive(Debug, Clone, PartialEq)]
pub enum End {
    /// Sample `last` was the final one: the duration ran out, or the seam stopped after it.
    Ran {
        /// Index of the last sample recorded.
        last: u64,
    },
    /// The clock stopped the run before sample `k`.
    Stopped {
        /// The sample that did not run.
        k: u64,
    },
    /// The state or its derivative went non-finite (or beyond the bound) at sample `k`, which
    /// is not recorded.
    Diverged {
        /// The sample.
        k: u64,
        /// Why, with the time and state.
        message: String,
    },
    /// The plant refused a read or a step at sample `k`.
    PlantFailed {
        /// The sample.
        k: u64,
        /// The plant's refusal.
        error: StepperError,
    },
    /// The swap's hand-over failed at sample `k`.
    SwapFailed {
        /// The sample.
        k: u64,
        /// What failed.
        message: String,
    },
}

/// The plant side's per-sample state: the sensor, the reference, the delay line and the buffers.
pub struct PlantPath {
    period_s: f64,
    delay_s: f64,
    divergence_bound: Option<f64>,
    reference: Option<SineReference>,
    sensor: Option<Sensor>,
    delay: DelayLine,
    x: [f64; MAX_STATES],
    xdot: [f64; MAX_STATES],
    x_seen: [f64; MAX_STATES],
    xdot_seen: [f64; MAX_STATES],
    x_ref: [f64; MAX_STATES],
    xdot_ref: [f64; MAX_STATES],
    head: [f64; 1 + 2 * MAX_STATES],
}

/// What [`PlantPath`] is built from.
#[derive(Debug, Clone)]
pub struct PathOptions {
    /// Sample period h, s.
    pub period_s: f64,
    /// Transport delay added to every command, s.
    pub delay_s: f64,
    /// Longest time a command may wait on the delay line, s (sizes it, once).
    pub max_wait_s: f64,
    /// |x_j| beyond this ends the run as diverged (∞: non-finite values only). `None`: the path
    /// judges no divergence and records what the plant does (an open-loop run, whose rows are
    /// judged afterwards).
    pub divergence_bound: Option<f64>,
    /// The tracking reference.
    pub reference: Option<SineReference>,
    /// The rig's sensor: the controller then receives one measured state only.
    pub sensor: Option<Sensor>,
}

impl PathOptions {
    /// An offline open-loop run's path: no transport delay, no reference or sensor, and no
    /// divergence judged (the run stops itself, or its rows are judged afterwards).
    pub fn open_loop(period_s: f64) -> Self {
        Self {
            period_s,
            delay_s: 0.0,
            max_wait_s: 0.0,
            divergence_bound: None,
            reference: None,
            sensor: None,
        }
    }
}

impl PlantPath {
    /// The path for these options; allocates the delay line, once.
    pub fn new(options: PathOptions) -> Self {
        Self {
            period_s: options.period_s,
            delay_s: options.delay_s,
            divergence_bound: options.divergence_bound,
            delay: DelayLine::new(options.max_wait_s, options.period_s, 0.0),
            reference: options.reference,
            sensor: options.sensor,
            x: [0.0; MAX_STATES],
            xdot: [0.0; MAX_STATES],
            x_seen: [0.0; MAX_STATES],
            xdot_seen: [0.0; MAX_STATES],
            x_ref: [0.0; MAX_STATES],
            xdot_ref: [0.0; MAX_STATES],
            head: [0.0; 1 + 2 * MAX_STATES],
        }
    }

    /// Whether rows carry the reference.
    pub fn tracking(&self) -> bool {
        self.reference.is_some()
    }

    /// The sensor's state, where one measures.
    pub fn measured(&self) -> Option<usize> {
        self.sensor.as_ref().map(Sensor::state)
    }

    /// The state last read: at the end of a diverged run, the state that diverged.
    pub fn state(&self, n: usize) -> &[f64] {
        &self.x[..n]
    }

    /// Commands the delay line lost because it was full (0 when sized for the delay).
    pub fn commands_dropped(&self) -> u64 {
        self.delay.dropped()
    }

    /// Reads sample `k`: state, derivative under the applied input (the seam's `own`, or the
    /// delay line's), reference and sensor.
    #[inline]
    fn read<P: Stepper + ?Sized>(
        &mut self,
        plant: &mut P,
        k: u64,
        t: f64,
        n: usize,
        own: Option<f64>,
    ) -> Result<f64, End> {
        let applied = own.unwrap_or_else(|| self.delay.applied());
        let failed = |error| End::PlantFailed { k, error };
        if own.is_some() {
            // The row's own input first: an output with direct feedthrough reads under it.
            plant
                .read_derivatives(t, applied, &mut self.xdot[..n])
                .map_err(failed)?;
        }
        plant.read_state(&mut self.x[..n]).map_err(failed)?;
        let diverged = |message| End::Diverged { k, message };
        self.state_diverged(t, n)
            .map_or(Ok(()), |m| Err(diverged(m)))?;
        if own.is_none() {
            plant
                .read_derivatives(t, applied, &mut self.xdot[..n])
                .map_err(failed)?;
        }
        self.derivatives_diverged(t, n)
            .map_or(Ok(()), |m| Err(diverged(m)))?;
        if let Some(r) = &self.reference {
            r.at(t, &mut self.x_ref[..n], &mut self.xdot_ref[..n]);
        }
        if let Some(s) = &mut self.sensor {
            s.measure(
                &self.x[..n],
                &mut self.x_seen[..n],
                &mut self.xdot_seen[..n],
            );
        }
        Ok(applied)
    }

    /// Why the state read at `t` ends the run, or None while it is finite and in bounds.
    fn state_diverged(&self, t: f64, n: usize) -> Option<String> {
        let x = &self.x[..n];
        let bound = self.divergence_bound?;
        if x.iter().any(|v| !v.is_finite()) {
            Some(format!(
                "the plant state went non-finite at t = {t} s: x = {x:?}"
            ))
        } else if x.iter().any(|v| v.abs() > bound) {
            Some(format!(
                "the plant state left |x| <= {bound} at t = {t} s: x = {x:?}"
            ))
        } else {
            None
        }
    }

    /// Why the derivatives read at `t` end the run, or None while they are finite.
    fn derivatives_diverged(&self, t: f64, n: usize) -> Option<String> {
        let (x, xdot) = (&self.x[..n], &self.xdot[..n]);
        (self.divergence_bound.is_some() && xdot.iter().any(|v| !v.is_finite())).then(|| {
            format!("the plant's derivatives went non-finite at t = {t} s: x = {x:?}, ẋ = {xdot:?}")
        })
    }

    /// The sample just read.
    fn sample(&self, k: u64, t: f64, n: usize, applied: f64, last: bool) -> Sample<'_> {
        // Without a sensor the controller sees the true state.
        let (x_seen, xdot_seen) = match self.sensor {
            Some(_) => (&self.x_seen[..n], &self.xdot_seen[..n]),
            None => (&self.x[..n], &self.xdot[..n]),
        };
        Sample {
            k,
            t,
            x: &self.x[..n],
            xdot: &self.xdot[..n],
            x_seen,
            xdot_seen,
            x_ref: &self.x_ref[..n],
            xdot_ref: &self.xdot_ref[..n],
            applied,
            last,
            measured: self.measured(),
        }
    }

    /// Queues the answer's command: it acts `delay_s` after its arrival. A plant that cannot
    /// split a period takes a command that arrived inside one from the next sample on.
    fn queue(&mut self, answer: &Answer, t: f64, splits: bool) {
        let Some((u, arrived_after)) = answer.command else {
            return;
        };
        let acts_after = match splits || arrived_after == 0.0 {
            true => arrived_after,
            false => self.period_s,
        };
        self.delay.push(t + acts_after + self.delay_s, u);
    }

    /// t, the states and (when tracking) the references: the head of every row.
    fn head(&mut self, t: f64, n: usize) -> usize {
        self.head[0] = t;
        self.head[1..=n].copy_from_slice(&self.x[..n]);
        let mut at = 1 + n;
        if self.reference.is_some() {
            self.head[at..at + n].copy_from_slice(&self.x_ref[..n]);
            at += n;
        }
        at
    }
}

/// The plants of a run: the first (of a static type where the caller knows it, so the offline
/// loop's calls into a native plant are direct), and one to swap in.
pub struct Plants<'a, P: Stepper + ?Sized = dyn Stepper> {
    /// The plant the run starts with.
    pub first: &'a mut P,
    /// A live swap, if asked for.
    pub swap: Option<&'a mut Swap>,
    swapped: bool,
}

impl<'a, P: Stepper + ?Sized> Plants<'a, P> {
    /// The run's plants.
    pub fn new(first: &'a mut P, swap: Option<&'a mut Swap>) -> Self {
        Self {
            first,
            swap,
            swapped: false,
        }
    }

    /// The swapped-in plant, once it is in the loop.
    fn swapped_in(&mut self) -> Option<&mut dyn Stepper> {
        match (&mut self.swap, self.swapped) {
            (Some(s), true) => Some(s.to.as_mut()),
            _ => None,
        }
    }

    /// Swaps at this sample boundary if due: hands the current state to the new plant. True if
    /// it swapped.
    fn swap_if_due<S: Seam>(
        &mut self,
        seam: &mut S,
        t: f64,
        h: f64,
        n: usize,
    ) -> Result<bool, String> {
        let Some(s) = self
            .swap
            .as_deref_mut()
            .filter(|s| !self.swapped && t >= s.at_s - 0.5 * h)
        else {
            return Ok(false);
        };
        self.swapped = true;
        let started = Instant::now();
        let mut x = [0.0; MAX_STATES];
        self.first
            .read_state(&mut x[..n])
            .and_then(|()| s.to.restart(t, &x[..n]))
            .map_err(|e| format!("swap to {}: {e}", s.label))?;
        seam.swapped(t, s, started.elapsed());
        Ok(true)
    }
}

/// Where in the run a period is.
#[derive(Debug, Clone, Copy)]
struct At {
    k: u64,
    t: f64,
    h: f64,
    n: usize,
    last: bool,
    splits: bool,
}

/// Runs samples 0 to `steps` (or until the seam stops the run, or the plant fails or diverges).
pub fn run<P: Stepper + ?Sized, S: Seam>(
    plants: &mut Plants<'_, P>,
    path: &mut PlantPath,
    seam: &mut S,
    steps: u64,
) -> Result<End, S::Error> {
    let h = path.period_s;
    let n = plants.first.states();
    let mut splits = plants.first.splits_periods();
    for k in 0..=steps {
        let t = k as f64 * h;
        if !seam.due(k, t)? {
            return Ok(End::Stopped { k });
        }
        match plants.swap_if_due(seam, t, h, n) {
            Ok(true) => splits = plants.swapped_in().is_some_and(|p| p.splits_periods()),
            Ok(false) => {}
            Err(message) => return Ok(End::SwapFailed { k, message }),
        }
        let last = k == steps;
        let at = At {
            k,
            t,
            h,
            n,
            last,
            splits,
        };
        let ended = match plants.swapped_in() {
            Some(plant) => period(plant, path, seam, at)?,
            None => period(&mut *plants.first, path, seam, at)?,
        };
        if let Some(end) = ended {
            return Ok(end);
        }
    }
    Ok(End::Ran { last: steps })
}

/// One period: read, hand over, record, queue, integrate. `Some` ends the run.
#[inline]
fn period<P: Stepper + ?Sized, S: Seam>(
    plant: &mut P,
    path: &mut PlantPath,
    seam: &mut S,
    at: At,
) -> Result<Option<End>, S::Error> {
    let At {
        k,
        t,
        h,
        n,
        last,
        splits,
    } = at;
    let own = seam.input(k, t);
    seam.plant_call(crate::watchdog::PlantCall::Read, t);
    let read = path.read(plant, k, t, n, own);
    seam.plant_returned();
    let applied = match read {
        Ok(applied) => applied,
        Err(end) => return Ok(Some(end)),
    };
    let width = path.head(t, n);
    let sample = path.sample(k, t, n, applied, last);
    let answer = seam.exchange(&sample)?;
    seam.record(&sample, &answer, &path.head[..width])?;
    if let Some(u) = own {
        path.delay.push(t, u);
    }
    path.queue(&answer, t, splits);
    if answer.stop || last || seam.stop_requested() {
        return Ok(Some(End::Ran { last: k }));
    }
    let step = |from, dt, u| plant.step(from, dt, u);
    seam.plant_call(crate::watchdog::PlantCall::Step, t);
    let stepped = match seam.period_end(k, t, h) {
        PeriodEnd::At(end) => path.delay.advance_with(t, end, step),
        PeriodEnd::After(length) => path.delay.advance_by(t, length, step),
    };
    seam.plant_returned();
    Ok(stepped
        .err()
        .map(|error| End::PlantFailed { k: k + 1, error }))
}
