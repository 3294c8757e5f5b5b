//! modelDescription.xml, read tolerantly: every attribute and element the FMI 2.0 and 3.0 XSDs
//! allow is accepted, what the importer does not use is ignored (vendor annotations, units'
//! base-unit exponents, log categories...), and what it does use is checked.
//!
//! The `fmi` crate's own schema refuses any attribute it does not know (fmi 0.8: `unit`,
//! `nominal` on an FMI 3 `<Float64>`, FMI 2 `<Annotations>` in a variable), so the importer
//! hands it [`ModelDescription::for_fmi_crate`]: the few fields its binary interface reads.
//!
//! ```
//! use hil_fmu_import::model_description::{ModelDescription, VariableType};
//! let xml = r#"<fmiModelDescription fmiVersion="3.0" modelName="m" instantiationToken="{1}">
//!   <CoSimulation modelIdentifier="m"/>
//!   <UnitDefinitions><Unit name="rad"/></UnitDefinitions>
//!   <ModelVariables>
//!     <Float64 name="theta" valueReference="1" causality="output" unit="rad" nominal="1"/>
//!   </ModelVariables>
//! </fmiModelDescription>"#;
//! let md = ModelDescription::parse(xml).unwrap();
//! let theta = md.variable("theta").unwrap();
//! assert_eq!(theta.unit.as_deref(), Some("rad"));
//! assert_eq!(theta.kind, VariableType::Float64);
//! ```

use std::collections::HashMap;

/// FMI major version.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FmiVersion {
    /// FMI 2.0.
    Fmi2,
    /// FMI 3.0.
    Fmi3,
}

/// A variable's causality (FMI 2 and 3 names).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Causality {
    /// `parameter`.
    Parameter,
    /// `calculatedParameter`.
    CalculatedParameter,
    /// `structuralParameter` (FMI 3).
    StructuralParameter,
    /// `input`.
    Input,
    /// `output`.
    Output,
    /// `local` (the default).
    Local,
    /// `independent` (time).
    Independent,
}

/// A variable's type: FMI 2's type element or FMI 3's variable element.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum VariableType {
    /// FMI 2 `Real` or FMI 3 `Float64`.
    Float64,
    /// FMI 3 `Float32` (read and written as f64 by conversion).
    Float32,
    /// FMI 2 `Integer` or an FMI 3 integer type.
    Integer,
    /// `Boolean`.
    Boolean,
    /// `String`.
    String,
    /// `Enumeration`.
    Enumeration,
    /// FMI 3 `Binary`.
    Binary,
    /// FMI 3 `Clock`.
    Clock,
}

impl VariableType {
    /// The name the standard gives it, for messages.
    pub fn name(self, version: FmiVersion) -> &'static str {
        match (self, version) {
            (Self::Float64, FmiVersion::Fmi2) => "Real",
            (Self::Float64, FmiVersion::Fmi3) => "Float64",
            (Self::Float32, _) => "Float32",
            (Self::Integer, _) => "Integer",
            (Self::Boolean, _) => "Boolean",
            (Self::String, _) => "String",
            (Self::Enumeration, _) => "Enumeration",
            (Self::Binary, _) => "Binary",
            (Self::Clock, _) => "Clock",
        }
    }
}

/// One model variable, with what the importer uses of it.
#[derive(Debug, Clone, PartialEq)]
pub struct Variable {
    /// Its name.
    pub name: String,
    /// Its value reference (unique per type in FMI 2, per FMU in FMI 3).
    pub value_reference: u32,
    /// Its type.
    pub kind: VariableType,
    /// Its causality.
    pub causality: Causality,
    /// `variability="continuous"` (the default for Real/Float variables).
    pub continuous: bool,
    /// An FMI 3 array (it has `<Dimension>` elements).
    pub array: bool,
    /// Its unit, from the variable or its declared type.
    pub unit: Option<String>,
    /// Its nominal value, from the variable or its declared type.
    pub nominal: Option<f64>,
}

/// An FMU's interface of one kind.
#[derive(Debug, Clone, PartialEq)]
pub struct Interface {
    /// `modelIdentifier`: the shared library's name.
    pub model_identifier: String,
    /// Co-Simulation: `canHandleVariableCommunicationStepSize`.
    pub variable_step: bool,
    /// `providesDirectionalDerivative` (FMI 2) or `providesDirectionalDerivatives` (FMI 3).
    pub directional_derivatives: bool,
}

/// What the importer reads of a modelDescription.xml.
#[derive(Debug, Clone, PartialEq)]
pub struct ModelDescription {
    /// FMI 2.0 or 3.0.
    pub version: FmiVersion,
    /// `fmiVersion` as written.
    pub fmi_version: String,
    /// `modelName`.
    pub model_name: String,
    /// `guid` (FMI 2) or `instantiationToken` (FMI 3).
    pub token: String,
    /// `<CoSimulation>`.
    pub co_simulation: Option<Interface>,
    /// `<ModelExchange>`.
    pub model_exchange: Option<Interface>,
    /// `<ScheduledExecution>` (FMI 3).
    pub scheduled_execution: Option<Interface>,
    /// Every model variable, in document order.
    pub variables: Vec<Variable>,
    /// Continuous states: the ModelStructure's `Derivatives` (FMI 2) or
    /// `ContinuousStateDerivative`s (FMI 3).
    pub continuous_states: usize,
    /// Event indicators: `numberOfEventIndicators` (FMI 2) or `EventIndicator`s (FMI 3).
    pub event_indicators: usize,
}

/// Why a modelDescription.xml is unusable.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum DescriptionError {
    /// Not well-formed XML.
    #[error("modelDescription.xml is not well-formed XML: {0}")]
    Xml(String),
    /// A required attribute is missing or malformed.
    #[error("modelDescription.xml: {element} {what}")]
    Invalid {
        /// The element (with its name attribute, if any).
        element: String,
        /// What is wrong.
        what: String,
    },
    /// Neither FMI 2.0 nor 3.0.
    #[error("fmiVersion {0}; FMI 2.0 and 3.0 are supported")]
    Version(String),
}

type Node<'a, 'input> = roxmltree::Node<'a, 'input>;

fn invalid(element: &Node, what: impl Into<String>) -> DescriptionError {
    let tag = element.tag_name().name();
    let element = match element.attribute("name") {
        Some(name) => format!("<{tag} name=\"{name}\">"),
        None => format!("<{tag}>"),
    };
    DescriptionError::Invalid {
        element,
        what: what.into(),
    }
}

fn required<'a>(node: &Node<'a, '_>, attribute: &str) -> Result<&'a str, DescriptionError> {
    node.attribute(attribute)
        .ok_or_else(|| invalid(node, format!("has no {attribute} attribute")))
}

fn children<'a, 'input: 'a>(
    node: &Node<'a, 'input>,
    tag: &'a str,
) -> impl Iterator<Item = Node<'a, 'input>> + 'a {
    node.children()
        .filter(move |c| c.is_element() && c.tag_name().name() == tag)
}

fn boolean(node: &Node, attribute: &str) -> bool {
    node.attribute(attribute) == Some("true")
}

/// (unit, nominal) of each declared type, by name.
type DeclaredTypes = HashMap<String, (Option<String>, Option<f64>)>;

impl ModelDescription {
    /// Parses a modelDescription.xml.
    pub fn parse(xml: &str) -> Result<Self, DescriptionError> {
        let doc =
            roxmltree::Document::parse(xml).map_err(|e| DescriptionError::Xml(e.to_string()))?;
        let root = doc.root_element();
        if root.tag_name().name() != "fmiModelDescription" {
            return Err(invalid(&root, "is not <fmiModelDescription>"));
        }
        let fmi_version = required(&root, "fmiVersion")?.to_owned();
        let version = match fmi_version.split('.').next() {
            Some("2") => FmiVersion::Fmi2,
            Some("3") => FmiVersion::Fmi3,
            _ => return Err(DescriptionError::Version(fmi_version)),
        };
        let token = match version {
            FmiVersion::Fmi2 => required(&root, "guid")?,
            FmiVersion::Fmi3 => required(&root, "instantiationToken")?,
        };
        let interface = |tag: &str| -> Result<Option<Interface>, DescriptionError> {
            children(&root, tag)
                .next()
                .map(|n| {
                    Ok(Interface {
                        model_identifier: required(&n, "modelIdentifier")?.to_owned(),
                        variable_step: boolean(&n, "canHandleVariableCommunicationStepSize"),
                        directional_derivatives: boolean(&n, "providesDirectionalDerivative")
                            || boolean(&n, "providesDirectionalDerivatives"),
                    })
                })
                .transpose()
        };
        let declared = declared_types(&root, version);
        let mut variables = Vec::new();
        for list in children(&root, "ModelVariables") {
            for node in list.children().filter(|c| c.is_element()) {
                if let Some(v) = variable(&node, version, &declared)? {
                    variables.push(v);
                }
            }
        }
        let structure = children(&root, "ModelStructure").next();
        let count = |tag: &str| structure.as_ref().map_or(0, |m| children(m, tag).count());
        let (continuous_states, event_indicators) = match version {
            FmiVersion::Fmi2 => (
                structure
                    .as_ref()
                    .and_then(|m| children(m, "Derivatives").next())
                    .map_or(0, |d| children(&d, "Unknown").count()),
                root.attribute("numberOfEventIndicators")
                    .map_or(Ok(0), |n| n.trim().parse())
                    .map_err(|_| {
                        invalid(&root, "has a numberOfEventIndicators that is not a count")
                    })?,
            ),
            FmiVersion::Fmi3 => (count("ContinuousStateDerivative"), count("EventIndicator")),
        };
        Ok(Self {
            version,
            continuous_states,
            event_indicators,
            model_name: required(&root, "modelName")?.to_owned(),
            token: token.to_owned(),
            co_simulation: interface("CoSimulation")?,
            model_exchange: interface("ModelExchange")?,
            scheduled_execution: interface("ScheduledExecution")?,
            fmi_version,
            variables,
        })
    }

    /// The variable named `name`.
    pub fn variable(&self, name: &str) -> Option<&Variable> {
        self.variables.iter().find(|v| v.name == name)
    }

    /// The minimal modelDescription the `fmi` crate needs for its binary interface: version,
    /// name, GUID or instantiation token, and the interfaces' identifiers.
    pub fn for_fmi_crate(&self) -> String {
        let escape = |s: &str| {
            s.replace('&', "&amp;")
                .replace('<', "&lt;")
                .replace('>', "&gt;")
                .replace('"', "&quot;")
        };
        let token = match self.version {
            FmiVersion::Fmi2 => "guid",
            FmiVersion::Fmi3 => "instantiationToken",
        };
        let mut xml = format!(
            "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<fmiModelDescription fmiVersion=\"{}\" \
             modelName=\"{}\" {token}=\"{}\">\n",
            escape(&self.fmi_version),
            escape(&self.model_name),
            escape(&self.token)
        );
        if let Some(me) = &self.model_exchange {
            xml.push_str(&format!(
                "  <ModelExchange modelIdentifier=\"{}\"/>\n",
                escape(&me.model_identifier)
            ));
        }
        if let Some(cs) = &self.co_simulation {
            xml.push_str(&format!(
                "  <CoSimulation modelIdentifier=\"{}\"/>\n",
                escape(&cs.model_identifier)
            ));
        }
        xml.push_str("  <ModelVariables/>\n  <ModelStructure/>\n</fmiModelDescription>\n");
        xml
    }
}

/// FMI 2 `<TypeDefinitions><SimpleType name><Real unit nominal/>`, FMI 3
/// `<TypeDefinitions><Float64Type name unit nominal/>`.
fn declared_types(root: &Node, version: FmiVersion) -> DeclaredTypes {
    let mut types = DeclaredTypes::new();
    for defs in children(root, "TypeDefinitions") {
        for t in defs.children().filter(|c| c.is_element()) {
            let Some(name) = t.attribute("name") else {
                continue;
            };
            let carrier = match version {
                FmiVersion::Fmi2 => t.children().find(|c| c.is_element()),
                FmiVersion::Fmi3 => Some(t),
            };
            if let Some(c) = carrier {
                let nominal = c.attribute("nominal").and_then(|v| v.parse().ok());
                types.insert(
                    name.to_owned(),
                    (c.attribute("unit").map(String::from), nominal),
                );
            }
        }
    }
    types
}

fn causality(node: &Node) -> Result<Causality, DescriptionError> {
    Ok(match node.attribute("causality").unwrap_or("local") {
        "parameter" => Causality::Parameter,
        "calculatedParameter" => Causality::CalculatedParameter,
        "structuralParameter" => Causality::StructuralParameter,
        "input" => Causality::Input,
        "output" => Causality::Output,
        "local" => Causality::Local,
        "independent" => Causality::Independent,
        other => return Err(invalid(node, format!("has an unknown causality {other:?}"))),
    })
}

/// The type and the element carrying its attributes: FMI 2's child, FMI 3's variable itself.
fn type_of<'a, 'input>(
    node: &Node<'a, 'input>,
    version: FmiVersion,
) -> Option<(VariableType, Node<'a, 'input>)> {
    use VariableType as T;
    let (tag, carrier) = match version {
        FmiVersion::Fmi2 => {
            let child = node.children().find(|c| {
                c.is_element()
                    && matches!(
                        c.tag_name().name(),
                        "Real" | "Integer" | "Boolean" | "String" | "Enumeration"
                    )
            })?;
            (child.tag_name().name(), child)
        }
        FmiVersion::Fmi3 => (node.tag_name().name(), *node),
    };
    let kind = match tag {
        "Real" | "Float64" => T::Float64,
        "Float32" => T::Float32,
        "Integer" | "Int8" | "UInt8" | "Int16" | "UInt16" | "Int32" | "UInt32" | "Int64"
        | "UInt64" => T::Integer,
        "Boolean" => T::Boolean,
        "String" => T::String,
        "Enumeration" => T::Enumeration,
        "Binary" => T::Binary,
        "Clock" => T::Clock,
        _ => return None,
    };
    Some((kind, carrier))
}

/// One `<ScalarVariable>` (FMI 2) or typed variable element (FMI 3); None for anything else
/// (e.g. an FMI 3 `<Annotations>` among the variables).
fn variable(
    node: &Node,
    version: FmiVersion,
    declared: &DeclaredTypes,
) -> Result<Option<Variable>, DescriptionError> {
    if version == FmiVersion::Fmi2 && node.tag_name().name() != "ScalarVariable" {
        return Ok(None);
    }
    let Some((kind, carrier)) = type_of(node, version) else {
        return match version {
            FmiVersion::Fmi2 => Err(invalid(
                node,
                "has no Real, Integer, Boolean, String or Enumeration element",
            )),
            FmiVersion::Fmi3 => Ok(None),
        };
    };
    let name = required(node, "name")?.to_owned();
    let value_reference = required(node, "valueReference")?
        .trim()
        .parse()
        .map_err(|_| {
            invalid(
                node,
                "has a valueReference that is not a 32-bit unsigned number",
            )
        })?;
    let inherited = carrier
        .attribute("declaredType")
        .and_then(|t| declared.get(t))
        .cloned()
        .unwrap_or_default();
    let real = matches!(kind, VariableType::Float64 | VariableType::Float32);
    let variability = node.attribute("variability");
    Ok(Some(Variable {
        name,
        value_reference,
        kind,
        causality: causality(node)?,
        continuous: variability.map_or(real, |v| v == "continuous"),
        array: children(node, "Dimension").next().is_some(),
        unit: carrier.attribute("unit").map(String::from).or(inherited.0),
        nominal: carrier
            .attribute("nominal")
            .and_then(|v| v.parse().ok())
            .or(inherited.1),
    }))
}

#[cfg(test)]
mod tests {
    use super::*;

    const FMI2: &str = r#"<?xml version="1.0"?>
<fmiModelDescription fmiVersion="2.0" modelName="p" guid="{g}" author="someone" license="MIT">
  <CoSimulation modelIdentifier="p" canHandleVariableCommunicationStepSize="true"
      canHandleMultipleSetPerTimeInstant="false"/>
  <UnitDefinitions><Unit name="rad"><BaseUnit rad="1"/></Unit></UnitDefinitions>
  <TypeDefinitions><SimpleType name="Angle"><Real quantity="Angle" unit="rad" nominal="0.5"/></SimpleType></TypeDefinitions>
  <LogCategories><Category name="logAll"/></LogCategories>
  <VendorAnnotations><Tool name="x"><anything goes="here"/></Tool></VendorAnnotations>
  <ModelVariables>
    <ScalarVariable name="theta" valueReference="0" causality="output">
      <Real declaredType="Angle"/>
      <Annotations><Tool name="y"/></Annotations>
    </ScalarVariable>
    <ScalarVariable name="n" valueReference="0" causality="output" variability="discrete"><Integer/></ScalarVariable>
  </ModelVariables>
  <ModelStructure/>
</fmiModelDescription>"#;

    #[test]
    fn fmi2_annotations_units_and_declared_types_are_read_not_refused() {
        let md = ModelDescription::parse(FMI2).unwrap();
        assert_eq!(md.version, FmiVersion::Fmi2);
        assert_eq!(md.token, "{g}");
        assert!(md.co_simulation.as_ref().unwrap().variable_step);
        let theta = md.variable("theta").unwrap();
        assert_eq!(theta.kind, VariableType::Float64);
        assert_eq!(theta.unit.as_deref(), Some("rad"));
        assert_eq!(theta.nominal, Some(0.5));
        assert!(theta.continuous);
        let n = md.variable("n").unwrap();
        assert_eq!(
            (n.kind, n.value_reference, n.continuous),
            (VariableType::Integer, 0, false)
        );
    }

    #[test]
    fn fmi3_arrays_and_every_float_attribute_are_read() {
        let xml = r#"<fmiModelDescription fmiVersion="3.0" modelName="m" instantiationToken="t">
  <ModelExchange modelIdentifier="m"/>
  <ModelVariables>
    <Float64 name="x" valueReference="1" causality="output" unit="m" displayUnit="mm"
      quantity="Length" nominal="2" unbounded="true" relativeQuantity="false"/>
    <Float64 name="v" valueReference="2"><Dimension start="3"/></Float64>
    <Float32 name="f" valueReference="3" causality="input"/>
  </ModelVariables>
</fmiModelDescription>"#;
        let md = ModelDescription::parse(xml).unwrap();
        assert!(md.co_simulation.is_none() && md.model_exchange.is_some());
        let x = md.variable("x").unwrap();
        assert_eq!((x.unit.as_deref(), x.nominal), (Some("m"), Some(2.0)));
        assert!(md.variable("v").unwrap().array);
        assert_eq!(md.variable("f").unwrap().kind, VariableType::Float32);
    }

    #[test]
    fn malformed_descriptions_name_the_element() {
        let missing = r#"<fmiModelDescription fmiVersion="2.0" modelName="m"/>"#;
        assert!(ModelDescription::parse(missing)
            .unwrap_err()
            .to_string()
            .contains("guid"));
        let vr = FMI2.replace(
            r#"name="theta" valueReference="0""#,
            r#"name="theta" valueReference="-1""#,
        );
        let e = ModelDescription::parse(&vr).unwrap_err().to_string();
        assert!(e.contains("theta") && e.contains("valueReference"), "{e}");
        let v1 = FMI2.replace(r#"fmiVersion="2.0""#, r#"fmiVersion="1.0""#);
        assert_eq!(
            ModelDescription::parse(&v1),
            Err(DescriptionError::Version("1.0".into()))
        );
        assert!(matches!(
            ModelDescription::parse("<a"),
            Err(DescriptionError::Xml(_))
        ));
    }

    /// Why this layer exists: fmi 0.8's schema refuses valid FMI (D1, D2 of issue 12). When an
    /// fmi release accepts these, the layer can go.
    #[test]
    fn the_fmi_crates_schema_refuses_valid_descriptions_this_layer_reads() {
        let fmi2: Result<fmi::schema::fmi2::Fmi2ModelDescription, _> = FMI2.parse();
        assert!(fmi2.is_err(), "fmi now reads FMI 2 annotations and author");
        let fmi3 = r#"<fmiModelDescription fmiVersion="3.0" modelName="m" instantiationToken="t">
  <CoSimulation modelIdentifier="m"/>
  <ModelVariables><Float64 name="x" valueReference="1" unit="m" nominal="2"/></ModelVariables>
  <ModelStructure/>
</fmiModelDescription>"#;
        let refused =
            fmi::schema::deserialize::<fmi::schema::fmi3::Fmi3ModelDescription>(fmi3).unwrap_err();
        assert!(refused.to_string().contains("unknown field"), "{refused}");
        assert!(ModelDescription::parse(FMI2).is_ok() && ModelDescription::parse(fmi3).is_ok());
    }

    #[test]
    fn the_fmi_crate_accepts_the_minimal_fmi3_description() {
        let xml = r#"<fmiModelDescription fmiVersion="3.0" modelName="m" instantiationToken="{t}">
  <CoSimulation modelIdentifier="m" canHandleVariableCommunicationStepSize="true"/>
</fmiModelDescription>"#;
        let md = ModelDescription::parse(xml).unwrap();
        let parsed: fmi::schema::fmi3::Fmi3ModelDescription =
            fmi::schema::deserialize(&md.for_fmi_crate()).unwrap();
        assert_eq!(parsed.instantiation_token, "{t}");
        assert_eq!(parsed.co_simulation.unwrap().model_identifier, "m");
    }

    #[test]
    fn the_fmi_crate_accepts_what_it_is_handed() {
        for xml in [
            FMI2.to_owned(),
            FMI2.replace("modelName=\"p\"", "modelName=\"a &amp; &quot;b&quot;\""),
        ] {
            let md = ModelDescription::parse(&xml).unwrap();
            let minimal = md.for_fmi_crate();
            let parsed: fmi::schema::fmi2::Fmi2ModelDescription = minimal.parse().unwrap();
            assert_eq!(parsed.guid, "{g}");
            assert_eq!(parsed.model_name, md.model_name);
        }
    }
}
