//! The three-link system through its FMUs (`dob_teleop_3link`, `master_site_3link`,
//! `slave_site_3link`, packaged from the current sources): `teleop run` with
//! `simulation.sites = "fmu"`, `teleop run-fmus` and `teleop export-ssp` on a three-link
//! scenario (std::process::Command only, 0.3 s runs: three-link sampled runs diverge after
//! about 0.8 s with today's scenario, docs/src/theory/three-links.md; these tests are
//! about the wiring, not the stability).

mod support;
use std::path::{Path, PathBuf};
use support::{TempDir, teleop, text, three_link_short as short};

#[path = "../../tests/fmu_support.rs"]
mod fmu_support;

/// Sampled mode at the paper's 1 kHz.
const SAMPLED: (&str, &str) = (
    "mode = \"continuous\"",
    "mode = \"sampled\"\ncontroller_period = 1e-3",
);

/// The packaged FMU `name.fmu`, as a TOML string.
fn fmu(name: &str) -> String {
    let path = fmu_support::packaged().with_file_name(format!("{name}.fmu"));
    format!("{:?}", path.display().to_string())
}

/// The `[simulation]` keys naming the controller and the sites: the FMUs where asked.
fn parts(controller_fmu: bool, site_fmus: bool) -> String {
    let mut keys = if controller_fmu {
        format!("controller = \"fmu\"\nfmu = {}", fmu("dob_teleop_3link"))
    } else {
        "controller = \"native\"".to_owned()
    };
    if site_fmus {
        keys += &format!(
            "\nsites = \"fmu\"\nmaster_site_fmu = {}\nslave_site_fmu = {}",
            fmu("master_site_3link"),
            fmu("slave_site_3link")
        );
    }
    keys
}

/// `teleop run` of `scenario` text into `dir/out`: the CSV.
fn run_csv(dir: &Path, scenario: &str) -> String {
    let file = dir.join("three.toml");
    std::fs::write(&file, scenario).unwrap();
    let out = dir.join("out");
    let _ = std::fs::remove_dir_all(&out);
    let o = teleop(&[
        "run".as_ref(),
        file.as_os_str(),
        "--out".as_ref(),
        out.as_os_str(),
    ]);
    assert!(o.status.success(), "{scenario}\n{}", text(&o.stderr));
    std::fs::read_to_string(out.join("trajectory.csv")).unwrap()
}

/// The site FMUs in `teleop run` write the native sites' CSV byte for byte, sampled (the
/// native sampled loop, the FMU controller or the native one) and in the exact coupling (the
/// co-simulation master over the native analytic sites with the controller FMU): the FMUs
/// run the same `AnalyticSite<3, …>` code from the parameters the scenario maps onto, their
/// outputs and directional derivatives cross the C ABI as the same doubles, and the CSV is
/// written with the shortest round-trip formatting (equal bits, equal text). A wrong
/// mapping (a link swapped, a rotation missing, another rest) changes the first rows.
#[test]
fn three_link_site_fmus_in_a_run_write_the_native_sites_csv() {
    let tmp = TempDir::new("sites");
    let native = "controller = \"native\"";
    // Sampled: the native loop, the native controller with the site FMUs, all three FMUs.
    let reference = run_csv(&tmp.0, &short(&[SAMPLED]));
    assert_eq!(
        reference.lines().count(),
        1 + 301,
        "header and 0.3 s at 1 ms"
    );
    for (c, s) in [(false, true), (true, true)] {
        let csv = run_csv(&tmp.0, &short(&[SAMPLED, (native, &parts(c, s))]));
        assert!(
            csv == reference,
            "sampled, controller FMU {c}, site FMUs {s}: differs from the native run"
        );
    }
    // The run reads the named site FMUs: a missing one is an error naming its path.
    let missing = parts(false, true).replacen(
        &fmu("master_site_3link"),
        "\"/nonexistent/master_site_3link.fmu\"",
        1,
    );
    let file = tmp.0.join("missing.toml");
    std::fs::write(&file, short(&[SAMPLED, (native, &missing)])).unwrap();
    let o = teleop(&[
        "run".as_ref(),
        file.as_os_str(),
        "--out".as_ref(),
        tmp.0.join("missing").as_os_str(),
    ]);
    let err = text(&o.stderr);
    assert!(
        !o.status.success() && err.contains("/nonexistent/master_site_3link.fmu"),
        "{err}"
    );
    // Exact coupling (continuous mode): the controller FMU over native sites, then over the
    // site FMUs, then the native controller over the site FMUs.
    let exact_reference = run_csv(&tmp.0, &short(&[(native, &parts(true, false))]));
    assert_eq!(exact_reference.lines().count(), 1 + 301);
    for (c, s) in [(true, true), (false, true)] {
        let csv = run_csv(&tmp.0, &short(&[(native, &parts(c, s))]));
        assert!(
            csv == exact_reference,
            "exact, controller FMU {c}, site FMUs {s}: differs from the co-simulation over \
             the native sites"
        );
    }
}

/// `teleop run-fmus` on a three-link file runs the three three-link FMUs of FMU_DIR: the
/// same CSV as `teleop run` with all three FMUs named in the scenario.
#[test]
fn three_link_run_fmus_writes_the_runs_csv() {
    let tmp = TempDir::new("run-fmus");
    let native = "controller = \"native\"";
    let with_fmus = run_csv(&tmp.0, &short(&[SAMPLED, (native, &parts(true, true))]));
    let file = tmp.0.join("plain.toml");
    std::fs::write(&file, short(&[SAMPLED])).unwrap();
    let out = tmp.0.join("fmus");
    let dir = fmu_support::packaged().parent().unwrap().to_path_buf();
    let o = teleop(&[
        "run-fmus".as_ref(),
        file.as_os_str(),
        "--coupling".as_ref(),
        "sampled".as_ref(),
        "--out".as_ref(),
        out.as_os_str(),
        "--fmu-dir".as_ref(),
        dir.as_os_str(),
    ]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    assert!(text(&o.stdout).contains("axis 3"), "{}", text(&o.stdout));
    let csv = std::fs::read_to_string(out.join("trajectory.csv")).unwrap();
    assert!(csv == with_fmus, "run-fmus differs from run with the FMUs");
}

/// `teleop export-ssp` on a three-link file writes a package the `ssp` crate's reader opens:
/// the three-link FMUs as sources (the archive holds them), their connectors of three
/// components (`master.x[3]` on the controller, `x[3]` and `f[3]` on the sites), 36 sensor
/// and 6 command connections, and the sites' parameter sets with the scenario's values
/// (`arm.link[3].mass` of the master, the environment's rotational stiffness).
#[test]
fn three_link_export_ssp_names_the_three_link_fmus_and_round_trips() {
    let tmp = TempDir::new("ssp");
    let file = tmp.0.join("three.toml");
    std::fs::write(&file, short(&[SAMPLED])).unwrap();
    let dir: PathBuf = fmu_support::packaged().parent().unwrap().to_path_buf();
    let ssp = tmp.0.join("three.ssp");
    let o = teleop(&[
        "export-ssp".as_ref(),
        file.as_os_str(),
        "--out".as_ref(),
        ssp.as_os_str(),
        "--fmu-dir".as_ref(),
        dir.as_os_str(),
        // Unfiltered, refused without it: these tests are about the wiring.
        "--force".as_ref(),
    ]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    assert!(
        text(&o.stderr).contains("without measurement filters"),
        "{}",
        text(&o.stderr)
    );
    let p = teleop_ssp::Package::open(&ssp).unwrap();
    let s = &p.structure;
    let sources: Vec<&str> = s.components.iter().map(|c| c.source.as_str()).collect();
    assert_eq!(
        sources,
        [
            "resources/dob_teleop_3link.fmu",
            "resources/master_site_3link.fmu",
            "resources/slave_site_3link.fmu"
        ]
    );
    for c in &s.components {
        let bytes = p.file(&c.source).unwrap();
        let on_disk = std::fs::read(dir.join(c.source.trim_start_matches("resources/"))).unwrap();
        assert!(bytes == on_disk.as_slice(), "{}", c.source);
    }
    let connectors = |i: usize| -> Vec<&str> {
        s.components[i]
            .connectors
            .iter()
            .map(|c| c.name.as_str())
            .collect()
    };
    // Controller: 12 inputs per joint (36) and 6 outputs per joint (18).
    assert_eq!(connectors(0).len(), 36 + 18);
    assert!(connectors(0).contains(&"master.x[3]") && connectors(0).contains(&"slave.dHat[3]"));
    // Sites: f[1..3], then 7 signals of 3 (and the slave's contact of 3 + 1).
    assert_eq!(connectors(1).len(), 3 + 18);
    assert_eq!(connectors(2).len(), 3 + 18 + 4);
    assert!(connectors(1).contains(&"f[3]") && connectors(2).contains(&"fe[3]"));
    // Sensors of 6 signals × 3 components × 2 sides first, then the commands, 3 × 2.
    let from: Vec<&str> = s
        .connections
        .iter()
        .flat_map(|g| &g.connections)
        .map(|c| c.start_element.as_str())
        .collect();
    assert_eq!(from.len(), 36 + 6);
    assert!(from[..36].iter().all(|e| *e != "controller"), "{from:?}");
    assert!(from[36..].iter().all(|e| *e == "controller"), "{from:?}");
    let value = |i: usize, name: &str| {
        s.components[i]
            .parameters
            .as_ref()
            .unwrap()
            .parameters
            .iter()
            .find(|p| p.name == name)
            .unwrap_or_else(|| panic!("{name}"))
            .value
            .clone()
    };
    // scenarios/three-link.toml: master link 3 of 1.0 kg.
    assert_eq!(
        value(1, "arm.link[3].mass"),
        teleop_ssp::ParameterValue::Real(1.0)
    );
    // [environment] rotation = { damping = 20.0, stiffness = 25.0 }.
    assert_eq!(
        value(2, "environment.rotation.stiffness"),
        teleop_ssp::ParameterValue::Real(25.0)
    );
}

/// `teleop stability-map` on a three-link file is refused before any run, naming why (its
/// tolerance is in metres, a three-link Δx has radians on φ), and writes nothing.
#[test]
fn three_link_stability_map_is_refused_with_the_reason() {
    let tmp = TempDir::new("map");
    let file = tmp.0.join("three.toml");
    std::fs::write(&file, short(&[])).unwrap();
    let out = tmp.0.join("map");
    let o = teleop(&[
        "stability-map".as_ref(),
        "--scenario".as_ref(),
        file.as_os_str(),
        "--out".as_ref(),
        out.as_os_str(),
    ]);
    let err = text(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains("two-link only") && err.contains("radians"),
        "{err}"
    );
    assert!(!out.exists());
}

/// On rapier (`plant = "rapier"`, sampled at 1 kHz, rapier step 1e-4 s), the three-link
/// rapier site FMUs (`master_site_rapier_3link`, `slave_site_rapier_3link`) with the native
/// controller or its FMU write the CSV of the sampled loop over the native rapier plant:
/// each FMU steps a `RapierSite<3, …>` (one world per arm) built from the parameters the
/// scenario maps onto, and the two arms never touch, so their worlds step as the plant's
/// one world does.
#[test]
fn three_link_rapier_site_fmus_write_the_native_rapier_plants_csv() {
    let tmp = TempDir::new("rapier");
    let native = "controller = \"native\"";
    let rapier = [
        SAMPLED,
        ("step = 1e-3", "step = 1e-4"),
        ("plant = \"analytic\"", "plant = \"rapier\""),
    ];
    let reference = run_csv(&tmp.0, &short(&rapier));
    assert_eq!(
        reference.lines().count(),
        1 + 301,
        "header and 0.3 s at 1 ms"
    );
    for c in [false, true] {
        let mut keys = parts(c, false);
        keys += &format!(
            "\nsites = \"fmu\"\nmaster_site_fmu = {}\nslave_site_fmu = {}",
            fmu("master_site_rapier_3link"),
            fmu("slave_site_rapier_3link")
        );
        let mut edits = rapier.to_vec();
        edits.push((native, &keys));
        let csv = run_csv(&tmp.0, &short(&edits));
        assert!(
            csv == reference,
            "rapier, controller FMU {c}: the site FMUs differ from the native rapier plant"
        );
    }
}
