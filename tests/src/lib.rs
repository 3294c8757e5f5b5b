//! Helpers for the end-to-end tests: a seeded RNG, scratch folders and the `hil` binary.

pub mod certs;
pub mod end_stop;
pub mod fmu;
pub mod netns;

use std::path::PathBuf;
use std::sync::atomic::{AtomicU32, Ordering};

/// xorshift64*: deterministic, dependency-free random numbers for property tests.
pub struct Rng(u64);

impl Rng {
    /// A generator seeded with `seed` (0 counts as 1).
    pub fn new(seed: u64) -> Self {
        Self(seed.max(1))
    }

    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_F491_4F6C_DD1D)
    }

    /// Uniform in [lo, hi).
    pub fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// A scratch folder under the system temp dir: removed when the test passes, kept (and its
/// path printed) when it fails, so the evidence stays.
#[derive(Debug)]
pub struct Scratch {
    path: PathBuf,
}

impl std::ops::Deref for Scratch {
    type Target = std::path::Path;
    fn deref(&self) -> &std::path::Path {
        &self.path
    }
}

impl AsRef<std::path::Path> for Scratch {
    fn as_ref(&self) -> &std::path::Path {
        &self.path
    }
}

impl AsRef<std::ffi::OsStr> for Scratch {
    fn as_ref(&self) -> &std::ffi::OsStr {
        self.path.as_os_str()
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        if std::thread::panicking() {
            eprintln!("test failed: its files are kept in {}", self.path.display());
        } else {
            let _ = std::fs::remove_dir_all(&self.path);
        }
    }
}

/// A fresh empty folder under the system temp dir, unique per call.
pub fn scratch_dir(label: &str) -> Scratch {
    static COUNTER: AtomicU32 = AtomicU32::new(0);
    let n = COUNTER.fetch_add(1, Ordering::Relaxed);
    let dir = std::env::temp_dir().join(format!("hil-test-{label}-{}-{n}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("temp dir");
    Scratch { path: dir }
}

/// A workspace binary of the same build profile as the running test.
pub fn bin(name: &str) -> PathBuf {
    let exe = std::env::current_exe().expect("test executable path");
    let profile_dir = exe
        .parent()
        .and_then(|deps| deps.parent())
        .expect("target/<profile>/deps");
    let bin = profile_dir.join(name);
    assert!(
        bin.exists(),
        "{} is missing: build the binaries with the same profile first (make test does)",
        bin.display()
    );
    bin
}

/// The `hil` binary of the same build profile as the running test.
pub fn hil_bin() -> PathBuf {
    bin("hil")
}

/// Runs `hil` with `args`.
pub fn run_hil(args: &[&str]) -> std::process::Output {
    std::process::Command::new(hil_bin())
        .args(args)
        .stdin(std::process::Stdio::null())
        .output()
        .expect("run hil")
}

/// What [`run_real_time`] adds to a run's flags, whole: event wake-ups at SCHED_FIFO with the
/// budget and open-loop gates opened, for a run a test starts and waits on itself.
pub const REAL_TIME_GATES_OPEN: [&str; 8] = [
    "--wake",
    "event",
    "--rt-priority",
    "10",
    "--max-fraction",
    "1e6",
    "--max-open-loop",
    "0.5",
];

/// `hil run ARGS` in real time for a functional test: the budget gates are opened wide
/// (`--max-fraction 1e6`, and `--max-open-loop 0.5` unless ARGS set it). A noisy host can push
/// every sample's p99.9 delay past the budget, or stall the controller for a few dozen periods;
/// that is measured (`make run`, benchmarks) and the gates themselves are tested on their own.
/// The CI host of 2026-12-21 (plant wake-up p99 480 µs at SCHED_FIFO) left a Python controller
/// 23 periods without an answer in a run that balanced.
///
/// The loop runs as it should on a busy machine: event wake-ups (unless ARGS choose) and
/// SCHED_FIFO (`--rt-priority 10`). Measured while a release build loaded both cores: spin at
/// the default policy missed 3204 of 5001 periods and the pendulum fell; event wake-ups at
/// SCHED_FIFO missed 8.
///
/// A run that fails where its report puts misses on the host (samples the plant itself sent
/// after their deadline) runs once more, into the same folder, and says so on stderr. It never
/// skips: the second result is what the test judges.
pub fn run_real_time(args: &[&str]) -> std::process::Output {
    assert_eq!(args.first(), Some(&"run"));
    let mut all = args.to_vec();
    all.extend(["--max-fraction", "1e6", "--rt-priority", "10"]);
    if !args.contains(&"--max-open-loop") {
        all.extend(["--max-open-loop", "0.5"]);
    }
    if !args.contains(&"--wake") {
        all.extend(["--wake", "event"]);
    }
    let first = run_hil(&all);
    if first.status.code() == Some(0) {
        return first;
    }
    let Some(late) = host_late_misses(args, &first) else {
        return first;
    };
    eprintln!(
        "run_real_time: `hil {}` failed (exit {:?}) with {late} deadline misses the host caused \
         (samples sent after their own deadline); running it once more",
        args.join(" "),
        first.status.code()
    );
    all.push("--overwrite");
    run_hil(&all)
}

/// The report's `misses_published_late` when it is above zero.
fn host_late_misses(args: &[&str], result: &std::process::Output) -> Option<u64> {
    let report: serde_json::Value = match args.iter().position(|a| *a == "--out") {
        Some(i) => {
            let path = std::path::Path::new(args[i + 1]).join("report.json");
            serde_json::from_str(&std::fs::read_to_string(path).ok()?).ok()?
        }
        None => serde_json::from_slice(&result.stdout).ok()?,
    };
    report["misses_published_late"]
        .as_u64()
        .filter(|late| *late > 0)
}

/// `hil run SCENARIO MODE --json --out OUT` (MODE `--lockstep`, `--open-loop`...).
pub fn run_json(
    scenario: &std::path::Path,
    mode: &str,
    out: &std::path::Path,
) -> std::process::Output {
    run_hil(&[
        "run",
        scenario.to_str().expect("UTF-8 path"),
        mode,
        "--json",
        "--out",
        out.to_str().expect("UTF-8 path"),
    ])
}

/// Asserts a command exited with `code`, showing its stderr otherwise.
pub fn assert_exit(result: &std::process::Output, code: i32) {
    assert_eq!(
        result.status.code(),
        Some(code),
        "{}",
        String::from_utf8_lossy(&result.stderr)
    );
}

/// Asserts a command exited with `code` and parses its stdout as JSON.
pub fn json_exiting(result: &std::process::Output, code: i32) -> serde_json::Value {
    assert_exit(result, code);
    serde_json::from_slice(&result.stdout).expect("JSON on stdout")
}

/// Asserts a command exited 0 (showing its stderr otherwise) and parses its stdout as JSON.
pub fn ok_json(result: &std::process::Output) -> serde_json::Value {
    json_exiting(result, 0)
}

/// The project's virtualenv Python with the FMI peer tools (`make deps` creates it), or
/// `$HIL_PYTHON`.
pub fn venv_python() -> PathBuf {
    let venv = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../.venv/bin/python");
    let python = std::env::var_os("HIL_PYTHON")
        .map(PathBuf::from)
        .unwrap_or(venv);
    assert!(
        python.exists(),
        "{} is missing: `make deps` creates the virtualenv with fmpy and libcosimpy",
        python.display()
    );
    python
}

/// The text of a built-in scenario, for tests that run an edited copy.
pub fn builtin_text(name: &str) -> String {
    hil_common::scenario::BUILTINS
        .iter()
        .find(|(n, _)| *n == name)
        .unwrap_or_else(|| panic!("no built-in scenario {name}"))
        .1
        .to_owned()
}

/// `hil run SCENARIO --lockstep --json --out OUT`.
pub fn run_lockstep(scenario: &str, out: &std::path::Path) -> std::process::Output {
    run_hil(&[
        "run",
        scenario,
        "--lockstep",
        "--json",
        "--out",
        out.to_str().expect("UTF-8 path"),
    ])
}

/// The lines of a HIL run's trajectory.csv past its run-id tag line: the header, then the rows.
pub fn hil_csv_lines(path: &std::path::Path) -> Vec<String> {
    let text = std::fs::read_to_string(path).expect("trajectory.csv");
    let mut lines = text.lines();
    let tag = lines.next().expect("a tag line");
    assert!(
        tag.starts_with(plant_sim::record::CSV_TAG),
        "{} starts with {tag}, not its run-id tag",
        path.display()
    );
    let mut lines: Vec<String> = lines.map(String::from).collect();
    // A writer killed mid-line leaves its last line cut short: it is no row.
    if !text.ends_with('\n') {
        lines.pop();
    }
    lines
}

/// The rows of a plain CSV with one header line (an open-loop trajectory.csv, a peer tool's).
pub fn csv_rows(path: &std::path::Path) -> Vec<Vec<f64>> {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    text.lines().skip(1).map(numbers).collect()
}

/// A CSV line's numbers (`NaN` and `inf` included).
fn numbers(line: &str) -> Vec<f64> {
    line.split(',')
        .map(|v| v.parse().unwrap_or_else(|_| panic!("`{v}` in {line}")))
        .collect()
}

/// The header of a HIL run's trajectory.csv.
pub fn hil_header(path: &std::path::Path) -> String {
    hil_csv_lines(path).swap_remove(0)
}

/// The rows of a HIL run's trajectory.csv, as numbers (`NaN` and `inf` included).
pub fn hil_rows(path: &std::path::Path) -> Vec<Vec<f64>> {
    hil_csv_lines(path)
        .iter()
        .skip(1)
        .map(|l| numbers(l))
        .collect()
}

/// A report.json whose controller was `compute_ms` slow a step against a budget it cannot meet:
/// failed, with the consumed delay well over the allowed one and the compute where it was put.
pub fn assert_too_slow_for_its_budget(report: &serde_json::Value, compute_ms: u64) {
    assert_eq!(report["pass"], false);
    let fraction = report["consumed_fraction"].as_f64().unwrap();
    assert!(fraction > 1.5, "consumed {fraction} of the budget");
    let compute = report["latency_ns"]["compute"]["p50"].as_u64().unwrap();
    assert!(
        compute >= compute_ms * 1_000_000,
        "compute p50 {compute} ns"
    );
}

/// The "CPU C s of W s" a client of controller/ prints at its end, from its log.
pub fn cpu_and_wall(log: &std::path::Path) -> (f64, f64) {
    let text = std::fs::read_to_string(log).unwrap_or_else(|e| panic!("{}: {e}", log.display()));
    let figures = text.lines().find_map(|l| {
        let rest = l.split("CPU ").nth(1)?;
        let mut words = rest.split_whitespace();
        let cpu = words.next()?.parse().ok()?;
        let wall = words.nth(2)?.parse().ok()?;
        Some((cpu, wall))
    });
    figures.unwrap_or_else(|| panic!("no CPU figures in {text}"))
}

/// θ̈ = a θ + b u of the pendulum scenario near the top, as the example clients take it.
pub const PENDULUM_A: f64 = 149.3003;
/// See [`PENDULUM_A`].
pub const PENDULUM_B: f64 = 2214.3;

/// `PYTHON controller/python/examples/pole_placement.py --a A --b B --poles=P,P ARGS`: the Python
/// pole-placement example with the double pole `pole`.
pub fn python_pole_placement(pole: f64, args: &str) -> String {
    let example = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../controller/python/examples/pole_placement.py"
    );
    format!(
        "{} {example} --a {PENDULUM_A} --b {PENDULUM_B} --poles={pole},{pole} {args}",
        venv_python().display()
    )
}

/// The closed-form delay margin of u = −K x on θ̈ = a θ + b u: L(jω) = (b k₁ jω + b k₂)/(−ω² − a)
/// crosses |L| = 1 where w = ω² solves w² + (2a − b²k₁²) w + a² − b²k₂² = 0; the phase margin
/// there is atan2(b k₁ ω, b k₂), and the delay margin PM / ω.
pub fn closed_form_margin(a: f64, b: f64, k: [f64; 2]) -> f64 {
    let (p, q) = (b * k[0], b * k[1]);
    let (lin, c) = (2.0 * a - p * p, a * a - q * q);
    let w = (-lin + (lin * lin - 4.0 * c).sqrt()) / 2.0;
    let omega = w.sqrt();
    (p * omega).atan2(q) / omega
}

/// Packs the project's FMU into target/fmu (where `${fmu_dir}` points) and returns it.
pub fn built_fmu() -> PathBuf {
    build_fmus(None)
}

/// Runs `command` to its end; its stdout, after asserting it succeeded (else its stderr).
pub fn stdout_of(command: &mut std::process::Command) -> String {
    let out = command
        .output()
        .unwrap_or_else(|e| panic!("{command:?}: {e}"));
    assert!(
        out.status.success(),
        "{command:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

/// The test-only FMI 2.0 FMU of `fmu/faulty` (`fail_at` fault injection), packed by
/// `hil fmu build --test-fmus` beside the public ones.
pub fn faulty_fmu() -> PathBuf {
    let text =
        stdout_of(std::process::Command::new(hil_bin()).args(["fmu", "build", "--test-fmus"]));
    let line = text
        .lines()
        .find(|l| l.ends_with("pendulum-faulty-fmi2.fmu"))
        .unwrap_or_else(|| panic!("no faulty FMU in {text}"));
    PathBuf::from(line.trim_start_matches("wrote "))
}

/// `hil fmu build [--out DIR]`: the project's FMUs; the FMI 2.0 one's path.
pub fn build_fmus(dir: Option<&std::path::Path>) -> PathBuf {
    let mut command = std::process::Command::new(hil_bin());
    command.args(["fmu", "build"]);
    if let Some(dir) = dir {
        command.arg("--out").arg(dir);
    }
    let out = command.output().unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let line = String::from_utf8_lossy(&out.stdout)
        .lines()
        .next()
        .unwrap()
        .to_owned();
    PathBuf::from(line.trim_start_matches("wrote "))
}

/// The pid of the `controller` process whose configuration lies in `out`.
pub fn controller_pid(out: &std::path::Path) -> Option<i32> {
    pid_of("controller", out)
}

/// The pid of the `controller` or `plant-sim` process whose configuration lies in `out`.
pub fn pid_of(process: &str, out: &std::path::Path) -> Option<i32> {
    let file = match process {
        "controller" => "controller-config.json",
        _ => "plant-config.json",
    };
    let config = out.join(file).display().to_string();
    let started = format!("{process} --config");
    for entry in std::fs::read_dir("/proc").ok()?.flatten() {
        let Ok(pid) = entry.file_name().to_string_lossy().parse::<i32>() else {
            continue;
        };
        let cmdline = std::fs::read(entry.path().join("cmdline")).unwrap_or_default();
        let text = String::from_utf8_lossy(&cmdline).replace('\0', " ");
        if text.contains(&started) && text.contains(&config) {
            return Some(pid);
        }
    }
    None
}

/// A PNG's pixels as RGB triples (an alpha channel dropped), e.g. a headless browser's screenshot.
pub fn png_rgb(path: &std::path::Path) -> Vec<[u8; 3]> {
    let file = std::fs::File::open(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut decoder = png::Decoder::new(std::io::BufReader::new(file));
    decoder.set_transformations(png::Transformations::normalize_to_color8());
    let mut reader = decoder.read_info().expect("a PNG");
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut buf).expect("a PNG frame");
    let step = info.color_type.samples();
    buf[..info.buffer_size()]
        .chunks(step)
        .map(|p| match step {
            1 | 2 => [p[0]; 3],
            _ => [p[0], p[1], p[2]],
        })
        .collect()
}
