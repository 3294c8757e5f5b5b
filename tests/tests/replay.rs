//! `hil replay` through the real binaries: real-time runs (on a loaded host, with misses, late
//! and dropped commands, a live swap, sensor noise, FMU plants, zenoh) re-run in lock-step under
//! their recorded timing equal the recording bit for bit; a controller that is not
//! deterministic is named at its first differing sample; the what-ifs change what they say;
//! and every unusable run folder exits 2 naming what is wrong.

use std::path::Path;
use std::process::{Child, Command, Stdio};

use hil_tests::{run_hil, run_real_time, scratch_dir};

/// Two busy loops, one per core of the CI machine, for as long as the value lives.
struct BusyHost(Vec<Child>);

impl BusyHost {
    fn start() -> Self {
        let spin = || {
            Command::new("sh")
                .args(["-c", "while :; do :; done"])
                .stdout(Stdio::null())
                .spawn()
                .expect("start a busy loop")
        };
        Self(vec![spin(), spin()])
    }
}

impl Drop for BusyHost {
    fn drop(&mut self) {
        for c in &mut self.0 {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

fn json(path: &Path) -> serde_json::Value {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    serde_json::from_str(&text).unwrap()
}

/// trajectory.csv without its tag line (the run id differs by design).
fn rows_text(dir: &Path) -> String {
    let text = std::fs::read_to_string(dir.join("trajectory.csv")).unwrap();
    text.split_once('\n').unwrap().1.to_owned()
}

/// `hil replay RUN --out OUT EXTRA…`, with its exit code and replayed.json (if written).
fn replay(run: &Path, out: &Path, extra: &[&str]) -> (i32, Option<serde_json::Value>, String) {
    let mut args = vec![
        "replay",
        run.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ];
    args.extend(extra);
    let result = run_hil(&args);
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&result.stdout),
        String::from_utf8_lossy(&result.stderr)
    );
    let replayed = out.join("replayed.json");
    let replayed = replayed.is_file().then(|| json(&replayed));
    (result.status.code().unwrap_or(-1), replayed, text)
}

/// The replay exits 0, says it reproduced, and its rows are the recording's, byte for byte.
fn assert_reproduced(run: &Path, out: &Path) -> serde_json::Value {
    let (code, replayed, text) = replay(run, out, &[]);
    assert_eq!(code, 0, "{text}");
    assert!(text.contains("REPRODUCED"), "{text}");
    let replayed = replayed.expect("replayed.json");
    assert_eq!(replayed["reproduced"], true, "{replayed}");
    assert!(replayed["first_difference"].is_null(), "{replayed}");
    assert_eq!(rows_text(run), rows_text(out), "rows differ");
    let (recorded, again) = (
        json(&run.join("report.json")),
        json(&out.join("report.json")),
    );
    assert_eq!(again["mode"], "replay");
    for key in [
        "deadline_misses",
        "late_commands",
        "consumed_fraction",
        "pass",
        "outcome",
    ] {
        assert_eq!(recorded[key], again[key], "{key}");
    }
    recorded
}

#[test]
fn a_real_time_run_on_a_loaded_host_with_misses_a_swap_and_sensor_noise_replays_bit_for_bit() {
    let dir = scratch_dir("replay-loaded");
    let (run, out) = (dir.join("run"), dir.join("replay"));
    let recorded = {
        let _busy = BusyHost::start();
        // Commands held back up to 1.2 periods: some arrive late, some are dropped.
        let result = run_real_time(&[
            "run",
            "rig",
            "--duration",
            "4",
            "--swap-at",
            "2",
            "--swap-to",
            "rig-fmu",
            "--jitter-delay",
            "0.0012",
            "--drop",
            "0.02",
            "--fault-seed",
            "7",
            "--out",
            run.to_str().unwrap(),
        ]);
        assert!(run.join("trajectory.csv").is_file(), "{result:?}");
        json(&run.join("report.json"))
    };
    assert!(
        recorded["deadline_misses"].as_u64().unwrap() > 0,
        "{recorded}"
    );
    assert!(
        recorded["late_commands"].as_u64().unwrap() > 0,
        "{recorded}"
    );
    assert!(recorded["swap"]["at_s"].as_f64().is_some(), "{recorded}");
    let record = json(&run.join("replay.json"));
    assert_eq!(record["replay_format"], 1);
    assert!(record["sensor_seed"].as_u64().is_some(), "{record}");
    assert_eq!(
        record["files"].as_array().unwrap().len(),
        1,
        "the swap's FMU"
    );
    assert_reproduced(&run, &out);
}

#[test]
fn an_fmu_plant_over_zenoh_with_drops_replays_bit_for_bit() {
    let dir = scratch_dir("replay-zenoh");
    let (run, out) = (dir.join("run"), dir.join("replay"));
    run_real_time(&[
        "run",
        "pendulum-fmu",
        "--duration",
        "3",
        "--transport",
        "zenoh",
        "--drop",
        "0.05",
        "--out",
        run.to_str().unwrap(),
    ]);
    let recorded = assert_reproduced(&run, &out);
    assert!(
        recorded["link_faults"]["dropped"].as_u64().unwrap() > 0,
        "{recorded}"
    );
    assert_eq!(
        json(&out.join("plant-config.json"))["net"],
        serde_json::Value::Null
    );
    let record = json(&run.join("replay.json"));
    assert!(record["files"][0]["path"]
        .as_str()
        .unwrap()
        .ends_with("pendulum-fmi2.fmu"));
}

#[test]
fn a_model_exchange_fmu_plant_replays_bit_for_bit() {
    let dir = scratch_dir("replay-me");
    let scenario = dir.join("pendulum-me.toml");
    let text = hil_tests::builtin_text("pendulum-fmu").replace(
        "twin = \"pendulum\"",
        "twin = \"pendulum\"\ninterface = \"model-exchange\"",
    );
    std::fs::write(&scenario, text).unwrap();
    let (run, out) = (dir.join("run"), dir.join("replay"));
    run_real_time(&[
        "run",
        scenario.to_str().unwrap(),
        "--duration",
        "3",
        "--out",
        run.to_str().unwrap(),
    ]);
    assert!(json(&run.join("report.json"))["plant"]
        .as_str()
        .unwrap()
        .contains("Model Exchange"));
    assert_reproduced(&run, &out);
    // The scenario file is the user's: changed after the run, the replay refuses it.
    std::fs::write(
        &scenario,
        std::fs::read_to_string(&scenario).unwrap() + "\n",
    )
    .unwrap();
    let (code, _, text) = replay(&run, &dir.join("again"), &[]);
    assert_eq!(code, 2, "{text}");
    assert!(
        text.contains("pendulum-me.toml: changed since the run"),
        "{text}"
    );
}

#[test]
fn a_foreign_controller_replays_when_deterministic_and_is_named_at_its_first_difference_when_not() {
    let dir = scratch_dir("replay-foreign");
    for (label, extra) in [("plain", ""), ("noisy", "--noise 1e-3")] {
        let run = dir.join(label);
        let cmd = hil_tests::python_pole_placement(-10.0, extra);
        run_real_time(&[
            "run",
            "pendulum",
            "--duration",
            "2",
            "--controller-cmd",
            &cmd,
            "--allowed-delay",
            "0.02",
            "--out",
            run.to_str().unwrap(),
        ]);
        assert!(run.join("trajectory.csv").is_file());
    }
    assert_reproduced(&dir.join("plain"), &dir.join("plain-replay"));
    let (code, replayed, text) = replay(&dir.join("noisy"), &dir.join("noisy-replay"), &[]);
    assert_eq!(code, 1, "{text}");
    assert!(text.contains("DIVERGED: first at sample"), "{text}");
    let replayed = replayed.unwrap();
    let d = &replayed["first_difference"];
    assert_eq!(replayed["reproduced"], false);
    // The random term shows in the first command that acted, not before.
    assert_eq!(d["column"], "u_command", "{d}");
    let difference = d["difference"].as_f64().unwrap();
    assert!(difference > 0.0 && difference <= 2e-3, "{d}");
}

#[test]
fn what_if_scale_one_is_the_plain_replay_and_a_delay_at_the_simulated_maximum_fails() {
    let dir = scratch_dir("replay-what-if");
    let run = dir.join("run");
    run_real_time(&["run", "pendulum", "--out", run.to_str().unwrap()]);
    let recorded = json(&run.join("report.json"));
    assert_eq!(recorded["pass"], true, "{recorded}");
    let (code, replayed, text) = replay(&run, &dir.join("scale-1"), &["--scale-latency", "1"]);
    assert_eq!(
        (code, &replayed.unwrap()["reproduced"]),
        (0, &true.into()),
        "{text}"
    );
    let simulated_max = recorded["budget"]["simulated_max_delay_s"]
        .as_f64()
        .unwrap();
    let what_if = |label: &str, delay: f64| {
        let out = dir.join(label);
        let (code, replayed, text) = replay(&run, &out, &["--add-delay", &delay.to_string()]);
        let replayed = replayed.unwrap_or_else(|| panic!("{text}"));
        assert!(
            replayed["changes"][0].as_str().unwrap().contains("later"),
            "{replayed}"
        );
        (code, replayed, json(&out.join("report.json")))
    };
    let (code, half, report) = what_if("half", 0.5 * simulated_max);
    assert_eq!((code, &half["replayed_pass"]), (0, &true.into()), "{half}");
    assert_eq!(report["inject_delay_s"], 0.5 * simulated_max);
    let (code, at_max, report) = what_if("at-max", simulated_max);
    assert_eq!(
        (code, &at_max["replayed_pass"]),
        (1, &false.into()),
        "{at_max}"
    );
    assert!(
        report["consumed_fraction"].as_f64().unwrap() > 0.9,
        "{report}"
    );
    assert!(at_max["first_difference"]["column"].is_string(), "{at_max}");
    // Twice the latency: the recorded answers' latencies double in the replay's histograms.
    let (_, doubled, _) = replay(&run, &dir.join("scale-2"), &["--scale-latency", "2"]);
    let doubled_p50 = json(&dir.join("scale-2/report.json"))["latency_ns"]["total"]["p50"]
        .as_f64()
        .unwrap();
    let p50 = recorded["latency_ns"]["total"]["p50"].as_f64().unwrap();
    assert!(
        (doubled_p50 / p50 - 2.0).abs() < 0.01,
        "{p50} -> {doubled_p50}"
    );
    assert_eq!(doubled.unwrap()["changes"][0], "every latency × 2");
    // Extra drops: drawn from the seed, so the same seed gives the same run.
    let drops = |label: &str| {
        let out = dir.join(label);
        let (_, replayed, text) = replay(&run, &out, &["--drop-extra", "0.3", "--seed", "3"]);
        let replayed = replayed.unwrap_or_else(|| panic!("{text}"));
        assert_eq!(
            replayed["changes"][0],
            "each arrived command lost with p = 0.3 (seed 3)"
        );
        let report = json(&out.join("report.json"));
        (rows_text(&out), report["deadline_misses"].as_u64().unwrap())
    };
    let (rows_a, misses_a) = drops("drops-a");
    let (rows_b, misses_b) = drops("drops-b");
    assert_eq!((rows_a, misses_a), (rows_b, misses_b));
    let answered = recorded["answered"].as_u64().unwrap();
    let recorded_misses = recorded["deadline_misses"].as_u64().unwrap();
    let extra = (misses_a - recorded_misses) as f64 / answered as f64;
    assert!(
        (extra - 0.3).abs() < 0.03,
        "{extra} of the answered commands lost"
    );
}

/// The outcome ratio a report's measure gives (what `hil sweep --measure outcome` reports).
fn outcome_ratio(report: &serde_json::Value) -> f64 {
    let o = &report["outcome"];
    let ratio = |i: usize| o["measure"][i].as_f64().unwrap() / o["scale"][i].as_f64().unwrap();
    let n = o["measure"].as_array().unwrap().len();
    (0..n).map(ratio).fold(f64::NEG_INFINITY, f64::max) / o["tolerance"].as_f64().unwrap()
}

#[test]
fn a_robustness_map_takes_a_recorded_runs_timing_as_its_delay_model() {
    let dir = scratch_dir("replay-sweep");
    let run = dir.join("run");
    run_real_time(&["run", "pendulum", "--out", run.to_str().unwrap()]);
    let recorded = outcome_ratio(&json(&run.join("report.json")));
    let sweep = |label: &str, extra: &[&str]| {
        let out = dir.join(label);
        let mut args = vec![
            "sweep",
            "pendulum",
            "--vary",
            "plant.b=2214.3",
            "--measure",
            "outcome",
        ];
        args.extend(["--json", "--out", out.to_str().unwrap()]);
        args.extend(extra);
        let result = run_hil(&args);
        assert_eq!(result.status.code(), Some(0), "{result:?}");
        let report: serde_json::Value = serde_json::from_slice(&result.stdout).unwrap();
        report["points"][0]["outcome_ratio"].as_f64().unwrap()
    };
    // The scenario's own point under the recorded timing is the recorded run, offline.
    let timed = sweep("timed", &["--timing-from", run.to_str().unwrap()]);
    assert!(
        (timed - recorded).abs() <= 1e-9 * recorded,
        "{timed} vs {recorded}"
    );
    let untimed = sweep("untimed", &[]);
    assert!(
        (untimed - recorded).abs() > 1e-6 * recorded,
        "{untimed} vs {recorded}"
    );
    let definition = json(&dir.join("timed/sweep-definition.json"));
    assert_eq!(definition["timing_from"]["run_dir"], run.to_str().unwrap());
    let refused = run_hil(&[
        "sweep",
        "pendulum",
        "--vary",
        "plant.b=2214.3",
        "--timing-from",
        run.to_str().unwrap(),
        "--out",
        dir.join("max").to_str().unwrap(),
    ]);
    assert_eq!(refused.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&refused.stderr).contains("needs --measure outcome"));
}

#[test]
#[allow(
    clippy::too_many_lines,
    reason = "an end-to-end scenario read top to bottom: each step's assertion beside the step"
)]
fn an_unusable_run_folder_or_flag_exits_2_naming_it() {
    let dir = scratch_dir("replay-bad");
    let run = dir.join("run");
    run_real_time(&[
        "run",
        "rig",
        "--duration",
        "1",
        "--out",
        run.to_str().unwrap(),
    ]);
    let copy = |label: &str| {
        let to = dir.join(label);
        std::fs::create_dir_all(&to).unwrap();
        for entry in std::fs::read_dir(&run).unwrap() {
            let entry = entry.unwrap();
            std::fs::copy(entry.path(), to.join(entry.file_name())).unwrap();
        }
        to
    };
    let refused = |folder: &Path, extra: &[&str], expected: &str| {
        let out = dir.join(format!(
            "out-{}",
            folder.file_name().unwrap().to_string_lossy()
        ));
        let (code, _, text) = replay(folder, &out, extra);
        assert_eq!(code, 2, "{expected}: {text}");
        assert!(text.contains(expected), "expected `{expected}` in {text}");
    };
    let edit = |folder: &Path, file: &str, from: &str, to: &str| {
        let path = folder.join(file);
        let text = std::fs::read_to_string(&path).unwrap();
        assert!(text.contains(from), "{file}: {from}");
        std::fs::write(&path, text.replacen(from, to, 1)).unwrap();
    };
    let older = copy("older");
    std::fs::remove_file(older.join("replay.json")).unwrap();
    refused(&older, &[], "replay.json: missing");
    let skips_unknown = copy("skips-unknown");
    std::fs::remove_file(skips_unknown.join("unanswered.csv")).unwrap();
    refused(&skips_unknown, &[], "unanswered.csv: No such file");
    let other = copy("other");
    edit(
        &other,
        "replay.json",
        "\"replay_format\": 1",
        "\"replay_format\": 99",
    );
    refused(&other, &[], "replay format 99, this hil replays format 1");
    let truncated = copy("truncated");
    let text = std::fs::read_to_string(truncated.join("trajectory.csv")).unwrap();
    let cut: Vec<&str> = text.lines().collect();
    std::fs::write(
        truncated.join("trajectory.csv"),
        cut[..cut.len() - 10].join("\n") + "\n",
    )
    .unwrap();
    refused(&truncated, &[], "trajectory.csv: truncated");
    let seedless = copy("seedless");
    let record = std::fs::read_to_string(seedless.join("replay.json")).unwrap();
    let seed = json(&seedless.join("replay.json"))["sensor_seed"].to_string();
    std::fs::write(
        seedless.join("replay.json"),
        record.replace(&format!("\"sensor_seed\": {seed}"), "\"sensor_seed\": null"),
    )
    .unwrap();
    refused(&seedless, &[], "names no sensor_seed");
    let busy_out = dir.join("out-busy");
    std::fs::create_dir_all(&busy_out).unwrap();
    std::fs::write(busy_out.join("keep.txt"), "mine").unwrap();
    let (code, _, text) = replay(&run, &busy_out, &[]);
    assert_eq!(code, 2, "{text}");
    assert!(text.contains("not empty"), "{text}");
    assert_eq!(
        std::fs::read_to_string(busy_out.join("keep.txt")).unwrap(),
        "mine"
    );
    refused(
        &run,
        &["--scale-latency", "NaN"],
        "--scale-latency: expected 0 to 1000",
    );
    refused(
        &run,
        &["--drop-extra", "1.5"],
        "--drop-extra: expected 0 to 1",
    );
}

#[test]
fn an_interrupted_run_replays_up_to_its_stop_and_its_controller_ends_cleanly() {
    let dir = scratch_dir("replay-interrupted");
    let (run, out) = (dir.join("run"), dir.join("replay"));
    let mut hil = Command::new(hil_tests::hil_bin())
        .args([
            "run",
            "pendulum",
            "--wake",
            "event",
            "--warmup-periods",
            "0",
            "--out",
            run.to_str().unwrap(),
        ])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    // Stopped once the loop runs (a loaded host can spend seconds in the warm-up before t = 0).
    let started = std::time::Instant::now();
    let rows =
        || std::fs::read_to_string(run.join("trajectory.csv")).map_or(0, |t| t.lines().count());
    while rows() < 500 && started.elapsed().as_secs() < 60 {
        std::thread::sleep(std::time::Duration::from_millis(50));
    }
    std::thread::sleep(std::time::Duration::from_millis(500));
    // SAFETY: kill(2) on our own child.
    unsafe { libc::kill(hil.id() as i32, libc::SIGINT) };
    assert_eq!(hil.wait().unwrap().code(), Some(130));
    let recorded = json(&run.join("plant.json"));
    assert_eq!(recorded["exit"], "interrupted");
    // The rows agree with the report (a late answer to the last sample leaves it cut short):
    // `hil check` judges the run, FAIL (1), rather than refusing the folder (2).
    let check = Command::new(hil_tests::hil_bin())
        .args(["check", run.to_str().unwrap()])
        .output()
        .unwrap();
    assert_eq!(check.status.code(), Some(1), "{check:?}");
    // Stopped inside a sample's wait, that sample is cut short (no miss); the replay ends there too.
    let replayed = assert_reproduced(&run, &out);
    assert!(replayed["samples"].as_u64().unwrap() < 10_000);
    // The replay's controller saw the end and exited 0, though it skipped the run's last samples.
    let report = json(&out.join("report.json"));
    assert_eq!(report["controller_exit_code"], 0, "{report}");
}
