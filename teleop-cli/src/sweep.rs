//! `teleop sweep SWEEP.toml --out DIR`: a robustness sweep on every core.
//!
//! The sweep itself (file, draws, runs, journal, report) is the `teleop-sweep` crate, shared
//! with the Python package's Dask runner; this module adds the progress bar and the messages.

use crate::error::CliError;
use std::path::Path;
use teleop_sweep::{Sweep, SweepError, run_sweep};

/// Loads the sweep, runs what the journal in `out` does not hold yet, writes the results.
pub fn run(path: &Path, out: &Path) -> Result<String, CliError> {
    let sweep = Sweep::load(path).map_err(CliError::Scenario)?;
    let total = sweep.runs() as u64;
    let bar = crate::progress::runs(total, &sweep.file.name);
    let started = std::time::Instant::now();
    let result = run_sweep(&sweep, out, &|done, _| bar.set_position(done as u64));
    let out_files = match result {
        Ok(o) => {
            bar.finish();
            o
        }
        Err(e) => {
            bar.abandon();
            return Err(match e {
                SweepError::Spec(m) => CliError::Scenario(format!("{}: {m}", path.display())),
                SweepError::Journal(j) => CliError::Io {
                    path: out.to_path_buf(),
                    source: std::io::Error::other(j.to_string()),
                },
                SweepError::Report(m) => CliError::Figure {
                    path: out.to_path_buf(),
                    message: m,
                },
            });
        }
    };
    let mut msg = format!(
        "{} runs in {:.1} s on {} threads",
        total,
        started.elapsed().as_secs_f64(),
        rayon_threads()
    );
    if out_files.resumed > 0 {
        msg.push_str(&format!(
            " ({} resumed from the journal)",
            out_files.resumed
        ));
    }
    if !out_files.discarded.is_empty() {
        msg.push_str(&format!(
            "\n{} journal line(s) not trusted, their runs were run again:",
            out_files.discarded.len()
        ));
        for d in out_files.discarded.iter().take(10) {
            msg.push_str(&format!("\n  {d}"));
        }
    }
    let names: Vec<String> = std::iter::once(&out_files.runs)
        .chain(std::iter::once(&out_files.summary))
        .chain(&out_files.figures)
        .filter_map(|p| p.file_name().map(|f| f.to_string_lossy().into_owned()))
        .collect();
    msg.push_str(&format!(
        "\nwrote {} in {}",
        names.join(", "),
        out.display()
    ));
    Ok(msg)
}

/// The number of threads rayon's global pool uses.
fn rayon_threads() -> usize {
    std::env::var("RAYON_NUM_THREADS")
        .ok()
        .and_then(|v| v.parse().ok())
        .filter(|n| *n > 0)
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()))
}
