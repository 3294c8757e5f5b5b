//! FMU steps per second through plant-sim's FMU plant, against FMPy's bare doStep loop.
//!
//! Method: pack the project's pendulum FMU (FMI 2.0 CS), then in one run: (1) plant-sim's
//! `Fmu2Plant` stepping it 1,000,000 times at h = 1 ms (each step sets the input and calls
//! fmi2DoStep through the `fmi` crate), (2) the native model through the same `Stepper`
//! interface, and (3) FMPy 0.3 (`.venv`, `make deps`) calling `doStep` alone in a Python loop,
//! 200,000 times, on the same FMU; (4) fmi-sim 0.7 (crates.io, `make bench` installs it)
//! co-simulating the same FMU at the same step for 1 s and for 101 s of simulated time, the
//! difference giving its marginal steps per second (start-up excluded; fmi-sim writes every step
//! to its CSV, which it cannot switch off). Medians of 3 runs. Targets: ≥ 20× FMPy, ≥ 1× fmi-sim.
//! Then (5) the live-swap hand-over, `FmuPlant::restart`, timed 10,000 times one by one, as a
//! multiple of one doStep and a share of the 1 ms period. (6) Opening the FMU: plant-sim's
//! importer (tolerant modelDescription layer, then the fmi crate's binary interface) against the
//! fmi crate's own `import::from_path` + `instantiate_cs`, medians of 50. (7) Model Exchange:
//! plant-sim's FmuPlant integrating the same FMU's ME interface with its RK4 (1 sub-step: four
//! derivative evaluations and one completedIntegratorStep per step), against FMPy driving the
//! same RK4 over the same ME calls (`tests/peers/fmpy_steps.py me`), medians of 3.

use std::path::Path;
use std::process::Command;
use std::time::Instant;

use plant_sim::fmu_import::{FmuPlant, Mapping};
use plant_sim::{Native, Pendulum, Plant, Stepper};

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

#[allow(
    clippy::too_many_lines,
    reason = "the benchmark's table: every row measured and printed in the order it appears"
)]
fn main() {
    println!("machine: {}", hil_common::realtime::cpu_model());
    if std::env::args().any(|a| a == "--list") {
        return;
    }
    let dir = std::env::temp_dir().join(format!("hil-fmu-bench-{}", std::process::id()));
    let fmu = hil::fmu_build::build(&dir)
        .expect("pack the FMU (make bench builds and packs it)")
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
        interface: hil_common::scenario::FmuInterface::CoSimulation,
        substeps: 1,
        solver: hil_common::scenario::MeSolver::Rk4,
        event_tolerance_s: 1e-10,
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
                    &mut Native::new(
                        Box::new(Pendulum::thesis()) as Box<dyn Plant>,
                        1,
                        &[0.0, 0.0],
                    ),
                    steps,
                )
            })
            .collect(),
    );
    let python = Path::new(env!("CARGO_MANIFEST_DIR")).join("../.venv/bin/python");
    let fmpy_rate = fmpy_rate(&python, &fmu, "cs", 200_000);
    let fmi_sim = |stop: &str| -> Option<f64> {
        let csv = dir.join("fmi-sim.csv");
        let start = Instant::now();
        let status = Command::new("fmi-sim")
            .args(["-q", "--model"])
            .arg(&fmu)
            .arg("-o")
            .arg(&csv)
            .args([
                "co-simulation",
                "--step",
                "0.001",
                "-s",
                "0",
                "-f",
                stop,
                "-n",
                "1",
            ])
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::null())
            .status()
            .ok()?;
        status.success().then(|| start.elapsed().as_secs_f64())
    };
    let marginal: Vec<f64> = (0..3)
        .filter_map(|_| Some(100_000.0 / (fmi_sim("101")? - fmi_sim("1")?)))
        .collect();
    let fmi_sim_rate = if marginal.is_empty() {
        f64::NAN
    } else {
        median(marginal)
    };
    println!("FMU steps per second, pendulum FMI 2.0 CS, h = 1 ms");
    let line = |name: &str, rate: f64| println!("  {name:<48} {rate:>12.0} steps/s");
    line("plant-sim FmuPlant (set input + fmi2DoStep)", fmu_rate);
    line("baseline: FMPy bare doStep loop", fmpy_rate);
    line("baseline: fmi-sim co-simulation (marginal)", fmi_sim_rate);
    line(
        "baseline: native model, same Stepper interface",
        native_rate,
    );
    println!(
        "  ratio plant-sim FMU / FMPy: {:.1}x (target ≥ 20x)",
        fmu_rate / fmpy_rate
    );
    println!(
        "  ratio plant-sim FMU / fmi-sim: {:.1}x (target ≥ 1x)",
        fmu_rate / fmi_sim_rate
    );
    println!(
        "  ratio native / plant-sim FMU: {:.1}x (cost of the FMI call boundary)",
        native_rate / fmu_rate
    );
    // Live swap: the hand-over is one `restart` (fmi2Reset, then initialization with the state
    // as start values), timed one by one against the doStep it interrupts.
    let mut plant = FmuPlant::open(&fmu, &mapping).expect("open FMU");
    let mut handover_ns: Vec<f64> = (0..10_000)
        .map(|k| {
            let x0 = [0.01 * f64::from(k % 7), 0.1];
            let start = Instant::now();
            plant.restart(1.0, &x0).expect("restart");
            let ns = start.elapsed().as_nanos() as f64;
            plant.step(1.0, 1e-3, 0.0).expect("step");
            ns
        })
        .collect();
    handover_ns.sort_by(f64::total_cmp);
    let at = |p: f64| handover_ns[((handover_ns.len() - 1) as f64 * p).round() as usize] / 1e3;
    println!(
        "  {:<48} p50 {:.2} µs, p99 {:.2} µs, p99.9 {:.2} µs = {:.1}x one doStep at p50, \
         {:.3}% of the 1 ms period",
        "live-swap hand-over (FmuPlant::restart)",
        at(0.5),
        at(0.99),
        at(0.999),
        at(0.5) * 1e-6 * fmu_rate,
        at(0.5) / 10.0
    );
    model_exchange(&fmu, &mapping, fmu_rate, native_rate, &python);
    open_times(&fmu, &mapping);
    let _ = std::fs::remove_dir_all(&dir);
}

/// FMPy's steps per second on `fmu` (`tests/peers/fmpy_steps.py MODE`), median of 3; NaN when
/// FMPy is missing (no .venv) rather than failing the other figures.
fn fmpy_rate(python: &Path, fmu: &Path, mode: &str, steps: u32) -> f64 {
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("../tests/peers/fmpy_steps.py");
    let runs: Vec<f64> = (0..3)
        .filter_map(|_| {
            let out = Command::new(python)
                .arg(&script)
                .arg(mode)
                .arg(fmu)
                .arg(steps.to_string())
                .output()
                .ok()?;
            String::from_utf8_lossy(&out.stdout)
                .trim()
                .parse::<f64>()
                .ok()
        })
        .collect();
    if runs.is_empty() {
        f64::NAN
    } else {
        median(runs)
    }
}

/// (7): ME steps per second beside CS and native, and FMPy's ME loop.
fn model_exchange(
    fmu: &Path,
    mapping: &Mapping<'_>,
    cs_rate: f64,
    native_rate: f64,
    python: &Path,
) {
    let me = Mapping {
        interface: hil_common::scenario::FmuInterface::ModelExchange,
        ..mapping.clone()
    };
    let steps = 200_000;
    let me_rate = median(
        (0..3)
            .map(|_| steps_per_second(&mut FmuPlant::open(fmu, &me).expect("open ME"), steps))
            .collect(),
    );
    let fmpy_me = fmpy_rate(python, fmu, "me", 20_000);
    println!("  Model Exchange, RK4 with 1 sub-step (4 derivative evaluations per step)");
    println!(
        "    {:<46} {me_rate:>12.0} steps/s",
        "plant-sim FmuPlant, ME interface"
    );
    println!(
        "    {:<46} {fmpy_me:>12.0} steps/s",
        "baseline: FMPy ME loop, same RK4"
    );
    println!(
        "    ratio ME / FMPy ME: {:.1}x; ME / CS: {:.2}x; native / ME: {:.1}x",
        me_rate / fmpy_me,
        me_rate / cs_rate,
        native_rate / me_rate
    );
}

/// (6): median wall time to open (unpack, read the description, load, instantiate), ms.
fn open_times(fmu: &Path, mapping: &Mapping<'_>) {
    let time = |f: &mut dyn FnMut()| {
        median(
            (0..50)
                .map(|_| {
                    let start = Instant::now();
                    f();
                    start.elapsed().as_secs_f64() * 1e3
                })
                .collect(),
        )
    };
    let ours = time(&mut || drop(FmuPlant::open(fmu, mapping).expect("open FMU")));
    let theirs = time(&mut || {
        let import: fmi::fmi2::import::Fmi2Import = fmi::import::from_path(fmu).expect("import");
        drop(
            import
                .instantiate_cs("plant", false, false)
                .expect("instantiate"),
        );
    });
    println!(
        "  {:<48} {ours:.2} ms; baseline fmi::import::from_path + instantiate {theirs:.2} ms \
         ({:.2}x)",
        "opening the FMU (plant-sim's importer)",
        ours / theirs
    );
}
