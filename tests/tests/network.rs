//! The loop over zenoh (issue 13) on one host: lock-step and real time through loopback TCP,
//! the injected network faults on both transports, and a killed controller.

use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use hil_tests::{hil_bin, ok_json, run_hil, scratch_dir};

fn run(args: &[&str], out: &Path) -> std::process::Output {
    let mut all = vec!["run"];
    all.extend_from_slice(args);
    all.extend_from_slice(&["--json", "--out", out.to_str().unwrap()]);
    run_hil(&all)
}

/// `hil run ARGS --json --out OUT` in real time, through `hil_tests::run_real_time`.
fn realtime(args: &[&str], out: &Path) -> std::process::Output {
    let mut all = vec!["run"];
    all.extend_from_slice(args);
    all.extend_from_slice(&["--json", "--out", out.to_str().unwrap()]);
    hil_tests::run_real_time(&all)
}

#[test]
fn the_pendulum_balances_over_zenoh_in_lockstep_and_the_report_names_the_link() {
    let dir = scratch_dir("zenoh-lockstep");
    let out = dir.join("run");
    let r = ok_json(&run(
        &["pendulum", "--lockstep", "--transport", "zenoh"],
        &out,
    ));
    assert_eq!(r["pass"], true, "{r}");
    assert_eq!(r["outcome"]["stabilized"], true);
    assert_eq!(r["transport"]["kind"], "zenoh");
    let endpoint = r["transport"]["endpoints"][0].as_str().unwrap();
    assert!(endpoint.starts_with("listen tcp/127.0.0.1:"), "{endpoint}");
    assert!(
        r["transport_warning"].is_null(),
        "loopback needs no credentials"
    );
    assert_eq!(r["deadline_misses"], 0);
    // The same run over iceoryx2, bit for bit: the transport changes no sample.
    let ipc = dir.join("ipc");
    let ri = ok_json(&run(&["pendulum", "--lockstep"], &ipc));
    assert_eq!(ri["transport"]["kind"], "iceoryx2");
    let states = |d: &Path| -> Vec<Vec<f64>> {
        hil_tests::hil_rows(&d.join("trajectory.csv"))
            .iter()
            .map(|r| r[..3].to_vec())
            .collect()
    };
    assert_eq!(states(&out), states(&ipc));
}

#[test]
fn a_real_time_run_over_zenoh_passes_and_counts_the_networks_share() {
    let dir = scratch_dir("zenoh-realtime");
    let out = dir.join("run");
    // Real time as the project's real-time tests run: event wake-up (zenoh's threads need the
    // cores a spinning controller would take), SCHED_FIFO, the gate opened and judged below.
    let result = realtime(
        &["pendulum", "--transport", "zenoh", "--duration", "10"],
        &out,
    );
    let r: serde_json::Value = serde_json::from_slice(&result.stdout).unwrap();
    assert_eq!(r["outcome"]["stabilized"], true, "{r}");
    // The transport share is everything but the controller's compute: the network is in it.
    let total = r["latency_ns"]["total"]["p50"].as_f64().unwrap();
    let transport = r["latency_ns"]["transport"]["p50"].as_f64().unwrap();
    let compute = r["latency_ns"]["compute"]["p50"].as_f64().unwrap();
    assert!(
        transport > 0.9 * total && compute < 0.1 * total,
        "{total} {transport} {compute}"
    );
    // The gate is open (run_real_time); a loaded host's stalls can pass 100 % here.
    let fraction = r["consumed_fraction"].as_f64().unwrap();
    assert!(fraction.is_finite() && fraction > 0.0, "{fraction}");
}

#[test]
fn dropped_commands_are_the_misses_exactly_and_the_loop_still_balances() {
    let dir = scratch_dir("zenoh-drop");
    for transport in ["zenoh", "iceoryx2"] {
        let out = dir.join(transport);
        let args = [
            "pendulum",
            "--lockstep",
            "--transport",
            transport,
            "--drop",
            "0.05",
            "--fault-seed",
            "7",
        ];
        let r = ok_json(&run(&args, &out));
        let dropped = r["link_faults"]["dropped"].as_u64().unwrap();
        assert_eq!(
            r["deadline_misses"].as_u64().unwrap(),
            dropped,
            "{transport}"
        );
        // 5 % of 10 001 samples, seeded: the same count on both transports.
        assert!((400..600).contains(&dropped), "{transport}: {dropped}");
        assert_eq!(r["outcome"]["stabilized"], true, "{transport}: {r}");
        let allowed = r["budget"]["allowed_delay_s"].as_f64().unwrap();
        assert!(
            (allowed - 0.022968).abs() < 1e-6,
            "the budget is shown: {allowed}"
        );
    }
    let count = |t: &str| {
        let text = std::fs::read_to_string(dir.join(t).join("report.json")).unwrap();
        let r: serde_json::Value = serde_json::from_str(&text).unwrap();
        r["link_faults"]["dropped"].as_u64().unwrap()
    };
    assert_eq!(count("zenoh"), count("iceoryx2"));
}

#[test]
fn an_outage_shorter_than_the_unresponsive_limit_is_counted_as_misses_and_the_run_goes_on() {
    let dir = scratch_dir("zenoh-outage");
    let out = dir.join("run");
    let args = [
        "pendulum",
        "--transport",
        "zenoh",
        "--duration",
        "6",
        "--outage",
        "3.0:0.05",
    ];
    let result = realtime(&args, &out);
    let r: serde_json::Value = serde_json::from_slice(&result.stdout).unwrap();
    assert_eq!(r["plant_exit"], "completed", "{r}");
    // Every one of the 50 samples in [3.0, 3.05) s is a miss: lost by the outage when its
    // command came, missed anyway when the host held it back.
    let rows = hil_tests::hil_rows(&out.join("trajectory.csv"));
    let in_window: Vec<&Vec<f64>> = rows
        .iter()
        .filter(|r| r[0] >= 3.0 && r[0] < 3.05 - 1e-9)
        .collect();
    assert_eq!(in_window.len(), 50);
    assert!(
        in_window.iter().all(|r| r[7] == 1.0),
        "a sample in the outage was answered"
    );
    // How many of those had a command arriving to lose depends on the host.
    let lost = r["link_faults"]["lost_in_outage"].as_u64().unwrap();
    assert!((1..=50).contains(&lost), "{lost} lost in the outage");
    assert!(r["deadline_misses"].as_u64().unwrap() >= 50);
    assert_eq!(r["outcome"]["stabilized"], true, "{r}");
}

#[test]
fn a_killed_zenoh_controller_is_detected_and_the_recordings_are_flushed() {
    let dir = scratch_dir("zenoh-kill");
    let out = dir.join("run");
    let endpoint = hil_net::loopback_endpoint().unwrap();
    let hil = Command::new(hil_bin())
        .args([
            "run",
            "pendulum",
            "--transport",
            "zenoh",
            "--listen",
            &endpoint,
        ])
        .args(["--duration", "30", "--wake", "event", "--rt-priority", "10"])
        .args(["--json", "--out", out.to_str().unwrap()])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // Wait for the controller process of this run, then SIGKILL it.
    let started = Instant::now();
    let pid = loop {
        let found = hil_tests::controller_pid(&out);
        if let Some(pid) = found {
            break pid;
        }
        assert!(started.elapsed() < Duration::from_secs(10), "no controller");
        std::thread::sleep(Duration::from_millis(50));
    };
    // Let it run a second of samples, then SIGKILL it.
    let csv = out.join("trajectory.csv");
    while std::fs::read_to_string(&csv).map_or(0, |t| t.lines().count()) < 1000 {
        assert!(started.elapsed() < Duration::from_secs(20), "no samples");
        std::thread::sleep(Duration::from_millis(20));
    }
    // SAFETY: kill(2) on the controller's pid.
    unsafe { libc::kill(pid, libc::SIGKILL) };
    let output = hil.wait_with_output().unwrap();
    let r = hil_tests::json_exiting(&output, 4);
    assert_eq!(r["plant_exit"], "controller-lost", "{r}");
    let rows = hil_tests::hil_rows(&out.join("trajectory.csv")).len();
    assert!(rows >= 998, "{rows} rows flushed");
}

#[test]
fn a_python_controller_over_zenoh_balances_the_pendulum() {
    let dir = scratch_dir("zenoh-python");
    let out = dir.join("run");
    let python = hil_tests::venv_python();
    let script = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../controller/python/examples/pole_placement.py");
    let cmd = format!(
        "{} {} --a 149.3003 --b 2214.3 --poles=-10,-10",
        python.display(),
        script.display()
    );
    let args = [
        "pendulum",
        "--lockstep",
        "--transport",
        "zenoh",
        "--controller-cmd",
        &cmd,
        "--allowed-delay",
        "0.05",
    ];
    let r = ok_json(&run(&args, &out));
    assert_eq!(r["pass"], true, "{r}");
    assert_eq!(r["transport"]["kind"], "zenoh");
    assert_eq!(r["answered"], r["samples"]);
    let log = std::fs::read_to_string(out.join("controller.log")).unwrap();
    assert!(log.contains("answered 10001 samples"), "{log}");
}

#[test]
fn user_password_authentication_lets_the_right_peer_in_and_no_other() {
    let dir = scratch_dir("zenoh-usrpwd");
    let dictionary = dir.join("users.txt");
    std::fs::write(&dictionary, "bench:secret\n").unwrap();
    let dict = dictionary.to_str().unwrap();
    let out = dir.join("run");
    let creds = [
        "--user",
        "bench",
        "--password",
        "secret",
        "--user-dictionary",
        dict,
    ];
    let mut args = vec!["pendulum", "--lockstep", "--transport", "zenoh"];
    args.extend_from_slice(&creds);
    let r = ok_json(&run(&args, &out));
    assert_eq!(r["pass"], true, "{r}");
    assert_eq!(r["transport"]["authenticated"], true);
    // A plant waiting for its controller, and a peer with the wrong password: it never gets a
    // session, so the plant sees no controller.
    let endpoint = hil_net::loopback_endpoint().unwrap();
    let plant_out = dir.join("plant");
    let plant = Command::new(hil_tests::bin("plant-sim"))
        .args([
            "pendulum",
            "--run-id",
            "usrpwd-1",
            "--lockstep",
            "--startup-timeout",
            "3",
        ])
        .args(["--out", plant_out.to_str().unwrap(), "--transport", "zenoh"])
        .args(["--listen", &endpoint])
        .args(creds)
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_millis(300));
    let rogue = Command::new(hil_tests::bin("controller"))
        .args([
            "--config",
            out.join("controller-config.json").to_str().unwrap(),
        ])
        .args([
            "--run-id",
            "usrpwd-1",
            "--startup-timeout",
            "2",
            "--transport",
            "zenoh",
        ])
        .args([
            "--connect",
            &endpoint,
            "--user",
            "bench",
            "--password",
            "guess",
        ])
        .output()
        .unwrap();
    hil_tests::assert_exit(&rogue, 4);
    let plant = plant.wait_with_output().unwrap();
    assert_eq!(plant.status.code(), Some(4), "the plant saw no controller");
    let stderr = String::from_utf8_lossy(&plant.stderr);
    assert!(stderr.contains("never started"), "{stderr}");
    assert!(
        stderr.contains("Invalid password"),
        "each refused attempt is logged: {stderr}"
    );
}

#[test]
fn hil_run_waits_for_a_controller_started_by_hand() {
    let dir = scratch_dir("zenoh-remote");
    let out = dir.join("run");
    let endpoint = hil_net::loopback_endpoint().unwrap();
    let hil = Command::new(hil_bin())
        .args(["run", "pendulum", "--lockstep", "--transport", "zenoh"])
        .args(["--listen", &endpoint, "--controller", "remote"])
        .args(["--json", "--out", out.to_str().unwrap()])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let config = out.join("controller-config.json");
    let started = Instant::now();
    while !config.is_file() {
        assert!(
            started.elapsed() < Duration::from_secs(10),
            "no configuration"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    std::thread::sleep(Duration::from_millis(500));
    let text = std::fs::read_to_string(&config).unwrap();
    let process: serde_json::Value = serde_json::from_str(&text).unwrap();
    let run_id = process["process"]["run_id"].as_str().unwrap().to_owned();
    // By hand, as the printed line says.
    let controller = Command::new(hil_tests::bin("controller"))
        .args(["--config", config.to_str().unwrap(), "--run-id", &run_id])
        .args(["--report", out.join("controller.json").to_str().unwrap()])
        .args(["--transport", "zenoh", "--connect", &endpoint])
        .output()
        .unwrap();
    hil_tests::assert_exit(&controller, 0);
    let output = hil.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(
        stderr.contains("on its host run: controller --config"),
        "{stderr}"
    );
    let r: serde_json::Value = serde_json::from_slice(&output.stdout).unwrap();
    assert_eq!(r["pass"], true, "{r}");
    assert_eq!(r["outcome"]["stabilized"], true);
}

#[test]
fn a_jitter_delay_holds_each_command_back() {
    let dir = scratch_dir("zenoh-jitter");
    let out = dir.join("jitter");
    // 2 s is too short to settle (exit 1); the latencies are what matter here.
    let args = [
        "pendulum",
        "--lockstep",
        "--transport",
        "zenoh",
        "--duration",
        "2",
        "--jitter-delay",
        "0.002",
    ];
    let r: serde_json::Value = serde_json::from_slice(&run(&args, &out).stdout).unwrap();
    assert_eq!(r["link_faults"]["delayed"], r["samples"], "{r}");
    // Each command is held back by a draw from [0, 2 ms] (seeded): half of them by over 1 ms,
    // one in a hundred by over 1.98 ms. A delay only adds, so these bounds hold on a busy host.
    let total = |q: &str| r["latency_ns"]["total"][q].as_f64().unwrap() * 1e-9;
    assert!(total("p50") >= 0.0009, "p50 {} s", total("p50"));
    assert!(total("p99") >= 0.0019, "p99 {} s", total("p99"));
    assert_eq!(r["deadline_misses"], 0, "lock-step waits for each");
}

#[test]
fn sweep_delay_over_zenoh_brackets_the_thesis_margin() {
    let dir = scratch_dir("zenoh-sweep");
    let sweep = run_hil(&[
        "sweep-delay",
        "pendulum",
        "--lockstep",
        "--transport",
        "zenoh",
        // Event wake-ups: a spinning controller starves zenoh's threads on a loaded 2-core
        // host (195 s against 15 s alone, measured with a release build running).
        "--wake",
        "event",
        "--horizon",
        "30",
        "--tolerance",
        "2e-3",
        "--json",
        "--out",
        dir.join("sweep").to_str().unwrap(),
    ]);
    let s = ok_json(&sweep);
    let stable = s["hil_max_delay_s"].as_f64().unwrap();
    let unstable = s["hil_first_unstable_s"].as_f64().unwrap();
    // The thesis: stable at 0.022 s, unstable at 0.023 s.
    assert!(
        (0.020..0.023).contains(&stable) && unstable > stable && unstable <= 0.0245,
        "{s}"
    );
}

#[test]
fn a_zenoh_controller_that_loses_its_plant_exits_4() {
    let dir = scratch_dir("zenoh-plant-lost");
    let out = dir.join("run");
    // Any run's controller configuration will do.
    let _ = run(
        &["pendulum", "--lockstep", "--duration", "1"],
        &dir.join("cfg"),
    );
    let config = dir.join("cfg").join("controller-config.json");
    let endpoint = hil_net::loopback_endpoint().unwrap();
    let mut plant = Command::new(hil_tests::bin("plant-sim"))
        // No warm-up: the kill is timed from the first rows, as in the other loss tests (on a
        // loaded host a spinning pair at the default policy may never close 100 in a row).
        .args(["pendulum", "--run-id", "lost-1", "--duration", "60"])
        .args(["--warmup-periods", "0"])
        .args(["--out", out.to_str().unwrap(), "--transport", "zenoh"])
        .args(["--listen", &endpoint])
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let controller = Command::new(hil_tests::bin("controller"))
        .args(["--config", config.to_str().unwrap(), "--run-id", "lost-1"])
        .args(["--transport", "zenoh", "--connect", &endpoint])
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let csv = out.join("trajectory.csv");
    let started = Instant::now();
    while std::fs::read_to_string(&csv).map_or(0, |t| t.lines().count()) < 500 {
        assert!(started.elapsed() < Duration::from_secs(20), "no samples");
        std::thread::sleep(Duration::from_millis(20));
    }
    plant.kill().unwrap();
    let _ = plant.wait();
    let killed = Instant::now();
    let output = controller.wait_with_output().unwrap();
    hil_tests::assert_exit(&output, 4);
    assert!(String::from_utf8_lossy(&output.stderr).contains("the plant process is gone"));
    assert!(
        killed.elapsed() < Duration::from_secs(3),
        "{:?}",
        killed.elapsed()
    );
}

/// Both ends of a mutual-TLS link flood each other (samples one way, commands the other) for a
/// few seconds, and the link never closes. zenoh-link-tls 1.10.2 let its RX and TX tasks touch
/// one rustls stream at once (eclipse-zenoh/zenoh#2557): a write racing a read failed with
/// "handshake not complete", the link closed, and each end saw the other's token gone. The
/// workspace patches that crate (common/net/vendor/zenoh-link-tls); this test guards it.
#[test]
#[allow(
    clippy::too_many_lines,
    reason = "an end-to-end scenario read top to bottom: each step's assertion beside the step"
)]
fn a_mutual_tls_link_flooded_both_ways_never_closes() {
    use hil_common::link::{Command as Cmd, PlantSample, RunInfo};
    use hil_net::{ControllerNet, NetOptions, PlantNet, Presence, Tls};
    let dir = scratch_dir("zenoh-tls-flood");
    let ca = hil_tests::certs::authority(&dir, "ca");
    let (cert, key) = hil_tests::certs::signed(&dir, "ca", "peer", "127.0.0.1");
    let endpoint = hil_net::loopback_endpoint()
        .unwrap()
        .replace("tcp/", "tls/");
    let tls = Some(Tls {
        cert,
        key,
        ca,
        peer_name: Some("peer".into()),
    });
    let listen = NetOptions {
        listen: vec![endpoint.clone()],
        tls: tls.clone(),
        ..NetOptions::default()
    };
    let connect = NetOptions {
        connect: vec![endpoint],
        tls,
        ..NetOptions::default()
    };
    let info = RunInfo {
        abi_version: 1,
        scenario: "flood".into(),
        states: vec!["x".into()],
        inputs: vec!["u".into()],
        period_s: 1e-3,
        lockstep: false,
        notify: true,
        measured_state: None,
    };
    let mut plant = PlantNet::open(&listen, "flood", &info).unwrap();
    let mut controller = ControllerNet::open(&connect, "flood", 1).unwrap();
    let deadline = Instant::now() + Duration::from_secs(10);
    while plant.controller() != Presence::Alive(Some(1))
        || controller.plant() != Presence::Alive(None)
    {
        assert!(Instant::now() < deadline, "the TLS session never opened");
        std::thread::sleep(Duration::from_millis(5));
    }
    let flood = Duration::from_secs(4);
    let plant_side = std::thread::spawn(move || {
        let (mut sent, mut got) = (0u64, 0u64);
        let end = Instant::now() + flood;
        while Instant::now() < end {
            plant
                .send(&PlantSample {
                    seq: sent,
                    ..PlantSample::default()
                })
                .unwrap();
            sent += 1;
            while plant.receive().unwrap().is_some() {
                got += 1;
            }
            assert_eq!(
                plant.controller(),
                Presence::Alive(Some(1)),
                "after {sent} samples"
            );
        }
        (sent, got)
    });
    let (mut sent, mut got) = (0u64, 0u64);
    let end = Instant::now() + flood;
    while Instant::now() < end {
        controller
            .send(&Cmd {
                seq: sent,
                ..Cmd::default()
            })
            .unwrap();
        sent += 1;
        while controller.receive().unwrap().is_some() {
            got += 1;
        }
        assert_eq!(
            controller.plant(),
            Presence::Alive(None),
            "after {sent} commands"
        );
    }
    let (samples_sent, commands_got) = plant_side.join().expect("the plant side held");
    eprintln!("samples {samples_sent} sent, {got} received; commands {sent} sent, {commands_got} received");
    assert!(
        got > 10_000 && commands_got > 10_000,
        "both directions carried the flood"
    );
}
