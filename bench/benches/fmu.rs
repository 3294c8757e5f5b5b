//! FMU steps per second through plant-sim's FMU plant, against FMPy's bare doStep loop.
//!
//! Method: pack the project's pendulum FMU (FMI 2.0 CS), then in one run: (1) plant-sim's
//! `Fmu2Plant` stepping it 1,000,000 times at h = 1 ms (each step sets the input and calls
//! fmi2DoStep through the `fmi` crate), (2) the native model through the same `Stepper`
//! interface, and (3) FMPy 0.3 (`.venv`, `make deps`) calling `doStep` alone in a Python loop,
//! 200,000 times, on the same FMU. Medians of 3 runs. Target: ≥ 20× FMPy. fmi-sim (crates.io)
//! is not measured: installing it takes ~6 min on this machine.

use std::path::Path;
use std::process::Command;
use std::time::Instant;

use plant_sim::fmu::{FmuPlant, Mapping};
use plant_sim::{Native, Pendulum, Stepper};

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn steps_per_second(plant: &mut dyn Stepper, steps: usize) -> f64 {
    let start = Instant::now();
    for k in 0..steps {
        plant.step(k as f64 * 1e-3, 1e-3, 0.0).expect("step");
    }
    steps as f64 / start.elapsed().as_secs_f64()
}

fn main() {
    if std::env::args().any(|a| a == "--list") {
        return;
    }
    let dir = std::env::temp_dir().join(format!("hil-fmu-bench-{}", std::process::id()));
    let fmu = hil::fmu_build::build(&dir)
        .expect("pack the FMU (cargo build --release --workspace first)")
        .remove(0);
    let names = vec!["theta_dot".to_owned(), "theta".to_owned()];
    let derivatives = vec!["theta_ddot".to_owned(), "theta_dot".to_owned()];
    let start_vars = vec!["theta_dot_start".to_owned(), "theta_start".to_owned()];
    let mapping = Mapping {
        states: &names,
        derivatives: &derivatives,
        input: "u",
        initial_state_vars: &start_vars,
        initial_state: &[0.0, 0.0],
        parameters: &[],
    };
    let steps = 1_000_000;
    let fmu_rate = median(
        (0..3)
            .map(|_| {
                steps_per_second(
                    &mut FmuPlant::open(&fmu, &mapping).expect("open FMU"),
                    steps,
                )
            })
            .collect(),
    );
    let native_rate = median(
        (0..3)
            .map(|_| {
                steps_per_second(
                    &mut Native::new(Box::new(Pendulum::thesis()), 1, &[0.0, 0.0]),
                    steps,
                )
            })
            .collect(),
    );
    let python = Path::new(env!("CARGO_MANIFEST_DIR")).join("../.venv/bin/python");
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("../tests/peers/fmpy_steps.py");
    let runs: Vec<f64> = (0..3)
        .filter_map(|_| {
            let out = Command::new(&python)
                .arg(&script)
                .arg(&fmu)
                .arg("200000")
                .output()
                .ok()?;
            String::from_utf8_lossy(&out.stdout)
                .trim()
                .parse::<f64>()
                .ok()
        })
        .collect();
    // FMPy missing (no .venv): NaN rather than failing the other figures.
    let fmpy_rate = if runs.is_empty() {
        f64::NAN
    } else {
        median(runs)
    };
    println!("FMU steps per second, pendulum FMI 2.0 CS, h = 1 ms");
    println!(
        "  plant-sim FmuPlant   (set input + fmi2DoStep)   {:>12.0} steps/s",
        fmu_rate
    );
    println!(
        "  baseline: FMPy bare doStep loop                {:>12.0} steps/s",
        fmpy_rate
    );
    println!(
        "  baseline: native model, same Stepper interface {:>12.0} steps/s",
        native_rate
    );
    println!(
        "  ratio plant-sim FMU / FMPy: {:.1}x (target ≥ 20x)",
        fmu_rate / fmpy_rate
    );
    println!(
        "  ratio native / plant-sim FMU: {:.1}x (cost of the FMI call boundary)",
        native_rate / fmu_rate
    );
    let _ = std::fs::remove_dir_all(&dir);
}
