//! Only the intended parts take part (issue 27), through the real binaries: commands from a
//! publisher that is not the controller's are refused, counted and fail the run; a loopback
//! zenoh run is private to its user.

use std::os::unix::fs::PermissionsExt;
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use hil_tests::{run_hil, scratch_dir, venv_python};
use serde_json::Value;

fn read_json(path: &Path) -> Value {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    serde_json::from_str(&text).unwrap()
}

/// A Python controller that, at its 200th answer, drops its announced publisher and answers
/// on from a new one: what an impostor taking over the command service looks like.
fn publisher_swapping_controller(dir: &Path) -> String {
    let script = dir.join("swap.py");
    std::fs::write(
        &script,
        "from fnn_hil_client import Link, Command\n\
         link = Link.from_env()\n\
         calls = [0]\n\
         def step(x, xdot, x_ref, xdot_ref, t):\n\
         \x20   calls[0] += 1\n\
         \x20   if calls[0] == 200:\n\
         \x20       link.publisher.delete()\n\
         \x20       link.publisher = link._service('command', Command).publisher_builder().create()\n\
         \x20   return [-(0.009032 * x[0] + 0.112587 * x[1])]\n\
         link.serve(step)\n",
    )
    .unwrap();
    format!("{} {}", venv_python().display(), script.display())
}

#[test]
fn commands_from_a_publisher_other_than_the_announced_one_are_intrusions_and_fail_the_run() {
    let dir = scratch_dir("intruder");
    let out = dir.join("run");
    let cmd = publisher_swapping_controller(&dir);
    let result = run_hil(&[
        "run",
        "pendulum",
        "--lockstep",
        "--duration",
        "2",
        "--allowed-delay",
        "0.02",
        "--controller-cmd",
        &cmd,
        "--out",
        out.to_str().unwrap(),
    ]);
    let text = String::from_utf8_lossy(&result.stdout).into_owned()
        + &String::from_utf8_lossy(&result.stderr);
    assert_ne!(result.status.code(), Some(0), "{text}");
    let report = read_json(&out.join("report.json"));
    let intrusions = &report["intrusions"];
    assert!(intrusions["count"].as_u64().unwrap() >= 1, "{text}");
    assert_eq!(intrusions["announced"], true, "{intrusions}");
    assert_ne!(
        intrusions["last_publisher"], intrusions["controller_publisher"],
        "{intrusions}"
    );
    assert_eq!(report["pass"], false);
    assert!(
        report["reasons"].to_string().contains("intruder"),
        "{}",
        report["reasons"]
    );
    // The plant's own file carries the same count, and no intruder's command was applied:
    // the rows stop being fresh at the swap (199 answers in time, the 200th and on refused).
    let plant = read_json(&out.join("plant.json"));
    assert_eq!(plant["intrusions"], *intrusions);
    assert_eq!(report["answered"], 199, "{text}");
}

/// `hil run pendulum --duration 6 EXTRA --json --out OUT` in real time, gates open, started
/// and left running: its output piped.
fn six_seconds_real_time(extra: &[&str], out: &Path) -> std::process::Child {
    Command::new(hil_tests::hil_bin())
        .args(["run", "pendulum", "--duration", "6"])
        .args(hil_tests::REAL_TIME_GATES_OPEN)
        .args(extra)
        .args(["--json", "--out", out.to_str().unwrap()])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

/// A second local user (created here; the suite runs as root in CI), or None when not root.
fn stranger() -> Option<&'static str> {
    const NAME: &str = "hil-stranger";
    // SAFETY: geteuid(2) has no preconditions.
    if unsafe { libc::geteuid() } != 0 {
        eprintln!("not root: the second-user case needs useradd");
        return None;
    }
    let exists = Command::new("id")
        .arg(NAME)
        .output()
        .unwrap()
        .status
        .success();
    if !exists {
        let made = Command::new("useradd")
            .args(["--system", "--no-create-home", NAME])
            .output()
            .unwrap();
        assert!(made.status.success(), "{made:?}");
    }
    Some(NAME)
}

#[test]
fn another_local_user_cannot_reach_a_loopback_zenoh_run() {
    let Some(user) = stranger() else { return };
    let dir = scratch_dir("zenoh-stranger");
    let out = dir.join("run");
    let endpoint = hil_net::loopback_endpoint().unwrap();
    let hil = six_seconds_real_time(&["--transport", "zenoh", "--listen", &endpoint], &out);
    let run_id = wait_for_run_id(&out);
    // The configs carry the run's password: owner-only.
    for file in [
        "controller-config.json",
        "plant-config.json",
        "zenoh-users.txt",
    ] {
        let mode = std::fs::metadata(out.join(file))
            .unwrap()
            .permissions()
            .mode();
        assert_eq!(mode & 0o077, 0, "{file} is {mode:o}");
    }
    // The stranger knows everything but the password: the run's controller config without
    // it, the run id and the port.
    let theirs = dir.join("stranger");
    std::fs::create_dir_all(&theirs).unwrap();
    std::fs::set_permissions(&theirs, std::fs::Permissions::from_mode(0o777)).unwrap();
    let mut config = read_json(&out.join("controller-config.json"));
    assert_eq!(config["process"]["run_id"], run_id.as_str());
    assert!(config["process"]["net"]["user_password"]["password"].is_string());
    config["process"]["net"]["user_password"] = Value::Null;
    let copy = theirs.join("controller-config.json");
    std::fs::write(&copy, config.to_string()).unwrap();
    let rogue = Command::new("runuser")
        .args(["-u", user, "--"])
        .arg(hil_tests::bin("controller"))
        .args(["--config", copy.to_str().unwrap()])
        .args(["--transport", "zenoh", "--connect", &endpoint])
        .args(["--startup-timeout", "3"])
        .args(["--report", theirs.join("rogue.json").to_str().unwrap()])
        .output()
        .unwrap();
    hil_tests::assert_exit(&rogue, 4);
    let rogue_report = std::fs::read_to_string(theirs.join("rogue.json")).unwrap();
    assert!(
        rogue_report.contains("\"plant-never-started\""),
        "{rogue_report}"
    );
    let output = hil.wait_with_output().unwrap();
    let r: Value = serde_json::from_slice(&output.stdout)
        .unwrap_or_else(|e| panic!("{e}: {}", String::from_utf8_lossy(&output.stderr)));
    assert_eq!(r["transport"]["authenticated"], true, "{r}");
    assert!(r["transport_warning"].is_null(), "{r}");
    assert_eq!(r["outcome"]["stabilized"], true, "{r}");
    assert!(
        !out.join("zenoh-users.txt").exists(),
        "the password outlives the run"
    );
}

/// The run id from the run folder's trajectory.csv tag, once the run has rows.
fn wait_for_run_id(out: &Path) -> String {
    let started = Instant::now();
    loop {
        let text = std::fs::read_to_string(out.join("trajectory.csv")).unwrap_or_default();
        if let Some(id) = text
            .lines()
            .next()
            .and_then(|l| l.split("run_id=").nth(1))
            .filter(|_| text.lines().count() > 100)
        {
            return id.trim().to_owned();
        }
        assert!(
            started.elapsed() < Duration::from_secs(20),
            "no rows in {}",
            out.display()
        );
        std::thread::sleep(Duration::from_millis(20));
    }
}

#[test]
fn a_controller_started_by_hand_for_another_run_leaves_the_old_runs_report_alone() {
    let dir = scratch_dir("by-hand-old-run");
    let old = dir.join("old");
    let done = run_hil(&[
        "run",
        "pendulum",
        "--lockstep",
        "--duration",
        "5",
        "--out",
        old.to_str().unwrap(),
    ]);
    assert_eq!(done.status.code(), Some(0), "{done:?}");
    let before = std::fs::read(old.join("controller.json")).unwrap();
    // The README's by-hand controller, pointed at the old run's config for a new run id.
    let by_hand = Command::new(hil_tests::bin("controller"))
        .args([
            "--config",
            old.join("controller-config.json").to_str().unwrap(),
        ])
        .args(["--run-id", "new-run", "--startup-timeout", "0.5"])
        .output()
        .unwrap();
    // No plant for "new-run": it gives up (exit 4), and writes nothing into the old folder.
    hil_tests::assert_exit(&by_hand, 4);
    let said = String::from_utf8_lossy(&by_hand.stderr);
    assert!(said.contains("not writing into that run's"), "{said}");
    assert_eq!(std::fs::read(old.join("controller.json")).unwrap(), before);
    let check = run_hil(&["check", old.to_str().unwrap()]);
    assert_eq!(check.status.code(), Some(0), "{check:?}");
}

#[test]
fn a_plant_whose_fmu_cannot_load_ends_a_lockstep_run_at_once() {
    let dir = scratch_dir("fmu-unloadable");
    std::fs::write(dir.join("bad.fmu"), vec![0x55u8; 5000]).unwrap();
    let text = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios/pendulum-fmu.toml"),
    )
    .unwrap()
    .replace("${fmu_dir}/pendulum-fmi2.fmu", "bad.fmu")
    .replace("name = \"pendulum-fmu\"", "name = \"bad-fmu\"");
    let scenario = dir.join("bad.toml");
    std::fs::write(&scenario, text).unwrap();
    let started = Instant::now();
    let out = dir.join("run");
    let result = run_hil(&[
        "run",
        scenario.to_str().unwrap(),
        "--lockstep",
        "--out",
        out.to_str().unwrap(),
    ]);
    let took = started.elapsed();
    let said = String::from_utf8_lossy(&result.stderr);
    assert_eq!(result.status.code(), Some(2), "{said}");
    assert!(
        said.contains("cannot open FMU") && said.contains("bad.fmu"),
        "{said}"
    );
    // It used to wait out the controller's 3 s grace (4.1 s in all); measured 0.74 s now on a
    // loaded host. The bound leaves room for a busy one.
    assert!(took < Duration::from_millis(2500), "{took:?}");
}

/// A `sh` script, run as `user`, that writes garbage into every iceoryx2 file in /dev/shm it
/// can open and tries the bench's private folder; it prints what it managed.
const GARBAGE_EVERY_IOX2_FILE: &str = r#"
for f in /dev/shm/iox2_*; do
  if printf 'garbage-garbage-garbage' 2>/dev/null > "$f"; then
    case "$f" in /dev/shm/iox2_hil*) echo "WROTE $f";; *) echo "damaged $f";; esac
  else
    echo "refused $f"
  fi
done
ls "$1" >/dev/null 2>&1 && echo "LISTED $1"
cat "$1/iceoryx2.toml" >/dev/null 2>&1 && echo "READ $1/iceoryx2.toml"
true
"#;

#[test]
fn another_local_user_can_neither_open_nor_break_the_benchs_iceoryx2_state() {
    let Some(user) = stranger() else { return };
    let folder = hil_common::ipc_root::private_folder().unwrap();
    let dir = scratch_dir("iox2-stranger");
    // A run in iceoryx2's shared default (HIL_IOX2_CONFIG=shared) leaves its management
    // segment there, open to every user: what the stranger can damage.
    let shared = Command::new(hil_tests::hil_bin())
        .args(["run", "pendulum", "--lockstep", "--out"])
        .arg(dir.join("shared"))
        .env(
            hil_common::ipc_root::CONFIG_ENV,
            hil_common::ipc_root::SHARED,
        )
        .output()
        .unwrap();
    hil_tests::assert_exit(&shared, 0);
    let out = dir.join("run");
    let hil = six_seconds_real_time(&[], &out);
    wait_for_run_id(&out);
    let attack = Command::new("runuser")
        .args(["-u", user, "--", "sh", "-c", GARBAGE_EVERY_IOX2_FILE, "sh"])
        .arg(&folder)
        .output()
        .unwrap();
    let said = String::from_utf8_lossy(&attack.stdout).into_owned();
    assert!(
        !said.contains("WROTE") && !said.contains("LISTED") && !said.contains("READ"),
        "{said}"
    );
    assert!(
        said.contains("refused /dev/shm/iox2_hil"),
        "the run's files: {said}"
    );
    let output = hil.wait_with_output().unwrap();
    let r: Value = serde_json::from_slice(&output.stdout)
        .unwrap_or_else(|e| panic!("{e}: {}", String::from_utf8_lossy(&output.stderr)));
    assert_eq!(r["outcome"]["stabilized"], true, "{r}");
    assert_eq!(r["intrusions"]["count"], 0, "{r}");
    // A later run is untouched by what the stranger damaged in iceoryx2's shared default.
    let later = run_hil(&[
        "run",
        "pendulum",
        "--lockstep",
        "--out",
        dir.join("later").to_str().unwrap(),
    ]);
    hil_tests::assert_exit(&later, 0);
    // Leave iceoryx2's shared default as it was: what the stranger damaged goes.
    for line in said.lines().filter_map(|l| l.strip_prefix("damaged ")) {
        let _ = std::fs::remove_file(line);
    }
}

#[test]
fn a_private_folder_another_user_made_is_refused_before_the_run() {
    let Some(user) = stranger() else { return };
    let dir = scratch_dir("iox2-squat");
    let runtime = dir.join("xdg");
    std::fs::create_dir_all(&runtime).unwrap();
    std::fs::set_permissions(&runtime, std::fs::Permissions::from_mode(0o777)).unwrap();
    let made = Command::new("runuser")
        .args(["-u", user, "--", "mkdir", "-m", "0777"])
        .arg(runtime.join("fnn-hil"))
        .output()
        .unwrap();
    hil_tests::assert_exit(&made, 0);
    let run = Command::new(hil_tests::hil_bin())
        .args(["run", "pendulum", "--lockstep", "--out"])
        .arg(dir.join("run"))
        .env("XDG_RUNTIME_DIR", &runtime)
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&run.stderr);
    assert_eq!(run.status.code(), Some(3), "{text}");
    assert!(text.contains("another user made it"), "{text}");
}

#[test]
#[allow(
    clippy::too_many_lines,
    reason = "an end-to-end scenario read top to bottom: each step's assertion beside the step"
)]
fn a_damaged_iceoryx2_management_segment_ends_startup_within_its_timeout() {
    let dir = scratch_dir("iox2-damaged");
    let prefix = format!("iox2_hiltest{}_", std::process::id());
    let config = dir.join("iceoryx2.toml");
    let text = format!(
        "[global]\nroot-path = \"{}/iox/\"\nprefix = \"{prefix}\"\n",
        dir.display()
    );
    std::fs::write(&config, text).unwrap();
    let first = dir.join("first");
    let made = Command::new(hil_tests::hil_bin())
        .args([
            "run",
            "pendulum",
            "--lockstep",
            "--duration",
            "1.5",
            "--out",
        ])
        .arg(&first)
        .env(hil_common::ipc_root::CONFIG_ENV, &config)
        .output()
        .unwrap();
    assert!(first.join("plant.json").is_file(), "{made:?}");
    let ours = || {
        std::fs::read_dir("/dev/shm")
            .unwrap()
            .flatten()
            .filter(|e| e.file_name().to_string_lossy().starts_with(&prefix))
            .map(|e| e.path())
            .collect::<Vec<_>>()
    };
    let segments: Vec<_> = ours()
        .into_iter()
        .filter(|p| p.to_string_lossy().ends_with("global_mgmt"))
        .collect();
    assert!(!segments.is_empty(), "no management segment with {prefix}");
    for segment in &segments {
        std::fs::OpenOptions::new()
            .write(true)
            .open(segment)
            .unwrap()
            .set_len(0)
            .unwrap();
    }
    let processes = [
        (
            hil_tests::bin("plant-sim"),
            vec!["pendulum", "--run-id", "damaged", "--out"],
        ),
        (
            hil_tests::bin("controller"),
            vec!["--run-id", "damaged", "--config"],
        ),
    ];
    for (binary, args) in processes {
        let last = match args[0] {
            "pendulum" => dir.join("plant"),
            _ => first.join("controller-config.json"),
        };
        let started = Instant::now();
        let ended = Command::new(&binary)
            .args(&args)
            .arg(last)
            .args(["--startup-timeout", "2"])
            .env(hil_common::ipc_root::CONFIG_ENV, &config)
            .output()
            .unwrap();
        let took = started.elapsed();
        let text = String::from_utf8_lossy(&ended.stderr);
        assert_eq!(ended.status.code(), Some(3), "{}: {text}", binary.display());
        assert!(
            took < Duration::from_secs(8),
            "{}: {took:?}",
            binary.display()
        );
        assert!(
            text.contains("not opened within the startup timeout (2 s)") && text.contains(&prefix),
            "{text}"
        );
    }
    for file in ours() {
        let _ = std::fs::remove_file(file);
    }
}

#[test]
fn a_named_tls_peer_needs_a_controller_certificate_of_its_own_and_of_that_name() {
    let dir = scratch_dir("tls-names");
    let ca = hil_tests::certs::authority(&dir, "ca");
    let (plant_cert, plant_key) = hil_tests::certs::signed(&dir, "ca", "plant", "127.0.0.1");
    let (other_cert, other_key) = hil_tests::certs::signed(&dir, "ca", "other", "127.0.0.1");
    let p = |p: &Path| p.to_str().unwrap().to_owned();
    let out = p(&dir.join("run"));
    let mut base: Vec<String> = ["run", "pendulum", "--lockstep", "--transport", "zenoh"]
        .map(String::from)
        .into();
    base.extend([
        "--listen".into(),
        "tls/127.0.0.1:7999".into(),
        "--out".into(),
        out,
    ]);
    base.extend([
        "--tls-cert".into(),
        p(&plant_cert),
        "--tls-key".into(),
        p(&plant_key),
    ]);
    base.extend([
        "--tls-ca".into(),
        p(&ca),
        "--tls-peer-name".into(),
        "controller".into(),
    ]);
    let refused = |extra: &[String], said: &str| {
        let args: Vec<&str> = base.iter().chain(extra).map(String::as_str).collect();
        let run = run_hil(&args);
        let text = String::from_utf8_lossy(&run.stderr);
        assert_eq!(run.status.code(), Some(2), "{extra:?}: {text}");
        assert!(text.contains(said), "{extra:?}: {text}");
        assert!(!dir.join("run").join("report.json").exists());
    };
    refused(
        &[],
        "give the built-in controller one with --controller-tls-cert",
    );
    let other = [
        "--controller-tls-cert".into(),
        p(&other_cert),
        "--controller-tls-key".into(),
        p(&other_key),
    ];
    refused(
        &other,
        "names CN=other, but --tls-peer-name asks for controller",
    );
    let plain = ["--listen".into(), "tcp/127.0.0.1:7998".into()];
    refused(&plain, "is plain beside TLS");
}
