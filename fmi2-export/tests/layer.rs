//! The layer's checks through the safe API, on the test models of `support`.

mod support;

use fmi2_export::*;
use support::*;

#[test]
fn the_test_models_fit_the_layer() {
    assert_eq!(check_model::<Accumulator>(), Vec::<String>::new());
    assert_eq!(check_model::<Stateless>(), Vec::<String>::new());
}

#[test]
fn instantiation_refuses_blank_names_and_foreign_guids() {
    let env = |name: &str| Environment {
        instance_name: name.into(),
        resource_location: None,
        logging_on: false,
    };
    let guid = Accumulator::description().guid();
    for name in ["", " ", "\t\n "] {
        let e = Instance::<Accumulator>::instantiate(env(name), guid).unwrap_err();
        assert!(
            e.contains("instanceName") && e.contains("empty or blank"),
            "{e}"
        );
    }
    let e = Instance::<Accumulator>::instantiate(env("a"), "{not-this-one}").unwrap_err();
    assert!(e.contains("GUID {not-this-one} does not match"), "{e}");
    // The stateless model's GUID is another model's.
    let e = Instance::<Accumulator>::instantiate(env("a"), Stateless::description().guid())
        .unwrap_err();
    assert!(e.contains("does not match"), "{e}");
    assert!(Instance::<Accumulator>::instantiate(env(" a "), guid).is_ok());
}

#[test]
fn a_life_cycle_integrates_and_reports_state_changes() {
    let mut i = instance::<Accumulator>(true);
    assert_eq!(i.setup_experiment(None, 1.0, Some(2.0)), Status::Ok);
    assert_eq!(i.enter_initialization_mode(), Status::Ok);
    assert_eq!(i.time(), 1.0);
    assert_eq!(i.set_real(&[U], &[3.0]), Status::Ok);
    assert_eq!(i.exit_initialization_mode(), Status::Ok);
    let m = i.take_messages();
    assert!(
        m.iter().any(|m| m.category == "logEvents"
            && m.text == "fmi2ExitInitializationMode: initializationMode -> stepComplete"),
        "{m:?}"
    );
    assert!(
        m.iter()
            .any(|m| m.category == "logCalls" && m.text == "fmi2SetReal: OK")
    );
    // x' = u = 3 over 4 steps of 0.25 s: x = 3, y = x + k u = 3 + 2·3 = 9 (exact in binary).
    let mut t = 1.0;
    for _ in 0..4 {
        assert_eq!(i.do_step(t, 0.25, false), Status::Ok);
        t += 0.25;
    }
    let mut y = [0.0; 2];
    assert_eq!(i.get_real(&[X, Y], &mut y), Status::Ok);
    assert_eq!(y, [3.0, 9.0]);
    let mut last = 0.0;
    assert_eq!(
        i.get_real_status(StatusKind::LastSuccessfulTime, &mut last),
        Status::Ok
    );
    assert_eq!(last, 2.0);
    assert_eq!(i.terminate(), Status::Ok);
    assert_eq!(i.state(), State::Terminated);
    assert_eq!(i.reset(), Status::Ok);
    assert_eq!((i.state(), i.time()), (State::Instantiated, 0.0));
    let mut k = [0.0];
    assert_eq!(i.enter_initialization_mode(), Status::Ok);
    assert_eq!(i.get_real(&[X], &mut k), Status::Ok);
    assert_eq!(k, [0.0], "reset restores the start values");
}

#[test]
fn illegal_calls_keep_the_state_other_errors_move_to_error() {
    let mut i = instance::<Accumulator>(false);
    assert_eq!(i.do_step(0.0, 1.0, false), Status::Error);
    assert_eq!(
        last_message(&mut i),
        "illegal call sequence: fmi2DoStep may not be called in state instantiated"
    );
    assert_eq!(i.state(), State::Instantiated);
    assert_eq!(i.get_real(&[Y], &mut [0.0]), Status::Error);
    assert_eq!(i.state(), State::Instantiated);
    let mut i = ready::<Accumulator>(None);
    assert_eq!(i.get_real(&[999], &mut [0.0]), Status::Error);
    assert_eq!(
        last_message(&mut i),
        "fmi2GetReal: unknown value reference 999"
    );
    assert_eq!(i.state(), State::Error);
    // In error: inspection, state restore, reset and free only.
    assert_eq!(i.get_real(&[X], &mut [0.0]), Status::Ok);
    assert_eq!(i.do_step(0.0, 1.0, false), Status::Error);
    assert!(last_message(&mut i).contains("in state error"));
    assert_eq!(i.reset(), Status::Ok);
}

#[test]
fn value_references_are_checked_for_type_and_settability() {
    let mut i = ready::<Accumulator>(None);
    assert_eq!(i.get_real(&[ENABLED], &mut [0.0]), Status::Error);
    assert_eq!(
        last_message(&mut i),
        "fmi2GetReal: value reference 6 (enabled) is of type Boolean, not Real"
    );
    let mut i = ready::<Accumulator>(None);
    // The enumeration is read with fmi2GetInteger; a Real vr is refused there.
    let mut v = [0];
    assert_eq!(i.get_integer(&[MODE, LIMIT], &mut [0, 0]), Status::Ok);
    assert_eq!(i.get_integer(&[U], &mut v), Status::Error);
    assert!(last_message(&mut i).contains("(u) is of type Real, not Integer"));
    // After initialization: inputs and tunable parameters only.
    let mut i = ready::<Accumulator>(None);
    assert_eq!(i.set_real(&[K, U], &[3.0, 1.0]), Status::Ok);
    assert_eq!(i.set_integer(&[LIMIT], &[5]), Status::Error);
    assert_eq!(
        last_message(&mut i),
        "fmi2SetInteger: limit (vr 5, fixed parameter) cannot be set in state stepComplete"
    );
    for (vr, role) in [(Y, "output"), (GAIN2, "calculated parameter")] {
        let mut i = ready::<Accumulator>(None);
        assert_eq!(i.set_real(&[vr], &[1.0]), Status::Error);
        assert!(last_message(&mut i).contains(role));
    }
    // Before initialization, fixed parameters are settable; outputs never.
    let mut i = instance::<Accumulator>(false);
    assert_eq!(i.set_integer(&[LIMIT], &[5]), Status::Ok);
    assert_eq!(i.set_real(&[Y], &[1.0]), Status::Error);
}

#[test]
fn values_are_checked_before_the_model_sees_any() {
    for (bad, needle) in [
        (
            f64::NAN,
            "value NaN for u (vr 0) is not finite; value unchanged",
        ),
        (
            f64::INFINITY,
            "value inf for u (vr 0) is not finite; value unchanged",
        ),
        (
            100.5,
            "value 100.5 for u (vr 0) is outside [-100, 100]; value unchanged",
        ),
    ] {
        let mut i = ready::<Accumulator>(None);
        // The first value is fine, the second bad: the call is atomic.
        assert_eq!(i.set_real(&[K, U], &[5.0, bad]), Status::Error);
        let m = last_message(&mut i);
        assert!(m.ends_with(needle), "{m}");
        assert_eq!(i.model().k, 2.0, "nothing applied");
    }
    let mut i = instance::<Accumulator>(false);
    assert_eq!(i.set_integer(&[MODE], &[3]), Status::Error);
    assert_eq!(
        last_message(&mut i),
        "fmi2SetInteger: value 3 for mode (vr 4) is not an item of Mode: 1 (integrate), \
         2 (hold); value unchanged"
    );
    let mut i = instance::<Accumulator>(false);
    assert_eq!(i.set_integer(&[LIMIT], &[0]), Status::Error);
    assert!(last_message(&mut i).contains("outside [1, 1000]"));
    let mut i = instance::<Accumulator>(false);
    assert_eq!(i.set_integer(&[MODE], &[2]), Status::Ok);
    assert_eq!(i.model().mode, 2);
}

#[test]
fn the_layer_never_returns_a_non_finite_real() {
    let mut i = instance::<Accumulator>(false);
    assert_eq!(i.set_string(&[LABEL], &["nan".to_string()]), Status::Ok);
    assert_eq!(i.enter_initialization_mode(), Status::Ok);
    let mut y = [0.0];
    assert_eq!(i.get_real(&[Y], &mut y), Status::Error);
    assert_eq!(
        last_message(&mut i),
        "fmi2GetReal: y (vr 1) evaluated to NaN; the FMU never returns a non-finite value"
    );
}

#[test]
fn strings_round_trip() {
    let mut i = instance::<Accumulator>(false);
    let mut out = Vec::new();
    assert_eq!(i.set_string(&[LABEL], &["a & b".to_string()]), Status::Ok);
    assert_eq!(i.enter_initialization_mode(), Status::Ok);
    assert_eq!(i.get_string(&[LABEL, LABEL], &mut out), Status::Ok);
    assert_eq!(out, ["a & b", "a & b"]);
}

#[test]
fn step_size_communication_point_and_stop_time_are_checked() {
    for h in [0.0, -1.0, f64::NAN, f64::INFINITY] {
        let mut i = ready::<Accumulator>(None);
        assert_eq!(i.do_step(0.0, h, false), Status::Error);
        assert_eq!(
            last_message(&mut i),
            format!("fmi2DoStep: communication step size {h} is not positive and finite")
        );
    }
    let mut i = ready::<Accumulator>(None);
    assert_eq!(i.do_step(0.5, 0.1, false), Status::Error);
    assert!(
        last_message(&mut i)
            .contains("currentCommunicationPoint 0.5 does not match the FMU time 0")
    );
    // Within 1e-9 · max(1, |t|) a drifted point is accepted; the FMU continues from t + h.
    let mut i = ready::<Accumulator>(None);
    assert_eq!(i.do_step(5e-10, 0.5, false), Status::Ok);
    assert_eq!(i.time(), 5e-10 + 0.5);
    // Stop time 1: ten steps of 0.1 end at 0.9999999999999999 (accumulated round-off), inside
    // the tolerance; one more step ends at 1.1 > 1 + 1e-9 and is refused.
    let mut i = ready::<Accumulator>(Some(1.0));
    let mut t = 0.0;
    for _ in 0..10 {
        assert_eq!(i.do_step(t, 0.1, false), Status::Ok);
        t += 0.1;
    }
    assert_eq!(i.do_step(t, 0.1, false), Status::Error);
    let m = last_message(&mut i);
    assert!(
        m.contains("after the stop time 1") && m.contains("stopTimeDefined"),
        "{m}"
    );
    // A step ending exactly at stop + 0.5e-9 is within the rounding allowance.
    let mut i = ready::<Accumulator>(Some(1.0));
    assert_eq!(i.do_step(0.0, 1.0 + 0.5e-9, false), Status::Ok);
    let mut i = ready::<Accumulator>(Some(1.0));
    assert_eq!(i.do_step(0.0, 1.0 + 2e-9, false), Status::Error);
}

#[test]
fn a_discarded_step_fails_the_step_and_reports_termination() {
    let mut i = instance::<Accumulator>(false);
    assert_eq!(i.set_integer(&[LIMIT], &[1]), Status::Ok);
    assert_eq!(i.set_real(&[U], &[3.0]), Status::Ok);
    assert_eq!(i.enter_initialization_mode(), Status::Ok);
    assert_eq!(i.exit_initialization_mode(), Status::Ok);
    assert_eq!(i.do_step(0.0, 0.25, false), Status::Ok); // x = 0.75
    assert_eq!(i.do_step(0.25, 0.25, false), Status::Discard); // x would be 1.5 > 1
    let m = i.take_messages();
    assert_eq!(m.last().map(|m| m.category), Some("logStatusDiscard"));
    assert!(
        m[m.len() - 1]
            .text
            .contains("fmi2DoStep: x would reach 1.5")
    );
    assert_eq!(i.state(), State::StepFailed);
    let mut t = 0.0;
    assert_eq!(
        i.get_real_status(StatusKind::LastSuccessfulTime, &mut t),
        Status::Ok
    );
    assert_eq!(t, 0.25);
    let mut terminated = false;
    assert_eq!(
        i.get_boolean_status(StatusKind::Terminated, &mut terminated),
        Status::Ok
    );
    assert!(terminated);
    assert_eq!(i.terminate(), Status::Ok);
}

#[test]
fn warnings_come_back_as_fmi2warning_with_a_message() {
    let mut i = instance::<Accumulator>(false);
    assert_eq!(i.set_real(&[K], &[0.0]), Status::Ok);
    assert_eq!(i.enter_initialization_mode(), Status::Ok);
    assert_eq!(i.exit_initialization_mode(), Status::Warning);
    let m = i.take_messages();
    assert_eq!(m.len(), 1);
    assert_eq!(
        (m[0].status, m[0].category, m[0].text.as_str()),
        (
            Status::Warning,
            "logStatusWarning",
            "fmi2ExitInitializationMode: k = 0 makes y independent of u"
        )
    );
    assert_eq!(i.state(), State::StepComplete);
}

#[test]
fn debug_logging_switches_categories() {
    let mut i = instance::<Accumulator>(false);
    // loggingOn false: calls and events are off, errors on.
    assert_eq!(i.setup_experiment(None, 0.0, None), Status::Ok);
    assert!(i.take_messages().is_empty());
    assert_eq!(i.set_debug_logging(true, &["logCalls"]), Status::Ok);
    assert_eq!(i.enter_initialization_mode(), Status::Ok);
    let m: Vec<String> = i.take_messages().into_iter().map(|m| m.text).collect();
    // The switch itself is the first call logged.
    assert_eq!(
        m,
        ["fmi2SetDebugLogging: OK", "fmi2EnterInitializationMode: OK"]
    );
    assert_eq!(i.set_debug_logging(false, &[]), Status::Ok);
    assert_eq!(i.do_step(0.0, 1.0, false), Status::Error);
    assert!(
        i.take_messages().is_empty(),
        "every category off, errors included"
    );
    assert_eq!(i.set_debug_logging(true, &[]), Status::Ok);
    assert_eq!(
        i.set_debug_logging(true, &["logNoSuchThing"]),
        Status::Warning
    );
    let m = last_message(&mut i);
    assert!(
        m.contains("\"logNoSuchThing\"") && m.contains("logCalls"),
        "{m}"
    );
}

#[test]
fn directional_derivatives_check_roles_and_seeds() {
    let mut i = ready::<Accumulator>(None);
    // ∂y/∂u = k = 2: a seed of 1.5 gives 3; x and gain2 do not depend on u.
    let mut d = [9.0; 3];
    assert_eq!(
        i.get_directional_derivative(&[Y, X, GAIN2], &[U], &[1.5], &mut d),
        Status::Ok
    );
    assert_eq!(d, [3.0, 0.0, 0.0]);
    let mut i = ready::<Accumulator>(None);
    assert_eq!(
        i.get_directional_derivative(&[Y], &[K], &[1.0], &mut d[..1]),
        Status::Error
    );
    assert_eq!(
        last_message(&mut i),
        "fmi2GetDirectionalDerivative: k (vr 3) cannot be a known of a directional \
         derivative: the knowns must be inputs"
    );
    let mut i = ready::<Accumulator>(None);
    assert_eq!(
        i.get_directional_derivative(&[U], &[U], &[1.0], &mut d[..1]),
        Status::Error
    );
    assert!(last_message(&mut i).contains("the unknowns must be outputs or calculated parameters"));
    let mut i = ready::<Accumulator>(None);
    assert_eq!(
        i.get_directional_derivative(&[Y], &[U], &[f64::NAN], &mut d[..1]),
        Status::Error
    );
    assert!(last_message(&mut i).contains("seed NaN for u (vr 0) is not finite"));
}

#[test]
fn optional_functions_refuse_and_keep_the_state() {
    let mut i = ready::<Stateless>(None);
    let mut s = None;
    for status in [
        i.get_fmu_state(&mut s),
        i.get_directional_derivative(&[1], &[0], &[1.0], &mut [0.0]),
        i.set_real_input_derivatives(&[0], &[1], &[0.0]),
        i.get_real_output_derivatives(&[1], &[1], &mut [0.0]),
        i.cancel_step(),
    ] {
        assert_eq!(status, Status::Error);
    }
    let m: Vec<String> = i.take_messages().into_iter().map(|m| m.text).collect();
    assert!(m[0].starts_with("fmi2GetFMUstate: not supported: canGetAndSetFMUstate is false"));
    assert!(m[1].contains("providesDirectionalDerivative is false"));
    assert!(m[2].contains("canInterpolateInputs is false"));
    assert!(m[3].contains("maxOutputDerivativeOrder is 0"));
    assert!(m[4].contains("no step in progress to cancel"));
    assert_eq!(
        i.state(),
        State::StepComplete,
        "unsupported calls change nothing"
    );
    assert_eq!(i.get_status(StatusKind::DoStepStatus), Status::Discard);
    assert!(last_message(&mut i).contains("fmi2DoStepStatus is not provided"));
    assert_eq!(i.do_step(0.0, 1.0, false), Status::Ok);
}

#[test]
fn fmu_states_are_handles_of_this_instance_only() {
    let mut i = ready::<Accumulator>(None);
    assert_eq!(i.set_real(&[U], &[1.0]), Status::Ok);
    assert_eq!(i.do_step(0.0, 0.5, false), Status::Ok);
    let mut s = None;
    assert_eq!(i.get_fmu_state(&mut s), Status::Ok);
    let h = s.unwrap();
    assert_eq!(i.do_step(0.5, 0.5, false), Status::Ok);
    assert_eq!(i.model().x, 1.0);
    assert_eq!(i.set_fmu_state(h), Status::Ok);
    assert_eq!((i.model().x, i.time()), (0.5, 0.5));
    // Overwrite in place: the same handle now holds t = 1.
    assert_eq!(i.do_step(0.5, 0.5, false), Status::Ok);
    let mut same = Some(h);
    assert_eq!(i.get_fmu_state(&mut same), Status::Ok);
    assert_eq!(same, Some(h));
    // A state of another instance, a made-up handle, a freed handle: refused, named.
    let mut other = ready::<Accumulator>(None);
    let mut foreign = None;
    assert_eq!(other.get_fmu_state(&mut foreign), Status::Ok);
    for bad in [foreign.unwrap(), StateHandle(42)] {
        assert_eq!(i.set_fmu_state(bad), Status::Error);
        assert!(last_message(&mut i).contains("is not a live FMU state of this instance"));
        assert_eq!(i.set_fmu_state(h), Status::Ok, "recovery by a good state");
    }
    let mut free = Some(h);
    assert_eq!(i.free_fmu_state(&mut free), Status::Ok);
    assert_eq!(free, None);
    let mut again = Some(h);
    assert_eq!(i.free_fmu_state(&mut again), Status::Error);
    assert!(last_message(&mut i).contains(&format!("{:#x}", h.0)));
    assert_eq!(i.live_fmu_states(), 0);
}

#[test]
fn serialized_states_round_trip_and_forged_ones_are_refused() {
    let mut i = ready::<Accumulator>(Some(5.0));
    assert_eq!(i.set_real(&[U, K], &[0.1, 3.0]), Status::Ok);
    assert_eq!(i.do_step(0.0, 0.3, false), Status::Ok);
    let mut s = None;
    assert_eq!(i.get_fmu_state(&mut s), Status::Ok);
    let h = s.unwrap();
    let mut size = 0;
    assert_eq!(i.serialized_fmu_state_size(h, &mut size), Status::Ok);
    assert_eq!(i.serialize_fmu_state(h, size - 1), Status::Error);
    assert!(last_message(&mut i).contains(&format!("buffer of {} bytes given", size - 1)));
    let mut i = ready::<Accumulator>(Some(5.0));
    assert_eq!(i.set_real(&[U, K], &[0.1, 3.0]), Status::Ok);
    assert_eq!(i.do_step(0.0, 0.3, false), Status::Ok);
    let mut s = None;
    assert_eq!(i.get_fmu_state(&mut s), Status::Ok);
    assert_eq!(i.serialize_fmu_state(s.unwrap(), usize::MAX), Status::Ok);
    let bytes = i.serialized().to_vec();
    // Into a fresh instance: time, life cycle and model state come back bit for bit.
    let mut j = instance::<Accumulator>(false);
    let mut d = None;
    assert_eq!(j.deserialize_fmu_state(&bytes, &mut d), Status::Ok);
    assert_eq!(j.set_fmu_state(d.unwrap()), Status::Ok);
    assert_eq!(j.state(), State::StepComplete);
    assert_eq!(j.time().to_bits(), 0.3f64.to_bits());
    assert_eq!(j.model(), i.model());
    // A forged payload: k = 11 outside [0, 10] (re-sealed with a valid checksum).
    let at = bytes
        .windows(8)
        .position(|w| w == 3.0f64.to_bits().to_le_bytes())
        .unwrap();
    let mut forged = bytes.clone();
    forged[at..at + 8].copy_from_slice(&11.0f64.to_bits().to_le_bytes());
    let n = forged.len() - 4;
    let crc = fmu_state::crc32(&forged[..n]);
    forged[n..].copy_from_slice(&crc.to_le_bytes());
    let mut j = instance::<Accumulator>(false);
    let mut d = None;
    assert_eq!(j.deserialize_fmu_state(&forged, &mut d), Status::Error);
    assert_eq!(
        last_message(&mut j),
        "fmi2DeSerializeFMUstate: serialized state refused: value 11 for k (vr 3) is \
         outside [0, 10]; value unchanged"
    );
    assert_eq!(d, None);
}
