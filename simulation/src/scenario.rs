//! Scenario files (TOML): every parameter of a run, named, with unknown keys rejected.
//!
//! See `scenarios/paper.toml` for a complete, commented example. Parsing is strict: an unknown
//! key is an error naming the key, and [`ScenarioFile::build`] rejects invalid values naming
//! the field (negative mass, a gain matrix that is not positive definite, a singular initial
//! pose, a step that does not divide the period, …).

use crate::analytic_plant::AnalyticPlant;
use crate::closed_loop::{Actuation, LoopSettings, Mode};
use crate::cosim::Coupling;
use crate::family::{ThreeLink, TwoLink};
use crate::friction::{JointFriction, StribeckFriction};
use crate::integrator::Integrator;
use crate::interaction::{
    AttachedInertia, Environment, ForceProfile, Hand, Impedance, RotationalImpedance, Wall, Xy,
};
pub use crate::plant::PlantKind;
use crate::plant::{ArmSpec, PlantSpec};
use nalgebra::{Matrix2, Vector2};
use serde::{Deserialize, Serialize};
use std::path::PathBuf;
use teleop_core::{
    CartesianArm, ControllerConfig, FilterCutoffs, FilterForm, Gains, Matrix, PlanarArm,
    PlanarLink, Switches, TwoLinkArm, TwoLinkParams, Vector, theorem,
};

/// A field that failed validation, with the reason.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{field}: {message}")]
pub struct ScenarioError {
    /// Dotted path of the field, e.g. `controller.gains.lm`.
    pub field: String,
    /// What is wrong.
    pub message: String,
}

fn bad(field: impl Into<String>, message: impl Into<String>) -> ScenarioError {
    ScenarioError {
        field: field.into(),
        message: message.into(),
    }
}

/// The whole scenario file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScenarioFile {
    /// Short name, used in reports.
    pub name: String,
    /// What the scenario shows.
    #[serde(default)]
    pub description: String,
    /// Gravity along −y (m/s²).
    pub gravity: f64,
    /// Time grid, mode, plant and controller choice.
    pub simulation: SimulationSection,
    /// The master arm.
    pub master: ArmSection,
    /// The slave arm.
    pub slave: ArmSection,
    /// The operator's hand.
    pub hand: HandSection,
    /// What the slave touches.
    pub environment: EnvironmentSection,
    /// Controller and observers.
    pub controller: ControllerSection,
    /// How the summary measures settling.
    #[serde(default)]
    pub summary: SummarySection,
    /// Options of the rapier plant (used when `simulation.plant = "rapier"`).
    #[serde(default)]
    pub rapier: RapierSection,
}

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
    /// Path of the `.fmu` when `controller = "fmu"` (default `target/fmu/dob_teleop.fmu`).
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

/// `[master]` / `[slave]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ArmSection {
    /// True (physical) parameters.
    #[serde(rename = "true")]
    pub true_params: TwoLinkParams,
    /// Nominal parameters the controller uses (the paper's hatted values).
    pub nominal: TwoLinkParams,
    /// Initial joint angles (degrees); the arm starts at rest.
    pub initial_q_deg: Xy,
    /// Extra point mass at the end effector unknown to the controller (kg).
    #[serde(default)]
    pub payload: f64,
    /// Joint friction.
    pub friction: FrictionSection,
    /// Constant unmeasured Cartesian force on the end effector (N).
    #[serde(default)]
    pub constant_disturbance: Xy,
}

/// `[master.friction]`: Stribeck coefficients per joint.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FrictionSection {
    /// Coulomb `Fc` per joint (N·m).
    pub coulomb: Xy,
    /// Static `Fs` per joint (N·m).
    #[serde(rename = "static")]
    pub static_: Xy,
    /// Viscous `Fv` per joint (N·m·s/rad).
    pub viscous: Xy,
    /// Stribeck velocity `vs` per joint (rad/s).
    pub stribeck_velocity: Xy,
    /// `tanh(qd/ε)` regularisation of `sgn` (rad/s); 0 = exact sign.
    pub epsilon: f64,
}

/// Where a spring's rest position is.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum RestPosition {
    /// `"initial"`: the end effector's initial position (the project's default,
    /// docs/src/paper/departures.md, item 5).
    Named(RestName),
    /// An explicit point (m).
    Point(Xy),
}

/// The named rest position.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RestName {
    /// The end effector's initial position.
    Initial,
}

impl Default for RestPosition {
    fn default() -> Self {
        Self::Named(RestName::Initial)
    }
}

/// `[hand]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HandSection {
    /// `mh` (kg).
    pub mass: f64,
    /// `bh` (N·s/m).
    pub damping: f64,
    /// `kh` (N/m).
    pub stiffness: f64,
    /// Spring rest position.
    #[serde(default)]
    pub rest: RestPosition,
    /// Operator force `fh*(t)`.
    #[serde(default)]
    pub exogenous: ForceProfile,
}

/// `[environment]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum EnvironmentSection {
    /// The paper's `Ze = me s² + be s + ke` attached to the slave.
    SpringDamper {
        /// `me` (kg).
        mass: f64,
        /// `be` (N·s/m).
        damping: f64,
        /// `ke` (N/m).
        stiffness: f64,
        /// Spring rest position.
        #[serde(default)]
        rest: RestPosition,
        /// `fe*(t)`.
        #[serde(default)]
        exogenous: ForceProfile,
    },
    /// A penalty wall with prescribed stiffness and damping.
    CompliantWall {
        /// A point on the surface (m).
        point: Xy,
        /// Outward normal (normalised on load).
        normal: Xy,
        /// Stiffness (N/m).
        stiffness: f64,
        /// Damping (N·s/m).
        damping: f64,
    },
    /// A rigid collider resolved by rapier's contact solver.
    RigidWall {
        /// A point on the surface (m).
        point: Xy,
        /// Outward normal (normalised on load).
        normal: Xy,
    },
    /// Nothing to touch.
    Free,
}

/// A gain matrix: `[a, b]` for `diag(a, b)` or `[[a, b], [c, d]]` row by row.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum GainMatrix {
    /// Diagonal entries.
    Diagonal(Xy),
    /// Full matrix, rows.
    Full([Xy; 2]),
}

impl GainMatrix {
    /// The matrix.
    pub fn matrix(&self) -> Matrix2<f64> {
        match self {
            Self::Diagonal(d) => Matrix2::new(d[0], 0.0, 0.0, d[1]),
            Self::Full(r) => Matrix2::new(r[0][0], r[0][1], r[1][0], r[1][1]),
        }
    }
}

/// `[controller.gains]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GainsSection {
    /// `Kmv` (1/s).
    pub kmv: GainMatrix,
    /// `Kmp` (1/s²).
    pub kmp: GainMatrix,
    /// `Ksv` (1/s).
    pub ksv: GainMatrix,
    /// `Ksp` (1/s²).
    pub ksp: GainMatrix,
    /// `Cmf` (1/kg).
    pub cmf: GainMatrix,
    /// `Csf` (1/kg).
    pub csf: GainMatrix,
    /// `Lm` (1/s).
    pub lm: GainMatrix,
    /// `Ls` (1/s).
    pub ls: GainMatrix,
}

/// `[controller.filters]`: cutoffs (Hz); omit a key to leave that signal unfiltered.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct FiltersSection {
    /// Cutoff on the measured accelerations (Hz).
    pub acceleration_hz: Option<f64>,
    /// Cutoff on the measured forces (Hz).
    pub force_hz: Option<f64>,
    /// `"digital"` or `"zoh_state"` ([`teleop_core::FilterForm`]); omitted: see
    /// [`FilterFormName::default_for`].
    pub form: Option<FilterFormName>,
}

/// Filter form names in scenario files.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FilterFormName {
    /// [`teleop_core::FilterForm::ZohState`]: the continuous filter's state, read one period
    /// late by a sampled controller.
    ZohState,
    /// [`teleop_core::FilterForm::Digital`] at the controller period: includes the current
    /// sample.
    Digital,
}

impl FilterFormName {
    /// The form used when the key is omitted: `digital` in sampled mode (what a real sampled
    /// controller runs: one period less delayed and stable over a wider range of cutoffs,
    /// docs/src/theory/sampled-stability.md); in continuous mode the filters are the
    /// continuous `y' = ωc (u − y)`, whose only form is `zoh_state`.
    pub fn default_for(mode: ModeName) -> Self {
        match mode {
            ModeName::Sampled => Self::Digital,
            ModeName::Continuous => Self::ZohState,
        }
    }
}

/// `[controller]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ControllerSection {
    /// Use the disturbance observers (false: the paper's conventional scheme).
    pub observer: bool,
    /// Keep the acceleration terms of `C1`, `C4` (Remark 2).
    pub acceleration_terms: bool,
    /// `γ` of (18)–(19).
    pub gamma: f64,
    /// Gains.
    pub gains: GainsSection,
    /// Measurement filters.
    #[serde(default)]
    pub filters: FiltersSection,
    /// Smallest `|sin q2|` the nominal models accept.
    #[serde(default = "default_singularity")]
    pub singularity_tolerance: f64,
}

fn default_singularity() -> f64 {
    teleop_core::two_link::DEFAULT_SINGULARITY_TOLERANCE
}

/// `[summary]`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SummarySection {
    /// Time after which errors count as "post-settling" (s).
    pub settle_time: f64,
}

impl Default for SummarySection {
    fn default() -> Self {
        Self { settle_time: 5.0 }
    }
}

/// `[rapier]`: options of the rapier plant (see `plant_rapier::RapierSettings`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RapierSection {
    /// Pipeline calls per plant step (torques recomputed before each).
    pub substeps: usize,
    /// Solver iterations per pipeline call.
    pub solver_iterations: usize,
    /// `"linearly_implicit"` (friction slope in rapier's implicit joint damping, stable at any
    /// step) or `"explicit"` (friction torque from the step's initial velocity).
    pub friction_scheme: FrictionSchemeName,
    /// Contact natural frequency of the rigid wall (Hz).
    pub contact_natural_frequency: f64,
    /// Contact damping ratio of the rigid wall.
    pub contact_damping_ratio: f64,
    /// Radius of the slave's tip collider (m).
    pub tip_radius: f64,
}

/// Friction integration schemes of the rapier plant.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FrictionSchemeName {
    /// Slope into implicit joint damping.
    LinearlyImplicit,
    /// Explicit torque.
    Explicit,
}

impl Default for RapierSection {
    fn default() -> Self {
        Self {
            substeps: 1,
            solver_iterations: 4,
            friction_scheme: FrictionSchemeName::LinearlyImplicit,
            contact_natural_frequency: 60.0,
            contact_damping_ratio: 10.0,
            tip_radius: 0.01,
        }
    }
}

/// A validated scenario, ready to run.
#[derive(Debug, Clone, PartialEq)]
pub struct Scenario {
    /// The file it came from (for reports).
    pub file: ScenarioFile,
    /// Plant specification.
    pub plant: PlantSpec<2, TwoLink>,
    /// Controller configuration with the nominal models.
    pub controller: ControllerConfig<2, TwoLinkArm, TwoLinkArm>,
    /// Loop settings.
    pub settings: LoopSettings,
}

impl Scenario {
    /// Reads and validates a scenario file.
    pub fn load(path: &std::path::Path) -> Result<Self, String> {
        let text = crate::text_file::read(path)?;
        Self::parse(&text).map_err(|e| format!("{}: {e}", path.display()))
    }

    /// Parses and validates scenario text.
    pub fn parse(text: &str) -> Result<Self, String> {
        let file: ScenarioFile = toml::from_str(text).map_err(|e| e.to_string())?;
        file.build().map_err(|e| e.to_string())
    }

    /// How the controller and the sites exchange values: `simulation.coupling`, by default
    /// [`Coupling::Exact`] in continuous mode and [`Coupling::Sampled`] in sampled mode.
    pub fn coupling(&self) -> Coupling {
        self.file.coupling()
    }

    /// The analytic plant of this scenario at its initial state, with the scenario's
    /// integrator.
    pub fn analytic_plant(&self) -> Result<AnalyticPlant<2, TwoLink>, crate::plant::PlantError> {
        AnalyticPlant::new(&self.plant).map(|p| p.with_integrator(self.settings.integrator))
    }
}

/// `environment.kind = "compliant_wall"` of either arm family.
fn compliant_wall<const N: usize>(
    point: &Xy,
    normal: &Xy,
    stiffness: f64,
    damping: f64,
) -> Result<Environment<N>, ScenarioError> {
    Ok(Environment::CompliantWall(Wall {
        point: finite_xy("environment.point", point)?,
        normal: unit_normal("environment.normal", normal)?,
        stiffness: positive("environment.stiffness", stiffness)?,
        damping: non_negative("environment.damping", damping)?,
    }))
}

/// `environment.kind = "rigid_wall"` of either arm family: rapier's contact solver only.
fn rigid_wall<const N: usize>(
    sim: &SimulationSection,
    point: &Xy,
    normal: &Xy,
) -> Result<Environment<N>, ScenarioError> {
    if sim.plant != PlantKind::Rapier {
        return Err(bad(
            "environment.kind",
            "rigid_wall needs plant = \"rapier\" (the analytic plant has no contact solver; \
             use compliant_wall)",
        ));
    }
    Ok(Environment::RigidWall(Wall {
        point: finite_xy("environment.point", point)?,
        normal: unit_normal("environment.normal", normal)?,
        stiffness: 0.0,
        damping: 0.0,
    }))
}

fn positive(field: &str, v: f64) -> Result<f64, ScenarioError> {
    if v.is_finite() && v > 0.0 {
        Ok(v)
    } else {
        Err(bad(field, format!("{v} must be positive and finite")))
    }
}

fn non_negative(field: &str, v: f64) -> Result<f64, ScenarioError> {
    if v.is_finite() && v >= 0.0 {
        Ok(v)
    } else {
        Err(bad(field, format!("{v} must be finite and ≥ 0")))
    }
}

fn params(field: &str, p: &TwoLinkParams) -> Result<(), ScenarioError> {
    p.validate().map_err(|(name, v)| {
        bad(
            format!("{field}.{name}"),
            format!("{v} must be positive and finite"),
        )
    })
}

fn vec2(a: &Xy) -> Vector2<f64> {
    Vector2::new(a[0], a[1])
}

fn finite_xy(field: &str, a: &Xy) -> Result<Vector2<f64>, ScenarioError> {
    if a.iter().all(|v| v.is_finite()) {
        Ok(vec2(a))
    } else {
        Err(bad(field, format!("{a:?} must be finite")))
    }
}

fn unit_normal(field: &str, a: &Xy) -> Result<Vector2<f64>, ScenarioError> {
    let n = finite_xy(field, a)?;
    let len = n.norm();
    if len < 1e-12 {
        return Err(bad(field, "normal must be a non-zero vector"));
    }
    Ok(n / len)
}

/// The measurement filters of `[controller.filters]` in `mode` at the controller `period`,
/// naming the key of the first problem.
fn filter_cutoffs(
    f: &FiltersSection,
    mode: ModeName,
    period: f64,
) -> Result<FilterCutoffs, ScenarioError> {
    let form = match (f.form, mode) {
        (None, mode) => FilterFormName::default_for(mode),
        (Some(FilterFormName::Digital), ModeName::Continuous) => {
            return Err(bad(
                "controller.filters.form",
                "the digital form is a discrete-time filter at the controller period and \
                     continuous mode has no period: use form = \"zoh_state\" (the continuous \
                     filter) or mode = \"sampled\"",
            ));
        }
        (Some(form), _) => form,
    };
    let filters = FilterCutoffs {
        acceleration_hz: f.acceleration_hz,
        force_hz: f.force_hz,
        form: match form {
            FilterFormName::ZohState => FilterForm::ZohState,
            FilterFormName::Digital => FilterForm::Digital { period },
        },
    };
    filters.validate().map_err(|(n, v)| {
        bad(
            format!("controller.filters.{n}"),
            format!("{v} must be positive"),
        )
    })?;
    Ok(filters)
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

impl ScenarioFile {
    /// `simulation.coupling` or the mode's default (see [`Scenario::coupling`]).
    pub fn coupling(&self) -> Coupling {
        self.simulation.coupling()
    }

    /// Validates every value and assembles the run.
    pub fn build(&self) -> Result<Scenario, ScenarioError> {
        let gravity = non_negative("gravity", self.gravity)?;
        let sim = &self.simulation;
        let settings = sim.loop_settings()?;
        let period = settings.controller_period;

        let c = &self.controller;
        let tol = positive("controller.singularity_tolerance", c.singularity_tolerance)?;
        let arm = |side: &str,
                   a: &ArmSection|
         -> Result<(ArmSpec<2, TwoLink>, TwoLinkArm), ScenarioError> {
            params(&format!("{side}.true"), &a.true_params)?;
            params(&format!("{side}.nominal"), &a.nominal)?;
            non_negative(&format!("{side}.payload"), a.payload)?;
            let q0 =
                finite_xy(&format!("{side}.initial_q_deg"), &a.initial_q_deg)?.map(f64::to_radians);
            let f = &a.friction;
            let friction = StribeckFriction {
                joints: std::array::from_fn(|i| JointFriction {
                    coulomb: f.coulomb[i],
                    r#static: f.static_[i],
                    viscous: f.viscous[i],
                    stribeck_velocity: f.stribeck_velocity[i],
                }),
                epsilon: f.epsilon,
            };
            friction
                .validate()
                .map_err(|m| bad(format!("{side}.friction"), m))?;
            let spec = ArmSpec {
                params: a.true_params,
                payload: a.payload,
                friction,
                initial_q: q0,
                disturbance: finite_xy(
                    &format!("{side}.constant_disturbance"),
                    &a.constant_disturbance,
                )?,
            };
            let mut nominal = TwoLinkArm::new(a.nominal, gravity);
            nominal.singularity_tolerance = tol;
            for (which, model) in [("true", spec.arm(gravity)), ("nominal", nominal)] {
                let mut model = model;
                model.singularity_tolerance = tol;
                if let Err(e) = model.check_pose(&q0) {
                    return Err(bad(
                        format!("{side}.initial_q_deg"),
                        format!("singular initial pose for the {which} model: {e}"),
                    ));
                }
            }
            Ok((spec, nominal))
        };
        let (master, nominal_m) = arm("master", &self.master)?;
        let (slave, nominal_s) = arm("slave", &self.slave)?;
        let x0m = master.arm(gravity).forward_kinematics(&master.initial_q);
        let x0s = slave.arm(gravity).forward_kinematics(&slave.initial_q);
        let rest = |field: &str, r: &RestPosition, initial: Vector2<f64>| match r {
            RestPosition::Named(RestName::Initial) => Ok(initial),
            RestPosition::Point(p) => finite_xy(field, p),
        };

        let h = &self.hand;
        let hand_imp = Impedance {
            mass: h.mass,
            damping: h.damping,
            stiffness: h.stiffness,
        };
        hand_imp.validate().map_err(|m| bad("hand", m))?;
        h.exogenous
            .validate()
            .map_err(|m| bad("hand.exogenous", m))?;
        let hand = Hand {
            impedance: hand_imp,
            rest: rest("hand.rest", &h.rest, x0m)?,
            exogenous: h.exogenous.clone(),
            rotation: RotationalImpedance::NONE,
        };
        let environment = match &self.environment {
            EnvironmentSection::SpringDamper {
                mass,
                damping,
                stiffness,
                rest: r,
                exogenous,
            } => {
                let imp = Impedance {
                    mass: *mass,
                    damping: *damping,
                    stiffness: *stiffness,
                };
                imp.validate().map_err(|m| bad("environment", m))?;
                exogenous
                    .validate()
                    .map_err(|m| bad("environment.exogenous", m))?;
                Environment::SpringDamper {
                    impedance: imp,
                    rest: rest("environment.rest", r, x0s)?,
                    exogenous: exogenous.clone(),
                    rotation: RotationalImpedance::NONE,
                }
            }
            EnvironmentSection::CompliantWall {
                point,
                normal,
                stiffness,
                damping,
            } => compliant_wall(point, normal, *stiffness, *damping)?,
            EnvironmentSection::RigidWall { point, normal } => rigid_wall(sim, point, normal)?,
            EnvironmentSection::Free => Environment::Free,
        };

        let g = &c.gains;
        let gains = Gains {
            kmv: g.kmv.matrix(),
            kmp: g.kmp.matrix(),
            ksv: g.ksv.matrix(),
            ksp: g.ksp.matrix(),
            cmf: g.cmf.matrix(),
            csf: g.csf.matrix(),
            lm: g.lm.matrix(),
            ls: g.ls.matrix(),
            gamma: c.gamma,
        };
        for (name, m) in gains.matrices() {
            let field = format!("controller.gains.{}", name.to_lowercase());
            if !m.iter().all(|v| v.is_finite()) {
                return Err(bad(field, "entries must be finite"));
            }
            let lmin = theorem::sym_eig_min(m);
            if lmin <= 0.0 {
                return Err(bad(
                    field,
                    format!(
                        "not positive definite (smallest eigenvalue of its symmetric part {lmin:.6})"
                    ),
                ));
            }
        }
        if !c.gamma.is_finite() {
            return Err(bad("controller.gamma", "must be finite"));
        }
        let filters = filter_cutoffs(&c.filters, sim.mode, period)?;
        let r = &self.rapier;
        positive(
            "rapier.contact_natural_frequency",
            r.contact_natural_frequency,
        )?;
        positive("rapier.contact_damping_ratio", r.contact_damping_ratio)?;
        if r.solver_iterations == 0 {
            return Err(bad("rapier.solver_iterations", "must be at least 1"));
        }
        positive(
            "summary.settle_time",
            self.summary.settle_time + f64::MIN_POSITIVE,
        )?;
        Ok(Scenario {
            file: self.clone(),
            plant: PlantSpec {
                gravity,
                master,
                slave,
                hand,
                environment,
            },
            controller: ControllerConfig {
                master: nominal_m,
                slave: nominal_s,
                gains,
                switches: Switches {
                    observer: c.observer,
                    acceleration_terms: c.acceleration_terms,
                },
                filters,
            },
            settings,
        })
    }
}

// ---------------------------------------------------------------------------------------
// Three-link scenarios: arms as link lists, task space (x, y, φ).
// ---------------------------------------------------------------------------------------

/// The number of joints of a three-link scenario's arms.
pub const THREE: usize = 3;

/// One link of `[master.arm]` / `[master.nominal]` (the three-link FMU's
/// `master.nominal.link[i].mass|length|com|inertia`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LinkSection {
    /// Mass (kg).
    pub mass: f64,
    /// Length from this joint to the next (or the tip) (m).
    pub length: f64,
    /// Centre of mass from this joint, along the link (m).
    pub com: f64,
    /// Inertia about the centre of mass (kg·m²).
    pub inertia: f64,
}

/// `[master.arm]` / `[master.nominal]`: the links from the base.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LinksSection {
    /// The links, base first.
    pub links: Vec<LinkSection>,
}

/// `[master.friction]` of a three-link arm: Stribeck coefficients, one per joint.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FrictionListSection {
    /// Coulomb `Fc` per joint (N·m).
    pub coulomb: Vec<f64>,
    /// Static `Fs` per joint (N·m).
    #[serde(rename = "static")]
    pub static_: Vec<f64>,
    /// Viscous `Fv` per joint (N·m·s/rad).
    pub viscous: Vec<f64>,
    /// Stribeck velocity `vs` per joint (rad/s).
    pub stribeck_velocity: Vec<f64>,
    /// `tanh(qd/ε)` regularisation of `sgn` (rad/s); 0 = exact sign.
    pub epsilon: f64,
}

/// `[master]` / `[slave]` of a three-link scenario.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LinkArmSection {
    /// The true (physical) links.
    pub arm: LinksSection,
    /// The nominal links the controller uses.
    pub nominal: LinksSection,
    /// Initial joint angles (degrees), one per joint; the arm starts at rest.
    pub initial_q_deg: Vec<f64>,
    /// Extra point mass at the end effector unknown to the controller (kg).
    #[serde(default)]
    pub payload: f64,
    /// Joint friction.
    pub friction: FrictionListSection,
    /// Constant unmeasured task-space force `(Fx, Fy, τφ)` on the end effector (N, N·m);
    /// zero if omitted.
    #[serde(default)]
    pub constant_disturbance: Option<Vec<f64>>,
}

/// `rotation = { inertia, damping, stiffness }` of the hand or the spring–damper environment:
/// the rotational impedance on `φ` (kg·m², N·m·s/rad, N·m/rad; `inertia` optional, 0).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RotationSection {
    /// `Jφ` (kg·m²), 0 when omitted.
    #[serde(default)]
    pub inertia: f64,
    /// `bφ` (N·m·s/rad).
    pub damping: f64,
    /// `kφ` (N·m/rad).
    pub stiffness: f64,
}

impl From<RotationSection> for RotationalImpedance {
    fn from(r: RotationSection) -> Self {
        Self {
            inertia: r.inertia,
            damping: r.damping,
            stiffness: r.stiffness,
        }
    }
}

/// `[hand]` of a three-link scenario: the paper's keys plus `rotation`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LinkHandSection {
    /// `mh` (kg), on `x, y`.
    pub mass: f64,
    /// `bh` (N·s/m).
    pub damping: f64,
    /// `kh` (N/m).
    pub stiffness: f64,
    /// The rotational spring–damper on `φ`.
    pub rotation: RotationSection,
    /// Spring rest position `(x, y)`; the rest angle is the initial `φ`.
    #[serde(default)]
    pub rest: RestPosition,
    /// Operator force `fh*(t)` on `x, y`.
    #[serde(default)]
    pub exogenous: ForceProfile,
}

/// `[environment]` of a three-link scenario.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum LinkEnvironmentSection {
    /// `Ze = me s² + be s + ke` on `x, y` and a rotational spring–damper on `φ`.
    SpringDamper {
        /// `me` (kg).
        mass: f64,
        /// `be` (N·s/m).
        damping: f64,
        /// `ke` (N/m).
        stiffness: f64,
        /// The rotational spring–damper on `φ`.
        rotation: RotationSection,
        /// Spring rest position `(x, y)`; the rest angle is the initial `φ`.
        #[serde(default)]
        rest: RestPosition,
        /// `fe*(t)` on `x, y`.
        #[serde(default)]
        exogenous: ForceProfile,
    },
    /// A penalty wall on `x, y` (no torque on `φ`).
    CompliantWall {
        /// A point on the surface (m).
        point: Xy,
        /// Outward normal (normalised on load).
        normal: Xy,
        /// Stiffness (N/m).
        stiffness: f64,
        /// Damping (N·s/m).
        damping: f64,
    },
    /// A rigid collider on `x, y` resolved by rapier's contact solver (no torque on `φ`).
    RigidWall {
        /// A point on the surface (m).
        point: Xy,
        /// Outward normal (normalised on load).
        normal: Xy,
    },
    /// Nothing to touch.
    Free,
}

/// A gain of `N` axes: `[a, b, c]` for a diagonal matrix or `[[…], […], […]]` row by row.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum GainList {
    /// Diagonal entries.
    Diagonal(Vec<f64>),
    /// Full matrix, rows.
    Full(Vec<Vec<f64>>),
}

impl GainList {
    /// The `N × N` matrix, or an error naming `field` and both sizes.
    pub fn matrix<const N: usize>(&self, field: &str) -> Result<Matrix<N>, ScenarioError> {
        match self {
            Self::Diagonal(d) => {
                let d = vector::<N>(field, d)?;
                Ok(Matrix::<N>::from_diagonal(&d))
            }
            Self::Full(rows) => {
                if rows.len() != N || rows.iter().any(|r| r.len() != N) {
                    return Err(bad(
                        field,
                        format!(
                            "a {N} × {N} matrix needs {N} rows of {N} entries (got {} rows of \
                             {:?} entries)",
                            rows.len(),
                            rows.iter().map(Vec::len).collect::<Vec<_>>()
                        ),
                    ));
                }
                Ok(Matrix::<N>::from_fn(|i, j| rows[i][j]))
            }
        }
    }
}

/// `[controller.gains]` of a three-link scenario.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GainListsSection {
    /// `Kmv` (1/s).
    pub kmv: GainList,
    /// `Kmp` (1/s²).
    pub kmp: GainList,
    /// `Ksv` (1/s).
    pub ksv: GainList,
    /// `Ksp` (1/s²).
    pub ksp: GainList,
    /// `Cmf` (1/kg on `x, y`; 1/(kg·m²) on `φ`).
    pub cmf: GainList,
    /// `Csf`.
    pub csf: GainList,
    /// `Lm` (1/s).
    pub lm: GainList,
    /// `Ls` (1/s).
    pub ls: GainList,
}

/// `[controller]` of a three-link scenario.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LinkControllerSection {
    /// Use the disturbance observers.
    pub observer: bool,
    /// Keep the acceleration terms of `C1`, `C4` (Remark 2).
    pub acceleration_terms: bool,
    /// `γ` of (18)–(19).
    pub gamma: f64,
    /// Gains.
    pub gains: GainListsSection,
    /// Measurement filters.
    #[serde(default)]
    pub filters: FiltersSection,
    /// Smallest `|sin q2|` the nominal models accept.
    #[serde(default = "default_singularity")]
    pub singularity_tolerance: f64,
}

/// A three-link scenario file: the two-link file's sections with link lists, per-joint
/// vectors, gains of three axes and the rotational impedances on `φ`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LinkScenarioFile {
    /// Short name, used in reports.
    pub name: String,
    /// What the scenario shows.
    #[serde(default)]
    pub description: String,
    /// Gravity along −y (m/s²).
    pub gravity: f64,
    /// Time grid and mode (the same keys as a two-link scenario).
    pub simulation: SimulationSection,
    /// The master arm.
    pub master: LinkArmSection,
    /// The slave arm.
    pub slave: LinkArmSection,
    /// The operator's hand.
    pub hand: LinkHandSection,
    /// What the slave touches.
    pub environment: LinkEnvironmentSection,
    /// Controller and observers.
    pub controller: LinkControllerSection,
    /// How the summary measures settling.
    #[serde(default)]
    pub summary: SummarySection,
    /// Options of the rapier plant (used when `simulation.plant = "rapier"`).
    #[serde(default)]
    pub rapier: RapierSection,
}

/// The three-link arms' links.
pub type Links3 = [PlanarLink; THREE];

/// A validated three-link scenario, ready to run.
#[derive(Debug, Clone, PartialEq)]
pub struct ThreeLinkScenario {
    /// The file it came from.
    pub file: LinkScenarioFile,
    /// Plant specification.
    pub plant: PlantSpec<THREE, ThreeLink>,
    /// Controller configuration with the nominal models.
    pub controller: ControllerConfig<THREE, PlanarArm<THREE>, PlanarArm<THREE>>,
    /// Loop settings.
    pub settings: LoopSettings,
}

/// A scenario of either arm family: the two-link file (`[master.true]`) or a link list
/// (`[master.arm]`).
#[derive(Debug, Clone, PartialEq)]
pub enum AnyScenario {
    /// The paper's two-link arms.
    TwoLink(Box<Scenario>),
    /// Arms of three links.
    ThreeLink(Box<ThreeLinkScenario>),
}

impl AnyScenario {
    /// Reads and validates a scenario file of either family.
    pub fn load(path: &std::path::Path) -> Result<Self, String> {
        let text = crate::text_file::read(path)?;
        Self::parse(&text).map_err(|e| format!("{}: {e}", path.display()))
    }

    /// Parses scenario text: a `[master.arm]` table makes it a three-link scenario.
    pub fn parse(text: &str) -> Result<Self, String> {
        let value: toml::Table = toml::from_str(text).map_err(|e| e.to_string())?;
        let links = value.get("master").and_then(|m| m.get("arm")).is_some();
        if links {
            ThreeLinkScenario::parse(text).map(|s| Self::ThreeLink(Box::new(s)))
        } else {
            Scenario::parse(text).map(|s| Self::TwoLink(Box::new(s)))
        }
    }

    /// The scenario's name.
    pub fn name(&self) -> &str {
        match self {
            Self::TwoLink(s) => &s.file.name,
            Self::ThreeLink(s) => &s.file.name,
        }
    }

    /// The loop settings.
    pub fn settings(&self) -> &LoopSettings {
        match self {
            Self::TwoLink(s) => &s.settings,
            Self::ThreeLink(s) => &s.settings,
        }
    }
}

/// `v` as a vector of `N`, or an error naming `field` and both lengths.
fn vector<const N: usize>(field: &str, v: &[f64]) -> Result<Vector<N>, ScenarioError> {
    if v.len() != N {
        return Err(bad(
            field,
            format!("needs {N} entries, one per joint or axis (got {})", v.len()),
        ));
    }
    if !v.iter().all(|x| x.is_finite()) {
        return Err(bad(field, format!("{v:?} must be finite")));
    }
    Ok(Vector::<N>::from_fn(|i, _| v[i]))
}

/// The links of `section` as `N` validated [`PlanarLink`]s.
fn links<const N: usize>(
    field: &str,
    section: &LinksSection,
) -> Result<[PlanarLink; N], ScenarioError> {
    let l = &section.links;
    if l.len() != N {
        return Err(bad(
            format!("{field}.links"),
            format!(
                "{} links: this scenario family has arms of {N} links (two-link arms use \
                 [master.true] with m1, m2, l1, l2)",
                l.len()
            ),
        ));
    }
    let out: [PlanarLink; N] = std::array::from_fn(|i| PlanarLink {
        mass: l[i].mass,
        length: l[i].length,
        com: l[i].com,
        inertia: l[i].inertia,
    });
    for (i, link) in out.iter().enumerate() {
        link.validate().map_err(|(name, v)| {
            bad(
                format!("{field}.links[{i}].{name}"),
                format!("{v} is out of range (mass, length > 0; inertia ≥ 0; all finite)"),
            )
        })?;
    }
    Ok(out)
}

/// The loop's acceleration matrix of the continuous closed loop (the "loop inertia"):
///
/// ```text
/// E = [[M̂xm⁻¹ Mxm + Cmf Ih,  −α I + Cmf Ie],
///      [−α I + Csf Ih,        M̂xs⁻¹ Mxs + Csf Ie]]
/// ```
///
/// with `Mx` the true and `M̂x` the nominal Cartesian inertias, `Ih = diag(mh, mh, Jh)`,
/// `Ie = diag(me, me, Je)` (the hand's and environment's point masses on `x, y`, their
/// rotational inertias on `φ`, [`crate::interaction::AttachedInertia`]) and
/// `α = 1` with the acceleration terms of `C1`, `C4`, else 0. From (1)–(5) with
/// `fh = fh⁰ − Ih x''m`, `fe = fe⁰ + Ie x''s`, the two laws premultiplied by `M̂x⁻¹`
/// give `E (x''m, x''s) = r(x, x', d, d̂)`, where `r` holds the damping
/// `D = [[Kmv + Cmf Bh, −Kmv + Cmf Be], [−Ksv + Csf Bh, Ksv + Csf Be]]` on the velocities.
/// The fast motion is `E v' = −D v`: an eigenvalue of `E` with a negative real part makes
/// it grow at about `‖D‖/|λ|` (the three-link divergence). With exact nominal models and
/// `α = 1` and `Jh = Je = 0`, `E` is singular along `φ` (the common rotation of both tips
/// has no inertia in the loop), so the nominal wrist errors decide the sign of the small
/// eigenvalue; a rotational inertia adds `Cmf Jh + Csf Je` there. Two links:
/// `Cmf mh = 11.6` keeps it far from zero.
pub fn loop_inertia<const N: usize, A: CartesianArm<N>>(
    true_arms: [&A; 2],
    nominal: [&A; 2],
    q: [&Vector<N>; 2],
    gains: &Gains<N>,
    acceleration_terms: bool,
    attached: (AttachedInertia, AttachedInertia),
) -> Result<nalgebra::DMatrix<f64>, teleop_core::ArmError> {
    let z = Vector::<N>::zeros();
    // M̂x⁻¹ Mx of one side.
    let ratio = |i: usize| -> Result<Matrix<N>, teleop_core::ArmError> {
        let t = true_arms[i].cartesian(q[i], &z)?;
        let n = nominal[i].cartesian(q[i], &z)?;
        Ok(n.mx_inv * t.mx)
    };
    let (rm, rs) = (ratio(0)?, ratio(1)?);
    let (ih, ie) = (attached.0.matrix::<N>(), attached.1.matrix::<N>());
    let alpha = if acceleration_terms { 1.0 } else { 0.0 };
    let eye = Matrix::<N>::identity();
    let blocks = [
        [rm + gains.cmf * ih, -eye * alpha + gains.cmf * ie],
        [-eye * alpha + gains.csf * ih, rs + gains.csf * ie],
    ];
    Ok(nalgebra::DMatrix::from_fn(2 * N, 2 * N, |i, j| {
        blocks[i / N][j / N][(i % N, j % N)]
    }))
}

/// The smallest real part among the eigenvalues of [`loop_inertia`]; NaN if they cannot be
/// computed (a non-finite entry, or no convergence in 10,000 QR sweeps): nalgebra's plain
/// `complex_eigenvalues` iterates without end on a matrix holding a NaN.
pub fn loop_inertia_margin(e: &nalgebra::DMatrix<f64>) -> f64 {
    if !e.iter().all(|x| x.is_finite()) {
        return f64::NAN;
    }
    nalgebra::linalg::Schur::try_new(e.clone(), f64::EPSILON, 10_000).map_or(f64::NAN, |s| {
        s.complex_eigenvalues()
            .iter()
            .map(|z| z.re)
            .fold(f64::INFINITY, f64::min)
    })
}

impl ThreeLinkScenario {
    /// Reads and validates a three-link scenario file.
    pub fn load(path: &std::path::Path) -> Result<Self, String> {
        let text = crate::text_file::read(path)?;
        Self::parse(&text).map_err(|e| format!("{}: {e}", path.display()))
    }

    /// Parses and validates three-link scenario text.
    pub fn parse(text: &str) -> Result<Self, String> {
        let file: LinkScenarioFile = toml::from_str(text).map_err(|e| e.to_string())?;
        file.build().map_err(|e| e.to_string())
    }

    /// The analytic plant at its initial state, with the scenario's integrator.
    pub fn analytic_plant(
        &self,
    ) -> Result<AnalyticPlant<THREE, ThreeLink>, crate::plant::PlantError> {
        AnalyticPlant::new(&self.plant).map(|p| p.with_integrator(self.settings.integrator))
    }

    /// [`loop_inertia`] at the initial poses.
    pub fn initial_loop_inertia(&self) -> Result<nalgebra::DMatrix<f64>, teleop_core::ArmError> {
        let p = &self.plant;
        let g = p.gravity;
        loop_inertia(
            [&p.master.arm(g), &p.slave.arm(g)],
            [&self.controller.master, &self.controller.slave],
            [&p.master.initial_q, &p.slave.initial_q],
            &self.controller.gains,
            self.controller.switches.acceleration_terms,
            (p.hand.attached(), p.environment.attached()),
        )
    }
}

impl LinkScenarioFile {
    /// Validates every value and assembles the run.
    pub fn build(&self) -> Result<ThreeLinkScenario, ScenarioError> {
        const N: usize = THREE;
        let gravity = non_negative("gravity", self.gravity)?;
        let sim = &self.simulation;
        let settings = sim.loop_settings()?;
        let period = settings.controller_period;
        let c = &self.controller;
        let tol = positive("controller.singularity_tolerance", c.singularity_tolerance)?;
        type Built = (ArmSpec<N, ThreeLink>, PlanarArm<N>);
        let arm = |side: &str, a: &LinkArmSection| -> Result<Built, ScenarioError> {
            let true_links = links::<N>(&format!("{side}.arm"), &a.arm)?;
            let nominal_links = links::<N>(&format!("{side}.nominal"), &a.nominal)?;
            non_negative(&format!("{side}.payload"), a.payload)?;
            let q0 = vector::<N>(&format!("{side}.initial_q_deg"), &a.initial_q_deg)?
                .map(f64::to_radians);
            let f = &a.friction;
            let per_joint =
                |key: &str, v: &[f64]| vector::<N>(&format!("{side}.friction.{key}"), v);
            let (fc, fs, fv, vs) = (
                per_joint("coulomb", &f.coulomb)?,
                per_joint("static", &f.static_)?,
                per_joint("viscous", &f.viscous)?,
                per_joint("stribeck_velocity", &f.stribeck_velocity)?,
            );
            let friction = StribeckFriction {
                joints: std::array::from_fn(|i| JointFriction {
                    coulomb: fc[i],
                    r#static: fs[i],
                    viscous: fv[i],
                    stribeck_velocity: vs[i],
                }),
                epsilon: f.epsilon,
            };
            friction
                .validate()
                .map_err(|m| bad(format!("{side}.friction"), m))?;
            let disturbance = match &a.constant_disturbance {
                None => Vector::<N>::zeros(),
                Some(d) => vector::<N>(&format!("{side}.constant_disturbance"), d)?,
            };
            let spec = ArmSpec {
                params: true_links,
                payload: a.payload,
                friction,
                initial_q: q0,
                disturbance,
            };
            let mut nominal = PlanarArm::new(nominal_links, gravity);
            nominal.singularity_tolerance = tol;
            let mut true_model: PlanarArm<N> = spec.arm(gravity);
            true_model.singularity_tolerance = tol;
            for (which, model) in [("true", true_model), ("nominal", nominal)] {
                if let Err(e) = model.check_pose(&q0) {
                    return Err(bad(
                        format!("{side}.initial_q_deg"),
                        format!("singular initial pose for the {which} model: {e}"),
                    ));
                }
            }
            Ok((spec, nominal))
        };
        let (master, nominal_m) = arm("master", &self.master)?;
        let (slave, nominal_s) = arm("slave", &self.slave)?;
        let x0m = master.arm(gravity).forward_kinematics(&master.initial_q);
        let x0s = slave.arm(gravity).forward_kinematics(&slave.initial_q);
        // The rest point on x, y; the rest angle is the initial φ.
        let rest = |field: &str,
                    r: &RestPosition,
                    initial: Vector<N>|
         -> Result<Vector<N>, ScenarioError> {
            match r {
                RestPosition::Named(RestName::Initial) => Ok(initial),
                RestPosition::Point(p) => {
                    let p = finite_xy(field, p)?;
                    Ok(Vector::<N>::new(p.x, p.y, initial[2]))
                }
            }
        };
        let rotation =
            |field: &str, r: RotationSection| -> Result<RotationalImpedance, ScenarioError> {
                let r = RotationalImpedance::from(r);
                r.validate().map_err(|m| bad(field, m))?;
                Ok(r)
            };
        let h = &self.hand;
        let hand_imp = Impedance {
            mass: h.mass,
            damping: h.damping,
            stiffness: h.stiffness,
        };
        hand_imp.validate().map_err(|m| bad("hand", m))?;
        h.exogenous
            .validate()
            .map_err(|m| bad("hand.exogenous", m))?;
        let hand = Hand {
            impedance: hand_imp,
            rest: rest("hand.rest", &h.rest, x0m)?,
            exogenous: h.exogenous.clone(),
            rotation: rotation("hand.rotation", h.rotation)?,
        };
        let environment = match &self.environment {
            LinkEnvironmentSection::SpringDamper {
                mass,
                damping,
                stiffness,
                rotation: rot,
                rest: r,
                exogenous,
            } => {
                let imp = Impedance {
                    mass: *mass,
                    damping: *damping,
                    stiffness: *stiffness,
                };
                imp.validate().map_err(|m| bad("environment", m))?;
                exogenous
                    .validate()
                    .map_err(|m| bad("environment.exogenous", m))?;
                Environment::SpringDamper {
                    impedance: imp,
                    rest: rest("environment.rest", r, x0s)?,
                    exogenous: exogenous.clone(),
                    rotation: rotation("environment.rotation", *rot)?,
                }
            }
            LinkEnvironmentSection::CompliantWall {
                point,
                normal,
                stiffness,
                damping,
            } => compliant_wall(point, normal, *stiffness, *damping)?,
            LinkEnvironmentSection::RigidWall { point, normal } => rigid_wall(sim, point, normal)?,
            LinkEnvironmentSection::Free => Environment::Free,
        };
        let g = &c.gains;
        let m = |key: &str, l: &GainList| l.matrix::<N>(&format!("controller.gains.{key}"));
        let gains = Gains {
            kmv: m("kmv", &g.kmv)?,
            kmp: m("kmp", &g.kmp)?,
            ksv: m("ksv", &g.ksv)?,
            ksp: m("ksp", &g.ksp)?,
            cmf: m("cmf", &g.cmf)?,
            csf: m("csf", &g.csf)?,
            lm: m("lm", &g.lm)?,
            ls: m("ls", &g.ls)?,
            gamma: c.gamma,
        };
        for (name, mat) in gains.matrices() {
            let field = format!("controller.gains.{}", name.to_lowercase());
            let lmin = theorem::sym_eig_min(mat);
            if lmin <= 0.0 {
                return Err(bad(
                    field,
                    format!(
                        "not positive definite (smallest eigenvalue of its symmetric part {lmin:.6})"
                    ),
                ));
            }
        }
        if !c.gamma.is_finite() {
            return Err(bad("controller.gamma", "must be finite"));
        }
        let filters = filter_cutoffs(&c.filters, sim.mode, period)?;
        positive(
            "summary.settle_time",
            self.summary.settle_time + f64::MIN_POSITIVE,
        )?;
        let scenario = ThreeLinkScenario {
            file: self.clone(),
            plant: PlantSpec {
                gravity,
                master,
                slave,
                hand,
                environment,
            },
            controller: ControllerConfig {
                master: nominal_m,
                slave: nominal_s,
                gains,
                switches: Switches {
                    observer: c.observer,
                    acceleration_terms: c.acceleration_terms,
                },
                filters,
            },
            settings,
        };
        // The continuous loop needs a loop inertia with eigenvalues in the right half-plane
        // (see [`loop_inertia`]); without the acceleration terms it is block-diagonal.
        let e = scenario
            .initial_loop_inertia()
            .map_err(|err| bad("master.initial_q_deg", err.to_string()))?;
        let margin = loop_inertia_margin(&e);
        if margin.is_nan() {
            return Err(bad(
                "master.nominal",
                "the loop inertia E of the nominal and true arms at the initial poses has no \
                 computable eigenvalues (an entry is not finite: masses, lengths or inertias \
                 out of any physical range)",
            ));
        }
        if margin <= 0.0 {
            return Err(bad(
                "master.nominal",
                format!(
                    "with acceleration_terms the loop inertia E of the nominal and true arms has \
                     an eigenvalue of real part {margin:.4} ≤ 0 at the initial poses: the common \
                     rotation φ of both tips has no inertia in the loop, and the continuous \
                     loop diverges within milliseconds. Nominal wrist links (master.nominal / \
                     slave.nominal links[2]) lighter than the true ones push it below zero: use \
                     nominal wrists at least as heavy as the true ones, or set \
                     controller.acceleration_terms = false (docs/src/theory/three-links.md)"
                ),
            ));
        }
        Ok(scenario)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const PAPER: &str = include_str!("../../scenarios/paper.toml");

    #[test]
    fn a_loop_inertia_that_is_not_finite_has_no_margin_instead_of_hanging() {
        // Was: nalgebra's complex_eigenvalues iterated without end on a NaN (a mutated
        // three-link scenario of the reader fuzzer hung in validation).
        let mut e = nalgebra::DMatrix::<f64>::identity(6, 6);
        e[(2, 3)] = f64::NAN;
        assert!(loop_inertia_margin(&e).is_nan());
        e[(2, 3)] = f64::INFINITY;
        assert!(loop_inertia_margin(&e).is_nan());
        // A finite matrix keeps its margin: the identity's eigenvalues are all 1 (the Schur
        // form of a diagonal matrix is itself, so the value is exact).
        let margin = loop_inertia_margin(&nalgebra::DMatrix::identity(6, 6));
        assert_eq!(margin, 1.0);
    }

    #[test]
    fn paper_scenario_parses_with_the_papers_numbers() {
        let s = Scenario::parse(PAPER).unwrap();
        assert_eq!(s.plant.master.params.m1, 2.3);
        assert_eq!(s.controller.master.params.l1, 0.62);
        assert_eq!(s.controller.slave.params.m2, 1.29);
        assert_eq!(s.controller.gains, Gains::paper());
        assert!((s.plant.master.initial_q[1] - 135f64.to_radians()).abs() < 1e-15);
        assert_eq!(s.plant.hand.impedance, Impedance::PAPER_HAND);
        // The hand's rest is the master's initial end-effector position.
        let x0 = s
            .plant
            .master
            .arm(9.81)
            .forward_kinematics(&s.plant.master.initial_q);
        assert_eq!(s.plant.hand.rest, x0);
    }

    #[test]
    fn integrator_key_selects_the_w_method_and_its_tolerance() {
        let rk4 = Scenario::parse(PAPER).unwrap();
        assert_eq!(rk4.settings.integrator, Integrator::Rk4);
        let text = PAPER.replacen("integrator = \"rk4\"", "integrator = \"rosenbrock\"", 1);
        let w = Scenario::parse(&text).unwrap();
        assert_eq!(
            w.settings.integrator,
            Integrator::Rosenbrock { tolerance: 1e-6 }
        );
        assert!(w.analytic_plant().unwrap().integrator().is_rosenbrock());
        let e = Scenario::parse(&text.replacen(
            "integrator = \"rosenbrock\"",
            "integrator = \"rosenbrock\"\ntolerance = -1.0",
            1,
        ))
        .unwrap_err();
        assert!(e.starts_with("simulation.tolerance"), "{e}");
        let e = Scenario::parse(&text.replacen("\"rosenbrock\"", "\"euler\"", 1)).unwrap_err();
        assert!(e.contains("euler") && e.contains("rosenbrock"), "{e}");
    }

    #[test]
    fn unknown_key_is_rejected_naming_the_key() {
        let text = PAPER.replacen("mass = 11.6", "mass = 11.6\nstiffnes = 1.0", 1);
        let e = Scenario::parse(&text).unwrap_err();
        assert!(e.contains("stiffnes"), "{e}");
    }

    /// The paper scenario in sampled mode at `period` with 20 Hz filters and `extra` lines in
    /// `[controller.filters]`.
    fn sampled_with_filters(period: f64, extra: &str) -> String {
        PAPER
            .replace("mode = \"continuous\"", "mode = \"sampled\"")
            .replace(
                "output_interval = 1e-3",
                &format!("output_interval = 2e-3\ncontroller_period = {period}"),
            )
            .replace(
                "[controller.filters]",
                &format!("[controller.filters]\nacceleration_hz = 20.0\nforce_hz = 20.0\n{extra}"),
            )
    }

    #[test]
    fn filter_form_defaults_to_digital_at_the_controller_period_in_sampled_mode() {
        let s = Scenario::parse(&sampled_with_filters(2e-3, "")).unwrap();
        assert_eq!(
            s.controller.filters.form,
            FilterForm::Digital { period: 2e-3 }
        );
        let s = Scenario::parse(&sampled_with_filters(2e-3, "form = \"zoh_state\"")).unwrap();
        assert_eq!(s.controller.filters.form, FilterForm::ZohState);
        // Continuous mode: the continuous filter.
        let text = PAPER.replace(
            "[controller.filters]",
            "[controller.filters]\nacceleration_hz = 20.0\n",
        );
        let s = Scenario::parse(&text).unwrap();
        assert_eq!(s.controller.filters.form, FilterForm::ZohState);
    }

    #[test]
    fn digital_form_is_rejected_where_it_cannot_run_and_accepted_by_the_fmu() {
        // Continuous mode has no sample period.
        let text = PAPER.replace(
            "[controller.filters]",
            "[controller.filters]\nform = \"digital\"\n",
        );
        let e = Scenario::parse(&text).unwrap_err();
        assert!(e.starts_with("controller.filters.form"), "{e}");
        assert!(e.contains("continuous mode has no period"), "{e}");
        // The controller FMU runs both forms (its filter.form parameter): accepted with
        // controller = "fmu", given or by default.
        for extra in ["form = \"digital\"", "", "form = \"zoh_state\""] {
            let text = sampled_with_filters(1e-3, extra)
                .replace("controller = \"native\"", "controller = \"fmu\"");
            assert!(Scenario::parse(&text).is_ok(), "{extra}");
        }
        // An unknown form is named.
        let e = Scenario::parse(&sampled_with_filters(1e-3, "form = \"bilinear\"")).unwrap_err();
        assert!(e.contains("bilinear") && e.contains("digital"), "{e}");
    }

    #[test]
    fn invalid_values_are_rejected_naming_the_field() {
        let cases = [
            ("m1 = 2.3", "m1 = -2.3", "master.true.m1"),
            (
                "lm = [20.0, 20.0]",
                "lm = [[20.0, 30.0], [30.0, 20.0]]",
                "controller.gains.lm",
            ),
            (
                "initial_q_deg = [0.0, 90.0]",
                "initial_q_deg = [0.0, 180.0]",
                "slave.initial_q_deg",
            ),
            ("duration = 10.0", "duration = 0.0", "simulation.duration"),
        ];
        for (from, to, field) in cases {
            assert!(PAPER.contains(from), "{from}");
            let e = Scenario::parse(&PAPER.replacen(from, to, 1)).unwrap_err();
            assert!(e.starts_with(field), "{field}: {e}");
        }
    }

    /// `text` with `lines` (`key = value`) set in `[simulation]`: replacing the key's line
    /// where the text has one (`plant`, `controller`), added otherwise.
    fn simulation_with(text: &str, lines: &str) -> Result<Scenario, String> {
        let mut text = text.to_owned();
        for line in lines.lines() {
            let key = line.split('=').next().unwrap().trim();
            let at = text.find(&format!("\n{key} = ")).filter(|&i| {
                // Only a key of [simulation], the first section.
                i < text.find("\n[master]").unwrap()
            });
            match at {
                Some(i) => {
                    let end = text[i + 1..].find('\n').unwrap() + i + 1;
                    text.replace_range(i + 1..end, line);
                }
                None => text = text.replacen("[simulation]", &format!("[simulation]\n{line}"), 1),
            }
        }
        Scenario::parse(&text)
    }

    #[test]
    fn coupling_defaults_to_the_mode_and_names_every_host() {
        let sampled = sampled_with_filters(1e-3, "");
        assert_eq!(Scenario::parse(PAPER).unwrap().coupling(), Coupling::Exact);
        assert_eq!(
            Scenario::parse(&sampled).unwrap().coupling(),
            Coupling::Sampled
        );
        for (name, c) in [
            ("sampled", Coupling::Sampled),
            ("ecos", Coupling::Jacobi { init_updates: 2 }),
            ("libcosim", Coupling::Jacobi { init_updates: 3 }),
            ("jacobi-5", Coupling::Jacobi { init_updates: 5 }),
        ] {
            let s = simulation_with(&sampled, &format!("coupling = \"{name}\"")).unwrap();
            assert_eq!(s.coupling(), c, "{name}");
            assert_eq!(CouplingName(c).to_string(), name);
        }
        let s = simulation_with(PAPER, "coupling = \"exact\"").unwrap();
        assert_eq!(s.coupling(), Coupling::Exact);
        let e = simulation_with(PAPER, "coupling = \"jacobi-x\"").unwrap_err();
        assert!(e.contains("unknown coupling \"jacobi-x\""), "{e}");
    }

    #[test]
    fn a_coupling_inconsistent_with_the_mode_is_an_error_naming_the_key() {
        for c in ["sampled", "ecos", "jacobi-1"] {
            let e = simulation_with(PAPER, &format!("coupling = \"{c}\"")).unwrap_err();
            assert!(e.starts_with("simulation.coupling"), "{c}: {e}");
        }
        let sampled = sampled_with_filters(1e-3, "");
        let e = simulation_with(&sampled, "coupling = \"exact\"").unwrap_err();
        assert!(e.starts_with("simulation.coupling"), "{e}");
        // The native rapier plant has sites only in the sampled coupling.
        let e = simulation_with(&sampled, "plant = \"rapier\"\ncoupling = \"ecos\"").unwrap_err();
        assert!(e.starts_with("simulation.coupling"), "{e}");
        let fmu_sites = "plant = \"rapier\"\ncoupling = \"ecos\"\nsites = \"fmu\"";
        assert!(simulation_with(&sampled, fmu_sites).is_ok());
    }

    #[test]
    fn fmus_in_continuous_mode_need_the_sampled_grid_and_unused_paths_are_errors() {
        // Continuous mode through an FMU: the exact coupling at the controller period.
        let s = simulation_with(PAPER, "controller = \"fmu\"\nsites = \"fmu\"").unwrap();
        assert_eq!(s.file.simulation.sites, SitesKind::Fmu);
        let e = simulation_with(
            PAPER,
            "sites = \"fmu\"\ncontroller_period = 1.5e-4", // step 1e-4 does not divide it
        )
        .unwrap_err();
        assert!(e.starts_with("simulation.step"), "{e}");
        for (key, lines) in [
            ("simulation.fmu", "fmu = \"a.fmu\""),
            ("simulation.master_site_fmu", "master_site_fmu = \"a.fmu\""),
            (
                "simulation.slave_site_fmu",
                "controller = \"fmu\"\nslave_site_fmu = \"a.fmu\"",
            ),
        ] {
            let e = simulation_with(PAPER, lines).unwrap_err();
            assert!(e.starts_with(key), "{key}: {e}");
        }
        let e = simulation_with(PAPER, "sites = \"plugin\"").unwrap_err();
        assert!(e.contains("plugin"), "{e}");
    }
}
