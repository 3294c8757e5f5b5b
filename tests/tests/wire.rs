//! Wire ABI v1 against its document: every row of docs/wire.md's layout tables is the Rust
//! layout (offset and size per field, and each payload's size), and the type names carry the
//! version.

use std::mem::{offset_of, size_of, size_of_val};

use hil_common::link::{self, Command, PlantSample};
use iceoryx2::prelude::ZeroCopySend;

/// The rows (field, offset, size) of the table under the heading that starts with `heading`.
fn table(heading: &str) -> Vec<(String, usize, usize)> {
    let doc = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../docs/wire.md"))
        .expect("docs/wire.md");
    let section = doc
        .split("\n## ")
        .find(|s| s.starts_with(heading))
        .unwrap_or_else(|| panic!("no section {heading}"));
    section
        .lines()
        .filter(|l| l.starts_with("| ") && !l.starts_with("| field") && !l.starts_with("|---"))
        .map(|l| {
            let cells: Vec<&str> = l.split('|').map(str::trim).collect();
            (
                cells[1].to_owned(),
                cells[2].parse().expect("offset"),
                cells[3].parse().expect("size"),
            )
        })
        .collect()
}

/// Checks every row of the `$heading` table against `$t`'s layout, every field of `$t` being
/// documented, and the payload's size.
macro_rules! check_layout {
    ($t:ty, $heading:expr, $size:expr, [$($field:ident),*]) => {{
        let rows = table($heading);
        let value = <$t>::default();
        for (name, offset, size) in &rows {
            let actual = match name.as_str() {
                $(stringify!($field) => (offset_of!($t, $field), size_of_val(&value.$field)),)*
                other => panic!("docs/wire.md names a field {} has not: {other}", $heading),
            };
            assert_eq!(actual, (*offset, *size), "{}.{name}", $heading);
        }
        let fields = [$(stringify!($field)),*];
        assert_eq!(rows.len(), fields.len(), "every field of {} documented", $heading);
        let (_, last_offset, last_size) = rows.last().unwrap();
        assert_eq!(size_of::<$t>(), last_offset + last_size, "{} has no tail padding", $heading);
        assert_eq!(size_of::<$t>(), $size);
    }};
}

#[test]
fn plant_sample_is_laid_out_as_documented() {
    check_layout!(
        PlantSample,
        "PlantSample",
        328,
        [
            seq, sent_ns, sim_time, states, inputs, flags, reserved, x, xdot, u_applied, x_ref,
            xdot_ref
        ]
    );
}

#[test]
fn command_is_laid_out_as_documented() {
    check_layout!(Command, "Command", 56, [seq, compute_ns, u, inputs, status]);
}

#[test]
fn type_names_carry_the_abi_version() {
    // SAFETY: type_name only returns the derive's string.
    let (sample, command) = unsafe { (PlantSample::type_name(), Command::type_name()) };
    assert_eq!(sample, link::SAMPLE_TYPE_NAME);
    assert_eq!(command, link::COMMAND_TYPE_NAME);
    let version = format!(".v{}", link::ABI_VERSION);
    assert!(sample.ends_with(&version) && command.ends_with(&version));
    let doc =
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../docs/wire.md")).unwrap();
    assert!(
        doc.contains(sample) && doc.contains(command),
        "docs/wire.md names both types"
    );
}

fn pendulum_info(abi_version: u32) -> link::RunInfo {
    link::RunInfo {
        abi_version,
        scenario: "pendulum".into(),
        states: vec!["theta_dot".into(), "theta".into()],
        inputs: vec!["u".into()],
        period_s: 1e-3,
        lockstep: true,
        notify: false,
        measured_state: None,
    }
}

/// Runs `command` (10 s at most) and asserts it exits 2 saying `message` on stderr.
fn assert_refused(command: &mut std::process::Command, message: &str) {
    let mut child = command
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let started = std::time::Instant::now();
    while child.try_wait().unwrap().is_none() {
        assert!(
            started.elapsed() < std::time::Duration::from_secs(10),
            "the process hangs"
        );
        std::thread::sleep(std::time::Duration::from_millis(10));
    }
    let out = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    assert!(stderr.contains(message), "{stderr}");
}

#[test]
fn the_run_information_a_plant_publishes_reads_back_whole() {
    let services = link::Services::new(&link::new_run_id());
    let plant = link::node(&services.plant_node(), std::time::Duration::from_secs(10)).unwrap();
    let info = link::RunInfo {
        measured_state: Some(1),
        notify: true,
        lockstep: false,
        ..pendulum_info(link::ABI_VERSION)
    };
    let _service = link::publish_run_info(&plant, &services, &info).unwrap();
    let reader = link::node(
        &services.controller_node(),
        std::time::Duration::from_secs(10),
    )
    .unwrap();
    assert_eq!(link::read_run_info(&reader, &services).unwrap(), Some(info));
    let other = link::Services::new(&link::new_run_id());
    assert_eq!(link::read_run_info(&reader, &other).unwrap(), None);
}

#[test]
fn a_controller_refuses_a_plant_of_another_abi_naming_both_versions() {
    let run_id = link::new_run_id();
    let services = link::Services::new(&run_id);
    let plant = link::node(&services.plant_node(), std::time::Duration::from_secs(10)).unwrap();
    let _service = link::publish_run_info(&plant, &services, &pendulum_info(2)).unwrap();
    let dir = hil_tests::scratch_dir("abi-controller");
    let config = dir.join("controller-config.json");
    let resolved = hil::ResolvedScenario::load("pendulum").unwrap();
    std::fs::write(&config, serde_json::to_string(&resolved.config).unwrap()).unwrap();
    assert_refused(
        std::process::Command::new(hil_tests::bin("controller"))
            .arg("--config")
            .arg(&config)
            .args(["--run-id", &run_id]),
        "the plant speaks wire ABI v2, this controller v1",
    );
}

#[test]
fn a_plant_refuses_a_controller_of_another_abi_naming_both_versions() {
    let run_id = link::new_run_id();
    let services = link::Services::new(&run_id);
    let controller = link::node(
        &services.controller_node(),
        std::time::Duration::from_secs(10),
    )
    .unwrap();
    let _declared = link::declare_controller(&controller, &services, 3).unwrap();
    let dir = hil_tests::scratch_dir("abi-plant");
    assert_refused(
        std::process::Command::new(hil_tests::bin("plant-sim"))
            .args([
                "pendulum",
                "--lockstep",
                "--duration",
                "1",
                "--run-id",
                &run_id,
            ])
            .arg("--out")
            .arg(&*dir),
        "the controller speaks wire ABI v3, this plant v1",
    );
}
