//! The FMU importer's readers (`fmi2-import`): FMU archives through `Unpacked::open` (unpack
//! within the archive limits, read and check `modelDescription.xml`, find the library; the
//! library is never loaded: running a fuzzed binary is not reading it) and model descriptions
//! through `ModelDescription::parse`.
//!
//! The seeds are the descriptions of every FMU of the workspace (what `cargo xtask package`
//! writes into each archive) and archives laid out as that command lays them out, with
//! stand-ins for the binary and the documentation.

use crate::driver::{Target, Verdict, names_something};
use crate::formats::{ZipShape, mutate_xml, mutate_zip, xml_dictionary, zip};
use fmi_fuzz::rng::Rng;
use fmi2_export::Model;
use fmi2_import::archive::TempDir;
use fmi2_import::description::{self, Limits};
use fmi2_import::{ModelDescription, Unpacked};
use std::sync::atomic::{AtomicU64, Ordering};

/// The description of every FMU of the workspace.
fn shipped_descriptions() -> Vec<Vec<u8>> {
    [
        controller_fmu::ControllerModel::description(),
        controller_fmu::ThreeLinkModel::description(),
        plant_fmu::MasterSiteModel::description(),
        plant_fmu::SlaveSiteModel::description(),
        plant_fmu::MasterSiteRapierModel::description(),
        plant_fmu::SlaveSiteRapierModel::description(),
        plant_fmu::MasterSite3LinkModel::description(),
        plant_fmu::SlaveSite3LinkModel::description(),
        plant_fmu::MasterSiteRapier3LinkModel::description(),
        plant_fmu::SlaveSiteRapier3LinkModel::description(),
    ]
    .iter()
    .map(|d| d.xml().as_bytes().to_vec())
    .collect()
}

/// What an accepted description promises: a `modelIdentifier` that is a C identifier (so
/// the library path stays inside the FMU), at most the limit of variables, each found by its
/// name.
fn description_broken(d: &ModelDescription) -> Option<String> {
    let id = &d.model_identifier;
    let c_identifier = id
        .chars()
        .next()
        .is_some_and(|c| c.is_ascii_alphabetic() || c == '_')
        && id.chars().all(|c| c.is_ascii_alphanumeric() || c == '_');
    if !c_identifier {
        return Some(format!("accepted modelIdentifier {id:?}"));
    }
    if d.variables.len() > Limits::DEFAULT.variables {
        return Some(format!("accepted {} variables", d.variables.len()));
    }
    d.variables
        .iter()
        .find(|v| d.vr(&v.name).ok() != Some(v.value_reference))
        .map(|v| format!("variable {:?} is not found by its name", v.name))
}

/// Model descriptions, mutated as XML.
pub struct Descriptions {
    seeds: Vec<Vec<u8>>,
    dictionary: Vec<(String, String)>,
}

impl Descriptions {
    /// The shipped descriptions.
    pub fn new() -> Self {
        let seeds = shipped_descriptions();
        Self {
            dictionary: xml_dictionary(&seeds),
            seeds,
        }
    }
}

impl Default for Descriptions {
    fn default() -> Self {
        Self::new()
    }
}

impl Target for Descriptions {
    fn name(&self) -> &'static str {
        "model-description"
    }

    fn seeds(&self) -> &[Vec<u8>] {
        &self.seeds
    }

    fn mutate(&self, input: &[u8], rng: &mut Rng) -> Vec<u8> {
        mutate_xml(input, &self.dictionary, rng)
    }

    fn read(&self, input: &[u8]) -> Verdict {
        let parsed =
            description::text_of(input.to_vec()).and_then(|xml| ModelDescription::parse(&xml));
        match parsed {
            Err(e) => Verdict::Refused(e.to_string()),
            Ok(d) => description_broken(&d).map_or(Verdict::Accepted, Verdict::Broken),
        }
    }

    /// The message without the prefix every description error has must name something: a
    /// place or subject ([`names_something`]), an element (`<ScalarVariable>`) or a limit.
    fn names(&self, message: &str) -> bool {
        let m = message
            .strip_prefix("modelDescription.xml: ")
            .unwrap_or(message);
        names_something(m) || (m.contains('<') && m.contains('>')) || m.contains("the limit of")
    }
}

/// An FMU archive as `cargo xtask package` writes it, with `xml` as its description.
fn archive_of(xml: &[u8]) -> Vec<u8> {
    let text = String::from_utf8_lossy(xml);
    let id = text
        .split("modelIdentifier=\"")
        .nth(1)
        .and_then(|r| r.split('"').next())
        .unwrap_or("model");
    // The binary is a stand-in: the reader under test never loads it.
    let binary: Vec<u8> = b"\x7fELF"
        .iter()
        .copied()
        .chain((0..4096u32).map(|k| (k * 31 % 251) as u8))
        .collect();
    let page = format!("<!DOCTYPE html><html><body><h1>{id}</h1><p>stand-in</p></body></html>");
    zip(&[
        ("modelDescription.xml".into(), xml.to_vec()),
        (format!("binaries/linux64/{id}.so"), binary),
        ("documentation/index.html".into(), page.into_bytes()),
    ])
}

/// How an FMU archive looks to the zip mutator.
const FMU: ZipShape = ZipShape {
    names: &[
        "../x",
        "/abs",
        "modelDescription.xml",
        "binaries/linux64/dob_teleop.so",
        "binaries/linux64/../../x.so",
        "a//b",
        "",
    ],
    documents: &["modelDescription.xml"],
    layout: true,
};

/// FMU archives, mutated as zip archives (entries and layout) of a description mutated as
/// XML.
pub struct Archives {
    seeds: Vec<Vec<u8>>,
    descriptions: Descriptions,
    dir: TempDir,
    counter: AtomicU64,
}

impl Archives {
    /// Archives of the shipped descriptions, and the directory inputs are written to.
    pub fn new() -> Self {
        let descriptions = Descriptions::new();
        Self {
            seeds: descriptions.seeds.iter().map(|x| archive_of(x)).collect(),
            descriptions,
            dir: TempDir::new("reader-fuzz-fmu").unwrap_or_else(|e| panic!("{e}")),
            counter: AtomicU64::new(0),
        }
    }
}

impl Default for Archives {
    fn default() -> Self {
        Self::new()
    }
}

/// What an unpacked FMU promises: a library that is a regular file inside the unpacked
/// directory, no symbolic link and no mode above `rwxr-xr-x` in it, and what an accepted
/// description promises.
fn unpacked_broken(u: &Unpacked) -> Option<String> {
    use std::os::unix::fs::PermissionsExt;
    let lib = u.library_path();
    if !lib.starts_with(u.dir()) || !std::fs::symlink_metadata(lib).is_ok_and(|m| m.is_file()) {
        return Some(format!("library {} outside or not a file", lib.display()));
    }
    let mut stack = vec![u.dir().to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).into_iter().flatten().flatten() {
            let Ok(m) = std::fs::symlink_metadata(e.path()) else {
                continue;
            };
            if m.file_type().is_symlink() {
                return Some(format!("unpacked a symbolic link {}", e.path().display()));
            }
            if m.permissions().mode() & 0o7022 != 0 && m.is_file() {
                return Some(format!(
                    "unpacked {} with mode {:o}",
                    e.path().display(),
                    m.permissions().mode()
                ));
            }
            if m.is_dir() {
                stack.push(e.path());
            }
        }
    }
    description_broken(u.description())
}

impl Target for Archives {
    fn name(&self) -> &'static str {
        "fmu-archive"
    }

    fn seeds(&self) -> &[Vec<u8>] {
        &self.seeds
    }

    fn mutate(&self, input: &[u8], rng: &mut Rng) -> Vec<u8> {
        let xml = |x: &[u8], rng: &mut Rng| self.descriptions.mutate(x, rng);
        mutate_zip(input, rng, &FMU, &xml)
    }

    fn read(&self, input: &[u8]) -> Verdict {
        let n = self.counter.fetch_add(1, Ordering::Relaxed);
        let path = self.dir.path().join(format!("input-{n}.fmu"));
        if let Err(e) = std::fs::write(&path, input) {
            return Verdict::Broken(format!("cannot write the input: {e}"));
        }
        let verdict = match Unpacked::open(&path) {
            // The temporary path says nothing of what was wrong: the rest of the message must.
            Err(e) => Verdict::Refused(e.to_string().replace(&path.display().to_string(), "")),
            Ok(u) => unpacked_broken(&u).map_or(Verdict::Accepted, Verdict::Broken),
        };
        let _ = std::fs::remove_file(&path);
        verdict
    }

    /// The message without the prefixes every archive or description error has.
    fn names(&self, message: &str) -> bool {
        let m = message.strip_prefix(": ").unwrap_or(message);
        let m = m.strip_prefix("not a readable FMU archive: ").unwrap_or(m);
        self.descriptions.names(m)
    }
}
