//! The FMI 3.0 Model Exchange C ABI over [`crate::Instance`]: the importer integrates the
//! continuous states [θ, θ̇] with its own solver. Events: three event indicators for the end
//! stops (state events), and the test-only FMU's kick (a time event).
#![allow(non_snake_case)]

use std::ffi::{c_char, c_void};
use std::ptr;

use crate::fmi3::{checked, instance, with_instance, Log, Status, ERROR, OK};
use crate::model::INDICATORS;
use crate::state_arrays::{self, NX};

/// `status` of a state-array copy: OK, or Error for a wrong size or null array.
fn copied(ok: bool) -> Status {
    if ok {
        OK
    } else {
        ERROR
    }
}

/// Writes `value` through the importer's pointer, if it is not null.
unsafe fn put<T>(out: *mut T, value: T) {
    // SAFETY: null or a pointer to the importer's variable.
    if let Some(out) = unsafe { out.as_mut() } {
        *out = value;
    }
}

#[no_mangle]
/// FMI 3.0 `fmi3InstantiateModelExchange`, after checking the instantiation token.
///
/// # Safety
/// The FMI 3.0 calling contract: the instance is null or one this FMU returned and
/// has not freed; every pointer argument is null or valid for the count it comes with.
pub unsafe extern "C" fn fmi3InstantiateModelExchange(
    name: *const c_char,
    token: *const c_char,
    _resources: *const c_char,
    _visible: bool,
    _logging: bool,
    environment: *mut c_void,
    log: Log,
) -> *mut c_void {
    // SAFETY: the instantiate arguments as FMI 3.0 defines them; `checked` reads each only after its null check.
    match unsafe { checked(name, token, environment, log) } {
        Some(fmu) => Box::into_raw(Box::new(fmu)) as *mut c_void,
        None => ptr::null_mut(),
    }
}

#[no_mangle]
/// FMI 3.0 `fmi3SetTime`.
///
/// # Safety
/// The FMI 3.0 calling contract: the instance is null or one this FMU returned and
/// has not freed; every pointer argument is null or valid for the count it comes with.
pub unsafe extern "C" fn fmi3SetTime(c: *mut c_void, time: f64) -> Status {
    with_instance!(c, f => {
        if !time.is_finite() {
            return ERROR;
        }
        f.instance.time = time;
        OK
    })
}

#[no_mangle]
/// FMI 3.0 `fmi3SetContinuousStates`: [θ, θ̇].
///
/// # Safety
/// The FMI 3.0 calling contract: the instance is null or one this FMU returned and
/// has not freed; every pointer argument is null or valid for the count it comes with.
pub unsafe extern "C" fn fmi3SetContinuousStates(
    c: *mut c_void,
    x: *const f64,
    nx: usize,
) -> Status {
    with_instance!(c, f => {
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
/// FMI 3.0 `fmi3GetContinuousStates`: [θ, θ̇].
///
/// # Safety
/// The FMI 3.0 calling contract: the instance is null or one this FMU returned and
/// has not freed; every pointer argument is null or valid for the count it comes with.
pub unsafe extern "C" fn fmi3GetContinuousStates(c: *mut c_void, x: *mut f64, nx: usize) -> Status {
    // SAFETY: the array is null or holds the count of values FMI says; state_arrays checks null and the count.
    with_instance!(c, f => copied(unsafe { state_arrays::write(x, nx, f.instance.continuous_states()) }))
}

#[no_mangle]
/// FMI 3.0 `fmi3GetContinuousStateDerivatives`: [θ̇, θ̈].
///
/// # Safety
/// The FMI 3.0 calling contract: the instance is null or one this FMU returned and
/// has not freed; every pointer argument is null or valid for the count it comes with.
pub unsafe extern "C" fn fmi3GetContinuousStateDerivatives(
    c: *mut c_void,
    dx: *mut f64,
    nx: usize,
) -> Status {
    // SAFETY: the array is null or holds the count of values FMI says; state_arrays checks null and the count.
    with_instance!(c, f => copied(unsafe { state_arrays::write(dx, nx, f.instance.state_derivatives()) }))
}

#[no_mangle]
/// FMI 3.0 `fmi3GetNominalsOfContinuousStates`: 1 for both.
///
/// # Safety
/// The FMI 3.0 calling contract: the instance is null or one this FMU returned and
/// has not freed; every pointer argument is null or valid for the count it comes with.
pub unsafe extern "C" fn fmi3GetNominalsOfContinuousStates(
    c: *mut c_void,
    nominals: *mut f64,
    nx: usize,
) -> Status {
    // SAFETY: the array is null or holds the count of values FMI says; state_arrays checks null and the count.
    with_instance!(c, _f => copied(unsafe { state_arrays::write(nominals, nx, [1.0; NX]) }))
}

#[no_mangle]
/// FMI 3.0 `fmi3GetNumberOfContinuousStates`: 2.
///
/// # Safety
/// The FMI 3.0 calling contract: the instance is null or one this FMU returned and
/// has not freed; every pointer argument is null or valid for the count it comes with.
pub unsafe extern "C" fn fmi3GetNumberOfContinuousStates(c: *mut c_void, n: *mut usize) -> Status {
    with_instance!(c, _f => {
        // SAFETY: `n` is null or the host's out-parameter; `put` checks null.
        unsafe { put(n, NX) };
        OK
    })
}

#[no_mangle]
/// FMI 3.0 `fmi3GetNumberOfEventIndicators`: the end stops' three.
///
/// # Safety
/// The FMI 3.0 calling contract: the instance is null or one this FMU returned and
/// has not freed; every pointer argument is null or valid for the count it comes with.
pub unsafe extern "C" fn fmi3GetNumberOfEventIndicators(c: *mut c_void, n: *mut usize) -> Status {
    with_instance!(c, _f => {
        // SAFETY: `n` is null or the host's out-parameter; `put` checks null.
        unsafe { put(n, INDICATORS.len()) };
        OK
    })
}

#[no_mangle]
/// FMI 3.0 `fmi3GetEventIndicators`: the end stops' three.
///
/// # Safety
/// The FMI 3.0 calling contract: the instance is null or one this FMU returned and
/// has not freed; every pointer argument is null or valid for the count it comes with.
pub unsafe extern "C" fn fmi3GetEventIndicators(c: *mut c_void, z: *mut f64, n: usize) -> Status {
    // SAFETY: the array is null or holds the count of values FMI says; state_arrays checks null and the count.
    with_instance!(c, f => copied(unsafe { state_arrays::write(z, n, f.instance.event_indicators()) }))
}

#[no_mangle]
/// FMI 3.0 `fmi3UpdateDiscreteStates`: the event at the current time and state (a rebound, a
/// hold or release at a stop, the kick); one round always ends the iteration.
///
/// # Safety
/// The FMI 3.0 calling contract: the instance is null or one this FMU returned and
/// has not freed; every pointer argument is null or valid for the count it comes with.
pub unsafe extern "C" fn fmi3UpdateDiscreteStates(
    c: *mut c_void,
    update_needed: *mut bool,
    terminate: *mut bool,
    nominals_changed: *mut bool,
    values_changed: *mut bool,
    next_time_defined: *mut bool,
    next_time: *mut f64,
) -> Status {
    with_instance!(c, f => {
        let changed = f.instance.update_discrete_states();
        let next = f.instance.next_time_event();
        // SAFETY: the host's out-parameters, each null or valid for one write; `put` checks null.
        unsafe {
            put(update_needed, false);
            put(terminate, false);
            put(nominals_changed, false);
            put(values_changed, changed);
            put(next_time_defined, next.is_some());
            put(next_time, next.unwrap_or(0.0));
        }
        OK
    })
}

#[no_mangle]
/// FMI 3.0 `fmi3EnterContinuousTimeMode`.
///
/// # Safety
/// The FMI 3.0 calling contract: the instance is null or one this FMU returned and
/// has not freed; every pointer argument is null or valid for the count it comes with.
pub unsafe extern "C" fn fmi3EnterContinuousTimeMode(c: *mut c_void) -> Status {
    with_instance!(c, _f => OK)
}

#[no_mangle]
/// FMI 3.0 `fmi3CompletedIntegratorStep`: no step event, no request to end.
///
/// # Safety
/// The FMI 3.0 calling contract: the instance is null or one this FMU returned and
/// has not freed; every pointer argument is null or valid for the count it comes with.
pub unsafe extern "C" fn fmi3CompletedIntegratorStep(
    c: *mut c_void,
    _no_set_prior: bool,
    enter_event_mode: *mut bool,
    terminate: *mut bool,
) -> Status {
    with_instance!(c, _f => {
        // SAFETY: the host's out-parameters, each null or valid for one write; `put` checks null.
        unsafe {
            put(enter_event_mode, false);
            put(terminate, false);
        }
        OK
    })
}
