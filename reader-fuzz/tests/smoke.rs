//! The smoke run of the reader fuzzers: 21,025 inputs over every reader, seed 1, each within
//! a time bound, none panicking, aborting or hanging, every refusal naming what was wrong.
//! (The long run is the `reader-fuzz` command.)

use reader_fuzz::driver::{Finding, run};
use reader_fuzz::targets;
use std::time::Duration;

/// Inputs per unit of a target's weight: weights 6, 4, 4, 3, 3, 3 and 1 for each of the six
/// FMU state targets make 29 units, 29 × 725 = 21,025 ≥ 21,000 inputs.
const PER_WEIGHT: u64 = 725;

#[test]
fn every_reader_keeps_the_invariants_on_mutated_shipped_files() {
    // The bound is per input: parsing and validating takes microseconds to milliseconds, a
    // journal or an FMU state a few; 5 s leaves room for a loaded machine and a debug build.
    let bound = Duration::from_secs(5);
    let mut findings: Vec<Finding> = Vec::new();
    let mut total = 0;
    let mut report = String::new();
    let mut one_sided = Vec::new();
    let hook = std::panic::take_hook();
    std::panic::set_hook(Box::new(|_| {})); // a panic is a finding, reported below
    for (t, weight) in targets::all() {
        let n = weight * PER_WEIGHT;
        let stats = run(&*t, 1, 0..n, bound, &mut |_| {}, &mut |f| findings.push(f));
        total += stats.inputs;
        report.push_str(&format!(
            "{:>30}: {:>6} inputs, {:>6} accepted, {:.1} s\n",
            t.name(),
            stats.inputs,
            stats.accepted,
            stats.seconds
        ));
        // A fuzzer that accepts nothing or refuses nothing explores one side only.
        if stats.accepted == 0 || stats.accepted == stats.inputs {
            one_sided.push(t.name());
        }
    }
    std::panic::set_hook(hook);
    eprintln!("{report}{total} inputs");
    let shown: Vec<String> = findings.iter().take(20).map(|f| f.to_string()).collect();
    assert!(
        findings.is_empty(),
        "{} findings:\n{}",
        findings.len(),
        shown.join("\n")
    );
    assert!(
        one_sided.is_empty(),
        "only accepted or only refused: {one_sided:?}\n{report}"
    );
    assert!(total >= 21_000);
}
