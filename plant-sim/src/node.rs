//! The plant process of a HIL run. It owns the clock: every period it publishes a sample, waits
//! for the answering command until the period's deadline, applies it from the instant it arrives
//! (plus any injected delay), and integrates the period in parts. Every latency is a difference
//! of the plant's own timestamps, so the processes need no clock sync.

use std::io::Write;
use std::path::Path;
use std::time::{Duration, Instant};

use hil_common::latency::{Latency, Percentiles};
use hil_common::link::{
    self, Command, LinkError, Peer, PlantSample, Services, FLAG_END, STATUS_ABORT, STATUS_HELD,
};
use hil_common::scenario::SensorSpec;
use hil_common::signals;
use iceoryx2::prelude::PortFactory;
use serde::{Deserialize, Serialize};

use crate::{DelayLine, Sensor, SineReference, Stepper, MAX_STATES};

/// How to run the plant.
#[derive(Debug, Clone)]
pub struct PlantOptions {
    pub run_id: String,
    /// Wait for each command and do not pace (deterministic, for CI).
    pub lockstep: bool,
    pub period_s: f64,
    pub duration_s: f64,
    /// Extra transport delay on the command, emulating the thesis's "Integer Delay".
    pub inject_delay_s: f64,
    /// Notify the controller's wake event after each sample (its event mode).
    pub notify: bool,
    pub reference: Option<SineReference>,
    pub startup_timeout: Duration,
    /// Missing commands for this long trigger an iceoryx2 liveness check of the controller.
    pub loss_check_after: Duration,
    /// A live controller silent for this long is given up as unresponsive.
    pub unresponsive_after: Duration,
    /// A command must arrive this long before the next sample to count as on time.
    pub deadline_guard: Duration,
    /// The rig's sensor: the controller receives the measured state only.
    pub sensor: Option<SensorSpec>,
}

/// Why the plant stopped.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum PlantExit {
    Completed,
    /// The controller process died (iceoryx2 dead-node detection) or vanished.
    ControllerLost,
    /// The controller is alive but stopped answering.
    ControllerUnresponsive,
    ControllerNeverStarted,
    Interrupted,
    /// The plant itself failed (an FMU refused a step); see `failure`.
    PlantFailed,
    /// The controller ended the run (a swing-up out of time); its report says why.
    ControllerEnded,
}

/// A plant to swap in at a sample boundary.
pub struct Swap {
    pub at_s: f64,
    pub to: Box<dyn Stepper>,
    pub label: String,
}

/// What the swap did.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct SwapReport {
    /// The sample boundary of the swap.
    pub at_s: f64,
    pub to: String,
    pub plant: String,
    /// Time to hand the state over (reset and re-initialize the new plant), µs.
    pub handover_us: f64,
    pub misses_before: u64,
    /// Deadline misses in the period of the swap.
    pub misses_in_swap_period: u64,
}

/// Histograms of the run, ns.
#[derive(Debug, Clone, Default)]
pub struct Latencies {
    /// Sample publication to command arrival, plant clock.
    pub total: Latency,
    /// As the controller measured it.
    pub compute: Latency,
    /// total − compute.
    pub transport: Latency,
    /// |actual − scheduled| publication time (real-time mode only).
    pub jitter: Latency,
}

#[derive(Debug, Clone, Copy, Serialize, Deserialize)]
pub struct LatencySummary {
    pub total: Percentiles,
    pub compute: Percentiles,
    pub transport: Percentiles,
    pub jitter: Percentiles,
}

impl Latencies {
    pub fn summary(&self) -> LatencySummary {
        LatencySummary {
            total: self.total.percentiles(),
            compute: self.compute.percentiles(),
            transport: self.transport.percentiles(),
            jitter: self.jitter.percentiles(),
        }
    }
}

/// What the plant process reports (`plant.json`).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct PlantReport {
    pub run_id: String,
    pub lockstep: bool,
    pub period_s: f64,
    pub inject_delay_s: f64,
    pub planned_duration_s: f64,
    pub exit: PlantExit,
    /// Samples published.
    pub samples: u64,
    /// Samples answered in time.
    pub answered: u64,
    pub deadline_misses: u64,
    /// Of those, samples that went out at or after their own deadline: the host ran the plant
    /// late, so no command could have made it.
    #[serde(default)]
    pub misses_published_late: u64,
    /// Commands that arrived after their deadline (discarded).
    pub late_commands: u64,
    /// Non-finite commands (rejected, last good one held).
    pub rejected_commands: u64,
    /// Commands the controller marked as held (it rejected its input).
    pub held_by_controller: u64,
    /// Simulation time at which the controller was lost.
    pub lost_at_s: Option<f64>,
    /// What failed, for `plant-failed`.
    pub failure: Option<String>,
    /// What the plant is (native model or FMU, estimated derivatives).
    pub plant: String,
    /// The live swap, if one happened.
    pub swap: Option<SwapReport>,
    pub sim_time_s: f64,
    pub wall_time_s: f64,
    pub state_names: Vec<String>,
    pub final_state: Vec<f64>,
    pub latency_ns: LatencySummary,
}

/// A recorded run, row-major.
#[derive(Debug, Clone, Default)]
pub struct Recording {
    pub columns: Vec<String>,
    pub values: Vec<f64>,
}

impl Recording {
    pub fn write_csv(&self, path: &Path) -> std::io::Result<()> {
        let mut out = std::io::BufWriter::new(std::fs::File::create(path)?);
        writeln!(out, "{}", self.columns.join(","))?;
        for row in self.values.chunks(self.columns.len()) {
            for (i, v) in row.iter().enumerate() {
                if i > 0 {
                    out.write_all(b",")?;
                }
                write!(out, "{v}")?;
            }
            out.write_all(b"\n")?;
        }
        out.flush()
    }
}

/// Failures of the plant process.
#[derive(Debug, thiserror::Error)]
pub enum PlantError {
    #[error(transparent)]
    Link(#[from] LinkError),
}

fn wait_until(target: Instant) {
    let now = Instant::now();
    let spin = Duration::from_micros(200);
    if target > now + spin {
        std::thread::sleep(target - now - spin);
    }
    while Instant::now() < target {
        std::hint::spin_loop();
    }
}

/// Runs the plant side of a HIL run until the duration, a loss or a signal.
pub fn run(
    first: &mut dyn Stepper,
    mut swap: Option<Swap>,
    options: &PlantOptions,
) -> Result<(PlantReport, Recording, Latencies), PlantError> {
    let mut swapped = false;
    let plant: &mut dyn Stepper = first;
    let n = plant.states();
    let services = Services::new(&options.run_id);
    let node = link::node(&services.plant_node())?;
    let sample_service = link::sample_service(&node, &services)?;
    let command_service = link::command_service(&node, &services)?;
    let publisher = sample_service
        .publisher_builder()
        .create()
        .map_err(link::ipc("create sample publisher"))?;
    let subscriber = command_service
        .subscriber_builder()
        .create()
        .map_err(link::ipc("create command subscriber"))?;
    let notifier = if options.notify {
        Some(
            link::wake_service(&node, &services)?
                .notifier_builder()
                .create()
                .map_err(link::ipc("create wake notifier"))?,
        )
    } else {
        None
    };
    let controller_node = services.controller_node();

    let names: Vec<String> = plant.state_names();
    let mut columns = vec!["t".to_owned()];
    columns.extend(names.iter().cloned());
    if options.reference.is_some() {
        columns.extend(names.iter().map(|s| format!("{s}_ref")));
    }
    columns.extend(
        [
            "u_applied",
            "u_command",
            "latency_ns",
            "compute_ns",
            "missed",
        ]
        .map(String::from),
    );
    let mut sensor = options.sensor.as_ref().map(Sensor::new);
    if let Some(s) = &sensor {
        columns.push(format!("{}_measured", names[s.state()]));
    }
    let h = options.period_s;
    let steps = (options.duration_s / h).round() as u64;
    let mut values = Vec::with_capacity((steps as usize + 1) * columns.len());
    let mut latencies = Latencies::default();
    let mut report = PlantReport {
        run_id: options.run_id.clone(),
        lockstep: options.lockstep,
        period_s: h,
        inject_delay_s: options.inject_delay_s,
        planned_duration_s: options.duration_s,
        exit: PlantExit::Completed,
        samples: 0,
        answered: 0,
        deadline_misses: 0,
        misses_published_late: 0,
        late_commands: 0,
        rejected_commands: 0,
        held_by_controller: 0,
        lost_at_s: None,
        failure: None,
        plant: plant.describe(),
        swap: None,
        sim_time_s: 0.0,
        wall_time_s: 0.0,
        state_names: names,
        final_state: Vec::new(),
        latency_ns: latencies.summary(),
    };

    // Wait for both of the controller's ports before the first sample: no history is kept.
    let waiting_since = Instant::now();
    loop {
        if signals::stop_requested() {
            report.exit = PlantExit::Interrupted;
            return Ok((report, Recording { columns, values }, latencies));
        }
        let subscribed = sample_service.dynamic_config().number_of_subscribers() >= 1;
        let publishing = command_service.dynamic_config().number_of_publishers() >= 1;
        if subscribed && publishing {
            break;
        }
        if waiting_since.elapsed() >= options.startup_timeout {
            report.exit = PlantExit::ControllerNeverStarted;
            return Ok((report, Recording { columns, values }, latencies));
        }
        std::thread::sleep(Duration::from_millis(1));
    }

    let mut x = [0.0; MAX_STATES];
    let mut xdot = [0.0; MAX_STATES];
    let (mut x_sent, mut xdot_sent) = ([0.0; MAX_STATES], [0.0; MAX_STATES]);
    // The state of the last recorded row (copied, not allocated, per sample).
    let mut last_recorded: Option<[f64; MAX_STATES]> = None;
    let (mut x_ref, mut xdot_ref) = ([0.0; MAX_STATES], [0.0; MAX_STATES]);
    let slack = if options.lockstep { 0.0 } else { 1.0 };
    let mut delay = DelayLine::new(options.inject_delay_s + slack * h, h, 0.0);
    let period = Duration::from_secs_f64(h);
    let origin = Instant::now();
    let mut silent_since: Option<Instant> = None;
    let mut last_check = origin;
    let mut k = 0u64;
    loop {
        let t = k as f64 * h;
        let scheduled = origin + period * k as u32;
        if !options.lockstep {
            wait_until(scheduled);
        }
        if signals::stop_requested() {
            report.exit = PlantExit::Interrupted;
            break;
        }
        if let Some(s) = swap.as_mut().filter(|s| !swapped && t >= s.at_s - 0.5 * h) {
            // Live swap at this sample boundary: hand the current state to the new plant.
            let started = Instant::now();
            let misses_before = report.deadline_misses;
            let handed = plant
                .read_state(&mut x[..n])
                .and_then(|()| s.to.restart(t, &x[..n]));
            if let Err(e) = handed {
                report.exit = PlantExit::PlantFailed;
                report.failure = Some(format!("swap to {}: {e}", s.label));
                break;
            }
            swapped = true;
            report.swap = Some(SwapReport {
                at_s: t,
                to: s.label.clone(),
                plant: s.to.describe(),
                handover_us: started.elapsed().as_secs_f64() * 1e6,
                misses_before,
                misses_in_swap_period: 0,
            });
        }
        let plant: &mut dyn Stepper = match (&mut swap, swapped) {
            (Some(s), true) => s.to.as_mut(),
            _ => &mut *plant,
        };
        let applied = delay.applied();
        let read = plant
            .read_state(&mut x[..n])
            .and_then(|()| plant.read_derivatives(t, applied, &mut xdot[..n]));
        if let Err(e) = read {
            report.exit = PlantExit::PlantFailed;
            report.failure = Some(e.to_string());
            break;
        }
        if let Some(r) = &options.reference {
            r.at(t, &mut x_ref[..n], &mut xdot_ref[..n]);
        }
        let last = k == steps;
        let sample = publisher.loan_uninit().map_err(link::ipc("loan sample"))?;
        let sent = Instant::now();
        let mut payload = PlantSample {
            seq: k,
            sent_ns: (sent - origin).as_nanos() as u64,
            sim_time: t,
            states: n as u32,
            inputs: 1,
            flags: if last { FLAG_END } else { 0 },
            ..PlantSample::default()
        };
        match &mut sensor {
            Some(s) => s.measure(&x[..n], &mut x_sent[..n], &mut xdot_sent[..n]),
            None => {
                x_sent[..n].copy_from_slice(&x[..n]);
                xdot_sent[..n].copy_from_slice(&xdot[..n]);
            }
        }
        payload.x[..n].copy_from_slice(&x_sent[..n]);
        payload.xdot[..n].copy_from_slice(&xdot_sent[..n]);
        payload.u_applied[0] = applied;
        payload.x_ref[..n].copy_from_slice(&x_ref[..n]);
        payload.xdot_ref[..n].copy_from_slice(&xdot_ref[..n]);
        sample
            .write_payload(payload)
            .send()
            .map_err(link::ipc("send sample"))?;
        if let Some(notifier) = &notifier {
            notifier.notify().map_err(link::ipc("notify controller"))?;
        }
        report.samples += 1;
        if !options.lockstep {
            latencies
                .jitter
                .record(sent.saturating_duration_since(scheduled).as_nanos() as u64);
        }

        let deadline = (!options.lockstep)
            .then(|| scheduled + period - options.deadline_guard.min(period / 2));
        let mut spins = 0u32;
        let command: Option<Command> = loop {
            if let Some(c) = subscriber.receive().map_err(link::ipc("receive command"))? {
                if c.seq != k {
                    report.late_commands += 1;
                    continue;
                }
                if deadline.is_some_and(|d| Instant::now() > d) {
                    // Answered, but too late to act on: measured, counted, not applied.
                    let total = sent.elapsed().as_nanos() as u64;
                    latencies.total.record(total);
                    latencies.compute.record(c.compute_ns);
                    latencies
                        .transport
                        .record(total.saturating_sub(c.compute_ns));
                    report.late_commands += 1;
                    break None;
                }
                break Some(*c);
            }
            std::hint::spin_loop();
            spins = spins.wrapping_add(1);
            if spins.is_multiple_of(256) {
                // Lets the controller run when both share a core; returns at once otherwise.
                std::thread::yield_now();
            }
            if !spins.is_multiple_of(1024) {
                continue;
            }
            let now = Instant::now();
            if deadline.is_some_and(|d| now >= d) || signals::stop_requested() {
                break None;
            }
            // Silent controller: ask iceoryx2 whether its node is still alive (fault path only).
            let since = silent_since.unwrap_or(sent);
            if now - since >= options.loss_check_after
                && now - last_check >= Duration::from_millis(10)
            {
                last_check = now;
                match link::peer_state(&controller_node) {
                    Peer::Dead | Peer::Absent => report.exit = PlantExit::ControllerLost,
                    Peer::Alive if now - since >= options.unresponsive_after => {
                        report.exit = PlantExit::ControllerUnresponsive
                    }
                    Peer::Alive => continue,
                }
                report.lost_at_s = Some(t);
                break None;
            }
        };
        let arrival = Instant::now();
        let mut row_command = f64::NAN;
        let (mut row_latency, mut row_compute) = (f64::NAN, f64::NAN);
        match command {
            Some(c) => {
                silent_since = None;
                report.answered += 1;
                let total = (arrival - sent).as_nanos() as u64;
                latencies.total.record(total);
                latencies.compute.record(c.compute_ns);
                latencies
                    .transport
                    .record(total.saturating_sub(c.compute_ns));
                row_latency = total as f64;
                row_compute = c.compute_ns as f64;
                if c.status == STATUS_HELD {
                    report.held_by_controller += 1;
                }
                if c.status == STATUS_ABORT {
                    report.exit = PlantExit::ControllerEnded;
                    report.failure =
                        Some("the controller ended the run (see controller.json)".into());
                }
                if c.u[0].is_finite() {
                    row_command = c.u[0];
                    let acts_after = if options.lockstep {
                        0.0
                    } else {
                        (arrival - sent).as_secs_f64()
                    };
                    // A fixed-step FMU takes the command from the next sample on.
                    let acts_after = if plant.splits_periods() || acts_after == 0.0 {
                        acts_after
                    } else {
                        h
                    };
                    delay.push(t + acts_after + options.inject_delay_s, c.u[0]);
                } else {
                    report.rejected_commands += 1;
                }
            }
            None => {
                if report.exit == PlantExit::Completed && !signals::stop_requested() {
                    report.deadline_misses += 1;
                    if deadline.is_some_and(|d| sent >= d) {
                        report.misses_published_late += 1;
                    }
                }
                silent_since.get_or_insert(sent);
            }
        }
        values.push(t);
        values.extend_from_slice(&x[..n]);
        if options.reference.is_some() {
            values.extend_from_slice(&x_ref[..n]);
        }
        values.extend_from_slice(&[
            applied,
            row_command,
            row_latency,
            row_compute,
            if command.is_none() { 1.0 } else { 0.0 },
        ]);
        if let Some(s) = &sensor {
            values.push(x_sent[s.state()]);
        }
        report.sim_time_s = t;
        last_recorded = Some(x);
        if let Some(sw) = report.swap.as_mut().filter(|sw| sw.at_s == t) {
            sw.misses_in_swap_period = report.deadline_misses - sw.misses_before;
        }
        if report.exit != PlantExit::Completed || last {
            break;
        }
        if signals::stop_requested() {
            report.exit = PlantExit::Interrupted;
            break;
        }
        if let Err(e) = delay.advance_with(t, t + h, |from, dt, u| plant.step(from, dt, u)) {
            report.exit = PlantExit::PlantFailed;
            report.failure = Some(e.to_string());
            break;
        }
        k += 1;
    }
    if let Some(x) = last_recorded {
        report.final_state = x[..n].to_vec();
    }
    report.wall_time_s = origin.elapsed().as_secs_f64();
    report.latency_ns = latencies.summary();
    Ok((report, Recording { columns, values }, latencies))
}

/// Writes trajectory.csv, one `.hgrm` per latency and plant.json into `dir`.
pub fn write_outputs(
    dir: &Path,
    report: &PlantReport,
    recording: &Recording,
    latencies: &Latencies,
) -> std::io::Result<()> {
    std::fs::create_dir_all(dir)?;
    recording.write_csv(&dir.join("trajectory.csv"))?;
    latencies
        .total
        .write_hgrm(&dir.join("latency_total.hgrm"))?;
    latencies
        .compute
        .write_hgrm(&dir.join("latency_compute.hgrm"))?;
    latencies
        .transport
        .write_hgrm(&dir.join("latency_transport.hgrm"))?;
    latencies
        .jitter
        .write_hgrm(&dir.join("latency_jitter.hgrm"))?;
    let text = serde_json::to_string_pretty(report).expect("report serializes");
    std::fs::write(dir.join("plant.json"), text + "\n")
}

/// An open-loop run: no controller, the input follows `signal`; every sample records the states
/// and their derivatives.
pub fn open_loop(
    plant: &mut dyn Stepper,
    signal: &dyn Fn(f64) -> f64,
    period_s: f64,
    duration_s: f64,
) -> Result<Recording, crate::StepError> {
    let n = plant.states();
    let names = plant.state_names();
    let mut columns = vec!["t".to_owned()];
    columns.extend(names.iter().cloned());
    columns.extend(names.iter().map(|s| format!("d_{s}")));
    columns.push("u".into());
    let steps = (duration_s / period_s).round() as u64;
    let mut values = Vec::with_capacity((steps as usize + 1) * columns.len());
    let (mut x, mut xdot) = ([0.0; MAX_STATES], [0.0; MAX_STATES]);
    for k in 0..=steps {
        let t = k as f64 * period_s;
        let u = signal(t);
        plant.read_state(&mut x[..n])?;
        plant.read_derivatives(t, u, &mut xdot[..n])?;
        values.push(t);
        values.extend_from_slice(&x[..n]);
        values.extend_from_slice(&xdot[..n]);
        values.push(u);
        if k < steps {
            plant.step(t, period_s, u)?;
        }
    }
    Ok(Recording { columns, values })
}
