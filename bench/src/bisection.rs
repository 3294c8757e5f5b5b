//! The search for the simulated maximum delay: its rounds as a state machine ([`Search`]), and a
//! pool of probe workers ([`bisect`]) that judges ahead of the rounds.
//!
//! The pool knows a probe only as a function of its delay whose verdict is [`Judged`], and needs
//! that function to be pure: then when and where a probe ran changes nothing, and the
//! evaluations, the bracket and the errors are those of running the rounds one after the other.
//! What the pool changes is only idle time:
//! - a round moves on as soon as its verdicts so far decide the next bracket (a probe that
//!   cannot change it is still judged, for the report, beside the next round);
//! - a worker with nothing certain to do judges the next round on the guess that the probes
//!   still running hold; a guess proved wrong cancels its probes.

use std::collections::HashMap;
use std::panic::AssertUnwindSafe;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Condvar, Mutex, MutexGuard};
use std::time::Duration;

/// Probes per bisection round, each on its own worker: the bracket shrinks threefold a round.
/// Fixed, not the machine's core count, so that every machine reports the same figures (one
/// core runs the two workers in turn).
pub const PROBES_PER_ROUND: usize = 2;

/// The delays the search has reached, and what the next verdicts are for.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Search {
    /// Zero delay (must hold) and the search's upper end.
    Start {
        /// margin.search_max_s.
        max: f64,
        /// margin.tolerance_s.
        tolerance: f64,
    },
    /// Doubling the upper end while it holds: `hi` is to be judged, `lo` held.
    Doubling {
        /// The last delay that held, s.
        lo: f64,
        /// The delay to judge, s.
        hi: f64,
        /// margin.search_max_s.
        max: f64,
        /// margin.tolerance_s.
        tolerance: f64,
    },
    /// A bracket wider than the tolerance: [`PROBES_PER_ROUND`] probes split it evenly.
    Bisecting {
        /// Largest delay judged stable, s.
        lo: f64,
        /// Smallest delay judged unstable, s.
        hi: f64,
        /// margin.tolerance_s.
        tolerance: f64,
    },
    /// The bracket is within the tolerance.
    Done {
        /// Largest delay judged stable, s.
        lo: f64,
        /// Smallest delay judged unstable, s.
        hi: f64,
    },
}

/// Why the search stops without a bracket (the payloads come from the verdicts).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Stop {
    /// Zero delay was judged unstable.
    UnstableWithoutDelay,
    /// The upper end doubled past 64 × search_max_s and still held.
    NoInstability {
        /// The largest delay that held, s.
        lo: f64,
    },
}

impl Search {
    /// The bisection of [lo, hi], or done once it is within `tolerance`.
    pub fn bracket(lo: f64, hi: f64, tolerance: f64) -> Self {
        match hi - lo > tolerance {
            true => Self::Bisecting { lo, hi, tolerance },
            false => Self::Done { lo, hi },
        }
    }

    /// The delays this step judges, in the order the report lists them.
    pub fn probes(&self) -> Vec<f64> {
        match *self {
            Self::Start { max, .. } => vec![0.0, max],
            Self::Doubling { hi, .. } => vec![hi],
            Self::Bisecting { lo, hi, .. } => (1..=PROBES_PER_ROUND)
                .map(|i| lo + (hi - lo) * i as f64 / (PROBES_PER_ROUND + 1) as f64)
                .collect(),
            Self::Done { .. } => Vec::new(),
        }
    }

    /// The step after this one's probes were judged stable or not (`stable[i]` for probe i).
    pub fn next(&self, stable: &[bool]) -> Result<Self, Stop> {
        match *self {
            Self::Start { .. } if !stable[0] => Err(Stop::UnstableWithoutDelay),
            Self::Start { max, tolerance } => match stable[1] {
                true => Self::doubled(max, max, tolerance),
                false => Ok(Self::bracket(0.0, max, tolerance)),
            },
            Self::Doubling {
                lo,
                hi,
                max,
                tolerance,
            } => match stable[0] {
                true => Self::doubled(hi, max, tolerance),
                false => Ok(Self::bracket(lo, hi, tolerance)),
            },
            Self::Bisecting { lo, hi, tolerance } => {
                let probes = self.probes();
                let (new_lo, new_hi) = rebracket(lo, hi, &probes, stable);
                Ok(Self::bracket(new_lo, new_hi, tolerance))
            }
            done @ Self::Done { .. } => Ok(done),
        }
    }

    /// Doubling from `lo`, which held: judge 2·lo unless that passes 64 × `max`.
    fn doubled(lo: f64, max: f64, tolerance: f64) -> Result<Self, Stop> {
        let hi = 2.0 * lo;
        match hi > 64.0 * max {
            true => Err(Stop::NoInstability { lo }),
            false => Ok(Self::Doubling {
                lo,
                hi,
                max,
                tolerance,
            }),
        }
    }

    /// The next step if the verdicts known so far decide it whatever the others turn out to be.
    pub fn decided(&self, known: &[Option<bool>]) -> Option<Result<Self, Stop>> {
        let unknown: Vec<usize> = (0..known.len()).filter(|&i| known[i].is_none()).collect();
        let mut outcome = None;
        for guess in 0..1u32 << unknown.len() {
            let mut stable: Vec<bool> = known.iter().map(|k| k.unwrap_or(false)).collect();
            for (bit, &i) in unknown.iter().enumerate() {
                stable[i] = guess >> bit & 1 == 1;
            }
            let next = self.next(&stable);
            match outcome {
                None => outcome = Some(next),
                Some(seen) if seen != next => return None,
                Some(_) => {}
            }
        }
        outcome
    }
}

/// The bracket after one round: the largest stable probe and the smallest unstable one; when
/// the verdicts are not monotone, the lowest unstable probe stays the edge.
fn rebracket(lo: f64, hi: f64, probes: &[f64], stable: &[bool]) -> (f64, f64) {
    let judged = || probes.iter().copied().zip(stable.iter().copied());
    let (mut new_lo, mut new_hi) = (lo, hi);
    for (d, s) in judged() {
        match s {
            true => new_lo = new_lo.max(d),
            false => new_hi = new_hi.min(d),
        }
    }
    if new_lo >= new_hi {
        new_lo = judged()
            .filter(|&(d, s)| s && d < new_hi)
            .map(|(d, _)| d)
            .fold(lo, f64::max);
    }
    (new_lo, new_hi)
}

/// Rounds the pool looks ahead of the search on guesses.
const LOOKAHEAD: usize = 3;

/// How often the waiting search checks for SIGINT and SIGTERM.
const SIGNAL_POLL: Duration = Duration::from_millis(20);

/// What the search needs of a probe's verdict.
pub trait Judged: Copy + Send {
    /// The loop held at this delay.
    fn stable(&self) -> bool;
}

/// Why the search ended without a bracket.
#[derive(Debug)]
pub enum SearchError<V, E> {
    /// The first listed probe that failed, in report order.
    Probe(E),
    /// The verdicts stopped the search; the verdicts listed up to there.
    Stopped(Stop, Vec<V>),
    /// SIGINT or SIGTERM arrived.
    Interrupted,
}

/// A probe's result, by its delay's bits.
type Results<V, E> = HashMap<u64, Result<V, E>>;

/// What the search and the workers share.
struct Board<V, E> {
    /// Delays to judge, most wanted first.
    wanted: Vec<f64>,
    /// Probes being judged, each with its cancel flag.
    running: HashMap<u64, Arc<AtomicBool>>,
    /// Probes judged (cancelled ones are dropped).
    results: Results<V, E>,
    /// `wanted` was planned from the results as they are (a new result makes it stale: a worker
    /// waits for the plan it brings rather than take a probe the result refuted).
    fresh: bool,
    /// A probe panicked: the search re-raises it.
    panic: Option<Box<dyn std::any::Any + Send>>,
    /// The search is over: workers leave.
    closed: bool,
}

impl<V, E> Board<V, E> {
    /// The most wanted delay that is neither judged nor being judged.
    fn next_job(&self) -> Option<f64> {
        if !self.fresh {
            return None;
        }
        self.wanted.iter().copied().find(|d| {
            !self.running.contains_key(&d.to_bits()) && !self.results.contains_key(&d.to_bits())
        })
    }

    /// Cancels the probes no longer wanted.
    fn cancel_unwanted(&self) {
        for (bits, cancel) in &self.running {
            if !self.wanted.iter().any(|d| d.to_bits() == *bits) {
                cancel.store(true, Ordering::Relaxed);
            }
        }
    }
}

struct Pool<V, E> {
    board: Mutex<Board<V, E>>,
    changed: Condvar,
}

impl<V, E> Pool<V, E> {
    fn lock(&self) -> MutexGuard<'_, Board<V, E>> {
        self.board.lock().unwrap_or_else(|e| e.into_inner())
    }
}

/// The bisection's outcome.
#[derive(Debug)]
pub struct Bisection<V> {
    /// The verdicts of every step's probes, in the order the steps judged them.
    pub evaluations: Vec<V>,
    /// The final bracket: the largest delay judged stable.
    pub lo: f64,
    /// Its upper end: the smallest judged unstable.
    pub hi: f64,
}

/// Runs the search from `first` to its final bracket, one worker thread per judge (each judge a
/// pure function of the delay; the flag asks it to give up early, its answer then unused). With
/// `speculate`, idle workers judge ahead on guesses; the result is the same either way.
///
/// ```
/// use std::sync::atomic::AtomicBool;
/// use hil::bisection::{bisect, Judged, Search};
///
/// #[derive(Debug, Clone, Copy)]
/// struct Holds(bool);
/// impl Judged for Holds {
///     fn stable(&self) -> bool {
///         self.0
///     }
/// }
/// // A loop that holds up to 22.47 ms of delay, judged by two workers.
/// let judge = |delay: f64, _cancel: &AtomicBool| Ok::<_, String>(Holds(delay <= 0.02247));
/// let first = Search::Start { max: 0.05, tolerance: 1e-5 };
/// let found = bisect(vec![judge; 2], first, true).unwrap();
/// assert!(found.lo <= 0.02247 && 0.02247 < found.hi && found.hi - found.lo <= 1e-5);
/// assert_eq!(found.evaluations.len(), 2 + 2 * 8);
/// ```
pub fn bisect<V, E, J>(
    judges: Vec<J>,
    first: Search,
    speculate: bool,
) -> Result<Bisection<V>, SearchError<V, E>>
where
    V: Judged,
    E: Clone + Send,
    J: FnMut(f64, &AtomicBool) -> Result<V, E> + Send,
{
    let pool = Pool {
        board: Mutex::new(Board {
            wanted: Vec::new(),
            running: HashMap::new(),
            results: HashMap::new(),
            fresh: false,
            panic: None,
            closed: false,
        }),
        changed: Condvar::new(),
    };
    std::thread::scope(|scope| {
        for judge in judges {
            let pool = &pool;
            scope.spawn(move || work(pool, judge));
        }
        let _closing = Closing(&pool);
        drive(&pool, first, speculate)
    })
}

/// Closes the board however the search leaves it (a result, an error, a re-raised panic), so
/// that the workers stop and the scope can end.
struct Closing<'p, V, E>(&'p Pool<V, E>);

impl<V, E> Drop for Closing<'_, V, E> {
    fn drop(&mut self) {
        let mut board = self.0.lock();
        board.closed = true;
        board.wanted.clear();
        board.cancel_unwanted();
        self.0.changed.notify_all();
    }
}

/// A worker: judges the most wanted probe until the search closes the board.
fn work<V, E>(pool: &Pool<V, E>, mut judge: impl FnMut(f64, &AtomicBool) -> Result<V, E>) {
    let mut board = pool.lock();
    while !board.closed {
        let Some(delay) = board.next_job() else {
            board = pool.changed.wait(board).unwrap_or_else(|e| e.into_inner());
            continue;
        };
        let cancel = Arc::new(AtomicBool::new(false));
        board.running.insert(delay.to_bits(), Arc::clone(&cancel));
        drop(board);
        let result = std::panic::catch_unwind(AssertUnwindSafe(|| judge(delay, &cancel)));
        board = pool.lock();
        board.running.remove(&delay.to_bits());
        match result {
            Ok(_) if cancel.load(Ordering::Relaxed) => {}
            Ok(result) => {
                board.results.insert(delay.to_bits(), result);
                board.fresh = false;
            }
            Err(panic) => {
                board.panic.get_or_insert(panic);
            }
        }
        pool.changed.notify_all();
    }
}

/// Where the search got with the verdicts so far.
enum Progress {
    /// The current step needs verdicts still running.
    Waiting,
    /// The search ended (a final bracket, or a stop).
    Finished(Result<(f64, f64), Stop>),
    /// A listed probe failed.
    Failed,
}

/// Moves `search` through every step the results decide, listing each step's probes.
fn advance<V: Judged, E>(
    search: &mut Search,
    listed: &mut Vec<f64>,
    results: &Results<V, E>,
) -> Progress {
    loop {
        if let Search::Done { lo, hi } = *search {
            return Progress::Finished(Ok((lo, hi)));
        }
        let probes = search.probes();
        let mut known = Vec::with_capacity(probes.len());
        for d in &probes {
            match results.get(&d.to_bits()) {
                Some(Ok(v)) => known.push(Some(v.stable())),
                Some(Err(_)) => {
                    listed.extend(&probes);
                    return Progress::Failed;
                }
                None => known.push(None),
            }
        }
        let Some(next) = search.decided(&known) else {
            return Progress::Waiting;
        };
        listed.extend(&probes);
        match next {
            Ok(step) => *search = step,
            Err(stop) => return Progress::Finished(Err(stop)),
        }
    }
}

/// The search's side: advances as verdicts come in, tells the workers what to judge, and once
/// it ends waits for every listed probe.
fn drive<V: Judged, E: Clone>(
    pool: &Pool<V, E>,
    mut search: Search,
    speculate: bool,
) -> Result<Bisection<V>, SearchError<V, E>> {
    let mut listed = Vec::new();
    let mut ended = None;
    let mut board = pool.lock();
    loop {
        if let Some(panic) = board.panic.take() {
            std::panic::resume_unwind(panic);
        }
        if hil_common::signals::stop_requested() {
            return Err(SearchError::Interrupted);
        }
        if ended.is_none() {
            match advance(&mut search, &mut listed, &board.results) {
                Progress::Waiting => {}
                progress => ended = Some(progress),
            }
        }
        let pending: Vec<f64> = (listed.iter().copied())
            .filter(|d| !board.results.contains_key(&d.to_bits()))
            .collect();
        board.wanted = match &ended {
            None => plan(search, &pending, &board.results, speculate),
            Some(_) if pending.is_empty() => break,
            Some(_) => pending,
        };
        board.fresh = true;
        board.cancel_unwanted();
        pool.changed.notify_all();
        board = match pool.changed.wait_timeout(board, SIGNAL_POLL) {
            Ok((board, _)) => board,
            Err(e) => e.into_inner().0,
        };
    }
    let ended = ended.expect("the loop ends with the search");
    assemble(&listed, &board.results, ended)
}

/// The delays to judge, most wanted first: the current step's probes, the deciding probes of
/// the next [`LOOKAHEAD`] steps on the guess that what runs holds (`speculate` only), the listed
/// probes still running, then the guessed steps' probes that decide nothing.
fn plan<V: Judged, E>(
    search: Search,
    pending: &[f64],
    results: &Results<V, E>,
    speculate: bool,
) -> Vec<f64> {
    let mut wanted = search.probes();
    let mut undeciding = Vec::new();
    let mut guess = search;
    let verdict = |d: &f64| match results.get(&d.to_bits()) {
        Some(Ok(v)) => Some(v.stable()),
        _ => None,
    };
    for _ in 0..LOOKAHEAD * usize::from(speculate) {
        let stable: Vec<bool> = (guess.probes().iter())
            .map(|d| verdict(d).unwrap_or(true))
            .collect();
        match guess.next(&stable) {
            Ok(next @ (Search::Bisecting { .. } | Search::Doubling { .. })) => guess = next,
            _ => break,
        }
        let probes = guess.probes();
        let known: Vec<Option<bool>> = probes.iter().map(verdict).collect();
        match guess.decided(&known) {
            Some(_) => undeciding.extend(probes),
            None => wanted.extend(probes),
        }
    }
    wanted.extend(pending);
    wanted.extend(undeciding);
    wanted
}

/// The listed verdicts in order, or the first listed probe's failure, or the stop.
fn assemble<V: Judged, E: Clone>(
    listed: &[f64],
    results: &Results<V, E>,
    ended: Progress,
) -> Result<Bisection<V>, SearchError<V, E>> {
    let mut evaluations = Vec::with_capacity(listed.len());
    for d in listed {
        match &results[&d.to_bits()] {
            Ok(v) => evaluations.push(*v),
            Err(e) => return Err(SearchError::Probe(e.clone())),
        }
    }
    match ended {
        Progress::Finished(Ok((lo, hi))) => Ok(Bisection {
            evaluations,
            lo,
            hi,
        }),
        Progress::Finished(Err(stop)) => Err(SearchError::Stopped(stop, evaluations)),
        Progress::Waiting | Progress::Failed => unreachable!("a failed search lists its failure"),
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    const TOLERANCE: f64 = 1e-5;

    fn bisecting(lo: f64, hi: f64) -> Search {
        Search::Bisecting {
            lo,
            hi,
            tolerance: TOLERANCE,
        }
    }

    #[test]
    fn the_start_stops_at_an_unstable_zero_and_doubles_a_stable_end() {
        let start = Search::Start {
            max: 0.05,
            tolerance: TOLERANCE,
        };
        assert_eq!(start.probes(), [0.0, 0.05]);
        assert_eq!(start.next(&[false, true]), Err(Stop::UnstableWithoutDelay));
        assert_eq!(start.next(&[true, false]), Ok(bisecting(0.0, 0.05)));
        let Ok(doubling) = start.next(&[true, true]) else {
            panic!("a stable end doubles");
        };
        assert_eq!(doubling.probes(), [0.1]);
        assert_eq!(doubling.next(&[false]), Ok(bisecting(0.05, 0.1)));
        // 0.05 · 2⁶ = 3.2 is the last end judged; doubling past it stops.
        let mut step = doubling;
        let mut judged = vec![0.1];
        while let Ok(next @ Search::Doubling { .. }) = step.next(&[true]) {
            step = next;
            judged.extend(step.probes());
        }
        assert_eq!(judged, [0.1, 0.2, 0.4, 0.8, 1.6, 3.2]);
        assert_eq!(step.next(&[true]), Err(Stop::NoInstability { lo: 3.2 }));
    }

    #[test]
    fn a_round_splits_its_bracket_in_three_and_keeps_the_edge_of_non_monotone_verdicts() {
        let round = bisecting(0.0, 0.03);
        let probes = round.probes();
        assert_eq!(probes, [0.01, 0.02]);
        assert_eq!(round.next(&[true, true]), Ok(bisecting(0.02, 0.03)));
        assert_eq!(round.next(&[true, false]), Ok(bisecting(0.01, 0.02)));
        assert_eq!(round.next(&[false, false]), Ok(bisecting(0.0, 0.01)));
        // Unstable below a stable probe: the lowest unstable probe is the edge.
        assert_eq!(round.next(&[false, true]), Ok(bisecting(0.0, 0.01)));
        let narrow = bisecting(0.0, 2.5e-5);
        assert!(matches!(
            narrow.next(&[true, false]),
            Ok(Search::Done { .. })
        ));
    }

    #[test]
    fn a_round_is_decided_early_only_when_the_missing_verdicts_cannot_change_it() {
        let round = bisecting(0.0, 0.03);
        // The lower probe unstable: the bracket is [lo, lower] whatever the upper one says.
        assert_eq!(
            round.decided(&[Some(false), None]),
            Some(Ok(bisecting(0.0, 0.01)))
        );
        for known in [[Some(true), None], [None, Some(true)], [None, Some(false)]] {
            assert_eq!(round.decided(&known), None, "{known:?}");
        }
        assert_eq!(
            round.decided(&[Some(true), Some(false)]),
            Some(Ok(bisecting(0.01, 0.02)))
        );
        let start = Search::Start {
            max: 0.05,
            tolerance: TOLERANCE,
        };
        assert_eq!(
            start.decided(&[Some(false), None]),
            Some(Err(Stop::UnstableWithoutDelay))
        );
    }

    /// The rounds one after the other, each probe judged by `stable`: the listed delays and the
    /// final bracket.
    pub(crate) fn in_turn(
        first: Search,
        stable: impl Fn(f64) -> bool,
    ) -> Result<(Vec<f64>, f64, f64), Stop> {
        let (mut step, mut listed) = (first, Vec::new());
        loop {
            if let Search::Done { lo, hi } = step {
                return Ok((listed, lo, hi));
            }
            let probes = step.probes();
            let verdicts: Vec<bool> = probes.iter().map(|&d| stable(d)).collect();
            listed.extend(probes);
            step = step.next(&verdicts)?;
        }
    }

    #[derive(Debug, Clone, Copy, PartialEq)]
    struct Synthetic {
        delay: f64,
        stable: bool,
    }

    impl Judged for Synthetic {
        fn stable(&self) -> bool {
            self.stable
        }
    }

    /// Stability below `edge`, and inside `island` (to be non-monotone).
    fn synthetic(edge: f64, island: (f64, f64)) -> impl Fn(f64) -> bool + Copy {
        move |d| d < edge || (island.0..island.1).contains(&d)
    }

    /// Judges of `stable` that take a time varying with the delay, so that probes finish out of
    /// order, give up when cancelled, and fail at `fail_at`.
    fn judges(
        stable: impl Fn(f64) -> bool + Copy + Send,
        fail_at: Option<f64>,
    ) -> Vec<impl FnMut(f64, &AtomicBool) -> Result<Synthetic, String> + Send> {
        (0..PROBES_PER_ROUND)
            .map(move |_| {
                move |delay: f64, cancel: &AtomicBool| {
                    let spins = (delay * 1e6) as u64 % 7 * 30;
                    for _ in 0..spins {
                        if cancel.load(Ordering::Relaxed) {
                            break;
                        }
                        std::thread::sleep(Duration::from_micros(5));
                    }
                    match fail_at == Some(delay) {
                        true => Err(format!("failed at {delay}")),
                        false => Ok(Synthetic {
                            delay,
                            stable: stable(delay),
                        }),
                    }
                }
            })
            .collect()
    }

    /// Whatever the order probes finish in, and with or without judging ahead, the pool lists
    /// what the rounds in turn list, ends on their bracket, and stops where they stop.
    #[test]
    fn the_pool_answers_what_the_rounds_in_turn_answer() {
        let first = Search::Start {
            max: 0.05,
            tolerance: TOLERANCE,
        };
        let cases = [
            synthetic(0.0224, (0.0, 0.0)),
            synthetic(0.0031, (0.0, 0.0)),
            synthetic(0.049, (0.0, 0.0)),
            synthetic(0.02, (0.03, 0.04)),
            synthetic(0.3, (0.0, 0.0)),
            synthetic(-1.0, (0.0, 0.0)),
            synthetic(1e9, (0.0, 0.0)),
        ];
        for (case, stable) in cases.into_iter().enumerate() {
            let expected = in_turn(first, stable);
            for speculate in [true, false] {
                let got = bisect(judges(stable, None), first, speculate);
                let got = match got {
                    Ok(b) => Ok((b.evaluations.iter().map(|v| v.delay).collect(), b.lo, b.hi)),
                    Err(SearchError::Stopped(stop, _)) => Err(stop),
                    Err(other) => panic!("case {case}: {other:?}"),
                };
                assert_eq!(got, expected, "case {case}, judging ahead {speculate}");
            }
        }
        assert!(matches!(
            in_turn(first, cases[5]),
            Err(Stop::UnstableWithoutDelay)
        ));
        assert!(matches!(
            in_turn(first, cases[6]),
            Err(Stop::NoInstability { .. })
        ));
    }

    /// A failing probe ends the search with its error (the first in report order), not a
    /// bracket, even when the rounds could have gone on without its verdict.
    #[test]
    fn a_failed_probe_ends_the_search_with_its_error() {
        let first = Search::Start {
            max: 0.05,
            tolerance: TOLERANCE,
        };
        let stable = synthetic(0.0224, (0.0, 0.0));
        let Ok((listed, _, _)) = in_turn(first, stable) else {
            panic!("the case brackets");
        };
        for fail_at in [listed[1], listed[5], listed[listed.len() - 1]] {
            for speculate in [true, false] {
                match bisect(judges(stable, Some(fail_at)), first, speculate) {
                    Err(SearchError::Probe(message)) => {
                        assert_eq!(message, format!("failed at {fail_at}"))
                    }
                    other => panic!("{fail_at}: {other:?}"),
                }
            }
        }
    }
}
