//! `documentation/index.html` of an FMU: what it is, the system it is part of
//! ([`crate::docs_system`]), its variables (from its model description) and how to run it with
//! fmpy. Plain HTML with inline CSS, no JavaScript.

use std::fmt::Write as _;

use modeldesc::{ModelDescription, Variable};

/// One row of a variable table, already as text.
#[derive(Debug, Clone, PartialEq)]
pub struct Row {
    /// Structured name.
    pub name: String,
    /// Value reference.
    pub value_reference: u32,
    /// `Real`, `Integer`, `Boolean`, `String` or `Enumeration`.
    pub kind: &'static str,
    /// FMI causality attribute value.
    pub causality: &'static str,
    /// FMI variability attribute value.
    pub variability: &'static str,
    /// Unit name, empty if none.
    pub unit: String,
    /// Start value as text, empty if none.
    pub start: String,
    /// `min`/`max` as text, empty if unbounded.
    pub range: String,
    /// Description.
    pub description: String,
}

/// Identity of the model, for the page head.
#[derive(Debug, Clone, PartialEq)]
pub struct ModelInfo {
    /// `modelName`.
    pub model_name: String,
    /// `modelIdentifier` (name of the binary and of the archive).
    pub model_identifier: String,
    /// `guid`.
    pub guid: String,
    /// `description` attribute of the model.
    pub description: String,
    /// Co-simulation capability flags as (attribute name, value).
    pub capabilities: Vec<(&'static str, String)>,
    /// `DefaultExperiment` (start, stop, step size) in s.
    pub default_experiment: (f64, f64, f64),
    /// What the FMU does, in the words of its author (HTML-escaped when written).
    pub about: String,
    /// How to use it beyond the fmpy snippet (HTML-escaped when written).
    pub usage: String,
}

/// Escapes text for HTML element content and double-quoted attributes.
pub fn escape(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&#39;"),
            _ => out.push(c),
        }
    }
    out
}

/// Text of an optional bound pair: `min ≤ · ≤ max`, `≥ min`, `≤ max` or empty.
fn range_text(min: Option<f64>, max: Option<f64>) -> String {
    match (min, max) {
        (Some(lo), Some(hi)) => format!("[{lo}, {hi}]"),
        (Some(lo), None) => format!("≥ {lo}"),
        (None, Some(hi)) => format!("≤ {hi}"),
        (None, None) => String::new(),
    }
}

impl Row {
    /// The row of one modeldesc variable.
    pub fn from_variable(v: &Variable) -> Self {
        Self {
            name: v.name.clone(),
            value_reference: v.value_reference,
            kind: v.kind.as_str(),
            causality: v.causality.as_str(),
            variability: v.variability.as_str(),
            unit: v.unit.clone().unwrap_or_default(),
            start: v
                .start
                .as_ref()
                .map(ToString::to_string)
                .unwrap_or_default(),
            range: range_text(v.min, v.max),
            description: v.description.clone(),
        }
    }
}

/// Sections of the page, in order: (causality attribute value, heading, explanation).
const SECTIONS: [(&str, &str, &str); 6] = [
    (
        "input",
        "Inputs",
        "Set by the host at each communication point (held constant over a step).",
    ),
    (
        "output",
        "Outputs",
        "Computed from the current state and the inputs at each communication point.",
    ),
    (
        "parameter",
        "Parameters",
        "Tunable ones may be set between steps; fixed ones only before initialization ends.",
    ),
    (
        "calculatedParameter",
        "Calculated parameters",
        "Computed by the FMU from the parameters.",
    ),
    (
        "local",
        "Local variables",
        "Internal values, for inspection.",
    ),
    ("independent", "Independent variable", "The time."),
];

/// The fmpy snippet, using the model's own names: the first three outputs are recorded and a
/// tunable Real parameter (a scalar one if there is one, e.g. `gains.gamma`) is set to its start
/// value; times are those of the `DefaultExperiment`.
fn fmpy_snippet(info: &ModelInfo, rows: &[Row]) -> String {
    let outputs: Vec<String> = rows
        .iter()
        .filter(|r| r.causality == "output")
        .take(3)
        .map(|r| format!("'{}'", r.name))
        .collect();
    let tunable =
        |r: &&Row| r.causality == "parameter" && r.variability == "tunable" && r.kind == "Real";
    let param = rows
        .iter()
        .filter(tunable)
        .find(|r| !r.name.contains('['))
        .or_else(|| rows.iter().find(tunable));
    let start_values = param
        .map(|p| format!("{{'{}': {}}}", p.name, p.start))
        .unwrap_or_else(|| "{}".into());
    format!(
        "from fmpy import dump, simulate_fmu\n\n\
         dump('{id}.fmu')  # model info and variables\n\
         result = simulate_fmu(\n    '{id}.fmu',\n    start_time={start},\n    stop_time={stop},\n    \
         step_size={step},\n    \
         start_values={start_values},\n    output=[{outputs}],\n)\n\
         print(result.dtype.names, result[-1])\n",
        id = info.model_identifier,
        outputs = outputs.join(", "),
        start = info.default_experiment.0,
        stop = info.default_experiment.1,
        step = info.default_experiment.2,
    )
}

/// Renders the page.
pub fn render(info: &ModelInfo, rows: &[Row]) -> String {
    let mut h = String::new();
    let title = escape(&info.model_name);
    // `write!` into a String cannot fail; the results are ignored for that reason.
    let _ = write!(
        h,
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n\
         <title>{title}</title>\n<style>\n\
         body {{ font-family: sans-serif; max-width: 72em; margin: 2em auto; padding: 0 1em; }}\n\
         table {{ border-collapse: collapse; width: 100%; margin-bottom: 2em; }}\n\
         th, td {{ border: 1px solid #bbb; padding: 0.25em 0.5em; text-align: left; vertical-align: top; }}\n\
         th {{ background: #eee; }} code, pre {{ background: #f6f6f6; }} pre {{ padding: 0.5em; }}\n\
         </style>\n</head>\n<body>\n<h1>{title}</h1>\n"
    );
    let _ = write!(
        h,
        "<p>{desc}.</p>\n<p>An FMI 2.0 co-simulation FMU. {about}</p>\n\
         <table>\n<tr><th>modelIdentifier</th><td><code>{id}</code></td></tr>\n\
         <tr><th>GUID</th><td><code>{guid}</code></td></tr>\n\
         <tr><th>FMI version</th><td>{fmi} (co-simulation only)</td></tr>\n\
         <tr><th>Platform</th><td><code>binaries/linux64/{id}.so</code></td></tr>\n\
         <tr><th>Variables</th><td>{n}</td></tr>\n</table>\n",
        desc = escape(&info.description),
        about = escape(&info.about),
        id = escape(&info.model_identifier),
        guid = escape(&info.guid),
        fmi = fmi2_sys::FMI2_VERSION,
        n = rows.len(),
    );
    h.push_str("<h2 id=\"capabilities\">Co-simulation capabilities</h2>\n<table>\n");
    for (name, value) in &info.capabilities {
        let _ = writeln!(
            h,
            "<tr><th><code>{name}</code></th><td>{}</td></tr>",
            escape(value)
        );
    }
    h.push_str("</table>\n");
    h.push_str(&crate::docs_system::section(
        &info.model_identifier,
        info.default_experiment.1,
        info.default_experiment.2,
    ));
    for (causality, heading, text) in SECTIONS {
        let section: Vec<&Row> = rows.iter().filter(|r| r.causality == causality).collect();
        if section.is_empty() {
            continue;
        }
        let _ = write!(
            h,
            "<h2 id=\"{causality}\">{heading} ({})</h2>\n<p>{}</p>\n<table>\n\
             <tr><th>Name</th><th>vr</th><th>Type</th><th>Variability</th><th>Unit</th>\
             <th>Start</th><th>Range</th><th>Description</th></tr>\n",
            section.len(),
            escape(text)
        );
        for r in section {
            let _ = writeln!(
                h,
                "<tr><td><code>{}</code></td><td>{}</td><td>{}</td><td>{}</td><td>{}</td>\
                 <td>{}</td><td>{}</td><td>{}</td></tr>",
                escape(&r.name),
                r.value_reference,
                r.kind,
                r.variability,
                escape(&r.unit),
                escape(&r.start),
                escape(&r.range),
                escape(&r.description)
            );
        }
        h.push_str("</table>\n");
    }
    let _ = write!(
        h,
        "<h2 id=\"usage\">Usage with fmpy</h2>\n<p>{}</p>\n\
         <pre><code>{}</code></pre>\n</body>\n</html>\n",
        escape(&info.usage),
        escape(&fmpy_snippet(info, rows))
    );
    h
}

/// The capability flags under their `modelDescription.xml` attribute names.
pub fn capabilities(c: &modeldesc::CoSimulationCapabilities) -> Vec<(&'static str, String)> {
    vec![
        ("needsExecutionTool", c.needs_execution_tool.to_string()),
        (
            "canHandleVariableCommunicationStepSize",
            c.can_handle_variable_communication_step_size.to_string(),
        ),
        ("canInterpolateInputs", c.can_interpolate_inputs.to_string()),
        (
            "maxOutputDerivativeOrder",
            c.max_output_derivative_order.to_string(),
        ),
        (
            "canRunAsynchronuously",
            c.can_run_asynchronuously.to_string(),
        ),
        (
            "canBeInstantiatedOnlyOncePerProcess",
            c.can_be_instantiated_only_once_per_process.to_string(),
        ),
        (
            "canNotUseMemoryManagementFunctions",
            c.can_not_use_memory_management_functions.to_string(),
        ),
        (
            "canGetAndSetFMUstate",
            c.can_get_and_set_fmu_state.to_string(),
        ),
        (
            "canSerializeFMUstate",
            c.can_serialize_fmu_state.to_string(),
        ),
        (
            "providesDirectionalDerivative",
            c.provides_directional_derivative.to_string(),
        ),
    ]
}

/// The page of the FMU described by `md`.
pub fn index_html(md: &ModelDescription, about: &str, usage: &str) -> String {
    let id = md.identity();
    let e = md.spec().default_experiment;
    let info = ModelInfo {
        model_name: id.model_name.clone(),
        model_identifier: id.model_identifier.clone(),
        guid: md.guid().to_string(),
        description: id.description.clone(),
        capabilities: capabilities(md.capabilities()),
        default_experiment: e.map_or((0.0, 1.0, 1e-3), |e| {
            (e.start_time, e.stop_time, e.step_size)
        }),
        about: about.to_string(),
        usage: usage.to_string(),
    };
    let rows: Vec<Row> = md.variables().iter().map(Row::from_variable).collect();
    render(&info, &rows)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(
        name: &str,
        vr: u32,
        causality: &'static str,
        variability: &'static str,
        start: &str,
    ) -> Row {
        Row {
            name: name.into(),
            value_reference: vr,
            kind: "Real",
            causality,
            variability,
            unit: "N".into(),
            start: start.into(),
            range: range_text(Some(0.0), None),
            description: "force <measured> & filtered".into(),
        }
    }

    fn info() -> ModelInfo {
        ModelInfo {
            model_name: "M".into(),
            model_identifier: "m_id".into(),
            guid: "{0}".into(),
            description: "A <test> model".into(),
            capabilities: vec![("canGetAndSetFMUstate", "true".into())],
            default_experiment: (0.0, 10.0, 1e-3),
            about: "It <does> things.".into(),
            usage: "Connect it.".into(),
        }
    }

    #[test]
    fn escapes_markup_characters() {
        assert_eq!(
            escape(r#"<a href="x">&'"#),
            "&lt;a href=&quot;x&quot;&gt;&amp;&#39;"
        );
    }

    #[test]
    fn ranges_are_written_as_bounds() {
        assert_eq!(range_text(Some(0.0), Some(1.5)), "[0, 1.5]");
        assert_eq!(range_text(Some(0.0), None), "≥ 0");
        assert_eq!(range_text(None, Some(2.0)), "≤ 2");
        assert_eq!(range_text(None, None), "");
    }

    #[test]
    fn page_has_one_row_per_variable_in_causality_sections() {
        let rows = [
            row("master.fh[1]", 0, "input", "continuous", "0"),
            row("master.f[1]", 100, "output", "continuous", ""),
            row("gains.K[1,1]", 200, "parameter", "tunable", "10"),
            row("gains.gamma", 201, "parameter", "tunable", "1"),
        ];
        let page = render(&info(), &rows);
        assert_eq!(page.matches("<tr><td><code>").count(), 4);
        let (i, o, p) = (
            page.find("id=\"input\"").unwrap(),
            page.find("id=\"output\"").unwrap(),
            page.find("id=\"parameter\"").unwrap(),
        );
        assert!(i < o && o < p);
        // No calculated parameters given, so no empty section.
        assert!(!page.contains("id=\"calculatedParameter\""));
        assert!(page.contains("force &lt;measured&gt; &amp; filtered"));
        assert!(!page.contains("<script"));
        // The snippet uses the model's own names (quotes escaped inside <pre>), preferring a
        // scalar tunable parameter over a matrix entry.
        assert!(
            page.contains("start_values={&#39;gains.gamma&#39;: 1}"),
            "{page}"
        );
        assert!(page.contains("output=[&#39;master.f[1]&#39;]"), "{page}");
        assert!(page.contains("m_id.fmu"));
        assert!(
            page.contains("stop_time=10,") && page.contains("step_size=0.001,"),
            "{page}"
        );
        assert!(page.contains("A &lt;test&gt; model."));
        assert!(page.contains("It &lt;does&gt; things."));
        assert!(page.contains("<tr><th><code>canGetAndSetFMUstate</code></th><td>true</td></tr>"));
    }

    #[test]
    fn page_of_the_real_table_lists_every_variable_once() {
        // A causality missing from SECTIONS would silently drop variables from the page.
        let md = controller_fmu::description();
        let page = index_html(md, "about", "usage");
        let vars = md.variables();
        assert_eq!(page.matches("<tr><td><code>").count(), vars.len());
        for v in vars {
            let cell = format!(
                "<tr><td><code>{}</code></td><td>{}</td>",
                escape(&v.name),
                v.value_reference
            );
            assert_eq!(page.matches(&cell).count(), 1, "{}", v.name);
        }
        assert!(page.contains(md.guid()));
    }
}
