//! A mapped variable, checked for its type and causality ([`lookup`]).

use crate::model_description::{Causality, ModelDescription, VariableType};

/// A mapped variable that is missing or unusable.
#[derive(Debug, thiserror::Error)]
#[error("FMU {path}: variable `{name}` {problem}")]
pub struct VariableError {
    /// The FMU.
    pub path: String,
    /// The variable.
    pub name: String,
    /// What is wrong with it.
    pub problem: String,
}

/// What a mapping needs to know of a variable's causality.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    /// A parameter (structural ones included).
    Parameter,
    /// An input.
    Input,
    /// An output.
    Output,
    /// A local.
    Local,
    /// Calculated parameters and the independent variable.
    Other,
}

impl From<Causality> for Kind {
    fn from(c: Causality) -> Self {
        match c {
            Causality::Parameter | Causality::StructuralParameter => Self::Parameter,
            Causality::Input => Self::Input,
            Causality::Output => Self::Output,
            Causality::Local => Self::Local,
            Causality::CalculatedParameter | Causality::Independent => Self::Other,
        }
    }
}

/// The variable `name`, checked to be a scalar Real/Float64 (or FMI 3 Float32, converted) of a
/// causality in `wanted`.
pub fn lookup(
    md: &ModelDescription,
    path: &str,
    name: &str,
    wanted: &[Kind],
    role: &str,
) -> Result<u32, VariableError> {
    let refuse = |problem: String| VariableError {
        path: path.to_owned(),
        name: name.to_owned(),
        problem,
    };
    let v = md
        .variable(name)
        .ok_or_else(|| refuse("does not exist".into()))?;
    let real = VariableType::Float64.name(md.version);
    if v.array {
        return Err(refuse(format!(
            "is an array ({}); as {role} map a scalar {real} variable",
            v.kind.name(md.version)
        )));
    }
    if !matches!(v.kind, VariableType::Float64 | VariableType::Float32) {
        let kind = v.kind.name(md.version);
        let article = if kind.starts_with(['A', 'E', 'I', 'O', 'U']) {
            "an"
        } else {
            "a"
        };
        return Err(refuse(format!(
            "is {article} {kind} variable; as {role} it must be a {real}"
        )));
    }
    let is_state = role == "a state" || role == "a derivative";
    if is_state && !v.continuous {
        return Err(refuse(format!(
            "is not continuous; as {role} it must be a continuous {real}"
        )));
    }
    let kind = Kind::from(v.causality);
    if !wanted.contains(&kind) {
        return Err(refuse(format!(
            "has causality {kind:?}, but as {role} it must be one of {wanted:?}"
        )));
    }
    Ok(v.value_reference)
}
