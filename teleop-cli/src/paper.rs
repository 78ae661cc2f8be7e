//! `teleop paper`: the paper's Section IV with and without the disturbance observers.

use crate::error::CliError;
use crate::outputs::{load, run_to_dir, write_text};
use crate::progress;
use crate::report::comparison_markdown;
use crate::shipped::{self, Source};
use indicatif::MultiProgress;
use std::path::Path;
use teleop_sim::scenario::Override;
use teleop_sim::summary::Summary;

/// The two scenarios, with and without the observers (shipped, or files `<name>.toml` of a
/// directory).
pub const SCENARIOS: [&str; 2] = ["paper", "paper-no-dob"];

/// The two scenarios: the files of `dir`, or without it the shipped ones.
pub fn sources(dir: Option<&Path>) -> Result<[Source; 2], CliError> {
    let [with, without] = SCENARIOS.map(|name| match dir {
        Some(dir) => Ok(Source::File(dir.join(format!("{name}.toml")))),
        None => shipped::by_name(name).map(Source::Shipped),
    });
    Ok([with?, without?])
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

/// Runs both scenarios ([`sources`]; in parallel, one thread each, each with `overrides`)
/// into `out/<stem>/` and writes `out/comparison.md`.
pub fn run(
    scenarios: &[Source; 2],
    out: &Path,
    overrides: &[Override],
) -> Result<PaperStudy, CliError> {
    let [with, without] = scenarios
        .each_ref()
        .map(|source| load(source, overrides).map(|s| (source.stem(), s)));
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
