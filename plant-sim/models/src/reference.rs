//! Reference trajectories for tracking: r(t) on one state, ṙ on another.

/// x_r(t) = A sin(ωt) on `position`, A ω cos(ωt) on `velocity`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SineReference {
    /// A.
    pub amplitude: f64,
    /// ω (rad/s).
    pub omega: f64,
    /// Index of the state that follows A sin(ωt).
    pub position: usize,
    /// Index of the state that follows A ω cos(ωt).
    pub velocity: usize,
}

impl SineReference {
    /// Writes x_r(t) and ẋ_r(t).
    pub fn at(&self, t: f64, x_ref: &mut [f64], xdot_ref: &mut [f64]) {
        let (a, w) = (self.amplitude, self.omega);
        let (s, c) = (w * t).sin_cos();
        x_ref[self.position] = a * s;
        x_ref[self.velocity] = a * w * c;
        xdot_ref[self.position] = a * w * c;
        xdot_ref[self.velocity] = -a * w * w * s;
    }
}
