//! The run's report from its parts: the plant's and controller's reports, the rows that
//! reached disk and the budget; then its plots and report.json.

use std::path::Path;

use hil_common::files;
use plant_sim::node::{PlantExit, PlantReport};

use super::processes::foreign_realtime;
use super::{identity, io, Claimed, RunError, RunOptions};
use crate::plot::{self, Panel};
use crate::report::{judged_outcome, BudgetReport, Report};
use crate::simulate::Trajectory;
use crate::ResolvedScenario;

/// The report's warning for a zenoh link off this host that no credential guards.
fn unauthenticated_warning(t: &plant_sim::node::TransportReport) -> Option<String> {
    let endpoint = |e: &String| e.rsplit(' ').next().unwrap_or_default().to_owned();
    let off_host = t
        .endpoints
        .iter()
        .any(|e| !hil_net::session::is_loopback(&endpoint(e)));
    (off_host && !t.authenticated).then(|| {
        "the zenoh link crosses hosts without authentication (--insecure): any peer that \
         reaches the endpoints can publish commands; use --tls-cert/--tls-key/--tls-ca or \
         --user/--password"
            .to_owned()
    })
}

/// The misses that are the host's, from the plant's counts (real time only).
fn host_share(plant: &PlantReport) -> Option<f64> {
    let mode = crate::report::mode(plant.lockstep, plant.replayed);
    let (misses, by_compute) = (plant.counts.deadline_misses, plant.counts.misses_by_compute);
    crate::report::host_share_of(mode, plant.exit, misses, by_compute)
}

/// The report from the plant's and controller's reports and the recorded trajectory.
pub(super) fn assemble(
    resolved: &ResolvedScenario,
    budget: BudgetReport,
    options: &RunOptions,
    plant: PlantReport,
    traj: &Trajectory,
    controller: Option<&controller::node::NodeReport>,
) -> Report {
    let completed = plant.exit == PlantExit::Completed;
    let staged = controller.and_then(|r| r.stages);
    let (outcome, stages) = judged_outcome(resolved, traj, completed, staged.as_ref());
    let failure = controller
        .and_then(|r| r.failure.clone())
        .or_else(|| plant.failure.clone());
    let host = host_share(&plant);
    Report {
        report_version: crate::report::REPORT_VERSION,
        scenario: resolved.scenario.name.clone(),
        run_id: plant.run_id,
        mode: crate::report::mode(plant.lockstep, plant.replayed).into(),
        wake: options.wake.name().into(),
        period_s: plant.period_s,
        duration_s: plant.sim_time_s,
        inject_delay_s: plant.inject_delay_s,
        counts: plant.counts,
        plant_exit: plant.exit,
        plant: plant.plant,
        swap: plant.swap,
        controller_exit_code: None,
        controller_end: None,
        controller_json: false,
        controller_started: match (&options.controller_cmd, options.remote_controller) {
            (Some(_), _) => crate::report::ControllerStarted::Foreign,
            (None, true) => crate::report::ControllerStarted::Remote,
            (None, false) => crate::report::ControllerStarted::BuiltIn,
        },
        plant_exit_code: None,
        lost_at_s: plant.lost_at_s,
        latency_ns: plant.latency_ns,
        sampling_delay_s: f64::NAN,
        transport_delay_s: f64::NAN,
        answer_latency_p999_s: f64::NAN,
        consumed_delay_s: f64::NAN,
        budget,
        consumed_fraction: f64::NAN,
        remaining_margin_s: f64::NAN,
        consumed_fraction_worst: f64::NAN,
        outcome,
        handover_s: stages.as_ref().and_then(|s| s.handover_s),
        stages,
        failure,
        rows_dropped: plant.rows_dropped,
        fmu_events: plant.events.clone(),
        transport_warning: unauthenticated_warning(&plant.transport)
            .or_else(|| identity::unnamed_warning(&plant.transport)),
        transport: plant.transport.clone(),
        link_faults: plant.link_faults.clone(),
        rt_priority: options.rt_priority,
        machine: hil_common::realtime::cpu_model(),
        realtime: crate::report::RealtimeReport {
            plant: plant.realtime.clone(),
            controller: controller
                .map(|c| c.realtime.clone())
                .or_else(|| foreign_realtime(options, None)),
        },
        host_baseline: None,
        host_baseline_after: None,
        host_late_expected: host,
        host_late_forecast: None,
        limits: options.limits,
        limits_loosened: Vec::new(),
        pass: false,
        reasons: Vec::new(),
        files: Vec::new(),
    }
}

/// Lists the recordings, draws the plots and writes report.json (atomically).
pub(super) fn finish(
    resolved: &ResolvedScenario,
    options: &RunOptions,
    run: &Claimed,
    traj: &Trajectory,
    mut report: Report,
) -> Result<Report, RunError> {
    let out = run.dir.path();
    for f in [
        "trajectory.csv",
        "latency_total.hgrm",
        "latency_compute.hgrm",
        "latency_transport.hgrm",
        "latency_jitter.hgrm",
        "latency_applied.hgrm",
        "warmup.csv",
        "plant.json",
        "controller.json",
        "host_baseline.json",
        "host_baseline_after.json",
    ] {
        if out.join(f).is_file() {
            report.files.push(out.join(f).display().to_string());
        }
    }
    if options.plots && traj.rows() > 0 {
        let files = draw(resolved, out, traj, &report);
        report.files.extend(files);
    }
    let path = out.join("report.json");
    report.files.push(path.display().to_string());
    let text = serde_json::to_string_pretty(&report).expect("report serializes");
    files::write_atomic(&path, (text + "\n").as_bytes())
        .map_err(io(format!("write {}", path.display())))?;
    Ok(report)
}

/// The trajectory, latency and budget plots; a plot that fails is a warning.
fn draw(
    resolved: &ResolvedScenario,
    out: &Path,
    traj: &Trajectory,
    report: &Report,
) -> Vec<String> {
    let names = resolved.state_names();
    let mut panels = if report.stages.is_some() {
        crate::plot::stage_panels()
    } else {
        Vec::new()
    };
    panels.extend(plot::state_panels(
        &names,
        resolved.scenario.reference.is_some(),
    ));
    let staged;
    let traj = match (&report.stages, resolved.config.swing_up) {
        (Some(_), Some(sw)) => {
            staged = crate::timeline::with_stage_columns(traj, &names[sw.angle], report.handover_s);
            &staged
        }
        _ => traj,
    };
    panels.push(Panel {
        title: "u applied".into(),
        solid: "u_applied",
        dashed: None,
    });
    let title = format!(
        "{} HIL ({}), injected delay {:.4} s, run {}",
        report.scenario, report.mode, report.inject_delay_s, report.run_id
    );
    let mut files = Vec::new();
    for drawn in [
        plot::trajectory(out, "trajectory", &title, traj, &panels),
        plot::latency(out, "latency", report),
        plot::budget(out, "budget", report),
    ] {
        match drawn {
            Ok(f) => files.extend(f),
            Err(e) => eprintln!("warning: {e}"),
        }
    }
    files
}
