//! `cargo xtask readme [--check]`: the generated sections of README.md — the per-function
//! table of allowed states (from `fmi2_export::state_machine`) and the variable table of each
//! FMU (from its model description) — rewritten between their markers, or (`--check`)
//! compared with what is there. The crates' drift tests check the same sections.

use crate::error::XtaskError;
use crate::fmus::FMUS;
use crate::workspace::Workspace;
use modeldesc::markdown;

/// `(begin, end, content)` of every generated section.
pub fn sections() -> Vec<(String, String, String)> {
    let mut out = vec![(
        fmi2_export::state_machine::TABLE_BEGIN.to_owned(),
        fmi2_export::state_machine::TABLE_END.to_owned(),
        fmi2_export::state_machine::markdown_table(),
    )];
    for f in FMUS {
        out.push((
            markdown::variables_begin(f.identifier),
            markdown::variables_end(f.identifier),
            markdown::variable_table((f.description)()),
        ));
    }
    out
}

/// Rewrites (or with `check`, compares) the generated sections of the workspace's README.
pub fn run(ws: &Workspace, check: bool) -> Result<(), XtaskError> {
    let path = ws.root.join("README.md");
    let text = std::fs::read_to_string(&path).map_err(XtaskError::io("reading", &path))?;
    let mut new = text.clone();
    for (begin, end, content) in sections() {
        new = markdown::replace_section(&new, &begin, &end, &content)
            .map_err(|e| XtaskError::Drift(format!("{}: {e}", path.display())))?;
    }
    if check {
        if new != text {
            return Err(XtaskError::Drift(format!(
                "{}: a generated table drifted; run `cargo xtask readme`",
                path.display()
            )));
        }
        println!("{}: generated tables up to date", path.display());
        return Ok(());
    }
    if new != text {
        std::fs::write(&path, new).map_err(XtaskError::io("writing", &path))?;
        println!("updated {}", path.display());
    }
    Ok(())
}
