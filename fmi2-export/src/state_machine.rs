//! The FMI 2.0 co-simulation life cycle and, per function, the states in which it may be
//! called (FMI 2.0.4 §4.2.4, "State Machine of Calling Sequence from Master to Slave").
//!
//! `stepInProgress` never occurs: the layer runs `fmi2DoStep` synchronously
//! (`canRunAsynchronuously = false`), so `fmi2DoStep` never returns `fmi2Pending`.
//!
//! A function called in a state outside its set is rejected with `fmi2Error` and the message
//! `illegal call sequence: <function> may not be called in state <state>`; the instance keeps
//! its state (as the Reference FMUs do), so that the message stays true and a master can
//! still free or reset it. Every *other* `fmi2Error` moves the instance to [`State::Error`]
//! (except for unsupported optional functions, which change nothing), a model's discarded
//! step to [`State::StepFailed`], a panic to [`State::Fatal`].
//!
//! [`markdown_table`] writes the table for the book's FMI layer page (a drift test keeps them equal).

use std::fmt;

/// A state of the co-simulation state machine (FMI 2.0.4 §4.2.4).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum State {
    /// After `fmi2Instantiate` or `fmi2Reset`: parameters and start values may be set.
    Instantiated,
    /// Between `fmi2EnterInitializationMode` and `fmi2ExitInitializationMode`.
    InitializationMode,
    /// After a successful `fmi2ExitInitializationMode` or `fmi2DoStep`.
    StepComplete,
    /// After `fmi2DoStep` returned `fmi2Discard`.
    StepFailed,
    /// After a cancelled asynchronous step (never produced by this layer; kept for the table).
    StepCanceled,
    /// After `fmi2Terminate`.
    Terminated,
    /// After a function returned `fmi2Error`: only inspection, state restore, reset and free.
    Error,
    /// After `fmi2Fatal` (an internal panic): only `fmi2FreeInstance`.
    Fatal,
}

impl State {
    /// Every state, in a fixed order (also the order of the codes of [`State::code`]).
    pub const ALL: [State; 8] = [
        State::Instantiated,
        State::InitializationMode,
        State::StepComplete,
        State::StepFailed,
        State::StepCanceled,
        State::Terminated,
        State::Error,
        State::Fatal,
    ];

    /// The name the specification uses for the state.
    pub fn name(self) -> &'static str {
        match self {
            State::Instantiated => "instantiated",
            State::InitializationMode => "initializationMode",
            State::StepComplete => "stepComplete",
            State::StepFailed => "stepFailed",
            State::StepCanceled => "stepCanceled",
            State::Terminated => "terminated",
            State::Error => "error",
            State::Fatal => "fatal",
        }
    }

    /// The abbreviation of the state table.
    pub fn abbreviation(self) -> &'static str {
        match self {
            State::Instantiated => "inst",
            State::InitializationMode => "init",
            State::StepComplete => "done",
            State::StepFailed => "failed",
            State::StepCanceled => "cancel",
            State::Terminated => "term",
            State::Error => "err",
            State::Fatal => "fatal",
        }
    }

    /// A stable one-byte code (index into [`State::ALL`]), used by serialized FMU states.
    pub fn code(self) -> u8 {
        self as u8
    }

    /// The state with code `code`, if any.
    pub fn from_code(code: u8) -> Option<State> {
        State::ALL.get(usize::from(code)).copied()
    }

    const fn bit(self) -> u16 {
        1 << (self as u16)
    }
}

impl fmt::Display for State {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// A set of states, as a bit mask.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct StateSet(u16);

impl StateSet {
    /// The empty set.
    pub const NONE: StateSet = StateSet(0);

    /// The set of the given states.
    pub const fn of(states: &[State]) -> StateSet {
        let mut bits = 0;
        let mut i = 0;
        while i < states.len() {
            bits |= states[i].bit();
            i += 1;
        }
        StateSet(bits)
    }

    /// Whether `state` is in the set.
    #[inline]
    pub const fn contains(self, state: State) -> bool {
        self.0 & state.bit() != 0
    }

    /// The states of the set, in [`State::ALL`] order.
    pub fn states(self) -> Vec<State> {
        State::ALL
            .into_iter()
            .filter(|s| self.contains(*s))
            .collect()
    }
}

use State::{
    Error as Err_, InitializationMode as Init, Instantiated as Inst, StepCanceled as Canceled,
    StepComplete as Complete, StepFailed as Failed, Terminated as Term,
};

/// Every state in which the instance still exists and is not fatally broken.
const ALIVE: StateSet = StateSet::of(&[Inst, Init, Complete, Failed, Canceled, Term, Err_]);
/// Where values can be inspected: from initialization mode on, including after errors.
const INSPECT: StateSet = StateSet::of(&[Init, Complete, Failed, Canceled, Term, Err_]);
/// Where values can be set: before and during initialization, and between steps.
const SETTABLE: StateSet = StateSet::of(&[Inst, Init, Complete]);
/// Where the step status can be inquired.
const STATUS: StateSet = StateSet::of(&[Complete, Failed, Canceled, Term]);

/// An instance-level FMI 2.0 function (common and co-simulation part).
///
/// `fmi2GetTypesPlatform`, `fmi2GetVersion` and `fmi2Instantiate` have no instance and are
/// not listed; `fmi2FreeInstance` is accepted in every state (it never fails).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[allow(missing_docs)] // each variant is the FMI function of the same name
pub enum Function {
    SetDebugLogging,
    FreeInstance,
    SetupExperiment,
    EnterInitializationMode,
    ExitInitializationMode,
    Terminate,
    Reset,
    GetReal,
    GetInteger,
    GetBoolean,
    GetString,
    SetReal,
    SetInteger,
    SetBoolean,
    SetString,
    GetFmuState,
    SetFmuState,
    FreeFmuState,
    SerializedFmuStateSize,
    SerializeFmuState,
    DeSerializeFmuState,
    GetDirectionalDerivative,
    SetRealInputDerivatives,
    GetRealOutputDerivatives,
    DoStep,
    CancelStep,
    GetStatus,
    GetRealStatus,
    GetIntegerStatus,
    GetBooleanStatus,
    GetStringStatus,
}

impl Function {
    /// Every instance-level function, in the order of `fmi2Functions.h`.
    pub const ALL: [Function; 31] = [
        Function::SetDebugLogging,
        Function::FreeInstance,
        Function::SetupExperiment,
        Function::EnterInitializationMode,
        Function::ExitInitializationMode,
        Function::Terminate,
        Function::Reset,
        Function::GetReal,
        Function::GetInteger,
        Function::GetBoolean,
        Function::GetString,
        Function::SetReal,
        Function::SetInteger,
        Function::SetBoolean,
        Function::SetString,
        Function::GetFmuState,
        Function::SetFmuState,
        Function::FreeFmuState,
        Function::SerializedFmuStateSize,
        Function::SerializeFmuState,
        Function::DeSerializeFmuState,
        Function::GetDirectionalDerivative,
        Function::SetRealInputDerivatives,
        Function::GetRealOutputDerivatives,
        Function::DoStep,
        Function::CancelStep,
        Function::GetStatus,
        Function::GetRealStatus,
        Function::GetIntegerStatus,
        Function::GetBooleanStatus,
        Function::GetStringStatus,
    ];

    /// The C name of the function.
    pub fn name(self) -> &'static str {
        match self {
            Function::SetDebugLogging => "fmi2SetDebugLogging",
            Function::FreeInstance => "fmi2FreeInstance",
            Function::SetupExperiment => "fmi2SetupExperiment",
            Function::EnterInitializationMode => "fmi2EnterInitializationMode",
            Function::ExitInitializationMode => "fmi2ExitInitializationMode",
            Function::Terminate => "fmi2Terminate",
            Function::Reset => "fmi2Reset",
            Function::GetReal => "fmi2GetReal",
            Function::GetInteger => "fmi2GetInteger",
            Function::GetBoolean => "fmi2GetBoolean",
            Function::GetString => "fmi2GetString",
            Function::SetReal => "fmi2SetReal",
            Function::SetInteger => "fmi2SetInteger",
            Function::SetBoolean => "fmi2SetBoolean",
            Function::SetString => "fmi2SetString",
            Function::GetFmuState => "fmi2GetFMUstate",
            Function::SetFmuState => "fmi2SetFMUstate",
            Function::FreeFmuState => "fmi2FreeFMUstate",
            Function::SerializedFmuStateSize => "fmi2SerializedFMUstateSize",
            Function::SerializeFmuState => "fmi2SerializeFMUstate",
            Function::DeSerializeFmuState => "fmi2DeSerializeFMUstate",
            Function::GetDirectionalDerivative => "fmi2GetDirectionalDerivative",
            Function::SetRealInputDerivatives => "fmi2SetRealInputDerivatives",
            Function::GetRealOutputDerivatives => "fmi2GetRealOutputDerivatives",
            Function::DoStep => "fmi2DoStep",
            Function::CancelStep => "fmi2CancelStep",
            Function::GetStatus => "fmi2GetStatus",
            Function::GetRealStatus => "fmi2GetRealStatus",
            Function::GetIntegerStatus => "fmi2GetIntegerStatus",
            Function::GetBooleanStatus => "fmi2GetBooleanStatus",
            Function::GetStringStatus => "fmi2GetStringStatus",
        }
    }

    /// The states in which the function may be called (FMI 2.0.4 §4.2.4 table).
    pub fn allowed_states(self) -> StateSet {
        match self {
            Function::FreeInstance => StateSet::of(&State::ALL),
            Function::SetDebugLogging | Function::Reset => ALIVE,
            Function::SetupExperiment | Function::EnterInitializationMode => StateSet::of(&[Inst]),
            Function::ExitInitializationMode => StateSet::of(&[Init]),
            Function::Terminate => StateSet::of(&[Complete, Failed]),
            Function::GetReal
            | Function::GetInteger
            | Function::GetBoolean
            | Function::GetString
            | Function::GetDirectionalDerivative => INSPECT,
            Function::SetReal
            | Function::SetInteger
            | Function::SetBoolean
            | Function::SetString
            | Function::SetRealInputDerivatives => SETTABLE,
            Function::GetFmuState
            | Function::SetFmuState
            | Function::FreeFmuState
            | Function::SerializedFmuStateSize
            | Function::SerializeFmuState
            | Function::DeSerializeFmuState => ALIVE,
            Function::GetRealOutputDerivatives => {
                StateSet::of(&[Complete, Failed, Canceled, Term, Err_])
            }
            Function::DoStep => StateSet::of(&[Complete]),
            // Only while an asynchronous step is pending (stepInProgress), which never happens.
            Function::CancelStep => StateSet::NONE,
            Function::GetStatus
            | Function::GetRealStatus
            | Function::GetIntegerStatus
            | Function::GetBooleanStatus
            | Function::GetStringStatus => STATUS,
        }
    }
}

impl fmt::Display for Function {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// The message of a function called outside its allowed states.
pub fn illegal_call(function: Function, state: State) -> String {
    format!("illegal call sequence: {function} may not be called in state {state}")
}

/// The page of the book that holds the state table (relative to the workspace root).
pub const TABLE_FILE: &str = "docs/src/fmi/layer.md";
/// Marker line before the state table in [`TABLE_FILE`].
pub const TABLE_BEGIN: &str =
    "<!-- call-states:begin (generated from fmi2_export::state_machine: cargo xtask readme) -->";
/// Marker line after the state table.
pub const TABLE_END: &str = "<!-- call-states:end -->";

/// The rows of the state table: functions with the same allowed set, and a note.
const ROWS: &[(&[Function], &str)] = &[
    (&[Function::FreeInstance], ""),
    (&[Function::SetDebugLogging, Function::Reset], ""),
    (
        &[
            Function::GetFmuState,
            Function::SetFmuState,
            Function::FreeFmuState,
            Function::SerializedFmuStateSize,
            Function::SerializeFmuState,
            Function::DeSerializeFmuState,
        ],
        "",
    ),
    (
        &[Function::SetupExperiment, Function::EnterInitializationMode],
        "",
    ),
    (&[Function::ExitInitializationMode], ""),
    (&[Function::Terminate], ""),
    (
        &[
            Function::GetReal,
            Function::GetInteger,
            Function::GetBoolean,
            Function::GetString,
            Function::GetDirectionalDerivative,
        ],
        "",
    ),
    (
        &[
            Function::SetReal,
            Function::SetInteger,
            Function::SetBoolean,
            Function::SetString,
            Function::SetRealInputDerivatives,
        ],
        " (fixed parameters only before initialization ends)",
    ),
    (&[Function::GetRealOutputDerivatives], ""),
    (&[Function::DoStep], ""),
    (
        &[Function::CancelStep],
        "never (no asynchronous doStep; answers fmi2Error)",
    ),
    (
        &[
            Function::GetStatus,
            Function::GetRealStatus,
            Function::GetIntegerStatus,
            Function::GetBooleanStatus,
            Function::GetStringStatus,
        ],
        "",
    ),
];

/// The table of allowed states, written from [`Function::allowed_states`].
pub fn markdown_table() -> String {
    let mut out = String::from(
        "| Function | Allowed states |\n|---|---|\n\
         | fmi2GetTypesPlatform, fmi2GetVersion | any time, no instance needed |\n\
         | fmi2Instantiate | creates an instance in inst |\n",
    );
    for (functions, note) in ROWS {
        let names: Vec<&str> = functions.iter().map(|f| f.name()).collect();
        let set = functions[0].allowed_states();
        let states = if set == StateSet::of(&State::ALL) {
            "every state".to_string()
        } else if set == StateSet::NONE {
            String::new()
        } else {
            set.states()
                .iter()
                .map(|s| s.abbreviation())
                .collect::<Vec<_>>()
                .join(", ")
        };
        out.push_str(&format!("| {} | {states}{note} |\n", names.join(", ")));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spec_table_rows_for_the_main_co_simulation_sequence() {
        // FMI 2.0.4 §4.2.4: doStep only in stepComplete; setupExperiment and
        // enterInitializationMode only in instantiated; getReal not before initialization.
        for s in State::ALL {
            assert_eq!(
                Function::DoStep.allowed_states().contains(s),
                s == State::StepComplete,
                "{s}"
            );
            assert_eq!(
                Function::SetupExperiment.allowed_states().contains(s),
                s == State::Instantiated
            );
            assert!(!Function::CancelStep.allowed_states().contains(s));
            assert!(Function::FreeInstance.allowed_states().contains(s));
        }
        let allowed = |f: Function, s: State| f.allowed_states().contains(s);
        assert!(!allowed(Function::GetReal, State::Instantiated));
        assert!(allowed(Function::GetReal, State::Error));
        assert!(!allowed(Function::SetReal, State::Terminated));
        assert!(!allowed(Function::Terminate, State::Instantiated));
        assert!(!allowed(Function::Reset, State::Fatal));
        assert!(allowed(Function::SetFmuState, State::Error));
    }

    #[test]
    fn illegal_call_message_names_function_and_state() {
        assert_eq!(
            illegal_call(Function::DoStep, State::Instantiated),
            "illegal call sequence: fmi2DoStep may not be called in state instantiated"
        );
    }

    #[test]
    fn state_codes_round_trip() {
        for s in State::ALL {
            assert_eq!(State::from_code(s.code()), Some(s));
        }
        assert_eq!(State::from_code(8), None);
    }

    #[test]
    fn the_readme_rows_cover_every_function_once_and_group_equal_sets() {
        let mut seen: Vec<Function> = ROWS.iter().flat_map(|(f, _)| f.iter().copied()).collect();
        assert_eq!(seen.len(), Function::ALL.len());
        seen.sort_by_key(|f| f.name());
        seen.dedup();
        assert_eq!(seen.len(), Function::ALL.len());
        for (functions, _) in ROWS {
            let set = functions[0].allowed_states();
            assert!(
                functions.iter().all(|f| f.allowed_states() == set),
                "{functions:?}"
            );
        }
        // Every C function of the standard's co-simulation set appears in the table.
        let table = markdown_table();
        for name in fmi2_sys::COSIMULATION_FUNCTIONS {
            assert!(table.contains(name), "{name}");
        }
    }

    #[test]
    fn the_books_state_table_is_up_to_date() {
        let page = include_str!("../../docs/src/fmi/layer.md");
        let section = modeldesc::markdown::section(page, TABLE_BEGIN, TABLE_END)
            .expect("docs/src/fmi/layer.md has the call-state markers");
        assert_eq!(
            section,
            markdown_table().trim(),
            "the call-state table of {TABLE_FILE} drifted: cargo xtask readme"
        );
    }
}
