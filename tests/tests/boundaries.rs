//! Crate boundaries, from `cargo tree`: the exported FMU and the plant models build on nothing
//! of the bench but its capacities (no iceoryx2, fmi, bindgen, clap, hdrhistogram or
//! hil-common), so the FMU builds on a machine without libclang; the controller's algorithms
//! (`fnn`) build without clap, iceoryx2 and the bench's process layer.

use std::process::Command;

/// `cargo ARGS --offline --manifest-path <the workspace's>`, its stdout; fails on an error.
fn cargo(args: &[&str]) -> Vec<u8> {
    let cargo = std::env::var_os("CARGO").unwrap_or_else(|| "cargo".into());
    let manifest = concat!(env!("CARGO_MANIFEST_DIR"), "/../Cargo.toml");
    let out = Command::new(cargo)
        .args(args)
        .args(["--offline", "--manifest-path", manifest])
        .output()
        .expect("run cargo");
    hil_tests::assert_exit(&out, 0);
    out.stdout
}

/// The normal (non-dev, non-build) dependency tree of `package`, one crate name a line.
fn dependencies(package: &str) -> Vec<String> {
    let out = cargo(&["tree", "-e", "normal", "--prefix", "none", "-p", package]);
    String::from_utf8_lossy(&out)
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
fn the_exported_fmu_depends_on_the_plant_models_and_the_shims_alone() {
    // The public FMU, its test-only twin (the same sources with fault injection) and the
    // model the bench links (no C symbols).
    for (fmu, expected) in [
        (
            "pendulum-fmu",
            &[
                "hil-fmu-export",
                "pendulum-fmu-model",
                "plant-models",
                "hil-core",
            ][..],
        ),
        (
            "pendulum-fmu-faulty",
            &["hil-fmu-export", "plant-models", "hil-core"],
        ),
        ("pendulum-fmu-model", &["plant-models", "hil-core"]),
    ] {
        let deps = dependencies(fmu);
        assert_eq!(deps[0], fmu);
        assert_eq!(deps[1..], *expected, "{deps:?}");
        for forbidden in BENCH_ONLY {
            assert!(
                !deps.iter().any(|d| d == forbidden),
                "{forbidden} in {deps:?}"
            );
        }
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
    // A controller FMU comes through the importer alone, never through the plant's crate.
    assert!(!deps.iter().any(|d| d == "plant-sim"), "{deps:?}");
    let fmi_users: Vec<&str> = ["hil-fmu-import", "fmi"]
        .into_iter()
        .filter(|c| deps.iter().any(|d| d == c))
        .collect();
    assert_eq!(fmi_users, ["hil-fmu-import", "fmi"], "{deps:?}");
}

#[test]
fn the_exported_controller_fmu_is_the_algorithms_and_the_shims_alone() {
    let deps = dependencies("fnn-fmu");
    for needed in ["fnn", "hil-fmu-export"] {
        assert!(deps.iter().any(|d| d == needed), "{needed} not in {deps:?}");
    }
    for forbidden in BENCH_ONLY.iter().chain(&["controller", "hil-fmu-import"]) {
        assert!(
            !deps.iter().any(|d| d == forbidden),
            "{forbidden} in {deps:?}"
        );
    }
    // The shims need nothing at all.
    assert_eq!(dependencies("hil-fmu-export"), ["hil-fmu-export"]);
}

#[test]
fn the_fmu_importer_serves_every_role_without_the_processes() {
    let deps = dependencies("hil-fmu-import");
    assert!(deps.iter().any(|d| d == "fmi"), "{deps:?}");
    for forbidden in [
        "plant-sim",
        "controller",
        "hil-bench",
        "iceoryx2",
        "clap",
        "hil-net",
    ] {
        assert!(
            !deps.iter().any(|d| d == forbidden),
            "{forbidden} in {deps:?}"
        );
    }
}

/// Module `name`'s `crate::` references outside comments and its test module.
fn references(dir: &std::path::Path, name: &str, modules: &[String]) -> Vec<String> {
    let text = std::fs::read_to_string(dir.join(format!("{name}.rs"))).unwrap();
    let code = text.split("#[cfg(test)]").next().unwrap_or("");
    let mut found = Vec::new();
    for line in code.lines().filter(|l| !l.trim_start().starts_with("//")) {
        for (i, _) in line.match_indices("crate::") {
            let rest = &line[i + "crate::".len()..];
            let module: String = rest
                .chars()
                .take_while(|c| c.is_ascii_lowercase() || *c == '_')
                .collect();
            if module != name && modules.contains(&module) && !found.contains(&module) {
                found.push(module);
            }
        }
    }
    found
}

/// A cycle among the modules of the crate in `src`, if there is one.
fn import_cycle(src: &str) -> Option<Vec<String>> {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("..")
        .join(src);
    let mut modules: Vec<String> = std::fs::read_dir(&dir)
        .unwrap()
        .filter_map(|e| {
            let name = e.unwrap().file_name().into_string().unwrap();
            let module = name.strip_suffix(".rs")?.to_owned();
            (module != "lib" && module != "main").then_some(module)
        })
        .collect();
    modules.sort();
    let graph: Vec<(String, Vec<String>)> = modules
        .iter()
        .map(|m| (m.clone(), references(&dir, m, &modules)))
        .collect();
    let edges = |m: &str| graph.iter().find(|(n, _)| n == m).map(|(_, e)| e.clone());
    fn walk(
        path: &mut Vec<String>,
        edges: &dyn Fn(&str) -> Option<Vec<String>>,
    ) -> Option<Vec<String>> {
        let last = path.last().unwrap().clone();
        for next in edges(&last).unwrap_or_default() {
            if let Some(at) = path.iter().position(|p| *p == next) {
                let mut cycle = path[at..].to_vec();
                cycle.push(next);
                return Some(cycle);
            }
            path.push(next);
            if let Some(c) = walk(path, edges) {
                return Some(c);
            }
            path.pop();
        }
        None
    }
    modules
        .iter()
        .find_map(|m| walk(&mut vec![m.clone()], &edges))
}

#[test]
fn no_crate_has_an_import_cycle_among_its_modules() {
    for src in [
        "controller/fnn/src",
        "controller/src",
        "bench/src",
        "plant-sim/src",
        "plant-sim/models/src",
        "common/src",
        "fmu/src",
        "fmu/model/src",
        "fmu/import/src",
        "fmu/export/src",
        "fmu/controller/src",
    ] {
        assert_eq!(import_cycle(src), None, "{src}");
    }
}

/// The names of the workspace's own packages.
fn project_crates() -> Vec<String> {
    let out = cargo(&["metadata", "--no-deps", "--format-version", "1"]);
    let meta: serde_json::Value = serde_json::from_slice(&out).expect("metadata JSON");
    meta["packages"]
        .as_array()
        .expect("packages")
        .iter()
        .filter_map(|p| p["name"].as_str().map(String::from))
        .collect()
}

#[test]
fn the_example_client_needs_the_wire_crate_and_iceoryx2_alone() {
    let ours = project_crates();
    assert!(ours.len() >= 12, "{ours:?}");
    let deps = dependencies("hil-example-client");
    let mut own: Vec<&String> = deps.iter().filter(|d| ours.contains(d)).collect();
    own.sort();
    own.dedup();
    assert_eq!(own, ["hil-example-client", "hil-wire"], "{deps:?}");
    assert!(deps.iter().any(|d| d == "iceoryx2"), "{deps:?}");
    for forbidden in [
        "clap",
        "fmi",
        "hdrhistogram",
        "sha2",
        "nalgebra",
        "serde_json",
    ] {
        assert!(
            !deps.iter().any(|d| d == forbidden),
            "{forbidden} in {deps:?}"
        );
    }
    let wire = dependencies("hil-wire");
    assert_eq!(
        wire.iter().filter(|d| ours.contains(d)).collect::<Vec<_>>(),
        ["hil-wire"],
        "{wire:?}"
    );
}

/// Every (package, features) a build resolves, normal and build edges, one `name vX|features`
/// a line.
fn resolved_features(selection: &[&str]) -> std::collections::BTreeSet<String> {
    let format = [
        "tree",
        "-e",
        "normal,build",
        "--prefix",
        "none",
        "--format",
        "{p}|{f}",
    ];
    let out = cargo(&[&format[..], selection].concat());
    String::from_utf8_lossy(&out)
        .lines()
        .map(|l| l.replace(" (*)", "").replace(" (proc-macro)", ""))
        .collect()
}

/// `make run` builds the Makefile's RUN_CRATES; `make test` then builds the workspace. Every
/// package `make run` builds gets the features the workspace build gives it (bench/pins asks
/// for them), so `make test` rebuilds only the crates that take the zenoh link.
#[test]
fn make_tests_build_reuses_every_unit_of_make_runs_but_the_zenoh_crates() {
    let makefile = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../Makefile"))
        .expect("the Makefile");
    let run_crates: Vec<&str> = makefile
        .lines()
        .find_map(|l| l.strip_prefix("RUN_CRATES := "))
        .expect("RUN_CRATES in the Makefile")
        .split_whitespace()
        .collect();
    assert!(run_crates.contains(&"hil-bench"), "{run_crates:?}");
    let workspace = resolved_features(&["--workspace"]);
    let differ: Vec<String> = resolved_features(&run_crates)
        .difference(&workspace)
        .map(|l| l.split(' ').next().unwrap_or_default().to_owned())
        .collect();
    assert_eq!(
        differ,
        ["controller", "hil-bench", "hil-net", "plant-sim"],
        "make test would rebuild these and everything above them"
    );
}

/// The project's own Rust files under `dir` (not the vendored crates or build output).
fn rust_files(dir: &std::path::Path, found: &mut Vec<std::path::PathBuf>) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for path in entries.flatten().map(|e| e.path()) {
        let name = path.file_name().and_then(|n| n.to_str()).unwrap_or("");
        if path.is_dir() && !matches!(name, "target" | "vendor" | "runs" | ".git" | ".venv") {
            rust_files(&path, found);
        } else if name.ends_with(".rs") {
            found.push(path);
        }
    }
}

/// The reason a file may run over 800 lines, stated in its module doc.
const LONG_FILE: &str = "//! Longer than 800 lines:";

#[test]
fn no_file_runs_over_800_lines_without_a_stated_reason() {
    let root = std::path::Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/.."));
    let mut files = Vec::new();
    rust_files(root, &mut files);
    assert!(files.len() > 100, "{} files found", files.len());
    let long: Vec<String> = files
        .iter()
        .filter_map(|f| {
            let text = std::fs::read_to_string(f).ok()?;
            let stated = text.lines().any(|l| l.starts_with(LONG_FILE));
            let n = text.lines().count();
            (n > 800 && !stated).then(|| format!("{} ({n} lines)", f.display()))
        })
        .collect();
    assert!(
        long.is_empty(),
        "over 800 lines, no `{LONG_FILE}`: {long:?}"
    );
}

/// The layers, bottom up (docs/architecture.md, "Layers"): each crate depends only on crates of
/// layers below its own.
const LAYERS: [(&str, &[&str]); 7] = [
    (
        "core",
        &["hil-core", "hil-wire", "hil-fmu-export", "hil-feature-pins"],
    ),
    ("models", &["plant-models", "fnn"]),
    (
        "edges",
        &[
            "hil-common",
            "hil-net",
            "hil-fmu-import",
            "pendulum-fmu-model",
            "hil-example-client",
        ],
    ),
    (
        "exports",
        &["pendulum-fmu", "pendulum-fmu-faulty", "fnn-fmu"],
    ),
    ("processes", &["plant-sim", "controller"]),
    ("bench", &["hil-bench"]),
    ("tests", &["hil-tests"]),
];

#[test]
fn every_crate_has_a_layer_and_depends_only_on_the_layers_below() {
    let layer_of = |name: &str| LAYERS.iter().position(|(_, crates)| crates.contains(&name));
    let out = cargo(&["metadata", "--no-deps", "--format-version", "1"]);
    let meta: serde_json::Value = serde_json::from_slice(&out).expect("metadata JSON");
    let mut problems = Vec::new();
    for package in meta["packages"].as_array().expect("packages") {
        let name = package["name"].as_str().unwrap_or_default();
        let Some(layer) = layer_of(name) else {
            problems.push(format!("{name} has no layer"));
            continue;
        };
        let normal = package["dependencies"].as_array().into_iter().flatten();
        for dep in normal.filter(|d| d["kind"].is_null()) {
            let dep = dep["name"].as_str().unwrap_or_default();
            match layer_of(dep) {
                Some(below) if below < layer => {}
                Some(other) => problems.push(format!(
                    "{name} ({}) depends on {dep} ({})",
                    LAYERS[layer].0, LAYERS[other].0
                )),
                None => {}
            }
        }
    }
    assert!(problems.is_empty(), "{problems:#?}");
}
