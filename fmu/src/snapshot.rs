//! FMU state handling shared by the FMI 2.0 and 3.0 ABIs: snapshots behind opaque pointers.

use std::ffi::c_void;
use std::ptr;

use crate::model::{Instance, Snapshot};

/// Stores the instance's state in `*slot`, reusing a snapshot already there.
///
/// # Safety
/// `slot` is null or points to null or to a pointer from this module.
pub unsafe fn get(instance: &Instance, slot: *mut *mut c_void) -> bool {
    if slot.is_null() {
        return false;
    }
    let snapshot = instance.snapshot();
    // SAFETY: per the contract above.
    unsafe {
        match ((*slot) as *mut Snapshot).as_mut() {
            Some(old) => *old = snapshot,
            None => *slot = Box::into_raw(Box::new(snapshot)) as *mut c_void,
        }
    }
    true
}

/// Restores the instance from `state`.
///
/// # Safety
/// `state` is null or a pointer from this module.
pub unsafe fn set(instance: &mut Instance, state: *mut c_void) -> bool {
    // SAFETY: per the contract above.
    match unsafe { (state as *const Snapshot).as_ref() } {
        Some(s) => {
            instance.restore(s);
            true
        }
        None => false,
    }
}

/// Frees `*slot` and nulls it.
///
/// # Safety
/// `slot` is null or points to null or to a pointer from this module.
pub unsafe fn free(slot: *mut *mut c_void) {
    if !slot.is_null() {
        // SAFETY: per the contract above.
        unsafe {
            if !(*slot).is_null() {
                drop(Box::from_raw(*slot as *mut Snapshot));
            }
            *slot = ptr::null_mut();
        }
    }
}

/// Writes `state` into `bytes` (at least [`Snapshot::BYTES`] long).
///
/// # Safety
/// `state` is null or a pointer from this module; `bytes` holds `size` bytes.
pub unsafe fn serialize(state: *mut c_void, bytes: *mut u8, size: usize) -> bool {
    // SAFETY: per the contract above.
    match unsafe { (state as *const Snapshot).as_ref() } {
        Some(s) if size >= Snapshot::BYTES && !bytes.is_null() => {
            let data = s.to_bytes();
            // SAFETY: `bytes` is not null and holds at least `data.len()` bytes (both checked above).
            unsafe { ptr::copy_nonoverlapping(data.as_ptr(), bytes, data.len()) };
            true
        }
        _ => false,
    }
}

/// Reads a snapshot from `bytes` into a new `*slot`.
///
/// # Safety
/// `bytes` holds `size` bytes; `slot` is writable.
pub unsafe fn deserialize(bytes: *const u8, size: usize, slot: *mut *mut c_void) -> bool {
    if bytes.is_null() || slot.is_null() {
        return false;
    }
    // SAFETY: per the contract above.
    match Snapshot::from_bytes(unsafe { std::slice::from_raw_parts(bytes, size) }) {
        Some(s) => {
            // SAFETY: `slot` is not null (checked above): the host's out-parameter for the state.
            unsafe { *slot = Box::into_raw(Box::new(s)) as *mut c_void };
            true
        }
        None => false,
    }
}
