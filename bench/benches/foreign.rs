//! A controller from outside the bench against the built-in one, in the same run: 10 s of the
//! pendulum in lock-step through `hil run` (`--controller-cmd` for the Rust client of
//! controller/example-client and the Python client of controller/python), each run's
//! sample-to-command latency and compute as its report.json gives them, and the ratios to the
//! built-in FNN controller. Needs the release binaries and `make deps`'s .venv.

use std::path::{Path, PathBuf};
use std::process::Command;

fn release(name: &str) -> PathBuf {
    let exe = std::env::current_exe().unwrap();
    let path = exe.parent().and_then(|d| d.parent()).unwrap().join(name);
    assert!(
        path.is_file(),
        "{} missing: cargo build --profile fat --workspace --bins (make bench does)",
        path.display()
    );
    path
}

/// (total p50, total p99, compute p50), ns, of one lock-step run.
fn run(label: &str, extra: &[&str]) -> (u64, u64, u64) {
    let dir =
        std::env::temp_dir().join(format!("hil-foreign-bench-{}-{label}", std::process::id()));
    let mut args = vec!["run", "pendulum", "--lockstep", "--overwrite", "--out"];
    let out = dir.to_str().unwrap().to_owned();
    args.push(&out);
    args.extend_from_slice(extra);
    let status = Command::new(release("hil")).args(&args).output().unwrap();
    assert!(
        status.status.success(),
        "{label}: {}",
        String::from_utf8_lossy(&status.stderr)
    );
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("report.json")).unwrap()).unwrap();
    let l = &report["latency_ns"];
    let get = |h: &str, p: &str| l[h][p].as_u64().unwrap();
    let _ = std::fs::remove_dir_all(&dir);
    (
        get("total", "p50"),
        get("total", "p99"),
        get("compute", "p50"),
    )
}

fn line(label: &str, (p50, p99, compute): (u64, u64, u64)) {
    println!(
        "  {label:<28} total p50 {:>7.2} µs  p99 {:>7.2} µs  compute p50 {:>6.2} µs",
        p50 as f64 / 1e3,
        p99 as f64 / 1e3,
        compute as f64 / 1e3
    );
}

fn main() {
    println!("machine: {}", hil_common::realtime::cpu_model());
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let python = root.join(".venv/bin/python");
    assert!(python.is_file(), "{} missing: make deps", python.display());
    let rust_cmd = format!(
        "{} --a 149.3003 --b 2214.3 --poles -10,-10",
        release("example-client").display()
    );
    let python_cmd = format!(
        "{} {} --a 149.3003 --b 2214.3 --poles=-10,-10",
        python.display(),
        root.join("controller/python/examples/pole_placement.py")
            .display()
    );
    println!("foreign controllers, pendulum 10 s lock-step (10001 samples), hil run's report");
    let builtin = run("builtin", &[]);
    let rust = run(
        "rust",
        &["--allowed-delay", "0.02", "--controller-cmd", &rust_cmd],
    );
    let py = run(
        "python",
        &["--allowed-delay", "0.02", "--controller-cmd", &python_cmd],
    );
    line("baseline: built-in FNN", builtin);
    line("Rust client (pole placement)", rust);
    line("Python client (pole placement)", py);
    let ratio = |a: u64, b: u64| a as f64 / b as f64;
    println!(
        "  ratio Rust / built-in, total p50: {:.2}x",
        ratio(rust.0, builtin.0)
    );
    println!(
        "  ratio Python / built-in, total p50: {:.2}x",
        ratio(py.0, builtin.0)
    );
    println!(
        "  ratio Python / Rust client, total p50: {:.2}x",
        ratio(py.0, rust.0)
    );
}
