//! A checked model description: the parts of a [`Spec`], validated once by
//! [`ModelDescription::new`], indexed by value reference, with its XML text and GUID.

use crate::check;
use crate::parts::{
    CoSimulationCapabilities, DefaultExperiment, EnumerationType, Identity, LogCategory,
    ModelStructure, UnitDefinition,
};
use crate::variable::Variable;
use crate::xml;
use sha2::{Digest, Sha256};

/// `variableNamingConvention`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum NamingConvention {
    /// Any name.
    Flat,
    /// The structured grammar of FMI 2.0.4 §2.2.9 ([`crate::naming`]).
    Structured,
}

impl NamingConvention {
    /// The XML attribute value.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Flat => "flat",
            Self::Structured => "structured",
        }
    }
}

/// Everything a model says about itself, before checking.
#[derive(Debug, Clone, PartialEq)]
pub struct Spec {
    /// Name, identifier, description, version, generation tool.
    pub identity: Identity,
    /// How variable names are formed.
    pub naming: NamingConvention,
    /// `<CoSimulation>` flags.
    pub capabilities: CoSimulationCapabilities,
    /// `<UnitDefinitions>` (omitted when empty).
    pub units: Vec<UnitDefinition>,
    /// `<TypeDefinitions>`: enumeration types (omitted when empty).
    pub enumerations: Vec<EnumerationType>,
    /// `<LogCategories>` (omitted when empty).
    pub log_categories: Vec<LogCategory>,
    /// `<DefaultExperiment>`.
    pub default_experiment: Option<DefaultExperiment>,
    /// `<ModelVariables>`, in XML order (the 1-based FMI index is the position plus one).
    pub variables: Vec<Variable>,
    /// `<ModelStructure>`.
    pub structure: ModelStructure,
}

/// Why a [`Spec`] is not a valid FMI 2.0 co-simulation model description: every problem found.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("model description of {model} is invalid:\n  {}", problems.join("\n  "))]
pub struct DescriptionError {
    /// `modelIdentifier`.
    pub model: String,
    /// One line per problem, each naming the variable or element.
    pub problems: Vec<String>,
}

/// Marks "no variable" in the value-reference index.
const NONE: u32 = u32::MAX;

/// A model description that passed every check, with O(1) lookup by value reference.
#[derive(Debug, Clone, PartialEq)]
pub struct ModelDescription {
    spec: Spec,
    /// `index[vr]` is the variable's position in `spec.variables`, or [`NONE`].
    index: Vec<u32>,
    guid: String,
    xml: String,
}

impl ModelDescription {
    /// Checks `spec` (see [`crate::check`]) and writes its XML; the GUID is [`guid_of`] the
    /// XML written with an empty `guid` attribute.
    pub fn new(spec: Spec) -> Result<Self, DescriptionError> {
        let problems = check::problems(&spec);
        if !problems.is_empty() {
            return Err(DescriptionError {
                model: spec.identity.model_identifier.clone(),
                problems,
            });
        }
        let max_vr = spec
            .variables
            .iter()
            .map(|v| v.value_reference)
            .max()
            .unwrap_or(0);
        let mut index = vec![NONE; max_vr as usize + 1];
        for (i, v) in spec.variables.iter().enumerate() {
            index[v.value_reference as usize] = i as u32;
        }
        let mut me = Self {
            spec,
            index,
            guid: String::new(),
            xml: String::new(),
        };
        let canonical = xml::write(&me, "");
        me.guid = guid_of(&canonical);
        me.xml = xml::write(&me, &me.guid);
        Ok(me)
    }

    /// The parts it was built from.
    pub fn spec(&self) -> &Spec {
        &self.spec
    }

    /// Name, identifier, description, version, generation tool.
    pub fn identity(&self) -> &Identity {
        &self.spec.identity
    }

    /// `modelIdentifier`.
    pub fn model_identifier(&self) -> &str {
        &self.spec.identity.model_identifier
    }

    /// The `<CoSimulation>` flags.
    pub fn capabilities(&self) -> &CoSimulationCapabilities {
        &self.spec.capabilities
    }

    /// The log categories.
    pub fn log_categories(&self) -> &[LogCategory] {
        &self.spec.log_categories
    }

    /// Every variable in `ModelVariables` order.
    pub fn variables(&self) -> &[Variable] {
        &self.spec.variables
    }

    /// The position (0-based) in [`Self::variables`] of the variable with value reference
    /// `vr`. Allocation-free O(1).
    #[inline]
    pub fn index_of(&self, vr: u32) -> Option<usize> {
        match self.index.get(vr as usize) {
            Some(&i) if i != NONE => Some(i as usize),
            _ => None,
        }
    }

    /// The variable with value reference `vr`.
    #[inline]
    pub fn by_vr(&self, vr: u32) -> Option<&Variable> {
        self.index_of(vr).map(|i| &self.spec.variables[i])
    }

    /// The variable named `name` (linear search: for tools and tests, not the step path).
    pub fn by_name(&self, name: &str) -> Option<&Variable> {
        self.spec.variables.iter().find(|v| v.name == name)
    }

    /// The enumeration type named `name`.
    pub fn enumeration(&self, name: &str) -> Option<&EnumerationType> {
        self.spec.enumerations.iter().find(|e| e.name == name)
    }

    /// `<ModelStructure>`.
    pub fn structure(&self) -> &ModelStructure {
        &self.spec.structure
    }

    /// The GUID: [`guid_of`] the [`Self::canonical_xml`].
    pub fn guid(&self) -> &str {
        &self.guid
    }

    /// The complete `modelDescription.xml` (deterministic: no generation date).
    pub fn xml(&self) -> &str {
        &self.xml
    }

    /// The XML with an empty `guid` attribute: the text the GUID hashes.
    pub fn canonical_xml(&self) -> String {
        xml::write(self, "")
    }

    /// Writes [`Self::xml`] to `path`.
    pub fn write(&self, path: impl AsRef<std::path::Path>) -> std::io::Result<()> {
        std::fs::write(path, self.xml.as_bytes())
    }
}

/// The GUID of a canonical text: SHA-256 of its UTF-8 bytes, the first 16 bytes written as
/// `{xxxxxxxx-xxxx-xxxx-xxxx-xxxxxxxxxxxx}` (lower-case hex).
pub fn guid_of(canonical: &str) -> String {
    let digest = Sha256::digest(canonical.as_bytes());
    let hex: String = digest[..16].iter().map(|b| format!("{b:02x}")).collect();
    format!(
        "{{{}-{}-{}-{}-{}}}",
        &hex[0..8],
        &hex[8..12],
        &hex[12..16],
        &hex[16..20],
        &hex[20..32]
    )
}
