//! The rig's step experiment (thesis 3.4, step (2)): ±V steps as the falling pendulum passes
//! 10°, 15° and 20°, θ̇ and θ̈ from the measured angle, least squares into the 4-rule grid.

use fnn::identify::{self, IdentifyError, Kinematic, RuleFitRows};
use fnn::FuzzyGrid;
use hil_common::scenario::{SensorSpec, StepSpec};
use plant_sim::sampling::{self, Answer, PathOptions, PlantPath, Sample};
use plant_sim::{Plant, Sensor};
use serde::Serialize;
use std::convert::Infallible;

/// Table 3-2 of the thesis (rig, volts), for comparison beside the fit: points and W_i rows.
pub const TABLE_3_2: [([f64; 2], [[f64; 2]; 3]); 4] = [
    (
        [-2.0, -0.2],
        [[-0.9817, 1.0], [103.1952, 0.0], [-3.1467, 0.0]],
    ),
    ([-2.0, 0.2], [[0.4661, 1.0], [152.4319, 0.0], [2.2814, 0.0]]),
    (
        [2.0, -0.2],
        [[0.2178, 1.0], [-130.6724, 0.0], [2.9839, 0.0]],
    ),
    ([2.0, 0.2], [[-0.5134, 1.0], [173.9211, 0.0], [1.8731, 0.0]]),
];

/// One step record: where it was triggered and what it measured.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StepRecord {
    /// The trigger angle, degrees.
    pub trigger_deg: f64,
    /// +1 or −1: which side of upright.
    pub side: f64,
    /// The step, volts (signed).
    pub volts: f64,
    /// Samples kept for the fit (those with a full differentiation window, away from the step).
    pub samples: usize,
    /// Largest |θ| in the record, degrees.
    pub max_abs_theta_deg: f64,
    /// Largest |θ̇| in the record, rad/s.
    pub max_abs_rate: f64,
}

/// The experiment's data, ready for eq. (6)-(7).
#[derive(Debug, Clone)]
pub struct StepData {
    /// (x, u, ẋ) with x = [θ̇, θ] and ẋ = [θ̈, θ̇] as estimated from the readings.
    pub rows: Vec<(Vec<f64>, f64, Vec<f64>)>,
    /// The step records.
    pub records: Vec<StepRecord>,
}

/// The identified model: per-rule fits, the step records and the samples used.
#[derive(Debug, Clone, PartialEq)]
pub struct StepFit {
    /// Each rule's fit.
    pub fits: Vec<RuleFitRows>,
    /// The step records.
    pub records: Vec<StepRecord>,
    /// Samples the fit used.
    pub samples: usize,
}

/// Runs every step of the experiment on `plant` (state [θ̇, θ]) with the rig's sensor, each
/// through the shared sample path ([`sampling::run`]) behind the `StepTrial` seam.
pub fn run_steps(
    plant: &(dyn Plant + 'static),
    sensor: Option<&SensorSpec>,
    spec: &StepSpec,
    period_s: f64,
    substeps: u32,
) -> StepData {
    let mut sensor = sensor.map(Sensor::new);
    let window_steps = (spec.window_s / period_s).round() as usize;
    let m = spec.smoothing_half_width;
    let mut data = StepData {
        rows: Vec::new(),
        records: Vec::new(),
    };
    for &trigger_deg in &spec.trigger_deg {
        for side in [1.0, -1.0] {
            for volts in [spec.volts, -spec.volts] {
                let release = side
                    * (trigger_deg - spec.release_before_deg)
                        .max(0.0)
                        .to_radians();
                let mut trial = StepTrial {
                    sensor: &mut sensor,
                    trigger: trigger_deg.to_radians(),
                    bound: spec.bound_deg.to_radians(),
                    volts,
                    window_steps,
                    step_at: None,
                    readings: Vec::new(),
                    inputs: Vec::new(),
                    max_theta: 0.0,
                    max_rate: 0.0,
                };
                // Free fall to the trigger, then the step for `window_s` or until the bound.
                let limit = 20 * window_steps + (2.0 / period_s) as usize;
                let mut native = plant_sim::Native::new(plant, substeps, &[0.0, release]);
                let mut path = PlantPath::new(PathOptions::open_loop(period_s));
                let mut plants = sampling::Plants::new(&mut native, None);
                let steps = limit.saturating_sub(1) as u64;
                let Ok(_) = sampling::run(&mut plants, &mut path, &mut trial, steps);
                let record = trial.keep(&mut data.rows, period_s, m, trigger_deg, side);
                data.records.push(record);
            }
        }
    }
    data
}

/// One step of the experiment as a seam: free fall to the trigger angle, then the step, the
/// sensor's reading of θ every sample.
struct StepTrial<'a> {
    sensor: &'a mut Option<Sensor>,
    trigger: f64,
    bound: f64,
    volts: f64,
    window_steps: usize,
    step_at: Option<usize>,
    readings: Vec<f64>,
    inputs: Vec<f64>,
    max_theta: f64,
    max_rate: f64,
}

impl StepTrial<'_> {
    /// Differentiates the readings into `rows` (θ̇ and θ̈ by the smoothing window of half-width
    /// `m`), away from the step, and returns the record.
    fn keep(
        &self,
        rows: &mut Vec<(Vec<f64>, f64, Vec<f64>)>,
        period_s: f64,
        m: usize,
        trigger_deg: f64,
        side: f64,
    ) -> StepRecord {
        let derivatives = identify::differentiate(&self.readings, period_s, m);
        let mut kept = 0;
        for (i, [theta, rate, accel]) in derivatives.into_iter().enumerate() {
            let k = i + m;
            // A window that straddles the step would smear θ̈ across it.
            if self.step_at.is_some_and(|s| k + m >= s && k < s + m) {
                continue;
            }
            rows.push((vec![rate, theta], self.inputs[k], vec![accel, rate]));
            kept += 1;
        }
        StepRecord {
            trigger_deg,
            side,
            volts: self.volts,
            samples: kept,
            max_abs_theta_deg: self.max_theta.to_degrees(),
            max_abs_rate: self.max_rate,
        }
    }
}

impl sampling::Seam for StepTrial<'_> {
    type Error = Infallible;

    fn due(&mut self, _k: u64, _t: f64) -> Result<bool, Self::Error> {
        Ok(true)
    }

    /// The step once θ passes the trigger; the end at the bound or after the window.
    fn exchange(&mut self, s: &Sample<'_>) -> Result<Answer, Infallible> {
        let (k, theta) = (s.k as usize, s.x[1]);
        let triggered = self.step_at.is_some() || theta.abs() >= self.trigger;
        if triggered && self.step_at.is_none() {
            self.step_at = Some(k);
        }
        let ended = self.step_at.is_some_and(|at| k >= at + self.window_steps);
        if theta.abs() > self.bound || ended {
            return Ok(Answer {
                command: None,
                stop: true,
            });
        }
        let u = if triggered { self.volts } else { 0.0 };
        Ok(Answer {
            command: Some((u, 0.0)),
            stop: false,
        })
    }

    fn record(&mut self, s: &Sample<'_>, answer: &Answer, _: &[f64]) -> Result<(), Infallible> {
        let Some((u, _)) = answer.command else {
            return Ok(());
        };
        let (rate, theta) = (s.x[0], s.x[1]);
        self.readings.push(match self.sensor {
            Some(sensor) => sensor.read(theta),
            None => theta,
        });
        self.inputs.push(u);
        self.max_theta = self.max_theta.max(theta.abs());
        self.max_rate = self.max_rate.max(rate.abs());
        Ok(())
    }

    fn period_end(&self, _k: u64, _t: f64, h: f64) -> sampling::PeriodEnd {
        sampling::PeriodEnd::After(h)
    }
}

/// Mean over the rules of the θ̈ row's θ coefficient (â) and input gain (k̂_v), from W_i rows
/// (row j of Aᵀ holds ∂ẋ/∂x_j, the last row Bᵀ).
pub fn gravity_and_gain_rows(w: &[Vec<Vec<f64>>], angle: usize, rate: usize) -> (f64, f64) {
    let count = w.len().max(1) as f64;
    let n = w.first().map_or(0, |w| w.len() - 1);
    let gravity = w.iter().map(|w| w[angle][rate]).sum::<f64>() / count;
    let gain = w.iter().map(|w| w[n][rate]).sum::<f64>() / count;
    (gravity, gain)
}

/// The identified θ̈ row in the pendulum's structural form, for the state estimator: gravity
/// â sin θ, friction f̂ θ̇ and gain k̂_v (means over the rules).
pub fn acceleration_model(
    w: &[Vec<Vec<f64>>],
    angle: usize,
    rate: usize,
) -> fnn::sense::AccelerationModel {
    let count = w.len().max(1) as f64;
    let (gravity, gain) = gravity_and_gain_rows(w, angle, rate);
    let friction = w.iter().map(|w| w[rate][rate]).sum::<f64>() / count;
    fnn::sense::AccelerationModel {
        gravity,
        friction,
        gain,
    }
}

/// The whole of step (2): run the steps, differentiate, fit.
pub fn identify_steps(
    plant: &(dyn Plant + 'static),
    sensor: Option<&SensorSpec>,
    spec: &StepSpec,
    grid: &FuzzyGrid,
    kinematic: &[Kinematic],
    period_s: f64,
    substeps: u32,
) -> Result<StepFit, IdentifyError> {
    let data = run_steps(plant, sensor, spec, period_s, substeps);
    let fits = identify::least_squares_rows(grid, &data.rows, kinematic)?;
    Ok(StepFit {
        fits,
        records: data.records,
        samples: data.rows.len(),
    })
}
