//! The FMUs in the project's own loops: sampled mode through the controller FMU equals the
//! native sampled controller, and continuous mode through the FMUs (the exact coupling of the
//! co-simulation master, the loop solved from their directional derivatives) converges to the
//! native continuous mode at first order in the communication step.

#[path = "fmu_support.rs"]
mod support;

use teleop_sim::analytic_plant::AnalyticPlant;
use teleop_sim::closed_loop::{NativeSampled, Trajectory, run_continuous, run_sampled};
use teleop_sim::cosim::Coupling;
use teleop_sim::family::TwoLink;
use teleop_sim::plant::Side;
use teleop_sim::run::{native_controller, nominal_models};
use teleop_sim::scenario::Scenario;
use teleop_system::FmuController;
use teleop_system::system::{SiteFmus, SiteParameters, SystemFmus, SystemParts, run_system};

const PAPER: &str = include_str!("../scenarios/paper.toml");

fn fmu_path() -> std::path::PathBuf {
    support::packaged().clone()
}

/// The paper scenario, sampled at 1 ms with 20 Hz filters (stable,
/// docs/src/theory/sampled-stability.md), `duration` s, with extra `[controller.filters]` keys
/// (none: the sampled default form, `digital` at the controller period; `form = "zoh_state"`).
fn sampled_paper_with(duration: f64, filter_keys: &str) -> Scenario<2, TwoLink> {
    let text = PAPER
        .replace("mode = \"continuous\"", "mode = \"sampled\"")
        .replace("duration = 10.0", &format!("duration = {duration}"))
        .replace(
            "[controller.filters]",
            &format!(
                "[controller.filters]\nacceleration_hz = 20.0\nforce_hz = 20.0\n{filter_keys}\n"
            ),
        );
    Scenario::<2, TwoLink>::parse(&text).unwrap()
}

fn max_abs_difference(a: &Trajectory<2>, b: &Trajectory<2>) -> (f64, &'static str) {
    assert_eq!(a.samples.len(), b.samples.len());
    let mut worst = (0.0, "");
    for (x, y) in a.samples.iter().zip(&b.samples) {
        assert_eq!(x.time, y.time);
        for ((name, u), v) in teleop_sim::record::COLUMNS
            .iter()
            .zip(x.values())
            .zip(y.values())
        {
            let d = (u - v).abs() / u.abs().max(1.0);
            if d > worst.0 {
                worst = (d, name);
            }
        }
    }
    worst
}

#[test]
fn sampled_mode_through_the_fmu_equals_the_native_sampled_controller() {
    // Both filter forms: the FMU's filter.form / filter.samplePeriod come from the scenario.
    for keys in ["", "form = \"zoh_state\""] {
        let s = sampled_paper_with(3.0, keys);
        assert_eq!(
            matches!(
                s.controller.filters.form,
                teleop_core::FilterForm::Digital { .. }
            ),
            keys.is_empty()
        );
        sampled_run_matches(&s);
    }
}

fn sampled_run_matches(s: &Scenario<2, TwoLink>) {
    let s = s.clone();
    let mut plant = AnalyticPlant::new(&s.plant).unwrap();
    let mut native = NativeSampled::new(native_controller(&s).unwrap());
    let reference = run_sampled::<2, TwoLink, _, _>(
        &mut plant,
        &mut native,
        &nominal_models(&s),
        &s.settings,
        &mut |_| {},
    )
    .unwrap();
    let mut plant = AnalyticPlant::new(&s.plant).unwrap();
    let mut fmu = FmuController::from_scenario(fmu_path(), &s).unwrap();
    let through_fmu = run_sampled::<2, TwoLink, _, _>(
        &mut plant,
        &mut fmu,
        &nominal_models(&s),
        &s.settings,
        &mut |_| {},
    )
    .unwrap();
    // The FMU runs the same teleop-core arithmetic on the same inputs: 1e-12 relative (the
    // brief's bound) leaves room only for a different evaluation order.
    let (worst, column) = max_abs_difference(&reference, &through_fmu);
    assert!(
        worst == 0.0,
        "{:?}: max relative difference {worst:e} in {column}",
        s.controller.filters.form
    );
    // The run moved: the master travelled and the observers estimated something.
    let last = reference.samples.last().unwrap();
    assert!(last.master.dhat.norm() > 0.1, "{:?}", last.master.dhat);
    assert_eq!(reference.samples.len(), 3001);
}

/// Continuous mode of the paper scenario, shortened to `duration`, samples every 10 ms, its
/// line `controller = "native"` replaced by `lines`.
fn continuous_paper(duration: f64, lines: &str) -> Scenario<2, TwoLink> {
    let text = PAPER
        .replace("duration = 10.0", &format!("duration = {duration}"))
        .replace("output_interval = 1e-3", "output_interval = 1e-2")
        .replacen("step = 1e-4 ", "step = 5e-5 ", 1)
        .replacen("controller = \"native\"", lines, 1);
    Scenario::<2, TwoLink>::parse(&text).unwrap()
}

/// Largest end-effector position difference (m) of both arms over the samples.
fn position_error(a: &Trajectory<2>, b: &Trajectory<2>) -> f64 {
    assert_eq!(a.samples.len(), b.samples.len());
    a.samples
        .iter()
        .zip(&b.samples)
        .map(|(x, y)| {
            assert!((x.time - y.time).abs() < 1e-9);
            (x.master.x - y.master.x)
                .amax()
                .max((x.slave.x - y.slave.x).amax())
        })
        .fold(0.0, f64::max)
}

/// The site FMUs' parameter values of a scenario (their own mapping, as `teleop run` and
/// `teleop export-ssp` set them).
fn site_parameters(s: &Scenario<2, TwoLink>) -> SiteParameters {
    use modeldesc::Start;
    use teleop_ssp::{Parameter, ParameterValue};
    let side = |side| {
        plant_fmu::start_values(s, side, plant_fmu::Backend::Analytic)
            .unwrap()
            .into_iter()
            .map(|(name, start)| Parameter {
                name,
                value: match start {
                    Start::Real(v) => ParameterValue::Real(v),
                    Start::Integer(v) | Start::Enumeration(v) => ParameterValue::Integer(v),
                    Start::Boolean(v) => ParameterValue::Boolean(v),
                    Start::String(v) => ParameterValue::String(v),
                },
            })
            .collect()
    };
    SiteParameters {
        master: side(Side::Master),
        slave: side(Side::Slave),
    }
}

#[test]
fn the_exact_loop_through_the_fmus_converges_to_continuous_mode_at_first_order() {
    // The exact coupling of the co-simulation master (what `teleop run` runs for
    // `mode = "continuous"` with `controller = "fmu"`): the loop solved at every
    // communication point from the FMUs' directional derivatives, the commands held over
    // the period. Holding a command over h is a zero-order hold, first-order accurate:
    // against the native continuous mode (the loop re-solved at every RK4 stage) the
    // difference is C·h + O(h²), and C·h shows from the first periods (the commands change
    // at O(100 N/s) from t = 0), so a short run measures the order. Plant RK4 at 5e-5 s
    // everywhere (it divides every period; its own error, O(step⁴), is far below C·h).
    let duration = DURATION;
    let dir = fmu_path().parent().unwrap().to_path_buf();
    let fmus = SystemFmus::packaged::<2, TwoLink>(&dir, teleop_sim::scenario::PlantKind::Analytic);
    let reference_scenario = continuous_paper(duration, "controller = \"native\"");
    let mut plant = AnalyticPlant::new(&reference_scenario.plant).unwrap();
    let controller = native_controller(&reference_scenario).unwrap();
    let reference = run_continuous(
        &mut plant,
        &controller,
        &reference_scenario.settings,
        &mut |_| {},
    )
    .unwrap();
    let mut errors = Vec::new();
    for h in PERIODS {
        let s = continuous_paper(
            duration,
            &format!("controller = \"fmu\"\nsites = \"fmu\"\ncontroller_period = {h}"),
        );
        assert_eq!(s.coupling(), Coupling::Exact);
        let sites = site_parameters(&s);
        let parts = |controller| SystemParts {
            controller,
            sites: Some(SiteFmus {
                master: &fmus.master,
                slave: &fmus.slave,
                parameters: &sites,
            }),
        };
        let run = run_system(
            &s,
            &parts(Some(&fmus.controller)),
            s.coupling(),
            &mut |_| {},
        )
        .unwrap();
        // The directional derivatives are exact (the laws are affine in x'', fh, fe, the
        // sites' outputs affine in their commands): the commands at the solved inputs equal
        // the linear prediction up to the round-off of O(100 N) commands.
        assert!(
            run.max_loop_residual < 1e-9,
            "loop residual {:e}",
            run.max_loop_residual
        );
        errors.push(position_error(&reference, &run.trajectory));
        if h == PERIODS[0] {
            // The controller FMU with the native analytic sites, and the native controller
            // with the site FMUs: the same arithmetic in every part, so the same run.
            let native_sites = run_system(
                &s,
                &SystemParts {
                    controller: Some(&fmus.controller),
                    sites: None,
                },
                s.coupling(),
                &mut |_| {},
            )
            .unwrap();
            let native_controller =
                run_system(&s, &parts(None), s.coupling(), &mut |_| {}).unwrap();
            for (what, other) in [
                ("native sites", &native_sites),
                ("native controller", &native_controller),
            ] {
                let (worst, column) = max_abs_difference(&run.trajectory, &other.trajectory);
                assert!(worst == 0.0, "{what}: {worst:e} in {column}");
            }
        }
    }
    eprintln!("max |x_fmus − x_continuous| for h = {PERIODS:?} s: {errors:?}");
    // First order: halving h halves the difference (ratio 2). The O(h²) remainder moves the
    // ratio by a fraction ∝ h that itself halves with h (measured 2.11, then 2.07); ±15 %
    // admits it and rejects the neighbouring orders (ratio 1: no convergence, 4: second).
    for w in errors.windows(2) {
        let ratio = w[0] / w[1];
        assert!(
            (RATIO_LOW..=RATIO_HIGH).contains(&ratio),
            "error ratio {ratio} for halved h: {errors:?}"
        );
    }
}

/// Run length (s), communication steps and accepted error ratios per halving of the
/// convergence test.
const DURATION: f64 = 0.2;
const PERIODS: [f64; 3] = [1e-3, 5e-4, 2.5e-4];
const RATIO_LOW: f64 = 1.7;
const RATIO_HIGH: f64 = 2.3;
