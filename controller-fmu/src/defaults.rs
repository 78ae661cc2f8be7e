//! The paper's Section IV values that give the parameters and inputs their start values.

use crate::binding::Side;
use teleop_core::{CartesianArm, TwoLinkArm, TwoLinkParams, Vector};

/// Nominal (hatted) master parameters of Section IV: `m̂1m = 2.82 kg`, `m̂2m = 2.36 kg`,
/// `l̂1m = 0.62 m`, `l̂2m = 0.56 m`.
pub const NOMINAL_MASTER: TwoLinkParams = TwoLinkParams {
    m1: 2.82,
    m2: 2.36,
    l1: 0.62,
    l2: 0.56,
};

/// Nominal slave parameters of Section IV: `m̂1s = 1.16 kg`, `m̂2s = 1.29 kg`,
/// `l̂1s = 0.38 m`, `l̂2s = 0.52 m`.
pub const NOMINAL_SLAVE: TwoLinkParams = TwoLinkParams {
    m1: 1.16,
    m2: 1.29,
    l1: 0.38,
    l2: 0.52,
};

/// True master parameters of Section IV (`2.3 kg`, `2.3 kg`, `0.5 m`, `0.5 m`): the arm the
/// measurements come from, used only for the start values of the position inputs.
pub const TRUE_MASTER: TwoLinkParams = TwoLinkParams {
    m1: 2.3,
    m2: 2.3,
    l1: 0.5,
    l2: 0.5,
};

/// True slave parameters of Section IV (`1.5 kg`, `1.5 kg`, `0.5 m`, `0.5 m`).
pub const TRUE_SLAVE: TwoLinkParams = TwoLinkParams {
    m1: 1.5,
    m2: 1.5,
    l1: 0.5,
    l2: 0.5,
};

/// Gravitational acceleration of the nominal models (m/s²).
pub const GRAVITY: f64 = 9.81;

/// Initial master joint positions `q0m = [30°, 135°]` (rad).
pub const INITIAL_Q_MASTER: [f64; 2] = [30.0 * DEG, 135.0 * DEG];

/// Initial slave joint positions `q0s = [0, 90°]` (rad).
pub const INITIAL_Q_SLAVE: [f64; 2] = [0.0, 90.0 * DEG];

const DEG: f64 = std::f64::consts::PI / 180.0;

/// The end-effector position the true arm of `side` has at its initial joint positions: the
/// start value of the `x` inputs (measurements are of the true arm, docs/src/paper/departures.md,
/// item 5).
pub fn initial_x(side: Side) -> [f64; 2] {
    let (params, q) = match side {
        Side::Master => (TRUE_MASTER, INITIAL_Q_MASTER),
        Side::Slave => (TRUE_SLAVE, INITIAL_Q_SLAVE),
    };
    let x = TwoLinkArm::new(params, GRAVITY).forward_kinematics(&Vector::<2>::from(q));
    [x[0], x[1]]
}

#[cfg(test)]
mod tests {
    use super::*;
    use Side;

    #[test]
    fn initial_positions_are_the_forward_kinematics_of_half_metre_links() {
        // Hand-evaluated h(q) = l1 (cos q1, sin q1) + l2 (cos q12, sin q12), l1 = l2 = 0.5:
        // master q = (30°, 135°): x = 0.5 (√3/2 + cos 165°), y = 0.5 (1/2 + sin 165°);
        // slave q = (0, 90°): (0.5, 0.5). Round-off of a few ulps only, hence 1e-15.
        let cos165 = -(6f64.sqrt() + 2f64.sqrt()) / 4.0;
        let sin165 = (6f64.sqrt() - 2f64.sqrt()) / 4.0;
        let m = initial_x(Side::Master);
        assert!((m[0] - 0.5 * (3f64.sqrt() / 2.0 + cos165)).abs() < 1e-15);
        assert!((m[1] - 0.5 * (0.5 + sin165)).abs() < 1e-15);
        let s = initial_x(Side::Slave);
        assert!((s[0] - 0.5).abs() < 1e-15);
        assert!((s[1] - 0.5).abs() < 1e-15);
    }
}
