//! The controller FMU as a component of the co-simulation master: with the same sites, the
//! exact coupling (loop solved from `fmi2GetDirectionalDerivative`) and the sampled coupling
//! give the native controller component's trajectories. Both implement the same laws in f64
//! (the FMU wraps the same core), so they differ only by round-off: forces of O(10 N) to a few
//! ulps, carried through 1 s of a stable loop, stay far below the 1e-9 bound.

#[path = "fmu_support.rs"]
mod support;

use teleop_core::TwoLinkArm;
use teleop_sim::closed_loop::{NativeSampled, Trajectory};
use teleop_sim::cosim::{
    Component, Components, ControllerFeedthrough, ControllerInputs, CosimSettings, Coupling,
    NativeSite, run,
};
use teleop_sim::family::TwoLink;
use teleop_sim::plant::Side;
use teleop_sim::run::{native_controller, nominal_models};
use teleop_sim::scenario::Scenario;
use teleop_system::FmuController;
use teleop_system::components::FmuControllerComponent;

const PAPER: &str = include_str!("../scenarios/paper.toml");

fn paper(filters: &str) -> Scenario<2, TwoLink> {
    let text = PAPER.replace("duration = 10.0", "duration = 1.0").replace(
        "[controller.filters]",
        &format!("[controller.filters]\n{filters}\n"),
    );
    Scenario::<2, TwoLink>::parse(&text).unwrap()
}

fn cosim<C>(
    s: &Scenario<2, TwoLink>,
    controller: &mut C,
    coupling: Coupling,
) -> (Trajectory<2>, f64)
where
    C: teleop_sim::cosim::ControllerComponent<2, TwoLinkArm>,
{
    let mut master = NativeSite::new(s.analytic_site(Side::Master).unwrap());
    let mut slave = NativeSite::new(s.analytic_site(Side::Slave).unwrap());
    let h = 1e-3;
    let r = run::<2, TwoLink, _, _, _>(
        Components {
            controller,
            master: &mut master,
            slave: &mut slave,
        },
        &nominal_models(s),
        &CosimSettings {
            coupling,
            actuation: s.settings.actuation,
            start_time: 0.0,
            period: h,
            periods: 1000,
            record_every: 1,
            divergence_limit: s.settings.divergence_limit,
        },
        &mut |_| {},
    )
    .unwrap();
    (r.trajectory, r.max_loop_residual)
}

fn fmu(s: &Scenario<2, TwoLink>) -> FmuControllerComponent<2> {
    let c = FmuController::from_scenario(support::packaged(), s).unwrap();
    FmuControllerComponent::new(c, 0.0).unwrap()
}

fn worst(a: &Trajectory<2>, b: &Trajectory<2>) -> f64 {
    assert_eq!(a.samples.len(), 1001);
    assert_eq!(a.samples.len(), b.samples.len());
    a.samples
        .iter()
        .zip(&b.samples)
        .flat_map(|(x, y)| {
            x.values()
                .into_iter()
                .zip(y.values())
                .map(|(u, v)| (u - v).abs() / u.abs().max(1.0))
                .collect::<Vec<_>>()
        })
        .fold(0.0, f64::max)
}

#[test]
fn exact_coupling_through_the_fmu_equals_the_native_controller_component() {
    // The paper's controller without filters: the exact coupling has no loop delay, so it is
    // stable at 1 kHz where the sampled coupling is not.
    let s = paper("");
    let mut native = NativeSampled::new(native_controller(&s).unwrap());
    let (a, ra) = cosim(&s, &mut native, Coupling::Exact);
    let mut f = fmu(&s);
    let (b, rb) = cosim(&s, &mut f, Coupling::Exact);
    let d = worst(&a, &b);
    eprintln!("exact coupling, FMU vs native controller: max relative difference {d:.2e}");
    assert!(d < 1e-9, "{d:e}");
    assert!(ra < 1e-9 && rb < 1e-9, "loop residuals {ra:e}, {rb:e}");
}

#[test]
fn sampled_coupling_through_the_fmu_equals_the_native_controller_component() {
    // 10 Hz zoh_state filters: the FMU's only form, stable at 1 kHz.
    let s = paper("acceleration_hz = 10.0\nforce_hz = 10.0\nform = \"zoh_state\"");
    let mut native = NativeSampled::new(native_controller(&s).unwrap());
    let (a, _) = cosim(&s, &mut native, Coupling::Sampled);
    let mut f = fmu(&s);
    let (b, _) = cosim(&s, &mut f, Coupling::Sampled);
    let d = worst(&a, &b);
    eprintln!("sampled coupling, FMU vs native controller: max relative difference {d:.2e}");
    assert!(d < 1e-9, "{d:e}");
}

#[test]
fn jacobi_couplings_through_the_fmu_equal_the_native_controller_started_at_rest() {
    // The Jacobi couplings read the controller before setting any input: the FMU answers at
    // its input start values (the paper's pose at rest), the native controller at the inputs
    // it was given, here `ControllerInputs::at_rest` of the same sites (what `teleop
    // stability-map --coupling` runs). 10 Hz zoh_state filters: stable in both couplings.
    let s = paper("acceleration_hz = 10.0\nforce_hz = 10.0\nform = \"zoh_state\"");
    let sensors = |side| {
        NativeSite::new(s.analytic_site(side).unwrap())
            .outputs()
            .unwrap()
            .sensors
    };
    let start = ControllerInputs::at_rest(&sensors(Side::Master), &sensors(Side::Slave));
    for coupling in [Coupling::ECOS, Coupling::LIBCOSIM] {
        let mut native = NativeSampled::new(native_controller(&s).unwrap());
        native.set_inputs(&start).unwrap();
        let (a, _) = cosim(&s, &mut native, coupling);
        let mut f = fmu(&s);
        let (b, _) = cosim(&s, &mut f, coupling);
        let d = worst(&a, &b);
        eprintln!(
            "{coupling:?}, FMU vs native controller at rest: max relative difference {d:.2e}"
        );
        assert!(d < 1e-9, "{coupling:?}: {d:e}");
    }
}

#[test]
fn the_fmus_feedthrough_is_the_native_controllers() {
    // In initialization mode and after, at the paper's first measurements with filters off.
    let s = paper("");
    let mut native = NativeSampled::new(native_controller(&s).unwrap());
    let mut f = fmu(&s);
    let mut site = NativeSite::new(s.analytic_site(Side::Master).unwrap());
    let mut other = NativeSite::new(s.analytic_site(Side::Slave).unwrap());
    let inputs = teleop_sim::cosim::ControllerInputs::from_sensors(
        &site.outputs().unwrap().sensors,
        &other.outputs().unwrap().sensors,
    );
    for c in [
        &mut native as &mut dyn teleop_sim::cosim::ControllerComponent<2, TwoLinkArm>,
        &mut f,
    ] {
        c.set_inputs(&inputs).unwrap();
    }
    let (a, b) = (native.feedthrough().unwrap(), f.feedthrough().unwrap());
    let (a, b): (ControllerFeedthrough<2>, ControllerFeedthrough<2>) = (a, b);
    let (a, b) = (a.matrix(), b.matrix());
    // Entries are O(1..10) (forces per acceleration: masses in kg; per force: gains).
    assert!((a - b).amax() < 1e-12 * a.amax().max(1.0), "{a}\n{b}");
    assert!(
        a.amax() > 0.1,
        "a feedthrough that is all zero tests nothing: {a}"
    );
}

/// The site FMUs' parameter values for a scenario (their own mapping), as `teleop
/// export-ssp` writes them.
fn site_parameters(s: &Scenario<2, TwoLink>) -> teleop_system::system::SiteParameters {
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
    teleop_system::system::SiteParameters {
        master: side(Side::Master),
        slave: side(Side::Slave),
    }
}

#[test]
fn the_three_fmus_in_the_master_equal_the_native_components() {
    // The exact coupling (the loop solved from all three FMUs' directional derivatives: the
    // continuous mode of `teleop run` through FMUs) and the sampled coupling.
    let dir = support::packaged().parent().unwrap().to_path_buf();
    let fmus = teleop_system::system::SystemFmus::packaged::<2, TwoLink>(
        &dir,
        teleop_sim::scenario::PlantKind::Analytic,
    );
    for (filters, coupling) in [
        ("", Coupling::Exact),
        (
            "acceleration_hz = 10.0\nforce_hz = 10.0\nform = \"zoh_state\"",
            Coupling::Sampled,
        ),
    ] {
        let s = paper(filters);
        let mut native = NativeSampled::new(native_controller(&s).unwrap());
        let (a, _) = cosim(&s, &mut native, coupling);
        let run =
            teleop_system::system::run_fmus(&s, &site_parameters(&s), &fmus, coupling, &mut |_| {})
                .unwrap();
        let d = worst(&a, &run.trajectory);
        eprintln!("{coupling:?}: three FMUs vs native components, max relative difference {d:.2e}");
        assert!(d < 1e-9, "{coupling:?}: {d:e}");
        assert!(run.max_loop_residual < 1e-9, "{:e}", run.max_loop_residual);
    }
}
