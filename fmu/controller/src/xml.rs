//! modelDescription.xml of the controller FMU, both versions, from [`ExportSpec::variables`].

use std::fmt::Write as _;

use crate::spec::{ControllerVariable, ExportSpec, Role};

/// The library's model identifier: `fnn_fmu` (libfnn_fmu.so in binaries/).
pub const MODEL_IDENTIFIER: &str = "fnn_fmu";

fn escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// Causality, variability, initial and start of a variable.
fn attributes(spec: &ExportSpec, v: &ControllerVariable) -> (&'static str, &'static str, String) {
    match v.role {
        Role::State(_) | Role::Derivative(_) | Role::Applied => {
            ("input", "continuous", r#" start="0""#.into())
        }
        Role::Command => ("output", "discrete", r#" initial="exact" start="0""#.into()),
        role => {
            let start = ExportSpec::parameter(&spec.controller, role).unwrap_or(0.0);
            (
                "parameter",
                "fixed",
                format!(r#" initial="exact" start="{start:?}""#),
            )
        }
    }
}

/// ` unit="…"`, or nothing for a unitless variable.
fn unit_attribute(v: &ControllerVariable) -> String {
    match v.unit.as_str() {
        "" => String::new(),
        u => format!(r#" unit="{}""#, escape(u)),
    }
}

fn units<'a>(variables: &'a [ControllerVariable], extra: &[&'a str]) -> Vec<&'a str> {
    let mut units: Vec<&str> = variables
        .iter()
        .map(|v| v.unit.as_str())
        .filter(|u| !u.is_empty())
        .collect();
    units.extend_from_slice(extra);
    units.sort_unstable();
    units.dedup();
    units
}

fn unit_definitions(x: &mut String, variables: &[ControllerVariable], extra: &[&str]) {
    let _ = writeln!(x, "  <UnitDefinitions>");
    for u in units(variables, extra) {
        let _ = writeln!(x, r#"    <Unit name="{}"/>"#, escape(u));
    }
    let _ = writeln!(x, "  </UnitDefinitions>");
}

fn description(spec: &ExportSpec) -> String {
    format!(
        "The thesis's adaptive TS-type fuzzy neural network controller (scenario {}): one sample per doStep",
        escape(&spec.scenario)
    )
}

/// FMI 2.0 Co-Simulation model description; `token` is the resources file's.
pub fn fmi2(spec: &ExportSpec, token: &str) -> String {
    let variables = spec.variables();
    let mut x = String::new();
    let _ = writeln!(x, r#"<?xml version="1.0" encoding="UTF-8"?>"#);
    let _ = writeln!(
        x,
        r#"<fmiModelDescription fmiVersion="2.0" modelName="fnn_controller" guid="{token}" description="{}" generationTool="fnn-hil" variableNamingConvention="flat" numberOfEventIndicators="0">"#,
        description(spec)
    );
    let _ = writeln!(
        x,
        r#"  <CoSimulation modelIdentifier="{MODEL_IDENTIFIER}" canHandleVariableCommunicationStepSize="true" canInterpolateInputs="false" canBeInstantiatedOnlyOncePerProcess="false" canNotUseMemoryManagementFunctions="true" canGetAndSetFMUstate="false" canSerializeFMUstate="false" providesDirectionalDerivative="false"/>"#
    );
    unit_definitions(&mut x, &variables, &[]);
    let _ = writeln!(x, "  <ModelVariables>");
    for v in &variables {
        let (causality, variability, initial_start) = attributes(spec, v);
        let (initial, start) = match initial_start.split_once(" start") {
            Some((i, s)) => (i.to_owned(), format!(" start{s}")),
            None => (String::new(), initial_start.clone()),
        };
        let unit = unit_attribute(v);
        let _ = writeln!(
            x,
            r#"    <ScalarVariable name="{}" valueReference="{}" description="{}" causality="{causality}" variability="{variability}"{initial}><Real{unit}{start}/></ScalarVariable>"#,
            escape(&v.name),
            v.value_reference,
            escape(&v.description)
        );
    }
    let _ = writeln!(x, "  </ModelVariables>");
    let command = variables
        .iter()
        .position(|v| v.role == Role::Command)
        .unwrap_or(0)
        + 1;
    let _ = writeln!(x, "  <ModelStructure>");
    let _ = writeln!(x, r#"    <Outputs><Unknown index="{command}"/></Outputs>"#);
    let _ = writeln!(x, "  </ModelStructure>");
    let _ = writeln!(x, "</fmiModelDescription>");
    x
}

/// FMI 3.0 Co-Simulation model description; `token` is the resources file's.
pub fn fmi3(spec: &ExportSpec, token: &str) -> String {
    let variables = spec.variables();
    let mut x = String::new();
    let _ = writeln!(x, r#"<?xml version="1.0" encoding="UTF-8"?>"#);
    let _ = writeln!(
        x,
        r#"<fmiModelDescription fmiVersion="3.0" modelName="fnn_controller" instantiationToken="{token}" description="{}" generationTool="fnn-hil" variableNamingConvention="flat">"#,
        description(spec)
    );
    let _ = writeln!(
        x,
        r#"  <CoSimulation modelIdentifier="{MODEL_IDENTIFIER}" canHandleVariableCommunicationStepSize="true" canGetAndSetFMUState="false" canSerializeFMUState="false" providesIntermediateUpdate="false" canReturnEarlyAfterIntermediateUpdate="false" hasEventMode="false"/>"#
    );
    // The independent variable's unit.
    unit_definitions(&mut x, &variables, &["s"]);
    let _ = writeln!(x, "  <ModelVariables>");
    let time_vr = variables.len();
    let _ = writeln!(
        x,
        r#"    <Float64 name="time" valueReference="{time_vr}" causality="independent" variability="continuous" unit="s"/>"#
    );
    for v in &variables {
        let (causality, variability, initial_start) = attributes(spec, v);
        let unit = unit_attribute(v);
        let _ = writeln!(
            x,
            r#"    <Float64 name="{}" valueReference="{}" description="{}" causality="{causality}" variability="{variability}"{initial_start}{unit}/>"#,
            escape(&v.name),
            v.value_reference,
            escape(&v.description)
        );
    }
    let _ = writeln!(x, "  </ModelVariables>");
    let command = variables
        .iter()
        .find(|v| v.role == Role::Command)
        .map_or(0, |v| v.value_reference);
    let _ = writeln!(x, "  <ModelStructure>");
    let _ = writeln!(x, r#"    <Output valueReference="{command}"/>"#);
    let _ = writeln!(x, "  </ModelStructure>");
    let _ = writeln!(x, "</fmiModelDescription>");
    x
}
