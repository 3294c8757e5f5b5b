//! Raw zenoh ping-pong on one host, plain and over zenoh's shared-memory transport, in one run:
//! the link benchmark's raw zenoh row (`bench/benches/link/zenoh.rs`) with the same payload
//! sizes (a `PlantSample`, 328 bytes, out; a `Command`, 56 bytes, back), the same session
//! configuration (a peer pair on loopback TCP, no scouting) and the same wake (both sides spin
//! on their subscriber's channel). The shared-memory rows put each payload in a buffer of a
//! POSIX shared-memory provider; the session announces shared memory in both rows, so only the
//! buffers differ.
//!
//! Method: 3 runs of 20,000 round trips after 2,000 warm-up trips each; the figures are the
//! median of the runs' p50 and p99. Prints the machine, both rows and their ratio, and how many
//! of the answers the receiving side saw in shared memory.

use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use zenoh::shm::{BlockOn, GarbageCollect, ShmProvider, ShmProviderBuilder, ZShm};
use zenoh::Wait;

const PING: usize = 328;
const PONG: usize = 56;
const TRIPS: usize = 20_000;
const WARMUP: usize = 2_000;
const RUNS: usize = 3;

type Provider = ShmProvider<zenoh::shm::PosixShmProviderBackend>;

fn session(listen: Option<&str>, connect: Option<&str>) -> zenoh::Session {
    let mut c = zenoh::Config::default();
    let list = |e: Option<&str>| match e {
        Some(e) => format!("[\"{e}\"]"),
        None => "[]".into(),
    };
    for (key, value) in [
        ("mode", "\"peer\"".to_owned()),
        ("listen/endpoints", list(listen)),
        ("connect/endpoints", list(connect)),
        ("scouting/multicast/enabled", "false".into()),
        ("scouting/gossip/enabled", "false".into()),
        ("transport/shared_memory/enabled", "true".into()),
        ("transport/shared_memory/mode", "\"init\"".into()),
    ] {
        c.insert_json5(key, &value).expect("zenoh config key");
    }
    zenoh::open(c).wait().expect("zenoh session")
}

fn provider() -> Provider {
    ShmProviderBuilder::default_backend(1 << 20)
        .wait()
        .expect("shared-memory provider")
}

/// `len` bytes starting with `seq`, plain or in a shared-memory buffer.
fn payload(provider: Option<&Provider>, len: usize, seq: u64) -> zenoh::bytes::ZBytes {
    match provider {
        Some(p) => {
            let mut buf = p
                .alloc(len)
                .with_policy::<BlockOn<GarbageCollect>>()
                .wait()
                .expect("shared-memory buffer");
            buf[..8].copy_from_slice(&seq.to_le_bytes());
            let shm: ZShm = buf.into();
            shm.into()
        }
        None => {
            let mut bytes = [0u8; PING];
            bytes[..8].copy_from_slice(&seq.to_le_bytes());
            bytes[..len].to_vec().into()
        }
    }
}

fn seq_of(sample: &zenoh::sample::Sample) -> u64 {
    let bytes = sample.payload().to_bytes();
    u64::from_le_bytes(bytes[..8].try_into().unwrap_or_default())
}

/// Child: answers each ping with a pong of the same kind until seq u64::MAX.
fn echo(endpoint: &str, key: &str, shm: bool) {
    let session = session(None, Some(endpoint));
    let provider = shm.then(provider);
    let publisher = session
        .declare_publisher(format!("{key}/pong"))
        .wait()
        .unwrap();
    let sub = session
        .declare_subscriber(format!("{key}/ping"))
        .with(zenoh::handlers::FifoChannel::new(1024))
        .wait()
        .unwrap();
    loop {
        let Ok(Some(ping)) = sub.try_recv() else {
            std::hint::spin_loop();
            continue;
        };
        let seq = seq_of(&ping);
        if seq == u64::MAX {
            return;
        }
        publisher
            .put(payload(provider.as_ref(), PONG, seq))
            .wait()
            .unwrap();
    }
}

/// p50 and p99 of one run's round trips, ns, and the answers that came in shared memory.
fn run(
    publisher: &zenoh::pubsub::Publisher,
    sub: &Subscriber,
    p: Option<&Provider>,
) -> (u64, u64, usize) {
    let mut ns = Vec::with_capacity(TRIPS);
    let mut in_shm = 0;
    for i in 0..WARMUP + TRIPS {
        let seq = i as u64 + 1;
        let start = Instant::now();
        publisher.put(payload(p, PING, seq)).wait().unwrap();
        loop {
            match sub.try_recv() {
                Ok(Some(pong)) if seq_of(&pong) == seq => {
                    if i >= WARMUP {
                        ns.push(start.elapsed().as_nanos() as u64);
                        in_shm += usize::from(pong.payload().as_shm().is_some());
                    }
                    break;
                }
                _ => std::hint::spin_loop(),
            }
        }
    }
    ns.sort_unstable();
    (ns[ns.len() / 2], ns[ns.len() * 99 / 100], in_shm)
}

type Subscriber =
    zenoh::pubsub::Subscriber<zenoh::handlers::FifoChannelHandler<zenoh::sample::Sample>>;

/// The row for plain or shared-memory payloads: median p50, median p99 (µs), answers in shm.
fn row(shm: bool) -> (f64, f64, usize) {
    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let endpoint = format!("tcp/127.0.0.1:{port}");
    let key = format!("shm-bench/{}/{shm}", std::process::id());
    let session = session(Some(&endpoint), None);
    let provider = shm.then(provider);
    let publisher = session
        .declare_publisher(format!("{key}/ping"))
        .wait()
        .unwrap();
    let sub: Subscriber = session
        .declare_subscriber(format!("{key}/pong"))
        .with(zenoh::handlers::FifoChannel::new(1024))
        .wait()
        .unwrap();
    let mut child = spawn_echo(&endpoint, &key, shm);
    let started = Instant::now();
    while !matches!(sub.recv_timeout(Duration::from_millis(10)), Ok(Some(_))) {
        assert!(
            started.elapsed() < Duration::from_secs(20),
            "the echo never answered"
        );
        publisher
            .put(payload(provider.as_ref(), PING, 0))
            .wait()
            .unwrap();
    }
    std::thread::sleep(Duration::from_millis(100));
    while let Ok(Some(_)) = sub.try_recv() {}
    let runs: Vec<_> = (0..RUNS)
        .map(|_| run(&publisher, &sub, provider.as_ref()))
        .collect();
    publisher
        .put(payload(provider.as_ref(), PING, u64::MAX))
        .wait()
        .unwrap();
    let _ = child.wait();
    let median = |pick: fn(&(u64, u64, usize)) -> u64| {
        let mut v: Vec<u64> = runs.iter().map(pick).collect();
        v.sort_unstable();
        v[v.len() / 2] as f64 / 1e3
    };
    (
        median(|r| r.0),
        median(|r| r.1),
        runs.iter().map(|r| r.2).sum(),
    )
}

fn spawn_echo(endpoint: &str, key: &str, shm: bool) -> Child {
    Command::new(std::env::current_exe().unwrap())
        .args(["echo", endpoint, key, if shm { "shm" } else { "plain" }])
        .stdout(Stdio::null())
        .spawn()
        .expect("spawn the echo")
}

fn machine() -> String {
    let cpuinfo = std::fs::read_to_string("/proc/cpuinfo").unwrap_or_default();
    let model = cpuinfo
        .lines()
        .find_map(|l| {
            l.strip_prefix("model name")
                .map(|m| m.trim_start_matches([' ', '\t', ':']))
        })
        .unwrap_or("unknown CPU");
    let cpus = std::thread::available_parallelism().map_or(0, |n| n.get());
    let kernel = std::fs::read_to_string("/proc/sys/kernel/osrelease").unwrap_or_default();
    format!("{model}, {cpus} CPU(s) online, Linux {}", kernel.trim())
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    if args.get(1).map(String::as_str) == Some("echo") {
        return echo(&args[2], &args[3], args[4] == "shm");
    }
    println!("machine: {}", machine());
    println!("raw zenoh ping-pong, {PING} B out, {PONG} B back, loopback TCP peer pair, spin on both sides");
    println!("{RUNS} runs x {TRIPS} trips after {WARMUP} warm-up; median of the runs' p50 / p99");
    let plain = row(false);
    let shm = row(true);
    let all = RUNS * TRIPS;
    println!(
        "plain payloads          p50 {:8.2} us  p99 {:8.2} us  ({} of {all} answers in shm)",
        plain.0, plain.1, plain.2
    );
    println!(
        "shared-memory payloads  p50 {:8.2} us  p99 {:8.2} us  ({} of {all} answers in shm)",
        shm.0, shm.1, shm.2
    );
    println!(
        "shm / plain             p50 {:8.2}x    p99 {:8.2}x",
        shm.0 / plain.0,
        shm.1 / plain.1
    );
}
