//! Whose a miss is (docs/timing.md, "Whose miss"): the controller's, when an answer came whose
//! own compute needed more than the time its sample had left before the deadline once it was
//! published; then that sample's miss and the misses of the samples published while it computed
//! are the controller's. Every other miss is the host's: the plant published late, the
//! controller woke late, or the link stalled.

use std::time::Duration;

/// Samples whose publication offsets and miss counts are kept to judge their late answers.
const RING: u64 = 4096;

/// The deadline's offset into the period and the last [`RING`] samples' publications.
pub(super) struct Slack {
    deadline_ns: u64,
    /// Per sample: its publication's offset from its instant, and the run's misses before it.
    published: Box<[(u64, u64)]>,
    /// Samples below this are judged already.
    judged_below: u64,
}

impl Slack {
    /// For a period with this deadline guard; lock-step (no deadline) blames no compute.
    pub(super) fn new(period: Duration, guard: Duration, lockstep: bool) -> Self {
        let deadline = period.saturating_sub(guard.min(period / 2));
        Self {
            deadline_ns: match lockstep {
                true => u64::MAX,
                false => deadline.as_nanos() as u64,
            },
            published: vec![(0, 0); RING as usize].into_boxed_slice(),
            judged_below: 0,
        }
    }

    /// Sample `k` went out `offset_ns` after its instant, with `misses` counted before it.
    #[inline]
    pub(super) fn published(&mut self, k: u64, offset_ns: u64, misses: u64) {
        self.published[(k % RING) as usize] = (offset_ns, misses);
    }

    /// The misses a late answer to sample `seq`, arriving while sample `now` waits, puts on the
    /// controller's compute, `misses` counted so far. Its own sample's miss and those of the
    /// samples published while it computed (up to `now`, exclusive; `now` itself when it is its
    /// own), each judged once. A sample older than the ring counts as published on time.
    #[inline]
    pub(super) fn blamed(&mut self, seq: u64, now: u64, compute_ns: u64, misses: u64) -> u64 {
        let Some(age) = now.checked_sub(seq) else {
            return 0; // an answer to a sample not yet published is nobody's compute
        };
        let (offset, _) = match age < RING {
            true => self.published[(seq % RING) as usize],
            false => (0, 0),
        };
        let overran = offset < self.deadline_ns && compute_ns > self.deadline_ns - offset;
        // Only the samples the ring still holds can be counted.
        let from = seq.max(self.judged_below).max(now.saturating_sub(RING - 1));
        if !overran || from > now {
            return 0;
        }
        if seq == now {
            self.judged_below = now + 1;
            return 1; // its own, about to be counted
        }
        self.judged_below = now;
        misses - self.published[(from % RING) as usize].1
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn slack() -> Slack {
        Slack::new(Duration::from_millis(1), Duration::from_micros(50), false)
    }

    #[test]
    fn an_answer_is_the_controllers_only_when_its_compute_overran_the_slack_left() {
        let mut s = slack();
        // Published 100 µs late: 850 µs left before the 950 µs deadline.
        s.published(7, 100_000, 0);
        assert_eq!(s.blamed(7, 7, 850_000, 0), 0);
        assert_eq!(s.blamed(7, 7, 850_001, 0), 1);
        // Judged once.
        assert_eq!(s.blamed(7, 7, 850_001, 0), 0);
        // Published past the deadline: the host's, whatever the compute.
        let mut s = slack();
        s.published(8, 960_000, 0);
        assert_eq!(s.blamed(8, 8, 10_000_000, 0), 0);
        // An answer to a sample not yet published, and lock-step.
        assert_eq!(s.blamed(9, 8, u64::MAX, 0), 0);
        let mut lockstep = Slack::new(Duration::from_millis(1), Duration::ZERO, true);
        lockstep.published(0, 0, 0);
        assert_eq!(lockstep.blamed(0, 0, u64::MAX, 0), 0);
    }

    #[test]
    fn the_samples_published_while_a_slow_answer_computed_are_its_misses() {
        let mut s = slack();
        // Samples 50 to 54 go out on time and miss (misses before each: 3, 4, 5, 6, 7).
        for k in 50..55 {
            s.published(k, 1_000, 3 + (k - 50));
        }
        s.published(55, 1_000, 8);
        // Sample 50's answer, 5 ms of compute, arrives while 55 waits: 50 to 54 are its.
        assert_eq!(s.blamed(50, 55, 5_000_000, 8), 5);
        // A later fast answer to 53 blames nothing more.
        assert_eq!(s.blamed(53, 55, 5_000_000, 8), 0);
        // A fast late answer (a stall outside the compute) is the host's.
        s.published(60, 1_000, 8);
        s.published(61, 1_000, 9);
        assert_eq!(s.blamed(60, 61, 2_000, 9), 0);
    }

    #[test]
    fn an_answer_older_than_the_ring_is_judged_as_published_on_time_over_the_ring() {
        let mut s = slack();
        // Every sample missed: misses before sample k are k.
        let now = 2 * RING;
        for k in RING..=now {
            s.published(k, 1_000, k);
        }
        // Sample 5's answer, 0.9 s of compute: its misses are those the ring still holds.
        assert_eq!(s.blamed(5, now, 900_000_000, now), RING - 1);
        // Beside a deadline it would have met had it been published on time: nobody's.
        let mut s = slack();
        assert_eq!(s.blamed(5, now, 900_000, now), 0);
    }
}
