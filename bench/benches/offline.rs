//! Offline simulation speed: real-time factor of the pendulum loop and the wall time of `hil margin`.
//!
//! Method: 10 s of the `pendulum` scenario at 1 kHz (training and placement every period), run 20
//! times; the real-time factor is simulated time over wall time (median run). The baseline in the
//! same run is the plant alone (RK4 at the same step with u = 0, one state), so the ratio shows the
//! controller's share. Then the full delay budget (`hil margin pendulum` and `msd`): analytic margin
//! plus the bisection of the simulated maximum delay, timed once each. Targets: RTF ≥ 10,000×,
//! margin < 1 s.

use std::hint::black_box;
use std::time::{Duration, Instant};

use hil::simulate::{run_loop, LoopOptions};
use hil::ResolvedScenario;
use plant_sim::Rk4;

fn median(mut d: Vec<Duration>) -> Duration {
    d.sort();
    d[d.len() / 2]
}

fn main() {
    println!("machine: {}", hil_common::realtime::cpu_model());
    let resolved = ResolvedScenario::load("pendulum").expect("pendulum scenario");
    let options = LoopOptions {
        duration_s: 10.0,
        ..LoopOptions::from_bench(&resolved, 0.0)
    };
    let plant_only = median(
        (0..20)
            .map(|_| {
                let mut rk = Rk4::new(options.substeps);
                let mut x = [options.initial_state[0], options.initial_state[1]];
                let start = Instant::now();
                for k in 0..10_000 {
                    rk.advance(
                        resolved.plant.as_ref(),
                        k as f64 * 1e-3,
                        &mut x,
                        &[0.0],
                        1e-3,
                    );
                    black_box(&x);
                }
                start.elapsed()
            })
            .collect(),
    );
    let full = median(
        (0..20)
            .map(|_| {
                let mut controller = resolved.controller().expect("the built-in controller");
                let start = Instant::now();
                black_box(run_loop(
                    resolved.plant.as_ref(),
                    controller.as_mut(),
                    &options,
                    |_| true,
                ));
                start.elapsed()
            })
            .collect(),
    );
    let rtf = |d: Duration| 10.0 / d.as_secs_f64();
    println!("offline pendulum, 10 s at 1 kHz");
    println!(
        "  baseline: plant + RK4 only       {:>9.3} ms  real-time factor {:>9.0}x",
        plant_only.as_secs_f64() * 1e3,
        rtf(plant_only)
    );
    println!(
        "  closed loop (adaptive FNN)       {:>9.3} ms  real-time factor {:>9.0}x",
        full.as_secs_f64() * 1e3,
        rtf(full)
    );
    println!(
        "  ratio closed loop / plant only: {:.1}x",
        full.as_secs_f64() / plant_only.as_secs_f64()
    );
    for scenario in ["pendulum", "msd"] {
        let resolved = ResolvedScenario::load(scenario).expect("scenario");
        let start = Instant::now();
        let budget = hil::budget::establish(&resolved).expect("budget");
        println!(
            "  hil margin {scenario:<9} wall {:>7.3} s  ({} small-signal runs of {} s; simulated max {:.6} s)",
            start.elapsed().as_secs_f64(),
            budget.evaluations.len(),
            budget.horizon_s,
            budget.simulated_max_delay_s
        );
    }
}
