//! What both versions share: an instance (the model and the environment's logger), the calls
//! through its handle, and the value arrays. FmiStatus codes are the same numbers in FMI 2.0 and 3.0.

use std::ffi::{c_int, c_void};

use crate::{slice, slice_mut, Slave};

/// `fmi2Status` / `fmi3Status`.
pub type FmiStatus = c_int;
/// `fmi2OK` / `fmi3OK`.
pub const OK: FmiStatus = 0;
/// `fmi2Error` / `fmi3Error`.
pub const ERROR: FmiStatus = 3;

/// The environment's logging callback of one version.
pub trait Logger {
    /// Passes `message` with `status` to the environment.
    fn log(&self, status: FmiStatus, message: &str);
}

/// An instance: the model, the environment's logger, the time of its last step.
pub struct Instance<S, L> {
    /// The model.
    pub slave: S,
    /// The environment's callback.
    pub logger: L,
    /// The end of the last successful step (or the start time).
    pub time: f64,
}

impl<S: Slave, L: Logger> Instance<S, L> {
    /// Runs `call` on the model: OK, or Error with the error logged.
    pub fn run(&mut self, call: impl FnOnce(&mut S) -> Result<(), String>) -> FmiStatus {
        let result = call(&mut self.slave);
        self.status(result)
    }

    /// OK, or Error with the error logged.
    pub fn status(&self, result: Result<(), String>) -> FmiStatus {
        self.status_as(ERROR, result)
    }

    /// OK, or `failed` with the error logged.
    pub fn status_as(&self, failed: FmiStatus, result: Result<(), String>) -> FmiStatus {
        match result {
            Ok(()) => OK,
            Err(e) => {
                self.logger.log(failed, &e);
                failed
            }
        }
    }
}

/// Writes `value` through the importer's out-parameter `out`, if it is not null.
///
/// # Safety
/// The crate's contract: `out` is null or valid for one write.
pub unsafe fn put<T>(out: *mut T, value: T) {
    // SAFETY: the contract above.
    if let Some(out) = unsafe { out.as_mut() } {
        *out = value;
    }
}

/// `fill` writes the importer's array `out` of `n` entries, which must be `expected` long.
///
/// # Safety
/// The crate's contract: `out` is null or valid for `n` writes.
pub unsafe fn write_array(
    out: *mut f64,
    n: usize,
    expected: usize,
    fill: impl FnOnce(&mut [f64]),
) -> Result<(), String> {
    // SAFETY: the contract above.
    match unsafe { slice_mut(out, n) } {
        Some(out) if n == expected => {
            fill(out);
            Ok(())
        }
        Some(_) => Err(format!("an array of {n} entries where {expected} are")),
        None => Err("null array with a nonzero count".into()),
    }
}

/// The importer's array `x` of `n` entries, which must be `expected` long.
///
/// # Safety
/// The crate's contract: `x` is null or valid for `n` reads.
pub unsafe fn read_array<'a>(
    x: *const f64,
    n: usize,
    expected: usize,
) -> Result<&'a [f64], String> {
    // SAFETY: the contract above.
    match unsafe { slice(x, n) } {
        Some(x) if n == expected => Ok(x),
        Some(_) => Err(format!("an array of {n} entries where {expected} are")),
        None => Err("null array with a nonzero count".into()),
    }
}

/// A new handle for `slave`.
pub fn into_handle<S: Slave, L: Logger>(slave: S, logger: L, time: f64) -> *mut c_void {
    Box::into_raw(Box::new(Instance {
        slave,
        logger,
        time,
    })) as *mut c_void
}

/// Frees a handle [`into_handle`] made (null: nothing).
///
/// # Safety
/// The crate's contract: `c` is null or a live handle, freed once.
pub unsafe fn free<S: Slave, L: Logger>(c: *mut c_void) {
    if !c.is_null() {
        // SAFETY: made by Box::into_raw in `into_handle`, freed once by the contract.
        drop(unsafe { Box::from_raw(c as *mut Instance<S, L>) });
    }
}

/// Runs `call` on the instance behind `c`; Error for a null handle.
///
/// # Safety
/// The crate's contract: `c` is null or a live handle [`into_handle`] made.
pub unsafe fn with<S: Slave, L: Logger>(
    c: *mut c_void,
    call: impl FnOnce(&mut Instance<S, L>) -> FmiStatus,
) -> FmiStatus {
    // SAFETY: the contract above.
    match unsafe { (c as *mut Instance<S, L>).as_mut() } {
        Some(i) => call(i),
        None => ERROR,
    }
}

/// Reads `vr[..n]` into `value[..n_values]` (scalars: the counts must agree).
///
/// # Safety
/// The crate's contract: `c` a live handle or null; `vr` valid for `n`, `value` for `n_values`.
pub unsafe fn get<S: Slave, L: Logger>(
    c: *mut c_void,
    vr: *const u32,
    n: usize,
    value: *mut f64,
    n_values: usize,
) -> FmiStatus {
    // SAFETY: the contract above.
    unsafe { get_as::<S, L, f64>(c, (vr, n), (value, n_values), |v| v) }
}

/// [`get`] into values of type `T`, each converted by `to`.
///
/// # Safety
/// As [`get`].
pub unsafe fn get_as<S: Slave, L: Logger, T>(
    c: *mut c_void,
    (vr, n): (*const u32, usize),
    (value, n_values): (*mut T, usize),
    to: fn(f64) -> T,
) -> FmiStatus {
    // SAFETY: the contract above.
    let (vrs, values) = unsafe { (slice(vr, n), slice_mut(value, n_values)) };
    // SAFETY: the contract above.
    unsafe {
        with::<S, L>(c, |i| {
            let read = paired(vrs, values).and_then(|(vrs, values)| {
                vrs.iter().zip(values).try_for_each(|(vr, v)| {
                    *v = to(i.slave.get(*vr)?);
                    Ok(())
                })
            });
            i.status(read)
        })
    }
}

/// Sets `vr[..n]` from `value[..n_values]` (scalars: the counts must agree).
///
/// # Safety
/// The crate's contract: `c` a live handle or null; `vr` valid for `n`, `value` for `n_values`.
pub unsafe fn set<S: Slave, L: Logger>(
    c: *mut c_void,
    vr: *const u32,
    n: usize,
    value: *const f64,
    n_values: usize,
) -> FmiStatus {
    // SAFETY: the contract above.
    unsafe { set_as::<S, L, f64>(c, (vr, n), (value, n_values), |v| v) }
}

/// [`set`] from values of type `T`, each converted by `from`.
///
/// # Safety
/// As [`set`].
pub unsafe fn set_as<S: Slave, L: Logger, T: Copy>(
    c: *mut c_void,
    (vr, n): (*const u32, usize),
    (value, n_values): (*const T, usize),
    from: fn(T) -> f64,
) -> FmiStatus {
    // SAFETY: the contract above.
    let (vrs, values) = unsafe { (slice(vr, n), slice(value, n_values)) };
    // SAFETY: the contract above.
    unsafe {
        with::<S, L>(c, |i| {
            let set = paired(vrs, values).and_then(|(vrs, values)| {
                vrs.iter()
                    .zip(values)
                    .try_for_each(|(vr, v)| i.slave.set(*vr, from(*v)))
            });
            i.status(set)
        })
    }
}

/// Both arrays, of equal length; Err for a null one or a count mismatch.
fn paired<A: AsRef<[u32]>, B: AsRef<[T]>, T>(
    vrs: Option<A>,
    values: Option<B>,
) -> Result<(A, B), String> {
    match (vrs, values) {
        (Some(v), Some(x)) if v.as_ref().len() == x.as_ref().len() => Ok((v, x)),
        (Some(_), Some(_)) => Err("one value per (scalar) variable".into()),
        _ => Err("null array with a nonzero count".into()),
    }
}

/// `fmi2ExitInitializationMode` / `fmi3ExitInitializationMode`.
///
/// # Safety
/// The crate's contract: `c` is null or a live handle.
pub unsafe fn exit_initialization<S: Slave, L: Logger>(c: *mut c_void) -> FmiStatus {
    // SAFETY: the contract above.
    unsafe { with::<S, L>(c, |i| i.run(|s| s.exit_initialization())) }
}

/// `fmi2Terminate` / `fmi3Terminate`.
///
/// # Safety
/// The crate's contract: `c` is null or a live handle.
pub unsafe fn terminate<S: Slave, L: Logger>(c: *mut c_void) -> FmiStatus {
    // SAFETY: the contract above.
    unsafe { with::<S, L>(c, |i| i.run(|s| s.terminate())) }
}

/// `fmi2Reset` / `fmi3Reset`: the model and the time back to their start.
///
/// # Safety
/// The crate's contract: `c` is null or a live handle.
pub unsafe fn reset<S: Slave, L: Logger>(c: *mut c_void) -> FmiStatus {
    // SAFETY: the contract above.
    unsafe {
        with::<S, L>(c, |i| {
            i.time = 0.0;
            i.run(|s| s.reset())
        })
    }
}

/// The handle of a model `instantiate` gave, or null with its error logged.
pub fn instantiated<S: Slave, L: Logger>(made: Result<S, String>, logger: L) -> *mut c_void {
    match made {
        Ok(slave) => into_handle(slave, logger, 0.0),
        Err(e) => {
            logger.log(ERROR, &e);
            std::ptr::null_mut()
        }
    }
}

/// A function this FMU does not offer (the modelDescription says so): logged, Error.
///
/// # Safety
/// The crate's contract: `c` is null or a live handle.
pub unsafe fn unsupported<S: Slave, L: Logger>(c: *mut c_void, name: &str) -> FmiStatus {
    // SAFETY: the contract above.
    unsafe {
        with::<S, L>(c, |i| {
            i.logger
                .log(ERROR, &format!("{name} is not supported by this FMU"));
            ERROR
        })
    }
}

/// A getter or setter of a type this FMU has no variables of: OK for none, else Error.
///
/// # Safety
/// The crate's contract: `c` is null or a live handle.
pub unsafe fn none_of_type<S: Slave, L: Logger>(c: *mut c_void, n: usize, name: &str) -> FmiStatus {
    // SAFETY: the contract above.
    unsafe {
        match n {
            0 => with::<S, L>(c, |_| OK),
            _ => unsupported::<S, L>(c, name),
        }
    }
}
