//! The Model Exchange calls FMI 2.0 and 3.0 share, over a [`ModelExchange`]: time, continuous
//! states, derivatives, nominals and event indicators. The event iteration's calls differ in
//! their flags and are in [`crate::fmi2`] and [`crate::fmi3`].

use std::ffi::c_void;

use crate::instance::{read_array, with, write_array, FmiStatus, Logger};
use crate::ModelExchange;

/// `fmi2SetTime` / `fmi3SetTime`: a finite time.
///
/// # Safety
/// The crate's contract: `c` a live handle or null.
pub unsafe fn set_time<M: ModelExchange, L: Logger>(c: *mut c_void, time: f64) -> FmiStatus {
    // SAFETY: the contract above.
    unsafe {
        with::<M, L>(c, |i| match time.is_finite() {
            true => i.run(|m| m.set_time(time)),
            false => i.status(Err(format!("time {time} is not finite"))),
        })
    }
}

/// `fmi2SetContinuousStates` / `fmi3SetContinuousStates`.
///
/// # Safety
/// The crate's contract: `c` a live handle or null; `x` null or valid for `n` reads.
pub unsafe fn set_states<M: ModelExchange, L: Logger>(
    c: *mut c_void,
    x: *const f64,
    n: usize,
) -> FmiStatus {
    // SAFETY: the contract above.
    let x = unsafe { read_array(x, n, M::STATES) };
    // SAFETY: the contract above.
    unsafe { with::<M, L>(c, |i| i.run(|m| m.set_states(x?))) }
}

/// Which array of the model [`get_array`] reads.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Array {
    /// The continuous states.
    States,
    /// Their derivatives.
    Derivatives,
    /// Their nominal values (1 each).
    Nominals,
    /// The event indicators.
    Indicators,
}

/// `fmi2GetContinuousStates`, `fmi2GetDerivatives`, `fmi2GetNominalsOfContinuousStates`,
/// `fmi2GetEventIndicators` and their FMI 3.0 twins: `array` into `out[..n]`.
///
/// # Safety
/// The crate's contract: `c` a live handle or null; `out` null or valid for `n` writes.
pub unsafe fn get_array<M: ModelExchange, L: Logger>(
    c: *mut c_void,
    array: Array,
    out: *mut f64,
    n: usize,
) -> FmiStatus {
    let expected = match array {
        Array::Indicators => M::INDICATORS,
        _ => M::STATES,
    };
    // SAFETY: the contract above.
    unsafe {
        with::<M, L>(c, |i| {
            let m = &i.slave;
            let written = write_array(out, n, expected, |out| match array {
                Array::States => m.states(out),
                Array::Derivatives => m.derivatives(out),
                Array::Nominals => out.fill(1.0),
                Array::Indicators => m.indicators(out),
            });
            i.status(written)
        })
    }
}

/// The array getters ([`get_array`]) of one version, each named for the array it reads.
#[macro_export]
#[doc(hidden)]
macro_rules! model_exchange_arrays {
    ($model:ty, $logger:ty: $($name:ident => $array:ident),*) => {$(
        #[doc = concat!("`", stringify!($name), "`.")]
        #[no_mangle]
        pub unsafe extern "C" fn $name(c: *mut c_void, out: *mut f64, n: usize) -> $crate::instance::FmiStatus {
            use $crate::model_exchange::{get_array, Array};
            // SAFETY: the FMI calling contract.
            unsafe { get_array::<$model, $logger>(c, Array::$array, out, n) }
        }
    )*};
}
