//! `teleop paper`: the paper's Section IV with and without the disturbance observers.

use crate::error::CliError;
use crate::outputs::{load, run_to_dir, write_text};
use crate::progress;
use crate::report::comparison_markdown;
use indicatif::MultiProgress;
use std::path::{Path, PathBuf};
use teleop_sim::scenario::Override;
use teleop_sim::summary::Summary;

/// The two scenario files, with and without the observers, in the scenarios directory.
pub const SCENARIOS: [&str; 2] = ["paper.toml", "paper-no-dob.toml"];

/// The repository's `scenarios/` directory, as seen from this crate's manifest at compile time.
pub fn default_scenarios_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("..")
        .join("scenarios")
}

/// Both summaries and the comparison table.
pub struct PaperStudy {
    /// With the observers (`paper.toml`).
    pub with: Summary<2>,
    /// Without (`paper-no-dob.toml`).
    pub without: Summary<2>,
    /// The Markdown table, also written to `comparison.md`.
    pub table: String,
}

/// Runs both scenarios (in parallel, one thread each, each with `overrides`) into
/// `out/<stem>/` and writes `out/comparison.md`.
pub fn run(scenarios: &Path, out: &Path, overrides: &[Override]) -> Result<PaperStudy, CliError> {
    let [with, without] = SCENARIOS.map(|f| {
        let path = scenarios.join(f);
        let stem = path
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default();
        load(&path, overrides).map(|s| (stem, s))
    });
    let (with, without) = (with?, without?);
    let multi = MultiProgress::with_draw_target(indicatif::ProgressDrawTarget::stderr());
    let (with, without) = std::thread::scope(|scope| {
        let [a, b] = [&with, &without].map(|(stem, s)| {
            let bar = multi.add(progress::simulated_time(s.settings.duration, stem));
            let dir = out.join(stem);
            scope.spawn(move || run_to_dir(s, &dir, &bar))
        });
        let join = |h: std::thread::ScopedJoinHandle<'_, _>| {
            h.join().unwrap_or_else(|p| std::panic::resume_unwind(p))
        };
        (join(a), join(b))
    });
    let (with, without) = (with?, without?);
    let table = comparison_markdown(&with, &without);
    write_text(out.join("comparison.md"), &table)?;
    Ok(PaperStudy {
        with,
        without,
        table,
    })
}
