//! The one fuzz driver every reader shares: inputs made deterministically from seeds, each
//! read under the invariants, findings reported with what reproduces them.
//!
//! Input `index` of a target is a pure function of `(seed, target, index)`: one of the
//! target's seed files (the shipped files), mutated one to four times by the target's
//! structured mutator ([`Target::mutate`]). So a finding is reproduced by its three numbers
//! alone ([`input`]), and the long run's supervisor regenerates the input that killed a
//! worker from the index the worker announced.
//!
//! The invariants ([`check`]): reading an input never panics (a panic is caught and is a
//! finding), finishes within the time bound, and either accepts the input (after which the
//! target checks what it promises of accepted input, e.g. finite values within limits) or
//! refuses it with a message that names what was wrong ([`names_something`]). An abort (stack
//! overflow, allocation failure) or a hang kills the process: the smoke test fails, the long
//! run's supervisor records the input.

use fmi_fuzz::rng::{Rng, epoch_seed};
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::time::{Duration, Instant};

/// What reading one input gave.
#[derive(Debug, Clone, PartialEq)]
pub enum Verdict {
    /// Accepted, and the accepted value keeps the reader's promises.
    Accepted,
    /// Refused with this message.
    Refused(String),
    /// Accepted, but a promise is broken (the message says which).
    Broken(String),
}

/// One reader under test.
pub trait Target: Sync {
    /// Short name (reports, `--target`).
    fn name(&self) -> &'static str;
    /// The near-valid starting points: the shipped files (never empty).
    fn seeds(&self) -> &[Vec<u8>];
    /// One structured mutation of `input` (aware of its format).
    fn mutate(&self, input: &[u8], rng: &mut Rng) -> Vec<u8>;
    /// Reads `input` with the reader under test.
    fn read(&self, input: &[u8]) -> Verdict;
    /// Whether a refusal message names what was wrong (default: [`names_something`]).
    fn names(&self, message: &str) -> bool {
        names_something(message)
    }
}

/// What is wrong with one input's reading.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Kind {
    /// The reader panicked (the message).
    Panic,
    /// Longer than the time bound.
    Slow,
    /// A refusal whose message names nothing.
    Unnamed,
    /// Accepted, but a promise is broken.
    Broken,
}

/// An input that broke an invariant.
#[derive(Debug, Clone)]
pub struct Finding {
    /// The target's name.
    pub target: &'static str,
    /// The input's index (with the seed, it reproduces the input).
    pub index: u64,
    /// What went wrong.
    pub kind: Kind,
    /// The panic, refusal or broken promise.
    pub message: String,
    /// The input.
    pub input: Vec<u8>,
}

impl std::fmt::Display for Finding {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{} input {}: {:?}: {}",
            self.target, self.index, self.kind, self.message
        )
    }
}

/// A generic test that a message names something: more than a word, and a place or a
/// subject — a key or path (`a.b`, `a/b`), a qualified XML name (`osp:Element`), a quoted
/// name, a `line`/`column`/`field`/`at` position, or `subject: problem`.
pub fn names_something(message: &str) -> bool {
    let m = message.trim();
    m.len() >= 12
        && (m.contains(['`', '"', '\''])
            || m.contains(": ")
            || ["line ", "column ", "field ", " at ", "byte"]
                .iter()
                .any(|w| m.contains(w))
            || m.split_whitespace().any(|w| {
                w.len() > 2
                    && w.trim_matches(|c: char| !c.is_alphanumeric())
                        .contains(['.', '/', '_', ':'])
            }))
}

/// The generator of input `index` of `target` under `seed`.
fn rng_for(seed: u64, target: &str, index: u64) -> Rng {
    let name = target.bytes().fold(0xcbf2_9ce4_8422_2325u64, |h, b| {
        (h ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01b3)
    });
    Rng::new(epoch_seed(seed ^ name, index))
}

/// Input `index` of `target` under `seed`: a seed file mutated one to four times.
pub fn input(target: &dyn Target, seed: u64, index: u64) -> Vec<u8> {
    let mut rng = rng_for(seed, target.name(), index);
    let mut bytes = rng.pick(target.seeds()).clone();
    for _ in 0..1 + rng.below(4) {
        bytes = target.mutate(&bytes, &mut rng);
    }
    bytes
}

/// A panic's message.
fn panic_text(payload: &(dyn std::any::Any + Send)) -> String {
    payload
        .downcast_ref::<&str>()
        .map(|s| (*s).to_owned())
        .or_else(|| payload.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "a panic without a message".into())
}

/// Reads `input` with `target` under the invariants: its verdict if it keeps them (accepted,
/// or refused naming what was wrong), else what broke. (A panic is caught; the global panic
/// hook still prints it, which a caller may silence.)
pub fn check(
    target: &dyn Target,
    input: &[u8],
    bound: Duration,
) -> Result<Verdict, (Kind, String)> {
    let started = Instant::now();
    let verdict = catch_unwind(AssertUnwindSafe(|| target.read(input)));
    let took = started.elapsed();
    let verdict = match verdict {
        Err(payload) => {
            return Err((Kind::Panic, panic_text(payload.as_ref())));
        }
        Ok(Verdict::Broken(m)) => return Err((Kind::Broken, m)),
        Ok(Verdict::Refused(m)) if !target.names(&m) => return Err((Kind::Unnamed, m)),
        Ok(v) => v,
    };
    if took > bound {
        return Err((
            Kind::Slow,
            format!(
                "{:.3} s, more than the {:.3} s bound",
                took.as_secs_f64(),
                bound.as_secs_f64()
            ),
        ));
    }
    Ok(verdict)
}

/// Counts of a run over one target.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Stats {
    /// Inputs read.
    pub inputs: u64,
    /// Of which accepted.
    pub accepted: u64,
    /// Time taken (s).
    pub seconds: f64,
}

/// Reads inputs `from..to` of `target` under `seed`, calling `before(index)` before each
/// (the long run announces it) and `found` for each finding.
pub fn run(
    target: &dyn Target,
    seed: u64,
    range: std::ops::Range<u64>,
    bound: Duration,
    before: &mut dyn FnMut(u64),
    found: &mut dyn FnMut(Finding),
) -> Stats {
    let started = Instant::now();
    let mut stats = Stats::default();
    for index in range {
        before(index);
        // A mutator's own panic is a finding too (of the fuzzer, not the reader), never an
        // unexplained end of the run.
        let bytes = match catch_unwind(AssertUnwindSafe(|| input(target, seed, index))) {
            Ok(bytes) => bytes,
            Err(payload) => {
                found(Finding {
                    target: target.name(),
                    index,
                    kind: Kind::Panic,
                    message: format!("the mutator panicked: {}", panic_text(payload.as_ref())),
                    input: Vec::new(),
                });
                continue;
            }
        };
        stats.inputs += 1;
        match check(target, &bytes, bound) {
            Ok(Verdict::Accepted) => stats.accepted += 1,
            Ok(_) => {}
            Err((kind, message)) => found(Finding {
                target: target.name(),
                index,
                kind,
                message,
                input: bytes,
            }),
        }
    }
    stats.seconds = started.elapsed().as_secs_f64();
    stats
}

/// Byte-level mutations for any format: flip, set, insert, delete, duplicate or cut.
pub fn mutate_bytes(input: &[u8], rng: &mut Rng) -> Vec<u8> {
    let mut b = input.to_vec();
    if b.is_empty() {
        b.push(rng.below(256) as u8);
        return b;
    }
    let at = rng.index(b.len());
    match rng.below(6) {
        0 => b[at] ^= 1 << rng.below(8),
        1 => b[at] = *rng.pick(&[0u8, 0xff, b'0', b'9', b'"', b'\n', b'[', b'<', b'=', b',']),
        2 => b.insert(at, rng.below(256) as u8),
        3 => {
            b.remove(at);
        }
        4 => {
            let end = (at + 1 + rng.index(64)).min(b.len());
            let chunk = b[at..end].to_vec();
            b.splice(at..at, chunk);
        }
        _ => b.truncate(at),
    }
    b
}

/// Numbers that break readers: zero, signs, limits, the edges of `f64` and of integers.
pub const INTERESTING_REALS: [f64; 16] = [
    0.0,
    -0.0,
    -1.0,
    1e-300,
    5e-324,
    1e-9,
    1e9,
    1e10,
    1e300,
    f64::MAX,
    f64::INFINITY,
    f64::NEG_INFINITY,
    f64::NAN,
    0.5,
    3.0,
    1e5,
];

/// Integers that break readers (counts, indices, sizes).
pub const INTERESTING_INTEGERS: [i64; 10] = [
    0,
    -1,
    1,
    2,
    255,
    65_536,
    100_000_000_000,
    4_611_686_018_427_387_905,
    i64::MAX,
    i64::MIN,
];

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn messages_that_name_something() {
        assert!(names_something("simulation.step: 1e-300 s is too small"));
        assert!(names_something(
            "unknown field `bogus`, expected one of ..."
        ));
        assert!(names_something("TOML parse error at line 3, column 5"));
        assert!(names_something(
            "DefaultExperiment has no osp:FixedStepAlgorithm baseStepSize"
        ));
        assert!(!names_something("something went wrong here:"));
        assert!(!names_something("invalid"));
        assert!(!names_something(""));
        assert!(!names_something("something went wrong here"));
    }

    struct Echo(Vec<Vec<u8>>);

    impl Target for Echo {
        fn name(&self) -> &'static str {
            "echo"
        }
        fn seeds(&self) -> &[Vec<u8>] {
            &self.0
        }
        fn mutate(&self, input: &[u8], rng: &mut Rng) -> Vec<u8> {
            mutate_bytes(input, rng)
        }
        fn read(&self, input: &[u8]) -> Verdict {
            match input.first() {
                Some(0) => panic!("zero"),
                Some(1) => Verdict::Refused("bad".into()),
                _ => Verdict::Accepted,
            }
        }
    }

    #[test]
    fn inputs_are_reproducible_and_findings_classified() {
        let t = Echo(vec![b"hello".to_vec()]);
        assert_eq!(input(&t, 7, 42), input(&t, 7, 42));
        assert_ne!(input(&t, 7, 42), input(&t, 8, 42));
        let hook = std::panic::take_hook();
        std::panic::set_hook(Box::new(|_| {}));
        let bound = Duration::from_secs(5);
        assert_eq!(check(&t, &[0], bound).unwrap_err().0, Kind::Panic);
        std::panic::set_hook(hook);
        assert_eq!(check(&t, &[1], bound).unwrap_err().0, Kind::Unnamed);
        assert_eq!(check(&t, &[2], bound), Ok(Verdict::Accepted));
        assert_eq!(check(&t, &[2], Duration::ZERO).unwrap_err().0, Kind::Slow);
    }
}
