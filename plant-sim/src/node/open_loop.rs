//! An open-loop run: no controller, the input follows a signal, every sample's states and
//! derivatives stream to trajectory.csv. The samples go through [`sampling::run`], the one
//! per-sample plant path, behind the `OpenLoop` seam.

use std::io::Write;

use crate::sampling::{self, Answer, End, PathOptions, PeriodEnd, PlantPath, Plants, Sample, Seam};
use crate::watchdog::{PlantCall, Watchdog};
use crate::Stepper;

/// Why an open-loop run stopped early.
#[derive(Debug, thiserror::Error)]
pub enum OpenLoopError {
    /// The plant refused a read or a step (the rows before it are on disk).
    #[error(transparent)]
    Step(#[from] crate::StepperError),
    /// The shared sample path ended the run for a reason of its own.
    #[error("the open-loop run ended early: {0}")]
    Ended(String),
    /// trajectory.csv could not be written.
    #[error("cannot write trajectory.csv: {0}")]
    Io(#[from] std::io::Error),
}

/// An open-loop run: no controller, the input follows `signal`; every sample's states and
/// derivatives stream to `csv` (header, then a row per sample, each flushed before the next
/// plant call, so a plant that hangs or crashes leaves every row before it). Returns the rows.
pub fn open_loop(
    plant: &mut dyn Stepper,
    signal: &dyn Fn(f64) -> f64,
    period_s: f64,
    duration_s: f64,
    watchdog: Option<&Watchdog>,
    csv: &mut dyn Write,
) -> Result<u64, OpenLoopError> {
    let names = plant.state_names();
    let mut columns = vec!["t".to_owned()];
    columns.extend(names.iter().cloned());
    columns.extend(names.iter().map(|s| format!("d_{s}")));
    columns.push("u".into());
    writeln!(csv, "{}", columns.join(","))?;
    let mut path = PlantPath::new(PathOptions::open_loop(period_s));
    let mut seam = OpenLoop {
        signal,
        watchdog,
        csv,
        rows: 0,
    };
    let steps = (duration_s / period_s).round() as u64;
    match sampling::run(&mut Plants::new(plant, None), &mut path, &mut seam, steps)? {
        End::Ran { .. } | End::Stopped { .. } => Ok(seam.rows),
        End::PlantFailed { error, .. } => Err(error.into()),
        // Neither is expected: the path judges no divergence here (`hil run --open-loop` judges
        // the rows), and no swap runs in an open loop.
        End::Diverged { message, .. } | End::SwapFailed { message, .. } => {
            Err(OpenLoopError::Ended(message))
        }
    }
}

/// The open-loop seam: the input is the signal at the row's time, held over the period (exactly
/// h); the row is t, the states, their derivatives and u.
struct OpenLoop<'a> {
    signal: &'a dyn Fn(f64) -> f64,
    watchdog: Option<&'a Watchdog>,
    csv: &'a mut dyn Write,
    rows: u64,
}

impl Seam for OpenLoop<'_> {
    type Error = std::io::Error;

    fn due(&mut self, _k: u64, _t: f64) -> std::io::Result<bool> {
        Ok(true)
    }

    fn input(&mut self, _k: u64, t: f64) -> Option<f64> {
        Some((self.signal)(t))
    }

    fn exchange(&mut self, _sample: &Sample<'_>) -> std::io::Result<Answer> {
        Ok(Answer::default())
    }

    fn record(&mut self, s: &Sample<'_>, _: &Answer, head: &[f64]) -> std::io::Result<()> {
        let row = head.iter().chain(s.xdot).chain(std::iter::once(&s.applied));
        for (i, &v) in row.enumerate() {
            if i > 0 {
                self.csv.write_all(b",")?;
            }
            crate::record::write_compact(&mut *self.csv, v)?;
        }
        self.csv.write_all(b"\n")?;
        self.csv.flush()?;
        self.rows += 1;
        Ok(())
    }

    fn period_end(&self, _k: u64, _t: f64, h: f64) -> PeriodEnd {
        PeriodEnd::After(h)
    }

    fn plant_call(&mut self, call: PlantCall, t: f64) {
        if let Some(w) = self.watchdog {
            w.enter(call, t);
        }
    }

    fn plant_returned(&mut self) {
        if let Some(w) = self.watchdog {
            w.leave();
        }
    }
}
