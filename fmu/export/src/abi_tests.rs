//! The generated calls against a toy model, with the arguments a careless or hostile importer
//! passes: null arrays with counts, wrong lengths, foreign bytes, unknown kinds.

use std::ffi::c_void;
use std::path::Path;
use std::ptr::{null, null_mut};

use crate::fmi2::{self, Fmi2Logger};
use crate::instance::{ERROR, OK};
use crate::model_exchange::{self as me, Array};
use crate::{state, Discrete, ModelExchange, Slave, Snapshots};

/// ẋ = (x₁, −x₀); one indicator, x₀.
struct Toy {
    x: [f64; 2],
}

impl Slave for Toy {
    fn instantiate(_: &str, token: &str, _: Option<&Path>) -> Result<Self, String> {
        match token {
            "toy" => Ok(Self { x: [1.0, 0.0] }),
            _ => Err(format!("token {token} is not toy")),
        }
    }
    fn enter_initialization(&mut self, _: f64) -> Result<(), String> {
        Ok(())
    }
    fn exit_initialization(&mut self) -> Result<(), String> {
        Ok(())
    }
    fn get(&self, vr: u32) -> Result<f64, String> {
        self.x
            .get(vr as usize)
            .copied()
            .ok_or_else(|| format!("no vr {vr}"))
    }
    fn set(&mut self, vr: u32, value: f64) -> Result<(), String> {
        *self.x.get_mut(vr as usize).ok_or("no such vr")? = value;
        Ok(())
    }
    fn do_step(&mut self, _: f64, _: f64) -> Result<(), String> {
        Ok(())
    }
    fn reset(&mut self) -> Result<(), String> {
        self.x = [1.0, 0.0];
        Ok(())
    }
}

impl ModelExchange for Toy {
    const STATES: usize = 2;
    const INDICATORS: usize = 1;
    fn set_time(&mut self, _: f64) -> Result<(), String> {
        Ok(())
    }
    fn states(&self, x: &mut [f64]) {
        x.copy_from_slice(&self.x);
    }
    fn set_states(&mut self, x: &[f64]) -> Result<(), String> {
        self.x.copy_from_slice(x);
        Ok(())
    }
    fn derivatives(&self, dx: &mut [f64]) {
        dx.copy_from_slice(&[self.x[1], -self.x[0]]);
    }
    fn indicators(&self, z: &mut [f64]) {
        z[0] = self.x[0];
    }
    fn update_discrete_states(&mut self) -> Discrete {
        Discrete {
            states_changed: false,
            next_event_time: None,
        }
    }
}

impl Snapshots for Toy {
    type State = [f64; 2];
    const SERIALIZED_BYTES: usize = 16;
    fn snapshot(&self) -> [f64; 2] {
        self.x
    }
    fn restore(&mut self, state: &[f64; 2]) {
        self.x = *state;
    }
    fn to_bytes(state: &[f64; 2]) -> Vec<u8> {
        state.iter().flat_map(|v| v.to_le_bytes()).collect()
    }
    fn from_bytes(bytes: &[u8]) -> Option<[f64; 2]> {
        let b: [u8; 16] = bytes.try_into().ok()?;
        let half = |i: usize| f64::from_le_bytes(b[i..i + 8].try_into().unwrap());
        Some([half(0), half(8)])
    }
}

/// A Model Exchange instance of the toy (FMI 2.0 kind 0).
fn toy() -> *mut c_void {
    // SAFETY: NUL-terminated strings and no callbacks.
    let c = unsafe {
        fmi2::instantiate::<Toy>(c"t".as_ptr(), 0, c"toy".as_ptr(), null(), null(), true)
    };
    assert!(!c.is_null());
    c
}

#[test]
fn null_arrays_with_counts_and_null_handles_are_errors_not_crashes() {
    let c = toy();
    let mut out = [0.0; 2];
    // SAFETY: every pointer is null or valid for its count, as the test means it.
    unsafe {
        assert_eq!(fmi2::get_real::<Toy>(c, null(), 2, out.as_mut_ptr()), ERROR);
        assert_eq!(
            fmi2::get_real::<Toy>(c, [0, 1].as_ptr(), 2, null_mut()),
            ERROR
        );
        assert_eq!(
            fmi2::get_real::<Toy>(null_mut(), [0].as_ptr(), 1, out.as_mut_ptr()),
            ERROR
        );
        assert_eq!(
            fmi2::get_real::<Toy>(c, [1, 0].as_ptr(), 2, out.as_mut_ptr()),
            OK
        );
        assert_eq!(out, [0.0, 1.0]);
        assert_eq!(
            fmi2::get_real::<Toy>(c, [7].as_ptr(), 1, out.as_mut_ptr()),
            ERROR
        );
        fmi2::free::<Toy>(c);
    }
}

#[test]
fn model_exchange_arrays_of_the_wrong_length_are_refused() {
    let c = toy();
    let mut dx = [0.0; 3];
    // SAFETY: each array is valid for the count given.
    unsafe {
        assert_eq!(
            me::get_array::<Toy, Fmi2Logger>(c, Array::Derivatives, dx.as_mut_ptr(), 3),
            ERROR
        );
        assert_eq!(
            me::get_array::<Toy, Fmi2Logger>(c, Array::Derivatives, null_mut(), 2),
            ERROR
        );
        assert_eq!(
            me::get_array::<Toy, Fmi2Logger>(c, Array::Derivatives, dx.as_mut_ptr(), 2),
            OK
        );
        assert_eq!(dx[..2], [0.0, -1.0]);
        assert_eq!(
            me::get_array::<Toy, Fmi2Logger>(c, Array::Nominals, dx.as_mut_ptr(), 2),
            OK
        );
        assert_eq!(dx[..2], [1.0, 1.0]);
        assert_eq!(
            me::set_states::<Toy, Fmi2Logger>(c, [2.0].as_ptr(), 1),
            ERROR
        );
        assert_eq!(me::set_time::<Toy, Fmi2Logger>(c, f64::NAN), ERROR);
        fmi2::free::<Toy>(c);
    }
}

#[test]
fn a_state_survives_serialization_and_foreign_bytes_are_refused() {
    let c = toy();
    let mut saved: *mut c_void = null_mut();
    let mut bytes = [0u8; 16];
    let mut again: *mut c_void = null_mut();
    // SAFETY: the states are this FMU's, the arrays valid for their counts.
    unsafe {
        assert_eq!(state::get::<Toy, Fmi2Logger>(c, &mut saved), OK);
        assert_eq!(
            state::serialize::<Toy, Fmi2Logger>(c, saved, bytes.as_mut_ptr(), 8),
            ERROR
        );
        assert_eq!(
            state::serialize::<Toy, Fmi2Logger>(c, saved, bytes.as_mut_ptr(), 16),
            OK
        );
        assert_eq!(
            state::deserialize::<Toy, Fmi2Logger>(c, bytes.as_ptr(), 15, &mut again),
            ERROR
        );
        assert!(again.is_null());
        assert_eq!(
            state::deserialize::<Toy, Fmi2Logger>(c, bytes.as_ptr(), 16, &mut again),
            OK
        );
        assert_eq!(
            me::set_states::<Toy, Fmi2Logger>(c, [5.0, 6.0].as_ptr(), 2),
            OK
        );
        assert_eq!(state::set::<Toy, Fmi2Logger>(c, again), OK);
        let mut x = [0.0; 2];
        assert_eq!(
            me::get_array::<Toy, Fmi2Logger>(c, Array::States, x.as_mut_ptr(), 2),
            OK
        );
        assert_eq!(x, [1.0, 0.0]);
        assert_eq!(state::set::<Toy, Fmi2Logger>(c, null_mut()), ERROR);
        for s in [&mut saved, &mut again] {
            assert_eq!(state::free::<Toy, Fmi2Logger>(c, s), OK);
            assert!(s.is_null());
        }
        fmi2::free::<Toy>(c);
    }
}

#[test]
fn fmi2_kinds_and_tokens_the_fmu_does_not_offer_are_refused() {
    let make = |kind, token: &std::ffi::CStr, me| {
        // SAFETY: NUL-terminated strings and no callbacks.
        let c = unsafe {
            fmi2::instantiate::<Toy>(c"t".as_ptr(), kind, token.as_ptr(), null(), null(), me)
        };
        let made = !c.is_null();
        // SAFETY: null or the handle just made.
        unsafe { fmi2::free::<Toy>(c) };
        made
    };
    assert!(make(1, c"toy", false));
    assert!(!make(0, c"toy", false));
    assert!(make(0, c"toy", true));
    assert!(!make(7, c"toy", true));
    assert!(!make(1, c"other", true));
}
