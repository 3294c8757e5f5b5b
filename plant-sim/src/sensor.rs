//! The rig's sensor (thesis 3.4): an encoder on one state, with seeded Gaussian noise.

use hil_common::scenario::SensorSpec;
use rand::SeedableRng;
use rand_distr::{Distribution, Normal};
use rand_pcg::Pcg64Mcg;

/// Measures one state; the others are not measured (NaN in what the controller receives).
#[derive(Debug, Clone)]
pub struct Sensor {
    state: usize,
    /// Encoder resolution, rad per count.
    resolution: Option<f64>,
    noise: Option<Normal<f64>>,
    rng: Pcg64Mcg,
}

impl Sensor {
    /// The sensor a scenario's `[sensor]` describes.
    pub fn new(spec: &SensorSpec) -> Self {
        Self {
            state: spec.state,
            resolution: (spec.encoder_counts > 0)
                .then(|| std::f64::consts::TAU / f64::from(spec.encoder_counts)),
            noise: (spec.noise_std > 0.0)
                .then(|| Normal::new(0.0, spec.noise_std).expect("validated noise_std")),
            rng: Pcg64Mcg::seed_from_u64(spec.seed),
        }
    }

    /// The measured state's index.
    pub fn state(&self) -> usize {
        self.state
    }

    /// One reading of `value`: noise added, then quantized to whole encoder counts.
    pub fn read(&mut self, value: f64) -> f64 {
        let noisy = match &self.noise {
            Some(n) => value + n.sample(&mut self.rng),
            None => value,
        };
        match self.resolution {
            Some(q) => (noisy / q).round() * q,
            None => noisy,
        }
    }

    /// What the controller receives of `x` and `xdot`: the reading of the measured state, NaN
    /// for everything not measured.
    pub fn measure(&mut self, x: &[f64], x_out: &mut [f64], xdot_out: &mut [f64]) {
        x_out.fill(f64::NAN);
        xdot_out.fill(f64::NAN);
        x_out[self.state] = self.read(x[self.state]);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spec(counts: u32, noise: f64, seed: u64) -> SensorSpec {
        SensorSpec {
            state: 1,
            encoder_counts: counts,
            noise_std: noise,
            seed,
        }
    }

    #[test]
    fn readings_are_whole_counts_and_repeat_with_the_seed() {
        let q = std::f64::consts::TAU / 8192.0;
        let mut a = Sensor::new(&spec(8192, 2e-4, 7));
        let mut b = Sensor::new(&spec(8192, 2e-4, 7));
        let mut c = Sensor::new(&spec(8192, 2e-4, 8));
        let (ra, rb, rc): (Vec<f64>, Vec<f64>, Vec<f64>) = (0..200)
            .map(|k| {
                let v = 0.3 * (0.01 * k as f64).sin();
                (a.read(v), b.read(v), c.read(v))
            })
            .fold((vec![], vec![], vec![]), |mut acc, (x, y, z)| {
                acc.0.push(x);
                acc.1.push(y);
                acc.2.push(z);
                acc
            });
        assert_eq!(ra, rb, "same seed, same readings");
        assert_ne!(ra, rc, "another seed, other noise");
        for r in &ra {
            let counts = r / q;
            assert!(
                (counts - counts.round()).abs() < 1e-9,
                "{r} is not a whole count"
            );
        }
    }

    #[test]
    fn noise_has_the_configured_spread() {
        let mut s = Sensor::new(&spec(0, 1e-3, 3));
        let n = 20_000;
        let readings: Vec<f64> = (0..n).map(|_| s.read(0.5) - 0.5).collect();
        let mean = readings.iter().sum::<f64>() / n as f64;
        let std = (readings.iter().map(|r| (r - mean).powi(2)).sum::<f64>() / n as f64).sqrt();
        assert!(mean.abs() < 5e-5, "mean {mean}");
        assert!((std / 1e-3 - 1.0).abs() < 0.03, "std {std}");
    }

    #[test]
    fn only_the_measured_state_is_given() {
        let mut s = Sensor::new(&spec(0, 0.0, 1));
        let (mut x, mut xdot) = ([0.0; 2], [0.0; 2]);
        s.measure(&[1.5, 0.25], &mut x, &mut xdot);
        assert!(x[0].is_nan() && xdot.iter().all(|v| v.is_nan()));
        assert_eq!(x[1], 0.25);
    }
}
