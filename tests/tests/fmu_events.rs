//! Model Exchange events (issue 12): the exported FMU's end stops as state events, the test
//! FMU's kick as a time event, each against a native reference written apart from the FMU's
//! and plant-sim's event code; and FMPy's fixed-step ME solver against plant-sim's.

use std::path::{Path, PathBuf};
use std::process::Command;

use hil_tests::end_stop::{self, Stops};
use hil_tests::{built_fmu, ok_json, scratch_dir, venv_python};
use plant_sim::Pendulum;

const PERIOD: f64 = 0.001;
const THETA_MAX: f64 = 0.5;
const RESTITUTION: f64 = 0.5;
/// The scenario's event tolerance, s.
const TOLERANCE: f64 = 1e-10;
/// u = 0 until this time, then `PULL`: enough to pull the pendulum off the upper stop.
const STEP_AT: f64 = 0.6;
const PULL: f64 = -0.05;

/// An open-loop scenario of `fmu` (CS or ME) against the stops, u stepping to `PULL`.
fn stop_scenario(dir: &Path, fmu: &Path, interface: &str, extra: &str) -> PathBuf {
    let path = dir.join(format!("stops-{interface}.toml"));
    let text = format!(
        r#"name = "pendulum-end-stops"
[plant]
model = "fmu"
path = "{}"
states = ["theta_dot", "theta"]
derivatives = ["theta_ddot", "theta_dot"]
input = "u"
initial_state = ["theta_dot_start", "theta_start"]
interface = "{interface}"
event_tolerance_s = {TOLERANCE:e}
twin = "pendulum"
[plant.parameters]
theta_max = {THETA_MAX}
restitution = {RESTITUTION}
step = 0.0001
{extra}
[run]
period_s = {PERIOD}
duration_s = 1.5
initial_state = [0.0, 0.1]
substeps = 10
[open_loop]
signal = "step"
at_s = {STEP_AT}
amplitude = {PULL}
"#,
        fmu.display()
    );
    std::fs::write(&path, text).unwrap();
    path
}

fn open_loop(scenario: &Path, out: &Path) -> serde_json::Value {
    ok_json(&hil_tests::run_json(scenario, "--open-loop", out))
}

fn reference() -> end_stop::Reference {
    let stops = Stops {
        theta_max: THETA_MAX,
        restitution: RESTITUTION,
        fine_steps: 100,
    };
    let u = |t: f64| if t >= STEP_AT { PULL } else { 0.0 };
    end_stop::simulate(&Pendulum::thesis(), stops, [0.0, 0.1], PERIOD, 1.5, u)
}

/// (θ̇, θ) of each row of an open-loop report's trajectory.csv.
fn states(out: &Path) -> Vec<[f64; 2]> {
    hil_tests::csv_rows(&out.join("trajectory.csv"))
        .iter()
        .map(|r| [r[1], r[2]])
        .collect()
}

fn assert_follows(rows: &[[f64; 2]], reference: &[[f64; 2]], bound: f64, what: &str) {
    assert_eq!(rows.len(), reference.len(), "{what}");
    let (k, worst) = rows
        .iter()
        .zip(reference)
        .map(|(a, b)| (a[0] - b[0]).abs().max((a[1] - b[1]).abs()))
        .enumerate()
        .fold((0, 0.0), |w, (k, d)| if d > w.1 { (k, d) } else { w });
    assert!(
        worst <= bound,
        "{what}: worst state difference {worst:e} at sample {k}: {:?} against {:?}",
        rows[k],
        reference[k]
    );
}

#[test]
fn end_stop_state_events_are_located_within_the_tolerance_of_a_native_reference() {
    let reference = reference();
    // The reference sees bounces at the upper stop ending in a hold, the input's release at
    // 0.6 s, then bounces at the lower stop ending in a hold.
    assert!(reference.impacts.len() >= 20, "{:?}", reference.impacts);
    assert_eq!(reference.releases, vec![STEP_AT]);
    let dir = scratch_dir("end-stops");
    for version in ["fmi2", "fmi3"] {
        let fmu = built_fmu().with_file_name(format!("pendulum-{version}.fmu"));
        let out = dir.join(format!("me-{version}"));
        let report = open_loop(&stop_scenario(&dir, &fmu, "model-exchange", ""), &out);
        let events = &report["events"];
        let times: Vec<f64> = events["state_event_times_s"]
            .as_array()
            .unwrap()
            .iter()
            .map(|t| t.as_f64().unwrap())
            .collect();
        assert_eq!(
            times.len(),
            reference.impacts.len(),
            "{version}: {times:?} against {:?}",
            reference.impacts
        );
        assert_located(&times, &reference.impacts, version);
        assert_eq!(events["state_events"], times.len());
        assert_eq!(events["input_events"], 1, "{version}: the release");
        assert_eq!(events["time_events"], 0);
        let rows = states(&out);
        let latest = times
            .iter()
            .zip(&reference.impacts)
            .map(|(t, r)| t - r)
            .fold(0.0, f64::max);
        assert_follows(&rows, &reference.samples, state_bound(latest), version);
        // Held at the lower stop at the end.
        let last = rows.last().unwrap();
        assert_eq!(last[0], 0.0, "{version}: {last:?}");
        assert!((last[1] + THETA_MAX).abs() < 1e-12, "{version}: {last:?}");
    }
}

/// Each event is handled at most TOLERANCE after its crossing, so the first of each chain of
/// bounces is at most that late. Handled δ late, a rebound starts δ late and e·a·δ faster,
/// which lengthens this flight by 2eδ and, decaying by e a bounce, the later ones: each event
/// adds at most TOLERANCE (1 + 2e/(1 − e)) = TOLERANCE (1 + e)/(1 − e) to the lateness.
fn assert_located(times: &[f64], impacts: &[f64], what: &str) {
    let late: Vec<f64> = times.iter().zip(impacts).map(|(t, r)| t - r).collect();
    let step = TOLERANCE * (1.0 + RESTITUTION) / (1.0 - RESTITUTION) + 1e-12;
    for k in 0..late.len() {
        let chain_starts = k == 0 || (impacts[k - 1] < STEP_AT && impacts[k] > STEP_AT);
        let (added, bound) = match chain_starts {
            true => (late[k], TOLERANCE + 1e-12),
            false => (late[k] - late[k - 1], step),
        };
        assert!(
            (-1e-12..=bound).contains(&added),
            "{what}: event {k} at {} s, the reference's at {} s, lateness {:?}",
            times[k],
            impacts[k],
            late
        );
    }
}

/// How far a sample's state may be off when the bounces run `late` behind the reference: θ̇
/// changes at up to |θ̈| ≤ a + b |u| between bounces, θ by |θ̇| times the lateness, plus the
/// integrators' own error.
fn state_bound(late: f64) -> f64 {
    let p = Pendulum::thesis();
    (p.a + p.b * PULL.abs()) * late + 1e-9
}

#[test]
fn the_co_simulation_fmu_locates_its_own_end_stop_events() {
    let reference = reference();
    let dir = scratch_dir("end-stops-cs");
    for version in ["fmi2", "fmi3"] {
        let fmu = built_fmu().with_file_name(format!("pendulum-{version}.fmu"));
        let out = dir.join(format!("cs-{version}"));
        let report = open_loop(&stop_scenario(&dir, &fmu, "co-simulation", ""), &out);
        assert!(report["events"].is_null(), "the FMU's own solver: {report}");
        // The longest chain's events, each at most the step of `assert_located` later.
        let chain = reference.impacts.iter().filter(|t| **t < STEP_AT).count() as f64;
        let step = TOLERANCE * (1.0 + RESTITUTION) / (1.0 - RESTITUTION);
        let latest = TOLERANCE + (chain - 1.0) * step;
        assert_follows(
            &states(&out),
            &reference.samples,
            state_bound(latest),
            version,
        );
    }
}

#[test]
fn a_time_event_splits_the_step_at_its_time() {
    // The test FMU's kick: θ̇ += 2 rad/s at 0.0123456 s, between two samples.
    let fmu = hil_tests::faulty_fmu();
    let dir = scratch_dir("time-event");
    let kick_at = 0.012_345_6;
    for version in ["fmi2", "fmi3"] {
        let fmu = fmu.with_file_name(format!("pendulum-faulty-{version}.fmu"));
        let extra = format!("kick_at = {kick_at}\nkick = 2.0");
        let scenario = stop_scenario(&dir, &fmu, "model-exchange", &extra);
        let text = std::fs::read_to_string(&scenario)
            .unwrap()
            .replace("theta_max = 0.5", "theta_max = 0.0")
            .replace("duration_s = 1.5", "duration_s = 0.05")
            .replace("amplitude = -0.05", "amplitude = 0.0");
        std::fs::write(&scenario, text).unwrap();
        let out = dir.join(format!("kick-{version}"));
        let report = open_loop(&scenario, &out);
        assert_eq!(report["events"]["time_events"], 1, "{report}");
        assert_eq!(report["events"]["time_event_times_s"][0], kick_at);
        assert_eq!(report["events"]["state_events"], 0);
        // Native: RK4 to the kick, the jump, RK4 on; 10 sub-steps per period as the run.
        let rows = states(&out);
        let native = kicked_native(kick_at, 2.0, rows.len());
        assert_follows(&rows, &native, 1e-12, version);
    }
}

/// The free pendulum from [0, 0.1], θ̇ jumping by `kick` at `at`, at each sample.
fn kicked_native(at: f64, kick: f64, samples: usize) -> Vec<[f64; 2]> {
    let p = Pendulum::thesis();
    let mut rk = plant_sim::Rk4::new(1);
    let mut x = [0.0, 0.1];
    let h = PERIOD / 10.0;
    let mut out = vec![x];
    for k in 0..samples - 1 {
        for s in 0..10 {
            let t0 = k as f64 * PERIOD + h * f64::from(s);
            if t0 < at && at < t0 + h {
                rk.advance(&p, t0, &mut x, &[0.0], at - t0);
                x[0] += kick;
                rk.advance(&p, at, &mut x, &[0.0], t0 + h - at);
            } else {
                rk.advance(&p, t0, &mut x, &[0.0], h);
            }
        }
        out.push(x);
    }
    out
}

#[test]
fn fmpy_fixed_step_model_exchange_matches_plant_sims_euler_within_1e_9() {
    let dir = scratch_dir("fmpy-euler");
    let stop = 0.5;
    for version in ["fmi2", "fmi3"] {
        let fmu = built_fmu().with_file_name(format!("pendulum-{version}.fmu"));
        let scenario = stop_scenario(&dir, &fmu, "model-exchange", "");
        let text = std::fs::read_to_string(&scenario)
            .unwrap()
            .replace("theta_max = 0.5", "theta_max = 0.0")
            .replace("interface = ", "solver = \"euler\"\ninterface = ")
            .replace("substeps = 10", "substeps = 1")
            .replace("duration_s = 1.5", &format!("duration_s = {stop}"))
            .replace("amplitude = -0.05", "amplitude = 0.0");
        std::fs::write(&scenario, text).unwrap();
        let out = dir.join(format!("euler-{version}"));
        let report = open_loop(&scenario, &out);
        assert!(
            report["files"].to_string().contains("trajectory.csv"),
            "{report}"
        );
        let rows = states(&out);
        let csv = dir.join(format!("fmpy-{version}.csv"));
        let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("peers/run_fmu.py");
        let peer = Command::new(venv_python())
            .arg(script)
            .arg("fmpy-euler")
            .arg(&fmu)
            .arg(&csv)
            .args([&PERIOD.to_string(), &stop.to_string(), "0.1", "0"])
            .output()
            .unwrap();
        hil_tests::assert_exit(&peer, 0);
        // FMPy's rows: t, θ, θ̇.
        let fmpy: Vec<[f64; 2]> = hil_tests::csv_rows(&csv)
            .iter()
            .map(|r| [r[2], r[1]])
            .collect();
        assert!(fmpy.len() >= rows.len() - 1, "{} rows", fmpy.len());
        let n = rows.len().min(fmpy.len());
        assert_follows(&rows[..n], &fmpy[..n], 1e-9, version);
        // Euler, not RK4: the two integrators part by far more than that.
        let rk4 = kicked_native(f64::INFINITY, 0.0, n);
        let apart = (rows[n - 1][1] - rk4[n - 1][1]).abs();
        assert!(apart > 1e-4, "{version}: Euler within {apart:e} of RK4");
    }
}

#[test]
fn a_time_event_on_a_sample_time_lands_after_the_event_in_model_exchange_as_in_co_simulation() {
    // Sample times whose sums of sub-steps round above or below the decimal event time; and a
    // period (0.0007 s) whose multiples do not round exactly either.
    let fmu = hil_tests::faulty_fmu();
    let dir = scratch_dir("time-event-on-sample");
    for (period, samples) in [
        (0.001, [3, 7, 11, 17, 23, 29, 41]),
        (0.0007, [3, 6, 9, 13, 27, 33, 49]),
    ] {
        for version in ["fmi2", "fmi3"] {
            let fmu = fmu.with_file_name(format!("pendulum-faulty-{version}.fmu"));
            for m in samples {
                let kick_at: f64 = format!("{:.6}", m as f64 * period).parse().unwrap();
                let run = |interface: &str| {
                    let extra = format!("kick_at = {kick_at}\nkick = 2.0");
                    let scenario = stop_scenario(&dir, &fmu, interface, &extra);
                    let text = std::fs::read_to_string(&scenario)
                        .unwrap()
                        .replace("theta_max = 0.5", "theta_max = 0.0")
                        .replace("step = 0.0001", &format!("step = {}", period / 10.0))
                        .replace(
                            &format!("period_s = {PERIOD}"),
                            &format!("period_s = {period}"),
                        )
                        .replace("duration_s = 1.5", "duration_s = 0.06")
                        .replace("amplitude = -0.05", "amplitude = 0.0");
                    std::fs::write(&scenario, text).unwrap();
                    let out = dir.join(format!("{version}-{interface}-{period}-{m}"));
                    open_loop(&scenario, &out);
                    states(&out)
                };
                let (me, cs) = (run("model-exchange"), run("co-simulation"));
                let what =
                    format!("{version}, period {period} s, kick at {kick_at} s (sample {m})");
                let jump = me[m][0] - me[m - 1][0];
                assert!(
                    jump > 1.9,
                    "{what}: model exchange's sample {m} is before the kick (θ̇ rose {jump})"
                );
                assert_follows(&me, &cs, 1e-9, &what);
            }
        }
    }
}
