//! Key paths into a scenario's TOML table: `a.b.c` or `a.b.c[i]` (element `i`, from 1), the
//! one parser behind the command line's `--set KEY=VALUE` and the sweep files' parameters.
//!
//! A key naming an array without an index (`controller.gains.kmv`, `master.friction.static`)
//! and a number as value sets (or scales) every number of the array, keeping its shape; an
//! array value replaces it whole (`controller.gains.lm = [30, 30]`). A key must name something
//! the scenario can have: a value of the file, or a key the schema accepts under one of its
//! tables (`controller.filters.force_hz` with no `[controller.filters]` in the file).

use super::ScenarioFile;
use toml::{Table, Value};

/// A path into the scenario: table keys and an optional element index (from 0).
#[derive(Debug, Clone, PartialEq)]
pub struct KeyPath {
    /// As written.
    pub text: String,
    /// Table keys.
    pub parts: Vec<String>,
    /// Element index (0-based) of an array value.
    pub index: Option<usize>,
}

impl KeyPath {
    /// Parses `a.b.c` or `a.b.c[i]` (`i ≥ 1`).
    pub fn parse(text: &str) -> Result<Self, String> {
        let (path, index) = match text.strip_suffix(']') {
            Some(head) => {
                let (p, i) = head
                    .rsplit_once('[')
                    .ok_or_else(|| format!("`{text}`: unbalanced `]`"))?;
                let i: usize = i
                    .trim()
                    .parse()
                    .map_err(|_| format!("`{text}`: index `{i}` is not a whole number"))?;
                if i == 0 {
                    return Err(format!("`{text}`: indices start at 1"));
                }
                (p, Some(i - 1))
            }
            None => (text, None),
        };
        let parts: Vec<String> = path.split('.').map(|s| s.trim().to_string()).collect();
        if parts.iter().any(|p| p.is_empty() || p.contains(['[', ']'])) {
            return Err(format!("`{text}` is not a dotted key"));
        }
        Ok(Self {
            text: text.to_string(),
            parts,
            index,
        })
    }

    /// Checks that this key names something the scenario `base` can have: an existing value
    /// (with the index within its array), or a key the scenario schema accepts under an
    /// existing table (tried by inserting a number there and deserialising: an unknown key
    /// fails naming itself).
    pub fn check(&self, base: &Table) -> Result<(), String> {
        let mut cur = base;
        for (i, p) in self.parts.iter().enumerate() {
            let last = i + 1 == self.parts.len();
            match cur.get(p) {
                Some(Value::Table(t)) if !last => cur = t,
                Some(_) if !last => {
                    return Err(format!("`{}` is not a table", self.parts[..=i].join(".")));
                }
                Some(v) => return self.check_index(v),
                None => return self.probe(base, i),
            }
        }
        Ok(())
    }

    fn check_index(&self, v: &Value) -> Result<(), String> {
        match (self.index, v) {
            (None, _) => Ok(()),
            (Some(idx), Value::Array(a)) if idx < a.len() => Ok(()),
            (Some(idx), Value::Array(a)) => {
                Err(format!("index {} beyond the {} elements", idx + 1, a.len()))
            }
            (Some(_), _) => Err(format!("`{}` = {v} is not an array", self.parts.join("."))),
        }
    }

    /// Part `i` is missing from `base`: the schema must know the key. Probed with a number,
    /// the kind every sweep distribution but list and grid produces.
    fn probe(&self, base: &Table, i: usize) -> Result<(), String> {
        let mut probe = base.clone();
        let mut t = &mut probe;
        for q in &self.parts[..i] {
            t = t
                .get_mut(q)
                .and_then(Value::as_table_mut)
                .expect("walked by `check`");
        }
        let mut node = Value::Float(1.0);
        for q in self.parts[i + 1..].iter().rev() {
            let mut tt = Table::new();
            tt.insert(q.clone(), node);
            node = Value::Table(tt);
        }
        t.insert(self.parts[i].clone(), node);
        let r: Result<ScenarioFile, _> = Value::Table(probe).try_into();
        match r {
            Err(e) if e.to_string().contains("unknown field") => Err(format!(
                "no such key in the scenario: {}",
                e.to_string().trim()
            )),
            _ => Ok(()),
        }
    }

    /// Sets (or, `relative`, scales by `v`) the value at this key in `t`.
    pub fn apply(&self, t: &mut Table, v: &Value, relative: bool) -> Result<(), String> {
        let (last, parents) = self.parts.split_last().expect("non-empty path");
        let mut cur = t;
        for (i, p) in parents.iter().enumerate() {
            let entry = cur
                .entry(p.clone())
                .or_insert_with(|| Value::Table(Table::new()));
            cur = entry
                .as_table_mut()
                .ok_or_else(|| format!("`{}` is not a table", self.parts[..=i].join(".")))?;
        }
        let existing = cur.get(last).cloned();
        let scale = |x: &Value| -> Result<Value, String> {
            let f = as_number(x).ok_or_else(|| format!("base value {x} is not a number"))?;
            let s = as_number(v).ok_or_else(|| format!("draw {v} is not a number"))?;
            Ok(number_like(Some(x), f * s))
        };
        let replace = |x: &Value| -> Result<Value, String> {
            match (as_number(x), as_number(v)) {
                (Some(_), Some(s)) => Ok(number_like(Some(x), s)),
                _ => Ok(v.clone()),
            }
        };
        let each: &dyn Fn(&Value) -> Result<Value, String> =
            if relative { &scale } else { &replace };
        let new = match (self.index, existing) {
            (None, None) if relative => {
                return Err("a relative parameter needs a value in the base scenario".into());
            }
            (None, None) => v.clone(),
            (None, Some(x @ Value::Array(_))) if as_number(v).is_some() => map_numbers(&x, each)?,
            (None, Some(x)) => each(&x)?,
            (Some(i), Some(Value::Array(mut a))) => {
                let len = a.len();
                let e = a
                    .get_mut(i)
                    .ok_or_else(|| format!("index {} beyond the {len} elements", i + 1))?;
                *e = map_numbers(e, each)?;
                Value::Array(a)
            }
            (Some(_), Some(x)) => return Err(format!("base value {x} is not an array")),
            (Some(_), None) => {
                return Err("an indexed key needs an array in the base scenario".into());
            }
        };
        cur.insert(last.clone(), new);
        Ok(())
    }
}

/// Scales or replaces every number of a (nested) array, keeping its shape.
fn map_numbers(x: &Value, f: &dyn Fn(&Value) -> Result<Value, String>) -> Result<Value, String> {
    match x {
        Value::Array(a) => a
            .iter()
            .map(|e| map_numbers(e, f))
            .collect::<Result<Vec<_>, _>>()
            .map(Value::Array),
        other => f(other),
    }
}

/// A TOML number as `f64`.
pub fn as_number(v: &Value) -> Option<f64> {
    match v {
        Value::Float(f) => Some(*f),
        Value::Integer(i) => Some(*i as f64),
        _ => None,
    }
}

/// A TOML number that keeps integers integral (e.g. `rapier.substeps`).
fn number_like(template: Option<&Value>, x: f64) -> Value {
    match template {
        Some(Value::Integer(_)) if x.fract() == 0.0 && x.abs() < 9e15 => Value::Integer(x as i64),
        _ => Value::Float(x),
    }
}

/// Merges `overlay` into `base`: tables recursively, other values replaced.
pub fn merge(base: &mut Table, overlay: &Table) {
    for (k, v) in overlay {
        match (base.get_mut(k), v) {
            (Some(Value::Table(b)), Value::Table(o)) => merge(b, o),
            _ => {
                base.insert(k.clone(), v.clone());
            }
        }
    }
}

/// One `KEY=VALUE` override of a scenario (`teleop run --set`): the key path and a TOML value.
#[derive(Debug, Clone, PartialEq)]
pub struct Override {
    /// Where.
    pub key: KeyPath,
    /// The value (a bare word such as `sampled` is the string `"sampled"`).
    pub value: Value,
}

impl std::str::FromStr for Override {
    type Err = String;

    /// Parses `KEY=VALUE`: the key a [`KeyPath`], the value any TOML value (`30`, `[30, 30]`,
    /// `"fmu"`), or a bare word (letters, digits, `_`, `-`) taken as a string.
    fn from_str(text: &str) -> Result<Self, String> {
        let (k, v) = text
            .split_once('=')
            .ok_or_else(|| format!("`{text}` is not KEY=VALUE"))?;
        let key = KeyPath::parse(k.trim())?;
        let v = v.trim();
        let parsed = format!("v = {v}")
            .parse::<Table>()
            .ok()
            .and_then(|mut t| t.remove("v"));
        let bare = !v.is_empty()
            && v.chars()
                .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-');
        let value = match parsed {
            Some(value) => value,
            None if bare => Value::String(v.to_string()),
            None => return Err(format!("{}: `{v}` is not a TOML value", key.text)),
        };
        Ok(Self { key, value })
    }
}

/// Applies `overrides` in order to the scenario table `t`, each key checked against the
/// scenario first and the table read as a scenario after each one, so that an error (an
/// unknown key, a value of the wrong kind) names the override's key.
pub fn apply_overrides(t: &mut Table, overrides: &[Override]) -> Result<(), String> {
    for o in overrides {
        let named = |e: String| format!("{}: {e}", o.key.text);
        o.key.check(t).map_err(named)?;
        o.key.apply(t, &o.value, false).map_err(named)?;
        let read: Result<ScenarioFile, _> = Value::Table(t.clone()).try_into();
        read.map_err(|e| named(format!("{}: {}", o.value, e.to_string().trim())))?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn table(text: &str) -> Table {
        text.parse().unwrap()
    }

    fn set(t: &mut Table, text: &str) -> Result<(), String> {
        apply_overrides(t, &[text.parse()?])
    }

    const BASE: &str = include_str!("../../../scenarios/paper.toml");

    #[test]
    fn overrides_set_whole_arrays_elements_and_strings() {
        let mut t = table(BASE);
        set(&mut t, "controller.gains.lm=[30, 30]").unwrap();
        set(&mut t, "master.initial_q_deg[2] = 95").unwrap();
        set(&mut t, "simulation.mode=sampled").unwrap();
        set(&mut t, "simulation.duration=1").unwrap();
        let gains = &t["controller"]["gains"];
        assert_eq!(
            gains["lm"],
            Value::Array(vec![Value::Integer(30), Value::Integer(30)])
        );
        // A number without an index: every element of the array, its shape kept.
        set(&mut t, "controller.gains.kmv=7").unwrap();
        assert_eq!(
            t["controller"]["gains"]["kmv"],
            Value::Array(vec![Value::Float(7.0), Value::Float(7.0)])
        );
        let q = t["master"]["initial_q_deg"].as_array().unwrap();
        assert_eq!(q[1].as_float(), Some(95.0));
        assert_eq!(t["simulation"]["mode"].as_str(), Some("sampled"));
        assert_eq!(t["simulation"]["duration"].as_float(), Some(1.0));
        // A key the file lacks but the schema has, under an existing table.
        set(&mut t, "controller.filters.force_hz=30").unwrap();
        assert_eq!(
            t["controller"]["filters"]["force_hz"].as_integer(),
            Some(30)
        );
    }

    #[test]
    fn bad_keys_and_values_are_named() {
        for (text, named) in [
            ("hand.mas=1", "hand.mas: no such key"),
            (
                "controller.gains.kmv[3]=1",
                "controller.gains.kmv[3]: index 3 beyond",
            ),
            ("hand.mass[1]=1", "hand.mass[1]: "),
            ("hand.mass=[1,", "hand.mass: `[1,` is not a TOML value"),
            ("hand.mass=1 2", "hand.mass: `1 2` is not a TOML value"),
            ("hand.mass", "`hand.mass` is not KEY=VALUE"),
            (
                "simulation.mode=sample",
                "simulation.mode: \"sample\": unknown variant",
            ),
            ("hand..mass=1", "`hand..mass` is not a dotted key"),
            ("hand.mass[0]=1", "`hand.mass[0]`: indices start at 1"),
        ] {
            let e = set(&mut table(BASE), text).unwrap_err();
            assert!(e.starts_with(named), "{text}: {e}");
        }
    }
}
