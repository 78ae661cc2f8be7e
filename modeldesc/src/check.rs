//! The checks every description gets before it is written or exported.
//!
//! - identity: `modelIdentifier` is a C identifier (it names the binary and, for source FMUs,
//!   prefixes the functions), model name and version are non-empty;
//! - value references: unique over all types (stricter than FMI, which allows one numbering
//!   per base type: a getter of the wrong type can then name the variable), and dense enough
//!   for an O(1) lookup table (`max vr ≤ 16 n + 4096` for `n` variables);
//! - names: unique; with the structured convention, of the grammar of FMI 2.0.4 §2.2.9, and
//!   no name both a scalar and the prefix of another (`a` and `a.b`, `a` and `a[1]`);
//! - attributes, per the FMI 2.0.4 tables of §2.2.7: legal `causality` × `variability`,
//!   legal `initial` for it, `start` present exactly where required, `continuous` only for
//!   Real, units only on Real, bounds only on Real/Integer/Enumeration, finite and ordered
//!   bounds, a start inside them, units and declared types defined, enumeration starts and
//!   bounds that are item values;
//! - units, enumeration types and log categories: unique names; enumeration items with unique
//!   names and values;
//! - default experiment: finite, `startTime < stopTime`, `stepSize > 0`;
//! - capabilities: `canSerializeFMUstate` requires `canGetAndSetFMUstate`;
//! - `<ModelStructure>`: the outputs exactly, the initial unknowns exactly (outputs with
//!   `initial` approx/calculated, calculated parameters), in `ModelVariables` order; every
//!   dependency a known of the right kind (inputs for outputs; inputs and `initial="exact"`
//!   variables for initial unknowns), ascending and without repetition; `dependenciesKind`
//!   as long as `dependencies` and of the kinds FMI allows in each list.

use crate::description::{NamingConvention, Spec};
use crate::naming::parse_structured;
use crate::parts::{DependencyKind, Unknown};
use crate::variable::{Causality, Initial, ScalarType, Start, Variability, Variable};
use std::collections::{HashMap, HashSet};

/// Every problem of `spec`, one line each (empty: valid).
pub fn problems(spec: &Spec) -> Vec<String> {
    let mut p = Vec::new();
    identity(spec, &mut p);
    definitions(spec, &mut p);
    value_references(spec, &mut p);
    names(spec, &mut p);
    for v in &spec.variables {
        attributes(spec, v, &mut p);
    }
    capabilities(spec, &mut p);
    structure(spec, &mut p);
    p
}

fn is_c_identifier(s: &str) -> bool {
    let mut chars = s.chars();
    matches!(chars.next(), Some(c) if c == '_' || c.is_ascii_alphabetic())
        && chars.all(|c| c == '_' || c.is_ascii_alphanumeric())
}

fn identity(spec: &Spec, p: &mut Vec<String>) {
    let id = &spec.identity;
    if !is_c_identifier(&id.model_identifier) {
        p.push(format!(
            "modelIdentifier {:?} is not a C identifier",
            id.model_identifier
        ));
    }
    if id.model_name.trim().is_empty() {
        p.push("modelName is empty".into());
    }
    if id.version.trim().is_empty() {
        p.push("version is empty".into());
    }
    if let Some(e) = spec.default_experiment {
        let finite = e.start_time.is_finite() && e.stop_time.is_finite() && e.step_size.is_finite();
        if !finite || e.start_time >= e.stop_time || e.step_size <= 0.0 {
            p.push(format!(
                "DefaultExperiment startTime {} stopTime {} stepSize {}: needs finite values, \
                 startTime < stopTime and stepSize > 0",
                e.start_time, e.stop_time, e.step_size
            ));
        }
    }
}

fn duplicates<'a>(names: impl IntoIterator<Item = &'a str>) -> Vec<&'a str> {
    let mut seen = HashSet::new();
    let mut dup: Vec<&str> = names.into_iter().filter(|n| !seen.insert(*n)).collect();
    dup.dedup();
    dup
}

fn definitions(spec: &Spec, p: &mut Vec<String>) {
    for d in duplicates(spec.units.iter().map(|u| u.name.as_str())) {
        p.push(format!("unit {d:?} is defined twice"));
    }
    for u in &spec.units {
        if u.name.is_empty() {
            p.push("a unit has an empty name".into());
        }
        if !(u.factor.is_finite() && u.factor != 0.0 && u.offset.is_finite()) {
            p.push(format!(
                "unit {:?}: factor {} / offset {} must be finite, factor non-zero",
                u.name, u.factor, u.offset
            ));
        }
    }
    for d in duplicates(spec.enumerations.iter().map(|e| e.name.as_str())) {
        p.push(format!("type {d:?} is defined twice"));
    }
    for e in &spec.enumerations {
        if e.items.is_empty() {
            p.push(format!("enumeration type {:?} has no items", e.name));
        }
        for d in duplicates(e.items.iter().map(|i| i.name.as_str())) {
            p.push(format!(
                "enumeration type {:?}: item name {d:?} twice",
                e.name
            ));
        }
        let mut values = HashSet::new();
        for i in &e.items {
            if !values.insert(i.value) {
                p.push(format!(
                    "enumeration type {:?}: item value {} twice",
                    e.name, i.value
                ));
            }
            if i.name.is_empty() {
                p.push(format!(
                    "enumeration type {:?}: an item has no name",
                    e.name
                ));
            }
        }
    }
    for d in duplicates(spec.log_categories.iter().map(|c| c.name.as_str())) {
        p.push(format!("log category {d:?} is defined twice"));
    }
    if spec.log_categories.iter().any(|c| c.name.is_empty()) {
        p.push("a log category has an empty name".into());
    }
}

fn value_references(spec: &Spec, p: &mut Vec<String>) {
    let mut seen: HashMap<u32, &str> = HashMap::new();
    for v in &spec.variables {
        if let Some(first) = seen.insert(v.value_reference, &v.name) {
            p.push(format!(
                "value reference {} is used by {first:?} and {:?}",
                v.value_reference, v.name
            ));
        }
    }
    let n = spec.variables.len() as u64;
    if let Some(max) = spec.variables.iter().map(|v| v.value_reference).max()
        && u64::from(max) > 16 * n + 4096
    {
        p.push(format!(
            "value references too sparse for a lookup table: largest {max} for {n} variables \
             (at most 16 n + 4096)"
        ));
    }
}

fn names(spec: &Spec, p: &mut Vec<String>) {
    for d in duplicates(spec.variables.iter().map(|v| v.name.as_str())) {
        p.push(format!("variable name {d:?} is used twice"));
    }
    if spec.naming != NamingConvention::Structured {
        for v in spec.variables.iter().filter(|v| v.name.is_empty()) {
            p.push(format!(
                "variable with vr {} has an empty name",
                v.value_reference
            ));
        }
        return;
    }
    for v in &spec.variables {
        if let Err(e) = parse_structured(&v.name) {
            p.push(format!(
                "variable {:?}: not a structured name ({e})",
                v.name
            ));
        }
    }
    // `a` and `a.b` (or `a[1]`) cannot both be variables under the structured convention.
    let all: HashSet<&str> = spec.variables.iter().map(|v| v.name.as_str()).collect();
    for v in &spec.variables {
        let mut prefix = String::new();
        for (i, c) in v.name.char_indices() {
            if (c == '.' || c == '[') && i > 0 {
                prefix.clear();
                prefix.push_str(&v.name[..i]);
                if all.contains(prefix.as_str()) {
                    p.push(format!(
                        "variable {prefix:?} is also the prefix of {:?}",
                        v.name
                    ));
                }
            }
        }
    }
}

/// The FMI 2.0.4 §2.2.7 table: whether causality × variability is a legal pair.
pub fn legal_combination(c: Causality, v: Variability) -> bool {
    use Causality as C;
    use Variability as V;
    match v {
        V::Constant => matches!(c, C::Output | C::Local),
        V::Fixed | V::Tunable => matches!(c, C::Parameter | C::CalculatedParameter | C::Local),
        V::Discrete => matches!(c, C::Input | C::Output | C::Local),
        V::Continuous => matches!(c, C::Input | C::Output | C::Local | C::Independent),
    }
}

/// The `initial` values FMI 2.0.4 §2.2.7 allows for a (legal) causality × variability;
/// empty: the attribute must be absent.
pub fn allowed_initial(c: Causality, v: Variability) -> &'static [Initial] {
    use Causality as C;
    use Initial as I;
    use Variability as V;
    match (c, v) {
        (C::Input | C::Independent, _) => &[],
        (_, V::Constant) => &[I::Exact],
        (C::Parameter, _) => &[I::Exact],
        (C::CalculatedParameter, _) => &[I::Calculated, I::Approx],
        (C::Local, V::Fixed | V::Tunable) => &[I::Calculated, I::Approx],
        (C::Output | C::Local, _) => &[I::Calculated, I::Exact, I::Approx],
    }
}

fn attributes(spec: &Spec, v: &Variable, p: &mut Vec<String>) {
    let name = &v.name;
    let mut bad = |what: String| p.push(format!("variable {name:?}: {what}"));
    if !legal_combination(v.causality, v.variability) {
        bad(format!(
            "causality {} with variability {} is not allowed (FMI 2.0.4 §2.2.7)",
            v.causality.as_str(),
            v.variability.as_str()
        ));
        return;
    }
    if v.variability == Variability::Continuous && v.kind != ScalarType::Real {
        bad(format!("a {} variable cannot be continuous", v.kind));
    }
    let allowed = allowed_initial(v.causality, v.variability);
    match v.initial {
        None if !allowed.is_empty() => {
            // FMI has a default, but writing it keeps the XML explicit.
            bad(format!(
                "initial must be given (one of {})",
                allowed
                    .iter()
                    .map(|i| i.as_str())
                    .collect::<Vec<_>>()
                    .join(", ")
            ));
        }
        Some(i) if !allowed.contains(&i) => bad(format!(
            "initial {} is not allowed for a {} {} variable",
            i.as_str(),
            v.variability.as_str(),
            v.causality.as_str()
        )),
        _ => {}
    }
    let needs_start = matches!(v.causality, Causality::Input | Causality::Parameter)
        || matches!(v.initial, Some(Initial::Exact | Initial::Approx));
    let forbids_start =
        v.causality == Causality::Independent || v.initial == Some(Initial::Calculated);
    match &v.start {
        None if needs_start => bad("a start value is required".into()),
        Some(_) if forbids_start => bad("a start value is not allowed".into()),
        _ => {}
    }
    if let Some(s) = &v.start
        && s.scalar_type() != v.kind
    {
        bad(format!(
            "start of type {} on a {} variable",
            s.scalar_type(),
            v.kind
        ));
    }
    if v.unit.is_some() && v.kind != ScalarType::Real {
        bad(format!("a {} variable has no unit", v.kind));
    }
    if let Some(u) = &v.unit
        && !spec.units.iter().any(|d| &d.name == u)
    {
        bad(format!("unit {u:?} is not defined in UnitDefinitions"));
    }
    let numeric = matches!(
        v.kind,
        ScalarType::Real | ScalarType::Integer | ScalarType::Enumeration
    );
    if !numeric && (v.min.is_some() || v.max.is_some()) {
        bad(format!("a {} variable has no min/max", v.kind));
    }
    for (what, b) in [("min", v.min), ("max", v.max)] {
        if let Some(b) = b {
            if !b.is_finite() {
                bad(format!("{what} {b} is not finite"));
            } else if v.kind != ScalarType::Real
                && (b.fract() != 0.0 || b < f64::from(i32::MIN) || b > f64::from(i32::MAX))
            {
                bad(format!("{what} {b} is not an fmi2Integer"));
            }
        }
    }
    if let (Some(lo), Some(hi)) = (v.min, v.max)
        && lo > hi
    {
        bad(format!("min {lo} > max {hi}"));
    }
    if let Some(s) = v.start.as_ref().and_then(Start::as_number) {
        if !s.is_finite() {
            bad(format!("start {s} is not finite"));
        }
        if v.min.is_some_and(|m| s < m) || v.max.is_some_and(|m| s > m) {
            bad(format!("start {s} is outside [min, max]"));
        }
    }
    match (&v.declared_type, v.kind) {
        (None, ScalarType::Enumeration) => bad("an Enumeration needs a declaredType".into()),
        (Some(t), ScalarType::Enumeration) => match spec.enumerations.iter().find(|e| &e.name == t)
        {
            None => bad(format!("declaredType {t:?} is not defined")),
            Some(e) => {
                let values = v.start.as_ref().and_then(Start::as_number).into_iter();
                for x in values.chain(v.min).chain(v.max) {
                    if !e.items.iter().any(|i| f64::from(i.value) == x) {
                        bad(format!("{x} is not an item value of {t:?}"));
                    }
                }
            }
        },
        (Some(t), _) => bad(format!(
            "declaredType {t:?}: only Enumeration types are supported"
        )),
        (None, _) => {}
    }
}

fn capabilities(spec: &Spec, p: &mut Vec<String>) {
    let c = &spec.capabilities;
    if c.can_serialize_fmu_state && !c.can_get_and_set_fmu_state {
        p.push("canSerializeFMUstate requires canGetAndSetFMUstate".into());
    }
}

fn structure(spec: &Spec, p: &mut Vec<String>) {
    let position: HashMap<u32, usize> = spec
        .variables
        .iter()
        .enumerate()
        .map(|(i, v)| (v.value_reference, i))
        .collect();
    let expected = |keep: &dyn Fn(&Variable) -> bool| -> Vec<u32> {
        spec.variables
            .iter()
            .filter(|v| keep(v))
            .map(|v| v.value_reference)
            .collect()
    };
    let s = &spec.structure;
    let outputs = expected(&|v| v.causality == Causality::Output);
    if s.outputs.iter().map(|u| u.vr).collect::<Vec<_>>() != outputs {
        p.push(
            "ModelStructure/Outputs must list every output once, in ModelVariables order".into(),
        );
    }
    let initial = expected(&|v| match v.causality {
        Causality::Output => v.initial != Some(Initial::Exact),
        Causality::CalculatedParameter => true,
        _ => false,
    });
    if s.initial_unknowns.iter().map(|u| u.vr).collect::<Vec<_>>() != initial {
        p.push(
            "ModelStructure/InitialUnknowns must list the outputs with initial approx or \
             calculated and every calculated parameter, once each, in ModelVariables order"
                .into(),
        );
    }
    let unknowns = |list: &[Unknown],
                    element: &str,
                    known: &dyn Fn(&Variable) -> bool,
                    kinds_allowed: &[DependencyKind],
                    p: &mut Vec<String>| {
        for u in list {
            let Some(&ui) = position.get(&u.vr) else {
                p.push(format!("{element}: unknown vr {} is not a variable", u.vr));
                continue;
            };
            let name = &spec.variables[ui].name;
            let deps = u.dependencies.as_deref().unwrap_or(&[]);
            let mut last = None;
            for &d in deps {
                match position.get(&d) {
                    None => p.push(format!(
                        "{element}: {name} depends on vr {d}, not a variable"
                    )),
                    Some(&di) => {
                        if !known(&spec.variables[di]) {
                            p.push(format!(
                                "{element}: {name} cannot depend on {} ({})",
                                spec.variables[di].name,
                                spec.variables[di].role()
                            ));
                        }
                        if last.is_some_and(|l| l >= di) {
                            p.push(format!(
                                "{element}: dependencies of {name} are not strictly ascending"
                            ));
                        }
                        last = Some(di);
                    }
                }
            }
            if let Some(kinds) = &u.kinds {
                if u.dependencies.is_none() || kinds.len() != deps.len() {
                    p.push(format!(
                        "{element}: {name} has {} dependenciesKind for {} dependencies",
                        kinds.len(),
                        deps.len()
                    ));
                }
                for k in kinds {
                    if !kinds_allowed.contains(k) {
                        p.push(format!(
                            "{element}: dependenciesKind {} is not allowed here",
                            k.as_str()
                        ));
                    }
                }
            }
        }
    };
    use DependencyKind as K;
    unknowns(
        &s.outputs,
        "Outputs",
        &|k| k.causality == Causality::Input,
        &[K::Dependent, K::Constant, K::Fixed, K::Tunable, K::Discrete],
        p,
    );
    unknowns(
        &s.initial_unknowns,
        "InitialUnknowns",
        &|k| k.causality == Causality::Input || k.initial == Some(Initial::Exact),
        &[K::Dependent, K::Constant],
        p,
    );
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn combination_table_matches_the_standard() {
        use Causality as C;
        use Variability as V;
        // FMI 2.0.4 §2.2.7, table of causality (columns) × variability (rows): the eleven
        // legal cells, typed in from the standard.
        let legal = [
            (C::Output, V::Constant),
            (C::Local, V::Constant),
            (C::Parameter, V::Fixed),
            (C::CalculatedParameter, V::Fixed),
            (C::Local, V::Fixed),
            (C::Parameter, V::Tunable),
            (C::CalculatedParameter, V::Tunable),
            (C::Local, V::Tunable),
            (C::Input, V::Discrete),
            (C::Output, V::Discrete),
            (C::Local, V::Discrete),
            (C::Input, V::Continuous),
            (C::Output, V::Continuous),
            (C::Local, V::Continuous),
            (C::Independent, V::Continuous),
        ];
        let all_c = [
            C::Parameter,
            C::CalculatedParameter,
            C::Input,
            C::Output,
            C::Local,
            C::Independent,
        ];
        let all_v = [
            V::Constant,
            V::Fixed,
            V::Tunable,
            V::Discrete,
            V::Continuous,
        ];
        for c in all_c {
            for v in all_v {
                assert_eq!(
                    legal_combination(c, v),
                    legal.contains(&(c, v)),
                    "{c:?} {v:?}"
                );
            }
        }
        assert_eq!(allowed_initial(C::Input, V::Continuous), &[]);
        assert_eq!(allowed_initial(C::Parameter, V::Tunable), &[Initial::Exact]);
        assert!(allowed_initial(C::Output, V::Continuous).contains(&Initial::Approx));
    }
}
