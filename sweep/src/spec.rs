//! The sweep file and the scenarios of its runs.
//!
//! ```toml
//! name = "paper-robustness"
//! base = "../scenarios/paper.toml"   # relative to the sweep file
//! samples = 1000                     # random draws (per grid point)
//! seed = 7
//!
//! [set.simulation]                   # fixed changes, merged into the base scenario
//! mode = "sampled"
//!
//! [[parameter]]
//! key = "hand.mass"                  # any scenario key; `a.b[2]` is element 2 (from 1)
//! distribution = "log_uniform"       # uniform | normal | log_uniform | list | grid
//! low = 5.0
//! high = 20.0
//!
//! [[parameter]]
//! keys = ["master.nominal.m1", "master.nominal.m2"]  # one draw applied to every key
//! distribution = "uniform"
//! low = 0.75
//! high = 1.25
//! relative = true                    # value = base value × draw
//! ```
//!
//! A key naming an array (`controller.gains.kmv = [10, 10]`, `master.friction.static`) without
//! an index sets (absolute) or scales (relative) every element. `list` draws one of `values`
//! with equal probability; `grid` enumerates `values` (or `count` points from `low` to `high`,
//! log-spaced with `log = true`): the runs are every combination of the grid parameters, each
//! with `samples` draws of the others. Run `i` is grid point `i / samples`, draw `i % samples`.
//!
//! Every error names the key: unknown keys of the sweep file itself, a parameter key the
//! scenario does not have, a distribution without its bounds, and any run whose drawn values
//! the scenario rejects (e.g. a normal draw giving a negative mass) — [`Sweep::check_all`]
//! builds every run's scenario before any runs.

use crate::sample::{standard_normal, uniforms};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use teleop_sim::family::TwoLink;
use teleop_sim::scenario::{ControllerKind, KeyPath, Scenario, ScenarioFile, as_number, merge};
use toml::{Table, Value};

/// At most this many runs per sweep (grid points × samples): the journal and `runs.csv` of a
/// sweep this size are about 2.5 GB, and every run's scenario is built before the first run.
pub const MAX_RUNS: usize = 10_000_000;

/// A sweep-file error, naming the key.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{key}: {message}")]
pub struct SpecError {
    /// The offending key, e.g. `parameter[2].high` or `parameter[1].key (hand.mas)`.
    pub key: String,
    /// What is wrong.
    pub message: String,
}

fn bad(key: impl Into<String>, message: impl Into<String>) -> SpecError {
    SpecError {
        key: key.into(),
        message: message.into(),
    }
}

/// Distribution names.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum DistributionName {
    /// `low ≤ x < high`, uniform.
    Uniform,
    /// `mean`, `std`.
    Normal,
    /// `ln x` uniform between `ln low` and `ln high`.
    LogUniform,
    /// One of `values`, equally likely.
    List,
    /// Every one of `values` (or `count` points), combined with the other grid parameters.
    Grid,
}

/// One `[[parameter]]` entry as written.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ParameterSection {
    /// The scenario key (dotted path, optional `[i]` element index from 1).
    #[serde(default)]
    pub key: Option<String>,
    /// Several keys receiving the same draw.
    #[serde(default)]
    pub keys: Option<Vec<String>>,
    /// Column name in `runs.csv` (default: the first key).
    #[serde(default)]
    pub name: Option<String>,
    /// The distribution.
    pub distribution: DistributionName,
    /// Multiply the base value by the draw instead of replacing it.
    #[serde(default)]
    pub relative: bool,
    /// Lower bound (uniform, log-uniform, grid).
    #[serde(default)]
    pub low: Option<f64>,
    /// Upper bound (uniform, log-uniform, grid).
    #[serde(default)]
    pub high: Option<f64>,
    /// Mean (normal).
    #[serde(default)]
    pub mean: Option<f64>,
    /// Standard deviation (normal).
    #[serde(default)]
    pub std: Option<f64>,
    /// The values (list, grid); any TOML values for an absolute parameter.
    #[serde(default)]
    pub values: Option<Vec<Value>>,
    /// Grid points between `low` and `high`.
    #[serde(default)]
    pub count: Option<usize>,
    /// Log-spaced grid points.
    #[serde(default)]
    pub log: bool,
}

/// `[criteria]`: what counts as a converged (stable and transparent) run.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Criteria {
    /// Largest `‖Δx‖` after the scenario's settle time (m).
    pub max_dx: f64,
    /// Largest `‖Δf‖` after the settle time (N).
    pub max_df: f64,
}

impl Default for Criteria {
    fn default() -> Self {
        Self {
            max_dx: 5e-3,
            max_df: 0.5,
        }
    }
}

/// The sweep file as written.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SweepFile {
    /// Short name.
    pub name: String,
    /// What the sweep asks.
    #[serde(default)]
    pub description: String,
    /// Base scenario file, relative to the sweep file.
    pub base: PathBuf,
    /// Random draws per grid point.
    pub samples: usize,
    /// Seed of every draw.
    pub seed: u64,
    /// Fixed changes merged into the base scenario (a partial scenario).
    #[serde(default)]
    pub set: Table,
    /// The swept parameters.
    #[serde(default, rename = "parameter")]
    pub parameters: Vec<ParameterSection>,
    /// Convergence criteria.
    #[serde(default)]
    pub criteria: Criteria,
}

/// A validated distribution.
#[derive(Debug, Clone, PartialEq)]
pub enum Distribution {
    /// Uniform on `[low, high)`.
    Uniform {
        /// Lower bound.
        low: f64,
        /// Upper bound.
        high: f64,
    },
    /// Normal.
    Normal {
        /// Mean.
        mean: f64,
        /// Standard deviation.
        std: f64,
    },
    /// Log-uniform on `[low, high)`.
    LogUniform {
        /// Lower bound (> 0).
        low: f64,
        /// Upper bound.
        high: f64,
    },
    /// One of the values.
    List(Vec<Value>),
    /// Grid over the values.
    Grid(Vec<Value>),
}

/// A validated parameter.
#[derive(Debug, Clone, PartialEq)]
pub struct Parameter {
    /// Column name.
    pub name: String,
    /// Keys receiving the draw.
    pub keys: Vec<KeyPath>,
    /// Distribution.
    pub distribution: Distribution,
    /// Scale the base value instead of replacing it.
    pub relative: bool,
}

/// A loaded, validated sweep.
#[derive(Debug, Clone, PartialEq)]
pub struct Sweep {
    /// The file as written.
    pub file: SweepFile,
    /// The base scenario with `[set]` merged in.
    pub base: Table,
    /// The base scenario as parsed (for reports).
    pub base_scenario: Scenario<2, TwoLink>,
    /// Validated parameters, in file order.
    pub parameters: Vec<Parameter>,
    /// A fingerprint of the sweep text and the base scenario text (journal identity).
    pub fingerprint: u64,
}

/// One run's draw of every parameter.
#[derive(Debug, Clone, PartialEq)]
pub struct Draw {
    /// Run index.
    pub run: usize,
    /// One value per parameter (the factor for relative parameters).
    pub values: Vec<Value>,
}

/// FNV-1a over bytes: a stable 64-bit fingerprint (no dependency on `std`'s hasher).
pub fn fnv1a(parts: &[&[u8]]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for p in parts {
        for b in *p {
            h ^= u64::from(*b);
            h = h.wrapping_mul(0x0000_0100_0000_01b3);
        }
        h ^= 0xff;
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}

impl Sweep {
    /// Reads a sweep file and its base scenario.
    pub fn load(path: &Path) -> Result<Self, String> {
        let text = teleop_sim::text_file::read(path)?;
        let dir = path.parent().unwrap_or(Path::new("."));
        Self::parse(&text, dir).map_err(|e| format!("{}: {e}", path.display()))
    }

    /// Parses sweep text; `dir` resolves the base scenario's relative path.
    pub fn parse(text: &str, dir: &Path) -> Result<Self, String> {
        let file: SweepFile = toml::from_str(text).map_err(|e| e.to_string())?;
        let base_path = dir.join(&file.base);
        let base_text =
            teleop_sim::text_file::read(&base_path).map_err(|e| format!("base: {e}"))?;
        Self::from_parts(file, text, &base_text).map_err(|e| e.to_string())
    }

    /// Builds a sweep from the parsed file, its text and the base scenario's text.
    pub fn from_parts(file: SweepFile, text: &str, base_text: &str) -> Result<Self, SpecError> {
        let mut base: Table =
            toml::from_str(base_text).map_err(|e| bad("base", format!("not a scenario: {e}")))?;
        merge(&mut base, &file.set);
        let base_scenario = build(&base).map_err(|e| bad("set", e))?;
        if base_scenario.file.simulation.controller == ControllerKind::Fmu {
            return Err(bad(
                "set.simulation.controller",
                "sweeps run the native controller (the FMU equals it bit for bit and would be \
                 loaded once per run); remove controller = \"fmu\"",
            ));
        }
        if file.samples == 0 {
            return Err(bad("samples", "must be at least 1"));
        }
        let mut parameters = Vec::new();
        for (i, p) in file.parameters.iter().enumerate() {
            parameters.push(parameter(&format!("parameter[{}]", i + 1), p, &base)?);
        }
        let mut names = std::collections::BTreeSet::new();
        for (i, p) in parameters.iter().enumerate() {
            if !names.insert(p.name.clone()) {
                return Err(bad(
                    format!("parameter[{}].name", i + 1),
                    format!("`{}` names two parameters; give one a `name`", p.name),
                ));
            }
        }
        let sweep = Self {
            fingerprint: fnv1a(&[text.as_bytes(), base_text.as_bytes()]),
            file,
            base,
            base_scenario,
            parameters,
        };
        // Checked: a product that overflows is refused, never wrapped to a small count.
        let points = sweep
            .grid()
            .iter()
            .try_fold(1usize, |a, (_, n)| a.checked_mul(*n));
        let runs = points.and_then(|p| p.checked_mul(sweep.file.samples));
        if runs.is_none_or(|r| r > MAX_RUNS) {
            let shown = |n: Option<usize>| n.map_or("more than 2^64".to_owned(), |n| n.to_string());
            return Err(bad(
                "samples",
                format!(
                    "{} grid point(s) × {} samples = {} runs, more than the {MAX_RUNS} a sweep \
                     may have",
                    shown(points),
                    sweep.file.samples,
                    shown(runs)
                ),
            ));
        }
        // The first run of every grid point exercises each parameter's kind of value; the
        // others are checked by `check_all`.
        sweep.scenario(0).map_err(|e| bad("parameter", e))?;
        Ok(sweep)
    }

    /// Grid parameters (indices into `parameters`) and their sizes, in file order.
    pub fn grid(&self) -> Vec<(usize, usize)> {
        self.parameters
            .iter()
            .enumerate()
            .filter_map(|(i, p)| match &p.distribution {
                Distribution::Grid(v) => Some((i, v.len())),
                _ => None,
            })
            .collect()
    }

    /// Number of runs: grid points × samples (at most [`MAX_RUNS`], checked by
    /// [`Sweep::from_parts`]).
    pub fn runs(&self) -> usize {
        self.grid().iter().map(|(_, n)| n).product::<usize>() * self.file.samples
    }

    /// The draw of run `run`.
    pub fn draw(&self, run: usize) -> Draw {
        let mut point = run / self.file.samples;
        let grid = self.grid();
        // The last grid parameter varies fastest.
        let mut grid_index = vec![0usize; self.parameters.len()];
        for &(i, n) in grid.iter().rev() {
            grid_index[i] = point % n;
            point /= n;
        }
        let values = self
            .parameters
            .iter()
            .enumerate()
            .map(|(i, p)| {
                let (u1, u2) = uniforms(self.file.seed, run as u64, i as u64);
                match &p.distribution {
                    Distribution::Uniform { low, high } => Value::Float(low + (high - low) * u1),
                    Distribution::Normal { mean, std } => {
                        Value::Float(mean + std * standard_normal(u1, u2))
                    }
                    Distribution::LogUniform { low, high } => {
                        Value::Float((low.ln() + (high.ln() - low.ln()) * u1).exp())
                    }
                    Distribution::List(v) => {
                        v[((u1 * v.len() as f64) as usize).min(v.len() - 1)].clone()
                    }
                    Distribution::Grid(v) => v[grid_index[i]].clone(),
                }
            })
            .collect();
        Draw { run, values }
    }

    /// The scenario of run `run` (its draw applied to the base), or why it is invalid.
    pub fn scenario(&self, run: usize) -> Result<Scenario<2, TwoLink>, String> {
        let draw = self.draw(run);
        let mut t = self.base.clone();
        for (p, v) in self.parameters.iter().zip(&draw.values) {
            for k in &p.keys {
                k.apply(&mut t, v, p.relative)
                    .map_err(|e| format!("run {run}: {} = {v}: {e}", k.text))?;
            }
        }
        build(&t).map_err(|e| {
            let values: Vec<String> = self
                .parameters
                .iter()
                .zip(&draw.values)
                .map(|(p, v)| format!("{} = {v}", p.name))
                .collect();
            format!("run {run} ({}): {e}", values.join(", "))
        })
    }

    /// Builds every run's scenario, so that a bad draw stops the sweep before any run.
    pub fn check_all(&self) -> Result<(), String> {
        use rayon::prelude::*;
        (0..self.runs())
            .into_par_iter()
            .try_for_each(|i| self.scenario(i).map(|_| ()))
    }
}

/// Deserialises and validates a scenario table.
fn build(t: &Table) -> Result<Scenario<2, TwoLink>, String> {
    let file: ScenarioFile = Value::Table(t.clone())
        .try_into()
        .map_err(|e: toml::de::Error| e.to_string().trim().to_string())?;
    file.build().map_err(|e| e.to_string())
}

/// Validates one `[[parameter]]`.
fn parameter(at: &str, p: &ParameterSection, base: &Table) -> Result<Parameter, SpecError> {
    let texts: Vec<String> = match (&p.key, &p.keys) {
        (Some(k), None) => vec![k.clone()],
        (None, Some(ks)) if !ks.is_empty() => ks.clone(),
        (Some(_), Some(_)) => {
            return Err(bad(format!("{at}.keys"), "give `key` or `keys`, not both"));
        }
        _ => {
            return Err(bad(
                format!("{at}.key"),
                "missing (or give a non-empty `keys`)",
            ));
        }
    };
    let keys = texts
        .iter()
        .map(|t| KeyPath::parse(t).map_err(|m| bad(format!("{at}.key"), m)))
        .collect::<Result<Vec<_>, _>>()?;
    for k in &keys {
        k.check(base)
            .map_err(|m| bad(format!("{at}.key ({})", k.text), m))?;
    }
    let num = |field: &str, v: Option<f64>| -> Result<f64, SpecError> {
        let v = v.ok_or_else(|| bad(format!("{at}.{field}"), "missing"))?;
        if v.is_finite() {
            Ok(v)
        } else {
            Err(bad(format!("{at}.{field}"), format!("{v} must be finite")))
        }
    };
    let unused = |fields: &[(&str, bool)]| -> Result<(), SpecError> {
        for (f, present) in fields {
            if *present {
                return Err(bad(
                    format!("{at}.{f}"),
                    format!("not used by distribution {:?}", p.distribution).to_lowercase(),
                ));
            }
        }
        Ok(())
    };
    let ordered = |low: f64, high: f64| -> Result<(), SpecError> {
        if high > low {
            Ok(())
        } else {
            Err(bad(
                format!("{at}.high"),
                format!("{high} must exceed low = {low}"),
            ))
        }
    };
    let numeric_values = |vals: &[Value]| -> Result<(), SpecError> {
        // A `runs.csv` row is one line ([`crate::row`]).
        if let Some(v) = vals
            .iter()
            .find(|v| v.as_str().is_some_and(|s| s.contains(['\n', '\r'])))
        {
            return Err(bad(
                format!("{at}.values"),
                format!("{v} holds a line break, which a runs.csv field cannot"),
            ));
        }
        if p.relative
            && let Some(v) = vals.iter().find(|v| as_number(v).is_none())
        {
            return Err(bad(
                format!("{at}.values"),
                format!("{v} is not a number (a relative parameter scales by numbers)"),
            ));
        }
        Ok(())
    };
    let distribution = match p.distribution {
        DistributionName::Uniform | DistributionName::LogUniform => {
            unused(&[
                ("mean", p.mean.is_some()),
                ("std", p.std.is_some()),
                ("values", p.values.is_some()),
                ("count", p.count.is_some()),
            ])?;
            let (low, high) = (num("low", p.low)?, num("high", p.high)?);
            ordered(low, high)?;
            if p.distribution == DistributionName::Uniform {
                Distribution::Uniform { low, high }
            } else {
                if low <= 0.0 {
                    return Err(bad(
                        format!("{at}.low"),
                        format!("{low} must be positive (log-uniform)"),
                    ));
                }
                Distribution::LogUniform { low, high }
            }
        }
        DistributionName::Normal => {
            unused(&[
                ("low", p.low.is_some()),
                ("high", p.high.is_some()),
                ("values", p.values.is_some()),
                ("count", p.count.is_some()),
            ])?;
            let (mean, std) = (num("mean", p.mean)?, num("std", p.std)?);
            if std <= 0.0 {
                return Err(bad(format!("{at}.std"), format!("{std} must be positive")));
            }
            Distribution::Normal { mean, std }
        }
        DistributionName::List => {
            unused(&[
                ("low", p.low.is_some()),
                ("high", p.high.is_some()),
                ("mean", p.mean.is_some()),
                ("std", p.std.is_some()),
                ("count", p.count.is_some()),
            ])?;
            let vals = p.values.clone().unwrap_or_default();
            if vals.is_empty() {
                return Err(bad(format!("{at}.values"), "give at least one value"));
            }
            numeric_values(&vals)?;
            Distribution::List(vals)
        }
        DistributionName::Grid => {
            unused(&[("mean", p.mean.is_some()), ("std", p.std.is_some())])?;
            let vals = match (&p.values, p.count) {
                (Some(v), None) if !v.is_empty() => v.clone(),
                (None, Some(n)) if n > MAX_RUNS => {
                    return Err(bad(
                        format!("{at}.count"),
                        format!("{n} grid points, more than the {MAX_RUNS} runs a sweep may have"),
                    ));
                }
                (None, Some(n)) if n >= 2 => {
                    let (low, high) = (num("low", p.low)?, num("high", p.high)?);
                    ordered(low, high)?;
                    if p.log && low <= 0.0 {
                        return Err(bad(
                            format!("{at}.low"),
                            format!("{low} must be positive (log grid)"),
                        ));
                    }
                    (0..n)
                        .map(|k| {
                            let a = k as f64 / (n - 1) as f64;
                            // The ends exactly as written; exp(ln x) may differ in the last bit.
                            Value::Float(if k == 0 {
                                low
                            } else if k == n - 1 {
                                high
                            } else if p.log {
                                (low.ln() + a * (high.ln() - low.ln())).exp()
                            } else {
                                low + a * (high - low)
                            })
                        })
                        .collect()
                }
                (None, Some(_)) => return Err(bad(format!("{at}.count"), "must be at least 2")),
                (Some(_), Some(_)) => {
                    return Err(bad(
                        format!("{at}.count"),
                        "give `values` or `count`, not both",
                    ));
                }
                _ => {
                    return Err(bad(
                        format!("{at}.values"),
                        "give `values` or `low`, `high`, `count`",
                    ));
                }
            };
            numeric_values(&vals)?;
            Distribution::Grid(vals)
        }
    };
    if p.distribution != DistributionName::Grid && (p.log || (p.count.is_some())) {
        return Err(bad(
            format!("{at}.log"),
            "only a grid uses `log` and `count`",
        ));
    }
    Ok(Parameter {
        name: p.name.clone().unwrap_or_else(|| texts[0].clone()),
        keys,
        distribution,
        relative: p.relative,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    const PAPER: &str = include_str!("../../scenarios/paper.toml");

    fn sweep(text: &str) -> Result<Sweep, String> {
        let file: SweepFile = toml::from_str(text).map_err(|e| e.to_string())?;
        Sweep::from_parts(file, text, PAPER).map_err(|e| e.to_string())
    }

    const HEAD: &str = "name = \"t\"\nbase = \"paper.toml\"\nsamples = 4\nseed = 1\n";

    #[test]
    fn relative_and_absolute_parameters_change_the_scenario() {
        let s = sweep(&format!(
            "{HEAD}[set.simulation]\nduration = 1.0\n\
             [[parameter]]\nkeys = [\"master.nominal.m1\", \"master.nominal.m2\"]\n\
             distribution = \"uniform\"\nlow = 0.5\nhigh = 0.6\nrelative = true\n\
             [[parameter]]\nkey = \"controller.gains.kmv[2]\"\ndistribution = \"list\"\nvalues = [7.0]\n\
             [[parameter]]\nkey = \"master.friction.static\"\ndistribution = \"normal\"\nmean = 2.0\nstd = 0.01\n"
        ))
        .unwrap();
        assert_eq!(s.runs(), 4);
        for run in 0..4 {
            let d = s.draw(run);
            let k = d.values[0].as_float().unwrap();
            assert!((0.5..0.6).contains(&k));
            let sc = s.scenario(run).unwrap();
            // Both masses scaled by the same draw; the base values are 2.82 and 2.36.
            assert!((sc.controller.master.params.m1 - 2.82 * k).abs() < 1e-12);
            assert!((sc.controller.master.params.m2 - 2.36 * k).abs() < 1e-12);
            assert_eq!(sc.controller.gains.kmv[(1, 1)], 7.0);
            assert_eq!(sc.controller.gains.kmv[(0, 0)], 10.0);
            // An array key without an index: every joint gets the draw.
            let fs = d.values[2].as_float().unwrap();
            assert_eq!(sc.plant.master.friction.joints[0].r#static, fs);
            assert_eq!(sc.plant.master.friction.joints[1].r#static, fs);
            assert_eq!(sc.settings.duration, 1.0);
        }
    }

    #[test]
    fn grid_runs_enumerate_every_combination() {
        let s = sweep(&format!(
            "{HEAD}[[parameter]]\nkey = \"hand.mass\"\ndistribution = \"grid\"\nvalues = [5.0, 10.0]\n\
             [[parameter]]\nkey = \"controller.filters.acceleration_hz\"\ndistribution = \"grid\"\nlow = 10.0\nhigh = 40.0\ncount = 3\nlog = true\n"
        ))
        .unwrap();
        assert_eq!(s.runs(), 2 * 3 * 4);
        // Run i: grid point i / 4; the last grid parameter varies fastest.
        let point = |run: usize| {
            let d = s.draw(run);
            (
                d.values[0].as_float().unwrap(),
                d.values[1].as_float().unwrap(),
            )
        };
        assert_eq!(point(0), (5.0, 10.0));
        assert_eq!(point(3), (5.0, 10.0));
        assert_eq!(point(4).0, 5.0);
        assert!(
            (point(4).1 - 20.0).abs() < 1e-12,
            "log midpoint of 10 and 40"
        );
        assert_eq!(point(12).0, 10.0);
        assert!((point(23).1 - 40.0).abs() < 1e-12);
        // A key absent from the base (filters are off) that the schema knows is accepted.
        assert_eq!(
            s.scenario(5)
                .unwrap()
                .controller
                .filters
                .acceleration_hz
                .map(|f| f.round()),
            Some(20.0)
        );
    }

    #[test]
    fn errors_name_the_key() {
        let cases = [
            // (sweep text tail, expected start of the message)
            (
                "[[parameter]]\nkey = \"hand.mas\"\ndistribution = \"uniform\"\nlow = 1.0\nhigh = 2.0\n",
                "parameter[1].key (hand.mas)",
            ),
            (
                "[[parameter]]\nkey = \"hand.mass\"\ndistribution = \"uniform\"\nlow = 3.0\nhigh = 2.0\n",
                "parameter[1].high",
            ),
            (
                "[[parameter]]\nkey = \"hand.mass\"\ndistribution = \"normal\"\nmean = 1.0\n",
                "parameter[1].std",
            ),
            (
                "[[parameter]]\nkey = \"hand.mass\"\ndistribution = \"log_uniform\"\nlow = 0.0\nhigh = 2.0\n",
                "parameter[1].low",
            ),
            (
                "[[parameter]]\nkey = \"controller.gains.kmv[3]\"\ndistribution = \"list\"\nvalues = [1.0]\n",
                "parameter[1].key (controller.gains.kmv[3])",
            ),
            (
                "[[parameter]]\nkey = \"hand.mass\"\ndistribution = \"uniform\"\nlow = 1.0\nhigh = 2.0\nmean = 3.0\n",
                "parameter[1].mean",
            ),
            (
                "[[parameter]]\nkey = \"controller.filters.force_hz\"\ndistribution = \"uniform\"\nlow = 1.0\nhigh = 2.0\nrelative = true\n",
                "parameter",
            ),
        ];
        for (tail, want) in cases {
            let e = sweep(&format!("{HEAD}{tail}")).unwrap_err();
            assert!(e.starts_with(want), "{want}: {e}");
        }
        let e = sweep(&format!("{HEAD}bogus = 1\n")).unwrap_err();
        assert!(e.contains("bogus"), "{e}");
        let e = sweep(&format!(
            "{HEAD}[[parameter]]\nkey = \"hand.mass\"\ndistribution = \"triangle\"\n"
        ))
        .unwrap_err();
        assert!(e.contains("triangle"), "{e}");
        let e = sweep(&format!("{HEAD}[set.hand]\nmas = 1.0\n")).unwrap_err();
        assert!(e.starts_with("set") && e.contains("mas"), "{e}");
    }

    #[test]
    fn a_huge_grid_count_is_refused_before_any_allocation() {
        // Was: an abort allocating 1e11 grid values before the run-count check.
        let e = sweep(&format!(
            "{HEAD}[[parameter]]\nkey = \"hand.mass\"\ndistribution = \"grid\"\nlow = 1.0\nhigh = 2.0\ncount = 100000000000\n"
        ))
        .unwrap_err();
        assert!(e.starts_with("parameter[1].count"), "{e}");
        assert!(e.contains("10000000"), "the limit is named: {e}");
    }

    #[test]
    fn a_run_count_that_overflows_is_refused_not_wrapped() {
        // Was: 4611686018427387905 × 4 = 2^64 + 4 wrapped to "4 runs", all of grid point 0.
        let grid = "[[parameter]]\nkey = \"hand.mass\"\ndistribution = \"grid\"\nvalues = [1.0, 2.0, 3.0, 4.0]\n";
        let head = HEAD.replace("samples = 4", "samples = 4611686018427387905");
        let e = sweep(&format!("{head}{grid}")).unwrap_err();
        assert!(e.starts_with("samples"), "{e}");
        assert!(
            e.contains("more than 2^64") && e.contains("10000000"),
            "{e}"
        );
        // The limit itself: 4 × 2,500,000 runs are allowed, one more sample is not.
        let at = |n: usize| {
            sweep(&format!(
                "{}{grid}",
                HEAD.replace("samples = 4", &format!("samples = {n}"))
            ))
        };
        assert_eq!(at(MAX_RUNS / 4).unwrap().runs(), MAX_RUNS);
        assert!(at(MAX_RUNS / 4 + 1).unwrap_err().contains("10000004 runs"));
    }

    #[test]
    fn an_invalid_draw_names_the_run_and_the_values() {
        // A normal draw around 0 gives negative masses for about half the runs.
        let s = sweep(&format!(
            "{HEAD}[[parameter]]\nkey = \"hand.damping\"\ndistribution = \"normal\"\nmean = 0.0\nstd = 1.0\n"
        ));
        let e = match s {
            Ok(s) => s.check_all().unwrap_err(),
            Err(e) => e,
        };
        assert!(e.contains("hand.damping = ") && e.contains("hand"), "{e}");
    }
}
