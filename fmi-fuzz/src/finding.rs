//! Invariant violations ("findings"): what was violated, by which function, and where.

use serde::{Deserialize, Serialize};
use std::fmt;

/// The invariants the executor checks on every call, by their stable names (used in reports,
/// replay-file names and expectation files).
pub mod invariant {
    /// The process died while an FMU function ran (signal or abort).
    pub const CRASH: &str = "crash";
    /// An FMU function did not return within the watchdog time.
    pub const HANG: &str = "hang";
    /// A call answered `fmi2Fatal` (a panic inside the FMU).
    pub const FATAL: &str = "fatal";
    /// A status outside `fmi2OK..=fmi2Pending`.
    pub const STATUS_OUT_OF_RANGE: &str = "status-out-of-range";
    /// A status other than `fmi2OK` without a message from that instance during the call.
    pub const LOG_MISSING: &str = "log-missing";
    /// A call illegal in the tracked state did not answer `fmi2Error`.
    pub const ILLEGAL_CALL_STATUS: &str = "illegal-call-status";
    /// An optional function whose capability flag is false did not answer `fmi2Error`.
    pub const UNSUPPORTED_CALL_STATUS: &str = "unsupported-call-status";
    /// A Real output (`fmi2GetReal`, `fmi2GetDirectionalDerivative`, `fmi2GetRealStatus`,
    /// a re-entrant `fmi2GetReal`) was NaN or infinite.
    pub const NON_FINITE_OUTPUT: &str = "non-finite-output";
    /// A successful call left an output unwritten or wrote an impossible value (a Boolean
    /// other than 0/1, a NULL string, a status out of range, a size never written).
    pub const INVALID_OUTPUT: &str = "invalid-output";
    /// The FMU wrote past the length the host declared for an output buffer.
    pub const BUFFER_OVERRUN: &str = "buffer-overrun";
    /// `fmi2SerializeFMUstate` succeeded with a buffer smaller than the size the FMU reported.
    pub const SMALL_BUFFER_ACCEPTED: &str = "small-buffer-accepted";
    /// A stale (freed), foreign or NULL FMU state was accepted.
    pub const INVALID_STATE_ACCEPTED: &str = "invalid-state-accepted";
    /// `fmi2Instantiate` returned an instance for invalid arguments (NULL/empty/blank name,
    /// wrong or NULL GUID, unsupported `fmuType`, NULL callbacks).
    pub const INVALID_INSTANTIATION_ACCEPTED: &str = "invalid-instantiation-accepted";
    /// `fmi2Instantiate` returned NULL for valid arguments.
    pub const VALID_INSTANTIATION_REFUSED: &str = "valid-instantiation-refused";
    /// `fmi2DoStep` past a defined stop time succeeded.
    pub const STEP_PAST_STOP_ACCEPTED: &str = "step-past-stop-accepted";
    /// A call with a NULL `fmi2Component` did not answer `fmi2Error`.
    pub const NULL_INSTANCE_STATUS: &str = "null-instance-status";
    /// `fmi2Pending` from an FMU that cannot run asynchronously.
    pub const UNEXPECTED_PENDING: &str = "unexpected-pending";
    /// `fmi2GetDirectionalDerivative` with `dvKnown == dvUnknown` gave another result than
    /// with separate buffers.
    pub const ALIAS_MISMATCH: &str = "alias-mismatch";
    /// `fmi2GetVersion` / `fmi2GetTypesPlatform` returned something other than "2.0" /
    /// "default".
    pub const IDENTITY: &str = "identity";
    /// The run never reached what a meaningful fuzz run must reach (e.g. `stepComplete`).
    pub const COVERAGE: &str = "coverage";
}

/// One violation.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Finding {
    /// The invariant's name ([`invariant`], or `memcheck-<kind>` from valgrind).
    pub invariant: String,
    /// The FMI function (C name) the violation is attributed to.
    pub function: String,
    /// What was observed.
    pub detail: String,
    /// Index of the call in its sequence, when known.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub index: Option<u64>,
}

/// Whether a finding means the FMU has used memory it does not own (a stale or foreign FMU
/// state accepted, a write past a buffer): the process state is undefined from then on, so the
/// sequence ends there and later findings would not be trustworthy.
pub fn taints(f: &Finding) -> bool {
    f.invariant == invariant::BUFFER_OVERRUN
        || (f.invariant == invariant::INVALID_STATE_ACCEPTED
            && !f.detail.starts_with("a NULL FMU state"))
}

impl Finding {
    /// A finding of `invariant` in `function`.
    pub fn new(invariant: &str, function: &str, detail: impl Into<String>) -> Self {
        Self {
            invariant: invariant.to_owned(),
            function: function.to_owned(),
            detail: detail.into(),
            index: None,
        }
    }

    /// `invariant/function`: findings with the same key are the same defect for the
    /// expectation file and for deduplication.
    pub fn key(&self) -> String {
        format!("{}/{}", self.invariant, self.function)
    }
}

impl fmt::Display for Finding {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "[{}] {}: {}", self.invariant, self.function, self.detail)?;
        if let Some(i) = self.index {
            write!(f, " (call #{i})")?;
        }
        Ok(())
    }
}
