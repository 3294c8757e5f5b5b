//! The timeline of a staged experiment (the rig's swing-up, then balance), as a
//! [`crate::law::LoopController`] reports it and report.json holds it.

use serde::{Deserialize, Serialize};

/// Where a two-stage run is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Stage {
    /// Stage 1: pumping energy.
    SwingUp,
    /// Stage 2: the FNN controller balances.
    Balance,
    /// Stage 1 ran out of time: the run ends.
    Failed,
}

/// Why stage 1 failed.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, thiserror::Error)]
#[error(
    "swing-up did not reach |θ| < {handover_deg:.1}° within {time_limit_s} s: closest |θ| {closest_deg:.1}°, \
peak energy {peak_energy:.1} of the {target_energy:.1} needed (hanging is {hanging_energy:.1}); authority k̂_v·V_max = \
{authority_rad_s2:.1} rad/s² against friction losses — more volts or a larger gain are needed"
)]
pub struct SwingUpFailure {
    /// The hand-over angle, degrees.
    pub handover_deg: f64,
    /// Stage 1's time limit, s.
    pub time_limit_s: f64,
    /// The closest |θ| stage 1 reached, degrees.
    pub closest_deg: f64,
    /// The largest energy stage 1 reached.
    pub peak_energy: f64,
    /// E* the pump aimed for (0 unless `arrive_deg` is set).
    #[serde(default)]
    pub target_energy: f64,
    /// The energy hanging at rest.
    pub hanging_energy: f64,
    /// k̂_v·V_max, rad/s².
    pub authority_rad_s2: f64,
}

/// The stage timeline of a two-stage run.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct StageReport {
    /// Where the run is.
    pub stage: Stage,
    /// Instant stage 2 took over (run time, s).
    #[serde(with = "hil_core::float")]
    pub handover_s: Option<f64>,
    /// [θ̇, θ] (wrapped) as stage 2 saw them at the hand-over.
    #[serde(with = "hil_core::float")]
    pub handover_state: Option<[f64; 2]>,
    #[serde(with = "hil_core::float")]
    /// The hand-over angle, rad.
    pub handover_rad: f64,
    /// Half-swings of stage 1 (sign changes of θ̇).
    pub swings: u32,
    #[serde(with = "hil_core::float")]
    /// The largest energy stage 1 reached.
    pub peak_energy: f64,
    /// Largest |u| stage 2 asked for before the limit, and the limit's authority k̂_v·u_limit.
    #[serde(with = "hil_core::float")]
    pub stage2_peak_demand: f64,
    /// Samples stage 2's command was clipped.
    pub stage2_saturated_samples: u64,
    #[serde(with = "hil_core::float")]
    /// k̂_v·u_limit, rad/s².
    pub authority_rad_s2: f64,
    /// First instant after the hand-over with |θ| > 90° (stage 2 lost the pendulum).
    #[serde(with = "hil_core::float")]
    pub fell_at_s: Option<f64>,
    /// Why stage 1 failed, if it did.
    pub failure: Option<SwingUpFailure>,
}
