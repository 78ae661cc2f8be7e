//! The release builds that `scripts/test` runs one after another share their compiled
//! dependencies only if Cargo resolves the same features for every crate they have in common:
//! the FMUs (`xtask package`, every package under `fmus/`) and the Python extension (maturin,
//! `teleop-py`). Cargo resolves features per build from the packages it selects, and one
//! difference low in the graph (a feature of typenum, bytemuck or syn) recompiles all of
//! nalgebra and rapier above it; the unification entries of the workspace `Cargo.toml` close
//! the gap, and this test fails, naming the crates, when a dependency change opens it again.

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;
use std::process::Command;

/// Each package of the build's graph (`name vX.Y.Z`, proc-macro and build dependencies
/// included, as they are compiled too) with the union of its resolved features.
fn resolved_features(packages: &[String]) -> BTreeMap<String, BTreeSet<String>> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let mut cmd = Command::new(cargo);
    cmd.current_dir(&root)
        .args(["tree", "--locked", "-e", "normal,build", "--prefix", "none"])
        .args(["--format", "{p}|{f}"]);
    for p in packages {
        cmd.arg("-p").arg(p);
    }
    let out = cmd.output().expect("cargo tree runs");
    assert!(
        out.status.success(),
        "cargo tree {packages:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let mut graph: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    for line in String::from_utf8_lossy(&out.stdout).lines() {
        let Some((package, features)) = line.split_once('|') else {
            continue;
        };
        // `(*)` marks a package already listed; its features are the same.
        let package = package.replace(" (*)", "");
        let features = features.replace(" (*)", "");
        graph.entry(package.trim().to_string()).or_default().extend(
            features
                .split(',')
                .filter(|f| !f.is_empty())
                .map(String::from),
        );
    }
    graph
}

#[test]
fn the_fmu_and_python_release_builds_resolve_the_same_features() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../fmus");
    let fmus: Vec<String> = std::fs::read_dir(&root)
        .expect("fmus/ is readable")
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert!(fmus.len() >= 2, "FMU packages under {}", root.display());
    let fmu = resolved_features(&fmus);
    let python = resolved_features(&["teleop-py".to_string()]);
    // Both graphs hold the arm stack: a check over an empty intersection would pass vacuously.
    assert!(
        fmu.keys().any(|p| p.starts_with("rapier2d-f64 "))
            && python.keys().any(|p| p.starts_with("rapier2d-f64 ")),
        "both builds contain rapier"
    );
    let drift: Vec<String> = fmu
        .iter()
        .filter_map(|(p, f)| {
            let g = python.get(p)?;
            (f != g).then(|| format!("{p}: FMUs {f:?}, Python {g:?}"))
        })
        .collect();
    assert!(
        drift.is_empty(),
        "features differ between the builds (add the union to the unification entries of the \
         workspace Cargo.toml):\n{}",
        drift.join("\n")
    );
}
