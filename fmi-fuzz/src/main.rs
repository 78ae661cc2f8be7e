//! The `fmi-fuzz` command line.

use clap::{Parser, Subcommand};
use fmi_fuzz::expect::{self, Expectations};
use fmi_fuzz::supervisor::{self, ChildMode, RunOptions};
use fmi_fuzz::{FmuFile, FuzzError, corpus, memcheck, threads};
use std::path::PathBuf;
use std::process::ExitCode;

/// Seeded call-sequence fuzzer, valgrind memcheck driver and thread-determinism check for any
/// FMI 2.0 co-simulation FMU.
///
/// `run` calls the FMU's 34 common and co-simulation functions in random order with random,
/// NULL, short, aliased and garbage arguments on several instances at once, in child processes
/// (so a crash or hang is reported with the seed and call index), and checks on every call: no
/// crash, no hang, no fmi2Fatal, every status other than fmi2OK logged by that instance, calls
/// illegal in the tracked life-cycle state answered fmi2Error with the state unchanged (the
/// documented table, src/oracle.rs), no NaN or infinite Real output, stale/foreign FMU states and
/// invalid instantiations rejected, no step past a defined stop time, no write past declared
/// buffer lengths. Each first finding is written as a replay file; unexpected ones are
/// minimized. Exit status: 0 pass, 1 unexpected findings, 2 usage or I/O error.
#[derive(Debug, Parser)]
#[command(name = "fmi-fuzz", version, about, long_about)]
struct Cli {
    #[command(subcommand)]
    command: Cmd,
}

#[derive(Debug, Subcommand)]
enum Cmd {
    /// Fuzz an FMU with a seeded random call sequence.
    Run {
        /// The `.fmu` file.
        #[arg(long)]
        fmu: PathBuf,
        /// The seed: the same seed gives the same sequence (for the same FMU behaviour).
        #[arg(long)]
        seed: u64,
        /// Number of calls.
        #[arg(long, required_unless_present = "minutes")]
        calls: Option<u64>,
        /// Wall-clock budget in minutes (with --calls: whichever ends first).
        #[arg(long)]
        minutes: Option<f64>,
        /// Calls per epoch (each epoch is a fresh process and world, seeded from seed and
        /// epoch number).
        #[arg(long, default_value_t = 5000)]
        epoch_len: u64,
        /// Start at this epoch (to reproduce a reported epoch directly).
        #[arg(long, default_value_t = 0)]
        first_epoch: u64,
        /// Known defects (TOML): reported, not failed on; implies --keep-going.
        #[arg(long)]
        expect: Option<PathBuf>,
        /// Continue after findings (default: stop at the first).
        #[arg(long)]
        keep_going: bool,
        /// A call running longer than this aborts the epoch as a hang.
        #[arg(long, default_value_t = 5.0)]
        watchdog_seconds: f64,
        /// Directory for replay files.
        #[arg(long, default_value = "target/fmi-fuzz/findings")]
        out: PathBuf,
        /// Do not minimize replay files of unexpected findings.
        #[arg(long)]
        no_minimize: bool,
    },
    /// Replay recorded sequences (a file or every *.jsonl of a directory) and check them.
    Replay {
        /// The `.fmu` file.
        #[arg(long)]
        fmu: PathBuf,
        /// Known defects (TOML).
        #[arg(long)]
        expect: Option<PathBuf>,
        /// Run in this process (for valgrind) instead of a child per file.
        #[arg(long)]
        in_process: bool,
        /// Print findings but exit 0 (used under valgrind, which judges memory only).
        #[arg(long)]
        report_only: bool,
        /// Watchdog limit in seconds (0: off).
        #[arg(long, default_value_t = 5.0)]
        watchdog_seconds: f64,
        /// Print every call, its status and the tracked instances (implies --in-process).
        #[arg(long)]
        trace: bool,
        /// Replay file or directory.
        path: PathBuf,
    },
    /// Run the cycle harness and a corpus replay under valgrind memcheck.
    Memcheck {
        /// The `.fmu` file.
        #[arg(long)]
        fmu: PathBuf,
        /// Instantiate/setup/init/step/get/free cycles (0: skip).
        #[arg(long, default_value_t = 1000)]
        cycles: u64,
        /// Corpus to replay under valgrind.
        #[arg(long)]
        corpus: Option<PathBuf>,
        /// Known defects (TOML; `memcheck-<kind>` entries).
        #[arg(long)]
        expect: Option<PathBuf>,
        /// valgrind suppression file.
        #[arg(long)]
        suppressions: Option<PathBuf>,
        /// Directory for the XML reports.
        #[arg(long, default_value = "target/fmi-fuzz/memcheck")]
        out: PathBuf,
    },
    /// The valid instantiate/setup/init/step/get/free cycle, `count` times, in this process.
    Cycles {
        /// The `.fmu` file.
        #[arg(long)]
        fmu: PathBuf,
        /// Number of cycles.
        #[arg(long, default_value_t = 1000)]
        count: u64,
    },
    /// Check that N threads with their own instances give bit-identical results to one thread.
    Threads {
        /// The `.fmu` file.
        #[arg(long)]
        fmu: PathBuf,
        /// Threads.
        #[arg(long, default_value_t = 8)]
        threads: usize,
        /// Steps per sequence.
        #[arg(long, default_value_t = 200)]
        steps: usize,
        /// Concurrent rounds compared with the single-thread run.
        #[arg(long, default_value_t = 3)]
        rounds: usize,
    },
    /// Build a small replay corpus of sequences that reach interesting states.
    Corpus {
        /// The `.fmu` file.
        #[arg(long)]
        fmu: PathBuf,
        /// Output directory.
        #[arg(long)]
        out: PathBuf,
        /// Candidate seeds 0..N.
        #[arg(long, default_value_t = 200)]
        seeds: u64,
        /// Calls per candidate.
        #[arg(long, default_value_t = 250)]
        length: u64,
        /// Files to keep.
        #[arg(long, default_value_t = 10)]
        max_files: usize,
    },
    /// Internal: the supervised child process.
    #[command(name = "__child", hide = true)]
    Child {
        #[arg(long)]
        fmu: PathBuf,
        #[arg(long)]
        seed: Option<u64>,
        #[arg(long, default_value_t = 0)]
        epoch: u64,
        #[arg(long, default_value_t = 0)]
        calls: u64,
        #[arg(long)]
        millis: Option<u64>,
        #[arg(long)]
        replay: Option<PathBuf>,
        #[arg(long)]
        keep_going: bool,
        #[arg(long, default_value_t = 5.0)]
        watchdog_seconds: f64,
        #[arg(long)]
        unpacked: Option<PathBuf>,
    },
}

fn exe() -> Result<PathBuf, FuzzError> {
    std::env::current_exe().map_err(|e| FuzzError::Process {
        program: "fmi-fuzz".into(),
        message: format!("cannot find its own executable: {e}"),
    })
}

fn expectations(path: &Option<PathBuf>) -> Result<Expectations, FuzzError> {
    path.as_deref()
        .map_or_else(|| Ok(Expectations::strict()), Expectations::load)
}

fn main() -> ExitCode {
    match real_main() {
        Ok(true) => ExitCode::SUCCESS,
        Ok(false) => ExitCode::from(1),
        Err(e) => {
            eprintln!("fmi-fuzz: {e}");
            ExitCode::from(2)
        }
    }
}

fn real_main() -> Result<bool, FuzzError> {
    match Cli::parse().command {
        Cmd::Run {
            fmu,
            seed,
            calls,
            minutes,
            epoch_len,
            first_epoch,
            expect,
            keep_going,
            watchdog_seconds,
            out,
            no_minimize,
        } => {
            if epoch_len == 0 {
                return Err(FuzzError::Usage("--epoch-len must be positive".into()));
            }
            let opts = RunOptions {
                exe: exe()?,
                fmu,
                seed,
                calls,
                minutes,
                epoch_len,
                first_epoch,
                keep_going: keep_going || expect.is_some(),
                watchdog_secs: watchdog_seconds,
                out,
                minimize: !no_minimize,
                expectations: expectations(&expect)?,
            };
            let report = supervisor::run(&opts)?;
            let verdict = supervisor::print_run(&report, &opts.expectations);
            verdict.print(&format!("fmi-fuzz run (seed {seed})"));
            Ok(verdict.passed())
        }
        Cmd::Replay {
            fmu,
            expect,
            in_process,
            report_only,
            watchdog_seconds,
            trace,
            path,
        } => {
            let exp = expectations(&expect)?;
            let (model, findings, _) = supervisor::replay_all(
                &exe()?,
                &fmu,
                &path,
                in_process || trace,
                watchdog_seconds,
                trace,
            )?;
            let verdict = expect::judge(&exp, &model, &findings, false);
            verdict.print(&format!("fmi-fuzz replay {}", path.display()));
            Ok(report_only || verdict.passed())
        }
        Cmd::Memcheck {
            fmu,
            cycles,
            corpus,
            expect,
            suppressions,
            out,
        } => {
            let exp = expectations(&expect)?;
            let model = FmuFile::open(&fmu)?.model_identifier().to_owned();
            if !memcheck::available("valgrind") {
                return Err(FuzzError::Process {
                    program: "valgrind".into(),
                    message: "not found (Debian package valgrind)".into(),
                });
            }
            let findings = memcheck::memcheck(&memcheck::MemcheckOptions {
                exe: exe()?,
                fmu,
                cycles,
                corpus,
                suppressions,
                valgrind: "valgrind".into(),
                out,
            })?;
            let verdict = expect::judge(&exp, &model, &findings, true);
            verdict.print("fmi-fuzz memcheck");
            Ok(verdict.passed())
        }
        Cmd::Cycles { fmu, count } => {
            let f = FmuFile::open(&fmu)?;
            fmi_fuzz::cycles(&f, count).map_err(FuzzError::Usage)?;
            println!("{count} cycles: every call succeeded, no finding");
            Ok(true)
        }
        Cmd::Threads {
            fmu,
            threads: n,
            steps,
            rounds,
        } => {
            let f = FmuFile::open(&fmu)?;
            match threads::check(&f, n, steps, rounds) {
                Ok(r) => {
                    println!(
                        "{}: {} threads x {} calls, {} Real values and {} messages per round, \
                         {} concurrent rounds: identical to the single-thread run, bit for bit",
                        f.model_identifier(),
                        r.threads,
                        r.calls,
                        r.values,
                        r.messages,
                        r.rounds
                    );
                    Ok(true)
                }
                Err(e) => {
                    println!("{}: thread determinism FAILED: {e}", f.model_identifier());
                    Ok(false)
                }
            }
        }
        Cmd::Corpus {
            fmu,
            out,
            seeds,
            length,
            max_files,
        } => {
            let model = FmuFile::open(&fmu)?.model_identifier().to_owned();
            let files = corpus::build(&exe()?, &fmu, &model, &out, seeds, length, max_files)?;
            for f in &files {
                println!("{}", f.display());
            }
            Ok(true)
        }
        Cmd::Child {
            fmu,
            seed,
            epoch,
            calls,
            millis,
            replay,
            keep_going,
            watchdog_seconds,
            unpacked,
        } => {
            let mode = match (seed, replay) {
                (_, Some(p)) => ChildMode::Replay(p),
                (Some(seed), None) => ChildMode::Generate {
                    seed,
                    epoch,
                    calls,
                    millis,
                },
                (None, None) => return Err(FuzzError::Usage("__child: --seed or --replay".into())),
            };
            supervisor::child_main(
                &fmu,
                unpacked.as_deref(),
                &mode,
                keep_going,
                watchdog_seconds,
            )?;
            Ok(true)
        }
    }
}
