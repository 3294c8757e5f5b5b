//! The FMI 2.0 C ABI over [`Instance`]: the common and Co-Simulation functions (Model Exchange's
//! are in [`crate::fmi2_me`]).
#![allow(non_snake_case)]

use std::ffi::{c_char, c_int, c_uint, c_void, CStr, CString};
use std::ptr;

use crate::model::{Instance, Phase, Snapshot};
use crate::snapshot;
use crate::xml;

/// `fmi2Component`: the instance handle the importer holds.
pub type Component = *mut c_void;
/// `fmi2Status`.
pub type Status = c_int;
/// `fmi2OK`.
pub const OK: Status = 0;
/// `fmi2Warning`.
pub const WARNING: Status = 1;
/// `fmi2Discard`.
pub const DISCARD: Status = 2;
/// `fmi2Error`.
pub const ERROR: Status = 3;

type Logger = Option<
    unsafe extern "C" fn(*mut c_void, *const c_char, Status, *const c_char, *const c_char, ...),
>;

#[repr(C)]
/// `fmi2CallbackFunctions`, as the importer passes them to `fmi2Instantiate`.
pub struct CallbackFunctions {
    /// Logs the FMU's messages.
    pub logger: Logger,
    /// Unused: this FMU allocates with Rust's allocator.
    pub allocate_memory: Option<unsafe extern "C" fn(usize, usize) -> *mut c_void>,
    /// Unused, as `allocate_memory`.
    pub free_memory: Option<unsafe extern "C" fn(*mut c_void)>,
    /// Unused: steps are synchronous.
    pub step_finished: Option<unsafe extern "C" fn(*mut c_void, Status)>,
    /// Passed back to the logger.
    pub component_environment: *mut c_void,
}

/// An instance with the environment's logger.
pub struct Fmi2 {
    /// The model behind the handle.
    pub instance: Instance,
    logger: Logger,
    environment: *mut c_void,
    name: CString,
}

impl Fmi2 {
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
        if let Some(logger) = self.logger {
            let category = c"logStatusError";
            let text = CString::new(message.replace('%', "%%")).unwrap_or_default();
            // SAFETY: the logger is the environment's printf-style callback; the format has no
            // directives left.
            unsafe {
                logger(
                    self.environment,
                    self.name.as_ptr(),
                    status,
                    category.as_ptr(),
                    text.as_ptr(),
                )
            };
        }
    }
}

pub(crate) unsafe fn component<'a>(c: Component) -> Option<&'a mut Fmi2> {
    // SAFETY: `c` is null or a pointer fmi2Instantiate returned.
    unsafe { (c as *mut Fmi2).as_mut() }
}

/// Runs `$body` with the instance behind `$c`, or returns fmi2Error for a null handle.
macro_rules! with_component {
    ($c:expr, $f:ident => $body:expr) => {
        // SAFETY: the FMI contract: `$c` is null or the handle fmi2Instantiate returned, not yet freed.
        match unsafe { component($c) } {
            Some($f) => $body,
            None => ERROR,
        }
    };
}
pub(crate) use with_component;

#[no_mangle]
/// FMI 2.0 `fmi2GetTypesPlatform`: "default".
pub extern "C" fn fmi2GetTypesPlatform() -> *const c_char {
    c"default".as_ptr()
}

#[no_mangle]
/// FMI 2.0 `fmi2GetVersion`: "2.0".
pub extern "C" fn fmi2GetVersion() -> *const c_char {
    c"2.0".as_ptr()
}

#[no_mangle]
/// FMI 2.0 `fmi2SetDebugLogging`: accepted, nothing to filter.
///
/// # Safety
/// The FMI 2.0 calling contract: the instance is null or one this FMU returned and
/// has not freed; every pointer argument is null or valid for the count it comes with.
pub unsafe extern "C" fn fmi2SetDebugLogging(
    c: Component,
    _on: c_int,
    _n: usize,
    _categories: *const *const c_char,
) -> Status {
    with_component!(c, _f => OK)
}

#[no_mangle]
/// FMI 2.0 `fmi2Instantiate`: a Model Exchange or Co-Simulation instance, after checking the
/// GUID.
///
/// # Safety
/// The FMI 2.0 calling contract: the instance is null or one this FMU returned and
/// has not freed; every pointer argument is null or valid for the count it comes with.
pub unsafe extern "C" fn fmi2Instantiate(
    name: *const c_char,
    kind: c_int,
    guid: *const c_char,
    _resources: *const c_char,
    functions: *const CallbackFunctions,
    _visible: c_int,
    _logging: c_int,
) -> Component {
    let name = if name.is_null() {
        "pendulum".to_owned()
    } else {
        // SAFETY: `name` is not null (checked above) and, as FMI requires, NUL-terminated.
        unsafe { CStr::from_ptr(name) }
            .to_string_lossy()
            .into_owned()
    };
    // SAFETY: `functions` is null or the environment's callback struct, alive as long as the instance (FMI 2.0, 2.1.5).
    let (logger, environment) = match unsafe { functions.as_ref() } {
        Some(f) => (f.logger, f.component_environment),
        None => (None, ptr::null_mut()),
    };
    let fmu = Fmi2 {
        instance: Instance::new(&name),
        logger,
        environment,
        name: CString::new(name).unwrap_or_default(),
    };
    // fmi2ModelExchange = 0, fmi2CoSimulation = 1.
    if kind != 0 && kind != 1 {
        fmu.log(ERROR, &format!("unknown fmi2Type {kind}"));
        return ptr::null_mut();
    }
    let expected = xml::token();
    let given = if guid.is_null() {
        String::new()
    } else {
        // SAFETY: `guid` is not null (checked above) and, as FMI requires, NUL-terminated.
        unsafe { CStr::from_ptr(guid) }
            .to_string_lossy()
            .into_owned()
    };
    if given != expected {
        fmu.log(
            ERROR,
            &format!("GUID {given} does not match this binary's {expected}"),
        );
        return ptr::null_mut();
    }
    Box::into_raw(Box::new(fmu)) as Component
}

#[no_mangle]
/// FMI 2.0 `fmi2FreeInstance`.
///
/// # Safety
/// The FMI 2.0 calling contract: the instance is null or one this FMU returned and
/// has not freed; every pointer argument is null or valid for the count it comes with.
pub unsafe extern "C" fn fmi2FreeInstance(c: Component) {
    if !c.is_null() {
        // SAFETY: created by Box::into_raw in fmi2Instantiate.
        drop(unsafe { Box::from_raw(c as *mut Fmi2) });
    }
}

#[no_mangle]
/// FMI 2.0 `fmi2SetupExperiment`: the start time.
///
/// # Safety
/// The FMI 2.0 calling contract: the instance is null or one this FMU returned and
/// has not freed; every pointer argument is null or valid for the count it comes with.
pub unsafe extern "C" fn fmi2SetupExperiment(
    c: Component,
    _tol_defined: c_int,
    _tol: f64,
    start: f64,
    _stop_defined: c_int,
    _stop: f64,
) -> Status {
    with_component!(c, f => {
        f.instance.time = start;
        OK
    })
}

#[no_mangle]
/// FMI 2.0 `fmi2EnterInitializationMode`.
///
/// # Safety
/// The FMI 2.0 calling contract: the instance is null or one this FMU returned and
/// has not freed; every pointer argument is null or valid for the count it comes with.
pub unsafe extern "C" fn fmi2EnterInitializationMode(c: Component) -> Status {
    with_component!(c, f => {
        let t = f.instance.time;
        f.instance.enter_initialization(t);
        OK
    })
}

#[no_mangle]
/// FMI 2.0 `fmi2ExitInitializationMode`: the start values become the state.
///
/// # Safety
/// The FMI 2.0 calling contract: the instance is null or one this FMU returned and
/// has not freed; every pointer argument is null or valid for the count it comes with.
pub unsafe extern "C" fn fmi2ExitInitializationMode(c: Component) -> Status {
    with_component!(c, f => {
        f.call(ERROR, |i| i.exit_initialization())
    })
}

#[no_mangle]
/// FMI 2.0 `fmi2Terminate`.
///
/// # Safety
/// The FMI 2.0 calling contract: the instance is null or one this FMU returned and
/// has not freed; every pointer argument is null or valid for the count it comes with.
pub unsafe extern "C" fn fmi2Terminate(c: Component) -> Status {
    with_component!(c, f => {
        f.instance.phase = Phase::Terminated;
        OK
    })
}

#[no_mangle]
/// FMI 2.0 `fmi2Reset`: back to the instantiated state and the start values.
///
/// # Safety
/// The FMI 2.0 calling contract: the instance is null or one this FMU returned and
/// has not freed; every pointer argument is null or valid for the count it comes with.
pub unsafe extern "C" fn fmi2Reset(c: Component) -> Status {
    with_component!(c, f => {
        f.instance.reset();
        OK
    })
}

#[no_mangle]
/// FMI 2.0 `fmi2GetReal`, by value reference.
///
/// # Safety
/// The FMI 2.0 calling contract: the instance is null or one this FMU returned and
/// has not freed; every pointer argument is null or valid for the count it comes with.
pub unsafe extern "C" fn fmi2GetReal(
    c: Component,
    vr: *const c_uint,
    n: usize,
    value: *mut f64,
) -> Status {
    with_component!(c, f => {
        if n == 0 {
            return OK;
        }
        // SAFETY: the caller passes arrays of length n.
        let (vr, value) = unsafe { (std::slice::from_raw_parts(vr, n), std::slice::from_raw_parts_mut(value, n)) };
        f.call(ERROR, |i| i.get_many(vr, value))
    })
}

#[no_mangle]
/// FMI 2.0 `fmi2SetReal`: inputs and parameters, refused where the causality forbids it.
///
/// # Safety
/// The FMI 2.0 calling contract: the instance is null or one this FMU returned and
/// has not freed; every pointer argument is null or valid for the count it comes with.
pub unsafe extern "C" fn fmi2SetReal(
    c: Component,
    vr: *const c_uint,
    n: usize,
    value: *const f64,
) -> Status {
    with_component!(c, f => {
        if n == 0 {
            return OK;
        }
        // SAFETY: the caller passes arrays of length n.
        let (vr, value) = unsafe { (std::slice::from_raw_parts(vr, n), std::slice::from_raw_parts(value, n)) };
        f.call(ERROR, |i| i.set_many(vr, value))
    })
}

/// This FMU has Real variables only: other types exist for no value reference.
macro_rules! no_variables_of_this_type {
    ($($name:ident($($arg:ty),*)),* $(,)?) => {$(
        #[no_mangle]
        #[doc = concat!("FMI 2.0 `", stringify!($name), "`: this FMU has no variables of this type; refused unless empty.")]
        #[doc = ""]
        #[doc = "# Safety"]
        #[doc = "The FMI 2.0 calling contract: the instance is null or one this FMU returned and has not freed; every pointer argument is null or valid for the count it comes with."]
        pub unsafe extern "C" fn $name(c: Component, _vr: *const c_uint, n: usize, $(_: $arg),*) -> Status {
            with_component!(c, f => {
                if n == 0 {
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
    fmi2GetInteger(*mut c_int),
    fmi2GetBoolean(*mut c_int),
    fmi2GetString(*mut *const c_char),
    fmi2SetInteger(*const c_int),
    fmi2SetBoolean(*const c_int),
    fmi2SetString(*const *const c_char),
);

#[no_mangle]
/// FMI 2.0 `fmi2GetFMUstate`: a snapshot of the instance.
///
/// # Safety
/// The FMI 2.0 calling contract: the instance is null or one this FMU returned and
/// has not freed; every pointer argument is null or valid for the count it comes with.
pub unsafe extern "C" fn fmi2GetFMUstate(c: Component, state: *mut *mut c_void) -> Status {
    // SAFETY: `state` is the host's out-parameter for the FMU state; snapshot::get checks it for null.
    with_component!(c, f => if unsafe { snapshot::get(&f.instance, state) } { OK } else { ERROR })
}

#[no_mangle]
/// FMI 2.0 `fmi2SetFMUstate`: restores a snapshot.
///
/// # Safety
/// The FMI 2.0 calling contract: the instance is null or one this FMU returned and
/// has not freed; every pointer argument is null or valid for the count it comes with.
pub unsafe extern "C" fn fmi2SetFMUstate(c: Component, state: *mut c_void) -> Status {
    // SAFETY: `state` is null or a state this FMU's get or deserialize made; snapshot::set checks null.
    with_component!(c, f => if unsafe { snapshot::set(&mut f.instance, state) } { OK } else { ERROR })
}

#[no_mangle]
/// FMI 2.0 `fmi2FreeFMUstate`.
///
/// # Safety
/// The FMI 2.0 calling contract: the instance is null or one this FMU returned and
/// has not freed; every pointer argument is null or valid for the count it comes with.
pub unsafe extern "C" fn fmi2FreeFMUstate(c: Component, state: *mut *mut c_void) -> Status {
    with_component!(c, _f => {
        // SAFETY: `state` is null or points to a state this FMU made and has not freed.
        unsafe { snapshot::free(state) };
        OK
    })
}

#[no_mangle]
/// FMI 2.0 `fmi2SerializedFMUstateSize`.
///
/// # Safety
/// The FMI 2.0 calling contract: the instance is null or one this FMU returned and
/// has not freed; every pointer argument is null or valid for the count it comes with.
pub unsafe extern "C" fn fmi2SerializedFMUstateSize(
    c: Component,
    _state: *mut c_void,
    size: *mut usize,
) -> Status {
    // SAFETY: `size` is null or the host's size_t out-parameter.
    with_component!(c, _f => match unsafe { size.as_mut() } {
        Some(size) => {
            *size = Snapshot::BYTES;
            OK
        }
        None => ERROR,
    })
}

#[no_mangle]
/// FMI 2.0 `fmi2SerializeFMUstate`.
///
/// # Safety
/// The FMI 2.0 calling contract: the instance is null or one this FMU returned and
/// has not freed; every pointer argument is null or valid for the count it comes with.
pub unsafe extern "C" fn fmi2SerializeFMUstate(
    c: Component,
    state: *mut c_void,
    bytes: *mut c_char,
    size: usize,
) -> Status {
    // SAFETY: `bytes` holds `size` bytes, as the host gave them; snapshot::serialize checks null and the size.
    with_component!(c, _f => if unsafe { snapshot::serialize(state, bytes as *mut u8, size) } { OK } else { ERROR })
}

#[no_mangle]
/// FMI 2.0 `fmi2DeSerializeFMUstate`: refuses bytes of another size or version.
///
/// # Safety
/// The FMI 2.0 calling contract: the instance is null or one this FMU returned and
/// has not freed; every pointer argument is null or valid for the count it comes with.
pub unsafe extern "C" fn fmi2DeSerializeFMUstate(
    c: Component,
    bytes: *const c_char,
    size: usize,
    state: *mut *mut c_void,
) -> Status {
    // SAFETY: `bytes` holds `size` bytes, as the host gave them; snapshot::deserialize checks null and the size.
    with_component!(c, f => if unsafe { snapshot::deserialize(bytes as *const u8, size, state) } {
        OK
    } else {
        f.log(ERROR, "serialized FMU state has the wrong size or content");
        ERROR
    })
}

#[no_mangle]
/// FMI 2.0 `fmi2GetDirectionalDerivative`: not provided (the capability flag says so).
///
/// # Safety
/// The FMI 2.0 calling contract: the instance is null or one this FMU returned and
/// has not freed; every pointer argument is null or valid for the count it comes with.
pub unsafe extern "C" fn fmi2GetDirectionalDerivative(
    c: Component,
    _u: *const c_uint,
    _nu: usize,
    _k: *const c_uint,
    _nk: usize,
    _dk: *const f64,
    _du: *mut f64,
) -> Status {
    with_component!(c, f => {
        f.log(ERROR, "directional derivatives are not provided");
        ERROR
    })
}

#[no_mangle]
/// FMI 2.0 `fmi2SetRealInputDerivatives`: not provided.
///
/// # Safety
/// The FMI 2.0 calling contract: the instance is null or one this FMU returned and
/// has not freed; every pointer argument is null or valid for the count it comes with.
pub unsafe extern "C" fn fmi2SetRealInputDerivatives(
    c: Component,
    _vr: *const c_uint,
    _n: usize,
    _order: *const c_int,
    _v: *const f64,
) -> Status {
    with_component!(c, f => {
        f.log(ERROR, "input derivatives are not supported (canInterpolateInputs=false)");
        ERROR
    })
}

#[no_mangle]
/// FMI 2.0 `fmi2GetRealOutputDerivatives`: not provided.
///
/// # Safety
/// The FMI 2.0 calling contract: the instance is null or one this FMU returned and
/// has not freed; every pointer argument is null or valid for the count it comes with.
pub unsafe extern "C" fn fmi2GetRealOutputDerivatives(
    c: Component,
    _vr: *const c_uint,
    _n: usize,
    _order: *const c_int,
    _v: *mut f64,
) -> Status {
    with_component!(c, f => {
        f.log(ERROR, "output derivatives are not provided (maxOutputDerivativeOrder=0)");
        ERROR
    })
}

#[no_mangle]
/// FMI 2.0 `fmi2DoStep`: RK4 over the communication step.
///
/// # Safety
/// The FMI 2.0 calling contract: the instance is null or one this FMU returned and
/// has not freed; every pointer argument is null or valid for the count it comes with.
pub unsafe extern "C" fn fmi2DoStep(
    c: Component,
    current: f64,
    h: f64,
    _no_prior: c_int,
) -> Status {
    with_component!(c, f => f.call(DISCARD, |i| i.do_step(current, h)))
}

#[no_mangle]
/// FMI 2.0 `fmi2CancelStep`: steps are synchronous, nothing to cancel.
///
/// # Safety
/// The FMI 2.0 calling contract: the instance is null or one this FMU returned and
/// has not freed; every pointer argument is null or valid for the count it comes with.
pub unsafe extern "C" fn fmi2CancelStep(c: Component) -> Status {
    with_component!(c, _f => ERROR)
}

macro_rules! no_async_status {
    ($($name:ident($out:ty)),* $(,)?) => {$(
        #[no_mangle]
        #[doc = concat!("FMI 2.0 `", stringify!($name), "`: steps are synchronous, no status to report.")]
        #[doc = ""]
        #[doc = "# Safety"]
        #[doc = "The FMI 2.0 calling contract: the instance is null or one this FMU returned and has not freed; every pointer argument is null or valid for the count it comes with."]
        pub unsafe extern "C" fn $name(c: Component, _kind: c_int, _value: *mut $out) -> Status {
            with_component!(c, _f => DISCARD)
        }
    )*};
}

no_async_status!(
    fmi2GetStatus(Status),
    fmi2GetRealStatus(f64),
    fmi2GetIntegerStatus(c_int),
    fmi2GetBooleanStatus(c_int),
    fmi2GetStringStatus(*const c_char),
);

#[allow(dead_code)]
const _WARNING_IS_PART_OF_THE_ABI: Status = WARNING;
