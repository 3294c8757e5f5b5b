//! The FMU importer's reading of modelDescription.xml: the version peek, then the FMI 2.0 or 3.0
//! schema (the same fmi-schema calls the fmi crate's import makes), then the variable listing
//! `plant-sim` maps the scenario's names against.
#![no_main]

use fmi_schema::fmi2::Fmi2ModelDescription;
use fmi_schema::fmi3::Fmi3ModelDescription;
use fmi_schema::minimal::MinModelDescription;
use fmi_schema::traits::DefaultExperiment as _;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(xml) = std::str::from_utf8(data) else {
        return;
    };
    let Ok(peek) = fmi_schema::deserialize::<MinModelDescription>(xml) else {
        return;
    };
    if peek.fmi_version.starts_with("2.") {
        if let Ok(md) = fmi_schema::deserialize::<Fmi2ModelDescription>(xml) {
            let names = md.model_variables.variables.iter().map(|v| v.name.len());
            let _ = names.sum::<usize>();
            let _ = md
                .co_simulation
                .as_ref()
                .map(|cs| cs.model_identifier.len());
            let _ = md.start_time();
        }
    } else if peek.fmi_version.starts_with("3.") {
        if let Ok(md) = fmi_schema::deserialize::<Fmi3ModelDescription>(xml) {
            let _ = md.model_variables.float64().len();
            let _ = md
                .co_simulation
                .as_ref()
                .map(|cs| cs.model_identifier.len());
            let _ = md.start_time();
        }
    }
});
