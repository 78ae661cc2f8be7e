//! The system structure of every scenario is valid SSP 1.0: `SystemStructure.ssd` against
//! fmpy's `SystemStructureDescription.xsd`, each `.ssv` against
//! `SystemStructureParameterValues.xsd` (lxml in the project's `.venv`, which `scripts/test`
//! creates before the Rust tests), and consistent: every connection joins a declared output to
//! a declared input, every controller input is fed, the sensors are listed before the commands.

use std::path::{Path, PathBuf};
use std::process::Command;
use teleop_sim::closed_loop::Actuation;
use teleop_sim::family::TwoLink;
use teleop_sim::scenario::Scenario;
use teleop_ssp::{ConnectorKind, Parameter, ParameterValue, SystemStructure};
use teleop_system::system::{
    CONTROLLER, MASTER, SLAVE, SiteParameters, connections, system_structure,
};

fn workspace() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn scenario(file: &str, edits: &[(&str, &str)]) -> Scenario<2, TwoLink> {
    let mut text = std::fs::read_to_string(workspace().join("scenarios").join(file)).unwrap();
    for (from, to) in edits {
        assert!(text.contains(from), "{file}: {from}");
        text = text.replacen(from, to, 1);
    }
    Scenario::<2, TwoLink>::parse(&text).unwrap_or_else(|e| panic!("{file}: {e}"))
}

/// Stand-in site values of every parameter type the `.ssv` schema has to accept.
fn sites() -> SiteParameters {
    let p = |name: &str, value| Parameter {
        name: name.into(),
        value,
    };
    SiteParameters {
        master: vec![
            p("arm.m1", ParameterValue::Real(2.3)),
            p("hand.enabled", ParameterValue::Boolean(true)),
        ],
        slave: vec![
            p("environment.kind", ParameterValue::Integer(2)),
            p("label", ParameterValue::String("wall & <hand>".into())),
        ],
    }
}

const VALIDATE: &str = r#"
import os, sys
import fmpy.ssp
from lxml import etree
schema = os.path.join(os.path.dirname(fmpy.ssp.__file__), "schema")
ssd = etree.XMLSchema(etree.parse(os.path.join(schema, "SystemStructureDescription.xsd")))
ssv = etree.XMLSchema(etree.parse(os.path.join(schema, "SystemStructureParameterValues.xsd")))
for path in sys.argv[1:]:
    doc = etree.parse(path)
    (ssd if path.endswith(".ssd") else ssv).assertValid(doc)
    print("valid", path)
"#;

/// Writes the documents under `dir` and validates them with fmpy's XSDs.
fn validate(s: &SystemStructure, dir: &Path) -> usize {
    std::fs::create_dir_all(dir.join("resources")).unwrap();
    let mut paths = Vec::new();
    for (name, text) in teleop_ssp::write::documents(s).unwrap() {
        let path = dir.join(&name);
        std::fs::write(&path, text).unwrap();
        paths.push(path);
    }
    let python = workspace().join(".venv/bin/python");
    assert!(
        python.is_file(),
        "{} is missing: scripts/test creates it (pinned fmpy and lxml)",
        python.display()
    );
    let out = Command::new(python)
        .arg("-c")
        .arg(VALIDATE)
        .args(&paths)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "XSD validation failed:\n{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    let valid = String::from_utf8_lossy(&out.stdout)
        .matches("valid ")
        .count();
    assert_eq!(valid, paths.len());
    valid
}

/// Every connection from a declared output to a declared input; each controller input and
/// each site command fed exactly once; the 24 sensors first, then the 4 commands.
fn check_consistent(s: &SystemStructure, command: &str) {
    let kind = |element: &str, connector: &str| {
        s.component(element)
            .unwrap_or_else(|| panic!("no component {element}"))
            .connectors
            .iter()
            .find(|k| k.name == connector)
            .unwrap_or_else(|| panic!("{element} declares no {connector}"))
            .kind
    };
    let all: Vec<_> = s.all_connections().collect();
    assert_eq!(all.len(), 24 + 4);
    for c in &all {
        assert_eq!(
            kind(&c.start_element, &c.start_connector),
            ConnectorKind::Output
        );
        assert_eq!(kind(&c.end_element, &c.end_connector), ConnectorKind::Input);
    }
    assert!(all[..24].iter().all(|c| c.end_element == CONTROLLER));
    assert!(all[24..].iter().all(|c| c.start_element == CONTROLLER));
    for comp in &s.components {
        for k in comp
            .connectors
            .iter()
            .filter(|k| k.kind == ConnectorKind::Input)
        {
            let feeds = all
                .iter()
                .filter(|c| c.end_element == comp.name && c.end_connector == k.name)
                .count();
            assert_eq!(feeds, 1, "{}.{} fed {feeds} times", comp.name, k.name);
        }
    }
    // The sites' command inputs are the actuation's, and a controller output of that side
    // drives each (the side prefix and the name match).
    for c in &all[24..] {
        assert!(c.end_connector.starts_with(&format!("{command}[")));
        assert_eq!(
            c.start_connector,
            format!("{}.{}", c.end_element, c.end_connector)
        );
    }
    for c in &all[..24] {
        assert_eq!(
            c.end_connector,
            format!("{}.{}", c.start_element, c.start_connector)
        );
        assert!([MASTER, SLAVE].contains(&c.start_element.as_str()));
    }
}

#[test]
fn every_scenario_gives_a_valid_consistent_system_structure() {
    let dir = std::env::temp_dir().join(format!("teleop-system-ssp-{}", std::process::id()));
    let zoh = ("form = \"digital\"", "form = \"zoh_state\"");
    let torque = ("actuation = \"cartesian\"", "actuation = \"joint_torque\"");
    type Edits<'a> = Vec<(&'a str, &'a str)>;
    let cases: Vec<(&str, Edits, &str, [&str; 2])> = vec![
        ("paper.toml", vec![], "f", ["master_site", "slave_site"]),
        (
            "paper-no-dob.toml",
            vec![],
            "f",
            ["master_site", "slave_site"],
        ),
        (
            "paper.toml",
            vec![torque],
            "tau",
            ["master_site", "slave_site"],
        ),
        (
            "contact-compliant.toml",
            vec![],
            "f",
            ["master_site", "slave_site"],
        ),
        (
            "contact-rigid.toml",
            vec![zoh],
            "f",
            ["master_site_rapier", "slave_site_rapier"],
        ),
        (
            "contact-rigid-no-dob.toml",
            vec![zoh, torque],
            "tau",
            ["master_site_rapier", "slave_site_rapier"],
        ),
    ];
    for (i, (file, edits, command, fmus)) in cases.iter().enumerate() {
        let sc = scenario(file, edits);
        let s = system_structure(&sc, &sites()).unwrap();
        check_consistent(&s, command);
        assert_eq!(
            s.component(MASTER).unwrap().source,
            format!("resources/{}.fmu", fmus[0])
        );
        assert_eq!(
            s.component(SLAVE).unwrap().source,
            format!("resources/{}.fmu", fmus[1])
        );
        let e = s.default_experiment.unwrap();
        assert_eq!(
            (e.stop_time, e.step_size),
            (sc.settings.duration, sc.settings.controller_period)
        );
        // The observer switch the paper's comparison turns on and off.
        let observer = s
            .component(CONTROLLER)
            .unwrap()
            .parameters
            .as_ref()
            .unwrap();
        let enabled = observer
            .parameters
            .iter()
            .find(|p| p.name == "observer.enabled")
            .unwrap();
        assert_eq!(
            enabled.value,
            ParameterValue::Boolean(!file.contains("no-dob")),
            "{file}"
        );
        // The SSD and three parameter sets.
        assert_eq!(validate(&s, &dir.join(i.to_string())), 4, "{file}");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn the_connections_follow_the_actuation() {
    for (actuation, cmd) in [(Actuation::Cartesian, "f"), (Actuation::JointTorque, "tau")] {
        let groups = connections(actuation);
        assert_eq!(groups.len(), 2);
        assert_eq!(groups[1].connections[3].end_connector, format!("{cmd}[2]"));
        assert_eq!(
            groups[1].connections[3].start_connector,
            format!("slave.{cmd}[2]")
        );
    }
}

#[test]
fn the_digital_filter_form_reaches_the_controller_parameter_set() {
    // contact-rigid samples at 1 kHz with 20 Hz filters in the digital form (its TOML says
    // `form = "digital"`); the controller FMU's `filter.form` Enumeration numbers its items
    // zoh_state = 1, digital = 2 (its variable table), and the period is the controller's 1 ms.
    let sc = scenario("contact-rigid.toml", &[]);
    let s = system_structure(&sc, &sites()).unwrap();
    let controller = s
        .components
        .iter()
        .find(|c| c.name == "controller")
        .expect("a controller component");
    let set = controller.parameters.as_ref().expect("its parameter set");
    let value = |name: &str| {
        set.parameters
            .iter()
            .find(|p| p.name == name)
            .unwrap_or_else(|| panic!("{name} not in the controller's parameter set"))
            .value
            .clone()
    };
    assert_eq!(value("filter.form"), ParameterValue::Integer(2));
    assert_eq!(value("filter.samplePeriod"), ParameterValue::Real(1e-3));
}

#[test]
fn the_validator_refuses_an_invalid_structure() {
    // The check above can fail: a connector kind outside the schema's enumeration is refused.
    let dir = std::env::temp_dir().join(format!("teleop-system-bad-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let s = system_structure(&scenario("paper.toml", &[]), &sites()).unwrap();
    let ssd =
        teleop_ssp::write::ssd_text(&s)
            .unwrap()
            .replacen("kind=\"input\"", "kind=\"sensor\"", 1);
    let path = dir.join("SystemStructure.ssd");
    std::fs::write(&path, ssd).unwrap();
    let out = Command::new(workspace().join(".venv/bin/python"))
        .arg("-c")
        .arg(VALIDATE)
        .arg(&path)
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("sensor"));
    std::fs::remove_dir_all(&dir).unwrap();
}
