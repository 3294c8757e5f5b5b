//! The FMI 3.0 C ABI over [`Instance`]: common and Co-Simulation functions (no event mode,
//! Float64 variables only); Model Exchange's are in [`crate::fmi3_me`].
#![allow(non_snake_case)]

use std::ffi::{c_char, c_int, c_void, CStr, CString};
use std::ptr;

use crate::model::{Instance, Phase, Snapshot};
use crate::snapshot;
use crate::xml;

/// `fmi3Status`.
pub type Status = c_int;
/// `fmi3OK`.
pub const OK: Status = 0;
/// `fmi3Discard`.
pub const DISCARD: Status = 2;
/// `fmi3Error`.
pub const ERROR: Status = 3;

/// `fmi3LogMessageCallback`.
pub(crate) type Log =
    Option<unsafe extern "C" fn(*mut c_void, Status, *const c_char, *const c_char)>;

/// An instance with the environment's logger.
pub struct Fmi3 {
    /// The model behind the handle.
    pub instance: Instance,
    log: Log,
    environment: *mut c_void,
}

impl Fmi3 {
    /// Runs `call` on the model instance: OK, or `failed` with the error logged.
    fn call<E: std::fmt::Display>(
        &mut self,
        failed: Status,
        call: impl FnOnce(&mut Instance) -> Result<(), E>,
    ) -> Status {
        match call(&mut self.instance) {
            Ok(()) => OK,
            Err(e) => {
                self.log(failed, &e.to_string());
                failed
            }
        }
    }

    fn log(&self, status: Status, message: &str) {
        if let Some(log) = self.log {
            let text = CString::new(message).unwrap_or_default();
            // SAFETY: the environment's callback, with NUL-terminated strings.
            unsafe {
                log(
                    self.environment,
                    status,
                    c"logStatusError".as_ptr(),
                    text.as_ptr(),
                )
            };
        }
    }
}

pub(crate) unsafe fn instance<'a>(c: *mut c_void) -> Option<&'a mut Fmi3> {
    // SAFETY: null or a pointer fmi3InstantiateCoSimulation/ModelExchange returned.
    unsafe { (c as *mut Fmi3).as_mut() }
}

/// Runs `$body` with the instance behind `$c`, or returns fmi3Error for a null handle.
macro_rules! with_instance {
    ($c:expr, $f:ident => $body:expr) => {
        // SAFETY: the FMI contract: `$c` is null or the handle fmi3Instantiate* returned, not yet freed.
        match unsafe { instance($c) } {
            Some($f) => $body,
            None => ERROR,
        }
    };
}
pub(crate) use with_instance;

#[no_mangle]
/// FMI 3.0 `fmi3GetVersion`: "3.0".
pub extern "C" fn fmi3GetVersion() -> *const c_char {
    c"3.0".as_ptr()
}

#[no_mangle]
/// FMI 3.0 `fmi3SetDebugLogging`: accepted, nothing to filter.
///
/// # Safety
/// The FMI 3.0 calling contract: the instance is null or one this FMU returned and
/// has not freed; every pointer argument is null or valid for the count it comes with.
pub unsafe extern "C" fn fmi3SetDebugLogging(
    c: *mut c_void,
    _on: bool,
    _n: usize,
    _categories: *const *const c_char,
) -> Status {
    with_instance!(c, _f => OK)
}

#[no_mangle]
/// FMI 3.0 `fmi3InstantiateCoSimulation`, after checking the instantiation token.
///
/// # Safety
/// The FMI 3.0 calling contract: the instance is null or one this FMU returned and
/// has not freed; every pointer argument is null or valid for the count it comes with.
pub unsafe extern "C" fn fmi3InstantiateCoSimulation(
    name: *const c_char,
    token: *const c_char,
    _resources: *const c_char,
    _visible: bool,
    _logging: bool,
    event_mode_used: bool,
    _early_return: bool,
    _required: *const u32,
    _n_required: usize,
    environment: *mut c_void,
    log: Log,
    _intermediate: *mut c_void,
) -> *mut c_void {
    // SAFETY: the instantiate arguments as FMI 3.0 defines them; `checked` reads each only after its null check.
    let Some(fmu) = (unsafe { checked(name, token, environment, log) }) else {
        return ptr::null_mut();
    };
    if event_mode_used {
        fmu.log(
            ERROR,
            "this FMU has no event mode in Co-Simulation (hasEventMode=false)",
        );
        return ptr::null_mut();
    }
    Box::into_raw(Box::new(fmu)) as *mut c_void
}

/// A new instance named `name`, if `token` is this binary's (else logged and None).
pub(crate) unsafe fn checked(
    name: *const c_char,
    token: *const c_char,
    environment: *mut c_void,
    log: Log,
) -> Option<Fmi3> {
    let text = |p: *const c_char, default: &str| {
        if p.is_null() {
            default.to_owned()
        } else {
            // SAFETY: the importer passes NUL-terminated strings.
            unsafe { CStr::from_ptr(p) }.to_string_lossy().into_owned()
        }
    };
    let fmu = Fmi3 {
        instance: Instance::new(&text(name, "pendulum")),
        log,
        environment,
    };
    let given = text(token, "");
    if given != xml::token() {
        fmu.log(
            ERROR,
            &format!(
                "instantiation token {given} does not match this binary's {}",
                xml::token()
            ),
        );
        return None;
    }
    Some(fmu)
}

#[no_mangle]
/// FMI 3.0 `fmi3FreeInstance`.
///
/// # Safety
/// The FMI 3.0 calling contract: the instance is null or one this FMU returned and
/// has not freed; every pointer argument is null or valid for the count it comes with.
pub unsafe extern "C" fn fmi3FreeInstance(c: *mut c_void) {
    if !c.is_null() {
        // SAFETY: created by Box::into_raw above.
        drop(unsafe { Box::from_raw(c as *mut Fmi3) });
    }
}

#[no_mangle]
/// FMI 3.0 `fmi3EnterInitializationMode`: the start time.
///
/// # Safety
/// The FMI 3.0 calling contract: the instance is null or one this FMU returned and
/// has not freed; every pointer argument is null or valid for the count it comes with.
pub unsafe extern "C" fn fmi3EnterInitializationMode(
    c: *mut c_void,
    _tol_defined: bool,
    _tol: f64,
    start: f64,
    _stop_defined: bool,
    _stop: f64,
) -> Status {
    with_instance!(c, f => {
        f.instance.enter_initialization(start);
        OK
    })
}

#[no_mangle]
/// FMI 3.0 `fmi3ExitInitializationMode`: the start values become the state.
///
/// # Safety
/// The FMI 3.0 calling contract: the instance is null or one this FMU returned and
/// has not freed; every pointer argument is null or valid for the count it comes with.
pub unsafe extern "C" fn fmi3ExitInitializationMode(c: *mut c_void) -> Status {
    with_instance!(c, f => {
        f.call(ERROR, |i| i.exit_initialization())
    })
}

#[no_mangle]
/// FMI 3.0 `fmi3EnterStepMode`.
///
/// # Safety
/// The FMI 3.0 calling contract: the instance is null or one this FMU returned and
/// has not freed; every pointer argument is null or valid for the count it comes with.
pub unsafe extern "C" fn fmi3EnterStepMode(c: *mut c_void) -> Status {
    with_instance!(c, _f => OK)
}

#[no_mangle]
/// FMI 3.0 `fmi3EnterEventMode`: the model has no events; Model Exchange's event iteration ends
/// at once ([`crate::fmi3_me`]).
///
/// # Safety
/// The FMI 3.0 calling contract: the instance is null or one this FMU returned and
/// has not freed; every pointer argument is null or valid for the count it comes with.
pub unsafe extern "C" fn fmi3EnterEventMode(c: *mut c_void) -> Status {
    with_instance!(c, _f => OK)
}

#[no_mangle]
/// FMI 3.0 `fmi3Terminate`.
///
/// # Safety
/// The FMI 3.0 calling contract: the instance is null or one this FMU returned and
/// has not freed; every pointer argument is null or valid for the count it comes with.
pub unsafe extern "C" fn fmi3Terminate(c: *mut c_void) -> Status {
    with_instance!(c, f => {
        f.instance.phase = Phase::Terminated;
        OK
    })
}

#[no_mangle]
/// FMI 3.0 `fmi3Reset`.
///
/// # Safety
/// The FMI 3.0 calling contract: the instance is null or one this FMU returned and
/// has not freed; every pointer argument is null or valid for the count it comes with.
pub unsafe extern "C" fn fmi3Reset(c: *mut c_void) -> Status {
    with_instance!(c, f => {
        f.instance.reset();
        OK
    })
}

#[no_mangle]
/// FMI 3.0 `fmi3GetFloat64`, by value reference.
///
/// # Safety
/// The FMI 3.0 calling contract: the instance is null or one this FMU returned and
/// has not freed; every pointer argument is null or valid for the count it comes with.
pub unsafe extern "C" fn fmi3GetFloat64(
    c: *mut c_void,
    vr: *const u32,
    nvr: usize,
    values: *mut f64,
    n_values: usize,
) -> Status {
    with_instance!(c, f => {
        if nvr == 0 {
            return OK;
        }
        if n_values < nvr {
            return ERROR;
        }
        // SAFETY: arrays of the given lengths.
        let (vr, values) = unsafe { (std::slice::from_raw_parts(vr, nvr), std::slice::from_raw_parts_mut(values, nvr)) };
        f.call(ERROR, |i| i.get_many(vr, values))
    })
}

#[no_mangle]
/// FMI 3.0 `fmi3SetFloat64`: inputs and parameters.
///
/// # Safety
/// The FMI 3.0 calling contract: the instance is null or one this FMU returned and
/// has not freed; every pointer argument is null or valid for the count it comes with.
pub unsafe extern "C" fn fmi3SetFloat64(
    c: *mut c_void,
    vr: *const u32,
    nvr: usize,
    values: *const f64,
    n_values: usize,
) -> Status {
    with_instance!(c, f => {
        if nvr == 0 {
            return OK;
        }
        if n_values < nvr {
            return ERROR;
        }
        // SAFETY: arrays of the given lengths.
        let (vr, values) = unsafe { (std::slice::from_raw_parts(vr, nvr), std::slice::from_raw_parts(values, nvr)) };
        f.call(ERROR, |i| i.set_many(vr, values))
    })
}

#[no_mangle]
/// FMI 3.0 `fmi3DoStep`: RK4 over the communication step.
///
/// # Safety
/// The FMI 3.0 calling contract: the instance is null or one this FMU returned and
/// has not freed; every pointer argument is null or valid for the count it comes with.
pub unsafe extern "C" fn fmi3DoStep(
    c: *mut c_void,
    current: f64,
    h: f64,
    _no_prior: bool,
    event_handling_needed: *mut bool,
    terminate: *mut bool,
    early_return: *mut bool,
    last_successful_time: *mut f64,
) -> Status {
    with_instance!(c, f => {
        let status = f.call(DISCARD, |i| i.do_step(current, h));
        // SAFETY: out-parameters from the importer, each null or valid.
        unsafe {
            for flag in [event_handling_needed, terminate, early_return] {
                if let Some(flag) = flag.as_mut() {
                    *flag = false;
                }
            }
            if let Some(t) = last_successful_time.as_mut() {
                *t = f.instance.time;
            }
        }
        status
    })
}

#[no_mangle]
/// FMI 3.0 `fmi3GetFMUState`.
///
/// # Safety
/// The FMI 3.0 calling contract: the instance is null or one this FMU returned and
/// has not freed; every pointer argument is null or valid for the count it comes with.
pub unsafe extern "C" fn fmi3GetFMUState(c: *mut c_void, state: *mut *mut c_void) -> Status {
    // SAFETY: `state` is the host's out-parameter for the FMU state; snapshot::get checks it for null.
    with_instance!(c, f => if unsafe { snapshot::get(&f.instance, state) } { OK } else { ERROR })
}

#[no_mangle]
/// FMI 3.0 `fmi3SetFMUState`.
///
/// # Safety
/// The FMI 3.0 calling contract: the instance is null or one this FMU returned and
/// has not freed; every pointer argument is null or valid for the count it comes with.
pub unsafe extern "C" fn fmi3SetFMUState(c: *mut c_void, state: *mut c_void) -> Status {
    // SAFETY: `state` is null or a state this FMU's get or deserialize made; snapshot::set checks null.
    with_instance!(c, f => if unsafe { snapshot::set(&mut f.instance, state) } { OK } else { ERROR })
}

#[no_mangle]
/// FMI 3.0 `fmi3FreeFMUState`.
///
/// # Safety
/// The FMI 3.0 calling contract: the instance is null or one this FMU returned and
/// has not freed; every pointer argument is null or valid for the count it comes with.
pub unsafe extern "C" fn fmi3FreeFMUState(c: *mut c_void, state: *mut *mut c_void) -> Status {
    with_instance!(c, _f => {
        // SAFETY: `state` is null or points to a state this FMU made and has not freed.
        unsafe { snapshot::free(state) };
        OK
    })
}

#[no_mangle]
/// FMI 3.0 `fmi3SerializedFMUStateSize`.
///
/// # Safety
/// The FMI 3.0 calling contract: the instance is null or one this FMU returned and
/// has not freed; every pointer argument is null or valid for the count it comes with.
pub unsafe extern "C" fn fmi3SerializedFMUStateSize(
    c: *mut c_void,
    _state: *mut c_void,
    size: *mut usize,
) -> Status {
    // SAFETY: `size` is null or the host's size_t out-parameter.
    with_instance!(c, _f => match unsafe { size.as_mut() } {
        Some(size) => {
            *size = Snapshot::BYTES;
            OK
        }
        None => ERROR,
    })
}

#[no_mangle]
/// FMI 3.0 `fmi3SerializeFMUState`.
///
/// # Safety
/// The FMI 3.0 calling contract: the instance is null or one this FMU returned and
/// has not freed; every pointer argument is null or valid for the count it comes with.
pub unsafe extern "C" fn fmi3SerializeFMUState(
    c: *mut c_void,
    state: *mut c_void,
    bytes: *mut u8,
    size: usize,
) -> Status {
    // SAFETY: `bytes` holds `size` bytes, as the host gave them; snapshot::serialize checks null and the size.
    with_instance!(c, _f => if unsafe { snapshot::serialize(state, bytes, size) } { OK } else { ERROR })
}

#[no_mangle]
/// FMI 3.0 `fmi3DeserializeFMUState`.
///
/// # Safety
/// The FMI 3.0 calling contract: the instance is null or one this FMU returned and
/// has not freed; every pointer argument is null or valid for the count it comes with.
pub unsafe extern "C" fn fmi3DeserializeFMUState(
    c: *mut c_void,
    bytes: *const u8,
    size: usize,
    state: *mut *mut c_void,
) -> Status {
    // SAFETY: `bytes` holds `size` bytes, as the host gave them; snapshot::deserialize checks null and the size.
    with_instance!(c, f => if unsafe { snapshot::deserialize(bytes, size, state) } {
        OK
    } else {
        f.log(ERROR, "serialized FMU state has the wrong size or content");
        ERROR
    })
}

/// The Float32 calls: the public FMU has no Float32 variables (refused unless empty); the
/// test-only FMU (`cfg(fault_injection)`) answers for any of its variables, converted, so a test
/// can declare some of them Float32 in its modelDescription.
fn float32_allowed(f: &Fmi3, call: &str, nvr: usize, n_values: usize) -> bool {
    if cfg!(fault_injection) && n_values >= nvr {
        return true;
    }
    f.log(
        ERROR,
        &format!("{call}: the FMU has no variables of this type"),
    );
    false
}

#[no_mangle]
/// FMI 3.0 `fmi3GetFloat32`: refused unless empty in the public FMU; the test-only one converts.
///
/// # Safety
/// The FMI 3.0 calling contract: the instance is null or one this FMU returned and
/// has not freed; every pointer argument is null or valid for the count it comes with.
pub unsafe extern "C" fn fmi3GetFloat32(
    c: *mut c_void,
    vr: *const u32,
    nvr: usize,
    values: *mut f32,
    n_values: usize,
) -> Status {
    with_instance!(c, f => {
        if nvr == 0 {
            return OK;
        }
        if !float32_allowed(f, "fmi3GetFloat32", nvr, n_values) {
            return ERROR;
        }
        // SAFETY: arrays of the given lengths.
        let (vr, values) = unsafe { (std::slice::from_raw_parts(vr, nvr), std::slice::from_raw_parts_mut(values, nvr)) };
        for (vr, value) in vr.iter().zip(values.iter_mut()) {
            match f.instance.get(*vr) {
                Ok(v) => *value = v as f32,
                Err(e) => {
                    f.log(ERROR, &e.to_string());
                    return ERROR;
                }
            }
        }
        OK
    })
}

#[no_mangle]
/// FMI 3.0 `fmi3SetFloat32`: refused unless empty in the public FMU; the test-only one converts.
///
/// # Safety
/// The FMI 3.0 calling contract: the instance is null or one this FMU returned and
/// has not freed; every pointer argument is null or valid for the count it comes with.
pub unsafe extern "C" fn fmi3SetFloat32(
    c: *mut c_void,
    vr: *const u32,
    nvr: usize,
    values: *const f32,
    n_values: usize,
) -> Status {
    with_instance!(c, f => {
        if nvr == 0 {
            return OK;
        }
        if !float32_allowed(f, "fmi3SetFloat32", nvr, n_values) {
            return ERROR;
        }
        // SAFETY: arrays of the given lengths.
        let (vr, values) = unsafe { (std::slice::from_raw_parts(vr, nvr), std::slice::from_raw_parts(values, nvr)) };
        for (vr, value) in vr.iter().zip(values) {
            if let Err(e) = f.instance.set(*vr, f64::from(*value)) {
                f.log(ERROR, &e.to_string());
                return ERROR;
            }
        }
        OK
    })
}

/// This FMU has Float64 variables only: the other types exist for no value reference.
macro_rules! no_variables_of_this_type {
    ($($name:ident),* $(,)?) => {$(
        #[no_mangle]
        #[doc = concat!("FMI 3.0 `", stringify!($name), "`: this FMU has no variables of this type; refused unless empty.")]
        #[doc = ""]
        #[doc = "# Safety"]
        #[doc = "The FMI 3.0 calling contract: the instance is null or one this FMU returned and has not freed; every pointer argument is null or valid for the count it comes with."]
        pub unsafe extern "C" fn $name(c: *mut c_void, _vr: *const u32, nvr: usize) -> Status {
            with_instance!(c, f => {
                if nvr == 0 {
                    OK
                } else {
                    f.log(ERROR, concat!(stringify!($name), ": the FMU has no variables of this type"));
                    ERROR
                }
            })
        }
    )*};
}

no_variables_of_this_type!(
    fmi3GetInt8,
    fmi3GetUInt8,
    fmi3GetInt16,
    fmi3GetUInt16,
    fmi3GetInt32,
    fmi3GetUInt32,
    fmi3GetInt64,
    fmi3GetUInt64,
    fmi3GetBoolean,
    fmi3GetString,
    fmi3GetBinary,
    fmi3GetClock,
    fmi3SetInt8,
    fmi3SetUInt8,
    fmi3SetInt16,
    fmi3SetUInt16,
    fmi3SetInt32,
    fmi3SetUInt32,
    fmi3SetInt64,
    fmi3SetUInt64,
    fmi3SetBoolean,
    fmi3SetString,
    fmi3SetBinary,
    fmi3SetClock,
);

/// Scheduled Execution, clocks, configuration mode and derivatives: not offered
/// (the modelDescription says so); the symbols exist because importers load them all.
macro_rules! not_supported {
    ($($name:ident),* $(,)?) => {$(
        #[no_mangle]
        #[doc = concat!("FMI 3.0 `", stringify!($name), "`: not supported by this Co-Simulation FMU.")]
        #[doc = ""]
        #[doc = "# Safety"]
        #[doc = "The FMI 3.0 calling contract: the instance is null or one this FMU returned and has not freed; every pointer argument is null or valid for the count it comes with."]
        pub unsafe extern "C" fn $name(c: *mut c_void) -> Status {
            with_instance!(c, f => {
                f.log(ERROR, concat!(stringify!($name), " is not supported by this Co-Simulation FMU"));
                ERROR
            })
        }
    )*};
}

not_supported!(
    fmi3ActivateModelPartition,
    fmi3EnterConfigurationMode,
    fmi3EvaluateDiscreteStates,
    fmi3ExitConfigurationMode,
    fmi3GetAdjointDerivative,
    fmi3GetDirectionalDerivative,
    fmi3GetIntervalDecimal,
    fmi3GetIntervalFraction,
    fmi3GetNumberOfVariableDependencies,
    fmi3GetOutputDerivatives,
    fmi3GetShiftDecimal,
    fmi3GetShiftFraction,
    fmi3GetVariableDependencies,
    fmi3SetIntervalDecimal,
    fmi3SetIntervalFraction,
    fmi3SetShiftDecimal,
    fmi3SetShiftFraction,
);

#[no_mangle]
/// FMI 3.0 `fmi3InstantiateScheduledExecution`: not this FMU's interface (null).
pub extern "C" fn fmi3InstantiateScheduledExecution() -> *mut c_void {
    ptr::null_mut()
}
