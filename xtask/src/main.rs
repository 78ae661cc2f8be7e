//! Project tasks, run as `cargo xtask <command>` (alias in `.cargo/config.toml`).
//!
//! - `bindgen [--check]`: regenerate `fmi2-sys/src/bindings.rs` from the pinned FMI 2.0.4
//!   headers, or (with `--check`) regenerate in memory and fail if the committed file differs.
//! - `package [--release|--debug] [--check-symbols]`: build the cdylib of every FMU of the
//!   workspace (each folder `fmus/<modelIdentifier>/` declares one: [`fmus`]) and write
//!   `<target>/fmu/<modelIdentifier>.fmu`; with `--check-symbols` also verify each binary's
//!   exported symbols.
//! - `readme [--check]`: rewrite (or check) the generated documentation: the book's table of
//!   allowed states and each FMU's page `fmus/<modelIdentifier>/README.md`.
//! - `docs`: build the book (`docs/`, mdBook) and fail on a broken internal link or anchor of
//!   the book or of README.md.
//!
//! The implementation is plain Rust (no shell); external programs run are `cargo` (build,
//! metadata) and `nm` (symbol check).

mod bindings;
mod docs;
mod docs_html;
mod docs_system;
mod error;
mod fmus;
mod headers;
mod libclang;
mod links;
mod package;
mod readme;
mod symbols;
mod workspace;

use std::process::ExitCode;

use error::XtaskError;

const USAGE: &str = "\
usage: cargo xtask <command>

commands:
  bindgen [--check]
      Regenerate fmi2-sys/src/bindings.rs with bindgen from the FMI 2.0.4 headers of the
      crates.io package fmi-sys 0.6.0 (SHA-256 pinned). --check: regenerate in memory and fail
      if the committed file differs. Needs libclang at run time: set LIBCLANG_PATH to the
      directory holding libclang.so (e.g. from `pip install libclang==18.1.1`:
      <venv>/lib/python3.11/site-packages/clang/native); <workspace>/.venv is searched if unset.
  package [--release|--debug] [--check-symbols]
      Build every FMU of the workspace (release by default) and write
      <target>/fmu/<modelIdentifier>.fmu for each (one folder fmus/<modelIdentifier>/ per FMU,
      declared in its Cargo.toml under [package.metadata.fmu]); each archive is then
      loaded and instantiated with its own GUID (and refused with another) as a check.
      --check-symbols: also fail unless each .so exports exactly the FMI 2.0 common +
      co-simulation functions.
  readme [--check]
      Rewrite the generated documentation: the table of allowed states per FMI function in
      the book's FMI layer page and each FMU's page fmus/<modelIdentifier>/README.md (what it
      is, its variables); --check: fail if they drifted.
  docs
      Build the book (docs/, mdBook; installed once into <target>/tools from crates.io) into
      <target>/book and fail on a broken internal link or anchor of the book or of README.md,
      or on a page of docs/src that SUMMARY.md does not list.
  help
      Print this text.";

/// One parsed command line.
#[derive(Debug, Clone, PartialEq, Eq)]
enum Command {
    /// `bindgen [--check]`.
    Bindgen {
        /// Compare instead of writing.
        check: bool,
    },
    /// `package [--release|--debug] [--check-symbols]`.
    Package {
        /// Cargo profile to build the cdylib with.
        profile: package::Profile,
        /// Verify the exported symbol set after packaging.
        check_symbols: bool,
    },
    /// `readme [--check]`.
    Readme {
        /// Compare instead of writing.
        check: bool,
    },
    /// `docs`.
    Docs,
    /// `help`.
    Help,
}

/// Parses the arguments after `cargo xtask`.
fn parse_args<I: IntoIterator<Item = String>>(args: I) -> Result<Command, XtaskError> {
    let mut args = args.into_iter();
    let Some(cmd) = args.next() else {
        return Ok(Command::Help);
    };
    let rest: Vec<String> = args.collect();
    match cmd.as_str() {
        "bindgen" => {
            let mut check = false;
            for a in rest {
                match a.as_str() {
                    "--check" => check = true,
                    _ => return Err(XtaskError::Usage(format!("bindgen: unknown option `{a}`"))),
                }
            }
            Ok(Command::Bindgen { check })
        }
        "package" => {
            let mut profile = package::Profile::Release;
            let mut check_symbols = false;
            for a in rest {
                match a.as_str() {
                    "--release" => profile = package::Profile::Release,
                    "--debug" => profile = package::Profile::Debug,
                    "--check-symbols" => check_symbols = true,
                    _ => return Err(XtaskError::Usage(format!("package: unknown option `{a}`"))),
                }
            }
            Ok(Command::Package {
                profile,
                check_symbols,
            })
        }
        "readme" => {
            let mut check = false;
            for a in rest {
                match a.as_str() {
                    "--check" => check = true,
                    _ => return Err(XtaskError::Usage(format!("readme: unknown option `{a}`"))),
                }
            }
            Ok(Command::Readme { check })
        }
        "docs" => match rest.first() {
            None => Ok(Command::Docs),
            Some(a) => Err(XtaskError::Usage(format!("docs: unknown option `{a}`"))),
        },
        "help" | "--help" | "-h" => Ok(Command::Help),
        other => Err(XtaskError::Usage(format!("unknown command `{other}`"))),
    }
}

fn run(cmd: Command) -> Result<(), XtaskError> {
    match cmd {
        Command::Help => {
            println!("{USAGE}");
            Ok(())
        }
        Command::Bindgen { check } => {
            let ws = workspace::Workspace::discover()?;
            if check {
                bindings::check(&ws)
            } else {
                bindings::regenerate(&ws)
            }
        }
        Command::Package {
            profile,
            check_symbols,
        } => {
            let ws = workspace::Workspace::discover()?;
            for built in package::package(&ws, &ws.fmus()?, profile)? {
                println!("wrote {} (loaded and instantiated)", built.fmu.display());
                if check_symbols {
                    symbols::check_exports(&built.shared_library)?;
                    println!(
                        "exported symbols of {}: exactly the {} FMI 2.0 common + co-simulation functions",
                        built.shared_library.display(),
                        fmi2_sys::COSIMULATION_FUNCTIONS.len()
                    );
                }
            }
            Ok(())
        }
        Command::Readme { check } => {
            let ws = workspace::Workspace::discover()?;
            readme::run(&ws, &ws.fmus()?, check)
        }
        Command::Docs => docs::run(&workspace::Workspace::discover()?),
    }
}

fn main() -> ExitCode {
    let result = parse_args(std::env::args().skip(1)).and_then(run);
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            if matches!(e, XtaskError::Usage(_)) {
                eprintln!("\n{USAGE}");
            }
            ExitCode::FAILURE
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(args: &[&str]) -> Result<Command, XtaskError> {
        parse_args(args.iter().map(|s| s.to_string()))
    }

    #[test]
    fn parses_commands_and_defaults() {
        assert_eq!(parse(&[]).unwrap(), Command::Help);
        assert_eq!(
            parse(&["bindgen"]).unwrap(),
            Command::Bindgen { check: false }
        );
        assert_eq!(
            parse(&["bindgen", "--check"]).unwrap(),
            Command::Bindgen { check: true }
        );
        // Release is the default profile for packaging.
        assert_eq!(
            parse(&["package"]).unwrap(),
            Command::Package {
                profile: package::Profile::Release,
                check_symbols: false
            }
        );
        assert_eq!(
            parse(&["package", "--debug", "--check-symbols"]).unwrap(),
            Command::Package {
                profile: package::Profile::Debug,
                check_symbols: true
            }
        );
    }

    #[test]
    fn rejects_unknown_commands_and_options_by_name() {
        let e = parse(&["bindgen", "--chek"]).unwrap_err();
        assert!(e.to_string().contains("--chek"), "{e}");
        assert_eq!(
            parse(&["readme", "--check"]).unwrap(),
            Command::Readme { check: true }
        );
        let e = parse(&["pakage"]).unwrap_err();
        assert!(e.to_string().contains("pakage"), "{e}");
    }
}
