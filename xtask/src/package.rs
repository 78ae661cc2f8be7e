//! `cargo xtask package [--release|--debug]`: builds the `cdylib` of every FMU of the
//! workspace ([`crate::fmus::discover`]) and writes the FMU archive
//! `<target>/fmu/<modelIdentifier>.fmu`:
//!
//! ```text
//! modelDescription.xml                   the model's description (linked from its rlib)
//! binaries/linux64/<modelIdentifier>.so  the cdylib (lib prefix dropped, as FMI 2.0 §2.3 requires)
//! documentation/index.html               generated from the description
//! ```
//!
//! The archive is deterministic: fixed entry order, DOS timestamp 1980-01-01 00:00, fixed
//! permissions, deflate compression. Each archive is then opened with `fmi2-import` (dlopen,
//! the 34 functions resolved by name) and instantiated: with the GUID of the description it
//! carries (must succeed) and with another (must be refused), so a binary and a description
//! that disagree never leave xtask.

use std::fs;
use std::io::Write;
use std::path::{Path, PathBuf};

use zip::write::SimpleFileOptions;
use zip::{CompressionMethod, DateTime, ZipWriter};

use crate::docs_html;
use crate::error::XtaskError;
use crate::fmus::FmuSpec;
use crate::workspace::{Workspace, cargo};

/// FMI 2.0 platform directory of the binary.
pub const PLATFORM_DIR: &str = "binaries/linux64";

/// Cargo profile used to build the cdylib.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Profile {
    /// `--release` (the default: what is shipped).
    Release,
    /// The dev profile (faster to build, for debugging).
    Debug,
}

impl Profile {
    /// Directory of the profile's artefacts under the target directory.
    pub fn dir_name(self) -> &'static str {
        match self {
            Self::Release => "release",
            Self::Debug => "debug",
        }
    }
}

/// What `package` produced for one FMU.
#[derive(Debug, Clone)]
pub struct Packaged {
    /// The `.fmu` archive.
    pub fmu: PathBuf,
    /// The shared library that went into it.
    pub shared_library: PathBuf,
}

/// Builds the cdylibs of `fmus` with one cargo invocation (inheriting `CARGO_TARGET_DIR`).
fn build_cdylibs(ws: &Workspace, fmus: &[FmuSpec], profile: Profile) -> Result<(), XtaskError> {
    let mut cmd = cargo();
    cmd.current_dir(&ws.root).arg("build");
    for f in fmus {
        cmd.arg("-p").arg(&f.identifier);
    }
    if profile == Profile::Release {
        cmd.arg("--release");
    }
    eprintln!(
        "building {} ({})",
        fmus.iter()
            .map(|f| f.identifier.as_str())
            .collect::<Vec<_>>()
            .join(", "),
        profile.dir_name()
    );
    let status = cmd.status().map_err(|e| XtaskError::Command {
        command: format!("{cmd:?}"),
        detail: format!("could not start: {e}"),
    })?;
    if !status.success() {
        return Err(XtaskError::Command {
            command: format!("{cmd:?}"),
            detail: status.to_string(),
        });
    }
    Ok(())
}

/// One archive member.
#[derive(Debug, Clone)]
pub struct Entry {
    /// Path inside the archive (forward slashes).
    pub name: String,
    /// Content.
    pub bytes: Vec<u8>,
    /// Unix permission bits recorded for it.
    pub mode: u32,
}

/// Writes `entries` as a deterministic zip archive at `path` (via a temporary file, renamed
/// into place, so a failed run never leaves a truncated `.fmu`).
pub fn write_zip(path: &Path, entries: &[Entry]) -> Result<(), XtaskError> {
    let zip_err = |detail: String| XtaskError::Zip {
        path: path.to_path_buf(),
        detail,
    };
    let parent = path
        .parent()
        .ok_or_else(|| zip_err("no parent directory".into()))?;
    fs::create_dir_all(parent).map_err(XtaskError::io("creating", parent))?;
    let tmp = path.with_extension("fmu.tmp");
    let file = fs::File::create(&tmp).map_err(XtaskError::io("creating", &tmp))?;
    let mut zip = ZipWriter::new(file);
    for e in entries {
        let options = SimpleFileOptions::default()
            .compression_method(CompressionMethod::Deflated)
            // 1980-01-01 00:00:00, the earliest DOS time: no build-time timestamp.
            .last_modified_time(DateTime::default())
            .unix_permissions(e.mode)
            .large_file(false);
        zip.start_file(e.name.as_str(), options)
            .map_err(|err| zip_err(format!("entry `{}`: {err}", e.name)))?;
        zip.write_all(&e.bytes)
            .map_err(|err| zip_err(format!("entry `{}`: {err}", e.name)))?;
    }
    zip.finish().map_err(|err| zip_err(err.to_string()))?;
    fs::rename(&tmp, path).map_err(XtaskError::io("renaming into place", path))
}

/// The archive members of the FMU `identifier`, in the order they are written.
pub fn fmu_entries(
    identifier: &str,
    model_description: String,
    documentation: String,
    shared_library: Vec<u8>,
) -> Vec<Entry> {
    vec![
        Entry {
            name: "modelDescription.xml".into(),
            bytes: model_description.into_bytes(),
            mode: 0o644,
        },
        Entry {
            name: format!("{PLATFORM_DIR}/{identifier}.so"),
            bytes: shared_library,
            mode: 0o755,
        },
        Entry {
            name: "documentation/index.html".into(),
            bytes: documentation.into_bytes(),
            mode: 0o644,
        },
    ]
}

/// Opens the written archive like a master would and instantiates it with the GUID of its own
/// description (must succeed) and with another one (must be refused).
fn check_archive(fmu: &Path, guid: &str) -> Result<(), XtaskError> {
    let fail = |detail: String| XtaskError::PackageCheck {
        fmu: fmu.to_path_buf(),
        detail,
    };
    let opened = fmi2_import::Fmu::open(fmu).map_err(|e| fail(e.to_string()))?;
    if opened.description().guid != guid {
        return Err(fail(format!(
            "the packaged description has GUID {}, not {guid}",
            opened.description().guid
        )));
    }
    opened
        .instantiate(&fmi2_import::InstanceOptions::new("xtask package check"))
        .map_err(|e| {
            fail(format!(
                "the binary refuses the GUID of its description: {e}"
            ))
        })?;
    let mut other = fmi2_import::InstanceOptions::new("xtask package check");
    other.guid = Some("{00000000-0000-0000-0000-000000000000}".into());
    if opened.instantiate(&other).is_ok() {
        return Err(fail("the binary accepts a foreign GUID".into()));
    }
    Ok(())
}

/// Builds and packages every FMU of `fmus`.
pub fn package(
    ws: &Workspace,
    fmus: &[FmuSpec],
    profile: Profile,
) -> Result<Vec<Packaged>, XtaskError> {
    build_cdylibs(ws, fmus, profile)?;
    let mut out = Vec::new();
    for f in fmus {
        let shared_library = ws
            .target_dir
            .join(profile.dir_name())
            .join(format!("lib{}.so", f.identifier));
        let so = fs::read(&shared_library).map_err(XtaskError::io("reading", &shared_library))?;
        let md = f.description;
        let html = docs_html::index_html(md, &f.about, &f.usage);
        let fmu = ws
            .target_dir
            .join("fmu")
            .join(format!("{}.fmu", f.identifier));
        write_zip(
            &fmu,
            &fmu_entries(&f.identifier, md.xml().to_owned(), html, so),
        )?;
        check_archive(&fmu, md.guid())?;
        out.push(Packaged {
            fmu,
            shared_library,
        });
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use std::io::Read;

    use super::*;

    fn scratch(name: &str) -> PathBuf {
        std::env::temp_dir().join(format!("xtask-{name}-{}", std::process::id()))
    }

    #[test]
    fn archive_round_trips_and_is_deterministic() {
        let dir = scratch("zip");
        let entries = fmu_entries(
            "dob_teleop",
            "<fmiModelDescription/>".into(),
            "<html></html>".into(),
            vec![0x7f, b'E', b'L', b'F'],
        );
        let (a, b) = (dir.join("a.fmu"), dir.join("b.fmu"));
        write_zip(&a, &entries).unwrap();
        write_zip(&b, &entries).unwrap();
        assert_eq!(fs::read(&a).unwrap(), fs::read(&b).unwrap());

        let mut archive = zip::ZipArchive::new(fs::File::open(&a).unwrap()).unwrap();
        let names: Vec<String> = archive.file_names().map(str::to_string).collect();
        assert_eq!(names.len(), 3);
        let so_name = "binaries/linux64/dob_teleop.so".to_string();
        for (name, want) in [
            ("modelDescription.xml", b"<fmiModelDescription/>".as_slice()),
            (so_name.as_str(), &[0x7f, b'E', b'L', b'F']),
            ("documentation/index.html", b"<html></html>"),
        ] {
            let mut f = archive.by_name(name).unwrap();
            // No build-time timestamp: every entry carries the fixed DOS epoch.
            assert_eq!(f.last_modified(), Some(DateTime::default()), "{name}");
            assert_eq!(
                (
                    f.last_modified().unwrap().year(),
                    f.last_modified().unwrap().month()
                ),
                (1980, 1)
            );
            let mut got = Vec::new();
            f.read_to_end(&mut got).unwrap();
            assert_eq!(got, want, "{name}");
        }
        fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn binary_is_named_after_the_model_identifier_without_lib_prefix() {
        let e = fmu_entries("plant_master", String::new(), String::new(), Vec::new());
        assert_eq!(e[1].name, "binaries/linux64/plant_master.so");
    }
}
