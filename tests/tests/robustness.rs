//! `hil sweep` (issue 15): a list sweep over the pendulum's (a, b) reproduces the issue's table,
//! the analytic margins equal python-control's, a delay sweep flips at the thesis's bracket, the
//! CSV streams every point and does not depend on the worker count, and bad input exits 2.

use std::path::Path;

use hil_tests::{ok_json, run_hil, scratch_dir};
use serde_json::Value;

fn sweep(args: &[&str], out: &Path) -> Value {
    let mut all = vec!["sweep", "pendulum"];
    all.extend_from_slice(args);
    all.extend(["--json", "--out", out.to_str().unwrap()]);
    ok_json(&run_hil(&all))
}

/// The sweep.csv lines after the header, sorted (points finish in any order).
fn sorted_rows(out: &Path) -> (String, Vec<String>) {
    let text = std::fs::read_to_string(out.join("sweep.csv")).unwrap();
    let mut lines = text.lines().map(str::to_owned);
    let header = lines.next().unwrap();
    let mut rows: Vec<String> = lines.collect();
    rows.sort();
    (header, rows)
}

#[test]
fn a_list_sweep_of_the_pendulum_plant_reproduces_the_issue_table() {
    let dir = scratch_dir("robustness-table");
    let out = dir.join("ab");
    let r = sweep(
        &[
            "--vary",
            "plant.a=149.3003,120,200",
            "--vary",
            "plant.b=2214.3,1800,1000",
        ],
        &out,
    );
    let points = r["points"].as_array().unwrap();
    assert_eq!(points.len(), 9);
    // (a, b, python-control's analytic margin of the true plant's design, the adaptive loop's
    // simulated maximum delay as the issue measured it).
    let table = [
        (149.3003, 2214.3, 0.022968, 0.022474),
        (120.0, 1800.0, 0.028431, 0.022672),
        (200.0, 1000.0, 0.017236, 0.007377),
    ];
    let tolerance = 1e-5; // the scenario's margin.tolerance_s
    for (a, b, analytic, simulated) in table {
        let p = points
            .iter()
            .find(|p| p["values"][0] == a && p["values"][1] == b)
            .unwrap_or_else(|| panic!("no point ({a}, {b}) in {r}"));
        let got = p["analytic_delay_margin_s"].as_f64().unwrap();
        assert!((got - analytic).abs() <= 1e-6, "({a}, {b}): analytic {got}");
        let got = p["simulated_max_delay_s"].as_f64().unwrap();
        assert!(
            (got - simulated).abs() <= tolerance + 5e-7,
            "({a}, {b}): simulated {got}"
        );
    }
    // Every point reached sweep.csv, keyed as the JSON.
    let (header, rows) = sorted_rows(&out);
    assert_eq!(
        header,
        "index,plant.a,plant.b,analytic_delay_margin_s,simulated_max_delay_s"
    );
    assert_eq!(rows.len(), 9);
    let first: Vec<f64> = rows
        .iter()
        .find(|l| l.starts_with("0,"))
        .unwrap()
        .split(',')
        .map(|v| v.parse().unwrap())
        .collect();
    assert_eq!(first[1], 149.3003);
    assert_eq!(
        first[4],
        points[0]["simulated_max_delay_s"].as_f64().unwrap()
    );
}

#[test]
fn a_delay_sweep_flips_at_the_thesis_bracket_whatever_the_worker_count() {
    let dir = scratch_dir("robustness-delay");
    let args = |jobs: &'static str| {
        [
            "--vary",
            "delay=0.018,0.022,0.023,0.026",
            "--measure",
            "growth",
            "--jobs",
            jobs,
        ]
    };
    let one = sweep(&args("1"), &dir.join("one"));
    let two = sweep(&args("2"), &dir.join("two"));
    let stable: Vec<bool> = one["points"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| p["stable"].as_bool().unwrap())
        .collect();
    // The thesis: stable at 0.022 s, unstable at 0.023 s.
    assert_eq!(stable, [true, true, false, false]);
    assert_eq!(sorted_rows(&dir.join("one")), sorted_rows(&dir.join("two")));
    assert_eq!(one["points"], two["points"], "sweep.json is in index order");
}

#[test]
fn bad_sweeps_exit_2_naming_what_is_wrong() {
    let dir = scratch_dir("robustness-bad");
    let cases: [(&[&str], &str); 5] = [
        (&["--vary", "plant.a"], "KEY=SPEC"),
        (&["--vary", "plant.a=0:1:0"], "1 to"),
        (&["--vary", "plant.a=1:nan:3"], "finite"),
        (&["--vary", "run.period_s=-1"], "run.period_s"),
        (
            &[
                "--vary",
                "delay=0.01",
                "--measure",
                "growth",
                "--at-delay=-1",
            ],
            "--at-delay",
        ),
    ];
    for (i, (flags, says)) in cases.iter().enumerate() {
        let mut args = vec!["sweep", "pendulum"];
        args.extend_from_slice(flags);
        let out = dir.join(format!("bad-{i}"));
        args.extend(["--out", out.to_str().unwrap()]);
        let result = run_hil(&args);
        let stderr = String::from_utf8_lossy(&result.stderr);
        assert_eq!(result.status.code(), Some(2), "{flags:?}: {stderr}");
        assert!(stderr.contains(says), "{flags:?}: {stderr}");
    }
}

#[test]
fn ctrl_c_ends_a_long_sweep_at_once_keeping_the_finished_points() {
    let dir = scratch_dir("robustness-ctrl-c");
    let out = dir.join("long");
    let child = std::process::Command::new(hil_tests::hil_bin())
        .args([
            "sweep",
            "pendulum",
            "--vary",
            "plant.a=100:200:400",
            "--out",
        ])
        .arg(&out)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(std::time::Duration::from_millis(1500));
    let signalled = std::time::Instant::now();
    // SAFETY: kill(2) on the child's pid.
    unsafe { libc::kill(child.id() as i32, libc::SIGINT) };
    let output = child.wait_with_output().unwrap();
    assert!(signalled.elapsed() < std::time::Duration::from_secs(10));
    assert_eq!(
        output.status.code(),
        Some(130),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    let (header, rows) = sorted_rows(&out);
    assert!(header.starts_with("index,plant.a,"));
    assert!(rows.len() < 400, "{} points after Ctrl-C", rows.len());
}
