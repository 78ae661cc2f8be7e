//! SSP packages through `Package::from_bytes`. The seeds are packages written by
//! `teleop export-ssp` for shipped scenarios (`reader-fuzz/seeds/ssp/`), with one-byte stand-ins
//! for the FMUs (the reader does not open them).

use crate::driver::{Target, Verdict};
use crate::formats::{SSP, mutate_lines, mutate_zip};
use fmi_fuzz::rng::Rng;
use teleop_ssp::{Package, ParameterValue};

/// Exported packages, mutated as zip archives of XML documents.
pub struct Packages {
    seeds: Vec<Vec<u8>>,
}

impl Packages {
    /// Reads the seeds.
    pub fn new() -> Self {
        Self {
            seeds: super::files("reader-fuzz/seeds/ssp", "ssp")
                .into_iter()
                .map(|(_, b)| b)
                .collect(),
        }
    }
}

impl Default for Packages {
    fn default() -> Self {
        Self::new()
    }
}

impl Target for Packages {
    fn name(&self) -> &'static str {
        "ssp"
    }

    fn seeds(&self) -> &[Vec<u8>] {
        &self.seeds
    }

    fn mutate(&self, input: &[u8], rng: &mut Rng) -> Vec<u8> {
        mutate_zip(input, rng, &SSP, &mutate_lines)
    }

    /// Accepted packages promise finite numbers and every component's FMU in the archive.
    fn read(&self, input: &[u8]) -> Verdict {
        match Package::from_bytes(input) {
            Err(e) => Verdict::Refused(e.to_string()),
            Ok(p) => {
                let s = &p.structure;
                if let Some(c) = s.components.iter().find(|c| p.file(&c.source).is_none()) {
                    return Verdict::Broken(format!("component {} without its FMU", c.name));
                }
                let reals = s
                    .components
                    .iter()
                    .filter_map(|c| c.parameters.as_ref())
                    .flat_map(|set| &set.parameters)
                    .filter_map(|p| match p.value {
                        ParameterValue::Real(v) => Some(v),
                        _ => None,
                    });
                let experiment = s
                    .default_experiment
                    .iter()
                    .flat_map(|e| [e.start_time, e.stop_time, e.step_size]);
                match reals.chain(experiment).find(|v| !v.is_finite()) {
                    Some(v) => Verdict::Broken(format!("accepted the number {v}")),
                    None => Verdict::Accepted,
                }
            }
        }
    }
}
