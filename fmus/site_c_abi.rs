// The site FMUs through their C ABI, in-process (the exported `fmi2…` functions of the
// cdylib crate), included by `fmus/master_site/tests/c_abi.rs` and
// `fmus/slave_site/tests/c_abi.rs` with `fmu` the crate and `SIDE` its arm:
// - bit for bit the native site (`teleop_sim::analytic_site::AnalyticSite` of the paper
//   scenario) over a recorded command sequence;
// - the step path (fmi2SetReal of f and tau, fmi2DoStep, fmi2GetReal of every output, the
//   directional derivatives) performs no heap allocation (a counting allocator per thread).

use fmi2_sys::*;
use std::ffi::CString;
use teleop_sim::site::{Site, SiteCommand};

include!("counting_allocator.rs");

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

/// The recorded command sequence: smooth, all four inputs non-zero, of the size the
/// controller commands in the paper scenario.
fn command(k: usize) -> [f64; 4] {
    let t = k as f64 * 1e-3;
    [
        8.0 * (3.0 * t).sin(),
        -5.0 + 2.0 * (5.0 * t).cos(),
        0.5 * (2.0 * t).sin(),
        -0.3 * (7.0 * t).cos(),
    ]
}

struct Fmu {
    c: fmi2Component,
    _sink: std::sync::Arc<fmu_host::logging::LogSink>,
    _functions: Box<fmi2CallbackFunctions>,
}

impl Fmu {
    fn new() -> Self {
        let sink = fmu_host::logging::LogSink::new();
        let functions = Box::new(fmi2CallbackFunctions {
            logger: fmu_host::logging::logger(),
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
    let f = Fmu::new();
    let inputs = vrs(modeldesc::Causality::Input);
    let force = match SIDE {
        teleop_sim::plant::Side::Master => "fh",
        teleop_sim::plant::Side::Slave => "fe",
    };
    let names: Vec<String> = ["q", "qd", "x", "xd", "xdd", force]
        .iter()
        .flat_map(|n| [format!("{n}[1]"), format!("{n}[2]")])
        .collect();
    let outputs: Vec<u32> = names.iter().map(|n| vr(n)).collect();
    let mut native = plant_fmu::table::paper().analytic_site(SIDE).unwrap();
    let mut y = vec![0.0; outputs.len()];
    let mut moved = 0.0f64;
    for k in 0..500 {
        let u = command(k);
        native.set_command(&SiteCommand {
            f: nalgebra::Vector2::new(u[0], u[1]),
            tau: nalgebra::Vector2::new(u[2], u[3]),
        });
        native.step(1e-3).unwrap();
        // SAFETY: live instance, arrays of the stated lengths.
        unsafe {
            assert_eq!(fmu::fmi2SetReal(f.c, inputs.as_ptr(), 4, u.as_ptr()), fmi2OK);
            assert_eq!(fmu::fmi2DoStep(f.c, k as f64 * 1e-3, 1e-3, fmi2True), fmi2OK);
            assert_eq!(
                fmu::fmi2GetReal(f.c, outputs.as_ptr(), outputs.len(), y.as_mut_ptr()),
                fmi2OK
            );
        }
        let s = native.sensors();
        let want = [s.q, s.qd, s.x, s.xd, s.xdd, s.force];
        for (j, w) in want.iter().flat_map(|v| [v[0], v[1]]).enumerate() {
            assert_eq!(y[j].to_bits(), w.to_bits(), "{} at step {k}", names[j]);
        }
        moved = moved.max((s.q - native.arm().spec.initial_q).norm());
    }
    assert!(moved > 1e-2, "the commands move the arm ({moved} rad)");
}

#[test]
fn the_step_path_allocates_nothing() {
    let f = Fmu::new();
    let inputs = vrs(modeldesc::Causality::Input);
    let outputs = vrs(modeldesc::Causality::Output);
    let mut y = vec![0.0; outputs.len()];
    let mut dy = vec![0.0; outputs.len()];
    let before = allocations();
    for k in 0..200 {
        let u = command(k);
        // SAFETY: live instance, arrays of the stated lengths.
        unsafe {
            assert_eq!(fmu::fmi2SetReal(f.c, inputs.as_ptr(), 4, u.as_ptr()), fmi2OK);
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
                    [1.0, -0.5, 0.25, 0.1].as_ptr(),
                    dy.as_mut_ptr()
                ),
                fmi2OK
            );
        }
    }
    assert_eq!(allocations() - before, 0, "allocations on the step path");
}
