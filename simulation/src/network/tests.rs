use super::*;
use crate::closed_loop::NativeSampled;
use crate::cosim::{Components, CosimSettings, Coupling, NativeSite, run};
use crate::family::TwoLink;
use crate::plant::{Command, Commands, Side};
use crate::run::{native_controller, nominal_models};
use crate::scenario::Scenario;
use teleop_core::split::split;
use teleop_core::{Switches, TwoLinkArm};

/// A native analytic two-link site, as the exact coupling runs it.
type AnalyticNativeSite = NativeSite<crate::analytic_site::AnalyticSite<2, TwoLink>, 2>;

const PAPER: &str = include_str!("../../../scenarios/paper.toml");

/// The paper scenario, shortened to `duration`, sampled at 1 kHz (plant step 0.1 ms) with
/// 20 Hz filters of `form` when `sampled`.
fn paper(duration: f64, sampled: Option<&str>) -> Scenario<2, TwoLink> {
    let mut text = PAPER.replace("duration = 10.0", &format!("duration = {duration}"));
    if let Some(form) = sampled {
        text = text.replace("mode = \"continuous\"", "mode = \"sampled\"").replace(
            "[controller.filters]",
            &format!("[controller.filters]\nacceleration_hz = 20.0\nforce_hz = 20.0\nform = \"{form}\"\n"),
        );
    }
    Scenario::<2, TwoLink>::parse(&text).unwrap()
}

fn networked(s: &Scenario<2, TwoLink>, spec: NetworkSpec) -> NetworkedController<2, TwoLinkArm> {
    let (master, slave) = split(s.controller).unwrap();
    NetworkedController::new(master, slave, spec, s.settings.controller_period).unwrap()
}

#[test]
fn over_ideal_channels_the_loop_is_the_centralised_sampled_loop_bit_for_bit() {
    for form in ["digital", "zoh_state"] {
        for observer in [true, false] {
            let mut s = paper(1.0, Some(form));
            s.controller.switches = Switches {
                observer,
                acceleration_terms: true,
            };
            let mut plant = s.analytic_plant().unwrap();
            let mut central = NativeSampled::new(native_controller(&s).unwrap());
            let reference = run_sampled::<2, TwoLink, _, _>(
                &mut plant,
                &mut central,
                &nominal_models(&s),
                &s.settings,
                &mut |_| {},
            )
            .unwrap();
            let mut plant = s.analytic_plant().unwrap();
            let mut c = networked(&s, NetworkSpec::default());
            let t = run_networked::<2, TwoLink, _>(
                &mut plant,
                &mut c,
                &nominal_models(&s),
                &s.settings,
                &mut |_| {},
            )
            .unwrap();
            assert_eq!(t.samples.len(), 1001);
            assert_eq!(t, reference, "{form}, observer {observer}");
        }
    }
}

/// A loop written here from the plant interface and the two sides alone, the slave reading
/// the master's message of `d1` periods earlier and the master the slave's of `d2` (the first
/// message before any has arrived), gives the networked run's trajectory bit for bit.
#[test]
fn constant_delays_delay_the_messages_by_whole_periods() {
    let s = paper(0.5, Some("digital"));
    let (d1, d2) = (7usize, 3usize);
    let h = s.settings.controller_period;
    let spec = NetworkSpec::constant(d1 as f64 * h, d2 as f64 * h);
    let mut plant = s.analytic_plant().unwrap();
    let mut c = networked(&s, spec);
    let t = run_networked::<2, TwoLink, _>(
        &mut plant,
        &mut c,
        &nominal_models(&s),
        &s.settings,
        &mut |_| {},
    )
    .unwrap();

    let mut plant = s.analytic_plant().unwrap();
    let (master, slave) = split(s.controller).unwrap();
    let first = plant.sensors();
    let (mut sm, mut ss) = (
        SideState::initial(&first.master.measurement()),
        SideState::initial(&first.slave.measurement()),
    );
    let (mut sent_m, mut sent_s) = (Vec::new(), Vec::new());
    let substeps = (h / s.settings.step).round() as usize;
    for (k, sample) in t.samples.iter().enumerate() {
        let sensors = plant.sensors();
        let (m, sl) = (sensors.master.measurement(), sensors.slave.measurement());
        assert_eq!((sample.master.x, sample.slave.x), (m.x, sl.x), "period {k}");
        sent_m.push(master.message(&sm, &m));
        sent_s.push(slave.message(&ss, &sl));
        let em = master
            .evaluate(&sm, &m, &sent_s[k.saturating_sub(d2)])
            .unwrap();
        let es = slave
            .evaluate(&ss, &sl, &sent_m[k.saturating_sub(d1)])
            .unwrap();
        assert_eq!(
            (sample.master.f, sample.slave.f),
            (em.f, es.f),
            "period {k}"
        );
        plant.set_commands(&Commands {
            master: Command::CartesianForce(em.f),
            slave: Command::CartesianForce(es.f),
        });
        for _ in 0..substeps {
            plant.step(s.settings.step).unwrap();
        }
        sm = master.advance(&sm, &m, &em, h).unwrap();
        ss = slave.advance(&ss, &sl, &es, h).unwrap();
    }
    // The delay changed the run: the comparison is not the zero-delay one in disguise.
    let mut plant = s.analytic_plant().unwrap();
    let mut ideal = networked(&s, NetworkSpec::default());
    let t0 = run_networked::<2, TwoLink, _>(
        &mut plant,
        &mut ideal,
        &nominal_models(&s),
        &s.settings,
        &mut |_| {},
    )
    .unwrap();
    assert_ne!(t0.samples.last(), t.samples.last());
}

/// In the exact coupling (the acceleration–force loop solved from the components'
/// derivatives) the networked controller over ideal channels is the centralised one, bit for
/// bit: its feedthrough, composed over the channels, is the centralised controller's, before
/// and after initialization.
#[test]
fn over_ideal_channels_the_exact_coupling_is_the_centralised_one_bit_for_bit() {
    let s = paper(0.3, None);
    let filters = [
        teleop_core::FilterCutoffs::default(),
        teleop_core::FilterCutoffs {
            acceleration_hz: Some(20.0),
            force_hz: Some(30.0),
            form: teleop_core::FilterForm::ZohState,
        },
    ];
    for f in filters {
        let mut s = s.clone();
        s.controller.filters = f;
        let settings = CosimSettings {
            coupling: Coupling::Exact,
            actuation: s.settings.actuation,
            start_time: 0.0,
            period: 1e-3,
            periods: 300,
            record_every: 1,
            divergence_limit: s.settings.divergence_limit,
        };
        let exact = |controller: &mut dyn FnMut(
            &mut AnalyticNativeSite,
            &mut AnalyticNativeSite,
        ) -> crate::cosim::CosimRun<2>| {
            let mut master = NativeSite::new(s.analytic_site(Side::Master).unwrap());
            let mut slave = NativeSite::new(s.analytic_site(Side::Slave).unwrap());
            controller(&mut master, &mut slave)
        };
        let reference = exact(&mut |master, slave| {
            let mut c = NativeSampled::new(native_controller(&s).unwrap());
            let components = Components {
                controller: &mut c,
                master,
                slave,
            };
            run::<2, TwoLink, _, _, _>(components, &nominal_models(&s), &settings, &mut |_| {})
                .unwrap()
        });
        let got = exact(&mut |master, slave| {
            let mut c = networked(&s, NetworkSpec::default());
            let components = Components {
                controller: &mut c,
                master,
                slave,
            };
            run::<2, TwoLink, _, _, _>(components, &nominal_models(&s), &settings, &mut |_| {})
                .unwrap()
        });
        assert_eq!(got.trajectory, reference.trajectory, "{f:?}");
        assert!(reference.max_loop_residual < 1e-9);
    }
}

#[test]
fn bad_settings_are_named() {
    let s = paper(0.1, Some("digital"));
    let (master, slave) = split(s.controller).unwrap();
    let mut spec = NetworkSpec::default();
    spec.to_master.delay = -1.0;
    let e = NetworkedController::new(master.clone(), slave.clone(), spec, 1e-3).unwrap_err();
    assert!(
        e.to_string()
            .contains("network to_master: channel delay = -1"),
        "{e}"
    );
    let mut c = NetworkedController::new(master, slave, NetworkSpec::default(), 2e-3).unwrap();
    let mut plant = s.analytic_plant().unwrap();
    let e = run_networked::<2, TwoLink, _>(
        &mut plant,
        &mut c,
        &nominal_models(&s),
        &s.settings,
        &mut |_| {},
    )
    .unwrap_err();
    assert!(
        e.to_string().contains("the network ticks at 0.002 s"),
        "{e}"
    );
}
