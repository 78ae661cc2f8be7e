//! Runs [`Action`]s against a loaded FMU through its raw C ABI, checks every invariant of
//! [`crate::finding::invariant`] on each call and tracks the world: instance slots with their
//! life-cycle state, time and stop time; FMU-state handles (live or stale); saved
//! serializations.
//!
//! An action that refers to something that does not exist (an empty slot, an unknown handle
//! or blob id — possible in a shortened replay) is skipped, not run.

use crate::action::*;
use crate::callbacks::{self, Environment, fz_count_nonfinite, fz_count_not_boolean};
use crate::check::{self, StatusContext, Transition};
use crate::finding::{Finding, invariant as inv};
use crate::fmu::{FmuFile, Functions, Library, load_library};
use crate::memory::Buffer;
use crate::oracle::{self, Func, Life, status as st};
use crate::rng::Rng;
use fmi2_import::instance::MAX_SERIALIZED_STATE_BYTES;
use fmi2_sys::*;
use std::collections::BTreeMap;
use std::ffi::{CStr, CString, c_char};
use std::ptr::{null, null_mut};

/// The number of instance slots.
pub const MAX_SLOTS: usize = 8;

/// The canary a Real output buffer is filled with: a NaN, so an unwritten value also fails the
/// finiteness check.
pub const REAL_CANARY: u64 = 0x7ff4_0000_c0de_0001;
/// The canary of Integer / Boolean outputs (not 0 or 1).
pub const INT_CANARY: i32 = 0x5a5a_c0de;
/// The canary of `fmi2SerializedFMUstateSize`'s output.
pub const SIZE_CANARY: usize = usize::MAX - 0x5a;
/// The largest garbage serialization the executor builds.
const MAX_GARBAGE: u32 = 1 << 16;
/// Relative margin beyond the stop time past which a step must be refused (the FMU may accept
/// round-off below it).
const STOP_MARGIN: f64 = 1e-6;

/// What the executor tracks per instance: the copy of the model the FMU must agree with.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Saved {
    /// Life-cycle state (`None`: unknown).
    pub life: Option<Life>,
    /// Current communication point.
    pub time: f64,
    /// The communication point of the last step.
    pub prev_time: f64,
    /// `startTime` of `fmi2SetupExperiment`.
    pub start: f64,
    /// Defined `stopTime`, if any.
    pub stop: Option<f64>,
}

impl Saved {
    fn fresh() -> Self {
        Self {
            life: Some(Life::Instantiated),
            time: 0.0,
            prev_time: 0.0,
            start: 0.0,
            stop: None,
        }
    }
}

/// One live instance.
#[derive(Debug)]
pub struct InstanceModel {
    /// The `fmi2Component`.
    pub comp: fmi2Component,
    /// Its logger environment.
    pub env: Environment,
    /// The instance name passed.
    pub name: String,
    /// Tracked state and times.
    pub model: Saved,
    /// A logger was given.
    pub has_logger: bool,
    /// Non-OK statuses must come with a message (false after the host switched logging off).
    pub logs_required: bool,
    // Kept alive until fmi2FreeInstance: the FMU may keep pointers to them.
    _callbacks: Box<fmi2CallbackFunctions>,
    _strings: Vec<CString>,
}

/// An FMU state the FMU returned.
#[derive(Debug, Clone, Copy)]
pub struct Handle {
    /// The pointer value.
    pub ptr: usize,
    /// The instance it belongs to (`None`: used across instances, ownership unclear).
    pub owner: Option<u8>,
    /// Not yet freed (by `fmi2FreeFMUstate` or by freeing its instance).
    pub alive: bool,
    /// The instance model when the state was taken (`None`: unknown, e.g. deserialized from
    /// mutated bytes).
    pub saved: Option<Saved>,
}

/// A serialization the FMU produced.
#[derive(Debug, Clone)]
pub struct SavedBlob {
    /// The bytes.
    pub bytes: Vec<u8>,
    /// The model of the state it was made from.
    pub saved: Option<Saved>,
}

/// Everything the executor tracks.
#[derive(Debug, Default)]
pub struct World {
    /// Instance slots.
    pub slots: Vec<Option<InstanceModel>>,
    /// FMU-state handles by id.
    pub handles: BTreeMap<u32, Handle>,
    /// Serializations by blob id.
    pub blobs: BTreeMap<u32, SavedBlob>,
}

impl World {
    fn new() -> Self {
        Self {
            slots: (0..MAX_SLOTS).map(|_| None).collect(),
            ..Self::default()
        }
    }

    /// The instance in `slot`, if live.
    pub fn instance(&self, slot: u8) -> Option<&InstanceModel> {
        self.slots.get(slot as usize).and_then(Option::as_ref)
    }

    /// Live instance slots.
    pub fn live_slots(&self) -> Vec<u8> {
        (0..self.slots.len() as u8)
            .filter(|s| self.instance(*s).is_some())
            .collect()
    }
}

/// The result of one action.
#[derive(Debug, Clone, PartialEq)]
pub struct Outcome {
    /// The function.
    pub func: Func,
    /// The status of the main call (`None` for void / pointer-returning functions or a skip).
    pub status: Option<u32>,
    /// The action referred to something absent and was not run.
    pub skipped: bool,
    /// Violations.
    pub findings: Vec<Finding>,
    /// Coverage features reached (`function@state:status` and tags).
    pub features: Vec<String>,
    /// Real values returned by the call (bit patterns), for determinism comparisons.
    pub values: Vec<u64>,
}

/// What a state argument turned out to be.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum StateKind {
    Null,
    Live(u32),
    Stale(u32),
    Foreign,
}

impl StateKind {
    fn invalid(self) -> bool {
        matches!(self, StateKind::Stale(_) | StateKind::Foreign)
    }

    fn tag(self) -> &'static str {
        match self {
            StateKind::Null => "null-state",
            StateKind::Live(_) => "live-state",
            StateKind::Stale(_) => "stale-state",
            StateKind::Foreign => "foreign-state",
        }
    }
}

/// Bookkeeping of an instance call between its arguments and its status.
struct Pre {
    slot: Option<u8>,
    comp: fmi2Component,
    ctx: StatusContext,
    logged_before: u64,
    armed: bool,
}

/// Skips an action (see the module documentation).
struct Skip;

fn cstring(s: &str) -> CString {
    CString::new(s.replace('\0', "?")).expect("NUL bytes replaced")
}

fn opt_ptr(s: &Option<CString>) -> *const c_char {
    s.as_ref().map_or(null(), |c| c.as_ptr())
}

/// A value-reference array as the FMU sees it.
struct VrArray {
    ptr: *const fmi2ValueReference,
    n: usize,
    _buf: Option<Buffer>,
}

fn vr_array(refs: &Refs) -> VrArray {
    match refs {
        Refs::List(v) => {
            let b = Buffer::from_slice(v);
            VrArray {
                ptr: b.ptr(),
                n: v.len(),
                _buf: Some(b),
            }
        }
        Refs::Null(n) => VrArray {
            ptr: null(),
            n: *n,
            _buf: None,
        },
    }
}

/// An input array of `n` elements from `vals` (padded with `pad`, cut to `n`), or NULL.
fn input_array<T: Copy>(vals: &Vals<T>, n: usize, pad: T) -> Option<Buffer> {
    match vals {
        Vals::Null => None,
        Vals::List(v) => {
            let b = Buffer::of(n, pad);
            for (i, x) in v.iter().take(n).enumerate() {
                b.write(i, *x);
            }
            Some(b)
        }
    }
}

fn ptr_of<T>(b: &Option<Buffer>) -> *mut T {
    b.as_ref().map_or(null_mut(), |b| b.ptr())
}

/// An output array: `(buffer, canary-filled)`, or no buffer for `Out::Null`. For
/// `Out::AliasRefs` the buffer is the value-reference array itself (rebuilt here so that it is
/// long enough for both views).
fn output_array<T: Copy>(
    out: Out,
    n: usize,
    canary: T,
    vrs: &mut VrArray,
) -> (Option<Buffer>, bool) {
    match out {
        Out::Null => (None, false),
        Out::Canary => (Some(Buffer::of(n, canary)), true),
        Out::Uninit => (Some(Buffer::uninit(n * size_of::<T>())), false),
        Out::AliasRefs => {
            if vrs.ptr.is_null() {
                return (None, false);
            }
            let len = (n * size_of::<T>()).max(n * 4);
            let b = Buffer::uninit(len);
            // SAFETY: `vrs.ptr` holds `n` value references (built by `vr_array`).
            let refs = unsafe { std::slice::from_raw_parts(vrs.ptr, n) }.to_vec();
            for (i, v) in refs.iter().enumerate() {
                b.write(i, *v);
            }
            vrs.ptr = b.ptr();
            (Some(b), false)
        }
    }
}

/// Runs actions against one loaded FMU.
pub struct Executor<'f> {
    fmu: &'f FmuFile,
    fns: Functions,
    /// The tracked world.
    pub world: World,
    foreign: BTreeMap<u8, Buffer>,
    guid: CString,
    resources: CString,
    string_canary: CString,
    /// Keep every message of every instance (for determinism comparisons).
    pub keep_messages: bool,
    // Dropped last (after the instances are freed in `Drop`).
    _library: Library,
}

macro_rules! f {
    ($self:ident . $name:ident) => {
        $self.fns.$name.expect("every function is resolved at load")
    };
}

impl<'f> Executor<'f> {
    /// Loads the FMU's library.
    pub fn new(fmu: &'f FmuFile) -> Result<Self, crate::error::FuzzError> {
        let library = load_library(&fmu.library_path)?;
        Ok(Self {
            fmu,
            fns: *library.functions(),
            world: World::new(),
            foreign: BTreeMap::new(),
            guid: cstring(&fmu.description.guid),
            resources: cstring(&fmu.resources_uri),
            string_canary: cstring("fmi-fuzz: output not written"),
            keep_messages: false,
            _library: library,
        })
    }

    /// The FMU.
    pub fn fmu(&self) -> &FmuFile {
        self.fmu
    }

    /// The resolved functions.
    pub fn functions(&self) -> &Functions {
        &self.fns
    }

    /// Frees every live instance (FMU states they own are left to the FMU to release, as
    /// FMI 2.0 requires of `fmi2FreeInstance`) and forgets handles and blobs.
    pub fn free_all(&mut self) {
        for slot in 0..self.world.slots.len() {
            if let Some(m) = self.world.slots[slot].take() {
                // SAFETY: a live instance of this library, freed once.
                unsafe { f!(self.fmi2FreeInstance)(m.comp) };
            }
        }
        self.world.handles.clear();
        self.world.blobs.clear();
    }

    /// Runs one action.
    pub fn execute(&mut self, action: &Action) -> Outcome {
        let func = action.call.func();
        let mut out = Outcome {
            func,
            status: None,
            skipped: false,
            findings: Vec::new(),
            features: Vec::new(),
            values: Vec::new(),
        };
        if self.dispatch(action, &mut out).is_err() {
            out.skipped = true;
        }
        out
    }

    fn model(&mut self, slot: Option<u8>) -> Option<&mut InstanceModel> {
        slot.and_then(|s| self.world.slots.get_mut(s as usize))
            .and_then(Option::as_mut)
    }

    /// Looks up the instance, builds the status context and arms the re-entrant call.
    fn pre(&mut self, func: Func, inst: Option<u8>, reenter: Option<ReCall>) -> Result<Pre, Skip> {
        let caps = self.fmu.capabilities;
        let unsupported = oracle::unsupported(func, &caps);
        let Some(slot) = inst else {
            return Ok(Pre {
                slot: None,
                comp: null_mut(),
                ctx: StatusContext {
                    func,
                    null_instance: true,
                    life: None,
                    unsupported,
                    log_required: false,
                    logged: false,
                    asynchronous: caps.run_asynchronously,
                },
                logged_before: 0,
                armed: false,
            });
        };
        let fns = self.fns;
        let m = self.world.instance(slot).ok_or(Skip)?;
        let armed = match reenter {
            Some(call) if m.has_logger && func != Func::FreeInstance => {
                m.env.arm_reentry(&fns, m.comp, call);
                true
            }
            _ => false,
        };
        Ok(Pre {
            slot: Some(slot),
            comp: m.comp,
            ctx: StatusContext {
                func,
                null_instance: false,
                life: m.model.life,
                unsupported,
                log_required: m.has_logger && m.logs_required,
                logged: false,
                asynchronous: caps.run_asynchronously,
            },
            logged_before: m.env.outer_count(),
            armed,
        })
    }

    /// Status checks, message check, re-entry outcome, coverage feature, transition.
    /// `restore` is the saved model a successful `fmi2SetFMUstate` restores.
    fn post(
        &mut self,
        pre: &mut Pre,
        status: u32,
        restore: Option<Option<Saved>>,
        out: &mut Outcome,
    ) {
        let func = pre.ctx.func;
        let mut reentry_failed = false;
        if let Some(m) = pre.slot.and_then(|s| self.world.instance(s)) {
            pre.ctx.logged = m.env.outer_count() > pre.logged_before;
            if pre.armed
                && let Some(r) = m.env.take_reentry()
            {
                out.features
                    .push(format!("reentry:{}:{}", r.func.name(), st::name(r.status)));
                let during = format!("re-entrant call from the logger during {func}");
                if r.status > st::PENDING {
                    out.findings.push(Finding::new(
                        inv::STATUS_OUT_OF_RANGE,
                        r.func.name(),
                        format!("{during}: status {}", r.status),
                    ));
                } else if r.status == st::FATAL {
                    out.findings.push(Finding::new(
                        inv::FATAL,
                        r.func.name(),
                        format!("{during}: fmi2Fatal"),
                    ));
                }
                if let Some(v) = r.value
                    && !v.is_finite()
                {
                    out.findings.push(Finding::new(
                        inv::NON_FINITE_OUTPUT,
                        r.func.name(),
                        format!("{during}: value {v}"),
                    ));
                }
                // A legal re-entrant call that failed moved the instance to `error` (or worse):
                // exactly when is not documented, so the state becomes unknown.
                reentry_failed = !st::succeeded(r.status)
                    && pre
                        .ctx
                        .life
                        .is_none_or(|l| oracle::allowed(r.func, l) || r.status != st::ERROR);
            }
        }
        out.findings.extend(check::check_status(&pre.ctx, status));
        let life = pre.ctx.life.map_or("?", Life::short);
        out.features
            .push(format!("{}@{}:{}", func.name(), life, st::name(status)));
        let transition = check::transition(&pre.ctx, status);
        if let Some(m) = self.model(pre.slot) {
            match transition {
                Transition::Known(l) => m.model.life = Some(l),
                Transition::Unknown => m.model.life = None,
                Transition::Restore => match restore.flatten() {
                    Some(saved) => m.model = saved,
                    None => m.model.life = None,
                },
            }
            // A failed re-entrant call may have moved the instance to `error`.
            if reentry_failed {
                m.model.life = None;
            }
        }
        if out.status.is_none() {
            out.status = Some(status);
        }
    }

    fn foreign_ptr(&mut self, byte: u8) -> usize {
        let b = self
            .foreign
            .entry(byte)
            .or_insert_with(|| Buffer::filled(4096, byte));
        b.ptr::<u8>() as usize
    }

    fn resolve(&mut self, r: StateRef) -> Result<(fmi2FMUstate, StateKind), Skip> {
        Ok(match r {
            StateRef::Null => (null_mut(), StateKind::Null),
            StateRef::Foreign(b) => (self.foreign_ptr(b) as fmi2FMUstate, StateKind::Foreign),
            StateRef::Handle(id) => {
                let h = *self.world.handles.get(&id).ok_or(Skip)?;
                if h.alive {
                    (h.ptr as fmi2FMUstate, StateKind::Live(id))
                } else if let Some((&other, _)) = self
                    .world
                    .handles
                    .iter()
                    .find(|(_, o)| o.alive && o.ptr == h.ptr)
                {
                    // The allocator reused the address for a live state: it is not stale.
                    (h.ptr as fmi2FMUstate, StateKind::Live(other))
                } else {
                    (h.ptr as fmi2FMUstate, StateKind::Stale(id))
                }
            }
        })
    }

    fn saved_of(&self, slot: Option<u8>) -> Option<Saved> {
        slot.and_then(|s| self.world.instance(s)).map(|m| m.model)
    }

    /// Records a state the FMU returned in `*FMUstate` for target `target`.
    fn store_handle(
        &mut self,
        slot: Option<u8>,
        target: Slot,
        kind: Option<StateKind>,
        ptr: fmi2FMUstate,
        saved: Option<Saved>,
        out: &mut Outcome,
    ) {
        let func = out.func.name();
        match (target, kind) {
            (Slot::Fresh(id), _) => {
                if ptr.is_null() {
                    out.findings.push(Finding::new(
                        inv::INVALID_OUTPUT,
                        func,
                        "succeeded but left *FMUstate NULL",
                    ));
                    return;
                }
                self.world.handles.insert(
                    id,
                    Handle {
                        ptr: ptr as usize,
                        owner: slot,
                        alive: true,
                        saved,
                    },
                );
            }
            (Slot::Existing(_), Some(StateKind::Live(id))) => {
                if let Some(h) = self.world.handles.get_mut(&id) {
                    h.ptr = ptr as usize;
                    h.saved = saved;
                    if h.owner != slot {
                        h.owner = None;
                    }
                }
            }
            _ => {}
        }
    }

    fn state_accepted(&self, kind: StateKind, what: &str, out: &mut Outcome) {
        out.findings.push(Finding::new(
            inv::INVALID_STATE_ACCEPTED,
            out.func.name(),
            format!(
                "{}{}{what} accepted",
                match kind {
                    StateKind::Null => "a NULL FMU state",
                    StateKind::Stale(_) => "a stale (already freed) FMU state",
                    StateKind::Foreign => "a foreign pointer as FMU state",
                    StateKind::Live(_) => "a live FMU state",
                },
                if what.is_empty() { "" } else { " " }
            ),
        ));
    }

    /// The size query shared by `fmi2SerializedFMUstateSize` and the one made before
    /// `fmi2SerializeFMUstate`: `(status, size if written)`.
    fn size_query(
        &mut self,
        inst: Option<u8>,
        state: StateRef,
        null_size: bool,
        reenter: Option<ReCall>,
        out: &mut Outcome,
    ) -> Result<(u32, Option<usize>), Skip> {
        let mut pre = self.pre(Func::SerializedFMUstateSize, inst, reenter)?;
        let (ptr, kind) = self.resolve(state)?;
        let mut size = SIZE_CANARY;
        let size_ptr: *mut usize = if null_size { null_mut() } else { &mut size };
        // SAFETY: `ptr` is whatever the action describes (the FMU must validate it); `size_ptr`
        // is NULL or a writable size_t.
        let status = unsafe { f!(self.fmi2SerializedFMUstateSize)(pre.comp, ptr, size_ptr) };
        let mut sub = Outcome {
            func: Func::SerializedFMUstateSize,
            ..out.clone()
        };
        sub.findings.clear();
        sub.features.clear();
        if st::succeeded(status) {
            if kind.invalid() || kind == StateKind::Null {
                self.state_accepted(kind, "as size query argument", &mut sub);
            }
            if !null_size && size == SIZE_CANARY {
                sub.findings.push(Finding::new(
                    inv::INVALID_OUTPUT,
                    Func::SerializedFMUstateSize.name(),
                    "succeeded without writing *size",
                ));
            }
            // The size sizes the buffer of the next fmi2SerializeFMUstate: above the
            // importer's limit it is refused (and not used), as a host must.
            if size != SIZE_CANARY && size > MAX_SERIALIZED_STATE_BYTES {
                sub.findings.push(Finding::new(
                    inv::INVALID_OUTPUT,
                    Func::SerializedFMUstateSize.name(),
                    format!(
                        "reported a state of {size} bytes, more than the limit of \
                         {MAX_SERIALIZED_STATE_BYTES} bytes"
                    ),
                ));
            }
        }
        sub.features.push(format!("size:{}", kind.tag()));
        self.post(&mut pre, status, None, &mut sub);
        out.findings.extend(sub.findings);
        out.features.extend(sub.features);
        let written = (st::succeeded(status)
            && !null_size
            && size != SIZE_CANARY
            && size <= MAX_SERIALIZED_STATE_BYTES)
            .then_some(size);
        Ok((status, written))
    }

    fn dispatch(&mut self, action: &Action, out: &mut Outcome) -> Result<(), Skip> {
        let re = action.reenter;
        match &action.call {
            Call::GetTypesPlatform | Call::GetVersion => {
                let (p, expected) = if matches!(action.call, Call::GetVersion) {
                    // SAFETY: no arguments; returns a static string.
                    (unsafe { f!(self.fmi2GetVersion)() }, fmi2_sys::FMI2_VERSION)
                } else {
                    // SAFETY: as above.
                    (
                        unsafe { f!(self.fmi2GetTypesPlatform)() },
                        fmi2_sys::FMI2_TYPES_PLATFORM,
                    )
                };
                let got = (!p.is_null())
                    // SAFETY: a non-NULL NUL-terminated static string (FMI 2.0 §2.1.4).
                    .then(|| unsafe { CStr::from_ptr(p) }.to_string_lossy().into_owned());
                if got.as_deref() != Some(expected) {
                    out.findings.push(Finding::new(
                        inv::IDENTITY,
                        out.func.name(),
                        format!("returned {got:?}, expected {expected:?}"),
                    ));
                }
                out.features.push(out.func.name().to_owned());
            }
            Call::Instantiate {
                slot,
                name,
                fmu_type,
                guid,
                resources,
                callbacks: cb,
                visible,
                logging_on,
            } => self.instantiate(
                *slot,
                name.as_deref(),
                *fmu_type,
                guid,
                resources,
                *cb,
                *visible,
                *logging_on,
                out,
            )?,
            Call::FreeInstance { inst } => match inst {
                None => {
                    // SAFETY: FMI 2.0: a NULL component is ignored.
                    unsafe { f!(self.fmi2FreeInstance)(null_mut()) };
                    out.features.push("fmi2FreeInstance(NULL)".into());
                }
                Some(slot) => {
                    let m = self
                        .world
                        .slots
                        .get_mut(*slot as usize)
                        .and_then(Option::take)
                        .ok_or(Skip)?;
                    let life = m.model.life.map_or("?", Life::short);
                    // SAFETY: a live instance of this library, freed once.
                    unsafe { f!(self.fmi2FreeInstance)(m.comp) };
                    out.features.push(format!("fmi2FreeInstance@{life}"));
                    // Its states died with it; states shared across instances are forgotten.
                    self.world.handles.retain(|_, h| h.owner.is_some());
                    for h in self.world.handles.values_mut() {
                        if h.owner == Some(*slot) {
                            h.alive = false;
                        }
                    }
                    drop(m);
                }
            },
            Call::SetDebugLogging {
                inst,
                logging_on,
                categories,
                null_array,
            } => {
                let mut pre = self.pre(Func::SetDebugLogging, *inst, re)?;
                // Switching categories off may silence this very call's warning: the host asked.
                if *logging_on == 0 {
                    pre.ctx.log_required = false;
                }
                let names: Vec<Option<CString>> = categories
                    .iter()
                    .map(|c| c.as_deref().map(cstring))
                    .collect();
                let ptrs: Vec<*const c_char> = names.iter().map(opt_ptr).collect();
                let arr = if *null_array || ptrs.is_empty() {
                    null()
                } else {
                    ptrs.as_ptr()
                };
                // SAFETY: `arr` is NULL or `ptrs.len()` pointers, each NULL or a C string.
                let status =
                    unsafe { f!(self.fmi2SetDebugLogging)(pre.comp, *logging_on, ptrs.len(), arr) };
                if let Some(m) = self.model(pre.slot) {
                    if *logging_on == 0 {
                        // The host asked for silence (even a rejected request may have been
                        // applied in part): messages are no longer required.
                        m.logs_required = false;
                    } else if ptrs.is_empty() && st::succeeded(status) {
                        m.logs_required = m.has_logger;
                    }
                }
                self.post(&mut pre, status, None, out);
            }
            Call::SetupExperiment {
                inst,
                tolerance_defined,
                tolerance,
                start,
                stop_defined,
                stop,
            } => {
                let mut pre = self.pre(Func::SetupExperiment, *inst, re)?;
                // SAFETY: scalar arguments only.
                let status = unsafe {
                    f!(self.fmi2SetupExperiment)(
                        pre.comp,
                        *tolerance_defined,
                        tolerance.0,
                        start.0,
                        *stop_defined,
                        stop.0,
                    )
                };
                let legal = !pre.ctx.illegal();
                self.post(&mut pre, status, None, out);
                if st::succeeded(status)
                    && legal
                    && let Some(m) = self.model(pre.slot)
                {
                    m.model.start = start.0;
                    m.model.time = start.0;
                    m.model.stop = (*stop_defined != 0).then_some(stop.0);
                }
            }
            Call::EnterInitializationMode { inst }
            | Call::ExitInitializationMode { inst }
            | Call::Terminate { inst }
            | Call::Reset { inst }
            | Call::CancelStep { inst } => {
                let func = out.func;
                let mut pre = self.pre(func, *inst, re)?;
                let fun = match func {
                    Func::EnterInitializationMode => f!(self.fmi2EnterInitializationMode),
                    Func::ExitInitializationMode => f!(self.fmi2ExitInitializationMode),
                    Func::Terminate => f!(self.fmi2Terminate),
                    Func::Reset => f!(self.fmi2Reset),
                    _ => f!(self.fmi2CancelStep),
                };
                // SAFETY: the component is NULL or live.
                let status = unsafe { fun(pre.comp) };
                let legal = !pre.ctx.illegal();
                self.post(&mut pre, status, None, out);
                if st::succeeded(status)
                    && legal
                    && let Some(m) = self.model(pre.slot)
                {
                    match func {
                        Func::EnterInitializationMode => {
                            m.model.time = m.model.start;
                            m.model.prev_time = m.model.start;
                        }
                        Func::Reset => {
                            let life = m.model.life;
                            m.model = Saved::fresh();
                            m.model.life = life;
                        }
                        _ => {}
                    }
                }
            }
            Call::GetReal { inst, vrs, out: o } => {
                let mut pre = self.pre(Func::GetReal, *inst, re)?;
                let mut va = vr_array(vrs);
                let n = va.n;
                let (buf, canary) = output_array(*o, n, f64::from_bits(REAL_CANARY), &mut va);
                // SAFETY: `va.ptr` is NULL or `n` references; the buffer NULL or `n` doubles.
                let status =
                    unsafe { f!(self.fmi2GetReal)(pre.comp, va.ptr, n, ptr_of::<f64>(&buf)) };
                if st::succeeded(status) {
                    self.check_reals(buf.as_ref(), n, canary, vrs, out);
                }
                self.check_guard(buf.as_ref(), out);
                self.post(&mut pre, status, None, out);
            }
            Call::GetInteger { inst, vrs, out: o } | Call::GetBoolean { inst, vrs, out: o } => {
                let func = out.func;
                let mut pre = self.pre(func, *inst, re)?;
                let mut va = vr_array(vrs);
                let n = va.n;
                let (buf, canary) = output_array(*o, n, INT_CANARY, &mut va);
                let fun = if func == Func::GetInteger {
                    f!(self.fmi2GetInteger)
                } else {
                    f!(self.fmi2GetBoolean)
                };
                // SAFETY: as for fmi2GetReal, with ints.
                let status = unsafe { fun(pre.comp, va.ptr, n, ptr_of::<i32>(&buf)) };
                if st::succeeded(status)
                    && let Some(b) = &buf
                {
                    let bad = if func == Func::GetBoolean {
                        // SAFETY: `n` ints of the buffer (read in C only).
                        unsafe { fz_count_not_boolean(b.ptr(), n) }
                    } else if canary {
                        // SAFETY: canary-initialised, possibly overwritten by the FMU.
                        (0..n)
                            .filter(|&i| unsafe { b.read::<i32>(i) } == INT_CANARY)
                            .count()
                    } else {
                        0
                    };
                    if bad > 0 {
                        out.findings.push(Finding::new(
                            inv::INVALID_OUTPUT,
                            func.name(),
                            format!("succeeded with {bad} of {n} values unwritten or not 0/1"),
                        ));
                    }
                }
                self.check_guard(buf.as_ref(), out);
                self.post(&mut pre, status, None, out);
            }
            Call::GetString { inst, vrs, out: o } => {
                let mut pre = self.pre(Func::GetString, *inst, re)?;
                let mut va = vr_array(vrs);
                let n = va.n;
                let o = if *o == Out::Uninit { Out::Canary } else { *o };
                let canary_ptr = self.string_canary.as_ptr();
                let (buf, _) = output_array(o, n, canary_ptr, &mut va);
                // SAFETY: as for fmi2GetReal, with string pointers.
                let status = unsafe {
                    f!(self.fmi2GetString)(pre.comp, va.ptr, n, ptr_of::<fmi2String>(&buf))
                };
                if st::succeeded(status)
                    && o == Out::Canary
                    && let Some(b) = &buf
                {
                    // SAFETY: canary-initialised pointers, possibly overwritten by the FMU.
                    let bad = (0..n)
                        .map(|i| unsafe { b.read::<fmi2String>(i) })
                        .filter(|p| p.is_null() || *p == canary_ptr)
                        .count();
                    if bad > 0 {
                        out.findings.push(Finding::new(
                            inv::INVALID_OUTPUT,
                            Func::GetString.name(),
                            format!("succeeded with {bad} of {n} strings NULL or unwritten"),
                        ));
                    }
                }
                self.check_guard(buf.as_ref(), out);
                self.post(&mut pre, status, None, out);
            }
            Call::SetReal { inst, vrs, values } => {
                let mut pre = self.pre(Func::SetReal, *inst, re)?;
                let va = vr_array(vrs);
                let vals = input_array(values, va.n, R(0.0));
                if let Vals::List(v) = values
                    && v.iter().any(|x| !x.0.is_finite())
                {
                    out.features.push("set-non-finite".into());
                }
                // SAFETY: NULL or `n` elements each.
                let status =
                    unsafe { f!(self.fmi2SetReal)(pre.comp, va.ptr, va.n, ptr_of::<f64>(&vals)) };
                self.post(&mut pre, status, None, out);
            }
            Call::SetInteger { inst, vrs, values } | Call::SetBoolean { inst, vrs, values } => {
                let func = out.func;
                let mut pre = self.pre(func, *inst, re)?;
                let va = vr_array(vrs);
                let vals = input_array(values, va.n, 0i32);
                let fun = if func == Func::SetInteger {
                    f!(self.fmi2SetInteger)
                } else {
                    f!(self.fmi2SetBoolean)
                };
                // SAFETY: NULL or `n` elements each.
                let status = unsafe { fun(pre.comp, va.ptr, va.n, ptr_of::<i32>(&vals)) };
                self.post(&mut pre, status, None, out);
            }
            Call::SetString { inst, vrs, values } => {
                let mut pre = self.pre(Func::SetString, *inst, re)?;
                let va = vr_array(vrs);
                let strings: Vec<Option<CString>> = match values {
                    Vals::List(v) => (0..va.n)
                        .map(|i| v.get(i).cloned().flatten().map(|s| cstring(&s)))
                        .collect(),
                    Vals::Null => Vec::new(),
                };
                let ptrs: Vec<*const c_char> = strings.iter().map(opt_ptr).collect();
                let arr = match values {
                    Vals::Null => null(),
                    Vals::List(_) => ptrs.as_ptr(),
                };
                // SAFETY: NULL or `n` string pointers (each NULL or a C string).
                let status = unsafe { f!(self.fmi2SetString)(pre.comp, va.ptr, va.n, arr) };
                self.post(&mut pre, status, None, out);
            }
            Call::GetFMUstate { inst, target } => {
                let mut pre = self.pre(Func::GetFMUstate, *inst, re)?;
                let (mut cell, kind) = match target {
                    Slot::NullPtr => (null_mut(), None),
                    Slot::Fresh(id) => {
                        if self.world.handles.contains_key(id) {
                            return Err(Skip);
                        }
                        (null_mut(), None)
                    }
                    Slot::Existing(r) => {
                        let (p, k) = self.resolve(*r)?;
                        (p, Some(k))
                    }
                };
                let arg: *mut fmi2FMUstate = if *target == Slot::NullPtr {
                    null_mut()
                } else {
                    &mut cell
                };
                let saved = self.saved_of(pre.slot);
                // SAFETY: `arg` is NULL or points to a state value the action describes.
                let status = unsafe { f!(self.fmi2GetFMUstate)(pre.comp, arg) };
                if let Some(k) = kind {
                    out.features.push(format!("get-into:{}", k.tag()));
                }
                if st::succeeded(status) {
                    match kind {
                        Some(k) if k.invalid() => self.state_accepted(k, "in *FMUstate", out),
                        _ => self.store_handle(pre.slot, *target, kind, cell, saved, out),
                    }
                }
                self.post(&mut pre, status, None, out);
            }
            Call::SetFMUstate { inst, state } => {
                let mut pre = self.pre(Func::SetFMUstate, *inst, re)?;
                let (p, kind) = self.resolve(*state)?;
                // SAFETY: `p` is what the action describes; the FMU must validate it.
                let status = unsafe { f!(self.fmi2SetFMUstate)(pre.comp, p) };
                out.features.push(format!("set:{}", kind.tag()));
                let mut restore = None;
                if st::succeeded(status) {
                    match kind {
                        StateKind::Live(id) => {
                            restore = Some(self.world.handles.get(&id).and_then(|h| h.saved));
                            out.features.push("restored".into());
                        }
                        k => self.state_accepted(k, "", out),
                    }
                }
                self.post(&mut pre, status, restore, out);
            }
            Call::FreeFMUstate { inst, target } => {
                let mut pre = self.pre(Func::FreeFMUstate, *inst, re)?;
                let (mut cell, kind) = match target {
                    Slot::NullPtr => (null_mut(), None),
                    Slot::Fresh(_) => (null_mut(), Some(StateKind::Null)),
                    Slot::Existing(r) => {
                        let (p, k) = self.resolve(*r)?;
                        (p, Some(k))
                    }
                };
                let arg: *mut fmi2FMUstate = if *target == Slot::NullPtr {
                    null_mut()
                } else {
                    &mut cell
                };
                // SAFETY: `arg` is NULL or points to a state value the action describes.
                let status = unsafe { f!(self.fmi2FreeFMUstate)(pre.comp, arg) };
                if let Some(k) = kind {
                    out.features.push(format!("free:{}", k.tag()));
                }
                if st::succeeded(status) {
                    match kind {
                        Some(StateKind::Live(id)) => {
                            if let Some(h) = self.world.handles.get_mut(&id) {
                                h.alive = false;
                            }
                            if !cell.is_null() {
                                out.findings.push(Finding::new(
                                    inv::INVALID_OUTPUT,
                                    Func::FreeFMUstate.name(),
                                    "succeeded but did not set *FMUstate to NULL",
                                ));
                            }
                        }
                        Some(k) if k.invalid() => self.state_accepted(k, "", out),
                        _ => {}
                    }
                }
                self.post(&mut pre, status, None, out);
            }
            Call::SerializedFMUstateSize {
                inst,
                state,
                null_size,
            } => {
                let (status, _) = self.size_query(*inst, *state, *null_size, re, out)?;
                out.status = Some(status);
            }
            Call::SerializeFMUstate {
                inst,
                state,
                blob,
                size,
            } => {
                if self.world.blobs.contains_key(blob) {
                    return Err(Skip);
                }
                let reported = match size {
                    SizeArg::NullPtr(_) => None,
                    _ => self.size_query(*inst, *state, false, None, out)?.1,
                };
                let declared = match *size {
                    SizeArg::Exact => reported.unwrap_or(0),
                    SizeArg::Less(k) => reported.unwrap_or(0).saturating_sub(k as usize),
                    SizeArg::More(k) => reported.unwrap_or(0) + k as usize,
                    SizeArg::NullPtr(n) => n as usize,
                };
                let mut pre = self.pre(Func::SerializeFMUstate, *inst, re)?;
                let (p, kind) = self.resolve(*state)?;
                let buf =
                    (!matches!(size, SizeArg::NullPtr(_))).then(|| Buffer::filled(declared, 0));
                // SAFETY: the buffer is NULL or `declared` writable bytes.
                let status = unsafe {
                    f!(self.fmi2SerializeFMUstate)(pre.comp, p, ptr_of::<fmi2Byte>(&buf), declared)
                };
                self.check_guard(buf.as_ref(), out);
                out.features.push(format!("serialize:{}", kind.tag()));
                if st::succeeded(status) {
                    if kind.invalid() || kind == StateKind::Null {
                        self.state_accepted(kind, "", out);
                    }
                    if let Some(r) = reported
                        && declared < r
                    {
                        out.findings.push(Finding::new(
                            inv::SMALL_BUFFER_ACCEPTED,
                            Func::SerializeFMUstate.name(),
                            format!("succeeded into {declared} bytes; reported size {r}"),
                        ));
                    }
                    if let (StateKind::Live(id), Some(b)) = (kind, &buf) {
                        let n = reported.unwrap_or(declared).min(declared);
                        // SAFETY: zero-initialised bytes, possibly overwritten by the FMU.
                        let bytes = unsafe { b.bytes(n) };
                        let saved = self.world.handles.get(&id).and_then(|h| h.saved);
                        self.world.blobs.insert(*blob, SavedBlob { bytes, saved });
                        out.features.push("serialized".into());
                    }
                }
                self.post(&mut pre, status, None, out);
            }
            Call::DeSerializeFMUstate {
                inst,
                source,
                target,
            } => {
                let (bytes, saved, tag): (Option<Vec<u8>>, Option<Saved>, &str) = match *source {
                    Blob::Saved { blob, mutation } => {
                        let b = self.world.blobs.get(&blob).ok_or(Skip)?;
                        let mut v = b.bytes.clone();
                        let saved = if mutation == Mutation::None {
                            b.saved
                        } else {
                            None
                        };
                        match mutation {
                            Mutation::None => {}
                            Mutation::Truncate(n) => v.truncate(v.len().saturating_sub(n as usize)),
                            Mutation::Extend(n) => v.resize(v.len() + n as usize, 0),
                            Mutation::Flip { at, bit } => {
                                if !v.is_empty() {
                                    let i = at as usize % v.len();
                                    v[i] ^= 1 << (bit % 8);
                                }
                            }
                        }
                        let tag = if mutation == Mutation::None {
                            "saved"
                        } else {
                            "mutated"
                        };
                        (Some(v), saved, tag)
                    }
                    Blob::Garbage { len, seed } => {
                        let mut r = Rng::new(seed);
                        let v = (0..len.min(MAX_GARBAGE))
                            .map(|_| r.next_u64() as u8)
                            .collect();
                        (Some(v), None, "garbage")
                    }
                    Blob::NullPtr(_) => (None, None, "null-bytes"),
                };
                let declared = match (source, &bytes) {
                    (Blob::NullPtr(n), _) => *n as usize,
                    (_, Some(v)) => v.len(),
                    _ => 0,
                };
                let mut pre = self.pre(Func::DeSerializeFMUstate, *inst, re)?;
                let (mut cell, kind) = match target {
                    Slot::NullPtr => (null_mut(), None),
                    Slot::Fresh(id) => {
                        if self.world.handles.contains_key(id) {
                            return Err(Skip);
                        }
                        (null_mut(), None)
                    }
                    Slot::Existing(r) => {
                        let (p, k) = self.resolve(*r)?;
                        (p, Some(k))
                    }
                };
                let arg: *mut fmi2FMUstate = if *target == Slot::NullPtr {
                    null_mut()
                } else {
                    &mut cell
                };
                let input = bytes.as_deref().map(Buffer::from_bytes);
                // SAFETY: the bytes are NULL or `declared` readable bytes; `arg` as above.
                let status = unsafe {
                    f!(self.fmi2DeSerializeFMUstate)(
                        pre.comp,
                        ptr_of::<fmi2Byte>(&input),
                        declared,
                        arg,
                    )
                };
                out.features.push(format!("deserialize:{tag}"));
                if st::succeeded(status) {
                    out.features.push(format!("deserialized:{tag}"));
                    match kind {
                        Some(k) if k.invalid() => self.state_accepted(k, "in *FMUstate", out),
                        _ => self.store_handle(pre.slot, *target, kind, cell, saved, out),
                    }
                }
                self.post(&mut pre, status, None, out);
            }
            Call::GetDirectionalDerivative {
                inst,
                unknowns,
                knowns,
                seeds,
                layout,
            } => self.directional(*inst, unknowns, knowns, seeds, *layout, re, out)?,
            Call::SetRealInputDerivatives {
                inst,
                vrs,
                orders,
                values,
            } => {
                let mut pre = self.pre(Func::SetRealInputDerivatives, *inst, re)?;
                let va = vr_array(vrs);
                let ord = input_array(orders, va.n, 1i32);
                let vals = input_array(values, va.n, R(0.0));
                // SAFETY: NULL or `n` elements each.
                let status = unsafe {
                    f!(self.fmi2SetRealInputDerivatives)(
                        pre.comp,
                        va.ptr,
                        va.n,
                        ptr_of::<i32>(&ord),
                        ptr_of::<f64>(&vals),
                    )
                };
                self.post(&mut pre, status, None, out);
            }
            Call::GetRealOutputDerivatives {
                inst,
                vrs,
                orders,
                out: o,
            } => {
                let mut pre = self.pre(Func::GetRealOutputDerivatives, *inst, re)?;
                let mut va = vr_array(vrs);
                let n = va.n;
                let ord = input_array(orders, n, 1i32);
                let (buf, canary) = output_array(*o, n, f64::from_bits(REAL_CANARY), &mut va);
                // SAFETY: NULL or `n` elements each.
                let status = unsafe {
                    f!(self.fmi2GetRealOutputDerivatives)(
                        pre.comp,
                        va.ptr,
                        n,
                        ptr_of::<i32>(&ord),
                        ptr_of::<f64>(&buf),
                    )
                };
                if st::succeeded(status) {
                    self.check_reals(buf.as_ref(), n, canary, vrs, out);
                }
                self.check_guard(buf.as_ref(), out);
                self.post(&mut pre, status, None, out);
            }
            Call::DoStep {
                inst,
                t,
                h,
                no_set_prior,
            } => {
                let mut pre = self.pre(Func::DoStep, *inst, re)?;
                let model = self.saved_of(pre.slot).unwrap_or_else(Saved::fresh);
                let t = match *t {
                    TimeArg::Current => model.time,
                    TimeArg::Shift(d) => model.time + d.0,
                    TimeArg::Abs(x) => x.0,
                };
                let h = match *h {
                    StepArg::Abs(x) => x.0,
                    StepArg::ToStop(extra) => model.stop.map_or(1e-3, |s| s - t + extra.0),
                };
                // SAFETY: scalar arguments only.
                let status = unsafe { f!(self.fmi2DoStep)(pre.comp, t, h, *no_set_prior) };
                if let Some(stop) = model.stop
                    && t + h > stop + STOP_MARGIN * stop.abs().max(1.0)
                {
                    out.features.push("past-stop".into());
                    if st::succeeded(status) && pre.slot.is_some() {
                        out.findings.push(Finding::new(
                            inv::STEP_PAST_STOP_ACCEPTED,
                            Func::DoStep.name(),
                            format!(
                                "step [{t}, {}] past stopTime {stop} answered {}",
                                t + h,
                                st::name(status)
                            ),
                        ));
                    }
                }
                let legal = !pre.ctx.illegal();
                self.post(&mut pre, status, None, out);
                if st::succeeded(status)
                    && legal
                    && let Some(m) = self.model(pre.slot)
                {
                    m.model.prev_time = t;
                    m.model.time = t + h;
                }
            }
            Call::GetStatus {
                inst,
                kind,
                null_value,
            } => {
                let mut pre = self.pre(Func::GetStatus, *inst, re)?;
                let mut v: fmi2Status = 0x5a5a;
                let p: *mut fmi2Status = if *null_value { null_mut() } else { &mut v };
                // SAFETY: `p` is NULL or writable.
                let status = unsafe { f!(self.fmi2GetStatus)(pre.comp, *kind, p) };
                if st::succeeded(status) && !*null_value && v > st::PENDING {
                    out.findings.push(Finding::new(
                        inv::INVALID_OUTPUT,
                        Func::GetStatus.name(),
                        format!("succeeded with status value {v}"),
                    ));
                }
                self.post(&mut pre, status, None, out);
            }
            Call::GetRealStatus {
                inst,
                kind,
                null_value,
            } => {
                let mut pre = self.pre(Func::GetRealStatus, *inst, re)?;
                let mut v = f64::from_bits(REAL_CANARY);
                let p: *mut f64 = if *null_value { null_mut() } else { &mut v };
                // SAFETY: `p` is NULL or writable.
                let status = unsafe { f!(self.fmi2GetRealStatus)(pre.comp, *kind, p) };
                if st::succeeded(status) && !*null_value {
                    out.values.push(v.to_bits());
                    if !v.is_finite() {
                        let what = if v.to_bits() == REAL_CANARY {
                            "left unwritten"
                        } else {
                            "non-finite"
                        };
                        out.findings.push(Finding::new(
                            if v.to_bits() == REAL_CANARY {
                                inv::INVALID_OUTPUT
                            } else {
                                inv::NON_FINITE_OUTPUT
                            },
                            Func::GetRealStatus.name(),
                            format!("succeeded with value {what} ({v})"),
                        ));
                    }
                }
                self.post(&mut pre, status, None, out);
            }
            Call::GetIntegerStatus {
                inst,
                kind,
                null_value,
            }
            | Call::GetBooleanStatus {
                inst,
                kind,
                null_value,
            } => {
                let func = out.func;
                let mut pre = self.pre(func, *inst, re)?;
                let mut v: i32 = INT_CANARY;
                let p: *mut i32 = if *null_value { null_mut() } else { &mut v };
                let fun = if func == Func::GetIntegerStatus {
                    f!(self.fmi2GetIntegerStatus)
                } else {
                    f!(self.fmi2GetBooleanStatus)
                };
                // SAFETY: `p` is NULL or writable.
                let status = unsafe { fun(pre.comp, *kind, p) };
                if st::succeeded(status)
                    && !*null_value
                    && (v == INT_CANARY || (func == Func::GetBooleanStatus && v != 0 && v != 1))
                {
                    out.findings.push(Finding::new(
                        inv::INVALID_OUTPUT,
                        func.name(),
                        format!("succeeded with value {v:#x} (unwritten or not 0/1)"),
                    ));
                }
                self.post(&mut pre, status, None, out);
            }
            Call::GetStringStatus {
                inst,
                kind,
                null_value,
            } => {
                let mut pre = self.pre(Func::GetStringStatus, *inst, re)?;
                let canary = self.string_canary.as_ptr();
                let mut v: fmi2String = canary;
                let p: *mut fmi2String = if *null_value { null_mut() } else { &mut v };
                // SAFETY: `p` is NULL or writable.
                let status = unsafe { f!(self.fmi2GetStringStatus)(pre.comp, *kind, p) };
                if st::succeeded(status) && !*null_value && (v.is_null() || v == canary) {
                    out.findings.push(Finding::new(
                        inv::INVALID_OUTPUT,
                        Func::GetStringStatus.name(),
                        "succeeded with a NULL or unwritten string",
                    ));
                }
                self.post(&mut pre, status, None, out);
            }
        }
        Ok(())
    }

    #[allow(clippy::too_many_arguments)] // the C arguments of fmi2Instantiate
    fn instantiate(
        &mut self,
        slot: u8,
        name: Option<&str>,
        fmu_type: u32,
        guid: &Guid,
        resources: &Resources,
        cb: Callbacks,
        visible: bool,
        logging_on: bool,
        out: &mut Outcome,
    ) -> Result<(), Skip> {
        if self.world.instance(slot).is_some() || slot as usize >= MAX_SLOTS {
            return Err(Skip);
        }
        let caps = self.fmu.capabilities;
        let env = Environment::new(self.keep_messages);
        let name_c = name.map(cstring);
        let guid_c = match guid {
            Guid::Correct => Some(self.guid.clone()),
            Guid::Null => None,
            Guid::Text(t) => Some(cstring(t)),
        };
        let res_c = match resources {
            Resources::Unpacked => Some(self.resources.clone()),
            Resources::Null => None,
            Resources::Text(t) => Some(cstring(t)),
        };
        let functions = Box::new(callbacks::functions_struct(
            &env,
            cb.logger,
            cb.memory,
            cb.step_finished,
        ));
        let fptr: *const fmi2CallbackFunctions = if cb.null_struct { null() } else { &*functions };
        let mut invalid = Vec::new();
        match name {
            None => invalid.push("NULL instanceName"),
            Some(n) if n.trim().is_empty() => invalid.push("empty or blank instanceName"),
            _ => {}
        }
        match guid {
            Guid::Correct => {}
            Guid::Null => invalid.push("NULL fmuGUID"),
            Guid::Text(t) if *t == self.fmu.description.guid => {}
            Guid::Text(_) => invalid.push("wrong fmuGUID"),
        }
        if fmu_type != fmi2CoSimulation && !(fmu_type == fmi2ModelExchange && caps.model_exchange) {
            invalid.push("unsupported fmuType");
        }
        if cb.null_struct {
            invalid.push("NULL functions");
        }
        let fully_valid = invalid.is_empty()
            && fmu_type == fmi2CoSimulation
            && cb.logger
            && (cb.memory || caps.no_memory_management)
            && *resources == Resources::Unpacked;
        let before = env.outer_count();
        // SAFETY: every string is NULL or NUL-terminated and outlives the instance (kept in its
        // model); `fptr` is NULL or a valid struct kept alive with the instance.
        let comp = unsafe {
            f!(self.fmi2Instantiate)(
                opt_ptr(&name_c),
                fmu_type,
                opt_ptr(&guid_c),
                opt_ptr(&res_c),
                fptr,
                visible as fmi2Boolean,
                logging_on as fmi2Boolean,
            )
        };
        let name_fn = Func::Instantiate.name();
        if comp.is_null() {
            out.features.push(format!(
                "fmi2Instantiate:refused:{}",
                invalid.first().copied().unwrap_or("valid")
            ));
            if cb.logger && !cb.null_struct && env.outer_count() == before {
                out.findings.push(Finding::new(
                    inv::LOG_MISSING,
                    name_fn,
                    "returned NULL without logging a message",
                ));
            }
            if fully_valid {
                let why = env.last().map(|m| m.text).unwrap_or_default();
                out.findings.push(Finding::new(
                    inv::VALID_INSTANTIATION_REFUSED,
                    name_fn,
                    format!("returned NULL for valid arguments: {why}"),
                ));
            }
            return Ok(());
        }
        if !invalid.is_empty() || fmu_type != fmi2CoSimulation {
            if !invalid.is_empty() {
                out.findings.push(Finding::new(
                    inv::INVALID_INSTANTIATION_ACCEPTED,
                    name_fn,
                    format!("returned an instance for {}", invalid.join(", ")),
                ));
            }
            out.features.push("fmi2Instantiate:accepted-invalid".into());
            // Not driven further: free it right away.
            // SAFETY: the instance just returned.
            unsafe { f!(self.fmi2FreeInstance)(comp) };
            return Ok(());
        }
        out.features.push("fmi2Instantiate:ok".into());
        let has_logger = cb.logger;
        self.world.slots[slot as usize] = Some(InstanceModel {
            comp,
            env,
            name: name.unwrap_or_default().to_owned(),
            model: Saved::fresh(),
            has_logger,
            logs_required: has_logger,
            _callbacks: functions,
            _strings: [name_c, guid_c, res_c].into_iter().flatten().collect(),
        });
        let live = self.world.live_slots().len();
        out.features.push(format!("instances:{live}"));
        Ok(())
    }

    #[allow(clippy::too_many_arguments)] // the C arguments of fmi2GetDirectionalDerivative
    fn directional(
        &mut self,
        inst: Option<u8>,
        unknowns: &Refs,
        knowns: &Refs,
        seeds: &Vals<R>,
        layout: DdLayout,
        re: Option<ReCall>,
        out: &mut Outcome,
    ) -> Result<(), Skip> {
        let ua = vr_array(unknowns);
        let ka = vr_array(knowns);
        // The reference result with separate buffers, for the aliasing comparison.
        let reference = if layout == DdLayout::Aliased {
            let (status, values) =
                self.dd_call(inst, &ua, &ka, seeds, DdLayout::Separate, None, out)?;
            st::succeeded(status).then_some(values).flatten()
        } else {
            None
        };
        let (status, values) = self.dd_call(inst, &ua, &ka, seeds, layout, re, out)?;
        if layout == DdLayout::Aliased {
            out.features.push("dd-aliased".into());
            if let (Some(a), Some(b)) = (&reference, &values)
                && st::succeeded(status)
                && a != b
            {
                out.findings.push(Finding::new(
                    inv::ALIAS_MISMATCH,
                    Func::GetDirectionalDerivative.name(),
                    format!(
                        "dvKnown == dvUnknown gave {:?}, separate buffers {:?}",
                        b.iter().map(|x| f64::from_bits(*x)).collect::<Vec<_>>(),
                        a.iter().map(|x| f64::from_bits(*x)).collect::<Vec<_>>()
                    ),
                ));
            }
        }
        out.status = Some(status);
        Ok(())
    }

    /// One `fmi2GetDirectionalDerivative` call: `(status, output bits if readable)`.
    #[allow(clippy::too_many_arguments)] // the C arguments of the call
    fn dd_call(
        &mut self,
        inst: Option<u8>,
        ua: &VrArray,
        ka: &VrArray,
        seeds: &Vals<R>,
        layout: DdLayout,
        re: Option<ReCall>,
        out: &mut Outcome,
    ) -> Result<(u32, Option<Vec<u64>>), Skip> {
        let (nu, nk) = (ua.n, ka.n);
        let mut pre = self.pre(Func::GetDirectionalDerivative, inst, re)?;
        let seed_values: Option<Vec<f64>> = match seeds {
            Vals::Null => None,
            Vals::List(v) => Some((0..nk).map(|i| v.get(i).map_or(0.0, |r| r.0)).collect()),
        };
        let (known_buf, out_buf) = match (layout, &seed_values) {
            (DdLayout::Aliased, Some(s)) => {
                let b = Buffer::of(nu.max(nk), 0.0f64);
                for (i, x) in s.iter().enumerate() {
                    b.write(i, *x);
                }
                (Some(b), None)
            }
            (DdLayout::NullOut, s) => (s.as_deref().map(Buffer::from_slice), None),
            (_, s) => (
                s.as_deref().map(Buffer::from_slice),
                Some(Buffer::of(nu, f64::from_bits(REAL_CANARY))),
            ),
        };
        let aliased = layout == DdLayout::Aliased && known_buf.is_some();
        let dv_unknown: *mut f64 = if aliased {
            ptr_of(&known_buf)
        } else {
            ptr_of(&out_buf)
        };
        // SAFETY: every pointer is NULL or valid for the count passed with it; when aliased,
        // the one buffer holds max(nUnknown, nKnown) doubles.
        let status = unsafe {
            f!(self.fmi2GetDirectionalDerivative)(
                pre.comp,
                ua.ptr,
                nu,
                ka.ptr,
                nk,
                ptr_of::<f64>(&known_buf),
                dv_unknown,
            )
        };
        let written = if aliased { &known_buf } else { &out_buf };
        let mut values = None;
        if st::succeeded(status)
            && let Some(b) = written
        {
            // SAFETY: every element was initialised by the host (canary or seeds).
            let v: Vec<f64> = (0..nu).map(|i| unsafe { b.read::<f64>(i) }).collect();
            let unwritten = !aliased && v.iter().any(|x| x.to_bits() == REAL_CANARY);
            let bad = v.iter().filter(|x| !x.is_finite()).count();
            if unwritten {
                out.findings.push(Finding::new(
                    inv::INVALID_OUTPUT,
                    Func::GetDirectionalDerivative.name(),
                    "succeeded with dvUnknown elements left unwritten",
                ));
            } else if bad > 0 {
                out.findings.push(Finding::new(
                    inv::NON_FINITE_OUTPUT,
                    Func::GetDirectionalDerivative.name(),
                    format!("{bad} of {nu} dvUnknown values non-finite: {v:?}"),
                ));
            }
            let bits: Vec<u64> = v.iter().map(|x| x.to_bits()).collect();
            out.values.extend(&bits);
            values = Some(bits);
        }
        self.check_guard(known_buf.as_ref(), out);
        self.check_guard(out_buf.as_ref(), out);
        self.post(&mut pre, status, None, out);
        Ok((status, values))
    }

    fn check_guard(&self, buf: Option<&Buffer>, out: &mut Outcome) {
        if let Some(b) = buf
            && !b.guard_intact()
        {
            out.findings.push(Finding::new(
                inv::BUFFER_OVERRUN,
                out.func.name(),
                format!(
                    "wrote past the {} bytes declared for an output array",
                    b.len()
                ),
            ));
        }
    }

    /// Finiteness of `n` Real outputs in `buf`.
    fn check_reals(
        &self,
        buf: Option<&Buffer>,
        n: usize,
        canary: bool,
        vrs: &Refs,
        out: &mut Outcome,
    ) {
        let Some(b) = buf else { return };
        let name = out.func.name();
        if canary {
            // SAFETY: canary-initialised, possibly overwritten by the FMU.
            let v: Vec<f64> = (0..n).map(|i| unsafe { b.read::<f64>(i) }).collect();
            out.values.extend(v.iter().map(|x| x.to_bits()));
            let list = vrs.list();
            let vr = |i: usize| list.get(i).copied().unwrap_or(u32::MAX);
            if let Some(i) = v.iter().position(|x| x.to_bits() == REAL_CANARY) {
                out.findings.push(Finding::new(
                    inv::INVALID_OUTPUT,
                    name,
                    format!("succeeded but left value[{i}] (vr {}) unwritten", vr(i)),
                ));
            } else if let Some(i) = v.iter().position(|x| !x.is_finite()) {
                out.findings.push(Finding::new(
                    inv::NON_FINITE_OUTPUT,
                    name,
                    format!("value[{i}] (vr {}) is {}", vr(i), v[i]),
                ));
            }
        } else {
            // SAFETY: `n` doubles, read in C only (uninitialised or aliased memory).
            let bad = unsafe { fz_count_nonfinite(b.ptr(), n) };
            if bad > 0 {
                out.findings.push(Finding::new(
                    inv::NON_FINITE_OUTPUT,
                    name,
                    format!("{bad} of {n} values NaN or infinite (or left unwritten)"),
                ));
            }
        }
    }
}

impl Drop for Executor<'_> {
    fn drop(&mut self) {
        self.free_all();
    }
}
