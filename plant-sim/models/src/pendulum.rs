//! Planetary inverted pendulum, thesis section 3.1: eq. (21) and its reduced form eq. (22).

use crate::Plant;

/// θ̈ = a·sin θ − c·θ̇ + b·sat(u), state [θ̇, θ] (velocity first, as the thesis orders it).
///
/// With c = 0 and no saturation this is eq. (22); the rig-like variant (thesis 3.4) adds viscous
/// friction c and a voltage gain b = k_v with |V| ≤ u_max.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pendulum {
    /// Gravity term a (s⁻²).
    pub a: f64,
    /// Input gain b (k_v on the rig-like plant).
    pub b: f64,
    /// Viscous friction c (s⁻¹).
    pub c: f64,
    /// Input saturation |u| ≤ u_max.
    pub u_max: Option<f64>,
}

/// The parameters of eq. (21).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PhysicalParameters {
    /// Pendulum mass m0 (kg).
    pub m0: f64,
    /// Planetary gear mass m1 (kg).
    pub m1: f64,
    /// Planetary gear radius r1 (m).
    pub r1: f64,
    /// Fixed-star gear radius r2 (m).
    pub r2: f64,
    /// Pendulum length l (m).
    pub l: f64,
    /// Planetary gear inertia I1 (kg·m²).
    pub i1: f64,
    /// Fixed-star gear inertia I2 (kg·m²).
    pub i2: f64,
    /// Gear ratio e; the thesis sets e = −r2/r1.
    pub e: f64,
    /// Gravity (m/s²).
    pub g: f64,
}

impl PhysicalParameters {
    /// The thesis's rig: m0 = m1 = m2 = 0.08 kg, r1 = r2 = 0.013 m, l = 0.12 m,
    /// I1 = I2 = 6.76e-6 kg·m², e = −1, g = 9.8.
    pub fn thesis() -> Self {
        Self {
            m0: 0.08,
            m1: 0.08,
            r1: 0.013,
            r2: 0.013,
            l: 0.12,
            i1: 6.76e-6,
            i2: 6.76e-6,
            e: -1.0,
            g: 9.8,
        }
    }

    /// (a, b) of θ̈ = a sin θ + b τ2, eq. (21).
    pub fn reduce(&self) -> (f64, f64) {
        let ratio = (self.r1 + self.r2) / self.r1;
        let coupling = (self.e * self.e * self.i1 + self.i2) / (self.e * ratio * self.i1);
        let gravity = -coupling * (self.m1 * (self.r1 + self.r2) + 0.5 * self.l * self.m0) * self.g;
        let inertia = self.e * ratio * self.i1
            - coupling
                * (ratio * ratio * self.i1
                    + self.m1 * (self.r1 + self.r2).powi(2)
                    + self.m0 * self.l * self.l / 3.0);
        (gravity / inertia, 1.0 / inertia)
    }
}

impl Pendulum {
    /// Eq. (22): θ̈ = 149.3003 sin θ + 2214.3 u.
    pub fn thesis() -> Self {
        Self {
            a: 149.3003,
            b: 2214.3,
            c: 0.0,
            u_max: None,
        }
    }

    /// Eq. (21) reduced from physical parameters.
    pub fn from_physical(p: &PhysicalParameters) -> Self {
        let (a, b) = p.reduce();
        Self {
            a,
            b,
            c: 0.0,
            u_max: None,
        }
    }

    fn input(&self, u: f64) -> f64 {
        match self.u_max {
            Some(limit) => u.clamp(-limit, limit),
            None => u,
        }
    }
}

impl Plant for Pendulum {
    fn states(&self) -> usize {
        2
    }

    fn inputs(&self) -> usize {
        1
    }

    fn state_names(&self) -> &[&'static str] {
        &["theta_dot", "theta"]
    }

    #[inline]
    fn derivatives(&self, _t: f64, x: &[f64], u: &[f64], dx: &mut [f64]) {
        dx[0] = self.a * x[1].sin() - self.c * x[0] + self.b * self.input(u[0]);
        dx[1] = x[0];
    }

    fn linearize(&self, x0: &[f64], _u0: &[f64]) -> (Vec<f64>, Vec<f64>) {
        (
            vec![-self.c, self.a * x0[1].cos(), 1.0, 0.0],
            vec![self.b, 0.0],
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn physical_form_reproduces_eq22() {
        let (a, b) = PhysicalParameters::thesis().reduce();
        assert!((a - 149.3003).abs() < 5e-4, "a = {a}");
        assert!((b - 2214.35).abs() < 0.01, "b = {b}");
    }

    #[test]
    fn exact_and_numeric_jacobians_agree() {
        let p = Pendulum {
            c: 0.5,
            ..Pendulum::thesis()
        };
        let (a, b) = p.linearize(&[0.3, 0.2], &[0.0]);
        struct Numeric(Pendulum);
        impl Plant for Numeric {
            fn states(&self) -> usize {
                2
            }
            fn inputs(&self) -> usize {
                1
            }
            fn state_names(&self) -> &[&'static str] {
                self.0.state_names()
            }
            fn derivatives(&self, t: f64, x: &[f64], u: &[f64], dx: &mut [f64]) {
                self.0.derivatives(t, x, u, dx)
            }
        }
        let (an, bn) = Numeric(p).linearize(&[0.3, 0.2], &[0.0]);
        for (x, y) in a.iter().chain(&b).zip(an.iter().chain(&bn)) {
            assert!((x - y).abs() < 1e-5 * x.abs().max(1.0));
        }
    }
}
