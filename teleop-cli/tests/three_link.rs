//! `teleop run` on the three-link scenarios (std::process::Command only), on short runs.

mod support;
use std::path::{Path, PathBuf};
use support::{TempDir, teleop, text, three_link_short as short};

fn write(dir: &Path, contents: &str) -> PathBuf {
    let p = dir.join("three.toml");
    std::fs::write(&p, contents).unwrap();
    p
}

/// PNG width and height from the IHDR chunk (bytes 16–23, big-endian).
fn png_size(path: &Path) -> (u32, u32) {
    let b = std::fs::read(path).unwrap();
    assert_eq!(&b[1..4], b"PNG", "{}", path.display());
    let be = |i: usize| u32::from_be_bytes([b[i], b[i + 1], b[i + 2], b[i + 3]]);
    (be(16), be(20))
}

/// The run writes the three-link FMU's 47 columns (`record::COLUMNS_3`), a summary with the
/// third axis and the theorem's bound 0.3 (docs/src/paper/departures.md, item 3: 9/30), one figure panel per
/// axis plus the error panel (80 px title + 340 px per panel, as for two links), and
/// `--animate` draws the three links.
#[test]
fn three_link_run_writes_the_47_columns_summary_figures_and_animation() {
    let tmp = TempDir::new("run");
    let scenario = write(&tmp.0, &short(&[]));
    let out = tmp.0.join("out");
    let o = teleop(&[
        "run".as_ref(),
        scenario.as_os_str(),
        "--out".as_ref(),
        out.as_os_str(),
        "--animate".as_ref(),
        "--fps".as_ref(),
        "10".as_ref(),
        "--animate-size".as_ref(),
        "320x160".as_ref(),
    ]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let stdout = text(&o.stdout);
    assert!(
        stdout.contains("axis 3") && stdout.contains("arms.gif"),
        "{stdout}"
    );
    let csv = std::fs::read_to_string(out.join("trajectory.csv")).unwrap();
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    assert_eq!(header, teleop_sim::record::COLUMNS_3.to_vec());
    let rows: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
        .collect();
    // 0.3 s at 1 ms: 301 rows of 47.
    assert_eq!(rows.len(), 301);
    assert!(rows.iter().all(|r| r.len() == 47));
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    let dx3 = header.iter().position(|c| *c == "error.dx[3]").unwrap();
    assert_eq!(
        json["position_error"]["axis3"]["final"].as_f64().unwrap(),
        rows[300][dx3]
    );
    assert!((json["rate_bound"].as_f64().unwrap() - 0.3).abs() < 1e-12);
    for (png, panels) in [
        ("position.png", 4),
        ("force.png", 4),
        ("disturbance_master.png", 3),
        ("disturbance_slave.png", 3),
    ] {
        assert_eq!(png_size(&out.join(png)), (1200, 80 + 340 * panels), "{png}");
    }
    assert!(out.join("arms.gif").is_file());
}

/// The native rapier plant outside the sampled coupling is refused with the reason
/// (continuous mode needs the analytic model's loop solve), before anything is written. (The
/// site FMUs and the SSP export, refused here before, run: `tests/three_link_fmus.rs`.)
#[test]
fn three_link_rapier_cosim_is_refused_by_name() {
    let tmp = TempDir::new("limits");
    let (from, to, key, says) = (
        "plant = \"analytic\"",
        "plant = \"rapier\"",
        "simulation.mode",
        "mode = \"sampled\" with the rapier plant",
    );
    {
        let scenario = write(&tmp.0, &short(&[(from, to)]));
        let out = tmp.0.join("out");
        let o = teleop(&[
            "run".as_ref(),
            scenario.as_os_str(),
            "--out".as_ref(),
            out.as_os_str(),
        ]);
        let err = text(&o.stderr);
        assert!(!o.status.success());
        assert!(err.contains(key) && err.contains(says), "{err}");
        assert!(!out.exists());
    }
}

#[path = "../../tests/fmu_support.rs"]
mod fmu_support;

/// The CSVs of `file` run with the native controller and with the three-link controller FMU
/// (`dob_teleop_3link`, packaged from the current sources), in that order.
fn native_and_fmu_csv(tmp: &TempDir, file: &str) -> Vec<String> {
    let fmu = fmu_support::packaged().with_file_name("dob_teleop_3link.fmu");
    let mut csv = Vec::new();
    for controller in [
        "controller = \"native\"".to_string(),
        format!(
            "controller = \"fmu\"\nfmu = {:?}",
            fmu.display().to_string()
        ),
    ] {
        let scenario = write(
            &tmp.0,
            &file.replacen("controller = \"native\"", &controller, 1),
        );
        let out = tmp.0.join("out");
        let _ = std::fs::remove_dir_all(&out);
        let o = teleop(&[
            "run".as_ref(),
            scenario.as_os_str(),
            "--out".as_ref(),
            out.as_os_str(),
        ]);
        assert!(o.status.success(), "{controller}: {}", text(&o.stderr));
        csv.push(std::fs::read_to_string(out.join("trajectory.csv")).unwrap());
    }
    csv
}

/// Sampled mode with the three-link controller FMU writes the same CSV, byte for byte, as
/// with the native controller: the FMU runs the same `DobController<3, …>` code on the same
/// inputs at the same instants, and its outputs cross the C ABI as the same doubles (written
/// with the shortest round-trip formatting, so equal bits give equal text). On
/// `three-link.toml` cut to 0.3 s, and on the whole 10 s of `three-link-sampled.toml` (the
/// sampled loop that stays stable: filters, the push, contact with the environment).
#[test]
fn three_link_controller_fmu_in_sampled_mode_writes_the_native_controllers_csv() {
    let tmp = TempDir::new("fmu");
    let sampled = (
        "mode = \"continuous\"",
        "mode = \"sampled\"\ncontroller_period = 1e-3",
    );
    let csv = native_and_fmu_csv(&tmp, &short(&[sampled]));
    assert_eq!(csv[0].lines().count(), 1 + 301, "header and 0.3 s at 1 ms");
    assert!(
        csv[0] == csv[1],
        "the FMU's run differs from the native one"
    );
    let csv = native_and_fmu_csv(
        &tmp,
        include_str!("../../scenarios/three-link-sampled.toml"),
    );
    assert_eq!(
        csv[0].lines().count(),
        1 + 10_001,
        "header and 10 s at 1 ms"
    );
    assert!(
        csv[0] == csv[1],
        "three-link-sampled: the FMU's run differs from the native one"
    );
}

/// The three-link rigid-wall run on rapier (`scenarios/three-link-contact-rigid.toml`, cut to
/// 3 s: in contact from ≈ 2.2 s) writes `contact.png` as the two-link contact runs do
/// (`outputs::has_wall` serves both arm families), with the contact force in the CSV.
#[test]
fn three_link_rigid_wall_run_draws_the_contact() {
    let tmp = TempDir::new("contact");
    let file = include_str!("../../scenarios/three-link-contact-rigid.toml")
        .replacen("duration = 10.0", "duration = 3.0", 1)
        .replacen("settle_time = 5.0", "settle_time = 2.5", 1);
    let scenario = write(&tmp.0, &file);
    let out = tmp.0.join("out");
    let o = teleop(&[
        "run".as_ref(),
        scenario.as_os_str(),
        "--out".as_ref(),
        out.as_os_str(),
    ]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    assert!(out.join("contact.png").is_file());
    assert!(text(&o.stdout).contains("contact.png"));
    let csv = std::fs::read_to_string(out.join("trajectory.csv")).unwrap();
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let k = header
        .iter()
        .position(|c| *c == "contact.force[1]")
        .unwrap();
    let last: f64 = lines
        .last()
        .unwrap()
        .split(',')
        .nth(k)
        .unwrap()
        .parse()
        .unwrap();
    // Pushing into the wall at 3 s: the wall pushes back along its normal −x.
    assert!(last < -1.0, "contact.force[1] = {last}");
}
