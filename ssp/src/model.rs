//! The part of SSP 1.0 a system of FMUs needs: components with typed connectors and
//! parameter sets, connections, and the default experiment.

/// A parameter's value, typed as in `SystemStructureParameterValues.xsd`.
#[derive(Debug, Clone, PartialEq)]
pub enum ParameterValue {
    /// `<ssv:Real value="…"/>`.
    Real(f64),
    /// `<ssv:Integer value="…"/>` (also how an FMI 2.0 Enumeration is set).
    Integer(i32),
    /// `<ssv:Boolean value="true|false"/>`.
    Boolean(bool),
    /// `<ssv:String value="…"/>`.
    String(String),
}

impl ParameterValue {
    /// The element name: `Real`, `Integer`, `Boolean` or `String`.
    pub fn type_name(&self) -> &'static str {
        match self {
            Self::Real(_) => "Real",
            Self::Integer(_) => "Integer",
            Self::Boolean(_) => "Boolean",
            Self::String(_) => "String",
        }
    }
}

/// One named value of a parameter set.
#[derive(Debug, Clone, PartialEq)]
pub struct Parameter {
    /// The FMU variable's name.
    pub name: String,
    /// Its value.
    pub value: ParameterValue,
}

/// A named set of parameter values (`ssv:ParameterSet`).
#[derive(Debug, Clone, PartialEq)]
pub struct ParameterSet {
    /// The set's name (Ecos applies a set only when `init(parameter_set=NAME)` names it).
    pub name: String,
    /// The values, in order.
    pub parameters: Vec<Parameter>,
}

/// `kind` of a connector.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ConnectorKind {
    /// Read by the component.
    Input,
    /// Produced by the component.
    Output,
    /// A parameter.
    Parameter,
}

impl ConnectorKind {
    /// The attribute value.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Input => "input",
            Self::Output => "output",
            Self::Parameter => "parameter",
        }
    }
}

/// The type element of a connector (`ssc:GTypeChoice`; libcosim requires one).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ConnectorType {
    /// `<ssc:Real/>`.
    Real,
    /// `<ssc:Integer/>`.
    Integer,
    /// `<ssc:Boolean/>`.
    Boolean,
    /// `<ssc:String/>`.
    String,
}

impl ConnectorType {
    /// The element name.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Real => "Real",
            Self::Integer => "Integer",
            Self::Boolean => "Boolean",
            Self::String => "String",
        }
    }
}

/// One connector of a component.
#[derive(Debug, Clone, PartialEq)]
pub struct Connector {
    /// The FMU variable's name.
    pub name: String,
    /// Input, output or parameter.
    pub kind: ConnectorKind,
    /// Its type.
    pub ty: ConnectorType,
}

/// One FMU in the system.
#[derive(Debug, Clone, PartialEq)]
pub struct Component {
    /// The instance name connections refer to.
    pub name: String,
    /// The FMU's path inside the package (`resources/<file>.fmu`).
    pub source: String,
    /// The variables the system connects (and, optionally, others a user may want to see).
    pub connectors: Vec<Connector>,
    /// Its parameter values, written to `resources/<name>.ssv` and bound to the component.
    pub parameters: Option<ParameterSet>,
}

/// A connection from an output to an input.
#[derive(Debug, Clone, PartialEq)]
pub struct Connection {
    /// The source component.
    pub start_element: String,
    /// The source variable.
    pub start_connector: String,
    /// The destination component.
    pub end_element: String,
    /// The destination variable.
    pub end_connector: String,
}

/// A group of connections, written in order after an XML comment that says why they are
/// where they are.
#[derive(Debug, Clone, PartialEq)]
pub struct ConnectionGroup {
    /// The comment (plain text; `--` is not allowed in XML comments and is refused).
    pub comment: String,
    /// The connections.
    pub connections: Vec<Connection>,
}

/// `ssd:DefaultExperiment`, with the fixed-step annotation libcosim reads.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DefaultExperiment {
    /// Start time (s).
    pub start_time: f64,
    /// Stop time (s).
    pub stop_time: f64,
    /// The communication step (s): `osp:FixedStepAlgorithm baseStepSize`.
    pub step_size: f64,
}

/// A system structure: one system of components and connections.
#[derive(Debug, Clone, PartialEq)]
pub struct SystemStructure {
    /// The structure's name (`SystemStructureDescription/@name`).
    pub name: String,
    /// What it is, written as a comment at the top of the description.
    pub description: String,
    /// The system's name (`System/@name`).
    pub system_name: String,
    /// The components, in order.
    pub components: Vec<Component>,
    /// The connections, in groups, in order.
    pub connections: Vec<ConnectionGroup>,
    /// The default experiment.
    pub default_experiment: Option<DefaultExperiment>,
}

impl SystemStructure {
    /// The component named `name`.
    pub fn component(&self, name: &str) -> Option<&Component> {
        self.components.iter().find(|c| c.name == name)
    }

    /// Every connection in document order.
    pub fn all_connections(&self) -> impl Iterator<Item = &Connection> {
        self.connections.iter().flat_map(|g| g.connections.iter())
    }
}
