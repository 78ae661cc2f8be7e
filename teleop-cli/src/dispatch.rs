//! From a scenario to a trajectory: which plant and which controller run, in which loop.
//!
//! - Continuous mode with the native controller and the native plant is one ODE of the
//!   analytic plant and the controller (the loop re-solved at every integrator stage).
//! - Sampled mode with the native plant (either backend) and the sampled coupling takes any
//!   [`Plant`] and any [`SampledController`] (native or the FMU) in
//!   [`teleop_sim::closed_loop::run_sampled`]: adding a plant or a controller implementation
//!   is one match arm in [`build_plant`] or [`build_controller`].
//! - Everything else (site FMUs, `simulation.coupling` other than the mode's default on the
//!   native plant, continuous mode through the controller FMU) runs in the co-simulation
//!   master through [`teleop_system::system::run_system`], each part native or an FMU. Continuous
//!   mode there is the exact coupling: the acceleration/force loop solved at every
//!   communication point from the components' directional derivatives, the commands held
//!   over the controller period.

use crate::error::CliError;
use plant_rapier::{RapierPlant, RapierSettings};
use std::path::{Path, PathBuf};
use teleop_core::TwoLinkArm;
use teleop_sim::closed_loop::{Mode, NativeSampled, SampledController, SimError, Trajectory};
use teleop_sim::cosim::Coupling;
use teleop_sim::family::{ArmFamily, ThreeLink, TwoLink};
use teleop_sim::plant::Plant;
use teleop_sim::run::{native_controller, nominal_models, run_analytic};
use teleop_sim::scenario::{ControllerKind, PlantKind, Scenario, SitesKind};

/// The arm families the commands run: how a scenario of the family becomes a trajectory.
pub trait Runs<const N: usize>: teleop_sim::family::ArmFamily<N> {
    /// Runs the scenario with the plant, controller and coupling it names.
    fn simulate(
        s: &Scenario<N, Self>,
        progress: &mut dyn FnMut(f64),
    ) -> Result<Trajectory<N>, CliError>;
}

impl Runs<2> for TwoLink {
    fn simulate(
        s: &Scenario<2, Self>,
        progress: &mut dyn FnMut(f64),
    ) -> Result<Trajectory<2>, CliError> {
        simulate(s, progress)
    }
}

impl Runs<3> for ThreeLink {
    fn simulate(
        s: &Scenario<3, Self>,
        progress: &mut dyn FnMut(f64),
    ) -> Result<Trajectory<3>, CliError> {
        simulate_three_link(s, progress)
    }
}

/// Runs the scenario with the plant, controller and coupling it names (module docs).
pub fn simulate(
    s: &Scenario<2, TwoLink>,
    progress: &mut dyn FnMut(f64),
) -> Result<Trajectory<2>, CliError> {
    let sim_err = |source: SimError| CliError::Simulation {
        scenario: s.file.name.clone(),
        source,
    };
    let sim = &s.file.simulation;
    let native_plant = sim.sites == SitesKind::Native;
    match (s.settings.mode, s.coupling()) {
        // Validated by `ScenarioFile::build`: the analytic plant.
        (Mode::Continuous, _) if native_plant && sim.controller == ControllerKind::Native => {
            run_analytic(s, progress).map_err(sim_err)
        }
        (Mode::Sampled, Coupling::Sampled) if native_plant => {
            let mut plant = build_plant(s)?;
            let mut controller = build_controller(s)?;
            teleop_sim::closed_loop::run_sampled::<2, TwoLink, _, _>(
                plant.as_mut(),
                controller.as_mut(),
                &nominal_models(s),
                &s.settings,
                progress,
            )
            .map_err(sim_err)
        }
        (_, coupling) => co_simulate(s, coupling, progress),
    }
}

/// Runs a three-link scenario: continuous mode with the native controller on the analytic
/// plant in one ODE; sampled mode with the native controller on either plant in
/// `run_sampled`; the controller FMU or another coupling over the analytic sites in the
/// co-simulation master (`run_parts`); the site FMUs (`master_site_3link`,
/// `slave_site_3link`, or `master_site_rapier_3link`, `slave_site_rapier_3link` on rapier;
/// parameters from `plant_fmu::start_values`) in the co-simulation
/// master too, with the native controller or its FMU.
pub fn simulate_three_link(
    s: &Scenario<3, ThreeLink>,
    progress: &mut dyn FnMut(f64),
) -> Result<Trajectory<3>, CliError> {
    use teleop_sim::analytic_site::AnalyticSite;
    use teleop_sim::closed_loop::NominalModels;
    use teleop_sim::plant::Side;
    use teleop_sim::site::SiteSpec;
    use teleop_system::system::{ControllerPart, Parts, SitePart, SystemError, SystemGrid};
    let sim = &s.file.simulation;
    let scenario = || s.file.name.clone();
    let sim_err = |source: SimError| CliError::Simulation {
        scenario: scenario(),
        source,
    };
    let controller = || {
        teleop_core::DobController::new(s.controller)
            .map_err(|source| sim_err(SimError::Controller { time: 0.0, source }))
    };
    let nominal = NominalModels {
        master: s.controller.master,
        slave: s.controller.slave,
    };
    let native_sites = sim.sites == SitesKind::Native;
    let site_parameters = if native_sites {
        None
    } else {
        Some(crate::export::site_parameters(s)?)
    };
    let [master_fmu, slave_fmu] = teleop_system::system::site_fmus::<3, ThreeLink>(sim.plant);
    let site_paths = [
        fmu_path(sim.master_site_fmu.as_deref(), &master_fmu),
        fmu_path(sim.slave_site_fmu.as_deref(), &slave_fmu),
    ];
    let coupling = sim.coupling();
    match (s.settings.mode, coupling, sim.plant, sim.controller) {
        (Mode::Continuous, _, PlantKind::Analytic, ControllerKind::Native) if native_sites => {
            teleop_sim::run::run_analytic(s, progress).map_err(sim_err)
        }
        (Mode::Sampled, Coupling::Sampled, PlantKind::Analytic, ControllerKind::Native)
            if native_sites =>
        {
            teleop_sim::run::run_analytic(s, progress).map_err(sim_err)
        }
        (Mode::Sampled, Coupling::Sampled, PlantKind::Rapier, ControllerKind::Native)
            if native_sites =>
        {
            let settings = RapierSettings::from(&s.file.rapier);
            let mut plant = RapierPlant::<3, ThreeLink>::new(&s.plant, settings).map_err(|e| {
                CliError::PlantBuild {
                    plant: "rapier",
                    message: e.to_string(),
                }
            })?;
            let mut c = NativeSampled::new(controller()?);
            teleop_sim::closed_loop::run_sampled::<3, ThreeLink, _, _>(
                &mut plant,
                &mut c,
                &nominal,
                &s.settings,
                progress,
            )
            .map_err(sim_err)
        }
        (_, _, PlantKind::Rapier, _) if native_sites => Err(CliError::Scenario(format!(
            "{}: simulation.plant = \"rapier\" runs in sampled mode with the native controller \
             and the sampled coupling (the native rapier plant has no sites of its own in the \
             co-simulation master)",
            s.file.name
        ))),
        // The controller FMU, the site FMUs (analytic or rapier) or another coupling: the
        // co-simulation master over the analytic sites or the site FMUs, as for two links.
        (_, coupling, _, kind) => {
            let path = fmu_path(sim.fmu.as_deref(), &ThreeLink::controller_identifier());
            let needed = (kind == ControllerKind::Fmu)
                .then_some(&path)
                .into_iter()
                .chain(
                    site_parameters
                        .as_ref()
                        .map(|_| &site_paths)
                        .into_iter()
                        .flatten(),
                );
            for p in needed {
                if !p.is_file() {
                    return Err(CliError::Io {
                        path: p.clone(),
                        source: std::io::Error::new(
                            std::io::ErrorKind::NotFound,
                            "no such FMU (package the FMUs with `cargo xtask package`)",
                        ),
                    });
                }
            }
            let site = |side| match &site_parameters {
                Some(p) => {
                    let (path, parameters) = match side {
                        Side::Master => (&site_paths[0], &p.master),
                        Side::Slave => (&site_paths[1], &p.slave),
                    };
                    Ok(SitePart::Fmu {
                        path: path.as_path(),
                        parameters: parameters.as_slice(),
                    })
                }
                // Native sites here are analytic: the rapier plant's are refused above.
                None => AnalyticSite::<3, ThreeLink>::new(
                    &SiteSpec::of(&s.plant, side),
                    s.settings.integrator,
                    s.settings.step,
                )
                .map(SitePart::native)
                .map_err(|e| sim_err(SimError::Plant(e))),
            };
            let controller = match kind {
                ControllerKind::Native => ControllerPart::Native(controller()?),
                ControllerKind::Fmu => ControllerPart::Fmu {
                    path: &path,
                    parameters: teleop_system::controller::planar_parameters(&s.controller)
                        .map_err(|e| host_err(scenario(), e))?,
                    instance_name: &s.file.name,
                },
            };
            let grid = SystemGrid {
                duration: s.settings.duration,
                period: s.settings.controller_period,
                output_interval: s.settings.output_interval,
                actuation: s.settings.actuation,
                divergence_limit: s.settings.divergence_limit,
            };
            let parts = Parts {
                controller,
                master: site(Side::Master)?,
                slave: site(Side::Slave)?,
            };
            match teleop_system::system::run_parts::<3, ThreeLink>(
                parts, &nominal, &grid, coupling, progress,
            ) {
                Ok(run) => Ok(run.trajectory),
                Err(SystemError::Simulation(source)) => Err(sim_err(source)),
                Err(SystemError::Host(e)) => Err(host_err(scenario(), e)),
            }
        }
    }
}

/// A host error of a run as a simulation error at its start.
fn host_err(scenario: String, e: fmi2_import::HostError) -> CliError {
    CliError::Simulation {
        scenario,
        source: SimError::External {
            time: 0.0,
            message: e.to_string(),
        },
    }
}

/// The run in the co-simulation master: the controller and the sites native or FMUs as the
/// scenario says, with `coupling`.
fn co_simulate(
    s: &Scenario<2, TwoLink>,
    coupling: Coupling,
    progress: &mut dyn FnMut(f64),
) -> Result<Trajectory<2>, CliError> {
    use teleop_system::system::{SiteFmus, SystemError, SystemParts, site_fmus};
    let sim = &s.file.simulation;
    let controller = (sim.controller == ControllerKind::Fmu)
        .then(|| fmu_path(sim.fmu.as_deref(), &TwoLink::controller_identifier()));
    let [m, sl] = site_fmus::<2, TwoLink>(sim.plant);
    let site_paths = (sim.sites == SitesKind::Fmu).then(|| {
        (
            fmu_path(sim.master_site_fmu.as_deref(), &m),
            fmu_path(sim.slave_site_fmu.as_deref(), &sl),
        )
    });
    for path in controller
        .iter()
        .chain(site_paths.iter().flat_map(|(a, b)| [a, b]))
    {
        if !path.is_file() {
            return Err(CliError::Io {
                path: path.clone(),
                source: std::io::Error::new(
                    std::io::ErrorKind::NotFound,
                    "no such FMU (package the FMUs with `cargo xtask package`)",
                ),
            });
        }
    }
    let parameters = match site_paths {
        Some(_) => Some(crate::export::site_parameters(s)?),
        None => None,
    };
    let parts = SystemParts {
        controller: controller.as_deref(),
        sites: site_paths
            .as_ref()
            .zip(parameters.as_ref())
            .map(|((master, slave), parameters)| SiteFmus {
                master,
                slave,
                parameters,
            }),
    };
    let scenario = s.file.name.clone();
    match teleop_system::system::run_system(s, &parts, coupling, progress) {
        Ok(run) => Ok(run.trajectory),
        Err(SystemError::Simulation(source)) => Err(CliError::Simulation { scenario, source }),
        Err(SystemError::Host(e)) => Err(CliError::Simulation {
            scenario,
            source: SimError::External {
                time: 0.0,
                message: e.to_string(),
            },
        }),
    }
}

/// `explicit` (a scenario's FMU path), else `target/fmu/NAME.fmu` under the working directory
/// if it exists, else the one `cargo xtask package` wrote for this checkout (respecting
/// `CARGO_TARGET_DIR`).
fn fmu_path(explicit: Option<&Path>, name: &str) -> PathBuf {
    explicit.map(Path::to_path_buf).unwrap_or_else(|| {
        let file = format!("{name}.fmu");
        let local = Path::new("target/fmu").join(&file);
        if local.is_file() {
            local
        } else {
            teleop_system::default_fmu_path().with_file_name(file)
        }
    })
}

/// The plant `simulation.plant` names, at its initial state.
pub fn build_plant(s: &Scenario<2, TwoLink>) -> Result<Box<dyn Plant<2>>, CliError> {
    match s.file.simulation.plant {
        PlantKind::Analytic => s
            .analytic_plant()
            .map(|p| Box::new(p) as Box<dyn Plant<2>>)
            .map_err(|e| CliError::PlantBuild {
                plant: "analytic",
                message: e.to_string(),
            }),
        PlantKind::Rapier => {
            let settings = RapierSettings::from(&s.file.rapier);
            RapierPlant::new(&s.plant, settings)
                .map(|p| Box::new(p) as Box<dyn Plant<2>>)
                .map_err(|e| CliError::PlantBuild {
                    plant: "rapier",
                    message: e.to_string(),
                })
        }
    }
}

/// The controller implementation `simulation.controller` names, for sampled mode.
pub fn build_controller(
    s: &Scenario<2, TwoLink>,
) -> Result<Box<dyn SampledController<2, TwoLinkArm>>, CliError> {
    match s.file.simulation.controller {
        ControllerKind::Native => {
            let c = native_controller(s).map_err(|source| CliError::Simulation {
                scenario: s.file.name.clone(),
                source,
            })?;
            Ok(Box::new(NativeSampled::new(c)))
        }
        ControllerKind::Fmu => {
            let path = fmu_path(
                s.file.simulation.fmu.as_deref(),
                &TwoLink::controller_identifier(),
            );
            match teleop_system::FmuController::from_scenario(&path, s) {
                Ok(c) => Ok(Box::new(c)),
                Err(fmi2_import::HostError::Io { source, .. }) => {
                    Err(CliError::Io { path, source })
                }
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
