//! `teleop export-ssp`'s guard rail and what it prints: a scenario that diverges in a host's
//! coupling is refused unless `--force`, naming the hosts and the stable cutoffs; a written
//! package comes with the lines that run it in each host.
//!
//! The expectations come from the sampled loop's analysis (docs/src/theory/sampled-stability.md),
//! not from this command: unfiltered, the delayed loop's gain is 3.1 > 1 whatever the coupling;
//! `zoh_state` filters at 1 ms are stable up to `fc·h ≈ 0.03` (30 Hz) and diverge at 50 Hz in
//! the sampled and both Jacobi couplings; the `digital` form is stable at 50 Hz in the sampled
//! coupling only, because under Jacobi its newest sample is one period old and weighted about
//! twice (like `zoh_state` at twice the cutoff), which leaves it 5–20 Hz there.

mod support;
use std::path::{Path, PathBuf};
use support::{TempDir, paper_short as paper, teleop, text};

#[path = "../../tests/fmu_support.rs"]
mod fmu_support;

/// Sampled at 1 kHz with both filters at `hz` in `form`.
fn sampled(hz: f64, form: &str) -> String {
    paper(&[
        (
            "mode = \"continuous\"",
            "mode = \"sampled\"\ncontroller_period = 1e-3",
        ),
        (
            "[controller.filters]",
            &format!(
                "[controller.filters]\nacceleration_hz = {hz}\nforce_hz = {hz}\nform = \"{form}\""
            ),
        ),
    ])
}

/// `teleop export-ssp FILE --out DIR/x.ssp --fmu-dir <packaged>` plus `extra`.
fn export(dir: &Path, scenario: &str, extra: &[&str]) -> (std::process::Output, PathBuf) {
    let file = dir.join("s.toml");
    std::fs::write(&file, scenario).unwrap();
    let ssp = dir.join("x.ssp");
    let fmus: PathBuf = fmu_support::packaged().parent().unwrap().to_path_buf();
    let mut args = vec![
        "export-ssp".as_ref(),
        file.as_os_str(),
        "--out".as_ref(),
        ssp.as_os_str(),
        "--fmu-dir".as_ref(),
        fmus.as_os_str(),
    ];
    args.extend(extra.iter().map(std::ffi::OsStr::new));
    (teleop(&args), ssp)
}

#[test]
fn the_papers_continuous_unfiltered_scenario_is_refused_naming_every_host_and_the_range() {
    let tmp = TempDir::new("refused");
    let (o, ssp) = export(&tmp.0, &paper(&[]), &[]);
    assert_eq!(o.status.code(), Some(1), "{}", text(&o.stdout));
    let e = text(&o.stderr);
    for part in [
        "scenario paper",
        "sampled at 0.001 s, no filters",
        "fmpy (container FMU) at t = ",
        "Ecos at t = ",
        "libcosim at t = ",
        "zoh_state filters at 0.001 s",
        "5–30 Hz free of divergence in every host's coupling",
        "--force",
    ] {
        assert!(e.contains(part), "{part:?} missing from: {e}");
    }
    assert!(!ssp.exists(), "nothing is written");
}

#[test]
fn force_writes_the_package_with_a_warning_and_the_lines_that_run_it() {
    let tmp = TempDir::new("forced");
    let (o, ssp) = export(&tmp.0, &paper(&[]), &["--force"]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let e = text(&o.stderr);
    assert!(
        e.contains("warning: written anyway (--force)") && e.contains("Ecos at t = "),
        "{e}"
    );
    assert!(teleop_ssp::Package::open(&ssp).is_ok());
    let out = text(&o.stdout);
    // 1 s at the 1 ms controller period: 1000 steps, a step of 1e6 ns.
    let p = ssp.display();
    for part in [
        format!("ssp_hosts.run_container(\"{p}\", 1.0, 0.001,"),
        format!("EcosSimulation(ssp_path=\"{p}\", step_size=0.001)"),
        "sim.init(start_time=0.0, parameter_set=\"scenario\")".into(),
        "sim.step(1000)".into(),
        format!("CosimExecution.from_ssp_file(\"{p}\", 1000000)"),
        "ex.step(1000)".into(),
    ] {
        assert!(out.contains(&part), "{part:?} missing from: {out}");
    }
}

#[test]
fn filters_stable_in_every_host_export_without_a_warning() {
    let tmp = TempDir::new("stable");
    let (o, ssp) = export(&tmp.0, &sampled(20.0, "zoh_state"), &[]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    assert!(!text(&o.stderr).contains("warning"), "{}", text(&o.stderr));
    assert!(ssp.is_file());
}

#[test]
fn a_cutoff_beyond_a_jacobi_hosts_range_is_refused_naming_only_those_hosts() {
    let tmp = TempDir::new("digital50");
    let (o, ssp) = export(&tmp.0, &sampled(50.0, "digital"), &[]);
    assert_eq!(o.status.code(), Some(1));
    let e = text(&o.stderr);
    assert!(
        e.contains("digital filters of 50 Hz (accelerations) and 50 Hz (forces)"),
        "{e}"
    );
    assert!(
        e.contains("Ecos at t = ") && e.contains("libcosim at t = "),
        "{e}"
    );
    assert!(
        !e.contains("fmpy"),
        "the sampled coupling is stable at 50 Hz: {e}"
    );
    assert!(
        e.contains("with digital filters at 0.001 s the stability map finds 5–20 Hz"),
        "{e}"
    );
    assert!(!ssp.exists());
    // zoh_state at 100 Hz (fc·h = 0.1) diverges in every coupling.
    let (o, _) = export(&tmp.0, &sampled(100.0, "zoh_state"), &[]);
    assert_eq!(o.status.code(), Some(1));
    let e = text(&o.stderr);
    assert!(
        e.contains("fmpy (container FMU) at t = ") && e.contains("5–30 Hz"),
        "{e}"
    );
}
