//! Reading an `.ssp` archive back into a [`SystemStructure`]: the top-level system's
//! components (with their connectors and their parameter sets, from `.ssv` files or inline
//! `ssd:ParameterValues`), connections and default experiment.
//!
//! Elements are matched by local name within the SSP namespaces, so any prefix reads. What a
//! system of FMUs cannot run is refused naming it: nested systems, a component that is not an
//! FMU, a parameter mapping, connection transformations, parameter types other than
//! Real/Integer/Boolean/String.
//!
//! **Limits.** A package is read into memory, so its size is bounded before anything is
//! inflated: the archive file ([`MAX_ARCHIVE_BYTES`]), its entries ([`MAX_ENTRIES`]), their
//! inflated bytes in all ([`MAX_UNPACKED_BYTES`], counted while inflating: a zip bomb stops at
//! the limit whatever sizes its headers claim), each XML document ([`MAX_XML_BYTES`]), its
//! elements ([`MAX_XML_ELEMENTS`]) and their nesting ([`MAX_XML_DEPTH`]; the parser keeps an
//! explicit stack, so depth costs no recursion). Every refusal names the limit.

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

/// The largest `.ssp` file read (three FMUs of this project are a few MB each).
pub const MAX_ARCHIVE_BYTES: u64 = 1 << 30;
/// The most entries (files and directories) an archive may hold.
pub const MAX_ENTRIES: usize = 4096;
/// The most bytes the entries may inflate to, in all.
pub const MAX_UNPACKED_BYTES: u64 = 1 << 30;
/// The largest `SystemStructure.ssd` or `.ssv` document read.
pub const MAX_XML_BYTES: usize = 4 << 20;
/// The most elements one XML document may hold (this project's `.ssd` has a few hundred).
pub const MAX_XML_ELEMENTS: usize = 100_000;
/// The deepest element nesting of an XML document (SSP 1.0 documents nest about 8 deep).
pub const MAX_XML_DEPTH: usize = 64;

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
            .ok_or_else(|| SspError::Invalid(format!("<{}> has no `{key}` attribute", self.name)))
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

/// Parses an XML document into its root element, within [`MAX_XML_BYTES`],
/// [`MAX_XML_ELEMENTS`] and [`MAX_XML_DEPTH`].
fn parse(text: &str, what: &str) -> Result<Node, SspError> {
    let bad = |e: String| SspError::Invalid(format!("{what}: {e}"));
    if text.len() > MAX_XML_BYTES {
        return Err(bad(format!(
            "{} bytes, more than the {MAX_XML_BYTES} an SSP document may have",
            text.len()
        )));
    }
    let mut reader = quick_xml::NsReader::from_str(text);
    let mut stack: Vec<Node> = Vec::new();
    let mut root = None;
    let mut elements = 0usize;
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
        if matches!(event, Event::Start(_) | Event::Empty(_)) {
            elements += 1;
            if elements > MAX_XML_ELEMENTS {
                return Err(bad(format!(
                    "more than the {MAX_XML_ELEMENTS} elements an SSP document may have"
                )));
            }
            if root.is_some() {
                return Err(bad("a second root element".into()));
            }
        }
        match event {
            Event::Start(e) => {
                if stack.len() >= MAX_XML_DEPTH {
                    return Err(bad(format!(
                        "elements nested deeper than the {MAX_XML_DEPTH} levels an SSP \
                         document may have"
                    )));
                }
                stack.push(element(&e, ns, what)?)
            }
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

/// A finite real (`xs:double` also spells infinities and NaN, which no FMU input or time of
/// this system accepts: refused here, naming the attribute).
fn real(node: &Node, key: &str, what: &str) -> Result<f64, SspError> {
    let v: f64 = number(node, key, what)?;
    if v.is_finite() {
        Ok(v)
    } else {
        Err(SspError::Invalid(format!(
            "{what}: {key} = {v} is not finite"
        )))
    }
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
                "Real" => ParameterValue::Real(real(v, "value", &at)?),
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

/// The archive limits [`entries`] applies (tests use small ones).
struct ArchiveLimits {
    entries: usize,
    unpacked: u64,
}

const LIMITS: ArchiveLimits = ArchiveLimits {
    entries: MAX_ENTRIES,
    unpacked: MAX_UNPACKED_BYTES,
};

/// The files of an `.ssp` archive by name, within `limits` ([`MAX_ENTRIES`] and
/// [`MAX_UNPACKED_BYTES`]); `what` names the archive in errors.
fn entries(
    mut archive: impl std::io::Read + std::io::Seek,
    what: &str,
    limits: &ArchiveLimits,
) -> Result<HashMap<String, Vec<u8>>, SspError> {
    let bad = |e: String| SspError::Invalid(format!("{what}: {e}"));
    let listed = fmi2_import::archive::listed_entries(&mut archive)
        .map_err(|e| bad(format!("reading the archive: {e}")))?;
    let mut zip =
        zip::ZipArchive::new(archive).map_err(|e| bad(format!("not an SSP archive: {e}")))?;
    // The zip reader keeps one entry per name (the last): a name listed twice would go unseen.
    if let Some(n) = listed.filter(|&n| n > zip.len() as u64) {
        return Err(bad(format!(
            "the central directory lists {n} entries under {} names: a name appears twice",
            zip.len()
        )));
    }
    if zip.len() > limits.entries {
        return Err(bad(format!(
            "{} entries, more than the {} an SSP archive may have",
            zip.len(),
            limits.entries
        )));
    }
    let mut out = HashMap::new();
    let mut left = limits.unpacked;
    for i in 0..zip.len() {
        let f = zip.by_index(i).map_err(|e| bad(e.to_string()))?;
        if f.is_dir() {
            continue;
        }
        let name = f.name().to_owned();
        // Counted while inflating: the sizes in the headers may lie.
        let mut bytes = Vec::new();
        f.take(left + 1)
            .read_to_end(&mut bytes)
            .map_err(|e| bad(format!("{name}: {e}")))?;
        left = left.checked_sub(bytes.len() as u64).ok_or_else(|| {
            bad(format!(
                "its entries inflate to more than the {} bytes an SSP archive may hold (at \
                 {name})",
                limits.unpacked
            ))
        })?;
        if out.insert(name.clone(), bytes).is_some() {
            return Err(bad(format!("{name} is in the archive twice")));
        }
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
    /// Reads the `.ssp` archive at `path` (at most [`MAX_ARCHIVE_BYTES`]).
    pub fn open(path: &Path) -> Result<Self, SspError> {
        let io = |source| SspError::Io {
            path: path.to_path_buf(),
            source,
        };
        let file = std::fs::File::open(path).map_err(io)?;
        let size = file.metadata().map_err(io)?.len();
        if size > MAX_ARCHIVE_BYTES {
            return Err(SspError::Invalid(format!(
                "{}: {size} bytes, more than the {MAX_ARCHIVE_BYTES} an SSP archive may have",
                path.display()
            )));
        }
        Self::read(std::io::BufReader::new(file), &path.display().to_string())
    }

    /// Reads an `.ssp` archive from memory.
    pub fn from_bytes(bytes: &[u8]) -> Result<Self, SspError> {
        if bytes.len() as u64 > MAX_ARCHIVE_BYTES {
            return Err(SspError::Invalid(format!(
                "{} bytes, more than the {MAX_ARCHIVE_BYTES} an SSP archive may have",
                bytes.len()
            )));
        }
        Self::read(std::io::Cursor::new(bytes), "the SSP archive")
    }

    fn read(archive: impl std::io::Read + std::io::Seek, what: &str) -> Result<Self, SspError> {
        let files = entries(archive, what, &LIMITS)?;
        let ssd = files.get("SystemStructure.ssd").ok_or_else(|| {
            SspError::Invalid(format!(
                "{what}: no SystemStructure.ssd at the archive's root"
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
                            "a connection without `{key}` (system connectors) is not supported"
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
                real(e, "startTime", what)?
            } else {
                0.0
            };
            let stop_time = real(e, "stopTime", what)?;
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
                step_size: real(step, "baseStepSize", what)?,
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

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::Write as _;

    /// A zip of `(name, bytes)` entries, deflated.
    fn zip_of(files: &[(&str, Vec<u8>)]) -> Vec<u8> {
        let mut out = std::io::Cursor::new(Vec::new());
        let mut z = zip::ZipWriter::new(&mut out);
        let o = zip::write::SimpleFileOptions::default()
            .compression_method(zip::CompressionMethod::Deflated);
        for (name, bytes) in files {
            z.start_file(*name, o).unwrap();
            z.write_all(bytes).unwrap();
        }
        z.finish().unwrap();
        out.into_inner()
    }

    fn refused(bytes: &[u8], limits: &ArchiveLimits) -> String {
        entries(std::io::Cursor::new(bytes), "t.ssp", limits)
            .unwrap_err()
            .to_string()
    }

    #[test]
    fn a_zip_bomb_stops_at_the_unpacked_limit() {
        // 64 KiB of zeros deflate to ~100 bytes: over a 60,000-byte limit while inflating.
        let bomb = zip_of(&[("resources/a.fmu", vec![0; 1 << 16])]);
        assert!(bomb.len() < 1000);
        let small = ArchiveLimits {
            entries: 10,
            unpacked: 60_000,
        };
        let e = refused(&bomb, &small);
        assert!(
            e.contains("more than the 60000 bytes") && e.contains("a.fmu"),
            "{e}"
        );
        // In all, not per entry: two entries of 40,000 bytes.
        let two = zip_of(&[("a", vec![1; 40_000]), ("b", vec![2; 40_000])]);
        assert!(refused(&two, &small).contains("(at b)"));
        let one = zip_of(&[("a", vec![1; 60_000])]);
        assert_eq!(
            entries(std::io::Cursor::new(one), "t.ssp", &small).unwrap()["a"].len(),
            60_000
        );
    }

    #[test]
    fn too_many_entries_and_duplicates_are_refused() {
        let files: Vec<(String, Vec<u8>)> = (0..11).map(|i| (format!("f{i}"), vec![])).collect();
        let files: Vec<(&str, Vec<u8>)> =
            files.iter().map(|(n, b)| (n.as_str(), b.clone())).collect();
        let small = ArchiveLimits {
            entries: 10,
            unpacked: 1000,
        };
        assert!(refused(&zip_of(&files), &small).contains("11 entries, more than the 10"));
    }

    #[test]
    fn a_name_listed_twice_in_the_central_directory_is_refused() {
        // The writer refuses duplicates: write `~`, then rename it `a` in both headers. The zip
        // reader then shows one entry `a` (the second): the first would be silently dropped.
        let mut bytes = zip_of(&[("a", b"first".to_vec()), ("~", b"other".to_vec())]);
        assert_eq!(
            bytes.iter().filter(|&&b| b == b'~').count(),
            2,
            "the two headers"
        );
        for b in bytes.iter_mut().filter(|b| **b == b'~') {
            *b = b'a';
        }
        assert!(
            refused(&bytes, &LIMITS)
                .contains("lists 2 entries under 1 names: a name appears twice")
        );
    }

    #[test]
    fn deep_nesting_is_refused_without_recursion() {
        // Was: a stack overflow (abort) dropping the nested nodes.
        let n = 200_000;
        let text = format!("{}{}", "<a>".repeat(n), "</a>".repeat(n));
        let e = parse(&text, "SystemStructure.ssd").unwrap_err().to_string();
        assert!(e.contains("deeper than the 64 levels"), "{e}");
        let ok = format!("{}{}", "<a>".repeat(64), "</a>".repeat(64));
        parse(&ok, "x").unwrap();
        let deeper = format!("{}{}", "<a>".repeat(65), "</a>".repeat(65));
        assert!(parse(&deeper, "x").is_err());
    }

    #[test]
    fn large_documents_are_refused_naming_the_limit() {
        let big = format!("<a>{}</a>", " ".repeat(MAX_XML_BYTES));
        assert!(
            parse(&big, "x")
                .unwrap_err()
                .to_string()
                .contains("4194304")
        );
        let many = format!("<a>{}</a>", "<b/>".repeat(MAX_XML_ELEMENTS));
        assert!(
            parse(&many, "x")
                .unwrap_err()
                .to_string()
                .contains("more than the 100000 elements")
        );
        assert!(
            parse("<a/><b/>", "x")
                .unwrap_err()
                .to_string()
                .contains("second root")
        );
    }
}
