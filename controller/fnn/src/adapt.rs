//! The adaptive rule of thesis section 2.3 with regulation and tracking laws.

use nalgebra::{SMatrix, SVector};

use crate::config::{BuildError, ControllerConfig};
use crate::fuzzy::FuzzyGrid;
use crate::identify::Kinematic;
use crate::law::{ControllerStats, LawError, LoopController, Observation};
use crate::model::{Fnn, LocalModel};
use crate::place::Placer;
use crate::train::{self, TrainConfig};

pub use crate::config::{ControlLaw, TrainInput};

/// The adaptive FNN controller for N states and one input.
#[derive(Debug, Clone)]
pub struct AdaptiveController<const N: usize> {
    fnn: Fnn<N, 1>,
    placer: Placer<N>,
    kinematic: Vec<Kinematic>,
    train: TrainConfig,
    threshold: f64,
    min_regressor_norm: f64,
    train_every: u64,
    /// Samples until the next one that may train (0: this one), counting down from
    /// `train_every` − 1.
    until_due: u64,
    adapt: bool,
    train_input: TrainInput,
    law: ControlLaw,
    u_limit: Option<f64>,
    designed: bool,
    last_command: f64,
    model_error: f64,
    stats: ControllerStats,
}

impl<const N: usize> AdaptiveController<N> {
    /// The controller of `config`, for N states; fails as [`crate::build`] does.
    pub fn new(config: &ControllerConfig) -> Result<Self, BuildError> {
        let grid = FuzzyGrid::new(config.operating_points.clone())?;
        let mut rules = Vec::with_capacity(config.initial_w.len());
        for (i, w) in config.initial_w.iter().enumerate() {
            let model = LocalModel::<N, 1>::from_w_rows(w).ok_or(BuildError::WeightShape {
                rule: i + 1,
                rows: N + 1,
                cols: N,
            })?;
            rules.push(model);
        }
        if let Some(k) = config.kinematic.iter().find(|k| k.row >= N || k.state >= N) {
            return Err(BuildError::Kinematic {
                row: k.row,
                state: k.state,
                states: N,
            });
        }
        if config.train_every == 0 {
            return Err(BuildError::TrainPeriod);
        }
        Ok(Self {
            fnn: Fnn::new(grid, rules)?,
            placer: Placer::new(&config.poles)?,
            kinematic: config.kinematic.clone(),
            train: config.train,
            threshold: config.threshold,
            min_regressor_norm: config.min_regressor_norm,
            train_every: u64::from(config.train_every),
            until_due: 0,
            adapt: config.adapt,
            train_input: config.train_input,
            law: config.law,
            u_limit: config.u_limit,
            designed: false,
            last_command: 0.0,
            model_error: 0.0,
            stats: ControllerStats::default(),
        })
    }

    /// The FNN model as trained so far.
    pub fn fnn(&self) -> &Fnn<N, 1> {
        &self.fnn
    }

    /// Firing strengths and (A_f, B_f) at x: the inference part of a step, for benchmarks.
    pub fn fnn_mut_for_bench(&mut self, x: &SVector<f64, N>) -> LocalModel<N, 1> {
        self.fnn.fire(x);
        self.fnn.inferred()
    }

    /// The state-feedback gain K last placed.
    pub fn gain_matrix(&self) -> &SMatrix<f64, 1, N> {
        self.placer.gain()
    }

    /// Feed-forward u_s = B_f⁺ (ẋ_r − A_f x_r) of the tracking law.
    fn feed_forward(
        model: &LocalModel<N, 1>,
        x_ref: &SVector<f64, N>,
        xdot_ref: &SVector<f64, N>,
    ) -> f64 {
        let b = model.b.column(0);
        let bb = b.norm_squared();
        if bb > 0.0 {
            b.dot(&(xdot_ref - model.a * x_ref)) / bb
        } else {
            0.0
        }
    }

    fn typed_step(&mut self, obs: &Observation<'_>) -> Result<f64, LawError> {
        for (field, values) in [
            ("x", obs.x),
            ("xdot", obs.xdot),
            ("x_ref", obs.x_ref),
            ("xdot_ref", obs.xdot_ref),
        ] {
            if values.len() != N {
                return Err(LawError::Dimension {
                    given: values.len(),
                    expected: N,
                });
            }
            if !values.iter().all(|v| v.is_finite()) {
                return Err(LawError::NonFiniteInput { field });
            }
        }
        if !obs.u_applied.is_finite() {
            return Err(LawError::NonFiniteInput { field: "u_applied" });
        }
        let x = SVector::<f64, N>::from_column_slice(obs.x);
        let xdot = SVector::<f64, N>::from_column_slice(obs.xdot);
        let u = SVector::<f64, 1>::from_element(match self.train_input {
            TrainInput::Applied => obs.u_applied,
            TrainInput::Commanded => self.last_command,
        });
        self.fnn.fire(&x);
        let mut model = self.fnn.inferred();
        let residual = model.output(&x, &u) - xdot;
        self.model_error = residual.norm();
        // Every train_every-th sample, the first included.
        let due = self.adapt && self.until_due == 0;
        self.until_due = match self.until_due {
            0 => self.train_every - 1,
            left => left - 1,
        };
        self.stats.samples += 1;
        let excited =
            x.norm_squared() + u.norm_squared() > self.min_regressor_norm * self.min_regressor_norm;
        let retrain = due && self.model_error > self.threshold && excited;
        if retrain {
            let (_, trained) = train::train_from_residual(
                &mut self.fnn,
                &x,
                &u,
                &xdot,
                residual,
                &self.train,
                &self.kinematic,
            );
            self.stats.trainings += 1;
            // Untrained weights keep the inference already made.
            if let Some(trained) = trained {
                model = trained;
            }
        }
        if retrain || !self.designed {
            // A refused placement keeps the last good K; the placer counts it.
            if self
                .placer
                .update(&model.a, &model.b.column(0).into_owned())
                .is_ok()
            {
                self.designed = true;
            }
        }
        let command = match self.law {
            ControlLaw::Regulation => -(self.placer.gain() * x)[0],
            ControlLaw::Tracking => {
                let x_ref = SVector::<f64, N>::from_column_slice(obs.x_ref);
                let xdot_ref = SVector::<f64, N>::from_column_slice(obs.xdot_ref);
                Self::feed_forward(&model, &x_ref, &xdot_ref)
                    - (self.placer.gain() * (x - x_ref))[0]
            }
        };
        if !command.is_finite() {
            return Err(LawError::NonFiniteCommand);
        }
        let command = match self.u_limit {
            Some(limit) => command.clamp(-limit, limit),
            None => command,
        };
        self.last_command = command;
        Ok(command)
    }
}

impl<const N: usize> LoopController for AdaptiveController<N> {
    fn step(&mut self, obs: &Observation<'_>) -> Result<f64, LawError> {
        let result = self.typed_step(obs);
        match result {
            Err(LawError::NonFiniteCommand) => self.stats.rejected_commands += 1,
            Err(_) => self.stats.rejected_samples += 1,
            Ok(_) => {}
        }
        result
    }

    fn states(&self) -> usize {
        N
    }

    fn rules(&self) -> usize {
        self.fnn.rules().len()
    }

    fn mu(&self) -> &[f64] {
        self.fnn.mu()
    }

    fn gain(&self) -> &[f64] {
        self.placer.gain().as_slice()
    }

    fn model_error(&self) -> f64 {
        self.model_error
    }

    fn stats(&self) -> ControllerStats {
        ControllerStats {
            placements: self.placer.placements(),
            placement_failures: self.placer.failures(),
            ..self.stats
        }
    }

    fn last_command(&self) -> f64 {
        self.last_command
    }

    fn weights(&self) -> Vec<Vec<Vec<f64>>> {
        self.fnn.rules().iter().map(LocalModel::w_rows).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dispatch::build;
    use crate::place::DesiredPoles;

    fn pendulum_config() -> ControllerConfig {
        let w = vec![vec![0.0, 1.0], vec![149.3, 0.0], vec![2214.3, 0.0]];
        ControllerConfig {
            operating_points: vec![vec![-2.0, 2.0], vec![-0.17, 0.17]],
            initial_w: vec![w; 4],
            kinematic: vec![Kinematic { row: 1, state: 0 }],
            poles: DesiredPoles::real(&[-2.0, -1.5]),
            train: TrainConfig::default(),
            threshold: 0.0,
            min_regressor_norm: 0.0,
            train_every: 1,
            adapt: true,
            train_input: TrainInput::Applied,
            law: ControlLaw::Regulation,
            u_limit: None,
            estimator: None,
            swing_up: None,
        }
    }

    #[test]
    fn non_finite_samples_are_rejected_and_counted() {
        let mut c = build(&pendulum_config()).unwrap();
        let zeros = [0.0; 2];
        let good = Observation {
            t: 0.0,
            x: &[0.1, 0.01],
            xdot: &[0.3, 0.1],
            u_applied: 0.0,
            x_ref: &zeros,
            xdot_ref: &zeros,
        };
        let u = c.step(&good).unwrap();
        for bad in [[f64::NAN, 0.0], [0.0, f64::INFINITY]] {
            let obs = Observation { x: &bad, ..good };
            assert_eq!(c.step(&obs), Err(LawError::NonFiniteInput { field: "x" }));
        }
        let obs = Observation {
            u_applied: f64::NAN,
            ..good
        };
        assert_eq!(
            c.step(&obs),
            Err(LawError::NonFiniteInput { field: "u_applied" })
        );
        assert_eq!(c.stats().rejected_samples, 3);
        assert_eq!(c.last_command(), u, "the last good command is kept");
    }

    #[test]
    fn the_regressor_dead_zone_skips_noise_sized_samples() {
        let mut config = pendulum_config();
        config.min_regressor_norm = 0.05;
        let mut c = build(&config).unwrap();
        let zeros = [0.0; 2];
        let mut step = |x: [f64; 2], u: f64| {
            c.step(&Observation {
                t: 0.0,
                x: &x,
                xdot: &[5.0, x[0]],
                u_applied: u,
                x_ref: &zeros,
                xdot_ref: &zeros,
            })
            .unwrap();
            c.stats().trainings
        };
        // ‖[x; u]‖ = 0.03 < 0.05: a large model error, but no training.
        assert_eq!(step([0.02, 0.01], 0.02), 0);
        assert_eq!(step([0.2, 0.01], 0.02), 1, "an excited sample trains");
    }

    #[test]
    fn threshold_and_period_gate_retraining() {
        let mut config = pendulum_config();
        config.train_every = 10;
        let mut c = build(&config).unwrap();
        let zeros = [0.0; 2];
        for k in 0..100 {
            let x = [(0.37 * k as f64).sin(), 0.1 * (0.91 * k as f64).cos()];
            let obs = Observation {
                t: 0.0,
                x: &x,
                xdot: &[1.0, x[0]],
                u_applied: 0.001,
                x_ref: &zeros,
                xdot_ref: &zeros,
            };
            c.step(&obs).unwrap();
        }
        assert_eq!(c.stats().trainings, 10, "one retraining per 10 samples");
        config.threshold = 1e9;
        let mut frozen = build(&config).unwrap();
        let obs = Observation {
            t: 0.0,
            x: &[0.1, 0.01],
            xdot: &[1.0, 0.1],
            u_applied: 0.001,
            x_ref: &zeros,
            xdot_ref: &zeros,
        };
        for _ in 0..50 {
            frozen.step(&obs).unwrap();
        }
        assert_eq!(
            frozen.stats().trainings,
            0,
            "‖ε‖ below the threshold: stand still"
        );
        assert_eq!(
            frozen.stats().placements,
            1,
            "K is designed once, at the first sample"
        );
    }
}
