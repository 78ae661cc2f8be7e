//! A light reader of `modelDescription.xml`: what a host needs to load and drive the FMU.
//!
//! Reads the root attributes (`fmiVersion`, `modelName`, `guid`), the `<CoSimulation>`
//! element (`modelIdentifier` and the capability flags) and every `<ScalarVariable>` with its
//! name, value reference, causality, variability and type element. Everything else is
//! skipped. Missing required attributes are errors naming the element.
//!
//! The reader streams (it builds no tree, so neither parsing nor dropping recurses), and
//! bounds what a hostile file could make it hold: the text, the nesting, the number of
//! variables and the length of each attribute ([`Limits`]); each refusal names the limit.
#![deny(unsafe_code)]

use crate::error::HostError;
use quick_xml::XmlVersion;
use quick_xml::events::{BytesStart, Event};
use std::collections::HashMap;
use std::io::Read;
use std::path::Path;

/// Bounds on a `modelDescription.xml`. A description of a large model is a few megabytes with
/// tens of thousands of variables, nested about five deep; the bounds only stop hostile files
/// before they exhaust memory.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Limits {
    /// The text, bytes.
    pub text_bytes: u64,
    /// Elements open at once.
    pub depth: usize,
    /// `<ScalarVariable>` elements.
    pub variables: usize,
    /// One attribute's value (a name, a description, a start value), bytes as written.
    pub attribute_bytes: usize,
}

impl Limits {
    /// What [`ModelDescription::parse`] and [`read_text`] apply: 64 MiB of text, nesting 64
    /// deep, 1,000,000 variables, attributes of at most 64 KiB.
    pub const DEFAULT: Limits = Limits {
        text_bytes: 64 << 20,
        depth: 64,
        variables: 1_000_000,
        attribute_bytes: 64 << 10,
    };
}

/// Reads the description at `path` as text, refusing more than `limits.text_bytes` (read at
/// most one byte over, whatever the file system reports) and text that is not UTF-8.
pub fn read_text(path: &Path, limits: &Limits) -> Result<String, HostError> {
    let io = |source: std::io::Error| HostError::Io {
        path: path.display().to_string(),
        source,
    };
    let file = std::fs::File::open(path).map_err(io)?;
    // Sized from the file as `read_to_string` sizes it (within the limit): one allocation.
    let hint = file
        .metadata()
        .map_or(0, |m| m.len().min(limits.text_bytes));
    let mut bytes = Vec::with_capacity(usize::try_from(hint).unwrap_or(0));
    file.take(limits.text_bytes.saturating_add(1))
        .read_to_end(&mut bytes)
        .map_err(io)?;
    if bytes.len() as u64 > limits.text_bytes {
        return Err(HostError::Description(format!(
            "the file is more than the limit of {} bytes",
            limits.text_bytes
        )));
    }
    text_of(bytes)
}

/// The description's bytes as text, or an error naming the first byte that is not UTF-8.
pub fn text_of(bytes: Vec<u8>) -> Result<String, HostError> {
    String::from_utf8(bytes).map_err(|e| {
        HostError::Description(format!(
            "not UTF-8 at byte {}",
            e.utf8_error().valid_up_to()
        ))
    })
}

/// Whether `id` is a C identifier (FMI 2.0 §2.2.1: the `modelIdentifier` is "a short class
/// name according to C syntax"). The importer loads `binaries/linux64/<modelIdentifier>.so`,
/// so anything else (a `/`, a `..`) could name a file outside the FMU.
fn is_c_identifier(id: &str) -> bool {
    let mut chars = id.chars();
    chars
        .next()
        .is_some_and(|c| c.is_ascii_alphabetic() || c == '_')
        && chars.all(|c| c.is_ascii_alphanumeric() || c == '_')
}

/// The type element of a scalar variable.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum ScalarType {
    /// `<Real>`.
    Real,
    /// `<Integer>`.
    Integer,
    /// `<Boolean>`.
    Boolean,
    /// `<String>`.
    String,
    /// `<Enumeration>`.
    Enumeration,
}

/// One `<ScalarVariable>`.
#[derive(Debug, Clone, PartialEq)]
pub struct VariableInfo {
    /// `name`.
    pub name: String,
    /// `valueReference`.
    pub value_reference: u32,
    /// `causality` (FMI default `local`).
    pub causality: String,
    /// `variability` (FMI default `continuous`).
    pub variability: String,
    /// `initial`, if given.
    pub initial: Option<String>,
    /// The type element.
    pub kind: ScalarType,
    /// The `start` attribute as written, if any.
    pub start: Option<String>,
}

/// What the host reads from `modelDescription.xml`.
#[derive(Debug, Clone, PartialEq)]
pub struct ModelDescription {
    /// `fmiVersion` (must be `2.0`).
    pub fmi_version: String,
    /// `modelName`.
    pub model_name: String,
    /// `guid`.
    pub guid: String,
    /// `CoSimulation/@modelIdentifier`: the shared library's base name.
    pub model_identifier: String,
    /// `CoSimulation` attributes other than `modelIdentifier` (capability flags).
    pub capabilities: HashMap<String, String>,
    /// Every scalar variable, in document order.
    pub variables: Vec<VariableInfo>,
    by_name: HashMap<String, usize>,
}

fn attrs(e: &BytesStart<'_>, limits: &Limits) -> Result<HashMap<String, String>, HostError> {
    let mut out = HashMap::new();
    for a in e.attributes() {
        let a = a.map_err(|err| {
            HostError::Description(format!("<{}>: attribute: {err}", element_name(e)))
        })?;
        let key = a.key.as_ref().to_owned();
        if a.value.len() > limits.attribute_bytes {
            return Err(HostError::Description(format!(
                "<{}> attribute {key}: {} bytes, more than the limit of {}",
                element_name(e),
                a.value.len(),
                limits.attribute_bytes
            )));
        }
        let value = a
            .normalized_value(XmlVersion::Implicit1_0)
            .map_err(|err| HostError::Description(format!("<{}> {key}: {err}", element_name(e))))?
            .into_owned();
        out.insert(key, value);
    }
    Ok(out)
}

/// An element's name for a message, cut to a readable length.
fn element_name(e: &BytesStart<'_>) -> String {
    let name = e.name();
    let name = name.as_ref();
    let cut = (0..=name.len().min(64))
        .rev()
        .find(|&k| name.is_char_boundary(k))
        .unwrap_or(0);
    name[..cut].to_owned()
}

fn required(map: &HashMap<String, String>, element: &str, key: &str) -> Result<String, HostError> {
    map.get(key)
        .cloned()
        .ok_or_else(|| HostError::Description(format!("<{element}> has no {key} attribute")))
}

impl ModelDescription {
    /// Parses the XML text within [`Limits::DEFAULT`].
    pub fn parse(xml: &str) -> Result<Self, HostError> {
        Self::parse_within(xml, &Limits::DEFAULT)
    }

    /// Parses the XML text within `limits`.
    pub fn parse_within(xml: &str, limits: &Limits) -> Result<Self, HostError> {
        if xml.len() as u64 > limits.text_bytes {
            return Err(HostError::Description(format!(
                "{} bytes, more than the limit of {}",
                xml.len(),
                limits.text_bytes
            )));
        }
        let mut reader = quick_xml::Reader::from_str(xml);
        let mut root: Option<HashMap<String, String>> = None;
        let mut cosim: Option<HashMap<String, String>> = None;
        let mut variables = Vec::new();
        let mut scalar_variables = 0usize;
        let mut depth = 0usize;
        // The <ScalarVariable> being read, waiting for its type element.
        let mut open: Option<HashMap<String, String>> = None;
        loop {
            let event = reader.read_event().map_err(|e| {
                HostError::Description(format!(
                    "XML error at byte {}: {e}",
                    reader.error_position()
                ))
            })?;
            let (e, is_empty) = match &event {
                Event::Start(e) => (e, false),
                Event::Empty(e) => (e, true),
                Event::End(e) => {
                    depth = depth.saturating_sub(1);
                    if e.name().as_ref() == "ScalarVariable"
                        && let Some(v) = open.take()
                    {
                        return Err(HostError::Description(format!(
                            "<ScalarVariable name={:?}> has no type element",
                            v.get("name")
                        )));
                    }
                    continue;
                }
                Event::Eof => break,
                _ => continue,
            };
            if !is_empty {
                depth += 1;
                if depth > limits.depth {
                    return Err(HostError::Description(format!(
                        "<{}> at byte {} is nested more than the limit of {} elements deep",
                        element_name(e),
                        reader.buffer_position(),
                        limits.depth
                    )));
                }
            }
            match e.name().as_ref() {
                "fmiModelDescription" => root = Some(attrs(e, limits)?),
                "CoSimulation" => cosim = Some(attrs(e, limits)?),
                "ScalarVariable" => {
                    scalar_variables += 1;
                    if scalar_variables > limits.variables {
                        return Err(HostError::Description(format!(
                            "more than the limit of {} <ScalarVariable> elements",
                            limits.variables
                        )));
                    }
                    let a = attrs(e, limits)?;
                    if is_empty {
                        return Err(HostError::Description(format!(
                            "<ScalarVariable name={:?}> has no type element",
                            a.get("name")
                        )));
                    }
                    open = Some(a);
                }
                tag @ ("Real" | "Integer" | "Boolean" | "String" | "Enumeration") => {
                    let Some(sv) = open.take() else { continue };
                    let kind = match tag {
                        "Real" => ScalarType::Real,
                        "Integer" => ScalarType::Integer,
                        "Boolean" => ScalarType::Boolean,
                        "String" => ScalarType::String,
                        _ => ScalarType::Enumeration,
                    };
                    let t = attrs(e, limits)?;
                    let name = required(&sv, "ScalarVariable", "name")?;
                    let vr_text = required(&sv, "ScalarVariable", "valueReference")?;
                    let value_reference = vr_text.parse().map_err(|_| {
                        HostError::Description(format!(
                            "variable {name:?}: valueReference {vr_text:?} is not an unsigned integer"
                        ))
                    })?;
                    variables.push(VariableInfo {
                        name,
                        value_reference,
                        causality: sv.get("causality").cloned().unwrap_or("local".into()),
                        variability: sv
                            .get("variability")
                            .cloned()
                            .unwrap_or("continuous".into()),
                        initial: sv.get("initial").cloned(),
                        kind,
                        start: t.get("start").cloned(),
                    });
                }
                _ => {}
            }
        }
        let root = root.ok_or_else(|| HostError::Description("no <fmiModelDescription>".into()))?;
        let mut cosim = cosim.ok_or_else(|| {
            HostError::Description("no <CoSimulation> element: not a co-simulation FMU".into())
        })?;
        let fmi_version = required(&root, "fmiModelDescription", "fmiVersion")?;
        if fmi_version != "2.0" {
            return Err(HostError::Description(format!(
                "fmiVersion {fmi_version:?}: this host reads FMI 2.0 only"
            )));
        }
        let model_identifier = required(&cosim, "CoSimulation", "modelIdentifier")?;
        if !is_c_identifier(&model_identifier) {
            return Err(HostError::Description(format!(
                "<CoSimulation> modelIdentifier {model_identifier:?} is not a C identifier \
                 (letters, digits and `_`, not starting with a digit), so it cannot name the \
                 library binaries/linux64/<modelIdentifier>.so"
            )));
        }
        cosim.remove("modelIdentifier");
        let mut by_name = HashMap::new();
        for (i, v) in variables.iter().enumerate() {
            if by_name.insert(v.name.clone(), i).is_some() {
                return Err(HostError::Description(format!(
                    "variable name {:?} appears twice",
                    v.name
                )));
            }
        }
        Ok(Self {
            model_name: required(&root, "fmiModelDescription", "modelName")?,
            guid: required(&root, "fmiModelDescription", "guid")?,
            fmi_version,
            model_identifier,
            capabilities: cosim,
            variables,
            by_name,
        })
    }

    /// The variable named `name`.
    pub fn variable(&self, name: &str) -> Result<&VariableInfo, HostError> {
        self.by_name
            .get(name)
            .map(|&i| &self.variables[i])
            .ok_or_else(|| HostError::UnknownVariable(name.to_owned()))
    }

    /// The value reference of the variable named `name`.
    pub fn vr(&self, name: &str) -> Result<u32, HostError> {
        self.variable(name).map(|v| v.value_reference)
    }

    /// The value reference of `name`, checked to be of type `kind`.
    pub fn vr_of(&self, name: &str, kind: ScalarType) -> Result<u32, HostError> {
        let v = self.variable(name)?;
        if v.kind != kind {
            return Err(HostError::VariableType {
                name: name.to_owned(),
                expected: kind,
                actual: v.kind,
            });
        }
        Ok(v.value_reference)
    }

    /// A capability flag of `<CoSimulation>` (`"true"` counts as true; absent is false,
    /// the FMI default).
    pub fn capability(&self, name: &str) -> bool {
        self.capabilities.get(name).is_some_and(|v| v == "true")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const XML: &str = r#"<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="M" guid="{g}">
  <CoSimulation modelIdentifier="m" canGetAndSetFMUstate="true"/>
  <ModelVariables>
    <ScalarVariable name="a[1]" valueReference="7" causality="input">
      <Real start="0.5" unit="m"/>
    </ScalarVariable>
    <ScalarVariable name="s &amp; t" valueReference="9" causality="parameter" variability="fixed" initial="exact">
      <Boolean start="true"/>
    </ScalarVariable>
    <ScalarVariable name="loc" valueReference="3"><Real/></ScalarVariable>
  </ModelVariables>
</fmiModelDescription>"#;

    #[test]
    fn reads_identity_capabilities_and_variables() {
        let d = ModelDescription::parse(XML).unwrap();
        assert_eq!(d.model_identifier, "m");
        assert_eq!(d.guid, "{g}");
        assert!(d.capability("canGetAndSetFMUstate"));
        assert!(!d.capability("canSerializeFMUstate"));
        assert_eq!(d.variables.len(), 3);
        let a = d.variable("a[1]").unwrap();
        assert_eq!((a.value_reference, a.kind), (7, ScalarType::Real));
        assert_eq!(a.start.as_deref(), Some("0.5"));
        // Entities are resolved; FMI defaults apply to missing attributes.
        let s = d.variable("s & t").unwrap();
        assert_eq!(
            (s.kind, s.causality.as_str()),
            (ScalarType::Boolean, "parameter")
        );
        let l = d.variable("loc").unwrap();
        assert_eq!(
            (l.causality.as_str(), l.variability.as_str()),
            ("local", "continuous")
        );
        assert_eq!(d.vr_of("a[1]", ScalarType::Real).unwrap(), 7);
        assert!(matches!(
            d.vr_of("a[1]", ScalarType::Boolean),
            Err(HostError::VariableType { .. })
        ));
        assert!(matches!(d.vr("nope"), Err(HostError::UnknownVariable(n)) if n == "nope"));
    }

    #[test]
    fn missing_pieces_are_named() {
        let no_cs = XML.replace(
            r#"<CoSimulation modelIdentifier="m" canGetAndSetFMUstate="true"/>"#,
            "",
        );
        let e = ModelDescription::parse(&no_cs).unwrap_err().to_string();
        assert!(e.contains("CoSimulation"), "{e}");
        let bad_vr = XML.replace(r#"valueReference="7""#, r#"valueReference="-7""#);
        let e = ModelDescription::parse(&bad_vr).unwrap_err().to_string();
        assert!(e.contains("a[1]") && e.contains("-7"), "{e}");
        let v1 = XML.replace(r#"fmiVersion="2.0""#, r#"fmiVersion="1.0""#);
        let e = ModelDescription::parse(&v1).unwrap_err().to_string();
        assert!(e.contains("1.0"), "{e}");
    }

    #[test]
    fn a_model_identifier_that_is_not_a_c_identifier_is_refused() {
        // The library is binaries/linux64/<modelIdentifier>.so: a path in the identifier
        // would name a file outside the FMU.
        for id in ["../../evil", "a/b", "", "1abc", "a.b", "a b", "a-b"] {
            let xml = XML.replace(r#"modelIdentifier="m""#, &format!("modelIdentifier={id:?}"));
            let e = ModelDescription::parse(&xml).unwrap_err().to_string();
            assert!(
                e.contains("modelIdentifier") && e.contains("not a C identifier"),
                "{id:?}: {e}"
            );
        }
        for id in ["m", "_x", "dob_teleop_3link"] {
            let xml = XML.replace(r#"modelIdentifier="m""#, &format!("modelIdentifier={id:?}"));
            assert_eq!(ModelDescription::parse(&xml).unwrap().model_identifier, id);
        }
    }

    /// `XML` with `extra` inserted as the first child of `<ModelVariables>`.
    fn with_variables(extra: &str) -> String {
        XML.replace("<ModelVariables>", &format!("<ModelVariables>{extra}"))
    }

    #[test]
    fn nesting_deeper_than_the_limit_is_refused_naming_it() {
        // The nest is inside <fmiModelDescription> and <ModelVariables>: 62 elements more are
        // 64 deep, 63 are one too many.
        let nest = |n: usize| format!("{}{}", "<a>".repeat(n), "</a>".repeat(n));
        assert!(ModelDescription::parse(&with_variables(&nest(62))).is_ok());
        let e = ModelDescription::parse(&with_variables(&nest(63)))
            .unwrap_err()
            .to_string();
        assert!(e.contains("<a>") && e.contains("limit of 64"), "{e}");
        // A million deep is refused as fast, with nothing held per level.
        let e = ModelDescription::parse(&with_variables(&nest(1_000_000)))
            .unwrap_err()
            .to_string();
        assert!(e.contains("limit of 64"), "{e}");
    }

    #[test]
    fn more_variables_than_the_limit_are_refused_naming_it() {
        let two = Limits {
            variables: 2,
            ..Limits::DEFAULT
        };
        let e = ModelDescription::parse_within(XML, &two)
            .unwrap_err()
            .to_string();
        assert!(e.contains("limit of 2 <ScalarVariable> elements"), "{e}");
        let three = Limits {
            variables: 3,
            ..Limits::DEFAULT
        };
        assert!(ModelDescription::parse_within(XML, &three).is_ok());
    }

    #[test]
    fn an_attribute_longer_than_the_limit_is_refused_naming_it() {
        let long = "x".repeat(Limits::DEFAULT.attribute_bytes + 1);
        let xml = XML.replace(r#"name="loc""#, &format!("name=\"{long}\""));
        let e = ModelDescription::parse(&xml).unwrap_err().to_string();
        assert!(
            e.contains("<ScalarVariable> attribute name")
                && e.contains(&format!("limit of {}", Limits::DEFAULT.attribute_bytes)),
            "{}",
            &e[..e.len().min(300)]
        );
        let just = XML.replace(r#"name="loc""#, &format!("name=\"{}\"", &long[1..]));
        assert!(ModelDescription::parse(&just).is_ok());
    }

    #[test]
    fn text_over_the_limit_is_refused_before_it_is_parsed() {
        let small = Limits {
            text_bytes: 100,
            ..Limits::DEFAULT
        };
        let e = ModelDescription::parse_within(XML, &small)
            .unwrap_err()
            .to_string();
        assert!(e.contains("more than the limit of 100"), "{e}");
        let dir = crate::archive::TempDir::new("fmi2-import-test").unwrap();
        let path = dir.path().join("modelDescription.xml");
        std::fs::write(&path, XML).unwrap();
        let e = read_text(&path, &small).unwrap_err().to_string();
        assert!(e.contains("more than the limit of 100 bytes"), "{e}");
        assert_eq!(read_text(&path, &Limits::DEFAULT).unwrap(), XML);
        std::fs::write(&path, b"<a>\xff</a>").unwrap();
        let e = read_text(&path, &Limits::DEFAULT).unwrap_err().to_string();
        assert!(e.contains("not UTF-8 at byte 3"), "{e}");
    }

    #[test]
    fn xml_errors_say_where() {
        let e = ModelDescription::parse(&with_variables("<a></b>"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("at byte"), "{e}");
    }
}
