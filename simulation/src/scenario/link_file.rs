//! The scenario file's format: the three-link sections (arms as link lists, task space (x, y, φ)).

use super::validate::*;
use super::*;
use crate::interaction::{ForceProfile, RotationalImpedance, Xy};
use serde::{Deserialize, Serialize};
use teleop_core::Matrix;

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
