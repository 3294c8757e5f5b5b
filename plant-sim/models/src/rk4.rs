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

    /// [`Rk4::advance`] for a model known at compile time, over the scratch arrays: any state
    /// count up to [`MAX_STATES`] ([`Plant::rk4_advance`] takes [`Rk4::advance_fixed`] up to 4).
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

    /// [`Rk4::advance_static`] for a model of `N` states: the stages in
    /// local arrays the compiler keeps in registers, the same arithmetic in the same order, so
    /// bit for bit the same.
    #[inline]
    pub fn advance_fixed<const N: usize, P: Plant + ?Sized>(
        &self,
        plant: &P,
        t: f64,
        x: &mut [f64; N],
        u: &[f64],
        dt: f64,
    ) {
        let h = dt / f64::from(self.substeps);
        let mut state = *x;
        for s in 0..self.substeps {
            let t0 = t + h * f64::from(s);
            let (mut k1, mut k2, mut k3, mut k4) = ([0.0; N], [0.0; N], [0.0; N], [0.0; N]);
            plant.derivatives(t0, &state, u, &mut k1);
            let probe: [f64; N] = std::array::from_fn(|i| state[i] + 0.5 * h * k1[i]);
            plant.derivatives(t0 + 0.5 * h, &probe, u, &mut k2);
            let probe: [f64; N] = std::array::from_fn(|i| state[i] + 0.5 * h * k2[i]);
            plant.derivatives(t0 + 0.5 * h, &probe, u, &mut k3);
            let probe: [f64; N] = std::array::from_fn(|i| state[i] + h * k3[i]);
            plant.derivatives(t0 + h, &probe, u, &mut k4);
            for i in 0..N {
                state[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
            }
        }
        *x = state;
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

    /// Nonlinear in every state and bounded, for any state count.
    struct Ring(usize);
    impl Plant for Ring {
        fn states(&self) -> usize {
            self.0
        }
        fn inputs(&self) -> usize {
            1
        }
        fn state_names(&self) -> &[&'static str] {
            &["a", "b", "c", "d"][..self.0]
        }
        fn derivatives(&self, t: f64, x: &[f64], u: &[f64], dx: &mut [f64]) {
            for i in 0..x.len() {
                let next = x[(i + 1) % x.len()];
                dx[i] = (i + 1) as f64 * next.sin() - 0.3 * x[i] + u[0] * t.cos();
            }
        }
    }

    #[test]
    fn the_fixed_size_stages_equal_the_scratch_arrays_bit_for_bit() {
        for n in 1..=4 {
            let (mut fixed, mut slices) = (Rk4::new(2), Rk4::new(2));
            let mut x: Vec<f64> = (0..n).map(|i| 0.4 - 0.25 * i as f64).collect();
            let mut y = x.clone();
            // Steps long enough that every stage's rounding reaches the state.
            for k in 0..200 {
                let (t, u) = (k as f64 * 0.2, [(0.37 * k as f64).sin()]);
                fixed.advance(&Ring(n), t, &mut x, &u, 0.2);
                slices.advance_static(&Ring(n), t, &mut y, &u, 0.2);
            }
            let bits = |v: &[f64]| v.iter().map(|f| f.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&x), bits(&y), "{n} states");
            assert!(x.iter().all(|v| v.is_finite() && *v != 0.0), "{x:?}");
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
