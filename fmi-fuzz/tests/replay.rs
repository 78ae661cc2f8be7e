//! The fuzzer is reproducible: a seed gives the same sequence, and replaying the recorded
//! sequence gives the same findings, in a fresh process each time.

mod common;

use fmi_fuzz::replay::{self, Header};
use fmi_fuzz::supervisor::{ChildMode, ChildSpec, run_child};
use std::path::PathBuf;

fn exe() -> PathBuf {
    PathBuf::from(env!("CARGO_BIN_EXE_fmi-fuzz"))
}

#[test]
fn a_seed_reproduces_its_sequence_and_a_replay_its_findings() {
    for fmu in common::packaged_fmus() {
        let spec = |mode| ChildSpec {
            exe: exe(),
            fmu: fmu.clone(),
            mode,
            keep_going: true,
            watchdog_secs: 10.0,
            unpacked: None,
        };
        let generate = ChildMode::Generate {
            seed: 42,
            epoch: 3,
            calls: 1500,
            millis: None,
        };
        let a = run_child(&spec(generate.clone())).unwrap();
        let b = run_child(&spec(generate)).unwrap();
        assert_eq!(
            a.actions,
            b.actions,
            "{}: same seed, same calls",
            fmu.display()
        );
        // All calls ran, or the epoch ended at a finding that leaves memory undefined.
        let ended_early = a.summary.tainted || a.end != fmi_fuzz::supervisor::End::Completed;
        assert!(
            a.actions.len() == 1500 || (ended_early && !a.findings.is_empty()),
            "{} calls, end {:?}",
            a.actions.len(),
            a.end
        );
        let dir = fmi2_import::archive::TempDir::new("fmi-fuzz-replay-test").unwrap();
        let file = dir.path().join("seq.jsonl");
        let header = Header {
            fmi_fuzz_replay: replay::FORMAT,
            model_identifier: String::new(),
            seed: Some(42),
            epoch: Some(3),
            note: String::new(),
        };
        replay::write(&file, &header, &a.actions).unwrap();
        let r = run_child(&spec(ChildMode::Replay(file))).unwrap();
        let first_diff = r.actions.iter().zip(&a.actions).position(|(x, y)| x != y);
        assert_eq!(
            (r.actions.len(), first_diff),
            (a.actions.len(), None),
            "replay {:?} vs generated {:?}; ends {:?} / {:?}",
            first_diff.map(|i| &r.actions[i]),
            first_diff.map(|i| &a.actions[i]),
            r.end,
            a.end
        );
        let keys = |f: &[fmi_fuzz::Finding]| -> Vec<(String, Option<u64>)> {
            f.iter().map(|f| (f.key(), f.index)).collect()
        };
        assert_eq!(keys(&r.findings), keys(&a.findings), "{}", fmu.display());
        assert_eq!(r.features, a.features);
        // A different epoch is a different sequence.
        let c = run_child(&spec(ChildMode::Generate {
            seed: 42,
            epoch: 4,
            calls: 1500,
            millis: None,
        }))
        .unwrap();
        let n = c.actions.len().min(a.actions.len()).min(50);
        assert!(n >= 2, "{n}");
        assert_ne!(c.actions[..n], a.actions[..n]);
    }
}
