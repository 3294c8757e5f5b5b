//! modelDescription.xml for FMI 2.0 and 3.0, generated from a [`Flavor`]'s slice of the variable table.

use std::fmt::Write;

use crate::model::{
    PendulumCausality, PendulumVariable, A, B, C, INDICATORS, PUBLIC_COUNT, RESTITUTION, THETA,
    THETA_DDOT, THETA_DOT, THETA_DOT_START, THETA_MAX, THETA_START, U, U_MAX, VARIABLES,
};

/// One FMU built from these sources: the variables it publishes and its library's name.
#[derive(Debug, Clone, Copy)]
pub struct Flavor {
    /// Its variables, in value-reference order.
    pub variables: &'static [PendulumVariable],
    /// The shared library's base name (`binaries/<platform>/<id>.so`).
    pub model_identifier: &'static str,
}

/// The public FMU: no test hooks.
pub const PUBLIC: Flavor = Flavor {
    variables: VARIABLES.split_at(PUBLIC_COUNT).0,
    model_identifier: "pendulum_fmu",
};

/// The test-only FMU of `fmu/faulty`: the public one plus `fail_at`.
pub const FAULTY: Flavor = Flavor {
    variables: &VARIABLES,
    model_identifier: "pendulum_fmu_faulty",
};

/// The flavor this library is.
pub const THIS_BUILD: Flavor = if cfg!(fault_injection) {
    FAULTY
} else {
    PUBLIC
};

/// This library's base name inside the FMU.
pub const MODEL_IDENTIFIER: &str = THIS_BUILD.model_identifier;

/// This library's GUID / instantiation token.
pub fn token() -> String {
    token_of(&THIS_BUILD)
}

/// A token that changes whenever a flavor's variable table changes (FNV-1a over it).
pub fn token_of(flavor: &Flavor) -> String {
    let mut hash: u64 = 0xcbf2_9ce4_8422_2325;
    for v in flavor.variables {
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

/// Each unit the variables use: its FMI 2 type name and its SI base-unit exponents.
const UNITS: [(&str, &str, &str); 9] = [
    ("rad", "Angle", r#"rad="1""#),
    ("rad/s", "AngularVelocity", r#"s="-1" rad="1""#),
    ("rad/s2", "AngularAcceleration", r#"s="-2" rad="1""#),
    ("N.m", "Torque", r#"kg="1" m="2" s="-2""#),
    ("1/s2", "GravityTerm", r#"s="-2""#),
    ("rad/(N.m.s2)", "InputGain", r#"kg="-1" m="-2" rad="1""#),
    ("1/s", "Friction", r#"s="-1""#),
    ("s", "Time", r#"s="1""#),
    ("1", "Ratio", ""),
];

/// The FMI 2 type name of `unit`.
fn type_of(unit: &str) -> &'static str {
    UNITS
        .iter()
        .find(|(u, _, _)| *u == unit)
        .map(|(_, t, _)| *t)
        .expect("every variable's unit is in UNITS")
}

/// `<UnitDefinitions>` of every unit in [`UNITS`] (both versions write it the same).
fn unit_definitions(x: &mut String) {
    let _ = writeln!(x, "  <UnitDefinitions>");
    for (unit, _, base) in UNITS {
        let _ = writeln!(
            x,
            r#"    <Unit name="{}"><BaseUnit {base}/></Unit>"#,
            escape(unit)
        );
    }
    let _ = writeln!(x, "  </UnitDefinitions>");
}

/// The continuous states: θ (its derivative θ̇) and θ̇ (its derivative θ̈).
const STATES: [(u32, u32); 2] = [(THETA, THETA_DOT), (THETA_DOT, THETA_DDOT)];

/// What each output, derivative and event indicator depends on directly (states and inputs):
/// θ and θ̇ on themselves alone, θ̈ = a sin θ − c θ̇ + b sat(u) on θ, θ̇ and u, the stops'
/// indicators on θ, the release's on θ̈'s.
fn dependencies(vr: u32) -> &'static [u32] {
    match vr {
        THETA => &[THETA],
        THETA_DOT => &[THETA_DOT],
        vr if vr == INDICATORS[0] || vr == INDICATORS[1] => &[THETA],
        _ => &[THETA, THETA_DOT, U],
    }
}

/// What each initial unknown depends on: θ(0) and θ̇(0) on their start parameters, θ̈(0) on
/// them, the input and the model's parameters.
fn initial_dependencies(vr: u32) -> &'static [u32] {
    match vr {
        THETA => &[THETA_START],
        THETA_DOT => &[THETA_DOT_START],
        _ => &[
            U,
            A,
            B,
            C,
            U_MAX,
            THETA_START,
            THETA_DOT_START,
            THETA_MAX,
            RESTITUTION,
        ],
    }
}

/// The `derivative` attribute: the state a variable is the derivative of.
fn derivative_of(vr: u32) -> Option<u32> {
    STATES.iter().find(|(_, d)| *d == vr).map(|(s, _)| *s)
}

/// causality, variability, initial and start attributes (the same in FMI 2.0 and 3.0).
fn attributes(v: &PendulumVariable) -> (&'static str, &'static str, &'static str, String) {
    let (causality, variability, initial) = match v.causality {
        PendulumCausality::Independent => ("independent", "continuous", ""),
        PendulumCausality::Parameter => ("parameter", "fixed", r#" initial="exact""#),
        PendulumCausality::Input => ("input", "continuous", ""),
        PendulumCausality::Output => ("output", "continuous", r#" initial="calculated""#),
        PendulumCausality::Local => ("local", "continuous", r#" initial="calculated""#),
    };
    let start = v
        .start
        .map(|s| format!(r#" start="{s:?}""#))
        .unwrap_or_default();
    (causality, variability, initial, start)
}

/// FMI 2.0 Co-Simulation model description of this library.
pub fn fmi2() -> String {
    fmi2_of(&THIS_BUILD)
}

/// FMI 3.0 Co-Simulation model description of this library.
pub fn fmi3() -> String {
    fmi3_of(&THIS_BUILD)
}

/// FMI 2.0 Co-Simulation model description of `flavor`.
pub fn fmi2_of(flavor: &Flavor) -> String {
    let mut x = String::new();
    let _ = writeln!(x, r#"<?xml version="1.0" encoding="UTF-8"?>"#);
    let _ = writeln!(
        x,
        r#"<fmiModelDescription fmiVersion="2.0" modelName="pendulum" guid="{}" description="Planetary inverted pendulum, thesis eq. (22), with viscous friction and input saturation" generationTool="fnn-hil" variableNamingConvention="flat" numberOfEventIndicators="{}">"#,
        token_of(flavor),
        INDICATORS.len()
    );
    let _ = writeln!(
        x,
        r#"  <ModelExchange modelIdentifier="{}" completedIntegratorStepNotNeeded="true" canGetAndSetFMUstate="true" canSerializeFMUstate="true" canNotUseMemoryManagementFunctions="true" providesDirectionalDerivative="false"/>"#,
        flavor.model_identifier
    );
    let _ = writeln!(
        x,
        r#"  <CoSimulation modelIdentifier="{}" canHandleVariableCommunicationStepSize="true" canGetAndSetFMUstate="true" canSerializeFMUstate="true" canInterpolateInputs="false" canRunAsynchronuously="false" canBeInstantiatedOnlyOncePerProcess="false" canNotUseMemoryManagementFunctions="true" providesDirectionalDerivative="false"/>"#,
        flavor.model_identifier
    );
    unit_definitions(&mut x);
    let _ = writeln!(x, "  <TypeDefinitions>");
    for (unit, name, _) in UNITS {
        let _ = writeln!(
            x,
            r#"    <SimpleType name="{name}"><Real unit="{}"/></SimpleType>"#,
            escape(unit)
        );
    }
    let _ = writeln!(x, "  </TypeDefinitions>");
    let _ = writeln!(
        x,
        r#"  <DefaultExperiment startTime="0" stopTime="10" stepSize="0.001"/>"#
    );
    let _ = writeln!(x, "  <ModelVariables>");
    // FMI 2.0 leaves the independent variable optional; FMI Library rejects it without a start.
    for v in fmi2_variables(flavor) {
        let (causality, variability, initial, start) = attributes(v);
        let derivative = derivative_of(v.value_reference)
            .map(|s| format!(r#" derivative="{}""#, fmi2_index(s)))
            .unwrap_or_default();
        let _ = writeln!(
            x,
            r#"    <ScalarVariable name="{}" valueReference="{}" description="{}" causality="{causality}" variability="{variability}"{initial}><Real declaredType="{}"{start}{derivative}/></ScalarVariable>"#,
            v.name,
            v.value_reference,
            escape(v.description),
            type_of(v.unit)
        );
    }
    let _ = writeln!(x, "  </ModelVariables>");
    fmi2_model_structure(&mut x);
    let _ = writeln!(x, "</fmiModelDescription>");
    x
}

/// FMI 3.0 Co-Simulation model description of `flavor`.
pub fn fmi3_of(flavor: &Flavor) -> String {
    let mut x = String::new();
    let _ = writeln!(x, r#"<?xml version="1.0" encoding="UTF-8"?>"#);
    let _ = writeln!(
        x,
        r#"<fmiModelDescription fmiVersion="3.0" modelName="pendulum" instantiationToken="{}" description="Planetary inverted pendulum, thesis eq. (22), with viscous friction and input saturation" generationTool="fnn-hil" variableNamingConvention="flat">"#,
        token_of(flavor)
    );
    let _ = writeln!(
        x,
        r#"  <ModelExchange modelIdentifier="{}" canGetAndSetFMUState="true" canSerializeFMUState="true" needsCompletedIntegratorStep="false"/>"#,
        flavor.model_identifier
    );
    let _ = writeln!(
        x,
        r#"  <CoSimulation modelIdentifier="{}" canHandleVariableCommunicationStepSize="true" canGetAndSetFMUState="true" canSerializeFMUState="true" providesIntermediateUpdate="false" canReturnEarlyAfterIntermediateUpdate="false" hasEventMode="false"/>"#,
        flavor.model_identifier
    );
    unit_definitions(&mut x);
    let _ = writeln!(
        x,
        r#"  <DefaultExperiment startTime="0" stopTime="10" stepSize="0.001"/>"#
    );
    let _ = writeln!(x, "  <ModelVariables>");
    for v in flavor.variables {
        let (causality, variability, initial, start) = attributes(v);
        let derivative = derivative_of(v.value_reference)
            .map(|s| format!(r#" derivative="{s}""#))
            .unwrap_or_default();
        let _ = writeln!(
            x,
            r#"    <Float64 name="{}" valueReference="{}" description="{}" causality="{causality}" variability="{variability}"{initial} unit="{}"{start}{derivative}/>"#,
            v.name,
            v.value_reference,
            escape(v.description),
            escape(v.unit)
        );
    }
    let _ = writeln!(x, "  </ModelVariables>");
    fmi3_model_structure(&mut x);
    let _ = writeln!(x, "</fmiModelDescription>");
    x
}

/// The FMI 2 variable list: all but the independent variable (FMI 2.0 leaves it optional).
fn fmi2_variables(flavor: &Flavor) -> impl Iterator<Item = &'static PendulumVariable> {
    flavor
        .variables
        .iter()
        .filter(|v| v.causality != PendulumCausality::Independent)
}

/// A variable's 1-based index in the FMI 2 list.
fn fmi2_index(vr: u32) -> usize {
    fmi2_variables(&PUBLIC)
        .position(|v| v.value_reference == vr)
        .expect("a listed variable")
        + 1
}

/// FMI 2 `<Unknown index dependencies>`, dependencies as indices, ascending.
fn fmi2_unknown(x: &mut String, vr: u32, on: &[u32]) {
    let mut indices: Vec<usize> = on.iter().map(|&d| fmi2_index(d)).collect();
    indices.sort_unstable();
    let list: Vec<String> = indices.iter().map(usize::to_string).collect();
    let _ = writeln!(
        x,
        r#"      <Unknown index="{}" dependencies="{}"/>"#,
        fmi2_index(vr),
        list.join(" ")
    );
}

/// FMI 2 outputs, derivatives and initial unknowns with their dependencies.
fn fmi2_model_structure(x: &mut String) {
    let outputs = [THETA, THETA_DOT, THETA_DDOT];
    let _ = writeln!(x, "  <ModelStructure>");
    let _ = writeln!(x, "    <Outputs>");
    for vr in outputs {
        fmi2_unknown(x, vr, dependencies(vr));
    }
    let _ = writeln!(x, "    </Outputs>");
    let _ = writeln!(x, "    <Derivatives>");
    for (_, d) in STATES {
        fmi2_unknown(x, d, dependencies(d));
    }
    let _ = writeln!(x, "    </Derivatives>");
    let _ = writeln!(x, "    <InitialUnknowns>");
    for vr in outputs {
        fmi2_unknown(x, vr, initial_dependencies(vr));
    }
    let _ = writeln!(x, "    </InitialUnknowns>");
    let _ = writeln!(x, "  </ModelStructure>");
}

/// FMI 3 `<ELEMENT valueReference dependencies/>`.
fn fmi3_unknown(x: &mut String, element: &str, vr: u32, on: &[u32]) {
    let list: Vec<String> = on.iter().map(u32::to_string).collect();
    let _ = writeln!(
        x,
        r#"    <{element} valueReference="{vr}" dependencies="{}"/>"#,
        list.join(" ")
    );
}

/// FMI 3 outputs, state derivatives and initial unknowns with their dependencies.
fn fmi3_model_structure(x: &mut String) {
    let outputs = [THETA, THETA_DOT, THETA_DDOT];
    let _ = writeln!(x, "  <ModelStructure>");
    for vr in outputs {
        fmi3_unknown(x, "Output", vr, dependencies(vr));
    }
    for (_, d) in STATES {
        fmi3_unknown(x, "ContinuousStateDerivative", d, dependencies(d));
    }
    for vr in outputs {
        fmi3_unknown(x, "InitialUnknown", vr, initial_dependencies(vr));
    }
    for vr in INDICATORS {
        fmi3_unknown(x, "EventIndicator", vr, dependencies(vr));
    }
    let _ = writeln!(x, "  </ModelStructure>");
}
