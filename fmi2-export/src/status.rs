//! The status lattice `fmi2OK < fmi2Warning < fmi2Discard < fmi2Error < fmi2Fatal`: a call's
//! status is the worst of what happened during it.

use fmi2_sys::{fmi2Discard, fmi2Error, fmi2Fatal, fmi2OK, fmi2Status, fmi2Warning};
use std::fmt;

/// The outcome of one FMI call, ordered from best to worst (`fmi2Pending` never occurs: this
/// layer runs every step synchronously).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Status {
    /// `fmi2OK`.
    Ok,
    /// `fmi2Warning`: done, with something the master should know (logged).
    Warning,
    /// `fmi2Discard`: the step was not completed (`stepFailed`).
    Discard,
    /// `fmi2Error`: the call failed; the instance is in `error` unless the call was an illegal
    /// call sequence or an unsupported optional function.
    Error,
    /// `fmi2Fatal`: the instance is unusable (an internal panic); only free it.
    Fatal,
}

impl Status {
    /// The C value.
    pub fn to_fmi2(self) -> fmi2Status {
        match self {
            Self::Ok => fmi2OK,
            Self::Warning => fmi2Warning,
            Self::Discard => fmi2Discard,
            Self::Error => fmi2Error,
            Self::Fatal => fmi2Fatal,
        }
    }

    /// The C enumerator's name.
    pub fn name(self) -> &'static str {
        match self {
            Self::Ok => "fmi2OK",
            Self::Warning => "fmi2Warning",
            Self::Discard => "fmi2Discard",
            Self::Error => "fmi2Error",
            Self::Fatal => "fmi2Fatal",
        }
    }

    /// Whether the call did what was asked (`fmi2OK` or `fmi2Warning`).
    pub fn is_success(self) -> bool {
        self <= Self::Warning
    }
}

impl fmt::Display for Status {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn order_and_c_values_follow_the_header() {
        // fmi2FunctionTypes.h numbers fmi2OK .. fmi2Fatal 0 .. 4, from best to worst.
        let all = [
            Status::Ok,
            Status::Warning,
            Status::Discard,
            Status::Error,
            Status::Fatal,
        ];
        for (k, s) in all.into_iter().enumerate() {
            assert_eq!(s.to_fmi2(), k as fmi2Status, "{s}");
        }
        assert!(all.windows(2).all(|w| w[0] < w[1]));
        assert_eq!(Status::Warning.max(Status::Error), Status::Error);
        assert!(Status::Warning.is_success() && !Status::Discard.is_success());
    }
}
