//! The stage timeline of a two-stage rig run (thesis 3.2, 3.4): swing-up, hand-over, settle,
//! hold. The same figures for an offline run and a HIL run.

use fnn::swing_up::{wrap_angle, Stage, StageReport};
use serde::{Deserialize, Serialize};

use crate::simulate::Trajectory;

/// Stage 2 must hold |θ| below this band (degrees) over the run's last `HOLD_S` seconds.
pub const HOLD_BAND_DEG: f64 = 2.0;
/// The hold window: the run's last this many seconds.
pub const HOLD_S: f64 = 10.0;

/// Swing-up time, hand-over instant, settle time and how well stage 2 holds.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StageTimeline {
    /// Final stage: swing-up (never reached the window), balance, or failed (stage 1 timed out).
    pub stage: Stage,
    /// Instant stage 2 took over (s); the swing-up time from hanging.
    #[serde(with = "hil_common::float")]
    pub handover_s: Option<f64>,
    /// The hand-over window |θ| < this (degrees).
    #[serde(with = "hil_common::float")]
    pub handover_window_deg: f64,
    /// [θ̇ (rad/s), θ (deg)] at the hand-over, as stage 2 saw them.
    #[serde(with = "hil_common::float")]
    pub handover_rate_rad_s: Option<f64>,
    #[serde(with = "hil_common::float")]
    /// See `handover_rate_rad_s`.
    pub handover_angle_deg: Option<f64>,
    /// Half-swings of stage 1.
    pub swings: u32,
    #[serde(with = "hil_common::float")]
    /// Stage 1's time limit, s.
    pub stage1_time_limit_s: f64,
    /// First instant after the hand-over from which |θ| < `hold_band_deg` until the end.
    #[serde(with = "hil_common::float")]
    pub settle_s: Option<f64>,
    #[serde(with = "hil_common::float")]
    /// See `settle_s`.
    pub hold_band_deg: f64,
    /// The run's last `HOLD_S` seconds, and max |θ| over them (degrees).
    #[serde(with = "hil_common::float")]
    pub hold_window_s: [f64; 2],
    #[serde(with = "hil_common::float")]
    /// See `hold_window_s`.
    pub hold_max_abs_deg: f64,
    /// Hand-over within the stage-1 limit, and |θ| inside the band over the whole hold window.
    pub held: bool,
    #[serde(with = "hil_common::float")]
    /// First instant after the hand-over with |θ| > 90° (stage 2 lost the pendulum).
    pub fell_at_s: Option<f64>,
    /// k̂_v·V_max (rad/s²) and stage 2's largest command demand (volts) against the limit.
    #[serde(with = "hil_common::float")]
    pub authority_rad_s2: f64,
    #[serde(with = "hil_common::float")]
    /// See `authority_rad_s2`.
    pub stage2_peak_demand: f64,
    /// Samples stage 2's command was clipped.
    pub stage2_saturated_samples: u64,
    /// Why the run ended early, when it did.
    pub failure: Option<String>,
}

/// The timeline from the recorded angle (unwrapped plant θ) and the controller's report.
pub fn timeline(
    t: &[f64],
    theta: &[f64],
    report: &StageReport,
    time_limit_s: f64,
) -> StageTimeline {
    let end = t.last().copied().unwrap_or(0.0);
    let wrapped_deg: Vec<f64> = theta.iter().map(|v| wrap_angle(*v).to_degrees()).collect();
    let settle_s = report.handover_s.and_then(|h| {
        let last_out = (0..t.len())
            .rev()
            .find(|&i| wrapped_deg[i].abs() >= HOLD_BAND_DEG);
        match last_out {
            None => Some(h),
            Some(i) if i + 1 < t.len() => Some(t[i + 1].max(h)),
            Some(_) => None,
        }
    });
    let from = end - HOLD_S;
    let hold_max = t
        .iter()
        .zip(&wrapped_deg)
        .filter(|(tk, _)| **tk >= from - 1e-9)
        .fold(0.0f64, |m, (_, d)| m.max(d.abs()));
    let in_time = report.handover_s.is_some_and(|h| h <= time_limit_s);
    StageTimeline {
        stage: report.stage,
        handover_s: report.handover_s,
        handover_window_deg: report.handover_rad.to_degrees(),
        handover_rate_rad_s: report.handover_state.map(|s| s[0]),
        handover_angle_deg: report.handover_state.map(|s| s[1].to_degrees()),
        swings: report.swings,
        stage1_time_limit_s: time_limit_s,
        settle_s,
        hold_band_deg: HOLD_BAND_DEG,
        hold_window_s: [from.max(0.0), end],
        hold_max_abs_deg: hold_max,
        held: in_time && hold_max < HOLD_BAND_DEG && report.stage == Stage::Balance,
        fell_at_s: report.fell_at_s,
        authority_rad_s2: report.authority_rad_s2,
        stage2_peak_demand: report.stage2_peak_demand,
        stage2_saturated_samples: report.stage2_saturated_samples,
        failure: report.failure.map(|f| f.to_string()),
    }
}

/// The timeline of a recorded two-stage run of `resolved` (offline or HIL): its angle column and
/// the controller's stage report. `None` for a scenario without a swing-up.
pub fn timeline_of(
    resolved: &crate::ResolvedScenario,
    traj: &Trajectory,
    report: &StageReport,
) -> Option<StageTimeline> {
    let sw = resolved.config.swing_up?;
    let t: Vec<f64> = traj.column("t")?.collect();
    let theta: Vec<f64> = traj.column(&resolved.state_names()[sw.angle])?.collect();
    Some(timeline(&t, &theta, report, sw.time_limit_s))
}

/// Adds `angle_deg` (θ in degrees, continuous, shifted by whole turns so that the upright the
/// run ends at is 0°: a hanging start reads 180° as in Fig. 3-18) and, where the recording lacks
/// it (the plant's HIL recording), `stage` (0 swing-up, 1 FNN) from the hand-over instant.
pub fn with_stage_columns(traj: &Trajectory, angle: &str, handover_s: Option<f64>) -> Trajectory {
    let theta: Vec<f64> = traj
        .column(angle)
        .map(Iterator::collect)
        .unwrap_or_default();
    let turns = theta
        .last()
        .map_or(0.0, |end| (end / std::f64::consts::TAU).round());
    let deg: Vec<f64> = theta
        .iter()
        .map(|v| (v - turns * std::f64::consts::TAU).to_degrees())
        .collect();
    let mut out = traj.with_column("angle_deg", &deg);
    if out.column("stage").is_none() {
        let stage: Vec<f64> = traj
            .column("t")
            .map(|c| {
                c.map(|t| f64::from(u8::from(handover_s.is_some_and(|h| t >= h))))
                    .collect()
            })
            .unwrap_or_default();
        out = out.with_column("stage", &stage);
    }
    out
}

/// The timeline as the human reports print it.
pub fn print_timeline(s: &StageTimeline) {
    print!("{s}");
}

impl std::fmt::Display for StageTimeline {
    fn fmt(&self, out: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let opt = |v: Option<f64>| v.map_or("—".to_owned(), |v| format!("{v:.3} s"));
        writeln!(
            out,
            "  stages: {:?}; swing-up {} half-swings, hand-over (|θ| < {}°) at {}{}",
            self.stage,
            self.swings,
            self.handover_window_deg,
            opt(self.handover_s),
            match (self.handover_angle_deg, self.handover_rate_rad_s) {
                (Some(a), Some(r)) => format!(" at θ = {a:.2}°, θ̇ = {r:.3} rad/s"),
                _ => String::new(),
            }
        )?;
        writeln!(
            out,
            "    settled in ±{}° from {}; max |θ| over [{:.1}, {:.1}] s = {:.4}°: {}",
            self.hold_band_deg,
            opt(self.settle_s),
            self.hold_window_s[0],
            self.hold_window_s[1],
            self.hold_max_abs_deg,
            if self.held { "held" } else { "NOT held" }
        )?;
        writeln!(out,
            "    stage 2 peak demand {:.2} (saturated {} samples), authority k̂_v·u_limit {:.1} rad/s²",
            self.stage2_peak_demand, self.stage2_saturated_samples, self.authority_rad_s2
        )?;
        if let Some(t) = self.fell_at_s {
            writeln!(out, "    stage 2 lost the pendulum (|θ| > 90°) at {t:.3} s")?;
        }
        if let Some(f) = &self.failure {
            writeln!(out, "    FAILED: {f}")?;
        }
        Ok(())
    }
}

/// The largest delay the whole two-stage experiment survives (swing-up from hanging, catch,
/// hold), offline with the scenario's sensor noise: the large-signal counterpart of the
/// small-signal delay search, and the closer analogue of the thesis's Fig. 3-26 to 3-28. The
/// catch is not monotone in the delay near its edge, so this is a scan on a grid, not a bisection.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CatchSearch {
    /// Every grid delay up to this one held; the next grid delay did not.
    pub max_delay_s: f64,
    /// The first grid delay that failed.
    pub first_failing_s: Option<f64>,
    /// Grid step, s.
    pub step_s: f64,
    /// Grid delays above the first failure that held again (the edge is ragged).
    pub held_above_first_failure_s: Vec<f64>,
    /// The criterion, in words.
    pub criterion: String,
    /// Every grid delay's run.
    pub evaluations: Vec<CatchRun>,
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
/// One whole-experiment run at a delay.
pub struct CatchRun {
    /// The injected delay, s.
    pub delay_s: f64,
    /// The hand-over came in time and stage 2 held.
    pub held: bool,
    /// Instant of the hand-over, s.
    pub handover_s: Option<f64>,
    /// Instant stage 2 lost the pendulum, s.
    pub fell_at_s: Option<f64>,
    /// Largest |θ| over the hold window, degrees.
    pub hold_max_abs_deg: f64,
}

impl CatchRun {
    /// The verdict of a run at `delay_s` from its timeline; none (the run broke off before
    /// one was drawn up) is not held.
    pub fn from_timeline(delay_s: f64, timeline: Option<&StageTimeline>) -> Self {
        Self {
            delay_s,
            held: timeline.is_some_and(|s| s.held),
            handover_s: timeline.and_then(|s| s.handover_s),
            fell_at_s: timeline.and_then(|s| s.fell_at_s),
            hold_max_abs_deg: timeline.map_or(f64::NAN, |s| s.hold_max_abs_deg),
        }
    }
}

/// Grid step of the two-stage delay scan.
pub const CATCH_STEP_S: f64 = 5e-4;

/// One offline two-stage run at `delay_s`.
pub fn catch_run(resolved: &crate::ResolvedScenario, delay_s: f64) -> Option<CatchRun> {
    resolved.config.swing_up?;
    let options = crate::LoopOptions::from_bench(resolved, delay_s);
    let (traj, _, controller) = crate::simulate::record(resolved, &options);
    let s = timeline_of(resolved, &traj, &controller.stages()?)?;
    Some(CatchRun::from_timeline(delay_s, Some(&s)))
}

/// Scans delays 0, step, 2·step, … up to `up_to_s` (two threads). `None` for a scenario without
/// a swing-up.
pub fn catch_search(
    resolved: &crate::ResolvedScenario,
    step_s: f64,
    up_to_s: f64,
) -> Option<CatchSearch> {
    resolved.config.swing_up?;
    let count = (up_to_s / step_s).floor() as usize + 1;
    let delays: Vec<f64> = (0..count).map(|i| i as f64 * step_s).collect();
    let (even, odd): (Vec<f64>, Vec<f64>) = (
        delays.iter().copied().step_by(2).collect(),
        delays.iter().copied().skip(1).step_by(2).collect(),
    );
    let fork = resolved.fork();
    let (mut runs, other) = std::thread::scope(|scope| {
        let handle = scope.spawn(move || {
            odd.iter()
                .filter_map(|&d| catch_run(&fork, d))
                .collect::<Vec<_>>()
        });
        let mine: Vec<CatchRun> = even
            .iter()
            .filter_map(|&d| catch_run(resolved, d))
            .collect();
        (mine, handle.join().expect("catch worker panicked"))
    });
    runs.extend(other);
    runs.sort_by(|a, b| a.delay_s.total_cmp(&b.delay_s));
    let first_failure = runs.iter().position(|r| !r.held);
    let max_delay_s = match first_failure {
        // Fails without delay (or nothing ran): there is no delay budget to speak of.
        Some(0) => return None,
        Some(i) => runs[i - 1].delay_s,
        None => runs.last()?.delay_s,
    };
    let first_failing_s = first_failure.map(|i| runs[i].delay_s);
    Some(CatchSearch {
        max_delay_s,
        first_failing_s,
        step_s,
        held_above_first_failure_s: runs
            .iter()
            .filter(|r| r.held && first_failing_s.is_some_and(|f| r.delay_s > f))
            .map(|r| r.delay_s)
            .collect(),
        criterion: format!(
            "the full two-stage run from the scenario's start (sensor noise on) hands over within the \
             stage-1 limit and holds |θ| < {HOLD_BAND_DEG}° over its last {HOLD_S} s"
        ),
        evaluations: runs,
    })
}
