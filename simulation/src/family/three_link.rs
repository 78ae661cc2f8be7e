//! The three-link family: planar arms of three distributed links ([`PlanarArm<3>`]) in the
//! task space `(x, y, φ)`, `φ = q₁ + q₂ + q₃` the tip link's angle; FMUs `dob_teleop_3link`,
//! `master_site_3link`, … .
//!
//! The defaults are arms of the paper's kind: the Section IV arms (point masses at the ends of
//! links 1–2, the paper's true and nominal values) with a wrist rod as link 3 — the wrist of
//! `scenarios/three-link.toml` (true 1.0 kg and 0.8 kg, 0.3 m; nominal 20 % heavier: a nominal
//! wrist lighter than the true one makes the continuous loop diverge,
//! docs/src/theory/three-links.md); the paper's gains times `I₃`.

use super::{ArmDefaults, ArmFamily, Coordinate, FamilyDefaults, SizeVisitor};
use crate::friction::{JointFriction, StribeckFriction};
use crate::interaction::RotationalImpedance;
use teleop_core::{Gains, Matrix, PlanarArm, PlanarLink};

/// The three-link family.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct ThreeLink;

const DEG: f64 = std::f64::consts::PI / 180.0;

/// The wrist joint's Stribeck friction: `Fc = 0.005`, `Fs = 0.01 N·m`, `Fv = 0.0015
/// N·m·s/rad` (a hundredth of the paper's Coulomb and viscous levels) with the paper's
/// Stribeck velocity. With `ε = 1e-3 rad/s` the slope at rest, `Fs/ε = 10 N·m·s/rad`, on a
/// wrist of about `m l²/3 = 1.4e-3 kg·m²` is a rate of 7e3 1/s, `h λ = 0.7` at the paper's
/// RK4 step of 1e-4 s (RK4 is stable to 2.78 on the real axis).
pub const WRIST_FRICTION: JointFriction = JointFriction {
    coulomb: 0.005,
    r#static: 0.01,
    viscous: 0.0015,
    stribeck_velocity: 0.189,
};

/// The paper's friction on joints 1–2 and [`WRIST_FRICTION`] on the wrist, `ε = 1e-3 rad/s`.
const FRICTION: StribeckFriction<3> = StribeckFriction {
    joints: [JointFriction::PAPER, JointFriction::PAPER, WRIST_FRICTION],
    epsilon: 1e-3,
};

impl ArmFamily<3> for ThreeLink {
    type Arm = PlanarArm<3>;
    type Params = [PlanarLink; 3];

    const NAME: &'static str = "three_link";
    const LABEL: &'static str = "three-link";
    const FMU_SUFFIX: &'static str = "_3link";
    const COORDINATES: [Coordinate; 3] = [Coordinate::X, Coordinate::Y, Coordinate::PHI];

    /// Initial poses `(30°, 135°, −75°)` (the paper's two-link pose with the wrist pointing
    /// up, `φ = 90°`) and `(0, 90°, 15°)` (`φ = 105°`: the `φ` channel starts 15° off); a
    /// wrist held loosely by the hand (1 N·m/rad, 0.1 N·m·s/rad) and a rotational
    /// spring–damper at the environment (0.5 N·m/rad, 0.05 N·m·s/rad) small beside the
    /// translational `be = 800 N·s/m`, which already resists the wrist's rotation through the
    /// tip.
    fn defaults() -> FamilyDefaults<3, [PlanarLink; 3]> {
        let i = Matrix::<3>::identity();
        FamilyDefaults {
            master: ArmDefaults {
                true_arm: [
                    PlanarLink::point_mass(2.3, 0.5),
                    PlanarLink::point_mass(2.3, 0.5),
                    PlanarLink::uniform_rod(1.0, 0.3),
                ],
                nominal: [
                    PlanarLink::point_mass(2.82, 0.62),
                    PlanarLink::point_mass(2.36, 0.56),
                    PlanarLink::uniform_rod(1.2, 0.3),
                ],
                initial_q: [30.0 * DEG, 135.0 * DEG, -75.0 * DEG],
                friction: FRICTION,
            },
            slave: ArmDefaults {
                true_arm: [
                    PlanarLink::point_mass(1.5, 0.5),
                    PlanarLink::point_mass(1.5, 0.5),
                    PlanarLink::uniform_rod(0.8, 0.3),
                ],
                nominal: [
                    PlanarLink::point_mass(1.16, 0.38),
                    PlanarLink::point_mass(1.29, 0.52),
                    PlanarLink::uniform_rod(0.96, 0.3),
                ],
                initial_q: [0.0, 90.0 * DEG, 15.0 * DEG],
                friction: FRICTION,
            },
            gains: Gains {
                kmv: i * 10.0,
                kmp: i * 20.0,
                ksv: i * 10.0,
                ksp: i * 20.0,
                cmf: i,
                csf: i,
                lm: i * 20.0,
                ls: i * 20.0,
                gamma: 1.0,
            },
            hand_rotation: RotationalImpedance {
                inertia: 0.0,
                damping: 0.1,
                stiffness: 1.0,
            },
            environment_rotation: RotationalImpedance {
                inertia: 0.0,
                damping: 0.05,
                stiffness: 0.5,
            },
        }
    }

    fn with_sizes<V: SizeVisitor<3>>(v: V) -> V::Output {
        v.visit::<6, 12, 30>()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::arm_model::ArmParameters;
    use teleop_core::{CartesianArm, Vector};

    #[test]
    fn default_poses_point_the_wrist_up_and_fifteen_degrees_off() {
        // By hand: tip = Σ lᵢ (cos θᵢ, sin θᵢ), φ = θ₃. Master θ = (30°, 165°, 90°):
        // x = 0.5 cos 30° + 0.5 cos 165° + 0, y = 0.25 + 0.5 sin 165° + 0.3; slave
        // θ = (0, 90°, 105°). A few ulps of round-off, hence 1e-15.
        let d = ThreeLink::defaults();
        let x = |a: &ArmDefaults<3, [PlanarLink; 3]>| {
            a.true_arm
                .model(0.0, 9.81)
                .forward_kinematics(&Vector::<3>::from(a.initial_q))
        };
        let cos165 = -(6f64.sqrt() + 2f64.sqrt()) / 4.0;
        let sin165 = (6f64.sqrt() - 2f64.sqrt()) / 4.0;
        let m = x(&d.master);
        assert!((m[0] - 0.5 * (3f64.sqrt() / 2.0 + cos165)).abs() < 1e-15);
        assert!((m[1] - (0.25 + 0.5 * sin165 + 0.3)).abs() < 1e-15);
        assert!((m[2] - 90.0 * DEG).abs() < 1e-15);
        let s = x(&d.slave);
        assert!((s[0] - (0.5 - 0.3 * sin165)).abs() < 1e-15); // cos 105° = −sin 15°
        assert!((s[2] - 105.0 * DEG).abs() < 1e-15);
        // The nominal wrists are 20 % heavier than the true ones.
        for a in [&d.master, &d.slave] {
            assert!((a.nominal[2].mass / a.true_arm[2].mass - 1.2).abs() < 1e-15);
            assert!(a.true_arm.validate().is_ok() && a.nominal.validate().is_ok());
        }
    }
}
