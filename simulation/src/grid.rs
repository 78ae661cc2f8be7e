//! How large a run may be: the limits on its time grid, checked where the grid is decided.
//!
//! A run's `duration`, `step`, `controller_period` and `output_interval` decide how many
//! integration steps it takes and how many samples it records (the trajectory it keeps in
//! memory). Both counts are computed here in floating point and compared with [`MAX_STEPS`]
//! and [`MAX_SAMPLES`] *before* any of them becomes an integer: `f64 as usize` saturates, so
//! a count of `1e301` would otherwise become `usize::MAX`, pass every later check, and hang
//! the loop (or, as the size of the trajectory's allocation, abort the process).
//!
//! The scenario's validation ([`crate::scenario`]) calls [`run_size`] with its keys, and so do
//! the loops that take a [`crate::closed_loop::LoopSettings`] from elsewhere; the
//! co-simulation master checks the counts it is given with [`check_counts`]. The trajectory
//! preallocates at most [`PREALLOCATED_SAMPLES`] samples, so no allocation is ever sized
//! from a count alone.

/// At most this many integration steps per run (RK4 or W-method steps of `simulation.step`,
/// over every controller period): about an hour of the paper's continuous run at 1 GHz of
/// steps would be 3.6e10, so 1e9 is far above any study and far below a hang.
pub const MAX_STEPS: f64 = 1e9;

/// At most this many recorded samples per run: a sample of two-link arms is 272 bytes
/// (three links: about 400), so the limit keeps a trajectory below 4 GB of memory.
pub const MAX_SAMPLES: f64 = 1e7;

/// The trajectory reserves room for at most this many samples up front and grows beyond
/// (runs of the shipped scenarios record ≤ 10⁴ samples and never grow).
pub const PREALLOCATED_SAMPLES: usize = 1 << 16;

/// A grid beyond the limits, naming the scenario keys that decide it.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{key}: {message}")]
pub struct GridError {
    /// The keys, e.g. `simulation.duration / simulation.step`.
    pub key: &'static str,
    /// The count and the limit.
    pub message: String,
}

/// The size of a run's grid, within the limits.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RunSize {
    /// Integration steps.
    pub steps: u64,
    /// Recorded samples (the first at the start time included).
    pub samples: u64,
}

/// `big / small` (both positive and finite, as validated before) rounded, if it is at most
/// `limit`; else the error naming `key`, the count and the limit.
fn count(
    key: &'static str,
    what: &str,
    (big, small): (f64, f64),
    limit: f64,
) -> Result<f64, GridError> {
    let n = (big / small).round();
    // Written so that a NaN count fails too.
    if n <= limit {
        Ok(n)
    } else {
        Err(GridError {
            key,
            message: format!(
                "{big} s / {small} s is {n:e} {what}, more than the {limit:e} a run may take"
            ),
        })
    }
}

/// The integration steps and recorded samples of a run of `duration` in steps of `step`,
/// recording every `output_interval`; `period` is the controller period when the run advances
/// period by period (sampled mode, or any run through an FMU), `None` for the continuous
/// loop. Refuses a grid of more than [`MAX_STEPS`] steps or [`MAX_SAMPLES`] samples, naming
/// the keys (`simulation.duration`, `simulation.step`, …) and the limit.
pub fn run_size(
    duration: f64,
    step: f64,
    output_interval: f64,
    period: Option<f64>,
) -> Result<RunSize, GridError> {
    let steps = match period {
        None => count(
            "simulation.duration / simulation.step",
            "integration steps",
            (duration, step),
            MAX_STEPS,
        )?,
        Some(h) => {
            // As the sampled loop counts them: whole periods, whole substeps in each.
            let substeps = count(
                "simulation.controller_period / simulation.step",
                "integration steps per controller period",
                (h, step),
                MAX_STEPS,
            )?;
            let periods = count(
                "simulation.duration / simulation.controller_period",
                "controller periods",
                (duration, h),
                MAX_STEPS,
            )?;
            let steps = periods * substeps;
            if steps.is_nan() || steps > MAX_STEPS {
                return Err(GridError {
                    key: "simulation.duration / simulation.step",
                    message: format!(
                        "{periods:e} controller periods of {substeps:e} steps of {step} s are \
                         {steps:e} integration steps, more than the {MAX_STEPS:e} a run may take"
                    ),
                });
            }
            steps
        }
    };
    // The first sample is at the start time: one more than the intervals.
    let samples = (duration / output_interval).round() + 1.0;
    if samples.is_nan() || samples > MAX_SAMPLES {
        return Err(GridError {
            key: "simulation.duration / simulation.output_interval",
            message: format!(
                "{duration} s / {output_interval} s is {samples:e} recorded samples, more than \
                 the {MAX_SAMPLES:e} a run may record"
            ),
        });
    }
    Ok(RunSize {
        steps: steps as u64,
        samples: samples as u64,
    })
}

/// Checks the counts a co-simulation is given directly: at most [`MAX_STEPS`] communication
/// steps and [`MAX_SAMPLES`] recorded samples (`periods / record_every + 1`, with
/// `record_every ≥ 1`).
pub fn check_counts(periods: usize, record_every: usize) -> Result<(), GridError> {
    let samples = (periods / record_every.max(1)) as f64 + 1.0;
    if periods as f64 > MAX_STEPS {
        return Err(GridError {
            key: "simulation.duration / simulation.controller_period",
            message: format!(
                "{periods} communication steps, more than the {MAX_STEPS:e} a run may take"
            ),
        });
    }
    if samples > MAX_SAMPLES {
        return Err(GridError {
            key: "simulation.duration / simulation.output_interval",
            message: format!(
                "{samples} recorded samples, more than the {MAX_SAMPLES:e} a run may record"
            ),
        });
    }
    Ok(())
}

/// The capacity to reserve for a trajectory of `samples` samples.
pub fn preallocation(samples: usize) -> usize {
    samples.min(PREALLOCATED_SAMPLES)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::{Check, parse};

    const PAPER: &str = include_str!("../../scenarios/paper.toml");
    const SAMPLED: &str = include_str!("../../scenarios/three-link-sampled.toml");

    /// `text` with `simulation.<key> = value`.
    fn with(text: &str, key: &str, value: f64) -> String {
        let mut t: toml::Table = toml::from_str(text).unwrap();
        let sim = t["simulation"].as_table_mut().unwrap();
        sim.insert(key.into(), toml::Value::Float(value));
        toml::to_string(&t).unwrap()
    }

    #[test]
    fn a_huge_duration_is_refused_naming_the_keys_and_the_limit() {
        // Was: "memory allocation of 272000000000272 bytes failed" (abort) from the
        // trajectory's preallocation of 1e9 s / 1e-3 s samples.
        for base in [PAPER, SAMPLED] {
            let e = parse(&with(base, "duration", 1e9), Check).unwrap_err();
            assert!(e.contains("simulation.duration"), "{e}");
            assert!(e.contains("1e9"), "the limit is named: {e}");
        }
    }

    #[test]
    fn a_tiny_step_is_refused_instead_of_hanging() {
        // Was: 1e-3 / 1e-300 saturated to usize::MAX, the whole-multiple check passed and the
        // loop ran without end.
        for base in [PAPER, SAMPLED] {
            let e = parse(&with(base, "step", 1e-300), Check).unwrap_err();
            assert!(e.contains("simulation.step"), "{e}");
            assert!(e.contains("integration steps") && e.contains("1e9"), "{e}");
        }
    }

    #[test]
    fn too_many_recorded_samples_are_refused() {
        // 1e5 s at 1e-4 s steps is 1e9 steps (the limit itself, accepted), recorded every
        // 1e-3 s: 1e8 samples, ten times the sample limit.
        let t = with(&with(PAPER, "duration", 1e5), "output_interval", 1e-3);
        let e = parse(&t, Check).unwrap_err();
        assert!(
            e.contains("simulation.output_interval") && e.contains("1e7"),
            "{e}"
        );
        // Recorded every 1e-2 s: 1e7 + 1 samples, one above; every 2e-2 s: accepted.
        let e = parse(&with(&t, "output_interval", 1e-2), Check).unwrap_err();
        assert!(e.contains("recorded samples"), "{e}");
        parse(&with(&t, "output_interval", 2e-2), Check).unwrap();
    }

    #[test]
    fn the_limits_are_exact() {
        // 1e9 steps is allowed, 1e9 + 1 is not (1e5 s / 1e-4 s = 1e9 exactly in f64).
        assert_eq!(run_size(1e5, 1e-4, 1.0, None).unwrap().steps, 1_000_000_000);
        assert!(run_size(1e5 + 1e-4, 1e-4, 1.0, None).is_err());
        // Sampled: 10 s of 1 ms periods of 10 substeps = 1e5 steps; 10 s / 1 ms + 1 samples.
        let s = run_size(10.0, 1e-4, 1e-3, Some(1e-3)).unwrap();
        assert_eq!((s.steps, s.samples), (100_000, 10_001));
        // A period longer than the run still counts its substeps (one rounded period).
        assert!(run_size(1.0, 1e-12, 1.0, Some(1.4)).is_err());
        assert!(check_counts(usize::MAX, 1).is_err());
        assert!(check_counts(1_000_000_000, 1).is_err(), "1e9 + 1 samples");
        check_counts(1_000_000_000, 1000).unwrap();
        assert_eq!(preallocation(usize::MAX), PREALLOCATED_SAMPLES);
    }
}
