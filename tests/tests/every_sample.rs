//! Every sample counts (issue 26), through the real binaries: a late, rejected or missed sample
//! carries the delay the plant lived with into the verdict, the clock starts on a closed loop,
//! a loss report is judged, and the stop does not grow with the run.

use std::path::Path;
use std::time::{Duration, Instant};

use hil_tests::{run_hil, run_real_time, scratch_dir, venv_python};
use serde_json::Value;

fn read_json(path: &Path) -> Value {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    serde_json::from_str(&text).unwrap()
}

fn text_of(out: &std::process::Output) -> String {
    String::from_utf8_lossy(&out.stdout).into_owned() + &String::from_utf8_lossy(&out.stderr)
}

/// A Python pole-placement controller (the pendulum's K for poles −10, −10) whose step runs
/// `body` first, with `k` the sample index and `t` its time.
fn python(dir: &Path, name: &str, body: &str) -> String {
    let script = dir.join(name);
    std::fs::write(
        &script,
        format!(
            "import math, sys, time\n\
             from fnn_hil_client import Link\n\
             calls = [0]\n\
             def step(x, xdot, x_ref, xdot_ref, t):\n\
             \x20   k = round(t * 1000)\n\
             \x20   calls[0] += 1\n\
             \x20   {body}\n\
             \x20   return [-(0.009032 * x[0] + 0.112587 * x[1])]\n\
             Link.from_env().serve(step)\n"
        ),
    )
    .unwrap();
    format!("{} {}", venv_python().display(), script.display())
}

/// `run pendulum FLAGS --allowed-delay 0.02 --controller-cmd CMD --out OUT`.
fn foreign<'a>(flags: &[&'a str], cmd: &'a str, out: &'a Path) -> Vec<&'a str> {
    let mut args = vec!["run", "pendulum"];
    args.extend_from_slice(flags);
    args.extend(["--allowed-delay", "0.02", "--controller-cmd", cmd]);
    args.extend(["--out", out.to_str().unwrap()]);
    args
}

/// A trajectory.csv's column names.
fn header_of(csv: &Path) -> Vec<String> {
    let text = std::fs::read_to_string(csv).unwrap();
    let header = text.lines().find(|l| !l.starts_with('#')).unwrap();
    header.split(',').map(String::from).collect()
}

/// The sum of one column of a trajectory.csv.
fn column_sum(csv: &Path, name: &str) -> u64 {
    let at = header_of(csv).iter().position(|c| c == name).unwrap();
    hil_tests::hil_rows(csv)
        .iter()
        .map(|row| row[at] as u64)
        .sum()
}

fn check(dir: &Path) -> (Option<i32>, String) {
    let out = run_hil(&["check", dir.to_str().unwrap()]);
    (out.status.code(), text_of(&out))
}

#[test]
fn a_controller_5_ms_late_every_100th_sample_carries_those_5_ms_into_the_verdict() {
    let dir = scratch_dir("every-late");
    let out = dir.join("run");
    let cmd = python(
        &dir,
        "late.py",
        "if k % 100 == 50 and calls[0] > 200: time.sleep(0.005)",
    );
    let result = run_real_time(&foreign(&["--duration", "3"], &cmd, &out));
    let text = text_of(&result);
    let report = read_json(&out.join("report.json"));
    let counted = report["transport_delay_s"].as_f64().unwrap();
    let answers = report["answer_latency_p999_s"].as_f64().unwrap();
    // Every 100th sample sleeps 5 ms: the samples behind it live with a command ~5 ms old.
    assert!(
        counted >= 0.004,
        "counted {counted} s, answers {answers} s: {text}"
    );
    assert!(answers < counted, "{text}");
    let misses = report["deadline_misses"].as_u64().unwrap();
    assert!(misses >= 29, "{text}");
    // Each sleep is longer than any sample's slack: its own sample's miss and those of the
    // samples published behind it (about 5 per sleep at 1 kHz) are the controller's compute,
    // and the host's share is the rest.
    let by_compute = report["misses_by_compute"].as_u64().unwrap();
    assert!(
        (25..=misses).contains(&by_compute) && by_compute >= 4 * 25,
        "{text}"
    );
    let host = report["host_late_expected"].as_f64().unwrap();
    assert_eq!(host, (misses - by_compute) as f64, "{text}");
    let rows: u64 = column_sum(&out.join("trajectory.csv"), "misses_by_compute");
    assert_eq!(rows, by_compute, "the rows carry the report's count");
    assert_eq!(
        report["latency_ns"]["applied"]["count"], report["samples"],
        "every sample's delay is in the histogram"
    );
    let consumed = report["consumed_delay_s"].as_f64().unwrap();
    assert!((consumed - (0.0005 + counted)).abs() < 1e-12, "{consumed}");
    let (code, text) = check(&out);
    assert!(code == Some(0) || code == Some(1), "{text}");
    // A report that puts every miss on the host, consistently with itself, is refused by the
    // rows and by plant.json, which count the controller's compute.
    let mut forged = report.clone();
    forged["misses_by_compute"] = 0.into();
    forged["host_late_expected"] = (misses as f64).into();
    let path = out.join("report.json");
    std::fs::write(&path, serde_json::to_string_pretty(&forged).unwrap()).unwrap();
    let (code, text) = check(&out);
    assert_eq!(code, Some(2), "{text}");
    assert!(text.contains("misses_by_compute is 0"), "{text}");
}

#[test]
fn nan_on_every_10th_sample_fails_the_gate_unless_loosened_and_the_report_says_so() {
    let dir = scratch_dir("every-nan");
    let cmd = python(&dir, "nan.py", "if k % 10 == 0: return [math.nan]");
    let run = |out: &Path, extra: &[&str]| {
        let mut args = foreign(&["--lockstep", "--duration", "2"], &cmd, out);
        args.extend_from_slice(extra);
        let result = run_hil(&args);
        (
            result.status.code(),
            text_of(&result),
            read_json(&out.join("report.json")),
        )
    };
    let (code, text, report) = run(&dir.join("strict"), &[]);
    assert_eq!(code, Some(1), "{text}");
    assert_eq!(report["rejected_commands"], 201, "{text}");
    let reasons = report["reasons"].to_string();
    assert!(
        reasons.contains("rejected") && reasons.contains("--max-rejected 0"),
        "{reasons}"
    );
    // A rejected sample lives with the previous command: h plus its latency.
    let applied = &report["latency_ns"]["applied"];
    assert!(applied["max"].as_u64().unwrap() >= 1_000_000, "{applied}");
    assert_eq!(report["open_loop"]["longest_samples"], 1);
    let (code, text) = check(&dir.join("strict"));
    assert_eq!(code, Some(1), "hil check judges it the same: {text}");

    let (code, text, report) = run(&dir.join("loose"), &["--max-rejected", "201"]);
    assert_eq!(code, Some(0), "{text}");
    assert!(report["limits_loosened"]
        .to_string()
        .contains("--max-rejected 201"));
    assert!(
        text.contains("limit loosened: --max-rejected 201"),
        "{text}"
    );
}

#[test]
fn a_controller_slow_to_start_is_warmed_up_before_t0_so_the_loop_is_closed_from_the_start() {
    let dir = scratch_dir("every-warmup");
    // The first answer takes 0.5 s (a controller still faulting its pages in).
    let cmd = python(&dir, "slow.py", "if calls[0] == 1: time.sleep(0.5)");
    let run = |out: &Path, warmup: &str| {
        // The open-loop gate at its default (the allowed delay), which run_real_time loosens.
        let flags = [
            "--duration",
            "3",
            "--warmup-periods",
            warmup,
            "--max-open-loop",
            "0.02",
        ];
        let result = run_real_time(&foreign(&flags, &cmd, out));
        (
            result.status.code(),
            text_of(&result),
            read_json(&out.join("report.json")),
        )
    };
    let (_, text, report) = run(&dir.join("warm"), "100");
    let w = &report["warmup"];
    assert_eq!(w["ready"], true, "{text}");
    assert!(w["samples"].as_u64().unwrap() >= 100 + 400, "{w}");
    assert!(w["wall_s"].as_f64().unwrap() >= 0.45, "{w}");
    // The controller's liveness is asked only after a missed answer: a check (about a 10 kHz
    // period of node listing) every 16 periods broke every streak at 10 kHz, so no 10 kHz run
    // could start.
    let missed = w["samples"].as_u64().unwrap() - w["answered_in_time"].as_u64().unwrap();
    assert!(w["liveness_checks"].as_u64().unwrap() <= missed, "{w}");
    let rows = hil_tests::hil_rows(&dir.join("warm/trajectory.csv"));
    assert_eq!(rows[0][7], 0.0, "sample 0 answered in time: {:?}", rows[0]);
    assert!(
        report["open_loop"]["longest_s"].as_f64().unwrap() < 0.02,
        "{text}"
    );
    assert!(dir.join("warm/warmup.csv").is_file());

    // Without the warm-up the first half second runs open: the gate says so. (On a loaded
    // host the silence can pass the 1 s unresponsive limit too: exit 4 then, still a failure.)
    let (code, text, report) = run(&dir.join("cold"), "0");
    assert!(matches!(code, Some(1) | Some(4)), "{text}");
    assert_eq!(report["pass"], false, "{text}");
    assert!(
        report["open_loop"]["longest_s"].as_f64().unwrap() >= 0.4,
        "{text}"
    );
    assert!(
        report["reasons"]
            .to_string()
            .contains("without a fresh command"),
        "{text}"
    );
}

#[test]
fn a_controller_that_never_answers_in_time_ends_the_run_as_never_ready_naming_how_far_it_got() {
    let dir = scratch_dir("every-never-ready");
    let out = dir.join("run");
    let cmd = python(&dir, "slow.py", "time.sleep(0.003)");
    let started = Instant::now();
    let result = run_hil(&foreign(&["--duration", "2"], &cmd, &out));
    let text = text_of(&result);
    assert_eq!(result.status.code(), Some(4), "{text}");
    assert!(started.elapsed() < Duration::from_secs(40), "{text}");
    let report = read_json(&out.join("report.json"));
    assert_eq!(report["plant_exit"], "controller-never-ready", "{text}");
    assert_eq!(report["samples"], 0);
    let failure = report["failure"].as_str().unwrap();
    assert!(
        failure.contains("warm-up samples answered in time"),
        "{failure}"
    );
    assert!(failure.contains("of the 100 asked for"), "{failure}");
}

fn n_unbounded(report: &Value) -> u64 {
    report["open_loop"]["unbounded"].as_u64().unwrap()
}

#[test]
fn a_sigkilled_controller_gives_a_loss_report_that_hil_check_judges_and_counts_whole() {
    let dir = scratch_dir("every-loss");
    let out = dir.join("run");
    let mut hil = std::process::Command::new(hil_tests::hil_bin())
        .args(["run", "pendulum", "--duration", "20", "--wake", "event"])
        .args(["--rt-priority", "10", "--out", out.to_str().unwrap()])
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let deadline = Instant::now() + Duration::from_secs(30);
    let pid = loop {
        if let Some(pid) = hil_tests::controller_pid(&out) {
            let rows = std::fs::read_to_string(out.join("trajectory.csv"))
                .map_or(0, |t| t.lines().count());
            if rows > 1000 {
                break pid;
            }
        }
        assert!(Instant::now() < deadline, "the run never got going");
        std::thread::sleep(Duration::from_millis(50));
    };
    // SAFETY: kill(2) on a pid read from /proc.
    unsafe { libc::kill(pid, libc::SIGKILL) };
    assert_eq!(hil.wait().unwrap().code(), Some(4));
    let report = read_json(&out.join("report.json"));
    assert_eq!(report["plant_exit"], "controller-lost");
    let n = |k: &str| report[k].as_u64().unwrap();
    assert_eq!(
        n("answered") + n("deadline_misses") + n("cut_short"),
        n("samples")
    );
    // The cut-short sample has no command. (So may row 0, when a loaded host makes the first
    // answer miss its deadline: no command came before it.)
    assert!(n_unbounded(&report) >= 1, "{}", report["open_loop"]);
    let rows = hil_tests::hil_rows(&out.join("trajectory.csv"));
    let last = rows.last().unwrap();
    let delay_at = header_of(&out.join("trajectory.csv"))
        .iter()
        .position(|c| c == "delay_ns")
        .unwrap();
    assert_eq!(last[delay_at], f64::INFINITY, "the cut-short row: {last:?}");
    let (code, text) = check(&out);
    assert_eq!(code, Some(1), "{text}");
    assert!(text.contains("did not complete"), "{text}");
    // A lost controller's run has no host share (report version 1). Given the plain
    // difference, the report is refused; unversioned, it is read by the rules of its time.
    assert_eq!(report["report_version"], 1);
    assert!(report["host_late_expected"].is_null(), "{report}");
    let mut forged = report.clone();
    forged["host_late_expected"] = ((n("deadline_misses") - n("misses_by_compute")) as f64).into();
    let write = |r: &Value| std::fs::write(out.join("report.json"), r.to_string()).unwrap();
    write(&forged);
    let (code, text) = check(&out);
    assert_eq!(code, Some(2), "{text}");
    assert!(text.contains("host_late_expected"), "{text}");
    forged.as_object_mut().unwrap().remove("report_version");
    write(&forged);
    assert_eq!(check(&out).0, Some(1));
}

#[test]
fn a_long_lockstep_run_stopped_by_sigterm_reports_in_under_2_s_with_compact_rows() {
    let dir = scratch_dir("every-stop");
    let out = dir.join("run");
    let mut hil = std::process::Command::new(hil_tests::hil_bin())
        .args(["run", "pendulum", "--lockstep", "--duration", "86400"])
        .args(["--out", out.to_str().unwrap()])
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let csv = out.join("trajectory.csv");
    let deadline = Instant::now() + Duration::from_secs(120);
    // Past the 16 MiB above which `hil run` reads the rows sparsely.
    while std::fs::metadata(&csv).map_or(0, |m| m.len()) < 20 << 20 {
        assert!(Instant::now() < deadline, "20 MB never written");
        std::thread::sleep(Duration::from_millis(100));
    }
    // SAFETY: kill(2) on our own child.
    unsafe { libc::kill(hil.id() as i32, libc::SIGTERM) };
    let stop = Instant::now();
    assert_eq!(hil.wait().unwrap().code(), Some(130));
    let took = stop.elapsed();
    assert!(took < Duration::from_secs(2), "the stop took {took:?}");
    let report = read_json(&out.join("report.json"));
    assert_eq!(report["plant_exit"], "interrupted");
    let samples = report["samples"].as_u64().unwrap();
    let bytes = std::fs::metadata(&csv).unwrap().len();
    assert!(bytes / samples < 140, "{} B a row", bytes / samples);
    let (code, text) = check(&out);
    assert_eq!(code, Some(1), "every row re-read and judged: {text}");
}

#[test]
fn rt_priority_and_cpus_reach_a_foreign_controller_and_the_report_says_what_it_got() {
    let dir = scratch_dir("every-foreign-rt");
    let out = dir.join("run");
    let cmd = python(&dir, "pp.py", "pass");
    let flags = [
        "--duration",
        "1",
        "--max-fraction",
        "1e6",
        "--wake",
        "event",
    ];
    let mut args = foreign(&flags, &cmd, &out);
    args.extend(["--rt-priority", "10", "--cpus", "0,1"]);
    let result = run_hil(&args);
    let text = text_of(&result);
    let report = read_json(&out.join("report.json"));
    let controller = &report["realtime"]["controller"];
    // SAFETY: geteuid takes no argument and cannot fail.
    let root = unsafe { libc::geteuid() } == 0;
    if root {
        assert_eq!(controller["rt_priority"], 10, "{text}");
        assert_eq!(controller["cpu"], 1, "{text}");
    } else {
        assert!(
            controller["refused"].to_string().contains("SCHED_FIFO"),
            "{text}"
        );
    }
}

/// `hil run pendulum --lockstep` with a Python client that first runs `patch`: the run must
/// fail at the handshake, well inside the startup timeout, naming both sides' values.
fn refused_at_the_handshake(label: &str, patch: &str, names: &[&str]) {
    let dir = scratch_dir(label);
    let script = dir.join("client.py");
    std::fs::write(
        &script,
        format!(
            "import ctypes, fnn_hil_client\n\
             from fnn_hil_client import Link\n\
             {patch}\n\
             Link.from_env().serve(lambda x, xdot, x_ref, xdot_ref, t: [0.0])\n"
        ),
    )
    .unwrap();
    let cmd = format!("{} {}", venv_python().display(), script.display());
    let out = dir.join("run");
    let started = Instant::now();
    let result = run_hil(&foreign(&["--lockstep", "--duration", "1"], &cmd, &out));
    let took = started.elapsed();
    let text = text_of(&result);
    assert_eq!(result.status.code(), Some(2), "{text}");
    // The startup timeout is 10 s; the declaration is read as soon as it exists.
    assert!(took < Duration::from_secs(5), "{took:?}: {text}");
    for name in names {
        assert!(text.contains(name), "{name} not in: {text}");
    }
}

#[test]
fn a_client_of_another_command_type_name_is_refused_at_once_naming_both() {
    refused_at_the_handshake(
        "every-type-name",
        "fnn_hil_client.Command.type_name = staticmethod(lambda: 'fnn_hil::Command.v2')",
        &[
            "command_type_name fnn_hil::Command.v2",
            "this plant fnn_hil::Command.v1",
        ],
    );
}

#[test]
fn a_client_whose_payload_class_lacks_type_name_is_refused_naming_the_class_name() {
    refused_at_the_handshake(
        "every-no-type-name",
        "del fnn_hil_client.PlantSample.type_name",
        &[
            "sample_type_name PlantSample",
            "this plant fnn_hil::PlantSample.v1",
        ],
    );
}

#[test]
fn a_client_of_another_payload_size_is_refused_naming_both_sizes() {
    refused_at_the_handshake(
        "every-size",
        "class Command(ctypes.Structure):\n\
         \x20   _fields_ = fnn_hil_client.Command._fields_ + [('extra', ctypes.c_uint64)]\n\
         \x20   type_name = staticmethod(lambda: 'fnn_hil::Command.v1')\n\
         fnn_hil_client.Command = Command",
        &["command_size 64, this plant 56"],
    );
}

#[test]
fn a_foreign_controller_that_ends_before_the_loop_begins_fails_the_run_at_once() {
    let dir = scratch_dir("every-ended-early");
    let out = dir.join("run");
    let started = Instant::now();
    let cmd = "echo 'cannot open my device' >&2; exit 3";
    let result = run_hil(&foreign(&["--duration", "1"], cmd, &out));
    let took = started.elapsed();
    let text = text_of(&result);
    assert_eq!(result.status.code(), Some(4), "{text}");
    assert!(took < Duration::from_secs(5), "{took:?}: {text}");
    let report = read_json(&out.join("report.json"));
    assert_eq!(report["plant_exit"], "controller-never-started");
    let failure = report["failure"].as_str().unwrap();
    assert!(
        failure.contains("ended (exit code 3) before the loop began"),
        "{failure}"
    );
    assert!(failure.contains("cannot open my device"), "{failure}");
}
