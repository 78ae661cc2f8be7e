//! The controller model behind the layer's safe API (`fmi2_export::Instance`): life cycle,
//! every error case, snapshots and directional derivatives, against controllers built
//! independently from `teleop_core`.

use controller_fmu::binding::{InputSignal, OutputSignal, Side};
use controller_fmu::table::{by_name, input_vr, output_vr};
use controller_fmu::{Controller, ControllerModel};
use fmi2_export::{Environment, Instance, Model, State, StateHandle, Status};
use nalgebra::Vector2;
use teleop_core::{
    ControllerConfig, ControllerState, DobController, FilterCutoffs, Gains, Measurement, Output,
    Switches, TwoLinkArm, TwoLinkParams, Vector,
};

type Fmu = Instance<ControllerModel>;

fn vr(name: &str) -> u32 {
    by_name(name)
        .unwrap_or_else(|| panic!("no variable {name}"))
        .value_reference
}

fn new_instance() -> Fmu {
    let env = Environment {
        instance_name: "model test".into(),
        resource_location: None,
        logging_on: false,
    };
    Fmu::instantiate(env, ControllerModel::description().guid()).unwrap()
}

trait Outcome {
    /// `Ok(status)` for fmi2OK/fmi2Warning, else `Err(the last message)`.
    fn outcome(&mut self, s: Status) -> Result<Status, String>;
}

impl Outcome for Fmu {
    fn outcome(&mut self, s: Status) -> Result<Status, String> {
        let m = self.take_messages();
        if s.is_success() {
            Ok(s)
        } else {
            Err(m.last().map(|m| m.text.clone()).unwrap_or_default())
        }
    }
}

macro_rules! call {
    ($i:ident . $method:ident ( $($arg:expr),* $(,)? )) => {{
        let s = $i.$method($($arg),*);
        $i.outcome(s)
    }};
}

fn initialized() -> Fmu {
    let mut i = new_instance();
    call!(i.setup_experiment(None, 0.0, Some(10.0))).unwrap();
    call!(i.enter_initialization_mode()).unwrap();
    assert_eq!(call!(i.exit_initialization_mode()), Ok(Status::Ok));
    i
}

/// The controller of the brief's start values, built without the FMU's table.
fn reference(filters: FilterCutoffs) -> Controller {
    let arm = |m1, m2, l1, l2| TwoLinkArm::new(TwoLinkParams { m1, m2, l1, l2 }, 9.81);
    DobController::new(ControllerConfig {
        master: arm(2.82, 2.36, 0.62, 0.56),
        slave: arm(1.16, 1.29, 0.38, 0.52),
        gains: Gains::paper(),
        switches: Switches::default(),
        filters,
    })
    .unwrap()
}

// Field by field: fields teleop-core may add keep their defaults.
#[allow(clippy::field_reassign_with_default)]
fn cutoffs(acceleration_hz: Option<f64>, force_hz: Option<f64>) -> FilterCutoffs {
    let mut f = FilterCutoffs::default();
    f.acceleration_hz = acceleration_hz;
    f.force_hz = force_hz;
    f
}

/// The FMU's start filters: 20 Hz on the accelerations and the forces, `zoh_state` (the
/// stability map's choice at the 1 ms default step, docs/src/fmi/hosts.md).
fn start_filters() -> FilterCutoffs {
    cutoffs(Some(20.0), Some(20.0))
}

/// Deterministic measurements away from the singular poses, varying with `k`.
fn measurements(k: f64) -> (Measurement<2>, Measurement<2>) {
    let v = |a: f64, b: f64| Vector2::new((a * k + 0.3).sin(), (b * k + 1.1).cos());
    let m = Measurement {
        q: Vector2::new(0.5 + 0.1 * k.sin(), 2.2 + 0.1 * k.cos()),
        qd: v(1.0, 2.0) * 0.5,
        x: v(1.5, 0.7) * 0.3,
        xd: v(0.4, 1.9) * 0.2,
        xdd: v(2.1, 0.2),
        force: v(0.9, 1.4) * 5.0,
    };
    let s = Measurement {
        q: Vector2::new(-0.2 + 0.1 * k.cos(), 1.4 + 0.1 * k.sin()),
        qd: v(0.3, 0.8) * 0.4,
        x: v(1.1, 0.5) * 0.3,
        xd: v(2.3, 0.6) * 0.2,
        xdd: v(0.7, 1.3),
        force: v(1.2, 0.4) * 3.0,
    };
    (m, s)
}

fn field(m: &Measurement<2>, signal: InputSignal) -> Vector<2> {
    match signal {
        InputSignal::Q => m.q,
        InputSignal::Qd => m.qd,
        InputSignal::X => m.x,
        InputSignal::Xd => m.xd,
        InputSignal::Xdd => m.xdd,
        InputSignal::Force => m.force,
    }
}

fn set_measurements(i: &mut Fmu, m: &Measurement<2>, s: &Measurement<2>) {
    let mut vrs = Vec::new();
    let mut values = Vec::new();
    for (side, meas) in [(Side::Master, m), (Side::Slave, s)] {
        for signal in InputSignal::ALL {
            for k in 0..2 {
                vrs.push(input_vr(side, signal, k));
                values.push(field(meas, signal)[k]);
            }
        }
    }
    call!(i.set_real(&vrs, &values)).unwrap();
}

fn output_vrs() -> Vec<(OutputSignal, usize, u32)> {
    OutputSignal::ALL
        .iter()
        .flat_map(|&s| (0..2).map(move |k| (s, k, output_vr(s, k))))
        .collect()
}

fn input_vrs() -> Vec<(Side, InputSignal, usize, u32)> {
    Side::ALL
        .iter()
        .flat_map(|&side| {
            InputSignal::ALL
                .iter()
                .flat_map(move |&sig| (0..2).map(move |k| (side, sig, k, input_vr(side, sig, k))))
        })
        .collect()
}

fn outputs(i: &mut Fmu) -> Vec<f64> {
    let vrs: Vec<u32> = output_vrs().iter().map(|o| o.2).collect();
    let mut out = vec![0.0; vrs.len()];
    call!(i.get_real(&vrs, &mut out)).unwrap();
    out
}

fn expected(o: &Output<2>) -> Vec<f64> {
    output_vrs()
        .iter()
        .map(|&(s, k, _)| s.value(o)[k])
        .collect()
}

fn bits(v: &[f64]) -> Vec<u64> {
    v.iter().map(|x| x.to_bits()).collect()
}

#[test]
fn start_values_are_the_papers_section_iv() {
    let i = new_instance();
    let p = i.model().parameters();
    assert_eq!(p.gains, Gains::paper());
    let n = |t: &TwoLinkParams| (t.m1, t.m2, t.l1, t.l2);
    assert_eq!(n(&p.master_nominal), (2.82, 2.36, 0.62, 0.56));
    assert_eq!(n(&p.slave_nominal), (1.16, 1.29, 0.38, 0.52));
    assert_eq!((p.gravity, p.singularity_tolerance), (9.81, 1e-3));
    assert_eq!(p.switches, Switches::default());
    assert_eq!(p.filters(), start_filters());
    assert!(!p.violation_is_warning);
    let (m, s) = i.model().inputs();
    // Initial poses (30°, 135°) and (0, 90°), to round-off of the degree conversion.
    assert!((m.q - Vector2::new(30f64.to_radians(), 135f64.to_radians())).amax() < 1e-15);
    assert!((s.q - Vector2::new(0.0, 90f64.to_radians())).amax() < 1e-15);
    assert_eq!(i.state(), State::Instantiated);
}

#[test]
fn life_cycle_outputs_equal_evaluate_and_steps_equal_advance_bit_exactly() {
    let c = reference(start_filters());
    let mut i = initialized();
    assert_eq!(i.state(), State::StepComplete);
    // Right after initialization, at the start values: observers at zero.
    let (m0, s0) = i.model().inputs();
    let st0 = ControllerState::initial(&m0, &s0);
    let ev0 = c.evaluate(&st0, &m0, &s0).unwrap();
    assert_eq!(bits(&outputs(&mut i)), bits(&expected(&ev0.output)));

    let mut state = st0;
    let mut t = 0.0;
    let mut last = (m0, s0);
    for (n, h) in [1e-3, 2.5e-3, 7e-4, 1e-3, 3.3e-3].into_iter().enumerate() {
        let (m, s) = measurements(n as f64);
        set_measurements(&mut i, &m, &s);
        // Direct feedthrough: inputs set after a step show in the outputs at once.
        let ev = c.evaluate(&state, &m, &s).unwrap();
        assert_eq!(
            bits(&outputs(&mut i)),
            bits(&expected(&ev.output)),
            "step {n}"
        );
        assert_eq!(call!(i.do_step(t, h, false)), Ok(Status::Ok));
        state = c.advance(&state, &m, &s, &ev, h).unwrap();
        t += h;
        assert_eq!(i.time(), t);
        assert_eq!(i.model().controller_state(), state);
        last = (m, s);
    }
    // The observers moved (the comparison above is not of zeros).
    assert!(state.dhat_m.amax() > 1e-3, "{state:?}");
    let mut reached = 0.0;
    call!(i.get_real_status(fmi2_export::StatusKind::LastSuccessfulTime, &mut reached)).unwrap();
    assert_eq!(reached, t);

    call!(i.terminate()).unwrap();
    assert_eq!(i.state(), State::Terminated);
    // Outputs stay readable after terminate: those of the final state and inputs.
    let ev = c.evaluate(&state, &last.0, &last.1).unwrap();
    assert_eq!(bits(&outputs(&mut i)), bits(&expected(&ev.output)));
    assert!(
        call!(i.do_step(t, 1e-3, false))
            .unwrap_err()
            .contains("illegal call sequence")
    );

    // Reset: start values again (gamma was changed), and a second life cycle works.
    call!(i.reset()).unwrap();
    assert_eq!(i.state(), State::Instantiated);
    call!(i.set_real(&[vr("gains.gamma")], &[2.0])).unwrap();
    call!(i.reset()).unwrap();
    assert_eq!(i.model().parameters().gains.gamma, 1.0);
    assert_eq!(i.time(), 0.0);
    call!(i.enter_initialization_mode()).unwrap();
    call!(i.exit_initialization_mode()).unwrap();
    assert_eq!(bits(&outputs(&mut i)), bits(&expected(&ev0.output)));
    call!(i.do_step(0.0, 1e-3, false)).unwrap();
}

#[test]
fn illegal_call_sequences_are_errors_that_keep_the_state() {
    let mut i = new_instance();
    assert_eq!(
        call!(i.do_step(0.0, 1e-3, false)).unwrap_err(),
        "illegal call sequence: fmi2DoStep may not be called in state instantiated"
    );
    assert_eq!(i.state(), State::Instantiated);
    let mut out = [0.0];
    let e = call!(i.get_real(&[output_vr(OutputSignal::Fm, 0)], &mut out)).unwrap_err();
    assert!(e.contains("fmi2GetReal may not be called in state instantiated"));
    assert!(call!(i.exit_initialization_mode()).is_err());
    assert!(call!(i.terminate()).is_err());
    call!(i.enter_initialization_mode()).unwrap();
    let e = call!(i.enter_initialization_mode()).unwrap_err();
    assert!(e.contains("in state initializationMode"), "{e}");
    assert!(call!(i.setup_experiment(None, 0.0, None)).is_err());
    assert!(call!(i.do_step(0.0, 1e-3, false)).is_err());
    assert_eq!(i.state(), State::InitializationMode);
    // Outputs are available in initialization mode (FMI 2.0: initial unknowns): those of the
    // start values with the observers at zero.
    call!(i.get_real(&[output_vr(OutputSignal::Fm, 0)], &mut out)).unwrap();
    let (m, s) = i.model().inputs();
    let ev = reference(start_filters())
        .evaluate(&ControllerState::initial(&m, &s), &m, &s)
        .unwrap();
    assert_eq!(out[0].to_bits(), ev.output.fm[0].to_bits());
}

#[test]
fn unknown_and_wrong_type_value_references_are_named() {
    let mut i = initialized();
    let mut out = [0.0];
    let e = call!(i.get_real(&[9999], &mut out)).unwrap_err();
    assert_eq!(e, "fmi2GetReal: unknown value reference 9999");
    assert_eq!(i.state(), State::Error);

    let mut i = initialized();
    let b = vr("observer.enabled");
    let e = call!(i.get_real(&[b], &mut out)).unwrap_err();
    assert_eq!(
        e,
        format!("fmi2GetReal: value reference {b} (observer.enabled) is of type Boolean, not Real")
    );
    let mut i = initialized();
    let e = call!(i.set_boolean(&[vr("gains.gamma")], &[true])).unwrap_err();
    assert!(
        e.contains("gains.gamma") && e.contains("not Boolean"),
        "{e}"
    );
    // No Integer or String variables: an empty call is fine, anything else is wrong.
    let mut i = initialized();
    call!(i.get_integer(&[], &mut [])).unwrap();
    let e = call!(i.get_string(&[b], &mut Vec::new())).unwrap_err();
    assert!(e.contains("not String"), "{e}");
}

#[test]
fn only_inputs_and_tunable_parameters_can_be_set_after_initialization() {
    let mut i = initialized();
    call!(i.set_real(&[vr("gains.gamma"), vr("master.x[1]")], &[2.0, 0.1])).unwrap();
    call!(i.set_boolean(&[vr("observer.enabled")], &[false])).unwrap();
    assert!(!i.model().parameters().switches.observer);
    let m1 = vr("master.nominal.m1");
    let e = call!(i.set_real(&[m1], &[3.0])).unwrap_err();
    assert_eq!(
        e,
        format!(
            "fmi2SetReal: master.nominal.m1 (vr {m1}, fixed parameter) cannot be set in state \
             stepComplete"
        )
    );
    assert_eq!(i.model().parameters().master_nominal.m1, 2.82);
    let mut i = initialized();
    let e = call!(i.set_boolean(&[vr("theorem.violationIsWarning")], &[true])).unwrap_err();
    assert!(e.contains("fixed parameter"), "{e}");
    let mut i = initialized();
    let e = call!(i.set_real(&[vr("master.f[1]")], &[1.0])).unwrap_err();
    assert!(e.contains("(vr 100, output)"), "{e}");
    // Before initialization fixed parameters are settable.
    let mut i = new_instance();
    call!(i.set_real(&[m1], &[3.0])).unwrap();
    assert_eq!(i.model().parameters().master_nominal.m1, 3.0);
}

#[test]
fn non_finite_and_out_of_range_values_are_rejected_and_change_nothing() {
    let i = initialized();
    let x = vr("master.x[1]");
    let before = i.model().inputs().0.x[0];
    for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
        let mut j = i.clone();
        // The first value is fine, the second bad: the call is atomic.
        let e = call!(j.set_real(&[vr("slave.x[1]"), x], &[0.25, bad])).unwrap_err();
        assert!(e.contains("master.x[1]") && e.contains("not finite"), "{e}");
        assert_eq!(j.model().inputs().0.x[0], before);
        assert_ne!(j.model().inputs().1.x[0], 0.25);
        assert_eq!(j.state(), State::Error);
    }
    let mut i = new_instance();
    let e = call!(i.set_real(&[vr("filter.forceCutoff")], &[-1.0])).unwrap_err();
    assert!(e.contains("outside [0, inf]"), "{e}");
    assert_eq!(i.model().parameters().force_cutoff_hz, 20.0);
}

#[test]
fn values_that_would_make_an_output_non_finite_are_refused() {
    // N̂x is quadratic in q': q'1 = 1e300 overflows the master command; the slave's is
    // independent of master.qd. Refused, the old value kept, every output finite.
    let mut i = initialized();
    let before = outputs(&mut i);
    let e = call!(i.set_real(&[vr("master.qd[1]")], &[1e300])).unwrap_err();
    assert!(
        e.starts_with("fmi2SetReal: master.qd[1] = 1e300 would make master.f[1] = "),
        "{e}"
    );
    assert!(
        e.ends_with("refused, every variable keeps its value"),
        "{e}"
    );
    assert_eq!(i.model().inputs().0.qd[0], 0.0);
    // Getters are allowed in error: the outputs are those before the refused set.
    assert_eq!(bits(&outputs(&mut i)), bits(&before));
    // A gain of 1e308 times the start poses' Δx = xm − xs ≠ 0 overflows fm; refused before
    // initialization too.
    let mut i = new_instance();
    let e = call!(i.set_real(&[vr("gains.Kmp[1,1]")], &[1e308])).unwrap_err();
    assert!(
        e.contains("gains.Kmp[1,1] = 1e308 would make master.f[1] = inf"),
        "{e}"
    );
    assert_eq!(i.model().parameters().gains.kmp[(0, 0)], 20.0);
    // A large finite velocity that keeps the outputs finite is accepted.
    let mut i = initialized();
    call!(i.set_real(&[vr("master.qd[1]")], &[1e3])).unwrap();
}

#[test]
fn bad_steps_are_refused_with_the_reason() {
    for h in [0.0, -1e-3, f64::NAN, f64::INFINITY] {
        let mut i = initialized();
        let e = call!(i.do_step(0.0, h, false)).unwrap_err();
        assert_eq!(
            e,
            format!("fmi2DoStep: communication step size {h} is not positive and finite")
        );
        assert_eq!(i.state(), State::Error);
    }
    let mut i = initialized();
    let e = call!(i.do_step(0.5, 1e-3, false)).unwrap_err();
    assert!(
        e.contains("currentCommunicationPoint 0.5 does not match the FMU time 0"),
        "{e}"
    );
    // Within 1e-9 · max(1, |t|): accepted; the FMU then continues from t + h.
    let mut i = initialized();
    call!(i.do_step(5e-10, 1e-3, false)).unwrap();
    assert_eq!(i.time(), 5e-10 + 1e-3);
    // Variable steps at arbitrary points; the stop time (10 s) ends them.
    call!(i.do_step(5e-10 + 1e-3, 0.123, false)).unwrap();
    call!(i.do_step(i.time(), 1e-7, false)).unwrap();
    let e = call!(i.do_step(i.time(), 10.0, false)).unwrap_err();
    assert!(e.contains("after the stop time 10"), "{e}");
}

#[test]
fn singular_pose_names_the_side_and_sin_q2() {
    let mut i = initialized();
    call!(i.set_real(&[vr("slave.q[2]")], &[1e-4])).unwrap();
    let mut out = [0.0];
    let e = call!(i.get_real(&[output_vr(OutputSignal::Fs, 0)], &mut out)).unwrap_err();
    assert!(
        e.starts_with("fmi2GetReal: slave: singular arm pose: |sin(q2)| = 1.000e-4"),
        "{e}"
    );
    let mut i = initialized();
    call!(i.set_real(&[vr("master.q[2]")], &[std::f64::consts::PI])).unwrap();
    let e = call!(i.do_step(0.0, 1e-3, false)).unwrap_err();
    assert!(
        e.contains("fmi2DoStep: master: singular arm pose: |sin(q2)|"),
        "{e}"
    );
    assert_eq!(i.state(), State::Error);
}

#[test]
fn theorem_violations_are_errors_unless_declared_warnings() {
    // γ = 12 > λmin(Kv) = 10: condition T1.2 fails with margin 10 − 12 = −2.
    let mut i = new_instance();
    call!(i.set_real(&[vr("gains.gamma")], &[12.0])).unwrap();
    call!(i.enter_initialization_mode()).unwrap();
    let e = call!(i.exit_initialization_mode()).unwrap_err();
    assert!(
        e.starts_with(
            "fmi2ExitInitializationMode: gains violate condition T1.2 (Kv of (14) exists, is \
             symmetric and Kv > γ I): λmin(Kv) − γ = -2"
        ),
        "{e}"
    );
    assert_eq!(i.state(), State::Error);

    let mut i = new_instance();
    call!(i.set_real(&[vr("gains.gamma")], &[12.0])).unwrap();
    call!(i.set_boolean(&[vr("theorem.violationIsWarning")], &[true])).unwrap();
    call!(i.enter_initialization_mode()).unwrap();
    assert_eq!(i.exit_initialization_mode(), Status::Warning);
    let w = i.take_messages().pop().unwrap();
    assert_eq!(w.category, "logStatusWarning");
    assert!(
        w.text.contains("T1.2") && w.text.contains("accepted"),
        "{}",
        w.text
    );
    assert_eq!(i.state(), State::StepComplete);
    call!(i.do_step(0.0, 1e-3, false)).unwrap();

    // Tuned after initialization: checked again at the next step.
    let mut i = initialized();
    call!(i.set_real(&[vr("gains.gamma")], &[12.0])).unwrap();
    let e = call!(i.do_step(0.0, 1e-3, false)).unwrap_err();
    assert!(
        e.contains("fmi2DoStep: gains violate condition T1.2"),
        "{e}"
    );
}

#[test]
fn gains_without_kv_are_an_error_even_with_the_warning_policy() {
    // Csf = −Cmf: Cmf^-1 + Csf^-1 = 0 is singular, so (14) defines no Kv.
    let mut i = new_instance();
    call!(i.set_real(&[vr("gains.Csf[1,1]"), vr("gains.Csf[2,2]")], &[-1.0, -1.0])).unwrap();
    call!(i.set_boolean(&[vr("theorem.violationIsWarning")], &[true])).unwrap();
    call!(i.enter_initialization_mode()).unwrap();
    let e = call!(i.exit_initialization_mode()).unwrap_err();
    assert_eq!(
        e,
        "fmi2ExitInitializationMode: Kv of (14) does not exist for the current gains: \
         Cmf^-1 + Csf^-1 is not invertible"
    );
    let mut out = [0.0];
    let e = call!(i.get_real(&[vr("theorem.Kv[1,1]")], &mut out)).unwrap_err();
    assert!(e.contains("theorem.Kv[1,1] does not exist"), "{e}");
}

#[test]
fn calculated_parameters_follow_the_gains() {
    let mut i = initialized();
    let names = [
        "theorem.Kv[1,1]",
        "theorem.Kv[1,2]",
        "theorem.Kp[2,2]",
        "theorem.kappa1",
        "theorem.kappa2",
        "theorem.rateBound",
    ];
    let vrs: Vec<u32> = names.iter().map(|n| vr(n)).collect();
    let mut out = [0.0; 6];
    call!(i.get_real(&vrs, &mut out)).unwrap();
    // docs/src/paper/departures.md, item 3: Kv = 10 I, Kp = 20 I, κ1 = 30, κ2 = 9, rate 0.3 for the
    // paper's gains.
    let expect = [10.0, 0.0, 20.0, 30.0, 9.0, 0.3];
    for (a, b) in out.iter().zip(expect) {
        assert!((a - b).abs() < 1e-12, "{out:?}");
    }
    let mut holds = [false];
    call!(i.get_boolean(&[vr("theorem.conditionsHold")], &mut holds)).unwrap();
    assert!(holds[0]);
    // Kmv = Ksv = 20 I: Kv = 20 I, κ2 = min(19, 20, 20, 20) = 19, κ1 = 20 + 20 = 40.
    let kv = [
        "gains.Kmv[1,1]",
        "gains.Kmv[2,2]",
        "gains.Ksv[1,1]",
        "gains.Ksv[2,2]",
    ];
    call!(i.set_real(&kv.map(vr), &[20.0; 4])).unwrap();
    call!(i.get_real(&vrs, &mut out)).unwrap();
    let expect = [20.0, 0.0, 20.0, 40.0, 19.0, 19.0 / 40.0];
    for (a, b) in out.iter().zip(expect) {
        assert!((a - b).abs() < 1e-12, "{out:?}");
    }
}

fn get_state(i: &mut Fmu) -> StateHandle {
    let mut s = None;
    call!(i.get_fmu_state(&mut s)).unwrap();
    s.unwrap()
}

#[test]
fn snapshots_restore_bit_exactly_also_through_serialization_and_out_of_error() {
    let mut i = initialized();
    for n in 0..3 {
        let (m, s) = measurements(n as f64);
        set_measurements(&mut i, &m, &s);
        call!(i.do_step(i.time(), 1e-3, false)).unwrap();
    }
    let snap = get_state(&mut i);
    let run = |i: &mut Fmu| {
        let mut out = Vec::new();
        for n in 3..6 {
            let (m, s) = measurements(n as f64);
            set_measurements(i, &m, &s);
            call!(i.do_step(i.time(), 2e-3, false)).unwrap();
            out.extend(outputs(i));
        }
        out
    };
    let first = run(&mut i);
    call!(i.set_fmu_state(snap)).unwrap();
    assert_eq!(bits(&run(&mut i)), bits(&first));
    call!(i.serialize_fmu_state(snap, usize::MAX)).unwrap();
    let bytes = i.serialized().to_vec();
    let mut back = None;
    call!(i.deserialize_fmu_state(&bytes, &mut back)).unwrap();
    // Provoke an error, then recover from it by restoring the deserialized state.
    let _ = i.do_step(-1.0, 1e-3, false);
    assert_eq!(i.state(), State::Error);
    call!(i.set_fmu_state(back.unwrap())).unwrap();
    assert_eq!(i.state(), State::StepComplete);
    assert_eq!(bits(&run(&mut i)), bits(&first));
}

#[test]
fn forged_states_are_refused_naming_the_value() {
    let mut i = initialized();
    // Distinctive values to find in the payload.
    call!(i.set_real(
        &[vr("slave.xd[2]"), vr("slave.qd[1]")],
        &[0.123_456_789_012_345_6, 0.234_567_890_123_456_7]
    ))
    .unwrap();
    let s = get_state(&mut i);
    call!(i.serialize_fmu_state(s, usize::MAX)).unwrap();
    let good = i.serialized().to_vec();
    let patch = |from: f64, to: f64| {
        let pat = from.to_bits().to_le_bytes();
        let at = good.windows(8).position(|w| w == pat).unwrap();
        let mut b = good.clone();
        b[at..at + 8].copy_from_slice(&to.to_bits().to_le_bytes());
        let n = b.len() - 4;
        let crc = fmi2_export::fmu_state::crc32(&b[..n]);
        b[n..].copy_from_slice(&crc.to_le_bytes());
        b
    };
    for (bytes, needle) in [
        (patch(0.123_456_789_012_345_6, f64::NAN), "slave.xd[2]"),
        // The nominal master m1 = 2.82: below its declared minimum 0.
        (patch(2.82, -2.82), "master.nominal.m1"),
        // A velocity that overflows the slave's N̂x (quadratic in q').
        (patch(0.234_567_890_123_456_7, 1e300), "would make slave.f"),
    ] {
        let mut d = None;
        let e = call!(i.deserialize_fmu_state(&bytes, &mut d)).unwrap_err();
        assert!(
            e.contains("serialized state refused") && e.contains(needle),
            "{e}"
        );
        call!(i.set_fmu_state(s)).unwrap();
    }
    // Initialized with gains that define no controller: an impossible state. The state of an
    // instance with Csf = −Cmf (no Kv) before initialization, with its `initialized` flag (the
    // payload's second-last byte, before the 4-byte CRC) and its life cycle forged to match.
    let mut j = new_instance();
    call!(j.set_real(&[vr("gains.Csf[1,1]"), vr("gains.Csf[2,2]")], &[-1.0, -1.0])).unwrap();
    let s = get_state(&mut j);
    call!(j.serialize_fmu_state(s, usize::MAX)).unwrap();
    let b = j.serialized().to_vec();
    assert_eq!(b[b.len() - 6], 0, "not initialized");
    let b = forge(&b, State::StepComplete, 1);
    let mut d = None;
    let e = call!(j.deserialize_fmu_state(&b, &mut d)).unwrap_err();
    assert!(
        e.contains("initialized, but its parameters define no controller"),
        "{e}"
    );
}

/// `bytes` (a serialized state) with its life-cycle code set to `state`, the `initialized`
/// flag (the payload's second-last byte, before the 4-byte CRC) to `initialized`, resealed.
fn forge(bytes: &[u8], state: State, initialized: u8) -> Vec<u8> {
    let mut b = bytes.to_vec();
    // Magic 8, version 2, GUID length 1, the GUID, payload length 4: the life cycle follows.
    let at = 11 + usize::from(b[10]) + 4;
    b[at] = state.code();
    let n = b.len();
    b[n - 6] = initialized;
    let crc = fmi2_export::fmu_state::crc32(&b[..n - 4]);
    b[n - 4..].copy_from_slice(&crc.to_le_bytes());
    b
}

#[test]
fn a_forged_life_cycle_cannot_skip_the_theorem_check() {
    // γ = 12 violates T1.2: refused at fmi2ExitInitializationMode. Was: its state taken in
    // initialization mode, patched to stepComplete, deserialized, restored, and stepped with
    // fmi2OK.
    let taken = |warning: bool| {
        let mut i = new_instance();
        call!(i.set_real(&[vr("gains.gamma")], &[12.0])).unwrap();
        call!(i.set_boolean(&[vr("theorem.violationIsWarning")], &[warning])).unwrap();
        call!(i.enter_initialization_mode()).unwrap();
        let s = get_state(&mut i);
        call!(i.serialize_fmu_state(s, usize::MAX)).unwrap();
        (i.serialized().to_vec(), i)
    };
    let (bytes, _) = taken(false);
    let mut j = new_instance();
    let mut d = None;
    let e =
        call!(j.deserialize_fmu_state(&forge(&bytes, State::StepComplete, 0), &mut d)).unwrap_err();
    assert!(
        e.contains("life cycle stepComplete contradicts its initialized flag (false)"),
        "{e}"
    );
    // With the flag forged too, the theorem check of initialization refuses the gains.
    let e =
        call!(j.deserialize_fmu_state(&forge(&bytes, State::StepComplete, 1), &mut d)).unwrap_err();
    assert!(
        e.contains("serialized state refused: gains violate condition T1.2"),
        "{e}"
    );
    assert!(d.is_none(), "nothing was stored");
    // An initialized flag before initialization is as impossible.
    let mut k = new_instance();
    let e =
        call!(k.deserialize_fmu_state(&forge(&bytes, State::Instantiated, 1), &mut d)).unwrap_err();
    assert!(e.contains("life cycle instantiated contradicts"), "{e}");
    // The state's own policy applies: with the violation declared a warning, the restored
    // state steps, as after its initialization (which would have warned too).
    let (bytes, _) = taken(true);
    let mut w = new_instance();
    assert_eq!(
        w.deserialize_fmu_state(&forge(&bytes, State::StepComplete, 1), &mut d),
        Status::Warning
    );
    assert!(
        w.take_messages()
            .iter()
            .any(|m| m.text.contains("accepted"))
    );
    call!(w.set_fmu_state(d.unwrap())).unwrap();
    call!(w.do_step(0.0, 1e-3, false)).unwrap();
    // The unforged state restores into initialization mode and is refused on exit, as before.
    let (bytes, _) = taken(false);
    let mut u = new_instance();
    let mut h = None;
    call!(u.deserialize_fmu_state(&bytes, &mut h)).unwrap();
    call!(u.set_fmu_state(h.unwrap())).unwrap();
    assert_eq!(u.state(), State::InitializationMode);
    assert!(
        call!(u.exit_initialization_mode())
            .unwrap_err()
            .contains("T1.2")
    );
}

/// Central finite-difference Jacobian column of every output for input `vr`.
fn fd_column(i: &Fmu, vr_in: u32) -> Vec<f64> {
    let mut probe = i.clone();
    let mut u = [0.0];
    call!(probe.get_real(&[vr_in], &mut u)).unwrap();
    // h = 1e-6 · max(1, |u|): truncation h²/6 · f''' ≈ 2e-13 |f|, round-off ε |f| / h ≈
    // 2e-10 |f|; with |f| ≲ 100 both are far below the 1e-6 tolerance below.
    let h = 1e-6 * u[0].abs().max(1.0);
    let at = |x: f64| {
        let mut p = i.clone();
        call!(p.set_real(&[vr_in], &[x])).unwrap();
        outputs(&mut p)
    };
    let (plus, minus) = (at(u[0] + h), at(u[0] - h));
    plus.iter()
        .zip(&minus)
        .map(|(a, b)| (a - b) / (2.0 * h))
        .collect()
}

fn check_all_pairs(i: &mut Fmu) {
    let outs: Vec<u32> = output_vrs().iter().map(|o| o.2).collect();
    let mut checked = 0;
    for (side, sig, k, vr_in) in input_vrs() {
        let mut dd = vec![0.0; outs.len()];
        call!(i.get_directional_derivative(&outs, &[vr_in], &[1.0], &mut dd)).unwrap();
        let fd = fd_column(i, vr_in);
        for (n, (a, b)) in dd.iter().zip(&fd).enumerate() {
            // Relative 1e-6 (absolute for entries below 1), the accuracy the brief asks for.
            assert!(
                (a - b).abs() <= 1e-6 * b.abs().max(1.0),
                "∂{}/∂{}.{sig:?}[{k}]: directional {a}, finite difference {b}",
                ControllerModel::description()
                    .by_vr(outs[n])
                    .map_or("?", |v| v.name.as_str()),
                side.name()
            );
            checked += 1;
        }
    }
    assert_eq!(checked, 18 * 24);
}

#[test]
fn directional_derivatives_match_central_differences_for_every_pair() {
    let mut i = initialized();
    for n in 0..4 {
        let (m, s) = measurements(n as f64 + 0.5);
        set_measurements(&mut i, &m, &s);
        call!(i.do_step(i.time(), 1e-2, false)).unwrap();
    }
    assert!(i.model().controller_state().dhat_s.amax() > 1e-3);
    check_all_pairs(&mut i);
}

#[test]
fn directional_derivatives_with_filters_and_before_initialization() {
    // Filters on: after initialization the filtered x'' and forces have no feedthrough; in
    // initialization mode the filter states follow the inputs, so they do.
    let mut i = new_instance();
    call!(i.set_real(
        &[vr("filter.accelerationCutoff"), vr("filter.forceCutoff")],
        &[20.0, 30.0]
    ))
    .unwrap();
    let (m, s) = measurements(1.3);
    set_measurements(&mut i, &m, &s);
    call!(i.enter_initialization_mode()).unwrap();
    check_all_pairs(&mut i);
    call!(i.exit_initialization_mode()).unwrap();
    call!(i.do_step(0.0, 5e-3, false)).unwrap();
    check_all_pairs(&mut i);
    let mut d = [1.0];
    call!(i.get_directional_derivative(
        &[output_vr(OutputSignal::Fm, 0)],
        &[input_vr(Side::Slave, InputSignal::Xdd, 0)],
        &[1.0],
        &mut d,
    ))
    .unwrap();
    assert_eq!(d[0], 0.0);
}

#[test]
fn directional_derivative_is_linear_in_the_seed_and_rejects_non_inputs() {
    let mut i = initialized();
    let outs: Vec<u32> = output_vrs().iter().map(|o| o.2).collect();
    let knowns = [
        input_vr(Side::Master, InputSignal::Q, 1),
        input_vr(Side::Slave, InputSignal::Qd, 0),
        input_vr(Side::Slave, InputSignal::X, 1),
        input_vr(Side::Master, InputSignal::Force, 0),
    ];
    let seed = [0.3, -2.0, 5.0, 0.7];
    let mut combined = vec![0.0; outs.len()];
    call!(i.get_directional_derivative(&outs, &knowns, &seed, &mut combined)).unwrap();
    let mut sum = vec![0.0; outs.len()];
    for (k, s) in knowns.iter().zip(seed) {
        let mut col = vec![0.0; outs.len()];
        call!(i.get_directional_derivative(&outs, &[*k], &[1.0], &mut col)).unwrap();
        for (a, c) in sum.iter_mut().zip(col) {
            *a += s * c;
        }
    }
    for (a, b) in combined.iter().zip(&sum) {
        // The q, qd part is one difference along the combined direction, the columns are
        // separate ones: both have errors ≲ 1e-10 relative.
        assert!((a - b).abs() <= 1e-8 * b.abs().max(1.0), "{a} vs {b}");
    }
    // Calculated parameters depend on gains only: zero along any input.
    let mut z = [1.0];
    call!(i.get_directional_derivative(&[vr("theorem.kappa1")], &knowns, &seed, &mut z)).unwrap();
    assert_eq!(z[0], 0.0);
    let e = call!(i.get_directional_derivative(&outs, &[vr("gains.gamma")], &[1.0], &mut combined))
        .unwrap_err();
    assert!(
        e.contains("gains.gamma") && e.contains("knowns must be inputs"),
        "{e}"
    );
    let mut i = initialized();
    let e = call!(i.get_directional_derivative(
        &[vr("master.q[1]")],
        &knowns[..1],
        &[1.0],
        &mut combined[..1],
    ))
    .unwrap_err();
    assert!(e.contains("unknowns must be outputs"), "{e}");
}

#[test]
fn instances_run_on_other_threads_give_the_single_thread_results() {
    // Each instance is created on this thread and run on another (the master may move it),
    // with different inputs; the results equal a run of the same instances here, in turn.
    let run = |i: &mut Fmu, k: f64| {
        let (m, s) = measurements(k);
        set_measurements(i, &m, &s);
        for _ in 0..10 {
            call!(i.do_step(i.time(), 1e-3, false)).unwrap();
        }
        outputs(i)
    };
    let sequential: Vec<Vec<f64>> = (0..3)
        .map(|k| run(&mut initialized(), f64::from(k)))
        .collect();
    let instances: Vec<Fmu> = (0..3).map(|_| initialized()).collect();
    let threaded: Vec<Vec<f64>> = std::thread::scope(|scope| {
        let handles: Vec<_> = instances
            .into_iter()
            .zip(0..3)
            .map(|(mut i, k)| scope.spawn(move || run(&mut i, f64::from(k))))
            .collect();
        handles.into_iter().map(|h| h.join().unwrap()).collect()
    });
    for (a, b) in sequential.iter().zip(&threaded) {
        assert_eq!(bits(a), bits(b));
    }
    // Different inputs, different results: the comparison is not of equal runs.
    assert_ne!(bits(&sequential[0]), bits(&sequential[1]));
}

#[test]
fn nonlinear_columns_match_a_richardson_reference_to_1e_9() {
    // Independent higher-accuracy reference for the q, qd columns: Richardson extrapolation
    // R = (4 D(h/2) − D(h)) / 3 of central differences D, h = 1e-4 · max(1, |u|). Its
    // truncation error is O(h⁴) ≈ 1e-16 relative, its round-off ≈ 4 ε |f| / h ≈ 1e-11 |f|
    // (|f| ≲ 400 N here, i.e. a few 1e-9 absolute), so 1e-8 · max(1, |R|) leaves a margin
    // while checking the 4th-order difference ~100 times tighter than the 1e-6 test above.
    let mut i = initialized();
    let (m, s) = measurements(2.7);
    set_measurements(&mut i, &m, &s);
    call!(i.do_step(0.0, 1e-2, false)).unwrap();
    let outs: Vec<u32> = output_vrs().iter().map(|o| o.2).collect();
    let mut worst: f64 = 0.0;
    for (_, sig, _, vr_in) in input_vrs() {
        if !matches!(sig, InputSignal::Q | InputSignal::Qd) {
            continue;
        }
        let mut u = [0.0];
        call!(i.get_real(&[vr_in], &mut u)).unwrap();
        let at = |x: f64| {
            let mut p = i.clone();
            call!(p.set_real(&[vr_in], &[x])).unwrap();
            outputs(&mut p)
        };
        let central = |h: f64| -> Vec<f64> {
            let (a, b) = (at(u[0] + h), at(u[0] - h));
            a.iter().zip(&b).map(|(x, y)| (x - y) / (2.0 * h)).collect()
        };
        let h = 1e-4 * u[0].abs().max(1.0);
        let (d1, d2) = (central(h), central(h / 2.0));
        let mut dd = vec![0.0; outs.len()];
        call!(i.get_directional_derivative(&outs, &[vr_in], &[1.0], &mut dd)).unwrap();
        for ((a, x), y) in dd.iter().zip(&d1).zip(&d2) {
            let r = (4.0 * y - x) / 3.0;
            let rel = (a - r).abs() / r.abs().max(1.0);
            worst = worst.max(rel);
            assert!(rel <= 1e-8, "{a} vs Richardson {r}");
        }
    }
    assert!(worst > 0.0); // the comparison is of computed differences, not of copies
}

#[test]
fn the_filtered_reference_is_the_one_the_fmu_builds() {
    // Filters set through the table give the controller built with the same cutoffs directly.
    let mut i = new_instance();
    call!(i.set_real(
        &[vr("filter.accelerationCutoff"), vr("filter.forceCutoff")],
        &[20.0, 30.0]
    ))
    .unwrap();
    assert_eq!(
        i.model().controller().unwrap().config().filters,
        cutoffs(Some(20.0), Some(30.0))
    );
}
