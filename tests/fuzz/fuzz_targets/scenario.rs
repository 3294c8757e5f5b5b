//! Scenario parsing and validation: any text is a scenario or a named error, never a panic.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(text) = std::str::from_utf8(data) {
        if let Err(e) = hil_common::Scenario::parse(text, "fuzz.toml") {
            let _ = e.to_string();
        }
    }
});
