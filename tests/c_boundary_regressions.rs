//! Regression tests of the C boundary (issue 7, item 2), run in-process against the exported
//! functions with a checking global allocator: quarantine (freed blocks are kept, untouched or
//! poisoned, and never reused, so a use after free reads what was freed and a double free is
//! counted), live-byte counting (leaks) and allocation counting (step path).
#![allow(missing_docs)]

use std::ffi::{CStr, CString};
use std::sync::Mutex;

// The controller model's C ABI, exported by this test binary as by the FMU binary.
fmi2_export::export_fmu!(controller_fmu::ControllerModel);

mod fmu {
    pub use fmi2_sys::*;
    pub fn guid() -> std::ffi::CString {
        std::ffi::CString::new(controller_fmu::description().guid()).unwrap()
    }
    pub fn vr(name: &str) -> u32 {
        controller_fmu::table::by_name(name)
            .unwrap()
            .value_reference
    }
    /// The source files of the C boundary (checked by the audit test).
    pub const ABI_SOURCES: &[&str] = &[concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../fmi2-export/src/abi.rs"
    )];
}
use fmu::*;

#[path = "support/counting.rs"]
mod counting;
use counting::{Mode, allocations, live_bytes, quarantined};

// ---------------------------------------------------------------------------------------------
// The host's C-variadic logger (fmi2-import), recording into a sink given as componentEnvironment;
// a hook may act on each message (call back into the instance, free it).

struct Log {
    sink: std::sync::Arc<fmi2_import::logging::LogSink>,
    component: Mutex<Option<usize>>,
}

impl Default for Log {
    fn default() -> Self {
        Self {
            sink: fmi2_import::logging::LogSink::new(),
            component: Mutex::new(None),
        }
    }
}

impl Drop for Log {
    fn drop(&mut self) {
        self.sink.unregister();
    }
}

impl Log {
    /// Runs `hook(component, message)` on every later message.
    fn on_message(&self, mut hook: impl FnMut(fmi2Component, &str) + Send + 'static) {
        let c = self.component.lock().unwrap().expect("an instance");
        self.sink
            .set_hook(Box::new(move |m| hook(c as fmi2Component, &m.message)));
    }
}

fn callbacks(log: &Log) -> fmi2CallbackFunctions {
    fmi2CallbackFunctions {
        logger: fmi2_import::logging::logger(),
        allocateMemory: None,
        freeMemory: None,
        stepFinished: None,
        componentEnvironment: log.sink.environment(),
    }
}

fn instantiate_named(name: &CStr, functions: &fmi2CallbackFunctions) -> fmi2Component {
    let guid = guid();
    // SAFETY: valid strings; callbacks outlive the instance.
    unsafe {
        fmi2Instantiate(
            name.as_ptr(),
            fmi2CoSimulation,
            guid.as_ptr(),
            std::ptr::null(),
            functions,
            fmi2False,
            fmi2False,
        )
    }
}

fn ready(log: &Log, functions: &fmi2CallbackFunctions, stop: Option<f64>) -> fmi2Component {
    let c = instantiate_named(c"regression", functions);
    assert!(!c.is_null());
    *log.component.lock().unwrap() = Some(c as usize);
    // SAFETY: live instance.
    unsafe {
        assert_eq!(
            fmi2SetupExperiment(
                c,
                fmi2False,
                0.0,
                0.0,
                i32::from(stop.is_some()),
                stop.unwrap_or(0.0)
            ),
            fmi2OK
        );
        assert_eq!(fmi2EnterInitializationMode(c), fmi2OK);
        assert_eq!(fmi2ExitInitializationMode(c), fmi2OK);
    }
    c
}

fn last(log: &Log) -> String {
    log.sink
        .messages()
        .last()
        .map(|m| m.message.clone())
        .unwrap_or_default()
}

fn get_reals(c: fmi2Component, names: &[&str]) -> Vec<f64> {
    let vrs: Vec<u32> = names.iter().map(|n| vr(n)).collect();
    let mut out = vec![0.0; vrs.len()];
    // SAFETY: live instance, arrays of the stated lengths.
    let s = unsafe { fmi2GetReal(c, vrs.as_ptr(), vrs.len(), out.as_mut_ptr()) };
    assert_eq!(s, fmi2OK);
    out
}

// ---------------------------------------------------------------------------------------------

/// The C layer may only read caller arrays element by element (`ptr::read`) and write them
/// through raw pointers: forming `&[T]`/`&mut [T]` over caller memory asserts it is
/// initialised (output buffers need not be) and unaliased (`dvKnown` may be `dvUnknown`).
#[test]
fn caller_arrays_are_never_turned_into_slices() {
    for path in ABI_SOURCES {
        let text = std::fs::read_to_string(path).unwrap();
        let hits: Vec<(usize, &str)> = text
            .lines()
            .enumerate()
            .filter(|(_, l)| l.contains("from_raw_parts"))
            .map(|(i, l)| (i + 1, l.trim()))
            .collect();
        assert!(
            hits.is_empty(),
            "{path}: slices over caller memory at {hits:?}"
        );
    }
}

#[test]
fn directional_derivative_with_the_seed_and_result_in_one_buffer() {
    let log = Log::default();
    let f = callbacks(&log);
    let c = ready(&log, &f, None);
    // ∂error.dx[k]/∂master.x[k] = 1, ∂/∂slave.x[k] = −1 (Δx = xm − xs), exactly.
    let unknowns = [vr("error.dx[1]"), vr("error.dx[2]")];
    let knowns = [vr("master.x[1]"), vr("slave.x[1]"), vr("master.x[2]")];
    let mut buffer = [2.0, 0.5, -3.0];
    // SAFETY: live instance; `buffer` holds 3 values, read as the seed and written as the
    // 2 results (dvKnown == dvUnknown).
    let s = unsafe {
        fmi2GetDirectionalDerivative(
            c,
            unknowns.as_ptr(),
            2,
            knowns.as_ptr(),
            3,
            buffer.as_ptr(),
            buffer.as_mut_ptr(),
        )
    };
    assert_eq!(s, fmi2OK, "{}", last(&log));
    assert_eq!(buffer[..2], [2.0 - 0.5, -3.0]);
    // SAFETY: live instance.
    unsafe { fmi2FreeInstance(c) };
}

/// A logger that frees the instance when it receives a message (a host that drops an instance
/// on its first error): the FMU must not touch the instance after handing the message over.
#[test]
fn a_logger_may_free_the_instance_it_is_told_about() {
    let ((), double_frees) = quarantined(Mode::Poison, || {
        let log = Log::default();
        let f = callbacks(&log);
        let c = ready(&log, &f, None);
        let freed = Mutex::new(false);
        log.on_message(move |c, _| {
            let mut freed = freed.lock().unwrap();
            if !*freed {
                *freed = true;
                // SAFETY: the FMU has finished with the instance when it logs (the contract
                // under test); it is freed exactly once, here.
                unsafe { fmi2FreeInstance(c) }
            }
        });
        // An error (wrong communication point) makes the FMU log.
        // SAFETY: live instance.
        let status = unsafe { fmi2DoStep(c, 5.0, 1e-3, fmi2False) };
        assert_eq!(status, fmi2Error);
        assert!(
            last(&log).contains("currentCommunicationPoint"),
            "{}",
            last(&log)
        );
    });
    assert_eq!(double_frees, 0);
}

/// A logger that calls back into the instance it is told about gets an ordinary answer.
#[test]
fn a_logger_may_call_back_into_the_instance() {
    let log = Log::default();
    let f = callbacks(&log);
    let c = ready(&log, &f, None);
    let seen = std::sync::Arc::new(Mutex::new(Vec::new()));
    let s2 = seen.clone();
    log.on_message(move |c, _| {
        let vrs = [vr("master.q[1]")];
        let mut q = [f64::NAN];
        // SAFETY: live instance; arrays of length 1.
        let s = unsafe { fmi2GetReal(c, vrs.as_ptr(), 1, q.as_mut_ptr()) };
        s2.lock().unwrap().push((s, q[0]));
    });
    // SAFETY: live instance.
    let status = unsafe { fmi2DoStep(c, 5.0, 1e-3, fmi2False) };
    assert_eq!(status, fmi2Error);
    log.sink.clear_hook();
    // The start value of master.q[1] is 30° (the paper's initial pose).
    let seen = seen.lock().unwrap().clone();
    assert_eq!(seen.len(), 1);
    assert_eq!(seen[0].0, fmi2OK);
    assert!((seen[0].1 - 30f64.to_radians()).abs() < 1e-15);
    // SAFETY: live instance, freed once.
    unsafe { fmi2FreeInstance(c) };
}

/// A freed FMU state (the host kept a copy of the pointer) is refused with a message, never
/// restored from or freed again.
#[test]
fn stale_fmu_states_are_refused_not_used_or_freed_twice() {
    let ((), double_frees) = quarantined(Mode::Keep, || {
        let log = Log::default();
        let f = callbacks(&log);
        let c = ready(&log, &f, None);
        // SAFETY: live instance; state pointers as each step describes.
        unsafe {
            let mut s: fmi2FMUstate = std::ptr::null_mut();
            assert_eq!(fmi2GetFMUstate(c, &mut s), fmi2OK);
            let stale = s;
            assert_eq!(fmi2FreeFMUstate(c, &mut s), fmi2OK);
            assert!(s.is_null());
            assert_eq!(
                fmi2SetFMUstate(c, stale),
                fmi2Error,
                "restored from freed memory"
            );
            assert!(last(&log).contains("FMUstate"), "{}", last(&log));
            let mut again = stale;
            assert_eq!(fmi2FreeFMUstate(c, &mut again), fmi2Error, "freed twice");
            // A pointer that was never a state of this FMU.
            let mut x = 0u64;
            let foreign: fmi2FMUstate = (&raw mut x).cast();
            assert_eq!(fmi2SetFMUstate(c, foreign), fmi2Error);
            fmi2FreeInstance(c);
        }
    });
    assert_eq!(double_frees, 0);
}

/// FMU states still alive when the instance is freed are released with it.
#[test]
fn fmu_states_alive_at_free_instance_are_released() {
    let log = Log::default();
    let f = callbacks(&log);
    let before = live_bytes();
    let c = ready(&log, &f, None);
    // SAFETY: live instance.
    unsafe {
        for _ in 0..3 {
            let mut s: fmi2FMUstate = std::ptr::null_mut();
            assert_eq!(fmi2GetFMUstate(c, &mut s), fmi2OK);
        }
        fmi2FreeInstance(c);
    }
    // The log's messages were allocated on this thread too: release them first.
    drop(log.sink.take());
    let after = live_bytes();
    assert_eq!(
        after - before,
        0,
        "bytes still allocated after fmi2FreeInstance"
    );
}

/// Replaces the 8 little-endian bytes of `from` in `bytes` (exactly one occurrence) by those of
/// `to` and recomputes the trailing CRC-32 (IEEE 802.3) over everything before it.
fn patch_real(bytes: &[u8], from: f64, to: f64) -> Vec<u8> {
    let pat = from.to_bits().to_le_bytes();
    let at: Vec<usize> = (0..bytes.len() - 8)
        .filter(|&i| bytes[i..i + 8] == pat)
        .collect();
    assert_eq!(at.len(), 1, "the marker value occurs once");
    let mut b = bytes.to_vec();
    b[at[0]..at[0] + 8].copy_from_slice(&to.to_bits().to_le_bytes());
    let n = b.len() - 4;
    let mut crc = !0u32;
    for &x in &b[..n] {
        crc ^= u32::from(x);
        for _ in 0..8 {
            crc = if crc & 1 != 0 {
                (crc >> 1) ^ 0xEDB8_8320
            } else {
                crc >> 1
            };
        }
    }
    b[n..].copy_from_slice(&(!crc).to_le_bytes());
    b
}

/// Serialized states with a NaN input, or a parameter outside its declared range, are refused
/// like the same values passed to fmi2SetReal (the well-formed, checksummed bytes are forged
/// by patching a marker value).
#[test]
fn deserialized_states_are_validated_like_inputs() {
    let log = Log::default();
    let f = callbacks(&log);
    let c = instantiate_named(c"forged", &f);
    *log.component.lock().unwrap() = Some(c as usize);
    let (x_marker, g_marker) = (0.123_456_789_012_345_6, 9.876_543_210_987_6);
    // SAFETY: live instance, arrays of the stated lengths.
    unsafe {
        let vrs = [vr("master.x[1]"), vr("gravity")];
        assert_eq!(
            fmi2SetReal(c, vrs.as_ptr(), 2, [x_marker, g_marker].as_ptr()),
            fmi2OK
        );
        let mut s: fmi2FMUstate = std::ptr::null_mut();
        assert_eq!(fmi2GetFMUstate(c, &mut s), fmi2OK);
        let mut size = 0;
        assert_eq!(fmi2SerializedFMUstateSize(c, s, &mut size), fmi2OK);
        let mut good = vec![0u8; size];
        assert_eq!(
            fmi2SerializeFMUstate(c, s, good.as_mut_ptr().cast(), size),
            fmi2OK
        );
        for (forged, needle) in [
            (patch_real(&good, x_marker, f64::NAN), "master.x[1]"),
            (patch_real(&good, x_marker, f64::INFINITY), "master.x[1]"),
            (patch_real(&good, g_marker, -1.0), "gravity"),
        ] {
            let mut d: fmi2FMUstate = std::ptr::null_mut();
            let status = fmi2DeSerializeFMUstate(c, forged.as_ptr().cast(), forged.len(), &mut d);
            assert_eq!(status, fmi2Error, "forged state accepted");
            assert!(last(&log).contains(needle), "{}", last(&log));
            assert!(d.is_null());
            // Recover (the error state allows restoring a good state).
            assert_eq!(fmi2SetFMUstate(c, s), fmi2OK, "{}", last(&log));
        }
        fmi2FreeInstance(c);
    }
}

#[test]
fn empty_or_blank_instance_names_are_refused() {
    let log = Log::default();
    let f = callbacks(&log);
    for name in [c"", c"   ", c"\t\n"] {
        let c = instantiate_named(name, &f);
        assert!(c.is_null(), "instance name {name:?} accepted");
        assert!(last(&log).contains("instanceName"), "{}", last(&log));
        if !c.is_null() {
            // SAFETY: a live instance (only when the FMU wrongly accepted the name).
            unsafe { fmi2FreeInstance(c) };
        }
    }
}

#[test]
fn an_input_that_would_make_an_output_non_finite_is_refused() {
    let log = Log::default();
    let f = callbacks(&log);
    let c = ready(&log, &f, None);
    let outs = [
        "master.f[1]",
        "master.f[2]",
        "master.tau[1]",
        "master.tau[2]",
        "slave.f[1]",
        "slave.f[2]",
        "slave.tau[1]",
        "slave.tau[2]",
    ];
    let before = get_reals(c, &outs);
    let qd = [vr("master.qd[1]")];
    // SAFETY: live instance, arrays of length 1.
    let status = unsafe { fmi2SetReal(c, qd.as_ptr(), 1, [1e300].as_ptr()) };
    assert_eq!(
        status,
        fmi2Error,
        "accepted; outputs now {:?}",
        get_reals(c, &["master.f[1]"])
    );
    assert!(last(&log).contains("master.qd[1]"), "{}", last(&log));
    // The previous value is kept, and so is every output (bit for bit).
    assert_eq!(get_reals(c, &["master.qd[1]"]), [0.0]);
    let bits = |v: Vec<f64>| v.into_iter().map(f64::to_bits).collect::<Vec<_>>();
    assert_eq!(bits(get_reals(c, &outs)), bits(before));
    // SAFETY: live instance.
    unsafe { fmi2FreeInstance(c) };
}

#[test]
fn do_step_past_a_defined_stop_time_is_an_error() {
    let log = Log::default();
    let f = callbacks(&log);
    let c = ready(&log, &f, Some(2e-3));
    // SAFETY: live instance.
    unsafe {
        assert_eq!(fmi2DoStep(c, 0.0, 1e-3, fmi2False), fmi2OK);
        // Ends exactly at the stop time (1e-3 + 1e-3 rounds to 2e-3): allowed.
        assert_eq!(fmi2DoStep(c, 1e-3, 1e-3, fmi2False), fmi2OK);
        assert_eq!(fmi2DoStep(c, 2e-3, 1e-3, fmi2False), fmi2Error);
        assert!(last(&log).contains("stop time"), "{}", last(&log));
        fmi2FreeInstance(c);
    }
}

#[test]
fn boolean_and_integer_accessors_allocate_nothing() {
    let log = Log::default();
    let f = callbacks(&log);
    let c = ready(&log, &f, None);
    let b = [vr("observer.enabled"), vr("accelerationTerms")];
    let mut out = [fmi2False; 2];
    let mut ints = [0; 1];
    let before = allocations();
    // SAFETY: live instance, arrays of the stated lengths.
    unsafe {
        for _ in 0..100 {
            assert_eq!(fmi2GetBoolean(c, b.as_ptr(), 2, out.as_mut_ptr()), fmi2OK);
            assert_eq!(fmi2SetBoolean(c, b.as_ptr(), 2, out.as_ptr()), fmi2OK);
            assert_eq!(fmi2GetInteger(c, b.as_ptr(), 0, ints.as_mut_ptr()), fmi2OK);
            assert_eq!(fmi2SetInteger(c, b.as_ptr(), 0, ints.as_ptr()), fmi2OK);
        }
    }
    let during = allocations() - before;
    assert_eq!(out, [fmi2True, fmi2True]);
    // SAFETY: live instance.
    unsafe { fmi2FreeInstance(c) };
    assert_eq!(during, 0, "allocations in 400 Boolean/Integer calls");
    let _ = CString::default();
}
