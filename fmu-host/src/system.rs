//! The teleoperation system as three FMUs: the controller (`dob_teleop`) and the two sites
//! (`master_site`, `slave_site`, or their rapier variants), its connections and parameter
//! sets, as an SSP 1.0 system structure ([`teleop_ssp`]) any FMI host can run.
//!
//! The connections are fixed by the system: each site's sensors (`q`, `qd`, `x`, `xd`, `xdd`
//! and `fh` or `fe`) go to the controller's inputs of that side, and the controller's `f`
//! (Cartesian actuation, the paper's equations (1)–(2)) or `tau` (joint-torque actuation,
//! `Ĵᵀ f`) of that side to the site's input of the same name. The plant→controller
//! connections are listed first: fmpy's container FMU transfers the connections one by one in
//! list order, so the controller's commands it passes on are then computed from the
//! measurements of the same communication point (the native sampled loop, no extra delay).
//! Ecos and libcosim transfer all connections at once (Jacobi), where the order is irrelevant.

use crate::controller::{Config, input_names, output_names, parameters};
use crate::error::HostError;
use std::path::{Path, PathBuf};
use teleop_sim::closed_loop::Actuation;
use teleop_sim::scenario::{PlantKind, Scenario};
use teleop_ssp::{
    Component, Connection, ConnectionGroup, Connector, ConnectorKind, ConnectorType,
    DefaultExperiment, Parameter, ParameterSet, ParameterValue, SystemStructure,
};

/// The instance name of the controller in the system.
pub const CONTROLLER: &str = "controller";
/// The instance name of the master site.
pub const MASTER: &str = "master";
/// The instance name of the slave site.
pub const SLAVE: &str = "slave";
/// The name of every component's parameter set (Ecos applies a set only when
/// `init(parameter_set=…)` names it; one name for all three keeps that one argument).
pub const PARAMETER_SET: &str = "scenario";

/// The model identifier (and `.fmu` file stem) of the controller FMU.
pub const CONTROLLER_FMU: &str = "dob_teleop";

/// The model identifiers of the master and slave site FMUs for a plant backend.
pub fn site_fmus(plant: PlantKind) -> [&'static str; 2] {
    match plant {
        PlantKind::Analytic => ["master_site", "slave_site"],
        PlantKind::Rapier => ["master_site_rapier", "slave_site_rapier"],
    }
}

/// The site FMUs' output names: the sensors the controller reads (per side `q`, `qd`, `x`,
/// `xd`, `xdd`, then `fh` on the master, `fe` on the slave, components 1 and 2; the same order
/// as [`input_names`] without the side prefix) and, on the slave, the contact.
pub fn site_output_names(side: usize) -> Vec<String> {
    let force = if side == 0 { "fh" } else { "fe" };
    let mut out = Vec::with_capacity(15);
    for signal in ["q", "qd", "x", "xd", "xdd", force] {
        for i in 1..=2 {
            out.push(format!("{signal}[{i}]"));
        }
    }
    if side == 1 {
        out.extend([
            "contact.force[1]".to_owned(),
            "contact.force[2]".to_owned(),
            "contact.penetration".to_owned(),
        ]);
    }
    out
}

/// The command a site receives under `actuation`: `f` (N) or `tau` (N·m).
pub fn command_name(actuation: Actuation) -> &'static str {
    match actuation {
        Actuation::Cartesian => "f",
        Actuation::JointTorque => "tau",
    }
}

/// The controller FMU's parameter values that reproduce a configuration, as SSP parameters.
pub fn controller_parameters(config: &Config) -> Result<Vec<Parameter>, HostError> {
    let (reals, booleans, enumerations) = parameters(config)?;
    Ok(reals
        .into_iter()
        .map(|(name, v)| Parameter {
            name,
            value: ParameterValue::Real(v),
        })
        .chain(booleans.into_iter().map(|(name, v)| Parameter {
            name,
            value: ParameterValue::Boolean(v),
        }))
        // SSP 1.0 writes an Enumeration's value as its integer (as for the sites' kinds).
        .chain(enumerations.into_iter().map(|(name, v)| Parameter {
            name,
            value: ParameterValue::Integer(v),
        }))
        .collect())
}

/// The connections of the system under `actuation`, plant→controller first (module docs).
pub fn connections(actuation: Actuation) -> Vec<ConnectionGroup> {
    let conn = |se: &str, sc: String, ee: &str, ec: String| Connection {
        start_element: se.into(),
        start_connector: sc,
        end_element: ee.into(),
        end_connector: ec,
    };
    let mut measured = Vec::with_capacity(24);
    for (side, site) in [MASTER, SLAVE].into_iter().enumerate() {
        for name in site_output_names(side).into_iter().take(12) {
            measured.push(conn(
                site,
                name.clone(),
                CONTROLLER,
                format!("{site}.{name}"),
            ));
        }
    }
    let cmd = command_name(actuation);
    let mut commands = Vec::with_capacity(4);
    for site in [MASTER, SLAVE] {
        for i in 1..=2 {
            commands.push(conn(
                CONTROLLER,
                format!("{site}.{cmd}[{i}]"),
                site,
                format!("{cmd}[{i}]"),
            ));
        }
    }
    vec![
        ConnectionGroup {
            comment: "The sites' sensors to the controller, listed first: fmpy's container FMU \
                      transfers connections one by one in this order, so the commands below are \
                      then computed from the measurements of the same communication point (no \
                      delay beyond the sampling). Ecos and libcosim transfer all at once."
                .into(),
            connections: measured,
        },
        ConnectionGroup {
            comment: format!(
                "The controller's commands ({cmd}: {}) to the sites, applied over the next \
                 period.",
                match actuation {
                    Actuation::Cartesian => "Cartesian forces, N, through the true Jacobian",
                    Actuation::JointTorque => "joint torques, N.m, through the nominal Jacobian",
                }
            ),
            connections: commands,
        },
    ]
}

/// The start values of the two site FMUs for a scenario (by variable name), from the plant
/// FMUs' own mapping.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct SiteParameters {
    /// The master site's.
    pub master: Vec<Parameter>,
    /// The slave site's.
    pub slave: Vec<Parameter>,
}

/// The system structure of a scenario: the three components with their connectors and
/// parameter sets, the connections, and the default experiment (the scenario's duration, the
/// controller period as the communication step).
pub fn system_structure(
    scenario: &Scenario,
    sites: &SiteParameters,
) -> Result<SystemStructure, HostError> {
    let actuation = scenario.settings.actuation;
    let real = |name: String, kind| Connector {
        name,
        kind,
        ty: ConnectorType::Real,
    };
    let set = |parameters: &[Parameter]| {
        (!parameters.is_empty()).then(|| ParameterSet {
            name: PARAMETER_SET.into(),
            parameters: parameters.to_vec(),
        })
    };
    let controller = Component {
        name: CONTROLLER.into(),
        source: format!("resources/{CONTROLLER_FMU}.fmu"),
        connectors: input_names()
            .into_iter()
            .map(|n| real(n, ConnectorKind::Input))
            .chain(
                output_names()
                    .into_iter()
                    .map(|n| real(n, ConnectorKind::Output)),
            )
            .collect(),
        parameters: set(&controller_parameters(&scenario.controller)?),
    };
    let cmd = command_name(actuation);
    let ids = site_fmus(scenario.file.simulation.plant);
    let site = |side: usize, name: &str, parameters: &[Parameter]| Component {
        name: name.into(),
        source: format!("resources/{}.fmu", ids[side]),
        // Only the connected command input: fmpy's readers miswire a declared input that has
        // no connection (hosts.md §2).
        connectors: (1..=2)
            .map(|i| real(format!("{cmd}[{i}]"), ConnectorKind::Input))
            .chain(
                site_output_names(side)
                    .into_iter()
                    .map(|n| real(n, ConnectorKind::Output)),
            )
            .collect(),
        parameters: set(parameters),
    };
    let s = &scenario.settings;
    Ok(SystemStructure {
        name: scenario.file.name.clone(),
        description: "The DOB 4-channel bilateral teleoperation system as three FMI 2.0 \
                      co-simulation FMUs (controller, master site, slave site), written by \
                      teleop export-ssp from the scenario the structure is named after."
            .into(),
        system_name: "teleoperation".into(),
        components: vec![
            controller,
            site(0, MASTER, &sites.master),
            site(1, SLAVE, &sites.slave),
        ],
        connections: connections(actuation),
        default_experiment: Some(DefaultExperiment {
            start_time: 0.0,
            stop_time: s.duration,
            step_size: s.controller_period,
        }),
    })
}

/// Where the three FMUs are read from.
#[derive(Debug, Clone, PartialEq)]
pub struct SystemFmus {
    /// The controller FMU.
    pub controller: PathBuf,
    /// The master site FMU.
    pub master: PathBuf,
    /// The slave site FMU.
    pub slave: PathBuf,
}

impl SystemFmus {
    /// The packaged FMUs under `dir` (e.g. `target/fmu`) for a plant backend.
    pub fn packaged(dir: &Path, plant: PlantKind) -> Self {
        let [m, s] = site_fmus(plant);
        Self {
            controller: dir.join(format!("{CONTROLLER_FMU}.fmu")),
            master: dir.join(format!("{m}.fmu")),
            slave: dir.join(format!("{s}.fmu")),
        }
    }
}

/// Writes the `.ssp` of a scenario to `out`: [`system_structure`], its `.ssv` parameter sets
/// and the three FMUs under `resources/`.
pub fn export(
    scenario: &Scenario,
    sites: &SiteParameters,
    fmus: &SystemFmus,
    out: &Path,
) -> Result<(), HostError> {
    let structure = system_structure(scenario, sites)?;
    for path in [&fmus.controller, &fmus.master, &fmus.slave] {
        if !path.is_file() {
            return Err(HostError::Argument {
                function: "export-ssp",
                what: format!(
                    "{} is missing: package the FMUs with `cargo xtask package`",
                    path.display()
                ),
            });
        }
    }
    teleop_ssp::write::write_package(out, &structure, |c| match c.name.as_str() {
        CONTROLLER => fmus.controller.clone(),
        MASTER => fmus.master.clone(),
        _ => fmus.slave.clone(),
    })
    .map_err(HostError::from)
}

/// Why a run of the system failed: building a component, or the simulation itself (with
/// its time and signal, e.g. a divergence).
#[derive(Debug, thiserror::Error)]
pub enum SystemError {
    /// An FMU could not be opened, instantiated or given its parameters, or an argument is
    /// inconsistent.
    #[error(transparent)]
    Host(#[from] HostError),
    /// The co-simulation stopped.
    #[error(transparent)]
    Simulation(#[from] teleop_sim::closed_loop::SimError),
}

/// The site FMUs of a system with their parameter values.
#[derive(Debug, Clone, Copy)]
pub struct SiteFmus<'a> {
    /// The master site FMU.
    pub master: &'a Path,
    /// The slave site FMU.
    pub slave: &'a Path,
    /// Their parameter values (by name): the values [`export`] writes into the package.
    pub parameters: &'a SiteParameters,
}

/// Which implementation runs each component of a scenario's system.
#[derive(Debug, Clone, Copy)]
pub struct SystemParts<'a> {
    /// The controller FMU; `None`: the native controller (`teleop_sim::closed_loop::
    /// NativeSampled`, given the FMU's input start values, the arms at rest, before the first
    /// read, as [`teleop_sim::cosim::ControllerInputs::at_rest`]).
    pub controller: Option<&'a Path>,
    /// The site FMUs; `None`: the native analytic sites (`teleop_sim::cosim::NativeSite`).
    pub sites: Option<SiteFmus<'a>>,
}

/// Runs the scenario's system (the controller and the two sites, each native or an FMU as
/// `parts` says; the controller's parameters from the scenario) in the project's
/// co-simulation master with `coupling`, for the scenario's duration at its controller
/// period, recording at its output interval. This is the one loop of every run that goes
/// through an FMU or a host's coupling (`teleop run`, `teleop run-fmus`).
pub fn run_system(
    scenario: &Scenario,
    parts: &SystemParts<'_>,
    coupling: teleop_sim::cosim::Coupling,
    progress: &mut dyn FnMut(f64),
) -> Result<teleop_sim::cosim::CosimRun, SystemError> {
    use crate::components::{FmuControllerComponent, FmuSite};
    use teleop_sim::closed_loop::NativeSampled;
    use teleop_sim::cosim::{
        Component, Components, ControllerComponent, ControllerInputs, CosimSettings, NativeSite,
        SiteComponent,
    };
    use teleop_sim::plant::Side;
    let s = &scenario.settings;
    let h = s.controller_period;
    let ratio = |what: &str, x: f64| -> Result<usize, HostError> {
        let n = (x / h).round();
        if n >= 1.0 && (n * h - x).abs() <= 1e-9 * x.abs().max(h) {
            Ok(n as usize)
        } else {
            Err(HostError::Argument {
                function: "run_system",
                what: format!("{what} {x} s is not a multiple of the controller period {h} s"),
            })
        }
    };
    let periods = ratio("simulation.duration", s.duration)?;
    let record_every = ratio("simulation.output_interval", s.output_interval)?;
    let (mut master, mut slave): (Box<dyn SiteComponent>, Box<dyn SiteComponent>) =
        match parts.sites {
            Some(f) => (
                Box::new(FmuSite::new(
                    f.master,
                    Side::Master,
                    MASTER,
                    &f.parameters.master,
                    0.0,
                )?),
                Box::new(FmuSite::new(
                    f.slave,
                    Side::Slave,
                    SLAVE,
                    &f.parameters.slave,
                    0.0,
                )?),
            ),
            None if scenario.file.simulation.plant == PlantKind::Analytic => (
                Box::new(NativeSite::new(
                    scenario
                        .analytic_site(Side::Master)
                        .map_err(teleop_sim::closed_loop::SimError::Plant)?,
                )),
                Box::new(NativeSite::new(
                    scenario
                        .analytic_site(Side::Slave)
                        .map_err(teleop_sim::closed_loop::SimError::Plant)?,
                )),
            ),
            None => {
                return Err(HostError::Argument {
                    function: "run_system",
                    what: "the native rapier plant has no sites of its own in the \
                           co-simulation master: run it in sampled mode (run_sampled) or use \
                           its site FMUs"
                        .into(),
                }
                .into());
            }
        };
    let mut controller: Box<dyn ControllerComponent> = match parts.controller {
        Some(path) => Box::new(FmuControllerComponent::new(
            crate::FmuController::from_scenario(path, scenario)?,
            0.0,
        )?),
        None => {
            let mut c = NativeSampled::new(teleop_sim::run::native_controller(scenario)?);
            // What the FMU answers before any input is set (the Jacobi couplings read it).
            c.set_inputs(&ControllerInputs::at_rest(
                &master.outputs()?.sensors,
                &slave.outputs()?.sensors,
            ))?;
            Box::new(c)
        }
    };
    Ok(teleop_sim::cosim::run(
        Components {
            controller: controller.as_mut(),
            master: master.as_mut(),
            slave: slave.as_mut(),
        },
        &teleop_sim::run::nominal_models(scenario),
        &CosimSettings {
            coupling,
            actuation: s.actuation,
            start_time: 0.0,
            period: h,
            periods,
            record_every,
            divergence_limit: s.divergence_limit,
        },
        progress,
    )?)
}

/// Runs the scenario's three FMUs (the files of `fmus`, the controller's parameters from the
/// scenario, the sites' `sites`) in the project's co-simulation master with `coupling`:
/// [`run_system`] with every part an FMU.
pub fn run_fmus(
    scenario: &Scenario,
    sites: &SiteParameters,
    fmus: &SystemFmus,
    coupling: teleop_sim::cosim::Coupling,
    progress: &mut dyn FnMut(f64),
) -> Result<teleop_sim::cosim::CosimRun, SystemError> {
    run_system(
        scenario,
        &SystemParts {
            controller: Some(&fmus.controller),
            sites: Some(SiteFmus {
                master: &fmus.master,
                slave: &fmus.slave,
                parameters: sites,
            }),
        },
        coupling,
        progress,
    )
}
