//! The scenarios shipped in `scenarios/`, embedded in the binary so that `teleop run paper`
//! works from any directory and after `cargo install`.

use crate::error::CliError;
use std::path::{Path, PathBuf};

/// A scenario embedded in the binary: its name (the file stem) and its text.
#[derive(Debug, PartialEq, Eq)]
pub struct Shipped {
    /// The file's name without `.toml`, as on the command line.
    pub name: &'static str,
    /// The TOML text, as in `scenarios/<name>.toml`.
    pub text: &'static str,
}

macro_rules! shipped {
    ($($name:literal),* $(,)?) => {
        &[$(Shipped {
            name: $name,
            text: include_str!(concat!("../../scenarios/", $name, ".toml")),
        }),*]
    };
}

/// Every file of `scenarios/`, by name (a test checks this list against the directory).
pub const SHIPPED: &[Shipped] = shipped![
    "contact-compliant",
    "contact-compliant-no-dob",
    "contact-rigid",
    "contact-rigid-no-dob",
    "paper",
    "paper-no-dob",
    "paper-sampled",
    "three-link",
    "three-link-contact-rigid",
    "three-link-contact-rigid-no-dob",
    "three-link-no-dob",
    "three-link-sampled",
    "three-link-sampled-no-dob",
];

/// The shipped scenario `name`, or an error listing the shipped names.
pub fn by_name(name: &str) -> Result<&'static Shipped, CliError> {
    SHIPPED.iter().find(|s| s.name == name).ok_or_else(|| {
        CliError::Scenario(format!(
            "{name:?} is neither a file nor a shipped scenario; the shipped scenarios are: {}",
            names().join(", ")
        ))
    })
}

/// The shipped names in the table's order.
pub fn names() -> Vec<&'static str> {
    SHIPPED.iter().map(|s| s.name).collect()
}

/// Where a command's scenario comes from.
#[derive(Debug, PartialEq, Eq)]
pub enum Source {
    /// A file (its relative paths are relative to its directory).
    File(PathBuf),
    /// An embedded scenario.
    Shipped(&'static Shipped),
}

impl Source {
    /// The scenario named by a command-line argument: an existing file always; else a name
    /// (no `/`, no `.toml`) is a shipped scenario (unknown: an error listing them); anything
    /// else is a file, whose loader names it if it cannot be read.
    pub fn resolve(arg: &Path) -> Result<Self, CliError> {
        let text = arg.to_string_lossy();
        let is_name = !text.contains(['/', std::path::MAIN_SEPARATOR]) && !text.ends_with(".toml");
        if arg.exists() || !is_name {
            Ok(Self::File(arg.to_path_buf()))
        } else {
            by_name(&text).map(Self::Shipped)
        }
    }

    /// How errors name it: the file's path, or `shipped scenario "paper"`.
    pub fn label(&self) -> String {
        match self {
            Self::File(p) => p.display().to_string(),
            Self::Shipped(s) => format!("shipped scenario {:?}", s.name),
        }
    }

    /// The name of its default output directory: the file's stem or the shipped name.
    pub fn stem(&self) -> String {
        match self {
            Self::File(p) => p
                .file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_else(|| "run".into()),
            Self::Shipped(s) => s.name.to_owned(),
        }
    }
}

/// `teleop scenarios`: one line per shipped scenario, its name and its description.
pub fn listing() -> Result<String, CliError> {
    let width = SHIPPED.iter().map(|s| s.name.len()).max().unwrap_or(0);
    let mut out = String::new();
    for s in SHIPPED {
        let file = teleop_sim::scenario::parse_file(s.text)
            .map_err(|e| CliError::Scenario(format!("{}: {e}", Source::Shipped(s).label())))?;
        out += &format!("{:width$}  {}\n", s.name, file.description);
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_table_lists_exactly_the_files_of_scenarios() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios");
        let mut on_disk: Vec<String> = std::fs::read_dir(&dir)
            .unwrap()
            .map(|e| e.unwrap().path())
            .filter(|p| p.extension().is_some_and(|x| x == "toml"))
            .map(|p| p.file_stem().unwrap().to_string_lossy().into_owned())
            .collect();
        on_disk.sort();
        let mut table: Vec<String> = names().into_iter().map(str::to_owned).collect();
        table.sort();
        assert_eq!(table, on_disk, "shipped.rs and scenarios/ differ");
        // The embedded text is the file's (not another file's under this name).
        for s in SHIPPED {
            let text = std::fs::read_to_string(dir.join(format!("{}.toml", s.name))).unwrap();
            assert_eq!(s.text, text, "{}", s.name);
        }
    }

    #[test]
    fn every_shipped_scenario_names_itself_and_is_valid() {
        for s in SHIPPED {
            let file = teleop_sim::scenario::parse_file(s.text).unwrap();
            assert_eq!(file.name, s.name, "the name inside {}.toml", s.name);
            teleop_sim::scenario::parse(s.text, teleop_sim::scenario::Check)
                .unwrap_or_else(|e| panic!("{}: {e}", s.name));
        }
    }

    #[test]
    fn names_are_shipped_and_paths_are_files() {
        // The crate's directory, the tests' working directory, has no file named paper.
        match Source::resolve(Path::new("paper")).unwrap() {
            Source::Shipped(s) => assert!(s.name == "paper" && s.text.contains("name = \"paper\"")),
            other => panic!("{other:?}"),
        }
        for path in ["paper.toml", "x/paper", "no-such.toml"] {
            assert_eq!(
                Source::resolve(Path::new(path)).unwrap(),
                Source::File(PathBuf::from(path)),
                "{path}"
            );
        }
        let e = Source::resolve(Path::new("papr")).unwrap_err().to_string();
        assert!(
            e.contains("\"papr\"") && e.contains("paper, paper-no-dob"),
            "{e}"
        );
    }
}
