// The analytic site FMUs through their C ABI, in-process (the exported `fmi2…` functions of
// the cdylib crate), included by `fmus/{master,slave}_site/tests/c_abi.rs` (two links) and
// `fmus/{master,slave}_site_3link/tests/c_abi.rs` (three), which give `fmu` (the crate),
// `SiteFmuModel`, `SIDE` (its arm), `N` (its joints) and `fn cases() -> Vec<Case>`: the
// parameter settings to run with and the native site (`teleop_sim::analytic_site::AnalyticSite`)
// they define, built without the FMU's table.
// - bit for bit the native site over a recorded command sequence, for each case;
// - the step path (fmi2SetReal of f and tau, fmi2DoStep, fmi2GetReal of every output, the
//   directional derivatives) performs no heap allocation (a counting allocator per thread).

use fmi2_sys::*;
use std::ffi::CString;
use teleop_sim::site::{Site, SiteCommand};

include!("counting_allocator.rs");

/// One run: Real parameters set before initialization, and the native site they define.
struct Case {
    /// What the case shows, for messages.
    what: &'static str,
    reals: Vec<(&'static str, f64)>,
    ints: Vec<(&'static str, i32)>,
    native: NativeSite,
    /// Whether the run must reach a wall (penetration > 0 at some step).
    contact: bool,
}

fn description() -> &'static modeldesc::ModelDescription {
    <SiteFmuModel as fmi2_export::Model>::description()
}

fn vrs(c: modeldesc::Causality) -> Vec<u32> {
    description()
        .variables()
        .iter()
        .filter(|v| v.causality == c)
        .map(|v| v.value_reference)
        .collect()
}

fn vr(name: &str) -> u32 {
    description().by_name(name).unwrap().value_reference
}

/// The recorded command sequence `[f[1..N], tau[1..N]]`: smooth, every input non-zero, of
/// the size the controller commands in the paper scenario (two links: `[f1, f2, tau1, tau2]`
/// as before; the third link gets a small torque on `φ` and on its joint, its wrist being
/// light).
fn command(k: usize) -> [f64; 2 * N] {
    let t = k as f64 * 1e-3;
    let f = [8.0 * (3.0 * t).sin(), -5.0 + 2.0 * (5.0 * t).cos(), 0.05 * (4.0 * t).sin()];
    let tau = [0.5 * (2.0 * t).sin(), -0.3 * (7.0 * t).cos(), 0.02 * (3.0 * t).cos()];
    std::array::from_fn(|i| if i < N { f[i] } else { tau[i - N] })
}

struct Fmu {
    c: fmi2Component,
    _sink: std::sync::Arc<fmi2_import::logging::LogSink>,
    _functions: Box<fmi2CallbackFunctions>,
}

impl Fmu {
    fn new() -> Self {
        Self::with(&[], &[])
    }

    /// An initialized instance with `reals` and `ints` set in initialization mode.
    fn with(reals: &[(&str, f64)], ints: &[(&str, i32)]) -> Self {
        let sink = fmi2_import::logging::LogSink::new();
        let functions = Box::new(fmi2CallbackFunctions {
            logger: fmi2_import::logging::logger(),
            allocateMemory: None,
            freeMemory: None,
            stepFinished: None,
            componentEnvironment: sink.environment(),
        });
        let guid = CString::new(description().guid()).unwrap();
        // SAFETY: valid strings and callbacks that outlive the instance; one thread.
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
            assert_eq!(fmu::fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0), fmi2OK);
            assert_eq!(fmu::fmi2EnterInitializationMode(c), fmi2OK);
            for (name, v) in reals {
                assert_eq!(fmu::fmi2SetReal(c, &vr(name), 1, v), fmi2OK, "{name}");
            }
            for (name, v) in ints {
                assert_eq!(fmu::fmi2SetInteger(c, &vr(name), 1, v), fmi2OK, "{name}");
            }
            assert_eq!(fmu::fmi2ExitInitializationMode(c), fmi2OK);
            c
        };
        Self {
            c,
            _sink: sink,
            _functions: functions,
        }
    }
}

impl Drop for Fmu {
    fn drop(&mut self) {
        // SAFETY: the instance is live and freed once.
        unsafe { fmu::fmi2FreeInstance(self.c) }
    }
}

#[test]
fn the_c_abi_equals_the_native_site_bit_for_bit() {
    let slave = SIDE == teleop_sim::plant::Side::Slave;
    let force = if slave { "fe" } else { "fh" };
    let mut vectors = vec!["q", "qd", "x", "xd", "xdd", force];
    if slave {
        vectors.push("contact.force");
    }
    let mut names: Vec<String> = vectors
        .iter()
        .flat_map(|n| (1..=N).map(move |i| format!("{n}[{i}]")))
        .collect();
    if slave {
        names.push("contact.penetration".into());
    }
    let outputs: Vec<u32> = names.iter().map(|n| vr(n)).collect();
    let inputs = vrs(modeldesc::Causality::Input);
    assert_eq!(inputs.len(), 2 * N);
    for case in cases() {
        let f = Fmu::with(&case.reals, &case.ints);
        let mut native = case.native;
        let mut y = vec![0.0; outputs.len()];
        let (mut moved, mut deepest) = (0.0f64, 0.0f64);
        for k in 0..500 {
            let u = command(k);
            native.set_command(&SiteCommand {
                f: nalgebra::SVector::<f64, N>::from_fn(|i, _| u[i]),
                tau: nalgebra::SVector::<f64, N>::from_fn(|i, _| u[N + i]),
            });
            native.step(1e-3).unwrap();
            // SAFETY: live instance, arrays of the stated lengths.
            unsafe {
                assert_eq!(fmu::fmi2SetReal(f.c, inputs.as_ptr(), 2 * N, u.as_ptr()), fmi2OK);
                assert_eq!(fmu::fmi2DoStep(f.c, k as f64 * 1e-3, 1e-3, fmi2True), fmi2OK);
                assert_eq!(
                    fmu::fmi2GetReal(f.c, outputs.as_ptr(), outputs.len(), y.as_mut_ptr()),
                    fmi2OK
                );
            }
            let s = native.sensors();
            let contact = native.contact();
            let mut want: Vec<f64> = [s.q, s.qd, s.x, s.xd, s.xdd, s.force]
                .iter()
                .flat_map(|v| v.iter().copied().collect::<Vec<_>>())
                .collect();
            if slave {
                want.extend(contact.force.iter());
                want.push(contact.penetration);
            }
            for (j, w) in want.iter().enumerate() {
                assert_eq!(
                    y[j].to_bits(),
                    w.to_bits(),
                    "{}: {} at step {k}",
                    case.what,
                    names[j]
                );
            }
            moved = moved.max((s.q - native.arm().spec.initial_q).norm());
            deepest = deepest.max(contact.penetration);
        }
        assert!(moved > 1e-2, "{}: the commands move the arm ({moved} rad)", case.what);
        assert_eq!(
            deepest > 0.0,
            case.contact,
            "{}: the run reaches the wall iff it has one (deepest {deepest} m)",
            case.what
        );
    }
}

#[test]
fn the_step_path_allocates_nothing() {
    let f = Fmu::new();
    let inputs = vrs(modeldesc::Causality::Input);
    let outputs = vrs(modeldesc::Causality::Output);
    let mut y = vec![0.0; outputs.len()];
    let mut dy = vec![0.0; outputs.len()];
    let seed: [f64; 2 * N] = std::array::from_fn(|i| [1.0, -0.5, 0.25, 0.1, -0.2, 0.3][i]);
    let before = allocations();
    for k in 0..200 {
        let u = command(k);
        // SAFETY: live instance, arrays of the stated lengths.
        unsafe {
            assert_eq!(fmu::fmi2SetReal(f.c, inputs.as_ptr(), 2 * N, u.as_ptr()), fmi2OK);
            assert_eq!(fmu::fmi2DoStep(f.c, k as f64 * 1e-3, 1e-3, fmi2True), fmi2OK);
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
        }
    }
    assert_eq!(allocations() - before, 0, "allocations on the step path");
}
