//! `example-client`: a controller from outside the bench, written against wire ABI v1 alone
//! (docs/wire.md). Linear state feedback u = −K x for a two-state plant θ̈ = a θ + b u,
//! x = [θ̇, θ], with K placed for two real poles: s² + b k₁ s + (b k₂ − a) = (s − p₁)(s − p₂).
//!
//! `hil run pendulum --controller-cmd 'example-client --a 149.3003 --b 2214.3 --poles -10,-10'`
//! starts it with `HIL_RUN_ID` set; it waits for the plant's run information, answers every
//! sample with the same `seq`, times its own step into `compute_ns`, and exits after the sample
//! marked `FLAG_END`. With `--wake event` (the run information's `notify`) it sleeps on the
//! plant's wake event between samples. `--slow-us N` spins N µs per step (a controller that got
//! too slow).

use std::process::ExitCode;
use std::time::{Duration, Instant};

use hil_wire::link::{self, Command, PlantSample, Services, ABI_VERSION, STATUS_OK};

/// The command line: `--a A --b B --poles P1,P2 [--slow-us N]`.
struct Args {
    a: f64,
    b: f64,
    poles: [f64; 2],
    slow: Duration,
}

fn parse() -> Result<Args, String> {
    let mut args = std::env::args().skip(1);
    let (mut a, mut b, mut poles, mut slow) = (None, None, None, Duration::ZERO);
    while let Some(flag) = args.next() {
        let value = args.next().ok_or(format!("{flag} needs a value"))?;
        let number = |v: &str| v.parse::<f64>().ok().filter(|x| x.is_finite());
        match flag.as_str() {
            "--a" => a = number(&value),
            "--b" => b = number(&value).filter(|b| *b != 0.0),
            "--poles" => {
                let p: Vec<f64> = value.split(',').filter_map(number).collect();
                poles = (p.len() == 2 && p.iter().all(|p| *p < 0.0)).then(|| [p[0], p[1]]);
            }
            "--slow-us" => slow = Duration::from_micros(value.parse().map_err(|_| "--slow-us")?),
            other => return Err(format!("unknown flag {other}")),
        }
    }
    Ok(Args {
        a: a.ok_or("--a: a finite number")?,
        b: b.ok_or("--b: a finite, non-zero number")?,
        poles: poles.ok_or("--poles: two negative numbers, e.g. -10,-10")?,
        slow,
    })
}

/// K for the poles: b k₁ = −(p₁ + p₂), b k₂ = p₁ p₂ + a.
fn gain(args: &Args) -> [f64; 2] {
    let [p1, p2] = args.poles;
    [-(p1 + p2) / args.b, (p1 * p2 + args.a) / args.b]
}

fn main() -> ExitCode {
    link::init_logging();
    let args = match parse() {
        Ok(a) => a,
        Err(e) => {
            eprintln!("example-client: {e}");
            return ExitCode::from(2);
        }
    };
    let Ok(run_id) = std::env::var("HIL_RUN_ID") else {
        eprintln!("example-client: HIL_RUN_ID is not set (hil run --controller-cmd sets it)");
        return ExitCode::from(2);
    };
    let started = Instant::now();
    match serve(&run_id, &args) {
        Ok(samples) => {
            eprintln!(
                "example-client: answered {samples} samples with K = {:?}; CPU {:.3} s of {:.3} s",
                gain(&args),
                cpu_time_s().unwrap_or(f64::NAN),
                started.elapsed().as_secs_f64()
            );
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("example-client: {e}");
            ExitCode::from(3)
        }
    }
}

/// How long the client waits for iceoryx2 and then for the plant.
const STARTUP: Duration = Duration::from_secs(10);

/// Answers samples until the plant's last one; the number answered.
fn serve(run_id: &str, args: &Args) -> Result<u64, String> {
    let services = Services::new(run_id);
    let node = link::node(&services.controller_node(), STARTUP).map_err(|e| e.to_string())?;
    let _declared =
        link::declare_controller(&node, &services, ABI_VERSION).map_err(|e| e.to_string())?;
    let info = wait_for_plant(&node, &services)?;
    if info.abi_version != ABI_VERSION || info.states.len() != 2 {
        return Err(format!(
            "the plant speaks ABI v{} with {} states; this client knows v{ABI_VERSION} and 2",
            info.abi_version,
            info.states.len()
        ));
    }
    let samples = link::sample_service(&node, &services).map_err(|e| e.to_string())?;
    let commands = link::command_service(&node, &services).map_err(|e| e.to_string())?;
    let subscriber = samples
        .subscriber_builder()
        .create()
        .map_err(|e| format!("{e:?}"))?;
    let publisher = commands
        .publisher_builder()
        .create()
        .map_err(|e| format!("{e:?}"))?;
    // The plant takes commands from the announced publisher alone (docs/wire.md).
    let _announced = link::announce_publisher(&node, &services, publisher.id().value())
        .map_err(|e| e.to_string())?;
    // Event mode: sleep on the plant's wake event between samples instead of spinning.
    let listener = match info.notify {
        true => Some(
            link::wake_service(&node, &services)
                .map_err(|e| e.to_string())?
                .listener_builder()
                .create()
                .map_err(|e| format!("{e:?}"))?,
        ),
        false => None,
    };
    let k = gain(args);
    let mut answered = 0;
    let mut last_seen = Instant::now();
    loop {
        let Some(sample) = subscriber.receive().map_err(|e| format!("{e:?}"))? else {
            if last_seen.elapsed() > Duration::from_secs(5) {
                return Err("no sample for 5 s: the plant is gone".into());
            }
            match &listener {
                Some(l) => {
                    l.timed_wait(|_| {}, Duration::from_millis(10))
                        .map_err(|e| format!("{e:?}"))?;
                }
                None => std::hint::spin_loop(),
            }
            continue;
        };
        last_seen = Instant::now();
        let s: &PlantSample = &sample;
        let started = Instant::now();
        let u = -(k[0] * s.x[0] + k[1] * s.x[1]);
        while started.elapsed() < args.slow {
            std::hint::spin_loop();
        }
        let mut command = Command {
            seq: s.seq,
            compute_ns: started.elapsed().as_nanos() as u64,
            inputs: 1,
            status: STATUS_OK,
            ..Command::default()
        };
        command.u[0] = u;
        let end = s.is_end();
        drop(sample);
        publisher.send_copy(command).map_err(|e| format!("{e:?}"))?;
        answered += 1;
        if end {
            return Ok(answered);
        }
    }
}

/// CPU time of this process so far, s (Linux's /proc/self/schedstat, in ns).
fn cpu_time_s() -> Option<f64> {
    let text = std::fs::read_to_string("/proc/self/schedstat").ok()?;
    let ns: u64 = text.split_whitespace().next()?.parse().ok()?;
    Some(ns as f64 * 1e-9)
}

/// The plant's run information, once it has published it (10 s at most).
fn wait_for_plant(node: &link::IpcNode, services: &Services) -> Result<link::RunInfo, String> {
    let started = Instant::now();
    loop {
        if let Some(info) = link::read_run_info(node, services).map_err(|e| e.to_string())? {
            return Ok(info);
        }
        if started.elapsed() > STARTUP {
            return Err("no plant published its run information within 10 s".into());
        }
        std::thread::sleep(Duration::from_millis(1));
    }
}
