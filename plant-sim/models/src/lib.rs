#![warn(missing_docs)]
//! The bench's plant models, dependency-free (the exported FMU builds on this crate alone):
//!
//! | module | what |
//! |---|---|
//! | [`pendulum`] | the planetary inverted pendulum, eq. (21) and (22), and the rig-like form |
//! | [`msd`] | the mass-spring-damper of Example 1 |
//! | [`rk4`] | fixed-step RK4 with sub-steps |
//! | [`event`] | state events: zero crossings of event indicators, located by bisection |
//! | [`delay`] | the zero-order hold with a transport delay, a period integrated in parts |
//! | [`reference`](mod@reference) | the sine reference of the tracking task |
//!
//! Plants are written as ẋ = f(t, x, u) over slices, behind one trait ([`Plant`]). Nothing on
//! the stepping path allocates.

pub mod delay;
pub mod event;
pub mod msd;
pub mod pendulum;
pub mod reference;
pub mod rk4;

pub use delay::DelayLine;
pub use msd::MassSpringDamper;
pub use pendulum::{Pendulum, PhysicalParameters};
pub use reference::SineReference;
pub use rk4::Rk4;

/// Largest state dimension of the bench (defined in `hil-core`).
pub use hil_core::MAX_STATES;

/// A continuous-time plant ẋ = f(t, x, u).
pub trait Plant: Send {
    /// State dimension n.
    fn states(&self) -> usize;
    /// Input dimension m.
    fn inputs(&self) -> usize;
    /// The states' names, in order (they name trajectory columns).
    fn state_names(&self) -> &[&'static str];
    /// Writes f(t, x, u) into `dx`.
    fn derivatives(&self, t: f64, x: &[f64], u: &[f64], dx: &mut [f64]);

    /// One RK4 advance with this model's derivatives called statically (what
    /// [`Rk4::advance`] dispatches to): up to 4 states in registers, more over the scratch
    /// arrays, bit for bit the same. Models need not override it.
    fn rk4_advance(&self, rk: &mut Rk4, t: f64, x: &mut [f64], u: &[f64], dt: f64) {
        macro_rules! fixed {
            ($($n:literal),*) => {$(
                if let Ok(x) = <&mut [f64; $n]>::try_from(&mut *x) {
                    return rk.advance_fixed(self, t, x, u, dt);
                }
            )*};
        }
        fixed!(1, 2, 3, 4);
        rk.advance_static(self, t, x, u, dt);
    }

    /// Jacobians (A, B) at (x0, u0), row-major A (n×n) and B (n×m). Central differences by
    /// default; models override with their exact form.
    fn linearize(&self, x0: &[f64], u0: &[f64]) -> (Vec<f64>, Vec<f64>) {
        let (n, m) = (self.states(), self.inputs());
        let mut a = vec![0.0; n * n];
        let mut b = vec![0.0; n * m];
        let (mut plus, mut minus) = (vec![0.0; n], vec![0.0; n]);
        let mut x = x0.to_vec();
        for j in 0..n {
            let h = 1e-6 * x0[j].abs().max(1.0);
            x[j] = x0[j] + h;
            self.derivatives(0.0, &x, u0, &mut plus);
            x[j] = x0[j] - h;
            self.derivatives(0.0, &x, u0, &mut minus);
            x[j] = x0[j];
            for i in 0..n {
                a[i * n + j] = (plus[i] - minus[i]) / (2.0 * h);
            }
        }
        let mut u = u0.to_vec();
        for j in 0..m {
            let h = 1e-6 * u0[j].abs().max(1.0);
            u[j] = u0[j] + h;
            self.derivatives(0.0, x0, &u, &mut plus);
            u[j] = u0[j] - h;
            self.derivatives(0.0, x0, &u, &mut minus);
            u[j] = u0[j];
            for i in 0..n {
                b[i * m + j] = (plus[i] - minus[i]) / (2.0 * h);
            }
        }
        (a, b)
    }
}
