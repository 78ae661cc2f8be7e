//! `summary.md` of a sweep, from its `runs.csv`.
//!
//! The report reads the table back (so it describes exactly what `runs.csv` holds, whoever
//! produced it: `teleop sweep` or the Dask runner): outcome counts and the failure rate, the
//! share of converged runs (stable, post-settling `max ‖Δx‖` and `max ‖Δf‖` below the
//! criteria), quantiles of the metrics over stable runs, the converged share by quartile of
//! every numeric parameter, and how often "Theorems 1–2 hold for the run's gains" predicts
//! "converged".

use crate::SweepError;
use crate::journal::RUNS;
use crate::row::split;
use crate::spec::{Distribution, Sweep};
use std::fmt::Write;
use std::path::{Path, PathBuf};

/// `runs.csv` read back: the header and the rows.
#[derive(Debug, Clone, PartialEq)]
pub struct Table {
    /// Column names.
    pub header: Vec<String>,
    /// Rows of fields.
    pub rows: Vec<Vec<String>>,
}

impl Table {
    /// Parses CSV text as written by [`crate::journal`].
    pub fn parse(text: &str) -> Result<Self, String> {
        let mut lines = text.lines();
        let header = split(lines.next().ok_or("empty table")?)?;
        let rows: Vec<Vec<String>> = lines
            .enumerate()
            .map(|(i, l)| split(l).map_err(|e| format!("row {}: {e}", i + 1)))
            .collect::<Result<_, _>>()?;
        if let Some((i, r)) = rows
            .iter()
            .enumerate()
            .find(|(_, r)| r.len() != header.len())
        {
            return Err(format!(
                "row {} has {} fields, the header {}",
                i + 1,
                r.len(),
                header.len()
            ));
        }
        Ok(Self { header, rows })
    }

    /// Index of a column.
    pub fn column(&self, name: &str) -> Option<usize> {
        self.header.iter().position(|h| h == name)
    }

    /// The column's numbers (`None` where empty or not a number).
    pub fn numbers(&self, name: &str) -> Vec<Option<f64>> {
        let c = self.column(name);
        self.rows
            .iter()
            .map(|r| c.and_then(|c| r[c].parse::<f64>().ok()))
            .collect()
    }

    /// The column's text.
    pub fn text(&self, name: &str) -> Vec<&str> {
        let c = self.column(name);
        self.rows
            .iter()
            .map(|r| c.map_or("", |c| r[c].as_str()))
            .collect()
    }
}

/// The `p`-quantile (0 ≤ p ≤ 1) of sorted values, linear between order statistics (Hyndman &
/// Fan type 7, the default of R and numpy).
pub fn quantile(sorted: &[f64], p: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let h = (sorted.len() - 1) as f64 * p;
    let (lo, hi) = (h.floor() as usize, h.ceil() as usize);
    sorted[lo] + (h - lo as f64) * (sorted[hi] - sorted[lo])
}

fn pct(a: usize, b: usize) -> String {
    if b == 0 {
        "–".into()
    } else {
        format!("{:.1} %", 100.0 * a as f64 / b as f64)
    }
}

/// The metrics the report summarises: column, description.
pub const METRICS: [(&str, &str); 6] = [
    ("max_dx_after_m", "max ‖Δx‖ after settling (m)"),
    ("max_df_after_n", "max ‖Δf‖ after settling (N)"),
    ("rms_dx_m", "RMS ‖Δx‖ (m)"),
    (
        "max_observer_error_master_n",
        "max ‖d − d̂‖ master after settling (N)",
    ),
    (
        "max_observer_error_slave_n",
        "max ‖d − d̂‖ slave after settling (N)",
    ),
    ("decay_rate_per_s", "decay rate of ‖Δx‖ (1/s)"),
];

/// The text of `summary.md`.
pub fn markdown(sweep: &Sweep, t: &Table) -> String {
    let n = t.rows.len();
    let outcome = t.text("outcome");
    let converged: Vec<bool> = t.text("converged").iter().map(|v| *v == "true").collect();
    let holds: Vec<bool> = t
        .text("theorem_holds")
        .iter()
        .map(|v| *v == "true")
        .collect();
    let count = |o: &str| outcome.iter().filter(|x| **x == o).count();
    let (stable, diverged, singular) = (count("stable"), count("diverged"), count("singular"));
    let panicked = count("panicked");
    let conv = converged.iter().filter(|c| **c).count();
    let b = &sweep.base_scenario.file;
    let mut out = format!("# Sweep `{}`\n\n", sweep.file.name);
    if !sweep.file.description.is_empty() {
        let _ = writeln!(out, "{}\n", sweep.file.description);
    }
    let _ = writeln!(
        out,
        "Base scenario `{}` ({}, plant {}, integrator {}, {} s, controller period {} s, settle \
         time {} s); {} runs = {} grid point(s) × {} draw(s), seed {}. Converged: stable with \
         max ‖Δx‖ < {} m and max ‖Δf‖ < {} N after settling.\n",
        b.name,
        serde_name(&b.simulation.mode),
        serde_name(&b.simulation.plant),
        serde_name(&b.simulation.integrator),
        b.simulation.duration,
        b.simulation.controller_period,
        b.summary.settle_time,
        n,
        sweep.runs() / sweep.file.samples,
        sweep.file.samples,
        sweep.file.seed,
        sweep.file.criteria.max_dx,
        sweep.file.criteria.max_df,
    );
    out.push_str(
        "## Parameters\n\n| parameter | keys | distribution | applied as |\n|---|---|---|---|\n",
    );
    for p in &sweep.parameters {
        let keys: Vec<&str> = p.keys.iter().map(|k| k.text.as_str()).collect();
        let d = match &p.distribution {
            Distribution::Uniform { low, high } => format!("uniform [{low}, {high})"),
            Distribution::Normal { mean, std } => format!("normal ({mean}, σ = {std})"),
            Distribution::LogUniform { low, high } => format!("log-uniform [{low}, {high})"),
            Distribution::List(v) => format!("one of {}", list(v)),
            Distribution::Grid(v) => format!("grid {}", list(v)),
        };
        let _ = writeln!(
            out,
            "| `{}` | `{}` | {d} | {} |",
            p.name,
            keys.join("`, `"),
            if p.relative {
                "factor on the base value"
            } else {
                "value"
            }
        );
    }
    let _ = writeln!(
        out,
        "\n## Outcomes\n\n| outcome | runs | share |\n|---|---:|---:|\n\
         | stable | {stable} | {} |\n| diverged | {diverged} | {} |\n| singular | {singular} | {} |\n\
         {}| **failed** (diverged or singular{}) | {} | {} |\n| converged | {conv} | {} |\n\
         | stable, not converged | {} | {} |\n",
        pct(stable, n),
        pct(diverged, n),
        pct(singular, n),
        // Only when it happened: the reports of sweeps without internal errors stay as they were.
        if panicked > 0 {
            format!(
                "| panicked (internal error) | {panicked} | {} |\n",
                pct(panicked, n)
            )
        } else {
            String::new()
        },
        if panicked > 0 { " or panicked" } else { "" },
        diverged + singular + panicked,
        pct(diverged + singular + panicked, n),
        pct(conv, n),
        stable - conv.min(stable),
        pct(stable - conv.min(stable), n),
    );
    out.push_str("## Metrics of the stable runs\n\n| metric | min | 5 % | median | 95 % | max |\n|---|---:|---:|---:|---:|---:|\n");
    for (col, what) in METRICS {
        let mut v: Vec<f64> = t.numbers(col).into_iter().flatten().collect();
        v.sort_by(f64::total_cmp);
        if v.is_empty() {
            let _ = writeln!(out, "| {what} | – | – | – | – | – |");
            continue;
        }
        let q: Vec<String> = [0.0, 0.05, 0.5, 0.95, 1.0]
            .iter()
            .map(|p| format!("{:.3e}", quantile(&v, *p)))
            .collect();
        let _ = writeln!(out, "| {what} | {} |", q.join(" | "));
    }
    let cell = |h: bool, c: bool| {
        holds
            .iter()
            .zip(&converged)
            .filter(|(a, b)| **a == h && **b == c)
            .count()
    };
    let (tt, tf, ft, ff) = (
        cell(true, true),
        cell(true, false),
        cell(false, true),
        cell(false, false),
    );
    let _ = writeln!(
        out,
        "\n## Do the theorem conditions predict the outcome?\n\n\
         Theorems 1–2 (conditions on the gains, `TheoremReport::all_hold`) guarantee convergence \
         of the continuous-time loop with slowly varying disturbances; the prediction is \
         \"conditions hold ⇒ converged\".\n\n\
         | | converged | not converged | total |\n|---|---:|---:|---:|\n\
         | conditions hold | {tt} | {tf} | {} |\n| conditions violated | {ft} | {ff} | {} |\n\n\
         The prediction matches the outcome in {} of the runs; conditions holding are followed \
         by convergence in {}, violated conditions by no convergence in {}.\n",
        tt + tf,
        ft + ff,
        pct(tt + ff, n),
        pct(tt, tt + tf),
        pct(ff, ft + ff),
    );
    out.push_str("## Converged share by parameter quartile (by value for lists and grids)\n\n| parameter | Q1 | Q2 | Q3 | Q4 |\n|---|---|---|---|---|\n");
    for p in &sweep.parameters {
        let vals = t.numbers(&p.name);
        if vals.iter().any(|v| v.is_none()) {
            continue;
        }
        let vals: Vec<f64> = vals.into_iter().flatten().collect();
        if matches!(
            p.distribution,
            Distribution::List(_) | Distribution::Grid(_)
        ) {
            // Discrete values: the share per value instead of quartiles.
            let mut distinct: Vec<f64> = vals.clone();
            distinct.sort_by(f64::total_cmp);
            distinct.dedup();
            let cells: Vec<String> = distinct
                .iter()
                .map(|d| {
                    let idx: Vec<usize> = (0..vals.len()).filter(|&i| vals[i] == *d).collect();
                    let c = idx.iter().filter(|&&i| converged[i]).count();
                    format!("{} at {d}", pct(c, idx.len()))
                })
                .collect();
            let _ = writeln!(out, "| `{}` | {} |", p.name, cells.join("; "));
            continue;
        }
        let mut sorted = vals.clone();
        sorted.sort_by(f64::total_cmp);
        let edges: Vec<f64> = [0.25, 0.5, 0.75]
            .iter()
            .map(|q| quantile(&sorted, *q))
            .collect();
        let bin = |v: f64| edges.iter().filter(|e| v > **e).count();
        let mut cells = String::new();
        for b in 0..4 {
            let (lo, hi) = (
                if b == 0 { sorted[0] } else { edges[b - 1] },
                if b == 3 {
                    sorted[sorted.len() - 1]
                } else {
                    edges[b]
                },
            );
            let idx: Vec<usize> = (0..vals.len()).filter(|&i| bin(vals[i]) == b).collect();
            let c = idx.iter().filter(|&&i| converged[i]).count();
            let _ = write!(cells, " {} ({:.3}–{:.3}) |", pct(c, idx.len()), lo, hi);
        }
        let _ = writeln!(out, "| `{}` |{cells}", p.name);
    }
    out
}

fn list(v: &[toml::Value]) -> String {
    let s: Vec<String> = v.iter().map(|x| x.to_string()).collect();
    format!("[{}]", s.join(", "))
}

/// The `snake_case` name serde gives a unit variant.
pub fn serde_name<T: serde::Serialize>(v: &T) -> String {
    toml::Value::try_from(v)
        .ok()
        .and_then(|v| v.as_str().map(str::to_string))
        .unwrap_or_default()
}

/// Writes `summary.md` and the figures for the `runs.csv` in `dir`.
pub fn write(dir: &Path, sweep: &Sweep) -> Result<(PathBuf, Vec<PathBuf>), SweepError> {
    let path = dir.join(RUNS);
    let text = std::fs::read_to_string(&path)
        .map_err(|e| SweepError::Report(format!("{}: {e}", path.display())))?;
    let table =
        Table::parse(&text).map_err(|e| SweepError::Report(format!("{}: {e}", path.display())))?;
    let md = markdown(sweep, &table);
    let summary = dir.join("summary.md");
    std::fs::write(&summary, md)
        .map_err(|e| SweepError::Report(format!("{}: {e}", summary.display())))?;
    let figures = crate::figures::draw_all(dir, sweep, &table).map_err(SweepError::Report)?;
    Ok((summary, figures))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantiles_follow_type_7() {
        // numpy.quantile([1, 2, 3, 4], [0, 0.25, 0.5, 1]) = [1, 1.75, 2.5, 4].
        let v = [1.0, 2.0, 3.0, 4.0];
        assert_eq!(quantile(&v, 0.0), 1.0);
        assert_eq!(quantile(&v, 0.25), 1.75);
        assert_eq!(quantile(&v, 0.5), 2.5);
        assert_eq!(quantile(&v, 1.0), 4.0);
        assert!(quantile(&[], 0.5).is_nan());
    }
}
