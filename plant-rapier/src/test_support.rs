//! Specifications shared by the tests.

use nalgebra::Vector2;
use teleop_core::TwoLinkParams;
use teleop_sim::family::TwoLink;
use teleop_sim::friction::{JointFriction, StribeckFriction};
use teleop_sim::interaction::{Environment, ForceProfile, Hand, Impedance};
use teleop_sim::plant::{ArmSpec, PlantSpec};

/// The paper's arms (2.3 / 1.5 kg, l = 0.5 m) at q_m = (30°, 135°), q_s = (0°, 90°), with the
/// given friction on every joint, free environment and a hand of zero impedance.
pub fn paper_spec(friction: JointFriction) -> PlantSpec<2, TwoLink> {
    let arm = |m: f64, q: [f64; 2]| ArmSpec {
        params: TwoLinkParams {
            m1: m,
            m2: m,
            l1: 0.5,
            l2: 0.5,
        },
        payload: 0.0,
        friction: StribeckFriction {
            joints: [friction; 2],
            epsilon: 1e-3,
        },
        initial_q: Vector2::new(q[0].to_radians(), q[1].to_radians()),
        disturbance: Vector2::zeros(),
    };
    PlantSpec {
        gravity: 9.81,
        master: arm(2.3, [30.0, 135.0]),
        slave: arm(1.5, [0.0, 90.0]),
        hand: Hand {
            impedance: Impedance {
                mass: 0.0,
                damping: 0.0,
                stiffness: 0.0,
            },
            rest: Vector2::zeros(),
            exogenous: ForceProfile::Zero,
            rotation: teleop_sim::interaction::RotationalImpedance::NONE,
        },
        environment: Environment::Free,
    }
}

/// Deterministic pseudo-random numbers in [0, 1) (SplitMix64).
pub fn uniform(seed: u64) -> impl FnMut() -> f64 {
    let mut s = seed;
    move || {
        s = s.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = s;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
    }
}
