//! `modelDescription.xml`, written from a checked description with a small escaping writer.
//!
//! Element order follows the `fmiModelDescription` sequence of the FMI 2.0 XSD:
//! `CoSimulation`, `UnitDefinitions`, `TypeDefinitions`, `LogCategories`,
//! `DefaultExperiment`, (`VendorAnnotations`: none), `ModelVariables`, `ModelStructure`
//! (`Outputs`, no `Derivatives` since no state is exposed, `InitialUnknowns`). Empty lists are
//! omitted (the XSD requires at least one child where the element is present). The text is
//! deterministic (no generation date), so the GUID can be its hash.

use crate::description::ModelDescription;
use crate::parts::{BASE_UNITS, Unknown};
use crate::variable::{ScalarType, Start, Variable};
use std::fmt::Write as _;

/// Escapes `&`, `<`, `>`, `"` and `'` for an attribute value.
pub fn escape_attribute(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&apos;"),
            c => out.push(c),
        }
    }
    out
}

/// Formats a real as `xs:double`: Rust's shortest round-trip decimal, so parsing it back gives
/// the same `f64` bit for bit. The checks reject non-finite values before any writing.
pub fn real(v: f64) -> String {
    format!("{v}")
}

/// A bound of an Integer or Enumeration variable (stored as `f64`, integral by the checks).
fn integer(v: f64) -> String {
    format!("{}", v as i64)
}

fn list<T: std::fmt::Display>(items: impl IntoIterator<Item = T>) -> String {
    items
        .into_iter()
        .map(|i| i.to_string())
        .collect::<Vec<_>>()
        .join(" ")
}

fn write_variable(out: &mut String, index: usize, v: &Variable) {
    let _ = writeln!(out, "    <!-- index {index} -->");
    let _ = write!(
        out,
        "    <ScalarVariable name=\"{}\" valueReference=\"{}\"",
        escape_attribute(&v.name),
        v.value_reference,
    );
    if !v.description.is_empty() {
        let _ = write!(out, " description=\"{}\"", escape_attribute(&v.description));
    }
    let _ = write!(
        out,
        " causality=\"{}\" variability=\"{}\"",
        v.causality.as_str(),
        v.variability.as_str(),
    );
    if let Some(initial) = v.initial {
        let _ = write!(out, " initial=\"{}\"", initial.as_str());
    }
    let _ = write!(out, ">\n      <{}", v.kind.as_str());
    if let Some(t) = &v.declared_type {
        let _ = write!(out, " declaredType=\"{}\"", escape_attribute(t));
    }
    if let Some(u) = &v.unit {
        let _ = write!(out, " unit=\"{}\"", escape_attribute(u));
    }
    let bound = |x: f64| match v.kind {
        ScalarType::Integer | ScalarType::Enumeration => integer(x),
        _ => real(x),
    };
    if let Some(min) = v.min {
        let _ = write!(out, " min=\"{}\"", bound(min));
    }
    if let Some(max) = v.max {
        let _ = write!(out, " max=\"{}\"", bound(max));
    }
    match &v.start {
        Some(Start::Real(s)) => {
            let _ = write!(out, " start=\"{}\"", real(*s));
        }
        Some(Start::String(s)) => {
            let _ = write!(out, " start=\"{}\"", escape_attribute(s));
        }
        Some(s) => {
            let _ = write!(out, " start=\"{s}\"");
        }
        None => {}
    }
    out.push_str("/>\n    </ScalarVariable>\n");
}

fn write_unknowns(out: &mut String, md: &ModelDescription, element: &str, list_of: &[Unknown]) {
    if list_of.is_empty() {
        return;
    }
    let _ = writeln!(out, "    <{element}>");
    for u in list_of {
        // The checks guarantee every value reference here names a variable.
        let index = |vr: u32| md.index_of(vr).map_or(0, |i| i + 1);
        let _ = write!(out, "      <Unknown index=\"{}\"", index(u.vr));
        if let Some(deps) = &u.dependencies {
            let _ = write!(
                out,
                " dependencies=\"{}\"",
                list(deps.iter().map(|&d| index(d)))
            );
        }
        if let Some(kinds) = &u.kinds
            && !kinds.is_empty()
        {
            let _ = write!(
                out,
                " dependenciesKind=\"{}\"",
                list(kinds.iter().map(|k| k.as_str()))
            );
        }
        out.push_str("/>\n");
    }
    let _ = writeln!(out, "    </{element}>");
}

/// The XML text of `md` with `guid` in the `guid` attribute.
pub(crate) fn write(md: &ModelDescription, guid: &str) -> String {
    let spec = md.spec();
    let id = &spec.identity;
    let mut out = String::with_capacity(64 * 1024);
    out.push_str("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n");
    let _ = writeln!(
        out,
        "<fmiModelDescription\n  fmiVersion=\"2.0\"\n  modelName=\"{}\"\n  \
         guid=\"{}\"\n  description=\"{}\"\n  version=\"{}\"\n  generationTool=\"{}\"\n  \
         variableNamingConvention=\"{}\"\n  numberOfEventIndicators=\"0\">",
        escape_attribute(&id.model_name),
        escape_attribute(guid),
        escape_attribute(&id.description),
        escape_attribute(&id.version),
        escape_attribute(&id.generation_tool),
        spec.naming.as_str(),
    );

    let _ = write!(
        out,
        "  <CoSimulation\n    modelIdentifier=\"{}\"",
        escape_attribute(&id.model_identifier)
    );
    for (name, value) in spec.capabilities.attributes() {
        let _ = write!(out, "\n    {name}=\"{value}\"");
    }
    out.push_str("/>\n");

    if !spec.units.is_empty() {
        out.push_str("  <UnitDefinitions>\n");
        for u in &spec.units {
            let _ = write!(
                out,
                "    <Unit name=\"{}\">\n      <BaseUnit",
                escape_attribute(&u.name)
            );
            for (attr, exp) in BASE_UNITS.iter().zip(u.exponents) {
                if exp != 0 {
                    let _ = write!(out, " {attr}=\"{exp}\"");
                }
            }
            if u.factor != 1.0 {
                let _ = write!(out, " factor=\"{}\"", real(u.factor));
            }
            if u.offset != 0.0 {
                let _ = write!(out, " offset=\"{}\"", real(u.offset));
            }
            out.push_str("/>\n    </Unit>\n");
        }
        out.push_str("  </UnitDefinitions>\n");
    }

    if !spec.enumerations.is_empty() {
        out.push_str("  <TypeDefinitions>\n");
        for t in &spec.enumerations {
            let _ = write!(
                out,
                "    <SimpleType name=\"{}\"",
                escape_attribute(&t.name)
            );
            if !t.description.is_empty() {
                let _ = write!(out, " description=\"{}\"", escape_attribute(&t.description));
            }
            out.push_str(">\n      <Enumeration>\n");
            for item in &t.items {
                let _ = write!(
                    out,
                    "        <Item name=\"{}\" value=\"{}\"",
                    escape_attribute(&item.name),
                    item.value
                );
                if !item.description.is_empty() {
                    let _ = write!(
                        out,
                        " description=\"{}\"",
                        escape_attribute(&item.description)
                    );
                }
                out.push_str("/>\n");
            }
            out.push_str("      </Enumeration>\n    </SimpleType>\n");
        }
        out.push_str("  </TypeDefinitions>\n");
    }

    if !spec.log_categories.is_empty() {
        out.push_str("  <LogCategories>\n");
        for c in &spec.log_categories {
            let _ = writeln!(
                out,
                "    <Category name=\"{}\" description=\"{}\"/>",
                escape_attribute(&c.name),
                escape_attribute(&c.description)
            );
        }
        out.push_str("  </LogCategories>\n");
    }

    if let Some(e) = spec.default_experiment {
        let _ = writeln!(
            out,
            "  <DefaultExperiment startTime=\"{}\" stopTime=\"{}\" stepSize=\"{}\"/>",
            real(e.start_time),
            real(e.stop_time),
            real(e.step_size)
        );
    }

    out.push_str("  <ModelVariables>\n");
    for (i, v) in spec.variables.iter().enumerate() {
        write_variable(&mut out, i + 1, v);
    }
    out.push_str("  </ModelVariables>\n");

    out.push_str("  <ModelStructure>\n");
    write_unknowns(&mut out, md, "Outputs", &spec.structure.outputs);
    write_unknowns(
        &mut out,
        md,
        "InitialUnknowns",
        &spec.structure.initial_unknowns,
    );
    out.push_str("  </ModelStructure>\n</fmiModelDescription>\n");
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn attribute_escaping_covers_the_five_predefined_entities() {
        assert_eq!(
            escape_attribute(r#"a<b & "c" 'd'>"#),
            "a&lt;b &amp; &quot;c&quot; &apos;d&apos;&gt;"
        );
        assert_eq!(escape_attribute("N.m 1/s2 κ₁"), "N.m 1/s2 κ₁");
    }

    #[test]
    fn reals_are_written_as_shortest_round_trip_decimals() {
        for v in [0.0, -0.0, 1e-3, 9.81, 0.5235987755982988, 1e300, 5e-324] {
            assert_eq!(real(v).parse::<f64>().unwrap().to_bits(), v.to_bits());
        }
        assert_eq!(real(1e-3), "0.001");
        assert_eq!(integer(-3.0), "-3");
    }
}
