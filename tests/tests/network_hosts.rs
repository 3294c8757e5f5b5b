//! The loop across two real network stacks (issue 13): the plant in one network namespace, the
//! controller in another, joined by a veth pair; a cut link; a killed remote controller; and a
//! third party with the wrong certificate against a mutual-TLS split.

use std::path::Path;
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

use hil_tests::netns::Namespaces;
use hil_tests::{hil_bin, scratch_dir};

/// How the real-time runs here wait: event wake-up (zenoh's threads need the cores a spinning
/// controller would take on 2 CPUs) under SCHED_FIFO, as the project's real-time tests run.
const REAL_TIME: &[&str] = &["--wake", "event", "--rt-priority", "10"];

/// No credentials across the veth pair: refused unless asked for (`--insecure`).
const INSECURE: &str = "--insecure";

/// `hil run pendulum` in namespace `a`, its controller through `ip netns exec b`.
fn split_run(ns: &Namespaces, extra: &[&str], out: &Path) -> Command {
    let mut c = Command::new("ip");
    c.args(["netns", "exec", &ns.a])
        .arg(hil_bin())
        .args(["run", "pendulum", "--transport", "zenoh"])
        .args(["--listen", &format!("tcp/{}:7447", ns.a_ip)])
        .args(["--controller-via", &Namespaces::exec(&ns.b)])
        .args(extra)
        .args(["--json", "--out", out.to_str().unwrap()]);
    c
}

/// [`split_run`] in real time without credentials, for `duration` s, its output piped.
fn real_time_split(ns: &Namespaces, duration: &str, out: &Path) -> std::process::Child {
    split_run(
        ns,
        &[REAL_TIME, &["--duration", duration, INSECURE]].concat(),
        out,
    )
    .stdout(Stdio::piped())
    .stderr(Stdio::piped())
    .spawn()
    .unwrap()
}

fn report(output: &Output) -> serde_json::Value {
    serde_json::from_slice(&output.stdout)
        .unwrap_or_else(|e| panic!("{e}: {}", String::from_utf8_lossy(&output.stderr)))
}

#[test]
fn the_pendulum_balances_with_plant_and_controller_in_two_network_namespaces() {
    let ns = Namespaces::new("split");
    let dir = scratch_dir("netns-split");
    // Real time as the project's real-time tests run it: event wake-up, SCHED_FIFO, the budget
    // gates opened (hil_tests::run_real_time says why); the split, not the host, is tested.
    let real_time = [
        &["--duration", "10"],
        &hil_tests::REAL_TIME_GATES_OPEN[..],
        &[INSECURE],
    ]
    .concat();
    for (mode, extra) in [
        ("lockstep", &["--lockstep", INSECURE][..]),
        ("real-time", &real_time[..]),
    ] {
        let out = dir.join(mode);
        let output = split_run(&ns, extra, &out).output().unwrap();
        let r = report(&output);
        assert_eq!(r["outcome"]["stabilized"], true, "{mode}: {r}");
        assert_eq!(r["plant_exit"], "completed", "{mode}");
        let endpoints = r["transport"]["endpoints"].to_string();
        assert!(
            endpoints.contains(&format!("tcp/{}:7447", ns.a_ip)),
            "{endpoints}"
        );
        // Across hosts without credentials: the report says so.
        let warning = r["transport_warning"].as_str().unwrap_or_default();
        assert!(warning.contains("without authentication"), "{mode}: {r}");
        // Lock-step counts the controller's compute and the link's median: well in budget.
        // Real time counts the host's stalls too; on a loaded CI host (plant wake-up p99
        // 480 µs) zenoh across namespaces passed 100 %, so there it is only finite.
        let fraction = r["consumed_fraction"].as_f64().unwrap();
        match mode {
            "lockstep" => assert!(fraction < 1.0, "{mode}: {fraction}"),
            _ => assert!(fraction.is_finite() && fraction > 0.0, "{mode}: {fraction}"),
        }
    }
}

#[test]
fn a_cut_link_is_counted_as_misses_and_a_killed_remote_controller_is_detected() {
    let ns = Namespaces::new("cut");
    let dir = scratch_dir("netns-cut");
    let out = dir.join("run");
    let child = real_time_split(&ns, "8", &out);
    wait_rows(&out, 3000);
    let cut_for = ns.cut_for(Duration::from_millis(50)).unwrap();
    let r = report(&child.wait_with_output().unwrap());
    assert_eq!(r["plant_exit"], "completed", "cut for {cut_for:?}: {r}");
    let misses = r["deadline_misses"].as_u64().unwrap();
    assert!(
        misses >= 40,
        "a cut of {cut_for:?} at 1 kHz: {misses} misses"
    );
    assert_eq!(r["outcome"]["stabilized"], true, "{r}");
    // Now kill the remote controller mid-run.
    let out = dir.join("kill");
    let child = real_time_split(&ns, "30", &out);
    wait_rows(&out, 1000);
    let pid = hil_tests::controller_pid(&out).expect("the controller in namespace b");
    // SAFETY: kill(2) on the controller's pid.
    unsafe { libc::kill(pid, libc::SIGKILL) };
    let output = child.wait_with_output().unwrap();
    assert_eq!(output.status.code(), Some(4));
    let r = report(&output);
    assert_eq!(r["plant_exit"], "controller-lost", "{r}");
    assert!(hil_tests::hil_rows(&out.join("trajectory.csv")).len() >= 998);
}

/// Waits until the run's trajectory.csv has `rows` lines.
fn wait_rows(out: &Path, rows: usize) {
    let started = Instant::now();
    let csv = out.join("trajectory.csv");
    while std::fs::read_to_string(&csv).map_or(0, |t| t.lines().count()) < rows {
        assert!(
            started.elapsed() < Duration::from_secs(30),
            "no samples in {}",
            csv.display()
        );
        std::thread::sleep(Duration::from_millis(20));
    }
}

#[test]
#[allow(
    clippy::too_many_lines,
    reason = "an end-to-end scenario read top to bottom: each step's assertion beside the step"
)]
fn a_third_party_with_the_wrong_certificate_cannot_reach_a_mutual_tls_split() {
    let ns = Namespaces::new("tls");
    let dir = scratch_dir("netns-tls");
    let certs = dir.join("certs");
    std::fs::create_dir_all(&certs).unwrap();
    let ca = hil_tests::certs::authority(&certs, "bench-ca");
    let (plant_cert, plant_key) = hil_tests::certs::signed(&certs, "bench-ca", "plant", &ns.a_ip);
    let (own_cert, own_key) = hil_tests::certs::signed(&certs, "bench-ca", "controller", &ns.b_ip);
    let rogue_ca = hil_tests::certs::authority(&certs, "rogue-ca");
    let (rogue_cert, rogue_key) = hil_tests::certs::signed(&certs, "rogue-ca", "rogue", &ns.a_ip_c);
    // A stranger whose certificate the bench's own CA signed, for another name.
    let (named_cert, named_key) =
        hil_tests::certs::signed(&certs, "bench-ca", "stranger", &ns.a_ip_c);
    let path = |p: &std::path::PathBuf| p.display().to_string();
    let out = dir.join("run");
    let mut c = Command::new("ip");
    c.args(["netns", "exec", &ns.a])
        .arg(hil_bin())
        .args(["run", "pendulum", "--transport", "zenoh", "--duration", "8"])
        // The budget gates open (hil_tests::run_real_time says why): the rogue is tested.
        .args(hil_tests::REAL_TIME_GATES_OPEN)
        .args(["--listen", &format!("tls/{}:7448", ns.a_ip)])
        .args(["--listen", &format!("tls/{}:7448", ns.a_ip_c)])
        .args([
            "--tls-cert",
            &path(&plant_cert),
            "--tls-key",
            &path(&plant_key),
        ])
        .args(["--tls-ca", &path(&ca), "--tls-peer-name", "controller"])
        .args(["--controller-tls-cert", &path(&own_cert)])
        .args(["--controller-tls-key", &path(&own_key)])
        .args(["--controller-via", &Namespaces::exec(&ns.b)])
        .args(["--json", "--out", out.to_str().unwrap()])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped());
    let child = c.spawn().unwrap();
    wait_rows(&out, 1000);
    // The built-in controller has its own certificate: the plant's key stays on the plant.
    let config = std::fs::read_to_string(out.join("controller-config.json")).unwrap();
    assert!(
        config.contains("controller.key") && !config.contains("plant.key"),
        "{config}"
    );
    // The third parties: controllers of the same run, in namespace c, trying to publish
    // commands into the plant: one with a certificate of another CA, one with the bench CA's
    // certificate for another name.
    let stranger = |cert: &std::path::PathBuf,
                    key: &std::path::PathBuf,
                    ca: &std::path::PathBuf,
                    name: &str| {
        Command::new("ip")
            .args(["netns", "exec", &ns.c])
            .arg(hil_tests::bin("controller"))
            .args([
                "--config",
                out.join("controller-config.json").to_str().unwrap(),
            ])
            .args([
                "--transport",
                "zenoh",
                "--connect",
                &format!("tls/{}:7448", ns.a_ip_c),
            ])
            .args(["--tls-cert", &path(cert), "--tls-key", &path(key)])
            .args(["--tls-ca", &path(ca), "--startup-timeout", "4"])
            .args([
                "--report",
                dir.join(format!("{name}.json")).to_str().unwrap(),
            ])
            .output()
            .unwrap()
    };
    let rogue = stranger(&rogue_cert, &rogue_key, &rogue_ca, "rogue");
    let named = stranger(&named_cert, &named_key, &ca, "named");
    let output = child.wait_with_output().unwrap();
    let r = report(&output);
    let plant_log = String::from_utf8_lossy(&output.stderr);
    assert_eq!(r["pass"], true, "{r}\n{plant_log}");
    assert_eq!(r["transport"]["authenticated"], true);
    assert!(r["transport_warning"].is_null(), "{r}");
    assert_eq!(r["transport"]["peer_name"], "controller", "{r}");
    // Both strangers were refused at the handshake and counted: the other CA's and the
    // CA-signed certificate of another name.
    assert!(r["transport"]["refused"].as_u64().unwrap() >= 2, "{r}");
    hil_tests::assert_exit(&named, 4);
    let named_report = std::fs::read_to_string(dir.join("named.json")).unwrap();
    assert!(
        named_report.contains("\"plant-never-started\""),
        "{named_report}"
    );
    assert!(
        plant_log.contains("names CN=stranger, not controller"),
        "{plant_log}"
    );
    // The rogue never got a session: it saw no plant, and no command of its reached the plant:
    // each sample was answered once or missed, and every late command is the controller's own
    // late answer to a missed sample.
    hil_tests::assert_exit(&rogue, 4);
    let rogue_report = std::fs::read_to_string(dir.join("rogue.json")).unwrap();
    assert!(
        rogue_report.contains("\"plant-never-started\""),
        "{rogue_report}"
    );
    let count = |k: &str| r[k].as_u64().unwrap();
    assert_eq!(
        count("answered") + count("deadline_misses"),
        count("samples")
    );
    assert!(count("late_commands") <= count("deadline_misses"), "{r}");
    let refused =
        plant_log.contains("fatal alert") || plant_log.contains("invalid peer certificate");
    assert!(refused, "each refused attempt is logged: {plant_log}");
}

#[test]
fn a_long_cut_ends_the_remote_controller_with_the_run_and_the_report_says_how() {
    let ns = Namespaces::new("orphan");
    let dir = scratch_dir("netns-orphan");
    let out = dir.join("run");
    let child = real_time_split(&ns, "30", &out);
    wait_rows(&out, 1000);
    let pid = hil_tests::controller_pid(&out).expect("the controller in namespace b");
    // Longer than the plant's unresponsive limit (1 s) and zenoh's lease: the plant gives up
    // while the link is down, and hil ends the run with the controller still cut off.
    // Alive: /proc has it and it is no zombie (a killed grandchild waits there for init).
    let alive = |pid: i32| {
        let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).unwrap_or_default();
        let state = stat
            .rsplit_once(") ")
            .and_then(|(_, rest)| rest.chars().next());
        state.is_some_and(|c| c != 'Z' && c != 'X')
    };
    let (output, orphaned) = std::thread::scope(|s| {
        let cutter = s.spawn(|| ns.cut_for(Duration::from_secs(12)));
        let output = child.wait_with_output().unwrap();
        let orphaned = alive(pid);
        cutter.join().unwrap().unwrap();
        (output, orphaned)
    });
    assert!(!orphaned, "the controller outlived hil");
    let r = report(&output);
    assert_eq!(output.status.code(), Some(4), "{r}");
    let lost = ["controller-lost", "controller-unresponsive"];
    assert!(lost.contains(&r["plant_exit"].as_str().unwrap()), "{r}");
    // The controller saw the plant's liveliness go and ended on its own, its report written:
    // as a controller on another host (`--controller-via 'ssh B'`) must, where hil cannot
    // reach it.
    let end = r["controller_end"].as_str().unwrap_or_default();
    assert!(end.starts_with("exited (exit code 4)"), "{r}");
    assert_eq!(r["controller_json"], true, "{r}");
}
