//! From a scenario to a trajectory: which plant and which controller run.
//!
//! Continuous mode is one ODE of the analytic plant and the native controller (the scenario
//! validation rejects any other combination). Sampled mode takes any [`Plant`] and any
//! [`SampledController`]: adding a plant or a controller implementation is one match arm in
//! [`build_plant`] or [`build_controller`].

use crate::error::CliError;
use plant_rapier::{RapierPlant, RapierSettings};
use teleop_sim::closed_loop::{Mode, NativeSampled, SampledController, SimError, Trajectory};
use teleop_sim::plant::Plant;
use teleop_sim::run::{native_controller, nominal_models, run_analytic};
use teleop_sim::scenario::{ControllerKind, PlantKind, Scenario};

/// Runs the scenario with the plant and controller it names.
pub fn simulate(s: &Scenario, progress: &mut dyn FnMut(f64)) -> Result<Trajectory, CliError> {
    let sim_err = |source: SimError| CliError::Simulation {
        scenario: s.file.name.clone(),
        source,
    };
    match s.settings.mode {
        // Validated by `ScenarioFile::build`: analytic plant, native controller.
        Mode::Continuous => run_analytic(s, progress).map_err(sim_err),
        Mode::Sampled => {
            let mut plant = build_plant(s)?;
            let mut controller = build_controller(s)?;
            teleop_sim::closed_loop::run_sampled(
                plant.as_mut(),
                controller.as_mut(),
                &nominal_models(s),
                &s.settings,
                progress,
            )
            .map_err(sim_err)
        }
    }
}

/// The plant `simulation.plant` names, at its initial state.
pub fn build_plant(s: &Scenario) -> Result<Box<dyn Plant>, CliError> {
    match s.file.simulation.plant {
        PlantKind::Analytic => s
            .analytic_plant()
            .map(|p| Box::new(p) as Box<dyn Plant>)
            .map_err(|e| CliError::PlantBuild {
                plant: "analytic",
                message: e.to_string(),
            }),
        PlantKind::Rapier => {
            let settings = RapierSettings::from(&s.file.rapier);
            RapierPlant::new(&s.plant, settings)
                .map(|p| Box::new(p) as Box<dyn Plant>)
                .map_err(|e| CliError::PlantBuild {
                    plant: "rapier",
                    message: e.to_string(),
                })
        }
    }
}

/// The controller implementation `simulation.controller` names, for sampled mode.
pub fn build_controller(s: &Scenario) -> Result<Box<dyn SampledController>, CliError> {
    match s.file.simulation.controller {
        ControllerKind::Native => {
            let c = native_controller(s).map_err(|source| CliError::Simulation {
                scenario: s.file.name.clone(),
                source,
            })?;
            Ok(Box::new(NativeSampled::new(c)))
        }
        ControllerKind::Fmu => {
            // `simulation.fmu`, else the packaged FMU under ./target/fmu, else the one
            // `cargo xtask package` wrote for this checkout (respecting CARGO_TARGET_DIR).
            let path = s.file.simulation.fmu.clone().unwrap_or_else(|| {
                let local = std::path::PathBuf::from("target/fmu/dob_teleop.fmu");
                if local.is_file() {
                    local
                } else {
                    fmu_host::default_fmu_path()
                }
            });
            match fmu_host::FmuController::from_scenario(&path, s) {
                Ok(c) => Ok(Box::new(c)),
                Err(fmu_host::HostError::Io { source, .. }) => Err(CliError::Io { path, source }),
                Err(e) => Err(CliError::Simulation {
                    scenario: s.file.name.clone(),
                    source: SimError::External {
                        time: 0.0,
                        message: format!("FMU {}: {e}", path.display()),
                    },
                }),
            }
        }
    }
}
