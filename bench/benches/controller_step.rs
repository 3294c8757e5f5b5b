//! Controller step: inference, training and pole placement for the 4-rule pendulum.
//!
//! Method: build the controller from the shipped `pendulum` scenario, feed it a recorded closed-loop
//! trajectory (so training and placement run on every sample, as in a real run), time each step
//! with `Instant`, and report percentiles. The baseline, measured in the same run on the same
//! samples, is the inference alone (firing strengths and A_f, B_f); the ratio shows what training
//! and placement add. Targets: median ≤ 0.5 µs, p99.9 ≤ 2 µs.
//!
//! The rig's controller (scenario `rig`: encoder estimator, swing-up, then the FNN) is timed the
//! same way on its own recorded 30 s run, replayed through the same seeded sensor, and reported as
//! a ratio to the pendulum's full step.

use std::hint::black_box;
use std::time::Instant;

use fnn::LoopController;
use fnn::{AdaptiveController, Observation};
use hil::simulate::{record, LoopOptions};
use hil::ResolvedScenario;
use nalgebra::SVector;

fn percentile(sorted: &[u64], p: f64) -> u64 {
    sorted[((sorted.len() - 1) as f64 * p).round() as usize]
}

fn report(label: &str, mut ns: Vec<u64>) -> u64 {
    ns.sort_unstable();
    let median = percentile(&ns, 0.5);
    println!(
        "{label:<34} p50 {:>6} ns  p99 {:>6} ns  p99.9 {:>6} ns  max {:>7} ns  ({} samples)",
        median,
        percentile(&ns, 0.99),
        percentile(&ns, 0.999),
        ns[ns.len() - 1],
        ns.len()
    );
    median
}

fn main() {
    println!("machine: {}", hil_common::realtime::cpu_model());
    let resolved = ResolvedScenario::load("pendulum").expect("pendulum scenario");
    let options = LoopOptions {
        duration_s: 10.0,
        ..LoopOptions::from_bench(&resolved, 0.0)
    };
    let (traj, _, _) = record(&resolved, &options);
    let t: Vec<f64> = traj.column("theta").unwrap().collect();
    let v: Vec<f64> = traj.column("theta_dot").unwrap().collect();
    let u: Vec<f64> = traj.column("u_applied").unwrap().collect();
    let plant = resolved.plant.as_ref();
    let samples: Vec<([f64; 2], [f64; 2], f64)> = (0..t.len())
        .map(|k| {
            let mut xdot = [0.0; 2];
            plant.derivatives(0.0, &[v[k], t[k]], &[u[k]], &mut xdot);
            ([v[k], t[k]], xdot, u[k])
        })
        .collect();
    let rounds = 5;

    let mut inference = Vec::with_capacity(samples.len() * rounds);
    let mut typed = AdaptiveController::<2>::new(&resolved.config).unwrap();
    for _ in 0..rounds {
        for (x, _, _) in &samples {
            let x = SVector::<f64, 2>::from_column_slice(x);
            let start = Instant::now();
            let model = black_box(&mut typed).fnn_mut_for_bench(&x);
            black_box(model);
            inference.push(start.elapsed().as_nanos() as u64);
        }
    }

    let mut steps = Vec::with_capacity(samples.len() * rounds);
    for _ in 0..rounds {
        let mut controller = resolved.controller().expect("the built-in controller");
        for (x, xdot, u) in &samples {
            steps.push(timed_step(controller.as_mut(), 0.0, x, xdot, *u));
        }
    }
    println!("controller step, 4-rule pendulum, training + Ackermann every sample");
    let base = report("baseline: inference only", inference);
    let full = report("full step (infer, train, place)", steps);
    println!(
        "ratio full / inference at p50: {:.2}x",
        full as f64 / base.max(1) as f64
    );
    let rig = rig_steps();
    let rig_p50 = report("rig: estimator + stages + FNN", rig);
    println!(
        "ratio rig / pendulum full step at p50: {:.2}x",
        rig_p50 as f64 / full.max(1) as f64
    );
}

/// One controller step on a regulation sample, timed in ns.
fn timed_step(
    controller: &mut dyn LoopController,
    t: f64,
    x: &[f64],
    xdot: &[f64],
    u_applied: f64,
) -> u64 {
    let zeros = [0.0; 2];
    let obs = Observation {
        t,
        x,
        xdot,
        u_applied,
        x_ref: &zeros,
        xdot_ref: &zeros,
    };
    let start = Instant::now();
    let command = controller.step(black_box(&obs));
    black_box(command.ok());
    start.elapsed().as_nanos() as u64
}

/// Step times of the rig's two-stage controller over its recorded run.
fn rig_steps() -> Vec<u64> {
    let resolved = ResolvedScenario::load("rig").expect("rig scenario");
    let options = LoopOptions::from_bench(&resolved, 0.0);
    let (traj, _, _) = record(&resolved, &options);
    let theta: Vec<f64> = traj.column("theta").unwrap().collect();
    let applied: Vec<f64> = traj.column("u_applied").unwrap().collect();
    let dt = options.period_s;
    let mut steps = Vec::with_capacity(theta.len() * 3);
    for _ in 0..3 {
        let mut sensor = plant_sim::Sensor::new(resolved.scenario.sensor.as_ref().unwrap());
        let mut controller = resolved.controller().expect("the built-in controller");
        for (k, (th, u)) in theta.iter().zip(&applied).enumerate() {
            let x = [f64::NAN, sensor.read(*th)];
            steps.push(timed_step(
                controller.as_mut(),
                k as f64 * dt,
                &x,
                &[f64::NAN; 2],
                *u,
            ));
        }
        assert!(
            controller.stages().unwrap().handover_s.is_some(),
            "the replay reaches stage 2"
        );
    }
    steps
}
