//! The delay a plant lived with at each sample (docs/concepts.md, "a sample's delay"), one
//! definition for the plant loop that records it and for `hil check`, which re-derives it from
//! trajectory.csv's rows.
//!
//! A sample `k` whose command arrived in time, finite and not held, is *fresh*: its delay is
//! its latency (publication to arrival). Any other sample (missed, late, rejected, held) leaves
//! the plant on the last fresh command, from sample `j < k`: its delay is the age of that
//! command at sample `k`, `(k − j)·h + latency_j` (about h plus the previous latency for one
//! miss). A sample with no fresh command before it, or one cut short by the end of the run
//! (a lost controller, a signal), has no command at all: its delay is infinite.

/// How sample `k`'s command ended, as far as its delay goes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Answered {
    /// A fresh command: in time, finite, not held; its latency, ns.
    Fresh(u64),
    /// Missed, late, rejected or held: the last fresh command stays applied.
    Stale,
    /// The run ended before the sample could be answered (a loss, a signal).
    CutShort,
}

/// A sample's fate as its row records it: the flags the plant wrote, and the command that acted
/// (NaN when none did). The plant loop, `hil check` and `hil replay` all classify by it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RowFate {
    /// The sample's deadline passed without a command (a miss).
    pub missed: bool,
    /// Publication to arrival of its answer, in time or late, ns.
    pub latency_ns: Option<u64>,
    /// The command the sample applied (NaN: none arrived in time, or it was rejected).
    pub command: f64,
    /// The command arrived in time but was not finite.
    pub rejected: bool,
    /// The command arrived in time marked held.
    pub held: bool,
}

impl RowFate {
    /// How the sample's command ended. A sample neither missed nor given a command in time was
    /// cut short, even when its answer came late (the stop came during its wait).
    pub fn answered(&self) -> Answered {
        match (self.missed || self.rejected || self.held, self.latency_ns) {
            (true, _) => Answered::Stale,
            (false, _) if self.command.is_nan() => Answered::CutShort,
            (false, Some(latency)) => Answered::Fresh(latency),
            (false, None) => Answered::CutShort,
        }
    }
}

/// An infinite delay in the recordings (`inf` in trajectory.csv).
pub const UNBOUNDED: f64 = f64::INFINITY;

/// The running delay bookkeeping of one run: each sample's delay, and the longest stretch of
/// samples without a fresh command.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CommandAge {
    period_ns: f64,
    last_fresh: Option<(u64, u64)>,
    stretch: u64,
    stretch_from: u64,
    /// The longest stretch so far: samples, and the index of its first sample.
    pub longest: (u64, u64),
    /// Samples whose delay was infinite.
    pub unbounded: u64,
}

impl CommandAge {
    /// The bookkeeping of a run with sample period `period_s`.
    pub fn new(period_s: f64) -> Self {
        Self {
            period_ns: period_s * 1e9,
            last_fresh: None,
            stretch: 0,
            stretch_from: 0,
            longest: (0, 0),
            unbounded: 0,
        }
    }

    /// Sample `k`'s delay, ns ([`UNBOUNDED`] when no command acted on it).
    pub fn next(&mut self, k: u64, answered: Answered) -> f64 {
        let delay = match (answered, self.last_fresh) {
            (Answered::Fresh(latency), _) => {
                self.last_fresh = Some((k, latency));
                self.stretch = 0;
                return latency as f64;
            }
            (Answered::Stale, Some((j, latency))) => {
                (k - j) as f64 * self.period_ns + latency as f64
            }
            (Answered::Stale, None) | (Answered::CutShort, _) => UNBOUNDED,
        };
        if self.stretch == 0 {
            self.stretch_from = k;
        }
        self.stretch += 1;
        if self.stretch > self.longest.0 {
            self.longest = (self.stretch, self.stretch_from);
        }
        self.unbounded += u64::from(delay.is_infinite());
        delay
    }

    /// The delay as the histogram records it, ns: infinite saturates at its bound.
    pub fn as_ns(delay: f64) -> u64 {
        if delay.is_finite() {
            delay.round() as u64
        } else {
            u64::MAX
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_miss_lives_with_the_previous_command_aged_by_the_periods_since() {
        let mut age = CommandAge::new(1e-3);
        assert_eq!(age.next(0, Answered::Fresh(50_000)), 50_000.0);
        assert_eq!(age.next(1, Answered::Stale), 1_050_000.0);
        assert_eq!(age.next(2, Answered::Stale), 2_050_000.0);
        assert_eq!(age.next(3, Answered::Fresh(60_000)), 60_000.0);
        assert_eq!(age.next(4, Answered::Stale), 1_060_000.0);
        assert_eq!(age.longest, (2, 1));
        assert_eq!(age.unbounded, 0);
    }

    #[test]
    fn no_command_yet_or_a_cut_short_sample_is_unbounded() {
        let mut age = CommandAge::new(1e-3);
        assert!(age.next(0, Answered::Stale).is_infinite());
        assert_eq!(age.next(1, Answered::Fresh(10)), 10.0);
        assert!(age.next(2, Answered::CutShort).is_infinite());
        assert_eq!(age.unbounded, 2);
        assert_eq!(age.longest, (1, 0));
        assert_eq!(CommandAge::as_ns(f64::INFINITY), u64::MAX);
    }

    #[test]
    fn a_late_answer_to_a_sample_the_stop_cut_short_leaves_it_cut_short() {
        let fate = |missed, latency_ns, command, rejected, held| RowFate {
            missed,
            latency_ns,
            command,
            rejected,
            held,
        };
        let nan = f64::NAN;
        assert_eq!(
            fate(false, Some(9), 0.5, false, false).answered(),
            Answered::Fresh(9)
        );
        assert_eq!(
            fate(false, Some(9), nan, false, false).answered(),
            Answered::CutShort
        );
        assert_eq!(
            fate(false, None, nan, false, false).answered(),
            Answered::CutShort
        );
        assert_eq!(
            fate(true, Some(9), nan, false, false).answered(),
            Answered::Stale
        );
        assert_eq!(
            fate(false, Some(9), nan, true, false).answered(),
            Answered::Stale
        );
        assert_eq!(
            fate(false, Some(9), 0.5, false, true).answered(),
            Answered::Stale
        );
    }
}
