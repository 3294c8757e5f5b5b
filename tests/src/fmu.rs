//! The project's FMU taken apart, edited and packed again, for the importer's tests.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use zip::write::SimpleFileOptions;

use crate::{bin, built_fmu};

/// A scenario file for `pendulum-fmu` with its FMU path and extra lines changed.
pub fn scenario_with(dir: &Path, fmu: &Path, edit: impl Fn(String) -> String) -> PathBuf {
    let base = hil_common::scenario::BUILTINS
        .iter()
        .find(|(n, _)| *n == "pendulum-fmu")
        .unwrap()
        .1;
    let text = edit(base.replace("${fmu_dir}/pendulum-fmi2.fmu", &fmu.display().to_string()));
    let path = dir.join("scenario.toml");
    std::fs::write(&path, text).unwrap();
    path
}

/// Runs `plant-sim` on `scenario` alone, with a 0.2 s startup timeout (no controller comes).
pub fn plant_sim(scenario: &Path, out: &Path) -> Output {
    Command::new(bin("plant-sim"))
        .arg(scenario)
        .args(["--run-id", "bad-fmu", "--startup-timeout", "0.2", "--out"])
        .arg(out)
        .output()
        .unwrap()
}

/// Asserts `plant-sim` refuses `scenario` with exit 2, every needle in its stderr, no panic.
pub fn assert_bad_fmu(scenario: &Path, dir: &Path, needles: &[&str]) {
    let result = plant_sim(scenario, &dir.join("out"));
    let stderr = String::from_utf8_lossy(&result.stderr);
    assert_eq!(result.status.code(), Some(2), "{stderr}");
    for needle in needles {
        assert!(stderr.contains(needle), "{needle:?} not in {stderr}");
    }
    assert!(!stderr.contains("panicked"), "{stderr}");
}

/// Repacks the real FMU with `entries` (name, bytes) in place of its own.
pub fn repack(path: &Path, entries: &[(&str, Vec<u8>)]) {
    let mut zip = zip::ZipWriter::new(std::fs::File::create(path).unwrap());
    for (name, bytes) in entries {
        zip.start_file(*name, SimpleFileOptions::default()).unwrap();
        zip.write_all(bytes).unwrap();
    }
    zip.finish().unwrap();
}

/// The built FMU's modelDescription.xml and its Linux library.
pub fn fmu_parts() -> (String, Vec<u8>) {
    fmu_parts_of(&built_fmu())
}

/// Where the FMI 2.0 and 3.0 standards put a Linux x86-64 library in the archive.
pub const FMI2_LIBRARY: &str = "binaries/linux64/pendulum_fmu.so";
/// See [`FMI2_LIBRARY`].
pub const FMI3_LIBRARY: &str = "binaries/x86_64-linux/pendulum_fmu.so";

/// The modelDescription.xml and Linux library of the FMU at `fmu`.
pub fn fmu_parts_of(fmu: &Path) -> (String, Vec<u8>) {
    let mut archive = zip::ZipArchive::new(std::fs::File::open(fmu).unwrap()).unwrap();
    let mut xml = String::new();
    std::io::Read::read_to_string(
        &mut archive.by_name("modelDescription.xml").unwrap(),
        &mut xml,
    )
    .unwrap();
    let mut lib = Vec::new();
    let entry = match archive.by_name(FMI3_LIBRARY).is_ok() {
        true => FMI3_LIBRARY,
        false => FMI2_LIBRARY,
    };
    std::io::Read::read_to_end(&mut archive.by_name(entry).unwrap(), &mut lib).unwrap();
    (xml, lib)
}

/// `hil run SCENARIO --lockstep --duration 3`: the (t, θ̇, θ, u) rows of its trajectory.
pub fn lockstep_rows(scenario: &Path, out: &Path) -> Vec<Vec<f64>> {
    let result = crate::run_hil(&[
        "run",
        scenario.to_str().unwrap(),
        "--lockstep",
        "--duration",
        "3",
        "--out",
        out.to_str().unwrap(),
    ]);
    // 3 s is too short to settle (exit 1), but the run completes.
    assert_eq!(
        result.status.code(),
        Some(1),
        "{}",
        String::from_utf8_lossy(&result.stderr)
    );
    crate::hil_rows(&out.join("trajectory.csv"))
        .into_iter()
        .map(|r| r[..4].to_vec())
        .collect()
}

/// A copy of the FMU at `src` at `dst`, every entry kept but its modelDescription.xml passed
/// through `edit`.
pub fn with_description(src: &Path, dst: &Path, edit: impl Fn(&str) -> String) {
    let mut archive = zip::ZipArchive::new(std::fs::File::open(src).unwrap()).unwrap();
    let mut entries: Vec<(String, Vec<u8>)> = Vec::new();
    for i in 0..archive.len() {
        let mut entry = archive.by_index(i).unwrap();
        if entry.is_dir() {
            continue;
        }
        let mut bytes = Vec::new();
        std::io::Read::read_to_end(&mut entry, &mut bytes).unwrap();
        let name = entry.name().to_owned();
        if name == "modelDescription.xml" {
            bytes = edit(&String::from_utf8(bytes).unwrap()).into_bytes();
        }
        entries.push((name, bytes));
    }
    let borrowed: Vec<(&str, Vec<u8>)> = entries
        .iter()
        .map(|(n, b)| (n.as_str(), b.clone()))
        .collect();
    repack(dst, &borrowed);
}
