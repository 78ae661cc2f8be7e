//! The exact coupling of the co-simulation master (the acceleration–force loop solved at every
//! communication point from the components' feedthrough derivatives, the commands then held)
//! on native components — the controller and two analytic sites — approaches continuous mode
//! (the loop solved at every RK4 stage, nothing held) at first order in the period: a
//! zero-order hold of a smooth command has a local error O(h²), a global one O(h).

use teleop_sim::closed_loop::{NativeSampled, Trajectory, run_continuous};
use teleop_sim::cosim::{Components, CosimSettings, Coupling, NativeSite, run};
use teleop_sim::family::TwoLink;
use teleop_sim::plant::Side;
use teleop_sim::run::{native_controller, nominal_models};
use teleop_sim::scenario::Scenario;

const PAPER: &str = include_str!("../../scenarios/paper.toml");

fn paper(duration: f64) -> Scenario<2, TwoLink> {
    let text = PAPER.replace("duration = 10.0", &format!("duration = {duration}"));
    Scenario::<2, TwoLink>::parse(&text).unwrap()
}

/// The exact coupling at period `h` (one site step per period of at most the scenario's
/// RK4 step), recorded every 2 ms (a multiple of each period).
fn exact(s: &Scenario<2, TwoLink>, h: f64) -> (Trajectory<2>, f64) {
    let mut controller = NativeSampled::new(native_controller(s).unwrap());
    let mut master = NativeSite::new(s.analytic_site(Side::Master).unwrap());
    let mut slave = NativeSite::new(s.analytic_site(Side::Slave).unwrap());
    let periods = (s.settings.duration / h).round() as usize;
    let r = run::<2, TwoLink, _, _, _>(
        Components {
            controller: &mut controller,
            master: &mut master,
            slave: &mut slave,
        },
        &nominal_models(s),
        &CosimSettings {
            coupling: Coupling::Exact,
            actuation: s.settings.actuation,
            start_time: 0.0,
            period: h,
            periods,
            record_every: (2e-3 / h).round() as usize,
            divergence_limit: s.settings.divergence_limit,
        },
        &mut |_| {},
    )
    .unwrap();
    (r.trajectory, r.max_loop_residual)
}

#[test]
fn exact_coupling_approaches_continuous_mode_at_first_order() {
    let s = paper(1.0);
    let mut plant = s.analytic_plant().unwrap();
    let reference = run_continuous(
        &mut plant,
        &native_controller(&s).unwrap(),
        &s.settings,
        &mut |_| {},
    )
    .unwrap();
    let mut errors = Vec::new();
    for h in [4e-4, 2e-4, 1e-4] {
        let (t, residual) = exact(&s, h);
        // The continuous run records every millisecond: every second sample.
        let reference: Vec<_> = reference.samples.iter().step_by(2).collect();
        assert_eq!(t.samples.len(), 501);
        assert_eq!(t.samples.len(), reference.len());
        // The loop is affine in the commands: the solve is exact up to round-off of forces
        // of order 10 N (a few ulps times the loop matrix's condition).
        assert!(residual < 1e-9, "h = {h}: loop residual {residual:e}");
        let e = t
            .samples
            .iter()
            .zip(&reference)
            .map(|(a, b)| {
                assert!((a.time - b.time).abs() < 1e-9);
                (a.master.x - b.master.x)
                    .norm()
                    .max((a.slave.x - b.slave.x).norm())
            })
            .fold(0.0, f64::max);
        eprintln!("exact coupling, h = {h:e} s: max |x - x_continuous| over 1 s = {e:.3e} m");
        errors.push(e);
    }
    for w in errors.windows(2) {
        let order = (w[0] / w[1]).log2();
        // First order: halving h halves the error (0.8..1.2 leaves room for the O(h²) part
        // and the RK4 error of both runs, 1e-4 s steps, far below these differences).
        assert!(
            (0.8..1.2).contains(&order),
            "fitted order {order}: {errors:?}"
        );
    }
}

/// The sampled coupling on two native sites is the sampled loop on the analytic plant (which
/// `run_sampled` runs through [`teleop_sim::cosim::PlantSites`]), bit for bit.
#[test]
fn sampled_coupling_on_sites_equals_the_sampled_loop_on_the_plant() {
    let text = PAPER
        .replace("duration = 10.0", "duration = 1.0")
        .replace("mode = \"continuous\"", "mode = \"sampled\"")
        .replace(
            "[controller.filters]",
            "[controller.filters]\nacceleration_hz = 10.0\nforce_hz = 10.0\nform = \"zoh_state\"\n",
        );
    let s = Scenario::<2, TwoLink>::parse(&text).unwrap();
    let mut plant = s.analytic_plant().unwrap();
    let mut c = NativeSampled::new(native_controller(&s).unwrap());
    let a = teleop_sim::closed_loop::run_sampled::<2, TwoLink, _, _>(
        &mut plant,
        &mut c,
        &nominal_models(&s),
        &s.settings,
        &mut |_| {},
    )
    .unwrap();
    let mut controller = NativeSampled::new(native_controller(&s).unwrap());
    let mut master = NativeSite::new(s.analytic_site(Side::Master).unwrap());
    let mut slave = NativeSite::new(s.analytic_site(Side::Slave).unwrap());
    let b = run::<2, TwoLink, _, _, _>(
        Components {
            controller: &mut controller,
            master: &mut master,
            slave: &mut slave,
        },
        &nominal_models(&s),
        &CosimSettings {
            coupling: Coupling::Sampled,
            actuation: s.settings.actuation,
            start_time: 0.0,
            period: 1e-3,
            periods: 1000,
            record_every: 1,
            divergence_limit: 1e6,
        },
        &mut |_| {},
    )
    .unwrap()
    .trajectory;
    // The analytic plant steps its arms as the sites do: the same bits.
    assert_eq!(a.samples.len(), b.samples.len());
    for (x, y) in a.samples.iter().zip(&b.samples) {
        assert!(
            x.values()
                .iter()
                .zip(y.values())
                .all(|(u, v)| u.to_bits() == v.to_bits()),
            "t = {}",
            x.time
        );
    }
}
