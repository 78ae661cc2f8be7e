//! Running a sweep: every pending run on every core, journaled as it finishes.

use crate::journal::{Journal, JournalError};
use crate::outcome::run_one;
use crate::spec::Sweep;
use rayon::prelude::*;
use std::path::{Path, PathBuf};
use std::sync::Mutex;

/// Why a sweep stopped.
#[derive(Debug, thiserror::Error)]
pub enum SweepError {
    /// The sweep file or one of its runs is invalid (the message names the key).
    #[error("{0}")]
    Spec(String),
    /// The output directory.
    #[error("{0}")]
    Journal(#[from] JournalError),
    /// A figure or the report could not be written.
    #[error("{0}")]
    Report(String),
}

/// The `runs.csv` row of run `run` (simulated now).
pub fn run_row(sweep: &Sweep, run: usize) -> Result<String, SweepError> {
    let s = sweep.scenario(run).map_err(SweepError::Spec)?;
    let r = run_one(&s, &sweep.file.criteria)
        .map_err(|e| SweepError::Spec(format!("run {run}: {e}")))?;
    Ok(crate::journal::row(&sweep.draw(run), &r))
}

/// What [`run_sweep`] wrote.
#[derive(Debug, Clone, PartialEq)]
pub struct SweepOutput {
    /// `runs.csv`.
    pub runs: PathBuf,
    /// `summary.md`.
    pub summary: PathBuf,
    /// The figures.
    pub figures: Vec<PathBuf>,
    /// Runs found in the journal and not run again.
    pub resumed: usize,
}

/// Runs every run of `sweep` not yet in `dir`'s journal on rayon's pool (all cores unless
/// `RAYON_NUM_THREADS` says otherwise), then writes `runs.csv`, `summary.md` and the figures.
/// `progress(done, total)` is called after each run (and once at the start).
pub fn run_sweep(
    sweep: &Sweep,
    dir: &Path,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Result<SweepOutput, SweepError> {
    sweep.check_all().map_err(SweepError::Spec)?;
    let journal = Journal::open(dir, sweep)?;
    let total = sweep.runs();
    let resumed = journal.len();
    let pending: Vec<usize> = (0..total).filter(|r| !journal.contains(*r)).collect();
    progress(resumed, total);
    let journal = Mutex::new(journal);
    pending.par_iter().try_for_each(|&run| {
        let line = run_row(sweep, run)?;
        let mut j = journal.lock().unwrap_or_else(|p| p.into_inner());
        j.record(run, &line)?;
        progress(j.len(), total);
        Ok::<(), SweepError>(())
    })?;
    let journal = journal.into_inner().unwrap_or_else(|p| p.into_inner());
    let runs = journal.finish(dir, sweep)?;
    let (summary, figures) = crate::report::write(dir, sweep)?;
    Ok(SweepOutput {
        runs,
        summary,
        figures,
        resumed,
    })
}
