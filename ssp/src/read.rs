//! Reading an `.ssp` archive back into a [`SystemStructure`]: the top-level system's
//! components (with their connectors and their parameter sets, from `.ssv` files or inline
//! `ssd:ParameterValues`), connections and default experiment.
//!
//! Elements are matched by local name within the SSP namespaces, so any prefix reads. What a
//! system of FMUs cannot run is refused naming it: nested systems, a component that is not an
//! FMU, a parameter mapping, connection transformations, parameter types other than
//! Real/Integer/Boolean/String.

use crate::SspError;
use crate::model::{
    Component, Connection, ConnectionGroup, Connector, ConnectorKind, ConnectorType,
    DefaultExperiment, Parameter, ParameterSet, ParameterValue, SystemStructure,
};
use crate::write::{NS_OSP, NS_SSC, NS_SSD, NS_SSV};
use quick_xml::events::Event;
use quick_xml::name::ResolveResult;
use std::collections::HashMap;
use std::io::Read as _;
use std::path::Path;

/// An element of the document: namespace, local name, attributes, children.
#[derive(Debug, Clone, PartialEq)]
struct Node {
    ns: String,
    name: String,
    attrs: HashMap<String, String>,
    children: Vec<Node>,
}

impl Node {
    fn is(&self, ns: &str, name: &str) -> bool {
        self.ns == ns && self.name == name
    }

    fn child(&self, ns: &str, name: &str) -> Option<&Node> {
        self.children.iter().find(|c| c.is(ns, name))
    }

    fn children_named<'a>(&'a self, ns: &'a str, name: &'a str) -> impl Iterator<Item = &'a Node> {
        self.children.iter().filter(move |c| c.is(ns, name))
    }

    fn attr(&self, key: &str) -> Result<&str, SspError> {
        self.attrs
            .get(key)
            .map(String::as_str)
            .ok_or_else(|| SspError::Invalid(format!("<{}> has no {key} attribute", self.name)))
    }
}

fn element(
    e: &quick_xml::events::BytesStart<'_>,
    ns: String,
    what: &str,
) -> Result<Node, SspError> {
    let mut attrs = HashMap::new();
    for a in e.attributes() {
        let a = a.map_err(|err| SspError::Invalid(format!("{what}: {err}")))?;
        let local = a.key.local_name();
        let key: &str = local.as_ref();
        let key = key.to_owned();
        let value = a
            .normalized_value(quick_xml::XmlVersion::Implicit1_0)
            .map_err(|err| SspError::Invalid(format!("{what}: {err}")))?
            .into_owned();
        attrs.insert(key, value);
    }
    let local = e.local_name();
    let name: &str = local.as_ref();
    Ok(Node {
        ns,
        name: name.to_owned(),
        attrs,
        children: Vec::new(),
    })
}

/// Parses an XML document into its root element.
fn parse(text: &str, what: &str) -> Result<Node, SspError> {
    let bad = |e: String| SspError::Invalid(format!("{what}: {e}"));
    let mut reader = quick_xml::NsReader::from_str(text);
    let mut stack: Vec<Node> = Vec::new();
    let mut root = None;
    loop {
        let (resolved, event) = reader
            .read_resolved_event()
            .map_err(|e| bad(e.to_string()))?;
        let ns = match resolved {
            ResolveResult::Bound(ns) => {
                let ns: &str = ns.as_ref();
                ns.to_owned()
            }
            _ => String::new(),
        };
        match event {
            Event::Start(e) => stack.push(element(&e, ns, what)?),
            Event::Empty(e) => {
                let node = element(&e, ns, what)?;
                close(&mut stack, &mut root, node);
            }
            Event::End(_) => {
                let node = stack
                    .pop()
                    .ok_or_else(|| bad("unbalanced end tag".into()))?;
                close(&mut stack, &mut root, node);
            }
            Event::Eof => break,
            _ => {}
        }
    }
    if !stack.is_empty() {
        return Err(bad("unclosed element".into()));
    }
    root.ok_or_else(|| bad("no root element".into()))
}

fn close(stack: &mut [Node], root: &mut Option<Node>, node: Node) {
    match stack.last_mut() {
        Some(parent) => parent.children.push(node),
        None => *root = Some(node),
    }
}

fn number<T: std::str::FromStr>(node: &Node, key: &str, what: &str) -> Result<T, SspError> {
    let text = node.attr(key)?;
    text.trim()
        .parse()
        .map_err(|_| SspError::Invalid(format!("{what}: {key} = {text:?} is not a number")))
}

/// A parameter set from an `ssv:ParameterSet` element.
fn parameter_set(node: &Node, what: &str) -> Result<ParameterSet, SspError> {
    if !node.is(NS_SSV, "ParameterSet") {
        return Err(SspError::Invalid(format!(
            "{what}: expected an ssv:ParameterSet, found <{}>",
            node.name
        )));
    }
    let mut parameters = Vec::new();
    if let Some(list) = node.child(NS_SSV, "Parameters") {
        for p in list.children_named(NS_SSV, "Parameter") {
            let name = p.attr("name")?.to_owned();
            let v = p
                .children
                .iter()
                .find(|c| c.ns == NS_SSV && c.name != "Annotations")
                .ok_or_else(|| {
                    SspError::Invalid(format!("{what}: parameter {name} has no value"))
                })?;
            let at = format!("{what}: parameter {name}");
            let value = match v.name.as_str() {
                "Real" => ParameterValue::Real(number(v, "value", &at)?),
                "Integer" => ParameterValue::Integer(number(v, "value", &at)?),
                "Boolean" => ParameterValue::Boolean(match v.attr("value")?.trim() {
                    "true" | "1" => true,
                    "false" | "0" => false,
                    other => {
                        return Err(SspError::Invalid(format!(
                            "{at}: Boolean value {other:?} is not true/false"
                        )));
                    }
                }),
                "String" => ParameterValue::String(v.attr("value")?.to_owned()),
                other => {
                    return Err(SspError::Invalid(format!(
                        "{at}: parameter type {other} is not supported (Real, Integer, \
                         Boolean, String)"
                    )));
                }
            };
            parameters.push(Parameter { name, value });
        }
    }
    Ok(ParameterSet {
        name: node.attr("name")?.to_owned(),
        parameters,
    })
}

/// The files of an `.ssp` archive by name.
fn entries(path: &Path) -> Result<HashMap<String, Vec<u8>>, SspError> {
    let io = |source| SspError::Io {
        path: path.to_path_buf(),
        source,
    };
    let file = std::fs::File::open(path).map_err(io)?;
    let mut zip = zip::ZipArchive::new(file)
        .map_err(|e| SspError::Invalid(format!("{}: not an SSP archive: {e}", path.display())))?;
    let mut out = HashMap::new();
    for i in 0..zip.len() {
        let mut f = zip
            .by_index(i)
            .map_err(|e| SspError::Invalid(format!("{}: {e}", path.display())))?;
        if f.is_dir() {
            continue;
        }
        let mut bytes = Vec::new();
        f.read_to_end(&mut bytes).map_err(io)?;
        out.insert(f.name().to_owned(), bytes);
    }
    Ok(out)
}

/// A package read from disk: its structure and its files.
#[derive(Debug, Clone)]
pub struct Package {
    /// The system structure.
    pub structure: SystemStructure,
    files: HashMap<String, Vec<u8>>,
}

impl Package {
    /// Reads the `.ssp` archive at `path`.
    pub fn open(path: &Path) -> Result<Self, SspError> {
        let files = entries(path)?;
        let ssd = files.get("SystemStructure.ssd").ok_or_else(|| {
            SspError::Invalid(format!(
                "{}: no SystemStructure.ssd at the archive's root",
                path.display()
            ))
        })?;
        let text = std::str::from_utf8(ssd)
            .map_err(|_| SspError::Invalid("SystemStructure.ssd is not UTF-8".into()))?;
        let structure = structure(text, |name| {
            let bytes = files.get(name).ok_or_else(|| {
                SspError::Invalid(format!("{name} is referenced but not in the archive"))
            })?;
            String::from_utf8(bytes.clone())
                .map_err(|_| SspError::Invalid(format!("{name} is not UTF-8")))
        })?;
        for c in &structure.components {
            if !files.contains_key(&c.source) {
                return Err(SspError::Invalid(format!(
                    "component {}: its FMU {} is not in the archive",
                    c.name, c.source
                )));
            }
        }
        Ok(Self { structure, files })
    }

    /// The bytes of a file in the archive (e.g. a component's FMU).
    pub fn file(&self, name: &str) -> Option<&[u8]> {
        self.files.get(name).map(Vec::as_slice)
    }
}

/// Reads the system structure from the `.ssd` text; `file(name)` gives the text of a
/// referenced `.ssv`.
pub fn structure(
    text: &str,
    file: impl Fn(&str) -> Result<String, SspError>,
) -> Result<SystemStructure, SspError> {
    let root = parse(text, "SystemStructure.ssd")?;
    if !root.is(NS_SSD, "SystemStructureDescription") {
        return Err(SspError::Invalid(format!(
            "SystemStructure.ssd: the root is <{}> in namespace {:?}, not \
             ssd:SystemStructureDescription",
            root.name, root.ns
        )));
    }
    let version = root.attr("version")?;
    if version != "1.0" {
        return Err(SspError::Invalid(format!(
            "SystemStructure.ssd: version {version:?} (only SSP 1.0 is read)"
        )));
    }
    let system = root
        .child(NS_SSD, "System")
        .ok_or_else(|| SspError::Invalid("SystemStructure.ssd has no ssd:System".into()))?;
    let mut components = Vec::new();
    if let Some(elements) = system.child(NS_SSD, "Elements") {
        for e in &elements.children {
            if !e.is(NS_SSD, "Component") {
                return Err(SspError::Invalid(format!(
                    "element <{}>: only FMU components are supported (no nested systems or \
                     signal dictionaries)",
                    e.name
                )));
            }
            components.push(component(e, &file)?);
        }
    }
    let mut connections = Vec::new();
    if let Some(list) = system.child(NS_SSD, "Connections") {
        for c in list.children_named(NS_SSD, "Connection") {
            if c.children.iter().any(|t| t.ns == NS_SSC) {
                return Err(SspError::Invalid(format!(
                    "connection to {}.{}: transformations are not supported",
                    c.attr("endElement").unwrap_or("?"),
                    c.attr("endConnector").unwrap_or("?")
                )));
            }
            let element = |key: &str| -> Result<String, SspError> {
                Ok(c.attr(key)
                    .map_err(|_| {
                        SspError::Invalid(format!(
                            "a connection without {key} (system connectors) is not supported"
                        ))
                    })?
                    .to_owned())
            };
            connections.push(Connection {
                start_element: element("startElement")?,
                start_connector: c.attr("startConnector")?.to_owned(),
                end_element: element("endElement")?,
                end_connector: c.attr("endConnector")?.to_owned(),
            });
        }
    }
    let default_experiment = match root.child(NS_SSD, "DefaultExperiment") {
        None => None,
        Some(e) => {
            let what = "DefaultExperiment";
            let start_time = if e.attrs.contains_key("startTime") {
                number(e, "startTime", what)?
            } else {
                0.0
            };
            let stop_time = number(e, "stopTime", what)?;
            let step = e
                .child(NS_SSD, "Annotations")
                .into_iter()
                .flat_map(|a| a.children_named(NS_SSC, "Annotation"))
                .flat_map(|a| a.children_named(NS_OSP, "Algorithm"))
                .flat_map(|a| a.children_named(NS_OSP, "FixedStepAlgorithm"))
                .next()
                .ok_or_else(|| {
                    SspError::Invalid(
                        "DefaultExperiment has no osp:FixedStepAlgorithm baseStepSize (the \
                         communication step)"
                            .into(),
                    )
                })?;
            Some(DefaultExperiment {
                start_time,
                stop_time,
                step_size: number(step, "baseStepSize", what)?,
            })
        }
    };
    Ok(SystemStructure {
        name: root.attr("name")?.to_owned(),
        description: String::new(),
        system_name: system.attr("name")?.to_owned(),
        components,
        connections: vec![ConnectionGroup {
            comment: String::new(),
            connections,
        }],
        default_experiment,
    })
}

fn component(
    e: &Node,
    file: &impl Fn(&str) -> Result<String, SspError>,
) -> Result<Component, SspError> {
    let name = e.attr("name")?.to_owned();
    if let Some(t) = e.attrs.get("type")
        && t != "application/x-fmu-sharedlibrary"
    {
        return Err(SspError::Invalid(format!(
            "component {name}: type {t} (only FMUs, application/x-fmu-sharedlibrary)"
        )));
    }
    let mut connectors = Vec::new();
    if let Some(list) = e.child(NS_SSD, "Connectors") {
        for k in list.children_named(NS_SSD, "Connector") {
            let cname = k.attr("name")?.to_owned();
            let kind = match k.attr("kind")? {
                "input" => ConnectorKind::Input,
                "output" => ConnectorKind::Output,
                "parameter" => ConnectorKind::Parameter,
                other => {
                    return Err(SspError::Invalid(format!(
                        "component {name}, connector {cname}: kind {other} is not supported"
                    )));
                }
            };
            let ty = match k
                .children
                .iter()
                .find(|c| c.ns == NS_SSC)
                .map(|c| c.name.as_str())
            {
                Some("Real") | None => ConnectorType::Real,
                Some("Integer") => ConnectorType::Integer,
                Some("Boolean") => ConnectorType::Boolean,
                Some("String") => ConnectorType::String,
                Some(other) => {
                    return Err(SspError::Invalid(format!(
                        "component {name}, connector {cname}: type {other} is not supported"
                    )));
                }
            };
            connectors.push(Connector {
                name: cname,
                kind,
                ty,
            });
        }
    }
    let mut sets = Vec::new();
    if let Some(bindings) = e.child(NS_SSD, "ParameterBindings") {
        for b in bindings.children_named(NS_SSD, "ParameterBinding") {
            if b.child(NS_SSD, "ParameterMapping").is_some() {
                return Err(SspError::Invalid(format!(
                    "component {name}: parameter mappings are not supported"
                )));
            }
            if let Some(prefix) = b.attrs.get("prefix")
                && !prefix.is_empty()
            {
                return Err(SspError::Invalid(format!(
                    "component {name}: parameter binding prefix {prefix:?} is not supported"
                )));
            }
            let what = format!("component {name}");
            if let Some(source) = b.attrs.get("source") {
                let text = file(source)?;
                let root = parse(&text, source)?;
                sets.push(parameter_set(&root, source)?);
            } else if let Some(values) = b.child(NS_SSD, "ParameterValues") {
                for set in values.children_named(NS_SSV, "ParameterSet") {
                    sets.push(parameter_set(set, &what)?);
                }
            }
        }
    }
    if sets.len() > 1 {
        return Err(SspError::Invalid(format!(
            "component {name}: {} parameter bindings (one set per component is supported)",
            sets.len()
        )));
    }
    Ok(Component {
        name,
        source: e.attr("source")?.to_owned(),
        connectors,
        parameters: sets.pop(),
    })
}
