//! Classical fourth-order Runge-Kutta with a fixed number of sub-steps per call.

use crate::{Plant, MAX_STATES};

/// RK4 stepper with its scratch space inline (no allocation per step).
#[derive(Debug, Clone)]
pub struct Rk4 {
    substeps: u32,
    k: [[f64; MAX_STATES]; 4],
    probe: [f64; MAX_STATES],
}

impl Rk4 {
    /// An integrator taking `substeps` RK4 steps per call (at least one).
    pub fn new(substeps: u32) -> Self {
        Self {
            substeps: substeps.max(1),
            k: [[0.0; MAX_STATES]; 4],
            probe: [0.0; MAX_STATES],
        }
    }

    /// RK4 steps per call.
    pub fn substeps(&self) -> u32 {
        self.substeps
    }

    /// Advances `x` from `t` over `dt` with `u` held, in `substeps` equal RK4 steps. One
    /// dynamic call: the model's own [`Plant::rk4_advance`] runs the steps with its
    /// derivatives inlined.
    pub fn advance(&mut self, plant: &dyn Plant, t: f64, x: &mut [f64], u: &[f64], dt: f64) {
        plant.rk4_advance(self, t, x, u, dt);
    }

    /// [`Rk4::advance`] for a model known at compile time.
    pub fn advance_static<P: Plant + ?Sized>(
        &mut self,
        plant: &P,
        t: f64,
        x: &mut [f64],
        u: &[f64],
        dt: f64,
    ) {
        let n = x.len();
        debug_assert!(n <= MAX_STATES);
        let h = dt / f64::from(self.substeps);
        for s in 0..self.substeps {
            let t0 = t + h * f64::from(s);
            let [k1, k2, k3, k4] = &mut self.k;
            let probe = &mut self.probe[..n];
            plant.derivatives(t0, x, u, &mut k1[..n]);
            for i in 0..n {
                probe[i] = x[i] + 0.5 * h * k1[i];
            }
            plant.derivatives(t0 + 0.5 * h, probe, u, &mut k2[..n]);
            for i in 0..n {
                probe[i] = x[i] + 0.5 * h * k2[i];
            }
            plant.derivatives(t0 + 0.5 * h, probe, u, &mut k3[..n]);
            for i in 0..n {
                probe[i] = x[i] + h * k3[i];
            }
            plant.derivatives(t0 + h, probe, u, &mut k4[..n]);
            for i in 0..n {
                x[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    struct Decay;
    impl Plant for Decay {
        fn states(&self) -> usize {
            1
        }
        fn inputs(&self) -> usize {
            1
        }
        fn state_names(&self) -> &[&'static str] {
            &["x"]
        }
        fn derivatives(&self, _t: f64, x: &[f64], u: &[f64], dx: &mut [f64]) {
            dx[0] = -x[0] + u[0];
        }
    }

    #[test]
    fn fourth_order_accuracy() {
        let mut rk = Rk4::new(10);
        let mut x = [1.0];
        rk.advance(&Decay, 0.0, &mut x, &[0.0], 1.0);
        assert!((x[0] - (-1.0f64).exp()).abs() < 1e-6);
        let mut rk = Rk4::new(20);
        let mut y = [1.0];
        rk.advance(&Decay, 0.0, &mut y, &[0.0], 1.0);
        let ratio = (x[0] - (-1.0f64).exp()).abs() / (y[0] - (-1.0f64).exp()).abs();
        assert!((ratio - 16.0).abs() < 1.0, "error ratio {ratio}");
    }
}
