//! `teleop` as installed: run from a directory that is not the checkout, with the shipped
//! scenarios embedded in the binary.

mod support;

use std::path::Path;
use support::{TempDir, teleop_in, text};

/// A run of 0.2 s with its settling window from 0.1 s (the shipped files run 10 s).
const SHORT: [&str; 4] = [
    "--set",
    "simulation.duration=0.2",
    "--set",
    "summary.settle_time=0.1",
];

/// The file stems of the checkout's `scenarios/`, read from the directory (not the binary's
/// table).
fn shipped_on_disk() -> Vec<String> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios");
    let mut names: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .map(|p| p.file_stem().unwrap().to_string_lossy().into_owned())
        .collect();
    names.sort();
    names
}

fn summary(dir: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap()
}

#[test]
fn run_takes_a_shipped_name_from_any_directory() {
    let tmp = TempDir::new("by-name");
    let mut args = vec!["run", "paper", "--out", "o"];
    args.extend(SHORT);
    let o = teleop_in(&tmp.0, &args, &[]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let json = summary(&tmp.0.join("o"));
    // 0.2 s at the file's 1 ms output interval: samples at 0, 1, …, 200 ms.
    assert_eq!(json["samples"], 201);
    assert_eq!(json["scenario_as_run"]["name"], "paper");
    // Without --out: out/<name>, as for a file.
    let o = teleop_in(
        &tmp.0,
        &[
            "run",
            "paper-no-dob",
            SHORT[0],
            SHORT[1],
            SHORT[2],
            SHORT[3],
        ],
        &[],
    );
    assert!(o.status.success(), "{}", text(&o.stderr));
    assert!(tmp.0.join("out/paper-no-dob/summary.json").is_file());
}

#[test]
fn an_unknown_name_lists_the_shipped_ones() {
    let tmp = TempDir::new("unknown");
    for command in ["run", "run-fmus", "export-ssp"] {
        let mut args = vec![command, "papr"];
        if command == "export-ssp" {
            args.extend(["--out", "x.ssp"]);
        }
        let o = teleop_in(&tmp.0, &args, &[]);
        assert_eq!(o.status.code(), Some(1), "{command}");
        let err = text(&o.stderr);
        assert!(err.contains("\"papr\""), "{command}: {err}");
        for name in shipped_on_disk() {
            assert!(err.contains(&name), "{command}: {name} not listed in {err}");
        }
    }
    // A path (with / or .toml) is a file, never a name: the loader names the missing file.
    let o = teleop_in(&tmp.0, &["run", "paper.toml"], &[]);
    assert_eq!(o.status.code(), Some(1));
    let err = text(&o.stderr);
    assert!(
        err.contains("paper.toml") && !err.contains("shipped"),
        "{err}"
    );
}

#[test]
fn a_file_named_like_a_shipped_scenario_wins() {
    let tmp = TempDir::new("file-wins");
    let mine = include_str!("../../scenarios/paper.toml")
        .replacen("name = \"paper\"", "name = \"mine\"", 1)
        .replacen("duration = 10.0", "duration = 0.1", 1)
        .replacen("settle_time = 5.0", "settle_time = 0.05", 1);
    std::fs::write(tmp.0.join("paper"), mine).unwrap();
    let o = teleop_in(&tmp.0, &["run", "paper", "--out", "o"], &[]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let json = summary(&tmp.0.join("o"));
    assert_eq!(json["scenario_as_run"]["name"], "mine");
    // 0.1 s at 1 ms: 101 samples (the shipped paper would run 10 s).
    assert_eq!(json["samples"], 101);
}

#[test]
fn paper_without_scenarios_runs_the_shipped_pair() {
    let tmp = TempDir::new("paper");
    let mut args = vec!["paper", "--out", "o"];
    args.extend(SHORT);
    let o = teleop_in(&tmp.0, &args, &[]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let md = std::fs::read_to_string(tmp.0.join("o/comparison.md")).unwrap();
    assert!(md.contains("with observer (paper)") && md.contains("without observer (paper-no-dob)"));
    for d in ["paper", "paper-no-dob"] {
        assert_eq!(summary(&tmp.0.join("o").join(d))["samples"], 201, "{d}");
    }
}

#[test]
fn scenarios_lists_the_shipped_files_and_prints_one() {
    let tmp = TempDir::new("list");
    let o = teleop_in(&tmp.0, &["scenarios"], &[]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let list = text(&o.stdout);
    let names = shipped_on_disk();
    assert_eq!(list.lines().count(), names.len(), "{list}");
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios");
    for name in &names {
        let file = std::fs::read_to_string(dir.join(format!("{name}.toml"))).unwrap();
        let description = teleop_sim::scenario::parse_file(&file).unwrap().description;
        assert!(
            list.lines()
                .any(|l| l.starts_with(&format!("{name} ")) && l.ends_with(&description)),
            "{name}: {list}"
        );
        // Printed as the file is, to be copied and edited.
        let o = teleop_in(&tmp.0, &["scenarios", name], &[]);
        assert!(o.status.success(), "{}", text(&o.stderr));
        assert_eq!(text(&o.stdout), file, "{name}");
    }
    let o = teleop_in(&tmp.0, &["scenarios", "papr"], &[]);
    assert_eq!(o.status.code(), Some(1));
    assert!(text(&o.stderr).contains("paper-sampled"));
}

#[test]
fn fmus_missing_from_the_search_name_every_place_looked_at() {
    let tmp = TempDir::new("fmu-dir");
    let empty = tmp.0.join("empty");
    std::fs::create_dir(&empty).unwrap();
    let fmus_of_paper = ["dob_teleop.fmu", "master_site.fmu", "slave_site.fmu"];
    for args in [
        vec!["run-fmus", "paper", SHORT[0], SHORT[1]],
        vec!["export-ssp", "paper-sampled", "--out", "x.ssp"],
    ] {
        // TELEOP_FMU_DIR set: taken, though empty, and the error names it and the others.
        let o = teleop_in(&tmp.0, &args, &[("TELEOP_FMU_DIR", empty.as_os_str())]);
        assert_eq!(o.status.code(), Some(1), "{args:?}");
        let err = text(&o.stderr);
        for named in [
            format!("$TELEOP_FMU_DIR: {} (taken)", empty.display()),
            "target/fmu under the working directory: target/fmu (not reached)".into(),
            "fmu next to the teleop executable".into(),
            "the source checkout's target/fmu".into(),
            "--fmu-dir".into(),
        ] {
            assert!(err.contains(&named), "{args:?}: {named:?} not in {err}");
        }
        for fmu in fmus_of_paper {
            assert!(err.contains(fmu), "{args:?}: {fmu} not in {err}");
        }
        assert!(!tmp.0.join("x.ssp").exists() && !tmp.0.join("out").exists());
    }
    // Unset: target/fmu under the working directory, when it exists, comes first.
    std::fs::create_dir_all(tmp.0.join("target/fmu")).unwrap();
    let o = teleop_in(&tmp.0, &["run-fmus", "paper", SHORT[0], SHORT[1]], &[]);
    assert_eq!(o.status.code(), Some(1));
    let err = text(&o.stderr);
    assert!(
        err.contains("1. $TELEOP_FMU_DIR: unset")
            && err.contains("target/fmu under the working directory: target/fmu (taken)"),
        "{err}"
    );
    // --fmu-dir is taken as given and named.
    let o = teleop_in(
        &tmp.0,
        &[
            "run-fmus",
            "paper",
            "--fmu-dir",
            "empty",
            SHORT[0],
            SHORT[1],
        ],
        &[],
    );
    assert_eq!(o.status.code(), Some(1));
    let err = text(&o.stderr);
    assert!(err.contains("not found in empty (--fmu-dir)"), "{err}");
}

#[test]
fn stability_map_takes_a_shipped_name_as_its_base() {
    let tmp = TempDir::new("map-base");
    // A three-link base is refused before any run, naming the scenario it resolved to.
    let o = teleop_in(
        &tmp.0,
        &["stability-map", "--out", "o", "--scenario", "three-link"],
        &[],
    );
    assert_eq!(o.status.code(), Some(1));
    let err = text(&o.stderr);
    assert!(
        err.contains("shipped scenario \"three-link\"") && err.contains("two-link only"),
        "{err}"
    );
    assert!(!tmp.0.join("o").exists());
}
