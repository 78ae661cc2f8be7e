//! Sampled mode for arms of three links in the task space `(x, y, φ)`: the native
//! `DobController<3, PlanarArm<3>, PlanarArm<3>>` on `AnalyticPlant<3, ThreeLink>`
//! through `run_sampled` (the co-simulation master's sampled coupling over the plant's two
//! sites), against the continuous loop; and the co-simulation master's couplings on the
//! three-link analytic sites. Against continuous mode both couplings converge at first order
//! once the continuous loop starts its filters where they do (`run_continuous_from` with
//! `sampled_initial_state` or `coupled_initial_state`; issue 10).
//!
//! The arms are those of `three_link_loop.rs` (the paper's kind: links of 0.5, 0.5, 0.3 m,
//! uniform rods, nominal errors of 5–25 %, Stribeck friction on every joint, the paper's hand
//! and environment on `x, y` and rotational spring–dampers on `φ`), with the acceleration
//! terms off: with them on, those arms diverge in continuous mode (being fixed elsewhere).

use teleop_core::{
    ControllerConfig, DobController, FilterCutoffs, FilterForm, PlanarArm, Switches,
};
use teleop_sim::analytic_plant::AnalyticPlant;
use teleop_sim::analytic_site::AnalyticSite;
use teleop_sim::closed_loop::{
    Actuation, LoopSettings, Mode, NativeSampled, NominalModels, Trajectory, coupled_initial_state,
    run_continuous, run_continuous_from, run_sampled, sampled_initial_state,
};
use teleop_sim::cosim::{Components, CosimSettings, Coupling, NativeSite, run};
use teleop_sim::family::ThreeLink;
use teleop_sim::integrator::Integrator;
use teleop_sim::plant::{PlantSpec, Side};
use teleop_sim::site::SiteSpec;

#[path = "support/three_link_arms.rs"]
mod arms;
use arms::{FRICTION, MASTER_Q_DEG, gains3, nominal, plant};

/// The plant and the nominal arms: both arms start in the same pose (`Δx = 0`; the links
/// have the same lengths), so the commands at the start are moderate and the filters'
/// initialization (at the first measurements) is no large transient; the arms then move under
/// gravity against the nominal models' errors (5–25 %).
fn three_link() -> (PlantSpec<3, ThreeLink>, NominalModels<3, PlanarArm<3>>) {
    (plant(MASTER_Q_DEG, MASTER_Q_DEG, FRICTION), nominal())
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
    run_sampled::<3, ThreeLink, _, _>(&mut plant, &mut c, &nominal, &settings, &mut |_| {}).unwrap()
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
fn sites() -> [NativeSite<AnalyticSite<3, ThreeLink>, 3>; 2] {
    let (spec, _) = three_link();
    [Side::Master, Side::Slave].map(|side| {
        NativeSite::new(
            AnalyticSite::new(&SiteSpec::of(&spec, side), Integrator::Rk4, 1e-4).unwrap(),
        )
    })
}

/// The co-simulation run over `duration`, recorded every `record_every` periods.
fn cosim(
    coupling: Coupling,
    period: f64,
    duration: f64,
    record_every: usize,
) -> (Trajectory<3>, f64) {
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
        record_every,
        divergence_limit: 1e6,
    };
    let r = run::<3, ThreeLink, _, _, _>(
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
    let (t, residual) = cosim(Coupling::Exact, 1e-3, 0.05, 1);
    eprintln!("exact coupling, three links: loop residual {residual:e}");
    assert_eq!(t.samples.len(), 51);
    assert!(residual < 1e-9, "{residual:e}");
}

/// How the continuous loop's controller starts (its filters' initial state).
#[derive(Clone, Copy)]
enum Start {
    /// `run_continuous`'s own: the readings under the command of zero filtered signals.
    Default,
    /// A sampled controller's: the readings under zero command (`sampled_initial_state`).
    Sampled,
    /// The exact coupling's: the loop's fixed point (`coupled_initial_state`).
    Coupled,
}

/// Continuous mode, RK4 at 1e-4 s, recorded every 2 ms, from `start`. Its own error (against
/// 5e-5 s: 5e-7 m measured) is far below the couplings' `C h` at `h ≥ 0.5 ms` (≥ 2e-4 m).
fn continuous(start: Start) -> Trajectory<3> {
    let (spec, _) = three_link();
    let mut plant = AnalyticPlant::new(&spec).unwrap();
    let c = controller(filters());
    let settings = LoopSettings {
        mode: Mode::Continuous,
        duration: DURATION,
        step: 1e-4,
        controller_period: 1e-3,
        output_interval: 2e-3,
        actuation: Actuation::Cartesian,
        divergence_limit: 1e6,
        integrator: Integrator::Rk4,
    };
    let initial = match start {
        Start::Default => return run_continuous(&mut plant, &c, &settings, &mut |_| {}).unwrap(),
        Start::Sampled => sampled_initial_state(&plant),
        Start::Coupled => coupled_initial_state(&plant, &c, Actuation::Cartesian).unwrap(),
    };
    run_continuous_from(&mut plant, &c, &initial, &settings, &mut |_| {}).unwrap()
}

/// `e(h) = max |x_h − x_continuous|` for `h` = 2, 1, 0.5 ms, and the order check: a
/// first-order coupling has `e(h) = C h + O(h²)`, so `e(2h)/e(h) = 2 + O(h)`; against the
/// loop's time scale of ≈ 50 ms (20 Hz filters, `Kv = 10 1/s`) the `O(h)` term is a few tenths
/// at `h ≤ 1 ms`, so each ratio must lie in [1.6, 2.6] (zeroth order gives ≈ 1, second ≈ 4).
fn assert_first_order(what: &str, errors: [f64; 3]) {
    eprintln!("{what}: e(2, 1, 0.5 ms) = {errors:?}");
    for w in errors.windows(2) {
        let ratio = w[0] / w[1];
        assert!(
            (1.6..=2.6).contains(&ratio),
            "{what}: ratio {ratio}, {errors:?}"
        );
    }
}

const PERIODS: [f64; 3] = [2e-3, 1e-3, 5e-4];

/// Issue 10, "filter initial state mismatch": sampled mode differed from continuous mode by
/// ≈ 7e-3 (the master's `φ`) whatever the period, because the two start their filters from
/// different readings (a sampled controller at the readings under zero command, continuous
/// mode under its first command): an `O(1)` difference of initial conditions, not of the
/// dynamics. Started alike (`run_continuous_from` with `sampled_initial_state`), sampled mode
/// (through the co-simulation master on the plant's sites) converges at first order; from
/// `run_continuous`'s own start the difference stays (it shrinks by less than a third from 2
/// to 0.5 ms, measured 8.1e-3 → 6.9e-3; the aligned one by 4.4, 2.1e-3 → 4.9e-4), so that
/// start is not what sampled mode tends to.
#[test]
fn filter_initial_state_mismatch_sampled_mode_converges_to_continuous_at_first_order() {
    let aligned = continuous(Start::Sampled);
    let errors = PERIODS.map(|h| max_difference(&sampled(h), &aligned));
    assert_first_order("sampled vs continuous from the sampled start", errors);
    let default = continuous(Start::Default);
    let (first, last) = (
        max_difference(&sampled(PERIODS[0]), &default),
        max_difference(&sampled(PERIODS[2]), &default),
    );
    eprintln!("sampled vs run_continuous's start: {first:e} → {last:e}");
    assert!(first / last < 1.5, "{first:e} → {last:e}");
    assert!(last > 5.0 * errors[2], "{last:e} vs {:e}", errors[2]);
}

/// The same mismatch for the exact coupling (the three-link analytic sites through
/// `NativeSite`), which starts its filters at the loop's fixed point (measured against
/// `run_continuous`: 2.3e-2 → 1.9e-2 from 2 to 0.5 ms): from `coupled_initial_state` the
/// exact coupling converges to continuous mode at first order (the held commands' zero-order
/// hold; measured 4.6e-3, 2.1e-3, 1.0e-3).
#[test]
fn filter_initial_state_mismatch_exact_coupling_converges_to_continuous_at_first_order() {
    let aligned = continuous(Start::Coupled);
    let errors = PERIODS.map(|h| {
        let (t, residual) = cosim(Coupling::Exact, h, DURATION, (2e-3 / h).round() as usize);
        // As in the residual test above: round-off of O(100 N) commands.
        assert!(residual < 1e-9, "{residual:e}");
        max_difference(&t, &aligned)
    });
    assert_first_order(
        "exact coupling vs continuous from the coupled start",
        errors,
    );
}
