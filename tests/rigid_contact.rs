//! Teleoperation into a rigid wall collider on the rapier plant.
//!
//! The operator pushes the master with 40 N along +x; the slave meets a rigid wall 0.1 m away.
//! rapier's contact (60 Hz, damping ratio 10) has an effective stiffness
//! k = m_eff (2π·60 Hz)² ≈ 2.1e5 N/m at this pose (plant-rapier's tests), so a transparent
//! system shares the push as f = (40 − 243·0.1)/(1 + 243/2.1e5) ≈ 15.68 N.

use teleop_sim::closed_loop::{NativeSampled, Sample, Trajectory, run_sampled};
use teleop_sim::family::TwoLink;
use teleop_sim::run::{native_controller, nominal_models};
use teleop_sim::scenario::Scenario;

fn run(text: &str) -> Trajectory<2> {
    let s = Scenario::<2, TwoLink>::parse(text).unwrap();
    let mut plant = plant_rapier::RapierPlant::from_scenario(&s).unwrap();
    let mut c = NativeSampled::new(native_controller(&s).unwrap());
    run_sampled::<2, TwoLink, _, _>(
        &mut plant,
        &mut c,
        &nominal_models(&s),
        &s.settings,
        &mut |_| {},
    )
    .unwrap()
}

fn hold(t: &Trajectory<2>) -> impl Iterator<Item = &Sample<2>> {
    t.samples.iter().filter(|s| (4.0..=7.0).contains(&s.time))
}

#[test]
fn operator_force_tracks_the_rigid_contact_force_after_settling() {
    let t = run(include_str!("../scenarios/contact-rigid.toml"));
    let predicted = 15.7 / (1.0 + 243.0 / 2.1e5);
    let mut worst: f64 = 0.0;
    let mut mean_contact = 0.0;
    let mut n = 0.0;
    for s in hold(&t) {
        // The contact force is read from rapier's contact impulses: −fe, along the normal.
        assert!(s.contact.force.x < 0.0, "in contact at t = {}", s.time);
        assert!((s.contact.force.x + s.slave.force.x).abs() < 1e-9);
        worst = worst.max((s.master.force.x - s.slave.force.x).abs());
        mean_contact += s.slave.force.x;
        n += 1.0;
    }
    mean_contact /= n;
    eprintln!(
        "hold: mean contact force {mean_contact:.3} N (predicted {predicted:.3}), max |fh − fe| = {worst:.3} N"
    );
    // The position error of a few mm moves the hand spring force by kh·|Δx|: 10 %.
    assert!((mean_contact - predicted).abs() < 0.1 * predicted);
    // Transparency in contact: |fh − fe| within 10 % of the contact force (the sampled
    // loop's 20 Hz filters lag the stiff contact's force transients).
    assert!(worst < 0.1 * predicted, "max |fh − fe| = {worst}");
    // Released: out of contact at the end.
    assert_eq!(t.samples.last().unwrap().contact.force.x, 0.0);
}

#[test]
fn without_observer_the_master_lags_the_wall_contact() {
    let t = run(include_str!("../scenarios/contact-rigid-no-dob.toml"));
    let worst_dx = hold(&t).map(|s| s.dx.x.abs()).fold(0.0, f64::max);
    eprintln!("no observer: max |Δx| in hold = {worst_dx:.4} m");
    assert!(worst_dx > 0.02);
}
