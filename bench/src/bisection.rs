//! The search for the simulated maximum delay: its rounds as a state machine ([`Search`]), and a
//! pool of probe workers ([`bisect`]) that judges ahead of the rounds.
//!
//! A probe's verdict is a pure function of its delay, so when and where it ran changes nothing:
//! the evaluations, the bracket and the errors are those of running the rounds one after the
//! other. What the pool changes is only idle time:
//! - a round moves on as soon as its verdicts so far decide the next bracket (a probe that
//!   cannot change it is still judged, for the report, beside the next round);
//! - a worker with nothing certain to do judges the next round on the guess that the probes
//!   still running hold; a guess proved wrong cancels its probes.

use std::collections::HashMap;
use std::panic::AssertUnwindSafe;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Condvar, Mutex, MutexGuard};
use std::time::Duration;

use crate::budget::{self, BudgetError, Subject, Verdict, PROBES_PER_ROUND};
use crate::ResolvedScenario;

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

/// A probe's result, by its delay's bits.
type Results = HashMap<u64, Result<Verdict, BudgetError>>;

/// What the search and the workers share.
#[derive(Default)]
struct Board {
    /// Delays to judge, most wanted first.
    wanted: Vec<f64>,
    /// Probes being judged, each with its cancel flag.
    running: HashMap<u64, Arc<AtomicBool>>,
    /// Probes judged (cancelled ones are dropped).
    results: Results,
    /// `wanted` was planned from the results as they are (a new result makes it stale: a worker
    /// waits for the plan it brings rather than take a probe the result refuted).
    fresh: bool,
    /// A probe panicked: the search re-raises it.
    panic: Option<Box<dyn std::any::Any + Send>>,
    /// The search is over: workers leave.
    closed: bool,
}

impl Board {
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

struct Pool {
    board: Mutex<Board>,
    changed: Condvar,
}

impl Pool {
    fn lock(&self) -> MutexGuard<'_, Board> {
        self.board.lock().unwrap_or_else(|e| e.into_inner())
    }
}

/// The bisection's outcome: every probe of the search in report order and the final step.
pub struct Bisection {
    /// The verdicts of every step's probes, in the order the steps judged them.
    pub evaluations: Vec<Verdict>,
    /// The final bracket.
    pub lo: f64,
    /// Its upper end.
    pub hi: f64,
}

/// Runs the search from `first` to its final bracket on [`PROBES_PER_ROUND`] workers, each with
/// its own fork of `resolved`. With `speculate`, idle workers judge ahead on guesses; the result
/// is the same either way.
pub fn bisect(
    resolved: &ResolvedScenario,
    subject: Subject,
    window_s: f64,
    first: Search,
    speculate: bool,
) -> Result<Bisection, BudgetError> {
    let pool = Pool {
        board: Mutex::new(Board::default()),
        changed: Condvar::new(),
    };
    let forks: Vec<ResolvedScenario> = (0..PROBES_PER_ROUND).map(|_| resolved.fork()).collect();
    std::thread::scope(|scope| {
        for fork in forks {
            let pool = &pool;
            scope.spawn(move || work(pool, &fork, subject, window_s));
        }
        let _closing = Closing(&pool);
        drive(&pool, first, speculate)
    })
}

/// Closes the board however the search leaves it (a result, an error, a re-raised panic), so
/// that the workers stop and the scope can end.
struct Closing<'p>(&'p Pool);

impl Drop for Closing<'_> {
    fn drop(&mut self) {
        let mut board = self.0.lock();
        board.closed = true;
        board.wanted.clear();
        board.cancel_unwanted();
        self.0.changed.notify_all();
    }
}

/// A worker: judges the most wanted probe until the search closes the board.
fn work(pool: &Pool, resolved: &ResolvedScenario, subject: Subject, window_s: f64) {
    let mut board = pool.lock();
    while !board.closed {
        let Some(delay) = board.next_job() else {
            board = pool.changed.wait(board).unwrap_or_else(|e| e.into_inner());
            continue;
        };
        let cancel = Arc::new(AtomicBool::new(false));
        board.running.insert(delay.to_bits(), Arc::clone(&cancel));
        drop(board);
        let result = std::panic::catch_unwind(AssertUnwindSafe(|| {
            budget::judge_cancellable(resolved, subject, delay, window_s, &cancel)
        }));
        board = pool.lock();
        board.running.remove(&delay.to_bits());
        let result = match result {
            Ok(result) => result,
            Err(panic) => {
                board.panic.get_or_insert(panic);
                pool.changed.notify_all();
                continue;
            }
        };
        if !cancel.load(Ordering::Relaxed) {
            board.results.insert(delay.to_bits(), result);
            board.fresh = false;
        }
        pool.changed.notify_all();
    }
}

/// Where the search got with the verdicts so far.
enum Progress {
    /// The current step needs verdicts still running.
    Waiting,
    /// The search ended (a final bracket, or a stop).
    Finished(Result<Search, Stop>),
    /// A listed probe failed (an FMU's step).
    Failed,
}

/// Moves `search` through every step the results decide, listing each step's probes.
fn advance(search: &mut Search, listed: &mut Vec<f64>, results: &Results) -> Progress {
    loop {
        if let Search::Done { .. } = search {
            return Progress::Finished(Ok(*search));
        }
        let probes = search.probes();
        let mut known = Vec::with_capacity(probes.len());
        for d in &probes {
            match results.get(&d.to_bits()) {
                Some(Ok(v)) => known.push(Some(v.stable)),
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
fn drive(pool: &Pool, mut search: Search, speculate: bool) -> Result<Bisection, BudgetError> {
    let mut listed = Vec::new();
    let mut ended = None;
    let mut board = pool.lock();
    loop {
        if let Some(panic) = board.panic.take() {
            std::panic::resume_unwind(panic);
        }
        if budget::not_interrupted().is_err() {
            return Err(BudgetError::Interrupted);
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
    assemble(
        &listed,
        &board.results,
        ended.expect("the loop ends with the search"),
    )
}

/// The delays to judge, most wanted first: the current step's probes, the deciding probes of
/// the next [`LOOKAHEAD`] steps on the guess that what runs holds (`speculate` only), the listed
/// probes still running, then the guessed steps' probes that decide nothing.
fn plan(search: Search, pending: &[f64], results: &Results, speculate: bool) -> Vec<f64> {
    let mut wanted = search.probes();
    let mut undeciding = Vec::new();
    let mut guess = search;
    for _ in 0..LOOKAHEAD * usize::from(speculate) {
        let probes = guess.probes();
        let verdict = |d: &f64| match results.get(&d.to_bits()) {
            Some(Ok(v)) => Some(v.stable),
            _ => None,
        };
        let stable: Vec<bool> = probes.iter().map(|d| verdict(d).unwrap_or(true)).collect();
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

/// The listed verdicts in order, or the first listed probe's failure, or the stop's error.
fn assemble(listed: &[f64], results: &Results, ended: Progress) -> Result<Bisection, BudgetError> {
    let mut evaluations = Vec::with_capacity(listed.len());
    for d in listed {
        match &results[&d.to_bits()] {
            Ok(v) => evaluations.push(*v),
            Err(e) => return Err(e.clone()),
        }
    }
    match ended {
        Progress::Finished(Ok(Search::Done { lo, hi })) => Ok(Bisection {
            evaluations,
            lo,
            hi,
        }),
        Progress::Finished(Err(Stop::UnstableWithoutDelay)) => {
            Err(BudgetError::UnstableWithoutDelay {
                growth: evaluations[0].growth_rate_per_s,
            })
        }
        Progress::Finished(Err(Stop::NoInstability { lo })) => {
            Err(BudgetError::NoInstability { delay: lo })
        }
        _ => unreachable!("a failed search lists its failed probe"),
    }
}

#[cfg(test)]
mod tests {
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

    /// The pool's answer does not depend on when probes ran: with and without judging ahead,
    /// the pendulum's search lists the same verdicts, bit for bit, and the same bracket.
    #[test]
    fn judging_ahead_changes_nothing_in_the_search() {
        let resolved = ResolvedScenario::load("pendulum").unwrap();
        let design = budget::design_loop(&resolved).unwrap();
        let window = budget::window_for(&design, resolved.margin.horizon_s);
        let first = Search::Start {
            max: resolved.margin.search_max_s,
            tolerance: resolved.margin.tolerance_s,
        };
        let search =
            |speculate| bisect(&resolved, Subject::Native, window, first, speculate).unwrap();
        let (ahead, in_turn) = (search(true), search(false));
        let bits = |b: &Bisection| {
            let verdicts = b.evaluations.iter().map(|v| {
                let figures = (v.delay_s.to_bits(), v.growth_rate_per_s.to_bits());
                (figures, v.stable, v.outcome)
            });
            (verdicts.collect::<Vec<_>>(), b.lo.to_bits(), b.hi.to_bits())
        };
        assert_eq!(bits(&ahead), bits(&in_turn));
        // The rounds run one after the other list these probes in this order.
        let (mut step, mut listed) = (first, ahead.evaluations.iter());
        while !matches!(step, Search::Done { .. }) {
            let probes = step.probes();
            let verdicts: Vec<&Verdict> = listed.by_ref().take(probes.len()).collect();
            let delays: Vec<f64> = verdicts.iter().map(|v| v.delay_s).collect();
            assert_eq!(delays, probes);
            let stable: Vec<bool> = verdicts.iter().map(|v| v.stable).collect();
            step = step.next(&stable).unwrap();
        }
        assert_eq!(listed.next(), None);
        assert_eq!(
            step,
            Search::Done {
                lo: ahead.lo,
                hi: ahead.hi
            }
        );
        assert_eq!(ahead.evaluations.len(), 18);
        assert_eq!(ahead.lo, 0.022473708276177413);
    }
}
