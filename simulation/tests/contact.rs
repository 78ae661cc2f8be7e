//! Contact teleoperation on the analytic plant with a compliant (penalty) wall.
//!
//! The operator's force ramps to 40 N along +x, holds, and releases; the slave meets a wall
//! 0.1 m away. Static prediction for a transparent system (xm = xs, fh = fe): the hand spring
//! and the wall share the push, f = (40 N − kh·0.1 m)/(1 + kh/k_wall) = 15.7/(1 + 243/5000)
//! = 14.97 N.

use teleop_sim::closed_loop::Trajectory;
use teleop_sim::family::TwoLink;
use teleop_sim::run::run_analytic;
use teleop_sim::scenario::Scenario;

fn run(text: &str) -> Trajectory<2> {
    run_analytic(&Scenario::<2, TwoLink>::parse(text).unwrap(), &mut |_| {}).unwrap()
}

fn hold(t: &Trajectory<2>) -> impl Iterator<Item = &teleop_sim::closed_loop::Sample<2>> {
    // Contact is established by 3 s; the operator holds until 7 s.
    t.samples.iter().filter(|s| (4.0..=7.0).contains(&s.time))
}

#[test]
fn with_observer_the_operator_feels_the_contact_force() {
    let t = run(include_str!("../../scenarios/contact-compliant.toml"));
    let predicted = 15.7 / (1.0 + 243.0 / 5000.0);
    let mut worst_track: f64 = 0.0;
    for s in hold(&t) {
        assert!(s.contact.penetration > 0.0, "in contact at t = {}", s.time);
        // The contact force on the slave is −fe, along the wall normal (−x).
        assert!((s.contact.force.x + s.slave.force.x).abs() < 1e-9);
        worst_track = worst_track.max((s.master.force.x - s.slave.force.x).abs());
        // |Δx| of a few mm changes the hand spring force by kh·|Δx| ≈ 0.7 N per 3 mm: within
        // 10 % of the transparent prediction.
        assert!(
            (s.slave.force.x - predicted).abs() < 0.1 * predicted,
            "t = {}",
            s.time
        );
    }
    eprintln!(
        "compliant hold: max |fh − fe| = {worst_track:.3} N (predicted contact {predicted:.2} N)"
    );
    // Transparency during the hold: |fh − fe| below 5 % of the contact force.
    assert!(
        worst_track < 0.05 * predicted,
        "max |fh − fe| in hold = {worst_track}"
    );
    // After the release the slave leaves the wall.
    assert_eq!(t.samples.last().unwrap().contact.penetration, 0.0);
}

#[test]
fn without_observer_transparency_is_lost_in_contact() {
    let t = run(include_str!(
        "../../scenarios/contact-compliant-no-dob.toml"
    ));
    let worst_dx = hold(&t).map(|s| s.dx.x.abs()).fold(0.0, f64::max);
    let worst_df = hold(&t)
        .map(|s| (s.master.force.x - s.slave.force.x).abs())
        .fold(0.0, f64::max);
    eprintln!("no observer: max |Δx| = {worst_dx:.4} m, max |Δf| = {worst_df:.3} N in the hold");
    // Friction and model errors are uncompensated: centimetres of position error and a force
    // error of newtons, an order of magnitude above the observer-based controller.
    assert!(worst_dx > 0.02, "max |Δx| in hold = {worst_dx}");
    assert!(worst_df > 1.0, "max |Δf| in hold = {worst_df}");
}
