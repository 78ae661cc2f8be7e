//! The three-link test arms, shared by the three-link tests of `teleop-sim`, `plant-rapier`
//! and `teleop-tests` (included with `#[path]`): arms of the paper's kind in the task space
//! `(x, y, φ)` — uniform rods of 0.5, 0.5 and 0.3 m with the paper's master and slave masses
//! on links 1–2 and a light wrist, the paper's Stribeck friction on joints 1–2 and a tenth of
//! it on the wrist, the paper's hand and environment on `x, y` and rotational spring–dampers
//! on `φ`; nominal models with errors of 5–25 %, lighter wrists than the true ones (so with
//! the acceleration terms on, the continuous loop diverges: docs/src/theory/three-links.md).
#![allow(dead_code)] // each test binary uses a subset

use nalgebra::Vector3;
use teleop_core::{CartesianArm, Gains, PlanarArm, PlanarLink};
use teleop_sim::closed_loop::NominalModels;
use teleop_sim::family::ThreeLink;
use teleop_sim::friction::{JointFriction, StribeckFriction};
use teleop_sim::interaction::{Environment, ForceProfile, Hand, Impedance, RotationalImpedance};
use teleop_sim::plant::{ArmSpec, PlantSpec};

/// Gravity (m/s²).
pub const G: f64 = 9.81;

/// The three links' parameters.
pub type Links = [PlanarLink; 3];

/// The wrist joint's friction: the paper's coefficients scaled by 1/10 (the wrist link is
/// lighter; with the paper's `Fs/ε = 3500 N·m·s/rad` on its ≈ 0.02 kg·m² the stick regime
/// would need steps below 1e-5 s).
pub const WRIST: JointFriction = JointFriction {
    coulomb: 0.049,
    r#static: 0.35,
    viscous: 0.015,
    stribeck_velocity: 0.189,
};

/// The paper's friction on joints 1–2 and [`WRIST`] on joint 3.
pub const FRICTION: [JointFriction; 3] = [JointFriction::PAPER, JointFriction::PAPER, WRIST];

/// Link lengths (m), base first.
pub const LENGTHS: [f64; 3] = [0.5, 0.5, 0.3];

/// The master's initial joint angles (degrees).
pub const MASTER_Q_DEG: [f64; 3] = [30.0, 100.0, -60.0];

/// The slave's initial joint angles (degrees).
pub const SLAVE_Q_DEG: [f64; 3] = [0.0, 90.0, -45.0];

/// Uniform rods of masses `m` and lengths `l`.
pub fn rods(m: [f64; 3], l: [f64; 3]) -> Links {
    std::array::from_fn(|i| PlanarLink::uniform_rod(m[i], l[i]))
}

/// One arm at rest at `q_deg` with `friction` per joint (`ε = 1e-3` rad/s), no payload or
/// disturbance.
pub fn arm(links: Links, q_deg: [f64; 3], friction: [JointFriction; 3]) -> ArmSpec<3, ThreeLink> {
    ArmSpec {
        params: links,
        payload: 0.0,
        friction: StribeckFriction {
            joints: friction,
            epsilon: 1e-3,
        },
        initial_q: Vector3::from_fn(|i, _| q_deg[i].to_radians()),
        disturbance: Vector3::zeros(),
    }
}

/// The tip's initial pose `(x, y, φ)`.
pub fn x0(a: &ArmSpec<3, ThreeLink>) -> Vector3<f64> {
    a.arm(G).forward_kinematics(&a.initial_q)
}

/// The plant with the arms at `master_q_deg` and `slave_q_deg` and `friction` on both: the
/// hand (`Impedance::PAPER_HAND`, rotational 0.5 N·m·s/rad, 5 N·m/rad) and the environment
/// (`Impedance::PAPER_ENVIRONMENT`, rotational 20 N·m·s/rad, 25 N·m/rad) at rest at the
/// initial tips.
pub fn plant(
    master_q_deg: [f64; 3],
    slave_q_deg: [f64; 3],
    friction: [JointFriction; 3],
) -> PlantSpec<3, ThreeLink> {
    let master = arm(rods([2.3, 2.3, 1.0], LENGTHS), master_q_deg, friction);
    let slave = arm(rods([1.5, 1.5, 0.8], LENGTHS), slave_q_deg, friction);
    PlantSpec {
        gravity: G,
        master,
        slave,
        hand: Hand {
            impedance: Impedance::PAPER_HAND,
            rest: x0(&master),
            exogenous: ForceProfile::Zero,
            rotation: RotationalImpedance {
                inertia: 0.0,
                damping: 0.5,
                stiffness: 5.0,
            },
        },
        environment: Environment::SpringDamper {
            impedance: Impedance::PAPER_ENVIRONMENT,
            rest: x0(&slave),
            exogenous: ForceProfile::Zero,
            rotation: RotationalImpedance {
                inertia: 0.0,
                damping: 20.0,
                stiffness: 25.0,
            },
        },
    }
}

/// [`plant`] at the default poses with [`FRICTION`].
pub fn default_plant() -> PlantSpec<3, ThreeLink> {
    plant(MASTER_Q_DEG, SLAVE_Q_DEG, FRICTION)
}

/// The nominal models: masses and lengths off by 5–25 %.
pub fn nominal() -> NominalModels<3, PlanarArm<3>> {
    NominalModels {
        master: PlanarArm::new(rods([2.82, 2.36, 1.2], [0.55, 0.52, 0.33]), G),
        slave: PlanarArm::new(rods([1.16, 1.29, 0.65], [0.45, 0.52, 0.28]), G),
    }
}

/// The paper's scalar gains times `I₃`.
pub fn gains3() -> Gains<3> {
    let p = Gains::<2>::paper();
    let s = |m: &nalgebra::Matrix2<f64>| nalgebra::Matrix3::identity() * m[(0, 0)];
    Gains {
        kmv: s(&p.kmv),
        kmp: s(&p.kmp),
        ksv: s(&p.ksv),
        ksp: s(&p.ksp),
        cmf: s(&p.cmf),
        csf: s(&p.csf),
        lm: s(&p.lm),
        ls: s(&p.ls),
        gamma: p.gamma,
    }
}
