//! The controller's real-time step path allocates nothing on the heap.
//!
//! A counting global allocator wraps the system allocator and counts, per thread, every
//! allocation; the count of the test's thread must not move across thousands of controller
//! steps (evaluate the laws, advance the observers, with filters on and off and with a varying
//! step size). Per-thread counting keeps the test harness's own threads out of the figure.

use nalgebra::Vector2;
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use teleop_core::{
    ControllerConfig, ControllerState, DobController, FilterCutoffs, FilterForm, Gains,
    Measurement, Switches, TwoLinkArm, TwoLinkParams,
};

struct Counting;

thread_local! {
    static ALLOCATIONS: Cell<usize> = const { Cell::new(0) };
}

fn count() {
    // `try_with`: the thread-local may already be gone while a thread shuts down.
    let _ = ALLOCATIONS.try_with(|c| c.set(c.get() + 1));
}

fn allocations() -> usize {
    ALLOCATIONS.with(Cell::get)
}

// SAFETY: forwards to the system allocator unchanged; only counts calls.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        count();
        // SAFETY: same contract as the caller's.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: `ptr` came from `System.alloc` with this layout.
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        count();
        // SAFETY: same contract as the caller's.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

fn arm(m1: f64, m2: f64, l1: f64, l2: f64) -> TwoLinkArm {
    TwoLinkArm::new(TwoLinkParams { m1, m2, l1, l2 }, 9.81)
}

#[test]
fn the_counter_sees_allocations() {
    let before = allocations();
    let v = std::hint::black_box(vec![1u8; 16]);
    assert!(allocations() > before && v.len() == 16);
}

#[test]
fn native_controller_step_does_not_allocate() {
    for filters in [
        FilterCutoffs::default(),
        FilterCutoffs {
            acceleration_hz: Some(20.0),
            force_hz: Some(30.0),
            form: FilterForm::ZohState,
        },
        FilterCutoffs {
            acceleration_hz: Some(20.0),
            force_hz: Some(30.0),
            form: FilterForm::Digital { period: 1e-3 },
        },
    ] {
        let c = DobController::new(ControllerConfig {
            master: arm(2.82, 2.36, 0.62, 0.56),
            slave: arm(1.16, 1.29, 0.38, 0.52),
            gains: Gains::paper(),
            switches: Switches::default(),
            filters,
        })
        .unwrap();
        let mut m = Measurement::zeros();
        let mut s = Measurement::zeros();
        let mut st = ControllerState::initial(&m, &s);
        let before = allocations();
        let mut checksum = 0.0;
        for k in 0..5000 {
            let t = k as f64 * 1e-3;
            m.q = Vector2::new(0.5 + 0.1 * t.sin(), 2.3 + 0.05 * t.cos());
            m.xdd = Vector2::new(t.cos(), -t.sin());
            m.force = Vector2::new(-10.0 * t.sin(), 3.0);
            s.q = Vector2::new(0.1 * t.cos(), 1.5 + 0.1 * t.sin());
            s.x = Vector2::new(0.5, 0.5 + 0.01 * t);
            let ev = c.evaluate(&st, &m, &s).unwrap();
            let feed = c.feedthrough(&ev);
            // Variable step sizes, 0.5 ms to 1.5 ms (the digital filters take their period).
            let h = match filters.form {
                FilterForm::ZohState => 1e-3 * (1.0 + 0.5 * (k as f64 * 0.37).sin()),
                FilterForm::Digital { period } => period,
            };
            st = c.advance(&st, &m, &s, &ev, h).unwrap();
            checksum += ev.output.fm[0] + feed.fm_fh[(0, 0)] + st.dhat_m[1];
        }
        let after = allocations();
        assert!(checksum.is_finite());
        assert_eq!(after - before, 0, "heap allocations on the step path");
    }
}

/// A logger with the five fixed parameters of `fmi2CallbackLogger`; the counted step path
/// logs nothing (logging off, no error).
extern "C" fn quiet_logger(
    _: fmi2_sys::fmi2ComponentEnvironment,
    _: fmi2_sys::fmi2String,
    _: fmi2_sys::fmi2Status,
    _: fmi2_sys::fmi2String,
    _: fmi2_sys::fmi2String,
) {
}

#[test]
fn fmu_step_path_through_the_exported_functions_does_not_allocate() {
    use controller_fmu::fmi::{
        fmi2DoStep, fmi2EnterInitializationMode, fmi2ExitInitializationMode, fmi2FreeInstance,
        fmi2GetReal, fmi2Instantiate, fmi2SetReal, fmi2SetupExperiment,
    };
    use fmi2_sys::*;
    type Fixed =
        extern "C" fn(fmi2ComponentEnvironment, fmi2String, fmi2Status, fmi2String, fmi2String);
    type Variadic = unsafe extern "C" fn(
        fmi2ComponentEnvironment,
        fmi2String,
        fmi2Status,
        fmi2String,
        fmi2String,
        ...
    );
    // SAFETY: on x86_64 System V a non-variadic function with the five fixed parameters is
    // called correctly through the variadic pointer type; it reads no variadic argument.
    let logger = unsafe { std::mem::transmute::<Fixed, Variadic>(quiet_logger) };
    let callbacks = fmi2CallbackFunctions {
        logger: Some(logger),
        allocateMemory: None,
        freeMemory: None,
        stepFinished: None,
        componentEnvironment: std::ptr::null_mut(),
    };
    let guid = std::ffi::CString::new(modeldesc::guid()).unwrap();
    let vr = |n: &str| modeldesc::by_name(n).unwrap().value_reference;
    let mut inputs = Vec::new();
    for (side, force) in [("master", "fh"), ("slave", "fe")] {
        for sig in ["q", "qd", "x", "xd", "xdd", force] {
            for i in 1..=2 {
                inputs.push(vr(&format!("{side}.{sig}[{i}]")));
            }
        }
    }
    let outputs: Vec<u32> = modeldesc::variables()
        .iter()
        .filter(|v| v.causality == modeldesc::Causality::Output)
        .map(|v| v.value_reference)
        .collect();
    assert_eq!((inputs.len(), outputs.len()), (24, 18));
    for cutoff in [0.0, 20.0] {
        // SAFETY: valid NUL-terminated strings and callbacks that outlive the instance; the
        // component is used on this thread only and freed once at the end.
        unsafe {
            let c = fmi2Instantiate(
                c"alloc".as_ptr(),
                fmi2CoSimulation,
                guid.as_ptr(),
                c"".as_ptr(),
                &callbacks,
                fmi2False,
                fmi2False,
            );
            assert!(!c.is_null());
            assert_eq!(
                fmi2SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0),
                fmi2OK
            );
            assert_eq!(fmi2EnterInitializationMode(c), fmi2OK);
            let filters = [vr("filter.accelerationCutoff"), vr("filter.forceCutoff")];
            assert_eq!(
                fmi2SetReal(c, filters.as_ptr(), 2, [cutoff, cutoff].as_ptr()),
                fmi2OK
            );
            assert_eq!(fmi2ExitInitializationMode(c), fmi2OK);
            let mut u = [0.0f64; 24];
            let mut y = [0.0f64; 18];
            let mut t = 0.0;
            let mut checksum = 0.0;
            let before = allocations();
            for k in 0..5000 {
                let s = k as f64 * 1e-3;
                // Poses near the paper's (30°, 135°) and (0°, 90°), moving.
                u[0] = 0.52 + 0.1 * s.sin();
                u[1] = 2.36 + 0.05 * s.cos();
                u[8] = s.cos();
                u[10] = -10.0 * s.sin();
                u[12] = 0.1 * s.cos();
                u[13] = 1.57 + 0.1 * s.sin();
                u[16] = 0.5 + 0.01 * s;
                u[22] = 3.0 * s.sin();
                let h = 1e-3 * (1.0 + 0.5 * (0.37 * k as f64).sin());
                assert_eq!(fmi2SetReal(c, inputs.as_ptr(), 24, u.as_ptr()), fmi2OK);
                assert_eq!(fmi2GetReal(c, outputs.as_ptr(), 18, y.as_mut_ptr()), fmi2OK);
                assert_eq!(fmi2DoStep(c, t, h, fmi2True), fmi2OK);
                t += h;
                checksum += y[0] + y[17];
            }
            let after = allocations();
            fmi2FreeInstance(c);
            assert!(checksum.is_finite());
            assert_eq!(after - before, 0, "heap allocations on the FMU step path");
        }
    }
}
