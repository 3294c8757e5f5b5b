//! Crate boundaries, from `cargo tree`: the exported FMU and the plant models build on nothing
//! of the bench but its capacities (no iceoryx2, fmi, bindgen, clap, hdrhistogram or
//! hil-common), so the FMU builds on a machine without libclang; the controller's algorithms
//! (`fnn`) build without clap, iceoryx2 and the bench's process layer.

use std::process::Command;

/// The normal (non-dev, non-build) dependency tree of `package`, one crate name a line.
fn dependencies(package: &str) -> Vec<String> {
    let cargo = std::env::var_os("CARGO").unwrap_or_else(|| "cargo".into());
    let manifest = concat!(env!("CARGO_MANIFEST_DIR"), "/../Cargo.toml");
    let out = Command::new(cargo)
        .args([
            "tree",
            "--offline",
            "-e",
            "normal",
            "--prefix",
            "none",
            "--manifest-path",
        ])
        .arg(manifest)
        .args(["-p", package])
        .output()
        .expect("run cargo tree");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout)
        .lines()
        .filter_map(|l| l.split_whitespace().next().map(String::from))
        .collect()
}

const BENCH_ONLY: [&str; 8] = [
    "iceoryx2",
    "fmi",
    "fmi-sys",
    "bindgen",
    "clap",
    "hdrhistogram",
    "hil-common",
    "plant-sim",
];

#[test]
fn the_exported_fmu_depends_on_the_plant_models_alone() {
    let deps = dependencies("pendulum-fmu");
    assert_eq!(
        deps,
        ["pendulum-fmu", "plant-models", "hil-core"],
        "{deps:?}"
    );
    for forbidden in BENCH_ONLY {
        assert!(
            !deps.iter().any(|d| d == forbidden),
            "{forbidden} in {deps:?}"
        );
    }
}

#[test]
fn the_plant_models_depend_on_the_capacities_alone() {
    assert_eq!(dependencies("plant-models"), ["plant-models", "hil-core"]);
}

#[test]
fn the_controller_algorithms_build_without_the_process_layer() {
    let deps = dependencies("fnn");
    assert!(deps.iter().any(|d| d == "nalgebra"), "{deps:?}");
    for forbidden in BENCH_ONLY
        .iter()
        .chain(&["controller", "anyhow", "serde_json", "rtrb"])
    {
        assert!(
            !deps.iter().any(|d| d == forbidden),
            "{forbidden} in {deps:?}"
        );
    }
}

#[test]
fn the_controller_process_is_a_layer_over_the_algorithms() {
    let deps = dependencies("controller");
    for needed in ["fnn", "hil-common", "iceoryx2", "clap"] {
        assert!(deps.iter().any(|d| d == needed), "{needed} not in {deps:?}");
    }
    assert!(
        !deps.iter().any(|d| d == "plant-sim" || d == "fmi"),
        "{deps:?}"
    );
}
