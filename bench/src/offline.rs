//! `hil simulate`: one offline closed-loop run, its recordings and its summary.

use std::path::{Path, PathBuf};

use serde::Serialize;

use crate::plot::{self, Panel};
use crate::simulate::{LoopOptions, Trajectory};
use crate::timeline::StageTimeline;
use crate::ResolvedScenario;

/// What a run achieved, as `summary.json` and `--json` give it.
#[derive(Debug, Clone, Serialize)]
pub struct Summary {
    /// The scenario.
    pub scenario: String,
    /// What ran: the native model, or the FMU (loaded in-process) of an FMU scenario.
    pub plant: String,
    #[serde(with = "hil_common::float")]
    /// Injected delay, s.
    pub delay_s: f64,
    #[serde(with = "hil_common::float")]
    /// Sample period, s.
    pub period_s: f64,
    #[serde(with = "hil_common::float")]
    /// Run length, s.
    pub duration_s: f64,
    /// Samples run.
    pub samples: u64,
    /// The loop diverged.
    pub diverged: bool,
    /// State names.
    pub state_names: Vec<String>,
    #[serde(with = "hil_common::float")]
    /// x(0).
    pub initial_state: Vec<f64>,
    #[serde(with = "hil_common::float")]
    /// The last sample's state.
    pub final_state: Vec<f64>,
    /// max |x_j| over the last second of the run.
    #[serde(with = "hil_common::float")]
    pub last_second_max_abs: Vec<f64>,
    /// Earliest time after which |x_j| stays below 1e-3 for every state (regulation only).
    #[serde(with = "hil_common::float")]
    pub settled_1e3_s: Option<f64>,
    /// RMS position-tracking error over the scenario's window (tracking only).
    #[serde(with = "hil_common::float")]
    pub tracking_rms_error: Option<f64>,
    #[serde(with = "hil_common::float")]
    /// The window of `tracking_rms_error`, s.
    pub tracking_window_s: Option<[f64; 2]>,
    /// How each training step was shared among the rules (`uniform` or `membership`).
    pub step_weighting: fnn::train::StepWeighting,
    /// Training passes.
    pub trainings: u64,
    /// Pole placements.
    pub placements: u64,
    /// Placements refused.
    pub placement_failures: u64,
    /// Samples whose command was held.
    pub held_commands: u64,
    #[serde(with = "hil_common::float")]
    /// K at the end.
    pub final_gain: Vec<f64>,
    /// W(0), per rule (Table 3-1 layout).
    pub initial_w: Vec<Vec<Vec<f64>>>,
    /// W at the end.
    pub final_w: Vec<Vec<Vec<f64>>>,
    /// Two-stage runs: the instant stage 2 took over, and the whole stage timeline.
    #[serde(with = "hil_common::float")]
    pub handover_s: Option<f64>,
    /// The stage timeline.
    pub stages: Option<StageTimeline>,
    /// Why the run ended early (stage 1 out of time), if it did.
    pub failure: Option<String>,
    /// The controller failed (a controller FMU's step): the run ended there.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub controller_failure: Option<String>,
    /// Step-experiment identification (initial = steps): per-rule fits beside Table 3-2.
    pub identification: Option<Identification>,
    /// The files written.
    pub files: Vec<String>,
}

/// The least-squares fit from the step experiment, as reports carry it.
#[derive(Debug, Clone, Serialize)]
pub struct Identification {
    /// Samples the fit used.
    pub samples: usize,
    /// The step records.
    pub steps: Vec<crate::step_experiment::StepRecord>,
    /// Each rule's fit.
    pub rules: Vec<IdentifiedRule>,
    /// Means over the rules of the θ̈ row's θ coefficient and input gain (used by the swing-up).
    pub gravity: f64,
    /// See `gravity`.
    pub gain: f64,
}

#[derive(Debug, Clone, Serialize)]
/// One rule's least-squares fit beside Table 3-2.
pub struct IdentifiedRule {
    /// The rule's operating point.
    pub point: Vec<f64>,
    /// Its W(0), row by row.
    pub w: Vec<Vec<f64>>,
    /// μ-weighted RMS residual per state derivative.
    pub residual_rms: Vec<f64>,
    /// Table 3-2's W for the rule, where the thesis gives one.
    pub thesis_w: Option<[[f64; 2]; 3]>,
}

/// The identification a scenario was resolved with, if W(0) came from least squares.
pub fn identification(resolved: &ResolvedScenario) -> Option<Identification> {
    let (fits, samples, steps) = match &resolved.initial {
        crate::setup::InitialSource::Steps(fit) => (&fit.fits, fit.samples, fit.records.clone()),
        crate::setup::InitialSource::LeastSquares { fits, samples } => (fits, *samples, Vec::new()),
        crate::setup::InitialSource::Table => return None,
    };
    let grid = fnn::FuzzyGrid::new(resolved.config.operating_points.clone()).ok()?;
    let (gravity, gain) =
        crate::step_experiment::gravity_and_gain_rows(&resolved.config.initial_w, 1, 0);
    Some(Identification {
        samples,
        steps,
        rules: fits
            .iter()
            .enumerate()
            .map(|(i, f)| {
                let point = grid.operating_point(i);
                IdentifiedRule {
                    thesis_w: crate::step_experiment::TABLE_3_2
                        .iter()
                        .find(|(p, _)| p.as_slice() == point.as_slice())
                        .map(|(_, w)| *w),
                    point,
                    w: f.w.clone(),
                    residual_rms: f.residual_rms.clone(),
                }
            })
            .collect(),
        gravity,
        gain,
    })
}

/// The fit beside Table 3-2, as `hil identify` prints it.
pub fn print_identification(scenario: &str, id: &Identification) {
    let rows = |w: &[Vec<f64>]| {
        w.iter()
            .map(|r| {
                r.iter()
                    .map(|v| format!("{v:>9.4}"))
                    .collect::<Vec<_>>()
                    .join(" ")
            })
            .collect::<Vec<_>>()
            .join(" |")
    };
    println!(
        "identification of {scenario}: weighted least squares over {} samples{}",
        id.samples,
        if id.steps.is_empty() {
            String::new()
        } else {
            format!(
                " from {} step records (θ̇, θ̈ differentiated from the measured θ)",
                id.steps.len()
            )
        }
    );
    for s in &id.steps {
        println!(
            "  step {:+5.1} V as θ passes {:+5.1}°: {} samples kept, up to |θ| {:.1}°, |θ̇| {:.2} rad/s",
            s.volts,
            s.side * s.trigger_deg,
            s.samples,
            s.max_abs_theta_deg,
            s.max_abs_rate
        );
    }
    println!("  W_i rows: (a11 a21) | (a12 a22) | (b1 b2); residual RMS per row of ẋ");
    for (i, r) in id.rules.iter().enumerate() {
        println!("  rule {} at {:?}", i + 1, r.point);
        println!("    fitted     {}", rows(&r.w));
        let residual: Vec<String> = r.residual_rms.iter().map(|v| format!("{v:.3e}")).collect();
        println!("    residual   {}", residual.join(" "));
        if let Some(t) = r.thesis_w {
            let thesis: Vec<Vec<f64>> = t.iter().map(|row| row.to_vec()).collect();
            println!("    Table 3-2  {}", rows(&thesis));
        }
    }
    println!(
        "  means over the rules: â = {:.4} s⁻² (θ coefficient of θ̈), k̂_v = {:.4} per input unit",
        id.gravity, id.gain
    );
}

/// Computes the summary of a recorded run.
pub fn summarize(resolved: &ResolvedScenario, options: &LoopOptions, traj: &Trajectory) -> Summary {
    let names: Vec<String> = resolved
        .plant
        .state_names()
        .iter()
        .map(|s| s.to_string())
        .collect();
    let t: Vec<f64> = traj.column("t").map(Iterator::collect).unwrap_or_default();
    let end = t.last().copied().unwrap_or(0.0);
    let state =
        |name: &str| -> Vec<f64> { traj.column(name).map(Iterator::collect).unwrap_or_default() };
    let states: Vec<Vec<f64>> = names.iter().map(|n| state(n)).collect();
    let last_second_max_abs = states
        .iter()
        .map(|v| {
            v.iter()
                .zip(&t)
                .filter(|(_, t)| **t >= end - 1.0)
                .fold(0.0f64, |m, (x, _)| m.max(x.abs()))
        })
        .collect();
    // A two-stage run is judged by its stage timeline (its sensor noise keeps |x| near 1e-3).
    let settled_1e3_s = (options.reference.is_none() && resolved.config.swing_up.is_none())
        .then(|| settled_within_1e3(&t, &states))
        .flatten();
    let window = resolved
        .scenario
        .reference
        .as_ref()
        .and_then(|r| r.error_window_s);
    let tracking_rms_error = options.reference.map(|r| {
        let pos = state(&names[r.position]);
        let reference = state(&format!("{}_ref", names[r.position]));
        rms_error(&pos, &reference, &t, window.unwrap_or([0.0, end]))
    });
    let final_state = states
        .iter()
        .map(|v| v.last().copied().unwrap_or(f64::NAN))
        .collect();
    Summary {
        scenario: resolved.scenario.name.clone(),
        plant: String::new(),
        delay_s: options.delay_s,
        period_s: options.period_s,
        duration_s: options.duration_s,
        samples: traj.rows() as u64,
        diverged: false,
        state_names: names,
        initial_state: options.initial_state.clone(),
        final_state,
        last_second_max_abs,
        settled_1e3_s,
        tracking_rms_error,
        tracking_window_s: options.reference.map(|_| window.unwrap_or([0.0, end])),
        step_weighting: resolved.config.train.weighting,
        trainings: 0,
        placements: 0,
        placement_failures: 0,
        held_commands: 0,
        final_gain: Vec::new(),
        initial_w: resolved.config.initial_w.clone(),
        final_w: Vec::new(),
        handover_s: None,
        stages: None,
        failure: None,
        controller_failure: None,
        identification: identification(resolved),
        files: Vec::new(),
    }
}

/// The time from which every state stays within 1e-3 to the end; None if the last sample is
/// still out.
fn settled_within_1e3(t: &[f64], states: &[Vec<f64>]) -> Option<f64> {
    let last_out = (0..t.len())
        .rev()
        .find(|&i| states.iter().any(|v| v[i].abs() >= 1e-3));
    match last_out {
        None => Some(0.0),
        Some(i) if i + 1 < t.len() => Some(t[i + 1]),
        Some(_) => None,
    }
}

/// RMS of position − reference over the samples with t in `[from, to]`.
fn rms_error(pos: &[f64], reference: &[f64], t: &[f64], [from, to]: [f64; 2]) -> f64 {
    let (sum, count) = pos
        .iter()
        .zip(reference)
        .zip(t)
        .filter(|(_, t)| **t >= from && **t <= to)
        .fold((0.0, 0usize), |(s, c), ((p, r), _)| {
            (s + (p - r).powi(2), c + 1)
        });
    (sum / count.max(1) as f64).sqrt()
}

/// Why the outputs could not be written.
#[derive(Debug, thiserror::Error)]
pub enum OutputError {
    #[error("the plant failed: {0}")]
    /// The FMU refused a step.
    Plant(String),
    #[error("cannot write {path}: {source}")]
    /// A file could not be written.
    Io {
        /// The file.
        path: String,
        /// The OS error.
        source: std::io::Error,
    },
}

fn io_error(path: &Path) -> impl FnOnce(std::io::Error) -> OutputError + '_ {
    move |source| OutputError::Io {
        path: path.display().to_string(),
        source,
    }
}

/// Runs the scenario offline and writes trajectory.csv, trajectory.svg/.png and summary.json.
/// A plot that cannot be drawn (e.g. no fonts) is reported in `warnings`, not fatal.
pub fn simulate(
    resolved: &ResolvedScenario,
    options: &LoopOptions,
    out: &Path,
) -> Result<(Summary, Vec<String>), OutputError> {
    std::fs::create_dir_all(out).map_err(io_error(out))?;
    // An FMU scenario runs its FMU, loaded in this process through the FMI ABI.
    let crate::simulate::SimulatedRun {
        trajectory: traj,
        outcome,
        controller,
        plant,
    } = crate::simulate::record_scenario(resolved, options).map_err(OutputError::Plant)?;
    let mut summary = summarize(resolved, options, &traj);
    summary.plant = plant;
    let stats = controller.stats();
    summary.diverged = outcome.diverged;
    summary.trainings = stats.trainings;
    summary.placements = stats.placements;
    summary.placement_failures = stats.placement_failures;
    summary.held_commands = outcome.held_commands;
    summary.final_gain = controller.gain().to_vec();
    summary.final_w = controller.weights();
    summary.controller_failure = controller.failure().map(str::to_owned);
    let timeline = controller
        .stages()
        .and_then(|report| crate::timeline::timeline_of(resolved, &traj, &report));
    if let Some(timeline) = timeline {
        summary.handover_s = timeline.handover_s;
        summary.failure = timeline.failure.clone();
        summary.stages = Some(timeline);
    }
    let traj = match resolved.config.swing_up {
        Some(sw) => crate::timeline::with_stage_columns(
            &traj,
            &resolved.state_names()[sw.angle],
            summary.handover_s,
        ),
        None => traj,
    };
    let csv = out.join("trajectory.csv");
    let mut file = std::io::BufWriter::new(std::fs::File::create(&csv).map_err(io_error(&csv))?);
    traj.write_csv(&mut file).map_err(io_error(&csv))?;
    std::io::Write::flush(&mut file).map_err(io_error(&csv))?;
    summary.files.push(csv.display().to_string());
    let mut warnings = Vec::new();
    let names = resolved.state_names();
    let mut panels = if summary.stages.is_some() {
        crate::plot::stage_panels()
    } else {
        Vec::new()
    };
    panels.extend(plot::state_panels(&names, options.reference.is_some()));
    panels.push(Panel {
        title: "u (applied dashed)".into(),
        solid: "u",
        dashed: Some("u_applied".into()),
    });
    let title = format!("{}: delay {:.4} s", resolved.scenario.name, options.delay_s);
    match plot::trajectory(out, "trajectory", &title, &traj, &panels) {
        Ok(files) => summary.files.extend(files),
        Err(e) => warnings.push(e.to_string()),
    }
    let json = out.join("summary.json");
    let text = serde_json::to_string_pretty(&summary).expect("summary serializes");
    hil_common::files::write_atomic(&json, (text + "\n").as_bytes()).map_err(io_error(&json))?;
    summary.files.push(json.display().to_string());
    Ok((summary, warnings))
}

/// `runs/<prefix>-<UTC timestamp>` under the current directory.
pub fn default_out_dir(prefix: &str) -> PathBuf {
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs());
    let (days, rem) = (secs / 86_400, secs % 86_400);
    // Civil date from days since 1970-01-01 (Howard Hinnant's algorithm).
    let z = days as i64 + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let day = doy - (153 * mp + 2) / 5 + 1;
    let month = if mp < 10 { mp + 3 } else { mp - 9 };
    let year = yoe + era * 400 + i64::from(month <= 2);
    PathBuf::from("runs").join(format!(
        "{prefix}-{year:04}{month:02}{day:02}-{:02}{:02}{:02}",
        rem / 3600,
        rem % 3600 / 60,
        rem % 60
    ))
}
