//! Expected findings: known defects of a given FMU binary, listed in a TOML file, that a run
//! reports but does not fail on (used while a fix is pending; strict mode uses no file).
//!
//! ```toml
//! [[finding]]
//! fmu = "dob_teleop"                 # modelIdentifier
//! invariant = "invalid-state-accepted"
//! function = "fmi2SetFMUstate"
//! defect = "what is wrong, and where it is fixed"
//! ```

use crate::error::FuzzError;
use crate::finding::{Finding, invariant as inv};
use crate::oracle::Func;
use serde::Deserialize;
use std::collections::BTreeMap;
use std::path::Path;

/// One expected finding.
#[derive(Debug, Clone, PartialEq, Eq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Expected {
    /// `modelIdentifier` of the FMU.
    pub fmu: String,
    /// The invariant name.
    pub invariant: String,
    /// The FMI function.
    pub function: String,
    /// The known defect.
    pub defect: String,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct ExpectFile {
    #[serde(default)]
    finding: Vec<Expected>,
}

const KNOWN: [&str; 21] = [
    inv::CRASH,
    inv::HANG,
    inv::FATAL,
    inv::STATUS_OUT_OF_RANGE,
    inv::LOG_MISSING,
    inv::ILLEGAL_CALL_STATUS,
    inv::UNSUPPORTED_CALL_STATUS,
    inv::NON_FINITE_OUTPUT,
    inv::INVALID_OUTPUT,
    inv::BUFFER_OVERRUN,
    inv::SMALL_BUFFER_ACCEPTED,
    inv::INVALID_STATE_ACCEPTED,
    inv::INVALID_INSTANTIATION_ACCEPTED,
    inv::VALID_INSTANTIATION_REFUSED,
    inv::STEP_PAST_STOP_ACCEPTED,
    inv::NULL_INSTANCE_STATUS,
    inv::UNEXPECTED_PENDING,
    inv::ALIAS_MISMATCH,
    inv::IDENTITY,
    inv::COVERAGE,
    "memcheck-*",
];

/// The expectation list (empty: strict).
#[derive(Debug, Clone, Default)]
pub struct Expectations {
    entries: Vec<Expected>,
}

impl Expectations {
    /// No expectations: every finding fails.
    pub fn strict() -> Self {
        Self::default()
    }

    /// Reads a file; unknown keys, invariants and functions are errors naming the entry.
    pub fn load(path: &Path) -> Result<Self, FuzzError> {
        let text = std::fs::read_to_string(path).map_err(|e| FuzzError::io(path, e))?;
        Self::parse(&text).map_err(|message| FuzzError::Format {
            path: path.display().to_string(),
            message,
        })
    }

    fn parse(text: &str) -> Result<Self, String> {
        let file: ExpectFile = toml::from_str(text).map_err(|e| e.to_string())?;
        for (i, e) in file.finding.iter().enumerate() {
            let known = KNOWN.contains(&e.invariant.as_str())
                || e.invariant
                    .strip_prefix("memcheck-")
                    .is_some_and(|k| !k.is_empty());
            if !known {
                return Err(format!(
                    "finding #{}: unknown invariant {:?} (known: {})",
                    i + 1,
                    e.invariant,
                    KNOWN.join(", ")
                ));
            }
            if Func::from_name(&e.function).is_none() && e.function != "-" {
                return Err(format!(
                    "finding #{}: {:?} is not an FMI 2.0 co-simulation function",
                    i + 1,
                    e.function
                ));
            }
        }
        Ok(Self {
            entries: file.finding,
        })
    }

    /// The entry that covers `f` on FMU `fmu`.
    pub fn matching(&self, fmu: &str, f: &Finding) -> Option<&Expected> {
        self.entries
            .iter()
            .find(|e| e.fmu == fmu && e.invariant == f.invariant && e.function == f.function)
    }
}

/// The outcome of comparing findings with the expectations.
#[derive(Debug, Clone, Default)]
pub struct Verdict {
    /// Findings no entry covers (each with its count): these fail the run.
    pub unexpected: Vec<(Finding, u64)>,
    /// Entries that occurred, with the number of occurrences.
    pub expected: Vec<(Expected, u64)>,
    /// Entries for this FMU and checker that did not occur.
    pub not_observed: Vec<Expected>,
}

impl Verdict {
    /// Whether nothing unexpected occurred.
    pub fn passed(&self) -> bool {
        self.unexpected.is_empty()
    }

    /// Prints the verdict for people.
    pub fn print(&self, what: &str) {
        for (e, n) in &self.expected {
            println!(
                "  expected (known defect, {n}x): [{}] {}: {}",
                e.invariant, e.function, e.defect
            );
        }
        for e in &self.not_observed {
            println!(
                "  expected but not observed in this run (fixed, or not reached): [{}] {}",
                e.invariant, e.function
            );
        }
        for (f, n) in &self.unexpected {
            println!("  UNEXPECTED ({n}x): {f}");
        }
        println!(
            "{what}: {}",
            if self.passed() {
                "PASS"
            } else {
                "FAIL (unexpected findings)"
            }
        );
    }
}

/// Compares `findings` (first occurrence per key, with counts) with `exp` for FMU `fmu`.
/// `memcheck` selects which entries count as "not observed": valgrind ones or the others.
pub fn judge(
    exp: &Expectations,
    fmu: &str,
    findings: &[(Finding, u64)],
    memcheck: bool,
) -> Verdict {
    let mut v = Verdict::default();
    let mut hit: BTreeMap<usize, u64> = BTreeMap::new();
    for (f, n) in findings {
        match exp.matching(fmu, f) {
            Some(e) => {
                let i = exp
                    .entries
                    .iter()
                    .position(|x| x == e)
                    .expect("from the list");
                *hit.entry(i).or_default() += n;
            }
            None => v.unexpected.push((f.clone(), *n)),
        }
    }
    for (i, e) in exp.entries.iter().enumerate() {
        if e.fmu != fmu || e.invariant.starts_with("memcheck-") != memcheck {
            continue;
        }
        match hit.get(&i) {
            Some(n) => v.expected.push((e.clone(), *n)),
            None => v.not_observed.push(e.clone()),
        }
    }
    v
}

#[cfg(test)]
mod tests {
    use super::*;

    const FILE: &str = r#"
[[finding]]
fmu = "m"
invariant = "invalid-state-accepted"
function = "fmi2SetFMUstate"
defect = "stale tag"

[[finding]]
fmu = "m"
invariant = "memcheck-Leak_DefinitelyLost"
function = "fmi2GetFMUstate"
defect = "leak"
"#;

    #[test]
    fn expected_findings_pass_and_others_fail() {
        let exp = Expectations::parse(FILE).unwrap();
        let known = Finding::new(inv::INVALID_STATE_ACCEPTED, "fmi2SetFMUstate", "x");
        let other = Finding::new(inv::FATAL, "fmi2DoStep", "y");
        let v = judge(&exp, "m", &[(known.clone(), 3)], false);
        assert!(v.passed());
        assert_eq!(v.expected.len(), 1);
        assert!(
            v.not_observed.is_empty(),
            "memcheck entries are not this checker's"
        );
        let v = judge(&exp, "m", &[(known.clone(), 1), (other, 1)], false);
        assert!(!v.passed());
        // Another FMU is strict.
        assert!(!judge(&exp, "plant", &[(known, 1)], false).passed());
        let v = judge(&exp, "m", &[], true);
        assert_eq!(v.not_observed.len(), 1);
    }

    #[test]
    fn typos_in_the_file_are_named() {
        let e = Expectations::parse(&FILE.replace("invalid-state-accepted", "invalid-state"))
            .unwrap_err();
        assert!(e.contains("invalid-state"), "{e}");
        let e =
            Expectations::parse(&FILE.replace("fmi2SetFMUstate", "fmi2SetFmuState")).unwrap_err();
        assert!(e.contains("fmi2SetFmuState"), "{e}");
        let e = Expectations::parse(&FILE.replace("defect =", "defects =")).unwrap_err();
        assert!(e.contains("defects"), "{e}");
    }
}
