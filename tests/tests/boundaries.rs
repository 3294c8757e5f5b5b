//! Crate boundaries, from `cargo tree`: the exported FMU and the plant models build on nothing
//! of the bench (no iceoryx2, fmi, bindgen, clap, hdrhistogram or hil-common), so the FMU builds
//! on a machine without libclang.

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
    assert_eq!(deps, ["pendulum-fmu", "plant-models"], "{deps:?}");
    for forbidden in BENCH_ONLY {
        assert!(
            !deps.iter().any(|d| d == forbidden),
            "{forbidden} in {deps:?}"
        );
    }
}

#[test]
fn the_plant_models_depend_on_nothing() {
    assert_eq!(dependencies("plant-models"), ["plant-models"]);
}
