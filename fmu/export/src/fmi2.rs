//! The FMI 2.0 Co-Simulation functions over a [`Slave`]; [`crate::export_fmi2!`] names them.
//! Every function here takes the FMI calling contract of the crate root as its safety contract.
#![allow(clippy::missing_safety_doc)]

use std::ffi::{c_char, c_int, c_void, CString};
use std::ptr;

use crate::instance::{self, into_handle, Logger, ERROR};
pub use crate::instance::{none_of_type, unsupported, Status, OK};
use crate::{resource_dir, text, Slave};

/// The environment's printf-style logger.
pub type Callback = Option<
    unsafe extern "C" fn(*mut c_void, *const c_char, Status, *const c_char, *const c_char, ...),
>;

/// `fmi2CallbackFunctions`.
#[repr(C)]
pub struct CallbackFunctions {
    /// Logs the FMU's messages.
    pub logger: Callback,
    /// Unused: the FMU allocates with Rust's allocator.
    pub allocate_memory: Option<unsafe extern "C" fn(usize, usize) -> *mut c_void>,
    /// Unused.
    pub free_memory: Option<unsafe extern "C" fn(*mut c_void)>,
    /// Unused: steps are synchronous.
    pub step_finished: Option<unsafe extern "C" fn(*mut c_void, Status)>,
    /// Passed back to the logger.
    pub component_environment: *mut c_void,
}

/// The FMI 2.0 logger: the callback, its environment and the instance name.
pub struct Fmi2Logger {
    callback: Callback,
    environment: *mut c_void,
    name: CString,
}

impl Logger for Fmi2Logger {
    fn log(&self, status: Status, text: &str) {
        let Some(callback) = self.callback else {
            return;
        };
        let message = CString::new(text.replace('%', "%%")).unwrap_or_default();
        // SAFETY: the environment's printf-style logger; the format has no directives left.
        unsafe {
            callback(
                self.environment,
                self.name.as_ptr(),
                status,
                c"logStatusError".as_ptr(),
                message.as_ptr(),
            )
        };
    }
}

/// `fmi2Instantiate`: Co-Simulation only.
pub unsafe fn instantiate<S: Slave>(
    name: *const c_char,
    kind: c_int,
    guid: *const c_char,
    resources: *const c_char,
    functions: *const CallbackFunctions,
) -> *mut c_void {
    // SAFETY: the crate's contract for each argument.
    let (name, guid, resources, functions) = unsafe {
        (
            text(name, "fmu"),
            text(guid, ""),
            text(resources, ""),
            functions.as_ref(),
        )
    };
    let logger = Fmi2Logger {
        callback: functions.and_then(|f| f.logger),
        environment: functions.map_or(ptr::null_mut(), |f| f.component_environment),
        name: CString::new(name.clone()).unwrap_or_default(),
    };
    if kind != 1 {
        logger.log(ERROR, "this FMU is Co-Simulation only (fmi2CoSimulation)");
        return ptr::null_mut();
    }
    match S::instantiate(&name, &guid, resource_dir(&resources).as_deref()) {
        Ok(slave) => into_handle(slave, logger, 0.0),
        Err(e) => {
            logger.log(ERROR, &e);
            ptr::null_mut()
        }
    }
}

/// `fmi2FreeInstance`.
pub unsafe fn free<S: Slave>(c: *mut c_void) {
    // SAFETY: the crate's contract.
    unsafe { instance::free::<S, Fmi2Logger>(c) }
}

/// Runs `call` on the instance behind `c`; fmi2Error for a null handle.
pub unsafe fn with<S: Slave>(
    c: *mut c_void,
    call: impl FnOnce(&mut instance::Instance<S, Fmi2Logger>) -> Status,
) -> Status {
    // SAFETY: the crate's contract.
    unsafe { instance::with(c, call) }
}

/// `fmi2SetupExperiment`: the start time (initialization mode follows).
pub unsafe fn setup<S: Slave>(c: *mut c_void, start: f64) -> Status {
    // SAFETY: the crate's contract.
    unsafe { with::<S>(c, |i| i.run(|s| s.enter_initialization(start))) }
}

/// `fmi2ExitInitializationMode`.
pub unsafe fn exit_initialization<S: Slave>(c: *mut c_void) -> Status {
    // SAFETY: the crate's contract.
    unsafe { with::<S>(c, |i| i.run(|s| s.exit_initialization())) }
}

/// `fmi2Reset`.
pub unsafe fn reset<S: Slave>(c: *mut c_void) -> Status {
    // SAFETY: the crate's contract.
    unsafe { with::<S>(c, |i| i.run(|s| s.reset())) }
}

/// `fmi2GetReal`.
pub unsafe fn get_real<S: Slave>(
    c: *mut c_void,
    vr: *const u32,
    n: usize,
    value: *mut f64,
) -> Status {
    // SAFETY: the crate's contract.
    unsafe { instance::get::<S, Fmi2Logger>(c, vr, n, value, n) }
}

/// `fmi2SetReal`.
pub unsafe fn set_real<S: Slave>(
    c: *mut c_void,
    vr: *const u32,
    n: usize,
    value: *const f64,
) -> Status {
    // SAFETY: the crate's contract.
    unsafe { instance::set::<S, Fmi2Logger>(c, vr, n, value, n) }
}

/// `fmi2DoStep`: a failed step is fmi2Error, with the model's message logged.
pub unsafe fn do_step<S: Slave>(c: *mut c_void, t: f64, h: f64) -> Status {
    // SAFETY: the crate's contract.
    unsafe { with::<S>(c, |i| i.run(|s| s.do_step(t, h))) }
}

/// Every FMI 2.0 Co-Simulation symbol for `$slave` (see [`crate::export_co_simulation!`]).
#[macro_export]
macro_rules! export_fmi2 {
    ($slave:ty) => {
        const _: () = {
            use std::ffi::{c_char, c_int, c_void};
            use $crate::fmi2 as f;

            /// FMI 2.0 `fmi2GetTypesPlatform`.
            #[no_mangle]
            pub extern "C" fn fmi2GetTypesPlatform() -> *const c_char {
                c"default".as_ptr()
            }
            /// FMI 2.0 `fmi2GetVersion`.
            #[no_mangle]
            pub extern "C" fn fmi2GetVersion() -> *const c_char {
                c"2.0".as_ptr()
            }
            /// FMI 2.0 `fmi2SetDebugLogging`: accepted.
            #[no_mangle]
            pub unsafe extern "C" fn fmi2SetDebugLogging(c: *mut c_void, _on: c_int, _n: usize, _cat: *const *const c_char) -> f::Status {
                // SAFETY: the FMI calling contract.
                unsafe { f::with::<$slave>(c, |_| f::OK) }
            }
            /// FMI 2.0 `fmi2Instantiate`.
            #[no_mangle]
            pub unsafe extern "C" fn fmi2Instantiate(name: *const c_char, kind: c_int, guid: *const c_char, resources: *const c_char, functions: *const f::CallbackFunctions, _visible: c_int, _logging: c_int) -> *mut c_void {
                // SAFETY: the FMI calling contract.
                unsafe { f::instantiate::<$slave>(name, kind, guid, resources, functions) }
            }
            /// FMI 2.0 `fmi2FreeInstance`.
            #[no_mangle]
            pub unsafe extern "C" fn fmi2FreeInstance(c: *mut c_void) {
                // SAFETY: the FMI calling contract.
                unsafe { f::free::<$slave>(c) }
            }
            /// FMI 2.0 `fmi2SetupExperiment`.
            #[no_mangle]
            pub unsafe extern "C" fn fmi2SetupExperiment(c: *mut c_void, _tol_on: c_int, _tol: f64, start: f64, _stop_on: c_int, _stop: f64) -> f::Status {
                // SAFETY: the FMI calling contract.
                unsafe { f::setup::<$slave>(c, start) }
            }
            /// FMI 2.0 `fmi2EnterInitializationMode`.
            #[no_mangle]
            pub unsafe extern "C" fn fmi2EnterInitializationMode(c: *mut c_void) -> f::Status {
                // SAFETY: the FMI calling contract.
                unsafe { f::with::<$slave>(c, |_| f::OK) }
            }
            /// FMI 2.0 `fmi2ExitInitializationMode`.
            #[no_mangle]
            pub unsafe extern "C" fn fmi2ExitInitializationMode(c: *mut c_void) -> f::Status {
                // SAFETY: the FMI calling contract.
                unsafe { f::exit_initialization::<$slave>(c) }
            }
            /// FMI 2.0 `fmi2Terminate`.
            #[no_mangle]
            pub unsafe extern "C" fn fmi2Terminate(c: *mut c_void) -> f::Status {
                // SAFETY: the FMI calling contract.
                unsafe { f::with::<$slave>(c, |_| f::OK) }
            }
            /// FMI 2.0 `fmi2Reset`.
            #[no_mangle]
            pub unsafe extern "C" fn fmi2Reset(c: *mut c_void) -> f::Status {
                // SAFETY: the FMI calling contract.
                unsafe { f::reset::<$slave>(c) }
            }
            /// FMI 2.0 `fmi2GetReal`.
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetReal(c: *mut c_void, vr: *const u32, n: usize, value: *mut f64) -> f::Status {
                // SAFETY: the FMI calling contract.
                unsafe { f::get_real::<$slave>(c, vr, n, value) }
            }
            /// FMI 2.0 `fmi2SetReal`.
            #[no_mangle]
            pub unsafe extern "C" fn fmi2SetReal(c: *mut c_void, vr: *const u32, n: usize, value: *const f64) -> f::Status {
                // SAFETY: the FMI calling contract.
                unsafe { f::set_real::<$slave>(c, vr, n, value) }
            }
            /// FMI 2.0 `fmi2DoStep`.
            #[no_mangle]
            pub unsafe extern "C" fn fmi2DoStep(c: *mut c_void, t: f64, h: f64, _no_prior: c_int) -> f::Status {
                // SAFETY: the FMI calling contract.
                unsafe { f::do_step::<$slave>(c, t, h) }
            }
            $crate::fmi2_none_of_type!($slave: fmi2GetInteger, fmi2GetBoolean, fmi2GetString, fmi2SetInteger, fmi2SetBoolean, fmi2SetString);
            $crate::fmi2_unsupported!($slave: fmi2GetFMUstate, fmi2SetFMUstate, fmi2FreeFMUstate, fmi2SerializedFMUstateSize, fmi2SerializeFMUstate, fmi2DeSerializeFMUstate, fmi2GetDirectionalDerivative, fmi2SetRealInputDerivatives, fmi2GetRealOutputDerivatives, fmi2CancelStep, fmi2GetStatus, fmi2GetRealStatus, fmi2GetIntegerStatus, fmi2GetBooleanStatus, fmi2GetStringStatus);
        };
    };
}

/// Getters and setters of types without variables (see [`none_of_type()`]).
#[macro_export]
#[doc(hidden)]
macro_rules! fmi2_none_of_type {
    ($slave:ty: $($name:ident),*) => {$(
        #[doc = concat!("FMI 2.0 `", stringify!($name), "`: no variables of this type.")]
        #[no_mangle]
        pub unsafe extern "C" fn $name(c: *mut c_void, _vr: *const u32, n: usize, _v: *mut c_void) -> $crate::fmi2::Status {
            // SAFETY: the FMI calling contract.
            unsafe { $crate::fmi2::none_of_type::<$slave, $crate::fmi2::Fmi2Logger>(c, n, stringify!($name)) }
        }
    )*};
}

/// Functions the FMU does not offer (see [`unsupported()`]); the extra arguments are ignored.
#[macro_export]
#[doc(hidden)]
macro_rules! fmi2_unsupported {
    ($slave:ty: $($name:ident),*) => {$(
        #[doc = concat!("FMI 2.0 `", stringify!($name), "`: not offered by this FMU.")]
        #[no_mangle]
        pub unsafe extern "C" fn $name(c: *mut c_void) -> $crate::fmi2::Status {
            // SAFETY: the FMI calling contract.
            unsafe { $crate::fmi2::unsupported::<$slave, $crate::fmi2::Fmi2Logger>(c, stringify!($name)) }
        }
    )*};
}
