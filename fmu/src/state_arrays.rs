//! The importer's continuous-state arrays, read and written by both Model Exchange ABIs
//! ([`crate::fmi2_me`], [`crate::fmi3_me`]): [θ, θ̇] and their derivatives, two entries each,
//! and the three event indicators.

/// Continuous states (θ, θ̇).
pub const NX: usize = 2;

/// Copies `values` to the importer's array `out` of `n` entries; false unless n = N and `out`
/// is not null.
///
/// # Safety
/// A non-null `out` must point at `n` writable f64s (the FMI contract).
pub unsafe fn write<const N: usize>(out: *mut f64, n: usize, values: [f64; N]) -> bool {
    if out.is_null() || n != N {
        return false;
    }
    // SAFETY: the importer passes room for n = N values.
    unsafe { std::ptr::copy_nonoverlapping(values.as_ptr(), out, N) };
    true
}

/// The importer's array `x` of `n` entries; None unless n = 2 and `x` is not null.
///
/// # Safety
/// A non-null `x` must point at `n` readable f64s (the FMI contract).
pub unsafe fn read(x: *const f64, n: usize) -> Option<[f64; NX]> {
    if x.is_null() || n != NX {
        return None;
    }
    // SAFETY: the importer passes n = 2 values.
    Some(unsafe { [*x, *x.add(1)] })
}
