//! valgrind memcheck over the packaged FMU: the instantiate/setup/init/step/get/free cycle
//! harness and the replay of a corpus, each run as this program under valgrind with XML
//! output, parsed into findings `memcheck-<kind>` attributed to the FMI function on the
//! error's stack.

use crate::error::FuzzError;
use crate::finding::Finding;
use quick_xml::events::Event;
use std::path::{Path, PathBuf};
use std::process::Command;

/// One valgrind error.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct MemError {
    /// `<kind>` (`InvalidRead`, `Leak_DefinitelyLost`, …).
    pub kind: String,
    /// The FMI function on the stack (the first `fmi2…` frame), or `-`.
    pub function: String,
    /// `<what>` or `<xwhat><text>`.
    pub what: String,
    /// `<leakedbytes>` for leaks.
    pub leaked_bytes: u64,
    /// The first frames, for the report.
    pub frames: Vec<String>,
}

impl MemError {
    /// As a finding.
    pub fn finding(&self, context: &str) -> Finding {
        Finding::new(
            &format!("memcheck-{}", self.kind),
            &self.function,
            format!(
                "{} ({context}); stack: {}",
                self.what,
                self.frames.join(" < ")
            ),
        )
    }
}

/// The FMI function an error belongs to: the first frame named `fmi2…` (an exported C
/// symbol: no `::`), else `-`.
fn attribute(frames: &[String]) -> String {
    frames
        .iter()
        .find(|f| f.starts_with("fmi2") && !f.contains("::"))
        .cloned()
        .unwrap_or_else(|| "-".to_owned())
}

/// Parses valgrind's `--xml=yes` output.
pub fn parse_xml(xml: &str) -> Result<Vec<MemError>, String> {
    let mut reader = quick_xml::Reader::from_str(xml);
    let mut path: Vec<String> = Vec::new();
    let mut out = Vec::new();
    let mut cur: Option<MemError> = None;
    let mut stacks = 0;
    let mut complete = false;
    loop {
        let ev = reader.read_event().map_err(|e| format!("XML error: {e}"))?;
        match ev {
            Event::Start(e) => {
                let name = e.name().as_ref().to_owned();
                if name == "error" && path.last().is_some_and(|p| p == "valgrindoutput") {
                    cur = Some(MemError {
                        kind: String::new(),
                        function: String::new(),
                        what: String::new(),
                        leaked_bytes: 0,
                        frames: Vec::new(),
                    });
                    stacks = 0;
                }
                if name == "stack" && cur.is_some() {
                    stacks += 1;
                }
                path.push(name);
            }
            Event::End(e) => {
                let name = e.name().as_ref().to_owned();
                path.pop();
                if name == "error"
                    && path.last().is_some_and(|p| p == "valgrindoutput")
                    && let Some(mut m) = cur.take()
                {
                    m.function = attribute(&m.frames);
                    m.frames.truncate(8);
                    out.push(m);
                }
                if name == "valgrindoutput" {
                    complete = true;
                }
            }
            Event::Text(t) => {
                let Some(m) = cur.as_mut() else { continue };
                let text = t.xml10_content().into_owned();
                let p: Vec<&str> = path.iter().map(String::as_str).collect();
                match p.as_slice() {
                    [.., "error", "kind"] => m.kind = text,
                    [.., "error", "what"] => m.what = text,
                    [.., "error", "xwhat", "text"] => m.what = text,
                    [.., "error", "xwhat", "leakedbytes"] => {
                        m.leaked_bytes = text.trim().parse().unwrap_or(0)
                    }
                    [.., "error", "stack", "frame", "fn"] if stacks == 1 => m.frames.push(text),
                    _ => {}
                }
            }
            Event::Eof => break,
            _ => {}
        }
    }
    if !complete {
        return Err(
            "truncated valgrind XML (no </valgrindoutput>): valgrind or the program died".into(),
        );
    }
    Ok(out)
}

/// Options of `fmi-fuzz memcheck`.
#[derive(Debug, Clone)]
pub struct MemcheckOptions {
    /// This executable (run under valgrind).
    pub exe: PathBuf,
    /// The `.fmu`.
    pub fmu: PathBuf,
    /// Cycles of the harness (0: skip).
    pub cycles: u64,
    /// Corpus directory or file to replay (none: skip).
    pub corpus: Option<PathBuf>,
    /// A suppression file.
    pub suppressions: Option<PathBuf>,
    /// The valgrind program.
    pub valgrind: String,
    /// Where the XML reports go.
    pub out: PathBuf,
}

/// Runs one program under valgrind and returns its errors.
fn under_valgrind(
    opts: &MemcheckOptions,
    label: &str,
    args: &[String],
) -> Result<Vec<MemError>, FuzzError> {
    std::fs::create_dir_all(&opts.out).map_err(|e| FuzzError::io(&opts.out, e))?;
    let xml = opts.out.join(format!("memcheck-{label}.xml"));
    let _ = std::fs::remove_file(&xml);
    let mut cmd = Command::new(&opts.valgrind);
    cmd.args([
        "--tool=memcheck",
        "--leak-check=full",
        "--show-leak-kinds=definite,indirect",
        "--errors-for-leak-kinds=definite,indirect",
        "--num-callers=40",
        "--child-silent-after-fork=yes",
        "--xml=yes",
    ])
    .arg(format!("--xml-file={}", xml.display()));
    if let Some(s) = &opts.suppressions {
        cmd.arg(format!("--suppressions={}", s.display()));
    }
    cmd.arg(&opts.exe).args(args);
    let output = cmd.output().map_err(|e| FuzzError::Process {
        program: opts.valgrind.clone(),
        message: format!("{e} (install the Debian package valgrind)"),
    })?;
    if !output.status.success() {
        let err = String::from_utf8_lossy(&output.stderr);
        let tail: Vec<&str> = err.lines().rev().take(15).collect();
        return Err(FuzzError::Process {
            program: format!("valgrind {}", args.join(" ")),
            message: format!(
                "{}; stderr:\n{}",
                output.status,
                tail.into_iter().rev().collect::<Vec<_>>().join("\n")
            ),
        });
    }
    let text = std::fs::read_to_string(&xml).map_err(|e| FuzzError::io(&xml, e))?;
    parse_xml(&text).map_err(|message| FuzzError::Format {
        path: xml.display().to_string(),
        message,
    })
}

/// Runs the cycle harness and the corpus replay under valgrind; every error becomes a finding.
/// Also prints the errors and leaked bytes per run.
pub fn memcheck(opts: &MemcheckOptions) -> Result<Vec<(Finding, u64)>, FuzzError> {
    let fmu = opts.fmu.display().to_string();
    let mut runs: Vec<(String, Vec<String>)> = Vec::new();
    if opts.cycles > 0 {
        runs.push((
            "cycles".into(),
            vec![
                "cycles".into(),
                "--fmu".into(),
                fmu.clone(),
                "--count".into(),
                opts.cycles.to_string(),
            ],
        ));
    }
    if let Some(c) = &opts.corpus {
        runs.push((
            "corpus".into(),
            vec![
                "replay".into(),
                "--in-process".into(),
                "--report-only".into(),
                "--watchdog-seconds".into(),
                "0".into(),
                "--fmu".into(),
                fmu.clone(),
                c.display().to_string(),
            ],
        ));
    }
    let mut findings: Vec<(Finding, u64)> = Vec::new();
    for (label, args) in runs {
        let t = std::time::Instant::now();
        let errors = under_valgrind(opts, &label, &args)?;
        let leaked: u64 = errors.iter().map(|e| e.leaked_bytes).sum();
        println!(
            "memcheck {label}: {} errors, {leaked} bytes definitely or indirectly lost ({:.1} s)",
            errors.len(),
            t.elapsed().as_secs_f64()
        );
        for e in errors {
            let f = e.finding(&label);
            match findings.iter_mut().find(|(g, _)| g.key() == f.key()) {
                Some((_, n)) => *n += 1,
                None => findings.push((f, 1)),
            }
        }
    }
    Ok(findings)
}

/// Whether `program` can be run.
pub fn available(program: &str) -> bool {
    Command::new(program)
        .arg("--version")
        .output()
        .is_ok_and(|o| o.status.success())
}

/// The default report directory.
pub fn default_out(target: &Path) -> PathBuf {
    target.join("fmi-fuzz").join("memcheck")
}

#[cfg(test)]
mod tests {
    use super::*;

    const XML: &str = r#"<?xml version="1.0"?>
<valgrindoutput>
<protocolversion>4</protocolversion>
<error>
  <unique>0x1</unique>
  <kind>InvalidRead</kind>
  <what>Invalid read of size 8</what>
  <stack>
    <frame><ip>0x1</ip><fn>controller_fmu::fmi::state_ref</fn></frame>
    <frame><ip>0x2</ip><fn>fmi2SetFMUstate</fn></frame>
    <frame><ip>0x3</ip><fn>fmi_fuzz::executor::Executor::dispatch</fn></frame>
  </stack>
  <auxwhat>Address is 0 bytes inside a block of size 96 free'd</auxwhat>
  <stack>
    <frame><ip>0x4</ip><fn>free</fn></frame>
    <frame><ip>0x5</ip><fn>fmi2FreeFMUstate</fn></frame>
  </stack>
</error>
<error>
  <unique>0x2</unique>
  <kind>Leak_DefinitelyLost</kind>
  <xwhat><text>96 bytes in 1 blocks are definitely lost</text><leakedbytes>96</leakedbytes><leakedblocks>1</leakedblocks></xwhat>
  <stack>
    <frame><ip>0x6</ip><fn>malloc</fn></frame>
    <frame><ip>0x7</ip><fn>fmi2GetFMUstate</fn></frame>
  </stack>
</error>
<errorcounts></errorcounts>
</valgrindoutput>
"#;

    #[test]
    fn errors_are_attributed_to_the_fmi_function_of_their_first_stack() {
        let e = parse_xml(XML).unwrap();
        assert_eq!(e.len(), 2);
        assert_eq!(
            (e[0].kind.as_str(), e[0].function.as_str()),
            ("InvalidRead", "fmi2SetFMUstate")
        );
        assert_eq!(e[0].what, "Invalid read of size 8");
        assert_eq!(
            (
                e[1].kind.as_str(),
                e[1].function.as_str(),
                e[1].leaked_bytes
            ),
            ("Leak_DefinitelyLost", "fmi2GetFMUstate", 96)
        );
        assert_eq!(
            e[1].finding("corpus").key(),
            "memcheck-Leak_DefinitelyLost/fmi2GetFMUstate"
        );
    }

    #[test]
    fn a_truncated_report_is_an_error() {
        let cut = &XML[..XML.find("<errorcounts>").unwrap()];
        assert!(parse_xml(cut).unwrap_err().contains("truncated"));
        assert!(
            parse_xml("<valgrindoutput></valgrindoutput>")
                .unwrap()
                .is_empty()
        );
    }
}
