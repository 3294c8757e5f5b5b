//! `hil check`'s reading of a report: parse, consistency, re-judging under the report's limits.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(mut report) = serde_json::from_slice::<hil::live::Report>(data) {
        let _ = hil::live::check_consistency(&report);
        let limits = report.limits;
        hil::live::judge(&mut report, limits);
        let _ = serde_json::to_string(&report).expect("a judged report serializes");
    }
});
