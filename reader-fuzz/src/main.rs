//! `reader-fuzz`: the long run of the reader fuzzers.
//!
//! ```text
//! cargo run --release -p reader-fuzz -- --minutes 10 [--seed S] [--target NAME]... [--out DIR]
//! ```
//!
//! The supervisor starts a worker process (this binary, `worker`), which reads input after
//! input of every target in turn (weighted as in the smoke test) and announces each input's
//! index before reading it. A finding the worker survives (a caught panic, a slow input, an
//! unnamed refusal, a broken promise) is reported by the worker; an abort (the worker dies) or
//! a hang (no announcement within `--hang-s`) is recorded by the supervisor from the last
//! announced index, and a new worker goes on after it. Every finding's input is written to
//! `--out` (regenerate it with the seed and the index). Exit status 1 if anything was found.

use clap::{Parser, Subcommand};
use reader_fuzz::driver::{check, input};
use reader_fuzz::targets;
use std::io::{BufRead, Write};
use std::path::PathBuf;
use std::process::{Command, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

#[derive(Parser)]
#[command(about = "Structured fuzzing of the project's readers (the long run).")]
struct Cli {
    /// How long to fuzz.
    #[arg(long, default_value_t = 10.0)]
    minutes: f64,
    /// The generator seed (inputs are a function of it, the target and the index).
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Only these targets (by name, e.g. `scenario`, `fmu-state dob_teleop`).
    #[arg(long)]
    target: Vec<String>,
    /// Where findings are written.
    #[arg(long, default_value = "target/reader-fuzz")]
    out: PathBuf,
    /// An input taking longer is a finding (slow).
    #[arg(long, default_value_t = 2000)]
    bound_ms: u64,
    /// No announcement for this long is a hang.
    #[arg(long, default_value_t = 60)]
    hang_s: u64,
    #[command(subcommand)]
    command: Option<Sub>,
}

#[derive(Subcommand)]
enum Sub {
    /// (Internal) read inputs from `start` on until `seconds` have passed.
    #[command(hide = true)]
    Worker {
        #[arg(long)]
        start: u64,
        #[arg(long)]
        seconds: f64,
    },
}

/// The schedule of targets: target `k` appears as often as its weight.
fn schedule(selected: &[String]) -> (Vec<Box<dyn reader_fuzz::driver::Target>>, Vec<usize>) {
    let mut chosen = Vec::new();
    let mut order = Vec::new();
    for (t, w) in targets::all() {
        if selected.is_empty() || selected.iter().any(|s| s == t.name()) {
            order.extend(std::iter::repeat_n(chosen.len(), w as usize));
            chosen.push(t);
        }
    }
    (chosen, order)
}

fn worker(cli: &Cli, start: u64, seconds: f64) {
    std::panic::set_hook(Box::new(|_| {})); // panics are findings, reported below
    let (targets, order) = schedule(&cli.target);
    if order.is_empty() {
        eprintln!("reader-fuzz: no target named {:?}", cli.target);
        std::process::exit(2);
    }
    let deadline = Instant::now() + Duration::from_secs_f64(seconds);
    let bound = Duration::from_millis(cli.bound_ms);
    let mut out = std::io::stdout().lock();
    let mut g = start;
    while Instant::now() < deadline {
        let t = &*targets[order[(g % order.len() as u64) as usize]];
        let _ = writeln!(out, "at {g}");
        let _ = out.flush();
        let bytes = input(t, cli.seed, g);
        let verdict = check(t, &bytes, bound);
        let accepted = matches!(verdict, Ok(reader_fuzz::driver::Verdict::Accepted));
        match verdict {
            Ok(_) => {
                let _ = writeln!(out, "ok {g} {} {}", u8::from(accepted), t.name());
            }
            Err((kind, message)) => {
                let _ = writeln!(
                    out,
                    "finding {g} {kind:?} {}",
                    message.replace(['\n', '\r'], " ")
                );
            }
        }
        g += 1;
    }
    let _ = writeln!(out, "end {g}");
}

/// What the supervisor keeps of a worker's lines.
enum Event {
    Line(String),
    Gone,
}

fn supervise(cli: &Cli) -> i32 {
    let (targets, order) = schedule(&cli.target);
    if order.is_empty() {
        eprintln!("reader-fuzz: no target named {:?}", cli.target);
        return 2;
    }
    let _ = std::fs::create_dir_all(&cli.out);
    let total = Duration::from_secs_f64(cli.minutes * 60.0);
    let started = Instant::now();
    let mut next = 0u64;
    let mut findings = 0usize;
    let mut counts: std::collections::BTreeMap<String, (u64, u64)> = Default::default();
    let target_of = |g: u64| &*targets[order[(g % order.len() as u64) as usize]];
    let mut record = |g: u64, kind: &str, message: &str| {
        findings += 1;
        let t = target_of(g);
        let file = cli
            .out
            .join(format!("{}-{g}.input", t.name().replace(' ', "-")));
        let _ = std::fs::write(&file, input(t, cli.seed, g));
        let line = format!(
            "{} input {g} (seed {}): {kind}: {message} -> {}",
            t.name(),
            cli.seed,
            file.display()
        );
        eprintln!("FINDING {line}");
        if let Ok(mut f) = std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(cli.out.join("findings.txt"))
        {
            let _ = writeln!(f, "{line}");
        }
    };
    while started.elapsed() < total {
        let left = (total - started.elapsed()).as_secs_f64();
        let exe = std::env::current_exe().unwrap_or_else(|_| PathBuf::from("reader-fuzz"));
        let mut cmd = Command::new(exe);
        cmd.arg("--seed").arg(cli.seed.to_string());
        cmd.arg("--bound-ms").arg(cli.bound_ms.to_string());
        for t in &cli.target {
            cmd.arg("--target").arg(t);
        }
        cmd.args([
            "worker",
            "--start",
            &next.to_string(),
            "--seconds",
            &left.to_string(),
        ]);
        let Ok(mut child) = cmd.stdout(Stdio::piped()).spawn() else {
            eprintln!("reader-fuzz: cannot start a worker");
            return 2;
        };
        let stdout = child.stdout.take().map(std::io::BufReader::new);
        let (tx, rx) = mpsc::channel();
        std::thread::spawn(move || {
            if let Some(r) = stdout {
                for line in r.lines().map_while(Result::ok) {
                    if tx.send(Event::Line(line)).is_err() {
                        return;
                    }
                }
            }
            let _ = tx.send(Event::Gone);
        });
        let mut current = None;
        let mut ended = false;
        loop {
            match rx.recv_timeout(Duration::from_secs(cli.hang_s)) {
                Ok(Event::Line(l)) => {
                    let mut w = l.splitn(4, ' ');
                    match (w.next(), w.next().and_then(|g| g.parse::<u64>().ok())) {
                        (Some("at"), Some(g)) => current = Some(g),
                        (Some("ok"), Some(g)) => {
                            let c = counts.entry(target_of(g).name().to_owned()).or_default();
                            c.0 += 1;
                            c.1 += u64::from(w.next() == Some("1"));
                            current = None;
                        }
                        (Some("finding"), Some(g)) => {
                            let kind = w.next().unwrap_or("?").to_owned();
                            record(g, &kind, w.next().unwrap_or(""));
                            counts.entry(target_of(g).name().to_owned()).or_default().0 += 1;
                            current = None;
                        }
                        (Some("end"), Some(_)) => ended = true,
                        _ => {}
                    }
                }
                Ok(Event::Gone) => break,
                Err(_) => {
                    let _ = child.kill();
                    if let Some(g) = current {
                        record(g, "Hang", &format!("no progress for {} s", cli.hang_s));
                    }
                    break;
                }
            }
        }
        let status = child.wait();
        if ended {
            break;
        }
        match current {
            Some(g) => {
                if !matches!(status, Ok(s) if s.success()) {
                    record(g, "Abort", &format!("the worker died: {status:?}"));
                }
                next = g + 1;
            }
            None => {
                eprintln!(
                    "reader-fuzz: the worker stopped without an input in progress: {status:?}"
                );
                return 2;
            }
        }
    }
    let inputs: u64 = counts.values().map(|c| c.0).sum();
    for (name, (n, accepted)) in &counts {
        println!("{name:>30}: {n:>8} inputs, {accepted:>7} accepted");
    }
    println!(
        "{inputs} inputs in {:.1} min (seed {}), {findings} finding(s){}",
        started.elapsed().as_secs_f64() / 60.0,
        cli.seed,
        if findings > 0 {
            format!(" in {}", cli.out.display())
        } else {
            String::new()
        }
    );
    i32::from(findings > 0)
}

fn main() {
    let cli = Cli::parse();
    match cli.command {
        Some(Sub::Worker { start, seconds }) => worker(&cli, start, seconds),
        None => std::process::exit(supervise(&cli)),
    }
}
