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

use crate::controller::{
    Config, NamedParameters, SystemFamily, input_names_for, output_names_for, parameters,
};
use fmi2_import::HostError;
use std::path::{Path, PathBuf};
use teleop_core::DobController;
use teleop_sim::closed_loop::{Actuation, NativeSampled, NominalModels, SimError};
use teleop_sim::cosim::{
    Component as _, Components, ControllerComponent, ControllerInputs, CosimRun, CosimSettings,
    Coupling, NativeSite, SiteComponent,
};
use teleop_sim::family::{ArmFamily, TwoLink};
use teleop_sim::plant::Side;
use teleop_sim::scenario::{PlantKind, Scenario};
use teleop_sim::site::Site;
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

/// The model identifiers (and `.fmu` file stems) of the master and slave site FMUs of family
/// `F` for a plant backend (`master_site`, `slave_site_rapier_3link`, …).
pub fn site_fmus<const N: usize, F: ArmFamily<N>>(plant: PlantKind) -> [String; 2] {
    [Side::Master, Side::Slave].map(|side| F::site_identifier(side, plant))
}

/// The site FMUs' output names for arms of `n` joints, the site tables' own
/// (`plant_fmu::table`): the sensors the controller reads (per side `q`, `qd`, `x`, `xd`,
/// `xdd`, then `fh` on the master, `fe` on the slave, components `1..n`; the same order as
/// [`crate::controller::input_names_for`] without the side prefix) and, on the slave (`side`
/// 1), the contact.
pub fn site_output_names_for(side: usize, n: usize) -> Vec<String> {
    use plant_fmu::table::{contact_names, sensor_names};
    let side = if side == 0 { Side::Master } else { Side::Slave };
    let mut out = sensor_names(side, n);
    if side == Side::Slave {
        out.extend(contact_names(n));
    }
    out
}

/// [`site_output_names_for`] two joints.
pub fn site_output_names(side: usize) -> Vec<String> {
    site_output_names_for(side, 2)
}

/// The command a site receives under `actuation`: `f` (N) or `tau` (N·m).
pub fn command_name(actuation: Actuation) -> &'static str {
    match actuation {
        Actuation::Cartesian => "f",
        Actuation::JointTorque => "tau",
    }
}

/// The two-link controller FMU's parameter values that reproduce a configuration, as SSP
/// parameters.
pub fn controller_parameters(config: &Config) -> Result<Vec<Parameter>, HostError> {
    Ok(ssp_parameters(parameters(config)?))
}

/// Named controller parameters ([`parameters`], [`crate::controller::planar_parameters`]) as
/// SSP parameters: Reals, then Booleans, then Enumerations.
pub fn ssp_parameters(named: NamedParameters) -> Vec<Parameter> {
    let (reals, booleans, enumerations) = named;
    reals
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
        .collect()
}

/// The connections of the two-link system under `actuation`, plant→controller first (module
/// docs).
pub fn connections(actuation: Actuation) -> Vec<ConnectionGroup> {
    connections_for(actuation, 2)
}

/// [`connections`] of a system of arms with `n` joints: the `6n` sensors per side, then the
/// `n` command components per side.
pub fn connections_for(actuation: Actuation, n: usize) -> Vec<ConnectionGroup> {
    let conn = |se: &str, sc: String, ee: &str, ec: String| Connection {
        start_element: se.into(),
        start_connector: sc,
        end_element: ee.into(),
        end_connector: ec,
    };
    let mut measured = Vec::with_capacity(12 * n);
    for (side, site) in [MASTER, SLAVE].into_iter().enumerate() {
        for name in site_output_names_for(side, n).into_iter().take(6 * n) {
            measured.push(conn(
                site,
                name.clone(),
                CONTROLLER,
                format!("{site}.{name}"),
            ));
        }
    }
    let cmd = command_name(actuation);
    let mut commands = Vec::with_capacity(2 * n);
    for site in [MASTER, SLAVE] {
        for i in 1..=n {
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

/// What a system structure is made of, for arms of any number of joints: what
/// [`system_structure`] takes from a scenario.
#[derive(Debug, Clone, PartialEq)]
pub struct SystemSpec<'a> {
    /// The structure's name (the scenario's).
    pub name: &'a str,
    /// Joints per arm (and task coordinates).
    pub joints: usize,
    /// The controller FMU's model identifier.
    pub controller_fmu: &'a str,
    /// The master and slave site FMUs' model identifiers.
    pub site_fmus: [&'a str; 2],
    /// The controller's parameter values.
    pub controller_parameters: Vec<Parameter>,
    /// Which command the sites receive.
    pub actuation: Actuation,
    /// The default experiment's stop time (s).
    pub duration: f64,
    /// The default experiment's step, the controller period (s).
    pub period: f64,
}

/// The system structure of a scenario of any arm family: the three components with their
/// connectors and parameter sets, the connections, and the default experiment (the
/// scenario's duration, the controller period as the communication step). The FMUs are the
/// family's (`dob_teleop`, `master_site`, … or `dob_teleop_3link`, `master_site_3link`, …).
pub fn system_structure<const N: usize, F: SystemFamily<N>>(
    scenario: &Scenario<N, F>,
    sites: &SiteParameters,
) -> Result<SystemStructure, HostError> {
    let s = &scenario.settings;
    let [master, slave] = site_fmus::<N, F>(scenario.file.simulation.plant);
    Ok(system_structure_of(
        &SystemSpec {
            name: &scenario.file.name,
            joints: N,
            controller_fmu: &F::controller_identifier(),
            site_fmus: [&master, &slave],
            controller_parameters: ssp_parameters(F::controller_parameters(&scenario.controller)?),
            actuation: s.actuation,
            duration: s.duration,
            period: s.controller_period,
        },
        sites,
    ))
}

/// The system structure of `spec` (any number of joints) with the sites' parameter values.
pub fn system_structure_of(spec: &SystemSpec<'_>, sites: &SiteParameters) -> SystemStructure {
    let n = spec.joints;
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
        source: format!("resources/{}.fmu", spec.controller_fmu),
        connectors: input_names_for(n)
            .into_iter()
            .map(|n| real(n, ConnectorKind::Input))
            .chain(
                output_names_for(n)
                    .into_iter()
                    .map(|n| real(n, ConnectorKind::Output)),
            )
            .collect(),
        parameters: set(&spec.controller_parameters),
    };
    let cmd = command_name(spec.actuation);
    let site = |side: usize, name: &str, parameters: &[Parameter]| Component {
        name: name.into(),
        source: format!("resources/{}.fmu", spec.site_fmus[side]),
        // Only the connected command input: fmpy's readers miswire a declared input that has
        // no connection (docs/src/fmi/hosts.md).
        connectors: (1..=n)
            .map(|i| real(format!("{cmd}[{i}]"), ConnectorKind::Input))
            .chain(
                site_output_names_for(side, n)
                    .into_iter()
                    .map(|n| real(n, ConnectorKind::Output)),
            )
            .collect(),
        parameters: set(parameters),
    };
    SystemStructure {
        name: spec.name.to_owned(),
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
        connections: connections_for(spec.actuation, n),
        default_experiment: Some(DefaultExperiment {
            start_time: 0.0,
            stop_time: spec.duration,
            step_size: spec.period,
        }),
    }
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
    /// The packaged FMUs of family `F` under `dir` (e.g. `target/fmu`) for a plant backend.
    pub fn packaged<const N: usize, F: ArmFamily<N>>(dir: &Path, plant: PlantKind) -> Self {
        let [m, s] = site_fmus::<N, F>(plant);
        Self::packaged_as(dir, &F::controller_identifier(), [&m, &s])
    }

    fn packaged_as(dir: &Path, controller: &str, [m, s]: [&str; 2]) -> Self {
        Self {
            controller: dir.join(format!("{controller}.fmu")),
            master: dir.join(format!("{m}.fmu")),
            slave: dir.join(format!("{s}.fmu")),
        }
    }
}

/// Writes the `.ssp` of a scenario of any arm family to `out`: [`system_structure`], its
/// `.ssv` parameter sets and the three FMUs under `resources/`.
pub fn export<const N: usize, F: SystemFamily<N>>(
    scenario: &Scenario<N, F>,
    sites: &SiteParameters,
    fmus: &SystemFmus,
    out: &Path,
) -> Result<(), ExportError> {
    export_structure(&system_structure(scenario, sites)?, fmus, out)
}

/// Writes the `.ssp` of `structure` (any number of joints) to `out`, its `.ssv` parameter sets and the three FMUs of
/// `fmus` under `resources/`.
pub fn export_structure(
    structure: &SystemStructure,
    fmus: &SystemFmus,
    out: &Path,
) -> Result<(), ExportError> {
    for path in [&fmus.controller, &fmus.master, &fmus.slave] {
        if !path.is_file() {
            return Err(ExportError::Host(HostError::Argument {
                function: "export-ssp",
                what: format!(
                    "{} is missing: package the FMUs with `cargo xtask package`",
                    path.display()
                ),
            }));
        }
    }
    teleop_ssp::write::write_package(out, structure, |c| match c.name.as_str() {
        CONTROLLER => fmus.controller.clone(),
        MASTER => fmus.master.clone(),
        _ => fmus.slave.clone(),
    })
    .map_err(ExportError::from)
}

/// Why an SSP package of the system could not be written: its parameters or FMUs, or the
/// package itself.
#[derive(Debug, thiserror::Error)]
pub enum ExportError {
    /// A parameter mapping failed or an FMU of the package is missing.
    #[error(transparent)]
    Host(#[from] HostError),
    /// The SSP package could not be written.
    #[error("SSP: {0}")]
    Package(#[from] teleop_ssp::SspError),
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

/// The controller of a system built from typed parts ([`run_parts`]).
pub enum ControllerPart<'a, const N: usize, A> {
    /// The native controller (`teleop_sim::closed_loop::NativeSampled`), given the FMU's
    /// input start values, the arms at rest, before the first read
    /// ([`teleop_sim::cosim::ControllerInputs::at_rest`] of the sites' first outputs).
    Native(DobController<N, A, A>),
    /// The controller FMU for arms of `N` joints (`dob_teleop`, `dob_teleop_3link`; value
    /// references read by name) with its parameter values by name
    /// ([`crate::controller::parameters`], [`crate::controller::planar_parameters`]).
    Fmu {
        /// The `.fmu` file.
        path: &'a Path,
        /// Parameter values by name; parameters not named keep their start values.
        parameters: NamedParameters,
        /// The FMU instance name.
        instance_name: &'a str,
    },
}

/// One site of a system built from typed parts ([`run_parts`]).
pub enum SitePart<'a, const N: usize> {
    /// A native site component built at the start time (e.g. a
    /// `teleop_sim::cosim::NativeSite` of an `AnalyticSite`; [`SitePart::native`]).
    Native(Box<dyn SiteComponent<N> + 'a>),
    /// A site FMU of `N` joints with its parameter values by name (instance name
    /// [`MASTER`] or [`SLAVE`]).
    Fmu {
        /// The `.fmu` file.
        path: &'a Path,
        /// Parameter values by name.
        parameters: &'a [Parameter],
    },
}

impl<'a, const N: usize> SitePart<'a, N> {
    /// A native [`Site`] (analytic or rapier) as a part.
    pub fn native(site: impl Site<N> + 'a) -> Self {
        Self::Native(Box::new(NativeSite::<_, N>::new(site)))
    }
}

/// The three parts of a system of arms with `N` joints and nominal arm models `A`.
pub struct Parts<'a, const N: usize, A> {
    /// The controller.
    pub controller: ControllerPart<'a, N, A>,
    /// The master site (the master arm with the operator's hand).
    pub master: SitePart<'a, N>,
    /// The slave site (the slave arm with its environment).
    pub slave: SitePart<'a, N>,
}

/// The time grid and options of a system run (what [`run_system`] takes from a scenario's
/// `[simulation]`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SystemGrid {
    /// Duration (s), a whole multiple of the period.
    pub duration: f64,
    /// Communication step, the controller period (s).
    pub period: f64,
    /// Interval between recorded samples (s), a whole multiple of the period.
    pub output_interval: f64,
    /// Which controller output drives the sites.
    pub actuation: Actuation,
    /// A recorded signal whose magnitude exceeds this stops the run as diverged.
    pub divergence_limit: f64,
}

impl SystemGrid {
    /// The grid of a scenario's `[simulation]`.
    pub fn of(scenario: &Scenario<2, TwoLink>) -> Self {
        let s = &scenario.settings;
        Self {
            duration: s.duration,
            period: s.controller_period,
            output_interval: s.output_interval,
            actuation: s.actuation,
            divergence_limit: s.divergence_limit,
        }
    }

    /// The co-simulation settings from time 0 with `coupling`; errors name the key of a
    /// duration or output interval that is not a multiple of the period.
    pub fn settings(&self, coupling: Coupling) -> Result<CosimSettings, HostError> {
        let h = self.period;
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
        Ok(CosimSettings {
            coupling,
            actuation: self.actuation,
            start_time: 0.0,
            period: h,
            periods: ratio("simulation.duration", self.duration)?,
            record_every: ratio("simulation.output_interval", self.output_interval)?,
            divergence_limit: self.divergence_limit,
        })
    }
}

/// Runs a system of arms with `N` joints built from typed parts (each part native or an FMU)
/// in the project's co-simulation master with `coupling` (the exact coupling for `N = 2, 3`)
/// on `grid`, recording the lumped disturbance with the nominal models `nominal`. The entry
/// point of every system, of any `N`: [`run_system`] builds the two-link parts from a
/// scenario and calls it; a three-link system is `run_parts::<3, ThreeLink>(…)` with
/// `ControllerPart::Native(DobController<3, PlanarArm<3>, PlanarArm<3>>)` or the FMU
/// `dob_teleop_3link` and three-link sites.
///
/// The sites are built first (master, slave), then the controller: an FMU in initialization
/// mode at time 0 with its parameters set; the native one given the inputs of the arms at
/// rest.
pub fn run_parts<const N: usize, F: ArmFamily<N>>(
    parts: Parts<'_, N, F::Arm>,
    nominal: &NominalModels<N, F::Arm>,
    grid: &SystemGrid,
    coupling: Coupling,
    progress: &mut dyn FnMut(f64),
) -> Result<CosimRun<N>, SystemError> {
    use crate::components::{FmuControllerComponent, FmuSite};
    let settings = grid.settings(coupling)?;
    fn site<'a, const N: usize>(
        part: SitePart<'a, N>,
        side: Side,
        name: &str,
    ) -> Result<Box<dyn SiteComponent<N> + 'a>, HostError> {
        Ok(match part {
            SitePart::Native(s) => s,
            SitePart::Fmu { path, parameters } => {
                Box::new(FmuSite::<N>::new(path, side, name, parameters, 0.0)?)
            }
        })
    }
    let mut master = site(parts.master, Side::Master, MASTER)?;
    let mut slave = site(parts.slave, Side::Slave, SLAVE)?;
    let mut controller: Box<dyn ControllerComponent<N, F::Arm> + '_> = match parts.controller {
        ControllerPart::Fmu {
            path,
            parameters,
            instance_name,
        } => {
            let fmu = fmi2_import::Fmu::open(path)?;
            Box::new(FmuControllerComponent::new(
                crate::controller::FmuController::<N>::with_parameters(
                    fmu,
                    &parameters,
                    instance_name,
                )?,
                0.0,
            )?)
        }
        ControllerPart::Native(c) => {
            let mut c = NativeSampled::new(c);
            // What the FMU answers before any input is set (the Jacobi couplings read it).
            c.set_inputs(&ControllerInputs::at_rest(
                &master.outputs()?.sensors,
                &slave.outputs()?.sensors,
            ))?;
            Box::new(c)
        }
    };
    Ok(teleop_sim::cosim::run::<N, F, _, _, _>(
        Components {
            controller: controller.as_mut(),
            master: master.as_mut(),
            slave: slave.as_mut(),
        },
        nominal,
        &settings,
        progress,
    )?)
}

/// Runs the scenario's system (the controller and the two sites, each native or an FMU as
/// `parts` says; the controller's parameters from the scenario) in the project's
/// co-simulation master with `coupling`, for the scenario's duration at its controller
/// period, recording at its output interval. This is the one loop of every two-link run that
/// goes through an FMU or a host's coupling (`teleop run`, `teleop run-fmus`): the scenario's
/// parts for [`run_parts`].
pub fn run_system(
    scenario: &Scenario<2, TwoLink>,
    parts: &SystemParts<'_>,
    coupling: Coupling,
    progress: &mut dyn FnMut(f64),
) -> Result<CosimRun<2>, SystemError> {
    let grid = SystemGrid::of(scenario);
    // Checked before any FMU is opened.
    grid.settings(coupling)?;
    let (master, slave) = match parts.sites {
        Some(f) => (
            SitePart::Fmu {
                path: f.master,
                parameters: &f.parameters.master,
            },
            SitePart::Fmu {
                path: f.slave,
                parameters: &f.parameters.slave,
            },
        ),
        None if scenario.file.simulation.plant == PlantKind::Analytic => {
            let site = |side| scenario.analytic_site(side).map_err(SimError::Plant);
            (
                SitePart::native(site(Side::Master)?),
                SitePart::native(site(Side::Slave)?),
            )
        }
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
    let controller = match parts.controller {
        Some(path) => ControllerPart::Fmu {
            path,
            parameters: parameters(&scenario.controller)?,
            instance_name: &scenario.file.name,
        },
        None => ControllerPart::Native(teleop_sim::run::native_controller(scenario)?),
    };
    run_parts::<2, TwoLink>(
        Parts {
            controller,
            master,
            slave,
        },
        &teleop_sim::run::nominal_models(scenario),
        &grid,
        coupling,
        progress,
    )
}

/// Runs the scenario's three FMUs (the files of `fmus`, the controller's parameters from the
/// scenario, the sites' `sites`) in the project's co-simulation master with `coupling`:
/// [`run_system`] with every part an FMU.
pub fn run_fmus(
    scenario: &Scenario<2, TwoLink>,
    sites: &SiteParameters,
    fmus: &SystemFmus,
    coupling: Coupling,
    progress: &mut dyn FnMut(f64),
) -> Result<CosimRun<2>, SystemError> {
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
