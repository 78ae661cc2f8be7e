//! The rapier site models through the layer's safe API: the layer accepts them, the scenario
//! mapping covers their tables, shared variables keep the analytic sites' names and value
//! references, the rigid wall is accepted, bad rapier parameters are named, and the
//! capability flags say what the model does.
#![allow(missing_docs)]

use fmi2_export::{Environment, Instance, Model, Status};
use plant_fmu::{
    Backend, MasterSiteModel, MasterSiteRapierModel, SlaveSiteModel, SlaveSiteRapierModel,
    start_values,
};
use std::collections::BTreeSet;
use teleop_sim::family::TwoLink;
use teleop_sim::plant::Side;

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

fn vr<M: Model>(name: &str) -> u32 {
    M::description()
        .by_name(name)
        .unwrap_or_else(|| panic!("{name}"))
        .value_reference
}

fn scenario(file: &str) -> teleop_sim::scenario::Scenario<2, TwoLink> {
    let path = format!("{}/../scenarios/{file}", env!("CARGO_MANIFEST_DIR"));
    teleop_sim::scenario::Scenario::<2, TwoLink>::load(std::path::Path::new(&path)).unwrap()
}

#[test]
fn the_layer_accepts_both_rapier_models() {
    assert_eq!(
        fmi2_export::instance::check_model::<MasterSiteRapierModel>(),
        Vec::<String>::new()
    );
    assert_eq!(
        fmi2_export::instance::check_model::<SlaveSiteRapierModel>(),
        Vec::<String>::new()
    );
}

#[test]
fn the_mapping_covers_every_parameter_and_shared_variables_keep_their_references() {
    let contact = scenario("contact-rigid.toml");
    for (side, rapier, analytic) in [
        (
            Side::Master,
            MasterSiteRapierModel::description(),
            MasterSiteModel::description(),
        ),
        (
            Side::Slave,
            SlaveSiteRapierModel::description(),
            SlaveSiteModel::description(),
        ),
    ] {
        let params: BTreeSet<&str> = rapier
            .variables()
            .iter()
            .filter(|v| v.causality == modeldesc::Causality::Parameter)
            .map(|v| v.name.as_str())
            .collect();
        let mapped = start_values(&contact, side, Backend::Rapier).unwrap();
        let names: BTreeSet<&str> = mapped.iter().map(|(n, _)| n.as_str()).collect();
        assert_eq!(params, names, "{side:?}");
        assert_eq!(mapped.len(), names.len(), "no name mapped twice");
        // Every variable of both: same name, same value reference, causality and unit.
        let mut shared = 0;
        for v in rapier.variables() {
            if let Some(w) = analytic.by_name(&v.name) {
                assert_eq!(v.value_reference, w.value_reference, "{}", v.name);
                assert_eq!(v.causality, w.causality, "{}", v.name);
                assert_eq!(v.unit, w.unit, "{}", v.name);
                shared += 1;
            } else {
                assert!(v.name.starts_with("rapier."), "rapier-only: {}", v.name);
            }
        }
        // Everything but the analytic integrator's kind and tolerance is shared.
        assert_eq!(shared, analytic.variables().len() - 2, "{side:?}");
        let caps = rapier.capabilities();
        assert!(caps.can_get_and_set_fmu_state && !caps.can_serialize_fmu_state);
        assert!(caps.provides_directional_derivative);
    }
}

#[test]
fn the_rapier_slave_takes_the_rigid_wall_and_bad_rapier_parameters_are_named() {
    // The contact scenario's rigid wall, parameter by parameter: accepted and stepped.
    let contact = scenario("contact-rigid.toml");
    let mut fmu = instance::<SlaveSiteRapierModel>();
    for (name, start) in start_values(&contact, Side::Slave, Backend::Rapier).unwrap() {
        let r = [vr::<SlaveSiteRapierModel>(&name)];
        let status = match start {
            modeldesc::Start::Real(v) => fmu.set_real(&r, &[v]),
            modeldesc::Start::Integer(v) | modeldesc::Start::Enumeration(v) => {
                fmu.set_integer(&r, &[v])
            }
            other => panic!("{name}: {other:?}"),
        };
        assert_eq!(status, Status::Ok, "{name}");
    }
    assert_eq!(fmu.setup_experiment(None, 0.0, None), Status::Ok);
    assert_eq!(fmu.enter_initialization_mode(), Status::Ok);
    assert_eq!(
        fmu.exit_initialization_mode(),
        Status::Ok,
        "{:?}",
        fmu.take_messages()
    );
    assert_eq!(fmu.do_step(0.0, 1e-3, true), Status::Ok);

    fn refused<M: Model>(name: &str, set: &dyn Fn(&mut Instance<M>) -> Status, needle: &str) {
        let mut fmu = instance::<M>();
        assert_eq!(fmu.setup_experiment(None, 0.0, None), Status::Ok);
        assert_eq!(set(&mut fmu), Status::Ok, "{name}");
        assert_eq!(fmu.enter_initialization_mode(), Status::Ok);
        assert_eq!(fmu.exit_initialization_mode(), Status::Error, "{name}");
        let text: String = fmu.take_messages().into_iter().map(|m| m.text).collect();
        assert!(text.contains(needle), "{needle}: {text}");
    }
    type S = SlaveSiteRapierModel;
    // Counts below their declared minimum 1: refused by the layer when set.
    for name in ["rapier.substeps", "rapier.solverIterations"] {
        let mut fmu = instance::<S>();
        assert_eq!(
            fmu.set_integer(&[vr::<S>(name)], &[0]),
            Status::Error,
            "{name}"
        );
        let text: String = fmu.take_messages().into_iter().map(|m| m.text).collect();
        assert!(text.contains(name), "{name}: {text}");
    }
    refused::<S>(
        "tip radius",
        &|f| f.set_real(&[vr::<S>("rapier.tipRadius")], &[0.0]),
        "rapier.tipRadius",
    );
    refused::<S>(
        "step",
        &|f| f.set_real(&[vr::<S>("integrator.step")], &[0.0]),
        "integrator.step",
    );
    refused::<S>("arm", &|f| f.set_real(&[vr::<S>("arm.l1")], &[0.0]), "l1");
}

/// A huge communication step on rapier is refused at once, naming `integrator.step`: the
/// analytic sites' bound of 1,000,000 internal steps is several seconds of rapier pipeline
/// calls (about 4 µs each), a hang to the fuzzer's 5-s watchdog; rapier's is
/// `MAX_RAPIER_SUBSTEPS`: a step just above it, and one just below the analytic bound, are
/// refused (before any pipeline call).
#[test]
fn a_huge_rapier_step_is_refused_at_once_not_run_for_seconds() {
    let bound = plant_fmu::model::MAX_RAPIER_SUBSTEPS as f64;
    assert!(bound < plant_fmu::model::MAX_SUBSTEPS as f64);
    for h in [
        1e300,
        1e-4 * bound * 1.01,
        1e-4 * plant_fmu::model::MAX_SUBSTEPS as f64 * 0.99,
    ] {
        let mut fmu = instance::<MasterSiteRapierModel>();
        assert_eq!(fmu.setup_experiment(None, 0.0, None), Status::Ok);
        assert_eq!(fmu.enter_initialization_mode(), Status::Ok);
        assert_eq!(fmu.exit_initialization_mode(), Status::Ok);
        fmu.take_messages();
        assert_eq!(fmu.do_step(0.0, h, false), Status::Error, "h = {h}");
        let text: String = fmu.take_messages().into_iter().map(|m| m.text).collect();
        assert!(text.contains("integrator.step"), "{text}");
        // Refused before any pipeline call: the arm is still at rest.
        let mut qd = [1.0; 2];
        let names = [
            vr::<MasterSiteRapierModel>("qd[1]"),
            vr::<MasterSiteRapierModel>("qd[2]"),
        ];
        assert_eq!(fmu.get_real(&names, &mut qd), Status::Ok);
        assert_eq!(qd, [0.0, 0.0]);
    }
}
