// The rapier site FMUs through their C ABI, in-process (the exported `fmi2…` functions of the
// cdylib crate), included by `fmus/master_site_rapier/tests/c_abi.rs`,
// `fmus/slave_site_rapier/tests/c_abi.rs` and their three-link twins
// (`fmus/*_site_rapier_3link/tests/c_abi.rs`) with `fmu` the crate, `SIDE` its arm, `N` its
// joints and `contact_case()` the rigid-wall contact scenario's start values (through the one
// mapping, `plant_fmu::start_values` or `three_link::scenario_start_values`) with the native
// site they describe:
// - every parameter set from the rigid-wall contact scenario,
//   then bit for bit the native `plant_rapier::RapierSite` of that scenario over a recorded
//   command sequence (the slave pushed into the wall);
// - FMU state get/set: the future after fmi2SetFMUstate is bit-identical to the one after
//   fmi2GetFMUstate; serialization is refused (canSerializeFMUstate = false);
// - directional derivatives: the affine response before the first step, zero after it;
// - allocations (a counting allocator per thread): fmi2SetReal, fmi2GetReal and the
//   directional derivatives allocate nothing; fmi2DoStep allocates in rapier's pipeline
//   (measured: 21 allocations per internal step on the free master, 21-23 on the slave in
//   wall contact; printed), and returns all of it (no growth of live memory over the steps).

use fmi2_sys::*;
use modeldesc::Start;
use std::ffi::CString;
type Vector<const M: usize> = nalgebra::SVector<f64, M>;
use teleop_sim::plant::Side;
use teleop_sim::site::{Site, SiteCommand};

include!("counting_allocator.rs");

fn description() -> &'static modeldesc::ModelDescription {
    <SiteFmuModel as fmi2_export::Model>::description()
}

fn vr(name: &str) -> u32 {
    description()
        .by_name(name)
        .unwrap_or_else(|| panic!("no variable {name}"))
        .value_reference
}

/// The recorded command sequence `[f[1..N], tau[1..N]]`: a push of about 30 N along +x (the
/// slave meets the wall 0.1 m to its right within ~0.3 s), with every input varying (for
/// `N = 3` a small torque on `φ` and on the wrist joint besides the two-link sequence).
fn command(k: usize) -> Vec<f64> {
    let t = k as f64 * 1e-3;
    let f = [
        30.0 + 5.0 * (3.0 * t).sin(),
        -2.0 + 2.0 * (5.0 * t).cos(),
        0.05 * (4.0 * t).sin(),
    ];
    let tau = [
        0.5 * (2.0 * t).sin(),
        -0.3 * (7.0 * t).cos(),
        0.02 * (3.0 * t).cos(),
    ];
    f[..N].iter().chain(&tau[..N]).copied().collect()
}

/// The input names `f[1..N]`, `tau[1..N]`.
fn input_names() -> Vec<String> {
    ["f", "tau"]
        .iter()
        .flat_map(|n| (1..=N).map(move |i| format!("{n}[{i}]")))
        .collect()
}

/// The native site's command of period `k`.
fn site_command(k: usize) -> SiteCommand<N> {
    let u = command(k);
    SiteCommand {
        f: Vector::<N>::from_fn(|i, _| u[i]),
        tau: Vector::<N>::from_fn(|i, _| u[N + i]),
    }
}

struct Fmu {
    c: fmi2Component,
    _sink: std::sync::Arc<fmi2_import::logging::LogSink>,
    _functions: Box<fmi2CallbackFunctions>,
}

impl Fmu {
    /// Instantiated with every parameter `starts` gives (by name, from the one mapping),
    /// initialized.
    fn new(starts: &[(String, Start)]) -> Self {
        let sink = fmi2_import::logging::LogSink::new();
        let functions = Box::new(fmi2CallbackFunctions {
            logger: fmi2_import::logging::logger(),
            allocateMemory: None,
            freeMemory: None,
            stepFinished: None,
            componentEnvironment: sink.environment(),
        });
        let guid = CString::new(description().guid()).unwrap();
        // SAFETY: valid strings and callbacks that outlive the instance; one thread; arrays of
        // the stated lengths.
        let c = unsafe {
            let c = fmu::fmi2Instantiate(
                c"site".as_ptr(),
                fmi2CoSimulation,
                guid.as_ptr(),
                std::ptr::null(),
                &*functions,
                fmi2False,
                fmi2False,
            );
            assert!(!c.is_null());
            for (name, start) in starts {
                let r = [vr(name)];
                let status = match start {
                    Start::Real(v) => fmu::fmi2SetReal(c, r.as_ptr(), 1, [*v].as_ptr()),
                    Start::Integer(v) | Start::Enumeration(v) => {
                        fmu::fmi2SetInteger(c, r.as_ptr(), 1, [*v].as_ptr())
                    }
                    other => panic!("{name}: unexpected start {other:?}"),
                };
                assert_eq!(status, fmi2OK, "setting {name}");
            }
            assert_eq!(fmu::fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0), fmi2OK);
            assert_eq!(fmu::fmi2EnterInitializationMode(c), fmi2OK);
            assert_eq!(fmu::fmi2ExitInitializationMode(c), fmi2OK);
            c
        };
        Self {
            c,
            _sink: sink,
            _functions: functions,
        }
    }

    /// Sets the command of period `k`, steps 1 ms and returns every output's bits.
    fn step(&self, k: usize, outputs: &[u32]) -> Vec<u64> {
        let inputs: Vec<u32> = input_names().iter().map(|n| vr(n)).collect();
        let u = command(k);
        let mut y = vec![0.0; outputs.len()];
        // SAFETY: live instance, arrays of the stated lengths.
        unsafe {
            assert_eq!(fmu::fmi2SetReal(self.c, inputs.as_ptr(), 2 * N, u.as_ptr()), fmi2OK);
            assert_eq!(
                fmu::fmi2DoStep(self.c, k as f64 * 1e-3, 1e-3, fmi2True),
                fmi2OK
            );
            assert_eq!(
                fmu::fmi2GetReal(self.c, outputs.as_ptr(), outputs.len(), y.as_mut_ptr()),
                fmi2OK
            );
        }
        y.iter().map(|v| v.to_bits()).collect()
    }
}

impl Drop for Fmu {
    fn drop(&mut self) {
        // SAFETY: the instance is live and freed once.
        unsafe { fmu::fmi2FreeInstance(self.c) }
    }
}

fn output_names() -> Vec<String> {
    let force = match SIDE {
        Side::Master => "fh",
        Side::Slave => "fe",
    };
    let mut names: Vec<String> = ["q", "qd", "x", "xd", "xdd", force]
        .iter()
        .flat_map(|n| (1..=N).map(move |i| format!("{n}[{i}]")))
        .collect();
    if SIDE == Side::Slave {
        names.extend((1..=N).map(|i| format!("contact.force[{i}]")));
        names.push("contact.penetration".into());
    }
    names
}

#[test]
fn the_c_abi_equals_the_native_rapier_site_bit_for_bit() {
    let (starts, mut native) = contact_case();
    let f = Fmu::new(&starts);
    let names = output_names();
    let outputs: Vec<u32> = names.iter().map(|n| vr(n)).collect();
    let mut touched = 0.0f64;
    for k in 0..800 {
        native.set_command(&site_command(k));
        native.step(1e-3).unwrap();
        let y = f.step(k, &outputs);
        let sn = native.sensors();
        let c = native.contact();
        let mut want: Vec<f64> = [sn.q, sn.qd, sn.x, sn.xd, sn.xdd, sn.force]
            .iter()
            .flat_map(|v| v.iter().copied())
            .collect();
        if SIDE == Side::Slave {
            want.extend(c.force.iter().copied());
            want.push(c.penetration);
        }
        for (j, w) in want.iter().enumerate() {
            assert_eq!(y[j], w.to_bits(), "{} at step {k}", names[j]);
        }
        touched = touched.max(c.force.norm());
    }
    if SIDE == Side::Slave {
        assert!(touched > 5.0, "the slave pushed into the wall ({touched} N)");
    }
}

#[test]
fn a_restored_fmu_state_gives_a_bit_identical_future() {
    let f = Fmu::new(&contact_case().0);
    let outputs: Vec<u32> = output_names().iter().map(|n| vr(n)).collect();
    for k in 0..300 {
        f.step(k, &outputs);
    }
    let mut state: fmi2FMUstate = std::ptr::null_mut();
    // SAFETY: live instance, a valid out pointer.
    unsafe { assert_eq!(fmu::fmi2GetFMUstate(f.c, &mut state), fmi2OK) };
    let reference: Vec<Vec<u64>> = (300..500).map(|k| f.step(k, &outputs)).collect();
    // SAFETY: the state belongs to this live instance.
    unsafe { assert_eq!(fmu::fmi2SetFMUstate(f.c, state), fmi2OK) };
    let again: Vec<Vec<u64>> = (300..500).map(|k| f.step(k, &outputs)).collect();
    assert_eq!(again, reference);
    // No serialization (canSerializeFMUstate = false).
    let mut size = 0usize;
    // SAFETY: live instance and state, a valid out pointer.
    unsafe {
        assert_ne!(fmu::fmi2SerializedFMUstateSize(f.c, state, &mut size), fmi2OK);
        assert_eq!(fmu::fmi2FreeFMUstate(f.c, &mut state), fmi2OK);
    }
}

#[test]
fn directional_derivatives_are_the_affine_response_before_the_first_step_and_zero_after() {
    let (starts, mut native) = contact_case();
    let f = Fmu::new(&starts);
    let unknowns: Vec<u32> = (1..=N).map(|i| vr(&format!("xdd[{i}]"))).collect();
    let knowns = [vr("f[1]")];
    let mut d = [0.0; N];
    // SAFETY: live instance, arrays of the stated lengths.
    unsafe {
        assert_eq!(
            fmu::fmi2GetDirectionalDerivative(f.c, unknowns.as_ptr(), N, knowns.as_ptr(), 1, [1.0].as_ptr(), d.as_mut_ptr()),
            fmi2OK
        );
    }
    // x'' is affine in f: the response to a unit f[1], from two native evaluations (exact up
    // to the round-off of two N×N products and a difference of accelerations of ~10 m/s²).
    let a = native.sensors().xdd;
    native.set_command(&SiteCommand {
        f: Vector::<N>::from_fn(|i, _| if i == 0 { 1.0 } else { 0.0 }),
        tau: Vector::<N>::zeros(),
    });
    let b = native.sensors().xdd;
    for i in 0..N {
        assert!((d[i] - (b[i] - a[i])).abs() < 1e-12 * (1.0 + a.norm()), "{d:?} vs {}", b - a);
    }
    assert!(d[0].abs() > 0.0);
    let outputs: Vec<u32> = output_names().iter().map(|n| vr(n)).collect();
    f.step(0, &outputs);
    // SAFETY: as above.
    unsafe {
        assert_eq!(
            fmu::fmi2GetDirectionalDerivative(f.c, unknowns.as_ptr(), N, knowns.as_ptr(), 1, [1.0].as_ptr(), d.as_mut_ptr()),
            fmi2OK
        );
    }
    assert_eq!(d, [0.0; N], "after a step x'' is realised, not a response");
}

#[test]
fn allocations_per_step_are_rapiers_pipeline_only_and_all_returned() {
    let f = Fmu::new(&contact_case().0);
    let inputs: Vec<u32> = input_names().iter().map(|n| vr(n)).collect();
    // The seed of the directional derivatives: [1, -0.5, 0.25, 0.1] for two joints.
    let seed: Vec<f64> = [1.0, -0.5, 0.25, 0.1, 0.05, -0.02][..2 * N].to_vec();
    let outputs: Vec<u32> = description()
        .variables()
        .iter()
        .filter(|v| v.causality == modeldesc::Causality::Output)
        .map(|v| v.value_reference)
        .collect();
    let mut y = vec![0.0; outputs.len()];
    let mut dy = vec![0.0; outputs.len()];
    // Steps 0..300: the slave reaches the wall; then 500 measured steps (in contact).
    let steps_per_call = 10; // 1 ms of integrator.step = 1e-4 s, one pipeline call each
    // Reserved up front: the test's own pushes must not show in the live bytes.
    let (mut step_calls, mut other_calls) = (Vec::with_capacity(500), 0usize);
    let mut live_after = Vec::with_capacity(500);
    for k in 0..800 {
        let u = command(k);
        let a0 = allocation_counts();
        // SAFETY: live instance, arrays of the stated lengths.
        unsafe {
            assert_eq!(fmu::fmi2SetReal(f.c, inputs.as_ptr(), 2 * N, u.as_ptr()), fmi2OK);
            let a1 = allocation_counts();
            assert_eq!(fmu::fmi2DoStep(f.c, k as f64 * 1e-3, 1e-3, fmi2True), fmi2OK);
            let a2 = allocation_counts();
            assert_eq!(
                fmu::fmi2GetReal(f.c, outputs.as_ptr(), outputs.len(), y.as_mut_ptr()),
                fmi2OK
            );
            assert_eq!(
                fmu::fmi2GetDirectionalDerivative(
                    f.c,
                    outputs.as_ptr(),
                    outputs.len(),
                    inputs.as_ptr(),
                    inputs.len(),
                    seed.as_ptr(),
                    dy.as_mut_ptr()
                ),
                fmi2OK
            );
            let a3 = allocation_counts();
            if k >= 300 {
                other_calls += (a1.0 - a0.0) + (a3.0 - a2.0);
                step_calls.push(a2.0 - a1.0);
                live_after.push(a3.1);
            }
        }
    }
    assert_eq!(other_calls, 0, "fmi2SetReal / fmi2GetReal / directional derivatives allocate");
    let (lo, hi) = (
        *step_calls.iter().min().unwrap(),
        *step_calls.iter().max().unwrap(),
    );
    let mean = step_calls.iter().sum::<usize>() as f64 / step_calls.len() as f64;
    println!(
        "{}: allocations per fmi2DoStep(1 ms = {steps_per_call} internal steps): min {lo}, \
         mean {mean:.1}, max {hi} ({:.1} per internal step)",
        description().model_identifier(),
        mean / steps_per_call as f64
    );
    assert!(lo > 0, "rapier's pipeline allocates: the counter must see it");
    // Everything the steps allocate is freed within the step: live memory is the same after
    // every measured step (in contact the narrow phase's pair and manifold storage was built
    // before step 300 and is reused).
    let (first, last) = (live_after[0], *live_after.last().unwrap());
    assert_eq!(first, last, "live bytes grew over 500 steps: {first} -> {last}");
}

/// The fuzzer's finding on the rapier FMUs (`fmi-fuzz run --seed 1`, minimized to 3 calls):
/// `fmi2DeSerializeFMUstate` with a NULL buffer on this FMU (`canSerializeFMUstate = false`)
/// moved the instance to the error state (the NULL argument was refused before the missing
/// capability), so a following `fmi2GetInteger`, illegal when only instantiated, answered
/// fmi2OK. An unsupported state function must answer fmi2Error and change no state.
#[test]
fn an_unsupported_deserialize_with_a_null_buffer_changes_no_state() {
    let sink = fmi2_import::logging::LogSink::new();
    let functions = Box::new(fmi2CallbackFunctions {
        logger: fmi2_import::logging::logger(),
        allocateMemory: None,
        freeMemory: None,
        stepFinished: None,
        componentEnvironment: sink.environment(),
    });
    let guid = CString::new(description().guid()).unwrap();
    // SAFETY: valid strings and callbacks that outlive the instance; one thread; NULL
    // buffers where the test says so, arrays of the stated lengths otherwise.
    unsafe {
        let c = fmu::fmi2Instantiate(
            c"site".as_ptr(),
            fmi2CoSimulation,
            guid.as_ptr(),
            std::ptr::null(),
            &*functions,
            fmi2False,
            fmi2False,
        );
        assert!(!c.is_null());
        let mut state: fmi2FMUstate = std::ptr::null_mut();
        assert_eq!(
            fmu::fmi2DeSerializeFMUstate(c, std::ptr::null(), 20, &mut state),
            fmi2Error
        );
        assert!(state.is_null());
        let text: String = sink.messages().iter().map(|m| m.message.clone()).collect();
        assert!(text.contains("canSerializeFMUstate"), "{text}");
        // Still instantiated: getting a variable is illegal, setting up is legal.
        let mut v = [0];
        assert_eq!(
            fmu::fmi2GetInteger(c, [vr("rapier.substeps")].as_ptr(), 1, v.as_mut_ptr()),
            fmi2Error
        );
        assert_eq!(fmu::fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0), fmi2OK);
        fmu::fmi2FreeInstance(c);
    }
}
