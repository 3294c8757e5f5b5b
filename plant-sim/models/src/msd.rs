//! Mass-spring-damper of thesis Example 1.

use crate::Plant;

/// ẍ = −c3·ẋ³ − k1·x − k3·x³ + u, state [ẋ, x] (velocity first).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MassSpringDamper {
    /// c3, the cubic damping.
    pub damping_cubic: f64,
    /// k1, the linear stiffness.
    pub stiffness: f64,
    /// k3, the cubic stiffness.
    pub stiffness_cubic: f64,
}

impl MassSpringDamper {
    /// Example 1: ẍ = −0.1ẋ³ − 0.02x − 0.67x³ + u.
    pub fn thesis() -> Self {
        Self {
            damping_cubic: 0.1,
            stiffness: 0.02,
            stiffness_cubic: 0.67,
        }
    }
}

impl Plant for MassSpringDamper {
    fn states(&self) -> usize {
        2
    }

    fn inputs(&self) -> usize {
        1
    }

    fn state_names(&self) -> &[&'static str] {
        &["x_dot", "x"]
    }

    fn derivatives(&self, _t: f64, x: &[f64], u: &[f64], dx: &mut [f64]) {
        let (v, p) = (x[0], x[1]);
        dx[0] =
            -self.damping_cubic * v.powi(3) - self.stiffness * p - self.stiffness_cubic * p.powi(3)
                + u[0];
        dx[1] = v;
    }

    fn linearize(&self, x0: &[f64], _u0: &[f64]) -> (Vec<f64>, Vec<f64>) {
        let (v, p) = (x0[0], x0[1]);
        (
            vec![
                -3.0 * self.damping_cubic * v * v,
                -self.stiffness - 3.0 * self.stiffness_cubic * p * p,
                1.0,
                0.0,
            ],
            vec![1.0, 0.0],
        )
    }
}
