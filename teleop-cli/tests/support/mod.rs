//! Helpers shared by the `teleop` command-line tests: a temporary directory, the binary and
//! its output as text.
#![allow(dead_code)] // each test binary uses a subset

use std::path::PathBuf;
use std::process::{Command, Output};

/// A fresh directory under the system temp dir (named after the test binary, the process and
/// `name`, so parallel tests and binaries do not collide), removed on drop.
pub struct TempDir(pub PathBuf);

impl TempDir {
    /// Creates (or empties) the directory.
    pub fn new(name: &str) -> Self {
        let p = std::env::temp_dir().join(format!(
            "teleop-{}-{}-{name}",
            env!("CARGO_CRATE_NAME"),
            std::process::id()
        ));
        let _ = std::fs::remove_dir_all(&p);
        std::fs::create_dir_all(&p).unwrap();
        Self(p)
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// Runs the `teleop` binary with `args`.
pub fn teleop(args: &[&std::ffi::OsStr]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_teleop"))
        .args(args)
        .output()
        .expect("the teleop binary runs")
}

/// Output bytes as text.
pub fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

/// `text` with its 10 s shortened to `duration` s (settling window from half of it) and each
/// `(from, to)` of `extra` replaced once (each `from` must be there).
fn shortened(text: &str, duration: f64, extra: &[(&str, &str)]) -> String {
    let mut t = text
        .replacen("duration = 10.0", &format!("duration = {duration:?}"), 1)
        .replacen(
            "settle_time = 5.0",
            &format!("settle_time = {:?}", duration / 2.0),
            1,
        );
    for (a, b) in extra {
        assert!(t.contains(a), "{a}");
        t = t.replacen(a, b, 1);
    }
    t
}

/// `scenarios/three-link.toml` shortened to 0.3 s (settling window from 0.15 s), with each
/// `(from, to)` of `extra` replaced once (each `from` must be there).
pub fn three_link_short(extra: &[(&str, &str)]) -> String {
    shortened(
        include_str!("../../../scenarios/three-link.toml"),
        0.3,
        extra,
    )
}

/// `scenarios/paper.toml` shortened to 1 s (settling window from 0.5 s), with each
/// `(from, to)` of `extra` replaced once.
pub fn paper_short(extra: &[(&str, &str)]) -> String {
    shortened(include_str!("../../../scenarios/paper.toml"), 1.0, extra)
}

/// Runs the `teleop` binary with `args` in the working directory `cwd`, with the environment
/// variables `env` set (and `TELEOP_FMU_DIR` removed unless `env` sets it).
pub fn teleop_in(cwd: &std::path::Path, args: &[&str], env: &[(&str, &std::ffi::OsStr)]) -> Output {
    let mut c = Command::new(env!("CARGO_BIN_EXE_teleop"));
    c.args(args).current_dir(cwd).env_remove("TELEOP_FMU_DIR");
    for (k, v) in env {
        c.env(k, v);
    }
    c.output().expect("the teleop binary runs")
}
