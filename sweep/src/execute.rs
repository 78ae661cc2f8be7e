//! Running a sweep: every pending run on every core, journaled as it finishes.

use crate::journal::{Journal, JournalError};
use crate::outcome::{RunResult, panicked, run_one};
use crate::spec::{Criteria, Sweep};
use rayon::prelude::*;
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use teleop_sim::closed_loop::SimError;
use teleop_sim::family::TwoLink;
use teleop_sim::scenario::Scenario;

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

/// How one run is simulated and classified ([`run_one`]; tests substitute it).
type Simulate<'a> =
    dyn Fn(&Scenario<2, TwoLink>, &Criteria) -> Result<RunResult, SimError> + Sync + 'a;

/// The row of run `run` simulated by `simulate`; a panic is caught and recorded as the run's
/// outcome ([`crate::outcome::Outcome::Panicked`]), so one broken run never ends a sweep.
fn row_with(sweep: &Sweep, run: usize, simulate: &Simulate<'_>) -> Result<String, SweepError> {
    let s = sweep.scenario(run).map_err(SweepError::Spec)?;
    let r = match catch_unwind(AssertUnwindSafe(|| simulate(&s, &sweep.file.criteria))) {
        Ok(r) => r.map_err(|e| SweepError::Spec(format!("run {run}: {e}")))?,
        Err(payload) => panicked(&s, payload.as_ref()),
    };
    Ok(crate::row::row(&sweep.draw(run), &r))
}

/// The `runs.csv` row of run `run` (simulated now).
pub fn run_row(sweep: &Sweep, run: usize) -> Result<String, SweepError> {
    row_with(sweep, run, &run_one)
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
    /// Journal lines not trusted (their runs were run again), with the reasons.
    pub discarded: Vec<String>,
}

/// Runs every run of `sweep` not yet in `dir`'s journal on rayon's pool (all cores unless
/// `RAYON_NUM_THREADS` says otherwise), then writes `runs.csv`, `summary.md` and the figures.
/// `progress(done, total)` is called after each run (and once at the start).
pub fn run_sweep(
    sweep: &Sweep,
    dir: &Path,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Result<SweepOutput, SweepError> {
    run_sweep_with(sweep, dir, progress, &run_one)
}

fn run_sweep_with(
    sweep: &Sweep,
    dir: &Path,
    progress: &(dyn Fn(usize, usize) + Sync),
    simulate: &Simulate<'_>,
) -> Result<SweepOutput, SweepError> {
    sweep.check_all().map_err(SweepError::Spec)?;
    let journal = Journal::open(dir, sweep)?;
    let total = sweep.runs();
    let resumed = journal.len();
    let discarded = journal.discarded().to_vec();
    let pending: Vec<usize> = (0..total).filter(|r| !journal.contains(*r)).collect();
    progress(resumed, total);
    let journal = Mutex::new(journal);
    pending.par_iter().try_for_each(|&run| {
        let line = row_with(sweep, run, simulate)?;
        let mut j = journal.lock().unwrap_or_else(|p| p.into_inner());
        j.record(run, &line)?;
        progress(j.len(), total);
        Ok::<(), SweepError>(())
    })?;
    let journal = journal.into_inner().unwrap_or_else(|p| p.into_inner());
    let runs = journal.finish()?;
    let (summary, figures) = crate::report::write(dir, sweep)?;
    Ok(SweepOutput {
        runs,
        summary,
        figures,
        resumed,
        discarded,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::spec::SweepFile;

    const PAPER: &str = include_str!("../../scenarios/paper.toml");

    fn small() -> Sweep {
        let text = "name = \"t\"\nbase = \"paper.toml\"\nsamples = 5\nseed = 3\n\
                    [set.simulation]\nduration = 0.01\n\
                    [[parameter]]\nkey = \"hand.mass\"\ndistribution = \"uniform\"\nlow = 1.0\nhigh = 2.0\n";
        let file: SweepFile = toml::from_str(text).unwrap();
        Sweep::from_parts(file, text, PAPER).unwrap()
    }

    fn scratch(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("teleop-sweep-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        d
    }

    #[test]
    fn a_panicking_run_is_recorded_and_not_run_again() {
        let sweep = small();
        let dir = scratch("panic");
        let mass = |run: usize| sweep.scenario(run).unwrap().plant.hand.impedance.mass;
        // Run 2 panics; the others are simulated. Was: the panic ended the whole sweep.
        let first = |s: &Scenario<2, TwoLink>, c: &Criteria| {
            if s.plant.hand.impedance.mass == mass(2) {
                panic!("run 2 broke, 100% on purpose");
            }
            run_one(s, c)
        };
        let always = |_: &Scenario<2, TwoLink>, _: &Criteria| -> Result<RunResult, SimError> {
            panic!("must not run")
        };
        let hook = std::panic::take_hook();
        std::panic::set_hook(Box::new(|_| {})); // the panics are on purpose
        let out = run_sweep_with(&sweep, &dir, &|_, _| {}, &first);
        // Resumed from a journal holding every run, the panicked one too: nothing runs again
        // (a simulation that panics for every run would show in the table otherwise).
        let again = out.as_ref().ok().map(|out| {
            let text = std::fs::read_to_string(&out.runs).unwrap();
            let mut j = Journal::open(&dir, &sweep).unwrap();
            for (run, row) in text.lines().skip(1).enumerate() {
                j.record(run, row).unwrap();
            }
            drop(j);
            (text, run_sweep_with(&sweep, &dir, &|_, _| {}, &always))
        });
        std::panic::set_hook(hook);
        let (text, again) = again.unwrap_or_else(|| panic!("{:?}", out.err()));
        let rows: Vec<&str> = text.lines().collect();
        assert_eq!(rows.len(), 6);
        assert!(
            rows[3].starts_with("2,")
                && rows[3].contains(
                    ",panicked,,\"internal error (panic): run 2 broke, 100% on purpose\",,"
                ),
            "{}",
            rows[3]
        );
        assert_eq!(
            rows.iter().filter(|r| r.contains(",stable,")).count(),
            4,
            "{text}"
        );
        let again = again.unwrap();
        assert_eq!(again.resumed, 5);
        assert_eq!(std::fs::read_to_string(&again.runs).unwrap(), text);
        let _ = std::fs::remove_dir_all(&dir);
    }
}
