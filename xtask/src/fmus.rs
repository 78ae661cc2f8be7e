//! Every FMU of the workspace, as its own folder declares it. An FMU is one package
//! `fmus/<modelIdentifier>/` (a workspace member through the glob `fmus/*`) whose
//! `Cargo.toml` says what it exports in `[package.metadata.fmu]`:
//!
//! ```toml
//! [package]
//! name = "master_site_rapier_3link"  # the model identifier: package, cdylib and archive name
//!
//! [package.metadata.fmu]
//! model = "site"          # "controller" or "site"
//! family = "three_link"   # the arm family (its models compose the identifier)
//! side = "master"         # sites only: "master" or "slave"
//! backend = "rapier"      # sites only: "analytic" or "rapier"
//! about = "What the FMU does."
//! usage = "How to connect it."
//! ```
//!
//! Adding an FMU is adding such a folder (with a one-line `src/lib.rs`,
//! `fmi2_export::export_fmu!(<the model>)`). [`discover`] reads them from `cargo metadata` and
//! checks that each agrees with what its model says of itself: the folder, the package and
//! its cdylib are named after the `modelIdentifier` of the model's description.

use std::path::{Path, PathBuf};

use modeldesc::ModelDescription;
use plant_fmu::Backend;
use serde::Deserialize;
use serde_json::Value;
use teleop_sim::plant::Side;

use crate::error::XtaskError;

/// The folder (under the workspace root) that holds one package per FMU.
pub const FMU_DIR: &str = "fmus";

/// Which model an FMU exports.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Model {
    /// The teleoperation controller of an arm family.
    Controller {
        /// The arm family's name.
        family: String,
    },
    /// The master or slave site of an arm family on a simulation backend.
    Site {
        /// The arm family's name.
        family: String,
        /// Which arm.
        side: Side,
        /// Which backend.
        backend: Backend,
    },
}

impl Model {
    /// The model's description, `None` if the model crates have no such model.
    pub fn description(&self) -> Option<&'static ModelDescription> {
        match self {
            Self::Controller { family } => controller_fmu::description_of(family),
            Self::Site {
                family,
                side,
                backend,
            } => plant_fmu::description_of(family, *side, *backend),
        }
    }

    /// How the model is named in messages and on the FMU's page.
    pub fn label(&self) -> String {
        match self {
            Self::Controller { family } => format!("the controller of the `{family}` family"),
            Self::Site {
                family,
                side,
                backend,
            } => format!(
                "the {} site of the `{family}` family on the {} backend",
                side.name(),
                backend_name(*backend)
            ),
        }
    }
}

/// `"analytic"` or `"rapier"`, as in the metadata.
pub fn backend_name(backend: Backend) -> &'static str {
    match backend {
        Backend::Analytic => "analytic",
        Backend::Rapier => "rapier",
    }
}

/// One FMU of the workspace.
#[derive(Debug, Clone)]
pub struct FmuSpec {
    /// `modelIdentifier`: the name of the folder, the package, its cdylib and the archive.
    pub identifier: String,
    /// The folder (`<root>/fmus/<identifier>`).
    pub dir: PathBuf,
    /// The model it exports.
    pub model: Model,
    /// The model's description (written as `modelDescription.xml`).
    pub description: &'static ModelDescription,
    /// What the FMU does, for its documentation.
    pub about: String,
    /// How to use it, for its documentation.
    pub usage: String,
}

/// `[package.metadata.fmu]` as written.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct Metadata {
    model: ModelKind,
    family: String,
    #[serde(default)]
    side: Option<SideName>,
    #[serde(default)]
    backend: Option<BackendName>,
    about: String,
    usage: String,
}

#[derive(Debug, Deserialize)]
#[serde(rename_all = "snake_case")]
enum ModelKind {
    Controller,
    Site,
}

#[derive(Debug, Deserialize)]
#[serde(rename_all = "snake_case")]
enum SideName {
    Master,
    Slave,
}

#[derive(Debug, Deserialize)]
#[serde(rename_all = "snake_case")]
enum BackendName {
    Analytic,
    Rapier,
}

impl Metadata {
    /// The model, or why the keys do not name one.
    fn model(&self) -> Result<Model, String> {
        let family = self.family.clone();
        match (&self.model, &self.side, &self.backend) {
            (ModelKind::Controller, None, None) => Ok(Model::Controller { family }),
            (ModelKind::Controller, _, _) => {
                Err("a controller has no `side` or `backend` (they are for sites)".into())
            }
            (ModelKind::Site, Some(side), Some(backend)) => Ok(Model::Site {
                family,
                side: match side {
                    SideName::Master => Side::Master,
                    SideName::Slave => Side::Slave,
                },
                backend: match backend {
                    BackendName::Analytic => Backend::Analytic,
                    BackendName::Rapier => Backend::Rapier,
                },
            }),
            (ModelKind::Site, _, _) => Err(
                "a site needs `side` (\"master\" or \"slave\") and `backend` \
                     (\"analytic\" or \"rapier\")"
                    .into(),
            ),
        }
    }
}

/// The name of the cdylib target of the package `p` of a `cargo metadata` document.
fn cdylib_name(p: &Value) -> Option<&str> {
    p.get("targets")?
        .as_array()?
        .iter()
        .find(|t| {
            t.get("crate_types")
                .and_then(Value::as_array)
                .is_some_and(|k| k.iter().any(|k| k.as_str() == Some("cdylib")))
        })?
        .get("name")?
        .as_str()
}

/// One FMU from its package entry of `cargo metadata`, checked against its model.
fn spec(root: &Path, p: &Value, fmu: &Value) -> Result<FmuSpec, XtaskError> {
    let manifest = p
        .get("manifest_path")
        .and_then(Value::as_str)
        .map(PathBuf::from)
        .ok_or_else(|| XtaskError::Metadata("a package without `manifest_path`".into()))?;
    let bad = |detail: String| XtaskError::FmuFolder {
        manifest: manifest.clone(),
        detail,
    };
    let name = p.get("name").and_then(Value::as_str).unwrap_or_default();
    let dir = manifest.parent().unwrap_or(root).to_path_buf();
    if dir.parent() != Some(&root.join(FMU_DIR)) {
        return Err(bad(format!(
            "an FMU package lives in {FMU_DIR}/<its model identifier>/"
        )));
    }
    let folder = dir.file_name().and_then(|f| f.to_str()).unwrap_or_default();
    if name != folder {
        return Err(bad(format!(
            "the package is named `{name}`, not after its folder `{folder}`"
        )));
    }
    match cdylib_name(p) {
        Some(lib) if lib.replace('-', "_") == name => {}
        Some(lib) => {
            return Err(bad(format!(
                "the cdylib is named `{lib}`: leave [lib] without `name`, so that it is the \
                 package's"
            )));
        }
        None => return Err(bad("no cdylib target (crate-type = [\"cdylib\"])".into())),
    }
    let meta: Metadata = serde_json::from_value(fmu.clone())
        .map_err(|e| bad(format!("[package.metadata.fmu]: {e}")))?;
    let model = meta
        .model()
        .map_err(|e| bad(format!("[package.metadata.fmu]: {e}")))?;
    let description = model.description().ok_or_else(|| {
        bad(format!(
            "[package.metadata.fmu]: the model crates have no {}",
            model.label()
        ))
    })?;
    if description.model_identifier() != name {
        return Err(bad(format!(
            "{} has the model identifier `{}`: the folder and package must be named after it, \
             not `{name}`",
            model.label(),
            description.model_identifier()
        )));
    }
    Ok(FmuSpec {
        identifier: name.to_owned(),
        dir,
        model,
        description,
        about: meta.about,
        usage: meta.usage,
    })
}

/// Every FMU of the workspace of `root`, sorted by identifier, from `cargo metadata
/// --no-deps` (`meta`): the members with `[package.metadata.fmu]`. Fails, naming the manifest,
/// for a member under `fmus/` without it, a declaration that names no model, and an FMU whose
/// folder, package or cdylib is not named after its model's identifier.
pub fn discover(root: &Path, meta: &Value) -> Result<Vec<FmuSpec>, XtaskError> {
    let packages = meta
        .get("packages")
        .and_then(Value::as_array)
        .ok_or_else(|| XtaskError::Metadata("no `packages`".into()))?;
    let fmu_dir = root.join(FMU_DIR);
    let mut out = Vec::new();
    for p in packages {
        let fmu = p.get("metadata").and_then(|m| m.get("fmu"));
        let manifest = p.get("manifest_path").and_then(Value::as_str);
        let in_fmu_dir = manifest.is_some_and(|m| Path::new(m).starts_with(&fmu_dir));
        match fmu {
            Some(fmu) => out.push(spec(root, p, fmu)?),
            None if in_fmu_dir => {
                return Err(XtaskError::FmuFolder {
                    manifest: manifest.unwrap_or_default().into(),
                    detail: "every package under fmus/ is an FMU: [package.metadata.fmu] is \
                             missing"
                        .into(),
                });
            }
            None => {}
        }
    }
    out.sort_by(|a, b| a.identifier.cmp(&b.identifier));
    if out.is_empty() {
        return Err(XtaskError::Metadata(format!(
            "no package with [package.metadata.fmu] under {}",
            fmu_dir.display()
        )));
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    fn package(root: &str, name: &str, lib: &str, fmu: Value) -> Value {
        json!({
            "name": name,
            "manifest_path": format!("{root}/fmus/{name}/Cargo.toml"),
            "targets": [{ "name": lib, "crate_types": ["cdylib", "rlib"] }],
            "metadata": { "fmu": fmu },
        })
    }

    fn discover_one(name: &str, lib: &str, fmu: Value) -> Result<Vec<FmuSpec>, XtaskError> {
        let meta = json!({ "packages": [package("/ws", name, lib, fmu)] });
        discover(Path::new("/ws"), &meta)
    }

    fn site(family: &str, side: &str, backend: &str) -> Value {
        json!({
            "model": "site", "family": family, "side": side, "backend": backend,
            "about": "a", "usage": "u",
        })
    }

    #[test]
    fn a_declaration_is_checked_against_the_models_own_identifier() {
        // The identifier composed by the model crate from side, backend and the family's
        // suffix, independent of this crate: a slave rapier site of three links.
        let ok = discover_one(
            "slave_site_rapier_3link",
            "slave_site_rapier_3link",
            site("three_link", "slave", "rapier"),
        )
        .unwrap();
        assert_eq!(ok[0].description.model_identifier(), ok[0].identifier);
        assert_eq!(
            ok[0].model,
            Model::Site {
                family: "three_link".into(),
                side: Side::Slave,
                backend: Backend::Rapier
            }
        );
        // A folder named after another model.
        let e = discover_one(
            "slave_site_rapier",
            "slave_site_rapier",
            site("three_link", "slave", "rapier"),
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("`slave_site_rapier_3link`"), "{e}");
        assert!(e.contains("fmus/slave_site_rapier/Cargo.toml"), "{e}");
    }

    #[test]
    fn bad_declarations_are_refused_naming_the_key() {
        let fmu = |extra: Value| {
            let mut v = site("two_link", "master", "analytic");
            v.as_object_mut()
                .unwrap()
                .extend(extra.as_object().unwrap().clone());
            v
        };
        for (decl, needle) in [
            (fmu(json!({ "sid": "master" })), "unknown field `sid`"),
            (fmu(json!({ "side": "left" })), "unknown variant `left`"),
            (fmu(json!({ "family": "four_link" })), "`four_link` family"),
            (
                json!({ "model": "site", "family": "two_link", "about": "", "usage": "" }),
                "needs `side`",
            ),
            (
                json!({ "model": "controller", "family": "two_link", "side": "master",
                        "about": "", "usage": "" }),
                "no `side`",
            ),
        ] {
            let e = discover_one("master_site", "master_site", decl)
                .unwrap_err()
                .to_string();
            assert!(e.contains(needle), "{needle}: {e}");
        }
        let e = discover_one(
            "master_site",
            "site",
            site("two_link", "master", "analytic"),
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("cdylib is named `site`"), "{e}");
    }

    #[test]
    fn a_package_under_fmus_without_a_declaration_is_refused() {
        let mut p = package("/ws", "helper", "helper", json!({}));
        p.as_object_mut().unwrap().remove("metadata");
        let e = discover(Path::new("/ws"), &json!({ "packages": [p] }))
            .unwrap_err()
            .to_string();
        assert!(e.contains("fmus/helper/Cargo.toml"), "{e}");
        assert!(e.contains("[package.metadata.fmu] is missing"), "{e}");
    }
}
