//! Zero-order hold with a transport delay: commands take effect at given instants, and a period
//! is integrated in parts where a command changes inside it.

use std::collections::VecDeque;

use crate::{Plant, Rk4};

/// Pending commands (effective time, u) and the input now applied. The queue is allocated once.
#[derive(Debug, Clone)]
pub struct DelayLine {
    pending: VecDeque<(f64, f64)>,
    applied: f64,
    dropped: u64,
}

impl DelayLine {
    /// Room for a delay of `delay_s` at period `period_s` (plus slack), starting at input `u0`.
    pub fn new(delay_s: f64, period_s: f64, u0: f64) -> Self {
        let capacity = (delay_s / period_s).ceil() as usize + 4;
        Self {
            pending: VecDeque::with_capacity(capacity),
            applied: u0,
            dropped: 0,
        }
    }

    /// The input acting on the plant now.
    pub fn applied(&self) -> f64 {
        self.applied
    }

    /// Commands lost because the queue was full (never, when sized for the delay).
    pub fn dropped(&self) -> u64 {
        self.dropped
    }

    /// Queues `u` to act from `effective_s` on (times must not decrease).
    pub fn push(&mut self, effective_s: f64, u: f64) {
        if self.pending.len() == self.pending.capacity() {
            self.pending.pop_front();
            self.dropped += 1;
        }
        self.pending.push_back((effective_s, u));
    }

    /// Integrates `x` from `from` to `end`, switching inputs at their effective instants. A
    /// command due at (or within rounding of) `end` acts from `end` on.
    pub fn advance(&mut self, plant: &dyn Plant, rk: &mut Rk4, x: &mut [f64], from: f64, end: f64) {
        let _ = self.advance_with(from, end, |t, dt, u| {
            rk.advance(plant, t, x, &[u], dt);
            Ok::<(), std::convert::Infallible>(())
        });
    }

    /// The same for any stepper: `step(t, dt, u)` advances the plant by `dt` with `u` held.
    pub fn advance_with<E>(
        &mut self,
        mut from: f64,
        end: f64,
        mut step: impl FnMut(f64, f64, f64) -> Result<(), E>,
    ) -> Result<(), E> {
        let tolerance = 1e-9 * (end - from).abs().max(1e-12);
        while let Some(&(effective, u)) = self.pending.front() {
            if effective > end + tolerance {
                break;
            }
            let switch = effective.clamp(from, end);
            if switch > from {
                step(from, switch - from, self.applied)?;
                from = switch;
            }
            self.applied = u;
            self.pending.pop_front();
        }
        if end > from {
            step(from, end - from, self.applied)?;
        }
        Ok(())
    }

    /// The same over a period of exactly `length`: where no command splits it, one step of
    /// `length` itself (not `(from + length) − from`, which may differ in the last bit).
    pub fn advance_by<E>(
        &mut self,
        from: f64,
        length: f64,
        mut step: impl FnMut(f64, f64, f64) -> Result<(), E>,
    ) -> Result<(), E> {
        let end = from + length;
        self.advance_with(from, end, |t, dt, u| {
            let whole = t == from && dt == end - from;
            step(t, if whole { length } else { dt }, u)
        })
    }
}

#[cfg(test)]
mod tests {
    use super::DelayLine;

    /// Every `step(t, dt, u)` call a period makes.
    fn parts(line: &mut DelayLine, by: bool, from: f64, length: f64) -> Vec<(f64, f64, f64)> {
        let mut calls = Vec::new();
        let step = |t, dt, u| {
            calls.push((t, dt, u));
            Ok::<(), ()>(())
        };
        let _ = match by {
            true => line.advance_by(from, length, step),
            false => line.advance_with(from, from + length, step),
        };
        calls
    }

    #[test]
    fn a_whole_period_steps_by_its_length_to_the_last_bit() {
        let (from, h) = (0.7, 0.1);
        assert_ne!((from + h) - from, h, "the case where the two differ");
        let mut line = DelayLine::new(0.0, h, 0.5);
        assert_eq!(parts(&mut line, true, from, h), [(from, h, 0.5)]);
        assert_eq!(
            parts(&mut line, false, from, h),
            [(from, (from + h) - from, 0.5)]
        );
    }

    #[test]
    fn a_command_due_at_the_start_holds_over_the_whole_period() {
        let mut line = DelayLine::new(0.0, 0.1, 0.0);
        line.push(0.7, 2.0);
        assert_eq!(parts(&mut line, true, 0.7, 0.1), [(0.7, 0.1, 2.0)]);
        assert_eq!(line.applied(), 2.0);
    }

    #[test]
    fn a_command_inside_the_period_splits_it_at_its_instant() {
        let mut line = DelayLine::new(0.0, 0.1, 1.0);
        line.push(0.75, 3.0);
        let calls = parts(&mut line, true, 0.7, 0.1);
        assert_eq!(calls.len(), 2);
        assert_eq!((calls[0].0, calls[0].2), (0.7, 1.0));
        assert!((calls[0].1 - 0.05).abs() < 1e-15);
        assert_eq!((calls[1].0, calls[1].2), (0.75, 3.0));
        assert_eq!(calls[1].1, (0.7 + 0.1) - 0.75);
    }
}
