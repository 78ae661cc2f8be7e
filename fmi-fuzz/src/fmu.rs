//! One FMU on disk: unpacked, its `modelDescription.xml` read into what the fuzzer needs
//! (variables by type and role, capability flags, log categories), its library `dlopen`ed
//! with every FMI 2.0 common and co-simulation function resolved.

use crate::error::FuzzError;
use fmi2_import::{ModelDescription, ScalarType, archive};
use quick_xml::events::Event;
use std::path::{Path, PathBuf};

/// The library loader is the host's (`fmi2_import::library`): the fuzzer loads with
/// [`Library::load_resident`] so that valgrind can still name the FMU's code at exit.
pub use fmi2_import::library::{Functions, Library};

/// [`Library::load_resident`] with the host's error as the fuzzer's.
pub fn load_library(path: &Path) -> Result<Library, FuzzError> {
    Library::load_resident(path).map_err(|e| match e {
        fmi2_import::HostError::MissingFunction { path, function } => FuzzError::MissingFunction {
            library: path,
            function,
        },
        fmi2_import::HostError::Load { path, message } => FuzzError::Load {
            library: path,
            message,
        },
        other => FuzzError::Load {
            library: path.display().to_string(),
            message: other.to_string(),
        },
    })
}

/// The `<CoSimulation>` capability flags that decide what the fuzzer expects.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Capabilities {
    /// `canGetAndSetFMUstate`.
    pub get_and_set_state: bool,
    /// `canSerializeFMUstate`.
    pub serialize_state: bool,
    /// `providesDirectionalDerivative`.
    pub directional_derivative: bool,
    /// `canInterpolateInputs` (`fmi2SetRealInputDerivatives`).
    pub interpolate_inputs: bool,
    /// `maxOutputDerivativeOrder` (`fmi2GetRealOutputDerivatives` when > 0).
    pub max_output_derivative_order: u32,
    /// `canRunAsynchronuously` (the standard's spelling): `fmi2DoStep` may return
    /// `fmi2Pending`, `fmi2CancelStep` is meaningful.
    pub run_asynchronously: bool,
    /// `canNotUseMemoryManagementFunctions`: null `allocateMemory`/`freeMemory` are allowed.
    pub no_memory_management: bool,
    /// `canBeInstantiatedOnlyOncePerProcess`.
    pub only_one_instance: bool,
    /// Whether the XML also has a `<ModelExchange>` element (then `fmi2ModelExchange` is a
    /// legitimate `fmuType`).
    pub model_exchange: bool,
}

/// What a variable is for the fuzzer: its type, value reference and when it may be set.
#[derive(Debug, Clone, PartialEq)]
pub struct Variable {
    /// `name`.
    pub name: String,
    /// `valueReference`.
    pub vr: u32,
    /// The type element.
    pub kind: ScalarType,
    /// `causality`.
    pub causality: String,
    /// `variability`.
    pub variability: String,
    /// The `start` attribute as written.
    pub start: Option<String>,
}

impl Variable {
    /// Settable before initialization ends: inputs and non-constant parameters (FMI 2.0.4
    /// §2.2.7, the `fmi2SetXXX` conditions).
    pub fn settable_before_init(&self) -> bool {
        self.causality == "input"
            || (self.causality == "parameter" && self.variability != "constant")
    }

    /// Settable in `stepComplete`: inputs and tunable parameters.
    pub fn settable_after_init(&self) -> bool {
        self.causality == "input"
            || (self.causality == "parameter" && self.variability == "tunable")
    }

    /// The start value of a Real, if it has a parsable one.
    pub fn real_start(&self) -> Option<f64> {
        self.start.as_deref().and_then(|s| s.trim().parse().ok())
    }
}

/// An unpacked FMU: description, capability flags, variables and the path of its library.
#[derive(Debug)]
pub struct FmuFile {
    /// The `.fmu` path as given.
    pub path: PathBuf,
    /// The parsed model description.
    pub description: ModelDescription,
    /// Capability flags of `<CoSimulation>`.
    pub capabilities: Capabilities,
    /// `<LogCategories>` names, in document order.
    pub log_categories: Vec<String>,
    /// Every scalar variable.
    pub variables: Vec<Variable>,
    /// `binaries/linux64/<modelIdentifier>.so` inside the unpacked directory.
    pub library_path: PathBuf,
    /// `file://` URI of the unpacked `resources/` directory.
    pub resources_uri: String,
    root: PathBuf,
    // Removed on drop (when this value unpacked the archive itself).
    _dir: Option<archive::TempDir>,
}

/// Reads what `fmi2_import::ModelDescription` does not: the log category names and whether a
/// `<ModelExchange>` element exists.
fn extra_description(xml: &str) -> Result<(Vec<String>, bool), FuzzError> {
    let mut reader = quick_xml::Reader::from_str(xml);
    let mut categories = Vec::new();
    let mut model_exchange = false;
    let mut in_categories = false;
    loop {
        let event = reader
            .read_event()
            .map_err(|e| FuzzError::Description(format!("XML error: {e}")))?;
        match event {
            Event::Start(e) | Event::Empty(e) => match e.name().as_ref() {
                "ModelExchange" => model_exchange = true,
                "LogCategories" => in_categories = true,
                "Category" if in_categories => {
                    for a in e.attributes().flatten() {
                        if a.key.as_ref() == "name" {
                            let v = a
                                .normalized_value(quick_xml::XmlVersion::Implicit1_0)
                                .map_err(|e| FuzzError::Description(e.to_string()))?;
                            categories.push(v.into_owned());
                        }
                    }
                }
                _ => {}
            },
            Event::End(e) if e.name().as_ref() == "LogCategories" => in_categories = false,
            Event::Eof => break,
            _ => {}
        }
    }
    Ok((categories, model_exchange))
}

impl FmuFile {
    /// Unpacks `path` and reads its model description. Refuses FMUs without co-simulation or
    /// without a `linux64` binary, naming what is missing.
    pub fn open(path: &Path) -> Result<Self, FuzzError> {
        let dir = archive::extract(path).map_err(|e| FuzzError::Fmu {
            fmu: path.display().to_string(),
            message: e.to_string(),
        })?;
        let root = dir.path().to_path_buf();
        Self::read(path, root, Some(dir))
    }

    /// Reads an FMU already unpacked into `root` (by another [`FmuFile`] that outlives this
    /// one: the supervisor unpacks once for all its child processes).
    pub fn open_unpacked(path: &Path, root: &Path) -> Result<Self, FuzzError> {
        Self::read(path, root.to_path_buf(), None)
    }

    fn read(path: &Path, root: PathBuf, dir: Option<archive::TempDir>) -> Result<Self, FuzzError> {
        let xml_path = root.join("modelDescription.xml");
        let xml = fmi2_import::description::read_text(
            &xml_path,
            &fmi2_import::description::Limits::DEFAULT,
        )
        .map_err(|e| FuzzError::Fmu {
            fmu: path.display().to_string(),
            message: format!("reading modelDescription.xml: {e}"),
        })?;
        let description = ModelDescription::parse(&xml).map_err(|e| FuzzError::Fmu {
            fmu: path.display().to_string(),
            message: e.to_string(),
        })?;
        let (log_categories, model_exchange) = extra_description(&xml)?;
        let flag = |name: &str| description.capability(name);
        let capabilities = Capabilities {
            get_and_set_state: flag("canGetAndSetFMUstate"),
            serialize_state: flag("canSerializeFMUstate"),
            directional_derivative: flag("providesDirectionalDerivative"),
            interpolate_inputs: flag("canInterpolateInputs"),
            max_output_derivative_order: description
                .capabilities
                .get("maxOutputDerivativeOrder")
                .and_then(|v| v.trim().parse().ok())
                .unwrap_or(0),
            run_asynchronously: flag("canRunAsynchronuously"),
            no_memory_management: flag("canNotUseMemoryManagementFunctions"),
            only_one_instance: flag("canBeInstantiatedOnlyOncePerProcess"),
            model_exchange,
        };
        let variables = description
            .variables
            .iter()
            .map(|v| Variable {
                name: v.name.clone(),
                vr: v.value_reference,
                kind: v.kind,
                causality: v.causality.clone(),
                variability: v.variability.clone(),
                start: v.start.clone(),
            })
            .collect();
        let library_path =
            fmi2_import::unpacked::library_path(&root, &description.model_identifier);
        if !library_path.is_file() {
            return Err(FuzzError::Fmu {
                fmu: path.display().to_string(),
                message: format!(
                    "no binaries/linux64/{}.so in the archive",
                    description.model_identifier
                ),
            });
        }
        let resources_uri = format!("file://{}/resources", root.display());
        Ok(Self {
            path: path.to_path_buf(),
            description,
            capabilities,
            log_categories,
            variables,
            library_path,
            resources_uri,
            root,
            _dir: dir,
        })
    }

    /// The unpacked directory.
    pub fn dir(&self) -> &Path {
        &self.root
    }

    /// `modelIdentifier`.
    pub fn model_identifier(&self) -> &str {
        &self.description.model_identifier
    }

    /// The variables of type `kind` (Enumerations count as Integer, as in `fmi2GetInteger`).
    pub fn of_kind(&self, kind: ScalarType) -> impl Iterator<Item = &Variable> {
        self.variables.iter().filter(move |v| {
            v.kind == kind || (kind == ScalarType::Integer && v.kind == ScalarType::Enumeration)
        })
    }

    /// The largest value reference of any variable (0 if there is none).
    pub fn max_vr(&self) -> u32 {
        self.variables.iter().map(|v| v.vr).max().unwrap_or(0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn log_categories_and_model_exchange_are_read() {
        let xml = r#"<?xml version="1.0"?>
<fmiModelDescription fmiVersion="2.0" modelName="m" guid="g">
  <ModelExchange modelIdentifier="m"/>
  <CoSimulation modelIdentifier="m"/>
  <LogCategories><Category name="logA"/><Category name="a &amp; b" description="x"/></LogCategories>
  <ModelVariables/>
</fmiModelDescription>"#;
        let (cats, me) = extra_description(xml).unwrap();
        assert_eq!(cats, ["logA", "a & b"]);
        assert!(me);
        let (cats, me) =
            extra_description(&xml.replace(r#"<ModelExchange modelIdentifier="m"/>"#, "")).unwrap();
        assert_eq!(cats.len(), 2);
        assert!(!me);
    }

    #[test]
    fn settable_rules_follow_causality_and_variability() {
        let v = |c: &str, var: &str| Variable {
            name: "x".into(),
            vr: 0,
            kind: ScalarType::Real,
            causality: c.into(),
            variability: var.into(),
            start: Some(" 2.5 ".into()),
        };
        assert!(v("input", "continuous").settable_after_init());
        assert!(v("parameter", "fixed").settable_before_init());
        assert!(!v("parameter", "fixed").settable_after_init());
        assert!(v("parameter", "tunable").settable_after_init());
        assert!(!v("output", "continuous").settable_before_init());
        assert!(!v("calculatedParameter", "tunable").settable_before_init());
        assert_eq!(v("input", "continuous").real_start(), Some(2.5));
    }
}
