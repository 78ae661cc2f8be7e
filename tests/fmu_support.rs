//! Shared helpers of the FMU tests: the packaged FMUs, built from the current sources.
#![allow(dead_code)] // each test binary uses a subset

use fmi2_import::Fmu;
use std::collections::HashMap;
use std::path::PathBuf;
use std::sync::{Mutex, OnceLock};

/// Packages every FMU from the current sources (`cargo xtask package`, release; a no-op
/// rebuild when nothing changed), once per test binary, so that no test ever loads a stale
/// binary; returns the path of `dob_teleop.fmu`. A failure names the command.
pub fn packaged() -> &'static PathBuf {
    static PATH: OnceLock<PathBuf> = OnceLock::new();
    PATH.get_or_init(|| {
        let workspace = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
        let cargo = std::env::var_os("CARGO").unwrap_or_else(|| "cargo".into());
        let mut cmd = std::process::Command::new(cargo);
        cmd.current_dir(&workspace).args([
            "run",
            "--quiet",
            "--release",
            "-p",
            "xtask",
            "--",
            "package",
        ]);
        let out = cmd
            .output()
            .unwrap_or_else(|e| panic!("could not start {cmd:?}: {e}"));
        assert!(
            out.status.success(),
            "{cmd:?} failed ({}):\n{}",
            out.status,
            String::from_utf8_lossy(&out.stderr)
        );
        let path = teleop_system::default_fmu_path();
        assert!(path.is_file(), "{cmd:?} did not write {}", path.display());
        path
    })
}

/// The packaged FMU `identifier` (built from the current sources), opened once per test
/// binary.
pub fn packaged_fmu(identifier: &str) -> &'static Fmu {
    static OPEN: Mutex<Option<HashMap<String, &'static Fmu>>> = Mutex::new(None);
    let mut open = OPEN.lock().unwrap_or_else(|e| e.into_inner());
    let open = open.get_or_insert_with(HashMap::new);
    if let Some(f) = open.get(identifier) {
        return f;
    }
    let path = packaged().with_file_name(format!("{identifier}.fmu"));
    let f = Fmu::open(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    // Kept for the rest of the test binary's life, like a static.
    let f: &'static Fmu = Box::leak(Box::new(f));
    open.insert(identifier.to_owned(), f);
    f
}

/// The names of `fmu`'s variables of `causality` (`"input"`, `"output"`), in value-reference
/// order (the controller's inputs: side × 6 N + signal × N + component).
pub fn names_of(fmu: &Fmu, causality: &str) -> Vec<String> {
    let mut v: Vec<_> = fmu
        .description()
        .variables
        .iter()
        .filter(|v| v.causality == causality)
        .map(|v| (v.value_reference, v.name.clone()))
        .collect();
    v.sort();
    v.into_iter().map(|(_, n)| n).collect()
}
