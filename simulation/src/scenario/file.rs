//! The scenario file's format: its sections and keys, parsed strictly (an unknown key is an
//! error naming it). Values are checked when the run is built ([`super::build`]).

use super::*;
use crate::interaction::{ForceProfile, RotationalImpedance, Xy};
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
///
/// The arm is `[master.arm]`, a list of links from the base (the general form, any number of
/// joints); `[master.true]` with `m1, m2, l1, l2` is its two-link spelling (point masses at
/// the link ends). The number of links chooses the arm family
/// ([`ScenarioFile::family`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ArmSection {
    /// The true (physical) links.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub arm: Option<LinksSection>,
    /// The true arm in the two-link spelling (`m1, m2, l1, l2`).
    #[serde(rename = "true", default, skip_serializing_if = "Option::is_none")]
    pub true_params: Option<TwoLinkParams>,
    /// The nominal arm the controller uses (the paper's hatted values), in either spelling.
    pub nominal: NominalSection,
    /// Initial joint angles (degrees), one per joint; the arm starts at rest.
    pub initial_q_deg: Vec<f64>,
    /// Extra point mass at the end effector unknown to the controller (kg).
    #[serde(default)]
    pub payload: f64,
    /// Joint friction.
    pub friction: FrictionSection,
    /// Constant unmeasured task-space force on the end effector, one entry per task
    /// coordinate (N; N·m on an angle); zero if omitted.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub constant_disturbance: Option<Vec<f64>>,
}

/// One link of `[master.arm]` / `[master.nominal]` (the FMUs'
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

/// `[master.arm]`: the links from the base.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LinksSection {
    /// The links, base first.
    pub links: Vec<LinkSection>,
}

/// `[master.nominal]`: `links = [...]` (the general form) or `m1, m2, l1, l2` (the two-link
/// spelling); one of the two.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct NominalSection {
    /// The links, base first.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub links: Option<Vec<LinkSection>>,
    /// Link-1 point mass (kg), two-link spelling.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub m1: Option<f64>,
    /// Link-2 point mass (kg).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub m2: Option<f64>,
    /// Link-1 length (m).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub l1: Option<f64>,
    /// Link-2 length (m).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub l2: Option<f64>,
}

/// `[master.friction]`: Stribeck coefficients, one per joint.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FrictionSection {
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
    /// `mh` (kg), on `x, y`.
    pub mass: f64,
    /// `bh` (N·s/m).
    pub damping: f64,
    /// `kh` (N/m).
    pub stiffness: f64,
    /// The rotational spring–damper on the angle coordinate (`φ`); required by arms that
    /// have one, refused by arms that have none.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rotation: Option<RotationSection>,
    /// Spring rest position `(x, y)`; a rest angle is the initial `φ`.
    #[serde(default)]
    pub rest: RestPosition,
    /// Operator force `fh*(t)` on `x, y`.
    #[serde(default)]
    pub exogenous: ForceProfile,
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
        /// The rotational spring–damper on the angle coordinate (as `hand.rotation`).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        rotation: Option<RotationSection>,
        /// Spring rest position `(x, y)`; a rest angle is the initial `φ`.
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

/// A gain of `N` axes: `[a, b, …]` for a diagonal matrix or `[[…], […], …]` row by row.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum GainList {
    /// Diagonal entries.
    Diagonal(Vec<f64>),
    /// Full matrix, rows.
    Full(Vec<Vec<f64>>),
}

/// `[controller.gains]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GainsSection {
    /// `Kmv` (1/s).
    pub kmv: GainList,
    /// `Kmp` (1/s²).
    pub kmp: GainList,
    /// `Ksv` (1/s).
    pub ksv: GainList,
    /// `Ksp` (1/s²).
    pub ksp: GainList,
    /// `Cmf` (1/kg).
    pub cmf: GainList,
    /// `Csf` (1/kg).
    pub csf: GainList,
    /// `Lm` (1/s).
    pub lm: GainList,
    /// `Ls` (1/s).
    pub ls: GainList,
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
