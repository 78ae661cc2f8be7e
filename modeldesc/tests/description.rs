//! A small description with every element this crate writes, read back by two independent
//! readers (`fmi-schema` and a quick-xml tree), and one broken variant per check.

use fmi_schema::fmi2::{Causality as SCausality, Fmi2ModelDescription, ScalarVariableElement};
use modeldesc::*;
use quick_xml::events::{BytesStart, Event};
use std::collections::HashMap;
use std::str::FromStr;

fn caps() -> CoSimulationCapabilities {
    CoSimulationCapabilities {
        needs_execution_tool: false,
        can_handle_variable_communication_step_size: true,
        can_interpolate_inputs: false,
        max_output_derivative_order: 0,
        can_run_asynchronuously: false,
        can_be_instantiated_only_once_per_process: false,
        can_not_use_memory_management_functions: true,
        can_get_and_set_fmu_state: true,
        can_serialize_fmu_state: true,
        provides_directional_derivative: false,
    }
}

/// A plant-like model: two Real inputs, an environment-kind enumeration parameter, an
/// Integer, a Boolean and a String parameter, two Real outputs (one 3-component array) and a
/// calculated parameter.
fn sample() -> Spec {
    use Causality as C;
    use ScalarType as T;
    use Variability as V;
    let real_in = |name: &str, vr| {
        Variable::new(name, vr, T::Real, C::Input, V::Continuous)
            .start(Start::Real(0.0))
            .unit("m")
            .description(format!("input {name}"))
    };
    let variables = vec![
        real_in("arm.x[1]", 0),
        real_in("arm.x[2]", 1),
        Variable::new("env.kind", 10, T::Enumeration, C::Parameter, V::Fixed)
            .initial(Initial::Exact)
            .declared_type("EnvironmentKind")
            .start(Start::Enumeration(2))
            .description("environment <kind> & \"model\""),
        Variable::new("solver.iterations", 11, T::Integer, C::Parameter, V::Fixed)
            .initial(Initial::Exact)
            .min(1.0)
            .max(100.0)
            .start(Start::Integer(4)),
        Variable::new("gravity.on", 12, T::Boolean, C::Parameter, V::Tunable)
            .initial(Initial::Exact)
            .start(Start::Boolean(true)),
        Variable::new("label", 13, T::String, C::Parameter, V::Fixed)
            .initial(Initial::Exact)
            .start(Start::String("a & b".into())),
        Variable::new("force[1]", 20, T::Real, C::Output, V::Continuous)
            .initial(Initial::Calculated)
            .unit("N"),
        Variable::new("force[2]", 21, T::Real, C::Output, V::Continuous)
            .initial(Initial::Calculated)
            .unit("N"),
        Variable::new("force[3]", 22, T::Real, C::Output, V::Continuous)
            .initial(Initial::Calculated)
            .unit("N"),
        Variable::new("stiffness", 30, T::Real, C::CalculatedParameter, V::Fixed)
            .initial(Initial::Calculated)
            .min(0.0),
    ];
    let out = |vr| Unknown {
        vr,
        dependencies: Some(vec![0, 1]),
        kinds: Some(vec![DependencyKind::Dependent, DependencyKind::Fixed]),
    };
    let init = |vr, deps: Vec<u32>| Unknown {
        vr,
        dependencies: Some(deps),
        kinds: None,
    };
    Spec {
        identity: Identity {
            model_name: "SamplePlant".into(),
            model_identifier: "sample_plant".into(),
            description: "A plant for the tests".into(),
            version: "1.2".into(),
            generation_tool: "modeldesc tests".into(),
        },
        naming: NamingConvention::Structured,
        capabilities: caps(),
        units: vec![
            UnitDefinition::mechanical("m", 0, 1, 0, 0),
            UnitDefinition::mechanical("N", 1, 1, -2, 0),
            UnitDefinition {
                name: "degC".into(),
                exponents: [0, 0, 0, 0, 1, 0, 0, 0],
                factor: 1.0,
                offset: 273.15,
            },
        ],
        enumerations: vec![EnumerationType {
            name: "EnvironmentKind".into(),
            description: "What the slave touches".into(),
            items: vec![
                EnumerationItem {
                    name: "free".into(),
                    value: 1,
                    description: "nothing".into(),
                },
                EnumerationItem {
                    name: "wall".into(),
                    value: 2,
                    description: String::new(),
                },
            ],
        }],
        log_categories: vec![LogCategory {
            name: "logStatusError".into(),
            description: "errors".into(),
        }],
        default_experiment: Some(DefaultExperiment {
            start_time: 0.0,
            stop_time: 2.5,
            step_size: 1e-3,
        }),
        variables,
        structure: ModelStructure {
            outputs: vec![out(20), out(21), out(22)],
            initial_unknowns: vec![
                init(20, vec![0, 1, 10]),
                init(21, vec![0, 1]),
                init(22, vec![]),
                init(30, vec![10, 11]),
            ],
        },
    }
}

#[derive(Debug)]
struct Element {
    name: String,
    attrs: HashMap<String, String>,
    children: Vec<Element>,
}

impl Element {
    fn attr(&self, key: &str) -> Option<&str> {
        self.attrs.get(key).map(String::as_str)
    }
    fn child(&self, name: &str) -> Option<&Element> {
        self.children.iter().find(|c| c.name == name)
    }
}

fn element(e: &BytesStart) -> Element {
    let attrs = e
        .attributes()
        .map(|a| {
            let a = a.expect("well-formed attribute");
            (
                a.key.as_ref().to_string(),
                a.normalized_value(quick_xml::XmlVersion::Explicit1_0)
                    .unwrap()
                    .into_owned(),
            )
        })
        .collect();
    Element {
        name: e.name().as_ref().to_string(),
        attrs,
        children: Vec::new(),
    }
}

/// The document element, with comments, declaration and whitespace dropped.
fn tree(xml: &str) -> Element {
    let mut reader = quick_xml::Reader::from_str(xml);
    let mut stack: Vec<Element> = Vec::new();
    loop {
        match reader.read_event().expect("well-formed XML") {
            Event::Start(e) => stack.push(element(&e)),
            Event::Empty(e) => {
                let el = element(&e);
                match stack.last_mut() {
                    Some(parent) => parent.children.push(el),
                    None => return el,
                }
            }
            Event::End(_) => {
                let el = stack.pop().expect("balanced tags");
                match stack.last_mut() {
                    Some(parent) => parent.children.push(el),
                    None => return el,
                }
            }
            Event::Text(t) => assert!(
                t.chars().all(char::is_whitespace),
                "no character data in a model description"
            ),
            Event::Eof => panic!("no document element"),
            _ => {}
        }
    }
}

fn names(e: &Element) -> Vec<&str> {
    e.children.iter().map(|c| c.name.as_str()).collect()
}

#[test]
fn element_order_follows_the_fmi2_xsd_and_empty_lists_are_omitted() {
    let md = ModelDescription::new(sample()).unwrap();
    let root = tree(md.xml());
    assert_eq!(root.name, "fmiModelDescription");
    // fmi2ModelDescription.xsd: the sequence of fmiModelDescription, all present here.
    assert_eq!(
        names(&root),
        [
            "CoSimulation",
            "UnitDefinitions",
            "TypeDefinitions",
            "LogCategories",
            "DefaultExperiment",
            "ModelVariables",
            "ModelStructure"
        ]
    );
    let structure = root.child("ModelStructure").unwrap();
    assert_eq!(names(structure), ["Outputs", "InitialUnknowns"]);
    let t = &root.child("TypeDefinitions").unwrap().children[0];
    assert_eq!(
        (t.name.as_str(), t.attr("name")),
        ("SimpleType", Some("EnvironmentKind"))
    );
    let items = &t.child("Enumeration").unwrap().children;
    assert_eq!(
        items
            .iter()
            .map(|i| (i.attr("name").unwrap(), i.attr("value").unwrap()))
            .collect::<Vec<_>>(),
        [("free", "1"), ("wall", "2")]
    );
    assert_eq!(
        items[1].attr("description"),
        None,
        "empty description omitted"
    );
    // Without units, types, categories and experiment those elements are absent.
    let mut bare = sample();
    bare.units.clear();
    bare.enumerations.clear();
    bare.log_categories.clear();
    bare.default_experiment = None;
    bare.variables.retain(|v| v.kind != ScalarType::Enumeration);
    bare.structure.initial_unknowns[0].dependencies = Some(vec![0, 1]);
    bare.structure.initial_unknowns[3].dependencies = Some(vec![11]);
    for v in &mut bare.variables {
        v.unit = None;
    }
    let bare = ModelDescription::new(bare).unwrap();
    assert_eq!(
        names(&tree(bare.xml())),
        ["CoSimulation", "ModelVariables", "ModelStructure"]
    );
}

#[test]
fn fmi_schema_reads_back_identity_variables_and_structure() {
    let md = ModelDescription::new(sample()).unwrap();
    let m = Fmi2ModelDescription::from_str(md.xml()).expect("fmi-schema parses the XML");
    assert_eq!(m.fmi_version, "2.0");
    assert_eq!(m.model_name, "SamplePlant");
    assert_eq!(m.guid, md.guid());
    assert_eq!(m.variable_naming_convention.as_deref(), Some("structured"));
    let cs = m.co_simulation.expect("CoSimulation");
    assert_eq!(cs.model_identifier, "sample_plant");
    assert_eq!(cs.can_serialize_fmu_state, Some(true));
    assert_eq!(cs.provides_directional_derivative, Some(false));
    let e = m.default_experiment.unwrap();
    assert_eq!(
        (e.start_time, e.stop_time, e.step_size),
        (Some(0.0), Some(2.5), Some(1e-3))
    );
    let vars = &m.model_variables.variables;
    assert_eq!(vars.len(), 10);
    assert_eq!(vars[2].name, "env.kind");
    assert_eq!(
        vars[2].description.as_deref(),
        Some("environment <kind> & \"model\"")
    );
    assert_eq!(vars[0].causality, SCausality::Input);
    assert_eq!(vars[9].causality, SCausality::CalculatedParameter);
    match &vars[0].elem {
        ScalarVariableElement::Real(r) => assert_eq!(r.start, Some(0.0)),
        other => panic!("{other:?}"),
    }
    match &vars[3].elem {
        ScalarVariableElement::Integer(i) => assert_eq!(i.start, Some(4)),
        other => panic!("{other:?}"),
    }
    match &vars[4].elem {
        ScalarVariableElement::Boolean(b) => assert_eq!(b.start, Some(true)),
        other => panic!("{other:?}"),
    }
    let outputs = &m.model_structure.outputs.unknowns;
    // 1-based indices of ModelVariables: force[1..3] are the 7th to 9th variables.
    assert_eq!(
        outputs.iter().map(|u| u.index).collect::<Vec<_>>(),
        [7, 8, 9]
    );
    assert_eq!(outputs[0].dependencies, [1, 2]);
    let kinds: Vec<String> = outputs[0]
        .dependencies_kind
        .iter()
        .map(|k| k.to_string())
        .collect();
    assert_eq!(kinds, ["dependent", "fixed"]);
    let initial = &m.model_structure.initial_unknowns.unknowns;
    assert_eq!(
        initial.iter().map(|u| u.index).collect::<Vec<_>>(),
        [7, 8, 9, 10]
    );
    assert_eq!(initial[0].dependencies, [1, 2, 3]);
    assert_eq!(initial[3].dependencies, [3, 4]);
}

#[test]
fn attributes_the_schema_reader_skips_are_written() {
    let md = ModelDescription::new(sample()).unwrap();
    let root = tree(md.xml());
    let svs = &root.child("ModelVariables").unwrap().children;
    let ty = |i: usize| &svs[i].children[0];
    assert_eq!(
        (ty(0).name.as_str(), ty(0).attr("unit")),
        ("Real", Some("m"))
    );
    assert_eq!(ty(2).name, "Enumeration");
    assert_eq!(ty(2).attr("declaredType"), Some("EnvironmentKind"));
    assert_eq!(ty(2).attr("start"), Some("2"));
    assert_eq!(
        (ty(3).attr("min"), ty(3).attr("max")),
        (Some("1"), Some("100"))
    );
    assert_eq!(
        (ty(5).name.as_str(), ty(5).attr("start")),
        ("String", Some("a & b"))
    );
    assert_eq!(ty(9).attr("min"), Some("0"));
    assert_eq!(svs[0].attr("initial"), None, "inputs carry no initial");
    let units = &root.child("UnitDefinitions").unwrap().children;
    let base = |i: usize| &units[i].children[0];
    assert_eq!(base(1).attrs.len(), 3); // kg, m, s of N
    assert_eq!(
        (base(1).attr("kg"), base(1).attr("s")),
        (Some("1"), Some("-2"))
    );
    assert_eq!(
        (base(2).attr("K"), base(2).attr("offset")),
        (Some("1"), Some("273.15"))
    );
    // An explicitly empty dependency list differs from an absent attribute.
    let initial = root
        .child("ModelStructure")
        .unwrap()
        .child("InitialUnknowns")
        .unwrap();
    assert_eq!(initial.children[2].attr("dependencies"), Some(""));
    assert_eq!(initial.children[2].attr("dependenciesKind"), None);
}

#[test]
fn guid_is_the_sha256_of_the_canonical_text() {
    // SHA-256("") = e3b0c442 98fc1c14 9afbf4c8 996fb924 27ae41e4 ... (FIPS 180-4 test vector).
    assert_eq!(guid_of(""), "{e3b0c442-98fc-1c14-9afb-f4c8996fb924}");
    // SHA-256("abc") = ba7816bf 8f01cfea 414140de 5dae2223 b00361a3 ...
    assert_eq!(guid_of("abc"), "{ba7816bf-8f01-cfea-4141-40de5dae2223}");
    let md = ModelDescription::new(sample()).unwrap();
    let canonical = md.canonical_xml();
    assert!(canonical.contains("guid=\"\""));
    assert_eq!(md.guid(), guid_of(&canonical));
    assert_eq!(
        md.xml(),
        canonical.replacen("guid=\"\"", &format!("guid=\"{}\"", md.guid()), 1)
    );
    // Any change of the description changes the GUID.
    let mut other = sample();
    other.variables[3].start = Some(Start::Integer(5));
    assert_ne!(ModelDescription::new(other).unwrap().guid(), md.guid());
    let mut other = sample();
    other.identity.version = "1.3".into();
    assert_ne!(ModelDescription::new(other).unwrap().guid(), md.guid());
}

#[test]
fn lookup_by_value_reference_finds_every_variable_and_nothing_else() {
    let md = ModelDescription::new(sample()).unwrap();
    for (i, v) in md.variables().iter().enumerate() {
        assert_eq!(md.index_of(v.value_reference), Some(i));
        assert_eq!(md.by_name(&v.name), Some(v));
    }
    for vr in [2, 9, 14, 23, 29, 31, 10_000, u32::MAX] {
        assert_eq!(md.index_of(vr), None, "vr {vr}");
    }
    assert!(md.enumeration("EnvironmentKind").unwrap().item(2).is_some());
}

/// Applies `change` to the sample and returns the problems reported.
fn problems(change: impl FnOnce(&mut Spec)) -> Vec<String> {
    let mut s = sample();
    change(&mut s);
    match ModelDescription::new(s) {
        Ok(_) => Vec::new(),
        Err(e) => {
            assert!(e.to_string().contains(&e.model), "{e}");
            e.problems
        }
    }
}

fn assert_problem(change: impl FnOnce(&mut Spec), needles: &[&str]) {
    let p = problems(change);
    assert!(
        p.iter()
            .any(|line| needles.iter().all(|n| line.contains(n))),
        "expected a problem mentioning {needles:?}, got {p:#?}"
    );
}

#[test]
fn the_sample_is_valid() {
    assert_eq!(problems(|_| {}), Vec::<String>::new());
}

#[test]
fn every_check_names_what_is_wrong() {
    use Causality as C;
    use Variability as V;
    assert_problem(
        |s| s.identity.model_identifier = "1-bad".into(),
        &["modelIdentifier"],
    );
    assert_problem(
        |s| s.variables[1].value_reference = 0,
        &["value reference 0", "arm.x[2]"],
    );
    assert_problem(
        |s| s.variables[1].value_reference = 1_000_000,
        &["too sparse"],
    );
    assert_problem(|s| s.variables[1].name = "arm.x[1]".into(), &["used twice"]);
    assert_problem(
        |s| s.variables[1].name = "arm x".into(),
        &["arm x", "structured"],
    );
    assert_problem(
        |s| s.variables[1].name = "arm".into(),
        &["\"arm\"", "prefix"],
    );
    assert_problem(
        |s| s.variables[0].causality = C::Parameter,
        &["arm.x[1]", "not allowed"],
    );
    assert_problem(
        |s| {
            s.variables.push(
                Variable::new("flag", 40, ScalarType::Boolean, C::Input, V::Continuous)
                    .start(Start::Boolean(false)),
            )
        },
        &["flag", "Boolean", "continuous"],
    );
    assert_problem(
        |s| s.variables[0].initial = Some(Initial::Exact),
        &["arm.x[1]", "initial"],
    );
    assert_problem(
        |s| s.variables[6].initial = None,
        &["force[1]", "initial must be given"],
    );
    assert_problem(
        |s| s.variables[0].start = None,
        &["arm.x[1]", "start value is required"],
    );
    assert_problem(
        |s| s.variables[6].start = Some(Start::Real(1.0)),
        &["force[1]", "not allowed"],
    );
    assert_problem(
        |s| s.variables[3].start = Some(Start::Real(1.0)),
        &["solver.iterations", "start of type Real"],
    );
    assert_problem(
        |s| s.variables[3].start = Some(Start::Integer(0)),
        &["outside"],
    );
    assert_problem(|s| s.variables[3].min = Some(1.5), &["not an fmi2Integer"]);
    assert_problem(|s| s.variables[3].max = Some(0.0), &["min 1 > max 0"]);
    assert_problem(|s| s.variables[9].min = Some(f64::NAN), &["not finite"]);
    assert_problem(
        |s| s.variables[0].unit = Some("furlong".into()),
        &["furlong", "not defined"],
    );
    assert_problem(
        |s| s.variables[4].unit = Some("m".into()),
        &["gravity.on", "no unit"],
    );
    assert_problem(|s| s.variables[5].min = Some(0.0), &["label", "no min/max"]);
    assert_problem(
        |s| s.variables[2].declared_type = None,
        &["needs a declaredType"],
    );
    assert_problem(
        |s| s.variables[2].start = Some(Start::Enumeration(3)),
        &["3 is not an item value"],
    );
    assert_problem(
        |s| s.variables[2].declared_type = Some("Nope".into()),
        &["\"Nope\" is not defined"],
    );
    assert_problem(
        |s| s.enumerations[0].items[1].value = 1,
        &["EnvironmentKind", "value 1 twice"],
    );
    assert_problem(
        |s| s.units.push(s.units[0].clone()),
        &["unit \"m\" is defined twice"],
    );
    assert_problem(
        |s| s.log_categories.push(s.log_categories[0].clone()),
        &["log category", "twice"],
    );
    assert_problem(
        |s| s.default_experiment.as_mut().unwrap().step_size = 0.0,
        &["DefaultExperiment"],
    );
    assert_problem(
        |s| s.capabilities.can_get_and_set_fmu_state = false,
        &["canSerializeFMUstate requires canGetAndSetFMUstate"],
    );
    assert_problem(
        |s| {
            s.structure.outputs.pop();
        },
        &["Outputs must list every output"],
    );
    assert_problem(
        |s| {
            s.structure.initial_unknowns.pop();
        },
        &["InitialUnknowns must list"],
    );
    assert_problem(
        |s| s.structure.outputs[0].dependencies = Some(vec![0, 10]),
        &["force[1] cannot depend on env.kind"],
    );
    assert_problem(
        |s| s.structure.outputs[0].dependencies = Some(vec![1, 0]),
        &["not strictly ascending"],
    );
    assert_problem(
        |s| s.structure.outputs[0].kinds = Some(vec![DependencyKind::Dependent]),
        &["1 dependenciesKind for 2 dependencies"],
    );
    assert_problem(
        |s| s.structure.initial_unknowns[0].kinds = Some(vec![DependencyKind::Fixed; 3]),
        &["dependenciesKind fixed is not allowed"],
    );
    assert_problem(
        |s| s.structure.initial_unknowns[0].dependencies = Some(vec![0, 20]),
        &["force[1] cannot depend on force[1]"],
    );
}

#[test]
fn the_readme_table_has_one_row_per_array() {
    let md = ModelDescription::new(sample()).unwrap();
    let t = markdown::variable_table(&md);
    let rows: Vec<&str> = t.lines().skip(2).collect();
    // arm.x[1..2] and force[1..3] are arrays; the other five variables scalars.
    assert_eq!(rows.len(), 7, "{t}");
    assert!(
        t.contains("| `arm.x[i]` | 0–1 | input | continuous | m | 0 | input arm.x[1] |"),
        "{t}"
    );
    assert!(
        t.contains("| `force[i]` | 20–22 | output | continuous | N |  |  |"),
        "{t}"
    );
    assert!(
        t.contains("| `label` | 13 | parameter | fixed |  | a & b |  |"),
        "{t}"
    );
    assert!(
        t.contains(
            "| `env.kind` | 10 | parameter | fixed |  | 2 | environment <kind> & \"model\" |"
        ),
        "{t}"
    );
}
