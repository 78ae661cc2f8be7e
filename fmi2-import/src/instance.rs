//! The safe FMI 2.0 co-simulation API: [`Fmu`] (an unpacked, loaded FMU) and [`Instance`].
//!
//! Every `fmi2…` call goes through one checked wrapper: `fmi2OK` and `fmi2Warning` are
//! success (the status is returned), anything else is a [`CallError`] carrying the status and
//! the messages the FMU logged during the call. Array lengths are checked before any call, so
//! the FMU never sees a length that does not match its buffers. FMU states are tracked per
//! instance and freed before the instance, which is freed on drop.

use crate::archive::TempDir;
use crate::description::ModelDescription;
use crate::error::{CallError, HostError, Status};
use crate::library::{Functions, Library};
use crate::logging::{self, LogMessage, LogSink};
use crate::unpacked::Unpacked;
use fmi2_sys::*;
use std::ffi::{CStr, CString, c_char};
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// The largest serialized FMU state [`Instance::serialize_fmu_state`] allocates room for:
/// 1 GiB (a state holds a model's variables and internal record, kilobytes for the FMUs of
/// this project; the bound stops a size reported by a faulty FMU from exhausting memory).
pub const MAX_SERIALIZED_STATE_BYTES: usize = 1 << 30;

/// An FMU unpacked into a temporary directory, with its library loaded.
#[derive(Debug, Clone)]
pub struct Fmu {
    description: Arc<ModelDescription>,
    library: Arc<Library>,
    library_path: PathBuf,
    resource_uri: String,
    // Dropped after the library handle of every instance (each instance holds both).
    dir: Arc<TempDir>,
}

/// How to instantiate.
#[derive(Debug, Clone, PartialEq)]
pub struct InstanceOptions {
    /// `instanceName`.
    pub name: String,
    /// `fmuGUID`; `None` passes the model description's GUID.
    pub guid: Option<String>,
    /// `fmuType` (the default is `fmi2CoSimulation`).
    pub fmu_type: fmi2Type,
    /// `loggingOn`.
    pub logging_on: bool,
}

impl InstanceOptions {
    /// Co-simulation, the description's GUID, logging off (status messages still arrive).
    pub fn new(name: &str) -> Self {
        Self {
            name: name.to_owned(),
            guid: None,
            fmu_type: fmi2CoSimulation,
            logging_on: false,
        }
    }
}

fn c_string(function: &'static str, what: &str, s: &str) -> Result<CString, HostError> {
    CString::new(s).map_err(|_| HostError::Argument {
        function,
        what: format!("{what} {s:?} contains a NUL byte"),
    })
}

impl Fmu {
    /// Unpacks `path`, reads `modelDescription.xml` ([`Unpacked::open`]) and loads
    /// `binaries/linux64/<modelIdentifier>.so`.
    pub fn open(path: impl AsRef<Path>) -> Result<Self, HostError> {
        let (dir, description, library_path) = Unpacked::open(path.as_ref())?.into_parts();
        let library = Library::load(&library_path)?;
        let resource_uri = format!("file://{}/resources", dir.path().display());
        Ok(Self {
            description: Arc::new(description),
            library: Arc::new(library),
            library_path,
            resource_uri,
            dir: Arc::new(dir),
        })
    }

    /// The model description.
    pub fn description(&self) -> &ModelDescription {
        &self.description
    }

    /// The value reference of the variable named `name`.
    pub fn vr(&self, name: &str) -> Result<u32, HostError> {
        self.description.vr(name)
    }

    /// The extracted shared library.
    pub fn library_path(&self) -> &Path {
        &self.library_path
    }

    /// The directory the FMU was unpacked into.
    pub fn unpacked_dir(&self) -> &Path {
        self.dir.path()
    }

    /// `fmi2GetTypesPlatform`.
    pub fn types_platform(&self) -> String {
        let f = self
            .library
            .functions()
            .fmi2GetTypesPlatform
            .expect("resolved at load");
        // SAFETY: the function takes no argument and returns a static NUL-terminated string.
        unsafe { CStr::from_ptr(f()) }
            .to_string_lossy()
            .into_owned()
    }

    /// `fmi2GetVersion`.
    pub fn version(&self) -> String {
        let f = self
            .library
            .functions()
            .fmi2GetVersion
            .expect("resolved at load");
        // SAFETY: as for `fmi2GetTypesPlatform`.
        unsafe { CStr::from_ptr(f()) }
            .to_string_lossy()
            .into_owned()
    }

    /// `fmi2Instantiate`; null is an error with the FMU's logged reason.
    pub fn instantiate(&self, options: &InstanceOptions) -> Result<Instance, HostError> {
        const F: &str = "fmi2Instantiate";
        let sink = LogSink::new();
        let callbacks = Box::new(fmi2CallbackFunctions {
            logger: logging::logger(),
            allocateMemory: None,
            freeMemory: None,
            stepFinished: None,
            componentEnvironment: sink.environment(),
        });
        // The name's bytes are overwritten right after the call: an FMU that keeps the
        // pointer instead of copying the name would log garbage, which tests detect.
        let mut name = c_string(F, "instanceName", &options.name)?.into_bytes_with_nul();
        let guid = c_string(
            F,
            "fmuGUID",
            options.guid.as_deref().unwrap_or(&self.description.guid),
        )?;
        let resources = c_string(F, "fmuResourceLocation", &self.resource_uri)?;
        let instantiate = self
            .library
            .functions()
            .fmi2Instantiate
            .expect("resolved at load");
        // SAFETY: every string is NUL-terminated and valid during the call; `callbacks` is a
        // valid `fmi2CallbackFunctions` that lives (boxed, never moved) as long as the
        // instance, as FMI 2.0 requires; its logger is the C logger of `logging`.
        let component = unsafe {
            instantiate(
                name.as_ptr().cast::<c_char>(),
                options.fmu_type,
                guid.as_ptr(),
                resources.as_ptr(),
                &*callbacks,
                fmi2False,
                if options.logging_on {
                    fmi2True
                } else {
                    fmi2False
                },
            )
        };
        let last = name.len() - 1;
        name[..last].fill(b'#');
        drop(name);
        if component.is_null() {
            let messages = sink.messages();
            sink.unregister();
            return Err(CallError {
                function: F,
                status: Status::Error,
                messages,
            }
            .into());
        }
        Ok(Instance {
            component,
            functions: *self.library.functions(),
            name: options.name.clone(),
            sink,
            callbacks,
            states: Vec::new(),
            _library: Arc::clone(&self.library),
            _dir: Arc::clone(&self.dir),
        })
    }
}

/// An FMU state (`fmi2FMUstate`) owned by one [`Instance`].
#[derive(Debug)]
pub struct FmuState {
    ptr: fmi2FMUstate,
    owner: fmi2Component,
}

/// One instance of a co-simulation FMU. Freed (`fmi2FreeInstance`) on drop.
#[derive(Debug)]
pub struct Instance {
    component: fmi2Component,
    functions: Functions,
    name: String,
    sink: Arc<LogSink>,
    // Read by the FMU through the pointer given at instantiation.
    #[allow(dead_code)]
    callbacks: Box<fmi2CallbackFunctions>,
    states: Vec<fmi2FMUstate>,
    _library: Arc<Library>,
    _dir: Arc<TempDir>,
}

// SAFETY: an instance is used only through `&mut self` (never concurrently), its pointers are
// private to it, and FMI 2.0 lets different instances be called from different threads; this
// FMU family keeps no global mutable state (the controller FMU's instances are `Send`).
unsafe impl Send for Instance {}

/// Calls an FMI function through the resolved pointer.
macro_rules! ffi {
    ($self:ident, $name:ident ( $($arg:expr),* $(,)? )) => {{
        let f = $self.functions.$name.expect("resolved at load");
        f($self.component $(, $arg)*)
    }};
}

impl Instance {
    /// `instanceName`.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// Every message the FMU logged for this instance so far.
    pub fn log(&self) -> Vec<LogMessage> {
        self.sink.messages()
    }

    /// Forgets the messages logged so far.
    pub fn clear_log(&self) {
        self.sink.clear();
    }

    fn check(
        &self,
        function: &'static str,
        raw: fmi2Status,
        from: usize,
    ) -> Result<Status, HostError> {
        match Status::from_raw(raw) {
            Some(s @ (Status::Ok | Status::Warning)) => Ok(s),
            other => Err(CallError {
                function,
                status: other.unwrap_or(Status::Fatal),
                messages: self.sink.since(from),
            }
            .into()),
        }
    }

    fn same_len(function: &'static str, a: usize, b: usize) -> Result<(), HostError> {
        if a == b {
            Ok(())
        } else {
            Err(HostError::Argument {
                function,
                what: format!("{a} value references but {b} values"),
            })
        }
    }

    /// `fmi2SetDebugLogging`.
    pub fn set_debug_logging(
        &mut self,
        on: bool,
        categories: &[&str],
    ) -> Result<Status, HostError> {
        const F: &str = "fmi2SetDebugLogging";
        let owned = categories
            .iter()
            .map(|c| c_string(F, "category", c))
            .collect::<Result<Vec<_>, _>>()?;
        let ptrs: Vec<fmi2String> = owned.iter().map(|c| c.as_ptr()).collect();
        let from = self.sink.len();
        // SAFETY: `ptrs` holds `ptrs.len()` valid NUL-terminated strings for the call.
        let s = unsafe {
            ffi!(
                self,
                fmi2SetDebugLogging(
                    if on { fmi2True } else { fmi2False },
                    ptrs.len(),
                    ptrs.as_ptr()
                )
            )
        };
        self.check(F, s, from)
    }

    /// `fmi2SetupExperiment` (no tolerance; `stop` = `None` leaves the stop time undefined).
    pub fn setup_experiment(&mut self, start: f64, stop: Option<f64>) -> Result<Status, HostError> {
        let from = self.sink.len();
        // SAFETY: plain values; the component is live.
        let s = unsafe {
            ffi!(
                self,
                fmi2SetupExperiment(
                    fmi2False,
                    0.0,
                    start,
                    if stop.is_some() { fmi2True } else { fmi2False },
                    stop.unwrap_or(0.0)
                )
            )
        };
        self.check("fmi2SetupExperiment", s, from)
    }

    /// `fmi2EnterInitializationMode`.
    pub fn enter_initialization_mode(&mut self) -> Result<Status, HostError> {
        let from = self.sink.len();
        // SAFETY: the component is live.
        let s = unsafe { ffi!(self, fmi2EnterInitializationMode()) };
        self.check("fmi2EnterInitializationMode", s, from)
    }

    /// `fmi2ExitInitializationMode`.
    pub fn exit_initialization_mode(&mut self) -> Result<Status, HostError> {
        let from = self.sink.len();
        // SAFETY: the component is live.
        let s = unsafe { ffi!(self, fmi2ExitInitializationMode()) };
        self.check("fmi2ExitInitializationMode", s, from)
    }

    /// `fmi2Terminate`.
    pub fn terminate(&mut self) -> Result<Status, HostError> {
        let from = self.sink.len();
        // SAFETY: the component is live.
        let s = unsafe { ffi!(self, fmi2Terminate()) };
        self.check("fmi2Terminate", s, from)
    }

    /// `fmi2Reset`.
    pub fn reset(&mut self) -> Result<Status, HostError> {
        let from = self.sink.len();
        // SAFETY: the component is live.
        let s = unsafe { ffi!(self, fmi2Reset()) };
        self.check("fmi2Reset", s, from)
    }

    /// `fmi2GetReal`.
    pub fn get_real(&mut self, vrs: &[u32], values: &mut [f64]) -> Result<Status, HostError> {
        const F: &str = "fmi2GetReal";
        Self::same_len(F, vrs.len(), values.len())?;
        let from = self.sink.len();
        // SAFETY: both arrays hold `vrs.len()` elements; `values` is writable.
        let s = unsafe {
            ffi!(
                self,
                fmi2GetReal(vrs.as_ptr(), vrs.len(), values.as_mut_ptr())
            )
        };
        self.check(F, s, from)
    }

    /// `fmi2SetReal`.
    pub fn set_real(&mut self, vrs: &[u32], values: &[f64]) -> Result<Status, HostError> {
        const F: &str = "fmi2SetReal";
        Self::same_len(F, vrs.len(), values.len())?;
        let from = self.sink.len();
        // SAFETY: both arrays hold `vrs.len()` elements.
        let s = unsafe { ffi!(self, fmi2SetReal(vrs.as_ptr(), vrs.len(), values.as_ptr())) };
        self.check(F, s, from)
    }

    /// `fmi2GetBoolean`.
    pub fn get_boolean(&mut self, vrs: &[u32], values: &mut [bool]) -> Result<Status, HostError> {
        const F: &str = "fmi2GetBoolean";
        Self::same_len(F, vrs.len(), values.len())?;
        let mut raw = vec![fmi2False; vrs.len()];
        let from = self.sink.len();
        // SAFETY: both arrays hold `vrs.len()` elements; `raw` is writable.
        let s = unsafe {
            ffi!(
                self,
                fmi2GetBoolean(vrs.as_ptr(), vrs.len(), raw.as_mut_ptr())
            )
        };
        let status = self.check(F, s, from)?;
        for (v, r) in values.iter_mut().zip(raw) {
            *v = r != fmi2False;
        }
        Ok(status)
    }

    /// `fmi2SetBoolean`.
    pub fn set_boolean(&mut self, vrs: &[u32], values: &[bool]) -> Result<Status, HostError> {
        const F: &str = "fmi2SetBoolean";
        Self::same_len(F, vrs.len(), values.len())?;
        let raw: Vec<fmi2Boolean> = values
            .iter()
            .map(|&b| if b { fmi2True } else { fmi2False })
            .collect();
        let from = self.sink.len();
        // SAFETY: both arrays hold `vrs.len()` elements.
        let s = unsafe { ffi!(self, fmi2SetBoolean(vrs.as_ptr(), vrs.len(), raw.as_ptr())) };
        self.check(F, s, from)
    }

    /// `fmi2GetInteger`.
    pub fn get_integer(&mut self, vrs: &[u32], values: &mut [i32]) -> Result<Status, HostError> {
        const F: &str = "fmi2GetInteger";
        Self::same_len(F, vrs.len(), values.len())?;
        let from = self.sink.len();
        // SAFETY: both arrays hold `vrs.len()` elements; `values` is writable.
        let s = unsafe {
            ffi!(
                self,
                fmi2GetInteger(vrs.as_ptr(), vrs.len(), values.as_mut_ptr())
            )
        };
        self.check(F, s, from)
    }

    /// `fmi2SetInteger`.
    pub fn set_integer(&mut self, vrs: &[u32], values: &[i32]) -> Result<Status, HostError> {
        const F: &str = "fmi2SetInteger";
        Self::same_len(F, vrs.len(), values.len())?;
        let from = self.sink.len();
        // SAFETY: both arrays hold `vrs.len()` elements.
        let s = unsafe {
            ffi!(
                self,
                fmi2SetInteger(vrs.as_ptr(), vrs.len(), values.as_ptr())
            )
        };
        self.check(F, s, from)
    }

    /// `fmi2GetString` (the strings are copied out immediately, as FMI requires).
    pub fn get_string(&mut self, vrs: &[u32]) -> Result<Vec<String>, HostError> {
        const F: &str = "fmi2GetString";
        let mut raw: Vec<fmi2String> = vec![std::ptr::null(); vrs.len()];
        let from = self.sink.len();
        // SAFETY: both arrays hold `vrs.len()` elements; `raw` is writable.
        let s = unsafe {
            ffi!(
                self,
                fmi2GetString(vrs.as_ptr(), vrs.len(), raw.as_mut_ptr())
            )
        };
        self.check(F, s, from)?;
        Ok(raw
            .into_iter()
            .map(|p| {
                if p.is_null() {
                    String::new()
                } else {
                    // SAFETY: on success each entry is a NUL-terminated string valid until
                    // the next call on this instance.
                    unsafe { CStr::from_ptr(p) }.to_string_lossy().into_owned()
                }
            })
            .collect())
    }

    /// `fmi2SetString`.
    pub fn set_string(&mut self, vrs: &[u32], values: &[&str]) -> Result<Status, HostError> {
        const F: &str = "fmi2SetString";
        Self::same_len(F, vrs.len(), values.len())?;
        let owned = values
            .iter()
            .map(|v| c_string(F, "value", v))
            .collect::<Result<Vec<_>, _>>()?;
        let ptrs: Vec<fmi2String> = owned.iter().map(|c| c.as_ptr()).collect();
        let from = self.sink.len();
        // SAFETY: both arrays hold `vrs.len()` elements of valid strings.
        let s = unsafe { ffi!(self, fmi2SetString(vrs.as_ptr(), vrs.len(), ptrs.as_ptr())) };
        self.check(F, s, from)
    }

    /// `fmi2DoStep` with `noSetFMUStatePriorToCurrentPoint = true`.
    pub fn do_step(&mut self, t: f64, h: f64) -> Result<Status, HostError> {
        let from = self.sink.len();
        // SAFETY: plain values; the component is live.
        let s = unsafe { ffi!(self, fmi2DoStep(t, h, fmi2True)) };
        self.check("fmi2DoStep", s, from)
    }

    /// `fmi2CancelStep`.
    pub fn cancel_step(&mut self) -> Result<Status, HostError> {
        let from = self.sink.len();
        // SAFETY: the component is live.
        let s = unsafe { ffi!(self, fmi2CancelStep()) };
        self.check("fmi2CancelStep", s, from)
    }

    /// `fmi2GetStatus`.
    pub fn status(&mut self, kind: fmi2StatusKind) -> Result<Status, HostError> {
        const F: &str = "fmi2GetStatus";
        let mut value: fmi2Status = fmi2OK;
        let from = self.sink.len();
        // SAFETY: `value` is writable.
        let s = unsafe { ffi!(self, fmi2GetStatus(kind, &mut value)) };
        self.check(F, s, from)?;
        Ok(Status::from_raw(value).unwrap_or(Status::Fatal))
    }

    /// `fmi2GetRealStatus`.
    pub fn real_status(&mut self, kind: fmi2StatusKind) -> Result<f64, HostError> {
        let mut value = f64::NAN;
        let from = self.sink.len();
        // SAFETY: `value` is writable.
        let s = unsafe { ffi!(self, fmi2GetRealStatus(kind, &mut value)) };
        self.check("fmi2GetRealStatus", s, from)?;
        Ok(value)
    }

    /// `fmi2GetIntegerStatus`.
    pub fn integer_status(&mut self, kind: fmi2StatusKind) -> Result<i32, HostError> {
        let mut value = 0;
        let from = self.sink.len();
        // SAFETY: `value` is writable.
        let s = unsafe { ffi!(self, fmi2GetIntegerStatus(kind, &mut value)) };
        self.check("fmi2GetIntegerStatus", s, from)?;
        Ok(value)
    }

    /// `fmi2GetBooleanStatus`.
    pub fn boolean_status(&mut self, kind: fmi2StatusKind) -> Result<bool, HostError> {
        let mut value = fmi2False;
        let from = self.sink.len();
        // SAFETY: `value` is writable.
        let s = unsafe { ffi!(self, fmi2GetBooleanStatus(kind, &mut value)) };
        self.check("fmi2GetBooleanStatus", s, from)?;
        Ok(value != fmi2False)
    }

    /// `fmi2GetStringStatus`.
    pub fn string_status(&mut self, kind: fmi2StatusKind) -> Result<String, HostError> {
        let mut value: fmi2String = std::ptr::null();
        let from = self.sink.len();
        // SAFETY: `value` is writable.
        let s = unsafe { ffi!(self, fmi2GetStringStatus(kind, &mut value)) };
        self.check("fmi2GetStringStatus", s, from)?;
        if value.is_null() {
            return Ok(String::new());
        }
        // SAFETY: on success a NUL-terminated string valid until the next call.
        Ok(unsafe { CStr::from_ptr(value) }
            .to_string_lossy()
            .into_owned())
    }

    /// `fmi2SetRealInputDerivatives`.
    pub fn set_real_input_derivatives(
        &mut self,
        vrs: &[u32],
        orders: &[i32],
        values: &[f64],
    ) -> Result<Status, HostError> {
        const F: &str = "fmi2SetRealInputDerivatives";
        Self::same_len(F, vrs.len(), orders.len())?;
        Self::same_len(F, vrs.len(), values.len())?;
        let from = self.sink.len();
        // SAFETY: all three arrays hold `vrs.len()` elements.
        let s = unsafe {
            ffi!(
                self,
                fmi2SetRealInputDerivatives(
                    vrs.as_ptr(),
                    vrs.len(),
                    orders.as_ptr(),
                    values.as_ptr()
                )
            )
        };
        self.check(F, s, from)
    }

    /// `fmi2GetRealOutputDerivatives`.
    pub fn get_real_output_derivatives(
        &mut self,
        vrs: &[u32],
        orders: &[i32],
        values: &mut [f64],
    ) -> Result<Status, HostError> {
        const F: &str = "fmi2GetRealOutputDerivatives";
        Self::same_len(F, vrs.len(), orders.len())?;
        Self::same_len(F, vrs.len(), values.len())?;
        let from = self.sink.len();
        // SAFETY: all three arrays hold `vrs.len()` elements; `values` is writable.
        let s = unsafe {
            ffi!(
                self,
                fmi2GetRealOutputDerivatives(
                    vrs.as_ptr(),
                    vrs.len(),
                    orders.as_ptr(),
                    values.as_mut_ptr()
                )
            )
        };
        self.check(F, s, from)
    }

    /// `fmi2GetDirectionalDerivative`: `dv_unknown = (∂unknowns/∂knowns) dv_known`.
    pub fn get_directional_derivative(
        &mut self,
        unknowns: &[u32],
        knowns: &[u32],
        dv_known: &[f64],
        dv_unknown: &mut [f64],
    ) -> Result<Status, HostError> {
        const F: &str = "fmi2GetDirectionalDerivative";
        Self::same_len(F, knowns.len(), dv_known.len())?;
        Self::same_len(F, unknowns.len(), dv_unknown.len())?;
        let from = self.sink.len();
        // SAFETY: each array holds the length passed with it; `dv_unknown` is writable.
        let s = unsafe {
            ffi!(
                self,
                fmi2GetDirectionalDerivative(
                    unknowns.as_ptr(),
                    unknowns.len(),
                    knowns.as_ptr(),
                    knowns.len(),
                    dv_known.as_ptr(),
                    dv_unknown.as_mut_ptr()
                )
            )
        };
        self.check(F, s, from)
    }

    /// `fmi2GetFMUstate` into a new state.
    pub fn get_fmu_state(&mut self) -> Result<FmuState, HostError> {
        let mut ptr: fmi2FMUstate = std::ptr::null_mut();
        let from = self.sink.len();
        // SAFETY: `ptr` is a writable null state pointer: the FMU allocates a new state.
        let s = unsafe { ffi!(self, fmi2GetFMUstate(&mut ptr)) };
        self.check("fmi2GetFMUstate", s, from)?;
        self.adopt(ptr, "fmi2GetFMUstate")
    }

    fn adopt(&mut self, ptr: fmi2FMUstate, function: &'static str) -> Result<FmuState, HostError> {
        if ptr.is_null() {
            return Err(CallError {
                function,
                status: Status::Error,
                messages: vec![],
            }
            .into());
        }
        self.states.push(ptr);
        Ok(FmuState {
            ptr,
            owner: self.component,
        })
    }

    fn own(&self, state: &FmuState, function: &'static str) -> Result<(), HostError> {
        if state.owner == self.component && self.states.contains(&state.ptr) {
            Ok(())
        } else {
            Err(HostError::Argument {
                function,
                what: "the FMU state belongs to another instance".into(),
            })
        }
    }

    /// `fmi2GetFMUstate` overwriting an existing state.
    pub fn update_fmu_state(&mut self, state: &mut FmuState) -> Result<Status, HostError> {
        const F: &str = "fmi2GetFMUstate";
        self.own(state, F)?;
        let mut ptr = state.ptr;
        let from = self.sink.len();
        // SAFETY: `ptr` is a live state of this instance, which the FMU overwrites.
        let s = unsafe { ffi!(self, fmi2GetFMUstate(&mut ptr)) };
        let status = self.check(F, s, from)?;
        if ptr != state.ptr {
            // The FMU chose a new allocation (allowed): track that one instead.
            self.states.retain(|p| *p != state.ptr);
            self.states.push(ptr);
            state.ptr = ptr;
        }
        Ok(status)
    }

    /// `fmi2SetFMUstate`.
    pub fn set_fmu_state(&mut self, state: &FmuState) -> Result<Status, HostError> {
        const F: &str = "fmi2SetFMUstate";
        self.own(state, F)?;
        let from = self.sink.len();
        // SAFETY: a live state of this instance.
        let s = unsafe { ffi!(self, fmi2SetFMUstate(state.ptr)) };
        self.check(F, s, from)
    }

    /// `fmi2FreeFMUstate`.
    pub fn free_fmu_state(&mut self, state: FmuState) -> Result<Status, HostError> {
        const F: &str = "fmi2FreeFMUstate";
        self.own(&state, F)?;
        self.states.retain(|p| *p != state.ptr);
        let mut ptr = state.ptr;
        let from = self.sink.len();
        // SAFETY: a live state of this instance, no longer tracked, so freed once.
        let s = unsafe { ffi!(self, fmi2FreeFMUstate(&mut ptr)) };
        self.check(F, s, from)
    }

    /// `fmi2SerializedFMUstateSize` then `fmi2SerializeFMUstate`.
    pub fn serialize_fmu_state(&mut self, state: &FmuState) -> Result<Vec<u8>, HostError> {
        self.own(state, "fmi2SerializeFMUstate")?;
        let mut size = 0usize;
        let from = self.sink.len();
        // SAFETY: a live state of this instance; `size` is writable.
        let s = unsafe { ffi!(self, fmi2SerializedFMUstateSize(state.ptr, &mut size)) };
        self.check("fmi2SerializedFMUstateSize", s, from)?;
        // The size is the FMU's word: it is checked before it sizes an allocation.
        if size > MAX_SERIALIZED_STATE_BYTES {
            return Err(HostError::Reported {
                function: "fmi2SerializedFMUstateSize",
                what: format!(
                    "a state of {size} bytes, more than the limit of {MAX_SERIALIZED_STATE_BYTES} bytes"
                ),
            });
        }
        let mut bytes = vec![0u8; size];
        let from = self.sink.len();
        // SAFETY: `bytes` holds `size` writable bytes, the size the FMU asked for.
        let s = unsafe {
            ffi!(
                self,
                fmi2SerializeFMUstate(state.ptr, bytes.as_mut_ptr().cast(), size)
            )
        };
        self.check("fmi2SerializeFMUstate", s, from)?;
        Ok(bytes)
    }

    /// `fmi2DeSerializeFMUstate` into a new state.
    pub fn deserialize_fmu_state(&mut self, bytes: &[u8]) -> Result<FmuState, HostError> {
        const F: &str = "fmi2DeSerializeFMUstate";
        let mut ptr: fmi2FMUstate = std::ptr::null_mut();
        let from = self.sink.len();
        // SAFETY: `bytes` is readable for its length; `ptr` is a writable null state pointer.
        let s = unsafe {
            ffi!(
                self,
                fmi2DeSerializeFMUstate(bytes.as_ptr().cast(), bytes.len(), &mut ptr)
            )
        };
        self.check(F, s, from)?;
        self.adopt(ptr, F)
    }
}

impl Drop for Instance {
    fn drop(&mut self) {
        for mut ptr in std::mem::take(&mut self.states) {
            // SAFETY: each tracked state is live and freed exactly once, before the instance.
            unsafe { ffi!(self, fmi2FreeFMUstate(&mut ptr)) };
        }
        // SAFETY: the component is live and freed exactly once; nothing uses it afterwards.
        unsafe { ffi!(self, fmi2FreeInstance()) };
        self.sink.unregister();
    }
}
