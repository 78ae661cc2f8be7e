//! The checks the table decides for every value: settable in the life-cycle state, finite,
//! within the declared `[min, max]`, an item of its enumeration. Models use the same
//! functions to validate restored state payloads "like inputs".

use crate::state_machine::State;
use modeldesc::{Causality, Initial, ModelDescription, ScalarType, Variability, Variable};

/// A real for a message: the shortest round-trip decimal, in exponent form when very large or
/// small (`1e300`, not 301 digits).
pub fn show(x: f64) -> String {
    if x != 0.0 && x.is_finite() && !(1e-5..1e16).contains(&x.abs()) {
        format!("{x:e}")
    } else {
        format!("{x}")
    }
}

/// Whether `v` may be set in `state` (FMI 2.0.4 §4.2.4 for co-simulation):
///
/// - `instantiated`: variables with variability ≠ constant that are inputs or have
///   `initial` exact or approx;
/// - `initializationMode`: variables with variability ≠ constant that are inputs or have
///   `initial` exact;
/// - `stepComplete`: inputs and tunable parameters.
///
/// `Err` names the variable's role for the message.
#[inline]
pub fn settable(v: &Variable, state: State) -> Result<(), &'static str> {
    let input = v.causality == Causality::Input;
    let ok = match state {
        State::Instantiated => {
            v.variability != Variability::Constant
                && (input || matches!(v.initial, Some(Initial::Exact | Initial::Approx)))
        }
        State::InitializationMode => {
            v.variability != Variability::Constant && (input || v.initial == Some(Initial::Exact))
        }
        State::StepComplete => {
            input || (v.causality == Causality::Parameter && v.variability == Variability::Tunable)
        }
        _ => false,
    };
    if ok { Ok(()) } else { Err(v.role()) }
}

/// NaN and infinities, and values outside the declared `[min, max]`, are refused; the message
/// names the value and the variable and says it keeps its value.
#[inline]
pub fn check_real(v: &Variable, value: f64) -> Result<(), String> {
    if !value.is_finite() {
        return Err(format!(
            "value {} for {} (vr {}) is not finite; value unchanged",
            show(value),
            v.name,
            v.value_reference
        ));
    }
    check_bounds(v, value)
}

fn check_bounds(v: &Variable, value: f64) -> Result<(), String> {
    let min = v.min.unwrap_or(f64::NEG_INFINITY);
    let max = v.max.unwrap_or(f64::INFINITY);
    if (min..=max).contains(&value) {
        Ok(())
    } else {
        Err(format!(
            "value {} for {} (vr {}) is outside [{min}, {max}]; value unchanged",
            show(value),
            v.name,
            v.value_reference
        ))
    }
}

/// Integer and Enumeration values: declared bounds; for enumerations, an item value.
#[inline]
pub fn check_integer(md: &ModelDescription, v: &Variable, value: i32) -> Result<(), String> {
    check_bounds(v, f64::from(value))?;
    if v.kind == ScalarType::Enumeration {
        let items = v.declared_type.as_deref().and_then(|t| md.enumeration(t));
        if let Some(t) = items
            && t.item(value).is_none()
        {
            let values: Vec<String> = t
                .items
                .iter()
                .map(|i| format!("{} ({})", i.value, i.name))
                .collect();
            return Err(format!(
                "value {value} for {} (vr {}) is not an item of {}: {}; value unchanged",
                v.name,
                v.value_reference,
                t.name,
                values.join(", ")
            ));
        }
    }
    Ok(())
}
