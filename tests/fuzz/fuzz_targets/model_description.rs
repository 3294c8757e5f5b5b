//! The FMU importer's reading of modelDescription.xml: the tolerant parser plant-sim maps the
//! scenario's names against, then the minimal description it hands the fmi crate, which that
//! crate's schema must accept whenever the parser did.
#![no_main]

use fmi_schema::fmi2::Fmi2ModelDescription;
use fmi_schema::fmi3::Fmi3ModelDescription;
use libfuzzer_sys::fuzz_target;
use plant_sim::fmu_import::model_description::{FmiVersion, ModelDescription};

fuzz_target!(|data: &[u8]| {
    let Ok(xml) = std::str::from_utf8(data) else {
        return;
    };
    let Ok(md) = ModelDescription::parse(xml) else {
        return;
    };
    for v in &md.variables {
        let _ = md.variable(&v.name);
    }
    let minimal = md.for_fmi_crate();
    match md.version {
        FmiVersion::Fmi2 => {
            let parsed = fmi_schema::deserialize::<Fmi2ModelDescription>(&minimal)
                .expect("the fmi crate accepts the minimal FMI 2 description");
            assert_eq!(parsed.guid, md.token);
        }
        FmiVersion::Fmi3 => {
            let parsed = fmi_schema::deserialize::<Fmi3ModelDescription>(&minimal)
                .expect("the fmi crate accepts the minimal FMI 3 description");
            assert_eq!(parsed.instantiation_token, md.token);
        }
    }
});
