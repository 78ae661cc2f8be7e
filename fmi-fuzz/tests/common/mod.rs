//! Finding the packaged FMUs the FFI tests run against.

use std::path::PathBuf;

/// Every `.fmu` under the packaging directory (`cargo xtask package`); fails naming the
/// command when there is none, so a plain `cargo test` cannot pass vacuously.
pub fn packaged_fmus() -> Vec<PathBuf> {
    let dir = fmi_fuzz::default_fmu_dir();
    let mut v: Vec<PathBuf> = std::fs::read_dir(&dir)
        .map(|d| {
            d.filter_map(Result::ok)
                .map(|e| e.path())
                .filter(|p| p.extension().is_some_and(|x| x == "fmu"))
                .collect()
        })
        .unwrap_or_default();
    v.sort();
    assert!(
        !v.is_empty(),
        "no packaged FMU in {}: run `cargo run --release -p xtask -- package` first",
        dir.display()
    );
    v
}
