//! The controller's `modelDescription.xml` read back by two independent readers: `fmi-schema`
//! (hard-xml) and a small tree built with quick-xml, checked against the variable table, the
//! brief's flags and units, and the FMI 2.0 XSD's element order.

use controller_fmu::structure::{
    initial_dependencies, output_dependencies, output_dependency_kinds,
};
use fmi_schema::fmi2::{Causality as SCausality, Fmi2ModelDescription, ScalarVariableElement};
use fmi_schema::fmi2::{Initial as SInitial, Variability as SVariability};
use modeldesc::{
    Causality, DependencyKind, Initial, ScalarType as ScalarKind, Start as StartValue, Variability,
    Variable,
};
use quick_xml::events::{BytesStart, Event};
use std::collections::HashMap;
use std::str::FromStr;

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

fn xml() -> String {
    controller_fmu::description().xml().to_owned()
}

fn variables() -> &'static [Variable] {
    controller_fmu::description().variables()
}

/// Checks that `names` follow `order` (an XSD `sequence` of optional, non-repeated elements).
fn assert_sequence(names: &[&str], order: &[&str]) {
    let ranks: Vec<usize> = names
        .iter()
        .map(|n| {
            order
                .iter()
                .position(|o| o == n)
                .unwrap_or_else(|| panic!("unexpected element {n}"))
        })
        .collect();
    assert!(
        ranks.windows(2).all(|w| w[0] < w[1]),
        "{names:?} is not in the order {order:?}"
    );
}

#[test]
fn element_order_follows_the_fmi2_xsd() {
    let root = tree(&xml());
    assert_eq!(root.name, "fmiModelDescription");
    let names: Vec<&str> = root.children.iter().map(|c| c.name.as_str()).collect();
    // fmi2ModelDescription.xsd, sequence of fmiModelDescription.
    assert_sequence(
        &names,
        &[
            "ModelExchange",
            "CoSimulation",
            "UnitDefinitions",
            "TypeDefinitions",
            "LogCategories",
            "DefaultExperiment",
            "VendorAnnotations",
            "ModelVariables",
            "ModelStructure",
        ],
    );
    assert_eq!(
        names,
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
    let names: Vec<&str> = structure.children.iter().map(|c| c.name.as_str()).collect();
    assert_sequence(&names, &["Outputs", "Derivatives", "InitialUnknowns"]);
    assert_eq!(
        names,
        ["Outputs", "InitialUnknowns"],
        "no empty Derivatives"
    );
    for sv in &root.child("ModelVariables").unwrap().children {
        assert_eq!(sv.name, "ScalarVariable");
        assert_eq!(sv.children.len(), 1, "exactly one type element");
        assert!(["Real", "Boolean", "Enumeration"].contains(&sv.children[0].name.as_str()));
    }
    for u in &root.child("UnitDefinitions").unwrap().children {
        assert_eq!(u.name, "Unit");
        let names: Vec<&str> = u.children.iter().map(|c| c.name.as_str()).collect();
        assert_eq!(names, ["BaseUnit"]);
    }
}

#[test]
fn fmi_schema_reads_identity_capabilities_and_experiment() {
    let md = Fmi2ModelDescription::from_str(&xml()).expect("fmi-schema parses the XML");
    assert_eq!(md.fmi_version, "2.0");
    assert_eq!(md.model_name, "DobTeleoperationController");
    assert_eq!(md.guid, controller_fmu::description().guid());
    assert_eq!(md.variable_naming_convention.as_deref(), Some("structured"));
    assert_eq!(md.generation_tool.as_deref(), Some("teleop modeldesc"));
    assert_eq!(md.number_of_event_indicators, Some(0));
    assert!(md.generation_date_and_time.is_none(), "deterministic text");
    assert!(md.model_exchange.is_none());
    let cs = md.co_simulation.expect("CoSimulation");
    // The brief's flag list, typed in independently of CAPABILITIES.
    assert_eq!(cs.model_identifier, "dob_teleop");
    assert_eq!(cs.needs_execution_tool, Some(false));
    assert_eq!(cs.can_handle_variable_communication_step_size, Some(true));
    assert_eq!(cs.can_interpolate_inputs, Some(false));
    assert_eq!(cs.max_output_derivative_order, Some(0));
    assert_eq!(cs.can_run_asynchronuously, Some(false));
    assert_eq!(cs.can_be_instantiated_only_once_per_process, Some(false));
    assert_eq!(cs.can_not_use_memory_management_functions, Some(true));
    assert_eq!(cs.can_get_and_set_fmu_state, Some(true));
    assert_eq!(cs.can_serialize_fmu_state, Some(true));
    assert_eq!(cs.provides_directional_derivative, Some(true));
    let e = md.default_experiment.expect("DefaultExperiment");
    assert_eq!(
        (e.start_time, e.stop_time, e.step_size),
        (Some(0.0), Some(10.0), Some(1e-3))
    );
    let cats: Vec<&str> = md
        .log_categories
        .as_ref()
        .unwrap()
        .categories
        .iter()
        .map(|c| c.name.as_str())
        .collect();
    assert_eq!(
        cats,
        [
            "logEvents",
            "logStatusWarning",
            "logStatusError",
            "logStatusDiscard",
            "logAll",
            "logCalls"
        ]
    );
    assert!(
        md.log_categories
            .unwrap()
            .categories
            .iter()
            .all(|c| c.description.as_deref().is_some_and(|d| !d.is_empty()))
    );
}

#[test]
fn units_have_the_si_exponents() {
    let md = Fmi2ModelDescription::from_str(&xml()).unwrap();
    let units = md.unit_definitions.unwrap().units;
    let exps = |name: &str| {
        let b = units
            .iter()
            .find(|u| u.name == name)
            .unwrap_or_else(|| panic!("unit {name} defined"))
            .base_unit
            .as_ref()
            .unwrap();
        assert!(b.a.is_none() && b.k.is_none() && b.mol.is_none() && b.cd.is_none());
        assert!(b.factor.is_none() && b.offset.is_none());
        [b.kg, b.m, b.s, b.rad].map(|e| e.unwrap_or(0))
    };
    // [kg, m, s, rad] by dimensional analysis: N = kg m / s², N·m = kg m² / s², Hz = 1/s.
    for (name, expect) in [
        ("rad", [0, 0, 0, 1]),
        ("rad/s", [0, 0, -1, 1]),
        ("m", [0, 1, 0, 0]),
        ("m/s", [0, 1, -1, 0]),
        ("m/s2", [0, 1, -2, 0]),
        ("N", [1, 1, -2, 0]),
        ("N.m", [1, 2, -2, 0]),
        ("kg", [1, 0, 0, 0]),
        ("1/kg", [-1, 0, 0, 0]),
        ("Hz", [0, 0, -1, 0]),
        ("1/s", [0, 0, -1, 0]),
        ("1/s2", [0, 0, -2, 0]),
        ("s", [0, 0, 1, 0]),
        ("1", [0, 0, 0, 0]),
    ] {
        assert_eq!(exps(name), expect, "{name}");
    }
    assert_eq!(units.len(), 14);
}

fn causality(c: Causality) -> SCausality {
    match c {
        Causality::Parameter => SCausality::Parameter,
        Causality::CalculatedParameter => SCausality::CalculatedParameter,
        Causality::Input => SCausality::Input,
        Causality::Output => SCausality::Output,
        Causality::Local => SCausality::Local,
        Causality::Independent => SCausality::Independent,
    }
}

fn variability(v: Variability) -> SVariability {
    match v {
        Variability::Fixed => SVariability::Fixed,
        Variability::Tunable => SVariability::Tunable,
        Variability::Continuous => SVariability::Continuous,
        Variability::Constant => SVariability::Constant,
        Variability::Discrete => SVariability::Discrete,
    }
}

#[test]
fn variables_round_trip_through_fmi_schema() {
    let md = Fmi2ModelDescription::from_str(&xml()).unwrap();
    let vars = variables();
    assert_eq!(md.model_variables.variables.len(), vars.len());
    for (sv, v) in md.model_variables.variables.iter().zip(vars) {
        assert_eq!(sv.name, v.name);
        assert_eq!(sv.value_reference, v.value_reference, "{}", v.name);
        assert_eq!(sv.causality, causality(v.causality), "{}", v.name);
        assert_eq!(
            sv.variability,
            Some(variability(v.variability)),
            "{}",
            v.name
        );
        let initial = v.initial.map(|i| match i {
            Initial::Exact => SInitial::Exact,
            Initial::Calculated => SInitial::Calculated,
            Initial::Approx => SInitial::Approx,
        });
        assert_eq!(sv.initial, initial, "{}", v.name);
        assert_eq!(sv.description.as_deref(), Some(v.description.as_str()));
        match (&sv.elem, v.kind, v.start.clone()) {
            (ScalarVariableElement::Real(r), ScalarKind::Real, start) => {
                // Shortest round-trip decimal: the f64 comes back bit for bit.
                let expect = match start {
                    Some(StartValue::Real(s)) => Some(s),
                    None => None,
                    Some(other) => panic!("{}: {other:?}", v.name),
                };
                assert_eq!(
                    r.start.map(f64::to_bits),
                    expect.map(f64::to_bits),
                    "{}",
                    v.name
                );
            }
            (ScalarVariableElement::Boolean(b), ScalarKind::Boolean, start) => {
                let expect = match start {
                    Some(StartValue::Boolean(s)) => Some(s),
                    None => None,
                    Some(other) => panic!("{}: {other:?}", v.name),
                };
                assert_eq!(b.start, expect, "{}", v.name);
            }
            // fmi-schema 0.8 keeps no attributes of <Enumeration>: read them with quick-xml.
            (ScalarVariableElement::Enumeration, ScalarKind::Enumeration, start) => {
                let root = tree(&xml());
                let sv = root
                    .child("ModelVariables")
                    .unwrap()
                    .children
                    .iter()
                    .find(|e| e.attr("name") == Some(v.name.as_str()))
                    .unwrap();
                let e = &sv.children[0];
                assert_eq!(e.attr("declaredType"), v.declared_type.as_deref());
                let Some(StartValue::Enumeration(s)) = start else {
                    panic!("{}: {start:?}", v.name)
                };
                assert_eq!(e.attr("start"), Some(s.to_string().as_str()), "{}", v.name);
            }
            (e, k, _) => panic!("{}: element {e:?} for kind {k:?}", v.name),
        }
    }
}

#[test]
fn real_attributes_units_and_bounds_are_written() {
    // fmi-schema 0.8 ignores unit/min/max on <Real>, so read them with quick-xml.
    let root = tree(&xml());
    let defined: Vec<&str> = root
        .child("UnitDefinitions")
        .unwrap()
        .children
        .iter()
        .map(|u| u.attr("name").unwrap())
        .collect();
    let svs = &root.child("ModelVariables").unwrap().children;
    for (sv, v) in svs.iter().zip(variables()) {
        let ty = &sv.children[0];
        assert_eq!(ty.attr("unit"), v.unit.as_deref(), "{}", v.name);
        if let Some(u) = v.unit.as_deref() {
            assert!(defined.contains(&u), "unit {u} of {} is defined", v.name);
        }
        let num = |k: &str| ty.attr(k).map(|s| s.parse::<f64>().unwrap());
        assert_eq!(num("min"), v.min, "{}", v.name);
        assert_eq!(num("max"), v.max, "{}", v.name);
    }
    let by = |name: &str| -> &Variable { controller_fmu::table::by_name(name).unwrap() };
    assert_eq!(by("master.tau[1]").unit.as_deref(), Some("N.m"));
    assert_eq!(by("slave.xdd[2]").unit.as_deref(), Some("m/s2"));
    assert_eq!(by("filter.forceCutoff").unit.as_deref(), Some("Hz"));
    assert_eq!(by("theorem.rateBound").unit.as_deref(), Some("1/s"));
    assert_eq!(by("singularityTolerance").unit.as_deref(), Some("1"));
    assert_eq!(by("slave.nominal.m2").min, Some(0.0));
    assert_eq!(by("filter.accelerationCutoff").min, Some(0.0));
}

#[test]
fn model_structure_round_trips_and_points_at_unknowns() {
    let md = Fmi2ModelDescription::from_str(&xml()).unwrap();
    let vars = variables();
    let at = |index: u32| -> &Variable { &vars[index as usize - 1] };
    let vrs =
        |indices: &[u32]| -> Vec<u32> { indices.iter().map(|&i| at(i).value_reference).collect() };

    let outputs = &md.model_structure.outputs.unknowns;
    let expected: Vec<u32> = (1..=vars.len() as u32)
        .filter(|&i| at(i).causality == Causality::Output)
        .collect();
    assert_eq!(
        outputs.iter().map(|u| u.index).collect::<Vec<_>>(),
        expected
    );
    for u in outputs {
        let v = at(u.index);
        assert_eq!(
            vrs(&u.dependencies),
            output_dependencies(v.value_reference).unwrap(),
            "{}",
            v.name
        );
        assert!(u.dependencies.windows(2).all(|w| w[0] < w[1]), "ascending");
        assert!(
            u.dependencies
                .iter()
                .all(|&d| at(d).causality == Causality::Input),
            "{}: outputs depend on inputs only (no states exposed)",
            v.name
        );
        let kinds: Vec<String> = u.dependencies_kind.iter().map(|k| k.to_string()).collect();
        let expect: Vec<String> = output_dependency_kinds(v.value_reference)
            .unwrap()
            .iter()
            .map(|k: &DependencyKind| k.as_str().to_string())
            .collect();
        assert_eq!(kinds, expect, "{}", v.name);
    }
    assert!(md.model_structure.derivatives.unknowns.is_empty());

    let initial = &md.model_structure.initial_unknowns.unknowns;
    let indices: Vec<u32> = initial.iter().map(|u| u.index).collect();
    assert!(indices.windows(2).all(|w| w[0] < w[1]), "ascending index");
    // FMI 2.0 for CS: outputs with initial calculated/approx and all calculated parameters.
    let expected: Vec<u32> = (1..=vars.len() as u32)
        .filter(|&i| {
            matches!(
                at(i).causality,
                Causality::Output | Causality::CalculatedParameter
            )
        })
        .collect();
    assert_eq!(indices, expected);
    for u in initial {
        let v = at(u.index);
        assert_eq!(
            vrs(&u.dependencies),
            initial_dependencies(v.value_reference).unwrap(),
            "{}",
            v.name
        );
        // The knowns of initialization: inputs and parameters with initial = exact.
        for &d in &u.dependencies {
            let k = at(d);
            assert!(
                k.causality == Causality::Input || k.initial == Some(Initial::Exact),
                "{} on {}",
                v.name,
                k.name
            );
        }
        assert!(u.dependencies_kind.is_empty());
    }
}

#[test]
fn disturbance_estimates_write_an_explicitly_empty_dependency_list() {
    // `dependencies=""` (depends on nothing) differs from an absent attribute (on everything).
    let root = tree(&xml());
    let structure = root.child("ModelStructure").unwrap();
    let vars = variables();
    for list in ["Outputs", "InitialUnknowns"] {
        for u in &structure.child(list).unwrap().children {
            let index: usize = u.attr("index").unwrap().parse().unwrap();
            let deps = u.attr("dependencies");
            assert!(deps.is_some(), "{list}: true lists everywhere");
            if vars[index - 1].name.contains("dHat") {
                assert_eq!(deps, Some(""), "{}", vars[index - 1].name);
            }
        }
    }
}

#[test]
fn guid_is_the_hash_of_the_canonical_text_and_changes_with_it() {
    let md = controller_fmu::description();
    let canonical = md.canonical_xml();
    assert!(canonical.contains("guid=\"\""));
    // The GUID, recomputed here from the published rule: the first 16 bytes of SHA-256 of the
    // canonical text, lower-case hex in 8-4-4-4-12 groups (`tests/python` checks the packaged
    // FMU with Python's hashlib as well).
    use sha2::Digest;
    let d = sha2::Sha256::digest(canonical.as_bytes());
    let h: String = d.iter().take(16).map(|b| format!("{b:02x}")).collect();
    let expected = format!(
        "{{{}-{}-{}-{}-{}}}",
        &h[..8],
        &h[8..12],
        &h[12..16],
        &h[16..20],
        &h[20..]
    );
    assert_eq!(md.guid(), expected);
    assert_eq!(
        md.xml(),
        canonical.replacen("guid=\"\"", &format!("guid=\"{expected}\""), 1)
    );
    // Any change of a variable changes the GUID: one start value, one unit, one name.
    for (from, to) in [
        ("start=\"20\"", "start=\"21\""),
        ("unit=\"N.m\"", "unit=\"N\""),
        ("name=\"gains.gamma\"", "name=\"gains.gamma2\""),
    ] {
        assert!(canonical.contains(from), "{from}");
        let altered = canonical.replacen(from, to, 1);
        assert_ne!(modeldesc::guid_of(&altered), md.guid(), "{from} -> {to}");
    }
}

#[test]
fn write_model_description_writes_the_same_text() {
    let dir = std::env::temp_dir().join(format!("modeldesc-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("modelDescription.xml");
    controller_fmu::description().write(&path).unwrap();
    assert_eq!(std::fs::read_to_string(&path).unwrap(), xml());
    std::fs::remove_dir_all(&dir).unwrap();
}

/// The three-link FMU's description, read back by both readers: identity and flags, every
/// variable (name, value reference, causality, variability, start bits, unit, bounds), the
/// units it adds with their SI exponents, and `<ModelStructure>` pointing at its outputs.
#[test]
fn three_link_description_reads_back_through_both_readers() {
    let desc = controller_fmu::description_of("three_link").unwrap();
    let text = desc.xml();
    let md = Fmi2ModelDescription::from_str(text).expect("fmi-schema parses the XML");
    assert_eq!(md.model_name, "DobTeleoperationController3Link");
    assert_eq!(md.guid, desc.guid());
    assert_ne!(md.guid, controller_fmu::description().guid());
    assert_eq!(md.variable_naming_convention.as_deref(), Some("structured"));
    let cs = md.co_simulation.as_ref().expect("CoSimulation");
    assert_eq!(cs.model_identifier, desc.model_identifier());
    assert_eq!(cs.can_get_and_set_fmu_state, Some(true));
    assert_eq!(cs.can_serialize_fmu_state, Some(true));
    assert_eq!(cs.provides_directional_derivative, Some(true));
    let vars = desc.variables();
    assert_eq!(md.model_variables.variables.len(), vars.len());
    for (sv, v) in md.model_variables.variables.iter().zip(vars) {
        assert_eq!(sv.name, v.name);
        assert_eq!(sv.value_reference, v.value_reference, "{}", v.name);
        assert_eq!(sv.causality, causality(v.causality), "{}", v.name);
        assert_eq!(
            sv.variability,
            Some(variability(v.variability)),
            "{}",
            v.name
        );
        if let (ScalarVariableElement::Real(r), Some(StartValue::Real(s))) = (&sv.elem, &v.start) {
            assert_eq!(r.start.map(f64::to_bits), Some(s.to_bits()), "{}", v.name);
        }
    }
    let root = tree(text);
    let defined: Vec<&str> = root
        .child("UnitDefinitions")
        .unwrap()
        .children
        .iter()
        .map(|u| u.attr("name").unwrap())
        .collect();
    for (sv, v) in root
        .child("ModelVariables")
        .unwrap()
        .children
        .iter()
        .zip(vars)
    {
        let ty = &sv.children[0];
        assert_eq!(ty.attr("unit"), v.unit.as_deref(), "{}", v.name);
        if let Some(u) = v.unit.as_deref() {
            assert!(defined.contains(&u), "unit {u} of {} is defined", v.name);
        }
        let num = |k: &str| ty.attr(k).map(|s| s.parse::<f64>().unwrap());
        assert_eq!(num("min"), v.min, "{}", v.name);
    }
    // [kg, m, s, rad] by dimensional analysis of the entries coupling m and rad axes.
    let units = md.unit_definitions.unwrap().units;
    for (name, expect) in [
        ("rad/s2", [0, 0, -2, 1]),
        ("kg.m2", [1, 2, 0, 0]),
        ("1/(m.s)", [0, -1, -1, 0]),
        ("1/(m.s2)", [0, -1, -2, 0]),
        ("1/(kg.m)", [-1, -1, 0, 0]),
        ("1/(kg.m2)", [-1, -2, 0, 0]),
    ] {
        let b = units
            .iter()
            .find(|u| u.name == name)
            .unwrap_or_else(|| panic!("unit {name} defined"))
            .base_unit
            .as_ref()
            .unwrap();
        assert_eq!(
            [b.kg, b.m, b.s, b.rad].map(|e| e.unwrap_or(0)),
            expect,
            "{name}"
        );
    }
    assert_eq!(units.len(), 14 + 6);
    // Outputs: one entry per output, in order; indices are 1-based positions of inputs.
    let outputs: Vec<usize> = vars
        .iter()
        .enumerate()
        .filter(|(_, v)| v.causality == Causality::Output)
        .map(|(k, _)| k + 1)
        .collect();
    let structure = md.model_structure;
    let listed: Vec<usize> = structure
        .outputs
        .unknowns
        .iter()
        .map(|u| u.index as usize)
        .collect();
    assert_eq!(listed, outputs);
    assert_eq!(listed.len(), 27);
}
