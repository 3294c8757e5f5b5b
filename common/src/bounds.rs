//! The documented range of every numeric input (docs/inputs.md). A value outside its range, or
//! not finite, is refused with the key or flag named (exit 2), before any work starts.

/// Shortest sampling period, s (100 kHz).
pub const PERIOD_MIN_S: f64 = 1e-5;
/// Sampling periods are below this, s.
pub const PERIOD_MAX_S: f64 = 1.0;
/// Longest run, s (about 115 days).
pub const DURATION_MAX_S: f64 = 1e7;
/// Most samples one run may take.
pub const SAMPLES_MAX: f64 = 1e10;
/// Largest injected (or simulated) transport delay, s.
pub const DELAY_MAX_S: f64 = 10.0;
/// Longest startup or silence timeout, s.
pub const TIMEOUT_MAX_S: f64 = 3600.0;
/// Shortest silence before a live controller is given up, s.
pub const UNRESPONSIVE_MIN_S: f64 = 0.05;
/// Longest small-signal or sweep probe, s.
pub const HORIZON_MAX_S: f64 = 1e4;
/// Most periods an in-memory (offline) run may take: `hil simulate` and each small-signal probe
/// of the margin search hold or compute that many samples (1e7 × 13 columns ≈ 1 GB).
pub const OFFLINE_SAMPLES_MAX: f64 = 1e7;
/// Finest delay-search tolerance, s (well above float resolution at the largest bound).
pub const TOLERANCE_MIN_S: f64 = 1e-9;
/// Longest run id (it names iceoryx2 services and nodes).
pub const RUN_ID_MAX_LEN: usize = 64;

/// A refused input: which key or flag, the value as given, and what was expected.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{key}: expected {expected}, got {got}")]
pub struct BoundsError {
    /// The key or flag, as the messages name it.
    pub key: String,
    /// The documented range.
    pub expected: String,
    /// The value as given.
    pub got: String,
}

impl BoundsError {
    /// The refusal of `got` for `key`.
    pub fn new(key: impl Into<String>, expected: impl Into<String>, got: impl ToString) -> Self {
        Self {
            key: key.into(),
            expected: expected.into(),
            got: one_line(&got.to_string()),
        }
    }
}

/// At most one line of at most 80 characters of `text`, for quoting input in a message.
pub fn one_line(text: &str) -> String {
    let line = text.lines().next().unwrap_or("");
    let mut quoted: String = line.chars().take(80).collect();
    if quoted.len() < text.len() {
        quoted.push('…');
    }
    quoted
}

/// A number as a message shows it: plain where short, scientific where tiny or huge.
pub fn num(v: f64) -> String {
    if v != 0.0 && v.is_finite() && (v.abs() < 1e-3 || v.abs() >= 1e6) {
        format!("{v:e}")
    } else {
        format!("{v}")
    }
}

/// `value` is finite and in [lo, hi].
pub fn within(key: &str, value: f64, lo: f64, hi: f64) -> Result<f64, BoundsError> {
    if value.is_finite() && value >= lo && value <= hi {
        Ok(value)
    } else {
        Err(BoundsError::new(
            key,
            format!("a finite number in [{}, {}]", num(lo), num(hi)),
            num(value),
        ))
    }
}

/// `value` is finite and > 0 and ≤ hi.
pub fn positive_up_to(key: &str, value: f64, hi: f64) -> Result<f64, BoundsError> {
    if value.is_finite() && value > 0.0 && value <= hi {
        Ok(value)
    } else {
        Err(BoundsError::new(
            key,
            format!("a finite number in (0, {}]", num(hi)),
            num(value),
        ))
    }
}

/// The timing of one run, checked together (each against the others).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TimingInputs {
    /// Sample period h, s.
    pub period_s: f64,
    /// Run length, s.
    pub duration_s: f64,
    /// Injected delay on every command, s.
    pub inject_delay_s: f64,
    /// Time of the live swap, s.
    pub swap_at_s: Option<f64>,
}

impl TimingInputs {
    /// Period in [10 µs, 1 s), duration of at least two periods and at most 10⁷ s and 10¹⁰
    /// samples, injected delay in [0, min(10 s, duration)], swap time inside the run.
    pub fn check(&self, flags: &TimingFlags) -> Result<(), BoundsError> {
        let h = self.period_s;
        if !(h.is_finite() && (PERIOD_MIN_S..PERIOD_MAX_S).contains(&h)) {
            return Err(BoundsError::new(
                flags.period,
                format!("a period in [{}, {PERIOD_MAX_S}) s", num(PERIOD_MIN_S)),
                num(h),
            ));
        }
        let d = self.duration_s;
        let longest = DURATION_MAX_S.min(SAMPLES_MAX * h);
        if !(d.is_finite() && d >= 2.0 * h && d <= longest) {
            return Err(BoundsError::new(
                flags.duration,
                format!(
                    "a duration of at least two periods ({} s) and at most {} s",
                    num(2.0 * h),
                    num(longest)
                ),
                num(d),
            ));
        }
        within(
            flags.inject_delay,
            self.inject_delay_s,
            0.0,
            DELAY_MAX_S.min(d),
        )?;
        if let Some(at) = self.swap_at_s {
            if !(at.is_finite() && at > 0.0 && at < d) {
                return Err(BoundsError::new(
                    "--swap-at",
                    format!("a time inside the run, in (0, {d}) s"),
                    at,
                ));
            }
        }
        Ok(())
    }
}

/// The names the timing's values came in under, for messages.
#[derive(Debug, Clone, Copy)]
pub struct TimingFlags {
    /// Name of the period.
    pub period: &'static str,
    /// Name of the duration.
    pub duration: &'static str,
    /// Name of the injected delay.
    pub inject_delay: &'static str,
}

impl TimingFlags {
    /// The command-line flags' names.
    pub const CLI: Self = Self {
        period: "--period",
        duration: "--duration",
        inject_delay: "--inject-delay",
    };
}

/// A timeout in seconds as a flag gives it: finite, in [lo, 3600].
pub fn timeout(flag: &str, seconds: f64, lo: f64) -> Result<std::time::Duration, BoundsError> {
    within(flag, seconds, lo, TIMEOUT_MAX_S).map(std::time::Duration::from_secs_f64)
}

/// The longest scenario name.
pub const SCENARIO_NAME_MAX_LEN: usize = 64;

/// Whether `name` is a scenario's name: 1 to [`SCENARIO_NAME_MAX_LEN`] ASCII letters, digits, '-', '_' or '.'
/// (it names iceoryx2 attributes, run folders and plot titles).
pub fn is_scenario_name(name: &str) -> bool {
    !name.is_empty()
        && name.len() <= SCENARIO_NAME_MAX_LEN
        && name
            .bytes()
            .all(|b| b.is_ascii_alphanumeric() || matches!(b, b'-' | b'_' | b'.'))
}

/// Run ids name iceoryx2 services and files: 1-64 of `[A-Za-z0-9_-]`.
pub fn run_id(flag: &str, id: &str) -> Result<(), BoundsError> {
    let ok = !id.is_empty()
        && id.len() <= RUN_ID_MAX_LEN
        && id
            .bytes()
            .all(|b| b.is_ascii_alphanumeric() || b == b'-' || b == b'_');
    if ok {
        Ok(())
    } else {
        Err(BoundsError::new(
            flag,
            format!("1 to {RUN_ID_MAX_LEN} letters, digits, '-' or '_'"),
            id,
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn timing(period_s: f64, duration_s: f64, inject_delay_s: f64) -> TimingInputs {
        TimingInputs {
            period_s,
            duration_s,
            inject_delay_s,
            swap_at_s: None,
        }
    }

    #[test]
    fn the_issue_inputs_are_refused_with_their_flag() {
        let flags = TimingFlags::CLI;
        for (t, flag) in [
            (timing(1e-12, 10.0, 0.0), "--period"),
            (timing(1e-6, 10.0, 0.0), "--period"),
            (timing(f64::NAN, 10.0, 0.0), "--period"),
            (timing(1e-3, 1e9, 0.0), "--duration"),
            (timing(1e-3, f64::INFINITY, 0.0), "--duration"),
            (timing(1e-3, 1.5e-3, 0.0), "--duration"),
            (timing(1e-3, 10.0, 1e6), "--inject-delay"),
            (timing(1e-3, 10.0, -1e-3), "--inject-delay"),
            (timing(1e-3, 1.0, 2.0), "--inject-delay"),
        ] {
            let err = t.check(&flags).unwrap_err();
            assert_eq!(err.key, flag, "{err}");
        }
        timing(1e-3, 10.0, 0.022).check(&flags).unwrap();
        let late_swap = TimingInputs {
            swap_at_s: Some(100.0),
            ..timing(1e-3, 1.0, 0.0)
        };
        assert_eq!(late_swap.check(&flags).unwrap_err().key, "--swap-at");
    }

    #[test]
    fn timeouts_and_run_ids() {
        assert!(timeout("--startup-timeout", f64::INFINITY, 0.1).is_err());
        assert!(timeout("--unresponsive-after", 1e30, 0.05).is_err());
        assert_eq!(
            timeout("--startup-timeout", 10.0, 0.1).unwrap().as_secs(),
            10
        );
        assert!(run_id("--run-id", "1234-abc_D").is_ok());
        for bad in ["", "a/b", "x y", &"a".repeat(65)] {
            assert!(run_id("--run-id", bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn quoted_input_is_one_short_line() {
        assert_eq!(one_line("abc\ndef"), "abc…");
        assert_eq!(one_line(&"x".repeat(200)).chars().count(), 81);
        assert_eq!(one_line("short"), "short");
    }
}
