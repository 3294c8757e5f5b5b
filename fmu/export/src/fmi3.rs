//! The FMI 3.0 functions over a [`Slave`] (Model Exchange's over a [`ModelExchange`]);
//! [`crate::export_fmi3!`] names them.
//! Every function here takes the FMI calling contract of the crate root as its safety contract.
#![allow(clippy::missing_safety_doc)]

use std::ffi::{c_char, c_void, CString};
use std::ptr;

use crate::instance::{self, put, Logger, ERROR};
pub use crate::instance::{none_of_type, unsupported, FmiStatus, OK};
use crate::{resource_dir, text, ModelExchange, Slave};

/// `fmi3LogMessageCallback`.
pub type Log = Option<unsafe extern "C" fn(*mut c_void, FmiStatus, *const c_char, *const c_char)>;

/// The FMI 3.0 logger: the callback and its environment.
pub struct Fmi3Logger {
    log: Log,
    environment: *mut c_void,
}

impl Logger for Fmi3Logger {
    fn log(&self, status: FmiStatus, text: &str) {
        let Some(log) = self.log else { return };
        let message = CString::new(text).unwrap_or_default();
        // SAFETY: the environment's callback, with two NUL-terminated strings.
        unsafe {
            log(
                self.environment,
                status,
                c"logStatusError".as_ptr(),
                message.as_ptr(),
            )
        };
    }
}

/// `fmi3InstantiateCoSimulation`: without event mode.
pub unsafe fn instantiate<S: Slave>(
    name: *const c_char,
    token: *const c_char,
    resources: *const c_char,
    event_mode_used: bool,
    environment: *mut c_void,
    log: Log,
) -> *mut c_void {
    if event_mode_used {
        let logger = Fmi3Logger { log, environment };
        logger.log(ERROR, "this FMU has no event mode (hasEventMode=false)");
        return ptr::null_mut();
    }
    // SAFETY: the crate's contract.
    unsafe { made::<S>(name, token, resources, environment, log) }
}

/// An instance of `S` from the instantiate call's strings, or null with its refusal logged.
unsafe fn made<S: Slave>(
    name: *const c_char,
    token: *const c_char,
    resources: *const c_char,
    environment: *mut c_void,
    log: Log,
) -> *mut c_void {
    // SAFETY: the crate's contract for each string.
    let (name, token, resources) =
        unsafe { (text(name, "fmu"), text(token, ""), text(resources, "")) };
    let made = S::instantiate(&name, &token, resource_dir(&resources).as_deref());
    instance::instantiated(made, Fmi3Logger { log, environment })
}

/// `fmi3InstantiateModelExchange`.
pub unsafe fn instantiate_model_exchange<M: ModelExchange>(
    name: *const c_char,
    token: *const c_char,
    resources: *const c_char,
    environment: *mut c_void,
    log: Log,
) -> *mut c_void {
    // SAFETY: the crate's contract.
    unsafe { made::<M>(name, token, resources, environment, log) }
}

/// `fmi3FreeInstance`.
pub unsafe fn free<S: Slave>(c: *mut c_void) {
    // SAFETY: the crate's contract.
    unsafe { instance::free::<S, Fmi3Logger>(c) }
}

/// Runs `call` on the instance behind `c`; fmi3Error for a null handle.
pub unsafe fn with<S: Slave>(
    c: *mut c_void,
    call: impl FnOnce(&mut instance::Instance<S, Fmi3Logger>) -> FmiStatus,
) -> FmiStatus {
    // SAFETY: the crate's contract.
    unsafe { instance::with(c, call) }
}

/// `fmi3EnterInitializationMode`.
pub unsafe fn enter_initialization<S: Slave>(c: *mut c_void, start: f64) -> FmiStatus {
    // SAFETY: the crate's contract.
    unsafe {
        with::<S>(c, |i| {
            i.time = start;
            i.run(|s| s.enter_initialization(start))
        })
    }
}

/// `fmi3GetFloat32`: the variables converted where [`Slave::FLOAT32_CONVERTED`], else none.
pub unsafe fn get_float32<S: Slave>(
    c: *mut c_void,
    vr: *const u32,
    n: usize,
    value: *mut f32,
    n_values: usize,
) -> FmiStatus {
    // SAFETY: the crate's contract.
    unsafe {
        match S::FLOAT32_CONVERTED {
            true => {
                instance::get_as::<S, Fmi3Logger, f32>(c, (vr, n), (value, n_values), |v| v as f32)
            }
            false => none_of_type::<S, Fmi3Logger>(c, n, "fmi3GetFloat32"),
        }
    }
}

/// `fmi3SetFloat32`: the variables converted where [`Slave::FLOAT32_CONVERTED`], else none.
pub unsafe fn set_float32<S: Slave>(
    c: *mut c_void,
    vr: *const u32,
    n: usize,
    value: *const f32,
    n_values: usize,
) -> FmiStatus {
    // SAFETY: the crate's contract.
    unsafe {
        match S::FLOAT32_CONVERTED {
            true => {
                instance::set_as::<S, Fmi3Logger, f32>(c, (vr, n), (value, n_values), f64::from)
            }
            false => none_of_type::<S, Fmi3Logger>(c, n, "fmi3SetFloat32"),
        }
    }
}

/// `fmi3GetFloat64` (scalars: one value per reference).
pub unsafe fn get_float64<S: Slave>(
    c: *mut c_void,
    vr: *const u32,
    n: usize,
    value: *mut f64,
    n_values: usize,
) -> FmiStatus {
    // SAFETY: the crate's contract.
    unsafe { instance::get::<S, Fmi3Logger>(c, vr, n, value, n_values) }
}

/// `fmi3SetFloat64` (scalars: one value per reference).
pub unsafe fn set_float64<S: Slave>(
    c: *mut c_void,
    vr: *const u32,
    n: usize,
    value: *const f64,
    n_values: usize,
) -> FmiStatus {
    // SAFETY: the crate's contract.
    unsafe { instance::set::<S, Fmi3Logger>(c, vr, n, value, n_values) }
}

/// `fmi3DoStep`: no events, no early return; the last successful time is the step's end. A
/// refused step is [`Slave::REFUSED_STEP`], with the model's message logged.
pub unsafe fn do_step<S: Slave>(
    c: *mut c_void,
    t: f64,
    h: f64,
    flags: [*mut bool; 3],
    last_successful_time: *mut f64,
) -> FmiStatus {
    let mut end = None;
    // SAFETY: the crate's contract.
    let status = unsafe {
        with::<S>(c, |i| {
            let stepped = i.slave.do_step(t, h);
            if stepped.is_ok() {
                i.time = t + h;
            }
            let status = i.status_as(S::REFUSED_STEP, stepped);
            end = Some(i.time);
            status
        })
    };
    for flag in flags {
        // SAFETY: out-parameters from the importer, each null or valid.
        if let Some(flag) = unsafe { flag.as_mut() } {
            *flag = false;
        }
    }
    // SAFETY: as above.
    if let (Some(last), Some(end)) = (unsafe { last_successful_time.as_mut() }, end) {
        *last = end;
    }
    status
}

/// `fmi3GetNumberOfContinuousStates` / `fmi3GetNumberOfEventIndicators`: `count` into `n`.
pub unsafe fn number_of<M: ModelExchange>(
    c: *mut c_void,
    n: *mut usize,
    count: usize,
) -> FmiStatus {
    // SAFETY: the crate's contract.
    unsafe {
        with::<M>(c, |i| match n.is_null() {
            true => i.status(Err("null count out-parameter".into())),
            false => {
                put(n, count);
                OK
            }
        })
    }
}

/// `fmi3UpdateDiscreteStates`'s out-parameters: update needed, terminate, nominals changed,
/// values changed, next time defined; then the next time.
pub type DiscreteFlags = ([*mut bool; 5], *mut f64);

/// `fmi3UpdateDiscreteStates`: one round, which always ends the iteration.
pub unsafe fn update_discrete_states<M: ModelExchange>(
    c: *mut c_void,
    (flags, next_time): DiscreteFlags,
) -> FmiStatus {
    // SAFETY: the crate's contract.
    unsafe {
        with::<M>(c, |i| {
            let round = i.slave.update_discrete_states();
            let next = round.next_event_time;
            let values = [false, false, false, round.states_changed, next.is_some()];
            for (flag, value) in flags.into_iter().zip(values) {
                put(flag, value);
            }
            put(next_time, next.unwrap_or(0.0));
            OK
        })
    }
}

/// `fmi3CompletedIntegratorStep`: no step event, no request to end.
pub unsafe fn completed_integrator_step<M: ModelExchange>(
    c: *mut c_void,
    enter_event_mode: *mut bool,
    terminate: *mut bool,
) -> FmiStatus {
    // SAFETY: the crate's contract.
    unsafe {
        with::<M>(c, |_| {
            put(enter_event_mode, false);
            put(terminate, false);
            OK
        })
    }
}

/// Every FMI 3.0 symbol for `$slave`: Co-Simulation (see [`crate::export_co_simulation!`]),
/// or with `model_exchange` also Model Exchange and FMU state (see [`crate::export_model!`]).
#[macro_export]
macro_rules! export_fmi3 {
    ($slave:ty) => {
        $crate::export_fmi3!(@common $slave);
        const _: () = {
            use std::ffi::c_void;

            /// FMI 3.0 `fmi3InstantiateModelExchange`: not this FMU's interface (null).
            #[no_mangle]
            pub extern "C" fn fmi3InstantiateModelExchange() -> *mut c_void {
                std::ptr::null_mut()
            }
            $crate::fmi3_unsupported!($slave: fmi3EnterEventMode, fmi3GetFMUState, fmi3SetFMUState, fmi3FreeFMUState, fmi3SerializedFMUStateSize, fmi3SerializeFMUState, fmi3DeserializeFMUState, fmi3UpdateDiscreteStates, fmi3EnterContinuousTimeMode, fmi3CompletedIntegratorStep, fmi3SetTime, fmi3SetContinuousStates, fmi3GetContinuousStateDerivatives, fmi3GetEventIndicators, fmi3GetContinuousStates, fmi3GetNominalsOfContinuousStates, fmi3GetNumberOfEventIndicators, fmi3GetNumberOfContinuousStates);
        };
    };
    ($model:ty, model_exchange) => {
        $crate::export_fmi3!(@common $model);
        $crate::export_fmi3!(@state $model);
        $crate::export_fmi3!(@model_exchange $model);
    };
    (@common $slave:ty) => {
        const _: () = {
            use std::ffi::{c_char, c_void};
            use $crate::fmi3 as f;

            /// FMI 3.0 `fmi3GetVersion`.
            #[no_mangle]
            pub extern "C" fn fmi3GetVersion() -> *const c_char {
                c"3.0".as_ptr()
            }
            /// FMI 3.0 `fmi3SetDebugLogging`: accepted.
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetDebugLogging(c: *mut c_void, _on: bool, _n: usize, _cat: *const *const c_char) -> f::FmiStatus {
                // SAFETY: the FMI calling contract.
                unsafe { f::with::<$slave>(c, |_| f::OK) }
            }
            /// FMI 3.0 `fmi3InstantiateCoSimulation`.
            #[no_mangle]
            pub unsafe extern "C" fn fmi3InstantiateCoSimulation(name: *const c_char, token: *const c_char, resources: *const c_char, _visible: bool, _logging: bool, event_mode_used: bool, _early_return: bool, _required: *const u32, _n_required: usize, environment: *mut c_void, log: f::Log, _intermediate: *mut c_void) -> *mut c_void {
                // SAFETY: the FMI calling contract.
                unsafe { f::instantiate::<$slave>(name, token, resources, event_mode_used, environment, log) }
            }
            /// FMI 3.0 `fmi3InstantiateScheduledExecution`: not this FMU's interface (null).
            #[no_mangle]
            pub extern "C" fn fmi3InstantiateScheduledExecution() -> *mut c_void {
                std::ptr::null_mut()
            }
            /// FMI 3.0 `fmi3FreeInstance`.
            #[no_mangle]
            pub unsafe extern "C" fn fmi3FreeInstance(c: *mut c_void) {
                // SAFETY: the FMI calling contract.
                unsafe { f::free::<$slave>(c) }
            }
            /// FMI 3.0 `fmi3EnterInitializationMode`.
            #[no_mangle]
            pub unsafe extern "C" fn fmi3EnterInitializationMode(c: *mut c_void, _tol_on: bool, _tol: f64, start: f64, _stop_on: bool, _stop: f64) -> f::FmiStatus {
                // SAFETY: the FMI calling contract.
                unsafe { f::enter_initialization::<$slave>(c, start) }
            }
            /// FMI 3.0 `fmi3ExitInitializationMode`.
            #[no_mangle]
            pub unsafe extern "C" fn fmi3ExitInitializationMode(c: *mut c_void) -> f::FmiStatus {
                // SAFETY: the FMI calling contract.
                unsafe { $crate::instance::exit_initialization::<$slave, f::Fmi3Logger>(c) }
            }
            /// FMI 3.0 `fmi3EnterStepMode`.
            #[no_mangle]
            pub unsafe extern "C" fn fmi3EnterStepMode(c: *mut c_void) -> f::FmiStatus {
                // SAFETY: the FMI calling contract.
                unsafe { f::with::<$slave>(c, |_| f::OK) }
            }
            /// FMI 3.0 `fmi3Terminate`.
            #[no_mangle]
            pub unsafe extern "C" fn fmi3Terminate(c: *mut c_void) -> f::FmiStatus {
                // SAFETY: the FMI calling contract.
                unsafe { $crate::instance::terminate::<$slave, f::Fmi3Logger>(c) }
            }
            /// FMI 3.0 `fmi3Reset`.
            #[no_mangle]
            pub unsafe extern "C" fn fmi3Reset(c: *mut c_void) -> f::FmiStatus {
                // SAFETY: the FMI calling contract.
                unsafe { $crate::instance::reset::<$slave, f::Fmi3Logger>(c) }
            }
            $crate::fmi3_floats!($slave: fmi3GetFloat64, fmi3SetFloat64 = f64, get_float64, set_float64; fmi3GetFloat32, fmi3SetFloat32 = f32, get_float32, set_float32);
            /// FMI 3.0 `fmi3DoStep`.
            #[no_mangle]
            pub unsafe extern "C" fn fmi3DoStep(c: *mut c_void, t: f64, h: f64, _no_prior: bool, event: *mut bool, terminate: *mut bool, early: *mut bool, last: *mut f64) -> f::FmiStatus {
                // SAFETY: the FMI calling contract.
                unsafe { f::do_step::<$slave>(c, t, h, [event, terminate, early], last) }
            }
            $crate::fmi3_none_of_type!($slave: fmi3GetInt8, fmi3GetUInt8, fmi3GetInt16, fmi3GetUInt16, fmi3GetInt32, fmi3GetUInt32, fmi3GetInt64, fmi3GetUInt64, fmi3GetBoolean, fmi3GetString, fmi3GetBinary, fmi3GetClock, fmi3SetInt8, fmi3SetUInt8, fmi3SetInt16, fmi3SetUInt16, fmi3SetInt32, fmi3SetUInt32, fmi3SetInt64, fmi3SetUInt64, fmi3SetBoolean, fmi3SetString, fmi3SetBinary, fmi3SetClock);
            $crate::fmi3_unsupported!($slave: fmi3ActivateModelPartition, fmi3EnterConfigurationMode, fmi3EvaluateDiscreteStates, fmi3ExitConfigurationMode, fmi3GetAdjointDerivative, fmi3GetDirectionalDerivative, fmi3GetIntervalDecimal, fmi3GetIntervalFraction, fmi3GetNumberOfVariableDependencies, fmi3GetOutputDerivatives, fmi3GetShiftDecimal, fmi3GetShiftFraction, fmi3GetVariableDependencies, fmi3SetIntervalDecimal, fmi3SetIntervalFraction, fmi3SetShiftDecimal, fmi3SetShiftFraction);
        };
    };
    (@state $model:ty) => {
        $crate::fmu_state_symbols!($model, $crate::fmi3::Fmi3Logger, u8: fmi3GetFMUState, fmi3SetFMUState, fmi3FreeFMUState, fmi3SerializedFMUStateSize, fmi3SerializeFMUState, fmi3DeserializeFMUState);
    };
    (@model_exchange $model:ty) => {
        const _: () = {
            use std::ffi::{c_char, c_void};
            use $crate::fmi3::{self as f, Fmi3Logger as L, FmiStatus};
            use $crate::model_exchange as me;
            use $crate::ModelExchange;

            /// FMI 3.0 `fmi3InstantiateModelExchange`.
            #[no_mangle]
            pub unsafe extern "C" fn fmi3InstantiateModelExchange(name: *const c_char, token: *const c_char, resources: *const c_char, _visible: bool, _logging: bool, environment: *mut c_void, log: f::Log) -> *mut c_void {
                // SAFETY: the FMI calling contract.
                unsafe { f::instantiate_model_exchange::<$model>(name, token, resources, environment, log) }
            }
            /// FMI 3.0 `fmi3EnterEventMode`.
            #[no_mangle]
            pub unsafe extern "C" fn fmi3EnterEventMode(c: *mut c_void) -> FmiStatus {
                // SAFETY: the FMI calling contract.
                unsafe { f::with::<$model>(c, |_| f::OK) }
            }
            $crate::model_exchange_arrays!($model, L: fmi3GetContinuousStates => States, fmi3GetContinuousStateDerivatives => Derivatives, fmi3GetNominalsOfContinuousStates => Nominals, fmi3GetEventIndicators => Indicators);
            /// FMI 3.0 `fmi3SetTime`.
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetTime(c: *mut c_void, t: f64) -> FmiStatus {
                // SAFETY: the FMI calling contract.
                unsafe { me::set_time::<$model, L>(c, t) }
            }
            /// FMI 3.0 `fmi3SetContinuousStates`.
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetContinuousStates(c: *mut c_void, x: *const f64, n: usize) -> FmiStatus {
                // SAFETY: the FMI calling contract.
                unsafe { me::set_states::<$model, L>(c, x, n) }
            }
            /// FMI 3.0 `fmi3GetNumberOfContinuousStates`.
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetNumberOfContinuousStates(c: *mut c_void, n: *mut usize) -> FmiStatus {
                // SAFETY: the FMI calling contract.
                unsafe { f::number_of::<$model>(c, n, <$model as ModelExchange>::STATES) }
            }
            /// FMI 3.0 `fmi3GetNumberOfEventIndicators`.
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetNumberOfEventIndicators(c: *mut c_void, n: *mut usize) -> FmiStatus {
                // SAFETY: the FMI calling contract.
                unsafe { f::number_of::<$model>(c, n, <$model as ModelExchange>::INDICATORS) }
            }
            /// FMI 3.0 `fmi3UpdateDiscreteStates`.
            #[no_mangle]
            pub unsafe extern "C" fn fmi3UpdateDiscreteStates(c: *mut c_void, needed: *mut bool, terminate: *mut bool, nominals: *mut bool, values: *mut bool, next_defined: *mut bool, next: *mut f64) -> FmiStatus {
                // SAFETY: the FMI calling contract.
                unsafe { f::update_discrete_states::<$model>(c, ([needed, terminate, nominals, values, next_defined], next)) }
            }
            /// FMI 3.0 `fmi3EnterContinuousTimeMode`.
            #[no_mangle]
            pub unsafe extern "C" fn fmi3EnterContinuousTimeMode(c: *mut c_void) -> FmiStatus {
                // SAFETY: the FMI calling contract.
                unsafe { f::with::<$model>(c, |_| f::OK) }
            }
            /// FMI 3.0 `fmi3CompletedIntegratorStep`.
            #[no_mangle]
            pub unsafe extern "C" fn fmi3CompletedIntegratorStep(c: *mut c_void, _no_prior: bool, event: *mut bool, terminate: *mut bool) -> FmiStatus {
                // SAFETY: the FMI calling contract.
                unsafe { f::completed_integrator_step::<$model>(c, event, terminate) }
            }
        };
    };
}

/// The getter and setter of each float type, over the functions that convert it.
#[macro_export]
#[doc(hidden)]
macro_rules! fmi3_floats {
    ($slave:ty: $($get:ident, $set:ident = $t:ty, $getter:ident, $setter:ident);*) => {$(
        #[doc = concat!("FMI 3.0 `", stringify!($get), "`.")]
        #[no_mangle]
        pub unsafe extern "C" fn $get(c: *mut c_void, vr: *const u32, n: usize, v: *mut $t, nv: usize) -> $crate::fmi3::FmiStatus {
            // SAFETY: the FMI calling contract.
            unsafe { $crate::fmi3::$getter::<$slave>(c, vr, n, v, nv) }
        }
        #[doc = concat!("FMI 3.0 `", stringify!($set), "`.")]
        #[no_mangle]
        pub unsafe extern "C" fn $set(c: *mut c_void, vr: *const u32, n: usize, v: *const $t, nv: usize) -> $crate::fmi3::FmiStatus {
            // SAFETY: the FMI calling contract.
            unsafe { $crate::fmi3::$setter::<$slave>(c, vr, n, v, nv) }
        }
    )*};
}

/// Getters and setters of types without variables (see [`none_of_type()`]).
#[macro_export]
#[doc(hidden)]
macro_rules! fmi3_none_of_type {
    ($slave:ty: $($name:ident),*) => {$(
        #[doc = concat!("FMI 3.0 `", stringify!($name), "`: no variables of this type.")]
        #[no_mangle]
        pub unsafe extern "C" fn $name(c: *mut c_void, _vr: *const u32, n: usize) -> $crate::fmi3::FmiStatus {
            // SAFETY: the FMI calling contract.
            unsafe { $crate::fmi3::none_of_type::<$slave, $crate::fmi3::Fmi3Logger>(c, n, stringify!($name)) }
        }
    )*};
}

/// Functions the FMU does not offer (see [`unsupported()`]); the extra arguments are ignored.
#[macro_export]
#[doc(hidden)]
macro_rules! fmi3_unsupported {
    ($slave:ty: $($name:ident),*) => {$(
        #[doc = concat!("FMI 3.0 `", stringify!($name), "`: not offered by this FMU.")]
        #[no_mangle]
        pub unsafe extern "C" fn $name(c: *mut c_void) -> $crate::fmi3::FmiStatus {
            // SAFETY: the FMI calling contract.
            unsafe { $crate::fmi3::unsupported::<$slave, $crate::fmi3::Fmi3Logger>(c, stringify!($name)) }
        }
    )*};
}
