//! A native reference of the pendulum against end stops at ±θ_max, written apart from the
//! FMU's and plant-sim's event code: fine RK4 steps, each crossing found on the cubic Hermite
//! interpolant of θ (from θ and θ̇ at both ends of the step), θ̇ at it from the Hermite of θ̇.
//! A rebound reverses θ̇ times the restitution; one slower than [`HOLD_SPEED`] with gravity and
//! input pushing into the stop holds the pendulum there until the input (held over each
//! sample) pulls it off.

use plant_sim::{Pendulum, Plant, Rk4};

pub use pendulum_fmu_model::model::HOLD_SPEED;

/// What the reference found.
#[derive(Debug, Clone, Default)]
pub struct Reference {
    /// Times of the impacts (rebounds and holds), s.
    pub impacts: Vec<f64>,
    /// Times of releases from a stop (at sample starts), s.
    pub releases: Vec<f64>,
    /// [θ̇, θ] at each sample k·period, k = 0..=duration/period.
    pub samples: Vec<[f64; 2]>,
}

/// The stops, the restitution and the reference's fine step.
#[derive(Debug, Clone, Copy)]
pub struct Stops {
    /// The stop angle, |θ| ≤ theta_max, rad.
    pub theta_max: f64,
    /// Restitution e of the bounce, θ̇ ← −e θ̇.
    pub restitution: f64,
    /// Fine RK4 steps per sample period.
    pub fine_steps: u32,
}

fn free_acceleration(p: &Pendulum, x: [f64; 2], u: f64) -> f64 {
    let mut dx = [0.0; 2];
    p.derivatives(0.0, &x, &[u], &mut dx);
    dx[0]
}

/// The first root in (0, dt] of the cubic Hermite θ(s) − level, by bisection; θ0/θ1 and
/// their slopes v0/v1 at the ends.
fn hermite_root(theta: [f64; 2], slope: [f64; 2], dt: f64, level: f64) -> f64 {
    let at = |s: f64| {
        let r = s / dt;
        let (h00, h10) = (
            2.0 * r.powi(3) - 3.0 * r * r + 1.0,
            r.powi(3) - 2.0 * r * r + r,
        );
        let (h01, h11) = (-2.0 * r.powi(3) + 3.0 * r * r, r.powi(3) - r * r);
        h00 * theta[0] + h10 * dt * slope[0] + h01 * theta[1] + h11 * dt * slope[1] - level
    };
    let sign0 = at(0.0) > 0.0;
    let (mut lo, mut hi) = (0.0, dt);
    for _ in 0..100 {
        let mid = 0.5 * (lo + hi);
        if (at(mid) > 0.0) == sign0 {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    hi
}

/// The Hermite value of a quantity at `s` in [0, dt] from its values and slopes at the ends.
fn hermite(value: [f64; 2], slope: [f64; 2], dt: f64, s: f64) -> f64 {
    let r = s / dt;
    (2.0 * r.powi(3) - 3.0 * r * r + 1.0) * value[0]
        + (r.powi(3) - 2.0 * r * r + r) * dt * slope[0]
        + (-2.0 * r.powi(3) + 3.0 * r * r) * value[1]
        + (r.powi(3) - r * r) * dt * slope[1]
}

/// The pendulum `p` from [θ̇, θ] = `x0` with input `u(t_k)` held over each sample.
pub fn simulate(
    p: &Pendulum,
    stops: Stops,
    x0: [f64; 2],
    period: f64,
    duration: f64,
    u: impl Fn(f64) -> f64,
) -> Reference {
    let mut out = Reference::default();
    let (mut x, mut held) = (x0, 0.0_f64);
    let mut rk = Rk4::new(1);
    let samples = (duration / period).round() as u64;
    for k in 0..=samples {
        let t = k as f64 * period;
        out.samples.push(x);
        if k == samples {
            break;
        }
        let uk = u(t);
        if held != 0.0 && held * free_acceleration(p, x, uk) <= 0.0 {
            held = 0.0;
            out.releases.push(t);
        }
        let dt = period / f64::from(stops.fine_steps);
        for j in 0..stops.fine_steps {
            let t0 = t + dt * f64::from(j);
            let mut left = dt;
            while left > 0.0 && held == 0.0 {
                let mut x1 = x;
                rk.advance(p, t0, &mut x1, &[uk], left);
                let side = if x1[1] >= stops.theta_max {
                    1.0
                } else if x1[1] <= -stops.theta_max {
                    -1.0
                } else {
                    x = x1;
                    break;
                };
                let (a0, a1) = (free_acceleration(p, x, uk), free_acceleration(p, x1, uk));
                let s = hermite_root([x[1], x1[1]], [x[0], x1[0]], left, side * stops.theta_max);
                let speed = hermite([x[0], x1[0]], [a0, a1], left, s);
                out.impacts.push(t0 + (dt - left) + s);
                x = [-stops.restitution * speed, side * stops.theta_max];
                if x[0].abs() < HOLD_SPEED && side * free_acceleration(p, x, uk) > 0.0 {
                    x[0] = 0.0;
                    held = side;
                }
                left -= s;
            }
        }
    }
    out
}
