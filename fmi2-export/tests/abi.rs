//! The C boundary of the layer, exported with `export_fmu!` for the `Accumulator` test model
//! and called as C would, with the host's C-variadic logger (`fmi2_import::logging`), and the
//! workspace tests' counting global allocator (allocations and live bytes of the test's own thread).

mod support;

use fmi2_export::sys::*;
use fmi2_import::logging::{LogMessage, LogSink, logger};
use std::ffi::{CStr, CString};
use std::mem::MaybeUninit;
use std::sync::atomic::Ordering;
use std::sync::{Arc, Mutex};
use support::*;

fmi2_export::export_fmu!(support::Accumulator);

// The workspace tests' checking allocator (per-thread counts).
#[path = "../../tests/support/counting.rs"]
mod counting;
use counting::{allocations, live_bytes};

/// A host: the sink, the callbacks (kept alive as long as the instance).
struct Host {
    sink: Arc<LogSink>,
    functions: Box<fmi2CallbackFunctions>,
}

impl Host {
    fn new() -> Self {
        let sink = LogSink::new();
        let functions = Box::new(fmi2CallbackFunctions {
            logger: logger(),
            allocateMemory: None,
            freeMemory: None,
            stepFinished: None,
            componentEnvironment: sink.environment(),
        });
        Self { sink, functions }
    }

    fn instantiate_named(&self, name: &CStr) -> fmi2Component {
        let guid = CString::new(<Accumulator as fmi2_export::Model>::description().guid()).unwrap();
        // SAFETY: valid strings; the callbacks outlive the instance.
        unsafe {
            fmi2Instantiate(
                name.as_ptr(),
                fmi2CoSimulation,
                guid.as_ptr(),
                std::ptr::null(),
                &*self.functions,
                fmi2False,
                fmi2False,
            )
        }
    }

    fn ready(&self) -> fmi2Component {
        let c = self.instantiate_named(c"abi test");
        assert!(!c.is_null(), "{:?}", self.sink.messages());
        // SAFETY: live instance.
        unsafe {
            assert_eq!(fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0), fmi2OK);
            assert_eq!(fmi2EnterInitializationMode(c), fmi2OK);
            assert_eq!(fmi2ExitInitializationMode(c), fmi2OK);
        }
        c
    }

    fn last(&self) -> LogMessage {
        self.sink.messages().last().cloned().expect("a message")
    }
}

impl Drop for Host {
    fn drop(&mut self) {
        self.sink.unregister();
    }
}

#[test]
fn the_boundary_never_forms_slices_over_caller_memory() {
    // Forming `&[T]`/`&mut [T]` over the master's arrays would assert they are initialised
    // and unaliased; the layer only copies with raw pointers.
    let source = include_str!("../src/abi.rs");
    let hits: Vec<&str> = source
        .lines()
        .filter(|l| l.contains("from_raw_parts"))
        .collect();
    assert!(hits.is_empty(), "{hits:?}");
    // And it is the only module with unsafe code (the macro forwards to it).
    for (name, text) in [
        ("instance.rs", include_str!("../src/instance.rs")),
        ("fmu_state.rs", include_str!("../src/fmu_state.rs")),
        ("logging.rs", include_str!("../src/logging.rs")),
        ("values.rs", include_str!("../src/values.rs")),
        ("model.rs", include_str!("../src/model.rs")),
        ("state_machine.rs", include_str!("../src/state_machine.rs")),
    ] {
        assert!(!text.contains("unsafe"), "{name} contains unsafe code");
    }
}

#[test]
fn outputs_are_written_into_uninitialised_memory() {
    let host = Host::new();
    let c = host.ready();
    let vrs = [U, K, Y];
    let mut out = MaybeUninit::<[f64; 3]>::uninit();
    let mut b = MaybeUninit::<[fmi2Boolean; 2]>::uninit();
    let mut i = MaybeUninit::<[fmi2Integer; 2]>::uninit();
    // SAFETY: live instance; the output arrays have the stated lengths (uninitialised).
    unsafe {
        assert_eq!(fmi2SetReal(c, [U].as_ptr(), 1, [1.5].as_ptr()), fmi2OK);
        assert_eq!(
            fmi2GetReal(c, vrs.as_ptr(), 3, out.as_mut_ptr().cast()),
            fmi2OK
        );
        assert_eq!(
            fmi2GetBoolean(c, [ENABLED, CRASH].as_ptr(), 2, b.as_mut_ptr().cast()),
            fmi2OK
        );
        assert_eq!(
            fmi2GetInteger(c, [MODE, LIMIT].as_ptr(), 2, i.as_mut_ptr().cast()),
            fmi2OK
        );
        // y = x + k u = 0 + 2 · 1.5.
        assert_eq!(out.assume_init(), [1.5, 2.0, 3.0]);
        assert_eq!(b.assume_init(), [fmi2True, fmi2False]);
        assert_eq!(i.assume_init(), [1, 100]);
        fmi2FreeInstance(c);
    }
}

#[test]
fn the_seed_may_share_its_array_with_the_result() {
    let host = Host::new();
    let c = host.ready();
    // k = 2: ∂y/∂u · 3 = 6, read from and written to the same array; x does not depend on u.
    let mut buffer = [3.0, 7.0];
    // SAFETY: live instance; `buffer` holds 1 seed and 2 results (dvKnown == dvUnknown).
    let s = unsafe {
        fmi2GetDirectionalDerivative(
            c,
            [Y, X].as_ptr(),
            2,
            [U].as_ptr(),
            1,
            buffer.as_ptr(),
            buffer.as_mut_ptr(),
        )
    };
    assert_eq!(s, fmi2OK, "{:?}", host.sink.messages());
    assert_eq!(buffer, [6.0, 0.0]);
    // Value references and values from one buffer too (vr 0 = u, value 0.0).
    let shared = [0u32; 2];
    // SAFETY: live instance, arrays of 1 element.
    unsafe {
        assert_eq!(
            fmi2SetReal(c, shared.as_ptr(), 1, shared.as_ptr().cast()),
            fmi2OK
        );
        fmi2FreeInstance(c);
    }
}

#[test]
fn empty_calls_accept_null_arrays_and_non_empty_ones_refuse_them() {
    let host = Host::new();
    let c = host.ready();
    // SAFETY: live instance; null arrays only with the counts stated.
    unsafe {
        assert_eq!(
            fmi2GetReal(c, std::ptr::null(), 0, std::ptr::null_mut()),
            fmi2OK
        );
        assert_eq!(
            fmi2SetString(c, std::ptr::null(), 0, std::ptr::null()),
            fmi2OK
        );
        assert_eq!(
            fmi2GetReal(c, std::ptr::null(), 1, [0.0].as_mut_ptr()),
            fmi2Error
        );
        assert_eq!(
            host.last().message,
            "fmi2GetReal: invalid argument vr[]: null pointer"
        );
        assert_eq!(fmi2Reset(c), fmi2OK);
        assert_eq!(fmi2EnterInitializationMode(c), fmi2OK);
        assert_eq!(
            fmi2GetReal(c, [U].as_ptr(), 1, std::ptr::null_mut()),
            fmi2Error
        );
        assert_eq!(
            host.last().message,
            "fmi2GetReal: invalid argument value[]: null pointer"
        );
        assert_eq!(fmi2Reset(c), fmi2OK);
        // An absurd count is refused before any memory is read or reserved.
        assert_eq!(
            fmi2SetReal(c, [U].as_ptr(), 1 << 40, [0.0].as_ptr()),
            fmi2Error
        );
        assert!(
            host.last()
                .message
                .contains("more elements than this FMU accepts")
        );
        // A null component is an error without a message (there is no logger to use).
        assert_eq!(fmi2DoStep(std::ptr::null_mut(), 0.0, 1.0, 0), fmi2Error);
        fmi2FreeInstance(std::ptr::null_mut());
        fmi2FreeInstance(c);
    }
}

#[test]
fn instantiate_refuses_bad_arguments_with_a_reason() {
    let host = Host::new();
    let guid = CString::new(<Accumulator as fmi2_export::Model>::description().guid()).unwrap();
    // SAFETY: valid or null pointers as each case states.
    unsafe {
        let c = fmi2Instantiate(
            c"x".as_ptr(),
            fmi2ModelExchange,
            guid.as_ptr(),
            std::ptr::null(),
            &*host.functions,
            0,
            0,
        );
        assert!(c.is_null());
        assert!(
            host.last()
                .message
                .contains("fmuType fmi2ModelExchange is not supported")
        );
        let c = fmi2Instantiate(
            c"x".as_ptr(),
            fmi2CoSimulation,
            c"{%s%n}".as_ptr(),
            std::ptr::null(),
            &*host.functions,
            0,
            0,
        );
        assert!(c.is_null());
        let m = host.last();
        // The logger is a printf format: the foreign GUID's % signs arrive doubled and are
        // printed as they were.
        assert_eq!(
            (m.status, m.category.as_str()),
            (fmi2_import::Status::Error, "logStatusError")
        );
        assert!(m.raw.contains("GUID {%%s%%n} does not match"), "{m:?}");
        assert!(m.message.contains("GUID {%s%n} does not match"), "{m:?}");
        let c = fmi2Instantiate(
            std::ptr::null(),
            fmi2CoSimulation,
            guid.as_ptr(),
            std::ptr::null(),
            &*host.functions,
            0,
            0,
        );
        assert!(c.is_null());
        assert!(
            host.last()
                .message
                .contains("instanceName is a null pointer")
        );
        assert!(host.instantiate_named(c"  ").is_null());
        assert!(host.last().message.contains("empty or blank"));
        assert_eq!(host.last().instance_name, "  ");
        let c = fmi2Instantiate(
            c"x".as_ptr(),
            fmi2CoSimulation,
            std::ptr::null(),
            std::ptr::null(),
            &*host.functions,
            0,
            0,
        );
        assert!(c.is_null());
        assert!(host.last().message.contains("fmuGUID is a null pointer"));
        // No callbacks, or no logger: null without a crash (nobody to tell).
        let c = fmi2Instantiate(
            c"x".as_ptr(),
            fmi2CoSimulation,
            guid.as_ptr(),
            std::ptr::null(),
            std::ptr::null(),
            0,
            0,
        );
        assert!(c.is_null());
        let mut no_logger = *host.functions;
        no_logger.logger = None;
        let c = fmi2Instantiate(
            c"x".as_ptr(),
            fmi2CoSimulation,
            guid.as_ptr(),
            std::ptr::null(),
            &no_logger,
            0,
            0,
        );
        assert!(c.is_null());
    }
}

#[test]
fn a_logger_calling_back_gets_an_ordinary_answer_after_the_call() {
    let host = Host::new();
    let c = host.ready();
    let address = c as usize;
    let answers = Arc::new(Mutex::new(Vec::new()));
    let a2 = Arc::clone(&answers);
    host.sink.set_hook(Box::new(move |m| {
        if m.category != "logStatusError" {
            return;
        }
        let c = address as fmi2Component;
        let mut x = [f64::NAN];
        let mut t = f64::NAN;
        // SAFETY: the instance is live; the FMU has released it before logging.
        let (s1, s2) = unsafe {
            (
                fmi2GetReal(c, [X].as_ptr(), 1, x.as_mut_ptr()),
                fmi2GetRealStatus(c, fmi2LastSuccessfulTime, &mut t),
            )
        };
        a2.lock().unwrap().push((s1, x[0], s2));
    }));
    // SAFETY: live instance.
    unsafe {
        assert_eq!(fmi2SetReal(c, [U].as_ptr(), 1, [2.0].as_ptr()), fmi2OK);
        assert_eq!(fmi2DoStep(c, 0.0, 0.5, 0), fmi2OK);
        // A wrong communication point: fmi2Error; its message reaches the hook, which reads
        // x = 0 + 2 · 0.5 = 1 and learns that the status inquiry is illegal in `error`.
        assert_eq!(fmi2DoStep(c, 3.0, 0.5, 0), fmi2Error);
    }
    host.sink.clear_hook();
    assert_eq!(*answers.lock().unwrap(), [(fmi2OK, 1.0, fmi2Error)]);
    let m = host.sink.messages();
    assert!(m.iter().any(|m| {
        m.message
            .contains("fmi2GetRealStatus may not be called in state error")
    }));
    // SAFETY: live instance, freed once.
    unsafe { fmi2FreeInstance(c) };
}

#[test]
fn a_logger_may_free_the_instance_and_still_gets_every_message() {
    let host = Host::new();
    // Logging on: fmi2DoStep with a wrong point logs the error and the state change.
    let guid = CString::new(<Accumulator as fmi2_export::Model>::description().guid()).unwrap();
    // SAFETY: valid strings; callbacks outlive the instance.
    let c = unsafe {
        fmi2Instantiate(
            c"freed by its logger".as_ptr(),
            fmi2CoSimulation,
            guid.as_ptr(),
            std::ptr::null(),
            &*host.functions,
            0,
            fmi2True,
        )
    };
    // SAFETY: live instance.
    unsafe {
        assert_eq!(fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0), fmi2OK);
        assert_eq!(fmi2EnterInitializationMode(c), fmi2OK);
        assert_eq!(fmi2ExitInitializationMode(c), fmi2OK);
    }
    let address = Mutex::new(Some(c as usize));
    host.sink.set_hook(Box::new(move |m| {
        if m.category == "logStatusError"
            && let Some(c) = address.lock().unwrap().take()
        {
            // SAFETY: a live instance, freed exactly once, here.
            unsafe { fmi2FreeInstance(c as fmi2Component) };
        }
    }));
    host.sink.clear();
    // SAFETY: live instance (freed by the logger during the call's delivery).
    let status = unsafe { fmi2DoStep(c, 3.0, 0.5, 0) };
    assert_eq!(status, fmi2Error);
    let m: Vec<String> = host
        .sink
        .messages()
        .into_iter()
        .map(|m| m.message)
        .collect();
    // Both messages of the call arrived, the second after the instance was freed.
    assert_eq!(m.len(), 2, "{m:?}");
    assert!(m[0].contains("currentCommunicationPoint 3"));
    assert_eq!(m[1], "fmi2DoStep: stepComplete -> error");
}

#[test]
fn a_second_thread_inside_a_call_is_refused_and_changes_nothing() {
    let host = Host::new();
    let c = host.ready();
    let address = c as usize;
    // SAFETY: live instance, array of length 1.
    unsafe {
        assert_eq!(
            fmi2SetBoolean(c, [BLOCK].as_ptr(), 1, [fmi2True].as_ptr()),
            fmi2OK
        )
    };
    ENTERED.store(false, Ordering::SeqCst);
    RELEASE.store(false, Ordering::SeqCst);
    let stepping = std::thread::spawn(move || {
        // SAFETY: live instance; this thread is inside its call until RELEASE.
        unsafe { fmi2DoStep(address as fmi2Component, 0.0, 0.5, 0) }
    });
    while !ENTERED.load(Ordering::SeqCst) {
        std::thread::yield_now();
    }
    let mut x = [f64::NAN];
    // SAFETY: live instance; the call is refused without touching it.
    let refused = unsafe { fmi2GetReal(c, [X].as_ptr(), 1, x.as_mut_ptr()) };
    // SAFETY: as above: freeing a busy instance is refused, not done.
    unsafe { fmi2FreeInstance(c) };
    RELEASE.store(true, Ordering::SeqCst);
    assert_eq!(stepping.join().unwrap(), fmi2OK);
    assert_eq!(refused, fmi2Error);
    assert!(x[0].is_nan(), "nothing written");
    let m: Vec<String> = host
        .sink
        .messages()
        .into_iter()
        .map(|m| m.message)
        .collect();
    assert!(
        m.iter()
            .any(|m| m.starts_with("fmi2GetReal: refused: the instance is executing another call")),
        "{m:?}"
    );
    assert!(
        m.iter().any(|m| m.starts_with("fmi2FreeInstance: refused")),
        "{m:?}"
    );
    // The instance survived both and is in the state the step left.
    let mut t = 0.0;
    // SAFETY: live instance.
    unsafe {
        assert_eq!(fmi2GetRealStatus(c, fmi2LastSuccessfulTime, &mut t), fmi2OK);
        assert_eq!(t, 0.5);
        fmi2FreeInstance(c);
    }
}

#[test]
fn a_panic_is_fatal_and_free_releases_every_state() {
    let hook = std::panic::take_hook();
    std::panic::set_hook(Box::new(|_| {})); // keep the test output clean
    // A first panic makes std set up its per-thread data (the thread handle), which lives
    // until the thread ends: not the FMU's.
    let _ = std::panic::catch_unwind(|| panic!("warm-up"));
    let host = Host::new();
    // One complete cycle first: lazily created data of the host side and of std (the
    // description, thread-locals) is then in place and not counted.
    let warm = host.ready();
    // SAFETY: live instance, freed once.
    unsafe { fmi2FreeInstance(warm) };
    drop(host.sink.take());
    let before = live_bytes();
    let c = host.ready();
    // SAFETY: live instance; state pointers come from this FMU.
    unsafe {
        for _ in 0..3 {
            let mut s: fmi2FMUstate = std::ptr::null_mut();
            assert_eq!(fmi2GetFMUstate(c, &mut s), fmi2OK);
        }
        assert_eq!(
            fmi2SetBoolean(c, [CRASH].as_ptr(), 1, [fmi2True].as_ptr()),
            fmi2OK
        );
        assert_eq!(fmi2DoStep(c, 0.0, 0.5, 0), fmi2Fatal);
    }
    let m = host.last();
    assert_eq!(m.status, fmi2_import::Status::Fatal);
    // The panic message's `%` arrives escaped and is printed as it was.
    assert!(
        m.message
            .contains("internal error (panic: crash requested at t = 0 (100% on purpose))"),
        "{m:?}"
    );
    drop(m);
    // SAFETY: live (fatal) instance.
    unsafe {
        assert_eq!(fmi2Reset(c), fmi2Error);
        assert!(
            host.last()
                .message
                .contains("may not be called in state fatal")
        );
        fmi2FreeInstance(c);
    }
    drop(host.sink.take());
    let after = live_bytes();
    std::panic::set_hook(hook);
    assert_eq!(
        after - before,
        0,
        "bytes still allocated after freeing a fatal instance"
    );
}

#[test]
fn fmu_state_pointers_are_checked_before_anything_else() {
    let host = Host::new();
    let c = host.ready();
    let mut other_host = Host::new();
    let other = other_host.ready();
    // SAFETY: live instances; the state "pointers" are only ever looked up.
    unsafe {
        let mut s: fmi2FMUstate = std::ptr::null_mut();
        assert_eq!(fmi2GetFMUstate(c, &mut s), fmi2OK);
        let stale = s;
        assert_eq!(fmi2FreeFMUstate(c, &mut s), fmi2OK);
        assert!(s.is_null());
        let mut theirs: fmi2FMUstate = std::ptr::null_mut();
        assert_eq!(fmi2GetFMUstate(other, &mut theirs), fmi2OK);
        let mut x = 0u64;
        let made_up: fmi2FMUstate = (&raw mut x).cast();
        for bad in [stale, theirs, made_up, 0x1234 as fmi2FMUstate] {
            assert_eq!(fmi2SetFMUstate(c, bad), fmi2Error);
            assert!(
                host.last()
                    .message
                    .contains("is not a live FMU state of this instance")
            );
            let mut again = bad;
            assert_eq!(fmi2FreeFMUstate(c, &mut again), fmi2Error);
            assert_eq!(again, bad, "a refused free leaves the pointer");
            let mut size = 0;
            assert_eq!(fmi2SerializedFMUstateSize(c, bad, &mut size), fmi2Error);
            assert_eq!(fmi2Reset(c), fmi2OK);
        }
        assert_eq!(x, 0, "never written through");
        fmi2FreeInstance(c);
        fmi2FreeInstance(other);
    }
    other_host.sink.clear();
    let _ = &mut other_host;
}

#[test]
fn a_freed_or_foreign_instance_pointer_is_refused_without_being_read() {
    let host = Host::new();
    let c = host.ready();
    // SAFETY: the calls under test take any `fmi2Component` value (the registry checks it
    // before use); the arrays are of the stated lengths.
    unsafe {
        fmi2FreeInstance(c);
        // Was: a use after free. A new instance of the same size (where the allocator puts
        // it is its business) must not be reachable through the stale value.
        let d = host.ready();
        let mut x = [f64::NAN];
        host.sink.clear();
        assert_eq!(fmi2GetReal(c, [X].as_ptr(), 1, x.as_mut_ptr()), fmi2Error);
        assert!(x[0].is_nan(), "nothing written");
        assert_eq!(fmi2DoStep(c, 0.0, 0.5, 0), fmi2Error);
        assert!(
            host.sink.messages().is_empty(),
            "no logger is known for a freed instance"
        );
        // A second free does nothing: `d` lives on.
        fmi2FreeInstance(c);
        assert_eq!(fmi2GetReal(d, [X].as_ptr(), 1, x.as_mut_ptr()), fmi2OK);
        // Not an instance at all: the address of some memory, an address inside the table.
        let mut junk = [0u64; 64];
        let made_up: fmi2Component = (&raw mut junk).cast();
        assert_eq!(fmi2DoStep(made_up, 0.0, 0.5, 0), fmi2Error);
        fmi2FreeInstance(made_up);
        assert_eq!(fmi2DoStep(d.wrapping_byte_add(8), 0.0, 0.5, 0), fmi2Error);
        assert!(junk.iter().all(|w| *w == 0), "never written through");
        // An instance of another model of the same layer (another FMU's type): refused by
        // the model's type in the component's header, with a message to its logger.
        type S = support::Stateless;
        let guid = CString::new(<S as fmi2_export::Model>::description().guid()).unwrap();
        let other = fmi2_export::abi::instantiate::<S>(
            c"stateless".as_ptr(),
            fmi2CoSimulation,
            guid.as_ptr(),
            std::ptr::null(),
            &*host.functions,
            0,
            0,
        );
        assert!(!other.is_null());
        assert_eq!(fmi2EnterInitializationMode(other), fmi2Error);
        assert!(
            host.last().message.contains("belongs to another FMU"),
            "{:?}",
            host.last()
        );
        fmi2FreeInstance(other);
        assert_eq!(
            fmi2_export::abi::enter_initialization_mode::<S>(other),
            fmi2OK,
            "not freed by the other model's fmi2FreeInstance"
        );
        fmi2_export::abi::free_instance::<S>(other);
        fmi2FreeInstance(d);
    }
}

#[test]
fn serialized_states_cross_instances_and_strings_stay_valid_until_the_next_call() {
    let host = Host::new();
    let c = host.ready();
    // SAFETY: live instances; arrays and buffers of the stated lengths.
    unsafe {
        assert_eq!(fmi2SetReal(c, [U].as_ptr(), 1, [4.0].as_ptr()), fmi2OK);
        assert_eq!(fmi2DoStep(c, 0.0, 0.25, 0), fmi2OK);
        let mut s: fmi2FMUstate = std::ptr::null_mut();
        assert_eq!(fmi2GetFMUstate(c, &mut s), fmi2OK);
        let mut size = 0;
        assert_eq!(fmi2SerializedFMUstateSize(c, s, &mut size), fmi2OK);
        let mut bytes = vec![MaybeUninit::<fmi2Byte>::uninit(); size];
        assert_eq!(
            fmi2SerializeFMUstate(c, s, bytes.as_mut_ptr().cast(), size),
            fmi2OK
        );
        let d = host.ready();
        let mut r: fmi2FMUstate = std::ptr::null_mut();
        assert_eq!(
            fmi2DeSerializeFMUstate(d, bytes.as_ptr().cast(), size, &mut r),
            fmi2OK
        );
        assert_eq!(fmi2SetFMUstate(d, r), fmi2OK);
        let mut x = [0.0];
        assert_eq!(fmi2GetReal(d, [X].as_ptr(), 1, x.as_mut_ptr()), fmi2OK);
        assert_eq!(x, [1.0], "x = 4 · 0.25 restored in another instance");
        // Strings.
        let mut p: [fmi2String; 2] = [std::ptr::null(); 2];
        assert_eq!(
            fmi2GetString(d, [LABEL, LABEL].as_ptr(), 2, p.as_mut_ptr()),
            fmi2OK
        );
        assert_eq!(CStr::from_ptr(p[0]).to_str(), Ok("acc"));
        assert_eq!(CStr::from_ptr(p[1]).to_str(), Ok("acc"));
        assert_eq!(fmi2Reset(d), fmi2OK);
        assert_eq!(
            fmi2SetString(d, [LABEL].as_ptr(), 1, [std::ptr::null()].as_ptr()),
            fmi2Error
        );
        assert!(
            host.last()
                .message
                .contains("value[]: a string pointer is null")
        );
        assert_eq!(fmi2Reset(d), fmi2OK);
        let not_utf8 = [0xffu8, 0xfe, 0];
        assert_eq!(
            fmi2SetString(d, [LABEL].as_ptr(), 1, [not_utf8.as_ptr().cast()].as_ptr()),
            fmi2Error
        );
        assert!(host.last().message.contains("not UTF-8"));
        fmi2FreeInstance(d);
        fmi2FreeInstance(c);
    }
}

#[test]
fn a_model_without_fmu_states_refuses_them_cleanly() {
    type S = support::Stateless;
    let host = Host::new();
    let guid = CString::new(<S as fmi2_export::Model>::description().guid()).unwrap();
    // SAFETY: the generic C functions of the layer, called for the stateless model.
    unsafe {
        let c = fmi2_export::abi::instantiate::<S>(
            c"stateless".as_ptr(),
            fmi2CoSimulation,
            guid.as_ptr(),
            std::ptr::null(),
            &*host.functions,
            0,
            0,
        );
        assert!(!c.is_null());
        let mut s: fmi2FMUstate = std::ptr::null_mut();
        assert_eq!(fmi2_export::abi::get_fmu_state::<S>(c, &mut s), fmi2Error);
        assert!(s.is_null());
        assert!(
            host.last()
                .message
                .contains("canGetAndSetFMUstate is false")
        );
        assert_eq!(
            fmi2_export::abi::enter_initialization_mode::<S>(c),
            fmi2OK,
            "state kept"
        );
        let mut d = [0.0];
        assert_eq!(
            fmi2_export::abi::get_directional_derivative::<S>(
                c,
                [1].as_ptr(),
                1,
                [0].as_ptr(),
                1,
                [1.0].as_ptr(),
                d.as_mut_ptr()
            ),
            fmi2Error
        );
        assert!(
            host.last()
                .message
                .contains("providesDirectionalDerivative is false")
        );
        fmi2_export::abi::free_instance::<S>(c);
    }
}

#[test]
fn the_step_path_and_every_accessor_allocate_nothing() {
    let host = Host::new();
    let c = host.ready();
    let mut y = [0.0; 3];
    let mut b = [0; 2];
    let mut n = [0; 2];
    let before = allocations();
    let mut t = 0.0;
    // SAFETY: live instance, arrays of the stated lengths.
    unsafe {
        for k in 0..1000 {
            let u = [0.001 * f64::from(k % 7)];
            assert_eq!(fmi2SetReal(c, [U].as_ptr(), 1, u.as_ptr()), fmi2OK);
            assert_eq!(fmi2DoStep(c, t, 1e-3, fmi2True), fmi2OK);
            t += 1e-3;
            assert_eq!(
                fmi2GetReal(c, [U, Y, X].as_ptr(), 3, y.as_mut_ptr()),
                fmi2OK
            );
            assert_eq!(
                fmi2GetBoolean(c, [ENABLED, CRASH].as_ptr(), 2, b.as_mut_ptr()),
                fmi2OK
            );
            assert_eq!(
                fmi2SetBoolean(c, [ENABLED, CRASH].as_ptr(), 2, b.as_ptr()),
                fmi2OK
            );
            assert_eq!(
                fmi2GetInteger(c, [MODE, LIMIT].as_ptr(), 2, n.as_mut_ptr()),
                fmi2OK
            );
            assert_eq!(fmi2SetInteger(c, [LIMIT].as_ptr(), 0, n.as_ptr()), fmi2OK);
            assert_eq!(
                fmi2GetDirectionalDerivative(
                    c,
                    [Y].as_ptr(),
                    1,
                    [U].as_ptr(),
                    1,
                    [1.0].as_ptr(),
                    y.as_mut_ptr()
                ),
                fmi2OK
            );
        }
    }
    let during = allocations() - before;
    // The counter works: an error path allocates its message.
    let probe = allocations();
    // SAFETY: live instance.
    unsafe { assert_eq!(fmi2GetReal(c, [999].as_ptr(), 1, y.as_mut_ptr()), fmi2Error) };
    assert!(allocations() > probe);
    // SAFETY: live instance.
    unsafe { fmi2FreeInstance(c) };
    assert_eq!(during, 0, "allocations in 1000 steps with every accessor");
}
