//! Scenario files (`scenarios/*.toml`) through the public parse-and-validate entry point.

use super::{TomlSeeds, text};
use crate::driver::{Target, Verdict};
use fmi_fuzz::rng::Rng;
use teleop_sim::closed_loop::Mode;
use teleop_sim::grid::run_size;
use teleop_sim::scenario::{Check, parse};

/// The shipped scenarios, mutated as TOML.
pub struct Scenarios(TomlSeeds);

impl Scenarios {
    /// Reads the seeds.
    pub fn new() -> Self {
        Self(TomlSeeds::new("scenarios"))
    }
}

impl Default for Scenarios {
    fn default() -> Self {
        Self::new()
    }
}

impl Target for Scenarios {
    fn name(&self) -> &'static str {
        "scenario"
    }

    fn seeds(&self) -> &[Vec<u8>] {
        self.0.seeds()
    }

    fn mutate(&self, input: &[u8], rng: &mut Rng) -> Vec<u8> {
        self.0.mutate(input, rng)
    }

    /// Accepted scenarios promise a grid within the run limits.
    fn read(&self, input: &[u8]) -> Verdict {
        let text = match text(input) {
            Ok(t) => t,
            Err(refused) => return refused,
        };
        match parse(text, Check) {
            Err(e) => Verdict::Refused(e),
            Ok(g) => {
                let period = (g.mode == Mode::Sampled).then_some(g.controller_period);
                match run_size(g.duration, g.step, g.output_interval, period) {
                    Ok(_) => Verdict::Accepted,
                    Err(e) => Verdict::Broken(format!("accepted beyond the limits: {e}")),
                }
            }
        }
    }
}
