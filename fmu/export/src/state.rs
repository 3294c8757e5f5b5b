//! FMU state, the same calls in FMI 2.0 and 3.0: a saved state is a boxed
//! [`Snapshots::State`] behind an opaque pointer, serialized to [`Snapshots::SERIALIZED_BYTES`].

use std::ffi::c_void;

use crate::instance::{with, FmiStatus, Logger, ERROR, OK};
use crate::{slice, slice_mut, Snapshots};

/// A state's opaque pointer, as the importer holds it.
fn boxed<S: Snapshots>(state: *mut c_void) -> *mut S::State {
    state as *mut S::State
}

/// `fmi2GetFMUstate` / `fmi3GetFMUState`: into `*slot`, reusing a state already there.
///
/// # Safety
/// The crate's contract: `c` a live handle or null; `slot` null or valid, holding null or a
/// state this FMU made.
pub unsafe fn get<S: Snapshots, L: Logger>(c: *mut c_void, slot: *mut *mut c_void) -> FmiStatus {
    // SAFETY: the contract above.
    unsafe {
        with::<S, L>(c, |i| {
            let Some(slot) = slot.as_mut() else {
                return i.status(Err("null FMU state slot".into()));
            };
            let snapshot = i.slave.snapshot();
            match boxed::<S>(*slot).as_mut() {
                Some(old) => *old = snapshot,
                None => *slot = Box::into_raw(Box::new(snapshot)) as *mut c_void,
            }
            OK
        })
    }
}

/// `fmi2SetFMUstate` / `fmi3SetFMUState`.
///
/// # Safety
/// The crate's contract: `c` a live handle or null; `state` null or a state this FMU made.
pub unsafe fn set<S: Snapshots, L: Logger>(c: *mut c_void, state: *mut c_void) -> FmiStatus {
    // SAFETY: the contract above.
    unsafe {
        with::<S, L>(c, |i| match boxed::<S>(state).as_ref() {
            Some(state) => {
                i.slave.restore(state);
                OK
            }
            None => i.status(Err("null FMU state".into())),
        })
    }
}

/// `fmi2FreeFMUstate` / `fmi3FreeFMUState`: frees `*slot` and nulls it.
///
/// # Safety
/// The crate's contract: `c` a live handle or null; `slot` null or valid, holding null or a
/// state this FMU made and has not freed.
pub unsafe fn free<S: Snapshots, L: Logger>(c: *mut c_void, slot: *mut *mut c_void) -> FmiStatus {
    // SAFETY: the contract above.
    unsafe {
        with::<S, L>(c, |_| {
            if let Some(slot) = slot.as_mut() {
                if !slot.is_null() {
                    drop(Box::from_raw(boxed::<S>(*slot)));
                }
                *slot = std::ptr::null_mut();
            }
            OK
        })
    }
}

/// `fmi2SerializedFMUstateSize` / `fmi3SerializedFMUStateSize`.
///
/// # Safety
/// The crate's contract: `c` a live handle or null; `size` null or valid.
pub unsafe fn size<S: Snapshots, L: Logger>(c: *mut c_void, size: *mut usize) -> FmiStatus {
    // SAFETY: the contract above.
    unsafe {
        with::<S, L>(c, |_| match size.as_mut() {
            Some(size) => {
                *size = S::SERIALIZED_BYTES;
                OK
            }
            None => ERROR,
        })
    }
}

/// `fmi2SerializeFMUstate` / `fmi3SerializeFMUState`: into `bytes[..n]`.
///
/// # Safety
/// The crate's contract: `c` a live handle or null; `state` null or a state this FMU made;
/// `bytes` null or valid for `n` writes.
pub unsafe fn serialize<S: Snapshots, L: Logger>(
    c: *mut c_void,
    state: *mut c_void,
    bytes: *mut u8,
    n: usize,
) -> FmiStatus {
    // SAFETY: the contract above.
    unsafe {
        with::<S, L>(c, |i| {
            match (boxed::<S>(state).as_ref(), slice_mut(bytes, n)) {
                (Some(state), Some(out)) => {
                    let data = S::to_bytes(state);
                    match out.get_mut(..data.len()) {
                        Some(out) => {
                            out.copy_from_slice(&data);
                            OK
                        }
                        None => i.status(Err(format!("{n} bytes hold no FMU state"))),
                    }
                }
                _ => i.status(Err("null FMU state or array".into())),
            }
        })
    }
}

/// `fmi2DeSerializeFMUstate` / `fmi3DeserializeFMUState`: a new state in `*slot`.
///
/// # Safety
/// The crate's contract: `c` a live handle or null; `bytes` null or valid for `n` reads;
/// `slot` null or valid.
pub unsafe fn deserialize<S: Snapshots, L: Logger>(
    c: *mut c_void,
    bytes: *const u8,
    n: usize,
    slot: *mut *mut c_void,
) -> FmiStatus {
    // SAFETY: the contract above.
    unsafe {
        with::<S, L>(c, |i| {
            let state = slice(bytes, n).and_then(S::from_bytes);
            match (state, slot.as_mut()) {
                (Some(state), Some(slot)) => {
                    *slot = Box::into_raw(Box::new(state)) as *mut c_void;
                    OK
                }
                _ => i.status(Err(
                    "serialized FMU state has the wrong size or content".into()
                )),
            }
        })
    }
}

/// The six FMU-state symbols of one version, named by it; `$byte` is its serialized byte type.
#[macro_export]
#[doc(hidden)]
macro_rules! fmu_state_symbols {
    ($model:ty, $logger:ty, $byte:ty: $get:ident, $set:ident, $free:ident, $size:ident, $serialize:ident, $deserialize:ident) => {
        const _: () = {
            use std::ffi::c_void;
            use $crate::instance::FmiStatus;
            use $crate::state;

            #[doc = concat!("`", stringify!($get), "`.")]
            #[no_mangle]
            pub unsafe extern "C" fn $get(c: *mut c_void, s: *mut *mut c_void) -> FmiStatus {
                // SAFETY: the FMI calling contract.
                unsafe { state::get::<$model, $logger>(c, s) }
            }
            #[doc = concat!("`", stringify!($set), "`.")]
            #[no_mangle]
            pub unsafe extern "C" fn $set(c: *mut c_void, s: *mut c_void) -> FmiStatus {
                // SAFETY: the FMI calling contract.
                unsafe { state::set::<$model, $logger>(c, s) }
            }
            #[doc = concat!("`", stringify!($free), "`.")]
            #[no_mangle]
            pub unsafe extern "C" fn $free(c: *mut c_void, s: *mut *mut c_void) -> FmiStatus {
                // SAFETY: the FMI calling contract.
                unsafe { state::free::<$model, $logger>(c, s) }
            }
            #[doc = concat!("`", stringify!($size), "`.")]
            #[no_mangle]
            pub unsafe extern "C" fn $size(
                c: *mut c_void,
                _s: *mut c_void,
                n: *mut usize,
            ) -> FmiStatus {
                // SAFETY: the FMI calling contract.
                unsafe { state::size::<$model, $logger>(c, n) }
            }
            #[doc = concat!("`", stringify!($serialize), "`.")]
            #[no_mangle]
            pub unsafe extern "C" fn $serialize(
                c: *mut c_void,
                s: *mut c_void,
                bytes: *mut $byte,
                n: usize,
            ) -> FmiStatus {
                // SAFETY: the FMI calling contract.
                unsafe { state::serialize::<$model, $logger>(c, s, bytes as *mut u8, n) }
            }
            #[doc = concat!("`", stringify!($deserialize), "`.")]
            #[no_mangle]
            pub unsafe extern "C" fn $deserialize(
                c: *mut c_void,
                bytes: *const $byte,
                n: usize,
                s: *mut *mut c_void,
            ) -> FmiStatus {
                // SAFETY: the FMI calling contract.
                unsafe { state::deserialize::<$model, $logger>(c, bytes as *const u8, n, s) }
            }
        };
    };
}
