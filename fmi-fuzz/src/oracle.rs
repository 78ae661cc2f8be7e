//! # THE ORACLE: the documented call-state table and life-cycle transitions
//!
//! This module is the one place where the fuzzer encodes what the FMU documents about call
//! sequences (the table of allowed states of docs/src/fmi/layer.md, which the generic FMI
//! layer). If the documented table changes, change [`allowed`], [`after`] and the
//! expectations of [`unsupported`] here and nowhere else.
//!
//! | Function | Allowed states |
//! |---|---|
//! | fmi2GetTypesPlatform, fmi2GetVersion | any time, no instance needed |
//! | fmi2Instantiate | creates an instance in inst |
//! | fmi2FreeInstance | every state |
//! | fmi2SetDebugLogging, fmi2Reset | inst, init, done, failed, cancel, term, err |
//! | fmi2Get/Set/FreeFMUstate, fmi2SerializedFMUstateSize, fmi2(De)SerializeFMUstate | inst, init, done, failed, cancel, term, err |
//! | fmi2SetupExperiment, fmi2EnterInitializationMode | inst |
//! | fmi2ExitInitializationMode | init |
//! | fmi2Terminate | done, failed |
//! | fmi2GetReal/Integer/Boolean/String, fmi2GetDirectionalDerivative | init, done, failed, cancel, term, err |
//! | fmi2SetReal/Integer/Boolean/String, fmi2SetRealInputDerivatives | inst, init, done |
//! | fmi2GetRealOutputDerivatives | done, failed, cancel, term, err |
//! | fmi2DoStep | done |
//! | fmi2CancelStep | never (no asynchronous doStep) |
//! | fmi2GetStatus, fmi2Get{Real,Integer,Boolean,String}Status | done, failed, cancel, term |
//!
//! Rules on top of the table:
//! - a call outside its states answers `fmi2Error` with a message and leaves the state
//!   unchanged;
//! - an optional function whose capability flag is false (`fmi2SetRealInputDerivatives`
//!   without `canInterpolateInputs`, `fmi2GetRealOutputDerivatives` with
//!   `maxOutputDerivativeOrder = 0`, `fmi2CancelStep` without `canRunAsynchronuously`, the
//!   FMU-state functions without `canGetAndSetFMUstate`, serialization without
//!   `canSerializeFMUstate`, `fmi2GetDirectionalDerivative` without
//!   `providesDirectionalDerivative`) answers `fmi2Error` with a message and leaves the state
//!   unchanged;
//! - any other `fmi2Error` moves the instance to `error`, `fmi2Fatal` to `fatal`;
//! - `fmi2SetFMUstate` restores the life-cycle state saved with the FMU state (the round-1
//!   FMU's documented semantics: "restores a state (also its life-cycle state)");
//!   `fmi2DeSerializeFMUstate` only creates an FMU state and changes nothing else;
//! - `fmi2DoStep` returning `fmi2Discard` moves to `stepFailed`.

use crate::fmu::Capabilities;
use serde::{Deserialize, Serialize};
use std::fmt;

/// A life-cycle state of a co-simulation instance (FMI 2.0.4 §4.2.4), as the fuzzer tracks it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
pub enum Life {
    /// `instantiated` (inst).
    Instantiated,
    /// `initializationMode` (init).
    InitializationMode,
    /// `stepComplete` (done).
    StepComplete,
    /// `stepFailed` (failed).
    StepFailed,
    /// `stepCanceled` (cancel).
    StepCanceled,
    /// `terminated` (term).
    Terminated,
    /// `error` (err).
    Error,
    /// `fatal`: only `fmi2FreeInstance`.
    Fatal,
}

impl Life {
    /// Every state.
    pub const ALL: [Life; 8] = [
        Life::Instantiated,
        Life::InitializationMode,
        Life::StepComplete,
        Life::StepFailed,
        Life::StepCanceled,
        Life::Terminated,
        Life::Error,
        Life::Fatal,
    ];

    /// The abbreviation of the table (inst, init, done, failed, cancel, term, err, fatal).
    pub fn short(self) -> &'static str {
        match self {
            Life::Instantiated => "inst",
            Life::InitializationMode => "init",
            Life::StepComplete => "done",
            Life::StepFailed => "failed",
            Life::StepCanceled => "cancel",
            Life::Terminated => "term",
            Life::Error => "err",
            Life::Fatal => "fatal",
        }
    }
}

impl fmt::Display for Life {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.short())
    }
}

/// The 34 FMI 2.0 common and co-simulation functions.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
#[allow(missing_docs)] // each variant is the FMI function of the same name
pub enum Func {
    GetTypesPlatform,
    GetVersion,
    SetDebugLogging,
    Instantiate,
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
    GetFMUstate,
    SetFMUstate,
    FreeFMUstate,
    SerializedFMUstateSize,
    SerializeFMUstate,
    DeSerializeFMUstate,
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

impl Func {
    /// Every function, in the order of `fmi2_sys::COSIMULATION_FUNCTIONS`.
    pub const ALL: [Func; 34] = [
        Func::GetTypesPlatform,
        Func::GetVersion,
        Func::SetDebugLogging,
        Func::Instantiate,
        Func::FreeInstance,
        Func::SetupExperiment,
        Func::EnterInitializationMode,
        Func::ExitInitializationMode,
        Func::Terminate,
        Func::Reset,
        Func::GetReal,
        Func::GetInteger,
        Func::GetBoolean,
        Func::GetString,
        Func::SetReal,
        Func::SetInteger,
        Func::SetBoolean,
        Func::SetString,
        Func::GetFMUstate,
        Func::SetFMUstate,
        Func::FreeFMUstate,
        Func::SerializedFMUstateSize,
        Func::SerializeFMUstate,
        Func::DeSerializeFMUstate,
        Func::GetDirectionalDerivative,
        Func::SetRealInputDerivatives,
        Func::GetRealOutputDerivatives,
        Func::DoStep,
        Func::CancelStep,
        Func::GetStatus,
        Func::GetRealStatus,
        Func::GetIntegerStatus,
        Func::GetBooleanStatus,
        Func::GetStringStatus,
    ];

    /// The C name.
    pub fn name(self) -> &'static str {
        fmi2_sys::COSIMULATION_FUNCTIONS[self as usize]
    }

    /// The function with C name `name`.
    pub fn from_name(name: &str) -> Option<Func> {
        Func::ALL.iter().copied().find(|f| f.name() == name)
    }

    /// Whether the function takes an `fmi2Component` argument.
    pub fn has_instance(self) -> bool {
        !matches!(
            self,
            Func::GetTypesPlatform | Func::GetVersion | Func::Instantiate
        )
    }

    /// Whether this is one of the six FMU-state functions.
    pub fn is_state_function(self) -> bool {
        matches!(
            self,
            Func::GetFMUstate
                | Func::SetFMUstate
                | Func::FreeFMUstate
                | Func::SerializedFMUstateSize
                | Func::SerializeFMUstate
                | Func::DeSerializeFMUstate
        )
    }
}

impl fmt::Display for Func {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// Whether `f` may be called in state `s` (the table above). The instance-less functions are
/// allowed at any time.
pub fn allowed(f: Func, s: Life) -> bool {
    use Life::*;
    const ALIVE: &[Life] = &[
        Instantiated,
        InitializationMode,
        StepComplete,
        StepFailed,
        StepCanceled,
        Terminated,
        Error,
    ];
    let states: &[Life] = match f {
        Func::GetTypesPlatform | Func::GetVersion | Func::Instantiate | Func::FreeInstance => {
            &Life::ALL
        }
        Func::SetDebugLogging | Func::Reset => ALIVE,
        Func::GetFMUstate
        | Func::SetFMUstate
        | Func::FreeFMUstate
        | Func::SerializedFMUstateSize
        | Func::SerializeFMUstate
        | Func::DeSerializeFMUstate => ALIVE,
        Func::SetupExperiment | Func::EnterInitializationMode => &[Instantiated],
        Func::ExitInitializationMode => &[InitializationMode],
        Func::Terminate => &[StepComplete, StepFailed],
        Func::GetReal
        | Func::GetInteger
        | Func::GetBoolean
        | Func::GetString
        | Func::GetDirectionalDerivative => &[
            InitializationMode,
            StepComplete,
            StepFailed,
            StepCanceled,
            Terminated,
            Error,
        ],
        Func::SetReal
        | Func::SetInteger
        | Func::SetBoolean
        | Func::SetString
        | Func::SetRealInputDerivatives => &[Instantiated, InitializationMode, StepComplete],
        Func::GetRealOutputDerivatives => {
            &[StepComplete, StepFailed, StepCanceled, Terminated, Error]
        }
        Func::DoStep => &[StepComplete],
        Func::CancelStep => &[],
        Func::GetStatus
        | Func::GetRealStatus
        | Func::GetIntegerStatus
        | Func::GetBooleanStatus
        | Func::GetStringStatus => &[StepComplete, StepFailed, StepCanceled, Terminated],
    };
    states.contains(&s)
}

/// Whether `f` is an optional function this FMU declares it does not provide: such a call must
/// answer `fmi2Error` (with a message) and leave the state unchanged.
pub fn unsupported(f: Func, caps: &Capabilities) -> bool {
    match f {
        Func::SetRealInputDerivatives => !caps.interpolate_inputs,
        Func::GetRealOutputDerivatives => caps.max_output_derivative_order == 0,
        Func::CancelStep => !caps.run_asynchronously,
        Func::GetFMUstate | Func::SetFMUstate | Func::FreeFMUstate => !caps.get_and_set_state,
        Func::SerializedFMUstateSize | Func::SerializeFMUstate | Func::DeSerializeFMUstate => {
            !(caps.get_and_set_state && caps.serialize_state)
        }
        Func::GetDirectionalDerivative => !caps.directional_derivative,
        _ => false,
    }
}

/// FMI status codes (`fmi2Status`), as the fuzzer compares them.
pub mod status {
    /// `fmi2OK`.
    pub const OK: u32 = fmi2_sys::fmi2OK;
    /// `fmi2Warning`.
    pub const WARNING: u32 = fmi2_sys::fmi2Warning;
    /// `fmi2Discard`.
    pub const DISCARD: u32 = fmi2_sys::fmi2Discard;
    /// `fmi2Error`.
    pub const ERROR: u32 = fmi2_sys::fmi2Error;
    /// `fmi2Fatal`.
    pub const FATAL: u32 = fmi2_sys::fmi2Fatal;
    /// `fmi2Pending`.
    pub const PENDING: u32 = fmi2_sys::fmi2Pending;

    /// The C name of a status code.
    pub fn name(s: u32) -> &'static str {
        match s {
            OK => "fmi2OK",
            WARNING => "fmi2Warning",
            DISCARD => "fmi2Discard",
            ERROR => "fmi2Error",
            FATAL => "fmi2Fatal",
            PENDING => "fmi2Pending",
            _ => "out-of-range status",
        }
    }

    /// `fmi2OK` or `fmi2Warning`: the call did what it was asked.
    pub fn succeeded(s: u32) -> bool {
        s == OK || s == WARNING
    }
}

/// The state after a *legal, supported* call of `f` from `before` that answered `status`
/// (`None` when the result cannot be known from the status alone, e.g. a restore, which
/// the caller resolves from the saved state).
pub fn after(f: Func, before: Life, status: u32) -> Option<Life> {
    use status::*;
    match status {
        FATAL => return Some(Life::Fatal),
        ERROR => return Some(Life::Error),
        OK | WARNING | DISCARD | PENDING => {}
        _ => return Some(before),
    }
    let success = status::succeeded(status);
    Some(match f {
        Func::EnterInitializationMode if success => Life::InitializationMode,
        Func::ExitInitializationMode if success => Life::StepComplete,
        Func::Terminate if success => Life::Terminated,
        Func::Reset if success => Life::Instantiated,
        Func::DoStep if status == DISCARD => Life::StepFailed,
        Func::SetFMUstate if success => return None,
        _ => before,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The table of docs/src/fmi/layer.md, as text: an encoding independent of the
    /// `match` in [`allowed`].
    const TABLE: &str = "
fmi2GetTypesPlatform fmi2GetVersion | inst init done failed cancel term err fatal
fmi2Instantiate | inst init done failed cancel term err fatal
fmi2FreeInstance | inst init done failed cancel term err fatal
fmi2SetDebugLogging fmi2Reset | inst init done failed cancel term err
fmi2GetFMUstate fmi2SetFMUstate fmi2FreeFMUstate fmi2SerializedFMUstateSize fmi2SerializeFMUstate fmi2DeSerializeFMUstate | inst init done failed cancel term err
fmi2SetupExperiment fmi2EnterInitializationMode | inst
fmi2ExitInitializationMode | init
fmi2Terminate | done failed
fmi2GetReal fmi2GetInteger fmi2GetBoolean fmi2GetString fmi2GetDirectionalDerivative | init done failed cancel term err
fmi2SetReal fmi2SetInteger fmi2SetBoolean fmi2SetString fmi2SetRealInputDerivatives | inst init done
fmi2GetRealOutputDerivatives | done failed cancel term err
fmi2DoStep | done
fmi2CancelStep |
fmi2GetStatus fmi2GetRealStatus fmi2GetIntegerStatus fmi2GetBooleanStatus fmi2GetStringStatus | done failed cancel term
";

    #[test]
    fn allowed_matches_the_documented_table_row_by_row() {
        let mut covered = std::collections::BTreeSet::new();
        for line in TABLE.lines().filter(|l| !l.trim().is_empty()) {
            let (funcs, states) = line.split_once('|').unwrap();
            let states: Vec<&str> = states.split_whitespace().collect();
            for name in funcs.split_whitespace() {
                let f = Func::from_name(name).unwrap_or_else(|| panic!("{name}"));
                assert!(covered.insert(f), "{name} twice");
                for s in Life::ALL {
                    assert_eq!(allowed(f, s), states.contains(&s.short()), "{name} in {s}");
                }
            }
        }
        assert_eq!(covered.len(), 34, "every function has a row");
    }

    #[test]
    fn names_follow_the_header_order() {
        for (i, f) in Func::ALL.iter().enumerate() {
            assert_eq!(*f as usize, i);
            assert_eq!(Func::from_name(f.name()), Some(*f));
        }
        assert_eq!(Func::DoStep.name(), "fmi2DoStep");
        assert_eq!(Func::GetFMUstate.name(), "fmi2GetFMUstate");
    }

    #[test]
    fn transitions_of_the_main_sequence() {
        use status::*;
        let s = Life::Instantiated;
        assert_eq!(after(Func::SetupExperiment, s, OK), Some(s));
        assert_eq!(
            after(Func::EnterInitializationMode, s, OK),
            Some(Life::InitializationMode)
        );
        assert_eq!(
            after(
                Func::ExitInitializationMode,
                Life::InitializationMode,
                WARNING
            ),
            Some(Life::StepComplete)
        );
        assert_eq!(
            after(Func::DoStep, Life::StepComplete, DISCARD),
            Some(Life::StepFailed)
        );
        assert_eq!(
            after(Func::DoStep, Life::StepComplete, ERROR),
            Some(Life::Error)
        );
        assert_eq!(
            after(Func::Reset, Life::Error, OK),
            Some(Life::Instantiated)
        );
        assert_eq!(
            after(Func::GetStatus, Life::Terminated, DISCARD),
            Some(Life::Terminated)
        );
        assert_eq!(after(Func::SetFMUstate, Life::Error, OK), None);
        assert_eq!(
            after(Func::DeSerializeFMUstate, Life::Error, OK),
            Some(Life::Error)
        );
        assert_eq!(after(Func::GetReal, Life::Error, FATAL), Some(Life::Fatal));
    }

    #[test]
    fn capability_flags_decide_the_optional_functions() {
        let none = Capabilities {
            get_and_set_state: false,
            serialize_state: false,
            directional_derivative: false,
            interpolate_inputs: false,
            max_output_derivative_order: 0,
            run_asynchronously: false,
            no_memory_management: false,
            only_one_instance: false,
            model_exchange: false,
        };
        let all = Capabilities {
            get_and_set_state: true,
            serialize_state: true,
            directional_derivative: true,
            interpolate_inputs: true,
            max_output_derivative_order: 1,
            run_asynchronously: true,
            ..none
        };
        for f in Func::ALL {
            let optional = f.is_state_function()
                || matches!(
                    f,
                    Func::SetRealInputDerivatives
                        | Func::GetRealOutputDerivatives
                        | Func::CancelStep
                        | Func::GetDirectionalDerivative
                );
            assert_eq!(unsupported(f, &none), optional, "{f}");
            assert!(!unsupported(f, &all), "{f}");
        }
        // Serialization needs both flags.
        let get_set_only = Capabilities {
            get_and_set_state: true,
            ..none
        };
        assert!(!unsupported(Func::GetFMUstate, &get_set_only));
        assert!(unsupported(Func::SerializeFMUstate, &get_set_only));
    }
}
