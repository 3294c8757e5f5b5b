//! One conformance suite for every implementation of the plant seam, `plant_sim::Stepper`: the
//! native pendulum under RK4, and the project's pendulum FMU through FMI 2.0 and 3.0, each as
//! Co-Simulation and as Model Exchange (plant-sim's RK4). Every test runs against all five; a
//! new implementation joins by adding one row to [`implementations`]. A failing step runs
//! against the two Co-Simulation rows, with the test-only faulty twin (`fail_at`, which acts in
//! doStep; its Model Exchange functions have no fault to inject yet).

use hil_common::Scenario;
use plant_sim::{Stepper, StepperError};

/// The initial state of every test: [θ̇, θ], near the top.
const X0: [f64; 2] = [-0.3, 0.05];
/// The loop's period, s.
const H: f64 = 1e-3;

/// The pendulum-fmu scenario with `path` as its FMU and `interface` as its FMI interface.
fn fmu_scenario(path: &str, interface: &str) -> Scenario {
    let toml = include_str!("../../scenarios/pendulum-fmu.toml")
        .replace("${fmu_dir}/pendulum-fmi2.fmu", path)
        .replace(
            "model = \"fmu\"\n",
            &format!("model = \"fmu\"\ninterface = \"{interface}\"\n"),
        );
    Scenario::parse(&toml, "conformance").unwrap_or_else(|e| panic!("{e}"))
}

/// Every implementation, by name, opened in [`X0`].
fn implementations() -> Vec<(String, Box<dyn Stepper>)> {
    let fmi2 = hil_tests::built_fmu();
    let fmi3 = fmi2.with_file_name("pendulum-fmi3.fmu");
    let native = Scenario::load("pendulum").expect("built-in");
    let mut all = vec![(
        "native".to_owned(),
        plant_sim::spec::stepper(&native, &X0).expect("native"),
    )];
    for (version, path) in [("FMI 2.0", &fmi2), ("FMI 3.0", &fmi3)] {
        for interface in ["co-simulation", "model-exchange"] {
            let scenario = fmu_scenario(path.to_str().unwrap(), interface);
            let stepper = plant_sim::spec::stepper(&scenario, &X0)
                .unwrap_or_else(|e| panic!("{version} {interface}: {e}"));
            all.push((format!("{version} {interface}"), stepper));
        }
    }
    all
}

/// Steps `stepper` `n` periods from t = 0 with `u(k)`; the state after each.
fn trajectory(stepper: &mut dyn Stepper, n: usize, u: impl Fn(usize) -> f64) -> Vec<[f64; 2]> {
    (0..n)
        .map(|k| {
            stepper.step(k as f64 * H, H, u(k)).expect("step");
            let mut x = [0.0; 2];
            stepper.read_state(&mut x).expect("read");
            x
        })
        .collect()
}

/// A small input that excites the pendulum without letting it fall in 0.5 s.
fn input(k: usize) -> f64 {
    1e-3 * (k as f64 * H * 20.0).sin()
}

#[test]
fn every_implementation_names_the_same_two_states() {
    for (name, stepper) in implementations() {
        assert_eq!(stepper.states(), 2, "{name}");
        assert_eq!(stepper.state_names(), ["theta_dot", "theta"], "{name}");
        assert!(!stepper.describe().is_empty(), "{name}");
        assert!(stepper.has_input(), "{name}");
        assert!(stepper.takes_state(), "{name}");
    }
}

#[test]
fn every_implementation_starts_where_it_is_told() {
    for (name, mut stepper) in implementations() {
        let mut x = [0.0; 2];
        stepper.read_state(&mut x).unwrap();
        assert_eq!(x, X0, "{name}");
    }
}

#[test]
fn every_implementation_gives_the_models_derivatives() {
    let native = Scenario::load("pendulum").expect("built-in");
    let model = plant_sim::spec::native(&native.plant).expect("native");
    let mut expected = [0.0; 2];
    model.derivatives(0.0, &X0, &[0.01], &mut expected);
    for (name, mut stepper) in implementations() {
        let mut xdot = [0.0; 2];
        stepper.read_derivatives(0.0, 0.01, &mut xdot).unwrap();
        for i in 0..2 {
            assert!(
                (xdot[i] - expected[i]).abs() <= 1e-12 * expected[i].abs().max(1.0),
                "{name}: ẋ = {xdot:?}, the model (eq. 22) gives {expected:?}"
            );
        }
    }
}

#[test]
fn every_implementation_follows_the_native_trajectory() {
    let mut all = implementations();
    let reference = trajectory(all[0].1.as_mut(), 500, input);
    for (name, stepper) in all.iter_mut().skip(1) {
        let got = trajectory(stepper.as_mut(), 500, input);
        let worst = got
            .iter()
            .zip(&reference)
            .flat_map(|(a, b)| (0..2).map(move |i| (a[i] - b[i]).abs()))
            .fold(0.0, f64::max);
        // The FMU integrates eq. (22) with the same RK4 (Co-Simulation) or plant-sim's RK4 over
        // its derivatives (Model Exchange): equal to rounding.
        assert!(worst <= 1e-12, "{name}: differs from native by {worst:e}");
    }
}

#[test]
fn every_implementation_repeats_itself_after_a_restart() {
    for (name, mut stepper) in implementations() {
        let first = trajectory(stepper.as_mut(), 200, input);
        stepper.restart(0.0, &X0).unwrap();
        let again = trajectory(stepper.as_mut(), 200, input);
        assert_eq!(first, again, "{name}: not the same bits after restart");
    }
}

#[test]
fn every_implementation_takes_a_handed_over_state_exactly() {
    let handed = [0.123_456_789, -0.021];
    for (name, mut stepper) in implementations() {
        trajectory(stepper.as_mut(), 50, input);
        stepper.restart(50.0 * H, &handed).unwrap();
        let mut x = [0.0; 2];
        stepper.read_state(&mut x).unwrap();
        assert_eq!(x, handed, "{name}");
    }
}

#[test]
fn a_non_finite_input_is_an_error_or_a_non_finite_state_in_every_implementation() {
    for (name, mut stepper) in implementations() {
        let stepped = stepper.step(0.0, H, f64::NAN);
        let mut x = [0.0; 2];
        let read = stepper.read_state(&mut x);
        let refused = stepped.is_err() || read.is_err();
        assert!(
            refused || x.iter().any(|v| !v.is_finite()),
            "{name}: a NaN input gave a finite state {x:?}"
        );
    }
}

#[test]
fn a_failing_fmu_step_names_its_call_and_time_in_both_fmi_versions() {
    let faulty2 = hil_tests::faulty_fmu();
    let faulty3 = faulty2.with_file_name("pendulum-faulty-fmi3.fmu");
    for (path, co_sim_call) in [(&faulty2, "fmi2DoStep"), (&faulty3, "fmi3DoStep")] {
        {
            let interface = "co-simulation";
            let mut scenario = fmu_scenario(path.to_str().unwrap(), interface);
            if let hil_common::scenario::PlantSpec::Fmu(f) = &mut scenario.plant {
                f.parameters.insert("fail_at".into(), 0.05);
            }
            let mut stepper = plant_sim::spec::stepper(&scenario, &X0).unwrap();
            let failed = (0..100)
                .find_map(|k| stepper.step(k as f64 * H, H, 0.0).err().map(|e| (k, e)))
                .unwrap_or_else(|| panic!("{interface} {path:?}: no step failed"));
            let (k, StepperError::Fmu { call, t, detail }) = failed;
            let name = format!("{} {interface}", path.display());
            assert_eq!(call, co_sim_call, "{name}");
            assert!((t - 0.05).abs() <= H, "{name}: failed at t = {t}, step {k}");
            assert!(detail.contains("fail_at"), "{name}: {detail}");
        }
    }
}
