//! modelDescription.xml for FMI 2.0 and 3.0, generated from [`VARIABLES`].

use std::fmt::Write;

use crate::model::{Causality, Variable, VARIABLES};

/// The shared library's base name inside the FMU (`binaries/<platform>/pendulum_fmu.so`).
pub const MODEL_IDENTIFIER: &str = "pendulum_fmu";

/// A token that changes whenever the variable table changes (FNV-1a over it).
pub fn token() -> String {
    let mut hash: u64 = 0xcbf2_9ce4_8422_2325;
    for v in &VARIABLES {
        for byte in format!(
            "{}|{}|{:?}|{:?};",
            v.name, v.value_reference, v.causality, v.start
        )
        .bytes()
        {
            hash ^= u64::from(byte);
            hash = hash.wrapping_mul(0x0100_0000_01b3);
        }
    }
    format!("{{fnn-hil-pendulum-{hash:016x}}}")
}

fn escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// causality, variability, initial and start attributes (the same in FMI 2.0 and 3.0).
fn attributes(v: &Variable) -> (&'static str, &'static str, &'static str, String) {
    let (causality, variability, initial) = match v.causality {
        Causality::Independent => ("independent", "continuous", ""),
        Causality::Parameter => ("parameter", "fixed", r#" initial="exact""#),
        Causality::Input => ("input", "continuous", ""),
        Causality::Output => ("output", "continuous", r#" initial="calculated""#),
    };
    let start = v
        .start
        .map(|s| format!(r#" start="{s:?}""#))
        .unwrap_or_default();
    (causality, variability, initial, start)
}

/// FMI 2.0 Co-Simulation model description.
pub fn fmi2() -> String {
    let mut x = String::new();
    let _ = writeln!(x, r#"<?xml version="1.0" encoding="UTF-8"?>"#);
    let _ = writeln!(
        x,
        r#"<fmiModelDescription fmiVersion="2.0" modelName="pendulum" guid="{}" description="Planetary inverted pendulum, thesis eq. (22), with viscous friction and input saturation" generationTool="fnn-hil" variableNamingConvention="flat" numberOfEventIndicators="0">"#,
        token()
    );
    let _ = writeln!(
        x,
        r#"  <CoSimulation modelIdentifier="{MODEL_IDENTIFIER}" canHandleVariableCommunicationStepSize="true" canGetAndSetFMUstate="true" canSerializeFMUstate="true" canInterpolateInputs="false" canRunAsynchronuously="false" canBeInstantiatedOnlyOncePerProcess="false" canNotUseMemoryManagementFunctions="true" providesDirectionalDerivative="false"/>"#
    );
    let _ = writeln!(
        x,
        r#"  <DefaultExperiment startTime="0" stopTime="10" stepSize="0.001"/>"#
    );
    let _ = writeln!(x, "  <ModelVariables>");
    // FMI 2.0 leaves the independent variable optional; FMI Library rejects it without a start.
    for v in VARIABLES
        .iter()
        .filter(|v| v.causality != Causality::Independent)
    {
        let (causality, variability, initial, start) = attributes(v);
        let _ = writeln!(
            x,
            r#"    <ScalarVariable name="{}" valueReference="{}" description="{}" causality="{causality}" variability="{variability}"{initial}><Real{start}/></ScalarVariable>"#,
            v.name,
            v.value_reference,
            escape(v.description)
        );
    }
    let _ = writeln!(x, "  </ModelVariables>");
    let _ = writeln!(x, "  <ModelStructure>");
    let outputs: Vec<usize> = VARIABLES
        .iter()
        .enumerate()
        .filter(|(_, v)| v.causality == Causality::Output)
        .map(|(i, _)| i + 1)
        .collect();
    let _ = writeln!(x, "    <Outputs>");
    for i in &outputs {
        let _ = writeln!(x, r#"      <Unknown index="{i}"/>"#);
    }
    let _ = writeln!(x, "    </Outputs>");
    let _ = writeln!(x, "    <InitialUnknowns>");
    for i in &outputs {
        let _ = writeln!(x, r#"      <Unknown index="{i}"/>"#);
    }
    let _ = writeln!(x, "    </InitialUnknowns>");
    let _ = writeln!(x, "  </ModelStructure>");
    let _ = writeln!(x, "</fmiModelDescription>");
    x
}

/// FMI 3.0 Co-Simulation model description.
pub fn fmi3() -> String {
    let mut x = String::new();
    let _ = writeln!(x, r#"<?xml version="1.0" encoding="UTF-8"?>"#);
    let _ = writeln!(
        x,
        r#"<fmiModelDescription fmiVersion="3.0" modelName="pendulum" instantiationToken="{}" description="Planetary inverted pendulum, thesis eq. (22), with viscous friction and input saturation" generationTool="fnn-hil" variableNamingConvention="flat">"#,
        token()
    );
    let _ = writeln!(
        x,
        r#"  <CoSimulation modelIdentifier="{MODEL_IDENTIFIER}" canHandleVariableCommunicationStepSize="true" canGetAndSetFMUState="true" canSerializeFMUState="true" providesIntermediateUpdate="false" canReturnEarlyAfterIntermediateUpdate="false" hasEventMode="false"/>"#
    );
    let _ = writeln!(
        x,
        r#"  <DefaultExperiment startTime="0" stopTime="10" stepSize="0.001"/>"#
    );
    let _ = writeln!(x, "  <ModelVariables>");
    for v in &VARIABLES {
        let (causality, variability, initial, start) = attributes(v);
        let _ = writeln!(
            x,
            r#"    <Float64 name="{}" valueReference="{}" description="{}" causality="{causality}" variability="{variability}"{initial}{start}/>"#,
            v.name,
            v.value_reference,
            escape(v.description)
        );
    }
    let _ = writeln!(x, "  </ModelVariables>");
    let _ = writeln!(x, "  <ModelStructure>");
    for v in VARIABLES
        .iter()
        .filter(|v| v.causality == Causality::Output)
    {
        let _ = writeln!(x, r#"    <Output valueReference="{}"/>"#, v.value_reference);
    }
    for v in VARIABLES
        .iter()
        .filter(|v| v.causality == Causality::Output)
    {
        let _ = writeln!(
            x,
            r#"    <InitialUnknown valueReference="{}"/>"#,
            v.value_reference
        );
    }
    let _ = writeln!(x, "  </ModelStructure>");
    let _ = writeln!(x, "</fmiModelDescription>");
    x
}
