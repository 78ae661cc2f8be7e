//! The digital filter form of the controller FMU (`filter.form = digital`): the FMU equals
//! the native controller with `FilterForm::Digital` bit for bit, refuses a step of another
//! length naming the period, and its directional derivatives carry the `α` feedthrough.
#![allow(missing_docs)]

use controller_fmu::table::{FILTER_FORM_DIGITAL, by_name};
use controller_fmu::{ControllerModel, start_values::start_values};
use fmi2_export::{Environment, Instance, Model, Status};
use modeldesc::Start;
use teleop_core::{
    ControllerConfig, ControllerState, DobController, FilterCutoffs, FilterForm, Gains,
    Measurement, Switches, TwoLinkArm, TwoLinkParams, Vector,
};

fn vr(name: &str) -> u32 {
    by_name(name).unwrap().value_reference
}

fn config(period: f64) -> ControllerConfig<2, TwoLinkArm, TwoLinkArm> {
    let arm = |m1, m2, l1, l2| TwoLinkArm::new(TwoLinkParams { m1, m2, l1, l2 }, 9.81);
    ControllerConfig {
        master: arm(2.82, 2.36, 0.62, 0.56),
        slave: arm(1.16, 1.29, 0.38, 0.52),
        gains: Gains::paper(),
        switches: Switches::default(),
        filters: FilterCutoffs {
            acceleration_hz: Some(20.0),
            force_hz: Some(30.0),
            form: FilterForm::Digital { period },
        },
    }
}

/// An FMU configured through the one mapping.
fn fmu(config: &ControllerConfig<2, TwoLinkArm, TwoLinkArm>) -> Instance<ControllerModel> {
    let env = Environment {
        instance_name: "digital".into(),
        resource_location: None,
        logging_on: true,
    };
    let mut f =
        Instance::<ControllerModel>::instantiate(env, ControllerModel::description().guid())
            .unwrap();
    assert_eq!(f.setup_experiment(None, 0.0, None), Status::Ok);
    assert_eq!(f.enter_initialization_mode(), Status::Ok);
    for (name, v) in start_values(config).unwrap() {
        let st = match v {
            Start::Real(x) => f.set_real(&[vr(&name)], &[x]),
            Start::Boolean(b) => f.set_boolean(&[vr(&name)], &[b]),
            Start::Enumeration(e) => f.set_integer(&[vr(&name)], &[e]),
            other => panic!("{other:?}"),
        };
        assert_eq!(st, Status::Ok, "{name}");
    }
    f
}

fn inputs() -> Vec<u32> {
    controller_fmu::description()
        .variables()
        .iter()
        .filter(|v| v.causality == modeldesc::Causality::Input)
        .map(|v| v.value_reference)
        .collect()
}

/// Inputs of step `k`: the start values (a valid pose) moved along every component.
fn u_at(base: &[f64], k: usize) -> Vec<f64> {
    base.iter()
        .enumerate()
        .map(|(i, b)| b + 0.02 * ((k * 3 + i) as f64 * 0.37).sin())
        .collect()
}

fn measurement(u: &[f64], o: usize) -> Measurement<2> {
    let v = |k: usize| Vector::<2>::new(u[o + 2 * k], u[o + 2 * k + 1]);
    Measurement {
        q: v(0),
        qd: v(1),
        x: v(2),
        xd: v(3),
        xdd: v(4),
        force: v(5),
    }
}

#[test]
fn the_digital_form_equals_the_native_controller_bit_for_bit() {
    let cfg = config(1e-3);
    let mut f = fmu(&cfg);
    let ins = inputs();
    let mut base = vec![0.0; ins.len()];
    assert_eq!(f.get_real(&ins, &mut base), Status::Ok);
    assert_eq!(f.set_real(&ins, &base), Status::Ok);
    assert_eq!(f.exit_initialization_mode(), Status::Ok);
    let mut form = [0];
    assert_eq!(f.get_integer(&[vr("filter.form")], &mut form), Status::Ok);
    assert_eq!(form[0], FILTER_FORM_DIGITAL);
    let native = DobController::new(cfg).unwrap();
    let mut st = ControllerState::initial(&measurement(&base, 0), &measurement(&base, 12));
    let outs: Vec<u32> = [
        "master.f[1]",
        "master.f[2]",
        "slave.f[1]",
        "slave.f[2]",
        "error.df[1]",
    ]
    .iter()
    .map(|n| vr(n))
    .collect();
    let mut y = vec![0.0; outs.len()];
    for k in 0..300 {
        let u = u_at(&base, k);
        assert_eq!(f.set_real(&ins, &u), Status::Ok);
        let (m, s) = (measurement(&u, 0), measurement(&u, 12));
        let ev = native.evaluate(&st, &m, &s).unwrap();
        assert_eq!(f.get_real(&outs, &mut y), Status::Ok);
        let o = &ev.output;
        let want = [o.fm[0], o.fm[1], o.fs[0], o.fs[1], o.df[0]];
        for (a, b) in y.iter().zip(want) {
            assert_eq!(a.to_bits(), b.to_bits(), "step {k}");
        }
        st = native.advance(&st, &m, &s, &ev, 1e-3).unwrap();
        assert_eq!(f.do_step(k as f64 * 1e-3, 1e-3, false), Status::Ok);
    }
}

#[test]
fn a_step_of_another_length_is_refused_naming_the_period() {
    let mut f = fmu(&config(2e-3));
    assert_eq!(f.exit_initialization_mode(), Status::Ok);
    f.take_messages();
    assert_eq!(f.do_step(0.0, 1e-3, false), Status::Error);
    let text: String = f.take_messages().into_iter().map(|m| m.text).collect();
    assert!(text.contains("sample period of 0.002 s"), "{text}");
}

/// `∂(master.f, slave.f, error.df)/∂(xdd, fh, fe)` against central differences of the outputs:
/// the laws are affine in these inputs (the digital filters add `α` times the input), so the
/// difference quotient with a step of 1 is exact up to the round-off of outputs of order 100
/// (1e-9 is ~1e4 ulps).
#[test]
fn directional_derivatives_carry_the_alpha_blocks() {
    let mut f = fmu(&config(1e-3));
    let ins = inputs();
    let mut base = vec![0.0; ins.len()];
    assert_eq!(f.get_real(&ins, &mut base), Status::Ok);
    assert_eq!(f.exit_initialization_mode(), Status::Ok);
    for k in 0..5 {
        let u = u_at(&base, k);
        assert_eq!(f.set_real(&ins, &u), Status::Ok);
        assert_eq!(f.do_step(k as f64 * 1e-3, 1e-3, false), Status::Ok);
    }
    let u0 = u_at(&base, 5);
    let unknowns: Vec<u32> = [
        "master.f[1]",
        "master.f[2]",
        "slave.f[1]",
        "slave.f[2]",
        "error.df[1]",
        "error.df[2]",
    ]
    .iter()
    .map(|n| vr(n))
    .collect();
    let mut nonzero_df = false;
    for known in [
        "slave.xdd[1]",
        "master.xdd[2]",
        "master.fh[1]",
        "slave.fe[2]",
    ] {
        let kv = vr(known);
        let j = ins.iter().position(|&v| v == kv).unwrap();
        assert_eq!(f.set_real(&ins, &u0), Status::Ok);
        let mut dd = vec![0.0; unknowns.len()];
        assert_eq!(
            f.get_directional_derivative(&unknowns, &[kv], &[1.0], &mut dd),
            Status::Ok
        );
        let mut at = |d: f64| {
            let mut u = u0.clone();
            u[j] += d;
            assert_eq!(f.set_real(&ins, &u), Status::Ok);
            let mut y = vec![0.0; unknowns.len()];
            assert_eq!(f.get_real(&unknowns, &mut y), Status::Ok);
            y
        };
        let (p, m) = (at(1.0), at(-1.0));
        for k in 0..unknowns.len() {
            let fd = (p[k] - m[k]) / 2.0;
            assert!((fd - dd[k]).abs() < 1e-9, "{known}: {k}: {fd} vs {}", dd[k]);
        }
        nonzero_df |= dd[4] != 0.0 || dd[5] != 0.0;
    }
    // α of the 30 Hz force filter at 1 kHz: 1 − e^{−2π·30·1e-3} ≈ 0.17 in error.df.
    assert!(nonzero_df, "error.df moves with fh/fe in the digital form");
}
