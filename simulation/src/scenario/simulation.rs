//! `[simulation]`: the time grid, mode, plant, controller, sites and coupling, and their validation.

use super::validate::*;
use super::*;
use crate::closed_loop::{Actuation, LoopSettings, Mode};
use crate::cosim::Coupling;
use crate::integrator::Integrator;
use crate::plant::PlantKind;
use serde::{Deserialize, Serialize};
use std::path::PathBuf;

/// Which implementation of the controller runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ControllerKind {
    /// The Rust controller in-process.
    Native,
    /// The packaged FMU, loaded with dlopen.
    Fmu,
}

/// Which implementation of the sites (each arm with its hand or environment) runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SitesKind {
    /// The plant of `simulation.plant` in-process.
    Native,
    /// The site FMUs of the `simulation.plant` backend (`master_site`/`slave_site` for the
    /// analytic plant, `master_site_rapier`/`slave_site_rapier` for rapier), loaded with
    /// dlopen and run with the controller in the co-simulation master ([`crate::cosim`]).
    Fmu,
}

/// A [`Coupling`] by its scenario-file (and `--coupling`) name: `"sampled"`, `"ecos"`,
/// `"libcosim"`, `"jacobi-N"` (Jacobi with `N` input updates in initialization mode) or
/// `"exact"`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(try_from = "String", into = "String")]
pub struct CouplingName(pub Coupling);

impl std::str::FromStr for CouplingName {
    type Err = String;
    fn from_str(text: &str) -> Result<Self, String> {
        Ok(Self(match text {
            "sampled" => Coupling::Sampled,
            "ecos" => Coupling::ECOS,
            "libcosim" => Coupling::LIBCOSIM,
            "exact" => Coupling::Exact,
            other => match other.strip_prefix("jacobi-").map(str::parse) {
                Some(Ok(init_updates)) => Coupling::Jacobi { init_updates },
                _ => {
                    return Err(format!(
                        "unknown coupling {other:?} (sampled, ecos, libcosim, exact or \
                         jacobi-N: Jacobi with N input updates in initialization mode)"
                    ));
                }
            },
        }))
    }
}

impl TryFrom<String> for CouplingName {
    type Error = String;
    fn try_from(text: String) -> Result<Self, String> {
        text.parse()
    }
}

impl std::fmt::Display for CouplingName {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self.0 {
            Coupling::Sampled => f.write_str("sampled"),
            c if c == Coupling::ECOS => f.write_str("ecos"),
            c if c == Coupling::LIBCOSIM => f.write_str("libcosim"),
            Coupling::Jacobi { init_updates } => write!(f, "jacobi-{init_updates}"),
            Coupling::Exact => f.write_str("exact"),
        }
    }
}

impl From<CouplingName> for String {
    fn from(c: CouplingName) -> Self {
        c.to_string()
    }
}

/// `[simulation]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SimulationSection {
    /// `"continuous"` (algebraic loop solved exactly) or `"sampled"` (zero-order hold).
    pub mode: ModeName,
    /// End time (s).
    pub duration: f64,
    /// Integration step (s): RK4 step (continuous) or plant substep (sampled).
    pub step: f64,
    /// Controller period (s), sampled mode.
    #[serde(default = "default_period")]
    pub controller_period: f64,
    /// Interval between CSV rows (s).
    pub output_interval: f64,
    /// `"analytic"` or `"rapier"`.
    #[serde(default = "default_plant")]
    pub plant: PlantKind,
    /// `"native"` or `"fmu"`.
    #[serde(default = "default_controller")]
    pub controller: ControllerKind,
    /// Path of the `.fmu` when `controller = "fmu"` (default `target/fmu/dob_teleop.fmu`);
    /// relative to the scenario file's directory when read from a file.
    #[serde(default)]
    pub fmu: Option<PathBuf>,
    /// `"native"` (default) or `"fmu"`: the site FMUs of the `plant` backend (`plant` keeps
    /// naming the backend, analytic or rapier, for either implementation).
    #[serde(default = "default_sites")]
    pub sites: SitesKind,
    /// Path of the master site FMU when `sites = "fmu"` (default
    /// `target/fmu/master_site.fmu`, or `master_site_rapier.fmu` for `plant = "rapier"`).
    #[serde(default)]
    pub master_site_fmu: Option<PathBuf>,
    /// Path of the slave site FMU when `sites = "fmu"` (default `target/fmu/slave_site.fmu`,
    /// or `slave_site_rapier.fmu`).
    #[serde(default)]
    pub slave_site_fmu: Option<PathBuf>,
    /// How the controller and the sites exchange values ([`Coupling`], [`CouplingName`]):
    /// `"exact"` (the default and the only one in continuous mode), `"sampled"` (the default
    /// in sampled mode), `"ecos"`, `"libcosim"`, `"jacobi-N"` (sampled mode).
    #[serde(default)]
    pub coupling: Option<CouplingName>,
    /// `"cartesian"` (the paper) or `"joint_torque"` (through the nominal Jacobian).
    #[serde(default = "default_actuation")]
    pub actuation: ActuationName,
    /// Any recorded signal above this magnitude stops the run as diverged.
    #[serde(default = "default_limit")]
    pub divergence_limit: f64,
    /// The analytic plant's integrator: `"rk4"` (default) or `"rosenbrock"` (the stiff
    /// ROS34PW2 W-method with error-controlled steps inside each `step`; see
    /// [`crate::integrator`]).
    #[serde(default)]
    pub integrator: IntegratorName,
    /// Local error tolerance of the `"rosenbrock"` integrator (rad, rad/s).
    #[serde(default = "default_tolerance")]
    pub tolerance: f64,
}

fn default_tolerance() -> f64 {
    1e-6
}

/// Integrator names in scenario files.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum IntegratorName {
    /// See [`Integrator::Rk4`].
    #[default]
    Rk4,
    /// See [`Integrator::Rosenbrock`].
    Rosenbrock,
}

impl IntegratorName {
    /// The integrator with its tolerance.
    pub fn integrator(self, tolerance: f64) -> Integrator {
        match self {
            Self::Rk4 => Integrator::Rk4,
            Self::Rosenbrock => Integrator::Rosenbrock { tolerance },
        }
    }
}

fn default_period() -> f64 {
    1e-3
}
fn default_plant() -> PlantKind {
    PlantKind::Analytic
}
fn default_controller() -> ControllerKind {
    ControllerKind::Native
}
fn default_sites() -> SitesKind {
    SitesKind::Native
}
fn default_actuation() -> ActuationName {
    ActuationName::Cartesian
}
fn default_limit() -> f64 {
    1e6
}

/// Mode names in scenario files.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ModeName {
    /// See [`Mode::Continuous`].
    Continuous,
    /// See [`Mode::Sampled`].
    Sampled,
}

/// Actuation names in scenario files.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ActuationName {
    /// See [`Actuation::Cartesian`].
    Cartesian,
    /// See [`Actuation::JointTorque`].
    JointTorque,
}

impl SimulationSection {
    /// `coupling` or the mode's default (see [`Scenario::coupling`]).
    pub fn coupling(&self) -> Coupling {
        self.coupling.map_or(
            match self.mode {
                ModeName::Continuous => Coupling::Exact,
                ModeName::Sampled => Coupling::Sampled,
            },
            |c| c.0,
        )
    }

    /// Validates the section (time grid, mode, plant, couplings, FMU paths) and builds the
    /// loop settings, naming the key of the first problem.
    pub fn loop_settings(&self) -> Result<LoopSettings, ScenarioError> {
        let sim = self;
        let mode = match sim.mode {
            ModeName::Continuous => Mode::Continuous,
            ModeName::Sampled => Mode::Sampled,
        };
        let duration = positive("simulation.duration", sim.duration)?;
        let step = positive("simulation.step", sim.step)?;
        let period = positive("simulation.controller_period", sim.controller_period)?;
        let output = positive("simulation.output_interval", sim.output_interval)?;
        positive("simulation.divergence_limit", sim.divergence_limit)?;
        // Through an FMU the loop runs in the co-simulation master at the controller period
        // (continuous mode: the exact coupling, the commands held over each period).
        let through_fmu = sim.controller == ControllerKind::Fmu || sim.sites == SitesKind::Fmu;
        let by_period = (mode == Mode::Sampled || through_fmu).then_some(period);
        crate::grid::run_size(duration, step, output, by_period)
            .map_err(|e| bad(e.key, e.message))?;
        match mode {
            Mode::Continuous => {
                if LoopSettings::ratio(output, step).is_none() {
                    return Err(bad(
                        "simulation.output_interval",
                        format!("{output} s is not a whole multiple of step {step} s"),
                    ));
                }
                if sim.plant != PlantKind::Analytic && sim.sites == SitesKind::Native {
                    return Err(bad(
                        "simulation.mode",
                        "continuous mode solves the algebraic loop with the analytic model; \
                         use mode = \"sampled\" with the rapier plant (or its site FMUs, \
                         sites = \"fmu\")",
                    ));
                }
                if let Some(c) = sim.coupling.filter(|c| c.0 != Coupling::Exact) {
                    return Err(bad(
                        "simulation.coupling",
                        format!(
                            "\"{c}\" is a sampled coupling: continuous mode solves the loop \
                             (\"exact\"); use mode = \"sampled\" for it"
                        ),
                    ));
                }
            }
            Mode::Sampled => {
                if sim.coupling.is_some_and(|c| c.0 == Coupling::Exact) {
                    return Err(bad(
                        "simulation.coupling",
                        "\"exact\" solves the acceleration/force loop at every communication \
                         point: that is mode = \"continuous\"",
                    ));
                }
            }
        }
        if by_period.is_some() {
            if LoopSettings::ratio(period, step).is_none() {
                return Err(bad(
                    "simulation.step",
                    format!("{step} s does not divide controller_period {period} s"),
                ));
            }
            if LoopSettings::ratio(output, period).is_none() {
                return Err(bad(
                    "simulation.output_interval",
                    format!("{output} s is not a whole multiple of controller_period {period} s"),
                ));
            }
        }
        let coupling = self.coupling();
        if sim.sites == SitesKind::Native
            && sim.plant != PlantKind::Analytic
            && !matches!(coupling, Coupling::Sampled)
        {
            return Err(bad(
                "simulation.coupling",
                format!(
                    "\"{}\" with the native rapier plant: it runs the sampled coupling only \
                     (the other couplings need sites of their own: the analytic plant, or \
                     sites = \"fmu\")",
                    CouplingName(coupling)
                ),
            ));
        }
        for (key, set, used) in [
            (
                "simulation.fmu",
                sim.fmu.is_some(),
                sim.controller == ControllerKind::Fmu,
            ),
            (
                "simulation.master_site_fmu",
                sim.master_site_fmu.is_some(),
                sim.sites == SitesKind::Fmu,
            ),
            (
                "simulation.slave_site_fmu",
                sim.slave_site_fmu.is_some(),
                sim.sites == SitesKind::Fmu,
            ),
        ] {
            if set && !used {
                return Err(bad(
                    key,
                    "a path of an FMU this scenario does not run (set controller = \"fmu\" or \
                     sites = \"fmu\", or remove the key)",
                ));
            }
        }
        Ok(LoopSettings {
            mode,
            duration,
            step,
            controller_period: period,
            output_interval: output,
            actuation: match sim.actuation {
                ActuationName::Cartesian => Actuation::Cartesian,
                ActuationName::JointTorque => Actuation::JointTorque,
            },
            divergence_limit: sim.divergence_limit,
            integrator: sim
                .integrator
                .integrator(positive("simulation.tolerance", sim.tolerance)?),
        })
    }
}
