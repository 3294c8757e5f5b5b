//! The FMI 2.0 Model Exchange C ABI over [`crate::Instance`]: the importer integrates the
//! continuous states [θ, θ̇] with its own solver. Events: three event indicators for the end
//! stops (state events), and the test-only FMU's kick (a time event).
#![allow(non_snake_case)]

use std::ffi::c_int;

use crate::fmi2::{component, with_component, Component, Status, ERROR, OK};
use crate::state_arrays::{self, NX};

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

/// `status` of a state-array copy: OK, or Error for a wrong size or null array.
fn copied(ok: bool) -> Status {
    if ok {
        OK
    } else {
        ERROR
    }
}

#[no_mangle]
/// FMI 2.0 `fmi2SetTime`.
///
/// # Safety
/// The FMI 2.0 calling contract: the instance is null or one this FMU returned and
/// has not freed; every pointer argument is null or valid for the count it comes with.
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
///
/// # Safety
/// The FMI 2.0 calling contract: the instance is null or one this FMU returned and
/// has not freed; every pointer argument is null or valid for the count it comes with.
pub unsafe extern "C" fn fmi2SetContinuousStates(c: Component, x: *const f64, nx: usize) -> Status {
    with_component!(c, f => {
        // SAFETY: the array is null or holds the count of values FMI says; state_arrays checks null and the count.
        let Some(x) = (unsafe { state_arrays::read(x, nx) }) else {
            return ERROR;
        };
        match f.instance.set_continuous_states(x) {
            Ok(()) => OK,
            Err(_) => ERROR,
        }
    })
}

#[no_mangle]
/// FMI 2.0 `fmi2GetContinuousStates`: [θ, θ̇].
///
/// # Safety
/// The FMI 2.0 calling contract: the instance is null or one this FMU returned and
/// has not freed; every pointer argument is null or valid for the count it comes with.
pub unsafe extern "C" fn fmi2GetContinuousStates(c: Component, x: *mut f64, nx: usize) -> Status {
    // SAFETY: the array is null or holds the count of values FMI says; state_arrays checks null and the count.
    with_component!(c, f => copied(unsafe { state_arrays::write(x, nx, f.instance.continuous_states()) }))
}

#[no_mangle]
/// FMI 2.0 `fmi2GetDerivatives`: [θ̇, θ̈].
///
/// # Safety
/// The FMI 2.0 calling contract: the instance is null or one this FMU returned and
/// has not freed; every pointer argument is null or valid for the count it comes with.
pub unsafe extern "C" fn fmi2GetDerivatives(c: Component, dx: *mut f64, nx: usize) -> Status {
    // SAFETY: the array is null or holds the count of values FMI says; state_arrays checks null and the count.
    with_component!(c, f => copied(unsafe { state_arrays::write(dx, nx, f.instance.state_derivatives()) }))
}

#[no_mangle]
/// FMI 2.0 `fmi2GetNominalsOfContinuousStates`: 1 for both.
///
/// # Safety
/// The FMI 2.0 calling contract: the instance is null or one this FMU returned and
/// has not freed; every pointer argument is null or valid for the count it comes with.
pub unsafe extern "C" fn fmi2GetNominalsOfContinuousStates(
    c: Component,
    nominals: *mut f64,
    nx: usize,
) -> Status {
    // SAFETY: the array is null or holds the count of values FMI says; state_arrays checks null and the count.
    with_component!(c, _f => copied(unsafe { state_arrays::write(nominals, nx, [1.0; NX]) }))
}

#[no_mangle]
/// FMI 2.0 `fmi2GetEventIndicators`: the end stops' three.
///
/// # Safety
/// The FMI 2.0 calling contract: the instance is null or one this FMU returned and
/// has not freed; every pointer argument is null or valid for the count it comes with.
pub unsafe extern "C" fn fmi2GetEventIndicators(c: Component, z: *mut f64, ni: usize) -> Status {
    // SAFETY: the array is null or holds the count of values FMI says; state_arrays checks null and the count.
    with_component!(c, f => copied(unsafe { state_arrays::write(z, ni, f.instance.event_indicators()) }))
}

#[no_mangle]
/// FMI 2.0 `fmi2EnterEventMode`.
///
/// # Safety
/// The FMI 2.0 calling contract: the instance is null or one this FMU returned and
/// has not freed; every pointer argument is null or valid for the count it comes with.
pub unsafe extern "C" fn fmi2EnterEventMode(c: Component) -> Status {
    with_component!(c, _f => OK)
}

#[no_mangle]
/// FMI 2.0 `fmi2NewDiscreteStates`: the event at the current time and state (a rebound, a
/// hold or release at a stop, the kick); one round always ends the iteration.
///
/// # Safety
/// The FMI 2.0 calling contract: the instance is null or one this FMU returned and
/// has not freed; every pointer argument is null or valid for the count it comes with.
pub unsafe extern "C" fn fmi2NewDiscreteStates(c: Component, info: *mut EventInfo) -> Status {
    with_component!(c, f => {
        // SAFETY: the importer passes its fmi2EventInfo, or null.
        let Some(info) = (unsafe { info.as_mut() }) else {
            return ERROR;
        };
        let changed = f.instance.update_discrete_states();
        let next = f.instance.next_time_event();
        *info = EventInfo {
            new_discrete_states_needed: 0,
            terminate_simulation: 0,
            nominals_of_continuous_states_changed: 0,
            values_of_continuous_states_changed: c_int::from(changed),
            next_event_time_defined: c_int::from(next.is_some()),
            next_event_time: next.unwrap_or(0.0),
        };
        OK
    })
}

#[no_mangle]
/// FMI 2.0 `fmi2EnterContinuousTimeMode`.
///
/// # Safety
/// The FMI 2.0 calling contract: the instance is null or one this FMU returned and
/// has not freed; every pointer argument is null or valid for the count it comes with.
pub unsafe extern "C" fn fmi2EnterContinuousTimeMode(c: Component) -> Status {
    with_component!(c, _f => OK)
}

#[no_mangle]
/// FMI 2.0 `fmi2CompletedIntegratorStep`: no step event, no request to end.
///
/// # Safety
/// The FMI 2.0 calling contract: the instance is null or one this FMU returned and
/// has not freed; every pointer argument is null or valid for the count it comes with.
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
