//! The scenario file's format: the two-link sections.

use super::*;
use crate::interaction::{ForceProfile, Xy};
use nalgebra::Matrix2;
use serde::{Deserialize, Serialize};
use teleop_core::TwoLinkParams;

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

pub(super) fn default_singularity() -> f64 {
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
