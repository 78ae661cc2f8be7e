//! Prints the rapier plant's measured figures: first-order convergence against the analytic
//! plant, the explicit-friction stability boundary, and the rigid wall's effective stiffness.
//!
//! `cargo run --release -p plant-rapier --example rapier_figures`

use nalgebra::{Matrix2, Vector2};
use plant_rapier::{FrictionScheme, RapierPlant, RapierSettings};
use teleop_core::{CartesianArm, TwoLinkParams};
use teleop_sim::analytic_plant::{AnalyticPlant, JointState};
use teleop_sim::family::TwoLink;
use teleop_sim::friction::{JointFriction, StribeckFriction};
use teleop_sim::interaction::{Environment, ForceProfile, Hand, Impedance, Wall};
use teleop_sim::plant::{ArmSpec, Command, Commands, Plant, PlantSpec, Side};

fn paper_spec(friction: JointFriction) -> PlantSpec<2, TwoLink> {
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

fn convergence() {
    let spec = paper_spec(JointFriction::PAPER);
    let (t_end, h_ref, coarse) = (2.0f64, 2e-5f64, 4e-3f64);
    let mut reference = AnalyticPlant::new(&spec).unwrap();
    let n = (t_end / coarse).round() as usize;
    let per = (coarse / h_ref).round() as usize;
    let mut samples = vec![];
    for _ in 0..n {
        for _ in 0..per {
            reference.step(h_ref).unwrap();
        }
        samples.push(reference.joint_states());
    }
    println!("## Open loop, paper poses, gravity + paper friction, 2 s, vs RK4 at {h_ref:e} s");
    for scheme in [FrictionScheme::LinearlyImplicit, FrictionScheme::Explicit] {
        for iters in [1usize, 4] {
            let mut last: Option<(f64, f64)> = None;
            for k in 0..6 {
                let dt = coarse / 2f64.powi(k);
                if scheme == FrictionScheme::Explicit && dt > 2.0e-4 {
                    continue;
                }
                let settings = RapierSettings {
                    solver_iterations: iters,
                    friction_scheme: scheme,
                    ..RapierSettings::default()
                };
                let mut p = RapierPlant::new(&spec, settings).unwrap();
                let mut err: f64 = 0.0;
                for r in &samples {
                    for _ in 0..2usize.pow(k as u32) {
                        p.step(dt).unwrap();
                    }
                    let s = p.joint_states();
                    for i in 0..2 {
                        err = err.max((s[i].q - r[i].q).abs().max());
                    }
                }
                let order = last.map(|(d0, e0)| (e0 / err).ln() / (d0 / dt).ln());
                println!(
                    "{scheme:?}, solver_iterations {iters}: dt {dt:.3e}  max|Δq| {err:.4e} rad  order {}",
                    order.map_or("-".into(), |o| format!("{o:.3}"))
                );
                last = Some((dt, err));
            }
        }
    }
}

/// Does |q'| grow over 400 explicit-friction steps of length `h` from a small velocity?
fn grows(h: f64, iters: usize) -> bool {
    let mut spec = paper_spec(JointFriction::PAPER);
    spec.gravity = 0.0;
    let settings = RapierSettings {
        solver_iterations: iters,
        friction_scheme: FrictionScheme::Explicit,
        ..RapierSettings::default()
    };
    let mut p = RapierPlant::new(&spec, settings).unwrap();
    let v0 = Vector2::new(1e-5, -1e-5);
    p.set_joint_state(
        Side::Slave,
        &JointState {
            q: spec.slave.initial_q,
            qd: v0,
        },
    )
    .unwrap();
    for _ in 0..400 {
        p.step(h).unwrap();
    }
    p.joint_states()[1].qd.norm() > v0.norm()
}

fn friction_boundary() {
    let spec = paper_spec(JointFriction::PAPER);
    let m = spec.slave.arm(0.0).joint_inertia(&spec.slave.initial_q);
    let lmax = m.try_inverse().unwrap().symmetric_eigenvalues().max();
    let k = 3.5 / 1e-3 + 0.15;
    let predicted = 2.0 / (k * lmax);
    println!("## Explicit friction stability, slave at (0°, 90°), gravity off");
    println!("predicted h* = 2/(k λmax(M⁻¹)) = {predicted:.4e} s (k = {k}, λmax = {lmax:.4})");
    for iters in [1usize, 4] {
        let (mut lo, mut hi) = (0.5 * predicted, 2.0 * predicted);
        assert!(!grows(lo, iters) && grows(hi, iters));
        for _ in 0..20 {
            let mid = 0.5 * (lo + hi);
            if grows(mid, iters) {
                hi = mid
            } else {
                lo = mid
            }
        }
        println!(
            "solver_iterations {iters}: measured boundary {:.4e} s (ratio {:.4})",
            0.5 * (lo + hi),
            0.5 * (lo + hi) / predicted
        );
    }
}

fn wall_stiffness() {
    println!("## Rigid wall effective stiffness (gravity off, frictionless, dt = 1e-3)");
    for (freq, zeta) in [(60.0, 10.0), (30.0, 5.0)] {
        for q in [[0.0f64, 90.0], [-45.0, 100.0]] {
            for push in [5.0, 10.0, 20.0, 40.0] {
                let mut spec = paper_spec(JointFriction::NONE);
                spec.gravity = 0.0;
                spec.slave.initial_q = Vector2::new(q[0].to_radians(), q[1].to_radians());
                let arm = spec.slave.arm(0.0);
                let x0 = arm.forward_kinematics(&spec.slave.initial_q);
                let n = Vector2::new(-1.0, 0.0);
                spec.environment = Environment::RigidWall(Wall {
                    point: x0 - n * 1e-3,
                    normal: n,
                    stiffness: 0.0,
                    damping: 0.0,
                });
                let settings = RapierSettings {
                    contact_natural_frequency: freq,
                    contact_damping_ratio: zeta,
                    ..RapierSettings::default()
                };
                let mut p = RapierPlant::new(&spec, settings).unwrap();
                p.set_commands(&Commands {
                    master: Command::JointTorque(Vector2::zeros()),
                    slave: Command::CartesianForce(-n * push),
                });
                for _ in 0..3000 {
                    p.step(1e-3).unwrap();
                }
                let c = p.contact();
                let s = p.sensors().slave;
                let mx: Matrix2<f64> = arm.cartesian(&s.q, &s.qd).unwrap().mx;
                let m_eff = 1.0 / n.dot(&(mx.try_inverse().unwrap() * n));
                let w = 2.0 * std::f64::consts::PI * freq;
                println!(
                    "f {freq} Hz ζ {zeta}, q {q:?}: push {push:5.1} N  fe·(−n) {:8.4} N  δ {:.4e} m  k = F/δ {:.4e} N/m  (m_eff ω² = {:.4e})",
                    -s.force.dot(&n),
                    c.penetration,
                    push / c.penetration,
                    m_eff * w * w
                );
            }
        }
    }
}

fn main() {
    convergence();
    friction_boundary();
    wall_stiffness();
}
