//! The two-link family: the paper's Section IV arms (Craig's point masses at the link ends,
//! [`TwoLinkArm`]) in the task space `(x, y)`; FMUs `dob_teleop`, `master_site`, … .

use super::{ArmDefaults, ArmFamily, Coordinate, FamilyDefaults, SizeVisitor};
use crate::friction::{JointFriction, StribeckFriction};
use crate::interaction::RotationalImpedance;
use teleop_core::{Gains, TwoLinkArm, TwoLinkParams};

/// The two-link family.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct TwoLink;

const DEG: f64 = std::f64::consts::PI / 180.0;

/// The paper's Stribeck friction on both joints, `ε = 1e-3 rad/s`.
const PAPER_FRICTION: StribeckFriction<2> = StribeckFriction {
    joints: [JointFriction::PAPER; 2],
    epsilon: 1e-3,
};

impl ArmFamily<2> for TwoLink {
    type Arm = TwoLinkArm;
    type Params = TwoLinkParams;

    const NAME: &'static str = "two_link";
    const LABEL: &'static str = "two-link";
    const FMU_SUFFIX: &'static str = "";
    const COORDINATES: [Coordinate; 2] = [Coordinate::X, Coordinate::Y];

    /// Section IV: true arms of `2.3 kg, 0.5 m` (master) and `1.5 kg, 0.5 m` (slave) per link,
    /// the hatted nominal values `m̂1m = 2.82, m̂2m = 2.36 kg, l̂1m = 0.62, l̂2m = 0.56 m` and
    /// `m̂1s = 1.16, m̂2s = 1.29 kg, l̂1s = 0.38, l̂2s = 0.52 m`, initial poses `q0m = (30°, 135°)`,
    /// `q0s = (0, 90°)`, the Stribeck friction of [3], the gains `Kv = 10 I`, `Kp = 20 I`,
    /// `Cf = I`, `L = 20 I`, `γ = 1`.
    fn defaults() -> FamilyDefaults<2, TwoLinkParams> {
        FamilyDefaults {
            master: ArmDefaults {
                true_arm: TwoLinkParams {
                    m1: 2.3,
                    m2: 2.3,
                    l1: 0.5,
                    l2: 0.5,
                },
                nominal: TwoLinkParams {
                    m1: 2.82,
                    m2: 2.36,
                    l1: 0.62,
                    l2: 0.56,
                },
                initial_q: [30.0 * DEG, 135.0 * DEG],
                friction: PAPER_FRICTION,
            },
            slave: ArmDefaults {
                true_arm: TwoLinkParams {
                    m1: 1.5,
                    m2: 1.5,
                    l1: 0.5,
                    l2: 0.5,
                },
                nominal: TwoLinkParams {
                    m1: 1.16,
                    m2: 1.29,
                    l1: 0.38,
                    l2: 0.52,
                },
                initial_q: [0.0, 90.0 * DEG],
                friction: PAPER_FRICTION,
            },
            gains: Gains::paper(),
            hand_rotation: RotationalImpedance::NONE,
            environment_rotation: RotationalImpedance::NONE,
        }
    }

    fn with_sizes<V: SizeVisitor<2>>(v: V) -> V::Output {
        v.visit::<4, 8, 20>()
    }
}
