//! The per-call status checks and life-cycle transitions, as pure functions of what was
//! observed (unit-testable without an FMU). The table they consult is [`crate::oracle`].

use crate::finding::{Finding, invariant as inv};
use crate::oracle::{self, Func, Life, status as st};

/// What the executor knows about one call when its status comes back.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StatusContext {
    /// The function.
    pub func: Func,
    /// The call passed a NULL `fmi2Component`.
    pub null_instance: bool,
    /// The tracked state before the call (`None`: unknown since an earlier violation).
    pub life: Option<Life>,
    /// The function is optional and its capability flag is false.
    pub unsupported: bool,
    /// A message is required if the status is not `fmi2OK` (the instance has a logger and
    /// the host has not switched logging off).
    pub log_required: bool,
    /// At least one message arrived from the instance during the call (outside re-entrant
    /// calls).
    pub logged: bool,
    /// `canRunAsynchronuously`.
    pub asynchronous: bool,
}

impl StatusContext {
    /// Whether the call is illegal in the tracked state.
    pub fn illegal(&self) -> bool {
        self.life.is_some_and(|l| !oracle::allowed(self.func, l))
    }
}

/// The status invariants: range, no `fmi2Fatal`, NULL instance → `fmi2Error`, illegal or
/// unsupported call → `fmi2Error`, non-OK → a message, no `fmi2Pending` without asynchrony.
pub fn check_status(ctx: &StatusContext, status: u32) -> Vec<Finding> {
    let name = ctx.func.name();
    let mut out = Vec::new();
    if status > st::PENDING {
        out.push(Finding::new(
            inv::STATUS_OUT_OF_RANGE,
            name,
            format!("returned status {status}"),
        ));
        return out;
    }
    if status == st::FATAL {
        out.push(Finding::new(inv::FATAL, name, "returned fmi2Fatal"));
    }
    if ctx.null_instance {
        if status != st::ERROR {
            out.push(Finding::new(
                inv::NULL_INSTANCE_STATUS,
                name,
                format!("NULL fmi2Component answered {}", st::name(status)),
            ));
        }
        return out;
    }
    if let Some(life) = ctx.life
        && ctx.illegal()
        && status != st::ERROR
        && status != st::FATAL
    {
        out.push(Finding::new(
            inv::ILLEGAL_CALL_STATUS,
            name,
            format!(
                "illegal in state {life} but answered {} (documented: fmi2Error)",
                st::name(status)
            ),
        ));
    } else if ctx.unsupported && status != st::ERROR && status != st::FATAL {
        out.push(Finding::new(
            inv::UNSUPPORTED_CALL_STATUS,
            name,
            format!(
                "capability flag false but answered {} (documented: fmi2Error)",
                st::name(status)
            ),
        ));
    }
    if status == st::PENDING && !(ctx.asynchronous && ctx.func == Func::DoStep) {
        out.push(Finding::new(
            inv::UNEXPECTED_PENDING,
            name,
            "fmi2Pending from an FMU that does not run asynchronously",
        ));
    }
    if status != st::OK && ctx.log_required && !ctx.logged {
        out.push(Finding::new(
            inv::LOG_MISSING,
            name,
            format!("answered {} without logging a message", st::name(status)),
        ));
    }
    out
}

/// The tracked state after a call.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Transition {
    /// The state is known.
    Known(Life),
    /// A successful `fmi2SetFMUstate`: the state saved with the FMU state.
    Restore,
    /// Unknown (after a violation): no state-dependent check until a reset or restore.
    Unknown,
}

/// The transition for `status` of `ctx.func` from `ctx.life` ([`crate::oracle`] rules).
pub fn transition(ctx: &StatusContext, status: u32) -> Transition {
    if status == st::FATAL {
        return Transition::Known(Life::Fatal);
    }
    let success = st::succeeded(status);
    let Some(life) = ctx.life else {
        return match ctx.func {
            Func::Reset if success => Transition::Known(Life::Instantiated),
            Func::SetFMUstate if success => Transition::Restore,
            _ => Transition::Unknown,
        };
    };
    if ctx.illegal() || ctx.unsupported {
        // Documented: fmi2Error and no change. Anything else already is a finding; what the
        // FMU did then is not known.
        return if status == st::ERROR {
            Transition::Known(life)
        } else {
            Transition::Unknown
        };
    }
    match oracle::after(ctx.func, life, status) {
        Some(next) => Transition::Known(next),
        None => Transition::Restore,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ctx(func: Func, life: Life) -> StatusContext {
        StatusContext {
            func,
            null_instance: false,
            life: Some(life),
            unsupported: false,
            log_required: true,
            logged: true,
            asynchronous: false,
        }
    }

    fn invariants(f: &[Finding]) -> Vec<&str> {
        f.iter().map(|f| f.invariant.as_str()).collect()
    }

    #[test]
    fn an_illegal_call_answered_ok_is_a_finding_and_error_is_not() {
        let c = ctx(Func::DoStep, Life::Instantiated);
        assert_eq!(
            invariants(&check_status(&c, st::OK)),
            [inv::ILLEGAL_CALL_STATUS]
        );
        assert!(check_status(&c, st::ERROR).is_empty());
        assert_eq!(
            transition(&c, st::ERROR),
            Transition::Known(Life::Instantiated)
        );
        assert_eq!(transition(&c, st::OK), Transition::Unknown);
        // Legal in stepComplete: an error there moves to `err`.
        let c = ctx(Func::DoStep, Life::StepComplete);
        assert!(check_status(&c, st::ERROR).is_empty());
        assert_eq!(transition(&c, st::ERROR), Transition::Known(Life::Error));
    }

    #[test]
    fn a_rejected_call_without_a_message_is_a_finding() {
        let mut c = ctx(Func::GetReal, Life::StepComplete);
        c.logged = false;
        assert_eq!(invariants(&check_status(&c, st::ERROR)), [inv::LOG_MISSING]);
        assert_eq!(
            invariants(&check_status(&c, st::DISCARD)),
            [inv::LOG_MISSING]
        );
        assert!(check_status(&c, st::OK).is_empty());
        c.log_required = false;
        assert!(check_status(&c, st::ERROR).is_empty());
    }

    #[test]
    fn fatal_pending_and_out_of_range_statuses_are_findings() {
        let c = ctx(Func::DoStep, Life::StepComplete);
        assert_eq!(invariants(&check_status(&c, st::FATAL)), [inv::FATAL]);
        assert_eq!(transition(&c, st::FATAL), Transition::Known(Life::Fatal));
        assert_eq!(
            invariants(&check_status(&c, st::PENDING)),
            [inv::UNEXPECTED_PENDING]
        );
        assert_eq!(
            invariants(&check_status(&c, 17)),
            [inv::STATUS_OUT_OF_RANGE]
        );
        let mut a = c;
        a.asynchronous = true;
        assert!(check_status(&a, st::PENDING).is_empty());
    }

    #[test]
    fn unsupported_calls_must_answer_error_and_keep_the_state() {
        let mut c = ctx(Func::SetRealInputDerivatives, Life::StepComplete);
        c.unsupported = true;
        assert_eq!(
            invariants(&check_status(&c, st::OK)),
            [inv::UNSUPPORTED_CALL_STATUS]
        );
        assert_eq!(
            transition(&c, st::ERROR),
            Transition::Known(Life::StepComplete)
        );
    }

    #[test]
    fn null_instances_need_error_but_no_message() {
        let mut c = ctx(Func::GetReal, Life::StepComplete);
        c.null_instance = true;
        c.logged = false;
        assert!(check_status(&c, st::ERROR).is_empty());
        assert_eq!(
            invariants(&check_status(&c, st::OK)),
            [inv::NULL_INSTANCE_STATUS]
        );
    }

    #[test]
    fn unknown_states_recover_through_reset_and_restore_only() {
        let mut c = ctx(Func::Reset, Life::Error);
        c.life = None;
        assert_eq!(
            transition(&c, st::OK),
            Transition::Known(Life::Instantiated)
        );
        c.func = Func::SetFMUstate;
        assert_eq!(transition(&c, st::OK), Transition::Restore);
        c.func = Func::DoStep;
        assert_eq!(transition(&c, st::OK), Transition::Unknown);
        // No state-dependent finding while unknown.
        assert!(check_status(&c, st::OK).is_empty());
    }
}
