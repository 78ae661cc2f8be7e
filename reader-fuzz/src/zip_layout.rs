//! Changes of a zip archive's own structure, for the readers that unpack archives: what a
//! well-behaved writer never produces (names it refuses, duplicate names, header fields that
//! disagree with the data, symbolic links, corrupt compressed data, cuts at a record).
//!
//! Each starts from an archive the writer makes of the entries ([`crate::formats::zip`]) and
//! changes it in place, so that the rest stays valid and the reader gets past the parts it
//! checks first. The record layouts are those of the zip format (PKWARE APPNOTE 4.3.7, local
//! file header; 4.3.12, central directory header; 4.3.16, end of central directory).

use crate::formats::{ZipShape, zip};
use fmi_fuzz::rng::Rng;

const LOCAL: &[u8; 4] = b"PK\x03\x04";
const CENTRAL: &[u8; 4] = b"PK\x01\x02";
const END: &[u8; 4] = b"PK\x05\x06";

/// The fields worth changing of each record: (offset from the signature, width in bytes).
const LOCAL_FIELDS: &[(usize, usize)] = &[
    (8, 2),  // compression method
    (14, 4), // CRC-32
    (18, 4), // compressed size
    (22, 4), // uncompressed size
    (26, 2), // file name length
    (28, 2), // extra field length
];
const CENTRAL_FIELDS: &[(usize, usize)] = &[
    (10, 2), // compression method
    (16, 4), // CRC-32
    (20, 4), // compressed size
    (24, 4), // uncompressed size
    (28, 2), // file name length
    (30, 2), // extra field length
    (32, 2), // comment length
    (38, 4), // external attributes (the unix mode in the high half)
    (42, 4), // offset of the local header
];
const END_FIELDS: &[(usize, usize)] = &[
    (8, 2),  // entries on this disk
    (10, 2), // entries in all
    (12, 4), // central directory size
    (16, 4), // central directory offset
    (20, 2), // comment length
];

/// Names no writer should produce, on top of the shape's own.
const HOSTILE_NAMES: &[&str] = &[
    "..\\x",
    "a/../../x",
    "./modelDescription.xml",
    "x\u{0}y",
    "C:/x",
    "dir/",
];

/// Where `sig` occurs in `b`.
fn find(b: &[u8], sig: &[u8; 4]) -> Vec<usize> {
    b.windows(4)
        .enumerate()
        .filter(|(_, w)| w == sig)
        .map(|(i, _)| i)
        .collect()
}

fn read(b: &[u8], at: usize, width: usize) -> u64 {
    (0..width).fold(0, |v, k| v | u64::from(b[at + k]) << (8 * k))
}

fn write(b: &mut [u8], at: usize, width: usize, v: u64) {
    for k in 0..width {
        b[at + k] = (v >> (8 * k)) as u8;
    }
}

/// The archive of `entries` with entry `i` named `name`, whatever the writer would say of
/// the name (it refuses duplicates): written under a placeholder of the same length, which is
/// then replaced wherever it occurs (the local and the central header).
fn renamed(entries: &[(String, Vec<u8>)], i: usize, name: &str) -> Vec<u8> {
    let mut e = entries.to_vec();
    if name.is_empty() {
        e[i].0 = String::new();
        return zip(&e);
    }
    let placeholder = "~".repeat(name.len());
    e[i].0.clone_from(&placeholder);
    let mut out = zip(&e);
    for at in (0..out.len().saturating_sub(name.len() - 1)).rev() {
        if out[at..].starts_with(placeholder.as_bytes()) {
            out[at..at + name.len()].copy_from_slice(name.as_bytes());
        }
    }
    out
}

/// One change of the layout of the archive of `entries`.
pub fn mutate(entries: &[(String, Vec<u8>)], shape: &ZipShape, rng: &mut Rng) -> Vec<u8> {
    let i = rng.index(entries.len());
    match rng.below(6) {
        0 => {
            // A name taken from another entry (a duplicate), the shape's or a hostile one.
            let other = entries[rng.index(entries.len())].0.clone();
            let name = match rng.below(3) {
                0 => other,
                1 => rng.pick(shape.names).to_string(),
                _ => rng.pick(HOSTILE_NAMES).to_string(),
            };
            renamed(entries, i, &name)
        }
        1 => {
            // A header field set to an edge value or off by a little.
            let mut b = zip(entries);
            let records: Vec<(usize, &[(usize, usize)])> = find(&b, LOCAL)
                .into_iter()
                .map(|p| (p, LOCAL_FIELDS))
                .chain(find(&b, CENTRAL).into_iter().map(|p| (p, CENTRAL_FIELDS)))
                .chain(find(&b, END).into_iter().map(|p| (p, END_FIELDS)))
                .collect();
            if records.is_empty() {
                return b;
            }
            let (at, fields) = *rng.pick(&records);
            let (offset, width) = *rng.pick(fields);
            if at + offset + width > b.len() {
                return b;
            }
            let old = read(&b, at + offset, width);
            let max = if width == 2 { 0xffff } else { 0xffff_ffff };
            let v = match rng.below(6) {
                0 => 0,
                1 => max,
                2 => old.wrapping_add(1) & max,
                3 => old.wrapping_sub(1) & max,
                4 => old.wrapping_mul(2) & max,
                _ => rng.next_u64() & max,
            };
            write(&mut b, at + offset, width, v);
            b
        }
        2 => {
            // An entry made a symbolic link (made by unix, mode 0o120777).
            let mut b = zip(entries);
            let central = find(&b, CENTRAL);
            if let Some(&at) = central.get(rng.index(central.len().max(1)))
                && at + 42 <= b.len()
            {
                b[at + 5] = 3;
                write(&mut b, at + 38, 4, 0o120_777 << 16);
            }
            b
        }
        3 => {
            // A byte of an entry's stored or compressed data changed.
            let mut b = zip(entries);
            let local = find(&b, LOCAL);
            if let Some(&at) = local.get(rng.index(local.len().max(1)))
                && at + 30 <= b.len()
            {
                let data = at + 30 + read(&b, at + 26, 2) as usize + read(&b, at + 28, 2) as usize;
                let len = read(&b, at + 18, 4) as usize;
                if len > 0 && data + len <= b.len() {
                    let k = data + rng.index(len);
                    b[k] ^= 1 + rng.below(255) as u8;
                }
            }
            b
        }
        4 => {
            // Cut at a record, or a few bytes into one.
            let mut b = zip(entries);
            let mut cuts = find(&b, LOCAL);
            cuts.extend(find(&b, CENTRAL));
            cuts.extend(find(&b, END));
            if !cuts.is_empty() {
                let at = *rng.pick(&cuts) + rng.index(8);
                b.truncate(at);
            }
            b
        }
        _ => {
            // An entry named like a directory but holding data, or a directory entry of the
            // name of a file.
            let name = format!("{}/", entries[i].0.trim_end_matches('/'));
            renamed(entries, i, &name)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::formats::unzip;

    #[test]
    fn a_renamed_entry_can_repeat_another_name() {
        let entries = vec![
            ("a.txt".to_owned(), b"one".to_vec()),
            ("b.txt".to_owned(), b"two".to_vec()),
        ];
        let b = renamed(&entries, 1, "a.txt");
        // Both headers of the second entry carry the name (the zip reader itself keeps one
        // entry per name, so the count is read from the bytes).
        assert_eq!(b.windows(5).filter(|w| w == b"a.txt").count(), 4);
        assert_eq!(b.windows(5).filter(|w| w == b"b.txt").count(), 0);
        // Unchanged otherwise: the contents read back.
        assert_eq!(
            unzip(&renamed(&entries, 1, "c.txt")).unwrap()[1],
            ("c.txt".to_owned(), b"two".to_vec())
        );
    }

    #[test]
    fn fields_are_little_endian() {
        let mut b = vec![0u8; 6];
        write(&mut b, 1, 4, 0x0403_0201);
        assert_eq!(b, [0, 1, 2, 3, 4, 0]);
        assert_eq!(read(&b, 1, 4), 0x0403_0201);
    }
}
