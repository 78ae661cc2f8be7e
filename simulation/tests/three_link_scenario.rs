//! The three-link scenarios (`scenarios/three-link*.toml`): loading and its errors, the
//! loop-inertia condition behind the three-link divergence, the theorem report, the decay of
//! Δx and the observer's effect.

use nalgebra::Matrix3;
use teleop_core::{CartesianArm, PlanarLink, TheoremReport};
use teleop_sim::closed_loop::{SimError, Trajectory};
use teleop_sim::family::{ArmFamily, ThreeLink, TwoLink};
use teleop_sim::run::run_analytic as run_three_link;
use teleop_sim::scenario::{Scenario, ScenarioVisitor, loop_inertia_margin, parse};
use teleop_sim::summary::{RunIdentity, Summary};

const WITH: &str = include_str!("../../scenarios/three-link.toml");
const WITHOUT: &str = include_str!("../../scenarios/three-link-no-dob.toml");

/// The family a scenario file is dispatched to.
struct FamilyName;

impl ScenarioVisitor for FamilyName {
    type Output = &'static str;
    fn visit<const N: usize, F: ArmFamily<N>>(self, _: Scenario<N, F>) -> &'static str {
        F::NAME
    }
}

fn three(text: &str) -> Scenario<3, ThreeLink> {
    assert_eq!(parse(text, FamilyName).unwrap(), "three_link");
    Scenario::<3, ThreeLink>::parse(text).unwrap()
}

fn error_of(text: &str) -> String {
    parse(text, FamilyName).unwrap_err()
}

fn run(s: &Scenario<3, ThreeLink>) -> (Trajectory<3>, Summary<3>) {
    let traj = run_three_link(s, &mut |_| {}).unwrap();
    let report = TheoremReport::new(&s.controller.gains);
    let summary = Summary::from_run(&traj, &RunIdentity::of(s), &report, 0.0).unwrap();
    (traj, summary)
}

/// The file's numbers arrive where they belong: rods' inertias `m l²/12` computed here, the
/// wrist's friction, the rotational impedances, the rest angle = the initial tip angle
/// `φ = Σ qᵢ` (30 + 100 − 60 = 70°). Values are decimal literals of the file: exact, or
/// within one rounding of the conversion (1e-15).
#[test]
fn three_link_scenario_loads_with_its_numbers() {
    let s = three(WITH);
    let m = &s.plant.master;
    assert_eq!(m.params[2], PlanarLink::uniform_rod(1.0, 0.3));
    for (l, mass, len) in [
        (&m.params[0], 2.3, 0.5),
        (&s.plant.slave.params[1], 1.5, 0.5),
    ] {
        assert!((l.inertia - mass * len * len / 12.0).abs() < 1e-15);
        assert_eq!(l.com, len / 2.0);
    }
    assert_eq!(s.controller.master.links[2].mass, 1.2);
    assert_eq!(s.controller.slave.links[0].length, 0.45);
    assert_eq!(m.friction.joints[2].r#static, 0.35);
    assert!((m.initial_q[1] - 100f64.to_radians()).abs() < 1e-15);
    assert_eq!(s.plant.hand.rotation.stiffness, 5.0);
    let phi0 = 70f64.to_radians();
    assert!((s.plant.hand.rest[2] - phi0).abs() < 1e-15);
    let tip = m.arm(9.81).forward_kinematics(&m.initial_q);
    assert_eq!(s.plant.hand.rest, tip);
    assert_eq!(s.controller.gains.kmv, Matrix3::identity() * 10.0);
    assert!(s.controller.switches.observer && !three(WITHOUT).controller.switches.observer);
}

/// (14)–(15) with `Kmv = Ksv = 10 I`, `Kmp = Ksp = 20 I`, `Cmf = Csf = I`, `γ = 1`,
/// `Lm = Ls = 20 I`: `Kv = 10 I`, `Kp = 20 I`, `κ1 = max(1, λmax(Kp + γ Kv)) = 30`,
/// `κ2 = min(10 − 1, 1·20, 20, 20) = 9`, so `κ2/κ1 = 0.3` (by hand; docs/src/paper/departures.md, item 3).
/// Sums of small integers: exact up to the eigenvalue routine's rounding (1e-12).
#[test]
fn three_link_theorem_report_is_derived_by_hand() {
    let s = three(WITH);
    let r = TheoremReport::new(&s.controller.gains);
    assert!(r.all_hold(), "{r}");
    assert!((r.kv.unwrap() - Matrix3::identity() * 10.0).abs().max() < 1e-12);
    assert!((r.kp.unwrap() - Matrix3::identity() * 20.0).abs().max() < 1e-12);
    assert!((r.kappa1.unwrap() - 30.0).abs() < 1e-12);
    assert!((r.kappa2.unwrap() - 9.0).abs() < 1e-12);
    assert!((r.rate_bound.unwrap() - 0.3).abs() < 1e-12);
}

/// The bug: the test arms of `three_link_loop.rs` (slave nominal wrist 0.65 kg, 0.28 m
/// against the true 0.8 kg, 0.3 m) diverge in ≈ 0.06 s in continuous mode with the
/// acceleration terms. Cause: on `φ` neither the hand nor the environment adds inertia, so
/// the loop inertia `E` (`scenario::loop_inertia`) has an eigenvalue that only the nominal
/// errors move off zero, here to ≈ −0.21 (negative inertia of the common rotation); the fast
/// mode `E v' = −D v` then grows at ≈ 80 1/s. The loader rejects such a file naming the key;
/// the run confirms the sign by a second route (the ODE itself), and the scenario's arms
/// (nominal wrists 20 % heavier) have a positive margin and run.
#[test]
fn three_link_wrist_common_mode_without_loop_inertia_diverges() {
    let bad = WITH
        .replacen(
            "{ mass = 0.96, length = 0.3, com = 0.15, inertia = 0.0072 }",
            "{ mass = 0.65, length = 0.28, com = 0.14, inertia = 0.004246666666666667 }",
            1,
        )
        .replacen(
            "{ mass = 1.2, length = 0.3, com = 0.15, inertia = 0.009 }",
            "{ mass = 1.2, length = 0.33, com = 0.165, inertia = 0.01089 }",
            1,
        );
    let e = error_of(&bad);
    assert!(e.starts_with("master.nominal:") && e.contains("≤ 0"), "{e}");
    // The same arms without the loader's check: build the scenario with the acceleration
    // terms off (E is then block-triangular and positive), switch them on, and run.
    let off = bad.replacen("acceleration_terms = true", "acceleration_terms = false", 1);
    let mut s = three(&off);
    s.controller.switches.acceleration_terms = true;
    let margin = loop_inertia_margin(&s.initial_loop_inertia().unwrap());
    assert!(margin < -0.1, "{margin}");
    s.settings.duration = 0.5;
    match run_three_link(&s, &mut |_| {}) {
        Err(SimError::Diverged { time, .. }) => assert!(time < 0.2, "{time}"),
        Err(SimError::Controller { time, .. }) => assert!(time < 0.2, "{time}"),
        other => panic!("expected a divergence, got {other:?}"),
    }
    // The scenario's arms: a positive margin (≈ 0.107 at the initial poses), a run that stays
    // bounded (the divergence limit 1e6 of every signal) for the first second.
    let mut good = three(WITH);
    let margin = loop_inertia_margin(&good.initial_loop_inertia().unwrap());
    assert!(margin > 0.05, "{margin}");
    good.settings.duration = 1.0;
    run_three_link(&good, &mut |_| {}).unwrap();
}

/// Decay and the observer's effect over the 10 s runs. With observers the error must decay
/// at least at the theorem's guaranteed rate `κ2/κ1 = 0.3 1/s` (Remark 4; the fit is over
/// the transient, `summary` module docs); without them the conventional scheme keeps an
/// offset set by the friction and model errors, so after settling the DOB's position error
/// must be smaller on every axis. The margin, a factor 3 on every axis, is well below what the
/// observer buys here (measured 8.6, 4.9 and 24 on x, y, φ; the two-link paper study shows
/// 25–80, docs/src/paper/results.md) and well above what a changed transient alone gives (both
/// runs have the same gains, so without the observer's estimate the post-settling errors
/// would be of the same order).
#[test]
fn three_link_observer_reduces_the_position_error_and_dx_decays() {
    let (_, with) = run(&three(WITH));
    let (_, without) = run(&three(WITHOUT));
    let d = with.decay.expect("a decay fit");
    eprintln!(
        "decay {:.3} 1/s over [0, {:.3}] s, R² {:.3}",
        d.rate, d.window_end, d.r_squared
    );
    assert!(d.rate >= 0.3, "measured {} below the bound 0.3", d.rate);
    for i in 0..3 {
        let a = with.position_error.axis(i).max_abs_after_settle.unwrap();
        let b = without.position_error.axis(i).max_abs_after_settle.unwrap();
        eprintln!(
            "axis {}: max |Δx| after 5 s {a:.3e} with, {b:.3e} without",
            i + 1
        );
        assert!(3.0 * a < b, "axis {}: {a} vs {b}", i + 1);
    }
}

/// Errors name the key and both lengths; two-link files keep loading as two-link scenarios,
/// unchanged; the three-link keys are rejected in a two-link file naming the key.
#[test]
fn length_mismatches_and_foreign_keys_are_named() {
    let e = error_of(&WITH.replacen(
        "initial_q_deg = [30.0, 100.0, -60.0]",
        "initial_q_deg = [30.0, 100.0]",
        1,
    ));
    assert!(
        e.contains("master.initial_q_deg") && e.contains("needs 3") && e.contains("got 2"),
        "{e}"
    );
    let e = error_of(&WITH.replacen("kmv = [10.0, 10.0, 10.0]", "kmv = [10.0, 10.0]", 1));
    assert!(
        e.contains("controller.gains.kmv") && e.contains("got 2"),
        "{e}"
    );
    let e = error_of(&WITH.replacen("coulomb = [0.49, 0.49, 0.049]", "coulomb = [0.49]", 1));
    assert!(
        e.contains("master.friction.coulomb") && e.contains("got 1"),
        "{e}"
    );
    let e = error_of(&WITH.replacen(
        "    { mass = 1.0, length = 0.3, com = 0.15, inertia = 0.0075 },\n",
        "",
        1,
    ));
    assert!(
        e.contains("master.arm.links") && e.contains("2 links"),
        "{e}"
    );
    let e = error_of(&WITH.replacen(
        "rotation = { damping = 0.5,",
        "rotation = { bogus = 1.0, damping = 0.5,",
        1,
    ));
    assert!(e.contains("bogus"), "{e}");
    let e = error_of(&WITH.replacen(
        "kmv = [10.0, 10.0, 10.0]",
        "kmv = [[10.0, 0.0, 0.0], [0.0, 10.0, 0.0]]",
        1,
    ));
    assert!(
        e.contains("controller.gains.kmv") && e.contains("got 2 rows"),
        "{e}"
    );
    // A full matrix is accepted.
    let full = three(&WITH.replacen(
        "kmv = [10.0, 10.0, 10.0]",
        "kmv = [[10.0, 0.0, 0.0], [0.0, 10.0, 0.0], [0.0, 0.0, 10.0]]",
        1,
    ));
    assert_eq!(full.controller.gains.kmv, Matrix3::identity() * 10.0);
    // Two-link files: the same scenario as the two-link loader's.
    let paper = include_str!("../../scenarios/paper.toml");
    assert_eq!(parse(paper, FamilyName).unwrap(), "two_link");
    // The two-link keys are the N = 2 spelling of the link list: the paper's arms as point
    // masses at the link ends give the same arms (the same numbers, no arithmetic between).
    let spelled = Scenario::<2, TwoLink>::parse(paper).unwrap();
    let links = paper.replacen(
        "[master.true]\nm1 = 2.3\nm2 = 2.3\nl1 = 0.5\nl2 = 0.5",
        "[master.arm]\nlinks = [\n    { mass = 2.3, length = 0.5, com = 0.5, inertia = 0.0 },\n    \
             { mass = 2.3, length = 0.5, com = 0.5, inertia = 0.0 },\n]",
        1,
    );
    assert_ne!(links, paper, "paper.toml spells [master.true] as expected");
    let listed = Scenario::<2, TwoLink>::parse(&links).unwrap();
    assert_eq!(listed.plant, spelled.plant);
    assert_eq!(listed.controller, spelled.controller);
    // A two-link list that is not point masses is refused naming the link's key.
    let e = error_of(&links.replacen(
        "com = 0.5, inertia = 0.0 },\n    ",
        "com = 0.25, inertia = 0.0 },\n    ",
        1,
    ));
    assert!(
        e.contains("master.arm.links[0].com") && e.contains("point masses"),
        "{e}"
    );
    // A three-link file read as a two-link scenario names the family.
    let e = Scenario::<2, TwoLink>::parse(WITH).unwrap_err();
    assert!(e.contains("three_link") || e.contains("3 links"), "{e}");
    let e = error_of(&paper.replacen(
        "stiffness = 243.0",
        "stiffness = 243.0\nrotation = { damping = 1.0, stiffness = 1.0 }",
        1,
    ));
    assert!(e.contains("rotation"), "{e}");
    // Sampled mode runs too: 50 ms at 1 ms periods, recorded every 1 ms from the start pose.
    let mut s = three(WITH);
    s.settings.mode = teleop_sim::closed_loop::Mode::Sampled;
    s.settings.duration = 0.05;
    let t = run_three_link(&s, &mut |_| {}).unwrap();
    assert_eq!(t.samples.len(), 51);
    assert_eq!(t.samples[0].master.q, s.plant.master.initial_q);
}
