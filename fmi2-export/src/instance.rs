//! One FMU instance as safe Rust: the life cycle, every check the table decides, time, the
//! FMU-state registry and the message buffer, around a [`Model`].
//!
//! Each method is one FMI function with Rust slices instead of C arrays; it returns the
//! call's [`Status`] and buffers its messages ([`Instance::take_messages`]). The C layer
//! ([`crate::abi`]) copies the caller's arrays into owned buffers, calls these methods and
//! copies the results out; tests and native hosts call them directly with the same
//! semantics.
//!
//! Time (`fmi2DoStep`): `currentCommunicationPoint` must equal the FMU's time within
//! [`TIME_TOLERANCE`]` · max(1, |time|)`; the step size must be positive and finite; with a
//! defined stop time the step must end no later than `stopTime + TIME_TOLERANCE · max(1,
//! |stopTime|)` (the same rounding allowance). The new time is `t + h`, the master's own
//! arithmetic.

use crate::TIME_TOLERANCE;
use crate::fmu_state::{self, LayerState, Registry, Snapshot, StateHandle};
use crate::logging::{self, Log, Message};
use crate::model::{Environment, Experiment, Model, ModelError, Severity, Step};
use crate::state_machine::{Function, State, StateSet, illegal_call};
use crate::status::Status;
use crate::values;
use modeldesc::{Causality, ModelDescription, ScalarType};

/// A status inquiry (`fmi2StatusKind`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StatusKind {
    /// `fmi2DoStepStatus`.
    DoStepStatus,
    /// `fmi2PendingStatus`.
    PendingStatus,
    /// `fmi2LastSuccessfulTime`.
    LastSuccessfulTime,
    /// `fmi2Terminated`.
    Terminated,
    /// Any other number.
    Unknown(i32),
}

impl StatusKind {
    /// The kind of the C value.
    pub fn from_fmi2(kind: fmi2_sys::fmi2StatusKind) -> Self {
        match kind {
            k if k == fmi2_sys::fmi2DoStepStatus => Self::DoStepStatus,
            k if k == fmi2_sys::fmi2PendingStatus => Self::PendingStatus,
            k if k == fmi2_sys::fmi2LastSuccessfulTime => Self::LastSuccessfulTime,
            k if k == fmi2_sys::fmi2Terminated => Self::Terminated,
            other => Self::Unknown(other as i32),
        }
    }

    fn name(self) -> &'static str {
        match self {
            Self::DoStepStatus => "fmi2DoStepStatus",
            Self::PendingStatus => "fmi2PendingStatus",
            Self::LastSuccessfulTime => "fmi2LastSuccessfulTime",
            Self::Terminated => "fmi2Terminated",
            Self::Unknown(_) => "an unknown status kind",
        }
    }
}

/// What a failing call does to the life-cycle state.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Next {
    Keep,
    Error,
    StepFailed,
    Fatal,
}

/// A failed call: its status, its effect, its (prefixed) message.
#[derive(Debug)]
pub(crate) struct Failure {
    status: Status,
    next: Next,
    text: String,
}

impl Failure {
    fn error(text: String) -> Self {
        Self {
            status: Status::Error,
            next: Next::Error,
            text,
        }
    }

    fn unsupported(f: Function, reason: &str) -> Self {
        Self {
            status: Status::Error,
            next: Next::Keep,
            text: format!("{f}: not supported: {reason}"),
        }
    }

    fn discard(text: String) -> Self {
        Self {
            status: Status::Discard,
            next: Next::Keep,
            text,
        }
    }

    fn model(f: Function, e: ModelError) -> Self {
        match e.severity {
            Severity::Error => Self::error(format!("{f}: {}", e.message)),
            Severity::Unsupported => Self::unsupported(f, &e.message),
            Severity::Discard if f == Function::DoStep => Self {
                status: Status::Discard,
                next: Next::StepFailed,
                text: format!("{f}: {}", e.message),
            },
            Severity::Discard => Self::error(format!("{f}: {}", e.message)),
            Severity::Fatal => Self {
                status: Status::Fatal,
                next: Next::Fatal,
                text: format!("{f}: {}; the instance is unusable", e.message),
            },
        }
    }
}

/// An argument the C layer found unusable (a null pointer, an absurd length).
pub(crate) fn invalid_argument(f: Function, argument: &str, reason: &str) -> Failure {
    Failure::error(format!("{f}: invalid argument {argument}: {reason}"))
}

fn same_len(f: Function, vrs: usize, values: usize, argument: &str) -> Result<(), Failure> {
    if vrs == values {
        Ok(())
    } else {
        Err(invalid_argument(
            f,
            argument,
            "length differs from the number of value references",
        ))
    }
}

/// Resolves value references to variable positions, checking each is known and of the type
/// the function accesses.
fn resolve(
    md: &ModelDescription,
    f: Function,
    vrs: &[u32],
    want: ScalarType,
    out: &mut Vec<usize>,
) -> Result<(), Failure> {
    out.clear();
    let vars = md.variables();
    for &vr in vrs {
        let Some(i) = md.index_of(vr) else {
            return Err(Failure::error(format!("{f}: unknown value reference {vr}")));
        };
        let v = &vars[i];
        if v.kind.access_type() != want {
            return Err(Failure::error(format!(
                "{f}: value reference {vr} ({}) is of type {}, not {want}",
                v.name, v.kind
            )));
        }
        out.push(i);
    }
    Ok(())
}

/// Refuses NaN and infinities the model computed (no Real leaves the FMU non-finite).
#[inline]
fn finite_results(
    md: &ModelDescription,
    f: Function,
    vars: &[usize],
    values: &[f64],
) -> Result<(), Failure> {
    // One branch-free pass on the common path; the slow one names the variable.
    if values.iter().fold(true, |ok, x| ok & x.is_finite()) {
        return Ok(());
    }
    for (&i, &x) in vars.iter().zip(values) {
        if !x.is_finite() {
            let v = &md.variables()[i];
            return Err(Failure::error(format!(
                "{f}: {} (vr {}) evaluated to {x}; the FMU never returns a non-finite value",
                v.name, v.value_reference
            )));
        }
    }
    Ok(())
}

/// What the layer checks on every access of one variable, packed for the step path (the
/// description's `Variable`s are large; this is 24 bytes).
#[derive(Debug, Clone, Copy)]
struct Slot {
    /// The type the C API accesses it with.
    kind: ScalarType,
    /// The life-cycle states in which it may be set ([`values::settable`]).
    settable: StateSet,
    /// [`Slot::settable`] if the variable is a Real, else empty: one test for `fmi2SetReal`.
    settable_real: StateSet,
    /// Declared bounds, clamped to the finite range (so that `min ≤ x ≤ max` also refuses
    /// NaN and infinities).
    min: f64,
    max: f64,
}

fn slots(md: &ModelDescription) -> Vec<Slot> {
    md.variables()
        .iter()
        .map(|v| {
            let settable = StateSet::of(
                &State::ALL
                    .into_iter()
                    .filter(|s| values::settable(v, *s).is_ok())
                    .collect::<Vec<_>>(),
            );
            Slot {
                kind: v.kind.access_type(),
                settable,
                settable_real: if v.kind == ScalarType::Real {
                    settable
                } else {
                    StateSet::NONE
                },
                min: v.min.unwrap_or(f64::NEG_INFINITY).max(f64::MIN),
                max: v.max.unwrap_or(f64::INFINITY).min(f64::MAX),
            }
        })
        .collect()
}

/// Resolves value references like [`resolve`], through the packed slots.
#[inline]
fn resolve_fast(
    md: &ModelDescription,
    slots: &[Slot],
    f: Function,
    vrs: &[u32],
    want: ScalarType,
    out: &mut Vec<usize>,
) -> Result<(), Failure> {
    out.clear();
    for &vr in vrs {
        match md.index_of(vr) {
            Some(i) if slots[i].kind == want => out.push(i),
            _ => return resolve(md, f, vrs, want, out),
        }
    }
    Ok(())
}

/// The problems that keep a model's description from working with this layer (empty: none).
pub fn check_model<M: Model>() -> Vec<String> {
    let md = M::description();
    let mut p = Vec::new();
    if let Err(e) = Log::new(md, false) {
        p.push(e);
    }
    let caps = md.capabilities();
    if caps.can_run_asynchronuously {
        p.push("canRunAsynchronuously must be false: fmi2DoStep always runs to completion".into());
    }
    p
}

/// One instance: a [`Model`] behind the layer's checks.
pub struct Instance<M: Model> {
    model: M,
    md: &'static ModelDescription,
    env: Environment,
    lifecycle: State,
    time: f64,
    start_time: f64,
    stop_time: Option<f64>,
    log: Log,
    states: Registry<M::State>,
    slots: Vec<Slot>,
    vars: Vec<usize>,
    vars2: Vec<usize>,
    bytes: Vec<u8>,
}

/// A copy of the instance in the same state, for exploring from it (finite differences,
/// what-if runs). The copy has no FMU states: handles belong to one instance only.
impl<M: Model + Clone> Clone for Instance<M> {
    fn clone(&self) -> Self {
        Self {
            model: self.model.clone(),
            md: self.md,
            env: self.env.clone(),
            lifecycle: self.lifecycle,
            time: self.time,
            start_time: self.start_time,
            stop_time: self.stop_time,
            log: self.log.clone(),
            states: Registry::default(),
            slots: self.slots.clone(),
            vars: self.vars.clone(),
            vars2: self.vars2.clone(),
            bytes: Vec::new(),
        }
    }
}

impl<M: Model> std::fmt::Debug for Instance<M> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Instance")
            .field("model", &self.md.model_identifier())
            .field("name", &self.env.instance_name)
            .field("state", &self.lifecycle)
            .field("time", &self.time)
            .field("fmu_states", &self.states.len())
            .finish()
    }
}

impl<M: Model> Instance<M> {
    /// `fmi2Instantiate` (co-simulation): refuses a blank instance name and a foreign GUID;
    /// `Err` is the message to log.
    pub fn instantiate(env: Environment, guid: &str) -> Result<Self, String> {
        const F: &str = "fmi2Instantiate";
        if env.instance_name.trim().is_empty() {
            return Err(format!(
                "{F}: instanceName {:?} is empty or blank; FMI 2.0 requires a non-empty name",
                env.instance_name
            ));
        }
        let md = M::description();
        if guid != md.guid() {
            return Err(format!(
                "{F}: GUID {guid} does not match this FMU's GUID {} (the modelDescription.xml \
                 belongs to another build)",
                md.guid()
            ));
        }
        let problems = check_model::<M>();
        if !problems.is_empty() {
            return Err(format!(
                "{F}: the model {} does not fit this FMI layer: {}",
                md.model_identifier(),
                problems.join("; ")
            ));
        }
        let log = Log::new(md, env.logging_on)?;
        let model = M::instantiate(&env).map_err(|e| format!("{F}: {e}"))?;
        // Value-reference buffers sized once so that no later call of a normal size allocates.
        let n = md.variables().len().max(16);
        Ok(Self {
            model,
            md,
            env,
            lifecycle: State::Instantiated,
            time: 0.0,
            start_time: 0.0,
            stop_time: None,
            log,
            states: Registry::default(),
            slots: slots(md),
            vars: Vec::with_capacity(n),
            vars2: Vec::with_capacity(n),
            bytes: Vec::new(),
        })
    }

    /// The life-cycle state.
    pub fn state(&self) -> State {
        self.lifecycle
    }

    /// The FMU's time (s).
    pub fn time(&self) -> f64 {
        self.time
    }

    /// The model.
    pub fn model(&self) -> &M {
        &self.model
    }

    /// The description the instance checks against.
    pub fn description(&self) -> &'static ModelDescription {
        self.md
    }

    /// `instanceName` and the other arguments of `fmi2Instantiate`.
    pub fn environment(&self) -> &Environment {
        &self.env
    }

    /// The number of live FMU states.
    pub fn live_fmu_states(&self) -> usize {
        self.states.len()
    }

    /// The messages buffered since the last call of this method (allocation-free if none).
    pub fn take_messages(&mut self) -> Vec<Message> {
        self.log.take()
    }

    /// Whether messages are waiting for [`Instance::take_messages`].
    pub fn has_messages(&self) -> bool {
        self.log.has_pending()
    }

    fn layer_state(&self) -> LayerState {
        LayerState {
            lifecycle: self.lifecycle,
            time: self.time,
            start_time: self.start_time,
            stop_time: self.stop_time,
        }
    }

    /// Runs `body` after the call-sequence check; reports the outcome.
    #[inline]
    fn call(&mut self, f: Function, body: impl FnOnce(&mut Self) -> Result<(), Failure>) -> Status {
        self.log.begin(f);
        let before = self.lifecycle;
        if !f.allowed_states().contains(before) {
            self.log.failure(Status::Error, illegal_call(f, before));
            return Status::Error;
        }
        let status = match body(self) {
            Ok(()) => {
                let s = self.log.worst();
                if s == Status::Ok && self.log.calls_enabled() {
                    self.log
                        .message(Status::Ok, logging::CALLS, || format!("{f}: OK"));
                }
                s
            }
            Err(failure) => self.fail(failure),
        };
        let after = self.lifecycle;
        if after != before && self.log.events_enabled() {
            self.log.event(|| format!("{before} -> {after}"));
        }
        status
    }

    fn fail(&mut self, failure: Failure) -> Status {
        match failure.next {
            Next::Keep => {}
            Next::Error => self.lifecycle = State::Error,
            Next::StepFailed => self.lifecycle = State::StepFailed,
            Next::Fatal => self.lifecycle = State::Fatal,
        }
        if failure.status == Status::Discard {
            self.log.discard(failure.text);
        } else {
            self.log.failure(failure.status, failure.text);
        }
        failure.status
    }

    /// Reports an unusable argument found by the C layer (after the call-sequence check, like
    /// every other error of `f`).
    pub(crate) fn reject(&mut self, f: Function, failure: Failure) -> Status {
        self.call(f, |_| Err(failure))
    }

    /// Reports a panic caught at the C boundary: the instance is unusable.
    pub(crate) fn panicked(&mut self, f: Function, message: &str) -> Status {
        self.lifecycle = State::Fatal;
        self.log.failure(
            Status::Fatal,
            format!("{f}: internal error (panic: {message}); the instance is unusable"),
        );
        Status::Fatal
    }

    /// `fmi2SetDebugLogging`; unknown category names are ignored with `fmi2Warning`.
    pub fn set_debug_logging(&mut self, on: bool, categories: &[&str]) -> Status {
        self.call(Function::SetDebugLogging, |me| {
            let unknown = me.log.set(on, categories);
            if !unknown.is_empty() {
                let known: Vec<&str> = me
                    .md
                    .log_categories()
                    .iter()
                    .map(|c| c.name.as_str())
                    .collect();
                me.log.warning(format_args!(
                    "unknown log categories {unknown:?} ignored; known: {}",
                    known.join(", ")
                ));
            }
            Ok(())
        })
    }

    /// `fmi2SetupExperiment`.
    pub fn setup_experiment(
        &mut self,
        tolerance: Option<f64>,
        start: f64,
        stop: Option<f64>,
    ) -> Status {
        let f = Function::SetupExperiment;
        self.call(f, |me| {
            if !start.is_finite() {
                return Err(invalid_argument(f, "startTime", "not finite"));
            }
            if let Some(stop) = stop
                && !(stop.is_finite() && stop >= start)
            {
                return Err(invalid_argument(
                    f,
                    "stopTime",
                    "not finite or before startTime",
                ));
            }
            let experiment = Experiment {
                tolerance,
                start_time: start,
                stop_time: stop,
            };
            me.model
                .setup_experiment(&experiment, &mut me.log)
                .map_err(|e| Failure::model(f, e))?;
            me.start_time = start;
            me.stop_time = stop;
            me.time = start;
            Ok(())
        })
    }

    /// `fmi2EnterInitializationMode`.
    pub fn enter_initialization_mode(&mut self) -> Status {
        let f = Function::EnterInitializationMode;
        self.call(f, |me| {
            me.time = me.start_time;
            me.model
                .enter_initialization_mode(&mut me.log)
                .map_err(|e| Failure::model(f, e))?;
            me.lifecycle = State::InitializationMode;
            Ok(())
        })
    }

    /// `fmi2ExitInitializationMode`.
    pub fn exit_initialization_mode(&mut self) -> Status {
        let f = Function::ExitInitializationMode;
        self.call(f, |me| {
            me.model
                .exit_initialization_mode(&mut me.log)
                .map_err(|e| Failure::model(f, e))?;
            me.lifecycle = State::StepComplete;
            Ok(())
        })
    }

    /// `fmi2Terminate`.
    pub fn terminate(&mut self) -> Status {
        let f = Function::Terminate;
        self.call(f, |me| {
            me.model
                .terminate(&mut me.log)
                .map_err(|e| Failure::model(f, e))?;
            me.lifecycle = State::Terminated;
            Ok(())
        })
    }

    /// `fmi2Reset`: back to `instantiated` with every variable at its start value. Live FMU
    /// states stay live (they belong to the instance, not to its run).
    pub fn reset(&mut self) -> Status {
        let f = Function::Reset;
        self.call(f, |me| {
            me.model.reset(&me.env).map_err(|e| Failure::model(f, e))?;
            me.lifecycle = State::Instantiated;
            me.time = 0.0;
            me.start_time = 0.0;
            me.stop_time = None;
            Ok(())
        })
    }

    /// `fmi2GetReal`.
    pub fn get_real(&mut self, vrs: &[u32], values: &mut [f64]) -> Status {
        let f = Function::GetReal;
        self.call(f, |me| {
            same_len(f, vrs.len(), values.len(), "value[]")?;
            if vrs.is_empty() {
                return Ok(());
            }
            resolve_fast(me.md, &me.slots, f, vrs, ScalarType::Real, &mut me.vars)?;
            me.model
                .get_real(&me.vars, values, &mut me.log)
                .map_err(|e| Failure::model(f, e))?;
            finite_results(me.md, f, &me.vars, values)
        })
    }

    /// Checks that every variable of `me.vars` may be set now.
    fn check_settable(&self, f: Function) -> Result<(), Failure> {
        let vars = self.md.variables();
        for &i in &self.vars {
            if self.slots[i].settable.contains(self.lifecycle) {
                continue;
            }
            let v = &vars[i];
            if let Err(what) = values::settable(v, self.lifecycle) {
                return Err(Failure::error(format!(
                    "{f}: {} (vr {}, {what}) cannot be set in state {}",
                    v.name, v.value_reference, self.lifecycle
                )));
            }
        }
        Ok(())
    }

    /// `fmi2SetReal`: every value is checked (type, settable now, finite, declared bounds)
    /// before the model sees any, so a refused call changes nothing.
    pub fn set_real(&mut self, vrs: &[u32], values: &[f64]) -> Status {
        let f = Function::SetReal;
        self.call(f, |me| {
            same_len(f, vrs.len(), values.len(), "value[]")?;
            if vrs.is_empty() {
                return Ok(());
            }
            // One pass over the packed slots; any refusal takes the slow path that names it.
            let state = me.lifecycle;
            me.vars.clear();
            me.vars.resize(vrs.len(), 0);
            let mut ok = true;
            for ((slot, &vr), &x) in me.vars.iter_mut().zip(vrs).zip(values) {
                let i = me.md.index_of(vr).unwrap_or(usize::MAX);
                match me.slots.get(i) {
                    // NaN fails the comparisons; the bounds are finite.
                    Some(s) => {
                        ok &= s.settable_real.contains(state) & (x >= s.min) & (x <= s.max);
                        *slot = i;
                    }
                    None => ok = false,
                }
            }
            if !ok {
                return Err(me.refuse_real(f, vrs, values));
            }
            me.model
                .set_real(&me.vars, values, &mut me.log)
                .map_err(|e| Failure::model(f, e))
        })
    }

    /// The failure of a refused `fmi2SetReal`, with the message of the first problem (type,
    /// settability, then values).
    #[cold]
    fn refuse_real(&mut self, f: Function, vrs: &[u32], values: &[f64]) -> Failure {
        if let Err(e) = resolve(self.md, f, vrs, ScalarType::Real, &mut self.vars) {
            return e;
        }
        if let Err(e) = self.check_settable(f) {
            return e;
        }
        let vars = self.md.variables();
        for (&i, &x) in self.vars.iter().zip(values) {
            if let Err(m) = values::check_real(&vars[i], x) {
                return Failure::error(format!("{f}: {m}"));
            }
        }
        // Unreachable with a consistent description: every refused value has a reason above.
        Failure::error(format!("{f}: a value was refused"))
    }

    /// `fmi2GetInteger` (Integer and Enumeration variables).
    pub fn get_integer(&mut self, vrs: &[u32], values: &mut [i32]) -> Status {
        let f = Function::GetInteger;
        self.call(f, |me| {
            same_len(f, vrs.len(), values.len(), "value[]")?;
            if vrs.is_empty() {
                return Ok(());
            }
            resolve_fast(me.md, &me.slots, f, vrs, ScalarType::Integer, &mut me.vars)?;
            me.model
                .get_integer(&me.vars, values, &mut me.log)
                .map_err(|e| Failure::model(f, e))
        })
    }

    /// `fmi2SetInteger`: bounds and enumeration items checked first.
    pub fn set_integer(&mut self, vrs: &[u32], values: &[i32]) -> Status {
        let f = Function::SetInteger;
        self.call(f, |me| {
            same_len(f, vrs.len(), values.len(), "value[]")?;
            if vrs.is_empty() {
                return Ok(());
            }
            resolve_fast(me.md, &me.slots, f, vrs, ScalarType::Integer, &mut me.vars)?;
            me.check_settable(f)?;
            let vars = me.md.variables();
            for (&i, &x) in me.vars.iter().zip(values) {
                values::check_integer(me.md, &vars[i], x)
                    .map_err(|m| Failure::error(format!("{f}: {m}")))?;
            }
            me.model
                .set_integer(&me.vars, values, &mut me.log)
                .map_err(|e| Failure::model(f, e))
        })
    }

    /// `fmi2GetBoolean`.
    pub fn get_boolean(&mut self, vrs: &[u32], values: &mut [bool]) -> Status {
        let f = Function::GetBoolean;
        self.call(f, |me| {
            same_len(f, vrs.len(), values.len(), "value[]")?;
            if vrs.is_empty() {
                return Ok(());
            }
            resolve_fast(me.md, &me.slots, f, vrs, ScalarType::Boolean, &mut me.vars)?;
            me.model
                .get_boolean(&me.vars, values, &mut me.log)
                .map_err(|e| Failure::model(f, e))
        })
    }

    /// `fmi2SetBoolean`.
    pub fn set_boolean(&mut self, vrs: &[u32], values: &[bool]) -> Status {
        let f = Function::SetBoolean;
        self.call(f, |me| {
            same_len(f, vrs.len(), values.len(), "value[]")?;
            if vrs.is_empty() {
                return Ok(());
            }
            resolve_fast(me.md, &me.slots, f, vrs, ScalarType::Boolean, &mut me.vars)?;
            me.check_settable(f)?;
            me.model
                .set_boolean(&me.vars, values, &mut me.log)
                .map_err(|e| Failure::model(f, e))
        })
    }

    /// `fmi2GetString`: `values` receives one string per value reference.
    pub fn get_string(&mut self, vrs: &[u32], values: &mut Vec<String>) -> Status {
        let f = Function::GetString;
        values.clear();
        self.call(f, |me| {
            if vrs.is_empty() {
                return Ok(());
            }
            resolve_fast(me.md, &me.slots, f, vrs, ScalarType::String, &mut me.vars)?;
            me.model
                .get_string(&me.vars, values, &mut me.log)
                .map_err(|e| Failure::model(f, e))?;
            if values.len() != vrs.len() {
                return Err(Failure::error(format!(
                    "{f}: the model returned {} strings for {} value references",
                    values.len(),
                    vrs.len()
                )));
            }
            Ok(())
        })
    }

    /// `fmi2SetString`.
    pub fn set_string(&mut self, vrs: &[u32], values: &[String]) -> Status {
        let f = Function::SetString;
        self.call(f, |me| {
            same_len(f, vrs.len(), values.len(), "value[]")?;
            if vrs.is_empty() {
                return Ok(());
            }
            resolve_fast(me.md, &me.slots, f, vrs, ScalarType::String, &mut me.vars)?;
            me.check_settable(f)?;
            me.model
                .set_string(&me.vars, values, &mut me.log)
                .map_err(|e| Failure::model(f, e))
        })
    }

    /// `fmi2GetDirectionalDerivative`: `dv_unknown = (∂unknowns/∂knowns) dv_known`. Unknowns
    /// must be outputs or calculated parameters, knowns inputs, the seed finite.
    pub fn get_directional_derivative(
        &mut self,
        unknowns: &[u32],
        knowns: &[u32],
        dv_known: &[f64],
        dv_unknown: &mut [f64],
    ) -> Status {
        let f = Function::GetDirectionalDerivative;
        self.call(f, |me| {
            if !me.md.capabilities().provides_directional_derivative {
                return Err(Failure::unsupported(
                    f,
                    "providesDirectionalDerivative is false",
                ));
            }
            same_len(f, knowns.len(), dv_known.len(), "dvKnown[]")?;
            same_len(f, unknowns.len(), dv_unknown.len(), "dvUnknown[]")?;
            resolve_fast(me.md, &me.slots, f, knowns, ScalarType::Real, &mut me.vars2)?;
            resolve_fast(
                me.md,
                &me.slots,
                f,
                unknowns,
                ScalarType::Real,
                &mut me.vars,
            )?;
            let vars = me.md.variables();
            let role = |i: usize, role: &str, reason: &str| {
                let v = &vars[i];
                Failure::error(format!(
                    "{f}: {} (vr {}) cannot be {role} of a directional derivative: {reason}",
                    v.name, v.value_reference
                ))
            };
            for (&i, &dv) in me.vars2.iter().zip(dv_known) {
                if vars[i].causality != Causality::Input {
                    return Err(role(i, "a known", "the knowns must be inputs"));
                }
                if !dv.is_finite() {
                    return Err(Failure::error(format!(
                        "{f}: seed {dv} for {} (vr {}) is not finite",
                        vars[i].name, vars[i].value_reference
                    )));
                }
            }
            for &i in &me.vars {
                if !matches!(
                    vars[i].causality,
                    Causality::Output | Causality::CalculatedParameter
                ) {
                    return Err(role(
                        i,
                        "an unknown",
                        "the unknowns must be outputs or calculated parameters",
                    ));
                }
            }
            if unknowns.is_empty() {
                return Ok(());
            }
            me.model
                .directional_derivative(&me.vars, &me.vars2, dv_known, dv_unknown, &mut me.log)
                .map_err(|e| Failure::model(f, e))?;
            finite_results(me.md, f, &me.vars, dv_unknown)
        })
    }

    /// `fmi2SetRealInputDerivatives` (with `canInterpolateInputs`; orders ≥ 1).
    pub fn set_real_input_derivatives(
        &mut self,
        vrs: &[u32],
        orders: &[i32],
        values: &[f64],
    ) -> Status {
        let f = Function::SetRealInputDerivatives;
        self.call(f, |me| {
            if !me.md.capabilities().can_interpolate_inputs {
                return Err(Failure::unsupported(
                    f,
                    "canInterpolateInputs is false: inputs are held constant over a step",
                ));
            }
            same_len(f, vrs.len(), orders.len(), "order[]")?;
            same_len(f, vrs.len(), values.len(), "value[]")?;
            resolve_fast(me.md, &me.slots, f, vrs, ScalarType::Real, &mut me.vars)?;
            let vars = me.md.variables();
            for ((&i, &order), &x) in me.vars.iter().zip(orders).zip(values) {
                if vars[i].causality != Causality::Input {
                    return Err(Failure::error(format!(
                        "{f}: {} is not an input",
                        vars[i].name
                    )));
                }
                if order < 1 || !x.is_finite() {
                    return Err(Failure::error(format!(
                        "{f}: derivative of order {order} = {x} for {}: the order must be at \
                         least 1 and the value finite",
                        vars[i].name
                    )));
                }
            }
            me.model
                .set_real_input_derivatives(&me.vars, orders, values, &mut me.log)
                .map_err(|e| Failure::model(f, e))
        })
    }

    /// `fmi2GetRealOutputDerivatives` (orders 1 ..= `maxOutputDerivativeOrder`).
    pub fn get_real_output_derivatives(
        &mut self,
        vrs: &[u32],
        orders: &[i32],
        values: &mut [f64],
    ) -> Status {
        let f = Function::GetRealOutputDerivatives;
        self.call(f, |me| {
            let max = me.md.capabilities().max_output_derivative_order;
            if max == 0 {
                return Err(Failure::unsupported(
                    f,
                    "maxOutputDerivativeOrder is 0: no output derivatives are provided",
                ));
            }
            same_len(f, vrs.len(), orders.len(), "order[]")?;
            same_len(f, vrs.len(), values.len(), "value[]")?;
            resolve_fast(me.md, &me.slots, f, vrs, ScalarType::Real, &mut me.vars)?;
            let vars = me.md.variables();
            for (&i, &order) in me.vars.iter().zip(orders) {
                if vars[i].causality != Causality::Output {
                    return Err(Failure::error(format!(
                        "{f}: {} is not an output",
                        vars[i].name
                    )));
                }
                if order < 1 || order as u32 > max {
                    return Err(Failure::error(format!(
                        "{f}: order {order} for {} is outside 1..={max}",
                        vars[i].name
                    )));
                }
            }
            me.model
                .get_real_output_derivatives(&me.vars, orders, values, &mut me.log)
                .map_err(|e| Failure::model(f, e))?;
            finite_results(me.md, f, &me.vars, values)
        })
    }

    /// `fmi2DoStep` (see the module documentation for the time rules).
    pub fn do_step(&mut self, t: f64, h: f64, no_set_fmu_state_prior: bool) -> Status {
        let f = Function::DoStep;
        self.call(f, |me| {
            if !(h.is_finite() && h > 0.0) {
                return Err(Failure::error(format!(
                    "{f}: communication step size {h} is not positive and finite"
                )));
            }
            let tolerance = TIME_TOLERANCE * me.time.abs().max(1.0);
            // Written so that a NaN `t` fails the check too.
            let on_time = (t - me.time).abs() <= tolerance;
            if !on_time {
                return Err(Failure::error(format!(
                    "{f}: currentCommunicationPoint {t} does not match the FMU time {} \
                     (tolerance {tolerance:e})",
                    me.time
                )));
            }
            let end = t + h;
            if !end.is_finite() {
                return Err(Failure::error(format!(
                    "{f}: the step from {t} of {h} ends at the non-finite time {end}"
                )));
            }
            if let Some(stop) = me.stop_time {
                let allowance = TIME_TOLERANCE * stop.abs().max(1.0);
                if end > stop + allowance {
                    return Err(Failure::error(format!(
                        "{f}: the step from {t} of {h} ends at {end}, after the stop time {stop} \
                         (tolerance {allowance:e}); stopTimeDefined = fmi2True forbids \
                         computing past it"
                    )));
                }
            }
            let step = Step {
                time: t,
                size: h,
                no_set_fmu_state_prior,
            };
            me.model
                .do_step(&step, &mut me.log)
                .map_err(|e| Failure::model(f, e))?;
            me.time = end;
            Ok(())
        })
    }

    /// `fmi2CancelStep`: always `fmi2Error` (no step is ever in progress); the state is kept.
    pub fn cancel_step(&mut self) -> Status {
        let f = Function::CancelStep;
        self.log.begin(f);
        let failure = if self.lifecycle == State::Fatal {
            Failure {
                status: Status::Error,
                next: Next::Keep,
                text: illegal_call(f, self.lifecycle),
            }
        } else {
            Failure::unsupported(
                f,
                "canRunAsynchronuously is false: fmi2DoStep never returns fmi2Pending, so \
                 there is no step in progress to cancel",
            )
        };
        self.fail(failure)
    }

    fn status_discard(f: Function, kind: StatusKind) -> Failure {
        Failure::discard(format!(
            "{f}: {} is not provided: fmi2DoStep is synchronous (canRunAsynchronuously = \
             false), so no step is pending; only fmi2GetRealStatus(fmi2LastSuccessfulTime) \
             and, after a discarded step, fmi2GetBooleanStatus(fmi2Terminated) are",
            kind.name()
        ))
    }

    /// `fmi2GetStatus`: `fmi2Discard` (no asynchronous step).
    pub fn get_status(&mut self, kind: StatusKind) -> Status {
        let f = Function::GetStatus;
        self.call(f, |_| Err(Self::status_discard(f, kind)))
    }

    /// `fmi2GetRealStatus`: `fmi2LastSuccessfulTime` is the time reached; other kinds
    /// `fmi2Discard`.
    pub fn get_real_status(&mut self, kind: StatusKind, value: &mut f64) -> Status {
        let f = Function::GetRealStatus;
        self.call(f, |me| {
            if kind != StatusKind::LastSuccessfulTime {
                return Err(Self::status_discard(f, kind));
            }
            *value = me.time;
            Ok(())
        })
    }

    /// `fmi2GetIntegerStatus`: `fmi2Discard` (no integer status is defined for CS 2.0).
    pub fn get_integer_status(&mut self, kind: StatusKind) -> Status {
        let f = Function::GetIntegerStatus;
        self.call(f, |_| Err(Self::status_discard(f, kind)))
    }

    /// `fmi2GetBooleanStatus`: `fmi2Terminated` after a discarded step is `true` (the model
    /// cannot continue); everything else `fmi2Discard`.
    pub fn get_boolean_status(&mut self, kind: StatusKind, value: &mut bool) -> Status {
        let f = Function::GetBooleanStatus;
        self.call(f, |me| {
            if kind == StatusKind::Terminated && me.lifecycle == State::StepFailed {
                *value = true;
                return Ok(());
            }
            Err(Self::status_discard(f, kind))
        })
    }

    /// `fmi2GetStringStatus`: `fmi2Discard` (no pending step to describe).
    pub fn get_string_status(&mut self, kind: StatusKind) -> Status {
        let f = Function::GetStringStatus;
        self.call(f, |_| Err(Self::status_discard(f, kind)))
    }

    fn not_live(f: Function, h: StateHandle) -> Failure {
        Failure::error(format!(
            "{f}: FMUstate {:#x} is not a live FMU state of this instance (never returned by \
             it, already freed, or another instance's)",
            h.0
        ))
    }

    /// An FMU-state function that the capability flags rule out answers `fmi2Error` and
    /// changes no state, whatever its arguments: the C layer asks this before it reads them
    /// (a bad argument otherwise moved the instance to the error state first; the fuzzer's
    /// `fmi2DeSerializeFMUstate(NULL)` on `canSerializeFMUstate = false`). `Some(status)`
    /// when refused; an illegal call in this state is refused as such first.
    pub(crate) fn refuse_unsupported_state_call(
        &mut self,
        f: Function,
        serialize: bool,
    ) -> Option<Status> {
        let failure = self.state_capability(f, serialize).err()?;
        Some(self.reject(f, failure))
    }

    fn state_capability(&self, f: Function, serialize: bool) -> Result<(), Failure> {
        let caps = self.md.capabilities();
        if !caps.can_get_and_set_fmu_state {
            return Err(Failure::unsupported(
                f,
                "canGetAndSetFMUstate is false: this FMU cannot copy its state",
            ));
        }
        if serialize && !caps.can_serialize_fmu_state {
            return Err(Failure::unsupported(
                f,
                "canSerializeFMUstate is false: this FMU cannot serialize its state",
            ));
        }
        Ok(())
    }

    /// `fmi2GetFMUstate`: a copy of the instance's state; `*state` is a live state to overwrite
    /// or `None` for a new one.
    pub fn get_fmu_state(&mut self, state: &mut Option<StateHandle>) -> Status {
        let f = Function::GetFmuState;
        self.call(f, |me| {
            me.state_capability(f, false)?;
            if let Some(h) = *state
                && me.states.get(h).is_none()
            {
                return Err(Self::not_live(f, h));
            }
            let model = me.model.get_state().map_err(|e| Failure::model(f, e))?;
            let snapshot = Snapshot {
                layer: me.layer_state(),
                model,
            };
            match *state {
                Some(h) => {
                    if let Some(s) = me.states.get_mut(h) {
                        *s = snapshot;
                    }
                }
                None => *state = Some(me.states.insert(snapshot)),
            }
            Ok(())
        })
    }

    /// `fmi2SetFMUstate`: restores a live state of this instance, including its life-cycle
    /// state (how a master recovers from `error`).
    pub fn set_fmu_state(&mut self, state: StateHandle) -> Status {
        let f = Function::SetFmuState;
        self.call(f, |me| {
            me.state_capability(f, false)?;
            let Some(s) = me.states.get(state) else {
                return Err(Self::not_live(f, state));
            };
            me.model
                .set_state(&s.model, &mut me.log)
                .map_err(|e| Failure::model(f, e))?;
            let l = s.layer;
            me.lifecycle = l.lifecycle;
            me.time = l.time;
            me.start_time = l.start_time;
            me.stop_time = l.stop_time;
            Ok(())
        })
    }

    /// `fmi2FreeFMUstate`: frees `*state` and sets it to `None` (`None` is a no-op).
    pub fn free_fmu_state(&mut self, state: &mut Option<StateHandle>) -> Status {
        let f = Function::FreeFmuState;
        self.call(f, |me| {
            me.state_capability(f, false)?;
            let Some(h) = *state else { return Ok(()) };
            if !me.states.remove(h) {
                return Err(Self::not_live(f, h));
            }
            *state = None;
            Ok(())
        })
    }

    fn encode(&mut self, f: Function, h: StateHandle) -> Result<(), Failure> {
        let Some(s) = self.states.get(h) else {
            return Err(Self::not_live(f, h));
        };
        fmu_state::encode(
            self.md.guid(),
            &s.layer,
            M::STATE_VERSION,
            &mut self.bytes,
            |out| M::encode_state(&s.model, out),
        );
        Ok(())
    }

    /// `fmi2SerializedFMUstateSize`.
    pub fn serialized_fmu_state_size(&mut self, state: StateHandle, size: &mut usize) -> Status {
        let f = Function::SerializedFmuStateSize;
        self.call(f, |me| {
            me.state_capability(f, true)?;
            me.encode(f, state)?;
            *size = me.bytes.len();
            Ok(())
        })
    }

    /// `fmi2SerializeFMUstate` into a buffer of `capacity` bytes: on success the bytes are
    /// [`Instance::serialized`].
    pub fn serialize_fmu_state(&mut self, state: StateHandle, capacity: usize) -> Status {
        let f = Function::SerializeFmuState;
        self.call(f, |me| {
            me.state_capability(f, true)?;
            me.encode(f, state)?;
            if capacity < me.bytes.len() {
                return Err(Failure::error(format!(
                    "{f}: buffer of {capacity} bytes given, the serialized state needs {}",
                    me.bytes.len()
                )));
            }
            Ok(())
        })
    }

    /// The bytes of the last successful [`Instance::serialize_fmu_state`].
    pub fn serialized(&self) -> &[u8] {
        &self.bytes
    }

    /// `fmi2DeSerializeFMUstate`: checks the framing, the layer's fields and (through the
    /// model) every value; `*state` is a live state to overwrite or `None` for a new one.
    pub fn deserialize_fmu_state(
        &mut self,
        bytes: &[u8],
        state: &mut Option<StateHandle>,
    ) -> Status {
        let f = Function::DeSerializeFmuState;
        self.call(f, |me| {
            me.state_capability(f, true)?;
            if let Some(h) = *state
                && me.states.get(h).is_none()
            {
                return Err(Self::not_live(f, h));
            }
            let (layer, payload) = fmu_state::decode(bytes, me.md.guid(), M::STATE_VERSION)
                .map_err(|m| Failure::error(format!("{f}: {m}")))?;
            let model = M::decode_state(payload, &layer, &mut me.log).map_err(|e| {
                Failure::model(
                    f,
                    ModelError {
                        message: format!("serialized state refused: {}", e.message),
                        ..e
                    },
                )
            })?;
            let snapshot = Snapshot { layer, model };
            match *state {
                Some(h) => {
                    if let Some(s) = me.states.get_mut(h) {
                        *s = snapshot;
                    }
                }
                None => *state = Some(me.states.insert(snapshot)),
            }
            Ok(())
        })
    }
}
