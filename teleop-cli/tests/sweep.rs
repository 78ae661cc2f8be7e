//! `teleop sweep` end to end: determinism across thread counts, resume after a kill, errors
//! naming the key (std::process::Command only, short runs).

mod support;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};
use support::{TempDir, text};

fn paper() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios/paper.toml")
}

/// A small sweep: `samples` sampled runs of `duration` s with the W-method plant.
fn sweep_text(samples: usize, duration: f64) -> String {
    format!(
        "name = \"small\"\nbase = \"{}\"\nsamples = {samples}\nseed = 99\n\
         [set.simulation]\nmode = \"sampled\"\nintegrator = \"rosenbrock\"\nstep = 1e-3\n\
         duration = {duration}\noutput_interval = 1e-2\n\
         [set.summary]\nsettle_time = {}\n\
         [set.controller.filters]\nacceleration_hz = 20.0\nforce_hz = 20.0\n\
         [[parameter]]\nkey = \"hand.mass\"\ndistribution = \"uniform\"\nlow = 5.0\nhigh = 15.0\n\
         [[parameter]]\nname = \"velocity_gain\"\nkeys = [\"controller.gains.kmv\", \"controller.gains.ksv\"]\n\
         distribution = \"list\"\nvalues = [0.5, 10.0]\n",
        paper().display(),
        duration / 2.0
    )
}

fn teleop(args: &[&std::ffi::OsStr], threads: Option<&str>) -> Output {
    let mut c = Command::new(env!("CARGO_BIN_EXE_teleop"));
    c.args(args);
    if let Some(t) = threads {
        c.env("RAYON_NUM_THREADS", t);
    }
    c.output().expect("the teleop binary runs")
}

fn sweep(file: &Path, out: &Path, threads: Option<&str>) -> Output {
    teleop(
        &[
            "sweep".as_ref(),
            file.as_os_str(),
            "--out".as_ref(),
            out.as_os_str(),
        ],
        threads,
    )
}

#[test]
fn runs_csv_is_the_same_on_one_and_two_threads() {
    let tmp = TempDir::new("threads");
    let file = tmp.0.join("small.toml");
    std::fs::write(&file, sweep_text(12, 1.0)).unwrap();
    let (a, b) = (tmp.0.join("one"), tmp.0.join("two"));
    for (dir, threads) in [(&a, "1"), (&b, "2")] {
        let o = sweep(&file, dir, Some(threads));
        assert!(o.status.success(), "{}", text(&o.stderr));
        assert!(text(&o.stdout).contains(&format!("on {threads} threads")));
    }
    let ta = std::fs::read_to_string(a.join("runs.csv")).unwrap();
    let tb = std::fs::read_to_string(b.join("runs.csv")).unwrap();
    assert_eq!(ta, tb, "runs.csv differs between 1 and 2 threads");
    let lines: Vec<&str> = ta.lines().collect();
    assert_eq!(lines.len(), 13, "header and 12 runs");
    assert!(lines[0].starts_with("run,hand.mass,velocity_gain,outcome,"));
    for (k, l) in lines[1..].iter().enumerate() {
        let f: Vec<&str> = l.split(',').collect();
        assert_eq!(f[0], k.to_string(), "rows in run order");
        let mass: f64 = f[1].parse().unwrap();
        assert!((5.0..15.0).contains(&mass), "run {k}: hand.mass {mass}");
        assert!(f[2] == "0.5" || f[2] == "10.0");
        // Theorem 1 needs Kv = kmv > γ = 1: the 0.5 draws violate it, the 10.0 draws do not.
        let holds = f[f.len() - 3];
        assert_eq!(holds == "true", f[2] == "10.0", "run {k}: {l}");
    }
    assert!(
        !a.join("runs.journal").exists(),
        "the journal is removed when done"
    );
    for f in [
        "summary.md",
        "hist_max_dx_after_m.png",
        "scatter_hand_mass.png",
    ] {
        assert!(a.join(f).exists(), "{f}");
    }
}

#[test]
fn a_killed_sweep_resumes_and_loses_no_finished_run() {
    let tmp = TempDir::new("resume");
    let file = tmp.0.join("resume.toml");
    std::fs::write(&file, sweep_text(80, 2.0)).unwrap();
    let (cut, whole) = (tmp.0.join("cut"), tmp.0.join("whole"));
    let journal = cut.join("runs.journal");
    let mut child = Command::new(env!("CARGO_BIN_EXE_teleop"))
        .args([
            "sweep".as_ref(),
            file.as_os_str(),
            "--out".as_ref(),
            cut.as_os_str(),
        ])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    // Kill as soon as three runs are journaled (two header lines precede them).
    let start = Instant::now();
    loop {
        let n = std::fs::read_to_string(&journal).map_or(0, |t| t.lines().count());
        if n >= 5 {
            break;
        }
        assert!(start.elapsed() < Duration::from_secs(120), "no progress");
        std::thread::sleep(Duration::from_millis(2));
    }
    child.kill().unwrap();
    child.wait().unwrap();
    assert!(!cut.join("runs.csv").exists(), "killed before the end");
    let before = std::fs::read_to_string(&journal).unwrap();
    let finished: Vec<String> = before
        .lines()
        .skip(2)
        .filter(|l| before.contains(&format!("{l}\n")))
        .map(str::to_string)
        .collect();
    assert!(
        finished.len() >= 3 && finished.len() < 80,
        "{} runs done",
        finished.len()
    );
    // A kill in the middle of a write leaves a torn last line: it must be ignored.
    std::fs::write(&journal, format!("{before}79,12.5,10.0,sta")).unwrap();
    let o = sweep(&file, &cut, None);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let msg = text(&o.stdout);
    assert!(msg.contains("resumed from the journal"), "{msg}");
    let o = sweep(&file, &whole, None);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let resumed = std::fs::read_to_string(cut.join("runs.csv")).unwrap();
    let reference = std::fs::read_to_string(whole.join("runs.csv")).unwrap();
    assert_eq!(
        resumed, reference,
        "resumed sweep differs from an uninterrupted one"
    );
    for l in &finished {
        assert!(resumed.contains(l.as_str()), "finished run lost: {l}");
    }
}

#[test]
fn bad_sweep_files_are_rejected_naming_the_key() {
    let tmp = TempDir::new("bad");
    let out = tmp.0.join("out");
    let good = sweep_text(2, 0.2);
    let cases = [
        (
            good.replace("key = \"hand.mass\"", "key = \"hand.mas\""),
            "parameter[1].key (hand.mas)",
        ),
        (
            good.replace("low = 5.0\nhigh = 15.0", "low = 5.0"),
            "parameter[1].high",
        ),
        (good.replace("seed = 99", "seed = 99\nsamles = 3"), "samles"),
        (
            good.replace("values = [0.5, 10.0]", "values = []"),
            "parameter[2].values",
        ),
        (
            good.replace("mode = \"sampled\"", "mode = \"sample\""),
            "set",
        ),
        (
            good.replace("low = 5.0\nhigh = 15.0", "low = -15.0\nhigh = -5.0"),
            "hand.mass = -",
        ),
    ];
    for (text_in, want) in cases {
        let file = tmp.0.join("bad.toml");
        std::fs::write(&file, &text_in).unwrap();
        let o = sweep(&file, &out, None);
        assert_eq!(o.status.code(), Some(1), "{want}: {}", text(&o.stderr));
        let err = text(&o.stderr);
        assert!(
            err.contains(want) && err.contains("bad.toml"),
            "{want}: {err}"
        );
        assert!(!out.join("runs.csv").exists());
    }
    // An output directory holding another sweep's journal is refused, not mixed.
    let a = tmp.0.join("a.toml");
    std::fs::write(&a, &good).unwrap();
    std::fs::create_dir_all(&out).unwrap();
    std::fs::write(
        out.join("runs.journal"),
        "# teleop sweep other fingerprint 0 runs 1\n",
    )
    .unwrap();
    let o = sweep(&a, &out, None);
    assert_eq!(o.status.code(), Some(1));
    assert!(
        text(&o.stderr).contains("another sweep"),
        "{}",
        text(&o.stderr)
    );
}
