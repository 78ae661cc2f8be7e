//! The three-link scenarios in sampled mode on both plants: `scenarios/three-link-sampled.toml`
//! (free motion against a spring–damper environment) on the analytic plant and on rapier, and
//! `scenarios/three-link-contact-rigid.toml` (a push into rapier's rigid wall): the plants'
//! agreement, the decay of Δx against the theorem's rate, the observer's effect, the contact
//! force a transparent loop shares, and the theorem report of the φ observer gains.

use teleop_core::TheoremReport;
use teleop_sim::closed_loop::{NativeSampled, NominalModels, Sample, Trajectory, run_sampled};
use teleop_sim::family::ThreeLink;
use teleop_sim::plant::Plant;
use teleop_sim::scenario::Scenario;
use teleop_sim::summary::{RunIdentity, Summary};

const SAMPLED: &str = include_str!("../scenarios/three-link-sampled.toml");
const SAMPLED_NO_DOB: &str = include_str!("../scenarios/three-link-sampled-no-dob.toml");
const CONTACT: &str = include_str!("../scenarios/three-link-contact-rigid.toml");
const CONTACT_NO_DOB: &str = include_str!("../scenarios/three-link-contact-rigid-no-dob.toml");

fn three(text: &str) -> Scenario<3, ThreeLink> {
    Scenario::<3, ThreeLink>::parse(text).unwrap()
}

/// `text` with the plant, the rapier substeps and the duration replaced.
fn variant(text: &str, plant: &str, substeps: usize, duration: f64) -> Scenario<3, ThreeLink> {
    let t = text
        .replacen("plant = \"analytic\"", &format!("plant = \"{plant}\""), 1)
        .replacen("plant = \"rapier\"", &format!("plant = \"{plant}\""), 1)
        .replacen("substeps = 4", &format!("substeps = {substeps}"), 1)
        .replacen("duration = 10.0", &format!("duration = {duration:?}"), 1);
    three(&t)
}

fn run(s: &Scenario<3, ThreeLink>) -> Trajectory<3> {
    let nominal = NominalModels {
        master: s.controller.master,
        slave: s.controller.slave,
    };
    let mut c = NativeSampled::new(teleop_core::DobController::new(s.controller).unwrap());
    let mut plant: Box<dyn Plant<3>> = match s.file.simulation.plant {
        teleop_sim::scenario::PlantKind::Analytic => Box::new(s.analytic_plant().unwrap()),
        teleop_sim::scenario::PlantKind::Rapier => Box::new(
            plant_rapier::RapierPlant::<3, ThreeLink>::new(
                &s.plant,
                plant_rapier::RapierSettings::from(&s.file.rapier),
            )
            .unwrap(),
        ),
    };
    run_sampled::<3, ThreeLink, _, _>(plant.as_mut(), &mut c, &nominal, &s.settings, &mut |_| {})
        .unwrap()
}

fn summary(s: &Scenario<3, ThreeLink>, t: &Trajectory<3>) -> Summary<3> {
    let report = TheoremReport::new(&s.controller.gains);
    Summary::from_run(t, &RunIdentity::of(s), &report, 0.0).unwrap()
}

/// max over the samples of |a − b| on the master's and the slave's task-space positions.
fn max_position_gap(a: &Trajectory<3>, b: &Trajectory<3>) -> f64 {
    assert_eq!(a.samples.len(), b.samples.len());
    a.samples
        .iter()
        .zip(&b.samples)
        .map(|(sa, sb)| {
            (sa.master.x - sb.master.x)
                .abs()
                .max()
                .max((sa.slave.x - sb.slave.x).abs().max())
        })
        .fold(0.0, f64::max)
}

/// The two plants agree over the first 2 s (the initial 5° mismatch and the 10 N push at
/// 0.5 s both act in that window) within 1e-3 (m on x, y; rad on φ), 2.5 % of the push's
/// ≈ 4 cm motion (10 N over the hand's 243 N/m in series with the loop). Not first order in
/// rapier's step: the gap is set in the first periods by a difference of the two plants in
/// the closed loop that does not shrink with the step (1.02e-5, 1.14e-5, 1.20e-5 at
/// 0.05 s for 4, 8, 16 substeps, while the W-method and RK4 at 1e-5 s agree within 4e-9;
/// docs/src/theory/three-links.md), then carried by the loop. Below 4 substeps
/// (0.5 ms) rapier's explicit dampers are unstable (the gap reaches 2.7e-2 at 0.2 s).
#[test]
fn three_link_sampled_plants_agree_over_the_push() {
    let analytic = run(&variant(SAMPLED, "analytic", 4, 2.0));
    let gap = |n| max_position_gap(&analytic, &run(&variant(SAMPLED, "rapier", n, 2.0)));
    let (coarse, fine) = (gap(4), gap(8));
    eprintln!("max |x_analytic − x_rapier|: {coarse:.3e} at 0.25 ms, {fine:.3e} at 0.125 ms");
    assert!(coarse < 1e-3 && fine < 1e-3, "{coarse} {fine}");
    // The residual is not rapier's integration error: halving the step leaves it within 10 %.
    assert!((coarse - fine).abs() < 0.1 * coarse, "{coarse} vs {fine}");
}

/// The summary metrics docs/src/theory/three-links.md reports for the two plants agree: the decay rate of ‖Δx‖ and
/// the post-settling position errors. Both plants run the same controller and the gap of
/// their trajectories is below 1e-3 (test above), so the decay rates differ by far less than
/// 5 % and the post-settling errors (≈ 1e-3, set by the friction residual the observers
/// leave) by less than 20 %. The decay is at least the theorem's guaranteed rate
/// `κ2/κ1 = 0.3 1/s` (Remark 4; `κ1 = 30`, `κ2 = 9` as for `three-link.toml`).
#[test]
fn three_link_sampled_plants_agree_on_decay_and_errors() {
    let sa = variant(SAMPLED, "analytic", 4, 10.0);
    let sr = variant(SAMPLED, "rapier", 4, 10.0);
    let (a, r) = (summary(&sa, &run(&sa)), summary(&sr, &run(&sr)));
    let (da, dr) = (a.decay.unwrap(), r.decay.unwrap());
    eprintln!(
        "decay {:.3} (analytic) vs {:.3} 1/s (rapier)",
        da.rate, dr.rate
    );
    assert!(da.rate >= 0.3 && dr.rate >= 0.3);
    assert!((da.rate - dr.rate).abs() < 0.05 * da.rate);
    for i in 0..3 {
        let ea = a.position_error.axis(i).max_abs_after_settle.unwrap();
        let er = r.position_error.axis(i).max_abs_after_settle.unwrap();
        eprintln!("axis {}: max |Δx| after 5 s {ea:.3e} vs {er:.3e}", i + 1);
        assert!((ea - er).abs() < 0.2 * ea, "axis {}", i + 1);
    }
}

/// Without the observers the friction (static 3.5 N·m on the shoulder and elbow, 0.35 N·m on
/// the wrist) and the model errors stay unrejected, so after settling the position error is
/// larger on every axis. The margin, a factor 5, is below what the observer buys here
/// (measured 9, 29 and 110 on x, y, φ) and above what a different transient alone gives (same
/// gains, same push).
#[test]
fn three_link_sampled_observer_reduces_the_position_error() {
    let with = three(SAMPLED);
    let without = three(SAMPLED_NO_DOB);
    let a = summary(&with, &run(&with));
    let b = summary(&without, &run(&without));
    for i in 0..3 {
        let ea = a.position_error.axis(i).max_abs_after_settle.unwrap();
        let eb = b.position_error.axis(i).max_abs_after_settle.unwrap();
        eprintln!("axis {}: {ea:.3e} with, {eb:.3e} without", i + 1);
        assert!(5.0 * ea < eb, "axis {}: {ea} vs {eb}", i + 1);
    }
}

fn hold(t: &Trajectory<3>) -> impl Iterator<Item = &Sample<3>> {
    t.samples.iter().filter(|s| (4.0..=7.0).contains(&s.time))
}

/// The push into the rigid wall. The hand feels `fh = 40 − kh (0.1 + δ)` (`kh = 243 N/m`, δ the
/// wall's penetration) and a transparent loop makes the contact force equal to it:
/// `f = (40 − 243·0.1)/(1 + 243/k_wall)` with `k_wall = f/δ` of rapier's contact, read from the
/// run's own penetration (a second measurement: 243/k_wall is ≈ 0.5 %, so even a crude k_wall
/// moves the prediction little). Tolerances as for two links (`rigid_contact.rs`): a
/// position error of a few mm moves the hand spring force by kh·|Δx|, 10 %; the 20 Hz filters
/// lag the contact's transients, so |fh − fe| within 10 % of the force.
#[test]
fn three_link_operator_force_tracks_the_rigid_contact_force() {
    let t = run(&three(CONTACT));
    let (mut worst, mut mean, mut pen, mut n) = (0.0f64, 0.0, 0.0, 0.0);
    for s in hold(&t) {
        // rapier's contact impulses give −fe along the normal, no torque on φ.
        assert!(s.contact.force.x < 0.0, "in contact at t = {}", s.time);
        assert!((s.contact.force.x + s.slave.force.x).abs() < 1e-9);
        assert_eq!(
            s.slave.force.z, 0.0,
            "a point contact exerts no torque on φ"
        );
        worst = worst.max((s.master.force.x - s.slave.force.x).abs());
        mean += s.slave.force.x;
        pen += s.contact.penetration;
        n += 1.0;
    }
    let (mean, pen) = (mean / n, pen / n);
    let k_wall = mean / pen;
    let predicted = (40.0 - 243.0 * 0.1) / (1.0 + 243.0 / k_wall);
    eprintln!(
        "hold: contact {mean:.3} N, predicted {predicted:.3} N (k_wall {k_wall:.3e} N/m), \
         max |fh − fe| {worst:.3} N"
    );
    assert!((mean - predicted).abs() < 0.1 * predicted);
    assert!(worst < 0.1 * predicted, "max |fh − fe| = {worst}");
    assert_eq!(t.samples.last().unwrap().contact.force.x, 0.0, "released");
}

/// In contact the observers keep master and slave together: without them the master lags
/// the slave held by the wall (friction and model errors unrejected), by more than 5 times
/// the position error with them on x and φ during the hold.
#[test]
fn three_link_contact_observer_keeps_master_and_slave_together() {
    let with = run(&three(CONTACT));
    let without = run(&three(CONTACT_NO_DOB));
    for i in [0, 2] {
        let worst = |t: &Trajectory<3>| hold(t).map(|s| s.dx[i].abs()).fold(0.0, f64::max);
        let (a, b) = (worst(&with), worst(&without));
        eprintln!(
            "axis {}: max |Δx| in hold {a:.3e} with, {b:.3e} without",
            i + 1
        );
        assert!(5.0 * a < b, "axis {}: {a} vs {b}", i + 1);
    }
}

/// The contact file's observer gains are 5 1/s on φ: `κ1 = max(1, λmax(Kp + γ Kv)) = 30`,
/// `κ2 = min(Kv − γ, γ Kp, Lm, Ls) = min(9, 20, 5, 5) = 5`, so `κ2/κ1 = 1/6` (by hand, as in
/// `three_link_scenario.rs`); the conditions of Theorems 1–2 hold.
#[test]
fn three_link_contact_theorem_report_is_derived_by_hand() {
    let s = three(CONTACT);
    let r = TheoremReport::new(&s.controller.gains);
    assert!((r.kappa1.unwrap() - 30.0).abs() < 1e-12);
    assert!((r.kappa2.unwrap() - 5.0).abs() < 1e-12);
    assert!(r.all_hold());
}
