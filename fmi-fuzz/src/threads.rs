//! The thread-determinism check: 8 threads, each with its own instances of the packaged FMU,
//! must produce exactly (bit for bit) what one thread produces running the same sequences one
//! after the other: every status, every Real returned, every logged message.

use crate::executor::Executor;
use crate::fmu::FmuFile;
use crate::oracle::status as st;
use crate::sequences;
use std::sync::Barrier;

/// Everything observable of one sequence.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct Trace {
    /// Per call: function index, status (or `u64::MAX`), then the Real values' bits.
    pub calls: Vec<Vec<u64>>,
    /// Every message: status, category, text (instance names included).
    pub messages: Vec<String>,
}

impl Trace {
    /// Number of Real values recorded.
    pub fn values(&self) -> usize {
        self.calls.iter().map(|c| c.len() - 2).sum()
    }
}

/// Runs one sequence and records its trace; any finding or failed status is an error.
pub fn trace(fmu: &FmuFile, seed: u64, steps: usize) -> Result<Trace, String> {
    let mut exec = Executor::new(fmu).map_err(|e| e.to_string())?;
    exec.keep_messages = true;
    let mut t = Trace::default();
    let mut envs = Vec::new();
    for (i, action) in sequences::determinism(fmu, seed, steps).iter().enumerate() {
        // Collect the messages of instances about to be freed.
        if let crate::action::Call::FreeInstance { inst: Some(s) } = action.call
            && let Some(m) = exec.world.instance(s)
        {
            envs.extend(m.env.take_kept());
        }
        let o = exec.execute(action);
        if o.skipped || !o.findings.is_empty() || !o.status.is_none_or(st::succeeded) {
            return Err(format!(
                "seed {seed}, call #{i} {}: status {:?}, findings {:?}",
                o.func,
                o.status.map(st::name),
                o.findings
                    .iter()
                    .map(ToString::to_string)
                    .collect::<Vec<_>>()
            ));
        }
        let mut row = vec![o.func as u64, o.status.map_or(u64::MAX, u64::from)];
        row.extend(o.values);
        t.calls.push(row);
    }
    t.messages = envs
        .into_iter()
        .map(|m| {
            format!(
                "{} {} {}: {}",
                m.instance_name, m.status, m.category, m.text
            )
        })
        .collect();
    Ok(t)
}

/// The first difference between two traces, if any.
pub fn first_difference(a: &Trace, b: &Trace) -> Option<String> {
    if let Some(i) =
        (0..a.calls.len().max(b.calls.len())).find(|&i| a.calls.get(i) != b.calls.get(i))
    {
        return Some(format!(
            "call #{i}: {:?} vs {:?}",
            a.calls.get(i),
            b.calls.get(i)
        ));
    }
    if let Some(i) = (0..a.messages.len().max(b.messages.len()))
        .find(|&i| a.messages.get(i) != b.messages.get(i))
    {
        return Some(format!(
            "message #{i}: {:?} vs {:?}",
            a.messages.get(i),
            b.messages.get(i)
        ));
    }
    None
}

/// What the check compared.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ThreadReport {
    /// Threads.
    pub threads: usize,
    /// Calls per thread.
    pub calls: usize,
    /// Real values compared per round.
    pub values: usize,
    /// Messages compared per round.
    pub messages: usize,
    /// Concurrent rounds.
    pub rounds: usize,
}

/// Runs `threads` sequences one after the other, then `rounds` times concurrently (all
/// threads released together by a barrier), and requires identical traces. Also requires the
/// check not to be vacuous: sequences of different seeds differ, and outputs change over time.
pub fn check(
    fmu: &FmuFile,
    threads: usize,
    steps: usize,
    rounds: usize,
) -> Result<ThreadReport, String> {
    let seeds: Vec<u64> = (0..threads as u64).collect();
    let serial: Vec<Trace> = seeds
        .iter()
        .map(|&s| trace(fmu, s, steps))
        .collect::<Result<_, _>>()?;
    if threads > 1 && first_difference(&serial[0], &serial[1]).is_none() {
        return Err(
            "sequences of different seeds gave identical traces: the comparison would not \
                    show a thread mixing up instances"
                .into(),
        );
    }
    let reads: Vec<&Vec<u64>> = serial[0]
        .calls
        .iter()
        .filter(|c| c[0] == crate::oracle::Func::GetReal as u64)
        .collect();
    if reads.len() < 2 || reads.first() == reads.last() {
        return Err("the outputs never change over the sequence: nothing to compare".into());
    }
    for round in 0..rounds {
        let barrier = Barrier::new(threads);
        let parallel: Vec<Result<Trace, String>> = std::thread::scope(|scope| {
            let handles: Vec<_> = seeds
                .iter()
                .map(|&s| {
                    let barrier = &barrier;
                    scope.spawn(move || {
                        barrier.wait();
                        trace(fmu, s, steps)
                    })
                })
                .collect();
            handles
                .into_iter()
                .map(|h| h.join().unwrap_or_else(|_| Err("thread panicked".into())))
                .collect()
        });
        for (s, (p, one)) in parallel.into_iter().zip(&serial).enumerate() {
            let p = p?;
            if let Some(d) = first_difference(one, &p) {
                return Err(format!(
                    "round {round}, thread {s}: concurrent run differs from the single-thread run at {d}"
                ));
            }
        }
    }
    Ok(ThreadReport {
        threads,
        calls: serial[0].calls.len(),
        values: serial.iter().map(Trace::values).sum(),
        messages: serial.iter().map(|t| t.messages.len()).sum(),
        rounds,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_one_ulp_difference_is_found() {
        let a = Trace {
            calls: vec![vec![10, 0, 1.0f64.to_bits()]],
            messages: vec!["m".into()],
        };
        let mut b = a.clone();
        assert!(first_difference(&a, &b).is_none());
        b.calls[0][2] = f64::from_bits(1.0f64.to_bits() + 1).to_bits();
        assert!(first_difference(&a, &b).unwrap().contains("call #0"));
        let mut c = a.clone();
        c.messages.push("extra".into());
        assert!(first_difference(&a, &c).unwrap().contains("message #1"));
    }
}
