//! The readers under test, one file each: scenario files, sweep files, sweep journals, SSP
//! packages, the importer's FMU archives and model descriptions, serialized FMU states. [`all`] lists them with the share of the smoke run each
//! gets.

pub mod fmu_state;
pub mod importer;
pub mod journal;
pub mod scenario;
pub mod ssp;
pub mod sweep;

use crate::driver::{Target, Verdict};
use crate::formats::{mutate_toml, toml_dictionary};
use fmi_fuzz::rng::Rng;
use std::path::{Path, PathBuf};

/// The workspace root (the shipped files are read from there).
pub fn workspace() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .map_or_else(|| PathBuf::from("."), Path::to_path_buf)
}

/// The files of `dir` (under the workspace) ending in `ext`, sorted.
pub fn files(dir: &str, ext: &str) -> Vec<(PathBuf, Vec<u8>)> {
    let dir = workspace().join(dir);
    let mut paths: Vec<PathBuf> = std::fs::read_dir(&dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == ext))
        .collect();
    paths.sort();
    paths
        .into_iter()
        .map(|p| {
            let b = std::fs::read(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
            (p, b)
        })
        .collect()
}

/// The shipped TOML files of a directory as seeds, with the dictionary their values make,
/// mutated as TOML (the scenario and sweep targets).
pub struct TomlSeeds {
    seeds: Vec<Vec<u8>>,
    dictionary: Vec<toml::Value>,
}

impl TomlSeeds {
    /// The `*.toml` files of `dir` (under the workspace).
    pub fn new(dir: &str) -> Self {
        let seeds: Vec<Vec<u8>> = files(dir, "toml").into_iter().map(|(_, b)| b).collect();
        Self {
            dictionary: toml_dictionary(&seeds),
            seeds,
        }
    }

    /// The seeds.
    pub fn seeds(&self) -> &[Vec<u8>] {
        &self.seeds
    }

    /// One structured TOML mutation of `input`.
    pub fn mutate(&self, input: &[u8], rng: &mut Rng) -> Vec<u8> {
        mutate_toml(input, &self.dictionary, rng)
    }
}

/// `input` as text, or the refusal of the file readers (`read_to_string`) for bytes that are
/// not UTF-8.
pub fn text(input: &[u8]) -> Result<&str, Verdict> {
    std::str::from_utf8(input)
        .map_err(|_| Verdict::Refused("the file is not UTF-8 (`read_to_string`)".into()))
}

/// Every target with its weight (its share of the inputs of a run over all targets).
pub fn all() -> Vec<(Box<dyn Target>, u64)> {
    let mut out: Vec<(Box<dyn Target>, u64)> = vec![
        (Box::new(scenario::Scenarios::new()), 6),
        (Box::new(sweep::Sweeps::new()), 4),
        (Box::new(journal::Journals::new()), 4),
        (Box::new(ssp::Packages::new()), 3),
        (Box::new(importer::Archives::new()), 3),
        (Box::new(importer::Descriptions::new()), 3),
    ];
    out.extend(fmu_state::all().into_iter().map(|t| (t, 1)));
    out
}
