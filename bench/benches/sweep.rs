//! `hil sweep` throughput: points per second of a max-delay map of the pendulum over
//! (plant.a, plant.b), `--jobs 1` against `--jobs 2` in the same run (the speed-up), through the
//! library the command calls.
//!
//! Method: a SIDE × SIDE grid (SWEEP_BENCH_SIDE, default 20: the 20 × 20 map), a = 100 to
//! 220, b = 1000 to 3000, each point the full bisection to the scenario's 1e-5 s tolerance; the
//! same map once per worker count, into a temporary folder. The CSVs of both runs must agree.

use std::time::Instant;

use hil::sweep::{sweep, Definition, Measure, SweepOptions};

fn main() {
    println!("machine: {}", hil_common::realtime::cpu_model());
    let side: usize = std::env::var("SWEEP_BENCH_SIDE")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(20);
    let vary = vec![
        format!("plant.a=100:220:{side}").parse().expect("spec"),
        format!("plant.b=1000:3000:{side}").parse().expect("spec"),
    ];
    let definition =
        Definition::new("pendulum", vary, Measure::MaxDelay, 0.0, None).expect("definition");
    let points = side * side;
    let dir = std::env::temp_dir().join(format!("hil-sweep-bench-{}", std::process::id()));
    let mut rates = Vec::new();
    let mut maps = Vec::new();
    for jobs in [1, 2] {
        let out = dir.join(format!("jobs-{jobs}"));
        std::fs::create_dir_all(&out).expect("bench folder");
        let options = SweepOptions {
            definition: definition.clone(),
            shard: None,
            jobs,
            out,
            resume: false,
            progress: false,
        };
        let start = Instant::now();
        let report = sweep(&options).expect("sweep");
        let seconds = start.elapsed().as_secs_f64();
        let rate = points as f64 / seconds;
        println!("{side}x{side} max-delay map, --jobs {jobs}: {seconds:.2} s, {rate:.2} points/s");
        rates.push(rate);
        maps.push(serde_json::to_value(&report.points).expect("points"));
    }
    assert_eq!(
        maps[0], maps[1],
        "the map does not depend on the worker count"
    );
    println!(
        "speed-up --jobs 2 / --jobs 1: {:.2}x on {} cores",
        rates[1] / rates[0],
        std::thread::available_parallelism().map_or(1, |n| n.get())
    );
    let _ = std::fs::remove_dir_all(&dir);
}
