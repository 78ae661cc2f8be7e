//! Why a rapier plant cannot be built.

use teleop_sim::arm_model::ParameterError;
use teleop_sim::plant::PlantError;

/// A specification or setting the rapier plant rejects; each variant names the offending
/// field and value.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum BuildError {
    /// A parameter of an arm (a mass, a length, a link's centre of mass or inertia) is out of
    /// its domain.
    #[error("{side} arm: {source}")]
    ArmParameter {
        /// `"master"` or `"slave"`.
        side: &'static str,
        /// Which parameter, its value and what it must be.
        source: ParameterError,
    },
    /// The payload is negative or not finite.
    #[error("{side} arm: payload = {value} must be finite and ≥ 0")]
    Payload {
        /// `"master"` or `"slave"`.
        side: &'static str,
        /// The rejected value.
        value: f64,
    },
    /// An initial joint angle is not finite.
    #[error("{side} arm: initial_q[{index}] = {value} must be finite")]
    InitialPose {
        /// `"master"` or `"slave"`.
        side: &'static str,
        /// Joint index from the base (0-based).
        index: usize,
        /// The rejected value.
        value: f64,
    },
    /// The friction coefficients are invalid.
    #[error("{side} arm friction: {message}")]
    Friction {
        /// `"master"` or `"slave"`.
        side: &'static str,
        /// What is wrong (names the joint and coefficient).
        message: String,
    },
    /// The disturbance force is not finite.
    #[error("{side} arm: disturbance = {value:?} must be finite")]
    Disturbance {
        /// `"master"` or `"slave"`.
        side: &'static str,
        /// The rejected value (one component per task axis).
        value: Vec<f64>,
    },
    /// Gravity is not finite.
    #[error("gravity = {0} must be finite")]
    Gravity(f64),
    /// The hand impedance is invalid.
    #[error("hand impedance: {0}")]
    Hand(String),
    /// The environment is invalid (impedance, wall normal, stiffness).
    #[error("environment: {0}")]
    Environment(String),
    /// A numerical setting is out of range.
    #[error("rapier settings: {field} = {value} is out of range (must be finite and > 0)")]
    Settings {
        /// The setting's name.
        field: &'static str,
        /// The rejected value.
        value: f64,
    },
    /// The true model cannot be evaluated at the initial state.
    #[error("initial state: {0}")]
    InitialState(PlantError),
    /// Rapier refused to build the multibody (should not happen for a valid spec).
    #[error("rapier refused the {side} arm's joint {joint}")]
    Multibody {
        /// `"master"` or `"slave"` (`"planar"` for a [`crate::PlanarMultibody`]).
        side: &'static str,
        /// Joint number, from 1 at the base.
        joint: usize,
    },
}

impl From<BuildError> for PlantError {
    fn from(e: BuildError) -> Self {
        PlantError::Unsupported(e.to_string())
    }
}
