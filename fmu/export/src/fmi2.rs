//! The FMI 2.0 functions over a [`Slave`] (Model Exchange's over a [`ModelExchange`]);
//! [`crate::export_fmi2!`] names them.
//! Every function here takes the FMI calling contract of the crate root as its safety contract.
#![allow(clippy::missing_safety_doc)]

use std::ffi::{c_char, c_int, c_void, CString};
use std::ptr;

use crate::instance::{self, put, Logger, ERROR};
pub use crate::instance::{none_of_type, unsupported, FmiStatus, OK};
use crate::{resource_dir, text, ModelExchange, Slave};

/// The environment's printf-style logger.
pub type Callback = Option<
    unsafe extern "C" fn(*mut c_void, *const c_char, FmiStatus, *const c_char, *const c_char, ...),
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
    pub step_finished: Option<unsafe extern "C" fn(*mut c_void, FmiStatus)>,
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
    fn log(&self, status: FmiStatus, text: &str) {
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

/// `fmi2Instantiate`: Co-Simulation, and Model Exchange where `model_exchange` says.
pub unsafe fn instantiate<S: Slave>(
    name: *const c_char,
    kind: c_int,
    guid: *const c_char,
    resources: *const c_char,
    functions: *const CallbackFunctions,
    model_exchange: bool,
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
    // fmi2ModelExchange = 0, fmi2CoSimulation = 1.
    match (kind, model_exchange) {
        (1, _) | (0, true) => {}
        (0, false) => {
            logger.log(ERROR, "this FMU is Co-Simulation only (fmi2CoSimulation)");
            return ptr::null_mut();
        }
        _ => {
            logger.log(ERROR, &format!("unknown fmi2Type {kind}"));
            return ptr::null_mut();
        }
    }
    let made = S::instantiate(&name, &guid, resource_dir(&resources).as_deref());
    instance::instantiated(made, logger)
}

/// `fmi2FreeInstance`.
pub unsafe fn free<S: Slave>(c: *mut c_void) {
    // SAFETY: the crate's contract.
    unsafe { instance::free::<S, Fmi2Logger>(c) }
}

/// Runs `call` on the instance behind `c`; fmi2Error for a null handle.
pub unsafe fn with<S: Slave>(
    c: *mut c_void,
    call: impl FnOnce(&mut instance::Instance<S, Fmi2Logger>) -> FmiStatus,
) -> FmiStatus {
    // SAFETY: the crate's contract.
    unsafe { instance::with(c, call) }
}

/// `fmi2SetupExperiment`: the start time, for the initialization mode that follows.
pub unsafe fn setup<S: Slave>(c: *mut c_void, start: f64) -> FmiStatus {
    // SAFETY: the crate's contract.
    unsafe {
        with::<S>(c, |i| match start.is_finite() {
            true => {
                i.time = start;
                OK
            }
            false => i.status(Err(format!("start time {start} is not finite"))),
        })
    }
}

/// `fmi2EnterInitializationMode`, at the start time of `fmi2SetupExperiment`.
pub unsafe fn enter_initialization<S: Slave>(c: *mut c_void) -> FmiStatus {
    // SAFETY: the crate's contract.
    unsafe {
        with::<S>(c, |i| {
            let start = i.time;
            i.run(|s| s.enter_initialization(start))
        })
    }
}

/// `fmi2GetReal`.
pub unsafe fn get_real<S: Slave>(
    c: *mut c_void,
    vr: *const u32,
    n: usize,
    value: *mut f64,
) -> FmiStatus {
    // SAFETY: the crate's contract.
    unsafe { instance::get::<S, Fmi2Logger>(c, vr, n, value, n) }
}

/// `fmi2SetReal`.
pub unsafe fn set_real<S: Slave>(
    c: *mut c_void,
    vr: *const u32,
    n: usize,
    value: *const f64,
) -> FmiStatus {
    // SAFETY: the crate's contract.
    unsafe { instance::set::<S, Fmi2Logger>(c, vr, n, value, n) }
}

/// `fmi2DoStep`: a refused step is [`Slave::REFUSED_STEP`], with the model's message logged.
pub unsafe fn do_step<S: Slave>(c: *mut c_void, t: f64, h: f64) -> FmiStatus {
    // SAFETY: the crate's contract.
    unsafe {
        with::<S>(c, |i| {
            let stepped = i.slave.do_step(t, h);
            if stepped.is_ok() {
                i.time = t + h;
            }
            i.status_as(S::REFUSED_STEP, stepped)
        })
    }
}

/// `fmi2EventInfo`.
#[repr(C)]
pub struct EventInfo {
    /// Another round of the event iteration is needed.
    pub new_discrete_states_needed: c_int,
    /// The model asks to end the simulation.
    pub terminate_simulation: c_int,
    /// The states' nominal values changed.
    pub nominals_of_continuous_states_changed: c_int,
    /// The continuous states changed.
    pub values_of_continuous_states_changed: c_int,
    /// `next_event_time` holds a time event.
    pub next_event_time_defined: c_int,
    /// The next time event, s.
    pub next_event_time: f64,
}

/// `fmi2NewDiscreteStates`: one round, which always ends the iteration.
pub unsafe fn new_discrete_states<M: ModelExchange>(
    c: *mut c_void,
    info: *mut EventInfo,
) -> FmiStatus {
    // SAFETY: the crate's contract.
    unsafe {
        with::<M>(c, |i| {
            let Some(info) = info.as_mut() else {
                return i.status(Err("null fmi2EventInfo".into()));
            };
            let round = i.slave.update_discrete_states();
            *info = EventInfo {
                new_discrete_states_needed: 0,
                terminate_simulation: 0,
                nominals_of_continuous_states_changed: 0,
                values_of_continuous_states_changed: c_int::from(round.states_changed),
                next_event_time_defined: c_int::from(round.next_event_time.is_some()),
                next_event_time: round.next_event_time.unwrap_or(0.0),
            };
            OK
        })
    }
}

/// `fmi2CompletedIntegratorStep`: no step event, no request to end.
pub unsafe fn completed_integrator_step<M: ModelExchange>(
    c: *mut c_void,
    enter_event_mode: *mut c_int,
    terminate: *mut c_int,
) -> FmiStatus {
    // SAFETY: the crate's contract.
    unsafe {
        with::<M>(c, |i| {
            if enter_event_mode.is_null() || terminate.is_null() {
                return i.status(Err("null fmi2Boolean out-parameter".into()));
            }
            put(enter_event_mode, 0);
            put(terminate, 0);
            OK
        })
    }
}

/// Every FMI 2.0 symbol for `$slave`: Co-Simulation (see [`crate::export_co_simulation!`]),
/// or with `model_exchange` also Model Exchange and FMU state (see [`crate::export_model!`]).
#[macro_export]
macro_rules! export_fmi2 {
    ($slave:ty) => {
        $crate::export_fmi2!(@common $slave, false);
        const _: () = {
            use std::ffi::c_void;
            $crate::fmi2_unsupported!($slave: fmi2GetFMUstate, fmi2SetFMUstate, fmi2FreeFMUstate, fmi2SerializedFMUstateSize, fmi2SerializeFMUstate, fmi2DeSerializeFMUstate);
        };
    };
    ($model:ty, model_exchange) => {
        $crate::export_fmi2!(@common $model, true);
        $crate::export_fmi2!(@state $model);
        $crate::export_fmi2!(@model_exchange $model);
    };
    (@common $slave:ty, $me:literal) => {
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
            pub unsafe extern "C" fn fmi2SetDebugLogging(c: *mut c_void, _on: c_int, _n: usize, _cat: *const *const c_char) -> f::FmiStatus {
                // SAFETY: the FMI calling contract.
                unsafe { f::with::<$slave>(c, |_| f::OK) }
            }
            /// FMI 2.0 `fmi2Instantiate`.
            #[no_mangle]
            pub unsafe extern "C" fn fmi2Instantiate(name: *const c_char, kind: c_int, guid: *const c_char, resources: *const c_char, functions: *const f::CallbackFunctions, _visible: c_int, _logging: c_int) -> *mut c_void {
                // SAFETY: the FMI calling contract.
                unsafe { f::instantiate::<$slave>(name, kind, guid, resources, functions, $me) }
            }
            /// FMI 2.0 `fmi2FreeInstance`.
            #[no_mangle]
            pub unsafe extern "C" fn fmi2FreeInstance(c: *mut c_void) {
                // SAFETY: the FMI calling contract.
                unsafe { f::free::<$slave>(c) }
            }
            /// FMI 2.0 `fmi2SetupExperiment`.
            #[no_mangle]
            pub unsafe extern "C" fn fmi2SetupExperiment(c: *mut c_void, _tol_on: c_int, _tol: f64, start: f64, _stop_on: c_int, _stop: f64) -> f::FmiStatus {
                // SAFETY: the FMI calling contract.
                unsafe { f::setup::<$slave>(c, start) }
            }
            /// FMI 2.0 `fmi2EnterInitializationMode`.
            #[no_mangle]
            pub unsafe extern "C" fn fmi2EnterInitializationMode(c: *mut c_void) -> f::FmiStatus {
                // SAFETY: the FMI calling contract.
                unsafe { f::enter_initialization::<$slave>(c) }
            }
            /// FMI 2.0 `fmi2ExitInitializationMode`.
            #[no_mangle]
            pub unsafe extern "C" fn fmi2ExitInitializationMode(c: *mut c_void) -> f::FmiStatus {
                // SAFETY: the FMI calling contract.
                unsafe { $crate::instance::exit_initialization::<$slave, f::Fmi2Logger>(c) }
            }
            /// FMI 2.0 `fmi2Terminate`.
            #[no_mangle]
            pub unsafe extern "C" fn fmi2Terminate(c: *mut c_void) -> f::FmiStatus {
                // SAFETY: the FMI calling contract.
                unsafe { $crate::instance::terminate::<$slave, f::Fmi2Logger>(c) }
            }
            /// FMI 2.0 `fmi2Reset`.
            #[no_mangle]
            pub unsafe extern "C" fn fmi2Reset(c: *mut c_void) -> f::FmiStatus {
                // SAFETY: the FMI calling contract.
                unsafe { $crate::instance::reset::<$slave, f::Fmi2Logger>(c) }
            }
            /// FMI 2.0 `fmi2GetReal`.
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetReal(c: *mut c_void, vr: *const u32, n: usize, value: *mut f64) -> f::FmiStatus {
                // SAFETY: the FMI calling contract.
                unsafe { f::get_real::<$slave>(c, vr, n, value) }
            }
            /// FMI 2.0 `fmi2SetReal`.
            #[no_mangle]
            pub unsafe extern "C" fn fmi2SetReal(c: *mut c_void, vr: *const u32, n: usize, value: *const f64) -> f::FmiStatus {
                // SAFETY: the FMI calling contract.
                unsafe { f::set_real::<$slave>(c, vr, n, value) }
            }
            /// FMI 2.0 `fmi2DoStep`.
            #[no_mangle]
            pub unsafe extern "C" fn fmi2DoStep(c: *mut c_void, t: f64, h: f64, _no_prior: c_int) -> f::FmiStatus {
                // SAFETY: the FMI calling contract.
                unsafe { f::do_step::<$slave>(c, t, h) }
            }
            $crate::fmi2_none_of_type!($slave: fmi2GetInteger, fmi2GetBoolean, fmi2GetString, fmi2SetInteger, fmi2SetBoolean, fmi2SetString);
            $crate::fmi2_unsupported!($slave: fmi2GetDirectionalDerivative, fmi2SetRealInputDerivatives, fmi2GetRealOutputDerivatives, fmi2CancelStep, fmi2GetStatus, fmi2GetRealStatus, fmi2GetIntegerStatus, fmi2GetBooleanStatus, fmi2GetStringStatus);
        };
    };
    (@state $model:ty) => {
        $crate::fmu_state_symbols!($model, $crate::fmi2::Fmi2Logger, std::ffi::c_char: fmi2GetFMUstate, fmi2SetFMUstate, fmi2FreeFMUstate, fmi2SerializedFMUstateSize, fmi2SerializeFMUstate, fmi2DeSerializeFMUstate);
    };
    (@model_exchange $model:ty) => {
        const _: () = {
            use std::ffi::{c_int, c_void};
            use $crate::fmi2::{self as f, Fmi2Logger as L, FmiStatus};
            use $crate::model_exchange as me;

            $crate::model_exchange_arrays!($model, L: fmi2GetContinuousStates => States, fmi2GetDerivatives => Derivatives, fmi2GetNominalsOfContinuousStates => Nominals, fmi2GetEventIndicators => Indicators);
            /// FMI 2.0 `fmi2SetTime`.
            #[no_mangle]
            pub unsafe extern "C" fn fmi2SetTime(c: *mut c_void, t: f64) -> FmiStatus {
                // SAFETY: the FMI calling contract.
                unsafe { me::set_time::<$model, L>(c, t) }
            }
            /// FMI 2.0 `fmi2SetContinuousStates`.
            #[no_mangle]
            pub unsafe extern "C" fn fmi2SetContinuousStates(c: *mut c_void, x: *const f64, n: usize) -> FmiStatus {
                // SAFETY: the FMI calling contract.
                unsafe { me::set_states::<$model, L>(c, x, n) }
            }
            /// FMI 2.0 `fmi2EnterEventMode`.
            #[no_mangle]
            pub unsafe extern "C" fn fmi2EnterEventMode(c: *mut c_void) -> FmiStatus {
                // SAFETY: the FMI calling contract.
                unsafe { f::with::<$model>(c, |_| f::OK) }
            }
            /// FMI 2.0 `fmi2NewDiscreteStates`.
            #[no_mangle]
            pub unsafe extern "C" fn fmi2NewDiscreteStates(c: *mut c_void, info: *mut f::EventInfo) -> FmiStatus {
                // SAFETY: the FMI calling contract.
                unsafe { f::new_discrete_states::<$model>(c, info) }
            }
            /// FMI 2.0 `fmi2EnterContinuousTimeMode`.
            #[no_mangle]
            pub unsafe extern "C" fn fmi2EnterContinuousTimeMode(c: *mut c_void) -> FmiStatus {
                // SAFETY: the FMI calling contract.
                unsafe { f::with::<$model>(c, |_| f::OK) }
            }
            /// FMI 2.0 `fmi2CompletedIntegratorStep`.
            #[no_mangle]
            pub unsafe extern "C" fn fmi2CompletedIntegratorStep(c: *mut c_void, _no_prior: c_int, event: *mut c_int, terminate: *mut c_int) -> FmiStatus {
                // SAFETY: the FMI calling contract.
                unsafe { f::completed_integrator_step::<$model>(c, event, terminate) }
            }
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
        pub unsafe extern "C" fn $name(c: *mut c_void, _vr: *const u32, n: usize, _v: *mut c_void) -> $crate::fmi2::FmiStatus {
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
        pub unsafe extern "C" fn $name(c: *mut c_void) -> $crate::fmi2::FmiStatus {
            // SAFETY: the FMI calling contract.
            unsafe { $crate::fmi2::unsupported::<$slave, $crate::fmi2::Fmi2Logger>(c, stringify!($name)) }
        }
    )*};
}
