//! One scalar variable of a model: its FMI 2.0 attributes, nothing about what it means.
//!
//! A model crate builds its variables with [`Variable::new`] and the chainable setters, then
//! hands them to [`crate::ModelDescription::new`], which checks every combination against the
//! FMI 2.0.4 tables (§2.2.7) before anything is written or exported.

use std::fmt;

/// FMI 2.0 `causality`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Causality {
    /// Set by the environment before initialization (fixed) or between steps (tunable).
    Parameter,
    /// Computed by the FMU from parameters.
    CalculatedParameter,
    /// Set by the environment at communication points.
    Input,
    /// Computed by the FMU at communication points.
    Output,
    /// Internal; may be inspected.
    Local,
    /// The independent variable (time); at most one.
    Independent,
}

impl Causality {
    /// The XML attribute value.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Parameter => "parameter",
            Self::CalculatedParameter => "calculatedParameter",
            Self::Input => "input",
            Self::Output => "output",
            Self::Local => "local",
            Self::Independent => "independent",
        }
    }
}

/// FMI 2.0 `variability`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Variability {
    /// Never changes.
    Constant,
    /// Changes only before `fmi2ExitInitializationMode`.
    Fixed,
    /// Changes only at communication points, when the environment sets it.
    Tunable,
    /// Changes only at communication points (or events).
    Discrete,
    /// Changes at any time (Real only).
    Continuous,
}

impl Variability {
    /// The XML attribute value.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Constant => "constant",
            Self::Fixed => "fixed",
            Self::Tunable => "tunable",
            Self::Discrete => "discrete",
            Self::Continuous => "continuous",
        }
    }
}

/// FMI 2.0 `initial`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Initial {
    /// Initialised with the `start` value.
    Exact,
    /// Iteration start value; the FMU may change it during initialization.
    Approx,
    /// Computed by the FMU during initialization; no `start` value.
    Calculated,
}

impl Initial {
    /// The XML attribute value.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Exact => "exact",
            Self::Approx => "approx",
            Self::Calculated => "calculated",
        }
    }
}

/// The type element of a scalar variable (`<Real>`, `<Integer>`, ...).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum ScalarType {
    /// `<Real>`, `fmi2Real` (f64).
    Real,
    /// `<Integer>`, `fmi2Integer` (i32).
    Integer,
    /// `<Boolean>`, `fmi2Boolean`.
    Boolean,
    /// `<String>`, `fmi2String`.
    String,
    /// `<Enumeration>` of a declared type; accessed with `fmi2GetInteger`/`fmi2SetInteger`.
    Enumeration,
}

impl ScalarType {
    /// The XML element name.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Real => "Real",
            Self::Integer => "Integer",
            Self::Boolean => "Boolean",
            Self::String => "String",
            Self::Enumeration => "Enumeration",
        }
    }

    /// The FMI base type the C API accesses the variable with (`Enumeration` is an Integer).
    pub fn access_type(self) -> ScalarType {
        match self {
            Self::Enumeration => Self::Integer,
            other => other,
        }
    }
}

impl fmt::Display for ScalarType {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

/// A `start` value.
#[derive(Debug, Clone, PartialEq)]
pub enum Start {
    /// Of a Real variable.
    Real(f64),
    /// Of an Integer variable.
    Integer(i32),
    /// Of a Boolean variable.
    Boolean(bool),
    /// Of a String variable.
    String(String),
    /// Of an Enumeration variable: the item's value.
    Enumeration(i32),
}

impl Start {
    /// The type element this value belongs in.
    pub fn scalar_type(&self) -> ScalarType {
        match self {
            Self::Real(_) => ScalarType::Real,
            Self::Integer(_) => ScalarType::Integer,
            Self::Boolean(_) => ScalarType::Boolean,
            Self::String(_) => ScalarType::String,
            Self::Enumeration(_) => ScalarType::Enumeration,
        }
    }

    /// The value as a number (Real, Integer and Enumeration), for bound checks.
    pub fn as_number(&self) -> Option<f64> {
        match *self {
            Self::Real(v) => Some(v),
            Self::Integer(v) | Self::Enumeration(v) => Some(f64::from(v)),
            Self::Boolean(_) | Self::String(_) => None,
        }
    }
}

impl fmt::Display for Start {
    /// The value as it is written in the XML (`f64` as the shortest round-trip decimal).
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Real(v) => write!(f, "{v}"),
            Self::Integer(v) | Self::Enumeration(v) => write!(f, "{v}"),
            Self::Boolean(b) => write!(f, "{b}"),
            Self::String(s) => f.write_str(s),
        }
    }
}

/// One scalar variable: everything `modelDescription.xml` says about it.
#[derive(Debug, Clone, PartialEq)]
pub struct Variable {
    /// Name, e.g. `master.q[1]` (structured convention).
    pub name: String,
    /// Value reference; unique over all types in this crate's descriptions.
    pub value_reference: u32,
    /// Human-readable description (omitted from the XML when empty).
    pub description: String,
    /// FMI causality.
    pub causality: Causality,
    /// FMI variability.
    pub variability: Variability,
    /// FMI initial; `None` omits the attribute (required for inputs and independents).
    pub initial: Option<Initial>,
    /// The type element.
    pub kind: ScalarType,
    /// `declaredType`: the name of a type definition (required for Enumeration).
    pub declared_type: Option<String>,
    /// Start value.
    pub start: Option<Start>,
    /// Unit (a name defined in `UnitDefinitions`), Real only.
    pub unit: Option<String>,
    /// Inclusive lower bound (Real, Integer, Enumeration).
    pub min: Option<f64>,
    /// Inclusive upper bound (Real, Integer, Enumeration).
    pub max: Option<f64>,
}

impl Variable {
    /// A variable with no `initial`, `start`, unit, bounds or description yet.
    pub fn new(
        name: impl Into<String>,
        value_reference: u32,
        kind: ScalarType,
        causality: Causality,
        variability: Variability,
    ) -> Self {
        Self {
            name: name.into(),
            value_reference,
            description: String::new(),
            causality,
            variability,
            initial: None,
            kind,
            declared_type: None,
            start: None,
            unit: None,
            min: None,
            max: None,
        }
    }

    /// Sets `initial`.
    pub fn initial(mut self, initial: Initial) -> Self {
        self.initial = Some(initial);
        self
    }

    /// Sets `start`.
    pub fn start(mut self, start: Start) -> Self {
        self.start = Some(start);
        self
    }

    /// Sets the unit.
    pub fn unit(mut self, unit: impl Into<String>) -> Self {
        self.unit = Some(unit.into());
        self
    }

    /// Sets the inclusive lower bound.
    pub fn min(mut self, min: f64) -> Self {
        self.min = Some(min);
        self
    }

    /// Sets the inclusive upper bound.
    pub fn max(mut self, max: f64) -> Self {
        self.max = Some(max);
        self
    }

    /// Sets `declaredType`.
    pub fn declared_type(mut self, name: impl Into<String>) -> Self {
        self.declared_type = Some(name.into());
        self
    }

    /// Sets the description.
    pub fn description(mut self, text: impl Into<String>) -> Self {
        self.description = text.into();
        self
    }

    /// The Real start value, if any.
    pub fn start_real(&self) -> Option<f64> {
        match self.start {
            Some(Start::Real(v)) => Some(v),
            _ => None,
        }
    }

    /// The Boolean start value, if any.
    pub fn start_boolean(&self) -> Option<bool> {
        match self.start {
            Some(Start::Boolean(v)) => Some(v),
            _ => None,
        }
    }

    /// The Integer or Enumeration start value, if any.
    pub fn start_integer(&self) -> Option<i32> {
        match self.start {
            Some(Start::Integer(v) | Start::Enumeration(v)) => Some(v),
            _ => None,
        }
    }

    /// `causality` and `variability` in words, e.g. `"fixed parameter"`, for messages.
    pub fn role(&self) -> &'static str {
        match (self.causality, self.variability) {
            (Causality::Parameter, Variability::Fixed) => "fixed parameter",
            (Causality::Parameter, Variability::Tunable) => "tunable parameter",
            (Causality::Parameter, _) => "parameter",
            (Causality::CalculatedParameter, _) => "calculated parameter",
            (Causality::Input, _) => "input",
            (Causality::Output, _) => "output",
            (Causality::Local, Variability::Constant) => "constant",
            (Causality::Local, _) => "local variable",
            (Causality::Independent, _) => "independent variable",
        }
    }
}
