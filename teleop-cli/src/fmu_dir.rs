//! Where `run-fmus` and `export-ssp` read the packaged FMUs: `--fmu-dir`, else a search that
//! does not depend on the source checkout still being where the binary was built.

use crate::error::CliError;
use std::path::{Path, PathBuf};
use teleop_sim::family::ArmFamily;
use teleop_sim::scenario::PlantKind;
use teleop_system::system::SystemFmus;

/// The environment variable naming the FMU directory (first place of the search).
pub const ENV: &str = "TELEOP_FMU_DIR";

/// One place of the search: what it is and the directory it names (none: the variable is
/// unset, or no executable path).
#[derive(Debug, Clone, PartialEq)]
struct Place {
    what: &'static str,
    dir: Option<PathBuf>,
}

/// The FMU directory chosen and the places looked at to choose it.
#[derive(Debug, Clone, PartialEq)]
pub struct FmuDir {
    /// The directory the FMUs are read from.
    pub dir: PathBuf,
    /// The search, in order (empty for `--fmu-dir`); `chosen` indexes it.
    places: Vec<Place>,
    chosen: Option<usize>,
}

impl FmuDir {
    /// `--fmu-dir DIR`, taken as given.
    pub fn given(dir: PathBuf) -> Self {
        Self {
            dir,
            places: Vec::new(),
            chosen: None,
        }
    }

    /// The search without `--fmu-dir`: `$TELEOP_FMU_DIR` if set; else `target/fmu` under the
    /// working directory if it exists; else `fmu` next to the executable if it exists; else
    /// the checkout's `target/fmu` located at compile time (for developers).
    pub fn search() -> Self {
        let exe = std::env::current_exe()
            .ok()
            .and_then(|e| e.parent().map(|d| d.join("fmu")));
        Self::search_in(
            std::env::var_os(ENV).map(PathBuf::from),
            exe,
            checkout_dir(),
        )
    }

    /// [`FmuDir::search`] over the given places (`env`: the variable's value).
    fn search_in(env: Option<PathBuf>, exe_fmu: Option<PathBuf>, checkout: PathBuf) -> Self {
        let places = vec![
            Place {
                what: "$TELEOP_FMU_DIR",
                dir: env,
            },
            Place {
                what: "target/fmu under the working directory",
                dir: Some(PathBuf::from("target").join("fmu")),
            },
            Place {
                what: "fmu next to the teleop executable",
                dir: exe_fmu,
            },
            Place {
                what: "the source checkout's target/fmu",
                dir: Some(checkout),
            },
        ];
        // The variable is taken when set (the user named it); the others when they exist;
        // the last one regardless, so that the error below names them all.
        let last = places.len() - 1;
        let chosen = places
            .iter()
            .enumerate()
            .position(|(i, p)| match &p.dir {
                Some(d) => i == 0 || i == last || d.is_dir(),
                None => false,
            })
            .unwrap_or(last);
        Self {
            dir: places[chosen].dir.clone().unwrap_or_default(),
            places,
            chosen: Some(chosen),
        }
    }

    /// The packaged FMUs of family `F` for `plant` in the directory, checked to be files: if
    /// not, an error naming the missing ones, the directory and every place looked at.
    pub fn packaged<const N: usize, F: ArmFamily<N>>(
        &self,
        plant: PlantKind,
    ) -> Result<SystemFmus, CliError> {
        let fmus = SystemFmus::packaged::<N, F>(&self.dir, plant);
        self.require(&fmus).map(|()| fmus)
    }

    fn require(&self, fmus: &SystemFmus) -> Result<(), CliError> {
        let missing: Vec<String> = [&fmus.controller, &fmus.master, &fmus.slave]
            .into_iter()
            .filter(|p| !p.is_file())
            .map(|p| file_name(p))
            .collect();
        if missing.is_empty() {
            return Ok(());
        }
        let mut message = format!("{} not found in {}", missing.join(", "), self.dir.display());
        match self.chosen {
            None => message += " (--fmu-dir)",
            Some(chosen) => {
                message += "; the places looked at, in order:";
                for (i, p) in self.places.iter().enumerate() {
                    let state = match &p.dir {
                        None => "unset".to_owned(),
                        Some(d) => {
                            let why = if i == chosen {
                                "taken"
                            } else if i > chosen {
                                "not reached"
                            } else {
                                "no such directory"
                            };
                            format!("{} ({why})", d.display())
                        }
                    };
                    message += &format!("\n  {}. {}: {state}", i + 1, p.what);
                }
            }
        }
        message += "\nbuild them with `cargo xtask package` in the source checkout, or name \
                    their directory with --fmu-dir or $TELEOP_FMU_DIR";
        Err(CliError::Fmus(message))
    }
}

fn file_name(p: &Path) -> String {
    p.file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| p.display().to_string())
}

/// The checkout's `target/fmu` (or `$CARGO_TARGET_DIR/fmu`), located at compile time.
fn checkout_dir() -> PathBuf {
    teleop_system::default_fmu_path()
        .parent()
        .map(Path::to_path_buf)
        .unwrap_or_default()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn places(f: &FmuDir) -> Vec<Option<PathBuf>> {
        f.places.iter().map(|p| p.dir.clone()).collect()
    }

    #[test]
    fn the_variable_wins_then_existing_directories_then_the_checkout() {
        let existing = std::env::temp_dir();
        let missing = existing.join("teleop-no-such-fmu-dir");
        let checkout = PathBuf::from("/checkout/target/fmu");
        // Set: taken even where it does not exist.
        let f = FmuDir::search_in(
            Some(missing.clone()),
            Some(existing.clone()),
            checkout.clone(),
        );
        assert_eq!(f.dir, missing);
        // Unset, the executable's directory exists (the test's working directory, the crate,
        // has no target/fmu).
        assert!(!Path::new("target/fmu").exists());
        let f = FmuDir::search_in(None, Some(existing.clone()), checkout.clone());
        assert_eq!(f.dir, existing);
        // Nothing exists: the checkout's, the last place.
        let f = FmuDir::search_in(None, Some(missing.clone()), checkout.clone());
        assert_eq!(f.dir, checkout);
        assert_eq!(
            places(&f),
            [
                None,
                Some("target/fmu".into()),
                Some(missing),
                Some(checkout)
            ]
        );
    }
}
