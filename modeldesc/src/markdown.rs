//! Markdown for a README: the variable table of a description (one row per array, value
//! references as a range) and the replacement of a generated section between two marker
//! lines, so that drift tests can compare a README with the code that generates it.

use crate::description::ModelDescription;
use std::fmt::Write as _;

/// The table: name (arrays as `name[i]` or `name[i,j]`), value references, causality,
/// variability, unit, start, description. Consecutive variables whose names differ only in
/// their last array index form one row; its unit and start are listed per element when the
/// elements differ (`m, m, rad`), its description is the first element's.
pub fn variable_table(md: &ModelDescription) -> String {
    let mut out = String::from(
        "| name | vr | causality | variability | unit | start | description |\n|---|---|---|---|---|---|---|\n",
    );
    let vars = md.variables();
    let base_of = |name: &str| -> String {
        match name.rfind('[') {
            Some(i) if name.ends_with(']') => name[..i].to_string(),
            _ => name.to_string(),
        }
    };
    let mut i = 0;
    while i < vars.len() {
        let v = &vars[i];
        let base = base_of(&v.name);
        let mut j = i + 1;
        while j < vars.len() && vars[j].name != base && base_of(&vars[j].name) == base {
            j += 1;
        }
        let group = &vars[i..j];
        let name = match group.len() {
            1 => v.name.clone(),
            _ if v.name[base.len()..].contains(',') => format!("{base}[i,j]"),
            _ => format!("{base}[i]"),
        };
        let vr = if group.len() == 1 {
            v.value_reference.to_string()
        } else {
            format!(
                "{}–{}",
                v.value_reference,
                group[group.len() - 1].value_reference
            )
        };
        let one_or_each = |items: Vec<String>| {
            if items.iter().all(|s| Some(s) == items.first()) {
                items.first().cloned().unwrap_or_default()
            } else {
                items.join(", ")
            }
        };
        let start = one_or_each(
            group
                .iter()
                .filter_map(|g| g.start.as_ref())
                .map(ToString::to_string)
                .collect(),
        );
        let unit = one_or_each(
            group
                .iter()
                .map(|g| g.unit.clone().unwrap_or_default())
                .collect(),
        );
        let _ = writeln!(
            out,
            "| `{name}` | {vr} | {} | {} | {unit} | {start} | {} |",
            v.causality.as_str(),
            v.variability.as_str(),
            v.description.replace('|', "\\|"),
        );
        i = j;
    }
    out
}

/// The text between the line `begin` and the line `end` of `text` (both must occur once, in
/// this order), trimmed.
pub fn section<'a>(text: &'a str, begin: &str, end: &str) -> Result<&'a str, String> {
    let start = text
        .find(begin)
        .ok_or_else(|| format!("no marker {begin:?}"))?
        + begin.len();
    let stop = text[start..]
        .find(end)
        .ok_or_else(|| format!("no marker {end:?} after {begin:?}"))?
        + start;
    Ok(text[start..stop].trim())
}

/// `text` with the section between `begin` and `end` replaced by `content`.
pub fn replace_section(
    text: &str,
    begin: &str,
    end: &str,
    content: &str,
) -> Result<String, String> {
    let b = text
        .find(begin)
        .ok_or_else(|| format!("no marker {begin:?}"))?
        + begin.len();
    let e = text[b..]
        .find(end)
        .ok_or_else(|| format!("no marker {end:?} after {begin:?}"))?
        + b;
    Ok(format!(
        "{}\n{}\n{}",
        &text[..b],
        content.trim(),
        &text[e..]
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sections_are_found_and_replaced_between_their_markers() {
        let text = "head\n<!-- a:begin -->\nold\n<!-- a:end -->\ntail\n";
        assert_eq!(
            section(text, "<!-- a:begin -->", "<!-- a:end -->"),
            Ok("old")
        );
        let new = replace_section(text, "<!-- a:begin -->", "<!-- a:end -->", "new\n").unwrap();
        assert_eq!(new, "head\n<!-- a:begin -->\nnew\n<!-- a:end -->\ntail\n");
        assert!(section(text, "<!-- b:begin -->", "<!-- a:end -->").is_err());
        assert!(
            section(
                "<!-- a:end --> <!-- a:begin -->",
                "<!-- a:begin -->",
                "<!-- a:end -->"
            )
            .is_err()
        );
    }
}
