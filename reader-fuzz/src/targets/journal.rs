//! Sweep journals (`runs.journal`) through `Journal::open`, as a resumed sweep reads them.
//!
//! The seeds are journals of the shipped sweeps written by the journal itself, with rows of
//! every outcome made by the row writer from made-up results (a journal's rows are checked
//! against the sweep's draws and re-written, not re-simulated, so made-up results are as good
//! as simulated ones here). Mutations are line-level, field-level (a field replaced, the
//! checksum made to match again or not) or bytes.

use crate::driver::{INTERESTING_REALS, Target, Verdict, mutate_bytes};
use crate::formats::mutate_lines;
use fmi_fuzz::rng::Rng;
use std::path::PathBuf;
use teleop_sweep::Sweep;
use teleop_sweep::journal::{JOURNAL, Journal, checksum};
use teleop_sweep::outcome::{Metrics, Outcome, RunResult};
use teleop_sweep::row::row;

/// Journals of the shipped sweeps.
pub struct Journals {
    sweeps: Vec<Sweep>,
    seeds: Vec<Vec<u8>>,
}

fn made_up(run: usize) -> RunResult {
    let outcome = match run % 4 {
        0 => Outcome::Stable(Metrics {
            max_dx_after: 1e-4 * run as f64,
            rms_dx: 0.1 + 0.2,
            final_dx: 3e-5,
            max_df_after: 0.25,
            max_observer_error_master: 1.5,
            max_observer_error_slave: 2.5,
            decay_rate: run.is_multiple_of(8).then_some(2.153),
        }),
        1 => Outcome::Diverged {
            time: 0.125,
            cause: "master.f[1]".into(),
        },
        2 => Outcome::Singular {
            time: f64::NAN,
            cause: "plant: slave: |sin(q2)| = 1e-4, \"tolerance\" 1e-3".into(),
        },
        _ => Outcome::Panicked {
            message: "internal error (panic): index out of bounds".into(),
        },
    };
    RunResult {
        converged: matches!(outcome, Outcome::Stable(_)) && run.is_multiple_of(8),
        outcome,
        theorem_holds: !run.is_multiple_of(3),
        rate_bound: (!run.is_multiple_of(5)).then_some(0.3),
    }
}

/// A scratch directory of this process and thread.
fn scratch() -> PathBuf {
    std::env::temp_dir().join(format!(
        "reader-fuzz-journal-{}-{:?}",
        std::process::id(),
        std::thread::current().id()
    ))
}

impl Journals {
    /// Writes the seeds: for each shipped sweep, a journal of its first runs.
    pub fn new() -> Self {
        let dir = scratch();
        let mut sweeps = Vec::new();
        let mut seeds = Vec::new();
        for (path, _) in super::files("sweeps", "toml") {
            let sweep = Sweep::load(&path).unwrap_or_else(|e| panic!("{e}"));
            let _ = std::fs::remove_dir_all(&dir);
            let mut j = Journal::open(&dir, &sweep).unwrap_or_else(|e| panic!("{e}"));
            for run in 0..sweep.runs().min(12) {
                j.record(run, &row(&sweep.draw(run), &made_up(run)))
                    .unwrap_or_else(|e| panic!("{e}"));
            }
            drop(j);
            seeds.push(std::fs::read(dir.join(JOURNAL)).unwrap_or_else(|e| panic!("{e}")));
            sweeps.push(sweep);
        }
        let _ = std::fs::remove_dir_all(&dir);
        Self { sweeps, seeds }
    }

    /// The sweep a journal belongs to (its first line names it); the first if none.
    fn sweep_of(&self, input: &[u8]) -> &Sweep {
        let first = input.split(|b| *b == b'\n').next().unwrap_or_default();
        self.sweeps
            .iter()
            .zip(&self.seeds)
            .find(|(_, s)| s.split(|b| *b == b'\n').next() == Some(first))
            .map_or(&self.sweeps[0], |(w, _)| w)
    }
}

impl Default for Journals {
    fn default() -> Self {
        Self::new()
    }
}

impl Target for Journals {
    fn name(&self) -> &'static str {
        "journal"
    }

    fn seeds(&self) -> &[Vec<u8>] {
        &self.seeds
    }

    /// Line mutations, or one field of a row replaced (and its checksum recomputed in half
    /// the cases, to reach the row's verification).
    fn mutate(&self, input: &[u8], rng: &mut Rng) -> Vec<u8> {
        let Ok(text) = std::str::from_utf8(input) else {
            return mutate_bytes(input, rng);
        };
        let mut lines: Vec<String> = text.split_inclusive('\n').map(str::to_owned).collect();
        if lines.len() < 3 || rng.chance(0.5) {
            return mutate_lines(input, rng);
        }
        let sweep = self.sweep_of(input);
        let i = 2 + rng.index(lines.len() - 2);
        let body = lines[i].trim_end_matches('\n');
        let Some((row, _)) = body.rsplit_once(',') else {
            return mutate_lines(input, rng);
        };
        let mut fields: Vec<String> = row.split(',').map(str::to_owned).collect();
        let k = rng.index(fields.len());
        fields[k] = match rng.below(4) {
            0 => format!("{:?}", rng.pick(&INTERESTING_REALS)),
            1 => String::new(),
            2 => rng
                .pick(&[
                    "true", "false", "stable", "panicked", "\"a,b\"", "\"", "0.10",
                ])
                .to_string(),
            _ => (rng.below(40)).to_string(),
        };
        let row = fields.join(",");
        let sum = if rng.chance(0.5) {
            checksum(sweep, &row)
        } else {
            format!("{:016x}", rng.next_u64())
        };
        lines[i] = format!("{row},{sum}\n");
        lines.concat().into_bytes()
    }

    /// Accepted journals promise rows for runs of the sweep only.
    fn read(&self, input: &[u8]) -> Verdict {
        let sweep = self.sweep_of(input);
        let dir = scratch();
        let _ = std::fs::create_dir_all(&dir);
        if let Err(e) = std::fs::write(dir.join(JOURNAL), input) {
            return Verdict::Broken(format!("the scratch journal: {e}"));
        }
        match Journal::open(&dir, sweep) {
            Err(e) => Verdict::Refused(e.to_string()),
            Ok(j) if j.done().all(|r| r < sweep.runs()) => {
                if j.discarded().iter().all(|d| d.starts_with("line ")) {
                    Verdict::Accepted
                } else {
                    Verdict::Broken(format!("a dropped line not named: {:?}", j.discarded()))
                }
            }
            Ok(_) => Verdict::Broken("a run beyond the sweep".into()),
        }
    }
}
