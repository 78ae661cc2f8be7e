//! A structure written as an `.ssp` archive reads back equal, and the reader accepts what
//! other tools write (any prefixes, inline parameter values) and refuses what it cannot run,
//! naming it.

use std::path::PathBuf;
use teleop_ssp::read::structure;
use teleop_ssp::*;

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("teleop-ssp-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn sample() -> SystemStructure {
    let k = |name: &str, kind| Connector {
        name: name.into(),
        kind,
        ty: ConnectorType::Real,
    };
    SystemStructure {
        name: "a & b <system>".into(),
        description: "a test system".into(),
        system_name: "root".into(),
        components: vec![
            Component {
                name: "plant".into(),
                source: "resources/plant.fmu".into(),
                connectors: vec![
                    k("y[1]", ConnectorKind::Output),
                    k("u[1]", ConnectorKind::Input),
                ],
                parameters: Some(ParameterSet {
                    name: "scenario".into(),
                    parameters: vec![
                        Parameter {
                            name: "m".into(),
                            value: ParameterValue::Real(0.1 + 0.2),
                        },
                        Parameter {
                            name: "n".into(),
                            value: ParameterValue::Integer(-3),
                        },
                        Parameter {
                            name: "on".into(),
                            value: ParameterValue::Boolean(false),
                        },
                        Parameter {
                            name: "s".into(),
                            value: ParameterValue::String("\"quoted\" & <tagged>".into()),
                        },
                    ],
                }),
            },
            Component {
                name: "controller".into(),
                source: "resources/controller.fmu".into(),
                connectors: vec![
                    k("u[1]", ConnectorKind::Input),
                    k("y[1]", ConnectorKind::Output),
                ],
                parameters: None,
            },
        ],
        connections: vec![
            ConnectionGroup {
                comment: "plant first".into(),
                connections: vec![Connection {
                    start_element: "plant".into(),
                    start_connector: "y[1]".into(),
                    end_element: "controller".into(),
                    end_connector: "u[1]".into(),
                }],
            },
            ConnectionGroup {
                comment: "then the controller".into(),
                connections: vec![Connection {
                    start_element: "controller".into(),
                    start_connector: "y[1]".into(),
                    end_element: "plant".into(),
                    end_connector: "u[1]".into(),
                }],
            },
        ],
        default_experiment: Some(DefaultExperiment {
            start_time: 0.0,
            stop_time: 10.0,
            step_size: 1e-3,
        }),
    }
}

#[test]
fn a_written_package_reads_back_equal_and_is_deterministic() {
    let dir = scratch("round");
    let fmu = dir.join("x.fmu");
    std::fs::write(&fmu, b"not really an fmu").unwrap();
    let s = sample();
    let (a, b) = (dir.join("a.ssp"), dir.join("b.ssp"));
    write::write_package(&a, &s, |_| fmu.clone()).unwrap();
    write::write_package(&b, &s, |_| fmu.clone()).unwrap();
    assert_eq!(std::fs::read(&a).unwrap(), std::fs::read(&b).unwrap());
    let p = Package::open(&a).unwrap();
    let r = &p.structure;
    assert_eq!(r.name, s.name);
    assert_eq!(r.components, s.components);
    assert_eq!(
        r.all_connections().collect::<Vec<_>>(),
        s.all_connections().collect::<Vec<_>>()
    );
    assert_eq!(r.default_experiment, s.default_experiment);
    // The real survives exactly (shortest round-trip formatting).
    match &r.components[0].parameters.as_ref().unwrap().parameters[0].value {
        ParameterValue::Real(v) => assert_eq!(v.to_bits(), (0.1f64 + 0.2).to_bits()),
        v => panic!("{v:?}"),
    }
    assert_eq!(p.file("resources/plant.fmu").unwrap(), b"not really an fmu");
    // The connection comments are in the document, in order.
    let ssd = write::ssd_text(&s).unwrap();
    let (i, j) = (
        ssd.find("plant first").unwrap(),
        ssd.find("then the").unwrap(),
    );
    assert!(i < j && ssd[i..j].contains("startElement=\"plant\""));
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn other_prefixes_and_inline_parameter_values_are_read() {
    let text = r#"<?xml version="1.0"?>
<a:SystemStructureDescription xmlns:a="http://ssp-standard.org/SSP1/SystemStructureDescription"
  xmlns:b="http://ssp-standard.org/SSP1/SystemStructureCommon"
  xmlns:c="http://ssp-standard.org/SSP1/SystemStructureParameterValues" version="1.0" name="n">
 <a:System name="s"><a:Elements>
  <a:Component name="p" source="p.fmu">
   <a:Connectors><a:Connector name="u" kind="input"/></a:Connectors>
   <a:ParameterBindings><a:ParameterBinding><a:ParameterValues>
     <c:ParameterSet version="1.0" name="set"><c:Parameters>
       <c:Parameter name="k"><c:Integer value="7"/></c:Parameter>
     </c:Parameters></c:ParameterSet>
   </a:ParameterValues></a:ParameterBinding></a:ParameterBindings>
  </a:Component></a:Elements></a:System>
</a:SystemStructureDescription>"#;
    let s = structure(text, |_| unreachable!()).unwrap();
    let c = &s.components[0];
    assert_eq!(c.connectors[0].ty, ConnectorType::Real, "untyped is Real");
    assert_eq!(
        c.parameters.as_ref().unwrap().parameters[0].value,
        ParameterValue::Integer(7)
    );
    assert_eq!(s.default_experiment, None);
}

#[test]
fn what_cannot_run_is_refused_naming_it() {
    let base = write::ssd_text(&sample()).unwrap();
    let cases = [
        (
            "<ssd:Connection startElement=\"plant\" startConnector=\"y[1]\" endElement=\"controller\" endConnector=\"u[1]\"/>",
            "<ssd:Connection startElement=\"plant\" startConnector=\"y[1]\" endElement=\"controller\" endConnector=\"u[1]\"><ssc:LinearTransformation factor=\"2\"/></ssd:Connection>",
            "transformations",
        ),
        (
            "version=\"1.0\" name=\"a",
            "version=\"2.0\" name=\"a",
            "version \"2.0\"",
        ),
        ("stopTime=\"10.0\"", "stopTime=\"ten\"", "stopTime"),
        (
            "<osp:FixedStepAlgorithm baseStepSize=\"0.001\"/>",
            "",
            "baseStepSize",
        ),
    ];
    for (from, to, needle) in cases {
        assert!(base.contains(from), "{from}");
        let text = base.replace(from, to);
        let e = structure(&text, |_| {
            Ok(write::ssv_text(sample().components[0].parameters.as_ref().unwrap()).unwrap())
        })
        .unwrap_err()
        .to_string();
        assert!(e.contains(needle), "{needle}: {e}");
    }
    // An unsupported parameter type in a .ssv.
    let e = structure(&base, |_| {
        Ok("<ssv:ParameterSet xmlns:ssv=\"http://ssp-standard.org/SSP1/SystemStructureParameterValues\" version=\"1.0\" name=\"x\"><ssv:Parameters><ssv:Parameter name=\"b\"><ssv:Binary value=\"00\"/></ssv:Parameter></ssv:Parameters></ssv:ParameterSet>".into())
    })
    .unwrap_err()
    .to_string();
    assert!(e.contains("parameter b") && e.contains("Binary"), "{e}");
    // Non-finite values and impossible comments are refused when writing.
    let mut s = sample();
    s.default_experiment.as_mut().unwrap().stop_time = f64::NAN;
    assert!(write::ssd_text(&s).is_err());
    let mut s = sample();
    s.connections[0].comment = "a -- b".into();
    assert!(write::ssd_text(&s).unwrap_err().to_string().contains("--"));
}
