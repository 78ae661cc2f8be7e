//! One run of a sweep: simulated, classified, measured.
//!
//! - **stable**: the run reached its end; its metrics are computed over the recorded samples
//!   (post-settling means `t ≥ summary.settle_time` of the scenario);
//! - **diverged**: a signal became non-finite or exceeded the divergence limit, or the plant
//!   or controller failed for another reason than a singular pose (time and cause recorded);
//! - **singular**: an arm (true or nominal model) reached a kinematic singularity;
//! - **panicked**: the run hit an internal error (a panic, with its message): recorded like
//!   any outcome, so the sweep goes on and a resumed sweep does not run it again.
//!
//! A stable run is **converged** when its post-settling `max ‖Δx‖` and `max ‖Δf‖` are below the
//! sweep's criteria. The theorem conditions (Theorems 1–2 for the run's gains) *predict*
//! convergence; the report counts how often the prediction matches.

use plant_rapier::{RapierPlant, RapierSettings};
use teleop_core::{ArmError, ControllerError, TheoremReport};
use teleop_sim::closed_loop::{NativeSampled, SimError, Trajectory, run_sampled};
use teleop_sim::family::TwoLink;
use teleop_sim::plant::PlantError;
use teleop_sim::run::{native_controller, nominal_models, run_analytic};
use teleop_sim::scenario::{PlantKind, Scenario};
use teleop_sim::summary::DecayFit;

use crate::spec::Criteria;

/// How a run ended.
#[derive(Debug, Clone, PartialEq)]
pub enum Outcome {
    /// Reached the end.
    Stable(Metrics),
    /// Stopped: divergence or a failure.
    Diverged {
        /// When (s).
        time: f64,
        /// The signal or the error.
        cause: String,
    },
    /// An arm reached a singular pose.
    Singular {
        /// When (s).
        time: f64,
        /// The error.
        cause: String,
    },
    /// The simulation panicked (an internal error).
    Panicked {
        /// The panic's message.
        message: String,
    },
}

/// Metrics of a stable run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Metrics {
    /// `max ‖Δx‖` for `t ≥ settle` (m).
    pub max_dx_after: f64,
    /// RMS of `‖Δx‖` over the run (m).
    pub rms_dx: f64,
    /// `‖Δx‖` at the end (m).
    pub final_dx: f64,
    /// `max ‖Δf‖` for `t ≥ settle` (N).
    pub max_df_after: f64,
    /// `max ‖d − d̂‖` of the master for `t ≥ settle` (N).
    pub max_observer_error_master: f64,
    /// `max ‖d − d̂‖` of the slave for `t ≥ settle` (N).
    pub max_observer_error_slave: f64,
    /// Decay rate fitted to `ln ‖Δx‖` (1/s), see [`DecayFit`].
    pub decay_rate: Option<f64>,
}

/// One row of `runs.csv` besides the drawn values.
#[derive(Debug, Clone, PartialEq)]
pub struct RunResult {
    /// How it ended.
    pub outcome: Outcome,
    /// Whether every checkable condition of Theorems 1–2 holds for the run's gains.
    pub theorem_holds: bool,
    /// `κ2/κ1` (1/s), if it exists.
    pub rate_bound: Option<f64>,
    /// Stable and within the criteria.
    pub converged: bool,
}

/// Simulates `s` with the plant it names and the native controller.
pub fn simulate(s: &Scenario<2, TwoLink>) -> Result<Trajectory<2>, SimError> {
    match s.file.simulation.plant {
        PlantKind::Analytic => run_analytic(s, &mut |_| {}),
        PlantKind::Rapier => {
            let mut plant = RapierPlant::new(&s.plant, RapierSettings::from(&s.file.rapier))
                .map_err(|e| SimError::Settings(format!("rapier plant: {e}")))?;
            let mut c = NativeSampled::new(native_controller(s)?);
            run_sampled::<2, TwoLink, _, _>(
                &mut plant,
                &mut c,
                &nominal_models(s),
                &s.settings,
                &mut |_| {},
            )
        }
    }
}

fn is_singular(e: &SimError) -> bool {
    let arm = |a: &ArmError| matches!(a, ArmError::Singular { .. });
    match e {
        SimError::Plant(PlantError::Arm { source, .. }) => arm(source),
        SimError::Controller {
            source: ControllerError::Master(a) | ControllerError::Slave(a),
            ..
        } => arm(a),
        _ => false,
    }
}

fn time_of(e: &SimError) -> f64 {
    match e {
        SimError::Diverged { time, .. }
        | SimError::Controller { time, .. }
        | SimError::External { time, .. }
        | SimError::Plant(PlantError::Arm { time, .. }) => *time,
        _ => f64::NAN,
    }
}

/// Classifies a simulation result and computes the metrics.
pub fn classify(
    s: &Scenario<2, TwoLink>,
    result: Result<Trajectory<2>, SimError>,
    criteria: &Criteria,
) -> Result<RunResult, SimError> {
    let report = TheoremReport::new(&s.controller.gains);
    let outcome = match result {
        Ok(traj) => Outcome::Stable(metrics(&traj, s.file.summary.settle_time)),
        Err(e @ SimError::Settings(_)) => return Err(e),
        Err(e) if is_singular(&e) => Outcome::Singular {
            time: time_of(&e),
            cause: e.to_string(),
        },
        Err(SimError::Diverged { time, signal, .. }) => Outcome::Diverged {
            time,
            cause: signal.to_string(),
        },
        Err(e) => Outcome::Diverged {
            time: time_of(&e),
            cause: e.to_string(),
        },
    };
    let converged = match &outcome {
        Outcome::Stable(m) => m.max_dx_after < criteria.max_dx && m.max_df_after < criteria.max_df,
        _ => false,
    };
    Ok(RunResult {
        outcome,
        theorem_holds: report.all_hold(),
        rate_bound: report.rate_bound,
        converged,
    })
}

/// Metrics of a finished trajectory.
pub fn metrics(traj: &Trajectory<2>, settle: f64) -> Metrics {
    let s = &traj.samples;
    // Output times are multiples of the interval in floating point: keep the sample at the
    // settle time itself (as the run summary does).
    let after = settle - 1e-9 * settle.abs().max(1.0);
    let max_after = |f: &dyn Fn(&teleop_sim::closed_loop::Sample<2>) -> f64| {
        s.iter()
            .filter(|x| x.time >= after)
            .map(f)
            .fold(0.0, f64::max)
    };
    let norms: Vec<f64> = s.iter().map(|x| x.dx.norm()).collect();
    let times: Vec<f64> = s.iter().map(|x| x.time).collect();
    let floor = max_after(&|x| x.dx.norm());
    Metrics {
        max_dx_after: floor,
        rms_dx: (norms.iter().map(|n| n * n).sum::<f64>() / norms.len().max(1) as f64).sqrt(),
        final_dx: norms.last().copied().unwrap_or(f64::NAN),
        max_df_after: max_after(&|x| x.df.norm()),
        max_observer_error_master: max_after(&|x| (x.master.d - x.master.dhat).norm()),
        max_observer_error_slave: max_after(&|x| (x.slave.d - x.slave.dhat).norm()),
        decay_rate: DecayFit::fit(&times, &norms, floor).map(|f| f.rate),
    }
}

/// Runs `s` and classifies it.
pub fn run_one(s: &Scenario<2, TwoLink>, criteria: &Criteria) -> Result<RunResult, SimError> {
    classify(s, simulate(s), criteria)
}

/// The result of a run whose simulation panicked with `payload`: the theorem columns are
/// still those of its gains (or absent if their evaluation panics too).
pub fn panicked(s: &Scenario<2, TwoLink>, payload: &(dyn std::any::Any + Send)) -> RunResult {
    let message = payload
        .downcast_ref::<&str>()
        .map(|m| (*m).to_owned())
        .or_else(|| payload.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "a panic without a message".to_owned());
    let report = std::panic::catch_unwind(|| TheoremReport::new(&s.controller.gains)).ok();
    RunResult {
        outcome: Outcome::Panicked {
            message: format!("internal error (panic): {message}"),
        },
        theorem_holds: report.as_ref().is_some_and(|r| r.all_hold()),
        rate_bound: report.and_then(|r| r.rate_bound),
        converged: false,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector2;
    use teleop_sim::closed_loop::{Sample, SideSample};

    fn side() -> SideSample<2> {
        SideSample {
            q: Vector2::zeros(),
            x: Vector2::zeros(),
            force: Vector2::zeros(),
            f: Vector2::zeros(),
            d: Vector2::zeros(),
            dhat: Vector2::zeros(),
        }
    }

    #[test]
    fn metrics_of_known_signals() {
        // ‖Δx‖ = 0.5 e^{−2t} (a 3-4-5 vector), ‖Δf‖ = 0.2 constant, on a 0.01 s grid to 4 s.
        let traj = Trajectory {
            samples: (0..=400)
                .map(|k| {
                    let t = k as f64 * 0.01;
                    Sample {
                        time: t,
                        master: side(),
                        slave: side(),
                        dx: Vector2::new(0.3, 0.4) * (-2.0 * t).exp(),
                        dxd: Vector2::zeros(),
                        df: Vector2::new(0.12, 0.16),
                        contact: Default::default(),
                    }
                })
                .collect(),
        };
        let m = metrics(&traj, 1.0);
        // max after t = 1 s is at t = 1 s: 0.5 e^{−2}.
        assert!((m.max_dx_after - 0.5 * (-2.0f64).exp()).abs() < 1e-15);
        assert!((m.final_dx - 0.5 * (-8.0f64).exp()).abs() < 1e-15);
        assert!((m.max_df_after - 0.2).abs() < 1e-15);
        // RMS of 0.5 e^{−2t} on the grid: 0.5 sqrt(Σ e^{−0.04k} / 401), a geometric series.
        let q = (-0.04f64).exp();
        let rms = 0.5 * ((1.0 - q.powi(401)) / (1.0 - q) / 401.0).sqrt();
        assert!((m.rms_dx - rms).abs() < 1e-14);
        // Exactly exponential until the floor's window end: rate 2.
        assert!((m.decay_rate.unwrap() - 2.0).abs() < 1e-9);
    }

    #[test]
    fn singular_and_diverged_errors_are_told_apart() {
        let sing = SimError::Plant(PlantError::Arm {
            side: "slave",
            time: 0.25,
            source: ArmError::Singular {
                what: "|sin(q2)|",
                value: 1e-4,
                tolerance: 1e-3,
            },
        });
        assert!(is_singular(&sing));
        assert_eq!(time_of(&sing), 0.25);
        let div = SimError::Diverged {
            time: 0.01,
            signal: "master.f[1]",
            value: 2e6,
            limit: 1e6,
        };
        assert!(!is_singular(&div));
    }
}
