//! The C boundary, generic over the model: the only module with `unsafe` code.
//!
//! [`crate::export_fmu!`] emits the 34 `fmi2…` symbols, each calling the function of the same
//! name here. The rules every function follows:
//!
//! - **Caller memory is never borrowed.** Input arrays are copied element by element into the
//!   component's own buffers before anything else (so `dvKnown` may be `dvUnknown`, and an
//!   array may alias another); outputs are written with `ptr::copy_nonoverlapping` from those
//!   buffers after the call succeeded, so an output array may be uninitialised memory. No
//!   `&[T]`/`&mut [T]` is ever formed over memory the master owns. A pointer is checked for
//!   null before use whenever its count is non-zero; counts above [`MAX_ELEMENTS`] are
//!   refused.
//! - **Checked instances.** The `fmi2Component` a master holds names a slot of the binary's
//!   table of live instances ([`crate::registry`]), checked by address before anything is
//!   read: a freed instance (a second `fmi2FreeInstance`, a call after it) or another FMU's
//!   is refused with `fmi2Error` and never dereferenced; an instance of another model type
//!   of this layer linked into the same binary is refused by the model's `TypeId` in the
//!   component's header.
//! - **Exclusive entry.** A component is a [`Component`]: its header (the model's `TypeId`,
//!   the logger and the instance name, immutable after instantiation) and the [`Instance`] in
//!   an `UnsafeCell`. Every call takes the slot's busy bit with a compare-exchange; only
//!   while holding it does a `&mut` to the instance exist. A call that finds the bit taken —
//!   a second thread using the same instance at the same time, which FMI 2.0 §2.1.3 forbids —
//!   returns `fmi2Error` with a message and touches nothing.
//! - **Messages after the call.** Messages are buffered during the call and handed to the
//!   master's logger after the flag is released, from copies: nothing of the component is
//!   touched while the logger runs. So a logger may call back into the same instance (it gets
//!   an ordinary call, seeing the state the outer call left) or free it (the outer call's
//!   remaining messages are still delivered; its status is returned unchanged).
//! - **Nothing unwinds into C.** Every body runs in `catch_unwind`; a panic makes the instance
//!   `fatal` and the call return `fmi2Fatal` with a message.
//! - **FMU states are handles** ([`crate::fmu_state`]): looked up in the instance's registry,
//!   never dereferenced.

use crate::fmu_state::StateHandle;
use crate::instance::{Instance, StatusKind, invalid_argument};
use crate::logging::{self, Message, printf_escaped};
use crate::model::{Environment, Model};
use crate::registry;
use crate::state_machine::Function;
use crate::status::Status;
use fmi2_sys::*;
use std::any::TypeId;
use std::cell::UnsafeCell;
use std::ffi::{CStr, CString, c_char, c_void};
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::sync::Arc;

/// The largest element count one call accepts (a larger count is refused with a message
/// instead of reserving gigabytes).
pub const MAX_ELEMENTS: usize = 1 << 24;

/// The master's logger, the non-null form of `fmi2CallbackLogger`.
type Logger = unsafe extern "C" fn(
    fmi2ComponentEnvironment,
    fmi2String,
    fmi2Status,
    fmi2String,
    fmi2String,
    ...
);
// `Logger` is exactly the function type inside `fmi2CallbackLogger`.
const _: fn(Logger) -> fmi2CallbackLogger = Some;

/// The component's own copies of the caller's arrays.
#[derive(Default)]
struct Buffers {
    vrs: Vec<u32>,
    vrs2: Vec<u32>,
    reals: Vec<f64>,
    reals2: Vec<f64>,
    ints: Vec<i32>,
    ints2: Vec<i32>,
    bools: Vec<bool>,
    strings: Vec<String>,
    /// The strings of the last `fmi2GetString`, valid until the next call on the instance.
    c_strings: Vec<CString>,
}

impl Buffers {
    fn with_capacity(n: usize) -> Self {
        Self {
            vrs: Vec::with_capacity(n),
            vrs2: Vec::with_capacity(n),
            reals: Vec::with_capacity(n),
            reals2: Vec::with_capacity(n),
            ints: Vec::with_capacity(n),
            ints2: Vec::with_capacity(n),
            bools: Vec::with_capacity(n),
            ..Self::default()
        }
    }
}

struct Inner<M: Model> {
    instance: Instance<M>,
    buffers: Buffers,
}

/// The part of a component every model shares, first in its allocation (`repr(C)`), so it
/// can be read before the model type is known to be `M`.
struct Header {
    model: TypeId,
    logger: Logger,
    environment: fmi2ComponentEnvironment,
    name: Arc<CStr>,
}

/// Where a message goes: copies of the header's logger fields.
struct Contact {
    logger: Logger,
    environment: fmi2ComponentEnvironment,
    name: Arc<CStr>,
}

impl Header {
    fn contact(&self) -> Contact {
        Contact {
            logger: self.logger,
            environment: self.environment,
            name: Arc::clone(&self.name),
        }
    }
}

impl Contact {
    fn error(&self, text: &str) {
        log_to(
            self.logger,
            self.environment,
            &self.name,
            Status::Error,
            logging::ERROR,
            text,
        );
    }
}

/// What a slot of the instance table ([`crate::registry`]) holds.
#[repr(C)]
pub struct Component<M: Model> {
    header: Header,
    inner: UnsafeCell<Inner<M>>,
}

/// Takes the instance `c` names for a call of `f`: its slot's busy bit, the model type
/// checked. `None` refuses the call: silently for a value that is no live instance of this
/// binary (nobody to tell), with a message to its logger for a busy instance or one of
/// another model.
fn enter<M: Model>(c: fmi2Component, f: Function) -> Option<registry::Entry> {
    let entry = match registry::enter(c) {
        Ok(e) => e,
        Err(registry::Refusal::NotLive) => return None,
        Err(registry::Refusal::Busy) => {
            // SAFETY: while visiting, the component cannot be freed (registry docs), and
            // every component starts with a `Header` (`repr(C)`), whatever its model.
            let contact = registry::visit(c, |p| unsafe { &*p.cast::<Header>() }.contact());
            if let Some(contact) = contact {
                contact.error(&format!(
                    "{f}: refused: the instance is executing another call (one instance may \
                     not be used by two threads at the same time, FMI 2.0 §2.1.3); nothing was \
                     changed"
                ));
            }
            return None;
        }
    };
    // SAFETY: the entry holds the busy bit of a live component, which starts with a `Header`.
    let header = unsafe { &*entry.component().cast::<Header>() };
    if header.model != TypeId::of::<M>() {
        let contact = header.contact();
        registry::leave(entry);
        contact.error(&format!(
            "{f}: refused: the instance belongs to another FMU (another model type of the same \
             FMI layer), not to {}",
            std::any::type_name::<M>()
        ));
        return None;
    }
    Some(entry)
}

/// `text` as a C string for the logger: `%` doubled (the logger is a printf format), interior
/// NULs replaced.
fn c_text(text: &str) -> CString {
    CString::new(printf_escaped(text).replace('\0', "\u{fffd}")).unwrap_or_default()
}

/// Calls the logger once.
fn log_to(
    logger: Logger,
    environment: fmi2ComponentEnvironment,
    name: &CStr,
    status: Status,
    category: &str,
    text: &str,
) {
    let text = c_text(text);
    let category = c_text(category);
    // SAFETY: the logger was provided non-null by the master in fmi2Instantiate; all string
    // arguments are valid NUL-terminated strings that outlive the call, and the message has
    // no conversion specification left (every `%` is doubled), so no variadic argument is
    // read.
    unsafe {
        logger(
            environment,
            name.as_ptr(),
            status.to_fmi2(),
            category.as_ptr(),
            text.as_ptr(),
        )
    };
}

/// Hands `messages` to the logger, touching nothing but its arguments.
fn deliver(
    logger: Logger,
    environment: fmi2ComponentEnvironment,
    name: &CStr,
    messages: Vec<Message>,
) {
    for m in messages {
        // A panic while formatting must not unwind into C either.
        let _ = catch_unwind(AssertUnwindSafe(|| {
            log_to(logger, environment, name, m.status, m.category, &m.text)
        }));
    }
}

fn panic_message(payload: &(dyn std::any::Any + Send)) -> String {
    payload
        .downcast_ref::<&str>()
        .map(|s| (*s).to_owned())
        .or_else(|| payload.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "non-string payload".to_owned())
}

/// Runs `body` with exclusive access to the instance behind `c`, then delivers its messages.
/// Any `c` is safe: a value that is not a live instance of `M` of this binary is refused
/// (`fmi2Error`) without being dereferenced ([`crate::registry`]).
///
/// # Safety
/// `body` may read the caller's pointer arguments: they are valid as the calling `fmi2…`
/// function's contract states.
#[inline]
unsafe fn with_instance<M: Model>(
    c: fmi2Component,
    f: Function,
    body: impl FnOnce(&mut Instance<M>, &mut Buffers) -> Status,
) -> fmi2Status {
    let Some(entry) = enter::<M>(c, f) else {
        return fmi2Error;
    };
    // SAFETY: the entry holds a live `Component<M>` (model type checked by `enter`); only
    // shared references to it are formed (the mutable part is behind the `UnsafeCell`).
    let comp = unsafe { &*entry.component().cast::<Component<M>>() };
    let (status, messages) = {
        // SAFETY: the busy bit is ours, so no other reference to the inner part exists until
        // it is released below.
        let inner = unsafe { &mut *comp.inner.get() };
        let result = catch_unwind(AssertUnwindSafe(|| {
            body(&mut inner.instance, &mut inner.buffers)
        }));
        let status = match result {
            Ok(s) => s,
            Err(payload) => inner.instance.panicked(f, &panic_message(payload.as_ref())),
        };
        (status, inner.instance.take_messages())
    };
    if messages.is_empty() {
        registry::leave(entry);
        return status.to_fmi2();
    }
    let contact = comp.header.contact();
    registry::leave(entry);
    // From here on the component is not touched: the logger may use or free it.
    deliver(contact.logger, contact.environment, &contact.name, messages);
    status.to_fmi2()
}

/// Copies `n` elements of a caller array into `buf`.
///
/// # Safety
/// If non-null and `n > 0`, `ptr` points to `n` readable, initialised `T`s.
unsafe fn read_array<T: Copy>(
    ptr: *const T,
    n: usize,
    buf: &mut Vec<T>,
) -> Result<(), &'static str> {
    buf.clear();
    if n == 0 {
        return Ok(());
    }
    if ptr.is_null() {
        return Err("null pointer");
    }
    if n > MAX_ELEMENTS {
        return Err("more elements than this FMU accepts in one call (16777216)");
    }
    buf.reserve(n);
    // SAFETY: `ptr` is valid for `n` reads (contract); the destination is our own spare
    // capacity of at least `n` elements, which cannot overlap the caller's array; `set_len`
    // follows the initialisation.
    unsafe {
        std::ptr::copy_nonoverlapping(ptr, buf.as_mut_ptr(), n);
        buf.set_len(n);
    }
    Ok(())
}

/// Copies `src` to a caller array (which may be uninitialised).
///
/// # Safety
/// If `src` is non-empty, `dst` is non-null and valid for `src.len()` writes.
unsafe fn write_array<T: Copy>(src: &[T], dst: *mut T) {
    if src.is_empty() {
        return;
    }
    // SAFETY: valid for writes (contract); `src` is our own buffer, so no overlap.
    unsafe { std::ptr::copy_nonoverlapping(src.as_ptr(), dst, src.len()) };
}

/// Checks an output array pointer before the call (a null array with `n > 0` is refused).
fn output_ok<T>(ptr: *mut T, n: usize) -> Result<(), &'static str> {
    if n > 0 && ptr.is_null() {
        Err("null pointer")
    } else if n > MAX_ELEMENTS {
        Err("more elements than this FMU accepts in one call (16777216)")
    } else {
        Ok(())
    }
}

fn handle_of(state: fmi2FMUstate) -> Option<StateHandle> {
    (!state.is_null()).then(|| StateHandle(state.addr() as u64))
}

fn pointer_of(h: StateHandle) -> fmi2FMUstate {
    std::ptr::without_provenance_mut::<c_void>(h.0 as usize)
}

/// `fmi2GetTypesPlatform`: `"default"`.
pub fn get_types_platform() -> *const c_char {
    fmi2TypesPlatform.as_ptr()
}

/// `fmi2GetVersion`: `"2.0"`.
pub fn get_version() -> *const c_char {
    fmi2Version.as_ptr()
}

/// `fmi2Instantiate`: a new co-simulation instance, or null (with the reason logged when a
/// logger is available) for a null argument, a blank instance name, another `fmuType` or a
/// foreign GUID.
///
/// # Safety
/// Non-null string arguments are NUL-terminated; `functions` is null or points to a readable
/// `fmi2CallbackFunctions` whose logger, if set, is callable as a printf-style function.
pub unsafe fn instantiate<M: Model>(
    instance_name: fmi2String,
    fmu_type: fmi2Type,
    fmu_guid: fmi2String,
    resource_location: fmi2String,
    functions: *const fmi2CallbackFunctions,
    _visible: fmi2Boolean,
    logging_on: fmi2Boolean,
) -> fmi2Component {
    if functions.is_null() {
        return std::ptr::null_mut();
    }
    // SAFETY: non-null and readable by the contract; the struct is plain data, copied.
    let callbacks = unsafe { functions.read() };
    let Some(logger) = callbacks.logger else {
        return std::ptr::null_mut();
    };
    let environment = callbacks.componentEnvironment;
    let result = catch_unwind(AssertUnwindSafe(|| {
        let fail = |name: &CStr, message: String| {
            log_to(
                logger,
                environment,
                name,
                Status::Error,
                logging::ERROR,
                &message,
            );
            std::ptr::null_mut()
        };
        if instance_name.is_null() {
            return fail(
                c"",
                "fmi2Instantiate: instanceName is a null pointer".to_owned(),
            );
        }
        // SAFETY: non-null and NUL-terminated by the contract.
        let name_c: Arc<CStr> = Arc::from(unsafe { CStr::from_ptr(instance_name) });
        let Ok(name) = name_c.to_str().map(str::to_owned) else {
            return fail(
                &name_c,
                "fmi2Instantiate: instanceName is not UTF-8".to_owned(),
            );
        };
        if fmu_type != fmi2CoSimulation {
            return fail(
                &name_c,
                format!(
                    "fmi2Instantiate: fmuType {} is not supported: this FMU implements \
                     co-simulation only (fmi2CoSimulation = {fmi2CoSimulation})",
                    if fmu_type == fmi2ModelExchange {
                        "fmi2ModelExchange".to_owned()
                    } else {
                        fmu_type.to_string()
                    }
                ),
            );
        }
        if fmu_guid.is_null() {
            return fail(
                &name_c,
                "fmi2Instantiate: fmuGUID is a null pointer".to_owned(),
            );
        }
        // SAFETY: non-null and NUL-terminated by the contract.
        let guid = unsafe { CStr::from_ptr(fmu_guid) }.to_string_lossy();
        let resource_location = (!resource_location.is_null()).then(|| {
            // SAFETY: non-null and NUL-terminated by the contract.
            unsafe { CStr::from_ptr(resource_location) }
                .to_string_lossy()
                .into_owned()
        });
        let env = Environment {
            instance_name: name,
            resource_location,
            logging_on: logging_on != fmi2False,
        };
        match Instance::<M>::instantiate(env, &guid) {
            Err(message) => fail(&name_c, message),
            Ok(instance) => {
                let n = instance.description().variables().len().max(16);
                let component = Box::into_raw(Box::new(Component {
                    header: Header {
                        model: TypeId::of::<M>(),
                        logger,
                        environment,
                        name: Arc::clone(&name_c),
                    },
                    inner: UnsafeCell::new(Inner {
                        instance,
                        buffers: Buffers::with_capacity(n),
                    }),
                }));
                match registry::insert(component.cast()) {
                    Some(handle) => handle,
                    None => {
                        // SAFETY: from Box::into_raw just above, never shared.
                        drop(unsafe { Box::from_raw(component) });
                        fail(
                            &name_c,
                            format!(
                                "fmi2Instantiate: {} instances of this FMU are alive, the most \
                                 it holds at once: free one first",
                                registry::MAX_INSTANCES
                            ),
                        )
                    }
                }
            }
        }
    }));
    result.unwrap_or(std::ptr::null_mut())
}

/// `fmi2FreeInstance`: releases the instance and every FMU state still alive, in any state.
/// A value that is not a live instance of this FMU (null, freed already, another FMU's) is
/// ignored; an instance busy in another thread's call is not freed (with a message).
///
/// # Safety
/// None: any value is checked ([`crate::registry`]) before it is used.
pub unsafe fn free_instance<M: Model>(c: fmi2Component) {
    let Some(entry) = enter::<M>(c, Function::FreeInstance) else {
        return;
    };
    let component = registry::remove(entry).cast::<Component<M>>();
    // SAFETY: the pointer came from Box::into_raw in `instantiate` for `M` (type checked by
    // `enter`); `remove` emptied its slot while holding the busy bit and waited out every
    // visitor, so no call or visitor can reach it again: it is freed exactly once.
    let boxed = unsafe { Box::from_raw(component) };
    // Dropping plain data cannot panic; catch anyway so nothing unwinds into C.
    let _ = catch_unwind(AssertUnwindSafe(move || drop(boxed)));
}

/// Reads `n` NUL-terminated strings.
///
/// # Safety
/// If `n > 0` and `ptr` is non-null, it points to `n` readable pointers, each null or a
/// NUL-terminated string.
unsafe fn read_strings(
    ptr: *const fmi2String,
    n: usize,
    out: &mut Vec<String>,
) -> Result<(), &'static str> {
    let mut pointers: Vec<fmi2String> = Vec::new();
    // SAFETY: forwarded contract.
    unsafe { read_array(ptr, n, &mut pointers) }?;
    out.clear();
    for p in pointers {
        if p.is_null() {
            return Err("a string pointer is null");
        }
        // SAFETY: non-null and NUL-terminated (contract).
        let s = unsafe { CStr::from_ptr(p) };
        out.push(s.to_str().map_err(|_| "a string is not UTF-8")?.to_owned());
    }
    Ok(())
}

/// `fmi2SetDebugLogging`.
///
/// # Safety
/// `categories` points to `n` NUL-terminated strings.
pub unsafe fn set_debug_logging<M: Model>(
    c: fmi2Component,
    logging_on: fmi2Boolean,
    n: usize,
    categories: *const fmi2String,
) -> fmi2Status {
    let f = Function::SetDebugLogging;
    let body = |inst: &mut Instance<M>, b: &mut Buffers| {
        // SAFETY: the pointer is null or valid for the count given with it (contract).
        if let Err(reason) = unsafe { read_strings(categories, n, &mut b.strings) } {
            return inst.reject(f, invalid_argument(f, "categories", reason));
        }
        let names: Vec<&str> = b.strings.iter().map(String::as_str).collect();
        inst.set_debug_logging(logging_on != fmi2False, &names)
    };
    // SAFETY: `with_instance` checks `c`; `body` reads only what this function's contract covers.
    unsafe { with_instance(c, f, body) }
}

/// `fmi2SetupExperiment`.
///
/// # Safety
/// None: `c` is checked before use ([`crate::registry`]).
pub unsafe fn setup_experiment<M: Model>(
    c: fmi2Component,
    tolerance_defined: fmi2Boolean,
    tolerance: fmi2Real,
    start_time: fmi2Real,
    stop_time_defined: fmi2Boolean,
    stop_time: fmi2Real,
) -> fmi2Status {
    let tol = (tolerance_defined != fmi2False).then_some(tolerance);
    let stop = (stop_time_defined != fmi2False).then_some(stop_time);
    // SAFETY: forwarded contract.
    unsafe {
        with_instance(c, Function::SetupExperiment, |inst: &mut Instance<M>, _| {
            inst.setup_experiment(tol, start_time, stop)
        })
    }
}

macro_rules! plain {
    ($(#[$doc:meta])* $name:ident, $function:ident, $method:ident) => {
        $(#[$doc])*
        ///
        /// # Safety
        /// None: `c` is checked before use ([`crate::registry`]).
        pub unsafe fn $name<M: Model>(c: fmi2Component) -> fmi2Status {
            // SAFETY: forwarded contract.
            unsafe { with_instance(c, Function::$function, |inst: &mut Instance<M>, _| inst.$method()) }
        }
    };
}

plain!(
    /// `fmi2EnterInitializationMode`.
    enter_initialization_mode, EnterInitializationMode, enter_initialization_mode
);
plain!(
    /// `fmi2ExitInitializationMode`.
    exit_initialization_mode, ExitInitializationMode, exit_initialization_mode
);
plain!(
    /// `fmi2Terminate`.
    terminate, Terminate, terminate
);
plain!(
    /// `fmi2Reset`.
    reset, Reset, reset
);
plain!(
    /// `fmi2CancelStep`: always `fmi2Error` (no step is ever pending).
    cancel_step, CancelStep, cancel_step
);

/// `fmi2GetReal`.
///
/// # Safety
/// `vr` points to `nvr` readable value references and `value` to
/// `nvr` writable (possibly uninitialised) reals.
pub unsafe fn get_real<M: Model>(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *mut fmi2Real,
) -> fmi2Status {
    let f = Function::GetReal;
    let body = |inst: &mut Instance<M>, b: &mut Buffers| {
        // SAFETY: valid for `nvr` reads when non-null (contract).
        if let Err(r) = unsafe { read_array(vr, nvr, &mut b.vrs) } {
            return inst.reject(f, invalid_argument(f, "vr[]", r));
        }
        if let Err(r) = output_ok(value, nvr) {
            return inst.reject(f, invalid_argument(f, "value[]", r));
        }
        b.reals.clear();
        b.reals.resize(nvr, 0.0);
        let status = inst.get_real(&b.vrs, &mut b.reals);
        if status.is_success() {
            // SAFETY: `value` is valid for `nvr` writes (contract, checked non-null above).
            unsafe { write_array(&b.reals, value) };
        }
        status
    };
    // SAFETY: `with_instance` checks `c`; `body` reads only what this function's contract covers.
    unsafe { with_instance(c, f, body) }
}

/// `fmi2SetReal`: every value is checked before any is applied.
///
/// # Safety
/// `vr` and `value` point to `nvr` readable elements.
pub unsafe fn set_real<M: Model>(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *const fmi2Real,
) -> fmi2Status {
    let f = Function::SetReal;
    let body = |inst: &mut Instance<M>, b: &mut Buffers| {
        // SAFETY: valid for `nvr` reads when non-null (contract).
        if let Err(r) = unsafe { read_array(vr, nvr, &mut b.vrs) } {
            return inst.reject(f, invalid_argument(f, "vr[]", r));
        }
        // SAFETY: as above.
        if let Err(r) = unsafe { read_array(value, nvr, &mut b.reals) } {
            return inst.reject(f, invalid_argument(f, "value[]", r));
        }
        inst.set_real(&b.vrs, &b.reals)
    };
    // SAFETY: `with_instance` checks `c`; `body` reads only what this function's contract covers.
    unsafe { with_instance(c, f, body) }
}

/// `fmi2GetInteger` (Integer and Enumeration variables).
///
/// # Safety
/// As [`get_real`], with `fmi2Integer` values.
pub unsafe fn get_integer<M: Model>(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *mut fmi2Integer,
) -> fmi2Status {
    let f = Function::GetInteger;
    let body = |inst: &mut Instance<M>, b: &mut Buffers| {
        // SAFETY: valid for `nvr` reads when non-null (contract).
        if let Err(r) = unsafe { read_array(vr, nvr, &mut b.vrs) } {
            return inst.reject(f, invalid_argument(f, "vr[]", r));
        }
        if let Err(r) = output_ok(value, nvr) {
            return inst.reject(f, invalid_argument(f, "value[]", r));
        }
        b.ints.clear();
        b.ints.resize(nvr, 0);
        let status = inst.get_integer(&b.vrs, &mut b.ints);
        if status.is_success() {
            // SAFETY: valid for `nvr` writes (contract, checked non-null).
            unsafe { write_array(&b.ints, value) };
        }
        status
    };
    // SAFETY: `with_instance` checks `c`; `body` reads only what this function's contract covers.
    unsafe { with_instance(c, f, body) }
}

/// `fmi2SetInteger`.
///
/// # Safety
/// As [`set_real`], with `fmi2Integer` values.
pub unsafe fn set_integer<M: Model>(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *const fmi2Integer,
) -> fmi2Status {
    let f = Function::SetInteger;
    let body = |inst: &mut Instance<M>, b: &mut Buffers| {
        // SAFETY: valid for `nvr` reads when non-null (contract).
        if let Err(r) = unsafe { read_array(vr, nvr, &mut b.vrs) } {
            return inst.reject(f, invalid_argument(f, "vr[]", r));
        }
        // SAFETY: as above.
        if let Err(r) = unsafe { read_array(value, nvr, &mut b.ints) } {
            return inst.reject(f, invalid_argument(f, "value[]", r));
        }
        inst.set_integer(&b.vrs, &b.ints)
    };
    // SAFETY: `with_instance` checks `c`; `body` reads only what this function's contract covers.
    unsafe { with_instance(c, f, body) }
}

/// `fmi2GetBoolean`: `fmi2True`/`fmi2False`.
///
/// # Safety
/// As [`get_real`], with `fmi2Boolean` values.
pub unsafe fn get_boolean<M: Model>(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *mut fmi2Boolean,
) -> fmi2Status {
    let f = Function::GetBoolean;
    let body = |inst: &mut Instance<M>, b: &mut Buffers| {
        // SAFETY: valid for `nvr` reads when non-null (contract).
        if let Err(r) = unsafe { read_array(vr, nvr, &mut b.vrs) } {
            return inst.reject(f, invalid_argument(f, "vr[]", r));
        }
        if let Err(r) = output_ok(value, nvr) {
            return inst.reject(f, invalid_argument(f, "value[]", r));
        }
        b.bools.clear();
        b.bools.resize(nvr, false);
        let status = inst.get_boolean(&b.vrs, &mut b.bools);
        if status.is_success() {
            b.ints.clear();
            b.ints.extend(
                b.bools
                    .iter()
                    .map(|&x| if x { fmi2True } else { fmi2False }),
            );
            // SAFETY: valid for `nvr` writes (contract, checked non-null).
            unsafe { write_array(&b.ints, value) };
        }
        status
    };
    // SAFETY: `with_instance` checks `c`; `body` reads only what this function's contract covers.
    unsafe { with_instance(c, f, body) }
}

/// `fmi2SetBoolean`: any non-zero value is true (C's convention).
///
/// # Safety
/// As [`set_real`], with `fmi2Boolean` values.
pub unsafe fn set_boolean<M: Model>(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *const fmi2Boolean,
) -> fmi2Status {
    let f = Function::SetBoolean;
    let body = |inst: &mut Instance<M>, b: &mut Buffers| {
        // SAFETY: valid for `nvr` reads when non-null (contract).
        if let Err(r) = unsafe { read_array(vr, nvr, &mut b.vrs) } {
            return inst.reject(f, invalid_argument(f, "vr[]", r));
        }
        // SAFETY: as above.
        if let Err(r) = unsafe { read_array(value, nvr, &mut b.ints) } {
            return inst.reject(f, invalid_argument(f, "value[]", r));
        }
        b.bools.clear();
        b.bools.extend(b.ints.iter().map(|&x| x != fmi2False));
        inst.set_boolean(&b.vrs, &b.bools)
    };
    // SAFETY: `with_instance` checks `c`; `body` reads only what this function's contract covers.
    unsafe { with_instance(c, f, body) }
}

/// `fmi2GetString`: the strings stay valid until the next call on the instance.
///
/// # Safety
/// As [`get_real`], with `fmi2String` values.
pub unsafe fn get_string<M: Model>(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *mut fmi2String,
) -> fmi2Status {
    let f = Function::GetString;
    let body = |inst: &mut Instance<M>, b: &mut Buffers| {
        // SAFETY: valid for `nvr` reads when non-null (contract).
        if let Err(r) = unsafe { read_array(vr, nvr, &mut b.vrs) } {
            return inst.reject(f, invalid_argument(f, "vr[]", r));
        }
        if let Err(r) = output_ok(value, nvr) {
            return inst.reject(f, invalid_argument(f, "value[]", r));
        }
        let status = inst.get_string(&b.vrs, &mut b.strings);
        if status.is_success() {
            b.c_strings.clear();
            b.c_strings.extend(
                b.strings
                    .iter()
                    .map(|s| CString::new(s.replace('\0', "\u{fffd}")).unwrap_or_default()),
            );
            let pointers: Vec<fmi2String> = b.c_strings.iter().map(|s| s.as_ptr()).collect();
            // SAFETY: valid for `nvr` writes (contract, checked non-null).
            unsafe { write_array(&pointers, value) };
        }
        status
    };
    // SAFETY: `with_instance` checks `c`; `body` reads only what this function's contract covers.
    unsafe { with_instance(c, f, body) }
}

/// `fmi2SetString`: every string must be UTF-8.
///
/// # Safety
/// `vr` points to `nvr` value references, `value` to `nvr` readable
/// pointers to NUL-terminated strings.
pub unsafe fn set_string<M: Model>(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *const fmi2String,
) -> fmi2Status {
    let f = Function::SetString;
    let body = |inst: &mut Instance<M>, b: &mut Buffers| {
        // SAFETY: valid for `nvr` reads when non-null (contract).
        if let Err(r) = unsafe { read_array(vr, nvr, &mut b.vrs) } {
            return inst.reject(f, invalid_argument(f, "vr[]", r));
        }
        // SAFETY: as above, for the string pointers.
        if let Err(r) = unsafe { read_strings(value, nvr, &mut b.strings) } {
            return inst.reject(f, invalid_argument(f, "value[]", r));
        }
        inst.set_string(&b.vrs, &b.strings)
    };
    // SAFETY: `with_instance` checks `c`; `body` reads only what this function's contract covers.
    unsafe { with_instance(c, f, body) }
}

/// Reads `*state` of an in/out state argument.
///
/// # Safety
/// `state` is null or points to a readable `fmi2FMUstate`.
unsafe fn read_state_slot(state: *mut fmi2FMUstate) -> Result<Option<StateHandle>, &'static str> {
    if state.is_null() {
        return Err("null pointer");
    }
    // SAFETY: non-null and readable (contract).
    Ok(handle_of(unsafe { state.read() }))
}

/// `fmi2GetFMUstate`: `*FMUstate` is a live state to overwrite, or null for a new one.
///
/// # Safety
/// `fmu_state` points to a readable and writable `fmi2FMUstate`.
pub unsafe fn get_fmu_state<M: Model>(
    c: fmi2Component,
    fmu_state: *mut fmi2FMUstate,
) -> fmi2Status {
    let f = Function::GetFmuState;
    let body = |inst: &mut Instance<M>, _: &mut Buffers| {
        if let Some(refused) = inst.refuse_unsupported_state_call(f, false) {
            return refused;
        }
        // SAFETY: null or readable (contract).
        let mut slot = match unsafe { read_state_slot(fmu_state) } {
            Ok(s) => s,
            Err(r) => return inst.reject(f, invalid_argument(f, "FMUstate", r)),
        };
        let status = inst.get_fmu_state(&mut slot);
        if let (true, Some(h)) = (status.is_success(), slot) {
            // SAFETY: non-null (checked) and writable (contract).
            unsafe { fmu_state.write(pointer_of(h)) };
        }
        status
    };
    // SAFETY: `with_instance` checks `c`; `body` reads only what this function's contract covers.
    unsafe { with_instance(c, f, body) }
}

/// `fmi2SetFMUstate`.
///
/// # Safety
/// None: `c` is checked ([`crate::registry`]), `fmu_state` only looked up, never dereferenced.
pub unsafe fn set_fmu_state<M: Model>(c: fmi2Component, fmu_state: fmi2FMUstate) -> fmi2Status {
    let f = Function::SetFmuState;
    let body = |inst: &mut Instance<M>, _: &mut Buffers| {
        if let Some(refused) = inst.refuse_unsupported_state_call(f, false) {
            return refused;
        }
        match handle_of(fmu_state) {
            None => inst.reject(f, invalid_argument(f, "FMUstate", "null pointer")),
            Some(h) => inst.set_fmu_state(h),
        }
    };
    // SAFETY: `with_instance` checks `c`; `body` reads only what this function's contract covers.
    unsafe { with_instance(c, f, body) }
}

/// `fmi2FreeFMUstate`: frees `*FMUstate` and sets it to null (null `*FMUstate` is a no-op).
///
/// # Safety
/// `fmu_state` points to a readable and writable `fmi2FMUstate`.
pub unsafe fn free_fmu_state<M: Model>(
    c: fmi2Component,
    fmu_state: *mut fmi2FMUstate,
) -> fmi2Status {
    let f = Function::FreeFmuState;
    let body = |inst: &mut Instance<M>, _: &mut Buffers| {
        if let Some(refused) = inst.refuse_unsupported_state_call(f, false) {
            return refused;
        }
        // SAFETY: null or readable (contract).
        let mut slot = match unsafe { read_state_slot(fmu_state) } {
            Ok(s) => s,
            Err(r) => return inst.reject(f, invalid_argument(f, "FMUstate", r)),
        };
        let status = inst.free_fmu_state(&mut slot);
        if status.is_success() {
            // SAFETY: non-null (checked) and writable (contract).
            unsafe { fmu_state.write(std::ptr::null_mut()) };
        }
        status
    };
    // SAFETY: `with_instance` checks `c`; `body` reads only what this function's contract covers.
    unsafe { with_instance(c, f, body) }
}

/// `fmi2SerializedFMUstateSize`.
///
/// # Safety
/// `size` points to a writable `size_t`.
pub unsafe fn serialized_fmu_state_size<M: Model>(
    c: fmi2Component,
    fmu_state: fmi2FMUstate,
    size: *mut usize,
) -> fmi2Status {
    let f = Function::SerializedFmuStateSize;
    let body = |inst: &mut Instance<M>, _: &mut Buffers| {
        if let Some(refused) = inst.refuse_unsupported_state_call(f, true) {
            return refused;
        }
        let Some(h) = handle_of(fmu_state) else {
            return inst.reject(f, invalid_argument(f, "FMUstate", "null pointer"));
        };
        if size.is_null() {
            return inst.reject(f, invalid_argument(f, "size", "null pointer"));
        }
        let mut n = 0;
        let status = inst.serialized_fmu_state_size(h, &mut n);
        if status.is_success() {
            // SAFETY: non-null (checked) and writable (contract).
            unsafe { size.write(n) };
        }
        status
    };
    // SAFETY: `with_instance` checks `c`; `body` reads only what this function's contract covers.
    unsafe { with_instance(c, f, body) }
}

/// `fmi2SerializeFMUstate`: writes the format of [`crate::fmu_state`].
///
/// # Safety
/// `serialized_state` points to `size` writable bytes.
pub unsafe fn serialize_fmu_state<M: Model>(
    c: fmi2Component,
    fmu_state: fmi2FMUstate,
    serialized_state: *mut fmi2Byte,
    size: usize,
) -> fmi2Status {
    let f = Function::SerializeFmuState;
    let body = |inst: &mut Instance<M>, _: &mut Buffers| {
        if let Some(refused) = inst.refuse_unsupported_state_call(f, true) {
            return refused;
        }
        let Some(h) = handle_of(fmu_state) else {
            return inst.reject(f, invalid_argument(f, "FMUstate", "null pointer"));
        };
        if serialized_state.is_null() {
            return inst.reject(f, invalid_argument(f, "serializedState", "null pointer"));
        }
        let status = inst.serialize_fmu_state(h, size);
        if status.is_success() {
            // SAFETY: `serialized_state` is non-null and valid for `size` writes, and the
            // instance checked that the bytes fit in `size`.
            unsafe { write_array(inst.serialized(), serialized_state.cast::<u8>()) };
        }
        status
    };
    // SAFETY: `with_instance` checks `c`; `body` reads only what this function's contract covers.
    unsafe { with_instance(c, f, body) }
}

/// `fmi2DeSerializeFMUstate`: checks framing, checksum, GUID, the layer's fields and (through
/// the model) every value.
///
/// # Safety
/// `serialized_state` points to `size` readable bytes; `fmu_state`
/// points to a readable and writable `fmi2FMUstate`.
pub unsafe fn deserialize_fmu_state<M: Model>(
    c: fmi2Component,
    serialized_state: *const fmi2Byte,
    size: usize,
    fmu_state: *mut fmi2FMUstate,
) -> fmi2Status {
    let f = Function::DeSerializeFmuState;
    let body = |inst: &mut Instance<M>, _: &mut Buffers| {
        if let Some(refused) = inst.refuse_unsupported_state_call(f, true) {
            return refused;
        }
        // SAFETY: null or readable (contract).
        let mut slot = match unsafe { read_state_slot(fmu_state) } {
            Ok(s) => s,
            Err(r) => return inst.reject(f, invalid_argument(f, "FMUstate", r)),
        };
        let mut bytes = Vec::new();
        // SAFETY: valid for `size` reads when non-null (contract).
        if let Err(r) = unsafe { read_array(serialized_state.cast::<u8>(), size, &mut bytes) } {
            return inst.reject(f, invalid_argument(f, "serializedState", r));
        }
        let status = inst.deserialize_fmu_state(&bytes, &mut slot);
        if let (true, Some(h)) = (status.is_success(), slot) {
            // SAFETY: non-null (checked) and writable (contract).
            unsafe { fmu_state.write(pointer_of(h)) };
        }
        status
    };
    // SAFETY: `with_instance` checks `c`; `body` reads only what this function's contract covers.
    unsafe { with_instance(c, f, body) }
}

/// `fmi2GetDirectionalDerivative`: the seed is copied before anything is written, so
/// `dvKnown` and `dvUnknown` may be the same array.
///
/// # Safety
/// `v_unknown` points to `n_unknown` value references and `dv_unknown`
/// to `n_unknown` writable reals, `v_known` and `dv_known` to `n_known` readable elements.
pub unsafe fn get_directional_derivative<M: Model>(
    c: fmi2Component,
    v_unknown: *const fmi2ValueReference,
    n_unknown: usize,
    v_known: *const fmi2ValueReference,
    n_known: usize,
    dv_known: *const fmi2Real,
    dv_unknown: *mut fmi2Real,
) -> fmi2Status {
    let f = Function::GetDirectionalDerivative;
    let body = |inst: &mut Instance<M>, b: &mut Buffers| {
        // SAFETY (all three reads): each pointer is null or valid for its count (contract).
        if let Err(r) = unsafe { read_array(v_unknown, n_unknown, &mut b.vrs) } {
            return inst.reject(f, invalid_argument(f, "vUnknown_ref[]", r));
        }
        // SAFETY: see above.
        if let Err(r) = unsafe { read_array(v_known, n_known, &mut b.vrs2) } {
            return inst.reject(f, invalid_argument(f, "vKnown_ref[]", r));
        }
        // SAFETY: see above.
        if let Err(r) = unsafe { read_array(dv_known, n_known, &mut b.reals2) } {
            return inst.reject(f, invalid_argument(f, "dvKnown[]", r));
        }
        if let Err(r) = output_ok(dv_unknown, n_unknown) {
            return inst.reject(f, invalid_argument(f, "dvUnknown[]", r));
        }
        b.reals.clear();
        b.reals.resize(n_unknown, 0.0);
        let status = inst.get_directional_derivative(&b.vrs, &b.vrs2, &b.reals2, &mut b.reals);
        if status.is_success() {
            // SAFETY: valid for `n_unknown` writes (contract, checked non-null).
            unsafe { write_array(&b.reals, dv_unknown) };
        }
        status
    };
    // SAFETY: `with_instance` checks `c`; `body` reads only what this function's contract covers.
    unsafe { with_instance(c, f, body) }
}

/// `fmi2SetRealInputDerivatives`.
///
/// # Safety
/// `vr`, `order`, `value` point to `nvr` readable elements.
pub unsafe fn set_real_input_derivatives<M: Model>(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    order: *const fmi2Integer,
    value: *const fmi2Real,
) -> fmi2Status {
    let f = Function::SetRealInputDerivatives;
    let body = |inst: &mut Instance<M>, b: &mut Buffers| {
        if !inst.description().capabilities().can_interpolate_inputs {
            // Refused before the arrays are looked at.
            return inst.set_real_input_derivatives(&[], &[], &[]);
        }
        // SAFETY (all three reads): each pointer is null or valid for `nvr` (contract).
        if let Err(r) = unsafe { read_array(vr, nvr, &mut b.vrs) } {
            return inst.reject(f, invalid_argument(f, "vr[]", r));
        }
        // SAFETY: see above.
        if let Err(r) = unsafe { read_array(order, nvr, &mut b.ints2) } {
            return inst.reject(f, invalid_argument(f, "order[]", r));
        }
        // SAFETY: see above.
        if let Err(r) = unsafe { read_array(value, nvr, &mut b.reals) } {
            return inst.reject(f, invalid_argument(f, "value[]", r));
        }
        inst.set_real_input_derivatives(&b.vrs, &b.ints2, &b.reals)
    };
    // SAFETY: `with_instance` checks `c`; `body` reads only what this function's contract covers.
    unsafe { with_instance(c, f, body) }
}

/// `fmi2GetRealOutputDerivatives`.
///
/// # Safety
/// `vr`, `order` point to `nvr` readable elements, `value` to `nvr`
/// writable reals.
pub unsafe fn get_real_output_derivatives<M: Model>(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    order: *const fmi2Integer,
    value: *mut fmi2Real,
) -> fmi2Status {
    let f = Function::GetRealOutputDerivatives;
    let body = |inst: &mut Instance<M>, b: &mut Buffers| {
        if inst
            .description()
            .capabilities()
            .max_output_derivative_order
            == 0
        {
            // Refused before the arrays are looked at.
            return inst.get_real_output_derivatives(&[], &[], &mut []);
        }
        // SAFETY (both reads): each pointer is null or valid for `nvr` (contract).
        if let Err(r) = unsafe { read_array(vr, nvr, &mut b.vrs) } {
            return inst.reject(f, invalid_argument(f, "vr[]", r));
        }
        // SAFETY: see above.
        if let Err(r) = unsafe { read_array(order, nvr, &mut b.ints2) } {
            return inst.reject(f, invalid_argument(f, "order[]", r));
        }
        if let Err(r) = output_ok(value, nvr) {
            return inst.reject(f, invalid_argument(f, "value[]", r));
        }
        b.reals.clear();
        b.reals.resize(nvr, 0.0);
        let status = inst.get_real_output_derivatives(&b.vrs, &b.ints2, &mut b.reals);
        if status.is_success() {
            // SAFETY: valid for `nvr` writes (contract, checked non-null).
            unsafe { write_array(&b.reals, value) };
        }
        status
    };
    // SAFETY: `with_instance` checks `c`; `body` reads only what this function's contract covers.
    unsafe { with_instance(c, f, body) }
}

/// `fmi2DoStep`.
///
/// # Safety
/// None: `c` is checked before use ([`crate::registry`]).
pub unsafe fn do_step<M: Model>(
    c: fmi2Component,
    current_communication_point: fmi2Real,
    communication_step_size: fmi2Real,
    no_set_fmu_state_prior: fmi2Boolean,
) -> fmi2Status {
    // SAFETY: forwarded contract.
    unsafe {
        with_instance(c, Function::DoStep, |inst: &mut Instance<M>, _| {
            inst.do_step(
                current_communication_point,
                communication_step_size,
                no_set_fmu_state_prior != fmi2False,
            )
        })
    }
}

/// `fmi2GetStatus`: `fmi2Discard` with a message (no asynchronous step).
///
/// # Safety
/// None: `c` is checked before use ([`crate::registry`]).
pub unsafe fn get_status<M: Model>(
    c: fmi2Component,
    kind: fmi2StatusKind,
    _value: *mut fmi2Status,
) -> fmi2Status {
    // SAFETY: forwarded contract.
    unsafe {
        with_instance(c, Function::GetStatus, |inst: &mut Instance<M>, _| {
            inst.get_status(StatusKind::from_fmi2(kind))
        })
    }
}

/// `fmi2GetRealStatus`: `fmi2LastSuccessfulTime` is the time reached.
///
/// # Safety
/// `value` points to a writable `fmi2Real`.
pub unsafe fn get_real_status<M: Model>(
    c: fmi2Component,
    kind: fmi2StatusKind,
    value: *mut fmi2Real,
) -> fmi2Status {
    let f = Function::GetRealStatus;
    let body = |inst: &mut Instance<M>, _: &mut Buffers| {
        let kind = StatusKind::from_fmi2(kind);
        if kind == StatusKind::LastSuccessfulTime && value.is_null() {
            return inst.reject(f, invalid_argument(f, "value", "null pointer"));
        }
        let mut t = 0.0;
        let status = inst.get_real_status(kind, &mut t);
        if status.is_success() {
            // SAFETY: non-null (checked) and writable (contract).
            unsafe { value.write(t) };
        }
        status
    };
    // SAFETY: `with_instance` checks `c`; `body` reads only what this function's contract covers.
    unsafe { with_instance(c, f, body) }
}

/// `fmi2GetIntegerStatus`: `fmi2Discard` with a message.
///
/// # Safety
/// None: `c` is checked before use ([`crate::registry`]).
pub unsafe fn get_integer_status<M: Model>(
    c: fmi2Component,
    kind: fmi2StatusKind,
    _value: *mut fmi2Integer,
) -> fmi2Status {
    // SAFETY: forwarded contract.
    unsafe {
        with_instance(
            c,
            Function::GetIntegerStatus,
            |inst: &mut Instance<M>, _| inst.get_integer_status(StatusKind::from_fmi2(kind)),
        )
    }
}

/// `fmi2GetBooleanStatus`: `fmi2Terminated` after a discarded step is true; otherwise
/// `fmi2Discard` with a message.
///
/// # Safety
/// `value` points to a writable `fmi2Boolean`.
pub unsafe fn get_boolean_status<M: Model>(
    c: fmi2Component,
    kind: fmi2StatusKind,
    value: *mut fmi2Boolean,
) -> fmi2Status {
    let f = Function::GetBooleanStatus;
    let body = |inst: &mut Instance<M>, _: &mut Buffers| {
        let kind = StatusKind::from_fmi2(kind);
        if kind == StatusKind::Terminated && value.is_null() {
            return inst.reject(f, invalid_argument(f, "value", "null pointer"));
        }
        let mut b = false;
        let status = inst.get_boolean_status(kind, &mut b);
        if status.is_success() {
            // SAFETY: non-null (checked for the only kind that succeeds) and writable.
            unsafe { value.write(if b { fmi2True } else { fmi2False }) };
        }
        status
    };
    // SAFETY: `with_instance` checks `c`; `body` reads only what this function's contract covers.
    unsafe { with_instance(c, f, body) }
}

/// `fmi2GetStringStatus`: `fmi2Discard` with a message.
///
/// # Safety
/// None: `c` is checked before use ([`crate::registry`]).
pub unsafe fn get_string_status<M: Model>(
    c: fmi2Component,
    kind: fmi2StatusKind,
    _value: *mut fmi2String,
) -> fmi2Status {
    // SAFETY: forwarded contract.
    unsafe {
        with_instance(c, Function::GetStringStatus, |inst: &mut Instance<M>, _| {
            inst.get_string_status(StatusKind::from_fmi2(kind))
        })
    }
}
