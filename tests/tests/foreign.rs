//! A controller from outside the bench, run by `hil run --controller-cmd`: the Rust client of
//! controller/example-client balances the pendulum over wire ABI v1, its budget comes from the
//! source the user gives (stated, or the analytic margin of its gain), a run without one is
//! refused, a controller that dies is reported with its log, and a slow one fails the gate.

use std::path::Path;

use hil_tests::{bin, run_hil, scratch_dir};
use serde_json::Value;

/// θ̈ = a θ + b u of the pendulum scenario, and the example's poles.
const A: f64 = 149.3003;
const B: f64 = 2214.3;

fn client(extra: &str) -> String {
    format!(
        "{} --a {A} --b {B} --poles -10,-10 {extra}",
        bin("example-client").display()
    )
}

/// K the client places: b k₁ = −(p₁ + p₂), b k₂ = p₁ p₂ + a.
fn gain() -> [f64; 2] {
    [20.0 / B, (100.0 + A) / B]
}

fn read_json(path: &Path) -> Value {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    serde_json::from_str(&text).unwrap()
}

fn run(args: &[&str]) -> (Option<i32>, String) {
    let out = run_hil(args);
    let text =
        String::from_utf8_lossy(&out.stdout).into_owned() + &String::from_utf8_lossy(&out.stderr);
    (out.status.code(), text)
}

/// `hil run SCENARIO --lockstep FLAGS --controller-cmd CMD --out OUT`.
fn run_lockstep(scenario: &str, flags: &[&str], cmd: &str, out: &Path) -> (Option<i32>, String) {
    let mut args = vec!["run", scenario, "--lockstep"];
    args.extend_from_slice(flags);
    args.extend(["--controller-cmd", cmd, "--out", out.to_str().unwrap()]);
    run(&args)
}

#[test]
fn the_rust_client_balances_the_pendulum_in_lockstep_on_a_stated_budget() {
    let dir = scratch_dir("foreign-stated");
    let cmd = client("");
    let (code, text) = run_lockstep("pendulum", &["--allowed-delay", "0.02"], &cmd, &dir);
    assert_eq!(code, Some(0), "{text}");
    let report = read_json(&dir.join("report.json"));
    assert_eq!(report["pass"], true);
    assert_eq!(report["budget"]["source"], "stated");
    assert_eq!(report["budget"]["allowed_delay_s"], 0.02);
    assert_eq!(report["answered"], report["samples"]);
    assert_eq!(report["outcome"]["stabilized"], true);
    // Its own compute, as it timed it, is in the histograms.
    assert!(report["latency_ns"]["compute"]["count"].as_u64() == report["samples"].as_u64());
    let log = std::fs::read_to_string(dir.join("controller.log")).unwrap();
    assert!(log.contains("answered 10001 samples"), "{log}");
    // hil check re-judges the foreign run from its own files.
    let (code, text) = run(&["check", dir.join("report.json").to_str().unwrap()]);
    assert_eq!(code, Some(0), "{text}");
}

/// The pendulum scenario with the client's gain as its `[external] gain`, in `dir`.
fn external_scenario(dir: &Path) -> std::path::PathBuf {
    let scenario = dir.join("pendulum-external.toml");
    let base = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../scenarios/pendulum.toml"
    ))
    .unwrap();
    let [k1, k2] = gain();
    std::fs::write(
        &scenario,
        format!("{base}\n[external]\ngain = [{k1:?}, {k2:?}]\n"),
    )
    .unwrap();
    scenario
}

#[test]
fn an_external_gain_gives_the_analytic_margin_of_that_gain() {
    let dir = scratch_dir("foreign-gain");
    let scenario = external_scenario(&dir);
    let out = dir.join("run");
    let cmd = client("");
    let (code, text) = run_lockstep(scenario.to_str().unwrap(), &[], &cmd, &out);
    assert_eq!(code, Some(0), "{text}");
    let report = read_json(&out.join("report.json"));
    assert_eq!(report["budget"]["source"], "external-gain");
    let margin = report["budget"]["analytic_delay_margin_s"]
        .as_f64()
        .unwrap();
    let expected = hil_tests::closed_form_margin(A, B, gain());
    assert!(
        (margin - expected).abs() < 1e-9 * expected,
        "{margin} vs {expected}"
    );
    assert!((margin - 0.056774).abs() < 1e-6, "{margin}");
    assert_eq!(report["budget"]["allowed_delay_s"].as_f64(), Some(margin));
}

#[test]
fn the_rust_client_balances_the_pendulum_in_real_time() {
    let dir = scratch_dir("foreign-real-time");
    let scenario = external_scenario(&dir);
    let out = dir.join("run");
    let cmd = client("");
    let result = hil_tests::run_real_time(&[
        "run",
        scenario.to_str().unwrap(),
        "--duration",
        "5",
        "--controller-cmd",
        &cmd,
        "--out",
        out.to_str().unwrap(),
    ]);
    let text = String::from_utf8_lossy(&result.stdout).into_owned()
        + &String::from_utf8_lossy(&result.stderr);
    assert_eq!(result.status.code(), Some(0), "{text}");
    let report = read_json(&out.join("report.json"));
    assert_eq!(report["mode"], "real-time");
    assert_eq!(report["outcome"]["stabilized"], true);
    assert_eq!(report["budget"]["source"], "external-gain");
    // The client's own compute is a small share of what the loop consumed.
    let compute = report["latency_ns"]["compute"]["p50"].as_u64().unwrap();
    let total = report["latency_ns"]["total"]["p50"].as_u64().unwrap();
    assert!(compute < total, "compute {compute} ns, total {total} ns");
    // With event wake-ups (run_real_time's default) it sleeps between samples, not spins.
    assert_eq!(report["wake"], "event");
    let (cpu, wall) = hil_tests::cpu_and_wall(&out.join("controller.log"));
    assert!(cpu < 0.5 * wall, "the client spun: CPU {cpu} s of {wall} s");
}

#[test]
fn a_foreign_controller_without_a_budget_is_refused_naming_the_sources() {
    let dir = scratch_dir("foreign-nobudget");
    let cmd = client("");
    let (code, text) = run_lockstep("pendulum", &[], &cmd, &dir);
    assert_eq!(code, Some(2), "{text}");
    assert!(
        text.contains("--allowed-delay") && text.contains("[external] gain"),
        "{text}"
    );
    assert!(!dir.join("report.json").exists());
}

#[test]
fn a_controller_that_dies_at_once_ends_the_run_with_exit_4_and_its_last_words() {
    let dir = scratch_dir("foreign-dies");
    let dies = "echo cannot load my model >&2; exit 7";
    let (code, text) = run_lockstep("pendulum", &["--allowed-delay", "0.02"], dies, &dir);
    assert_eq!(code, Some(4), "{text}");
    let report = read_json(&dir.join("report.json"));
    assert_eq!(report["pass"], false);
    assert_eq!(report["plant_exit"], "controller-never-started");
    assert_eq!(report["controller_exit_code"], 7);
    let failure = report["failure"].as_str().unwrap_or_default();
    assert!(failure.contains("cannot load my model"), "{failure}");
}

#[test]
fn a_controller_that_got_too_slow_fails_the_budget_gate() {
    // 3 ms of compute a step against a stated 2 ms: what a CI job should catch.
    let dir = scratch_dir("foreign-slow");
    let cmd = client("--slow-us 3000");
    let flags = ["--duration", "1.2", "--allowed-delay", "0.002"];
    let (code, text) = run_lockstep("pendulum", &flags, &cmd, &dir);
    assert_eq!(code, Some(1), "{text}");
    let report = read_json(&dir.join("report.json"));
    hil_tests::assert_too_slow_for_its_budget(&report, 3);
}

#[test]
fn a_foreign_controller_runs_with_injected_delay_through_a_live_swap() {
    // Lock-step is deterministic: swapping the native pendulum for the FMU of the same model
    // at 2 s leaves the trajectory as it was, with 10 ms injected on every command.
    hil_tests::built_fmu();
    let dir = scratch_dir("foreign-swap");
    let cmd = client("");
    let flags = [
        "--inject-delay",
        "0.01",
        "--duration",
        "4",
        "--allowed-delay",
        "0.05",
    ];
    let (plain, swapped) = (dir.join("plain"), dir.join("swapped"));
    let (code, text) = run_lockstep("pendulum", &flags, &cmd, &plain);
    assert_eq!(code, Some(0), "{text}");
    let swap = [&flags[..], &["--swap-at", "2", "--swap-to", "pendulum-fmu"]].concat();
    let (code, text) = run_lockstep("pendulum", &swap, &cmd, &swapped);
    assert_eq!(code, Some(0), "{text}");
    let report = read_json(&swapped.join("report.json"));
    assert_eq!(report["inject_delay_s"], 0.01);
    assert_eq!(report["swap"]["to"], "pendulum-fmu");
    assert_eq!(report["swap"]["misses_in_swap_period"], 0);
    assert_eq!(report["answered"], report["samples"]);
    let rows = |d: &Path| hil_tests::hil_rows(&d.join("trajectory.csv"));
    let (a, b) = (rows(&plain), rows(&swapped));
    assert_eq!(a.len(), b.len());
    for (a, b) in a.iter().zip(&b) {
        assert!(
            (a[1] - b[1]).abs() <= 1e-9 && (a[2] - b[2]).abs() <= 1e-9,
            "{a:?} vs {b:?}"
        );
    }
}
