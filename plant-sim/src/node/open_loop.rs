//! An open-loop run: no controller, the input follows a signal, every sample's states and
//! derivatives stream to trajectory.csv.

use std::io::Write;

use crate::{Stepper, MAX_STATES};

/// Why an open-loop run stopped early.
#[derive(Debug, thiserror::Error)]
pub enum OpenLoopError {
    /// The plant refused a read or a step (the rows before it are on disk).
    #[error(transparent)]
    Step(#[from] crate::StepError),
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
    watchdog: Option<&crate::watchdog::Watchdog>,
    csv: &mut dyn Write,
) -> Result<u64, OpenLoopError> {
    use crate::watchdog::PlantCall;
    let enter = |call: PlantCall, t: f64| watchdog.inspect(|w| w.enter(call, t));
    let leave = || watchdog.inspect(|w| w.leave());
    let n = plant.states();
    let names = plant.state_names();
    let mut columns = vec!["t".to_owned()];
    columns.extend(names.iter().cloned());
    columns.extend(names.iter().map(|s| format!("d_{s}")));
    columns.push("u".into());
    writeln!(csv, "{}", columns.join(","))?;
    let steps = (duration_s / period_s).round() as u64;
    let (mut x, mut xdot) = ([0.0; MAX_STATES], [0.0; MAX_STATES]);
    for k in 0..=steps {
        let t = k as f64 * period_s;
        let u = signal(t);
        // u(t) first: an output with direct feedthrough, and a finite difference over it, are
        // read with the row's input applied, the state column from the same reading.
        enter(PlantCall::Read, t);
        let read = plant
            .read_derivatives(t, u, &mut xdot[..n])
            .and_then(|()| plant.read_state(&mut x[..n]));
        leave();
        read?;
        let row = std::iter::once(t)
            .chain(x[..n].iter().copied())
            .chain(xdot[..n].iter().copied())
            .chain(std::iter::once(u));
        for (i, v) in row.enumerate() {
            if i > 0 {
                csv.write_all(b",")?;
            }
            crate::record::write_compact(csv, v)?;
        }
        csv.write_all(b"\n")?;
        csv.flush()?;
        if k < steps {
            enter(PlantCall::Step, t);
            let stepped = plant.step(t, period_s, u);
            leave();
            stepped?;
        }
    }
    Ok(steps + 1)
}
