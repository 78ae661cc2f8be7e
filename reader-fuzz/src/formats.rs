//! Structured mutators of the formats the readers share: TOML (scenarios, sweeps), line-based
//! text (the journal, XML documents as the writer lays them out) and zip archives (SSP
//! packages). Each keeps most of its input valid and changes one thing, so that inputs reach
//! past the parser into validation; a share of raw byte mutations exercises the parsers.

use crate::driver::{INTERESTING_INTEGERS, INTERESTING_REALS, mutate_bytes};
use fmi_fuzz::rng::Rng;
use std::io::{Read, Write};
use toml::{Table, Value};

/// One step of a path into a TOML document.
#[derive(Debug, Clone)]
enum Step {
    Key(String),
    Index(usize),
}

fn paths(v: &Value, here: &mut Vec<Step>, out: &mut Vec<Vec<Step>>) {
    out.push(here.clone());
    match v {
        Value::Table(t) => {
            for (k, x) in t {
                here.push(Step::Key(k.clone()));
                paths(x, here, out);
                here.pop();
            }
        }
        Value::Array(a) => {
            for (i, x) in a.iter().enumerate() {
                here.push(Step::Index(i));
                paths(x, here, out);
                here.pop();
            }
        }
        _ => {}
    }
}

fn at<'a>(v: &'a mut Value, path: &[Step]) -> Option<&'a mut Value> {
    path.iter().try_fold(v, |v, s| match (s, v) {
        (Step::Key(k), Value::Table(t)) => t.get_mut(k),
        (Step::Index(i), Value::Array(a)) => a.get_mut(*i),
        _ => None,
    })
}

/// Every leaf value of the documents: the vocabulary of near-valid replacements (the valid
/// enumeration strings, realistic numbers).
pub fn toml_dictionary(documents: &[Vec<u8>]) -> Vec<Value> {
    let mut out = Vec::new();
    for d in documents {
        let Some(t) = std::str::from_utf8(d)
            .ok()
            .and_then(|s| toml::from_str::<Table>(s).ok())
        else {
            continue;
        };
        let root = Value::Table(t);
        let mut all = Vec::new();
        paths(&root, &mut Vec::new(), &mut all);
        let mut root = root;
        for p in all {
            if let Some(v) = at(&mut root, &p)
                && !matches!(v, Value::Table(_) | Value::Array(_))
            {
                out.push(v.clone());
            }
        }
    }
    out
}

fn interesting_value(rng: &mut Rng, dictionary: &[Value]) -> Value {
    match rng.below(7) {
        0 | 1 => Value::Float(*rng.pick(&INTERESTING_REALS)),
        2 => Value::Integer(*rng.pick(&INTERESTING_INTEGERS)),
        3 if !dictionary.is_empty() => rng.pick(dictionary).clone(),
        4 => Value::String(
            rng.pick(&["", "x", "two\nlines", "a,b\"c", "../../etc", "\u{0}", "ü"])
                .to_string(),
        ),
        5 => Value::Boolean(rng.chance(0.5)),
        _ => Value::Array(
            (0..rng.below(5))
                .map(|_| Value::Float(*rng.pick(&INTERESTING_REALS)))
                .collect(),
        ),
    }
}

/// One structured change of a TOML document: a value replaced (interesting values, values of
/// the dictionary, a number scaled by a power of ten), a key removed or an unknown one added,
/// an array lengthened or shortened; one input in seven gets a raw byte mutation instead.
pub fn mutate_toml(input: &[u8], dictionary: &[Value], rng: &mut Rng) -> Vec<u8> {
    let parsed = std::str::from_utf8(input)
        .ok()
        .and_then(|s| toml::from_str::<Table>(s).ok());
    let Some(table) = parsed.filter(|_| !rng.chance(1.0 / 7.0)) else {
        return mutate_bytes(input, rng);
    };
    let mut root = Value::Table(table);
    let mut all = Vec::new();
    paths(&root, &mut Vec::new(), &mut all);
    let path = rng.pick(&all).clone();
    let op = rng.below(6);
    if let Some(v) = at(&mut root, &path) {
        match (op, &mut *v) {
            (0 | 1, _) => *v = interesting_value(rng, dictionary),
            (2, Value::Float(x)) => *x *= 10f64.powi(rng.below(25) as i32 - 12),
            (2, Value::Integer(i)) => *i = i.saturating_mul(10i64.pow(rng.below(12) as u32)),
            (3, Value::Table(t)) => {
                t.insert(
                    format!("bogus_{}", rng.below(100)),
                    interesting_value(rng, dictionary),
                );
            }
            (4, Value::Array(a)) => {
                if rng.chance(0.5) && !a.is_empty() {
                    a.truncate(rng.index(a.len()));
                } else if let Some(x) = a.first().cloned() {
                    a.extend(std::iter::repeat_n(x, 1 + rng.index(3)));
                }
            }
            _ => *v = interesting_value(rng, dictionary),
        }
    }
    if op == 5
        && let Some((Step::Key(k), parent)) = path.split_last()
        && let Some(Value::Table(t)) = at(&mut root, parent)
    {
        t.remove(k);
    }
    match root {
        Value::Table(t) => toml::to_string(&t).map_or_else(|_| input.to_vec(), String::into_bytes),
        _ => input.to_vec(),
    }
}

/// The char boundary at or before byte `i` of `s`.
fn boundary(s: &str, i: usize) -> usize {
    (0..=i.min(s.len()))
        .rev()
        .find(|&k| s.is_char_boundary(k))
        .unwrap_or(0)
}

/// One change of a line-based text: a line dropped, repeated, swapped with another, cut short,
/// replaced by part of another, or a deep nest of XML elements inserted; else a byte mutation.
pub fn mutate_lines(input: &[u8], rng: &mut Rng) -> Vec<u8> {
    let Ok(text) = std::str::from_utf8(input) else {
        return mutate_bytes(input, rng);
    };
    let mut lines: Vec<String> = text.split_inclusive('\n').map(str::to_owned).collect();
    if lines.is_empty() || rng.chance(0.25) {
        return mutate_bytes(input, rng);
    }
    let i = rng.index(lines.len());
    let j = rng.index(lines.len());
    match rng.below(7) {
        0 => {
            lines.remove(i);
        }
        1 => {
            let l = lines[i].clone();
            lines.insert(j, l);
        }
        2 => lines.swap(i, j),
        3 => {
            let cut = rng.index(lines[i].len().max(1));
            let mut l = lines[i].clone();
            l.truncate(boundary(&l, cut));
            lines[i] = l;
        }
        4 => {
            let depth = 1 + rng.index(200);
            lines.insert(
                i,
                format!("{}{}\n", "<a>".repeat(depth), "</a>".repeat(depth)),
            );
        }
        5 => {
            // A quoted value (an attribute, a field) replaced by an interesting one.
            let l = &lines[i];
            if let Some(open) = l.find('"')
                && let Some(len) = l[open + 1..].find('"')
            {
                let v = if rng.chance(0.5) {
                    format!("{:?}", rng.pick(&INTERESTING_REALS))
                } else {
                    rng.pick(&["", "NaN", "inf", "-1", "1e308", "x", "&amp;", "dob_teleop"])
                        .to_string()
                };
                lines[i] = format!("{}{v}{}", &l[..=open], &l[open + 1 + len..]);
            }
        }
        _ => {
            let l = lines[j].clone();
            let at = boundary(&lines[i], rng.index(lines[i].len().max(1)));
            lines[i].insert_str(at, &l);
        }
    }
    lines.concat().into_bytes()
}

/// The entries of a zip archive, or `None` if it is not one.
pub fn unzip(bytes: &[u8]) -> Option<Vec<(String, Vec<u8>)>> {
    let mut z = zip::ZipArchive::new(std::io::Cursor::new(bytes)).ok()?;
    (0..z.len())
        .map(|i| {
            let mut f = z.by_index(i).ok()?;
            let mut b = Vec::new();
            f.read_to_end(&mut b).ok()?;
            Some((f.name().to_owned(), b))
        })
        .collect()
}

/// A zip archive of `entries` (deflated, but for entries of a few bytes: each deflater zeroes
/// a few hundred kB of state, which for thousands of empty entries was most of a run's time).
pub fn zip(entries: &[(String, Vec<u8>)]) -> Vec<u8> {
    let mut out = std::io::Cursor::new(Vec::new());
    let mut z = zip::ZipWriter::new(&mut out);
    let options = |b: &[u8]| {
        zip::write::SimpleFileOptions::default().compression_method(if b.len() < 64 {
            zip::CompressionMethod::Stored
        } else {
            zip::CompressionMethod::Deflated
        })
    };
    for (name, b) in entries {
        // A name the writer refuses (or a duplicate) just leaves the entry out.
        if z.start_file(name.as_str(), options(b)).is_ok() {
            let _ = z.write_all(b);
        }
    }
    let _ = z.finish();
    out.into_inner()
}

/// What a zip mutator knows of one archive format.
pub struct ZipShape {
    /// Names an entry may be renamed to: escaping, absolute, empty, the format's own.
    pub names: &'static [&'static str],
    /// Name suffixes of the documents that `text` mutates.
    pub documents: &'static [&'static str],
    /// Whether a share of the inputs get a change of the container itself (names the writer
    /// refuses, duplicate names, header fields, symbolic links, corrupt compressed data, cuts
    /// at a record): [`crate::zip_layout`].
    pub layout: bool,
}

/// An SSP package.
pub const SSP: ZipShape = ZipShape {
    names: &["../x", "/abs", "SystemStructure.ssd", "a//b", ""],
    documents: &[".ssd", ".ssv"],
    layout: false,
};

/// One change of a zip archive: one of its text entries mutated by `text` (most inputs), an
/// entry dropped, renamed, repeated or inflated, thousands of entries added, or (if the shape
/// says so) a change of the container's layout; else a byte mutation of the archive itself.
pub fn mutate_zip(
    input: &[u8],
    rng: &mut Rng,
    shape: &ZipShape,
    text: &dyn Fn(&[u8], &mut Rng) -> Vec<u8>,
) -> Vec<u8> {
    let Some(mut entries) = unzip(input).filter(|e| !e.is_empty() && !rng.chance(0.15)) else {
        return mutate_bytes(input, rng);
    };
    if shape.layout && rng.chance(0.3) {
        return crate::zip_layout::mutate(&entries, shape, rng);
    }
    let i = rng.index(entries.len());
    match rng.below(10) {
        0 => {
            entries.remove(i);
        }
        1 => entries[i].0 = rng.pick(shape.names).to_string(),
        2 => {
            let e = entries[i].clone();
            entries.push(e);
        }
        3 => entries.push(("resources/big.bin".into(), vec![0; 1 << 20])),
        4 => entries.extend((0..4100).map(|k| (format!("many/{k}"), Vec::new()))),
        _ => {
            let docs: Vec<usize> = (0..entries.len())
                .filter(|&k| shape.documents.iter().any(|d| entries[k].0.ends_with(d)))
                .collect();
            let k = if docs.is_empty() { i } else { *rng.pick(&docs) };
            entries[k].1 = text(&entries[k].1, rng);
        }
    }
    zip(&entries)
}

/// The attributes of an XML text as written (`key="value"`): (start of the key, the key, the
/// value's byte range).
fn xml_attributes(text: &str) -> Vec<(usize, &str, std::ops::Range<usize>)> {
    let b = text.as_bytes();
    let mut out = Vec::new();
    let mut from = 0;
    while let Some(k) = text[from..].find("=\"") {
        let eq = from + k;
        let start = text[..eq]
            .rfind(|c: char| !(c.is_ascii_alphanumeric() || "_:.-".contains(c)))
            .map_or(0, |s| s + 1);
        let value = eq + 2;
        let Some(len) = text[value..].find('"') else {
            break;
        };
        if start < eq && b[start.saturating_sub(1)].is_ascii_whitespace() {
            out.push((start, &text[start..eq], value..value + len));
        }
        from = value + len + 1;
    }
    out
}

/// Every attribute of the documents, as (key, value): the vocabulary of near-valid values
/// (causalities, variabilities, value references, numbers of the same attribute).
pub fn xml_dictionary(documents: &[Vec<u8>]) -> Vec<(String, String)> {
    let mut out: Vec<(String, String)> = documents
        .iter()
        .filter_map(|d| std::str::from_utf8(d).ok())
        .flat_map(|t| {
            xml_attributes(t)
                .into_iter()
                .map(|(_, k, v)| (k.to_owned(), t[v].to_owned()))
        })
        .collect();
    out.sort();
    out.dedup();
    out
}

/// One change of an XML document: an attribute's value replaced by another value of the same
/// attribute (from `dictionary`) or by an interesting one, an attribute removed or repeated,
/// an element renamed, a nest of elements up to 100,000 deep inserted; else a change of
/// [`mutate_lines`].
pub fn mutate_xml(input: &[u8], dictionary: &[(String, String)], rng: &mut Rng) -> Vec<u8> {
    let Ok(text) = std::str::from_utf8(input) else {
        return mutate_bytes(input, rng);
    };
    let attributes = xml_attributes(text);
    if attributes.is_empty() || rng.chance(0.3) {
        return mutate_lines(input, rng);
    }
    let (start, key, value) = rng.pick(&attributes).clone();
    let splice = |at: std::ops::Range<usize>, with: &str| {
        format!("{}{with}{}", &text[..at.start], &text[at.end..]).into_bytes()
    };
    match rng.below(8) {
        0..=2 => {
            let same: Vec<&str> = dictionary
                .iter()
                .filter(|(k, _)| k == key)
                .map(|(_, v)| v.as_str())
                .collect();
            let v = if same.is_empty() {
                "x"
            } else {
                *rng.pick(&same)
            };
            splice(value, v)
        }
        3 => {
            let v = match rng.below(4) {
                0 => format!("{:?}", rng.pick(&INTERESTING_REALS)),
                1 => rng.pick(&INTERESTING_INTEGERS).to_string(),
                2 => "x".repeat(1 + rng.index(70_000)),
                _ => rng
                    .pick(&[
                        "",
                        "4294967296",
                        "-1",
                        "../../x",
                        "true",
                        "1e400",
                        "&amp;",
                        "&bogus;",
                        "<",
                        " 2.0",
                    ])
                    .to_string(),
            };
            splice(value, &v)
        }
        4 => splice(start..value.end + 1, ""),
        5 => {
            let whole = &text[start..value.end + 1];
            splice(start..value.end + 1, &format!("{whole} {whole}"))
        }
        6 => {
            // The element the attribute belongs to, renamed.
            let Some(open) = text[..start].rfind('<') else {
                return mutate_lines(input, rng);
            };
            let name_end = text[open + 1..]
                .find(|c: char| c.is_whitespace() || c == '>' || c == '/')
                .map_or(text.len(), |e| open + 1 + e);
            let to = *rng.pick(&[
                "Real",
                "Integer",
                "Boolean",
                "String",
                "Enumeration",
                "ScalarVariable",
                "CoSimulation",
                "fmiModelDescription",
                "Bogus",
            ]);
            splice(open + 1..name_end, to)
        }
        _ => {
            let depth = if rng.chance(0.1) {
                100_000
            } else {
                1 + rng.index(100)
            };
            let at = text[..start].rfind('<').unwrap_or(0);
            splice(
                at..at,
                &format!("{}{}", "<a>".repeat(depth), "</a>".repeat(depth)),
            )
        }
    }
}
