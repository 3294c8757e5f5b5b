//! Transport round trip: the bench's link against raw iceoryx2 and Unix datagram sockets.
//!
//! Method: this process plays the plant. Each transport does 3 runs of 100,000 round trips (one
//! sample out, one command back) with the same payload types (`PlantSample`, `Command`) after
//! 10,000 warm-up trips, timing each with `Instant`; the figures are the median of the 3 runs'
//! percentiles.
//! - **link**: the bench's own services (`hil_common::link`) answered by the real `controller`
//!   binary running the pendulum FNN; its reported compute time is subtracted per trip. Both wake
//!   modes: spin, and event (the plant notifies an iceoryx2 event, the controller sleeps on it).
//! - **raw iceoryx2**: the same payloads over a bare publish-subscribe pair, echoed by a child
//!   copy of this benchmark that spins.
//! - **UDS**: a Unix datagram socket pair, echoed by a child that spins on non-blocking receive.
//!
//! - **zenoh**: the bench's link over a zenoh peer session (`hil_net`, issue 13) answered by the
//!   real `controller` binary, on loopback TCP and across a veth pair into a network namespace
//!   (root only; the row says why when it cannot), 3 runs of 20,000 trips after 2,000.
//! - **raw zenoh**: the same payloads' bytes over a bare zenoh peer pair on loopback TCP (scouting
//!   off, as the link's): this process spins on its subscriber's channel as the plant does; a
//!   child copy of this benchmark answers in the same wake mode as the controller (spinning on
//!   `try_recv`, or blocking in `recv`), and from the subscriber's callback as zenoh's `z_pong`
//!   does. The zenoh link's ratios are against the raw pair of its wake mode.
//! - **zenoh split at 1 kHz**: the share of the pendulum's delay budget a 10 s real-time `hil run
//!   --transport zenoh` consumes, beside the same run over iceoryx2.
//!
//! - **pinned**: the raw pair and the spinning link again with this process on CPU 0 and the echo
//!   or controller on CPU 1 (`controller --cpu 1 --plant-cpu 0`: pinned apart, it never yields).
//!
//! Ratios printed: link / raw iceoryx2 at p50 (target ≤ 1.2) and p99 (target ≤ 1.5), unpinned and
//! pinned; UDS / link (target ≥ 2), zenoh / raw iceoryx2 and zenoh / UDS.

use std::os::unix::net::UnixDatagram;
use std::process::{Child, Command as Process, Stdio};
use std::time::{Duration, Instant};

use hil_common::link::{self, Command, PlantSample, Services, FLAG_END};
use iceoryx2::prelude::*;

#[path = "link/zenoh.rs"]
mod zenoh_pair;
use zenoh_pair::{raw_zenoh, raw_zenoh_echo, zenoh_link, Veth};

const TRIPS: usize = 100_000;
const WARMUP: usize = 10_000;
const RUNS: usize = 3;

#[derive(Clone, Copy)]
struct Figures {
    p50: f64,
    p99: f64,
    p999: f64,
}

fn percentiles(mut ns: Vec<u64>) -> Figures {
    ns.sort_unstable();
    let at = |q: f64| ns[((ns.len() - 1) as f64 * q).round() as usize] as f64 / 1000.0;
    Figures {
        p50: at(0.5),
        p99: at(0.99),
        p999: at(0.999),
    }
}

fn median_of(runs: Vec<Figures>) -> Figures {
    let pick = |f: fn(&Figures) -> f64| {
        let mut v: Vec<f64> = runs.iter().map(f).collect();
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    Figures {
        p50: pick(|f| f.p50),
        p99: pick(|f| f.p99),
        p999: pick(|f| f.p999),
    }
}

/// Times `RUNS` × `TRIPS` round trips after `WARMUP`; `trip(seq)` does one and returns the ns
/// to subtract (the controller's compute time, or 0).
fn time_trips(trip: impl FnMut(u64) -> u64) -> Figures {
    time_n_trips(TRIPS, WARMUP, trip)
}

/// [`time_trips`] with `trips` timed after `warmup`.
fn time_n_trips(trips: usize, warmup: usize, mut trip: impl FnMut(u64) -> u64) -> Figures {
    let mut runs = Vec::new();
    let mut seq = 0;
    for _ in 0..RUNS {
        let mut ns = Vec::with_capacity(trips);
        for i in 0..warmup + trips {
            seq += 1;
            let start = Instant::now();
            let subtract = trip(seq);
            if i >= warmup {
                ns.push((start.elapsed().as_nanos() as u64).saturating_sub(subtract));
            }
        }
        runs.push(percentiles(ns));
    }
    median_of(runs)
}

/// What a plant tells its controller before the first sample (docs/wire.md): the pendulum
/// at 1 kHz in lock-step, woken as `wake` says.
fn pendulum_info(wake: &str) -> link::RunInfo {
    link::RunInfo {
        abi_version: link::ABI_VERSION,
        scenario: "pendulum".into(),
        states: vec!["theta_dot".into(), "theta".into()],
        inputs: vec!["u".into()],
        period_s: 1e-3,
        lockstep: true,
        notify: wake == "event",
        measured_state: None,
    }
}

fn sample(seq: u64) -> PlantSample {
    let mut s = PlantSample {
        seq,
        states: 2,
        inputs: 1,
        ..PlantSample::default()
    };
    s.x[0] = 1e-3 * (seq % 7) as f64;
    s.x[1] = 1e-3;
    s.xdot[0] = 0.1;
    s.xdot[1] = s.x[0];
    s
}

/// The pinned rows' CPUs, if any: (this process, the echo or controller).
static ECHO_CPU: std::sync::Mutex<Option<(usize, usize)>> = std::sync::Mutex::new(None);

fn spawn_self(role: &str, arg: &str) -> Child {
    let cpu = ECHO_CPU.lock().unwrap().map(|c| c.1.to_string());
    Process::new(std::env::current_exe().unwrap())
        .env("HIL_LINK_BENCH_ROLE", role)
        .env("HIL_LINK_BENCH_ARG", arg)
        .env("HIL_LINK_BENCH_CPU", cpu.unwrap_or_default())
        .stdin(Stdio::null())
        .spawn()
        .expect("spawn echo child")
}

fn raw_names(run_id: &str) -> (ServiceName, ServiceName) {
    (
        ServiceName::new(&format!("raw-bench/{run_id}/ping")).unwrap(),
        ServiceName::new(&format!("raw-bench/{run_id}/pong")).unwrap(),
    )
}

/// Child: echo raw iceoryx2 samples as commands until the END flag.
fn raw_echo(run_id: &str) {
    let node = link::node(
        &format!("raw-echo/{run_id}"),
        std::time::Duration::from_secs(10),
    )
    .unwrap();
    let (ping, pong) = raw_names(run_id);
    let sub = node
        .service_builder(&ping)
        .publish_subscribe::<PlantSample>()
        .open_or_create()
        .unwrap()
        .subscriber_builder()
        .create()
        .unwrap();
    let publisher = node
        .service_builder(&pong)
        .publish_subscribe::<Command>()
        .open_or_create()
        .unwrap()
        .publisher_builder()
        .create()
        .unwrap();
    loop {
        if let Some(s) = sub.receive().unwrap() {
            let reply = Command {
                seq: s.seq,
                ..Command::default()
            };
            let end = s.flags & FLAG_END != 0;
            drop(s);
            publisher.send_copy(reply).unwrap();
            if end {
                return;
            }
        }
    }
}

fn raw_iceoryx2() -> Figures {
    let run_id = link::new_run_id();
    let node = link::node(
        &format!("raw-ping/{run_id}"),
        std::time::Duration::from_secs(10),
    )
    .unwrap();
    let (ping, pong) = raw_names(&run_id);
    let ping_service = node
        .service_builder(&ping)
        .publish_subscribe::<PlantSample>()
        .open_or_create()
        .unwrap();
    let publisher = ping_service.publisher_builder().create().unwrap();
    let sub = node
        .service_builder(&pong)
        .publish_subscribe::<Command>()
        .open_or_create()
        .unwrap()
        .subscriber_builder()
        .create()
        .unwrap();
    let mut child = spawn_self("raw", &run_id);
    while ping_service.dynamic_config().number_of_subscribers() == 0 {
        std::thread::sleep(Duration::from_millis(1));
    }
    std::thread::sleep(Duration::from_millis(50));
    let figures = time_trips(|seq| {
        publisher.send_copy(sample(seq)).unwrap();
        loop {
            if let Some(c) = sub.receive().unwrap() {
                if c.seq == seq {
                    return 0;
                }
            }
        }
    });
    publisher
        .send_copy(PlantSample {
            flags: FLAG_END,
            ..sample(u64::MAX)
        })
        .unwrap();
    let _ = child.wait();
    figures
}

/// This thread's CPUs before the pinned rows.
static UNPINNED: std::sync::Mutex<Option<libc::cpu_set_t>> = std::sync::Mutex::new(None);

/// Pins this thread to `plant` and the echoes and controllers started next to `echo`; `None`
/// gives this thread the CPUs it had back and stops pinning the others.
fn pin_rows(cpus: Option<(usize, usize)>) {
    let size = std::mem::size_of::<libc::cpu_set_t>();
    let mut unpinned = UNPINNED.lock().unwrap();
    // SAFETY: cpu_set_t buffers of their own size, read and written by the kernel.
    unsafe {
        let set = match cpus {
            Some((plant, _)) => {
                let mut before: libc::cpu_set_t = std::mem::zeroed();
                libc::sched_getaffinity(0, size, &mut before);
                unpinned.get_or_insert(before);
                let mut set: libc::cpu_set_t = std::mem::zeroed();
                libc::CPU_SET(plant, &mut set);
                set
            }
            None => unpinned.take().expect("pinned before"),
        };
        libc::sched_setaffinity(0, size, &set);
    }
    *ECHO_CPU.lock().unwrap() = cpus;
}

#[allow(
    clippy::too_many_lines,
    reason = "one link configuration measured end to end: spawn, pin, warm up, time, collect"
)]
fn bench_link(wake: &str) -> Figures {
    let run_id = link::new_run_id();
    let services = Services::new(&run_id);
    let node = link::node(&services.plant_node(), std::time::Duration::from_secs(10)).unwrap();
    let info = pendulum_info(wake);
    let _info = link::publish_run_info(&node, &services, &info).unwrap();
    let samples = link::sample_service(&node, &services).unwrap();
    let commands = link::command_service(&node, &services).unwrap();
    let publisher = samples.publisher_builder().create().unwrap();
    let sub = commands.subscriber_builder().create().unwrap();
    let notifier = (wake == "event").then(|| {
        link::wake_service(&node, &services)
            .unwrap()
            .notifier_builder()
            .create()
            .unwrap()
    });
    let dir = std::env::temp_dir().join(format!("hil-link-bench-{run_id}"));
    std::fs::create_dir_all(&dir).unwrap();
    let config = dir.join("controller-config.json");
    std::fs::write(
        &config,
        serde_json::to_string(&hil::ResolvedScenario::load("pendulum").unwrap().config).unwrap(),
    )
    .unwrap();
    let exe = std::env::current_exe().unwrap();
    let controller_bin = exe
        .parent()
        .and_then(|d| d.parent())
        .unwrap()
        .join("controller");
    assert!(
        controller_bin.is_file(),
        "{} missing: cargo build --profile fat --workspace --bins (make bench does)",
        controller_bin.display()
    );
    let mut controller = Process::new(controller_bin);
    controller
        .arg("--config")
        .arg(&config)
        .args(["--run-id", &run_id, "--wake", wake]);
    if let Some((plant, cpu)) = *ECHO_CPU.lock().unwrap() {
        controller.args(["--cpu", &cpu.to_string(), "--plant-cpu", &plant.to_string()]);
    }
    let mut child = controller.spawn().unwrap();
    while samples.dynamic_config().number_of_subscribers() == 0
        || commands.dynamic_config().number_of_publishers() == 0
    {
        std::thread::sleep(Duration::from_millis(1));
    }
    std::thread::sleep(Duration::from_millis(50));
    let figures = time_trips(|seq| {
        publisher.send_copy(sample(seq)).unwrap();
        if let Some(n) = &notifier {
            n.notify().unwrap();
        }
        loop {
            if let Some(c) = sub.receive().unwrap() {
                if c.seq == seq {
                    return c.compute_ns;
                }
            }
        }
    });
    publisher
        .send_copy(PlantSample {
            flags: FLAG_END,
            ..sample(u64::MAX)
        })
        .unwrap();
    if let Some(n) = &notifier {
        n.notify().unwrap();
    }
    let _ = child.wait();
    let _ = std::fs::remove_dir_all(&dir);
    figures
}

fn as_bytes<T: Copy>(value: &T) -> &[u8] {
    // SAFETY: T is a #[repr(C)] plain-old-data payload; reading its bytes is sound.
    unsafe {
        std::slice::from_raw_parts((value as *const T).cast::<u8>(), std::mem::size_of::<T>())
    }
}

fn uds_echo(path: &str) {
    let socket = UnixDatagram::bind(format!("{path}.echo")).unwrap();
    socket.connect(path).unwrap();
    socket.set_nonblocking(true).unwrap();
    let mut buf = [0u8; 1024];
    let reply = Command::default();
    loop {
        if let Ok(n) = socket.recv(&mut buf) {
            socket.send(as_bytes(&reply)).unwrap();
            if n == 1 {
                return;
            }
        }
    }
}

fn uds() -> Figures {
    let path = std::env::temp_dir()
        .join(format!("hil-uds-bench-{}", link::new_run_id()))
        .display()
        .to_string();
    let socket = UnixDatagram::bind(&path).unwrap();
    let mut child = spawn_self("uds", &path);
    let echo = format!("{path}.echo");
    while std::fs::metadata(&echo).is_err() {
        std::thread::sleep(Duration::from_millis(1));
    }
    std::thread::sleep(Duration::from_millis(50));
    socket.connect(&echo).unwrap();
    socket.set_nonblocking(true).unwrap();
    let mut buf = [0u8; 1024];
    let figures = time_trips(|seq| {
        socket.send(as_bytes(&sample(seq))).unwrap();
        while socket.recv(&mut buf).is_err() {}
        0
    });
    socket.send(&[0u8]).unwrap();
    let _ = child.wait();
    let _ = std::fs::remove_file(&path);
    let _ = std::fs::remove_file(&echo);
    figures
}

/// The `controller` binary beside this benchmark's profile folder.
fn controller_bin() -> std::path::PathBuf {
    let exe = std::env::current_exe().unwrap();
    let bin = exe
        .parent()
        .and_then(|d| d.parent())
        .unwrap()
        .join("controller");
    assert!(
        bin.is_file(),
        "{} missing: cargo build --profile fat --workspace --bins (make bench does)",
        bin.display()
    );
    bin
}

/// The consumed share of the pendulum's budget over a 10 s real-time `hil run` on `transport`.
fn budget_share(transport: &str) -> Option<(f64, f64)> {
    let hil = controller_bin().with_file_name("hil");
    let out = std::env::temp_dir().join(format!("hil-zenoh-share-{}", link::new_run_id()));
    let output = Process::new(hil)
        .args([
            "run",
            "pendulum",
            "--duration",
            "10",
            "--transport",
            transport,
            "--json",
        ])
        .arg("--out")
        .arg(&out)
        .stderr(Stdio::null())
        .output()
        .ok()?;
    let _ = std::fs::remove_dir_all(&out);
    let r: serde_json::Value = serde_json::from_slice(&output.stdout).ok()?;
    Some((
        r["consumed_fraction"].as_f64()?,
        r["latency_ns"]["total"]["p999"].as_f64()? / 1e3,
    ))
}

#[allow(
    clippy::too_many_lines,
    reason = "the benchmark's table: every row measured and printed in the order it appears"
)]
fn main() {
    println!("machine: {}", hil_common::realtime::cpu_model());
    link::init_logging();
    if let Ok(role) = std::env::var("HIL_LINK_BENCH_ROLE") {
        let arg = std::env::var("HIL_LINK_BENCH_ARG").unwrap_or_default();
        if let Ok(cpu) = std::env::var("HIL_LINK_BENCH_CPU")
            .unwrap_or_default()
            .parse()
        {
            hil_common::realtime::pin_current_thread(cpu).unwrap();
        }
        match role.as_str() {
            "raw" => raw_echo(&arg),
            "uds" => uds_echo(&arg),
            "zenoh" => raw_zenoh_echo(&arg),
            _ => {}
        }
        return;
    }
    if std::env::args().any(|a| a == "--list") {
        return;
    }
    link::init_logging();
    println!(
        "transport round trip, {TRIPS} trips x {RUNS} runs, payload {} B out / {} B back (µs)",
        std::mem::size_of::<PlantSample>(),
        std::mem::size_of::<Command>()
    );
    let raw = raw_iceoryx2();
    let spin = bench_link("spin");
    let event = bench_link("event");
    let unix = uds();
    pin_rows(Some((0, 1)));
    let raw_pinned = raw_iceoryx2();
    let spin_pinned = bench_link("spin");
    pin_rows(None);
    let line = |name: &str, f: Figures| {
        println!(
            "  {name:<42} p50 {:>7.2}  p99 {:>7.2}  p99.9 {:>8.2}",
            f.p50, f.p99, f.p999
        )
    };
    line("baseline: raw iceoryx2 ping-pong (spin)", raw);
    line("bench link, spin (compute subtracted)", spin);
    line("bench link, event wake-up (compute subtracted)", event);
    line("baseline: Unix datagram socket (spin)", unix);
    line("baseline: raw iceoryx2, pinned 0 / 1", raw_pinned);
    line("bench link, spin, pinned 0 / 1 (no yield)", spin_pinned);
    // Issue 32's targets: unpinned p50 ≤ 1.2×, p99 ≤ 1.5×; pinned the same way, both ≤ 1.3×.
    let rows = [
        ("unpinned", spin, raw, (1.2, 1.5)),
        ("pinned", spin_pinned, raw_pinned, (1.3, 1.3)),
    ];
    for (name, link, raw, (p50_target, p99_target)) in rows {
        println!(
            "  ratio link(spin) / raw iceoryx2, {name}: p50 {:.2}x (target ≤ {p50_target}), p99 \
             {:.2}x (target ≤ {p99_target}), p99.9 {:.2}x",
            link.p50 / raw.p50,
            link.p99 / raw.p99,
            link.p999 / raw.p999
        );
    }
    println!(
        "  ratio link(spin) / raw iceoryx2 at p50: {:.2}x (target ≤ 1.2)",
        spin.p50 / raw.p50
    );
    println!(
        "  ratio UDS / link(spin) at p50: {:.2}x (target ≥ 2)",
        unix.p50 / spin.p50
    );
    println!(
        "  ratio link(event) / link(spin) at p50: {:.1}x",
        event.p50 / spin.p50
    );
    let raw_spin = raw_zenoh("spin");
    let raw_event = raw_zenoh("event");
    let raw_callback = raw_zenoh("callback");
    let zenoh = zenoh_link("spin", "127.0.0.1", None);
    let zenoh_event = zenoh_link("event", "127.0.0.1", None);
    line("baseline: raw zenoh, loopback TCP, spin", raw_spin);
    line("baseline: raw zenoh, loopback TCP, event", raw_event);
    line("baseline: raw zenoh, loopback, callback echo", raw_callback);
    line("zenoh link, loopback TCP, spin", zenoh);
    line("zenoh link, loopback TCP, event", zenoh_event);
    for (name, f, raw) in [("spin", zenoh, raw_spin), ("event", zenoh_event, raw_event)] {
        println!(
            "  ratio zenoh link({name}) / raw zenoh({name}): p50 {:.2}x (target ≤ 1.2), p99 {:.2}x \
             (target ≤ 1.5), p99.9 {:.2}x",
            f.p50 / raw.p50,
            f.p99 / raw.p99,
            f.p999 / raw.p999
        );
    }
    match Veth::new() {
        Ok(veth) => {
            let across = zenoh_link("spin", &veth.here.clone(), Some(&veth));
            line("zenoh link, across a veth pair, spin", across);
            println!(
                "  ratio zenoh(veth) / zenoh(loopback) at p50: {:.2}x",
                across.p50 / zenoh.p50
            );
        }
        Err(e) => println!("  zenoh link across a veth pair: not measured ({e}; needs root)"),
    }
    println!(
        "  ratio zenoh(loopback, spin) / raw iceoryx2 at p50: {:.0}x; / UDS: {:.1}x",
        zenoh.p50 / raw.p50,
        zenoh.p50 / unix.p50
    );
    for transport in ["iceoryx2", "zenoh"] {
        match budget_share(transport) {
            Some((share, p999)) => println!(
                "  pendulum at 1 kHz, 10 s real time over {transport}: {:.2}% of the budget \
                 (sample→command p99.9 {p999:.1} µs)",
                share * 100.0
            ),
            None => println!("  pendulum at 1 kHz over {transport}: the run gave no report"),
        }
    }
    println!(
        "  reference: zenoh publishes a round trip under 20 µs peer to peer (zenoh-pico, 2025, \
         Xeon E3-1275) and 35 µs in backlogged scenarios (zenoh blog, 2021); its Python binding \
         measured p50 225 µs loopback, 247 µs across a veth pair here (FACTS.md)"
    );
}
