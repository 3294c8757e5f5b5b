//! Controller FMUs (issue 31): a fixed-gain pole-placement controller written in C apart from the
//! FNN code (tests/fixtures/fixed-gain-fmu), compiled and packed here, run offline and live, and
//! its failures; and the FNN exported by `hil fmu build`, in `hil run` against the built-in
//! controller and closed against the pendulum FMU in FMPy and libcosim.

use std::path::{Path, PathBuf};
use std::process::Command;

use hil_tests::{assert_exit, run_hil};

/// The FNN design gain K of the pendulum (placed for the thesis's poles), which the FMU is given.
const K: [f64; 2] = [0.0015806349636453957, 0.06878033690105224];

/// Compiles the C controller and packs it as an FMI 2.0 Co-Simulation FMU in `dir`.
fn fixed_gain_fmu(dir: &Path) -> PathBuf {
    packed_fixed_gain_fmu(dir, false)
}

/// The same, its directional derivatives declared (`providesDirectionalDerivative`) if asked.
fn packed_fixed_gain_fmu(dir: &Path, directional: bool) -> PathBuf {
    let fixture = Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/fixed-gain-fmu");
    let library = dir.join("fixed_gain.so");
    let cc = std::env::var("CC").unwrap_or_else(|_| "cc".into());
    let out = Command::new(cc)
        .args(["-shared", "-fPIC", "-O2", "-o"])
        .arg(&library)
        .arg(fixture.join("fixed_gain.c"))
        .arg("-lm")
        .output()
        .expect("a C compiler");
    assert_exit(&out, 0);
    let fmu = dir.join(format!(
        "fixed_gain{}.fmu",
        if directional { "-dd" } else { "" }
    ));
    let mut zip = zip::ZipWriter::new(std::fs::File::create(&fmu).unwrap());
    let options = zip::write::SimpleFileOptions::default();
    let xml = std::fs::read_to_string(fixture.join("modelDescription.xml")).unwrap();
    let declared = xml.replace(
        "canHandleVariableCommunicationStepSize=\"true\"",
        "canHandleVariableCommunicationStepSize=\"true\" providesDirectionalDerivative=\"true\"",
    );
    let description = dir.join("modelDescription.xml");
    std::fs::write(&description, if directional { declared } else { xml }).unwrap();
    let members = [
        ("modelDescription.xml", description),
        ("binaries/linux64/fixed_gain.so", library),
    ];
    for (name, path) in members {
        zip.start_file(name, options).unwrap();
        std::io::copy(&mut std::fs::File::open(path).unwrap(), &mut zip).unwrap();
    }
    zip.finish().unwrap();
    fmu
}

/// The pendulum scenario with the FMU mapped in `[controller.fmu]`, its `extra` parameters set,
/// and the margin's horizon set.
fn scenario(dir: &Path, fmu: &Path, extra: &str, horizon_s: f64) -> PathBuf {
    let base = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios/pendulum.toml"),
    )
    .unwrap();
    let text = format!(
        "{}\n[controller.fmu]\npath = \"{}\"\nstates = [\"x_rate\", \"x_angle\"]\noutput = \"u\"\n\
         parameters = {{ k_rate = {:?}, k_angle = {:?}{extra} }}\n",
        base.replace("horizon_s = 200.0", &format!("horizon_s = {horizon_s:?}")),
        fmu.display(),
        K[0],
        K[1],
    );
    let tag: String = extra.chars().filter(char::is_ascii_alphanumeric).collect();
    let path = dir.join(format!("fixed-gain-{tag}-{horizon_s}.toml"));
    std::fs::write(&path, text).unwrap();
    path
}

/// `hil run SCENARIO FLAGS... --out RUN_DIR`.
fn run_into(scenario: &Path, run_dir: &Path, flags: &[&str]) -> std::process::Output {
    let head = ["run", scenario.to_str().unwrap()];
    let out = ["--out", run_dir.to_str().unwrap()];
    run_hil(&[&head[..], flags, &out[..]].concat())
}

fn json(out: &std::process::Output) -> serde_json::Value {
    serde_json::from_slice(&out.stdout).unwrap_or_else(|e| {
        panic!("{e}: {}", String::from_utf8_lossy(&out.stderr));
    })
}

/// Offline: the FMU's gain by finite differences is the K it was given; its simulated maximum
/// delay is the analytic margin of that K minus h/2, within the bisection's tolerance.
#[test]
fn a_c_controller_fmu_has_the_margin_its_gain_predicts() {
    let dir = tempfile::tempdir().unwrap();
    let fmu = fixed_gain_fmu(dir.path());
    let toml = scenario(dir.path(), &fmu, "", 200.0);
    let out = run_hil(&["margin", toml.to_str().unwrap(), "--json"]);
    assert_exit(&out, 0);
    let b = json(&out);
    assert_eq!(b["design_gain_source"], "finite-differences");
    for (j, k) in K.iter().enumerate() {
        let fd = b["design_gain"][j].as_f64().unwrap();
        assert!((fd - k).abs() <= 1e-9 * k.abs(), "K[{j}] {fd} vs {k}");
    }
    let analytic = b["analytic_delay_margin_s"].as_f64().unwrap();
    let (lo, hi) = (
        b["simulated_max_delay_s"].as_f64().unwrap(),
        b["simulated_first_unstable_s"].as_f64().unwrap(),
    );
    let predicted = analytic - 0.001 / 2.0;
    let tolerance = 1e-5;
    assert!(
        lo - tolerance <= predicted && predicted <= hi + tolerance,
        "analytic − h/2 = {predicted} outside [{lo}, {hi}] ± {tolerance}"
    );
    // The same FMU given by flag, against the built-in scenario: the same gain.
    let out = run_hil(&[
        "simulate",
        "pendulum",
        "--controller-fmu",
        fmu.to_str().unwrap(),
        "--out",
        dir.path().join("sim").to_str().unwrap(),
        "--json",
    ]);
    // Its defaults map the FMU's two inputs and one output; its own K (1, 10) is not the
    // thesis's, and the loop is judged as any other.
    assert!(matches!(out.status.code(), Some(0 | 1)), "{out:?}");
    assert_eq!(json(&out)["placements"], 0);
    // Declared, the FMU's own directional derivatives give K exactly, and the same margin.
    let declared = packed_fixed_gain_fmu(dir.path(), true);
    let toml = scenario(dir.path(), &declared, "", 200.0);
    let out = run_hil(&["margin", toml.to_str().unwrap(), "--json"]);
    assert_exit(&out, 0);
    let d = json(&out);
    assert_eq!(d["design_gain_source"], "directional-derivatives");
    for (j, k) in K.iter().enumerate() {
        assert_eq!(d["design_gain"][j].as_f64().unwrap(), *k, "K[{j}]");
    }
    let by_derivatives = d["analytic_delay_margin_s"].as_f64().unwrap();
    assert!(
        (by_derivatives - analytic).abs() < 1e-9,
        "{by_derivatives} vs {analytic}"
    );
}

/// Live, in lock-step and in real time: the C controller balances the pendulum, and its step is
/// timed into compute_ns. (Real time at spin and the default policy let the pendulum fall while
/// a second build loaded both cores: 9,877 of 10,001 samples late.)
#[test]
fn a_c_controller_fmu_balances_the_pendulum_in_both_modes() {
    let dir = tempfile::tempdir().unwrap();
    let fmu = fixed_gain_fmu(dir.path());
    let toml = scenario(dir.path(), &fmu, "", 200.0);
    // Real time without the warm-up's gate: a loaded host must not keep the run from starting.
    for mode in [&["--lockstep"][..], &["--warmup-periods", "0"]] {
        let out_dir = dir.path().join(format!("run{}", mode.len()));
        let mut args = vec!["run", toml.to_str().unwrap(), "--json", "--out"];
        args.push(out_dir.to_str().unwrap());
        args.extend_from_slice(mode);
        // Real time as the suite runs it on a busy host: event wake-ups at SCHED_FIFO, one more
        // run if the host itself sent samples late.
        let out = match mode.len() {
            1 => run_hil(&args),
            _ => hil_tests::run_real_time(&args),
        };
        let report = json(&out);
        assert_eq!(report["outcome"]["stabilized"], true, "{report}");
        let compute = &report["latency_ns"]["compute"];
        // Every answer's step is timed: the in-time ones and the late ones, never more than the
        // samples (a real-time controller answers only the newest of queued samples).
        let timed = compute["count"].as_u64().unwrap();
        let answered = report["answered"].as_u64().unwrap();
        assert!(
            answered <= timed && timed <= report["samples"].as_u64().unwrap(),
            "{compute}"
        );
        assert!(
            compute["p50"].as_f64().is_some_and(|c| c > 0.0),
            "{compute}"
        );
        let check = run_hil(&["check", out_dir.to_str().unwrap()]);
        assert_exit(&check, if out.status.success() { 0 } else { 1 });
    }
}

/// A step that fails ends the run with exit 4 and the FMU's message, offline and live; a mapping
/// of the wrong causality or a missing output is bad input (exit 2), naming the variable.
#[test]
fn bad_controller_fmus_end_with_a_clear_exit_code() {
    let dir = tempfile::tempdir().unwrap();
    let fmu = fixed_gain_fmu(dir.path());
    let failing = scenario(dir.path(), &fmu, ", fault = 2, fault_at = 2.0", 1.0);
    let out = run_hil(&["margin", failing.to_str().unwrap()]);
    assert_exit(&out, 0);
    let run_dir = dir.path().join("failing");
    let out = run_into(&failing, &run_dir, &["--lockstep"]);
    // The budget's runs end at the margin horizon (1 s), before the fault at 2 s.
    assert_exit(&out, 4);
    let text = String::from_utf8_lossy(&out.stdout) + String::from_utf8_lossy(&out.stderr);
    assert!(text.contains("injected step failure"), "{text}");
    // The FMU's log is the run's too, beside the report.
    let log = std::fs::read_to_string(run_dir.join("controller-fmu.log")).unwrap();
    assert!(
        log.contains("[ERROR] fixed_gain: injected step failure"),
        "{log}"
    );
    let fails_at_once = scenario(dir.path(), &fmu, ", fault = 2", 1.0);
    let sim_dir = dir.path().join("sim");
    let out = run_hil(&[
        "simulate",
        fails_at_once.to_str().unwrap(),
        "--out",
        sim_dir.to_str().unwrap(),
    ]);
    assert_exit(&out, 4);
    let text = std::fs::read_to_string(&failing).unwrap();
    for (mapping, named) in [
        ("output = \"u\"", "output = \"k_rate\""),
        ("output = \"u\"", "output = \"nothing\""),
    ] {
        let bad = dir.path().join("bad.toml");
        std::fs::write(&bad, text.replace(mapping, named)).unwrap();
        let out = run_hil(&["simulate", bad.to_str().unwrap()]);
        assert_exit(&out, 2);
        let stderr = String::from_utf8_lossy(&out.stderr);
        let name = named.split('"').nth(1).unwrap();
        assert!(stderr.contains(&format!("`{name}`")), "{stderr}");
    }
    for limit in ["-1.0", "nan", "1e9"] {
        let bad = dir.path().join("bad-limit.toml");
        std::fs::write(&bad, format!("{text}call_limit_s = {limit}\n")).unwrap();
        let out = run_hil(&["simulate", bad.to_str().unwrap()]);
        assert_exit(&out, 2);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(stderr.contains("call_limit_s"), "{limit}: {stderr}");
    }
}

/// `hil fmu build` into a fresh folder: (the folder, the pendulum FMU of `version`, the FNN
/// controller FMU of `version`).
fn project_fmus(version: &str) -> (tempfile::TempDir, PathBuf, PathBuf) {
    let dir = tempfile::tempdir().unwrap();
    hil_tests::build_fmus(Some(dir.path()));
    let pendulum = dir.path().join(format!("pendulum-{version}.fmu"));
    let controller = dir.path().join(format!("fnn-controller-{version}.fmu"));
    (dir, pendulum, controller)
}

/// trajectory.csv's rows up to and including u_command (t, the states, u_applied, u_command).
fn loop_columns(run: &Path) -> Vec<String> {
    let text = std::fs::read_to_string(run.join("trajectory.csv")).unwrap();
    let mut lines = text.lines().skip(1);
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let upto = header.iter().position(|c| *c == "u_command").unwrap() + 1;
    std::iter::once(header[..upto].join(","))
        .chain(lines.map(|l| l.split(',').take(upto).collect::<Vec<_>>().join(",")))
        .collect()
}

/// In lock-step, the exported FNN, FMI 2.0 and 3.0, against the native pendulum gives the
/// built-in controller's trajectory bit for bit.
#[test]
fn the_exported_fnn_fmu_gives_the_built_in_trajectory_bit_for_bit() {
    let (dir, _, _) = project_fmus("fmi2");
    let run = |name: &str, extra: &[&str]| {
        let out_dir = dir.path().join(name);
        let mut args = vec![
            "run",
            "pendulum",
            "--lockstep",
            "--out",
            out_dir.to_str().unwrap(),
        ];
        args.extend_from_slice(extra);
        assert_exit(&run_hil(&args), 0);
        loop_columns(&out_dir)
    };
    let built_in = run("built-in", &[]);
    assert_eq!(built_in.len(), 10_002);
    for version in ["fmi2", "fmi3"] {
        let fmu = dir.path().join(format!("fnn-controller-{version}.fmu"));
        let rows = run(version, &["--controller-fmu", fmu.to_str().unwrap()]);
        let first = built_in.iter().zip(&rows).position(|(a, b)| a != b);
        assert_eq!(first, None, "{version}: first differing row");
        assert_eq!(rows.len(), built_in.len());
    }
}

/// `hil simulate pendulum`'s t, θ̇, θ and u.
fn simulated(dir: &Path) -> Vec<[f64; 4]> {
    let out = dir.join("simulate");
    assert_exit(
        &run_hil(&["simulate", "pendulum", "--out", out.to_str().unwrap()]),
        0,
    );
    read_rows(
        &out.join("trajectory.csv"),
        ["t", "theta_dot", "theta", "u"],
    )
}

fn read_rows(path: &Path, columns: [&str; 4]) -> Vec<[f64; 4]> {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines().filter(|l| !l.starts_with('#'));
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let at = columns.map(|c| header.iter().position(|h| *h == c).unwrap());
    lines
        .map(|l| {
            let fields: Vec<f64> = l.split(',').map(|f| f.parse().unwrap()).collect();
            at.map(|i| fields[i])
        })
        .collect()
}

/// FMPy (FMI 2.0 and 3.0) and libcosim (FMI 2.0; it loads no FMI 3.0) close the loop of the FNN
/// controller FMU and the pendulum FMU at h = 1 ms: over 10 s the trajectory is `hil simulate
/// pendulum`'s within 1e-9.
#[test]
fn peers_close_the_two_fmus_as_hil_simulate_does() {
    let (dir, _, _) = project_fmus("fmi2");
    let reference = simulated(dir.path());
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("peers/closed_loop.py");
    for (tool, version) in [("fmpy", "fmi2"), ("fmpy", "fmi3"), ("cosim", "fmi2")] {
        let csv = dir.path().join(format!("{tool}-{version}.csv"));
        let out = Command::new(hil_tests::venv_python())
            .arg(&script)
            .arg(tool)
            .arg(dir.path().join(format!("fnn-controller-{version}.fmu")))
            .arg(dir.path().join(format!("pendulum-{version}.fmu")))
            .arg(&csv)
            .args(["0.001", "10", "-2.0", "0.17"])
            .output()
            .unwrap();
        assert_exit(&out, 0);
        let rows = read_rows(&csv, ["t", "theta_dot", "theta", "u"]);
        assert_eq!(rows.len(), reference.len(), "{tool} {version}");
        let worst = rows
            .iter()
            .zip(&reference)
            .flat_map(|(a, b)| (1..4).map(move |j| (a[j] - b[j]).abs()))
            .fold(0.0f64, f64::max);
        assert!(
            worst <= 1e-9,
            "{tool} {version}: largest difference {worst:e}"
        );
        assert!(rows
            .iter()
            .zip(&reference)
            .all(|(a, b)| (a[0] - b[0]).abs() < 1e-12));
    }
}

/// A step that sleeps past the deadline is counted like any late answer, and on the
/// controller's own compute; one that aborts the controller process ends the run as the
/// controller's loss (exit 4). `hil check` agrees with both from the rows.
#[test]
fn a_sleeping_or_aborting_controller_fmu_is_counted_as_it_happened() {
    let dir = tempfile::tempdir().unwrap();
    let fmu = fixed_gain_fmu(dir.path());
    let sleeping = scenario(
        dir.path(),
        &fmu,
        ", fault = 3, fault_at = 1.5, fault_sleep_s = 0.02",
        1.0,
    );
    let run_dir = dir.path().join("sleeping");
    let out = run_hil(&[
        "run",
        sleeping.to_str().unwrap(),
        "--duration",
        "2.5",
        "--warmup-periods",
        "0",
        "--json",
        "--out",
        run_dir.to_str().unwrap(),
    ]);
    assert_exit(&out, 1);
    let report = json(&out);
    let misses = report["deadline_misses"].as_u64().unwrap();
    let by_compute = report["misses_by_compute"].as_u64().unwrap();
    // From 1.5 s every step sleeps 20 ms (the periods it skipped are one more step of the
    // variable-step FMU, not one each): the last second is all misses, and most are put on the
    // controller's compute (988 of 1,005 on a quiet host; 362 when each skipped period was a
    // step of its own).
    // A busy host adds misses of its own, those it published late among them: most of the
    // rest are the controller's.
    let published_late = report["misses_published_late"].as_u64().unwrap();
    assert!(misses >= 500, "{misses} misses");
    assert!(
        2 * by_compute >= misses - published_late && by_compute <= misses,
        "{by_compute} of {misses} ({published_late} published late)"
    );
    assert_exit(&run_hil(&["check", run_dir.to_str().unwrap()]), 1);
    let aborting = scenario(dir.path(), &fmu, ", fault = 4, fault_at = 1.5", 1.0);
    let run_dir = dir.path().join("aborting");
    let out = run_into(&aborting, &run_dir, &["--lockstep", "--json"]);
    assert_exit(&out, 4);
    let report = json(&out);
    assert_eq!(report["plant_exit"], "controller-lost", "{report}");
    assert_eq!(report["pass"], false);
}

/// The rest is as for the built-in controller: the C controller FMU closes the loop over zenoh,
/// and across a live plant swap at 5 s, in lock-step; both pass, `hil check` agrees.
#[test]
fn a_controller_fmu_runs_over_zenoh_and_across_a_plant_swap() {
    let dir = tempfile::tempdir().unwrap();
    let fmu = fixed_gain_fmu(dir.path());
    let toml = scenario(dir.path(), &fmu, "", 1.0);
    let cases: [(&str, &[&str]); 2] = [
        ("zenoh", &["--transport", "zenoh"]),
        ("swap", &["--swap-at", "5", "--swap-to", "pendulum"]),
    ];
    for (name, flags) in cases {
        let run_dir = dir.path().join(name);
        let out = run_into(
            &toml,
            &run_dir,
            &[&["--lockstep", "--json"][..], flags].concat(),
        );
        assert_exit(&out, 0);
        let report = json(&out);
        assert_eq!(report["pass"], true, "{name}: {report}");
        assert_eq!(report["samples"], 10001, "{name}");
        match name {
            "zenoh" => assert_eq!(report["transport"]["kind"], "zenoh"),
            _ => assert_eq!(report["swap"]["at_s"], 5.0),
        }
        let compute = report["latency_ns"]["compute"]["count"].as_u64().unwrap();
        assert_eq!(compute, 10001, "{name}: every sample's FMU step timed");
        assert_exit(&run_hil(&["check", run_dir.to_str().unwrap()]), 0);
    }
}

/// A step that never returns is ended by the controller FMU's watchdog at its call limit,
/// naming the call: offline `hil simulate` exits 4 instead of hanging; live, the controller
/// process ends, the plant's rows up to then are kept, and the report says which call hung.
#[test]
fn a_hung_controller_fmu_is_ended_at_its_call_limit() {
    let dir = tempfile::tempdir().unwrap();
    let fmu = fixed_gain_fmu(dir.path());
    let base = scenario(
        dir.path(),
        &fmu,
        ", fault = 3, fault_at = 1.5, fault_sleep_s = 60.0",
        1.0,
    );
    let hung = dir.path().join("hung.toml");
    let text = std::fs::read_to_string(&base).unwrap() + "call_limit_s = 0.5\n";
    std::fs::write(&hung, text).unwrap();
    let started = std::time::Instant::now();
    let out = run_hil(&["simulate", hung.to_str().unwrap(), "--duration", "2"]);
    assert_exit(&out, 4);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("doStep, get u) at t = 1.") && stderr.contains("within 0.5 s"),
        "{stderr}"
    );
    assert!(started.elapsed().as_secs() < 30, "{:?}", started.elapsed());
    let run_dir = dir.path().join("hung");
    let out = run_into(&hung, &run_dir, &["--lockstep", "--json"]);
    assert_exit(&out, 4);
    let report = json(&out);
    let failure = report["failure"].as_str().unwrap_or_default();
    assert!(failure.contains("did not return within 0.5 s"), "{report}");
    assert_eq!(report["pass"], false);
    let said = std::fs::read_to_string(run_dir.join("controller-watchdog.txt")).unwrap();
    assert!(said.contains("the controller FMU's period"), "{said}");
    let rows = std::fs::read_to_string(run_dir.join("trajectory.csv")).unwrap();
    let kept = rows.lines().filter(|l| !l.starts_with('#')).count();
    assert!((1450..=1600).contains(&kept), "{kept} rows kept");
    // Real time, the default limit (1 s): the samples it never answered are not the host's.
    let no_limit = dir.path().join("hung-default.toml");
    std::fs::write(&no_limit, std::fs::read_to_string(&base).unwrap()).unwrap();
    let run_dir = dir.path().join("hung-rt");
    let out = run_into(&no_limit, &run_dir, &["--warmup-periods", "0", "--json"]);
    assert_exit(&out, 4);
    let report = json(&out);
    let failure = report["failure"].as_str().unwrap_or_default();
    assert!(failure.contains("did not return within 1 s"), "{report}");
    assert!(report["deadline_misses"].as_u64().unwrap() > 0, "{report}");
    assert_eq!(report["host_late_expected"], serde_json::Value::Null);
    assert_exit(&run_hil(&["check", run_dir.to_str().unwrap()]), 1);
}

/// A foreign controller FMU's live lock-step sweep lands on its offline simulated maximum within
/// the sweep's tolerance, and its budget file belongs to that FMU: the same scenario run with
/// another FMU is refused.
#[test]
fn a_controller_fmus_live_sweep_stands_beside_its_offline_budget() {
    let dir = tempfile::tempdir().unwrap();
    let fmu = fixed_gain_fmu(dir.path());
    let toml = scenario(dir.path(), &fmu, "", 200.0);
    let margin = json(&run_hil(&["margin", toml.to_str().unwrap(), "--json"]));
    let offline = margin["simulated_max_delay_s"].as_f64().unwrap();
    let sweep_dir = dir.path().join("sweep");
    let out = run_hil(&[
        "sweep-delay",
        toml.to_str().unwrap(),
        "--lockstep",
        "--horizon",
        "30",
        "--tolerance",
        "0.002",
        "--json",
        "--out",
        sweep_dir.to_str().unwrap(),
    ]);
    assert_exit(&out, 0);
    let live = json(&out)["hil_max_delay_s"].as_f64().unwrap();
    // The lower end of a bracket 2 ms wide, against the offline one (10 µs).
    assert!(
        (live - offline).abs() <= 0.002,
        "live {live} s, offline {offline} s"
    );
    let budget = sweep_dir.join("budget.json");
    let file: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&budget).unwrap()).unwrap();
    assert_eq!(
        file["controller_fmu_sha256"].as_str().map(str::len),
        Some(64)
    );
    // The same FMU with one more member: other bytes, so another controller to the budget.
    let other = dir.path().join("other.fmu");
    std::fs::copy(&fmu, &other).unwrap();
    let mut zip = zip::ZipWriter::new_append(
        std::fs::OpenOptions::new()
            .read(true)
            .write(true)
            .open(&other)
            .unwrap(),
    )
    .unwrap();
    zip.start_file(
        "documentation/note.txt",
        zip::write::SimpleFileOptions::default(),
    )
    .unwrap();
    std::io::Write::write_all(&mut zip, b"a rebuilt controller").unwrap();
    zip.finish().unwrap();
    let run_dir = dir.path().join("refused");
    let out = run_hil(&[
        "run",
        toml.to_str().unwrap(),
        "--lockstep",
        "--controller-fmu",
        other.to_str().unwrap(),
        "--budget",
        budget.to_str().unwrap(),
        "--out",
        run_dir.to_str().unwrap(),
    ]);
    assert_exit(&out, 2);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("controller FMU"), "{stderr}");
}

/// A controller FMU removed after the scenario was resolved (replaced by a build mid-command) is
/// an error naming the file from every fresh instance the offline runs ask for, not a panic.
#[test]
fn a_controller_fmu_gone_after_setup_is_an_error_not_a_panic() {
    let dir = tempfile::tempdir().unwrap();
    let fmu = fixed_gain_fmu(dir.path());
    let resolved =
        hil::ResolvedScenario::load(scenario(dir.path(), &fmu, "", 20.0).to_str().unwrap())
            .unwrap();
    assert!(resolved.controller().is_ok());
    std::fs::remove_file(&fmu).unwrap();
    let message = resolved
        .controller()
        .err()
        .expect("the FMU is gone")
        .to_string();
    assert!(message.contains("fixed_gain.fmu"), "{message}");
    let gain = hil::controller_gain::linearized(&resolved).unwrap_err();
    assert!(gain.message.contains("fixed_gain.fmu"), "{}", gain.message);
}
