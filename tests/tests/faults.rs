//! Issue 9's defects, each driven through the real binaries: a verdict is backed by this run's
//! own data, bad input exits 2 naming the flag or key, and faults still give a report.

use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use hil_tests::{bin, builtin_text, hil_bin, hil_rows, run_hil, scratch_dir};
use serde_json::Value;

fn read_json(path: &Path) -> Value {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

fn stderr(out: &std::process::Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

fn spawn_hil(args: &[&str]) -> Child {
    Command::new(hil_bin())
        .args(args)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("start hil")
}

fn signal(pid: u32, sig: i32) {
    // SAFETY: kill(2) on a process this test started or found as its grandchild.
    unsafe {
        libc::kill(pid as libc::pid_t, sig);
    }
}

/// The pids of the processes whose parent is `parent`, with their command names.
fn children_of(parent: u32) -> Vec<(u32, String)> {
    let mut found = Vec::new();
    for entry in std::fs::read_dir("/proc").unwrap().flatten() {
        let Ok(pid) = entry.file_name().to_string_lossy().parse::<u32>() else {
            continue;
        };
        let Ok(stat) = std::fs::read_to_string(entry.path().join("stat")) else {
            continue;
        };
        // pid (comm) state ppid ...
        let Some(close) = stat.rfind(')') else {
            continue;
        };
        let comm = stat[stat.find('(').unwrap() + 1..close].to_owned();
        let ppid: u32 = stat[close + 2..]
            .split_whitespace()
            .nth(1)
            .and_then(|p| p.parse().ok())
            .unwrap_or(0);
        if ppid == parent {
            found.push((pid, comm));
        }
    }
    found
}

/// Waits until `parent` has a child called `name`; returns its pid.
fn wait_for_child(parent: u32, name: &str, limit: Duration) -> u32 {
    let start = Instant::now();
    loop {
        if let Some((pid, _)) = children_of(parent).into_iter().find(|(_, c)| c == name) {
            return pid;
        }
        assert!(start.elapsed() < limit, "no {name} child of {parent}");
        std::thread::sleep(Duration::from_millis(5));
    }
}

fn alive(pid: u32) -> bool {
    std::fs::read_to_string(format!("/proc/{pid}/stat")).is_ok_and(|s| {
        !s.rsplit(')')
            .next()
            .unwrap_or("")
            .trim_start()
            .starts_with('Z')
    })
}

#[test]
fn a_crashed_run_never_passes_from_an_earlier_runs_files() {
    let dir = scratch_dir("crashed-run");
    let out = dir.join("X");
    let x = out.to_str().unwrap();
    let first = run_hil(&["run", "pendulum", "--lockstep", "--json", "--out", x]);
    assert_eq!(first.status.code(), Some(0), "{}", stderr(&first));
    let first_id = read_json(&out.join("report.json"))["run_id"].clone();
    // The repro of the issue: now refused before anything starts, and the old files stay.
    let huge = run_hil(&[
        "run",
        "pendulum",
        "--lockstep",
        "--duration",
        "1e9",
        "--out",
        x,
    ]);
    assert_eq!(huge.status.code(), Some(2));
    assert!(stderr(&huge).contains("--duration"), "{}", stderr(&huge));
    let again = run_hil(&["run", "pendulum", "--lockstep", "--out", x]);
    assert_eq!(again.status.code(), Some(2));
    assert!(stderr(&again).contains("not empty"), "{}", stderr(&again));
    assert_eq!(read_json(&out.join("report.json"))["run_id"], first_id);
    // A second run over it whose plant is SIGKILLed reports the loss, from its own rows.
    let mut run = spawn_hil(&[
        "run",
        "pendulum",
        "--duration",
        "6",
        "--overwrite",
        "--out",
        x,
    ]);
    let plant = wait_for_child(run.id(), "plant-sim", Duration::from_secs(20));
    std::thread::sleep(Duration::from_millis(1500));
    signal(plant, libc::SIGKILL);
    let status = run.wait().unwrap();
    assert_eq!(status.code(), Some(4), "a lost plant is exit 4");
    let report = read_json(&out.join("report.json"));
    assert_ne!(report["run_id"], first_id);
    assert_eq!(report["plant_exit"], "plant-lost");
    assert_eq!(report["pass"], false);
    assert!(
        report["failure"].as_str().unwrap().contains("signal 9"),
        "{}",
        report["failure"]
    );
}

#[test]
fn a_folder_in_use_refuses_a_second_run_naming_the_first() {
    let dir = scratch_dir("shared-out");
    let out = dir.join("X");
    let x = out.to_str().unwrap();
    let first = spawn_hil(&[
        "run",
        "pendulum",
        "--duration",
        "3",
        "--warmup-periods",
        "0",
        "--json",
        "--out",
        x,
    ]);
    wait_for_child(first.id(), "plant-sim", Duration::from_secs(20));
    let holder = std::fs::read_to_string(out.join(".hil-run.lock")).unwrap();
    let second = run_hil(&["run", "msd", "--lockstep", "--overwrite", "--out", x]);
    assert_eq!(second.status.code(), Some(2));
    let message = stderr(&second);
    assert!(
        message.contains("in use by another run") && message.contains(holder.trim()),
        "{message}"
    );
    let first = first.wait_with_output().unwrap();
    let report: Value = serde_json::from_slice(&first.stdout).unwrap();
    assert_eq!(report["scenario"], "pendulum");
    assert_eq!(
        report["samples"].as_u64().unwrap(),
        hil_rows(&out.join("trajectory.csv")).len() as u64,
        "the report is computed from its own trajectory"
    );
}

#[test]
fn a_plant_killed_mid_run_leaves_its_rows_up_to_100_ms_before_the_kill() {
    let dir = scratch_dir("killed-plant");
    let out = dir.join("run");
    // No warm-up: the fault is timed from the first row, and on a host loaded by two busy
    // loops a spinning pair at the default policy may never close 100 periods in a row
    // (never-ready, exit 4: correct, but then there is no run to kill).
    let mut run = spawn_hil(&[
        "run",
        "pendulum",
        "--duration",
        "6",
        "--warmup-periods",
        "0",
        "--out",
        out.to_str().unwrap(),
    ]);
    let plant = wait_for_child(run.id(), "plant-sim", Duration::from_secs(20));
    // The plant's own clock starts at its first sample: wait for the file, then for 2 s of it.
    let csv = out.join("trajectory.csv");
    let start = Instant::now();
    while hil_rows_or_empty(&csv).is_empty() {
        assert!(start.elapsed() < Duration::from_secs(20), "no rows");
        std::thread::sleep(Duration::from_millis(5));
    }
    let first_row = Instant::now();
    std::thread::sleep(Duration::from_secs(2));
    let killed_after = first_row.elapsed().as_secs_f64();
    signal(plant, libc::SIGKILL);
    assert_eq!(run.wait().unwrap().code(), Some(4));
    let report = read_json(&out.join("report.json"));
    assert_eq!(report["plant_exit"], "plant-lost");
    let rows = hil_rows(&csv);
    let last_t = rows.last().unwrap()[0];
    // Real time: row k is written at about k·h after the first. Host stalls only make the loop
    // lag the wall clock (fewer rows), so the bound is checked against the rows the plant made,
    // which its own timestamps give: every row up to 100 ms before the kill is on disk.
    let made_by_kill = report["samples"].as_u64().unwrap() as f64 * 1e-3;
    assert!(
        last_t >= made_by_kill - 0.1 - 1e-3 && last_t <= killed_after + 0.1,
        "last row at {last_t} s, killed {killed_after} s after the first row"
    );
    // The report counts the whole rows; a last row the kill cut short is left out.
    let counted = report["samples"].as_u64().unwrap() as usize;
    assert!(
        counted == rows.len() || counted + 1 == rows.len(),
        "{counted} vs {}",
        rows.len()
    );
    for h in ["total", "compute", "transport", "jitter"] {
        let text = std::fs::read_to_string(out.join(format!("latency_{h}.hgrm"))).unwrap();
        assert!(text.contains(report["run_id"].as_str().unwrap()), "{h}");
    }
    assert!(
        last_t > 1.0,
        "2 s of a real-time run reached disk, got {last_t} s"
    );
}

fn hil_rows_or_empty(csv: &Path) -> Vec<String> {
    std::fs::read_to_string(csv)
        .map(|t| t.lines().skip(2).map(String::from).collect())
        .unwrap_or_default()
}

#[test]
fn a_diverging_plant_ends_as_plant_diverged_and_its_files_read_back() {
    let dir = scratch_dir("diverged");
    let out = dir.join("run");
    let run = run_hil(&[
        "run",
        "pendulum",
        "--lockstep",
        "--inject-delay",
        "0.5",
        "--duration",
        "2000",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(run.status.code(), Some(1), "{}", stderr(&run));
    let report = read_json(&out.join("report.json"));
    assert_eq!(report["plant_exit"], "plant-diverged");
    let failure = report["failure"].as_str().unwrap();
    assert!(failure.contains("non-finite at t = "), "{failure}");
    // Non-finite figures are strings, never null, and the bench reads its own files back.
    let plant = read_json(&out.join("plant.json"));
    let finals: Vec<&Value> = plant["final_state"].as_array().unwrap().iter().collect();
    assert!(finals.iter().any(|v| v
        .as_str()
        .is_some_and(|s| s.contains("Infinity") || s == "NaN")));
    for v in report["outcome"]["measure"]
        .as_array()
        .unwrap()
        .iter()
        .chain(report["outcome"]["final_state"].as_array().unwrap())
    {
        assert!(
            v.is_number() || v.is_string(),
            "{v} in {}",
            report["outcome"]
        );
    }
    let check = run_hil(&["check", out.to_str().unwrap()]);
    assert_eq!(check.status.code(), Some(1), "{}", stderr(&check));
    // The plant stopped at the divergence instead of integrating NaN for the rest of the run.
    let rows = hil_rows(&out.join("trajectory.csv"));
    assert!(rows.len() < 1_100_000, "{} rows", rows.len());
    assert!(rows.iter().all(|r| r[1].is_finite() && r[2].is_finite()));
}

/// A scenario file with one line of a built-in replaced.
fn edited(dir: &Path, name: &str, from: &str, to: &str) -> String {
    let text = builtin_text(name);
    assert!(text.contains(from), "{name} has no `{from}`");
    static COUNT: std::sync::atomic::AtomicU32 = std::sync::atomic::AtomicU32::new(0);
    let n = COUNT.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let path = dir.join(format!("{name}-{n}.toml"));
    std::fs::write(&path, text.replacen(from, to, 1)).unwrap();
    path.to_str().unwrap().to_owned()
}

#[test]
fn bad_scenario_numbers_exit_2_naming_the_key_at_once() {
    let dir = scratch_dir("bad-keys");
    let pendulum = [
        ("a = 149.3003", "a = nan", "plant.a"),
        (
            "poles = [-2.0, -1.5]",
            "poles = [-2.0, nan]",
            "controller.poles[1]",
        ),
        (
            "[run]",
            "[run]\nsettle_window_s = -5",
            "run.settle_window_s",
        ),
        ("horizon_s = 200.0", "horizon_s = 1e12", "margin.horizon_s"),
        (
            "search_max_s = 0.05",
            "search_max_s = inf",
            "margin.search_max_s",
        ),
        (
            "tolerance_s = 1e-5",
            "tolerance_s = 1e-300",
            "margin.tolerance_s",
        ),
        ("threshold = 0.0", "threshold = inf", "controller.threshold"),
        ("e2 = 1e-6", "e2 = nan", "controller.e2"),
        (
            "max_iterations = 4",
            "max_iterations = 0",
            "controller.max_iterations",
        ),
        ("substeps = 1", "substeps = 0", "run.substeps"),
        ("b = 2214.3", "b = 0.0", "plant.b"),
    ];
    for (from, to, key) in pendulum {
        let file = edited(&dir, "pendulum", from, to);
        let started = Instant::now();
        let out = run_hil(&["margin", &file]);
        assert_eq!(out.status.code(), Some(2), "{to}: {}", stderr(&out));
        assert!(stderr(&out).contains(key), "{to}: {}", stderr(&out));
        assert!(started.elapsed() < Duration::from_secs(5), "{to} took long");
    }
    let table = edited(&dir, "pendulum", "[[-0.2, 1.0]", "[[nan, 1.0]");
    let out = run_hil(&["simulate", &table]);
    assert_eq!(out.status.code(), Some(2));
    assert!(
        stderr(&out).contains("controller.initial.table"),
        "{}",
        stderr(&out)
    );
    let window = edited(
        &dir,
        "msd",
        "error_window_s = [10.0, 20.0]",
        "error_window_s = [10.0, 40.0]",
    );
    let out = run_hil(&["simulate", &window]);
    assert_eq!(out.status.code(), Some(2));
    assert!(
        stderr(&out).contains("reference.error_window_s"),
        "{}",
        stderr(&out)
    );
}

#[test]
#[allow(
    clippy::too_many_lines,
    reason = "an end-to-end scenario read top to bottom: each step's assertion beside the step"
)]
fn unbounded_flags_exit_2_naming_the_flag_instead_of_crashing_or_hanging() {
    let dir = scratch_dir("bad-flags");
    let out = dir.join("never");
    let o = out.to_str().unwrap();
    let cases: &[(&[&str], &str)] = &[
        (
            &["run", "pendulum", "--period", "1e-12", "--out", o],
            "--period",
        ),
        (
            &["run", "pendulum", "--period", "1e-6", "--out", o],
            "--period",
        ),
        (
            &["run", "pendulum", "--duration", "1e9", "--out", o],
            "--duration",
        ),
        (
            &["run", "pendulum", "--duration", "inf", "--out", o],
            "--duration",
        ),
        (
            &["run", "pendulum", "--duration", "0.0005", "--out", o],
            "--duration",
        ),
        (
            &["run", "pendulum", "--inject-delay", "1e6", "--out", o],
            "--inject-delay",
        ),
        (
            &["run", "pendulum", "--max-fraction", "nan", "--out", o],
            "--max-fraction",
        ),
        (
            &[
                "run",
                "pendulum",
                "--duration",
                "1",
                "--swap-at",
                "100",
                "--swap-to",
                "msd",
                "--out",
                o,
            ],
            "--swap-at",
        ),
        (
            &["run", "msd", "--lockstep", "--duration", "5", "--out", o],
            "reference.error_window_s",
        ),
        (&["simulate", "--delay", "1e6", "--out", o], "--delay"),
        (
            &["sweep-delay", "--horizon", "inf", "--out", o],
            "--horizon",
        ),
        (
            &["sweep-delay", "--tolerance", "1e-300", "--out", o],
            "--tolerance",
        ),
    ];
    for (args, flag) in cases {
        let started = Instant::now();
        let result = run_hil(args);
        assert_eq!(
            result.status.code(),
            Some(2),
            "{args:?}: {}",
            stderr(&result)
        );
        assert!(
            stderr(&result).contains(flag),
            "{args:?}: {}",
            stderr(&result)
        );
        assert!(
            started.elapsed() < Duration::from_secs(5),
            "{args:?} took long"
        );
        assert!(!out.exists(), "{args:?} left a folder");
    }
    let plant = |extra: &[&str]| {
        let mut args = vec!["pendulum", "--run-id", "bad-flags", "--out", o];
        args.extend_from_slice(extra);
        Command::new(bin("plant-sim")).args(&args).output().unwrap()
    };
    for (extra, flag) in [
        (&["--startup-timeout", "inf"][..], "--startup-timeout"),
        (
            &["--unresponsive-after", "1e30"][..],
            "--unresponsive-after",
        ),
    ] {
        let result = plant(extra);
        assert_eq!(result.status.code(), Some(2), "{}", stderr(&result));
        assert!(stderr(&result).contains(flag), "{}", stderr(&result));
    }
    let bad_id = Command::new(bin("plant-sim"))
        .args(["pendulum", "--run-id", "../x", "--out", o])
        .output()
        .unwrap();
    assert_eq!(bad_id.status.code(), Some(2));
    assert!(stderr(&bad_id).contains("--run-id"));
}

/// A passing lock-step run's folder, for forging its report.
fn passing_run(label: &str) -> (hil_tests::Scratch, Value) {
    let dir = scratch_dir(label);
    let run = run_hil(&[
        "run",
        "pendulum",
        "--lockstep",
        "--json",
        "--out",
        dir.join("run").to_str().unwrap(),
    ]);
    assert_eq!(run.status.code(), Some(0), "{}", stderr(&run));
    let report = serde_json::from_slice(&run.stdout).unwrap();
    (dir, report)
}

#[test]
fn check_rejudges_from_raw_figures_and_refuses_inconsistent_reports() {
    let (dir, report) = passing_run("forged");
    let run = dir.join("run");
    let path = run.join("report.json");
    let check = |report: &Value| {
        std::fs::write(&path, serde_json::to_string_pretty(report).unwrap()).unwrap();
        run_hil(&["check", run.to_str().unwrap()])
    };
    assert_eq!(check(&report).status.code(), Some(0));
    // A consumed delay of 1 s against an allowed 0.023 s, with the stored verdict left at pass.
    let mut forged = report.clone();
    forged["consumed_delay_s"] = 1.0.into();
    let result = check(&forged);
    assert_eq!(result.status.code(), Some(2));
    assert!(
        stderr(&result).contains("inconsistent report"),
        "{}",
        stderr(&result)
    );
    // An outcome claimed stabilized while its measure is far outside the tolerance.
    let mut forged = report.clone();
    forged["outcome"]["measure"] = serde_json::json!([1.0, 1.0]);
    let result = check(&forged);
    assert_eq!(result.status.code(), Some(2));
    assert!(
        stderr(&result).contains("outcome.stabilized"),
        "{}",
        stderr(&result)
    );
    // A host expectation no baseline backs (a lock-step run takes none).
    let mut forged = report.clone();
    forged["host_late_expected"] = 5.0.into();
    let result = check(&forged);
    assert_eq!(result.status.code(), Some(2));
    assert!(
        stderr(&result).contains("host_late_expected"),
        "{}",
        stderr(&result)
    );
    // The limits are the command line's or the documented defaults, never the report's: a
    // report whose own limit was raised, or lowered, is judged by the default.
    for stored in [1e-9, 1e9] {
        let mut moved = report.clone();
        moved["limits"]["max_fraction"] = stored.into();
        let result = check(&moved);
        assert_eq!(result.status.code(), Some(0), "{}", stderr(&result));
        let said = String::from_utf8_lossy(&result.stdout);
        assert!(said.contains("note: the run was judged with"), "{said}");
    }
    // A report whose raw delay eats the budget fails, whatever `pass` says. The run is
    // lock-step: its counted delay is the compute's p99.9 plus the link's p50.
    assert_eq!(report["mode"], "lockstep");
    let mut slow = report.clone();
    let p999 = 30_000_000u64;
    slow["latency_ns"]["compute"]["p999"] = p999.into();
    slow["latency_ns"]["compute"]["max"] = p999.into();
    let sampling = slow["sampling_delay_s"].as_f64().unwrap();
    let allowed = slow["budget"]["allowed_delay_s"].as_f64().unwrap();
    let link = slow["latency_ns"]["transport"]["p50"].as_f64().unwrap() * 1e-9;
    let counted = p999 as f64 * 1e-9 + link;
    let consumed = sampling + counted;
    slow["transport_delay_s"] = counted.into();
    slow["consumed_delay_s"] = consumed.into();
    slow["consumed_fraction"] = (consumed / allowed).into();
    slow["consumed_fraction_worst"] = (consumed / allowed).into();
    slow["remaining_margin_s"] = (allowed - consumed).into();
    // Consistent in itself, but not with the rows it claims to summarize: refused.
    let result = check(&slow);
    assert_eq!(result.status.code(), Some(2), "{}", stderr(&result));
    assert!(
        stderr(&result).contains("latency_ns.compute"),
        "{}",
        stderr(&result)
    );
    // Files of another run beside the report are refused.
    let mut other = report.clone();
    other["run_id"] = "someone-else".into();
    let result = check(&other);
    assert_eq!(result.status.code(), Some(2));
    assert!(
        stderr(&result).contains("another run"),
        "{}",
        stderr(&result)
    );
}

#[test]
fn ctrl_c_while_the_budget_is_computed_gives_an_interrupted_report() {
    let dir = scratch_dir("early-ctrl-c");
    let out = dir.join("run");
    let child = spawn_hil(&["run", "pendulum", "--out", out.to_str().unwrap()]);
    // hil is still loading or computing the budget (~0.5 s) and has no children yet.
    std::thread::sleep(Duration::from_millis(100));
    signal(child.id(), libc::SIGINT);
    let result = child.wait_with_output().unwrap();
    assert_eq!(result.status.code(), Some(130), "{}", stderr(&result));
    let report = read_json(&out.join("report.json"));
    assert_eq!(report["plant_exit"], "interrupted");
    assert_eq!(report["pass"], false);
}

#[test]
fn ctrl_c_during_the_host_baseline_starts_no_process_and_keeps_the_baseline() {
    let dir = scratch_dir("baseline-ctrl-c");
    let out = dir.join("run");
    let child = spawn_hil(&[
        "run",
        "pendulum",
        "--host-baseline",
        "30",
        "--out",
        out.to_str().unwrap(),
    ]);
    // The budget takes ~0.5 s (a few on a loaded host); then 30 s of baseline.
    std::thread::sleep(Duration::from_secs(6));
    let signalled = Instant::now();
    signal(child.id(), libc::SIGINT);
    let result = child.wait_with_output().unwrap();
    assert!(signalled.elapsed() < Duration::from_secs(5));
    assert_eq!(result.status.code(), Some(130), "{}", stderr(&result));
    assert!(!out.join("plant.json").exists(), "the plant was started");
    let report = read_json(&out.join("report.json"));
    assert_eq!(report["plant_exit"], "interrupted");
    assert_eq!(report["pass"], false);
    let wakeups = report["host_baseline"]["wakeups"].as_u64().unwrap();
    assert!(wakeups > 0 && wakeups < 30_000, "{wakeups} wake-ups");
    assert_eq!(
        report["budget"]["analytic_delay_margin_s"]
            .as_f64()
            .map(|m| (m * 1e6).round()),
        Some(22968.0)
    );
    // The report agrees with the files beside it: `hil check` judges it, a fail, not a mismatch.
    let checked = run_hil(&["check", out.to_str().unwrap()]);
    assert_eq!(checked.status.code(), Some(1), "{}", stderr(&checked));
}

#[test]
fn killing_hil_takes_its_children_with_it_and_the_next_run_starts_clean() {
    let dir = scratch_dir("hil-killed");
    let out = dir.join("run");
    let mut child = spawn_hil(&[
        "run",
        "pendulum",
        "--duration",
        "20",
        "--out",
        out.to_str().unwrap(),
    ]);
    let plant = wait_for_child(child.id(), "plant-sim", Duration::from_secs(20));
    let controller = wait_for_child(child.id(), "controller", Duration::from_secs(5));
    signal(child.id(), libc::SIGKILL);
    child.wait().unwrap();
    let start = Instant::now();
    while alive(plant) || alive(controller) {
        assert!(
            start.elapsed() < Duration::from_secs(5),
            "children outlived hil: plant {} controller {}",
            alive(plant),
            alive(controller)
        );
        std::thread::sleep(Duration::from_millis(10));
    }
    let next = run_hil(&[
        "run",
        "pendulum",
        "--lockstep",
        "--out",
        dir.join("next").to_str().unwrap(),
    ]);
    assert_eq!(next.status.code(), Some(0), "{}", stderr(&next));
}

#[test]
fn a_full_disk_gives_exit_3_and_never_a_zero_byte_report() {
    let dir = scratch_dir("full-disk");
    let mount = dir.join("tiny");
    std::fs::create_dir_all(&mount).unwrap();
    let mounted = Command::new("mount")
        .args(["-t", "tmpfs", "-o", "size=256k", "tmpfs"])
        .arg(&mount)
        .status()
        .expect("mount(8)");
    assert!(
        mounted.success(),
        "this test mounts a 256 KiB tmpfs (needs root)"
    );
    let out = mount.join("run");
    let result = run_hil(&[
        "run",
        "pendulum",
        "--lockstep",
        "--out",
        out.to_str().unwrap(),
    ]);
    let report = out.join("report.json");
    let report_size = std::fs::metadata(&report).map(|m| m.len());
    let _ = Command::new("umount").arg(&mount).status();
    assert_eq!(result.status.code(), Some(3), "{}", stderr(&result));
    assert!(
        report_size.is_err(),
        "no report.json at all, got {report_size:?}"
    );
}

/// Field `n` (1-based, as proc(5) counts) of /proc/PID/stat.
fn stat_field(pid: u32, n: usize) -> Option<i64> {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    let after_comm = &stat[stat.rfind(')')? + 2..];
    after_comm.split_whitespace().nth(n - 3)?.parse().ok()
}

#[test]
fn rt_priority_puts_both_processes_under_sched_fifo() {
    let dir = scratch_dir("rt-priority");
    let out = dir.join("run");
    let args = [
        "run",
        "pendulum",
        "--duration",
        "3",
        "--wake",
        "event",
        "--rt-priority",
        "7",
    ];
    let mut child = spawn_hil(&[&args[..], &["--out", out.to_str().unwrap()]].concat());
    let plant = wait_for_child(child.id(), "plant-sim", Duration::from_secs(20));
    let controller = wait_for_child(child.id(), "controller", Duration::from_secs(5));
    // The children set their policy first thing; give them a moment to start.
    std::thread::sleep(Duration::from_millis(300));
    for pid in [plant, controller] {
        // proc(5): field 40 rt_priority, field 41 policy (1 = SCHED_FIFO).
        assert_eq!(stat_field(pid, 41), Some(1), "policy of {pid}");
        assert_eq!(stat_field(pid, 40), Some(7), "priority of {pid}");
    }
    child.wait().unwrap();
    let config = read_json(&out.join("plant-config.json"));
    assert_eq!(config["rt_priority"], 7);
    assert_eq!(read_json(&out.join("report.json"))["rt_priority"], 7);
}
