//! Writing a [`SystemStructure`] as `SystemStructure.ssd`, its parameter sets as `.ssv` files,
//! and the whole as a deterministic `.ssp` archive with the FMUs under `resources/`.
//!
//! The XML uses the literal prefixes `ssd:`, `ssc:`, `ssv:` and `osp:`: Ecos (pugixml) and
//! libcosim (boost property trees) match element names as written, so a default namespace or
//! other prefixes would not load there (docs/src/fmi/hosts.md).

use crate::SspError;
use crate::model::{
    Component, ConnectionGroup, DefaultExperiment, ParameterSet, ParameterValue, SystemStructure,
};
use std::fmt::Write as _;
use std::io::Write as _;
use std::path::Path;

/// `http://ssp-standard.org/SSP1/SystemStructureDescription`.
pub const NS_SSD: &str = "http://ssp-standard.org/SSP1/SystemStructureDescription";
/// `http://ssp-standard.org/SSP1/SystemStructureCommon`.
pub const NS_SSC: &str = "http://ssp-standard.org/SSP1/SystemStructureCommon";
/// `http://ssp-standard.org/SSP1/SystemStructureParameterValues`.
pub const NS_SSV: &str = "http://ssp-standard.org/SSP1/SystemStructureParameterValues";
/// The Open Simulation Platform's annotations (libcosim's fixed-step algorithm).
pub const NS_OSP: &str = "http://opensimulationplatform.com/SSP/OSPAnnotations";

/// The path of a component's parameter set inside the package.
pub fn ssv_path(component: &str) -> String {
    format!("resources/{component}.ssv")
}

/// `text` escaped for an attribute value or element content. (`quick_xml::escape::escape`: the
/// five predefined entities `&amp; &lt; &gt; &quot; &apos;`).
pub fn escape(text: &str) -> String {
    quick_xml::escape::escape(text).into_owned()
}

/// An XML comment, refused if its text cannot be one (`--`, a trailing `-`).
fn comment(text: &str) -> Result<String, SspError> {
    if text.contains("--") || text.ends_with('-') {
        return Err(SspError::Invalid(format!(
            "an XML comment cannot contain \"--\" or end with \"-\": {text:?}"
        )));
    }
    Ok(format!("<!-- {text} -->"))
}

/// A finite double in the shortest form that reads back exactly (a valid `xs:double`).
fn double(what: &str, v: f64) -> Result<String, SspError> {
    if v.is_finite() {
        Ok(format!("{v:?}"))
    } else {
        Err(SspError::Invalid(format!("{what} = {v} is not finite")))
    }
}

fn parameter_set(out: &mut String, set: &ParameterSet, root: bool) -> Result<(), SspError> {
    let ns = if root {
        format!(" xmlns:ssv=\"{NS_SSV}\"")
    } else {
        String::new()
    };
    let _ = writeln!(
        out,
        "<ssv:ParameterSet{ns} version=\"1.0\" name=\"{}\">",
        escape(&set.name)
    );
    out.push_str("  <ssv:Parameters>\n");
    for p in &set.parameters {
        let value = match &p.value {
            ParameterValue::Real(v) => double(&p.name, *v)?,
            ParameterValue::Integer(v) => v.to_string(),
            ParameterValue::Boolean(v) => v.to_string(),
            ParameterValue::String(v) => escape(v),
        };
        let _ = writeln!(
            out,
            "    <ssv:Parameter name=\"{}\"><ssv:{} value=\"{value}\"/></ssv:Parameter>",
            escape(&p.name),
            p.value.type_name()
        );
    }
    out.push_str("  </ssv:Parameters>\n</ssv:ParameterSet>\n");
    Ok(())
}

/// The `.ssv` document of a parameter set.
pub fn ssv_text(set: &ParameterSet) -> Result<String, SspError> {
    let mut out = String::from("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n");
    parameter_set(&mut out, set, true)?;
    Ok(out)
}

fn component(out: &mut String, c: &Component) {
    let _ = writeln!(
        out,
        "      <ssd:Component name=\"{}\" type=\"application/x-fmu-sharedlibrary\" source=\"{}\">",
        escape(&c.name),
        escape(&c.source)
    );
    out.push_str("        <ssd:Connectors>\n");
    for k in &c.connectors {
        let _ = writeln!(
            out,
            "          <ssd:Connector name=\"{}\" kind=\"{}\"><ssc:{}/></ssd:Connector>",
            escape(&k.name),
            k.kind.as_str(),
            k.ty.as_str()
        );
    }
    out.push_str("        </ssd:Connectors>\n");
    if c.parameters.is_some() {
        let _ = writeln!(
            out,
            "        <ssd:ParameterBindings>\n          <ssd:ParameterBinding \
             type=\"application/x-ssp-parameter-set\" source=\"{}\"/>\n        \
             </ssd:ParameterBindings>",
            escape(&ssv_path(&c.name))
        );
    }
    out.push_str("      </ssd:Component>\n");
}

fn connections(out: &mut String, groups: &[ConnectionGroup]) -> Result<(), SspError> {
    if groups.iter().all(|g| g.connections.is_empty()) {
        return Ok(());
    }
    out.push_str("    <ssd:Connections>\n");
    for g in groups {
        let _ = writeln!(out, "      {}", comment(&g.comment)?);
        for c in &g.connections {
            let _ = writeln!(
                out,
                "      <ssd:Connection startElement=\"{}\" startConnector=\"{}\" \
                 endElement=\"{}\" endConnector=\"{}\"/>",
                escape(&c.start_element),
                escape(&c.start_connector),
                escape(&c.end_element),
                escape(&c.end_connector)
            );
        }
    }
    out.push_str("    </ssd:Connections>\n");
    Ok(())
}

fn default_experiment(out: &mut String, e: &DefaultExperiment) -> Result<(), SspError> {
    if !(e.step_size > 0.0 && e.stop_time > e.start_time) {
        return Err(SspError::Invalid(format!(
            "default experiment: step {} s must be positive and stop {} s after start {} s",
            e.step_size, e.stop_time, e.start_time
        )));
    }
    let _ = writeln!(
        out,
        "  <ssd:DefaultExperiment startTime=\"{}\" stopTime=\"{}\">\n    <ssd:Annotations>\n      \
         <ssc:Annotation type=\"com.opensimulationplatform\">\n        <osp:Algorithm>\n          \
         <osp:FixedStepAlgorithm baseStepSize=\"{}\"/>\n        </osp:Algorithm>\n      \
         </ssc:Annotation>\n    </ssd:Annotations>\n  </ssd:DefaultExperiment>",
        double("startTime", e.start_time)?,
        double("stopTime", e.stop_time)?,
        double("baseStepSize", e.step_size)?
    );
    Ok(())
}

/// The `SystemStructure.ssd` document.
pub fn ssd_text(s: &SystemStructure) -> Result<String, SspError> {
    let mut out = String::from("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n");
    if !s.description.is_empty() {
        let _ = writeln!(out, "{}", comment(&s.description)?);
    }
    let _ = writeln!(
        out,
        "<ssd:SystemStructureDescription xmlns:ssd=\"{NS_SSD}\" xmlns:ssc=\"{NS_SSC}\" \
         xmlns:ssv=\"{NS_SSV}\" xmlns:osp=\"{NS_OSP}\" version=\"1.0\" name=\"{}\">",
        escape(&s.name)
    );
    let _ = writeln!(out, "  <ssd:System name=\"{}\">", escape(&s.system_name));
    out.push_str("    <ssd:Elements>\n");
    for c in &s.components {
        component(&mut out, c);
    }
    out.push_str("    </ssd:Elements>\n");
    connections(&mut out, &s.connections)?;
    out.push_str("  </ssd:System>\n");
    if let Some(e) = &s.default_experiment {
        default_experiment(&mut out, e)?;
    }
    out.push_str("</ssd:SystemStructureDescription>\n");
    Ok(out)
}

/// Every file of the package but the FMUs: `SystemStructure.ssd` and each component's `.ssv`.
pub fn documents(s: &SystemStructure) -> Result<Vec<(String, String)>, SspError> {
    let mut files = vec![("SystemStructure.ssd".to_owned(), ssd_text(s)?)];
    for c in &s.components {
        if let Some(set) = &c.parameters {
            files.push((ssv_path(&c.name), ssv_text(set)?));
        }
    }
    Ok(files)
}

/// Writes the `.ssp` archive at `path`: the documents, then every component's FMU read from
/// `fmu_of(component)` and stored under its `source`. Entries have fixed timestamps and
/// order, so the same inputs give the same bytes. Written to a temporary file first and
/// renamed, so a failed export leaves no partial archive.
pub fn write_package(
    path: &Path,
    s: &SystemStructure,
    fmu_of: impl Fn(&Component) -> std::path::PathBuf,
) -> Result<(), SspError> {
    use zip::write::SimpleFileOptions;
    use zip::{CompressionMethod, DateTime, ZipWriter};
    let io = |p: &Path| {
        let p = p.to_path_buf();
        move |source: std::io::Error| SspError::Io { path: p, source }
    };
    let mut entries: Vec<(String, Vec<u8>)> = documents(s)?
        .into_iter()
        .map(|(n, t)| (n, t.into_bytes()))
        .collect();
    let mut sources = std::collections::BTreeSet::new();
    for c in &s.components {
        if !sources.insert(c.source.clone()) {
            return Err(SspError::Invalid(format!(
                "two components have the source {}: give each FMU file its own resource",
                c.source
            )));
        }
        let fmu = fmu_of(c);
        let bytes = std::fs::read(&fmu).map_err(io(&fmu))?;
        entries.push((c.source.clone(), bytes));
    }
    let dir = path
        .parent()
        .filter(|d| !d.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    let tmp = dir.join(format!(
        ".{}.partial",
        path.file_name()
            .and_then(|n| n.to_str())
            .unwrap_or("system.ssp")
    ));
    let write = || -> Result<(), SspError> {
        let file = std::fs::File::create(&tmp).map_err(io(&tmp))?;
        let mut zip = ZipWriter::new(file);
        let zip_err = |e: zip::result::ZipError| SspError::Invalid(format!("zip: {e}"));
        for (name, bytes) in &entries {
            let options = SimpleFileOptions::default()
                .compression_method(CompressionMethod::Deflated)
                .last_modified_time(DateTime::default())
                .unix_permissions(0o644);
            zip.start_file(name.as_str(), options).map_err(zip_err)?;
            zip.write_all(bytes).map_err(io(&tmp))?;
        }
        zip.finish().map_err(zip_err)?;
        std::fs::rename(&tmp, path).map_err(io(path))
    };
    write().inspect_err(|_| {
        let _ = std::fs::remove_file(&tmp);
    })
}
