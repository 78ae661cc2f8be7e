//! The continuous closed loop for arms of three links in the task space `(x, y, φ)`, and the
//! generic loop against the two-link closed form.
//!
//! The three-link arms are of the paper's kind (links of 0.5, 0.5 and 0.3 m; masses of the
//! paper's master and slave, as uniform rods) with nominal errors, the paper's Stribeck
//! friction on every joint, the paper's hand and environment on `x, y` and a rotational
//! spring–damper on `φ`; the gains are the paper's scalars times `I₃`.

use nalgebra::{Vector2, Vector3};
use teleop_core::{
    ControllerConfig, ControllerState, DobController, FilterCutoffs, Gains, Measurement, PlanarArm,
    PlanarLink, Switches, TheoremReport,
};
use teleop_sim::analytic_plant::AnalyticPlant;
use teleop_sim::closed_loop::{
    Actuation, LoopSettings, LoopState, Mode, evaluate_continuous, run_continuous,
};
use teleop_sim::family::{
    ArmDefaults, ArmFamily, Coordinate, FamilyDefaults, SizeVisitor, ThreeLink, TwoLink,
};
use teleop_sim::integrator::Integrator;
use teleop_sim::plant::{ArmSpec, PlantSpec};
use teleop_sim::scenario::Scenario;

#[path = "support/three_link_arms.rs"]
mod arms;
use arms::{default_plant, gains3, nominal};

/// The three-link plant and the nominal models (true masses and lengths off by 5–25 %).
fn three_link() -> (PlantSpec<3, ThreeLink>, PlanarArm<3>, PlanarArm<3>) {
    let n = nominal();
    (default_plant(), n.master, n.slave)
}

fn controller(observer: bool) -> DobController<3, PlanarArm<3>, PlanarArm<3>> {
    let (_, m, s) = three_link();
    DobController::new(ControllerConfig {
        master: m,
        slave: s,
        gains: gains3(),
        switches: Switches {
            observer,
            acceleration_terms: true,
        },
        filters: FilterCutoffs::default(),
    })
    .unwrap()
}

fn settings(duration: f64) -> LoopSettings {
    LoopSettings {
        mode: Mode::Continuous,
        duration,
        step: 1e-3,
        controller_period: 1e-3,
        output_interval: 1e-3,
        actuation: Actuation::Cartesian,
        divergence_limit: 1e6,
        integrator: Integrator::Rosenbrock { tolerance: 1e-6 },
    }
}

/// For `N = 3` the theorem report of the scalar gains is that of `N = 2`: `Kv = 10 I`,
/// `Kp = 20 I` from (14)–(15) (`Cmf = Csf = I`: the means of the local gains) and
/// `κ2/κ1 = min(9, 20, 20, 20)/max(1, 30) = 0.3` (docs/src/paper/departures.md, item 3), all conditions holding.
#[test]
fn theorem_report_for_three_links_is_that_of_the_scalar_gains() {
    let r = TheoremReport::new(&gains3());
    assert!(r.all_hold(), "{r}");
    let d = gains3().derived().unwrap();
    assert!((d.kv - nalgebra::Matrix3::identity() * 10.0).abs().max() < 1e-12);
    assert!((d.kp - nalgebra::Matrix3::identity() * 20.0).abs().max() < 1e-12);
    let text = format!("{r}");
    let two = format!("{}", TheoremReport::new(&Gains::<2>::paper()));
    // The same conditions with the same values: the report lists eigenvalue bounds only.
    assert_eq!(text, two);
}

/// The solved loop is the algebraic loop's fixed point: with the solved accelerations and the
/// forces they imply (`fh = fh⁰ − mh P a_m`, `fe = fe⁰ + me P a_s`, `P` the translational
/// projection), the controller's commands drive the plant to exactly those accelerations
/// (`x'' = J A⁻¹ Jᵀ f + c`, evaluated by the plant's own response). Checked at a moving state
/// with non-zero observer states; the two sides are computed by different routes (one 6×6 LU
/// vs. two forward evaluations), entries of order 1–100: agreement to 1e-9.
#[test]
fn three_link_loop_solve_is_the_fixed_point_of_controller_and_plant() {
    let (spec, _, _) = three_link();
    let plant = AnalyticPlant::new(&spec).unwrap();
    let c = controller(true);
    let mut joints = plant.joint_states();
    joints[0].qd = Vector3::new(0.3, -0.5, 0.8);
    joints[1].qd = Vector3::new(-0.2, 0.4, -0.6);
    let mut ctrl = ControllerState::initial(&Measurement::zeros(), &Measurement::zeros());
    ctrl.dhat_m = Vector3::new(1.0, -2.0, 0.3);
    ctrl.dhat_s = Vector3::new(-0.5, 1.5, -0.2);
    let y = LoopState { joints, ctrl };
    let e = evaluate_continuous(&plant, &c, Actuation::Cartesian, &y, 0.2).unwrap();
    let resp = plant.responses(&joints, 0.2).unwrap();
    let tau = [
        resp[0].jacobian.transpose() * e.output.fm,
        resp[1].jacobian.transpose() * e.output.fs,
    ];
    let direct = plant.sensors_from(&joints, &resp, &tau, 0.2);
    for (name, a, b) in [
        ("master x''", e.sensors.master.xdd, direct.master.xdd),
        ("slave x''", e.sensors.slave.xdd, direct.slave.xdd),
        ("fh", e.sensors.master.force, direct.master.force),
        ("fe", e.sensors.slave.force, direct.slave.force),
    ] {
        let scale = a.abs().max().max(1.0);
        assert!(
            (a - b).abs().max() < 1e-9 * scale,
            "{name}: solved {a:?} vs direct {b:?}"
        );
    }
    // The loop is not trivial here: the hand couples x''m into fh (mh = 11.6 kg) on x, y only.
    assert!(e.sensors.master.xdd.abs().max() > 1e-3);
    assert_eq!(e.sensors.master.force[2], direct.master.force[2]);
}

/// The generic loop with the planar point-mass arm (recursive algorithms) follows the two-link
/// closed form on the paper scenario: the two models agree to round-off (≈ 1e-15 relative) at
/// every evaluation; over 1 s of the loop (which contracts errors at ≥ 0.3 1/s, but whose
/// friction switches at ε = 1e-3 rad/s amplify them, by far less than 1e4 here) the positions
/// agree to 1e-12 m.
/// Two planar links of distributed mass as a family of their own, built here without the
/// registry (no scenario names it).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
struct PlanarTwoLink;

fn point_mass_links(p: &teleop_core::TwoLinkParams) -> [PlanarLink; 2] {
    [
        PlanarLink::point_mass(p.m1, p.l1),
        PlanarLink::point_mass(p.m2, p.l2),
    ]
}

impl ArmFamily<2> for PlanarTwoLink {
    type Arm = PlanarArm<2>;
    type Params = [PlanarLink; 2];
    const NAME: &'static str = "planar_two_link";
    const LABEL: &'static str = "planar two-link";
    const FMU_SUFFIX: &'static str = "_planar2";
    const COORDINATES: [Coordinate; 2] = TwoLink::COORDINATES;

    fn defaults() -> FamilyDefaults<2, [PlanarLink; 2]> {
        let d = TwoLink::defaults();
        let arm = |a: &ArmDefaults<2, teleop_core::TwoLinkParams>| ArmDefaults {
            true_arm: point_mass_links(&a.true_arm),
            nominal: point_mass_links(&a.nominal),
            initial_q: a.initial_q,
            friction: a.friction,
        };
        FamilyDefaults {
            master: arm(&d.master),
            slave: arm(&d.slave),
            gains: d.gains,
            hand_rotation: d.hand_rotation,
            environment_rotation: d.environment_rotation,
        }
    }

    fn with_sizes<V: SizeVisitor<2>>(v: V) -> V::Output {
        v.visit::<4, 8, 20>()
    }
}

#[test]
fn planar_point_mass_arm_follows_the_two_link_closed_form() {
    let s = Scenario::<2, TwoLink>::parse(include_str!("../../scenarios/paper.toml")).unwrap();
    let mut st = s.settings;
    st.duration = 1.0;
    let controller = DobController::new(s.controller).unwrap();
    let mut a = AnalyticPlant::new(&s.plant).unwrap();
    let ta = run_continuous(&mut a, &controller, &st, &mut |_| {}).unwrap();
    let arm = |a: &ArmSpec<2, TwoLink>| ArmSpec {
        params: point_mass_links(&a.params),
        payload: a.payload,
        friction: a.friction,
        initial_q: a.initial_q,
        disturbance: a.disturbance,
    };
    let planar: PlantSpec<2, PlanarTwoLink> = PlantSpec {
        gravity: s.plant.gravity,
        master: arm(&s.plant.master),
        slave: arm(&s.plant.slave),
        hand: s.plant.hand.clone(),
        environment: s.plant.environment.clone(),
    };
    let mut b = AnalyticPlant::new(&planar).unwrap();
    let tb = run_continuous(&mut b, &controller, &st, &mut |_| {}).unwrap();
    assert_eq!(ta.samples.len(), tb.samples.len());
    let worst = ta
        .samples
        .iter()
        .zip(&tb.samples)
        .map(|(p, q)| {
            (p.master.x - q.master.x)
                .norm()
                .max((p.slave.x - q.slave.x).norm())
        })
        .fold(0.0, f64::max);
    eprintln!("max |x_closed-form - x_planar| over 1 s: {worst:e} m");
    assert!(worst < 1e-12, "{worst:e}");
    let moved = (ta.samples.last().unwrap().master.x - ta.samples[0].master.x).norm();
    assert!(moved > 1e-2, "the master must move: {moved}");
}

/// Continuous mode dispatches on `N = 3` (6×6 loop, 30 states for the W-method) and records
/// the FMU-named columns of three links: `2 + 15·3 = 47` per row, `master.x[3]` the tip angle.
/// The first row's tip is the closed-form forward kinematics `Σ lᵢ (cos θᵢ, sin θᵢ)`, `φ = θ₃`,
/// computed here from the joint angles (round-off of a few sums of order 1: 1e-15).
#[test]
fn three_link_continuous_run_records_the_three_link_columns() {
    let (spec, _, _) = three_link();
    let mut plant = AnalyticPlant::new(&spec).unwrap();
    let traj = run_continuous(&mut plant, &controller(true), &settings(0.02), &mut |_| {}).unwrap();
    assert_eq!(traj.samples.len(), 21);
    let mut csv = Vec::new();
    teleop_sim::record::write_csv_n(&traj, &mut csv).unwrap();
    let text = String::from_utf8(csv).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    assert_eq!(header.len(), 47);
    assert_eq!(header[6], "master.x[3]");
    assert_eq!(header[46], "contact.penetration");
    assert!(lines.all(|l| l.split(',').count() == 47));
    let q = spec.master.initial_q;
    let l = [0.5, 0.5, 0.3];
    let mut theta = 0.0;
    let mut tip = Vector2::zeros();
    for i in 0..3 {
        theta += q[i];
        tip += Vector2::new(theta.cos(), theta.sin()) * l[i];
    }
    let x0 = traj.samples[0].master.x;
    assert!((x0[0] - tip.x).abs() < 1e-15 && (x0[1] - tip.y).abs() < 1e-15);
    assert!((x0[2] - theta).abs() < 1e-15);
}
