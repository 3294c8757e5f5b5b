//! The zenoh rows of the link benchmark: the bench's zenoh link, across a veth pair too, and a
//! raw Rust zenoh ping-pong of the same payload and session configuration.

use super::*;

/// A network namespace joined to this one by a veth pair (10.79.X.1 here, .2 there).
pub(crate) struct Veth {
    ns: String,
    pub(crate) here: String,
}

impl Veth {
    pub(crate) fn new() -> Result<Self, String> {
        let x = std::process::id() % 200 + 20;
        let ns = format!("hil-bench-{}", std::process::id());
        let (a, b) = (format!("hbr{x}"), format!("hbn{x}"));
        let here = format!("10.79.{x}.1");
        let ip = |args: &[&str]| -> Result<(), String> {
            let out = Process::new("ip")
                .args(args)
                .output()
                .map_err(|e| e.to_string())?;
            match out.status.success() {
                true => Ok(()),
                false => Err(String::from_utf8_lossy(&out.stderr).trim().to_owned()),
            }
        };
        ip(&["netns", "add", &ns])?;
        let veth = Self {
            ns: ns.clone(),
            here: here.clone(),
        };
        ip(&["link", "add", &a, "type", "veth", "peer", "name", &b])?;
        ip(&["link", "set", &b, "netns", &ns])?;
        ip(&["addr", "add", &format!("{here}/24"), "dev", &a])?;
        ip(&["link", "set", &a, "up"])?;
        ip(&[
            "-n",
            &ns,
            "addr",
            "add",
            &format!("10.79.{x}.2/24"),
            "dev",
            &b,
        ])?;
        ip(&["-n", &ns, "link", "set", &b, "up"])?;
        ip(&["-n", &ns, "link", "set", "lo", "up"])?;
        Ok(veth)
    }
}

impl Drop for Veth {
    fn drop(&mut self) {
        let _ = Process::new("ip").args(["netns", "del", &self.ns]).output();
    }
}

/// The bench's link over zenoh: this process the plant (listening on `host`), the real
/// controller the other end (in `veth`'s namespace when given); compute subtracted.
pub(crate) fn zenoh_link(wake: &str, host: &str, veth: Option<&Veth>) -> Figures {
    let run_id = link::new_run_id();
    let port = std::net::TcpListener::bind(format!("{host}:0"))
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let endpoint = format!("tcp/{host}:{port}");
    // The veth pair is this host's own namespace, reached by nobody else.
    let plant_side = hil_net::NetOptions {
        listen: vec![endpoint.clone()],
        insecure: veth.is_some(),
        ..hil_net::NetOptions::default()
    };
    let info = pendulum_info(wake);
    let mut plant = hil_net::PlantNet::open(&plant_side, &run_id, &info).unwrap();
    let dir = std::env::temp_dir().join(format!("hil-zenoh-bench-{run_id}"));
    std::fs::create_dir_all(&dir).unwrap();
    let config = dir.join("controller-config.json");
    let controller = hil::ResolvedScenario::load("pendulum").unwrap().config;
    std::fs::write(&config, serde_json::to_string(&controller).unwrap()).unwrap();
    let mut command = match veth {
        Some(v) => {
            let mut c = Process::new("ip");
            c.args(["netns", "exec", &v.ns]).arg(controller_bin());
            c
        }
        None => Process::new(controller_bin()),
    };
    let mut child = command
        .arg("--config")
        .arg(&config)
        .args(["--run-id", &run_id, "--wake", wake, "--transport", "zenoh"])
        .args(["--connect", &endpoint])
        .args(veth.map(|_| "--insecure"))
        .spawn()
        .unwrap();
    while !(matches!(plant.controller(), hil_net::Presence::Alive(_)) && plant.subscribed()) {
        std::thread::sleep(Duration::from_millis(1));
    }
    std::thread::sleep(Duration::from_millis(100));
    let figures = time_n_trips(20_000, 2_000, |seq| {
        plant.send(&sample(seq)).unwrap();
        loop {
            if let Some(c) = plant.receive().unwrap() {
                if c.seq == seq {
                    return c.compute_ns;
                }
            }
        }
    });
    plant
        .send(&PlantSample {
            flags: FLAG_END,
            ..sample(u64::MAX)
        })
        .unwrap();
    let _ = child.wait();
    let _ = std::fs::remove_dir_all(&dir);
    figures
}

/// A bare zenoh peer session (scouting off, as the link's): listening on `listen` or
/// connecting to `connect`.
fn raw_zenoh_session(listen: Option<&str>, connect: Option<&str>) -> zenoh::Session {
    use zenoh::Wait;
    let mut c = zenoh::Config::default();
    let list = |e: Option<&str>| serde_json::to_string(&e.into_iter().collect::<Vec<_>>()).unwrap();
    for (key, value) in [
        ("mode", "\"peer\"".to_owned()),
        ("listen/endpoints", list(listen)),
        ("connect/endpoints", list(connect)),
        ("scouting/multicast/enabled", "false".into()),
        ("scouting/gossip/enabled", "false".into()),
    ] {
        c.insert_json5(key, &value).unwrap();
    }
    zenoh::open(c).wait().unwrap()
}

/// The command answering a raw zenoh ping, None for a ping that ends the run.
fn raw_answer(ping: &zenoh::sample::Sample) -> Option<Command> {
    use hil_common::link::WireBytes;
    let s = PlantSample::from_wire(&ping.payload().to_bytes())?;
    (s.flags & FLAG_END == 0).then_some(Command {
        seq: s.seq,
        inputs: 1,
        ..Command::default()
    })
}

/// Child: answers each raw zenoh ping (a `PlantSample`'s bytes) with a `Command`'s until the END
/// flag. `arg`: "ENDPOINT KEY WAKE", WAKE `spin` (spinning on `try_recv`, as the spinning
/// controller), `event` (blocking in `recv`, as the event controller) or `callback` (answering
/// from the subscriber's callback, as zenoh's own `z_pong`).
pub(crate) fn raw_zenoh_echo(arg: &str) {
    use hil_common::link::WireBytes;
    use zenoh::Wait;
    let parts: Vec<&str> = arg.split(' ').collect();
    let (endpoint, key, wake) = (parts[0], parts[1], parts[2]);
    let session = raw_zenoh_session(None, Some(endpoint));
    let publisher = session
        .declare_publisher(format!("{key}/pong"))
        .wait()
        .unwrap();
    let subscriber = session.declare_subscriber(format!("{key}/ping"));
    if wake == "callback" {
        let (end_tx, end_rx) = std::sync::mpsc::channel();
        let _sub = subscriber
            .callback(move |ping| match raw_answer(&ping) {
                Some(c) => publisher.put(c.as_wire()).wait().unwrap(),
                None => drop(end_tx.send(())),
            })
            .wait()
            .unwrap();
        let _ = end_rx.recv();
        return;
    }
    let sub = subscriber
        .with(zenoh::handlers::FifoChannel::new(1024))
        .wait()
        .unwrap();
    loop {
        let ping = match wake {
            "spin" => match sub.try_recv() {
                Ok(Some(ping)) => ping,
                _ => {
                    std::hint::spin_loop();
                    continue;
                }
            },
            _ => sub.recv().unwrap(),
        };
        match raw_answer(&ping) {
            Some(c) => publisher.put(c.as_wire()).wait().unwrap(),
            None => return,
        }
    }
}

/// Raw zenoh ping-pong on loopback TCP: the link's payloads over a bare peer pair, this process
/// listening and spinning on its subscriber's channel as the plant does, a child copy of this
/// benchmark answering the `wake` way ([`raw_zenoh_echo`]); as many trips as the zenoh link rows.
pub(crate) fn raw_zenoh(wake: &str) -> Figures {
    use hil_common::link::WireBytes;
    use zenoh::Wait;
    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let endpoint = format!("tcp/127.0.0.1:{port}");
    let key = format!("raw-bench/{}", link::new_run_id());
    let session = raw_zenoh_session(Some(&endpoint), None);
    let publisher = session
        .declare_publisher(format!("{key}/ping"))
        .wait()
        .unwrap();
    let sub = session
        .declare_subscriber(format!("{key}/pong"))
        .with(zenoh::handlers::FifoChannel::new(1024))
        .wait()
        .unwrap();
    let mut child = spawn_self("zenoh", &format!("{endpoint} {key} {wake}"));
    // Until the echo's subscriber is routed: a ping it answers.
    let started = Instant::now();
    loop {
        assert!(
            started.elapsed() < Duration::from_secs(20),
            "the raw zenoh echo never answered"
        );
        publisher.put(sample(0).as_wire()).wait().unwrap();
        if let Ok(Some(_)) = sub.recv_timeout(Duration::from_millis(10)) {
            break;
        }
    }
    std::thread::sleep(Duration::from_millis(100));
    while let Ok(Some(_)) = sub.try_recv() {}
    let figures = time_n_trips(20_000, 2_000, |seq| {
        publisher.put(sample(seq).as_wire()).wait().unwrap();
        loop {
            match sub.try_recv() {
                Ok(Some(pong)) => {
                    let answer = Command::from_wire(&pong.payload().to_bytes());
                    if answer.is_some_and(|c| c.seq == seq) {
                        return 0;
                    }
                }
                _ => std::hint::spin_loop(),
            }
        }
    });
    let end = PlantSample {
        flags: FLAG_END,
        ..sample(u64::MAX)
    };
    publisher.put(end.as_wire()).wait().unwrap();
    let _ = child.wait();
    figures
}
