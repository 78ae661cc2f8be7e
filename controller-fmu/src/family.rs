//! What the controller FMU adds to an arm family.
//!
//! Everything a family decides (its name, the identifier suffix, the nominal arm and its
//! scalar parameters with units and bounds, the defaults: nominal and true arms, initial
//! joint angles, gains) is `teleop_sim::family::ArmFamily<N>`'s. The FMU adds only its own
//! text and its variable table, one static per family: [`ControllerFamily`], implemented here
//! for the two registered families [`TwoLink`] (FMU `dob_teleop`) and [`ThreeLink`] (FMU
//! `dob_teleop_3link`).
//!
//! The rest of the crate is generic in `(N, F: ControllerFamily<N>)`: one table generator,
//! one model ([`crate::model::DobModel`]), one payload codec.

use crate::binding::Side;
use crate::table::{GRAVITY, TABLE, Table, build_table};
use std::sync::LazyLock;
use teleop_core::{CartesianArm, Vector};
use teleop_sim::arm_model::ArmParameters;
pub use teleop_sim::family::{ArmFamily, ThreeLink, TwoLink};

/// An arm family with its controller FMU.
pub trait ControllerFamily<const N: usize>: ArmFamily<N> {
    /// `modelName`.
    const MODEL_NAME: &'static str;
    /// The `description` attribute of the model.
    const DESCRIPTION: &'static str;

    /// The family's variable table, built and checked on first use
    /// (`static T: LazyLock<Table> = LazyLock::new(build_table::<N, Family>)`).
    fn table() -> &'static Table;

    /// The start value of `filter.accelerationCutoff` and `filter.forceCutoff` (Hz), with the
    /// start form `zoh_state` and the 1 ms default experiment step. The FMUs connected with no
    /// parameter set must be stable in every host's coupling, and unfiltered the sampled
    /// algebraic loop diverges within milliseconds in all of them (sampled-stability.md, "The
    /// loop"). The stability map's 1 ms `zoh_state` row in the sampled, Ecos and libcosim
    /// couplings (`teleop stability-map --periods 1e-3 --coupling sampled,ecos,libcosim`) is
    /// stable from 5 to 30 Hz and diverges from 50 Hz: 20 Hz keeps a factor 2.5 to that
    /// boundary, lets the observers' estimate through (paper study, 10 s, after 5 s: ‖Δx‖ ≤
    /// 2.0e-3 m with them, ≥ 0.16 m without) and is the cutoff the sampled scenarios use.
    const FILTER_CUTOFF_HZ: f64 = 20.0;

    /// The length scale of the nominal model's nonlinearity at `q` (1 far from a singularity,
    /// `|sin q2|` near one), for the central-difference step of [`crate::directional`]. The
    /// default is that of planar arms in `(x, y)` or `(x, y, φ)`: `det J = l₁ l₂ sin q₂`.
    fn length_scale(q: &Vector<N>) -> f64 {
        1.0f64.min(q[1].sin().abs())
    }
}

/// The start values of the joint-position inputs of `side` (rad): the family's initial pose.
pub fn initial_q<const N: usize, F: ArmFamily<N>>(side: Side) -> [f64; N] {
    F::defaults().arm(side).initial_q
}

/// The start values of the task-position inputs of `side`: the true arm's forward kinematics
/// at [`initial_q`] (measurements are of the true arm, docs/src/paper/departures.md, item 5).
pub fn initial_x<const N: usize, F: ArmFamily<N>>(side: Side) -> [f64; N] {
    let arm = *F::defaults().arm(side);
    let x = arm
        .true_arm
        .model(0.0, GRAVITY)
        .forward_kinematics(&Vector::<N>::from(arm.initial_q));
    std::array::from_fn(|i| x[i])
}

impl ControllerFamily<2> for TwoLink {
    const MODEL_NAME: &'static str = "DobTeleoperationController";
    const DESCRIPTION: &'static str = "Disturbance-observer-based 4-channel bilateral \
        teleoperation controller for two planar two-link arms (master and slave): control \
        laws (4)-(5), disturbance observers (18)-(19), conditions of Theorems 1-2";

    fn table() -> &'static Table {
        &TABLE
    }
}

static THREE_LINK_TABLE: LazyLock<Table> = LazyLock::new(build_table::<3, ThreeLink>);

impl ControllerFamily<3> for ThreeLink {
    const MODEL_NAME: &'static str = "DobTeleoperationController3Link";
    const DESCRIPTION: &'static str = "Disturbance-observer-based 4-channel bilateral \
        teleoperation controller for two planar three-link arms (master and slave) in the task \
        space (x, y, phi): control laws (4)-(5), disturbance observers (18)-(19), conditions \
        of Theorems 1-2";

    fn table() -> &'static Table {
        &THREE_LINK_TABLE
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn two_link_initial_positions_are_the_forward_kinematics_of_half_metre_links() {
        // Hand-evaluated h(q) = l1 (cos q1, sin q1) + l2 (cos q12, sin q12), l1 = l2 = 0.5:
        // master q = (30°, 135°): x = 0.5 (√3/2 + cos 165°), y = 0.5 (1/2 + sin 165°);
        // slave q = (0, 90°): (0.5, 0.5). Round-off of a few ulps only, hence 1e-15.
        let cos165 = -(6f64.sqrt() + 2f64.sqrt()) / 4.0;
        let sin165 = (6f64.sqrt() - 2f64.sqrt()) / 4.0;
        let m = initial_x::<2, TwoLink>(Side::Master);
        assert!((m[0] - 0.5 * (3f64.sqrt() / 2.0 + cos165)).abs() < 1e-15);
        assert!((m[1] - 0.5 * (0.5 + sin165)).abs() < 1e-15);
        let s = initial_x::<2, TwoLink>(Side::Slave);
        assert!((s[0] - 0.5).abs() < 1e-15);
        assert!((s[1] - 0.5).abs() < 1e-15);
    }
}
