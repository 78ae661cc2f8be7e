//! Sampled mode for arms of three links in the task space `(x, y, φ)`: the native
//! `DobController<3, PlanarArm<3>, PlanarArm<3>>` on `AnalyticPlant<3, [PlanarLink; 3]>`
//! through `run_sampled` (the co-simulation master's sampled coupling over the plant's two
//! sites), against the continuous loop; and the co-simulation master's couplings on the
//! three-link analytic sites.
//!
//! The arms are those of `three_link_loop.rs` (the paper's kind: links of 0.5, 0.5, 0.3 m,
//! uniform rods, nominal errors of 5–25 %, Stribeck friction on every joint, the paper's hand
//! and environment on `x, y` and rotational spring–dampers on `φ`), with the acceleration
//! terms off: with them on, those arms diverge in continuous mode (being fixed elsewhere).

use nalgebra::Vector3;
use teleop_core::{
    CartesianArm, ControllerConfig, DobController, FilterCutoffs, FilterForm, Gains, PlanarArm,
    PlanarLink, Switches,
};
use teleop_sim::analytic_plant::AnalyticPlant;
use teleop_sim::analytic_site::AnalyticSite;
use teleop_sim::closed_loop::{
    Actuation, LoopSettings, Mode, NativeSampled, NominalModels, Trajectory, run_sampled,
};
use teleop_sim::cosim::{Components, CosimSettings, Coupling, NativeSite, run};
use teleop_sim::friction::{JointFriction, StribeckFriction};
use teleop_sim::integrator::Integrator;
use teleop_sim::interaction::{Environment, ForceProfile, Hand, Impedance, RotationalImpedance};
use teleop_sim::plant::{ArmSpec, PlantSpec, Side};
use teleop_sim::site::SiteSpec;

const G: f64 = 9.81;

/// The wrist joint's friction of `three_link_loop.rs`: the paper's coefficients over 10.
const WRIST: JointFriction = JointFriction {
    coulomb: 0.049,
    r#static: 0.35,
    viscous: 0.015,
    stribeck_velocity: 0.189,
};

type Links = [PlanarLink; 3];

fn rods(m: [f64; 3], l: [f64; 3]) -> Links {
    std::array::from_fn(|i| PlanarLink::uniform_rod(m[i], l[i]))
}

fn arm(links: Links, q_deg: [f64; 3]) -> ArmSpec<3, Links> {
    ArmSpec {
        params: links,
        payload: 0.0,
        friction: StribeckFriction {
            joints: [JointFriction::PAPER, JointFriction::PAPER, WRIST],
            epsilon: 1e-3,
        },
        initial_q: Vector3::from_fn(|i, _| q_deg[i].to_radians()),
        disturbance: Vector3::zeros(),
    }
}

/// The plant and the nominal arms: both arms start in the same pose (`Δx = 0`; the links
/// have the same lengths), so the commands at the start are moderate and the filters'
/// initialization (at the first measurements) is no large transient; the arms then move under
/// gravity against the nominal models' errors (5–25 %).
fn three_link() -> (PlantSpec<3, Links>, NominalModels<3, PlanarArm<3>>) {
    let l = [0.5, 0.5, 0.3];
    let master = arm(rods([2.3, 2.3, 1.0], l), [30.0, 100.0, -60.0]);
    let slave = arm(rods([1.5, 1.5, 0.8], l), [30.0, 100.0, -60.0]);
    let x0 = |a: &ArmSpec<3, Links>| a.arm(G).forward_kinematics(&a.initial_q);
    let spec = PlantSpec {
        gravity: G,
        master,
        slave,
        hand: Hand {
            impedance: Impedance::PAPER_HAND,
            rest: x0(&master),
            exogenous: ForceProfile::Zero,
            rotation: RotationalImpedance {
                damping: 0.5,
                stiffness: 5.0,
            },
        },
        environment: Environment::SpringDamper {
            impedance: Impedance::PAPER_ENVIRONMENT,
            rest: x0(&slave),
            exogenous: ForceProfile::Zero,
            rotation: RotationalImpedance {
                damping: 20.0,
                stiffness: 25.0,
            },
        },
    };
    let nominal = NominalModels {
        master: PlanarArm::new(rods([2.82, 2.36, 1.2], [0.55, 0.52, 0.33]), G),
        slave: PlanarArm::new(rods([1.16, 1.29, 0.65], [0.45, 0.52, 0.28]), G),
    };
    (spec, nominal)
}

/// The paper's scalar gains times `I₃`.
fn gains3() -> Gains<3> {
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

/// The controller with the observers on and the acceleration terms off, and `filters`.
fn controller(filters: FilterCutoffs) -> DobController<3, PlanarArm<3>, PlanarArm<3>> {
    let (_, n) = three_link();
    DobController::new(ControllerConfig {
        master: n.master,
        slave: n.slave,
        gains: gains3(),
        switches: Switches {
            observer: true,
            acceleration_terms: false,
        },
        filters,
    })
    .unwrap()
}

/// 20 Hz filters on the measured accelerations and forces, advanced exactly over any step
/// (`zoh_state`: the continuous filter, so that sampled mode converges to continuous mode).
fn filters() -> FilterCutoffs {
    FilterCutoffs {
        acceleration_hz: Some(20.0),
        force_hz: Some(20.0),
        form: FilterForm::ZohState,
    }
}

const DURATION: f64 = 0.1;

fn sampled(period: f64) -> Trajectory<3> {
    let (spec, nominal) = three_link();
    let mut plant = AnalyticPlant::new(&spec).unwrap();
    let mut c = NativeSampled::new(controller(filters()));
    let settings = LoopSettings {
        mode: Mode::Sampled,
        duration: DURATION,
        step: 1e-4,
        controller_period: period,
        output_interval: 2e-3,
        actuation: Actuation::Cartesian,
        divergence_limit: 1e6,
        integrator: Integrator::Rk4,
    };
    run_sampled(&mut plant, &mut c, &nominal, &settings, &mut |_| {}).unwrap()
}

/// The largest difference of the end-effector coordinates `(x, y, φ)` of both arms (m, rad)
/// between two runs recorded on the same grid.
fn max_difference(a: &Trajectory<3>, b: &Trajectory<3>) -> f64 {
    assert_eq!(a.samples.len(), b.samples.len());
    a.samples
        .iter()
        .zip(&b.samples)
        .map(|(p, q)| {
            assert!((p.time - q.time).abs() < 1e-12);
            (p.master.x - q.master.x)
                .amax()
                .max((p.slave.x - q.slave.x).amax())
        })
        .fold(0.0, f64::max)
}

/// Sampled mode converges at first order in the controller period: the zero-order hold of
/// the commands and the one period of delay of the measured accelerations and forces are
/// errors of `O(h)` per unit time. With `e(h) = max |x_h − x_{h/2}|` (both arms' `x, y, φ`,
/// over 0.1 s on a common 2 ms grid), a first-order method gives `e(h) ≈ C h / 2` and so
/// `e(2h)/e(h) = 2 + O(h)`: at `h = 1 ms` against a time scale of the loop of ≈ 50 ms (the
/// 20 Hz filters, `Kv = 10 1/s`), the `O(h)` term is a few tenths at most, so the ratio must lie
/// in [1.6, 2.6] (measured 2.3); zeroth order would give ≈ 1, second order ≈ 4. The runs move
/// by far more than the differences (a tip by > 10 e(2h), checked), so the ratio is
/// not that of round-off.
#[test]
fn three_link_sampled_mode_converges_at_first_order_in_the_period() {
    let (s1, s2, s3) = (sampled(2e-3), sampled(1e-3), sampled(5e-4));
    assert_eq!(s1.samples.len(), 51);
    let (e1, e2) = (max_difference(&s1, &s2), max_difference(&s2, &s3));
    let first = &s3.samples[0];
    let moved = s3
        .samples
        .iter()
        .map(|p| {
            (p.slave.x - first.slave.x)
                .amax()
                .max((p.master.x - first.master.x).amax())
        })
        .fold(0.0, f64::max);
    eprintln!(
        "sampled three-link: e(2 ms) = {e1:e}, e(1 ms) = {e2:e}, ratio {}, tips moved {moved:e}",
        e1 / e2
    );
    assert!(moved > 10.0 * e1, "moved {moved:e}");
    assert!((1.6..=2.6).contains(&(e1 / e2)), "ratio {}", e1 / e2);
}

/// The native three-link sites of the plant.
fn sites() -> [NativeSite<AnalyticSite<3, Links>, 3>; 2] {
    let (spec, _) = three_link();
    [Side::Master, Side::Slave].map(|side| {
        NativeSite::new(
            AnalyticSite::new(&SiteSpec::of(&spec, side), Integrator::Rk4, 1e-4).unwrap(),
        )
    })
}

fn cosim(coupling: Coupling, period: f64, duration: f64) -> (Trajectory<3>, f64) {
    let (_, nominal) = three_link();
    let [mut m, mut s] = sites();
    let mut c = NativeSampled::new(controller(filters()));
    {
        use teleop_sim::cosim::{Component, ControllerInputs};
        c.set_inputs(&ControllerInputs::at_rest(
            &m.outputs().unwrap().sensors,
            &s.outputs().unwrap().sensors,
        ))
        .unwrap();
    }
    let settings = CosimSettings {
        coupling,
        actuation: Actuation::Cartesian,
        start_time: 0.0,
        period,
        periods: (duration / period).round() as usize,
        record_every: 1,
        divergence_limit: 1e6,
    };
    let r = run(
        Components {
            controller: &mut c,
            master: &mut m,
            slave: &mut s,
        },
        &nominal,
        &settings,
        &mut |_| {},
    )
    .unwrap();
    (r.trajectory, r.max_loop_residual)
}

/// The exact coupling on the three-link analytic sites solves the `6 × 6` loop from their
/// feedthrough and the native controller's: the commands at the solved inputs equal the
/// affine prediction up to round-off (the laws and the sites' outputs are affine in these
/// inputs; entries of order 1–100 N: 1e-9). Every recorded command is then consistent.
#[test]
fn three_link_exact_coupling_closes_the_loop_to_round_off() {
    let (t, residual) = cosim(Coupling::Exact, 1e-3, 0.05);
    eprintln!("exact coupling, three links: loop residual {residual:e}");
    assert_eq!(t.samples.len(), 51);
    assert!(residual < 1e-9, "{residual:e}");
}
