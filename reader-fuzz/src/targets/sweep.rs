//! Sweep files (`sweeps/*.toml`) through `Sweep::parse`, their base scenarios read from disk
//! as `teleop sweep` reads them.

use super::{TomlSeeds, text};
use crate::driver::{Target, Verdict};
use fmi_fuzz::rng::Rng;
use std::path::PathBuf;
use teleop_sweep::Sweep;
use teleop_sweep::spec::MAX_RUNS;

/// The shipped sweeps, mutated as TOML; their base scenarios are read from `dir`.
pub struct Sweeps {
    toml: TomlSeeds,
    dir: PathBuf,
}

impl Sweeps {
    /// Reads the seeds.
    pub fn new() -> Self {
        Self {
            toml: TomlSeeds::new("sweeps"),
            dir: super::workspace().join("sweeps"),
        }
    }
}

impl Default for Sweeps {
    fn default() -> Self {
        Self::new()
    }
}

impl Target for Sweeps {
    fn name(&self) -> &'static str {
        "sweep"
    }

    fn seeds(&self) -> &[Vec<u8>] {
        self.toml.seeds()
    }

    fn mutate(&self, input: &[u8], rng: &mut Rng) -> Vec<u8> {
        self.toml.mutate(input, rng)
    }

    /// Accepted sweeps promise at most [`MAX_RUNS`] runs and a draw for the last one.
    fn read(&self, input: &[u8]) -> Verdict {
        let text = match text(input) {
            Ok(t) => t,
            Err(refused) => return refused,
        };
        match Sweep::parse(text, &self.dir) {
            Err(e) => Verdict::Refused(e),
            Ok(s) if !(1..=MAX_RUNS).contains(&s.runs()) => {
                Verdict::Broken(format!("{} runs accepted", s.runs()))
            }
            Ok(s) => {
                let last = s.draw(s.runs() - 1);
                if last.values.len() == s.parameters.len() {
                    Verdict::Accepted
                } else {
                    Verdict::Broken("a draw without a value per parameter".into())
                }
            }
        }
    }
}
