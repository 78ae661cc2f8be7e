//! The fuzzer against a small C FMU written to the documented call-state table
//! (`tests/fixtures/reference_fmu.c`): built as is it must give no finding in a strict run (the
//! oracle has no false positives on a conforming FMU, whatever the state of the project's own
//! FMU), and each variant built with one planted defect must be found (every check can fail).

use fmi_fuzz::expect::Expectations;
use fmi_fuzz::supervisor::{self, RunOptions, RunReport};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::Command;

const XML: &str = r#"<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="FuzzReference" guid="{fmi-fuzz-reference-fmu}"
  numberOfEventIndicators="0">
  <CoSimulation modelIdentifier="fuzz_reference" canHandleVariableCommunicationStepSize="true"
    canGetAndSetFMUstate="true" canSerializeFMUstate="true" providesDirectionalDerivative="true"
    canNotUseMemoryManagementFunctions="true"/>
  <LogCategories>
    <Category name="logStatusError"/>
    <Category name="logStatusWarning"/>
    <Category name="logStatusDiscard"/>
    <Category name="logEvents"/>
    <Category name="logAll"/>
  </LogCategories>
  <ModelVariables>
    <ScalarVariable name="u" valueReference="0" causality="input" variability="continuous"><Real start="1"/></ScalarVariable>
    <ScalarVariable name="k" valueReference="1" causality="parameter" variability="fixed" initial="exact"><Real start="2"/></ScalarVariable>
    <ScalarVariable name="y" valueReference="2" causality="output" variability="continuous" initial="calculated"><Real/></ScalarVariable>
    <ScalarVariable name="x" valueReference="3" causality="local" variability="continuous" initial="exact"><Real start="0"/></ScalarVariable>
    <ScalarVariable name="n" valueReference="4" causality="output" variability="discrete" initial="calculated"><Integer/></ScalarVariable>
    <ScalarVariable name="enable" valueReference="5" causality="parameter" variability="tunable" initial="exact"><Boolean start="true"/></ScalarVariable>
    <ScalarVariable name="label" valueReference="6" causality="parameter" variability="fixed" initial="exact"><String start="reference"/></ScalarVariable>
  </ModelVariables>
  <ModelStructure><Outputs><Unknown index="3"/><Unknown index="5"/></Outputs></ModelStructure>
</fmiModelDescription>
"#;

/// Compiles the fixture with `-DDEFECT=<defect>` and packages it as `<dir>/ref<defect>.fmu`.
fn build(defect: u32, dir: &Path) -> PathBuf {
    let so = dir.join(format!("fuzz_reference{defect}.so"));
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/reference_fmu.c");
    let cc = std::env::var("CC").unwrap_or_else(|_| "cc".into());
    let out = Command::new(&cc)
        .args([
            "-shared",
            "-fPIC",
            "-O1",
            "-std=c99",
            "-D_POSIX_C_SOURCE=200809L",
            "-pthread",
        ])
        .arg(format!("-DDEFECT={defect}"))
        .arg("-o")
        .arg(&so)
        .arg(&src)
        .arg("-lm")
        .output()
        .unwrap_or_else(|e| panic!("running {cc}: {e}"));
    assert!(
        out.status.success(),
        "{cc}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let fmu = dir.join(format!("ref{defect}.fmu"));
    let mut zip = zip::ZipWriter::new(std::fs::File::create(&fmu).unwrap());
    let opts =
        zip::write::SimpleFileOptions::default().compression_method(zip::CompressionMethod::Stored);
    zip.start_file("modelDescription.xml", opts).unwrap();
    zip.write_all(XML.as_bytes()).unwrap();
    zip.start_file("binaries/linux64/fuzz_reference.so", opts)
        .unwrap();
    zip.write_all(&std::fs::read(&so).unwrap()).unwrap();
    zip.finish().unwrap();
    fmu
}

fn fuzz(fmu: &Path, out: &Path, calls: u64, watchdog: f64) -> RunReport {
    supervisor::run(&RunOptions {
        exe: PathBuf::from(env!("CARGO_BIN_EXE_fmi-fuzz")),
        fmu: fmu.to_path_buf(),
        seed: 1,
        calls: Some(calls),
        minutes: None,
        epoch_len: 5000,
        first_epoch: 0,
        keep_going: true,
        watchdog_secs: watchdog,
        out: out.to_path_buf(),
        minimize: false,
        expectations: Expectations::strict(),
    })
    .unwrap()
}

#[test]
fn a_conforming_fmu_gives_no_finding_and_is_covered() {
    let dir = fmi2_import::archive::TempDir::new("fmi-fuzz-reference").unwrap();
    let fmu = build(0, dir.path());
    let r = fuzz(&fmu, dir.path(), 20_000, 5.0);
    let found: Vec<String> = r.findings.values().map(|o| o.finding.to_string()).collect();
    assert!(
        found.is_empty(),
        "false positives on the reference FMU: {found:#?}"
    );
    assert_eq!(r.calls, 20_000);
    assert!(
        r.summary.uncalled().is_empty(),
        "{:?}",
        r.summary.uncalled()
    );
    // The run reached what the invariants are about (so "no finding" means something).
    for key in [
        "restored",
        "serialized",
        "deserialized:saved",
        "past-stop",
        "dd-aliased",
        "fmi2DoStep@done:fmi2OK",
        "fmi2Terminate@done:fmi2OK",
        "fmi2Instantiate:refused:empty or blank instanceName",
        "set:stale-state",
        "set:foreign-state",
        "free:stale-state",
    ] {
        assert!(r.features.contains(key), "never reached {key}");
    }
    assert!(
        r.features
            .iter()
            .any(|k| k.starts_with("reentry:fmi2GetReal:fmi2OK"))
    );
    // The other two checks of scripts/test pass on it as well.
    let f = fmi_fuzz::FmuFile::open(&fmu).unwrap();
    fmi_fuzz::cycles(&f, 200).unwrap();
    fmi_fuzz::threads::check(&f, 8, 100, 1).unwrap();
}

#[test]
fn every_planted_defect_is_found() {
    let dir = fmi2_import::archive::TempDir::new("fmi-fuzz-reference").unwrap();
    let cases: [(u32, &[&str], &str); 11] = [
        (
            1,
            &["illegal-call-status"],
            "illegal fmi2DoStep / fmi2GetReal answered fmi2OK",
        ),
        (2, &["log-missing"], "errors without a message"),
        (3, &["non-finite-output"], "NaN input accepted"),
        (
            4,
            &["invalid-state-accepted", "crash"],
            "stale FMU states pass a tag check",
        ),
        (5, &["step-past-stop-accepted"], "no stop-time check"),
        (
            6,
            &["invalid-instantiation-accepted"],
            "blank instance names accepted",
        ),
        (
            7,
            &["alias-mismatch"],
            "dvUnknown written before dvKnown is read",
        ),
        (8, &["hang"], "fmi2DoStep spins for huge steps"),
        (
            9,
            &["buffer-overrun"],
            "fmi2GetReal writes one value too many",
        ),
        (10, &["fatal"], "fmi2Fatal for unknown Boolean references"),
        (
            11,
            &["invalid-output"],
            "a serialized state size of SIZE_MAX / 2",
        ),
    ];
    for (defect, invariants, what) in cases {
        let fmu = build(defect, dir.path());
        let r = fuzz(&fmu, dir.path(), 20_000, 1.0);
        let got: Vec<&str> = r
            .findings
            .values()
            .map(|o| o.finding.invariant.as_str())
            .collect();
        assert!(
            invariants.iter().any(|i| got.contains(i)),
            "defect {defect} ({what}) not found; findings: {got:?}"
        );
    }
}

/// The importer (fmi2-import) checks the size an FMU reports before allocating it: with the
/// size query reporting `SIZE_MAX / 2` bytes (defect 11), serializing is an error naming the
/// function and the limit, not an allocation failure that aborts the host.
#[test]
fn the_importer_refuses_a_reported_state_size_above_its_limit() {
    let dir = fmi2_import::archive::TempDir::new("fmi-fuzz-reference").unwrap();
    let fmu = fmi2_import::Fmu::open(build(11, dir.path())).unwrap();
    let mut inst = fmu
        .instantiate(&fmi2_import::InstanceOptions::new("size"))
        .unwrap();
    let state = inst.get_fmu_state().unwrap();
    let e = inst.serialize_fmu_state(&state).unwrap_err().to_string();
    assert!(
        e.contains("fmi2SerializedFMUstateSize")
            && e.contains(&format!("{} bytes", usize::MAX / 2))
            && e.contains(&format!(
                "limit of {} bytes",
                fmi2_import::instance::MAX_SERIALIZED_STATE_BYTES
            )),
        "{e}"
    );
    // The conforming FMU serializes through the same call.
    let fmu = fmi2_import::Fmu::open(build(0, dir.path())).unwrap();
    let mut inst = fmu
        .instantiate(&fmi2_import::InstanceOptions::new("size"))
        .unwrap();
    let state = inst.get_fmu_state().unwrap();
    assert!(!inst.serialize_fmu_state(&state).unwrap().is_empty());
}
