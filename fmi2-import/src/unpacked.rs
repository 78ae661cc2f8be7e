//! An FMU archive unpacked and its description read: everything the importer does before it
//! loads the FMU's code, so that a host (or a fuzzer) can check an FMU without running it.
#![deny(unsafe_code)]

use crate::archive::{self, TempDir};
use crate::description::{self, ModelDescription};
use crate::error::HostError;
use std::path::{Path, PathBuf};

/// Where an FMU unpacked into `dir` keeps the library of `model_identifier` (FMI 2.0 §2.3).
pub fn library_path(dir: &Path, model_identifier: &str) -> PathBuf {
    dir.join("binaries")
        .join("linux64")
        .join(format!("{model_identifier}.so"))
}

/// An unpacked FMU with its checked description; its library is not loaded.
#[derive(Debug)]
pub struct Unpacked {
    dir: TempDir,
    description: ModelDescription,
    library_path: PathBuf,
}

impl Unpacked {
    /// Unpacks `path` within [`archive::Limits::DEFAULT`], reads `modelDescription.xml`
    /// within [`description::Limits::DEFAULT`] and finds the library
    /// `binaries/linux64/<modelIdentifier>.so` (a regular file inside the unpacked
    /// directory: the identifier is a C identifier, and symbolic links are never unpacked).
    pub fn open(path: &Path) -> Result<Self, HostError> {
        if !path.is_file() {
            return Err(HostError::Io {
                path: path.display().to_string(),
                source: std::io::Error::new(
                    std::io::ErrorKind::NotFound,
                    "no such FMU file (build it with `cargo xtask package`)",
                ),
            });
        }
        let dir = archive::extract(path)?;
        let xml = description::read_text(
            &dir.path().join("modelDescription.xml"),
            &description::Limits::DEFAULT,
        )?;
        let description = ModelDescription::parse(&xml)?;
        let library_path = library_path(dir.path(), &description.model_identifier);
        if !library_path.is_file() {
            return Err(HostError::Archive {
                path: path.display().to_string(),
                message: format!(
                    "no binaries/linux64/{}.so (the library of modelIdentifier {:?})",
                    description.model_identifier, description.model_identifier
                ),
            });
        }
        Ok(Self {
            dir,
            description,
            library_path,
        })
    }

    /// The model description.
    pub fn description(&self) -> &ModelDescription {
        &self.description
    }

    /// `binaries/linux64/<modelIdentifier>.so` in the unpacked directory.
    pub fn library_path(&self) -> &Path {
        &self.library_path
    }

    /// The unpacked directory (removed when this value is dropped).
    pub fn dir(&self) -> &Path {
        self.dir.path()
    }

    /// The parts: directory, description, library path.
    pub(crate) fn into_parts(self) -> (TempDir, ModelDescription, PathBuf) {
        (self.dir, self.description, self.library_path)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::archive::tests::zip_of;

    fn description(id: &str) -> String {
        format!(
            r#"<fmiModelDescription fmiVersion="2.0" modelName="M" guid="g">
  <CoSimulation modelIdentifier="{id}"/>
</fmiModelDescription>"#
        )
    }

    fn open(entries: &[(&str, &[u8])]) -> Result<Unpacked, HostError> {
        let d = TempDir::new("fmi2-import-test").unwrap();
        let f = d.path().join("a.fmu");
        zip_of(&f, entries);
        Unpacked::open(&f)
    }

    #[test]
    fn a_model_identifier_naming_a_library_outside_the_fmu_is_refused() {
        // Before the identifier was checked, this FMU loaded `../../evil.so` relative to its
        // binaries directory: the library the archive itself carries there.
        let xml = description("../../evil");
        let e = open(&[
            ("modelDescription.xml", xml.as_bytes()),
            ("evil.so", b"elf"),
        ])
        .unwrap_err()
        .to_string();
        assert!(
            e.contains("modelIdentifier \"../../evil\" is not a C identifier"),
            "{e}"
        );
    }

    #[test]
    fn a_missing_library_or_description_is_named() {
        let xml = description("m");
        let e = open(&[("modelDescription.xml", xml.as_bytes())])
            .unwrap_err()
            .to_string();
        assert!(e.contains("no binaries/linux64/m.so"), "{e}");
        let e = open(&[("binaries/linux64/m.so", b"elf")])
            .unwrap_err()
            .to_string();
        assert!(e.contains("modelDescription.xml"), "{e}");
        let u = open(&[
            ("modelDescription.xml", xml.as_bytes()),
            ("binaries/linux64/m.so", b"elf"),
        ])
        .unwrap();
        assert_eq!(u.description().model_identifier, "m");
        assert_eq!(std::fs::read(u.library_path()).unwrap(), b"elf");
        assert!(u.library_path().starts_with(u.dir()));
    }
}
