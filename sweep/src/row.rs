//! One row of `runs.csv`: written from a run's draw and result, and read back strictly.
//!
//! A row is the run index, the drawn values (one per parameter), then [`RESULT_COLUMNS`].
//! Numbers are Rust's shortest round-trip decimal, so a row is a pure function of the draw and
//! the result: [`verify`] parses a row back into a result and accepts it only if writing that
//! result again gives the same text and the drawn values are the ones the sweep's seed gives
//! that run. A field holding a comma or a quote is quoted (`"`, doubled inside); a line break
//! never reaches a row (string values with one are refused by the sweep file's validation, and
//! in free text — an error message — it becomes a space), so every row is one line.

use crate::outcome::{Metrics, Outcome, RunResult};
use crate::spec::{Draw, Sweep};
use toml::Value;

/// The columns after the parameters.
pub const RESULT_COLUMNS: [&str; 14] = [
    "outcome",
    "time_s",
    "cause",
    "max_dx_after_m",
    "rms_dx_m",
    "final_dx_m",
    "max_df_after_n",
    "max_observer_error_master_n",
    "max_observer_error_slave_n",
    "decay_rate_per_s",
    "converged",
    "theorem_holds",
    "rate_bound_per_s",
    "outcome_matches_theorem",
];

/// A field: line breaks become spaces; quoted when it holds a comma or a quote.
pub fn field(s: &str) -> String {
    let s = s.replace(['\n', '\r'], " ");
    if s.contains([',', '"']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s
    }
}

/// A number as its shortest round-trip decimal (absent numbers are empty fields).
pub fn number(v: f64) -> String {
    format!("{v:?}")
}

fn value(v: &Value) -> String {
    match v {
        Value::Float(f) => number(*f),
        Value::Integer(i) => i.to_string(),
        Value::Boolean(b) => b.to_string(),
        Value::String(s) => field(s),
        other => field(&other.to_string()),
    }
}

/// The header of `runs.csv` for `sweep`.
pub fn header(sweep: &Sweep) -> String {
    let mut cols = vec!["run".to_string()];
    cols.extend(sweep.parameters.iter().map(|p| field(&p.name)));
    cols.extend(RESULT_COLUMNS.iter().map(|c| c.to_string()));
    cols.join(",")
}

/// The outcome labels, in `runs.csv`.
fn label(o: &Outcome) -> &'static str {
    match o {
        Outcome::Stable(_) => "stable",
        Outcome::Diverged { .. } => "diverged",
        Outcome::Singular { .. } => "singular",
        Outcome::Panicked { .. } => "panicked",
    }
}

/// One row (without the line break).
pub fn row(draw: &Draw, r: &RunResult) -> String {
    let mut f: Vec<String> = vec![draw.run.to_string()];
    f.extend(draw.values.iter().map(value));
    let opt = |v: Option<f64>| v.map_or(String::new(), number);
    f.push(label(&r.outcome).into());
    match &r.outcome {
        Outcome::Stable(m) => {
            f.extend([String::new(), String::new()]);
            f.extend(
                [
                    m.max_dx_after,
                    m.rms_dx,
                    m.final_dx,
                    m.max_df_after,
                    m.max_observer_error_master,
                    m.max_observer_error_slave,
                ]
                .map(number),
            );
            f.push(opt(m.decay_rate));
        }
        Outcome::Diverged { time, cause } | Outcome::Singular { time, cause } => {
            f.extend([opt(time.is_finite().then_some(*time)), field(cause)]);
            f.extend(std::iter::repeat_n(String::new(), 7));
        }
        Outcome::Panicked { message } => {
            f.extend([String::new(), field(message)]);
            f.extend(std::iter::repeat_n(String::new(), 7));
        }
    }
    f.push(r.converged.to_string());
    f.push(r.theorem_holds.to_string());
    f.push(opt(r.rate_bound));
    f.push((r.converged == r.theorem_holds).to_string());
    f.join(",")
}

/// Splits a line into fields, quotes as [`field`] writes them; a quote that opens a field
/// must close it, right before a comma or the end.
pub fn split(line: &str) -> Result<Vec<String>, String> {
    let mut out = Vec::new();
    let mut cur = String::new();
    let mut quoted = false;
    let mut closed = false;
    let mut chars = line.chars().peekable();
    while let Some(c) = chars.next() {
        match (c, quoted) {
            ('"', true) if chars.peek() == Some(&'"') => {
                cur.push('"');
                chars.next();
            }
            ('"', true) => {
                quoted = false;
                closed = true;
            }
            ('"', false) if cur.is_empty() && !closed => quoted = true,
            (',', false) => {
                out.push(std::mem::take(&mut cur));
                closed = false;
            }
            (c, _) if closed || (c == '"' && !quoted) => {
                return Err(format!(
                    "field {}: a quote inside an unquoted field",
                    out.len() + 1
                ));
            }
            (c, _) => cur.push(c),
        }
    }
    if quoted {
        return Err(format!("field {}: an unclosed quote", out.len() + 1));
    }
    out.push(cur);
    Ok(out)
}

fn parse_number(name: &str, s: &str) -> Result<f64, String> {
    s.parse::<f64>()
        .map_err(|_| format!("{name} = {s:?} is not a number"))
}

fn parse_optional(name: &str, s: &str) -> Result<Option<f64>, String> {
    (!s.is_empty()).then(|| parse_number(name, s)).transpose()
}

fn parse_bool(name: &str, s: &str) -> Result<bool, String> {
    match s {
        "true" => Ok(true),
        "false" => Ok(false),
        _ => Err(format!("{name} = {s:?} is not true or false")),
    }
}

/// The result the [`RESULT_COLUMNS`] fields `f` describe (without checking that they are
/// written as [`row`] writes them: [`verify`] does).
fn result(f: &[String]) -> Result<RunResult, String> {
    let [
        outcome,
        time,
        cause,
        m @ ..,
        converged,
        holds,
        bound,
        _matches,
    ] = f
    else {
        return Err("too few result fields".into());
    };
    let num = |i: usize| parse_number(RESULT_COLUMNS[3 + i], &m[i]);
    let outcome = match outcome.as_str() {
        "stable" => Outcome::Stable(Metrics {
            max_dx_after: num(0)?,
            rms_dx: num(1)?,
            final_dx: num(2)?,
            max_df_after: num(3)?,
            max_observer_error_master: num(4)?,
            max_observer_error_slave: num(5)?,
            decay_rate: parse_optional(RESULT_COLUMNS[9], &m[6])?,
        }),
        "diverged" | "singular" => {
            let time = parse_optional("time_s", time)?.unwrap_or(f64::NAN);
            let cause = cause.clone();
            if outcome == "diverged" {
                Outcome::Diverged { time, cause }
            } else {
                Outcome::Singular { time, cause }
            }
        }
        "panicked" => Outcome::Panicked {
            message: cause.clone(),
        },
        other => {
            return Err(format!(
                "outcome {other:?} is not one of stable, diverged, singular, panicked"
            ));
        }
    };
    Ok(RunResult {
        outcome,
        converged: parse_bool("converged", converged)?,
        theorem_holds: parse_bool("theorem_holds", holds)?,
        rate_bound: parse_optional("rate_bound_per_s", bound)?,
    })
}

/// Checks that `line` is a row of `sweep` exactly as [`row`] writes it for its run: the
/// field count, a run index of the sweep, the values the sweep's seed draws for that run, and
/// results that read back and are written again to the same text. Returns the run.
pub fn verify(sweep: &Sweep, line: &str) -> Result<usize, String> {
    let f = split(line)?;
    let columns = 1 + sweep.parameters.len() + RESULT_COLUMNS.len();
    if f.len() != columns {
        return Err(format!("{} fields, the header has {columns}", f.len()));
    }
    let run = f[0]
        .parse::<usize>()
        .ok()
        .filter(|r| *r < sweep.runs())
        .ok_or_else(|| {
            format!(
                "run {:?} is not a run of this sweep (0 to {})",
                f[0],
                sweep.runs() - 1
            )
        })?;
    let r = result(&f[1 + sweep.parameters.len()..]).map_err(|e| format!("run {run}: {e}"))?;
    let expected = row(&sweep.draw(run), &r);
    if expected != line {
        let first = split(&expected)
            .unwrap_or_default()
            .iter()
            .zip(&f)
            .position(|(a, b)| a != b)
            .unwrap_or(0);
        let name = header(sweep);
        let name = split(&name).unwrap_or_default();
        return Err(format!(
            "run {run}: column {} is {:?}, not what this sweep writes there",
            name.get(first).map_or("?", String::as_str),
            f[first]
        ));
    }
    Ok(run)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fields_round_trip_through_split() {
        let fields = ["12", "a,b", "say \"hi\"", "", "1e-7"];
        let line: Vec<String> = fields.iter().map(|f| field(f)).collect();
        assert_eq!(split(&line.join(",")).unwrap(), fields);
        assert_eq!(number(0.1), "0.1");
        assert_eq!(number(1e-7), "1e-7");
        assert_eq!(number(2.0), "2.0");
        // A line break in free text becomes a space: the row stays one line.
        assert_eq!(field("two\nlines"), "two lines");
        assert_eq!(field("a,\r\nb"), "\"a,  b\"");
    }

    #[test]
    fn malformed_quotes_are_refused() {
        assert!(split("1,\"open").unwrap_err().contains("unclosed"));
        assert!(split("1,\"a\"b").unwrap_err().contains("quote inside"));
        assert!(split("1,a\"b").unwrap_err().contains("quote inside"));
        assert_eq!(split("\"\"").unwrap(), [""]);
    }
}
