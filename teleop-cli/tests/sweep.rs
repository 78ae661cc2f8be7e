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

/// Starts `teleop sweep FILE --out OUT` and SIGKILLs it once `rows` runs are journaled (or,
/// with `rows = None`, after `after`), returning the journal's rows without their checksums.
fn kill_at(file: &Path, out: &Path, rows: Option<usize>, after: Duration) -> Vec<String> {
    let journal = out.join("runs.journal");
    let mut child = Command::new(env!("CARGO_BIN_EXE_teleop"))
        .args([
            "sweep".as_ref(),
            file.as_os_str(),
            "--out".as_ref(),
            out.as_os_str(),
        ])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let start = Instant::now();
    let journaled =
        || std::fs::read_to_string(&journal).map_or(0, |t| t.lines().count().saturating_sub(2));
    loop {
        let done = match rows {
            Some(n) => journaled() >= n,
            None => start.elapsed() >= after,
        };
        if done || child.try_wait().unwrap().is_some() {
            break;
        }
        assert!(start.elapsed() < Duration::from_secs(300), "no progress");
        std::thread::sleep(Duration::from_millis(1));
    }
    // `Child::kill` is SIGKILL on Unix: nothing of the sweep runs after it.
    let _ = child.kill();
    child.wait().unwrap();
    let text = std::fs::read_to_string(&journal).unwrap_or_default();
    text.split_inclusive('\n')
        .skip(2)
        .filter(|l| l.ends_with('\n'))
        .filter_map(|l| {
            l.trim_end()
                .rsplit_once(',')
                .map(|(row, _)| row.to_string())
        })
        .collect()
}

#[test]
fn a_sweep_killed_at_any_point_resumes_to_the_same_runs_csv() {
    let tmp = TempDir::new("resume");
    let file = tmp.0.join("resume.toml");
    std::fs::write(&file, sweep_text(24, 1.0)).unwrap();
    let whole = tmp.0.join("whole");
    let o = sweep(&file, &whole, None);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let reference = std::fs::read_to_string(whole.join("runs.csv")).unwrap();
    // Kill points: before the first run is journaled, after 1, 7 and 16 runs, and at fixed
    // times (which land anywhere: during a run, a journal write, the final table or report),
    // each resumed once; and one sweep killed at every point in turn, resumed each time.
    let points: [&[(Option<usize>, u64)]; 6] = [
        &[(Some(0), 0)],
        &[(Some(1), 0)],
        &[(Some(7), 0)],
        &[(Some(16), 0)],
        &[(None, 150)],
        &[
            (Some(2), 0),
            (None, 40),
            (Some(11), 0),
            (None, 400),
            (Some(23), 0),
        ],
    ];
    for (k, kills) in points.iter().enumerate() {
        let cut = tmp.0.join(format!("cut{k}"));
        let mut finished = Vec::new();
        for &(rows, ms) in kills.iter() {
            finished.extend(kill_at(&file, &cut, rows, Duration::from_millis(ms)));
        }
        let o = sweep(&file, &cut, None);
        assert!(o.status.success(), "{kills:?}: {}", text(&o.stderr));
        let resumed = std::fs::read_to_string(cut.join("runs.csv")).unwrap();
        assert_eq!(
            resumed, reference,
            "killed at {kills:?}: the resumed sweep differs from an uninterrupted one"
        );
        for l in &finished {
            assert!(resumed.contains(l.as_str()), "finished run lost: {l}");
        }
    }
}

#[test]
fn a_torn_or_tampered_journal_row_is_run_again() {
    let tmp = TempDir::new("tamper");
    let file = tmp.0.join("tamper.toml");
    std::fs::write(&file, sweep_text(6, 0.4)).unwrap();
    let whole = tmp.0.join("whole");
    assert!(sweep(&file, &whole, None).status.success());
    let reference = std::fs::read_to_string(whole.join("runs.csv")).unwrap();
    let cut = tmp.0.join("cut");
    kill_at(&file, &cut, Some(4), Duration::ZERO);
    let journal = cut.join("runs.journal");
    let lines: Vec<String> = std::fs::read_to_string(&journal)
        .unwrap()
        .lines()
        .map(str::to_string)
        .collect();
    assert!(lines.len() >= 6, "{lines:?}");
    // Was: a row edited to zero error metrics went into runs.csv unchanged. Now its checksum
    // fails and its run runs again; a row with a line break inside, and a torn last line,
    // likewise.
    let mut forged: Vec<String> = lines[2].split(',').map(str::to_string).collect();
    for f in forged.iter_mut().skip(6).take(6) {
        if !f.is_empty() {
            *f = "0.0".into();
        }
    }
    if forged.join(",") == lines[2] {
        // Not a stable run (no metrics): claim it converged instead.
        let c = forged.len() - 5;
        forged[c] = "true".into();
    }
    let edited = [
        lines[0].clone(),
        lines[1].clone(),
        forged.join(","),
        format!("{}\n{}", &lines[3][..10], &lines[3][10..]),
        lines[4].clone(),
        lines[5][..20].to_string(),
    ];
    std::fs::write(&journal, edited.join("\n")).unwrap();
    let o = sweep(&file, &cut, None);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let msg = text(&o.stdout);
    assert!(
        msg.contains("not trusted, their runs were run again") && msg.contains("checksum"),
        "{msg}"
    );
    assert!(msg.contains("incomplete (cut off)"), "{msg}");
    assert_eq!(
        std::fs::read_to_string(cut.join("runs.csv")).unwrap(),
        reference
    );
}

#[test]
fn an_unwritable_out_is_a_clear_error() {
    let tmp = TempDir::new("unwritable");
    let file = tmp.0.join("s.toml");
    std::fs::write(&file, sweep_text(2, 0.2)).unwrap();
    // A directory below a regular file cannot be created, even by root.
    let blocker = tmp.0.join("a-file");
    std::fs::write(&blocker, "x").unwrap();
    let o = sweep(&file, &blocker.join("out"), None);
    assert_eq!(o.status.code(), Some(1));
    let err = text(&o.stderr);
    assert!(
        err.contains("a-file/out") && err.contains("Not a directory"),
        "{err}"
    );
    // A journal that is not a regular file (here the always-full /dev/full) is refused.
    let out = tmp.0.join("out");
    std::fs::create_dir_all(&out).unwrap();
    std::os::unix::fs::symlink("/dev/full", out.join("runs.journal")).unwrap();
    let o = sweep(&file, &out, None);
    assert_eq!(o.status.code(), Some(1));
    assert!(
        text(&o.stderr).contains("not a regular file"),
        "{}",
        text(&o.stderr)
    );
}

#[test]
fn a_full_disk_at_the_table_keeps_the_journal_and_resumes() {
    // /dev/full fails every write with ENOSPC: `runs.csv.tmp` linked to it is a full disk
    // for the one file the sweep writes at its end.
    let tmp = TempDir::new("full");
    let file = tmp.0.join("s.toml");
    std::fs::write(&file, sweep_text(4, 0.4)).unwrap();
    let whole = tmp.0.join("whole");
    assert!(sweep(&file, &whole, None).status.success());
    let out = tmp.0.join("out");
    std::fs::create_dir_all(&out).unwrap();
    std::os::unix::fs::symlink("/dev/full", out.join("runs.csv.tmp")).unwrap();
    let o = sweep(&file, &out, None);
    assert_eq!(o.status.code(), Some(1));
    let err = text(&o.stderr);
    assert!(
        err.contains("runs.csv.tmp") && err.contains("No space left"),
        "{err}"
    );
    let journal = std::fs::read_to_string(out.join("runs.journal")).unwrap();
    assert_eq!(
        journal.lines().count(),
        2 + 4,
        "every run kept in the journal"
    );
    assert!(!out.join("runs.csv").exists());
    // Space again: the resumed sweep runs nothing and writes the same table.
    let o = sweep(&file, &out, None);
    assert!(o.status.success(), "{}", text(&o.stderr));
    assert!(text(&o.stdout).contains("4 resumed"), "{}", text(&o.stdout));
    assert_eq!(
        std::fs::read_to_string(out.join("runs.csv")).unwrap(),
        std::fs::read_to_string(whole.join("runs.csv")).unwrap()
    );
}

/// A tmpfs of `size` mounted at `dir` (root only), unmounted on drop.
struct Tmpfs(PathBuf);

impl Tmpfs {
    fn mount(dir: &Path, size: &str) -> Option<Self> {
        std::fs::create_dir_all(dir).ok()?;
        let o = Command::new("mount")
            .args(["-t", "tmpfs", "-o", &format!("size={size}"), "tmpfs"])
            .arg(dir)
            .output()
            .ok()?;
        o.status.success().then(|| Self(dir.to_path_buf()))
    }

    fn remount(&self, options: &str) {
        let o = Command::new("mount")
            .args(["-o", &format!("remount,{options}")])
            .arg(&self.0)
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", text(&o.stderr));
    }
}

impl Drop for Tmpfs {
    fn drop(&mut self) {
        let _ = Command::new("umount").arg(&self.0).output();
    }
}

#[test]
fn a_full_or_read_only_disk_mid_sweep_loses_nothing() {
    let tmp = TempDir::new("tmpfs");
    let file = tmp.0.join("s.toml");
    std::fs::write(&file, sweep_text(24, 0.4)).unwrap();
    let whole = tmp.0.join("whole");
    assert!(sweep(&file, &whole, None).status.success());
    let reference = std::fs::read_to_string(whole.join("runs.csv")).unwrap();
    let Some(disk) = Tmpfs::mount(&tmp.0.join("disk"), "4m") else {
        eprintln!(
            "SKIPPED a_full_or_read_only_disk_mid_sweep_loses_nothing: cannot mount a tmpfs \
             here (needs root); the /dev/full tests above still ran"
        );
        return;
    };
    let out = disk.0.join("out");
    std::fs::create_dir_all(&out).unwrap();
    // Fill the disk but for one page (4 KiB: the journal's header and about 15 rows, so the
    // 24 runs cannot all be journaled): a page set aside, the rest filled, the page freed.
    let reserve = disk.0.join("reserve");
    std::fs::write(&reserve, [0u8; 4096]).unwrap();
    {
        use std::io::Write as _;
        let mut filler = std::fs::File::create(disk.0.join("filler")).unwrap();
        while filler.write_all(&[0u8; 4096]).is_ok() {}
    }
    std::fs::remove_file(&reserve).unwrap();
    let o = sweep(&file, &out, None);
    assert_eq!(o.status.code(), Some(1), "{}", text(&o.stdout));
    let err = text(&o.stderr);
    assert!(err.contains("No space left on device"), "{err}");
    // What was journaled is intact: complete lines that a resume trusts.
    let journal = std::fs::read(out.join("runs.journal")).unwrap_or_default();
    assert!(
        journal.is_empty() || journal.ends_with(b"\n"),
        "no torn line left"
    );
    // Read-only: refused with a clear error, nothing changed.
    disk.remount("ro");
    let o = sweep(&file, &out, None);
    assert_eq!(o.status.code(), Some(1));
    assert!(
        text(&o.stderr).contains("Read-only file system"),
        "{}",
        text(&o.stderr)
    );
    assert_eq!(
        std::fs::read(out.join("runs.journal")).unwrap_or_default(),
        journal
    );
    // Space and write access again: the resumed sweep gives the uninterrupted table.
    disk.remount("rw,size=64m");
    let o = sweep(&file, &out, None);
    assert!(o.status.success(), "{}", text(&o.stderr));
    assert_eq!(
        std::fs::read_to_string(out.join("runs.csv")).unwrap(),
        reference
    );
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
