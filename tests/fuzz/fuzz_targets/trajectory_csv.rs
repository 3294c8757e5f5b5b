//! The trajectory CSV reader and the bookkeeping re-derived from its rows.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(recorded) = hil::recorded::parse_csv(data, "fuzz.csv") {
        let rows = hil::recorded::bookkeeping(&recorded.trajectory, 1e-3);
        assert!(rows.deadline_misses <= rows.samples);
    }
});
