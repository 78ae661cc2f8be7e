//! The packaged FMU through the C ABI (dlopen via `fmi2-import`, function types of `fmi2-sys`):
//! life cycles, several instances and threads, FMU states, every error case of the FMU's
//! brief, equality with the native controller, directional derivatives, exported symbols.

#[path = "fmu_support.rs"]
mod support;

use fmi2_sys::{fmi2DoStepStatus, fmi2LastSuccessfulTime, fmi2ModelExchange};
use fmi2_import::{HostError, Instance, InstanceOptions, Status};
use nalgebra::Vector2;
use support::*;
use teleop_core::{
    ControllerConfig, ControllerState, DobController, FilterCutoffs, Gains, Measurement, Switches,
    TwoLinkArm, TwoLinkParams,
};

/// The failed call of a result that must be an FMI error.
fn call_error<T: std::fmt::Debug>(r: Result<T, HostError>) -> fmi2_import::CallError {
    match r {
        Err(HostError::Call(c)) => c,
        other => panic!("expected an FMI call error, got {other:?}"),
    }
}

/// Asserts an `fmi2Error` whose logged messages mention every needle.
fn assert_error<T: std::fmt::Debug>(
    r: Result<T, HostError>,
    needles: &[&str],
) -> fmi2_import::CallError {
    let c = call_error(r);
    assert_eq!(c.status, Status::Error, "{c}");
    for n in needles {
        assert!(c.mentions(n), "message should mention {n:?}: {c}");
    }
    assert!(
        c.messages
            .iter()
            .any(|m| m.status == Status::Error && m.category == "logStatusError"),
        "{c}"
    );
    c
}

fn set_inputs(i: &mut Instance, u: &[f64; 24]) {
    i.set_real(&vrs(&inputs()), u).unwrap();
}

fn read_outputs(i: &mut Instance) -> Vec<f64> {
    let v = vrs(&outputs());
    let mut out = vec![0.0; v.len()];
    i.get_real(&v, &mut out).unwrap();
    out
}

/// Runs `n` steps of `h` from the instance's time `t0` with inputs `input_at(t, k)`,
/// returning the outputs read after each input set.
fn drive(i: &mut Instance, t0: f64, n: usize, h: f64, k: f64) -> Vec<Vec<f64>> {
    let mut t = t0;
    let mut rows = Vec::with_capacity(n);
    for _ in 0..n {
        set_inputs(i, &input_at(t, k));
        rows.push(read_outputs(i));
        i.do_step(t, h).unwrap();
        t += h;
    }
    rows
}

fn bits(rows: &[Vec<f64>]) -> Vec<Vec<u64>> {
    rows.iter()
        .map(|r| r.iter().map(|v| v.to_bits()).collect())
        .collect()
}

#[test]
fn identity_and_exported_symbols_are_exactly_the_cosimulation_set() {
    let f = fmu();
    assert_eq!(f.version(), fmi2_sys::FMI2_VERSION);
    assert_eq!(f.types_platform(), fmi2_sys::FMI2_TYPES_PLATFORM);
    assert_eq!(f.description().model_identifier, "dob_teleop");
    assert!(f.description().capability("canGetAndSetFMUstate"));
    assert!(f.description().capability("providesDirectionalDerivative"));
    let out = std::process::Command::new("nm")
        .args(["-D", "--defined-only"])
        .arg(f.library_path())
        .output()
        .expect("nm (binutils) runs");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    // Every dynamic symbol the library defines, whatever its type (functions `T`, data ...).
    let mut defined: Vec<String> = String::from_utf8_lossy(&out.stdout)
        .lines()
        .filter_map(|l| l.split_whitespace().last().map(str::to_owned))
        .collect();
    defined.sort();
    let mut expected: Vec<String> = fmi2_sys::COSIMULATION_FUNCTIONS
        .iter()
        .map(|s| s.to_string())
        .collect();
    expected.sort();
    assert_eq!(defined, expected);
}

#[test]
fn full_life_cycle_with_terminate_reset_and_reinitialization() {
    let mut i = instance("life-cycle");
    assert_eq!(i.setup_experiment(0.0, Some(1.0)).unwrap(), Status::Ok);
    i.enter_initialization_mode().unwrap();
    set_inputs(&mut i, &input_at(0.0, 0.0));
    assert_eq!(i.exit_initialization_mode().unwrap(), Status::Ok);
    let first = drive(&mut i, 0.0, 200, 1e-3, 0.0);
    // fmi2GetRealStatus(fmi2LastSuccessfulTime) is the time reached: 200 steps of 1 ms,
    // accumulated by the FMU as t + h exactly as here.
    let mut t = 0.0;
    for _ in 0..200 {
        t += 1e-3;
    }
    assert_eq!(i.real_status(fmi2LastSuccessfulTime).unwrap(), t);
    i.terminate().unwrap();
    // After terminate, stepping is an illegal call naming function and state.
    assert_error(
        i.do_step(t, 1e-3),
        &["illegal call sequence", "fmi2DoStep", "terminated"],
    );
    // Reset: back to instantiated with the start values; the same run gives the same bits.
    i.reset().unwrap();
    i.setup_experiment(0.0, Some(1.0)).unwrap();
    i.enter_initialization_mode().unwrap();
    set_inputs(&mut i, &input_at(0.0, 0.0));
    i.exit_initialization_mode().unwrap();
    let again = drive(&mut i, 0.0, 200, 1e-3, 0.0);
    assert_eq!(bits(&first), bits(&again));
    // The observers moved (the run is not trivially constant): dHat differs from its start 0.
    let dhat = vr("master.dHat[1]");
    let mut d = [0.0];
    i.get_real(&[dhat], &mut d).unwrap();
    assert!(d[0].abs() > 1e-6, "{}", d[0]);
}

#[test]
fn two_instances_are_independent() {
    let mut a = ready("two-a", &[]);
    let mut b = ready("two-b", &[("gains.Lm[1,1]", 40.0)]);
    let ra = drive(&mut a, 0.0, 100, 1e-3, 1.0);
    let rb = drive(&mut b, 0.0, 100, 1e-3, 1.0);
    // Same inputs, different observer gain: the estimates differ...
    assert_ne!(ra[99][4], rb[99][4]);
    // ...and `a` alone, interleaved with nothing, reproduces its own run bit for bit.
    let mut c = ready("two-c", &[]);
    assert_eq!(bits(&drive(&mut c, 0.0, 100, 1e-3, 1.0)), bits(&ra));
}

#[test]
fn instances_stepped_concurrently_equal_sequential_runs() {
    let seeds = [0.0, 1.0, 2.0, 3.0];
    let sequential: Vec<_> = seeds
        .iter()
        .map(|&k| drive(&mut ready("seq", &[]), 0.0, 300, 1e-3, k))
        .collect();
    let instances: Vec<Instance> = seeds.iter().map(|_| ready("par", &[])).collect();
    let parallel: Vec<_> = std::thread::scope(|s| {
        let handles: Vec<_> = instances
            .into_iter()
            .zip(seeds)
            .map(|(mut inst, k)| s.spawn(move || drive(&mut inst, 0.0, 300, 1e-3, k)))
            .collect();
        handles.into_iter().map(|h| h.join().unwrap()).collect()
    });
    for (a, b) in sequential.iter().zip(&parallel) {
        assert_eq!(bits(a), bits(b));
    }
}

#[test]
fn fmu_state_get_set_and_serialize_round_trips_are_bit_exact() {
    let mut i = ready("state", &[("filter.accelerationCutoff", 20.0)]);
    drive(&mut i, 0.0, 150, 1e-3, 0.5);
    let t1 = i.real_status(fmi2LastSuccessfulTime).unwrap();
    let s = i.get_fmu_state().unwrap();
    let bytes = i.serialize_fmu_state(&s).unwrap();
    let original = drive(&mut i, t1, 100, 1e-3, 0.5);
    // Restore the in-memory state: the continuation repeats bit for bit.
    i.set_fmu_state(&s).unwrap();
    assert_eq!(i.real_status(fmi2LastSuccessfulTime).unwrap(), t1);
    assert_eq!(bits(&drive(&mut i, t1, 100, 1e-3, 0.5)), bits(&original));
    // Through the serialized bytes, into the same and into another instance.
    let d = i.deserialize_fmu_state(&bytes).unwrap();
    assert_eq!(i.serialize_fmu_state(&d).unwrap(), bytes);
    i.set_fmu_state(&d).unwrap();
    assert_eq!(bits(&drive(&mut i, t1, 100, 1e-3, 0.5)), bits(&original));
    let mut other = instance("state-other");
    let d2 = other.deserialize_fmu_state(&bytes).unwrap();
    other.set_fmu_state(&d2).unwrap();
    assert_eq!(
        bits(&drive(&mut other, t1, 100, 1e-3, 0.5)),
        bits(&original)
    );
    // Overwriting an existing state (fmi2GetFMUstate with a non-null state).
    let mut s2 = i.get_fmu_state().unwrap();
    let t2 = i.real_status(fmi2LastSuccessfulTime).unwrap();
    drive(&mut i, t2, 10, 1e-3, 0.5);
    i.update_fmu_state(&mut s2).unwrap();
    let t3 = i.real_status(fmi2LastSuccessfulTime).unwrap();
    i.set_fmu_state(&s2).unwrap();
    assert_eq!(i.real_status(fmi2LastSuccessfulTime).unwrap(), t3);
    i.free_fmu_state(s).unwrap();
    i.free_fmu_state(d).unwrap();
    // A state of another instance is refused by the host before reaching the FMU.
    assert!(matches!(
        i.set_fmu_state(&d2),
        Err(HostError::Argument { .. })
    ));
}

/// CRC-32 (IEEE 802.3, reflected, polynomial 0xEDB88320), bitwise: an implementation
/// independent of the FMU's, to forge well-formed but foreign or future-version states.
fn crc32(bytes: &[u8]) -> u32 {
    let mut crc = !0u32;
    for &b in bytes {
        crc ^= u32::from(b);
        for _ in 0..8 {
            crc = if crc & 1 != 0 {
                (crc >> 1) ^ 0xEDB8_8320
            } else {
                crc >> 1
            };
        }
    }
    !crc
}

fn reseal(mut b: Vec<u8>) -> Vec<u8> {
    let n = b.len() - 4;
    let c = crc32(&b[..n]);
    b[n..].copy_from_slice(&c.to_le_bytes());
    b
}

#[test]
fn bad_serialized_states_are_refused_naming_the_problem() {
    // The standard check value of CRC-32: "123456789" → 0xCBF43926.
    assert_eq!(crc32(b"123456789"), 0xCBF4_3926);
    let mut i = ready("bad-state", &[]);
    drive(&mut i, 0.0, 10, 1e-3, 0.0);
    let s = i.get_fmu_state().unwrap();
    let good = i.serialize_fmu_state(&s).unwrap();
    // The FMU's own checksum is the standard CRC-32 of everything before it.
    assert_eq!(reseal(good.clone()), good);
    let mut corrupted = good.clone();
    let mid = corrupted.len() / 2;
    corrupted[mid] ^= 0x40;
    assert_error(
        i.deserialize_fmu_state(&corrupted),
        &["corrupted", "CRC-32"],
    );
    let mut i = ready("bad-state-2", &[]);
    assert_error(
        i.deserialize_fmu_state(&good[..good.len() - 7]),
        &["truncated"],
    );
    let mut i = ready("bad-state-3", &[]);
    // Layout: magic (8), version (2), GUID length (1), GUID: change one GUID character.
    let mut foreign = good.clone();
    foreign[12] = if foreign[12] == b'0' { b'1' } else { b'0' };
    let guid = fmu().description().guid.clone();
    assert_error(
        i.deserialize_fmu_state(&reseal(foreign)),
        &["belongs to FMU", &guid],
    );
    let mut i = ready("bad-state-4", &[]);
    let mut future = good.clone();
    future[8..10].copy_from_slice(&99u16.to_le_bytes());
    assert_error(i.deserialize_fmu_state(&reseal(future)), &["version 99"]);
    let mut i = ready("bad-state-5", &[]);
    assert_error(
        i.deserialize_fmu_state(b"not a state at all, just some bytes"),
        &["magic"],
    );
}

#[test]
fn value_reference_errors_unknown_wrong_type_not_settable_non_finite() {
    let mut i = ready("vr-errors", &[]);
    assert_error(
        i.set_real(&[9999], &[1.0]),
        &["unknown value reference 9999"],
    );
    let mut i = ready("vr-errors-2", &[]);
    let mut out = [0.0];
    assert_error(
        i.get_real(&[vr("observer.enabled")], &mut out),
        &["observer.enabled", "Boolean", "fmi2GetReal"],
    );
    let mut i = ready("vr-errors-3", &[]);
    let mut b = [false];
    assert_error(
        i.get_boolean(&[vr("master.q[1]")], &mut b),
        &["master.q[1]", "Real"],
    );
    // A fixed parameter after initialization; a tunable one is accepted.
    let mut i = ready("vr-errors-4", &[]);
    assert_eq!(
        i.set_real(&[vr("gains.Kmv[1,1]")], &[12.0]).unwrap(),
        Status::Ok
    );
    assert_error(
        i.set_real(&[vr("master.nominal.m1")], &[3.0]),
        &["master.nominal.m1", "fixed parameter"],
    );
    let mut i = ready("vr-errors-5", &[]);
    assert_error(
        i.set_real(&[vr("master.f[1]")], &[1.0]),
        &["master.f[1]", "output"],
    );
    // NaN and infinite inputs are refused and the value is unchanged.
    for bad in [f64::NAN, f64::INFINITY] {
        let mut i = ready("vr-errors-6", &[]);
        let q = vr("master.q[1]");
        let mut before = [0.0];
        i.get_real(&[q], &mut before).unwrap();
        assert_error(i.set_real(&[q], &[bad]), &["master.q[1]", "not finite"]);
        let mut after = [0.0];
        // Getters remain allowed in the error state (FMI 2.0.4 state machine).
        i.get_real(&[q], &mut after).unwrap();
        assert_eq!(before[0].to_bits(), after[0].to_bits());
    }
    // Integer and String: there are none; an empty call is fine, any vr is refused.
    let mut i = ready("vr-errors-7", &[]);
    assert_eq!(i.get_integer(&[], &mut []).unwrap(), Status::Ok);
    assert_error(
        i.get_integer(&[0], &mut [0]),
        &["fmi2GetInteger", "Integer"],
    );
    let mut i = ready("vr-errors-8", &[]);
    assert_error(
        i.set_string(&[12345], &["x"]),
        &["unknown value reference 12345"],
    );
}

#[test]
fn step_errors_size_communication_point_singular_pose() {
    for h in [0.0, -1e-3, f64::NAN] {
        let mut i = ready("step-size", &[]);
        assert_error(i.do_step(0.0, h), &["fmi2DoStep", "step size"]);
    }
    let mut i = ready("step-time", &[]);
    assert_error(i.do_step(0.5, 1e-3), &["currentCommunicationPoint", "0.5"]);
    // Within the documented tolerance 1e-9·max(1, |t|) a drifted point is accepted.
    let mut i = ready("step-time-2", &[]);
    assert_eq!(i.do_step(0.0 + 5e-10, 1e-3).unwrap(), Status::Ok);
    // A stretched slave arm (q2 = 0): |sin q2| below the tolerance, at getReal and doStep.
    let mut i = ready("singular", &[]);
    i.set_real(&[vr("slave.q[2]")], &[0.0]).unwrap();
    let mut f = [0.0];
    assert_error(
        i.get_real(&[vr("slave.f[1]")], &mut f),
        &["slave", "singular", "sin"],
    );
    let mut i = ready("singular-2", &[]);
    i.set_real(&[vr("master.q[2]")], &[std::f64::consts::PI])
        .unwrap();
    assert_error(i.do_step(0.0, 1e-3), &["master", "singular"]);
}

#[test]
fn theorem_violation_is_an_error_or_with_the_switch_a_warning() {
    // γ = 20 > λmin(Kv) = 10 with the paper's gains: condition T1.2 fails.
    let mut i = instance("theorem");
    i.setup_experiment(0.0, None).unwrap();
    i.enter_initialization_mode().unwrap();
    i.set_real(&[vr("gains.gamma")], &[20.0]).unwrap();
    assert_error(i.exit_initialization_mode(), &["T1.2", "Kv"]);
    let mut i = instance("theorem-warning");
    i.setup_experiment(0.0, None).unwrap();
    i.enter_initialization_mode().unwrap();
    i.set_real(&[vr("gains.gamma")], &[20.0]).unwrap();
    i.set_boolean(&[vr("theorem.violationIsWarning")], &[true])
        .unwrap();
    assert_eq!(i.exit_initialization_mode().unwrap(), Status::Warning);
    let log = i.log();
    assert!(
        log.iter().any(|m| m.status == Status::Warning
            && m.category == "logStatusWarning"
            && m.message.contains("T1.2")),
        "{log:?}"
    );
    // The calculated parameter reports it too.
    let mut ok = [true];
    i.get_boolean(&[vr("theorem.conditionsHold")], &mut ok)
        .unwrap();
    assert!(!ok[0]);
    // Cmf singular: Kv of (14) does not exist, an error whatever the switch.
    let mut i = instance("no-kv");
    i.setup_experiment(0.0, None).unwrap();
    i.enter_initialization_mode().unwrap();
    i.set_boolean(&[vr("theorem.violationIsWarning")], &[true])
        .unwrap();
    let cmf: Vec<u32> = [
        "gains.Cmf[1,1]",
        "gains.Cmf[1,2]",
        "gains.Cmf[2,1]",
        "gains.Cmf[2,2]",
    ]
    .iter()
    .map(|n| vr(n))
    .collect();
    i.set_real(&cmf, &[1.0, 1.0, 1.0, 1.0]).unwrap();
    assert_error(i.exit_initialization_mode(), &["Cmf"]);
}

#[test]
fn illegal_sequences_unsupported_functions_and_status_queries() {
    let mut i = instance("sequence");
    assert_error(
        i.do_step(0.0, 1e-3),
        &["illegal call sequence: fmi2DoStep may not be called in state instantiated"],
    );
    let mut i = instance("sequence-2");
    assert_error(
        i.exit_initialization_mode(),
        &["fmi2ExitInitializationMode", "instantiated"],
    );
    let mut i = ready("unsupported", &[]);
    assert_error(
        i.set_real_input_derivatives(&[vr("master.q[1]")], &[1], &[0.0]),
        &["canInterpolateInputs"],
    );
    let mut i = ready("unsupported-2", &[]);
    let mut d = [0.0];
    assert_error(
        i.get_real_output_derivatives(&[vr("master.f[1]")], &[1], &mut d),
        &["maxOutputDerivativeOrder"],
    );
    let mut i = ready("unsupported-3", &[]);
    assert_eq!(call_error(i.cancel_step()).status, Status::Error);
    let mut i = ready("status", &[]);
    i.do_step(0.0, 2.5e-3).unwrap();
    assert_eq!(i.real_status(fmi2LastSuccessfulTime).unwrap(), 2.5e-3);
    let c = call_error(i.status(fmi2DoStepStatus));
    assert_eq!(c.status, Status::Discard);
    assert!(!c.messages.is_empty(), "{c}");
}

#[test]
fn instantiate_refuses_other_types_and_foreign_guids_and_messages_are_well_formed() {
    let f = fmu();
    let mut me = InstanceOptions::new("model-exchange");
    me.fmu_type = fmi2ModelExchange;
    let c = call_error(f.instantiate(&me));
    assert!(c.mentions("fmi2CoSimulation"), "{c}");
    // A GUID with `%`: the logger is a printf format, so it must arrive as `%%`.
    let mut foreign = InstanceOptions::new("foreign-guid");
    foreign.guid = Some("{100%-not-this-fmu}".into());
    let c = call_error(f.instantiate(&foreign));
    let m = c
        .messages
        .iter()
        .find(|m| m.message.contains("{100%-not-this-fmu}"))
        .expect("named");
    assert!(m.raw.contains("{100%%-not-this-fmu}"), "{m:?}");
    assert!(!m.unformatted_conversions, "{m:?}");
    // The instance name is copied: the host overwrites its buffer right after
    // fmi2Instantiate, yet later messages carry the original name.
    let mut i = ready("copied-name-%d", &[]);
    let _ = i.do_step(7.0, 1e-3);
    let log = i.log();
    assert!(!log.is_empty());
    assert!(
        log.iter().all(|m| m.instance_name == "copied-name-%d"),
        "{log:?}"
    );
    assert!(log.iter().all(|m| !m.unformatted_conversions), "{log:?}");
    // componentEnvironment came back: no message of these instances went astray.
    assert!(
        fmi2_import::logging::stray_messages()
            .iter()
            .all(|m| m.instance_name != "copied-name-%d" && m.instance_name != "foreign-guid")
    );
}

#[test]
fn debug_logging_categories_filter_messages() {
    let mut opts = InstanceOptions::new("logging");
    opts.logging_on = true;
    let mut i = fmu().instantiate(&opts).unwrap();
    i.set_debug_logging(true, &["logCalls"]).unwrap();
    i.setup_experiment(0.0, None).unwrap();
    assert!(
        i.log()
            .iter()
            .any(|m| m.category == "logCalls" && m.message.contains("fmi2SetupExperiment"))
    );
    i.set_debug_logging(false, &[]).unwrap();
    i.clear_log();
    i.enter_initialization_mode().unwrap();
    assert!(
        i.log().iter().all(|m| m.category != "logCalls"),
        "{:?}",
        i.log()
    );
    // An unknown category is reported (a warning naming it, once warnings are on again:
    // `false` with no category switched every category off).
    i.set_debug_logging(true, &[]).unwrap();
    i.clear_log();
    assert_eq!(
        i.set_debug_logging(true, &["noSuchCategory"]).unwrap(),
        Status::Warning
    );
    assert!(
        i.log().iter().any(|m| m.message.contains("noSuchCategory")),
        "{:?}",
        i.log()
    );
}

/// The native controller with the FMU's start values (modelDescription: the paper's gains
/// and nominal parameters, g = 9.81, tolerance 1e-3) and the given filters.
fn native(filters: FilterCutoffs) -> DobController<2, TwoLinkArm, TwoLinkArm> {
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

fn measurements(u: &[f64; 24]) -> (Measurement<2>, Measurement<2>) {
    let side = |o: usize| {
        let v = |k: usize| Vector2::new(u[o + 2 * k], u[o + 2 * k + 1]);
        Measurement {
            q: v(0),
            qd: v(1),
            x: v(2),
            xd: v(3),
            xdd: v(4),
            force: v(5),
        }
    };
    (side(0), side(12))
}

#[test]
fn outputs_equal_the_native_controller_on_an_input_trajectory() {
    for (cutoff, filters) in [
        (0.0, FilterCutoffs::default()),
        (
            20.0,
            FilterCutoffs {
                acceleration_hz: Some(20.0),
                force_hz: Some(20.0),
                form: teleop_core::FilterForm::ZohState,
            },
        ),
    ] {
        let c = native(filters);
        let mut i = instance("native-equality");
        i.setup_experiment(0.0, None).unwrap();
        i.enter_initialization_mode().unwrap();
        i.set_real(
            &[vr("filter.accelerationCutoff"), vr("filter.forceCutoff")],
            &[cutoff, cutoff],
        )
        .unwrap();
        let u0 = input_at(0.0, 0.3);
        set_inputs(&mut i, &u0);
        i.exit_initialization_mode().unwrap();
        let (m0, s0) = measurements(&u0);
        let mut st = ControllerState::initial(&m0, &s0);
        let mut t = 0.0;
        let (mut exact, mut total) = (0usize, 0usize);
        for k in 0..500 {
            // Variable steps between 0.5 and 1.5 ms.
            let h = 1e-3 * (1.0 + 0.5 * (0.37 * k as f64).sin());
            let u = input_at(t, 0.3);
            let (m, s) = measurements(&u);
            set_inputs(&mut i, &u);
            let got = read_outputs(&mut i);
            let ev = c.evaluate(&st, &m, &s).unwrap();
            let o = ev.output;
            let want: Vec<f64> = [
                o.fm, o.tau_m, o.dhat_m, o.fs, o.tau_s, o.dhat_s, o.dx, o.dxd, o.df,
            ]
            .iter()
            .flat_map(|v| [v[0], v[1]])
            .collect();
            for (g, w) in got.iter().zip(&want) {
                // Same arithmetic in the same order: equal bits expected; 1e-12 relative is
                // the brief's bound for a different evaluation order.
                assert!(
                    (g - w).abs() <= 1e-12 * w.abs().max(1.0),
                    "k {k}: {g} vs {w}"
                );
                exact += usize::from(g.to_bits() == w.to_bits());
                total += 1;
            }
            st = c.advance(&st, &m, &s, &ev, h).unwrap();
            i.do_step(t, h).unwrap();
            t += h;
        }
        assert_eq!(
            exact, total,
            "cutoff {cutoff}: {exact} of {total} outputs bit-identical"
        );
    }
}

#[test]
fn directional_derivatives_equal_central_differences_for_every_pair() {
    for cutoff in [0.0, 20.0] {
        let mut i = instance("directional");
        i.setup_experiment(0.0, None).unwrap();
        i.enter_initialization_mode().unwrap();
        i.set_real(
            &[vr("filter.accelerationCutoff"), vr("filter.forceCutoff")],
            &[cutoff, cutoff],
        )
        .unwrap();
        i.exit_initialization_mode().unwrap();
        // A state away from the start: observers and filters moved.
        drive(&mut i, 0.0, 50, 1e-3, 0.7);
        let u = input_at(0.05, 0.7);
        support::assert_directional_derivatives_are_central_differences(
            &mut i,
            &vrs(&inputs()),
            &vrs(&outputs()),
            &inputs(),
            &outputs(),
            &u,
            |i, u| set_inputs(i, u.try_into().unwrap()),
            read_outputs,
            &format!("cutoff {cutoff}"),
        );
    }
}

#[test]
fn every_declared_capability_holds_in_the_packaged_binary() {
    // The flags are read from the packaged modelDescription.xml and each is checked by what
    // the binary does, not against the code that wrote them.
    let d = fmu().description();
    let flag = |name: &str| d.capability(name);
    let number = |name: &str| d.capabilities.get(name).map(String::as_str);
    // canBeInstantiatedOnlyOncePerProcess = false: two instances live at the same time.
    assert!(!flag("canBeInstantiatedOnlyOncePerProcess"));
    let mut a = ready("caps-a", &[]);
    let mut b = ready("caps-b", &[]);
    // canHandleVariableCommunicationStepSize: steps of 1, 2.5 and 0.3 ms in a row.
    assert!(flag("canHandleVariableCommunicationStepSize"));
    drive(&mut a, 0.0, 1, 1e-3, 0.0);
    a.do_step(1e-3, 2.5e-3).unwrap();
    a.do_step(3.5e-3, 3e-4).unwrap();
    // canGetAndSetFMUstate / canSerializeFMUstate: a state taken, serialized, restored.
    assert!(flag("canGetAndSetFMUstate") && flag("canSerializeFMUstate"));
    let s = a.get_fmu_state().unwrap();
    let bytes = a.serialize_fmu_state(&s).unwrap();
    let r = b.deserialize_fmu_state(&bytes).unwrap();
    b.set_fmu_state(&r).unwrap();
    assert_eq!(b.real_status(fmi2LastSuccessfulTime).unwrap(), 3.8e-3);
    // providesDirectionalDerivative: ∂error.dx[1]/∂master.x[1] = 1 exactly (Δx = xm − xs).
    assert!(flag("providesDirectionalDerivative"));
    let mut dd = [0.0];
    a.get_directional_derivative(&[vr("error.dx[1]")], &[vr("master.x[1]")], &[1.0], &mut dd)
        .unwrap();
    assert_eq!(dd, [1.0]);
    // canInterpolateInputs = false, maxOutputDerivativeOrder = 0: both functions refuse.
    assert!(!flag("canInterpolateInputs"));
    assert_error(
        a.set_real_input_derivatives(&[vr("master.q[1]")], &[1], &[0.0]),
        &["canInterpolateInputs"],
    );
    assert_eq!(number("maxOutputDerivativeOrder"), Some("0"));
    let mut b = ready("caps-c", &[]);
    assert_error(
        b.get_real_output_derivatives(&[vr("master.f[1]")], &[1], &mut dd),
        &["maxOutputDerivativeOrder"],
    );
    // canRunAsynchronuously = false: fmi2DoStep completes, no step is ever pending.
    assert!(!flag("canRunAsynchronuously"));
    let mut c = ready("caps-d", &[]);
    assert_eq!(c.do_step(0.0, 1e-3).unwrap(), Status::Ok);
    assert_eq!(
        call_error(c.status(fmi2DoStepStatus)).status,
        Status::Discard
    );
    assert_eq!(call_error(c.cancel_step()).status, Status::Error);
}

#[test]
fn the_round_one_defects_are_gone_from_the_packaged_binary() {
    // A blank instance name is refused (FMI 2.0 requires a non-empty name).
    let c = call_error(fmu().instantiate(&InstanceOptions::new("  ")));
    assert!(c.mentions("empty or blank"), "{c}");
    // An input that would make an output non-finite is refused; the old value is kept.
    let mut i = ready("non-finite", &[]);
    let qd = vr("master.qd[1]");
    assert_error(
        i.set_real(&[qd], &[1e300]),
        &["master.qd[1] = 1e300", "refused"],
    );
    let mut v = [f64::NAN];
    i.get_real(&[qd], &mut v).unwrap();
    assert_eq!(v, [0.0]);
    // fmi2DoStep past a defined stop time is an error.
    let mut i = instance("stop-time");
    i.setup_experiment(0.0, Some(2e-3)).unwrap();
    i.enter_initialization_mode().unwrap();
    i.exit_initialization_mode().unwrap();
    i.do_step(0.0, 1e-3).unwrap();
    i.do_step(1e-3, 1e-3).unwrap();
    assert_error(i.do_step(2e-3, 1e-3), &["after the stop time"]);
}
