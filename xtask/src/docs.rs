//! `cargo xtask docs`: build the book (`docs/`, mdBook) into `<target>/book` and check its
//! links. Fails on a broken internal link or anchor of the built book or of README.md, and on
//! a page of `docs/src` that `SUMMARY.md` does not list (it would not be built, so nothing
//! could link to it).
//!
//! mdBook is not in Debian or PyPI here, so it comes from crates.io: `cargo install` of a pinned
//! version into `<target>/tools`, once (a few minutes on two cores), then reused.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;

use crate::error::XtaskError;
use crate::links::{self, Broken};
use crate::workspace::{Workspace, cargo, run_captured};

/// The mdBook release the book is built with (its `--locked` dependency set).
pub const MDBOOK_VERSION: &str = "0.5.4";

/// `<target>/tools/bin/mdbook`, installed by [`ensure_mdbook`].
fn mdbook_path(ws: &Workspace) -> PathBuf {
    ws.target_dir.join("tools").join("bin").join("mdbook")
}

/// The pinned mdBook, installed into `<target>/tools` unless it is there already.
fn ensure_mdbook(ws: &Workspace) -> Result<PathBuf, XtaskError> {
    let path = mdbook_path(ws);
    let version = Command::new(&path)
        .arg("--version")
        .output()
        .ok()
        .map(|o| String::from_utf8_lossy(&o.stdout).into_owned());
    if version.is_some_and(|v| v.trim() == format!("mdbook v{MDBOOK_VERSION}")) {
        return Ok(path);
    }
    println!(
        "installing mdbook {MDBOOK_VERSION} into {} (once; a few minutes)",
        ws.target_dir.join("tools").display()
    );
    let mut cmd = cargo();
    // Without default features: no `serve`/`watch` (a web server and a file watcher the
    // build does not need) and no search index.
    cmd.args([
        "install",
        "mdbook",
        "--locked",
        "--no-default-features",
        "--quiet",
    ])
    .args(["--version", MDBOOK_VERSION, "--root"])
    .arg(ws.target_dir.join("tools"));
    run_captured(cmd)?;
    Ok(path)
}

/// Every file under `dir`, relative to it, with the text of those `keep` selects.
fn read_tree(
    dir: &Path,
    keep: &dyn Fn(&Path) -> bool,
) -> Result<BTreeMap<PathBuf, Option<String>>, XtaskError> {
    let mut out = BTreeMap::new();
    let mut pending = vec![dir.to_path_buf()];
    while let Some(d) = pending.pop() {
        for entry in std::fs::read_dir(&d).map_err(XtaskError::io("reading", &d))? {
            let path = entry.map_err(XtaskError::io("reading", &d))?.path();
            if path.is_dir() {
                pending.push(path);
                continue;
            }
            let text = if keep(&path) {
                Some(std::fs::read_to_string(&path).map_err(XtaskError::io("reading", &path))?)
            } else {
                None
            };
            let rel = path.strip_prefix(dir).unwrap_or(&path).to_path_buf();
            out.insert(rel, text);
        }
    }
    Ok(out)
}

/// Pages of `docs/src` that `SUMMARY.md` does not list.
fn unlisted_pages(src: &Path) -> Result<Vec<Broken>, XtaskError> {
    let summary_path = src.join("SUMMARY.md");
    let summary =
        std::fs::read_to_string(&summary_path).map_err(XtaskError::io("reading", &summary_path))?;
    let listed = links::summary_chapters(&summary);
    let pages = read_tree(src, &|_| false)?;
    Ok(pages
        .keys()
        .filter(|p| p.extension().is_some_and(|e| e == "md"))
        .filter(|p| p.as_path() != Path::new("SUMMARY.md") && !listed.contains(*p))
        .map(|p| Broken {
            file: Path::new("docs/src").join(p),
            target: "SUMMARY.md".into(),
            reason: "the page is not listed in docs/src/SUMMARY.md, so the book leaves it out"
                .into(),
        })
        .collect())
}

/// Builds the book into `<target>/book` and checks the links of the book and of README.md.
pub fn run(ws: &Workspace) -> Result<(), XtaskError> {
    let mdbook = ensure_mdbook(ws)?;
    let book = ws.target_dir.join("book");
    let mut cmd = Command::new(&mdbook);
    cmd.arg("build")
        .arg(ws.root.join("docs"))
        .arg("--dest-dir")
        .arg(&book);
    run_captured(cmd)?;
    let html = |p: &Path| p.extension().is_some_and(|e| e == "html");
    let site = read_tree(&book, &html)?;
    let mut broken: Vec<Broken> = links::check_html(&site)
        .into_iter()
        .map(|b| Broken {
            file: Path::new("target/book").join(&b.file),
            ..b
        })
        .collect();
    broken.extend(unlisted_pages(&ws.root.join("docs").join("src"))?);
    let readme_path = ws.root.join("README.md");
    let readme =
        std::fs::read_to_string(&readme_path).map_err(XtaskError::io("reading", &readme_path))?;
    broken.extend(links::check_markdown(
        Path::new("README.md"),
        &readme,
        |p| ws.root.join(p).exists(),
        |p| std::fs::read_to_string(ws.root.join(p)).ok(),
    ));
    if broken.is_empty() {
        let pages = site.keys().filter(|p| html(p)).count();
        println!(
            "built {} ({pages} HTML files): every internal link and anchor of the book and of \
             README.md resolves",
            book.display()
        );
        return Ok(());
    }
    let list: Vec<String> = broken.iter().map(|b| format!("  {b}")).collect();
    Err(XtaskError::Drift(format!(
        "{} broken link(s):\n{}",
        broken.len(),
        list.join("\n")
    )))
}
