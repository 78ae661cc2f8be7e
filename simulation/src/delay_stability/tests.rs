use super::*;
use crate::closed_loop::{NativeSampled, run_sampled};
use crate::family::TwoLink;
use crate::interaction::Environment;
use crate::run::{native_controller, nominal_models};
use crate::scenario::Scenario;
use teleop_core::split::split;

const PAPER: &str = include_str!("../../../scenarios/paper.toml");

/// The paper scenario in sampled mode as the project runs it: 1 kHz, the W-method at 1 ms,
/// 20 Hz digital filters.
fn paper_sampled(duration: f64) -> Scenario<2, TwoLink> {
    let text = PAPER
        .replace("mode = \"continuous\"", "mode = \"sampled\"")
        .replace("duration = 10.0", &format!("duration = {duration}"))
        .replace("step = 1e-4", "step = 1e-3")
        .replace("integrator = \"rk4\"", "integrator = \"rosenbrock\"")
        .replace(
            "[controller.filters]",
            "[controller.filters]\nacceleration_hz = 20.0\nforce_hz = 20.0\n",
        );
    Scenario::<2, TwoLink>::parse(&text).unwrap()
}

/// The paper's loop and its operating point, from the rest of a 10 s sampled run.
fn paper_point() -> (
    Scenario<2, TwoLink>,
    DelayLoop<2, crate::family::TwoLink, teleop_core::TwoLinkArm>,
    OperatingPoint<2>,
) {
    let s = paper_sampled(10.0);
    let mut plant = s.analytic_plant().unwrap();
    let mut c = NativeSampled::new(native_controller(&s).unwrap());
    let t = run_sampled::<2, crate::family::TwoLink, _, _>(
        &mut plant,
        &mut c,
        &nominal_models(&s),
        &s.settings,
        &mut |_| {},
    )
    .unwrap();
    let last = t.samples.last().unwrap();
    let (m, sl) = split(s.controller).unwrap();
    let l = DelayLoop::new(&s.plant, m, sl, last.time);
    let op = l.equilibrium(&OperatingPoint::guess_from(last)).unwrap();
    (s, l, op)
}

#[test]
fn the_operating_point_is_the_transparent_rest_between_the_two_springs() {
    // At rest with the observers the arms meet (Δx = 0) and fh = fe: the hand spring
    // −kh (x − rh) equals the environment's ke (x − re), so x = (kh rh + ke re) / (kh + ke).
    let (s, l, op) = paper_point();
    let (rh, kh) = (s.plant.hand.rest, s.plant.hand.impedance.stiffness);
    let Environment::SpringDamper {
        rest: re,
        impedance,
        ..
    } = &s.plant.environment
    else {
        panic!("the paper's environment is a spring-damper")
    };
    let expect = (rh * kh + re * impedance.stiffness) / (kh + impedance.stiffness);
    let m = l
        .master
        .measurement(&op.master.joints, &op.master.command)
        .unwrap();
    let sl = l
        .slave
        .measurement(&op.slave.joints, &op.slave.command)
        .unwrap();
    // Newton's residual below 1e-10 in rates; positions to round-off of 0.5 m links.
    assert!((m.x - expect).norm() < 1e-9, "{} vs {expect}", m.x);
    assert!((sl.x - expect).norm() < 1e-9);
    assert!((m.force - sl.force).norm() < 1e-7);
    assert!(m.xdd.norm() < 1e-9 && sl.xdd.norm() < 1e-9);
}

#[test]
fn pade_approximants_of_growing_order_converge_to_the_quasi_polynomial_crossing() {
    // The [n/n] approximant of e^{−iωT} has the phase error
    // (n!)² (ωT)^{2n+1} / ((2n)! (2n + 1)!) to leading order; at the paper's crossing
    // (ωT ≈ 3.2 rad) that is 0.5 rad for n = 2, 1.6e-3 rad for n = 4, 1e-10 rad for n = 8, so
    // the order-4 delay is within about 1e-3 and the order-8 one within round-off of the
    // root's bisection.
    let (_, l, op) = paper_point();
    let p = l.continuous(&op).unwrap();
    assert!(p.stable_at_zero(false), "{p:?}");
    let c = p.crossing.unwrap();
    let (m, s) = l.continuous_models(&op).unwrap();
    let rel =
        |n| (spectrum::pade_critical_delay(&m, &s, n, c.delay).unwrap() - c.delay).abs() / c.delay;
    let (e2, e4, e8) = (rel(2), rel(4), rel(8));
    assert!(
        e4 < 3e-3 && e8 < 1e-6 && e8 < e4 && e4 < e2,
        "{e2:e} {e4:e} {e8:e}"
    );
    // The crossing root: on the axis at the critical delay, left of it 5 % below, right of it
    // 5 % above.
    let s0 = nalgebra::Complex::new(0.0, c.frequency);
    let at = |t: f64| spectrum::continuous_root(&m, &s, t, s0).unwrap();
    assert!(at(c.delay).re.abs() < 1e-9 * c.frequency);
    assert!(at(0.95 * c.delay).re < 0.0 && at(1.05 * c.delay).re > 0.0);
}

#[test]
fn the_simulated_loop_loses_stability_where_the_sampled_prediction_says() {
    // The sampled model is the sampled loop linearised (its arms' ZOH exact, the simulation's
    // W-method accurate to its tolerance), so a disturbance of 1e-6 rad (velocities far inside
    // the friction's linear range) decays 5 % below the predicted critical round trip and grows
    // 5 % above it; the growth rates there are ±(ln|z|)/h of the crossing root followed to
    // those delays.
    let (s, l, op) = paper_point();
    let h = s.settings.controller_period;
    let p = l.sampled(&op, h).unwrap();
    assert!(p.stable_at_zero(true));
    let c = p.crossing.unwrap();
    let (sm, ss) = l.sampled_models(&op, h).unwrap();
    let (master, slave) = (l.master.controller.clone(), l.slave.controller.clone());
    let nominal = nominal_models(&s);
    let probe = simulate::Probe {
        duration: 120.0,
        windows: 24,
        kick: 1e-6,
    };
    let mut kicked = plant_at(&s.plant, &op);
    kicked.slave.initial_q[0] += probe.kick;
    for (factor, grows) in [(0.95, false), (1.05, true)] {
        let d = (factor * c.delay).round() as usize;
        let mut plant = crate::analytic_plant::AnalyticPlant::new(&kicked)
            .unwrap()
            .with_integrator(s.settings.integrator);
        let g = simulate::probe_run::<2, crate::family::TwoLink, _>(
            &mut plant,
            (&master, &slave),
            &op,
            d,
            &s.settings,
            &nominal,
            &probe,
        )
        .unwrap();
        let z =
            spectrum::sampled_root(&sm, &ss, d, nalgebra::Complex::from_polar(1.0, c.frequency))
                .unwrap();
        let predicted = z.norm().ln() / h;
        eprintln!("d = {d}: simulated {g:?}, predicted rate {predicted:e}");
        assert_eq!(!g.stable(), grows, "d = {d}: {g:?}");
        assert_eq!(predicted > 0.0, grows);
    }
}

#[test]
fn the_neutral_radius_is_the_hand_derived_product_of_the_local_loops() {
    // Without filters the non-zero eigenvalues of D_m D_s are those of
    // P (α I − me Cmf) Q (α I − mh Csf), P = (Mxm + mh M̂xm Cmf)⁻¹ M̂xm,
    // Q = (Mxs + me M̂xs Csf)⁻¹ M̂xs (docs/src/network.md), with the true and nominal Cartesian
    // inertias at the operating point. The linearisation's D blocks come from differences of
    // maps affine in the messages: equal to round-off.
    let (s, _, op) = paper_point();
    let mut config = s.controller;
    config.filters = teleop_core::FilterCutoffs::default();
    let (m, sl) = split(config).unwrap();
    let l = DelayLoop::new(&s.plant, m, sl, op.time);
    let (gm, gs) = l.continuous_models(&op).unwrap();
    let got = spectrum::neutral_radius(&gm, &gs);
    let zero = nalgebra::Vector2::zeros();
    let cart = |arm: &teleop_core::TwoLinkArm, q| arm.cartesian(q, &zero).unwrap().mx;
    let mxm = cart(&s.plant.master.arm(s.plant.gravity), &op.master.joints.q);
    let mxs = cart(&s.plant.slave.arm(s.plant.gravity), &op.slave.joints.q);
    let nm = cart(&s.controller.master, &op.master.joints.q);
    let ns = cart(&s.controller.slave, &op.slave.joints.q);
    let g = &s.controller.gains;
    let (mh, me) = (
        s.plant.hand.impedance.mass,
        s.plant.environment.attached_mass(),
    );
    let eye = nalgebra::Matrix2::identity();
    let p = (mxm + nm * g.cmf * mh).try_inverse().unwrap() * nm;
    let q = (mxs + ns * g.csf * me).try_inverse().unwrap() * ns;
    let product = p * (eye - g.cmf * me) * q * (eye - g.csf * mh);
    let expect = product
        .complex_eigenvalues()
        .iter()
        .map(|l| l.norm())
        .fold(0.0, f64::max);
    assert!((got - expect).abs() < 1e-6 * expect, "{got} vs {expect}");
    eprintln!("paper without filters: neutral radius {got}");
}
