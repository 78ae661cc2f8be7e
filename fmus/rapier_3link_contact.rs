// The three-link rigid-wall contact case of the three-link rapier site FMUs' C ABI tests
// (`fmus/*_site_rapier_3link/tests/c_abi.rs`, before `site_rapier_c_abi.rs`):
// `scenarios/three-link.toml` in sampled mode on rapier at the rapier step 1e-4 s, the
// environment a rigid wall 0.1 m to the right of the slave's initial tip (normal −x), as
// `scenarios/contact-rigid.toml` is for two links.

/// The three-link contact scenario's start values for `SIDE` (through
/// `three_link::scenario_start_values`) and the native rapier site it describes.
fn contact_case() -> (
    Vec<(String, modeldesc::Start)>,
    plant_rapier::RapierSite<3, teleop_sim::scenario::Links3>,
) {
    use teleop_sim::scenario::ThreeLinkScenario;
    let text = include_str!("../scenarios/three-link.toml");
    let edit = |text: &str, edits: &[(&str, &str)]| {
        let mut t = text.to_owned();
        for (from, to) in edits {
            assert!(t.contains(from), "three-link.toml: {from}");
            t = t.replacen(from, to, 1);
        }
        t
    };
    let rapier = edit(
        text,
        &[
            (
                "mode = \"continuous\"",
                "mode = \"sampled\"\ncontroller_period = 1e-3",
            ),
            ("step = 1e-3", "step = 1e-4"),
            ("plant = \"analytic\"", "plant = \"rapier\""),
        ],
    );
    let native = |s: &ThreeLinkScenario, side| {
        plant_rapier::RapierSite::<3, teleop_sim::scenario::Links3>::new(
            &teleop_sim::site::SiteSpec::of(&s.plant, side),
            plant_rapier::RapierSettings::from(&s.file.rapier),
            s.settings.step,
        )
        .unwrap()
    };
    // The slave's initial tip, from the spring-damper scenario's own site.
    let free = ThreeLinkScenario::parse(&rapier).unwrap();
    let x0 = native(&free, Side::Slave).sensors().x;
    let wall = format!(
        "kind = \"rigid_wall\"\npoint = [{}, {}]\nnormal = [-1.0, 0.0]",
        x0[0] + 0.1,
        x0[1]
    );
    let contact = edit(
        &rapier,
        &[(
            "kind = \"spring_damper\"\nmass = 0.0\ndamping = 800.0\nstiffness = 1000.0\n\
             rotation = { damping = 20.0, stiffness = 25.0 }\nrest = \"initial\"\n\
             exogenous = { kind = \"zero\" }",
            &wall,
        )],
    );
    let s = ThreeLinkScenario::parse(&contact).unwrap();
    (
        plant_fmu::three_link::scenario_start_values(&s, SIDE, plant_fmu::Backend::Rapier)
            .unwrap(),
        native(&s, SIDE),
    )
}
