//! Stage 1 of the rig experiment (thesis 3.2, SPEC 3): pump energy in step with the swing, then
//! hand over to the FNN controller (stage 2) near upright.

use serde::{Deserialize, Serialize};

use crate::law::{ControllerStats, LawError, LoopController, Observation};
use crate::sense::{Estimator, EstimatorConfig};
pub use crate::stage::{Stage, StageReport, SwingUpFailure};
use crate::MAX_STATES;

/// Swing-up settings, with the gravity term and voltage gain as identified (not the plant's).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SwingUpConfig {
    /// Index of the angle θ (from upright) and of its rate θ̇.
    pub angle: usize,
    /// Index of θ̇.
    pub rate: usize,
    /// Pump amplitude V_max.
    pub v_max: f64,
    /// Stage 2 takes over at |θ| < this (rad).
    pub handover_rad: f64,
    /// The pump stops at the energy of rest at this angle from upright: 0 pumps to upright
    /// energy (SPEC 3); a few degrees under `handover_rad` arrive slower, a gentler catch.
    #[serde(default)]
    pub arrive_rad: f64,
    /// Stage 1's time limit, s.
    pub time_limit_s: f64,
    /// Identified â (s⁻²) and k̂_v (rad/s² per volt).
    pub gravity: f64,
    /// k̂_v, rad/s² per volt.
    pub gain: f64,
}

/// Pendulum energy E = ½θ̇² + â(cos θ − 1): zero at upright rest, −2â hanging (SPEC 3).
pub fn energy(gravity: f64, theta: f64, theta_dot: f64) -> f64 {
    0.5 * theta_dot * theta_dot + gravity * (theta.cos() - 1.0)
}

/// The energy the pump aims for: E* = â(cos θ_arrive − 1), that of rest at θ_arrive (SPEC 3).
pub fn target_energy(config: &SwingUpConfig) -> f64 {
    config.gravity * (config.arrive_rad.cos() - 1.0)
}

/// The pump: dE/dt = θ̇(k_v V − c θ̇), so V = V_max·sign(k̂_v θ̇) while E < E*, else coast.
/// At rest (θ̇ = 0) it pushes positive, which starts the first swing.
/// `energy` is [`energy`] at the sample (the caller has it already).
pub fn pump(config: &SwingUpConfig, energy: f64, theta_dot: f64) -> f64 {
    if energy >= target_energy(config) {
        return 0.0;
    }
    let direction = theta_dot * config.gain.signum();
    if direction < 0.0 {
        -config.v_max
    } else {
        config.v_max
    }
}

/// θ wrapped to (−π, π].
pub fn wrap_angle(theta: f64) -> f64 {
    let two_pi = std::f64::consts::TAU;
    let w = theta - two_pi * (theta / two_pi).round();
    if w <= -std::f64::consts::PI {
        w + two_pi
    } else {
        w
    }
}

/// The rig's controller: estimator on the encoder angle, swing-up, then the FNN controller.
pub struct Staged {
    inner: Box<dyn LoopController>,
    estimator: Option<(Estimator, EstimatorConfig)>,
    swing: Option<SwingUpConfig>,
    u_limit: Option<f64>,
    x: [f64; MAX_STATES],
    xdot: [f64; MAX_STATES],
    report: StageReport,
    last_rate_sign: f64,
    last_command: f64,
    closest: f64,
    rejected: u64,
}

impl Staged {
    /// Wraps the stage-2 controller (built without its own command limit: this applies it).
    pub fn new(
        inner: Box<dyn LoopController>,
        estimator: Option<EstimatorConfig>,
        swing: Option<SwingUpConfig>,
        u_limit: Option<f64>,
    ) -> Self {
        let authority = swing.map_or(f64::NAN, |s| (s.gain * u_limit.unwrap_or(s.v_max)).abs());
        Self {
            inner,
            estimator: estimator
                .map(|c| (Estimator::new(c.bandwidth_rad_s, c.period_s, c.model), c)),
            swing,
            u_limit,
            x: [0.0; MAX_STATES],
            xdot: [0.0; MAX_STATES],
            report: StageReport {
                stage: if swing.is_some() {
                    Stage::SwingUp
                } else {
                    Stage::Balance
                },
                handover_s: None,
                handover_state: None,
                handover_rad: swing.map_or(f64::NAN, |s| s.handover_rad),
                swings: 0,
                // Hanging at rest is the least energy there is (finite, so reports serialize).
                peak_energy: swing.map_or(0.0, |s| -2.0 * s.gravity),
                stage2_peak_demand: 0.0,
                stage2_saturated_samples: 0,
                authority_rad_s2: authority,
                fell_at_s: None,
                failure: None,
            },
            last_rate_sign: 0.0,
            last_command: 0.0,
            closest: f64::INFINITY,
            rejected: 0,
        }
    }

    /// Fills `self.x`, `self.xdot` from the observation (estimating what is not measured).
    fn observe(&mut self, obs: &Observation<'_>) -> Result<(), LawError> {
        let n = self.inner.states();
        if obs.x.len() != n || obs.xdot.len() != n {
            return Err(LawError::Dimension {
                given: obs.x.len(),
                expected: n,
            });
        }
        match &mut self.estimator {
            Some((est, c)) => {
                let reading = obs.x[c.position];
                if !reading.is_finite() {
                    return Err(LawError::NonFiniteInput { field: "x" });
                }
                let (p, v, a) = est.update(reading, obs.u_applied);
                self.x[c.position] = p;
                self.x[c.velocity] = v;
                self.xdot[c.velocity] = a;
                self.xdot[c.position] = v;
            }
            None => {
                self.x[..n].copy_from_slice(obs.x);
                self.xdot[..n].copy_from_slice(obs.xdot);
            }
        }
        if let Some(s) = &self.swing {
            self.x[s.angle] = wrap_angle(self.x[s.angle]);
        }
        Ok(())
    }

    /// The stage logic on the state [`Self::observe`] filled in.
    fn typed_step(&mut self, obs: &Observation<'_>) -> Result<f64, LawError> {
        let n = self.inner.states();
        if let Some(s) = self.swing {
            let (theta, rate) = (self.x[s.angle], self.x[s.rate]);
            match self.report.stage {
                Stage::SwingUp if theta.abs() < s.handover_rad => {
                    self.report.stage = Stage::Balance;
                    self.report.handover_s = Some(obs.t);
                    self.report.handover_state = Some([rate, theta]);
                }
                Stage::SwingUp if obs.t >= s.time_limit_s => {
                    self.report.stage = Stage::Failed;
                    self.report.failure = Some(SwingUpFailure {
                        handover_deg: s.handover_rad.to_degrees(),
                        time_limit_s: s.time_limit_s,
                        closest_deg: self.closest.to_degrees(),
                        peak_energy: self.report.peak_energy,
                        target_energy: target_energy(&s),
                        hanging_energy: -2.0 * s.gravity,
                        authority_rad_s2: (s.gain * s.v_max).abs(),
                    });
                    self.last_command = 0.0;
                    return Ok(0.0);
                }
                Stage::SwingUp => {
                    self.closest = self.closest.min(theta.abs());
                    let e = energy(s.gravity, theta, rate);
                    self.report.peak_energy = self.report.peak_energy.max(e);
                    let sign = rate.signum();
                    if rate != 0.0 && self.last_rate_sign != 0.0 && sign != self.last_rate_sign {
                        self.report.swings += 1;
                    }
                    if rate != 0.0 {
                        self.last_rate_sign = sign;
                    }
                    let v = pump(&s, e, rate);
                    self.last_command = v;
                    return Ok(v);
                }
                Stage::Failed => return Ok(0.0),
                Stage::Balance => {
                    if theta.abs() > std::f64::consts::FRAC_PI_2 && self.report.fell_at_s.is_none()
                    {
                        self.report.fell_at_s = Some(obs.t);
                    }
                }
            }
        }
        let inner_obs = Observation {
            x: &self.x[..n],
            xdot: &self.xdot[..n],
            ..*obs
        };
        let demand = self.inner.step(&inner_obs)?;
        self.report.stage2_peak_demand = self.report.stage2_peak_demand.max(demand.abs());
        let command = match self.u_limit {
            Some(limit) if demand.abs() > limit => {
                self.report.stage2_saturated_samples += 1;
                demand.clamp(-limit, limit)
            }
            _ => demand,
        };
        self.last_command = command;
        Ok(command)
    }
}

impl LoopController for Staged {
    fn step(&mut self, obs: &Observation<'_>) -> Result<f64, LawError> {
        // Samples this wrapper refuses (before the FNN sees them) are counted here; the FNN
        // counts its own.
        if let Err(e) = self.observe(obs) {
            self.rejected += 1;
            return Err(e);
        }
        self.typed_step(obs)
    }

    fn states(&self) -> usize {
        self.inner.states()
    }

    fn rules(&self) -> usize {
        self.inner.rules()
    }

    fn mu(&self) -> &[f64] {
        self.inner.mu()
    }

    fn gain(&self) -> &[f64] {
        self.inner.gain()
    }

    fn model_error(&self) -> f64 {
        self.inner.model_error()
    }

    fn stats(&self) -> ControllerStats {
        let inner = self.inner.stats();
        ControllerStats {
            rejected_samples: inner.rejected_samples + self.rejected,
            ..inner
        }
    }

    fn last_command(&self) -> f64 {
        self.last_command
    }

    fn weights(&self) -> Vec<Vec<Vec<f64>>> {
        self.inner.weights()
    }

    fn estimate(&self) -> &[f64] {
        &self.x[..self.inner.states()]
    }

    fn stages(&self) -> Option<StageReport> {
        self.swing.map(|_| self.report)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_non_finite_reading_is_refused_and_counted_in_either_stage() {
        use crate::config::ControllerConfig;
        use crate::identify::Kinematic;
        use crate::place::DesiredPoles;
        let w = vec![vec![-0.5, 1.0], vec![149.3, 0.0], vec![8.0, 0.0]];
        let config = ControllerConfig {
            operating_points: vec![vec![-2.0, 2.0], vec![-0.2, 0.2]],
            initial_w: vec![w; 4],
            kinematic: vec![Kinematic { row: 1, state: 0 }],
            poles: DesiredPoles::real(&[-2.0, -1.5]),
            train: crate::train::TrainConfig::default(),
            threshold: 0.2,
            min_regressor_norm: 0.0,
            train_every: 1,
            adapt: true,
            train_input: crate::adapt::TrainInput::Applied,
            law: crate::adapt::ControlLaw::Regulation,
            u_limit: Some(10.0),
            estimator: Some(EstimatorConfig {
                position: 1,
                velocity: 0,
                bandwidth_rad_s: 60.0,
                period_s: 1e-3,
                model: None,
            }),
            swing_up: Some(SwingUpConfig {
                angle: 1,
                rate: 0,
                v_max: 3.0,
                handover_rad: 0.17,
                arrive_rad: 0.0,
                time_limit_s: 20.0,
                gravity: 149.3,
                gain: 8.0,
            }),
        };
        let mut c = crate::dispatch::build(&config).unwrap();
        let zeros = [0.0; 2];
        let step = |c: &mut Box<dyn LoopController>, t: f64, theta: f64| {
            c.step(&Observation {
                t,
                x: &[f64::NAN, theta],
                xdot: &[f64::NAN; 2],
                u_applied: 0.0,
                x_ref: &zeros,
                xdot_ref: &zeros,
            })
        };
        // Hanging: stage 1 pumps; a NaN reading is refused and counted.
        assert_eq!(step(&mut c, 0.0, std::f64::consts::PI), Ok(3.0));
        assert!(step(&mut c, 0.001, f64::NAN).is_err());
        assert_eq!(c.stats().rejected_samples, 1);
        // Near upright: stage 2; the same holds there.
        let mut c = crate::dispatch::build(&config).unwrap();
        assert!(step(&mut c, 0.0, 0.01).is_ok());
        assert_eq!(c.stages().unwrap().stage, Stage::Balance);
        assert!(step(&mut c, 0.001, f64::INFINITY).is_err());
        assert_eq!(c.stats().rejected_samples, 1);
    }

    #[test]
    fn angles_wrap_to_the_half_open_circle() {
        use std::f64::consts::PI;
        for (raw, wrapped) in [
            (0.1, 0.1),
            (2.0 * PI - 0.1, -0.1),
            (-PI, PI),
            (3.0 * PI, PI),
        ] {
            assert!((wrap_angle(raw) - wrapped).abs() < 1e-12, "{raw}");
        }
    }

    #[test]
    fn the_pump_feeds_energy_in_step_with_the_swing() {
        let c = SwingUpConfig {
            angle: 1,
            rate: 0,
            v_max: 10.0,
            handover_rad: 0.17,
            arrive_rad: 0.0,
            time_limit_s: 20.0,
            gravity: 149.3,
            gain: 8.0,
        };
        assert_eq!(
            energy(c.gravity, std::f64::consts::PI, 0.0),
            -2.0 * c.gravity
        );
        // dE/dt = θ̇·k_v·V ≥ 0 whenever it pumps.
        for &(theta, rate) in &[(3.0, 1.0), (3.0, -1.0), (2.0, 4.0), (-2.5, -3.0)] {
            let v = pump(&c, energy(c.gravity, theta, rate), rate);
            assert!(rate * c.gain * v > 0.0, "θ {theta}, θ̇ {rate}: V {v}");
        }
        let at = |c: &SwingUpConfig, theta: f64, rate: f64| {
            pump(c, energy(c.gravity, theta, rate), rate)
        };
        assert_eq!(at(&c, 0.1, 5.0), 0.0, "E > 0: coast");
        assert_eq!(at(&c, std::f64::consts::PI, 0.0), 10.0, "at rest: kick");
        // Aiming at rest 8° from upright: it coasts once E reaches that of rest at 8°.
        let gentle = SwingUpConfig {
            arrive_rad: 8f64.to_radians(),
            ..c
        };
        let e8 = target_energy(&gentle);
        assert!((e8 - energy(c.gravity, 8f64.to_radians(), 0.0)).abs() < 1e-12 && e8 < 0.0);
        let rate_at_20deg = (2.0 * (e8 - energy(c.gravity, 20f64.to_radians(), 0.0))).sqrt();
        assert_eq!(at(&gentle, 20f64.to_radians(), rate_at_20deg + 0.01), 0.0);
        assert_ne!(at(&gentle, 20f64.to_radians(), rate_at_20deg - 0.01), 0.0);
    }
}
