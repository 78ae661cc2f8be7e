//! The site models through the layer's safe API (the same checks and messages as the C ABI):
//! tables and the scenario mapping, bad parameters, state round trips, directional
//! derivatives against finite differences, step sizes that are not a multiple of the
//! internal step. The generic checks run on the two- and the three-link analytic models
//! (`plant-fmu/tests/three_link_site_model.rs` has the three-link tables and defaults).
#![allow(missing_docs)]

use fmi2_export::{Environment, Instance, Model, Status};
use nalgebra::Vector2;
use plant_fmu::{
    Backend, MasterSite3LinkModel, MasterSiteModel, SlaveSite3LinkModel, SlaveSiteModel,
    start_values,
};
use std::collections::BTreeSet;
use teleop_sim::family::TwoLink;
use teleop_sim::plant::Side;
use teleop_sim::site::{Site, SiteCommand};

fn env() -> Environment {
    Environment {
        instance_name: "test".into(),
        resource_location: None,
        logging_on: true,
    }
}

fn instance<M: Model>() -> Instance<M> {
    Instance::<M>::instantiate(env(), M::description().guid()).unwrap()
}

fn table<M: Model>() -> &'static modeldesc::ModelDescription {
    M::description()
}

fn init<M: Model>(fmu: &mut Instance<M>) {
    assert_eq!(fmu.setup_experiment(None, 0.0, None), Status::Ok);
    assert_eq!(fmu.enter_initialization_mode(), Status::Ok);
    assert_eq!(
        fmu.exit_initialization_mode(),
        Status::Ok,
        "{:?}",
        fmu.take_messages()
    );
}

fn vr<M: Model>(name: &str) -> u32 {
    table::<M>()
        .by_name(name)
        .unwrap_or_else(|| panic!("{name}"))
        .value_reference
}

#[test]
fn the_layer_accepts_both_models() {
    assert_eq!(
        fmi2_export::instance::check_model::<MasterSiteModel>(),
        Vec::<String>::new()
    );
    assert_eq!(
        fmi2_export::instance::check_model::<SlaveSiteModel>(),
        Vec::<String>::new()
    );
}

/// Every parameter of each table has a value from the scenario mapping and every mapped
/// name is a parameter; shared variables have the same value references in both FMUs.
#[test]
fn the_scenario_mapping_covers_every_parameter() {
    let paper = plant_fmu::table::paper();
    for (side, md) in [
        (Side::Master, table::<MasterSiteModel>()),
        (Side::Slave, table::<SlaveSiteModel>()),
    ] {
        let params: BTreeSet<&str> = md
            .variables()
            .iter()
            .filter(|v| v.causality == modeldesc::Causality::Parameter)
            .map(|v| v.name.as_str())
            .collect();
        let mapped = start_values(&paper, side, Backend::Analytic).unwrap();
        let names: BTreeSet<&str> = mapped.iter().map(|(n, _)| n.as_str()).collect();
        assert_eq!(params, names, "{side:?}");
        assert_eq!(mapped.len(), names.len(), "no name mapped twice");
        // The paper's numbers (paper.toml): hand mass 11.6 kg, 1e-4 s RK4.
        let get = |n: &str| mapped.iter().find(|(m, _)| m == n).unwrap().1.clone();
        assert_eq!(get("integrator.step"), modeldesc::Start::Real(1e-4));
        if side == Side::Master {
            assert_eq!(get("hand.mass"), modeldesc::Start::Real(11.6));
        }
    }
    let (m, s) = (table::<MasterSiteModel>(), table::<SlaveSiteModel>());
    for v in m.variables() {
        if let Some(w) = s.by_name(&v.name) {
            assert_eq!(v.value_reference, w.value_reference, "{}", v.name);
        }
    }
}

/// A piecewise-linear profile longer than the FMU's arrays is refused, naming the field.
#[test]
fn a_profile_the_fmu_cannot_hold_is_refused() {
    let text = include_str!("../../scenarios/paper.toml");
    let times: Vec<String> = (0..9).map(|k| format!("{k}.0")).collect();
    let values: Vec<String> = (0..9).map(|_| "[1.0, 0.0]".to_string()).collect();
    let old = "exogenous = { kind = \"zero\" }  # fh* = 0";
    assert!(text.contains(old));
    let text = text.replacen(
        old,
        &format!(
            "exogenous = {{ kind = \"piecewise_linear\", times = [{}], values = [{}] }}",
            times.join(", "),
            values.join(", ")
        ),
        1,
    );
    let s = teleop_sim::scenario::Scenario::<2, TwoLink>::parse(&text).unwrap();
    let e = start_values(&s, Side::Master, Backend::Analytic).unwrap_err();
    assert!(
        e.contains("hand.exogenous") && e.contains("at most 8"),
        "{e}"
    );
}

/// Each bad value is refused at fmi2ExitInitializationMode with a message naming it.
#[test]
fn bad_parameters_are_named() {
    fn refused<M: Model>(set: &dyn Fn(&mut Instance<M>), needle: &str) {
        let mut fmu = instance::<M>();
        assert_eq!(fmu.setup_experiment(None, 0.0, None), Status::Ok);
        set(&mut fmu);
        assert_eq!(fmu.enter_initialization_mode(), Status::Ok);
        assert_eq!(fmu.exit_initialization_mode(), Status::Error, "{needle}");
        let text: String = fmu.take_messages().into_iter().map(|m| m.text).collect();
        assert!(text.contains(needle), "{needle}: {text}");
    }
    let real = |name: &'static str, v: f64| {
        move |f: &mut Instance<MasterSiteModel>| {
            assert_eq!(f.set_real(&[vr::<MasterSiteModel>(name)], &[v]), Status::Ok);
        }
    };
    refused(&real("arm.m1", 0.0), "arm.m1");
    refused(&real("arm.l2", 0.0), "arm.l2");
    refused(&real("integrator.step", 0.0), "integrator.step");
    // q2 = 0: the arm is stretched, the Cartesian model singular.
    refused(&real("arm.initialQ[2]", 0.0), "arm.initialQ");
    refused(
        &|f: &mut Instance<MasterSiteModel>| {
            let k = vr::<MasterSiteModel>("hand.exogenous.kind");
            let pl = plant_fmu::table::enum_value("ForceProfileKind", "piecewise_linear");
            assert_eq!(f.set_integer(&[k], &[pl]), Status::Ok);
            let n = vr::<MasterSiteModel>("hand.exogenous.points");
            assert_eq!(f.set_integer(&[n], &[3]), Status::Ok);
            // times stay 0, 0, 0: not increasing.
        },
        "hand.exogenous.times",
    );
    let slave_kind = |item: &'static str| {
        move |f: &mut Instance<SlaveSiteModel>| {
            let k = vr::<SlaveSiteModel>("environment.kind");
            let v = plant_fmu::table::enum_value("EnvironmentKind", item);
            assert_eq!(f.set_integer(&[k], &[v]), Status::Ok);
        }
    };
    refused(&slave_kind("rigid_wall"), "rigid_wall");
    // A compliant wall with the paper's (unused) zero wall stiffness.
    refused(&slave_kind("compliant_wall"), "environment.wall.stiffness");
    // The layer refuses values outside the declared bounds and non-enumeration items.
    let mut fmu = instance::<SlaveSiteModel>();
    assert_eq!(
        fmu.set_real(&[vr::<SlaveSiteModel>("arm.m1")], &[-1.0]),
        Status::Error
    );
    let mut fmu = instance::<SlaveSiteModel>();
    assert_eq!(
        fmu.set_integer(&[vr::<SlaveSiteModel>("environment.kind")], &[9]),
        Status::Error
    );
}

/// `[f[1..n], tau[1..n]]` at step `k` (for two links `[f1, f2, tau1, tau2]`; the third link's
/// are small, its wrist being light).
fn command_sequence(k: usize, n: usize) -> Vec<f64> {
    let t = k as f64;
    let f = [
        3.0 * (0.3 * t).sin(),
        -2.0 + 0.5 * (0.1 * t).cos(),
        0.02 * (0.4 * t).sin(),
    ];
    let tau = [0.4 * (0.2 * t).sin(), -0.1, 0.01 * (0.3 * t).cos()];
    f[..n].iter().chain(&tau[..n]).copied().collect()
}

fn io_vrs<M: Model>() -> (Vec<u32>, Vec<u32>) {
    let md = table::<M>();
    let pick = |c| {
        md.variables()
            .iter()
            .filter(|v| v.causality == c)
            .map(|v| v.value_reference)
            .collect()
    };
    (
        pick(modeldesc::Causality::Input),
        pick(modeldesc::Causality::Output),
    )
}

/// get state → run → set state → run again gives the same outputs bit for bit; the same
/// through serialize → deserialize into a fresh instance.
#[test]
fn state_round_trips_restore_identical_futures() {
    fn check<M: Model>() {
        let (inputs, outputs) = io_vrs::<M>();
        let mut fmu = instance::<M>();
        init(&mut fmu);
        let run = |fmu: &mut Instance<M>, from: usize, n: usize| -> Vec<u64> {
            let mut out = Vec::new();
            let mut y = vec![0.0; outputs.len()];
            for k in from..from + n {
                let u = command_sequence(k, inputs.len() / 2);
                assert_eq!(fmu.set_real(&inputs, &u), Status::Ok);
                let t = fmu.time();
                assert_eq!(fmu.do_step(t, 1e-3, false), Status::Ok);
                assert_eq!(fmu.get_real(&outputs, &mut y), Status::Ok);
                out.extend(y.iter().map(|v| v.to_bits()));
            }
            out
        };
        run(&mut fmu, 0, 50);
        let mut h = None;
        assert_eq!(fmu.get_fmu_state(&mut h), Status::Ok);
        let h = h.unwrap();
        let first = run(&mut fmu, 50, 100);
        assert_eq!(fmu.set_fmu_state(h), Status::Ok);
        assert_eq!(run(&mut fmu, 50, 100), first);
        let mut size = 0;
        assert_eq!(fmu.serialized_fmu_state_size(h, &mut size), Status::Ok);
        assert_eq!(fmu.serialize_fmu_state(h, size), Status::Ok);
        let bytes = fmu.serialized().to_vec();
        let mut other = instance::<M>();
        init(&mut other);
        let mut h2 = None;
        assert_eq!(other.deserialize_fmu_state(&bytes, &mut h2), Status::Ok);
        assert_eq!(other.set_fmu_state(h2.unwrap()), Status::Ok);
        assert_eq!(run(&mut other, 50, 100), first);
        // A corrupted payload is refused (the layer's checksum or the model's checks).
        let mut bad = bytes.clone();
        let n = bad.len();
        bad[n - 20] ^= 0xff;
        let mut h3 = None;
        assert_ne!(other.deserialize_fmu_state(&bad, &mut h3), Status::Ok);
    }
    check::<MasterSiteModel>();
    check::<SlaveSiteModel>();
    check::<MasterSite3LinkModel>();
    check::<SlaveSite3LinkModel>();
}

/// The layer's time and start time in a serialized state must agree with the site's own.
/// Was: a state whose layer time was patched (CRC recomputed) restored the site 0.95 s
/// behind the FMU's time.
#[test]
fn a_state_whose_site_time_disagrees_with_the_layer_is_refused() {
    fn check<M: Model>() {
        let mut fmu = instance::<M>();
        init(&mut fmu);
        for _ in 0..50 {
            let t = fmu.time();
            assert_eq!(fmu.do_step(t, 1e-3, false), Status::Ok);
        }
        let mut h = None;
        assert_eq!(fmu.get_fmu_state(&mut h), Status::Ok);
        assert_eq!(fmu.serialize_fmu_state(h.unwrap(), usize::MAX), Status::Ok);
        let good = fmu.serialized().to_vec();
        // Magic 8, version 2, GUID length 1, the GUID, payload length 4; then the life
        // cycle (1), the time (8), the start time (8).
        let payload = 11 + usize::from(good[10]) + 4;
        let patched = |offset: usize, v: f64| {
            let mut b = good.clone();
            let at = payload + offset;
            b[at..at + 8].copy_from_slice(&v.to_bits().to_le_bytes());
            let n = b.len() - 4;
            let crc = fmi2_export::fmu_state::crc32(&b[..n]);
            b[n..].copy_from_slice(&crc.to_le_bytes());
            b
        };
        let mut other = instance::<M>();
        for (bytes, needle) in [
            (patched(1, 1.0), "differs from the FMU's time 1 by"),
            (patched(9, -1.0), "the site's start time 0 differs"),
        ] {
            let mut d = None;
            assert_eq!(other.deserialize_fmu_state(&bytes, &mut d), Status::Error);
            let m = other.take_messages();
            assert!(m.iter().any(|m| m.text.contains(needle)), "{needle}: {m:?}");
            assert_eq!(other.reset(), Status::Ok);
        }
        // Within the round-off tolerance of the site's summed steps: accepted.
        let mut d = None;
        assert_eq!(
            other.deserialize_fmu_state(&patched(1, fmu.time() + 1e-12), &mut d),
            Status::Ok
        );
    }
    check::<MasterSiteModel>();
    check::<SlaveSiteModel>();
    check::<MasterSite3LinkModel>();
    check::<SlaveSite3LinkModel>();
}

/// `∂(xdd, force)/∂(f, tau)` against central differences of fmi2GetReal after fmi2SetReal:
/// the outputs are affine in the inputs, so the difference quotient is exact up to
/// round-off of outputs of order 10 with a step of 1 (1e-9 is ~1e5 ulps of slack).
#[test]
fn directional_derivatives_match_central_differences() {
    fn check<M: Model>(force: &str, extra: &[&str]) {
        let (inputs, _) = io_vrs::<M>();
        let n = inputs.len() / 2;
        // Two links: [1, 2, 0.3, -0.2]; the third link's force and torque small (light wrist).
        let base: Vec<f64> = [1.0, 2.0, 0.05][..n]
            .iter()
            .chain(&[0.3, -0.2, 0.01][..n])
            .copied()
            .collect();
        let mut fmu = instance::<M>();
        init(&mut fmu);
        assert_eq!(fmu.set_real(&inputs, &base), Status::Ok);
        assert_eq!(fmu.do_step(0.0, 0.05, false), Status::Ok);
        let mut unknowns: Vec<String> = vec!["q[1]".into(), "energy".into()];
        for i in 1..=n {
            unknowns.push(format!("xdd[{i}]"));
            unknowns.push(format!("{force}[{i}]"));
        }
        for e in extra {
            unknowns.extend((1..=n).map(|i| format!("{e}[{i}]")));
        }
        let uv: Vec<u32> = unknowns.iter().map(|n| vr::<M>(n)).collect();
        for (j, &known) in inputs.iter().enumerate() {
            let mut dd = vec![0.0; uv.len()];
            assert_eq!(
                fmu.get_directional_derivative(&uv, &[known], &[1.0], &mut dd),
                Status::Ok
            );
            let mut at = |d: f64| {
                let mut u = base.clone();
                u[j] += d;
                assert_eq!(fmu.set_real(&inputs, &u), Status::Ok);
                let mut y = vec![0.0; uv.len()];
                assert_eq!(fmu.get_real(&uv, &mut y), Status::Ok);
                y
            };
            let (p, m) = (at(1.0), at(-1.0));
            for k in 0..uv.len() {
                let fd = (p[k] - m[k]) / 2.0;
                assert!(
                    (fd - dd[k]).abs() < 1e-9,
                    "{} by input {j}: {fd} vs {}",
                    unknowns[k],
                    dd[k]
                );
            }
            // No dependency declared: exactly zero.
            assert_eq!(dd[0], 0.0);
            assert_eq!(dd[1], 0.0);
            // Not vacuous: each input moves some x'' (f and tau act through J A⁻¹).
            assert!(dd.iter().any(|d| d.abs() > 1e-3), "input {j} moves nothing");
        }
    }
    check::<MasterSiteModel>("fh", &[]);
    check::<SlaveSiteModel>("fe", &["contact.force"]);
    check::<MasterSite3LinkModel>("fh", &[]);
    check::<SlaveSite3LinkModel>("fe", &["contact.force"]);
}

/// A step of 2.5 internal steps is two internal steps and one of half the length: the
/// native site advanced by hand gives the same bits.
#[test]
fn a_step_that_is_not_a_multiple_ends_with_a_shorter_substep() {
    let mut fmu = instance::<SlaveSiteModel>();
    init(&mut fmu);
    let (inputs, _) = io_vrs::<SlaveSiteModel>();
    assert_eq!(fmu.set_real(&inputs, &[3.0, -1.0, 0.0, 0.2]), Status::Ok);
    assert_eq!(fmu.do_step(0.0, 2.5e-4, false), Status::Ok);
    let mut native = plant_fmu::table::paper()
        .analytic_site(Side::Slave)
        .unwrap();
    native.set_command(&SiteCommand {
        f: Vector2::new(3.0, -1.0),
        tau: Vector2::new(0.0, 0.2),
    });
    native.advance(1e-4).unwrap();
    native.advance(1e-4).unwrap();
    native.advance(2.5e-4 - 2.0 * 1e-4).unwrap();
    let mut q = [0.0; 4];
    let names = ["q[1]", "q[2]", "qd[1]", "qd[2]"].map(vr::<SlaveSiteModel>);
    assert_eq!(fmu.get_real(&names, &mut q), Status::Ok);
    let s = native.sensors();
    assert_eq!(q, [s.q[0], s.q[1], s.qd[0], s.qd[1]]);
}

/// A communication step of more than `MAX_SUBSTEPS` internal steps is refused at once (the
/// fuzzer's `fmi2DoStep(h = 1e300)` ran for ever), naming `integrator.step`.
#[test]
fn a_step_of_too_many_internal_steps_is_refused() {
    for h in [1e300, 1e-4 * plant_fmu::model::MAX_SUBSTEPS as f64 * 1.5] {
        let mut fmu = instance::<MasterSiteModel>();
        init(&mut fmu);
        fmu.take_messages();
        assert_eq!(fmu.do_step(0.0, h, false), Status::Error);
        let text: String = fmu.take_messages().into_iter().map(|m| m.text).collect();
        assert!(text.contains("integrator.step"), "{text}");
    }
    let mut fmu = instance::<MasterSiteModel>();
    assert_eq!(fmu.setup_experiment(None, 0.0, None), Status::Ok);
    assert_eq!(
        fmu.set_real(&[vr::<MasterSiteModel>("integrator.step")], &[1e-300]),
        Status::Ok
    );
    assert_eq!(fmu.enter_initialization_mode(), Status::Ok);
    assert_eq!(fmu.exit_initialization_mode(), Status::Ok);
    assert_eq!(fmu.do_step(0.0, 1e-3, false), Status::Error);
}

/// The names a controller connects by are the site tables' own outputs: the first `6 n` in
/// value-reference order, and on the slave the contact outputs from value reference 150, for
/// every family and backend.
#[test]
fn sensor_and_contact_names_are_the_tables_outputs() {
    use modeldesc::Causality;
    use plant_fmu::table::{contact_names, sensor_names};
    for (family, n) in [("two_link", 2), ("three_link", 3)] {
        for backend in [Backend::Analytic, Backend::Rapier] {
            for side in [Side::Master, Side::Slave] {
                let md = plant_fmu::description_of(family, side, backend).unwrap();
                let outputs: Vec<&modeldesc::Variable> = md
                    .variables()
                    .iter()
                    .filter(|v| v.causality == Causality::Output)
                    .collect();
                let names = |vs: &[&modeldesc::Variable]| -> Vec<String> {
                    vs.iter().map(|v| v.name.clone()).collect()
                };
                assert_eq!(sensor_names(side, n), names(&outputs[..6 * n]));
                let contact: Vec<&modeldesc::Variable> = outputs
                    .iter()
                    .copied()
                    .filter(|v| v.value_reference >= 150)
                    .collect();
                let want = if side == Side::Slave {
                    contact_names(n)
                } else {
                    Vec::new()
                };
                assert_eq!(want, names(&contact), "{family} {side:?} {backend:?}");
            }
        }
    }
    // Typed in: the slave's force is the environment's, the penetration comes last.
    assert_eq!(sensor_names(Side::Slave, 2)[10], "fe[1]");
    assert_eq!(contact_names(3)[3], "contact.penetration");
}
