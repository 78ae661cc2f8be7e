//! Running a scenario on the analytic plant with the native controller.
//!
//! Other combinations (rapier plant, FMU controller) are assembled by the `teleop` CLI from
//! the same pieces: [`crate::closed_loop::run_sampled`] takes any plant and any controller.

use crate::closed_loop::{
    Mode, NativeController, NativeSampled, NominalModels, SimError, Trajectory, run_continuous,
    run_sampled,
};
use crate::family::{ThreeLink, TwoLink};
use crate::scenario::{Scenario, THREE, ThreeLinkScenario};
use teleop_core::TwoLinkArm;

/// Builds the native controller of a scenario.
pub fn native_controller(s: &Scenario) -> Result<NativeController<2, TwoLink>, SimError> {
    NativeController::<2, TwoLink>::new(s.controller)
        .map_err(|source| SimError::Controller { time: 0.0, source })
}

/// The nominal models of a scenario.
pub fn nominal_models(s: &Scenario) -> NominalModels<2, TwoLinkArm> {
    NominalModels {
        master: s.controller.master,
        slave: s.controller.slave,
    }
}

/// Runs the scenario on the analytic plant with the native controller in its mode.
pub fn run_analytic(
    s: &Scenario,
    progress: &mut dyn FnMut(f64),
) -> Result<Trajectory<2>, SimError> {
    let controller = native_controller(s)?;
    let mut plant = s.analytic_plant()?;
    match s.settings.mode {
        Mode::Continuous => run_continuous(&mut plant, &controller, &s.settings, progress),
        Mode::Sampled => {
            let mut c = NativeSampled::new(controller);
            run_sampled::<2, TwoLink, _, _>(
                &mut plant,
                &mut c,
                &nominal_models(s),
                &s.settings,
                progress,
            )
        }
    }
}

/// Runs a three-link scenario on the analytic plant with the native controller in its mode:
/// continuous (the 6 × 6 loop solve) or sampled.
pub fn run_three_link(
    s: &ThreeLinkScenario,
    progress: &mut dyn FnMut(f64),
) -> Result<Trajectory<THREE>, SimError> {
    let controller = teleop_core::DobController::new(s.controller)
        .map_err(|source| SimError::Controller { time: 0.0, source })?;
    let mut plant = s.analytic_plant()?;
    match s.settings.mode {
        Mode::Continuous => run_continuous(&mut plant, &controller, &s.settings, progress),
        Mode::Sampled => {
            let nominal = NominalModels {
                master: s.controller.master,
                slave: s.controller.slave,
            };
            let mut c = NativeSampled::new(controller);
            run_sampled::<THREE, ThreeLink, _, _>(
                &mut plant,
                &mut c,
                &nominal,
                &s.settings,
                progress,
            )
        }
    }
}
