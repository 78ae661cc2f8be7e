//! A light reader of `modelDescription.xml`: what a host needs to load and drive the FMU.
//!
//! Reads the root attributes (`fmiVersion`, `modelName`, `guid`), the `<CoSimulation>`
//! element (`modelIdentifier` and the capability flags) and every `<ScalarVariable>` with its
//! name, value reference, causality, variability and type element. Everything else is
//! skipped. Missing required attributes are errors naming the element.
#![deny(unsafe_code)]

use crate::error::HostError;
use quick_xml::XmlVersion;
use quick_xml::events::{BytesStart, Event};
use std::collections::HashMap;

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

fn attrs(e: &BytesStart<'_>) -> Result<HashMap<String, String>, HostError> {
    let mut out = HashMap::new();
    for a in e.attributes() {
        let a = a.map_err(|err| HostError::Description(err.to_string()))?;
        let key = a.key.as_ref().to_owned();
        let value = a
            .normalized_value(XmlVersion::Implicit1_0)
            .map_err(|err| HostError::Description(err.to_string()))?
            .into_owned();
        out.insert(key, value);
    }
    Ok(out)
}

fn required(map: &HashMap<String, String>, element: &str, key: &str) -> Result<String, HostError> {
    map.get(key)
        .cloned()
        .ok_or_else(|| HostError::Description(format!("<{element}> has no {key} attribute")))
}

impl ModelDescription {
    /// Parses the XML text.
    pub fn parse(xml: &str) -> Result<Self, HostError> {
        let mut reader = quick_xml::Reader::from_str(xml);
        let mut root: Option<HashMap<String, String>> = None;
        let mut cosim: Option<HashMap<String, String>> = None;
        let mut variables = Vec::new();
        // The <ScalarVariable> being read, waiting for its type element.
        let mut open: Option<HashMap<String, String>> = None;
        loop {
            let event = reader
                .read_event()
                .map_err(|e| HostError::Description(format!("XML error: {e}")))?;
            let (e, is_empty) = match &event {
                Event::Start(e) => (e, false),
                Event::Empty(e) => (e, true),
                Event::End(e) if e.name().as_ref() == "ScalarVariable" => {
                    if let Some(v) = open.take() {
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
            match e.name().as_ref() {
                "fmiModelDescription" => root = Some(attrs(e)?),
                "CoSimulation" => cosim = Some(attrs(e)?),
                "ScalarVariable" => {
                    let a = attrs(e)?;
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
                    let t = attrs(e)?;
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
}
