//! Records the git commit the binary is built from as `TELEOP_GIT_COMMIT` (`summary.json`'s
//! `tool.commit`): `git rev-parse HEAD`, or "unknown" without git or outside a checkout (a
//! source archive, `cargo install` from a copy).

use std::path::Path;
use std::process::Command;

/// `git ARGS` in this crate's directory, trimmed, if git runs and succeeds.
fn git(args: &[&str]) -> Option<String> {
    let o = Command::new("git")
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .ok()?;
    let text = String::from_utf8(o.stdout).ok()?;
    (o.status.success() && !text.trim().is_empty()).then(|| text.trim().to_owned())
}

fn main() {
    println!("cargo:rerun-if-changed=build.rs");
    let commit = git(&["rev-parse", "HEAD"]).unwrap_or_else(|| "unknown".to_owned());
    println!("cargo:rustc-env=TELEOP_GIT_COMMIT={commit}");
    // Built again when HEAD moves: HEAD itself (a branch switch), the branch's ref (a commit)
    // and packed-refs (a ref packed away). Only files that exist: a missing one would make
    // cargo run this script on every build.
    let dir = git(&["rev-parse", "--absolute-git-dir"]);
    let common = git(&["rev-parse", "--path-format=absolute", "--git-common-dir"]);
    let branch = git(&["rev-parse", "--symbolic-full-name", "HEAD"]);
    let mut watched = Vec::new();
    if let Some(d) = &dir {
        watched.push(Path::new(d).join("HEAD"));
    }
    if let Some(c) = &common {
        watched.push(Path::new(c).join("packed-refs"));
        if let Some(b) = branch.as_deref().filter(|b| b.starts_with("refs/")) {
            watched.push(Path::new(c).join(b));
        }
    }
    for p in watched.iter().filter(|p| p.is_file()) {
        println!("cargo:rerun-if-changed={}", p.display());
    }
}
