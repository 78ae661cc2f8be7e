//! The closed-loop paper scenario on the analytic and the rapier plant.
//!
//! Both run the same sampled loop (1 kHz controller, 20 Hz measurement filters, plant step
//! 1e-4 s) with the native controller; only the plant differs. rapier's integrator is first
//! order (its open-loop error at 1e-4 s is ≈ 1e-2 rad after 2 s of free swinging, see
//! plant-rapier's tests), but in closed loop the controller holds both arms near the tracking
//! manifold, so the plants' trajectories stay close.

use teleop_sim::analytic_plant::AnalyticPlant;
use teleop_sim::closed_loop::{NativeSampled, Trajectory, run_sampled};
use teleop_sim::family::TwoLink;
use teleop_sim::plant::Plant;
use teleop_sim::run::{native_controller, nominal_models};
use teleop_sim::scenario::Scenario;

const PAPER: &str = include_str!("../scenarios/paper.toml");
const NO_DOB: &str = include_str!("../scenarios/paper-no-dob.toml");

fn sampled(text: &str, plant: &str) -> Scenario<2, TwoLink> {
    let t = text
        .replace("mode = \"continuous\"", "mode = \"sampled\"")
        .replace("plant = \"analytic\"", &format!("plant = \"{plant}\""))
        .replace(
            "[controller.filters]",
            "[controller.filters]\nacceleration_hz = 20.0\nforce_hz = 20.0\n",
        );
    Scenario::<2, TwoLink>::parse(&t).unwrap()
}

fn run(s: &Scenario<2, TwoLink>, plant: &mut dyn Plant<2>) -> Trajectory<2> {
    let mut c = NativeSampled::new(native_controller(s).unwrap());
    run_sampled::<2, TwoLink, _, _>(plant, &mut c, &nominal_models(s), &s.settings, &mut |_| {})
        .unwrap()
}

fn both(text: &str) -> (Trajectory<2>, Trajectory<2>) {
    let a = sampled(text, "analytic");
    let r = sampled(text, "rapier");
    let ta = run(&a, &mut AnalyticPlant::new(&a.plant).unwrap());
    let tr = run(
        &r,
        &mut plant_rapier::RapierPlant::from_scenario(&r).unwrap(),
    );
    (ta, tr)
}

fn max_after(
    t: &Trajectory<2>,
    t0: f64,
    f: impl Fn(&teleop_sim::closed_loop::Sample<2>) -> f64,
) -> f64 {
    t.samples
        .iter()
        .filter(|s| s.time >= t0)
        .map(|s| f(s).abs())
        .fold(0.0, f64::max)
}

#[test]
fn paper_scenario_tracking_agrees_between_plants() {
    let (a, r) = both(PAPER);
    assert_eq!(a.samples.len(), r.samples.len());
    let (mut dx, mut df, mut df_start) = (0.0f64, 0.0f64, 0.0f64);
    for (sa, sr) in a.samples.iter().zip(&r.samples) {
        dx = dx.max((sa.dx - sr.dx).abs().max());
        let e = (sa.df - sr.df).abs().max();
        if sa.time < 0.2 {
            df_start = df_start.max(e);
        } else {
            df = df.max(e);
        }
    }
    eprintln!(
        "max |Δx_analytic − Δx_rapier| = {dx:.3e} m; max |Δf_a − Δf_r| = {df_start:.3e} N \
         before 0.2 s, {df:.3e} N after"
    );
    // Documented tolerances. Position: 1 mm, 0.2 % of the initial 0.55 m error.
    assert!(dx < 1e-3, "position-error curves differ by {dx} m");
    // Force: the measured fh contains −mh x''m. rapier reports x'' realised over the step,
    // the analytic plant the end-of-step value; they differ by ≈ jerk·dt/2, large only while
    // the commands jump in the first controller periods (mh = 11.6 kg turns 0.1 m/s² into
    // 1.2 N) and until the jerk has decayed (25 filter time constants of 8 ms: 0.2 s).
    // After that the curves must agree to 0.1 N.
    assert!(df < 0.1, "force-error curves differ by {df} N after 0.2 s");
    assert!(
        df_start < 2.0,
        "force-error curves differ by {df_start} N in the first 0.2 s"
    );
    // The observer's conclusion holds on rapier: |Δx| < 5 mm after 5 s.
    for axis in 0..2 {
        assert!(max_after(&r, 5.0, |s| s.dx[axis]) < 5e-3);
    }
}

#[test]
fn without_observer_rapier_shows_the_same_constant_offset() {
    let (a, r) = both(&NO_DOB.replace("duration = 10.0", "duration = 6.0"));
    for axis in 0..2 {
        let oa = a.samples.last().unwrap().dx[axis];
        let or = r.samples.last().unwrap().dx[axis];
        eprintln!("axis {axis}: offset analytic {oa:.4} m, rapier {or:.4} m");
        assert!(or.abs() > 0.02, "rapier offset {or}");
        assert!((oa - or).abs() < 0.2 * oa.abs(), "offsets {oa} vs {or}");
    }
}
