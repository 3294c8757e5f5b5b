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
        "index,plant.a,plant.b,analytic_delay_margin_s,simulated_max_delay_s,\
         simulated_first_unstable_s,two_stage_max_delay_s,failure"
    );
    assert_eq!(rows.len(), 9);
    let first: Vec<f64> = rows
        .iter()
        .find(|l| l.starts_with("0,"))
        .unwrap()
        .split(',')
        .take(6)
        .map(|v| v.parse().unwrap())
        .collect();
    assert!(first[5] - first[4] <= tolerance && first[5] > first[4]);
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
    hil_tests::assert_exit(&output, 130);
    let (header, rows) = sorted_rows(&out);
    assert!(header.starts_with("index,plant.a,"));
    assert!(rows.len() < 400, "{} points after Ctrl-C", rows.len());
    // The folder names its sweep: resuming it as another one is refused.
    let other = run_hil(&[
        "sweep",
        "pendulum",
        "--vary",
        "plant.a=100:200:3",
        "--resume",
        out.to_str().unwrap(),
    ]);
    assert_eq!(other.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&other.stderr).contains("another"));
}

/// `hil sweep --out DIR ARGS...` without the scenario (the args give it), its JSON.
fn sweep_any(args: &[&str], out: &Path) -> Value {
    let mut all = vec!["sweep"];
    all.extend_from_slice(args);
    all.extend(["--json", "--out", out.to_str().unwrap()]);
    ok_json(&run_hil(&all))
}

#[test]
fn an_outcome_sweep_over_the_delay_flips_at_the_thesis_bracket() {
    let dir = scratch_dir("robustness-outcome");
    // Near the margin the loop decays at 0.02 /s: a 10 s run cannot settle, 200 s can. A
    // one-value key sets it for every point.
    let r = sweep(
        &[
            "--vary",
            "delay=0.018,0.022,0.023,0.026",
            "--vary",
            "run.duration_s=200",
            "--measure",
            "outcome",
        ],
        &dir.join("outcome"),
    );
    let points = r["points"].as_array().unwrap();
    let settled: Vec<bool> = points.iter().map(|p| p["stabilized"] == true).collect();
    assert_eq!(settled, [true, true, false, false], "{r}");
    for p in points {
        assert_eq!(p["outcome_kind"], "regulation");
        let ratio = p["outcome_ratio"].as_f64().unwrap();
        assert_eq!(ratio < 1.0, p["stabilized"] == true, "{p}");
        assert_eq!(p["diverged"], false);
    }
    // The two-stage rig: the whole experiment (swing-up, hand-over, hold) at no delay.
    let rig = sweep_any(
        &["rig", "--vary", "delay=0,0.3", "--measure", "outcome"],
        &dir.join("rig"),
    );
    let kinds: Vec<&Value> = rig["points"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| &p["outcome_kind"])
        .collect();
    assert!(kinds.iter().all(|k| *k == "two-stage"), "{rig}");
    assert_eq!(rig["points"][0]["stabilized"], true, "{rig}");
    assert_eq!(rig["points"][1]["stabilized"], false, "{rig}");
}

/// The sorted rows of a sweep folder, header first.
fn table_of(out: &Path) -> Vec<String> {
    let (header, rows) = sorted_rows(out);
    std::iter::once(header).chain(rows).collect()
}

#[test]
fn shards_merge_into_the_whole_map_and_monte_carlo_draws_are_reproducible() {
    let dir = scratch_dir("robustness-shards");
    let args = [
        "pendulum",
        "--vary",
        "plant.a=100:220",
        "--vary",
        "plant.b=1000:3000:log",
        "--samples",
        "9",
        "--seed",
        "42",
        "--measure",
        "growth",
        "--at-delay",
        "0.015",
    ];
    let whole = sweep_any(&args, &dir.join("whole"));
    let again = sweep_any(&args, &dir.join("again"));
    assert_eq!(
        whole["points"], again["points"],
        "the draws depend on the seed only"
    );
    for p in whole["points"].as_array().unwrap() {
        let (a, b) = (
            p["values"][0].as_f64().unwrap(),
            p["values"][1].as_f64().unwrap(),
        );
        assert!(
            (100.0..220.0).contains(&a) && (1000.0..3000.0).contains(&b),
            "{p}"
        );
    }
    let mut parts = Vec::new();
    for k in ["1/2", "2/2"] {
        let out = dir.join(format!("shard-{}", &k[..1]));
        let mut shard = args.to_vec();
        shard.extend(["--shard", k]);
        let part = sweep_any(&shard, &out);
        assert_eq!(part["total_points"], 9);
        assert_eq!(
            part["points"].as_array().unwrap().len(),
            if k == "1/2" { 5 } else { 4 }
        );
        parts.push(out);
    }
    let merged_dir = dir.join("merged");
    let merge = |inputs: &[&Path], out: &Path| {
        let mut all: Vec<&str> = vec!["sweep-merge"];
        all.extend(inputs.iter().map(|p| p.to_str().unwrap()));
        all.extend(["--json", "--out", out.to_str().unwrap()]);
        run_hil(&all)
    };
    let merged = ok_json(&merge(&[&parts[0], &parts[1]], &merged_dir));
    assert_eq!(merged["points"], whole["points"]);
    assert_eq!(table_of(&merged_dir), table_of(&dir.join("whole")));
    // One shard alone is not the map; another sweep's folder is not a shard of it.
    let alone = merge(&[&parts[0]], &dir.join("alone"));
    assert_eq!(alone.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&alone.stderr).contains("incomplete: 4 of 9 points"));
    let other_dir = dir.join("other");
    sweep(
        &["--vary", "plant.a=100,200", "--measure", "growth"],
        &other_dir,
    );
    let mixed = merge(&[&parts[0], &other_dir], &dir.join("mixed"));
    assert_eq!(mixed.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&mixed.stderr).contains("another sweep"));
}

#[test]
fn resume_finishes_an_interrupted_sweep_as_if_it_had_never_stopped() {
    let dir = scratch_dir("robustness-resume");
    let args = [
        "--vary",
        "plant.a=120:200:6",
        "--vary",
        "delay=0.01:0.03:5",
        "--measure",
        "growth",
    ];
    let whole_dir = dir.join("whole");
    let whole = sweep(&args, &whole_dir);
    // An interrupted run: 11 points on disk, the 12th torn mid-line as a kill leaves it.
    let cut = dir.join("cut");
    sweep(&args, &cut);
    let text = std::fs::read_to_string(cut.join("sweep.csv")).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    let torn = &lines[12][..lines[12].len() / 2];
    std::fs::write(
        cut.join("sweep.csv"),
        format!("{}\n{torn}", lines[..12].join("\n")),
    )
    .unwrap();
    let resumed = ok_json(&run_hil(&[
        "sweep",
        "--resume",
        cut.to_str().unwrap(),
        "--json",
    ]));
    assert_eq!(resumed["points"], whole["points"]);
    assert_eq!(table_of(&cut), table_of(&whole_dir));
    // A CSV that is not this sweep's is refused, not mixed in.
    let text = std::fs::read_to_string(cut.join("sweep.csv")).unwrap();
    std::fs::write(cut.join("sweep.csv"), text.replacen(",120,", ",121,", 1)).unwrap();
    let refused = run_hil(&["sweep", "--resume", cut.to_str().unwrap()]);
    assert_eq!(refused.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&refused.stderr).contains("this sweep's are"));
}

#[test]
fn fmu_sweeps_run_each_fmu_and_reproduce_the_native_map() {
    let fmi2 = hil_tests::built_fmu();
    let fmi3 = fmi2.with_file_name("pendulum-fmi3.fmu");
    let dir = scratch_dir("robustness-fmu");
    let paths = format!("plant.path={},{}", fmi2.display(), fmi3.display());
    let fmu = sweep_any(
        &[
            "pendulum-fmu",
            "--vary",
            &paths,
            "--vary",
            "plant.parameters.a=149.3003,200",
        ],
        &dir.join("fmu"),
    );
    let native = sweep(&["--vary", "plant.a=149.3003,200"], &dir.join("native"));
    let native: Vec<f64> = native["points"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| p["simulated_max_delay_s"].as_f64().unwrap())
        .collect();
    // The issue's 0.022474 s, then a = 200 in the FMU moves the edge to the native a = 200's.
    assert!((native[0] - 0.022474).abs() <= 1e-5 + 5e-7, "{native:?}");
    assert!(native[1] < 0.018, "{native:?}");
    for (i, p) in fmu["points"].as_array().unwrap().iter().enumerate() {
        let got = p["simulated_max_delay_s"].as_f64().unwrap_or(f64::NAN);
        assert!(
            (got - native[i % 2]).abs() <= 1e-5,
            "{p} against {native:?}"
        );
        // The analytic margin is the design twin's, whatever the FMU's parameters.
        assert!((p["analytic_delay_margin_s"].as_f64().unwrap() - 0.022968).abs() < 1e-6);
    }
}

#[test]
fn the_html_report_opens_in_headless_chromium_with_its_heatmap() {
    let dir = scratch_dir("robustness-html");
    let out = dir.join("map");
    sweep(
        &[
            "--vary",
            "plant.a=120:200:5",
            "--vary",
            "delay=0.01:0.03:5",
            "--measure",
            "growth",
        ],
        &out,
    );
    let page = std::fs::read_to_string(out.join("sweep.html")).unwrap();
    // Self-contained: the map inline, nothing fetched (the SVG's xmlns is a name, not a fetch).
    assert!(page.contains("<svg") && !page.contains("<script"));
    for fetch in ["src=", "href=", "url(", "@import"] {
        assert!(!page.contains(fetch), "{fetch}");
    }
    assert!(
        page.contains("plant.a=120 delay=0.01"),
        "each point's delta is listed"
    );
    let shot = dir.join("shot.png");
    let chromium = std::process::Command::new("chromium")
        .args([
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--disable-quic",
            "--no-first-run",
            "--disable-background-networking",
            "--disable-component-update",
            "--disable-sync",
            "--window-size=1000,1000",
        ])
        .arg(format!("--user-data-dir={}", dir.join("profile").display()))
        .arg(format!("--screenshot={}", shot.display()))
        .arg(format!("file://{}", out.join("sweep.html").display()))
        .output()
        .expect("chromium is installed by make deps");
    assert!(
        shot.exists(),
        "{}",
        String::from_utf8_lossy(&chromium.stderr)
    );
    let pixels = hil_tests::png_rgb(&shot);
    // The heatmap's two ends of viridis (dark violet: decays, yellow: grows) fill whole cells,
    // and the table's rows are tinted green (holds) and red (fails).
    let near = |c: [u8; 3], p: &[u8; 3]| c.iter().zip(p).all(|(a, b)| a.abs_diff(*b) <= 6);
    let count = |c: [u8; 3]| pixels.iter().filter(|p| near(c, p)).count();
    assert!(
        count([68, 1, 84]) > 20_000,
        "violet cells: {}",
        count([68, 1, 84])
    );
    assert!(
        count([253, 231, 37]) > 20_000,
        "yellow cells: {}",
        count([253, 231, 37])
    );
    assert!(
        count([227, 244, 225]) > 1_000,
        "green rows: {}",
        count([227, 244, 225])
    );
}

#[test]
fn array_keys_sweep_whole_arrays_and_single_entries() {
    let dir = scratch_dir("robustness-arrays");
    let out = dir.join("poles");
    let r = sweep(
        &[
            "--vary",
            "controller.poles=[-2.0, -1.5];[-4, -3];[-1.2, -1]",
        ],
        &out,
    );
    let margins: Vec<f64> = r["points"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| p["analytic_delay_margin_s"].as_f64().unwrap())
        .collect();
    // Table 3-1's poles give the thesis's margin; faster poles a larger one, slower a smaller.
    assert!((margins[0] - 0.022968).abs() < 1e-6, "{margins:?}");
    assert!(
        margins[1] > margins[0] && margins[2] < margins[0],
        "{margins:?}"
    );
    // The arrays, commas and all, survive sweep.csv: resuming the finished sweep changes nothing.
    let resumed = ok_json(&run_hil(&[
        "sweep",
        "--resume",
        out.to_str().unwrap(),
        "--json",
    ]));
    assert_eq!(resumed["points"], r["points"]);
    // One entry of an array: the first pole alone.
    let entry = sweep(
        &[
            "--vary",
            "controller.poles[0]=-4,-2",
            "--measure",
            "growth",
            "--at-delay",
            "0.03",
        ],
        &dir.join("entry"),
    );
    let stable: Vec<&Value> = entry["points"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| &p["stable"])
        .collect();
    assert_eq!(stable, [&Value::Bool(true), &Value::Bool(false)], "{entry}");
    let beyond = run_hil(&[
        "sweep",
        "pendulum",
        "--vary",
        "controller.poles[2]=-1",
        "--out",
        dir.join("beyond").to_str().unwrap(),
    ]);
    assert_eq!(beyond.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&beyond.stderr).contains("beyond the array's 2 entries"));
}
