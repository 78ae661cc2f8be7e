//! Building a small replay corpus: short generated sequences chosen greedily for the coverage
//! features they add (weighted towards errors, restores, serialization round trips, re-entry,
//! stale and foreign FMU states).

use crate::error::FuzzError;
use crate::replay::{self, Header};
use crate::supervisor::{ChildMode, ChildSpec, run_child};
use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

/// The features a corpus exists for.
const KEY: [&str; 10] = [
    "restored",
    "serialized",
    "deserialized:",
    "reentry:",
    "stale-state",
    "foreign-state",
    "dd-aliased",
    "past-stop",
    "accepted-invalid",
    "refused",
];

fn weight(feature: &str) -> usize {
    if KEY.iter().any(|k| feature.contains(k)) {
        20
    } else if feature.contains("@?:") {
        1
    } else if [":fmi2Error", ":fmi2Warning", ":fmi2Discard"]
        .iter()
        .any(|k| feature.contains(k))
    {
        3
    } else {
        1
    }
}

/// Generates `seeds` candidate sequences of `length` calls on the FMU and writes up to
/// `max_files` of them (greedy weighted set cover of their features) into `out`.
pub fn build(
    exe: &Path,
    fmu: &Path,
    model: &str,
    out: &Path,
    seeds: u64,
    length: u64,
    max_files: usize,
) -> Result<Vec<PathBuf>, FuzzError> {
    let unpacked = crate::fmu::FmuFile::open(fmu)?;
    let mut candidates = Vec::new();
    for seed in 0..seeds {
        let r = run_child(&ChildSpec {
            exe: exe.to_path_buf(),
            fmu: fmu.to_path_buf(),
            mode: ChildMode::Generate {
                seed,
                epoch: 0,
                calls: length,
                millis: None,
            },
            keep_going: true,
            watchdog_secs: 10.0,
            unpacked: Some(unpacked.dir().to_path_buf()),
        })?;
        candidates.push((seed, r.actions, r.features));
    }
    let mut covered: BTreeSet<String> = BTreeSet::new();
    let mut written = Vec::new();
    while written.len() < max_files {
        let best = candidates
            .iter()
            .enumerate()
            .map(|(i, (_, _, f))| {
                let gain: usize = f.difference(&covered).map(|k| weight(k)).sum();
                (gain, i)
            })
            .max();
        let Some((gain, i)) = best else { break };
        if gain == 0 {
            break;
        }
        let (seed, actions, features) = candidates.swap_remove(i);
        let mut new: Vec<&String> = features
            .difference(&covered)
            .filter(|k| weight(k) > 1)
            .collect();
        new.sort_by_key(|k| std::cmp::Reverse(weight(k)));
        let note = format!(
            "corpus: seed {seed}, {} calls; new interesting features: {}",
            actions.len(),
            new.iter()
                .take(40)
                .map(|s| s.as_str())
                .collect::<Vec<_>>()
                .join(", ")
        );
        covered.extend(features);
        let path = out.join(format!("seed-{seed:04}.jsonl"));
        replay::write(
            &path,
            &Header {
                fmi_fuzz_replay: replay::FORMAT,
                model_identifier: model.to_owned(),
                seed: Some(seed),
                epoch: Some(0),
                note,
            },
            &actions,
        )?;
        written.push(path);
    }
    Ok(written)
}
