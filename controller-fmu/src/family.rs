//! The arm family a controller FMU is built for: everything the variable table, the
//! parameters, the state payload and the directional derivatives need to know about the
//! nominal arms, and the FMU's identity.
//!
//! The rest of the crate is generic in the number of joints `N` and in an [`ArmFamily`]:
//! one table generator, one model ([`crate::model::DobModel`]), one payload codec. Two
//! families are instantiated: [`crate::two_link::TwoLink`] (the paper's Section IV arms,
//! FMU `dob_teleop`) and [`crate::three_link::ThreeLink`] (planar three-link arms in the task
//! space `(x, y, φ)`, FMU `dob_teleop_3link`).

use crate::binding::{NominalParam, Side};
use crate::table::Table;
use std::fmt::Debug;
use teleop_core::{CartesianArm, Gains, Vector};

/// A family of nominal arms with `N` joints and its FMU identity.
pub trait ArmFamily<const N: usize>:
    Debug + Clone + Copy + PartialEq + Send + Sync + 'static
{
    /// The nominal arm model the controller evaluates.
    type Arm: CartesianArm<N> + Debug + Clone + Copy + PartialEq + Send + Sync + 'static;
    /// The arm's physical parameters (the hatted ones), without gravity and tolerance.
    type Params: Debug + Clone + Copy + PartialEq + Send + Sync + 'static;

    /// The family's name (`"two_link"`): what an FMU folder's metadata names it by.
    const NAME: &'static str;
    /// `modelName`.
    const MODEL_NAME: &'static str;
    /// What the family appends to every model identifier (`""`, `"_3link"`): the
    /// controller FMU is `dob_teleop{suffix}` ([`crate::table::model_identifier`]).
    const IDENTIFIER_SUFFIX: &'static str;
    /// The `description` attribute of the model.
    const DESCRIPTION: &'static str;
    /// The nominal parameters of one arm, in value-reference (and payload) order.
    const NOMINAL: &'static [NominalParam];

    /// The family's variable table, built and checked on first use (one static per family).
    fn table() -> &'static Table;

    /// Unit and description of the nominal parameter `param` of `side`.
    fn nominal_meta(side: Side, param: NominalParam) -> (&'static str, String);
    /// The declared inclusive lower bound of `param` (`None`: unbounded).
    fn nominal_min(param: NominalParam) -> Option<f64>;
    /// The start values of the nominal parameters of `side`.
    fn nominal_default(side: Side) -> Self::Params;
    /// Every parameter zero (the state decoder's template).
    fn zero_params() -> Self::Params;
    /// The field of `params` that `param` names (`None`: not a parameter of this family).
    fn param_mut(params: &mut Self::Params, param: NominalParam) -> Option<&mut f64>;
    /// Checks the parameters, naming the first bad one with its value and what it must be.
    fn validate(params: &Self::Params) -> Result<(), (NominalParam, f64, &'static str)>;
    /// The nominal arm of these parameters.
    fn arm(params: Self::Params, gravity: f64, singularity_tolerance: f64) -> Self::Arm;

    /// The start values of the gains (the paper's Section IV values for `N` axes).
    fn default_gains() -> Gains<N>;
    /// The start values of the joint-position inputs of `side` (rad).
    fn initial_q(side: Side) -> [f64; N];
    /// The start values of the task-position inputs of `side`: the true arm's forward
    /// kinematics at [`ArmFamily::initial_q`].
    fn initial_x(side: Side) -> [f64; N];
    /// Whether task coordinate `index` (0-based) is an angle (rad; its force is a torque).
    fn is_angle(index: usize) -> bool;
    /// The length scale of the nominal model's nonlinearity at `q` (1 far from a singularity,
    /// `|sin q2|` near one), for the central-difference step of [`crate::directional`].
    fn length_scale(q: &Vector<N>) -> f64;
}
