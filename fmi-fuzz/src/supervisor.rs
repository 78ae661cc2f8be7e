//! Running sequences in a child process so that a crash or a hang of the FMU is a finding the
//! parent reports (seed, epoch, call index, replay file) instead of the end of the fuzzer.
//!
//! The child (`fmi-fuzz __child …`) prints one line per event on stdout: `A <action json>`
//! before each call, `F <finding json>`, `K <feature>` for each new coverage feature,
//! `H <index>` from the watchdog before it aborts, and `S <summary json>` at the end. The
//! parent keeps the action lines of the epoch, so whatever happens it can write the sequence
//! up to the failing call as a replay file.
//!
//! A run is cut into epochs (default 5,000 calls); each epoch is a fresh child process with a
//! generator seeded from (seed, epoch) and an empty world, so every replay file starts from
//! nothing and reproduces in a fresh process.

use crate::action::Action;
use crate::driver::{self, DriveOptions, ListSource, Source, Summary, Watchdog};
use crate::error::FuzzError;
use crate::executor::Executor;
use crate::expect::{self, Expectations, Verdict};
use crate::finding::{Finding, invariant as inv};
use crate::fmu::FmuFile;
use crate::generate::Generator;
use crate::replay::{self, Header};
use crate::rng::epoch_seed;
use std::collections::{BTreeMap, BTreeSet};
use std::io::{BufRead, BufReader, Read, Write};
use std::os::unix::process::ExitStatusExt;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// What a child runs.
#[derive(Debug, Clone, PartialEq)]
pub enum ChildMode {
    /// Generated calls.
    Generate {
        /// Run seed.
        seed: u64,
        /// Epoch (the generator is seeded with `epoch_seed(seed, epoch)`).
        epoch: u64,
        /// At most this many calls.
        calls: u64,
        /// Stop after this many milliseconds.
        millis: Option<u64>,
    },
    /// A replay file.
    Replay(PathBuf),
}

/// A child run.
#[derive(Debug, Clone, PartialEq)]
pub struct ChildSpec {
    /// The `fmi-fuzz` executable.
    pub exe: PathBuf,
    /// The `.fmu`.
    pub fmu: PathBuf,
    /// What to run.
    pub mode: ChildMode,
    /// Continue after findings (else stop after the first call with one).
    pub keep_going: bool,
    /// Watchdog limit in seconds (0: off).
    pub watchdog_secs: f64,
    /// The FMU already unpacked here (the child then skips unpacking).
    pub unpacked: Option<PathBuf>,
}

impl ChildSpec {
    fn args(&self) -> Vec<String> {
        let mut a = vec![
            "__child".to_owned(),
            "--fmu".into(),
            self.fmu.display().to_string(),
            "--watchdog-seconds".into(),
            self.watchdog_secs.to_string(),
        ];
        if self.keep_going {
            a.push("--keep-going".into());
        }
        if let Some(u) = &self.unpacked {
            a.extend(["--unpacked".into(), u.display().to_string()]);
        }
        match &self.mode {
            ChildMode::Generate {
                seed,
                epoch,
                calls,
                millis,
            } => {
                a.extend([
                    "--seed".into(),
                    seed.to_string(),
                    "--epoch".into(),
                    epoch.to_string(),
                    "--calls".into(),
                    calls.to_string(),
                ]);
                if let Some(m) = millis {
                    a.extend(["--millis".into(), m.to_string()]);
                }
            }
            ChildMode::Replay(p) => a.extend(["--replay".into(), p.display().to_string()]),
        }
        a
    }
}

/// How a child ended.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum End {
    /// Normally, with its summary.
    Completed,
    /// Killed by a signal or an abnormal exit (the description).
    Crashed(String),
    /// The watchdog fired on call `index`.
    Hang(u64),
}

/// Everything a child reported.
#[derive(Debug, Clone)]
pub struct ChildResult {
    /// The action lines, in order (JSON).
    pub actions: Vec<String>,
    /// Findings (a crash or hang included, attributed to the last call).
    pub findings: Vec<Finding>,
    /// Coverage features.
    pub features: BTreeSet<String>,
    /// The child's summary (absent after a crash).
    pub summary: Summary,
    /// How it ended.
    pub end: End,
    /// The end of the child's stderr.
    pub stderr_tail: String,
}

/// Runs a child and collects its report.
pub fn run_child(spec: &ChildSpec) -> Result<ChildResult, FuzzError> {
    let program = spec.exe.display().to_string();
    let mut child = Command::new(&spec.exe)
        .args(spec.args())
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .map_err(|e| FuzzError::Process {
            program: program.clone(),
            message: e.to_string(),
        })?;
    let mut stderr = child.stderr.take().expect("piped");
    let err_thread = std::thread::spawn(move || {
        let mut buf = Vec::new();
        let _ = stderr.read_to_end(&mut buf);
        let text = String::from_utf8_lossy(&buf).into_owned();
        let start = text.len().saturating_sub(4000);
        let start = (start..=text.len())
            .find(|i| text.is_char_boundary(*i))
            .unwrap_or(0);
        text[start..].to_owned()
    });
    let stdout = BufReader::new(child.stdout.take().expect("piped"));
    let mut r = ChildResult {
        actions: Vec::new(),
        findings: Vec::new(),
        features: BTreeSet::new(),
        summary: Summary::default(),
        end: End::Completed,
        stderr_tail: String::new(),
    };
    let mut completed = false;
    let mut hang = None;
    for line in stdout.lines() {
        let line = line.map_err(|e| FuzzError::Process {
            program: program.clone(),
            message: format!("reading the child's output: {e}"),
        })?;
        let (tag, rest) = line.split_at(line.len().min(2));
        match tag {
            "A " => r.actions.push(rest.to_owned()),
            "F " => {
                r.findings
                    .push(serde_json::from_str(rest).map_err(|e| FuzzError::Process {
                        program: program.clone(),
                        message: format!("bad finding line {rest:?}: {e}"),
                    })?)
            }
            "K " => {
                r.features.insert(rest.to_owned());
            }
            "H " => hang = rest.trim().parse().ok(),
            "S " => {
                r.summary = serde_json::from_str(rest).map_err(|e| FuzzError::Process {
                    program: program.clone(),
                    message: format!("bad summary line: {e}"),
                })?;
                completed = true;
            }
            _ => {}
        }
    }
    let status = child.wait().map_err(|e| FuzzError::Process {
        program: program.clone(),
        message: e.to_string(),
    })?;
    r.stderr_tail = err_thread.join().unwrap_or_default();
    if let Some(index) = hang {
        r.end = End::Hang(index);
    } else if !(completed && status.success()) {
        r.end = End::Crashed(match status.signal() {
            Some(sig) => format!("killed by signal {sig}{}", signal_name(sig)),
            None => format!("exited with {status}"),
        });
    }
    if r.end != End::Completed {
        let index = r.actions.len().saturating_sub(1) as u64;
        let function = r
            .actions
            .last()
            .and_then(|l| serde_json::from_str::<Action>(l).ok())
            .map_or("-", |a| a.call.func().name());
        let (invariant, what) = match &r.end {
            End::Hang(_) => (
                inv::HANG,
                "did not return within the watchdog time".to_owned(),
            ),
            End::Crashed(d) => (inv::CRASH, format!("the process died during the call: {d}")),
            End::Completed => unreachable!(),
        };
        let tail: String = r
            .stderr_tail
            .lines()
            .rev()
            .take(3)
            .collect::<Vec<_>>()
            .into_iter()
            .rev()
            .collect::<Vec<_>>()
            .join(" | ");
        let mut f = Finding::new(invariant, function, format!("{what}; stderr: {tail}"));
        f.index = Some(index);
        r.findings.push(f);
    }
    Ok(r)
}

fn signal_name(sig: i32) -> &'static str {
    match sig {
        6 => " (SIGABRT)",
        7 => " (SIGBUS)",
        8 => " (SIGFPE)",
        11 => " (SIGSEGV)",
        4 => " (SIGILL)",
        9 => " (SIGKILL)",
        _ => "",
    }
}

/// The child side: runs the sequence in this process and prints the protocol on stdout.
pub fn child_main(
    fmu_path: &Path,
    unpacked: Option<&Path>,
    mode: &ChildMode,
    keep_going: bool,
    watchdog_secs: f64,
) -> Result<(), FuzzError> {
    let fmu = match unpacked {
        Some(dir) => FmuFile::open_unpacked(fmu_path, dir)?,
        None => FmuFile::open(fmu_path)?,
    };
    let mut exec = Executor::new(&fmu)?;
    let (mut source, calls, deadline, label): (Box<dyn Source>, u64, Option<Instant>, String) =
        match mode {
            ChildMode::Generate {
                seed,
                epoch,
                calls,
                millis,
            } => (
                Box::new(Generator::new(&fmu, epoch_seed(*seed, *epoch))),
                *calls,
                millis.map(|m| Instant::now() + Duration::from_millis(m)),
                format!("seed {seed}, epoch {epoch}"),
            ),
            ChildMode::Replay(p) => {
                let (_, actions) = replay::read(p)?;
                (
                    Box::new(ListSource::new(actions)),
                    u64::MAX,
                    None,
                    format!("replay {}", p.display()),
                )
            }
        };
    let watchdog = (watchdog_secs > 0.0)
        .then(|| Watchdog::start(Duration::from_secs_f64(watchdog_secs), true, label));
    let opts = DriveOptions {
        calls,
        deadline,
        stop_on_finding: !keep_going,
    };
    let out = std::io::stdout();
    let mut emit = |e: driver::Event<'_>| {
        let mut o = out.lock();
        let _ = match e {
            driver::Event::Call(_, a) => {
                let r = writeln!(
                    o,
                    "A {}",
                    serde_json::to_string(a).expect("actions serialize")
                );
                // Flushed before the call runs: the parent must see it even if the call crashes.
                let _ = o.flush();
                r
            }
            driver::Event::Finding(f) => {
                writeln!(
                    o,
                    "F {}",
                    serde_json::to_string(f).expect("findings serialize")
                )
            }
            driver::Event::Feature(k) => writeln!(o, "K {k}"),
            driver::Event::Outcome(..) => Ok(()),
        };
    };
    let summary = driver::drive(
        &mut exec,
        source.as_mut(),
        opts,
        watchdog.as_ref(),
        &mut emit,
    );
    drop(exec);
    let mut o = out.lock();
    let _ = writeln!(
        o,
        "S {}",
        serde_json::to_string(&summary).expect("summary serializes")
    );
    let _ = o.flush();
    Ok(())
}

/// The first occurrence of a finding key in a run, and how often it occurred.
#[derive(Debug, Clone)]
pub struct Occurrence {
    /// The first finding with this key.
    pub finding: Finding,
    /// Occurrences.
    pub count: u64,
    /// Epoch of the first occurrence.
    pub epoch: Option<u64>,
    /// The replay file written for it.
    pub replay: Option<PathBuf>,
}

/// Options of `fmi-fuzz run`.
#[derive(Debug, Clone)]
pub struct RunOptions {
    /// The `fmi-fuzz` executable for the children.
    pub exe: PathBuf,
    /// The `.fmu`.
    pub fmu: PathBuf,
    /// Run seed.
    pub seed: u64,
    /// Total calls (with `minutes`, whichever ends first).
    pub calls: Option<u64>,
    /// Wall-clock budget.
    pub minutes: Option<f64>,
    /// Calls per epoch.
    pub epoch_len: u64,
    /// First epoch number.
    pub first_epoch: u64,
    /// Continue after findings.
    pub keep_going: bool,
    /// Watchdog limit (seconds).
    pub watchdog_secs: f64,
    /// Where replay files go.
    pub out: PathBuf,
    /// Minimize the replay files of unexpected findings (bounded attempts).
    pub minimize: bool,
    /// Known defects.
    pub expectations: Expectations,
}

/// What a run found.
#[derive(Debug, Clone)]
pub struct RunReport {
    /// `modelIdentifier`.
    pub model: String,
    /// Calls made.
    pub calls: u64,
    /// Epochs run.
    pub epochs: u64,
    /// Merged summary.
    pub summary: Summary,
    /// Findings by key.
    pub findings: BTreeMap<String, Occurrence>,
    /// Coverage features.
    pub features: BTreeSet<String>,
    /// Seconds of wall time.
    pub seconds: f64,
}

impl RunReport {
    /// The findings with counts, for [`expect::judge`].
    pub fn counted(&self) -> Vec<(Finding, u64)> {
        self.findings
            .values()
            .map(|o| (o.finding.clone(), o.count))
            .collect()
    }
}

fn record(findings: &mut BTreeMap<String, Occurrence>, f: &Finding, epoch: Option<u64>) -> bool {
    match findings.get_mut(&f.key()) {
        Some(o) => {
            o.count += 1;
            false
        }
        None => {
            findings.insert(
                f.key(),
                Occurrence {
                    finding: f.clone(),
                    count: 1,
                    epoch,
                    replay: None,
                },
            );
            true
        }
    }
}

fn file_stem(f: &Finding) -> String {
    format!("{}-{}", f.invariant, f.function)
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' {
                c
            } else {
                '_'
            }
        })
        .collect()
}

/// `fmi-fuzz run`: epochs in child processes until the call or time budget is used.
pub fn run(opts: &RunOptions) -> Result<RunReport, FuzzError> {
    // Unpacked once; every child reads this directory.
    let fmu = FmuFile::open(&opts.fmu)?;
    let model = fmu.model_identifier().to_owned();
    let t0 = Instant::now();
    let deadline = opts.minutes.map(|m| t0 + Duration::from_secs_f64(m * 60.0));
    let total = opts.calls.unwrap_or(u64::MAX);
    let mut report = RunReport {
        model: model.clone(),
        calls: 0,
        epochs: 0,
        summary: Summary::default(),
        findings: BTreeMap::new(),
        features: BTreeSet::new(),
        seconds: 0.0,
    };
    let mut epoch = opts.first_epoch;
    while report.calls < total && deadline.is_none_or(|d| Instant::now() < d) {
        let calls = opts.epoch_len.min(total - report.calls);
        let millis =
            deadline.map(|d| d.saturating_duration_since(Instant::now()).as_millis() as u64);
        let spec = ChildSpec {
            exe: opts.exe.clone(),
            fmu: opts.fmu.clone(),
            mode: ChildMode::Generate {
                seed: opts.seed,
                epoch,
                calls,
                millis,
            },
            keep_going: opts.keep_going,
            watchdog_secs: opts.watchdog_secs,
            unpacked: Some(fmu.dir().to_path_buf()),
        };
        let r = run_child(&spec)?;
        report.epochs += 1;
        report.calls += r.actions.len() as u64;
        report.summary.merge(&r.summary);
        report.features.extend(r.features.iter().cloned());
        let mut stop = false;
        for f in &r.findings {
            if record(&mut report.findings, f, Some(epoch)) {
                let idx = f.index.unwrap_or(0) as usize;
                let prefix = &r.actions[..(idx + 1).min(r.actions.len())];
                let path = opts.out.join(format!(
                    "{model}-seed{}-epoch{epoch}-call{idx}-{}.jsonl",
                    opts.seed,
                    file_stem(f)
                ));
                let header = Header {
                    fmi_fuzz_replay: replay::FORMAT,
                    model_identifier: model.clone(),
                    seed: Some(opts.seed),
                    epoch: Some(epoch),
                    note: format!("first occurrence of {f}"),
                };
                replay::write(&path, &header, prefix)?;
                let expected = opts.expectations.matching(&model, f).is_some();
                println!(
                    "{} finding: {f}\n  seed {} epoch {epoch} call #{idx}; replay: fmi-fuzz replay --fmu {} {}",
                    if expected { "expected" } else { "NEW" },
                    opts.seed,
                    opts.fmu.display(),
                    path.display()
                );
                let mut path = path;
                if opts.minimize && !expected {
                    let min = minimize(&spec, prefix, f, &opts.out)?;
                    if let Some(p) = min {
                        println!("  minimized: {}", p.display());
                        path = p;
                    }
                }
                if let Some(o) = report.findings.get_mut(&f.key()) {
                    o.replay = Some(path);
                }
            }
            if !opts.keep_going {
                stop = true;
            }
        }
        if r.actions.is_empty() || stop {
            break;
        }
        epoch += 1;
    }
    report.seconds = t0.elapsed().as_secs_f64();
    // A run long enough to mean something must reach steps and call every function.
    if report.calls >= 5_000 {
        let stepped = report
            .features
            .iter()
            .any(|k| k == "fmi2DoStep@done:fmi2OK" || k == "fmi2DoStep@done:fmi2Warning");
        let mut missing = Vec::new();
        if !stepped {
            missing.push("no successful fmi2DoStep".to_owned());
        }
        let uncalled = report.summary.uncalled();
        if !uncalled.is_empty() {
            missing.push(format!("never called: {}", uncalled.join(", ")));
        }
        if !missing.is_empty() {
            record(
                &mut report.findings,
                &Finding::new(inv::COVERAGE, "-", missing.join("; ")),
                None,
            );
        }
    }
    Ok(report)
}

/// Shrinks `actions` to a shorter sequence that still produces a finding with `target`'s key
/// (delta debugging over chunks, at most 120 child runs). Writes and returns the file.
pub fn minimize(
    base: &ChildSpec,
    actions: &[String],
    target: &Finding,
    out: &Path,
) -> Result<Option<PathBuf>, FuzzError> {
    let key = target.key();
    let tmp = out.join(format!(".minimize-{}.jsonl", std::process::id()));
    let header = Header {
        fmi_fuzz_replay: replay::FORMAT,
        model_identifier: String::new(),
        seed: None,
        epoch: None,
        note: String::new(),
    };
    let attempts = std::cell::Cell::new(0u32);
    let reproduces = |cand: &[String]| -> Result<bool, FuzzError> {
        attempts.set(attempts.get() + 1);
        replay::write(&tmp, &header, cand)?;
        let spec = ChildSpec {
            mode: ChildMode::Replay(tmp.clone()),
            keep_going: true,
            ..base.clone()
        };
        let r = run_child(&spec)?;
        Ok(r.findings.iter().any(|f| f.key() == key))
    };
    let mut cur: Vec<String> = actions.to_vec();
    if !reproduces(&cur)? {
        let _ = std::fs::remove_file(&tmp);
        return Ok(None);
    }
    let mut chunks = 2usize;
    while cur.len() > 1 && attempts.get() < 120 {
        let size = cur.len().div_ceil(chunks);
        let mut reduced = false;
        let mut start = 0;
        while start < cur.len() && attempts.get() < 120 {
            let end = (start + size).min(cur.len());
            let cand: Vec<String> = cur[..start].iter().chain(&cur[end..]).cloned().collect();
            if !cand.is_empty() && reproduces(&cand)? {
                cur = cand;
                reduced = true;
            } else {
                start = end;
            }
        }
        if !reduced {
            if size <= 1 {
                break;
            }
            chunks = (chunks * 2).min(cur.len());
        }
    }
    let _ = std::fs::remove_file(&tmp);
    let path = out.join(format!(
        "minimized-{}-{}calls.jsonl",
        file_stem(target),
        cur.len()
    ));
    let header = Header {
        note: format!("minimized reproduction of {target}"),
        ..header
    };
    replay::write(&path, &header, &cur)?;
    Ok(Some(path))
}

/// What [`replay_all`] returns: the model identifier, the findings with counts (first
/// occurrence per key) and the coverage features reached.
pub type ReplayResult = (String, Vec<(Finding, u64)>, BTreeSet<String>);

/// Runs every replay file under `path` (each in a child unless `in_process`) and returns the
/// findings with counts, first occurrence per key.
pub fn replay_all(
    exe: &Path,
    fmu_path: &Path,
    path: &Path,
    in_process: bool,
    watchdog_secs: f64,
    trace: bool,
) -> Result<ReplayResult, FuzzError> {
    let fmu = FmuFile::open(fmu_path)?;
    let model = fmu.model_identifier().to_owned();
    let files = replay::files(path)?;
    if files.is_empty() {
        return Err(FuzzError::Usage(format!(
            "{}: no replay files (*.jsonl)",
            path.display()
        )));
    }
    let mut found: BTreeMap<String, Occurrence> = BTreeMap::new();
    let mut features = BTreeSet::new();
    for file in &files {
        let (header, actions) = replay::read(file)?;
        if !header.model_identifier.is_empty() && header.model_identifier != model {
            return Err(FuzzError::Usage(format!(
                "{} was recorded on FMU {:?}, not {model:?} ({})",
                file.display(),
                header.model_identifier,
                fmu_path.display()
            )));
        }
        let (findings, calls) = if in_process {
            let mut exec = Executor::new(&fmu)?;
            let watchdog = (watchdog_secs > 0.0).then(|| {
                Watchdog::start(
                    Duration::from_secs_f64(watchdog_secs),
                    false,
                    format!("replay {}", file.display()),
                )
            });
            let mut fs = Vec::new();
            let mut source = ListSource::new(actions);
            let s = driver::drive(
                &mut exec,
                &mut source,
                DriveOptions {
                    calls: u64::MAX,
                    deadline: None,
                    stop_on_finding: false,
                },
                watchdog.as_ref(),
                &mut |e| match e {
                    driver::Event::Finding(f) => fs.push(f.clone()),
                    driver::Event::Feature(k) => {
                        features.insert(k.to_owned());
                    }
                    driver::Event::Call(i, a) if trace => {
                        println!("#{i} {}", serde_json::to_string(a).unwrap_or_default())
                    }
                    driver::Event::Outcome(_, o, w) if trace => {
                        let lives: Vec<String> = w
                            .live_slots()
                            .iter()
                            .filter_map(|s| w.instance(*s).map(|m| (s, m)))
                            .map(|(s, m)| {
                                format!(
                                    "{s}:{} t={} stop={:?}",
                                    m.model.life.map_or("?", crate::oracle::Life::short),
                                    m.model.time,
                                    m.model.stop
                                )
                            })
                            .collect();
                        println!(
                            "   -> {}{} [{}]",
                            o.status.map_or("-", crate::oracle::status::name),
                            if o.skipped { " (skipped)" } else { "" },
                            lives.join(", ")
                        );
                    }
                    _ => {}
                },
            );
            (fs, s.calls)
        } else {
            let r = run_child(&ChildSpec {
                exe: exe.to_path_buf(),
                fmu: fmu_path.to_path_buf(),
                mode: ChildMode::Replay(file.clone()),
                keep_going: true,
                watchdog_secs,
                unpacked: Some(fmu.dir().to_path_buf()),
            })?;
            features.extend(r.features);
            (r.findings, r.actions.len() as u64)
        };
        let keys: BTreeSet<String> = findings.iter().map(Finding::key).collect();
        println!(
            "{}: {calls} calls, {} findings{}",
            file.display(),
            findings.len(),
            if keys.is_empty() {
                String::new()
            } else {
                format!(" ({})", keys.into_iter().collect::<Vec<_>>().join(", "))
            }
        );
        for mut f in findings {
            f.detail = format!("{} [{}]", f.detail, file.display());
            record(&mut found, &f, None);
        }
    }
    let counted = found.into_values().map(|o| (o.finding, o.count)).collect();
    Ok((model, counted, features))
}

/// Prints a run report and judges it.
pub fn print_run(report: &RunReport, exp: &Expectations) -> Verdict {
    let s = &report.summary;
    println!(
        "{}: {} calls in {} epochs, {:.1} s ({:.0} calls/s), {} skipped, {} coverage features",
        report.model,
        report.calls,
        report.epochs,
        report.seconds,
        report.calls as f64 / report.seconds.max(1e-9),
        s.skipped,
        report.features.len()
    );
    let called = 34 - s.uncalled().len();
    println!("  functions called: {called}/34");
    let restored = report.features.contains("restored");
    let serialized = report.features.contains("serialized");
    let deserialized = report.features.iter().any(|k| k == "deserialized:saved");
    let reentry = report
        .features
        .iter()
        .filter(|k| k.starts_with("reentry:"))
        .count();
    let states: BTreeSet<&str> = report
        .features
        .iter()
        .filter_map(|k| {
            k.split_once('@')
                .map(|(_, r)| r.split(':').next().unwrap_or(""))
        })
        .collect();
    println!(
        "  states seen: {}; restored: {restored}, serialized: {serialized}, deserialized: \
         {deserialized}, re-entrant outcomes: {reentry}",
        states.into_iter().collect::<Vec<_>>().join(" ")
    );
    let v = expect::judge(exp, &report.model, &report.counted(), false);
    for o in report.findings.values() {
        if let Some(p) = &o.replay {
            println!(
                "  {} ({}x) replay: {}",
                o.finding.key(),
                o.count,
                p.display()
            );
        }
    }
    v
}
