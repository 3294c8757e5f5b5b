//! The rig's step experiment (thesis 3.4, step (2)): ±V steps as the falling pendulum passes
//! 10°, 15° and 20°, θ̇ and θ̈ from the measured angle, least squares into the 4-rule grid.

use fnn::identify::{self, IdentifyError, Kinematic, RuleFitRows};
use fnn::FuzzyGrid;
use hil_common::scenario::{SensorSpec, StepSpec};
use plant_sim::{Plant, Rk4, Sensor};
use serde::Serialize;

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

/// Runs every step of the experiment on `plant` (state [θ̇, θ]) with the rig's sensor.
pub fn run_steps(
    plant: &dyn Plant,
    sensor: Option<&SensorSpec>,
    spec: &StepSpec,
    period_s: f64,
    substeps: u32,
) -> StepData {
    let mut sensor = sensor.map(Sensor::new);
    let mut rk = Rk4::new(substeps);
    let bound = spec.bound_deg.to_radians();
    let window_steps = (spec.window_s / period_s).round() as usize;
    let m = spec.smoothing_half_width;
    let mut rows = Vec::new();
    let mut records = Vec::new();
    for &trigger_deg in &spec.trigger_deg {
        let trigger = trigger_deg.to_radians();
        for side in [1.0, -1.0] {
            for volts in [spec.volts, -spec.volts] {
                let release = side
                    * (trigger_deg - spec.release_before_deg)
                        .max(0.0)
                        .to_radians();
                let mut x = [0.0, release];
                let (mut readings, mut inputs) = (Vec::new(), Vec::new());
                let mut step_at = None;
                let mut max_theta = 0.0f64;
                let mut max_rate = 0.0f64;
                // Free fall to the trigger, then the step for `window_s` or until the bound.
                let limit = 20 * window_steps + (2.0 / period_s) as usize;
                for k in 0..limit {
                    let triggered = step_at.is_some() || x[1].abs() >= trigger;
                    if triggered && step_at.is_none() {
                        step_at = Some(k);
                    }
                    if x[1].abs() > bound || step_at.is_some_and(|s| k >= s + window_steps) {
                        break;
                    }
                    let u = if triggered { volts } else { 0.0 };
                    let reading = match &mut sensor {
                        Some(s) => s.read(x[1]),
                        None => x[1],
                    };
                    readings.push(reading);
                    inputs.push(u);
                    max_theta = max_theta.max(x[1].abs());
                    max_rate = max_rate.max(x[0].abs());
                    rk.advance(plant, k as f64 * period_s, &mut x, &[u], period_s);
                }
                let derivatives = identify::differentiate(&readings, period_s, m);
                let mut kept = 0;
                for (i, [theta, rate, accel]) in derivatives.into_iter().enumerate() {
                    let k = i + m;
                    // A window that straddles the step would smear θ̈ across it.
                    if step_at.is_some_and(|s| k + m >= s && k < s + m) {
                        continue;
                    }
                    rows.push((vec![rate, theta], inputs[k], vec![accel, rate]));
                    kept += 1;
                }
                records.push(StepRecord {
                    trigger_deg,
                    side,
                    volts,
                    samples: kept,
                    max_abs_theta_deg: max_theta.to_degrees(),
                    max_abs_rate: max_rate,
                });
            }
        }
    }
    StepData { rows, records }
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
    plant: &dyn Plant,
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
