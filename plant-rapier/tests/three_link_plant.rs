//! The rapier plant for arms of three links in the task space `(x, y, φ)`, against the
//! analytic plant and against statics derived from the model.
//!
//! The arms are those of `simulation/tests/three_link_loop.rs`: uniform rods of 0.5, 0.5 and
//! 0.3 m with the paper's master and slave masses, the paper's Stribeck friction on the first
//! two joints and a tenth of it on the wrist, the paper's hand and environment on `x, y` and a
//! rotational spring–damper on `φ`.

use nalgebra::{Vector2, Vector3};
use plant_rapier::{FrictionScheme, RapierPlant, RapierSettings, RapierSite};
use teleop_core::CartesianArm;
use teleop_sim::analytic_plant::{AnalyticPlant, JointState};
use teleop_sim::friction::JointFriction;
use teleop_sim::interaction::{Environment, Impedance, RotationalImpedance, Wall};
use teleop_sim::plant::{Command, Commands, Plant, PlantSpec, Side};
use teleop_sim::site::{SitePair, SiteSpec};

#[path = "../../simulation/tests/support/three_link_arms.rs"]
mod arms;
use arms::{FRICTION, G, MASTER_Q_DEG, SLAVE_Q_DEG, x0};
use teleop_sim::family::ThreeLink;

type Spec = PlantSpec<3, ThreeLink>;

/// The arms of `three_link_arms.rs` with the given friction on every joint (`None`: the
/// paper's and the wrist's).
fn three_link(friction: Option<JointFriction>) -> Spec {
    arms::plant(
        MASTER_Q_DEG,
        SLAVE_Q_DEG,
        friction.map_or(FRICTION, |f| [f; 3]),
    )
}

/// No hand, no environment.
fn free(mut spec: Spec) -> Spec {
    spec.hand.impedance = Impedance {
        mass: 0.0,
        damping: 0.0,
        stiffness: 0.0,
    };
    spec.hand.rotation = RotationalImpedance::NONE;
    spec.environment = Environment::Free;
    spec
}

/// Only viscous friction (smooth: no stick–slip in the statics).
const VISCOUS: JointFriction = JointFriction {
    viscous: 0.15,
    ..JointFriction::NONE
};

fn plant(spec: &Spec, dt_substeps: usize) -> RapierPlant<3, ThreeLink> {
    RapierPlant::new(
        spec,
        RapierSettings {
            substeps: dt_substeps,
            friction_scheme: FrictionScheme::LinearlyImplicit,
            ..RapierSettings::default()
        },
    )
    .unwrap()
}

/// Deterministic pseudo-random numbers in [0, 1) (SplitMix64).
fn uniform(seed: u64) -> impl FnMut() -> f64 {
    let mut s = seed;
    move || {
        s = s.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = s;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// The largest relative difference between rapier's master mass matrix and `expect(q, J)` over
/// 40 random poses (`seed`), `J` the analytic (x, y, φ) Jacobian; at each pose the tip Jacobian
/// and the tip, kinematics only, must equal the analytic ones to round-off.
fn worst_mass_matrix_error(
    p: &mut RapierPlant<3, ThreeLink>,
    spec: &Spec,
    seed: u64,
    expect: impl Fn(&Vector3<f64>, &nalgebra::Matrix3<f64>) -> nalgebra::Matrix3<f64>,
) -> f64 {
    let model = spec.master.arm(G);
    let mut rnd = uniform(seed);
    let mut worst: f64 = 0.0;
    for _ in 0..40 {
        let q = Vector3::from_fn(|_, _| (rnd() - 0.5) * 6.0);
        p.set_joint_state(
            Side::Master,
            &JointState {
                q,
                qd: Vector3::zeros(),
            },
        )
        .unwrap();
        let j = model.jacobian(&q);
        let expect = expect(&q, &j);
        let m = p.mass_matrix(Side::Master).unwrap();
        worst = worst.max((m - expect).abs().max() / expect.abs().max());
        assert!((p.rapier_tip_jacobian(Side::Master) - j).abs().max() < 1e-12);
        let x = model.forward_kinematics(&q);
        assert!((p.rapier_tip(Side::Master) - Vector2::new(x[0], x[1])).norm() < 1e-12);
    }
    worst
}

#[test]
fn mass_matrix_includes_the_payload_and_the_attached_point_mass() {
    // Rapier's M of the distributed links with a payload (merged into the last link, with
    // weight) and the hand's mass welded to the tip as a body of its own (no weight, no
    // rotational inertia) must be the analytic M(payload) + m_a Jₚᵀ Jₚ, Jₚ the (x, y) rows.
    let mut spec = three_link(None);
    spec.master.payload = 0.35;
    let mh = spec.hand.impedance.mass;
    let model = spec.master.arm(G);
    let mut p = plant(&spec, 1);
    let worst = worst_mass_matrix_error(&mut p, &spec, 31, |q, j| {
        let jp = j.fixed_rows::<2>(0).into_owned();
        model.joint_inertia(q) + jp.transpose() * jp * mh
    });
    // Sums of products of O(1) numbers through rapier's recursion and an LU inverse and back
    // (cond(M) ≲ 1e3 with the 11.6 kg hand): 1e-9 relative, as for two links.
    assert!(worst < 1e-9, "mass matrix: {worst:e}");
    for side in [Side::Master, Side::Slave] {
        assert_eq!(p.dof_extras(side), [Vector3::zeros(); 3]);
    }
}

#[test]
fn mass_matrix_includes_the_hand_rotational_inertia_per_axis() {
    // With a rotational inertia Jφ on the hand (the tip body's angular inertia, turning at
    // φ' = q1' + q2' + q3'), rapier's M must be M + Jᵀ diag(mh, mh, Jφ) J written out by
    // hand: mh Jₚᵀ Jₚ plus Jφ j_φᵀ j_φ with j_φ = (1, 1, 1) the φ row of J.
    let mut spec = three_link(None);
    spec.hand.rotation.inertia = 0.05;
    let mh = spec.hand.impedance.mass;
    let model = spec.master.arm(G);
    let jphi = Vector3::new(1.0, 1.0, 1.0);
    let mut p = plant(&spec, 1);
    let worst = worst_mass_matrix_error(&mut p, &spec, 47, |q, j| {
        // The φ row of the planar Jacobian is (1, 1, 1) (φ = q1 + q2 + q3): kinematics only.
        assert!((j.row(2).transpose() - jphi).norm() < 1e-15);
        let jp = j.fixed_rows::<2>(0).into_owned();
        model.joint_inertia(q) + jp.transpose() * jp * mh + jphi * jphi.transpose() * 0.05
    });
    // As for the point mass above: rapier's recursion and an LU inverse, cond(M) ≲ 1e3.
    assert!(worst < 1e-9, "mass matrix with Jφ: {worst:e}");
    // The analytic plant's per-axis attached inertia gives the same matrix (its response's
    // inverse inertia, inverted back: the same 1e-9 argument).
    let analytic = teleop_sim::analytic_plant::AnalyticArm::new(&spec.master, G);
    let q = Vector3::new(0.3, 1.2, -0.7);
    let r = analytic
        .response(
            &JointState {
                q,
                qd: Vector3::zeros(),
            },
            spec.hand.attached(),
            |_, _| Vector3::zeros(),
        )
        .unwrap();
    let jp = model.jacobian(&q).fixed_rows::<2>(0).into_owned();
    let expect =
        model.joint_inertia(&q) + jp.transpose() * jp * mh + jphi * jphi.transpose() * 0.05;
    let a = r.inertia_inv.try_inverse().unwrap();
    assert!((a - expect).abs().max() / expect.abs().max() < 1e-9);
}

/// Open-loop commands: a Cartesian force with a torque on φ on the master, joint torques on
/// the slave.
fn open_loop_commands() -> Commands<3> {
    Commands {
        master: Command::CartesianForce(Vector3::new(6.0, -4.0, 0.6)),
        slave: Command::JointTorque(Vector3::new(2.0, 1.0, -0.3)),
    }
}

/// Largest |Δq| over both arms between rapier at plant step `dt` and the reference, sampled
/// every millisecond.
fn open_loop_error(spec: &Spec, dt: f64, reference: &[[JointState<3>; 2]]) -> f64 {
    let mut p = plant(spec, 1);
    p.set_commands(&open_loop_commands());
    let per_ms = (1e-3 / dt).round() as usize;
    let mut err: f64 = 0.0;
    for r in reference {
        for _ in 0..per_ms {
            p.step(dt).unwrap();
        }
        let s = p.joint_states();
        for i in 0..2 {
            err = err.max((s[i].q - r[i].q).abs().max());
        }
    }
    err
}

#[test]
fn open_loop_with_rotational_inertia_converges_to_the_analytic_plant_at_first_order() {
    // The same open loop with Jφ = 0.05 kg·m² on the hand and 0.02 kg·m² on the environment
    // (the tip bodies' angular inertias in rapier, Jᵀ diag(m, m, Jφ) J in the analytic plant):
    // the two plants must agree at first order in rapier's step as without Jφ (same
    // semi-implicit Euler argument and the same 1.6–2.5 band for the halving ratio).
    let mut spec = three_link(None);
    spec.hand.rotation.inertia = 0.05;
    if let Environment::SpringDamper { rotation, .. } = &mut spec.environment {
        rotation.inertia = 0.02;
    }
    let mut a = AnalyticPlant::new(&spec).unwrap();
    a.set_commands(&open_loop_commands());
    let reference: Vec<[JointState<3>; 2]> = (0..1000)
        .map(|_| {
            for _ in 0..100 {
                a.step(1e-5).unwrap();
            }
            a.joint_states()
        })
        .collect();
    let dts = [2e-4, 1e-4, 5e-5];
    let errs: Vec<f64> = dts
        .iter()
        .map(|dt| open_loop_error(&spec, *dt, &reference))
        .collect();
    eprintln!("three links with Jφ, open loop 1 s: max |Δq| {errs:?} rad at dt = {dts:?} s");
    for w in errs.windows(2) {
        let ratio = w[0] / w[1];
        assert!(
            (1.6..2.5).contains(&ratio),
            "ratio {ratio}, errors {errs:?}"
        );
    }
    // The inertia matters: the analytic motion without the hand's differs by far more than
    // rapier's error (a rapier tip body without the angular inertia would not converge).
    let mut no_j = three_link(None);
    no_j.hand.rotation.inertia = 0.0;
    let mut b = AnalyticPlant::new(&no_j).unwrap();
    b.set_commands(&open_loop_commands());
    let mut gap: f64 = 0.0;
    for r in &reference {
        for _ in 0..100 {
            b.step(1e-5).unwrap();
        }
        let s = b.joint_states();
        for i in 0..2 {
            gap = gap.max((s[i].q - r[i].q).abs().max());
        }
    }
    eprintln!("analytic with vs without Jφ: max |Δq| {gap} rad");
    assert!(gap > 10.0 * errs[0], "gap {gap}, errors {errs:?}");
}

#[test]
fn open_loop_three_link_motion_converges_to_the_analytic_plant_at_first_order() {
    // Gravity, the paper's friction, hand and environment with their rotational parts, 1 s.
    // Reference: the analytic plant's RK4 at 1e-5 s (its error, ~h⁴, is far below rapier's).
    // Rapier integrates with semi-implicit Euler: halving the step halves the error. The
    // environment's dampers (800 N·s/m on x, y, 20 N·m·s/rad on φ) are force laws held over
    // the step, explicit: stable only below ≈ 2 m/b for the slave's smallest Cartesian mass
    // (measured: 2.5e-4 s is stable, 5e-4 s diverges), hence steps of the order of the paper
    // scenario's 1e-4 s plant step.
    let spec = three_link(None);
    let h_ref = 1e-5;
    let mut a = AnalyticPlant::new(&spec).unwrap();
    a.set_commands(&open_loop_commands());
    let reference: Vec<[JointState<3>; 2]> = (0..1000)
        .map(|_| {
            for _ in 0..100 {
                a.step(h_ref).unwrap();
            }
            a.joint_states()
        })
        .collect();
    // The arms do move (the commands are not balanced by the springs at the start).
    let moved = (reference[999][0].q - spec.master.initial_q).abs().max();
    assert!(moved > 0.05, "master moved {moved} rad");
    let dts = [2e-4, 1e-4, 5e-5];
    let errs: Vec<f64> = dts
        .iter()
        .map(|dt| open_loop_error(&spec, *dt, &reference))
        .collect();
    eprintln!("three links, open loop 1 s: max |Δq| {errs:?} rad at dt = {dts:?} s");
    for w in errs.windows(2) {
        let ratio = w[0] / w[1];
        // First order: ratio 2; 1.6–2.5 allows the O(h²) remainder at these steps.
        assert!(
            (1.6..2.5).contains(&ratio),
            "ratio {ratio}, errors {errs:?}"
        );
    }
    // At 0.05 ms the trajectories agree to a fraction of a mrad.
    assert!(errs[2] < 1e-3, "errors {errs:?}");
}

#[test]
fn free_three_link_arm_energy_error_is_first_order_in_the_step() {
    // Frictionless, no hand or environment, gravity: the energy is conserved by the exact
    // flow. Semi-implicit Euler's energy error stays bounded and proportional to the step
    // (not growing like an explicit method's): max |E − E₀| over 2 s halves with the step.
    let spec = free(three_link(Some(JointFriction::NONE)));
    let mut errs = vec![];
    // Potential-energy scale: the arms' weight times their reach, ≈ 120 J.
    let e_scale = (2.3 * 2.0 + 1.0 + 1.5 * 2.0 + 0.8) * G * 1.3;
    for dt in [1e-3, 5e-4] {
        let mut p = plant(&spec, 1);
        p.set_commands(&Commands::zero());
        let e0 = p.energy();
        let steps = (2.0 / dt) as usize;
        let mut worst: f64 = 0.0;
        for _ in 0..steps {
            p.step(dt).unwrap();
            worst = worst.max((p.energy() - e0).abs());
        }
        errs.push(worst);
    }
    eprintln!("free three-link arms, 2 s: max |E − E₀| {errs:?} J at dt = 1, 0.5 ms");
    let ratio = errs[0] / errs[1];
    // First order: 2; 1.6–2.5 for the remainder.
    assert!(
        (1.6..2.5).contains(&ratio),
        "ratio {ratio}, errors {errs:?}"
    );
    // Small against the energy scale (bounded, not drifting away).
    assert!(errs[0] < 0.05 * e_scale, "{errs:?} vs {e_scale}");
}

#[test]
fn two_three_link_rapier_sites_reproduce_the_three_link_plant_bit_for_bit() {
    // As for two links: the arms never interact, each site is one of the plant's arms in a
    // world of its own, so the same commands give the same bits.
    let spec = three_link(None);
    let mut p = plant(&spec, 1);
    let site = |side| RapierSite::new(&SiteSpec::of(&spec, side), RapierSettings::default(), 1e-3);
    let mut pair = SitePair {
        master: site(Side::Master).unwrap(),
        slave: site(Side::Slave).unwrap(),
    };
    for k in 0..300 {
        let kf = k as f64;
        let c = Commands {
            master: Command::CartesianForce(Vector3::new(8.0 * (0.01 * kf).sin(), -3.0, 0.4)),
            slave: Command::JointTorque(Vector3::new(1.0, 0.5 * (0.02 * kf).cos(), -0.2)),
        };
        p.set_commands(&c);
        pair.set_commands(&c);
        p.step(1e-3).unwrap();
        pair.step(1e-3).unwrap();
        assert_eq!(p.sensors(), pair.sensors(), "step {k}");
        assert_eq!(p.contact(), pair.contact(), "step {k}");
    }
}

#[test]
fn rotational_hand_spring_balances_a_torque_on_phi() {
    // Gravity off, viscous friction: a constant command (0, 0, τ) on the master with the hand's
    // springs on x, y and φ. At rest the hand's force balances the command on every axis
    // (τ_joint = Jᵀ (f + f_hand) = 0 with J invertible): x, y back at the rest point and
    // φ − φ_rest = τ/kφ.
    let mut spec = three_link(Some(VISCOUS));
    spec.gravity = 0.0;
    spec.environment = Environment::Free;
    let tau = 0.4;
    let mut p = plant(&spec, 1);
    p.set_commands(&Commands {
        master: Command::CartesianForce(Vector3::new(0.0, 0.0, tau)),
        slave: Command::JointTorque(Vector3::zeros()),
    });
    for _ in 0..20000 {
        p.step(1e-3).unwrap();
    }
    let s = p.sensors().master;
    assert!(s.qd.norm() < 1e-6, "still moving: {}", s.qd);
    let dx = s.x - spec.hand.rest;
    let k_phi = spec.hand.rotation.stiffness;
    // The slowest mode decays like exp(−bh t / 2m) with m ≈ 14 kg (arm and hand), bh = 17:
    // after 20 s a factor 6e-6 below the initial transient (≲ 1 cm, 0.1 rad).
    assert!(
        (dx[2] - tau / k_phi).abs() < 1e-6,
        "φ offset {} vs {}",
        dx[2],
        tau / k_phi
    );
    assert!(dx.fixed_rows::<2>(0).norm() < 1e-6, "x, y offset {dx}");
    // The measured hand force is −command on every axis (fh = −mh x'' − bh x' − kh Δx).
    assert!(
        (s.force + Vector3::new(0.0, 0.0, tau)).norm() < 1e-5,
        "fh {}",
        s.force
    );
}

/// A slave held against a wall by a Cartesian PD law (commands recomputed every 1 ms, held in
/// between): target 2 cm behind the wall along −n, φ held at its start. Returns the plant after
/// `seconds` and the last command.
fn pressed_into_wall(rigid: bool, seconds: f64) -> (RapierPlant<3, ThreeLink>, Vector3<f64>, Wall) {
    let mut spec = free(three_link(Some(VISCOUS)));
    let x_start = x0(&spec.slave);
    let n = Vector2::new(-0.8, -0.6);
    let wall = Wall {
        point: Vector2::new(x_start[0], x_start[1]) - n * 2e-3,
        normal: n,
        stiffness: 2e4,
        damping: 100.0,
    };
    spec.environment = if rigid {
        Environment::RigidWall(wall)
    } else {
        Environment::CompliantWall(wall)
    };
    let target = Vector3::new(
        wall.point.x - n.x * 0.02,
        wall.point.y - n.y * 0.02,
        x_start[2],
    );
    // Stiff enough that gravity's sag (≈ 30 N / kp) does not lift the tip off the wall.
    let (kp, kd) = (
        Vector3::new(2000.0, 2000.0, 20.0),
        Vector3::new(150.0, 150.0, 1.0),
    );
    let mut p = plant(&spec, 1);
    let mut f = Vector3::zeros();
    for _ in 0..(seconds * 1e3) as usize {
        let s = p.sensors().slave;
        f = (target - s.x).component_mul(&kp) - s.xd.component_mul(&kd);
        p.set_commands(&Commands {
            master: Command::JointTorque(Vector3::zeros()),
            slave: Command::CartesianForce(f),
        });
        p.step(1e-3).unwrap();
    }
    (p, f, wall)
}

/// The static contact force at rest from the model: `τ + Jᵀ f_c = G` (no motion, no friction
/// at rest), so `f_c = J⁻ᵀ (G − τ)` with `τ = Jᵀ f` the held command.
fn static_contact_force(p: &RapierPlant<3, ThreeLink>, f: &Vector3<f64>) -> Vector3<f64> {
    let q = p.sensors().slave.q;
    let model = p.arm(Side::Slave).model;
    let j = model.jacobian(&q);
    let tau = j.transpose() * f;
    j.transpose().try_inverse().unwrap() * (model.joint_gravity(&q) - tau)
}

#[test]
fn three_link_arm_at_rest_on_a_wall_the_contact_force_is_the_static_balance() {
    for rigid in [false, true] {
        let (p, f, wall) = pressed_into_wall(rigid, 4.0);
        let s = p.sensors().slave;
        let c = p.contact();
        assert!(s.qd.norm() < 1e-7, "rigid {rigid}: still moving {}", s.qd);
        let expect = static_contact_force(&p, &f);
        eprintln!(
            "three links on the {} wall: contact force {:?} N (static balance {:?}), \
             penetration {:.3e} m",
            if rigid { "rigid" } else { "compliant" },
            c.force.as_slice(),
            expect.as_slice(),
            c.penetration
        );
        // The pushes are ~20 N; at rest the balance holds to the residual motion (|q'| < 1e-7)
        // times the PD's damping and the contact's: 1e-5 N.
        assert!(
            (c.force - expect).norm() < 1e-5,
            "rigid {rigid}: contact {} vs J⁻ᵀ(G − τ) {}",
            c.force,
            expect
        );
        // A frictionless wall pushes along its normal only, and no torque on φ.
        let fc = Vector2::new(c.force[0], c.force[1]);
        assert!(fc.dot(&wall.normal) > 5.0, "rigid {rigid}: {fc}");
        assert!(fc.perp(&wall.normal).abs() < 1e-5 && c.force[2].abs() < 1e-5);
        // The measured fe is −(contact force).
        assert!((s.force + c.force).norm() < 1e-12);
        let push = fc.norm();
        if rigid {
            // Rapier's soft contact: δ = push / (m_eff (2π f)²), m_eff the slave's Cartesian
            // mass along n (60 Hz default); 1 % for the pose drift during settling.
            let model = p.arm(Side::Slave).model;
            let mx = model.cartesian(&s.q, &s.qd).unwrap().mx;
            let n3 = Vector3::new(wall.normal.x, wall.normal.y, 0.0);
            let m_eff = 1.0 / n3.dot(&(mx.try_inverse().unwrap() * n3));
            let k = m_eff * (2.0 * std::f64::consts::PI * 60.0f64).powi(2);
            let rel = c.penetration * k / push - 1.0;
            assert!(rel.abs() < 0.01, "δ {} vs {}", c.penetration, push / k);
            assert!(c.penetration < 1e-3, "penetration {}", c.penetration);
        } else {
            // The penalty law at rest: k δ = push (δ' = 0).
            assert!(
                (c.penetration * wall.stiffness - push).abs() < 1e-6 * push.max(1.0),
                "δ {} vs {}",
                c.penetration,
                push / wall.stiffness
            );
        }
    }
}
