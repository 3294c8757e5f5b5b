//! The per-sample path allocates nothing: a counting global allocator watches it.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::atomic::{AtomicUsize, Ordering};

use fnn::Observation;
use hil::simulate::{run_loop, LoopOptions};
use hil::ResolvedScenario;

struct Counting;
static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);

/// Allocations made inside the per-sample path (`plant_sim::sampling::run`), and of those the ones
/// in iceoryx2's `Publisher::loan_uninit`, while [`ATTRIBUTING`] is set.
static IN_PATH: AtomicUsize = AtomicUsize::new(0);
static IN_LOAN: AtomicUsize = AtomicUsize::new(0);

thread_local! {
    /// Only the measuring thread counts (the test harness allocates on its own threads).
    static WATCHED: Cell<bool> = const { Cell::new(false) };
    /// Attribute each allocation by its backtrace (slow: for the live loop's test only).
    static ATTRIBUTING: Cell<bool> = const { Cell::new(false) };
    /// Inside the attribution itself (whose backtrace allocates).
    static TRACING: Cell<bool> = const { Cell::new(false) };
}

fn note() {
    if WATCHED.with(Cell::get) && !TRACING.with(Cell::get) {
        ALLOCATIONS.fetch_add(1, Ordering::SeqCst);
        if ATTRIBUTING.with(Cell::get) {
            TRACING.with(|t| t.set(true));
            let trace = std::backtrace::Backtrace::force_capture().to_string();
            let in_path = ["plant_sim::sampling::run", "plant_sim::sampling::period"];
            if in_path.iter().any(|f| trace.contains(f)) {
                IN_PATH.fetch_add(1, Ordering::SeqCst);
                if trace.contains("loan_uninit") {
                    IN_LOAN.fetch_add(1, Ordering::SeqCst);
                }
            }
            TRACING.with(|t| t.set(false));
        }
    }
}

// SAFETY: every call forwards to the system allocator with the caller's arguments unchanged;
// `note` only bumps thread-local counters and never allocates.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        note();
        // SAFETY: the caller upholds GlobalAlloc::alloc's contract, passed on as is.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: `ptr` came from System.alloc with this layout (every allocation goes there).
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        note();
        // SAFETY: as for dealloc; the caller upholds realloc's size contract.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

fn count(f: impl FnOnce()) -> usize {
    let before = ALLOCATIONS.load(Ordering::SeqCst);
    WATCHED.with(|w| w.set(true));
    f();
    WATCHED.with(|w| w.set(false));
    ALLOCATIONS.load(Ordering::SeqCst) - before
}

#[test]
fn controller_step_allocates_nothing() {
    for scenario in ["pendulum", "msd"] {
        let resolved = ResolvedScenario::load(scenario).unwrap();
        let mut controller = resolved.controller().expect("the built-in controller");
        let zeros = [0.0; 2];
        let mut x = [0.3, 0.1];
        let allocations = count(|| {
            for k in 0..20_000 {
                let xdot = [-x[1], x[0]];
                let obs = Observation {
                    t: k as f64 * 1e-3,
                    x: &x,
                    xdot: &xdot,
                    u_applied: 0.01 * k as f64,
                    x_ref: &zeros,
                    xdot_ref: &zeros,
                };
                let u = controller.step(&obs).unwrap();
                x = [x[0] * 0.999 + 1e-4 * u, x[1] * 0.999];
            }
        });
        assert_eq!(allocations, 0, "{scenario}: controller step allocated");
        assert!(controller.stats().trainings > 0 && controller.stats().placements > 0);
    }
}

#[test]
fn closed_loop_allocates_only_its_delay_line_once() {
    let resolved = ResolvedScenario::load("pendulum").unwrap();
    let mut totals = Vec::new();
    for duration in [1.0, 10.0] {
        let options = LoopOptions {
            duration_s: duration,
            ..LoopOptions::from_bench(&resolved, 0.0123)
        };
        let mut controller = resolved.controller().expect("the built-in controller");
        totals.push(count(|| {
            run_loop(
                resolved.plant.as_ref(),
                controller.as_mut(),
                &options,
                |_| true,
            );
        }));
    }
    assert_eq!(
        totals[0], totals[1],
        "allocations grow with the number of samples: {totals:?}"
    );
    assert!(totals[0] <= 1, "{totals:?}");
}

#[test]
fn rig_loop_with_sensor_estimator_and_swing_up_allocates_nothing_per_sample() {
    // Encoder noise, the estimator, stage 1 and the hand-over to stage 2 all run per sample.
    let resolved = ResolvedScenario::load("rig").unwrap();
    let mut totals = Vec::new();
    for duration in [4.0, 12.0] {
        let options = LoopOptions {
            duration_s: duration,
            ..LoopOptions::from_bench(&resolved, 0.0)
        };
        let mut controller = resolved.controller().expect("the built-in controller");
        totals.push(count(|| {
            run_loop(
                resolved.plant.as_ref(),
                controller.as_mut(),
                &options,
                |_| true,
            );
        }));
        assert!(
            controller.stages().unwrap().handover_s.is_some(),
            "the run reached stage 2"
        );
    }
    assert_eq!(
        totals[0], totals[1],
        "allocations grow with the number of samples: {totals:?}"
    );
    assert!(totals[0] <= 1, "{totals:?}");
}

/// The HIL run's plant loop (the link seam of the same per-sample path) in lock-step against
/// a controller thread. Each allocation on the plant's thread is attributed by its backtrace:
/// those under `plant_sim::sampling::run` are the per-sample path's, whatever set-up and
/// tear-down do around it. The bench's code makes none there; iceoryx2 0.10's `Publisher::loan_uninit`
/// makes one per published sample (its `ChunkMutSharedState` behind an `Rc`). The test pins
/// that: any allocation the bench adds fails it, and so does an iceoryx2 that stops allocating
/// (then expect none), or an inlining that hid the path from the backtraces (then none is seen).
#[test]
fn lockstep_plant_loop_allocates_only_iceoryx2s_loan_per_sample() {
    use std::time::Duration;
    let scenario = hil_common::Scenario::load("pendulum").unwrap();
    let resolved = ResolvedScenario::load("pendulum").unwrap();
    let dir = hil_tests::scratch_dir("alloc-lockstep");
    let run_id = hil_common::link::new_run_id();
    let config = resolved.config.clone();
    let node = controller::node::NodeOptions {
        net: None,
        run_id: run_id.clone(),
        wake: controller::node::Wake::Spin,
        idle_check: Duration::from_millis(100),
        startup_timeout: Duration::from_secs(20),
        yield_when_spinning: true,
    };
    let controller =
        std::thread::spawn(move || controller::node::run(fnn::build(&config).unwrap(), &node));
    let options = plant_sim::node::PlantOptions {
        net: None,
        faults: Default::default(),
        run_id,
        scenario: "pendulum".into(),
        lockstep: true,
        period_s: 1e-3,
        duration_s: 1.0,
        inject_delay_s: 0.0,
        notify: false,
        reference: None,
        startup_timeout: Duration::from_secs(20),
        loss_check_after: Duration::from_millis(20),
        unresponsive_after: Duration::from_secs(5),
        deadline_guard: Duration::from_micros(50),
        sensor: None,
        out: dir.to_path_buf(),
        loop_cpus: Vec::new(),
        warmup_periods: 0,
        watchdog: None,
        replay: None,
    };
    let mut plant = plant_sim::spec::stepper(&scenario, &scenario.run.initial_state).unwrap();
    let mut report = None;
    ATTRIBUTING.with(|a| a.set(true));
    count(|| report = Some(plant_sim::node::run(plant.as_mut(), None, &options).unwrap()));
    ATTRIBUTING.with(|a| a.set(false));
    let (report, _) = report.unwrap();
    controller.join().unwrap().unwrap();
    assert_eq!(report.exit, plant_sim::node::PlantExit::Completed);
    assert_eq!(
        report.counts.answered, report.counts.samples,
        "every sample answered"
    );
    let (in_path, in_loan) = (
        IN_PATH.load(Ordering::SeqCst),
        IN_LOAN.load(Ordering::SeqCst),
    );
    assert_eq!(
        (in_path, in_loan),
        (
            report.counts.samples as usize,
            report.counts.samples as usize
        ),
        "allocations in the per-sample path, and of them in iceoryx2's loan, over {} samples",
        report.counts.samples
    );
}

/// The zenoh link's per-sample calls, each on its caller's thread: `PlantNet::send` and
/// `ControllerNet::receive`, over TCP loopback. zenoh 1.10 wraps every payload in a `ZSlice`
/// (an `Arc<dyn ZSliceBuffer>`: `From<&[u8]>`, `From<[u8; N]>` and `From<Bytes>` all make one),
/// so no put through its public API is allocation-free. The bench adds none of its own: a
/// `&[u8]` payload cost a second (its copy into a `Vec`), the fixed-size array it sends now
/// does not. The count is held from one batch to the next.
#[test]
fn zenoh_link_allocates_only_zenohs_payload_arc_per_sample() {
    use hil_common::link::{PlantSample, RunInfo};
    use hil_net::{ControllerNet, NetOptions, PlantNet, Presence};
    let endpoint = hil_net::loopback_endpoint().unwrap();
    let listen = NetOptions {
        listen: vec![endpoint.clone()],
        ..NetOptions::default()
    };
    let connect = NetOptions {
        connect: vec![endpoint],
        ..NetOptions::default()
    };
    let info = RunInfo {
        abi_version: 1,
        scenario: "alloc".into(),
        states: vec!["x".into()],
        inputs: vec!["u".into()],
        period_s: 1e-3,
        lockstep: true,
        notify: true,
        measured_state: None,
    };
    let mut plant = PlantNet::open(&listen, "alloc", &info).unwrap();
    let mut controller = ControllerNet::open(&connect, "alloc", 1).unwrap();
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(10);
    while plant.controller() != Presence::Alive(Some(1)) || !plant.subscribed() {
        assert!(
            std::time::Instant::now() < deadline,
            "the session never opened"
        );
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
    // Each sample is sent, then taken at the controller's end, one at a time: (send, receive)
    // allocations per sample over two batches after a warm-up.
    let mut trip = |k: u64| {
        let sent = count(|| {
            plant
                .send(&PlantSample {
                    seq: k,
                    ..PlantSample::default()
                })
                .unwrap();
        });
        let wait = std::time::Instant::now() + std::time::Duration::from_secs(5);
        let received = count(|| {
            while controller.receive().unwrap().is_none() {
                assert!(std::time::Instant::now() < wait, "sample {k} never arrived");
            }
        });
        (sent, received)
    };
    for k in 0..200 {
        trip(k);
    }
    let batches: Vec<(f64, f64)> = (0..2u64)
        .map(|batch| {
            let (sent, received) = (0..2_000)
                .map(|k| trip(200 + 2_000 * batch + k))
                .fold((0, 0), |(a, b), (s, r)| (a + s, b + r));
            (sent as f64 / 2_000.0, received as f64 / 2_000.0)
        })
        .collect();
    eprintln!("allocations per sample (send, receive), two batches: {batches:?}");
    let [(send, receive), (send_again, receive_again)] = batches[..] else {
        unreachable!()
    };
    assert!(
        (send - send_again).abs() < 0.5 && (receive - receive_again).abs() < 0.5,
        "grows with the samples sent: {batches:?}"
    );
    assert!(
        send >= 1.0,
        "zenoh's put stopped allocating: {batches:?} (then hold it at 0)"
    );
    assert!(send <= 16.0 && receive <= 4.0, "{batches:?}");
}
