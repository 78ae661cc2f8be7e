//! Tests of the two-link schema.

use super::*;
use crate::family::TwoLink;
use crate::integrator::Integrator;
use crate::interaction::Impedance;
use teleop_core::{CartesianArm, FilterForm, Gains};

const PAPER: &str = include_str!("../../../scenarios/paper.toml");

#[test]
fn a_loop_inertia_that_is_not_finite_has_no_margin_instead_of_hanging() {
    // Was: nalgebra's complex_eigenvalues iterated without end on a NaN (a mutated
    // three-link scenario of the reader fuzzer hung in validation).
    let mut e = nalgebra::DMatrix::<f64>::identity(6, 6);
    e[(2, 3)] = f64::NAN;
    assert!(loop_inertia_margin(&e).is_nan());
    e[(2, 3)] = f64::INFINITY;
    assert!(loop_inertia_margin(&e).is_nan());
    // A finite matrix keeps its margin: the identity's eigenvalues are all 1 (the Schur
    // form of a diagonal matrix is itself, so the value is exact).
    let margin = loop_inertia_margin(&nalgebra::DMatrix::identity(6, 6));
    assert_eq!(margin, 1.0);
}

#[test]
fn paper_scenario_parses_with_the_papers_numbers() {
    let s = Scenario::<2, TwoLink>::parse(PAPER).unwrap();
    assert_eq!(s.plant.master.params.m1, 2.3);
    assert_eq!(s.controller.master.params.l1, 0.62);
    assert_eq!(s.controller.slave.params.m2, 1.29);
    assert_eq!(s.controller.gains, Gains::paper());
    assert!((s.plant.master.initial_q[1] - 135f64.to_radians()).abs() < 1e-15);
    assert_eq!(s.plant.hand.impedance, Impedance::PAPER_HAND);
    // The hand's rest is the master's initial end-effector position.
    let x0 = s
        .plant
        .master
        .arm(9.81)
        .forward_kinematics(&s.plant.master.initial_q);
    assert_eq!(s.plant.hand.rest, x0);
}

#[test]
fn integrator_key_selects_the_w_method_and_its_tolerance() {
    let rk4 = Scenario::<2, TwoLink>::parse(PAPER).unwrap();
    assert_eq!(rk4.settings.integrator, Integrator::Rk4);
    let text = PAPER.replacen("integrator = \"rk4\"", "integrator = \"rosenbrock\"", 1);
    let w = Scenario::<2, TwoLink>::parse(&text).unwrap();
    assert_eq!(
        w.settings.integrator,
        Integrator::Rosenbrock { tolerance: 1e-6 }
    );
    assert!(w.analytic_plant().unwrap().integrator().is_rosenbrock());
    let e = Scenario::<2, TwoLink>::parse(&text.replacen(
        "integrator = \"rosenbrock\"",
        "integrator = \"rosenbrock\"\ntolerance = -1.0",
        1,
    ))
    .unwrap_err();
    assert!(e.starts_with("simulation.tolerance"), "{e}");
    let e = Scenario::<2, TwoLink>::parse(&text.replacen("\"rosenbrock\"", "\"euler\"", 1))
        .unwrap_err();
    assert!(e.contains("euler") && e.contains("rosenbrock"), "{e}");
}

#[test]
fn unknown_key_is_rejected_naming_the_key() {
    let text = PAPER.replacen("mass = 11.6", "mass = 11.6\nstiffnes = 1.0", 1);
    let e = Scenario::<2, TwoLink>::parse(&text).unwrap_err();
    assert!(e.contains("stiffnes"), "{e}");
}

/// The paper scenario in sampled mode at `period` with 20 Hz filters and `extra` lines in
/// `[controller.filters]`.
fn sampled_with_filters(period: f64, extra: &str) -> String {
    PAPER
        .replace("mode = \"continuous\"", "mode = \"sampled\"")
        .replace(
            "output_interval = 1e-3",
            &format!("output_interval = 2e-3\ncontroller_period = {period}"),
        )
        .replace(
            "[controller.filters]",
            &format!("[controller.filters]\nacceleration_hz = 20.0\nforce_hz = 20.0\n{extra}"),
        )
}

#[test]
fn filter_form_defaults_to_digital_at_the_controller_period_in_sampled_mode() {
    let s = Scenario::<2, TwoLink>::parse(&sampled_with_filters(2e-3, "")).unwrap();
    assert_eq!(
        s.controller.filters.form,
        FilterForm::Digital { period: 2e-3 }
    );
    let s =
        Scenario::<2, TwoLink>::parse(&sampled_with_filters(2e-3, "form = \"zoh_state\"")).unwrap();
    assert_eq!(s.controller.filters.form, FilterForm::ZohState);
    // Continuous mode: the continuous filter.
    let text = PAPER.replace(
        "[controller.filters]",
        "[controller.filters]\nacceleration_hz = 20.0\n",
    );
    let s = Scenario::<2, TwoLink>::parse(&text).unwrap();
    assert_eq!(s.controller.filters.form, FilterForm::ZohState);
}

#[test]
fn digital_form_is_rejected_where_it_cannot_run_and_accepted_by_the_fmu() {
    // Continuous mode has no sample period.
    let text = PAPER.replace(
        "[controller.filters]",
        "[controller.filters]\nform = \"digital\"\n",
    );
    let e = Scenario::<2, TwoLink>::parse(&text).unwrap_err();
    assert!(e.starts_with("controller.filters.form"), "{e}");
    assert!(e.contains("continuous mode has no period"), "{e}");
    // The controller FMU runs both forms (its filter.form parameter): accepted with
    // controller = "fmu", given or by default.
    for extra in ["form = \"digital\"", "", "form = \"zoh_state\""] {
        let text = sampled_with_filters(1e-3, extra)
            .replace("controller = \"native\"", "controller = \"fmu\"");
        assert!(Scenario::<2, TwoLink>::parse(&text).is_ok(), "{extra}");
    }
    // An unknown form is named.
    let e = Scenario::<2, TwoLink>::parse(&sampled_with_filters(1e-3, "form = \"bilinear\""))
        .unwrap_err();
    assert!(e.contains("bilinear") && e.contains("digital"), "{e}");
}

#[test]
fn invalid_values_are_rejected_naming_the_field() {
    let cases = [
        ("m1 = 2.3", "m1 = -2.3", "master.true.m1"),
        (
            "lm = [20.0, 20.0]",
            "lm = [[20.0, 30.0], [30.0, 20.0]]",
            "controller.gains.lm",
        ),
        (
            "initial_q_deg = [0.0, 90.0]",
            "initial_q_deg = [0.0, 180.0]",
            "slave.initial_q_deg",
        ),
        ("duration = 10.0", "duration = 0.0", "simulation.duration"),
    ];
    for (from, to, field) in cases {
        assert!(PAPER.contains(from), "{from}");
        let e = Scenario::<2, TwoLink>::parse(&PAPER.replacen(from, to, 1)).unwrap_err();
        assert!(e.starts_with(field), "{field}: {e}");
    }
}

/// `text` with `lines` (`key = value`) set in `[simulation]`: replacing the key's line
/// where the text has one (`plant`, `controller`), added otherwise.
fn simulation_with(text: &str, lines: &str) -> Result<Scenario<2, TwoLink>, String> {
    let mut text = text.to_owned();
    for line in lines.lines() {
        let key = line.split('=').next().unwrap().trim();
        let at = text.find(&format!("\n{key} = ")).filter(|&i| {
            // Only a key of [simulation], the first section.
            i < text.find("\n[master]").unwrap()
        });
        match at {
            Some(i) => {
                let end = text[i + 1..].find('\n').unwrap() + i + 1;
                text.replace_range(i + 1..end, line);
            }
            None => text = text.replacen("[simulation]", &format!("[simulation]\n{line}"), 1),
        }
    }
    Scenario::<2, TwoLink>::parse(&text)
}

#[test]
fn coupling_defaults_to_the_mode_and_names_every_host() {
    let sampled = sampled_with_filters(1e-3, "");
    assert_eq!(
        Scenario::<2, TwoLink>::parse(PAPER).unwrap().coupling(),
        Coupling::Exact
    );
    assert_eq!(
        Scenario::<2, TwoLink>::parse(&sampled).unwrap().coupling(),
        Coupling::Sampled
    );
    for (name, c) in [
        ("sampled", Coupling::Sampled),
        ("ecos", Coupling::Jacobi { init_updates: 2 }),
        ("libcosim", Coupling::Jacobi { init_updates: 3 }),
        ("jacobi-5", Coupling::Jacobi { init_updates: 5 }),
    ] {
        let s = simulation_with(&sampled, &format!("coupling = \"{name}\"")).unwrap();
        assert_eq!(s.coupling(), c, "{name}");
        assert_eq!(CouplingName(c).to_string(), name);
    }
    let s = simulation_with(PAPER, "coupling = \"exact\"").unwrap();
    assert_eq!(s.coupling(), Coupling::Exact);
    let e = simulation_with(PAPER, "coupling = \"jacobi-x\"").unwrap_err();
    assert!(e.contains("unknown coupling \"jacobi-x\""), "{e}");
}

#[test]
fn a_coupling_inconsistent_with_the_mode_is_an_error_naming_the_key() {
    for c in ["sampled", "ecos", "jacobi-1"] {
        let e = simulation_with(PAPER, &format!("coupling = \"{c}\"")).unwrap_err();
        assert!(e.starts_with("simulation.coupling"), "{c}: {e}");
    }
    let sampled = sampled_with_filters(1e-3, "");
    let e = simulation_with(&sampled, "coupling = \"exact\"").unwrap_err();
    assert!(e.starts_with("simulation.coupling"), "{e}");
    // The native rapier plant has sites only in the sampled coupling.
    let e = simulation_with(&sampled, "plant = \"rapier\"\ncoupling = \"ecos\"").unwrap_err();
    assert!(e.starts_with("simulation.coupling"), "{e}");
    let fmu_sites = "plant = \"rapier\"\ncoupling = \"ecos\"\nsites = \"fmu\"";
    assert!(simulation_with(&sampled, fmu_sites).is_ok());
}

#[test]
fn fmus_in_continuous_mode_need_the_sampled_grid_and_unused_paths_are_errors() {
    // Continuous mode through an FMU: the exact coupling at the controller period.
    let s = simulation_with(PAPER, "controller = \"fmu\"\nsites = \"fmu\"").unwrap();
    assert_eq!(s.file.simulation.sites, SitesKind::Fmu);
    let e = simulation_with(
        PAPER,
        "sites = \"fmu\"\ncontroller_period = 1.5e-4", // step 1e-4 does not divide it
    )
    .unwrap_err();
    assert!(e.starts_with("simulation.step"), "{e}");
    for (key, lines) in [
        ("simulation.fmu", "fmu = \"a.fmu\""),
        ("simulation.master_site_fmu", "master_site_fmu = \"a.fmu\""),
        (
            "simulation.slave_site_fmu",
            "controller = \"fmu\"\nslave_site_fmu = \"a.fmu\"",
        ),
    ] {
        let e = simulation_with(PAPER, lines).unwrap_err();
        assert!(e.starts_with(key), "{key}: {e}");
    }
    let e = simulation_with(PAPER, "sites = \"plugin\"").unwrap_err();
    assert!(e.contains("plugin"), "{e}");
}

#[test]
fn a_files_relative_fmu_paths_are_relative_to_its_directory_and_overrides_are_as_given() {
    let dir = std::env::temp_dir().join(format!("scenario-paths-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let text = PAPER.replacen(
        "[simulation]",
        "[simulation]\ncontroller = \"fmu\"\nsites = \"fmu\"\nfmu = \"fmus/c.fmu\"\n\
         master_site_fmu = \"/abs/m.fmu\"\nslave_site_fmu = \"s.fmu\"",
        1,
    );
    let text = text.replacen("\ncontroller = \"native\"", "", 1);
    let path = dir.join("paths.toml");
    std::fs::write(&path, text).unwrap();
    let sim = Scenario::<2, TwoLink>::load(&path).unwrap().file.simulation;
    assert_eq!(sim.fmu, Some(dir.join("fmus/c.fmu")));
    assert_eq!(
        sim.master_site_fmu,
        Some(std::path::PathBuf::from("/abs/m.fmu"))
    );
    assert_eq!(sim.slave_site_fmu, Some(dir.join("s.fmu")));
    // An override's path is a command line's: relative to the working directory.
    let o: Override = "simulation.slave_site_fmu=\"here/s.fmu\"".parse().unwrap();
    let sim = Scenario::<2, TwoLink>::load_with(&path, &[o])
        .unwrap()
        .file
        .simulation;
    assert_eq!(
        sim.slave_site_fmu,
        Some(std::path::PathBuf::from("here/s.fmu"))
    );
    assert_eq!(sim.fmu, Some(dir.join("fmus/c.fmu")));
    // The family-dispatching loader resolves them the same way.
    struct Fmu;
    impl ScenarioVisitor for Fmu {
        type Output = Option<std::path::PathBuf>;
        fn visit<const N: usize, F: ArmFamily<N>>(self, s: Scenario<N, F>) -> Self::Output {
            s.file.simulation.fmu
        }
    }
    assert_eq!(load(&path, Fmu).unwrap(), Some(dir.join("fmus/c.fmu")));
    std::fs::remove_dir_all(&dir).unwrap();
}
