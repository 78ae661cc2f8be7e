//! Internal links and anchors: of a built HTML book (every `href`/`src` that is not a URL must
//! name a file of the book, and its `#fragment` an `id` in that file) and of Markdown files read
//! on GitHub (a relative link must name a file of the repository, and its `#fragment` a heading
//! of that file, slugged as GitHub does). Pure functions over file texts, so that the rules are
//! tested without a book on disk.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Component, Path, PathBuf};

/// One broken link: where it is, what it points at, and why it is broken.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Broken {
    /// The file holding the link (relative to the checked root).
    pub file: PathBuf,
    /// The link as written.
    pub target: String,
    /// What is missing.
    pub reason: String,
}

impl std::fmt::Display for Broken {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{}: `{}`: {}",
            self.file.display(),
            self.target,
            self.reason
        )
    }
}

/// True for a link that leaves the checked files: a URL with a scheme (`https:`, `mailto:`)
/// or a protocol-relative `//host` one.
fn is_external(target: &str) -> bool {
    if target.starts_with("//") {
        return true;
    }
    match target.split_once(':') {
        Some((scheme, _)) => {
            !scheme.is_empty()
                && scheme
                    .chars()
                    .all(|c| c.is_ascii_alphanumeric() || "+-.".contains(c))
                && !scheme.contains('/')
        }
        None => false,
    }
}

/// `%xx` escapes decoded (mdBook and GitHub both escape spaces and non-ASCII in links).
fn percent_decode(text: &str) -> String {
    let bytes = text.as_bytes();
    let mut out = Vec::with_capacity(bytes.len());
    let mut i = 0;
    while i < bytes.len() {
        let hex = |b: u8| (b as char).to_digit(16);
        if bytes[i] == b'%'
            && let (Some(h), Some(l)) = (
                bytes.get(i + 1).and_then(|&b| hex(b)),
                bytes.get(i + 2).and_then(|&b| hex(b)),
            )
        {
            out.push((h * 16 + l) as u8);
            i += 3;
        } else {
            out.push(bytes[i]);
            i += 1;
        }
    }
    String::from_utf8_lossy(&out).into_owned()
}

/// `dir/target` with `.` and `..` resolved lexically; `None` if it climbs above the root.
fn resolve(dir: &Path, target: &str) -> Option<PathBuf> {
    let mut parts: Vec<&std::ffi::OsStr> = Vec::new();
    let joined = if let Some(abs) = target.strip_prefix('/') {
        PathBuf::from(abs)
    } else {
        dir.join(target)
    };
    for c in joined.components() {
        match c {
            Component::Normal(p) => parts.push(p),
            Component::ParentDir => {
                parts.pop()?;
            }
            Component::CurDir | Component::RootDir | Component::Prefix(_) => {}
        }
    }
    Some(parts.iter().collect())
}

/// Where `link`, written in `file`, points: the file it names (looked up by `find`, which may
/// map a directory to its index page) and its decoded `#fragment`, if any; or why it names
/// nothing in `place` ("the book", "the repository").
fn locate(
    file: &Path,
    link: &str,
    find: impl Fn(&Path) -> Option<PathBuf>,
    place: &str,
) -> Result<(PathBuf, Option<String>), String> {
    let (file_part, fragment) = match link.split_once('#') {
        Some((f, frag)) => (f, Some(percent_decode(frag)).filter(|f| !f.is_empty())),
        None => (link, None),
    };
    if file_part.is_empty() {
        return Ok((file.to_path_buf(), fragment));
    }
    let dir = file.parent().unwrap_or(Path::new(""));
    let path =
        resolve(dir, &percent_decode(file_part)).ok_or_else(|| format!("points above {place}"))?;
    let found = find(&path).ok_or_else(|| format!("no file `{}` in {place}", path.display()))?;
    Ok((found, fragment))
}

/// The values of every `attr="…"` of an HTML text (double-quoted, as mdBook writes them).
fn attribute_values<'a>(html: &'a str, attr: &str) -> Vec<&'a str> {
    let needle = format!(" {attr}=\"");
    let mut out = Vec::new();
    let mut rest = html;
    while let Some(at) = rest.find(&needle) {
        rest = &rest[at + needle.len()..];
        let Some(end) = rest.find('"') else { break };
        out.push(&rest[..end]);
        rest = &rest[end..];
    }
    out
}

/// `&amp;` and the other entities mdBook writes inside attribute values, decoded.
fn html_unescape(text: &str) -> String {
    text.replace("&quot;", "\"")
        .replace("&#39;", "'")
        .replace("&lt;", "<")
        .replace("&gt;", ">")
        .replace("&amp;", "&")
}

/// The broken internal links of a built HTML site: `files` maps each file's path (relative to
/// the site's root) to its text (HTML files) or to `None` (any other file, e.g. an image).
pub fn check_html(files: &BTreeMap<PathBuf, Option<String>>) -> Vec<Broken> {
    let ids: BTreeMap<&Path, BTreeSet<String>> = files
        .iter()
        .filter_map(|(p, text)| {
            let text = text.as_ref()?;
            let set = attribute_values(text, "id")
                .into_iter()
                .map(html_unescape)
                .collect();
            Some((p.as_path(), set))
        })
        .collect();
    let mut broken = Vec::new();
    for (path, text) in files {
        let Some(text) = text else { continue };
        let links = attribute_values(text, "href")
            .into_iter()
            .chain(attribute_values(text, "src"));
        for raw in links {
            let link = html_unescape(raw);
            if link.is_empty() || is_external(&link) {
                continue;
            }
            let without_query = link.split('?').next().unwrap_or("");
            let find = |p: &Path| {
                [p.to_path_buf(), p.join("index.html")]
                    .into_iter()
                    .find(|c| files.contains_key(c))
            };
            let reason = match locate(path, without_query, find, "the book") {
                Err(reason) => reason,
                Ok((target, Some(frag)))
                    if ids
                        .get(target.as_path())
                        .is_some_and(|set| !set.contains(&frag)) =>
                {
                    format!("no id `{frag}` in `{}`", target.display())
                }
                Ok(_) => continue,
            };
            broken.push(Broken {
                file: path.clone(),
                target: link,
                reason,
            });
        }
    }
    broken
}

/// GitHub's anchor of a heading: lower case, punctuation other than `-` and `_` dropped,
/// spaces as `-` (each one, so `a — b` gives `a--b`); markup characters count as punctuation.
pub fn github_slug(heading: &str) -> String {
    heading
        .trim()
        .to_lowercase()
        .chars()
        .filter_map(|c| match c {
            ' ' => Some('-'),
            c if c.is_alphanumeric() || c == '-' || c == '_' => Some(c),
            _ => None,
        })
        .collect()
}

/// The text of a Markdown file outside fenced code blocks, line by line.
fn prose_lines(markdown: &str) -> impl Iterator<Item = &str> {
    let mut fence: Option<&str> = None;
    markdown.lines().filter(move |line| {
        let t = line.trim_start();
        let marker = ["```", "~~~"].into_iter().find(|m| t.starts_with(m));
        match (fence, marker) {
            (None, Some(m)) => {
                fence = Some(m);
                false
            }
            (Some(open), Some(m)) if m == open => {
                fence = None;
                false
            }
            (Some(_), _) => false,
            (None, None) => true,
        }
    })
}

/// The anchors of a Markdown file's ATX headings (`#`–`######`), with GitHub's `-1`, `-2`, …
/// for repeated ones.
pub fn markdown_anchors(markdown: &str) -> BTreeSet<String> {
    let mut seen: BTreeMap<String, usize> = BTreeMap::new();
    let mut out = BTreeSet::new();
    for line in prose_lines(markdown) {
        let hashes = line.chars().take_while(|&c| c == '#').count();
        if !(1..=6).contains(&hashes) || !line[hashes..].starts_with(' ') {
            continue;
        }
        let slug = github_slug(line[hashes..].trim().trim_end_matches('#'));
        let n = seen.entry(slug.clone()).or_insert(0);
        out.insert(if *n == 0 {
            slug.clone()
        } else {
            format!("{slug}-{n}")
        });
        *n += 1;
    }
    out
}

/// The link targets of a Markdown text: inline links and images `[…](target)`, reference
/// definitions `[x]: target`, and `src="…"`/`href="…"` of inline HTML; code spans and fenced
/// blocks skipped.
pub fn markdown_links(markdown: &str) -> Vec<String> {
    let mut out = Vec::new();
    for line in prose_lines(markdown) {
        // Code spans hold examples, not links.
        let mut prose = String::new();
        for (i, part) in line.split('`').enumerate() {
            if i % 2 == 0 {
                prose.push_str(part);
            }
        }
        let trimmed = prose.trim_start();
        if trimmed.starts_with('[')
            && let Some((_, def)) = trimmed.split_once("]:")
        {
            if let Some(t) = def.split_whitespace().next() {
                out.push(t.trim_matches(['<', '>']).to_owned());
            }
            continue;
        }
        let mut rest = prose.as_str();
        while let Some(at) = rest.find("](") {
            rest = &rest[at + 2..];
            let end = rest.find(')').unwrap_or(rest.len());
            let inside = rest[..end].trim();
            // `[x](target "title")`: the target is the first word.
            if let Some(t) = inside.split_whitespace().next() {
                out.push(t.trim_matches(['<', '>']).to_owned());
            }
            rest = &rest[end..];
        }
        for attr in ["src", "href"] {
            out.extend(
                attribute_values(&prose, attr)
                    .into_iter()
                    .map(str::to_owned),
            );
        }
    }
    out
}

/// The broken relative links of the Markdown file `file` (a path relative to `root`), read as
/// GitHub shows it: `exists(path)` tells whether a repository path (relative to `root`) is a
/// file or directory, `read(path)` gives a Markdown file's text for its anchors.
pub fn check_markdown(
    file: &Path,
    text: &str,
    exists: impl Fn(&Path) -> bool,
    read: impl Fn(&Path) -> Option<String>,
) -> Vec<Broken> {
    let mut broken = Vec::new();
    for link in markdown_links(text) {
        if link.is_empty() || is_external(&link) {
            continue;
        }
        let find = |p: &Path| exists(p).then(|| p.to_path_buf());
        let reason = match locate(file, &link, find, "the repository") {
            Err(reason) => reason,
            Ok((target, Some(frag))) if target.extension().is_some_and(|e| e == "md") => {
                let anchors = if target == file {
                    markdown_anchors(text)
                } else {
                    read(&target)
                        .map(|t| markdown_anchors(&t))
                        .unwrap_or_default()
                };
                if anchors.contains(&frag.to_lowercase()) {
                    continue;
                }
                format!(
                    "no heading with the anchor `{frag}` in `{}`",
                    target.display()
                )
            }
            Ok(_) => continue,
        };
        broken.push(Broken {
            file: file.to_path_buf(),
            target: link,
            reason,
        });
    }
    broken
}

/// The chapter files a `SUMMARY.md` lists (relative to the book's `src`).
pub fn summary_chapters(summary: &str) -> BTreeSet<PathBuf> {
    markdown_links(summary)
        .into_iter()
        .filter(|l| !is_external(l) && !l.is_empty())
        .map(|l| PathBuf::from(percent_decode(l.split('#').next().unwrap_or(""))))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn site(files: &[(&str, Option<&str>)]) -> BTreeMap<PathBuf, Option<String>> {
        files
            .iter()
            .map(|(p, t)| (PathBuf::from(p), t.map(str::to_owned)))
            .collect()
    }

    #[test]
    fn a_book_with_good_links_has_no_finding() {
        let files = site(&[
            (
                "index.html",
                Some(
                    r##"<a href="guide/run.html#the-output">x</a> <img src="figures/a.png"> <a href="https://example.org/x#y">e</a> <a href="#top">t</a><h1 id="top">T</h1>"##,
                ),
            ),
            (
                "guide/run.html",
                Some(
                    r##"<h2 id="the-output">O</h2><a href="../index.html">up</a><a href="../">dir</a>"##,
                ),
            ),
            ("figures/a.png", None),
        ]);
        assert_eq!(check_html(&files), vec![]);
    }

    #[test]
    fn a_missing_file_or_anchor_is_named() {
        let files = site(&[
            (
                "index.html",
                Some(
                    r##"<a href="guide/gone.html">a</a><a href="guide/run.html#nope">b</a><a href="#self">c</a><a href="../../x.html">d</a>"##,
                ),
            ),
            ("guide/run.html", Some(r##"<h2 id="yes">Y</h2>"##)),
        ]);
        let found: Vec<String> = check_html(&files).iter().map(|b| b.to_string()).collect();
        assert_eq!(
            found,
            vec![
                "index.html: `guide/gone.html`: no file `guide/gone.html` in the book",
                "index.html: `guide/run.html#nope`: no id `nope` in `guide/run.html`",
                "index.html: `#self`: no id `self` in `index.html`",
                "index.html: `../../x.html`: points above the book",
            ]
        );
    }

    #[test]
    fn escaped_attribute_text_in_code_is_not_a_link() {
        // mdBook escapes code: `href=&quot;x&quot;` in a code block is text.
        let files = site(&[(
            "a.html",
            Some("<code>&lt;a href=&quot;gone.html&quot;&gt;</code>"),
        )]);
        assert_eq!(check_html(&files), vec![]);
    }

    #[test]
    fn github_slugs_follow_githubs_rule() {
        // Written out by hand from GitHub's rendering of such headings.
        assert_eq!(github_slug("Change a gain"), "change-a-gain");
        assert_eq!(
            github_slug("Use the FMUs in a host"),
            "use-the-fmus-in-a-host"
        );
        assert_eq!(github_slug("`teleop run` — outputs"), "teleop-run--outputs");
        assert_eq!(github_slug("From Python (3.9+)"), "from-python-39");
        let anchors = markdown_anchors("# A\n## A\n```\n# not a heading\n```\n### b_c #\n");
        let expected: BTreeSet<String> = ["a", "a-1", "b_c"].map(String::from).into();
        assert_eq!(anchors, expected);
    }

    #[test]
    fn markdown_links_skip_code_and_take_definitions() {
        let md = "See [a](docs/a.md#x \"t\") and ![f](f.png), `[no](code.md)`.\n\
                  ```sh\n[no](fenced.md)\n```\n[ref]: <b.md>\n<img src=\"c.svg\">\n";
        assert_eq!(
            markdown_links(md),
            vec!["docs/a.md#x", "f.png", "b.md", "c.svg"]
        );
    }

    #[test]
    fn a_readme_link_to_a_missing_file_or_heading_is_named() {
        let readme = "# Top\n[ok](docs/a.md#part-one) [self](#top) [bad](#nowhere) \
                      [gone](docs/b.md) [anchor](docs/a.md#part-two) [dir](scripts)\n";
        let exists = |p: &Path| ["docs/a.md", "scripts"].iter().any(|e| p == Path::new(e));
        let read = |p: &Path| (p == Path::new("docs/a.md")).then(|| "## Part one\n".to_owned());
        let found: Vec<String> = check_markdown(Path::new("README.md"), readme, exists, read)
            .iter()
            .map(|b| b.to_string())
            .collect();
        assert_eq!(
            found,
            vec![
                "README.md: `#nowhere`: no heading with the anchor `nowhere` in `README.md`",
                "README.md: `docs/b.md`: no file `docs/b.md` in the repository",
                "README.md: `docs/a.md#part-two`: no heading with the anchor `part-two` in `docs/a.md`",
            ]
        );
    }

    #[test]
    fn summary_chapters_are_the_linked_files() {
        let summary =
            "# Summary\n[Intro](intro.md)\n# Part\n- [A](guide/a.md)\n  - [B](guide/b.md)\n";
        let expected: BTreeSet<PathBuf> = ["intro.md", "guide/a.md", "guide/b.md"]
            .map(PathBuf::from)
            .into();
        assert_eq!(summary_chapters(summary), expected);
    }
}
