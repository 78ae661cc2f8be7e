//! The host callbacks: the C-variadic logger of `csrc/callbacks.c`, the per-instance message
//! sinks it forwards to, and the logger's re-entrant calls into the FMU.
//!
//! Every instance gets its own `componentEnvironment`: a small integer id, never a pointer the
//! host dereferences, so an FMU that passes back a wrong environment is detected (its
//! messages count as stray) rather than followed. A message received while no re-entrant call
//! is running is counted as the instance's own ("outer") message; messages logged during a
//! re-entrant call are counted separately, so a re-entrant call's error message cannot stand
//! in for a missing message of the call being checked.

use crate::action::ReCall;
use crate::fmu::Functions;
use crate::oracle::Func;
use fmi2_sys::*;
use std::cell::Cell;
use std::collections::BTreeMap;
use std::ffi::{CStr, c_char, c_int, c_void};
use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};
use std::sync::{Mutex, MutexGuard, Once, PoisonError};

type SinkFn = unsafe extern "C" fn(
    environment: *mut c_void,
    instance_name: *const c_char,
    status: c_int,
    category: *const c_char,
    text: *const c_char,
    full_length: i64,
);

unsafe extern "C" {
    fn fz_set_sink(sink: SinkFn);
    /// The logger: `fmi2CallbackLogger`, defined in C (variadic).
    fn fz_logger(
        environment: fmi2ComponentEnvironment,
        instance_name: fmi2String,
        status: fmi2Status,
        category: fmi2String,
        message: fmi2String,
        ...
    );
    fn fz_allocate(count: usize, size: usize) -> *mut c_void;
    fn fz_free(pointer: *mut c_void);
    fn fz_step_finished(environment: fmi2ComponentEnvironment, status: fmi2Status);
    /// How many of `n` doubles at `values` are NaN or infinite.
    pub fn fz_count_nonfinite(values: *const f64, n: usize) -> usize;
    /// How many of `n` ints at `values` are neither 0 nor 1.
    pub fn fz_count_not_boolean(values: *const c_int, n: usize) -> usize;
}

/// The logger as the FMI callback type.
pub fn logger() -> fmi2CallbackLogger {
    install();
    Some(fz_logger)
}

/// One logged message.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct LogRecord {
    /// `instanceName` as passed.
    pub instance_name: String,
    /// The status argument.
    pub status: u32,
    /// The category argument.
    pub category: String,
    /// The message after printf formatting (cut at 4095 bytes).
    pub text: String,
    /// Whether it arrived during a re-entrant call.
    pub nested: bool,
}

/// What a re-entrant call returned.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReentryOutcome {
    /// The function the logger called.
    pub func: Func,
    /// Its status.
    pub status: u32,
    /// The value it returned (`fmi2GetReal`, `fmi2GetRealStatus`), when it succeeded.
    pub value: Option<f64>,
}

/// A re-entrant call armed for the next message of an instance.
#[derive(Debug, Clone, Copy)]
struct ReentryPlan {
    functions: Functions,
    component: usize,
    call: ReCall,
}

#[derive(Debug, Default)]
struct Sink {
    outer: u64,
    nested: u64,
    last: Option<LogRecord>,
    keep: bool,
    kept: Vec<LogRecord>,
    plan: Option<ReentryPlan>,
    outcome: Option<ReentryOutcome>,
}

static SINKS: Mutex<BTreeMap<usize, Sink>> = Mutex::new(BTreeMap::new());
static STRAY: AtomicU64 = AtomicU64::new(0);
static NEXT_ID: AtomicUsize = AtomicUsize::new(1);
static INSTALL: Once = Once::new();

thread_local! {
    /// Whether this thread is inside a re-entrant call made by the logger.
    static IN_REENTRY: Cell<bool> = const { Cell::new(false) };
}

fn sinks() -> MutexGuard<'static, BTreeMap<usize, Sink>> {
    // The map holds plain data: a panic elsewhere cannot leave it inconsistent.
    SINKS.lock().unwrap_or_else(PoisonError::into_inner)
}

fn install() {
    // SAFETY: `receive` has exactly the signature the C side calls (`fz_sink_fn`).
    INSTALL.call_once(|| unsafe { fz_set_sink(receive) });
}

fn text(p: *const c_char) -> String {
    if p.is_null() {
        return String::new();
    }
    // SAFETY: the C logger passes its own NUL-terminated buffer; the name and category come
    // from the FMU, which FMI requires to be NUL-terminated strings valid during the call.
    unsafe { CStr::from_ptr(p) }.to_string_lossy().into_owned()
}

/// Receives every message from `fz_logger`.
unsafe extern "C" fn receive(
    environment: *mut c_void,
    instance_name: *const c_char,
    status: c_int,
    category: *const c_char,
    message: *const c_char,
    _full_length: i64,
) {
    // Nothing may unwind into C.
    let _ = std::panic::catch_unwind(|| {
        let nested = IN_REENTRY.with(Cell::get);
        let record = LogRecord {
            instance_name: text(instance_name),
            status: status as u32,
            category: text(category),
            text: text(message),
            nested,
        };
        let id = environment as usize;
        let plan = {
            let mut map = sinks();
            let Some(sink) = map.get_mut(&id) else {
                STRAY.fetch_add(1, Ordering::Relaxed);
                return;
            };
            if nested {
                sink.nested += 1;
            } else {
                sink.outer += 1;
            }
            if sink.keep {
                sink.kept.push(record.clone());
            }
            sink.last = Some(record);
            if nested { None } else { sink.plan.take() }
        };
        // The lock is released: the re-entrant call logs too.
        if let Some(plan) = plan {
            IN_REENTRY.with(|r| r.set(true));
            let outcome = reenter(&plan);
            IN_REENTRY.with(|r| r.set(false));
            if let Some(sink) = sinks().get_mut(&id) {
                sink.outcome = Some(outcome);
            }
        }
    });
}

fn reenter(plan: &ReentryPlan) -> ReentryOutcome {
    let c = plan.component as fmi2Component;
    let f = &plan.functions;
    match plan.call {
        ReCall::GetReal { vr } => {
            let mut v = [f64::NAN];
            let get = f.fmi2GetReal.expect("resolved at load");
            // SAFETY: `c` is the live instance whose call is logging; one vr, one value.
            let status = unsafe { get(c, &vr, 1, v.as_mut_ptr()) };
            ReentryOutcome {
                func: Func::GetReal,
                status,
                value: crate::oracle::status::succeeded(status).then_some(v[0]),
            }
        }
        ReCall::SetReal { vr, value } => {
            let set = f.fmi2SetReal.expect("resolved at load");
            // SAFETY: as above.
            let status = unsafe { set(c, &vr, 1, &value.0) };
            ReentryOutcome {
                func: Func::SetReal,
                status,
                value: None,
            }
        }
        ReCall::GetRealStatus => {
            let mut v = f64::NAN;
            let get = f.fmi2GetRealStatus.expect("resolved at load");
            // SAFETY: as above; one writable double.
            let status = unsafe { get(c, fmi2LastSuccessfulTime, &mut v) };
            ReentryOutcome {
                func: Func::GetRealStatus,
                status,
                value: crate::oracle::status::succeeded(status).then_some(v),
            }
        }
    }
}

/// A registered `componentEnvironment` and its messages; unregistered on drop.
#[derive(Debug)]
pub struct Environment {
    id: usize,
}

impl Environment {
    /// A new environment; `keep` keeps every message (otherwise only counts and the last).
    pub fn new(keep: bool) -> Self {
        install();
        // Ids step by 16 so they look like (but are never used as) aligned addresses.
        let id = NEXT_ID.fetch_add(1, Ordering::Relaxed) * 16;
        sinks().insert(
            id,
            Sink {
                keep,
                ..Sink::default()
            },
        );
        Self { id }
    }

    /// The value passed as `componentEnvironment`.
    pub fn pointer(&self) -> fmi2ComponentEnvironment {
        self.id as fmi2ComponentEnvironment
    }

    /// Messages received outside re-entrant calls.
    pub fn outer_count(&self) -> u64 {
        sinks().get(&self.id).map_or(0, |s| s.outer)
    }

    /// Messages received during re-entrant calls.
    pub fn nested_count(&self) -> u64 {
        sinks().get(&self.id).map_or(0, |s| s.nested)
    }

    /// The last message.
    pub fn last(&self) -> Option<LogRecord> {
        sinks().get(&self.id).and_then(|s| s.last.clone())
    }

    /// Every message kept so far (only with `keep`), removed from the sink.
    pub fn take_kept(&self) -> Vec<LogRecord> {
        sinks()
            .get_mut(&self.id)
            .map(|s| std::mem::take(&mut s.kept))
            .unwrap_or_default()
    }

    /// Arms `call` on `component` for the next outer message of this environment.
    pub fn arm_reentry(&self, functions: &Functions, component: fmi2Component, call: ReCall) {
        if let Some(s) = sinks().get_mut(&self.id) {
            s.plan = Some(ReentryPlan {
                functions: *functions,
                component: component as usize,
                call,
            });
            s.outcome = None;
        }
    }

    /// Disarms a plan that did not fire and returns the outcome of one that did.
    pub fn take_reentry(&self) -> Option<ReentryOutcome> {
        sinks().get_mut(&self.id).and_then(|s| {
            s.plan = None;
            s.outcome.take()
        })
    }
}

impl Drop for Environment {
    fn drop(&mut self) {
        sinks().remove(&self.id);
    }
}

/// Messages whose environment was not a registered one.
pub fn stray_count() -> u64 {
    STRAY.load(Ordering::Relaxed)
}

/// A `fmi2CallbackFunctions` for `env` with the chosen members present.
pub fn functions_struct(
    env: &Environment,
    logger_on: bool,
    memory: bool,
    step_finished: bool,
) -> fmi2CallbackFunctions {
    install();
    fmi2CallbackFunctions {
        logger: if logger_on { logger() } else { None },
        allocateMemory: if memory { Some(fz_allocate) } else { None },
        freeMemory: if memory { Some(fz_free) } else { None },
        stepFinished: if step_finished {
            Some(fz_step_finished)
        } else {
            None
        },
        componentEnvironment: env.pointer(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_c_logger_formats_variadic_arguments() {
        let env = Environment::new(true);
        let log = logger().unwrap();
        // SAFETY: the format's conversions match the arguments passed (int, string, double).
        unsafe {
            log(
                env.pointer(),
                c"inst".as_ptr(),
                fmi2Error,
                c"logStatusError".as_ptr(),
                c"%d values, %s, %.2f, 100%%".as_ptr(),
                3 as c_int,
                c"bad".as_ptr(),
                0.5f64,
            );
        }
        let kept = env.take_kept();
        assert_eq!(kept.len(), 1);
        assert_eq!(kept[0].text, "3 values, bad, 0.50, 100%");
        assert_eq!(kept[0].instance_name, "inst");
        assert_eq!(kept[0].status, fmi2Error);
        assert_eq!(env.outer_count(), 1);
        assert_eq!(env.nested_count(), 0);
    }

    #[test]
    fn unknown_environments_are_stray_and_never_dereferenced() {
        let before = stray_count();
        let log = logger().unwrap();
        // SAFETY: no conversion specification, no variadic argument; 0x8 is never registered
        // (ids are multiples of 16 from 16 on, and 8 is not one).
        unsafe {
            log(
                0x8usize as fmi2ComponentEnvironment,
                c"x".as_ptr(),
                fmi2OK,
                c"c".as_ptr(),
                c"m".as_ptr(),
            )
        };
        assert!(stray_count() > before);
    }

    #[test]
    fn long_messages_are_cut_not_overflowed() {
        let env = Environment::new(true);
        let long = std::ffi::CString::new("x".repeat(10_000)).unwrap();
        let log = logger().unwrap();
        // SAFETY: no conversion specification in the message.
        unsafe {
            log(
                env.pointer(),
                c"i".as_ptr(),
                fmi2OK,
                c"c".as_ptr(),
                long.as_ptr(),
            )
        };
        // The C buffer is 4096 bytes including the terminating NUL.
        assert_eq!(env.take_kept()[0].text.len(), 4095);
    }
}
