//! The `hil` command as users and CI scripts call it.

use std::process::Command;

use hil_tests::{hil_bin, scratch_dir};

#[test]
fn simulate_writes_csv_plots_and_summary() {
    let out = scratch_dir("simulate");
    let result = Command::new(hil_bin())
        .args(["simulate", "pendulum", "--delay", "0.01", "--json", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    let summary = hil_tests::ok_json(&result);
    assert_eq!(summary["scenario"], "pendulum");
    assert_eq!(summary["delay_s"], 0.01);
    assert!(summary["final_state"][1].as_f64().unwrap().abs() < 1e-3);
    for file in [
        "trajectory.csv",
        "trajectory.svg",
        "trajectory.png",
        "summary.json",
    ] {
        let meta = std::fs::metadata(out.join(file)).unwrap_or_else(|_| panic!("{file} missing"));
        assert!(meta.len() > 100, "{file} is empty");
    }
    // The PNG decodes at the figure's size (900 × (220 per panel + 40), three panels), with the
    // curves drawn: the state panels' blue and the command's red.
    let pixels = hil_tests::png_rgb(&out.join("trajectory.png"));
    assert_eq!(pixels.len(), 900 * (3 * 220 + 40));
    for colour in [[0, 0, 255], [255, 0, 0]] {
        let drawn = pixels.iter().filter(|p| **p == colour).count();
        assert!(drawn > 500, "{drawn} pixels of {colour:?}");
    }
    let csv = std::fs::read_to_string(out.join("trajectory.csv")).unwrap();
    let header = csv.lines().next().unwrap();
    assert_eq!(
        header,
        "t,theta_dot,theta,u,u_applied,mu_1,mu_2,mu_3,mu_4,k_1,k_2,model_error"
    );
    assert_eq!(csv.lines().count(), 1 + 10_001);
}

#[test]
fn margin_json_has_the_public_fields() {
    let result = Command::new(hil_bin())
        .args(["margin", "pendulum", "--json"])
        .output()
        .unwrap();
    let v = hil_tests::ok_json(&result);
    let dm = v["analytic_delay_margin_s"].as_f64().unwrap();
    let sim = v["simulated_max_delay_s"].as_f64().unwrap();
    assert!((dm / 0.022968 - 1.0).abs() < 1e-4);
    assert!((0.022..0.023).contains(&sim));
    assert!(v["crossover_rad_s"].as_f64().is_some() && v["phase_margin_rad"].as_f64().is_some());
    assert!(v["criterion"].as_str().unwrap().contains("growth"));
}

/// The bisection runs two probes a round whatever the cores: `hil margin` on one CPU
/// (`taskset -c 0`, which `available_parallelism` follows) reports the figures it reports on
/// all of them, every probe included. A one-core machine used to bisect instead and report
/// 0.0224731 s for 0.0224737 s.
#[test]
fn margin_figures_do_not_depend_on_the_cores_the_machine_has() {
    let margin = |taskset: Option<&str>| -> serde_json::Value {
        let mut c = match taskset {
            Some(cpu) => {
                let mut c = Command::new("taskset");
                c.args(["-c", cpu]).arg(hil_bin());
                c
            }
            None => Command::new(hil_bin()),
        };
        let result = c.args(["margin", "pendulum", "--json"]).output().unwrap();
        hil_tests::ok_json(&result)
    };
    let all = margin(None);
    let one = margin(Some("0"));
    assert_eq!(
        all["simulated_max_delay_s"].as_f64(),
        Some(0.022473708276177413)
    );
    for key in [
        "simulated_max_delay_s",
        "simulated_first_unstable_s",
        "evaluations",
    ] {
        assert_eq!(one[key], all[key], "{key}");
    }
}

#[test]
fn step_weighting_can_be_overridden_from_the_command_line() {
    let out = scratch_dir("simulate-membership");
    let run = |args: &[&str]| -> serde_json::Value {
        let result = Command::new(hil_bin()).args(args).output().unwrap();
        hil_tests::ok_json(&result)
    };
    let simulated = run(&[
        "simulate",
        "msd",
        "--step-weighting",
        "membership",
        "--json",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(simulated["step_weighting"], "membership");
    let scenario_default = run(&["margin", "pendulum", "--json"]);
    assert_eq!(scenario_default["step_weighting"], "uniform");
    let bad = Command::new(hil_bin())
        .args(["margin", "pendulum", "--step-weighting", "sideways"])
        .output()
        .unwrap();
    assert_eq!(bad.status.code(), Some(2));
}

#[test]
fn margin_text_report_shows_thesis_figures_side_by_side() {
    let result = Command::new(hil_bin())
        .args(["margin", "msd"])
        .output()
        .unwrap();
    assert!(result.status.success());
    let text = String::from_utf8(result.stdout).unwrap();
    for needle in [
        "analytic delay margin",
        "simulated max delay",
        "thesis (trial)",
        "0.37",
        "0.39",
        "criterion",
    ] {
        assert!(text.contains(needle), "missing {needle:?} in\n{text}");
    }
}

#[test]
fn bad_scenarios_exit_2_with_file_and_key() {
    let dir = scratch_dir("bad-scenario");
    let good = hil_common::scenario::BUILTINS[0].1;
    let cases = [
        (
            "unknown.toml",
            good.replace("[run]", "[run]\nspeed = 3"),
            vec!["unknown.toml", "unknown field `speed`"],
        ),
        (
            "type.toml",
            good.replace("period_s = 0.001", "period_s = \"fast\""),
            vec!["type.toml", "period_s"],
        ),
        (
            "shape.toml",
            good.replace("initial_state = [-2.0, 0.17]", "initial_state = [1.0]"),
            vec!["shape.toml", "run.initial_state", "2 numbers"],
        ),
        (
            "syntax.toml",
            good.replace("[plant]", "[plant"),
            vec!["syntax.toml", "line"],
        ),
    ];
    for (name, text, needles) in cases {
        let path = dir.join(name);
        std::fs::write(&path, text).unwrap();
        let result = Command::new(hil_bin())
            .arg("simulate")
            .arg(&path)
            .arg("--out")
            .arg(dir.join("out"))
            .output()
            .unwrap();
        assert_eq!(result.status.code(), Some(2), "{name}");
        let stderr = String::from_utf8_lossy(&result.stderr);
        for needle in needles {
            assert!(
                stderr.contains(needle),
                "{name}: {needle:?} not in {stderr}"
            );
        }
        assert!(!stderr.contains("panicked"), "{stderr}");
    }
    let missing = Command::new(hil_bin())
        .args(["margin", "no-such-scenario"])
        .output()
        .unwrap();
    assert_eq!(missing.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&missing.stderr).contains("pendulum"));
}

#[test]
fn insufficient_excitation_is_a_clear_error() {
    let dir = scratch_dir("excitation");
    let text = hil_common::scenario::BUILTINS
        .iter()
        .find(|(n, _)| *n == "pendulum-ls")
        .unwrap()
        .1
        .replace("amplitude = 0.03", "amplitude = 0.0");
    let path = dir.join("flat.toml");
    std::fs::write(&path, text).unwrap();
    let result = Command::new(hil_bin())
        .arg("margin")
        .arg(&path)
        .output()
        .unwrap();
    assert_eq!(result.status.code(), Some(2));
    let stderr = String::from_utf8_lossy(&result.stderr);
    assert!(
        stderr.contains("not enough excitation for rule"),
        "{stderr}"
    );
}

/// SIGINT in the middle of the bisection ends `hil margin` with the documented 130 and a message,
/// the probes still running cancelled (a search of 2,000 s horizons takes seconds).
#[test]
fn an_interrupted_margin_exits_130() {
    let dir = scratch_dir("margin-interrupted");
    std::fs::create_dir_all(&dir).unwrap();
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let msd = std::fs::read_to_string(root.join("scenarios/msd.toml")).unwrap();
    let long = msd.replace("horizon_s = 200.0", "horizon_s = 2000.0");
    assert_ne!(long, msd);
    let scenario = dir.join("msd-long.toml");
    std::fs::write(&scenario, long).unwrap();
    let child = Command::new(hil_bin())
        .arg("margin")
        .arg(&scenario)
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(std::time::Duration::from_millis(500));
    let killed = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(killed.success());
    let started = std::time::Instant::now();
    let out = child.wait_with_output().unwrap();
    assert_eq!(out.status.code(), Some(130));
    assert!(String::from_utf8_lossy(&out.stderr).contains("interrupted"));
    assert!(
        started.elapsed() < std::time::Duration::from_secs(5),
        "the probes were not cancelled"
    );
}

#[test]
fn help_lists_every_exit_code() {
    for args in [
        vec!["--help"],
        vec!["run", "--help"],
        vec!["check", "--help"],
    ] {
        let out = hil_tests::run_hil(&args);
        let text = String::from_utf8_lossy(&out.stdout);
        for code in [
            "0 ",
            "1 ",
            "2 bad input",
            "3 IPC",
            "4 the plant",
            "130 interrupted",
        ] {
            assert!(
                text.contains(code),
                "`hil {}` lacks {code:?}: {text}",
                args.join(" ")
            );
        }
    }
}

fn run_text(args: &[&str]) -> (Option<i32>, String) {
    let out = hil_tests::run_hil(args);
    let text =
        String::from_utf8_lossy(&out.stdout).into_owned() + &String::from_utf8_lossy(&out.stderr);
    (out.status.code(), text)
}

#[test]
fn a_refused_out_folder_keeps_the_users_files_and_gets_no_lock_and_a_dangling_link_is_bad_input() {
    let dir = scratch_dir("refused-out");
    let full = dir.join("full");
    std::fs::create_dir_all(&full).unwrap();
    std::fs::write(full.join("notes.txt"), "mine").unwrap();
    let (code, text) = run_text(&[
        "run",
        "pendulum",
        "--lockstep",
        "--out",
        full.to_str().unwrap(),
    ]);
    assert_eq!(code, Some(2), "{text}");
    assert!(
        !full.join(".hil-run.lock").exists(),
        "a refused run left its lock"
    );
    assert_eq!(
        std::fs::read_to_string(full.join("notes.txt")).unwrap(),
        "mine"
    );
    let link = dir.join("dangling");
    std::os::unix::fs::symlink(dir.join("nowhere"), &link).unwrap();
    let (code, text) = run_text(&[
        "run",
        "pendulum",
        "--lockstep",
        "--out",
        link.to_str().unwrap(),
    ]);
    assert_eq!(code, Some(2), "{text}");
    assert!(text.contains("symbolic link"), "{text}");
}

#[test]
fn overwrite_empties_a_sweep_folder_only_after_every_input_is_valid() {
    let dir = scratch_dir("overwrite-late");
    let out = dir.join("out");
    std::fs::create_dir_all(&out).unwrap();
    std::fs::write(out.join("keep.txt"), "mine").unwrap();
    let o = out.to_str().unwrap();
    let bad = dir.join("not-a-sweep");
    std::fs::create_dir_all(&bad).unwrap();
    let (code, text) = run_text(&[
        "sweep-merge",
        bad.to_str().unwrap(),
        "--out",
        o,
        "--overwrite",
    ]);
    assert_eq!(code, Some(2), "{text}");
    assert!(
        out.join("keep.txt").exists(),
        "sweep-merge emptied the folder before refusing"
    );
    let (code, text) = run_text(&[
        "sweep-delay",
        "pendulum",
        "--two-stage",
        "--out",
        o,
        "--overwrite",
    ]);
    assert_eq!(code, Some(2), "{text}");
    assert!(text.contains("--two-stage"), "{text}");
    assert!(
        out.join("keep.txt").exists(),
        "sweep-delay emptied the folder before refusing"
    );
}

#[test]
fn scenario_names_and_the_least_squares_duration_are_bounded_up_front() {
    let dir = scratch_dir("scenario-bounds");
    let base = hil_tests::builtin_text("pendulum-ls");
    for (label, text, key) in [
        (
            "name",
            base.replace("name = \"pendulum-ls\"", "name = \"pendule-λ\""),
            "name",
        ),
        (
            "long",
            base.replace(
                "name = \"pendulum-ls\"",
                &format!("name = \"{}\"", "x".repeat(65)),
            ),
            "name",
        ),
        (
            "ls",
            base.replacen("duration_s = 2.0", "duration_s = 1e6", 1),
            "least-squares.duration_s",
        ),
    ] {
        let path = dir.join(format!("{label}.toml"));
        std::fs::write(&path, text).unwrap();
        let started = std::time::Instant::now();
        let (code, said) = run_text(&["run", path.to_str().unwrap(), "--lockstep"]);
        assert_eq!(code, Some(2), "{label}: {said}");
        assert!(said.contains(key), "{label}: {said}");
        assert!(
            started.elapsed() < std::time::Duration::from_secs(2),
            "{label}"
        );
    }
}

#[test]
fn an_open_loop_run_whose_plant_goes_non_finite_fails_like_the_closed_loop() {
    let dir = scratch_dir("open-loop-nan");
    let path = dir.join("huge.toml");
    let text =
        hil_tests::builtin_text("pendulum") + "\n[open_loop]\nsignal = \"hold\"\noffset = 1e307\n";
    std::fs::write(&path, text).unwrap();
    let out = dir.join("run");
    let (code, said) = run_text(&[
        "run",
        path.to_str().unwrap(),
        "--open-loop",
        "--duration",
        "1",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(code, Some(1), "{said}");
    assert!(
        said.contains("d_theta_dot is not finite at t = 0 s"),
        "{said}"
    );
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("report.json")).unwrap()).unwrap();
    assert_eq!(report["diverged"]["column"], "d_theta_dot");
    let csv = std::fs::read_to_string(out.join("trajectory.csv")).unwrap();
    assert!(
        csv.lines().all(|l| l.len() < 200),
        "compact numbers in the open-loop CSV too"
    );
}
