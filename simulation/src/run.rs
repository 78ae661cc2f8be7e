//! Running a scenario on the analytic plant with the native controller.
//!
//! Other combinations (rapier plant, FMU controller) are assembled by the `teleop` CLI from
//! the same pieces: [`crate::closed_loop::run_sampled`] takes any plant and any controller.

use crate::closed_loop::{
    Mode, NativeController, NativeSampled, NominalModels, SimError, Trajectory, run_continuous,
    run_sampled,
};
use crate::family::ArmFamily;
use crate::scenario::Scenario;

/// Builds the native controller of a scenario.
pub fn native_controller<const N: usize, F: ArmFamily<N>>(
    s: &Scenario<N, F>,
) -> Result<NativeController<N, F>, SimError> {
    NativeController::<N, F>::new(s.controller)
        .map_err(|source| SimError::Controller { time: 0.0, source })
}

/// The nominal models of a scenario.
pub fn nominal_models<const N: usize, F: ArmFamily<N>>(
    s: &Scenario<N, F>,
) -> NominalModels<N, F::Arm> {
    NominalModels {
        master: s.controller.master,
        slave: s.controller.slave,
    }
}

/// Runs the scenario on the analytic plant with the native controller in its mode:
/// continuous (the `2N × 2N` loop solve at every stage) or sampled.
pub fn run_analytic<const N: usize, F: ArmFamily<N>>(
    s: &Scenario<N, F>,
    progress: &mut dyn FnMut(f64),
) -> Result<Trajectory<N>, SimError> {
    let controller = native_controller(s)?;
    let mut plant = s.analytic_plant()?;
    match s.settings.mode {
        Mode::Continuous => run_continuous(&mut plant, &controller, &s.settings, progress),
        Mode::Sampled => {
            let mut c = NativeSampled::new(controller);
            run_sampled::<N, F, _, _>(
                &mut plant,
                &mut c,
                &nominal_models(s),
                &s.settings,
                progress,
            )
        }
    }
}
