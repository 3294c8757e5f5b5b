//! FMI 2.0 and 3.0 C entry points, written once over traits: a model implements [`Slave`]
//! (Real/Float64 variables by value reference, initialization, steps, reset), and
//! [`export_co_simulation!`] generates every `fmi2*` and `fmi3*` symbol an importer loads. A
//! model that also implements [`ModelExchange`] (the importer integrates its continuous states)
//! and [`Snapshots`] (FMU state get, set and serialize) is exported by [`export_model!`], with
//! Co-Simulation and Model Exchange in one library.
//!
//! The C pointers are turned into slices by one checked helper ([`slice()`], [`slice_mut()`]) under
//! one SAFETY contract, the FMI calling contract: an instance handle is null or one this FMU
//! returned and has not freed; every array pointer is null only with a count of 0, and otherwise
//! valid for its count; strings are NUL-terminated; an FMU state is null or one this FMU made
//! and has not freed.
//!
//! | module | what |
//! |---|---|
//! | [`fmi2`] | the FMI 2.0 functions over a [`Slave`] |
//! | [`fmi3`] | the FMI 3.0 functions over a [`Slave`] |
//! | [`instance`] | what both share: the instance, calls through its handle, value arrays |
//! | [`model_exchange`] | the Model Exchange calls both versions share, over a [`ModelExchange`] |
//! | [`state`] | FMU state get, set, free and serialize, over [`Snapshots`] |

use std::ffi::{c_char, CStr};
use std::path::{Path, PathBuf};

pub mod fmi2;
pub mod fmi3;
pub mod instance;
pub mod model_exchange;
pub mod state;

/// A Co-Simulation model with Real (FMI 3: Float64) variables only.
pub trait Slave: Sized + 'static {
    /// The status of a refused doStep: Error, or Discard where the importer may go on (a
    /// shorter step, another point).
    const REFUSED_STEP: instance::FmiStatus = instance::ERROR;
    /// Answers the Float32 calls for its variables, converted (a test FMU whose description
    /// declares some of them Float32); otherwise it has no Float32 variables.
    const FLOAT32_CONVERTED: bool = false;
    /// A new instance named `name` with the importer's `token` (GUID or instantiation token),
    /// its resources in `resources`; Err (logged) refuses it.
    fn instantiate(name: &str, token: &str, resources: Option<&Path>) -> Result<Self, String>;
    /// Enters initialization mode at `start_time`.
    fn enter_initialization(&mut self, start_time: f64) -> Result<(), String>;
    /// Leaves initialization mode: the parameters take effect.
    fn exit_initialization(&mut self) -> Result<(), String>;
    /// The variable `vr`'s value.
    fn get(&self, vr: u32) -> Result<f64, String>;
    /// Sets the variable `vr`.
    fn set(&mut self, vr: u32, value: f64) -> Result<(), String>;
    /// One communication step from `t` to `t + h`.
    fn do_step(&mut self, t: f64, h: f64) -> Result<(), String>;
    /// Back to the state after instantiation.
    fn reset(&mut self) -> Result<(), String>;
    /// The end of the simulation.
    fn terminate(&mut self) -> Result<(), String> {
        Ok(())
    }
}

/// What one round of a Model Exchange event iteration did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Discrete {
    /// The continuous states changed (a rebound, a kick).
    pub states_changed: bool,
    /// The next time event, if one is due.
    pub next_event_time: Option<f64>,
}

/// A model the importer integrates (Model Exchange): its continuous states, their derivatives
/// and its event indicators. One event round always ends the iteration.
pub trait ModelExchange: Slave {
    /// Continuous states.
    const STATES: usize;
    /// Event indicators.
    const INDICATORS: usize;
    /// Sets the independent variable.
    fn set_time(&mut self, t: f64) -> Result<(), String>;
    /// The continuous states into `x` (`STATES` long).
    fn states(&self, x: &mut [f64]);
    /// Sets the continuous states from `x` (`STATES` long).
    fn set_states(&mut self, x: &[f64]) -> Result<(), String>;
    /// The states' derivatives into `dx` (`STATES` long).
    fn derivatives(&self, dx: &mut [f64]);
    /// The event indicators into `z` (`INDICATORS` long).
    fn indicators(&self, z: &mut [f64]);
    /// The event at the current time and state.
    fn update_discrete_states(&mut self) -> Discrete;
}

/// A model whose state the importer may save, restore and serialize (FMU state).
pub trait Snapshots: Slave {
    /// What a saved state holds.
    type State: 'static;
    /// Length of a serialized state, bytes.
    const SERIALIZED_BYTES: usize;
    /// The current state.
    fn snapshot(&self) -> Self::State;
    /// Back to a saved state.
    fn restore(&mut self, state: &Self::State);
    /// `state` as `SERIALIZED_BYTES` bytes.
    fn to_bytes(state: &Self::State) -> Vec<u8>;
    /// A state from bytes [`Snapshots::to_bytes`] wrote; None for any other bytes.
    fn from_bytes(bytes: &[u8]) -> Option<Self::State>;
}

/// `ptr[..n]`, or None for a null `ptr` with `n > 0`.
///
/// # Safety
/// The crate's contract: `ptr` is null or valid for `n` reads, for `'a`.
pub unsafe fn slice<'a, T>(ptr: *const T, n: usize) -> Option<&'a [T]> {
    match (ptr.is_null(), n) {
        (_, 0) => Some(&[]),
        (true, _) => None,
        // SAFETY: not null, and valid for n elements by the contract.
        (false, _) => Some(unsafe { std::slice::from_raw_parts(ptr, n) }),
    }
}

/// `ptr[..n]` for writing, or None for a null `ptr` with `n > 0`.
///
/// # Safety
/// The crate's contract: `ptr` is null or valid for `n` writes, for `'a`, and not aliased.
pub unsafe fn slice_mut<'a, T>(ptr: *mut T, n: usize) -> Option<&'a mut [T]> {
    match (ptr.is_null(), n) {
        (_, 0) => Some(&mut []),
        (true, _) => None,
        // SAFETY: not null, valid for n elements and unaliased by the contract.
        (false, _) => Some(unsafe { std::slice::from_raw_parts_mut(ptr, n) }),
    }
}

/// A C string's text, `default` for null.
///
/// # Safety
/// The crate's contract: `p` is null or NUL-terminated.
pub unsafe fn text(p: *const c_char, default: &str) -> String {
    if p.is_null() {
        return default.to_owned();
    }
    // SAFETY: not null and NUL-terminated by the contract.
    unsafe { CStr::from_ptr(p) }.to_string_lossy().into_owned()
}

/// The folder a resource location names: an FMI 2 `file:` URI or an FMI 3 path.
pub fn resource_dir(location: &str) -> Option<PathBuf> {
    if location.is_empty() {
        return None;
    }
    let path = match location.strip_prefix("file:") {
        Some(rest) => {
            let rest = rest.strip_prefix("//localhost").unwrap_or(rest);
            let rest = rest.trim_start_matches('/');
            format!("/{}", percent_decoded(rest))
        }
        None => location.to_owned(),
    };
    Some(PathBuf::from(path))
}

/// `%XX` escapes decoded; anything else kept.
fn percent_decoded(s: &str) -> String {
    let bytes = s.as_bytes();
    let mut out = Vec::with_capacity(bytes.len());
    let mut i = 0;
    while i < bytes.len() {
        let hex = bytes
            .get(i + 1..i + 3)
            .and_then(|h| std::str::from_utf8(h).ok());
        match (bytes[i], hex.and_then(|h| u8::from_str_radix(h, 16).ok())) {
            (b'%', Some(b)) => {
                out.push(b);
                i += 3;
            }
            (b, _) => {
                out.push(b);
                i += 1;
            }
        }
    }
    String::from_utf8_lossy(&out).into_owned()
}

/// Every FMI 2.0 and 3.0 Co-Simulation symbol for the [`Slave`] `$slave`, in the calling crate
/// (a `cdylib`). Use it once per shared library.
#[macro_export]
macro_rules! export_co_simulation {
    ($slave:ty) => {
        $crate::export_fmi2!($slave);
        $crate::export_fmi3!($slave);
    };
}

/// Every FMI 2.0 and 3.0 symbol, Co-Simulation and Model Exchange with FMU state, for
/// `$model` ([`Slave`] + [`ModelExchange`] + [`Snapshots`]). Use it once per shared library.
#[macro_export]
macro_rules! export_model {
    ($model:ty) => {
        $crate::export_fmi2!($model, model_exchange);
        $crate::export_fmi3!($model, model_exchange);
    };
}

#[cfg(test)]
mod abi_tests;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn resource_locations_of_both_versions_name_the_folder() {
        let cases = [
            ("file:///tmp/a%20b/resources", "/tmp/a b/resources"),
            ("file:/tmp/x/resources/", "/tmp/x/resources/"),
            ("file://localhost/tmp/r", "/tmp/r"),
            ("/tmp/fmi3/resources/", "/tmp/fmi3/resources/"),
        ];
        for (location, folder) in cases {
            assert_eq!(
                resource_dir(location),
                Some(PathBuf::from(folder)),
                "{location}"
            );
        }
        assert_eq!(resource_dir(""), None);
    }

    #[test]
    fn null_pointers_are_slices_only_when_empty() {
        // SAFETY: null with counts, and a live array with its length.
        unsafe {
            assert_eq!(slice::<f64>(std::ptr::null(), 0), Some(&[][..]));
            assert_eq!(slice::<f64>(std::ptr::null(), 2), None);
            let a = [1.0, 2.0];
            assert_eq!(slice(a.as_ptr(), 2), Some(&a[..]));
        }
    }
}
