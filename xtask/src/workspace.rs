//! Where the workspace and its target directory are, as cargo itself reports them.

use std::path::{Path, PathBuf};
use std::process::Command;

use serde_json::Value;

use crate::error::XtaskError;

/// The workspace as seen by `cargo metadata` (so `CARGO_TARGET_DIR` and `.cargo/config.toml`
/// are respected exactly as cargo does).
#[derive(Debug, Clone)]
pub struct Workspace {
    /// The workspace root (holds the root `Cargo.toml`).
    pub root: PathBuf,
    /// The target directory cargo builds into.
    pub target_dir: PathBuf,
    /// The resolved version of the `bindgen` crate xtask is built with.
    pub bindgen_version: String,
}

/// The cargo executable: the one running us (`CARGO`, set by `cargo run`), else `cargo`.
pub fn cargo() -> Command {
    Command::new(std::env::var_os("CARGO").unwrap_or_else(|| "cargo".into()))
}

/// Runs `cmd`, returning stdout; a failure names the command and carries its stderr.
pub fn run_captured(mut cmd: Command) -> Result<Vec<u8>, XtaskError> {
    let shown = format!("{cmd:?}");
    let out = cmd.output().map_err(|e| XtaskError::Command {
        command: shown.clone(),
        detail: format!("could not start: {e}"),
    })?;
    if !out.status.success() {
        return Err(XtaskError::Command {
            command: shown,
            detail: format!(
                "{}\n{}",
                out.status,
                String::from_utf8_lossy(&out.stderr).trim()
            ),
        });
    }
    Ok(out.stdout)
}

/// Runs `cargo metadata --format-version 1` for the manifest `manifest` and parses it.
pub fn cargo_metadata(manifest: &Path, extra: &[&str]) -> Result<Value, XtaskError> {
    let mut cmd = cargo();
    cmd.arg("metadata")
        .arg("--format-version")
        .arg("1")
        .arg("--manifest-path")
        .arg(manifest)
        .args(extra);
    let stdout = run_captured(cmd)?;
    serde_json::from_slice(&stdout).map_err(|e| {
        XtaskError::Metadata(format!("output of {} is not JSON: {e}", manifest.display()))
    })
}

/// Version of the package `name` in a `cargo metadata` document (first match).
pub fn package_field<'a>(meta: &'a Value, name: &str, field: &str) -> Option<&'a str> {
    meta.get("packages")?
        .as_array()?
        .iter()
        .find(|p| p.get("name").and_then(Value::as_str) == Some(name))?
        .get(field)?
        .as_str()
}

impl Workspace {
    /// Finds the workspace this xtask belongs to (the parent of xtask's manifest directory).
    pub fn discover() -> Result<Self, XtaskError> {
        let manifest = Path::new(env!("CARGO_MANIFEST_DIR"))
            .parent()
            .map(|p| p.join("Cargo.toml"))
            .ok_or_else(|| XtaskError::Metadata("xtask has no parent directory".into()))?;
        let meta = cargo_metadata(&manifest, &[])?;
        let str_field = |key: &str| {
            meta.get(key)
                .and_then(Value::as_str)
                .map(PathBuf::from)
                .ok_or_else(|| XtaskError::Metadata(format!("no `{key}` in workspace metadata")))
        };
        let root = str_field("workspace_root")?;
        let target_dir = str_field("target_directory")?;
        let bindgen_version = package_field(&meta, "bindgen", "version")
            .ok_or_else(|| {
                XtaskError::Metadata("package `bindgen` not in the dependency graph".into())
            })?
            .to_string();
        Ok(Self {
            root,
            target_dir,
            bindgen_version,
        })
    }

    /// Every FMU of the workspace, as the folders under `fmus/` declare them (checked against
    /// their models: [`crate::fmus::discover`]).
    pub fn fmus(&self) -> Result<Vec<crate::fmus::FmuSpec>, XtaskError> {
        let meta = cargo_metadata(&self.root.join("Cargo.toml"), &["--no-deps"])?;
        crate::fmus::discover(&self.root, &meta)
    }

    /// `<target>/xtask`: scratch space of xtask (throwaway projects, staged headers).
    pub fn scratch_dir(&self) -> PathBuf {
        self.target_dir.join("xtask")
    }
}
