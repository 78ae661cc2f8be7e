//! The parts of a model description other than the variables: identity, co-simulation
//! capabilities, units, type definitions, log categories, default experiment and
//! `<ModelStructure>`.

/// `fmiModelDescription` attributes that name the model.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Identity {
    /// `modelName`.
    pub model_name: String,
    /// `CoSimulation/@modelIdentifier`: the shared library's base name (a C identifier).
    pub model_identifier: String,
    /// `description`.
    pub description: String,
    /// `version`.
    pub version: String,
    /// `generationTool`.
    pub generation_tool: String,
}

/// The `<CoSimulation>` capability flags (FMI 2.0.4 §4.3.1).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct CoSimulationCapabilities {
    /// `needsExecutionTool`.
    pub needs_execution_tool: bool,
    /// `canHandleVariableCommunicationStepSize`.
    pub can_handle_variable_communication_step_size: bool,
    /// `canInterpolateInputs`.
    pub can_interpolate_inputs: bool,
    /// `maxOutputDerivativeOrder`.
    pub max_output_derivative_order: u32,
    /// `canRunAsynchronuously` (sic, FMI 2.0 spelling).
    pub can_run_asynchronuously: bool,
    /// `canBeInstantiatedOnlyOncePerProcess`.
    pub can_be_instantiated_only_once_per_process: bool,
    /// `canNotUseMemoryManagementFunctions`.
    pub can_not_use_memory_management_functions: bool,
    /// `canGetAndSetFMUstate`.
    pub can_get_and_set_fmu_state: bool,
    /// `canSerializeFMUstate`.
    pub can_serialize_fmu_state: bool,
    /// `providesDirectionalDerivative`.
    pub provides_directional_derivative: bool,
}

impl CoSimulationCapabilities {
    /// `(attribute, value)` pairs in XSD attribute order.
    pub fn attributes(&self) -> [(&'static str, String); 10] {
        let b = |v: bool| v.to_string();
        [
            ("needsExecutionTool", b(self.needs_execution_tool)),
            (
                "canHandleVariableCommunicationStepSize",
                b(self.can_handle_variable_communication_step_size),
            ),
            ("canInterpolateInputs", b(self.can_interpolate_inputs)),
            (
                "maxOutputDerivativeOrder",
                self.max_output_derivative_order.to_string(),
            ),
            ("canRunAsynchronuously", b(self.can_run_asynchronuously)),
            (
                "canBeInstantiatedOnlyOncePerProcess",
                b(self.can_be_instantiated_only_once_per_process),
            ),
            (
                "canNotUseMemoryManagementFunctions",
                b(self.can_not_use_memory_management_functions),
            ),
            ("canGetAndSetFMUstate", b(self.can_get_and_set_fmu_state)),
            ("canSerializeFMUstate", b(self.can_serialize_fmu_state)),
            (
                "providesDirectionalDerivative",
                b(self.provides_directional_derivative),
            ),
        ]
    }
}

/// A unit: SI base-unit exponents, `factor` and `offset` (`<BaseUnit>`, FMI 2.0.4 §2.2.2).
#[derive(Debug, Clone, PartialEq)]
pub struct UnitDefinition {
    /// Unit name, as referenced by the variables' `unit` attribute.
    pub name: String,
    /// Exponents of `kg, m, s, A, K, mol, cd, rad`, in this (the XSD's) order.
    pub exponents: [i32; 8],
    /// `factor` (1 is omitted from the XML).
    pub factor: f64,
    /// `offset` (0 is omitted from the XML).
    pub offset: f64,
}

/// The base-unit attribute names, in the order of [`UnitDefinition::exponents`].
pub const BASE_UNITS: [&str; 8] = ["kg", "m", "s", "A", "K", "mol", "cd", "rad"];

impl UnitDefinition {
    /// A unit `kg^kg m^m s^s rad^rad` (the exponents mechanics needs), factor 1, offset 0.
    pub fn mechanical(name: impl Into<String>, kg: i32, m: i32, s: i32, rad: i32) -> Self {
        Self {
            name: name.into(),
            exponents: [kg, m, s, 0, 0, 0, 0, rad],
            factor: 1.0,
            offset: 0.0,
        }
    }
}

/// One item of an enumeration type.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct EnumerationItem {
    /// `name`.
    pub name: String,
    /// `value` (what `fmi2GetInteger` returns for it).
    pub value: i32,
    /// `description` (omitted when empty).
    pub description: String,
}

/// A `<SimpleType>` with an `<Enumeration>` element (the only declared types this crate writes).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct EnumerationType {
    /// `name`, referenced by the variables' `declaredType`.
    pub name: String,
    /// `description` (omitted when empty).
    pub description: String,
    /// The items, in XML order.
    pub items: Vec<EnumerationItem>,
}

impl EnumerationType {
    /// The item with value `value`.
    pub fn item(&self, value: i32) -> Option<&EnumerationItem> {
        self.items.iter().find(|i| i.value == value)
    }
}

/// A log category the FMU accepts in `fmi2SetDebugLogging`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct LogCategory {
    /// Category name.
    pub name: String,
    /// What it logs.
    pub description: String,
}

/// `<DefaultExperiment>` attributes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DefaultExperiment {
    /// `startTime` (s).
    pub start_time: f64,
    /// `stopTime` (s).
    pub stop_time: f64,
    /// `stepSize` (s): the preferred communication step.
    pub step_size: f64,
}

/// How a known enters an unknown (FMI 2.0 `dependenciesKind`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum DependencyKind {
    /// No particular structure, `f(v)`.
    Dependent,
    /// A constant factor, `c v`.
    Constant,
    /// A factor that depends on fixed parameters only, `p v`.
    Fixed,
    /// A factor that depends on tunable parameters only.
    Tunable,
    /// A factor that changes only at events / communication points.
    Discrete,
}

impl DependencyKind {
    /// The XML attribute value.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Dependent => "dependent",
            Self::Constant => "constant",
            Self::Fixed => "fixed",
            Self::Tunable => "tunable",
            Self::Discrete => "discrete",
        }
    }
}

/// One `<Unknown>` of `<ModelStructure>`, by value references.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Unknown {
    /// The unknown's value reference.
    pub vr: u32,
    /// The knowns it depends on, ascending in `ModelVariables` order; `None` omits the
    /// attribute (dependence on every known), `Some(empty)` means on none.
    pub dependencies: Option<Vec<u32>>,
    /// `dependenciesKind`, one per dependency; `None` omits the attribute.
    pub kinds: Option<Vec<DependencyKind>>,
}

/// `<ModelStructure>` of a co-simulation FMU that exposes no states (no `<Derivatives>`).
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct ModelStructure {
    /// `<Outputs>`: every output, in `ModelVariables` order.
    pub outputs: Vec<Unknown>,
    /// `<InitialUnknowns>`: outputs with `initial` approx/calculated and every calculated
    /// parameter, in `ModelVariables` order.
    pub initial_unknowns: Vec<Unknown>,
}
