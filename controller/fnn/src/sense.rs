//! State from the rig's encoder (thesis 3.4: θ̇ and θ̈ come from the measured angle).
//!
//! A fading-memory polynomial filter (critically damped α-β-γ): its error dynamics have a triple
//! pole at e^(−ωh), and it tracks a constant acceleration without steady-state error, so at the
//! loop's crossover (≈ 1.8 rad/s ≪ ω) it adds almost no phase. Given an identified model
//! θ̈ = â sin θ + f̂ θ̇ + k̂ u, the third state is the model's residual instead of the whole
//! acceleration, so the known input's steps (the swing-up's bang-bang) cause no lag.

use serde::{Deserialize, Serialize};

/// Which states the estimator fills, and how fast it follows.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct EstimatorConfig {
    /// The measured state (an angle) and the state that is its rate.
    pub position: usize,
    /// The state that is its rate.
    pub velocity: usize,
    /// The filter's bandwidth, rad/s.
    pub bandwidth_rad_s: f64,
    /// Sample period, s.
    pub period_s: f64,
    /// The identified model the prediction uses (none: constant acceleration).
    #[serde(default)]
    pub model: Option<AccelerationModel>,
}

/// θ̈ = gravity·sin θ + friction·θ̇ + gain·u, with identified coefficients.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct AccelerationModel {
    /// â, s⁻².
    pub gravity: f64,
    /// Friction coefficient, 1/s (negative: damping).
    pub friction: f64,
    /// k̂_v, rad/s² per unit input.
    pub gain: f64,
}

impl AccelerationModel {
    fn at(&self, theta: f64, rate: f64, u: f64) -> f64 {
        self.gravity * theta.sin() + self.friction * rate + self.gain * u
    }
}

/// Position, rate and acceleration estimates from position readings alone.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Estimator {
    h: f64,
    alpha: f64,
    beta: f64,
    gamma: f64,
    model: Option<AccelerationModel>,
    position: f64,
    rate: f64,
    /// The acceleration, or with a model the residual the model leaves.
    residual: f64,
    started: bool,
}

impl Estimator {
    /// Gains of the fading-memory filter with discount θ = e^(−ωh):
    /// α = 1 − θ³, β = 1.5(1 − θ)²(1 + θ), γ = 0.5(1 − θ)³.
    pub fn new(bandwidth_rad_s: f64, period_s: f64, model: Option<AccelerationModel>) -> Self {
        let theta = (-bandwidth_rad_s * period_s).exp();
        Self {
            h: period_s,
            alpha: 1.0 - theta.powi(3),
            beta: 1.5 * (1.0 - theta).powi(2) * (1.0 + theta),
            gamma: 0.5 * (1.0 - theta).powi(3),
            model,
            position: 0.0,
            rate: 0.0,
            residual: 0.0,
            started: false,
        }
    }

    fn acceleration(&self, u: f64) -> f64 {
        self.residual
            + self
                .model
                .map_or(0.0, |m| m.at(self.position, self.rate, u))
    }

    /// One reading and the input applied since the last one in; (position, rate, acceleration)
    /// out. The first reading starts at rest.
    pub fn update(&mut self, reading: f64, u_applied: f64) -> (f64, f64, f64) {
        if !self.started {
            self.started = true;
            self.position = reading;
            return (reading, 0.0, self.acceleration(u_applied));
        }
        let h = self.h;
        let acc = self.acceleration(u_applied);
        let p = self.position + h * self.rate + 0.5 * h * h * acc;
        let v = self.rate + h * acc;
        let r = reading - p;
        self.position = p + self.alpha * r;
        self.rate = v + self.beta / h * r;
        self.residual += 2.0 * self.gamma / (h * h) * r;
        (self.position, self.rate, self.acceleration(u_applied))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_constant_acceleration_is_tracked_without_error() {
        let h = 1e-3;
        let mut e = Estimator::new(60.0, h, None);
        let mut last = (0.0, 0.0, 0.0);
        for k in 0..2000 {
            let t = k as f64 * h;
            last = e.update(0.1 + 0.5 * t + 1.5 * t * t, 0.0);
        }
        let t = 1999.0 * h;
        assert!((last.0 - (0.1 + 0.5 * t + 1.5 * t * t)).abs() < 1e-9);
        assert!((last.1 - (0.5 + 3.0 * t)).abs() < 1e-7, "{last:?}");
        assert!((last.2 - 3.0).abs() < 1e-5, "{last:?}");
    }

    #[test]
    fn errors_decay_at_the_triple_pole() {
        // Error after a position jump: ~ k² θ^k, so the envelope falls by θ per sample.
        let (omega, h) = (60.0, 1e-3);
        let mut e = Estimator::new(omega, h, None);
        e.update(0.0, 0.0);
        let errors: Vec<f64> = (0..600).map(|_| e.update(1.0, 0.0).0 - 1.0).collect();
        let theta = (-omega * h).exp();
        let k = 500usize;
        let predicted = theta.powi(k as i32) * (k * k) as f64;
        assert!(errors[k].abs() < predicted, "{} vs {predicted}", errors[k]);
        assert!(errors[k].abs() < 1e-7);
    }

    #[test]
    fn a_sine_at_the_loop_crossover_keeps_its_phase() {
        // At 1.77 rad/s the rate estimate of sin(ωt) lags by under 1 mrad (the pendulum loop's
        // phase margin is 40 mrad): an equivalent delay below 0.5 ms.
        let (w, h) = (1.77, 1e-3);
        let mut e = Estimator::new(60.0, h, None);
        let (mut in_phase, mut quadrature) = (0.0, 0.0);
        // Whole cycles after the start-up transient, so the correlation has no leakage.
        let (from, to) = (5.0, 5.0 + 10.0 * std::f64::consts::TAU / w);
        for k in 0..=(to / h) as usize {
            let t = k as f64 * h;
            let (_, v, _) = e.update((w * t).sin(), 0.0);
            if t >= from {
                in_phase += v * (w * t).cos();
                quadrature += v * (w * t).sin();
            }
        }
        let lag = quadrature.atan2(in_phase);
        assert!(lag.abs() < 1e-3, "phase {lag} rad");
    }

    #[test]
    fn a_known_input_step_causes_no_lag_with_the_model() {
        // θ̈ = 8 u, u stepping between ±10: the model-aware estimate of θ̇ is exact; the
        // constant-acceleration one lags after every step.
        let h = 1e-3;
        let model = AccelerationModel {
            gravity: 0.0,
            friction: 0.0,
            gain: 8.0,
        };
        let mut with_model = Estimator::new(60.0, h, Some(model));
        let mut without = Estimator::new(60.0, h, None);
        let (mut p, mut v) = (0.0, 0.0);
        let (mut worst_with, mut worst_without) = (0.0f64, 0.0f64);
        let mut u = 0.0;
        for k in 0..3000 {
            let (_, vw, _) = with_model.update(p, u);
            let (_, vo, _) = without.update(p, u);
            worst_with = worst_with.max((vw - v).abs());
            worst_without = worst_without.max((vo - v).abs());
            u = if (k / 500) % 2 == 0 { 10.0 } else { -10.0 };
            p += h * v + 0.5 * h * h * 8.0 * u;
            v += h * 8.0 * u;
        }
        assert!(worst_with < 1e-9, "{worst_with}");
        assert!(worst_without > 0.5, "{worst_without}");
    }
}
