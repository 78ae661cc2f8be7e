//! The book's command-line reference, `docs/src/user-guide/cli.md`, rendered from the argument
//! parser so that it cannot drift from `teleop --help`: the top-level help, then every
//! subcommand's long help, each as a text block under its own heading.
//!
//! The test below compares the committed page with a fresh rendering;
//! `UPDATE=1 cargo test -p teleop cli_reference` rewrites the page.

use clap::Command;

/// The committed page, relative to this crate.
const PAGE: &str = "../docs/src/user-guide/cli.md";

/// The reference page for `cli`: its long help and each subcommand's, in declaration order.
pub fn markdown(mut cli: Command) -> String {
    // Building fills in the subcommands' binary names ("teleop run") for their usage lines.
    cli.build();
    let name = cli.get_name().to_owned();
    let mut out = format!(
        "# Command line reference\n\n\
         <!-- Generated from the argument parser of `{name}` (teleop-cli/src/cli_reference.rs): \
         do not edit; `UPDATE=1 cargo test -p teleop cli_reference` rewrites it. -->\n\n\
         Every command prints this text with `--help` (and a shorter form with `-h`). Paths are \
         relative to the working directory.\n"
    );
    let mut section = |title: &str, help: String| {
        out.push_str(&format!(
            "\n## `{title}`\n\n```text\n{}\n```\n",
            help.trim_end()
        ));
    };
    section(&name, cli.render_long_help().to_string());
    for sub in cli.get_subcommands_mut() {
        let title = format!("{name} {}", sub.get_name());
        section(&title, sub.render_long_help().to_string());
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Cli;
    use clap::CommandFactory;
    use std::path::Path;

    #[test]
    fn cli_reference_is_current() {
        let page = markdown(Cli::command());
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join(PAGE);
        if std::env::var_os("UPDATE").is_some() {
            std::fs::write(&path, &page).unwrap();
            return;
        }
        let committed = std::fs::read_to_string(&path).unwrap_or_default();
        assert!(
            committed == page,
            "{} differs from teleop's --help: run `UPDATE=1 cargo test -p teleop cli_reference` \
             and commit the page",
            path.display()
        );
    }

    #[test]
    fn cli_reference_has_every_subcommand_and_option() {
        // Read off the parser's definition, not off the rendering: a section per subcommand,
        // holding every long option and positional argument of that subcommand.
        let page = markdown(Cli::command());
        let cli = Cli::command();
        for sub in cli.get_subcommands() {
            let heading = format!("\n## `teleop {}`\n", sub.get_name());
            let at = page
                .find(&heading)
                .unwrap_or_else(|| panic!("no section {heading:?}"));
            let rest = &page[at + 1..];
            let own = &rest[..rest.find("\n## ").unwrap_or(rest.len())];
            for arg in sub.get_arguments() {
                let shown = match arg.get_long() {
                    Some(long) => format!("--{long}"),
                    None => arg.get_id().as_str().to_uppercase(),
                };
                assert!(own.contains(&shown), "teleop {}: {shown}", sub.get_name());
            }
        }
    }
}
