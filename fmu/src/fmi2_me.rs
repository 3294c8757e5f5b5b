//! The FMI 2.0 Model Exchange C ABI over [`crate::Instance`]: the importer integrates the
//! continuous states [θ, θ̇] with its own solver. The model has no events: no event indicators,
//! no time events, and every event iteration ends at once.
#![allow(non_snake_case, clippy::missing_safety_doc)]

use std::ffi::c_int;

use crate::fmi2::{component, with_component, Component, Status, ERROR, OK};

/// Continuous states (θ, θ̇).
const NX: usize = 2;

/// `fmi2EventInfo`.
#[repr(C)]
pub struct EventInfo {
    /// Another event iteration is needed.
    pub new_discrete_states_needed: c_int,
    /// The FMU asks to end the simulation.
    pub terminate_simulation: c_int,
    /// The nominals of the states changed.
    pub nominals_of_continuous_states_changed: c_int,
    /// The states changed in the event.
    pub values_of_continuous_states_changed: c_int,
    /// `next_event_time` holds a time event.
    pub next_event_time_defined: c_int,
    /// The next time event, s.
    pub next_event_time: f64,
}

/// `nx` must be the model's state count; `ptr` not null.
fn dimension_ok<T>(ptr: *const T, n: usize, expected: usize) -> bool {
    !ptr.is_null() && n == expected
}

/// Copies `values` to the importer's array `out` of `n` entries (fmi2Error unless n = 2).
unsafe fn write_states(out: *mut f64, n: usize, values: [f64; NX]) -> Status {
    if !dimension_ok(out, n, NX) {
        return ERROR;
    }
    // SAFETY: the importer passes room for n = 2 values.
    unsafe { std::ptr::copy_nonoverlapping(values.as_ptr(), out, NX) };
    OK
}

#[no_mangle]
/// FMI 2.0 `fmi2SetTime`.
pub unsafe extern "C" fn fmi2SetTime(c: Component, time: f64) -> Status {
    with_component!(c, f => {
        if !time.is_finite() {
            return ERROR;
        }
        f.instance.time = time;
        OK
    })
}

#[no_mangle]
/// FMI 2.0 `fmi2SetContinuousStates`: [θ, θ̇].
pub unsafe extern "C" fn fmi2SetContinuousStates(c: Component, x: *const f64, nx: usize) -> Status {
    with_component!(c, f => {
        if !dimension_ok(x, nx, NX) {
            return ERROR;
        }
        // SAFETY: the importer passes nx = 2 values.
        let x = unsafe { [*x, *x.add(1)] };
        match f.instance.set_continuous_states(x) {
            Ok(()) => OK,
            Err(_) => ERROR,
        }
    })
}

#[no_mangle]
/// FMI 2.0 `fmi2GetContinuousStates`: [θ, θ̇].
pub unsafe extern "C" fn fmi2GetContinuousStates(c: Component, x: *mut f64, nx: usize) -> Status {
    with_component!(c, f => unsafe { write_states(x, nx, f.instance.continuous_states()) })
}

#[no_mangle]
/// FMI 2.0 `fmi2GetDerivatives`: [θ̇, θ̈].
pub unsafe extern "C" fn fmi2GetDerivatives(c: Component, dx: *mut f64, nx: usize) -> Status {
    with_component!(c, f => unsafe { write_states(dx, nx, f.instance.state_derivatives()) })
}

#[no_mangle]
/// FMI 2.0 `fmi2GetNominalsOfContinuousStates`: 1 for both.
pub unsafe extern "C" fn fmi2GetNominalsOfContinuousStates(
    c: Component,
    nominals: *mut f64,
    nx: usize,
) -> Status {
    with_component!(c, _f => unsafe { write_states(nominals, nx, [1.0; NX]) })
}

#[no_mangle]
/// FMI 2.0 `fmi2GetEventIndicators`: the model has none.
pub unsafe extern "C" fn fmi2GetEventIndicators(c: Component, _z: *mut f64, ni: usize) -> Status {
    with_component!(c, _f => if ni == 0 { OK } else { ERROR })
}

#[no_mangle]
/// FMI 2.0 `fmi2EnterEventMode`.
pub unsafe extern "C" fn fmi2EnterEventMode(c: Component) -> Status {
    with_component!(c, _f => OK)
}

#[no_mangle]
/// FMI 2.0 `fmi2NewDiscreteStates`: nothing discrete; the iteration ends, no time event.
pub unsafe extern "C" fn fmi2NewDiscreteStates(c: Component, info: *mut EventInfo) -> Status {
    with_component!(c, _f => {
        // SAFETY: the importer passes its fmi2EventInfo, or null.
        match unsafe { info.as_mut() } {
            Some(info) => {
                *info = EventInfo {
                    new_discrete_states_needed: 0,
                    terminate_simulation: 0,
                    nominals_of_continuous_states_changed: 0,
                    values_of_continuous_states_changed: 0,
                    next_event_time_defined: 0,
                    next_event_time: 0.0,
                };
                OK
            }
            None => ERROR,
        }
    })
}

#[no_mangle]
/// FMI 2.0 `fmi2EnterContinuousTimeMode`.
pub unsafe extern "C" fn fmi2EnterContinuousTimeMode(c: Component) -> Status {
    with_component!(c, _f => OK)
}

#[no_mangle]
/// FMI 2.0 `fmi2CompletedIntegratorStep`: no step event, no request to end.
pub unsafe extern "C" fn fmi2CompletedIntegratorStep(
    c: Component,
    _no_set_prior: c_int,
    enter_event_mode: *mut c_int,
    terminate: *mut c_int,
) -> Status {
    with_component!(c, _f => {
        if enter_event_mode.is_null() || terminate.is_null() {
            return ERROR;
        }
        // SAFETY: both point at the importer's fmi2Booleans.
        unsafe {
            *enter_event_mode = 0;
            *terminate = 0;
        }
        OK
    })
}
