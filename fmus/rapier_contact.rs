// The two-link rigid-wall contact case of the rapier site FMUs' C ABI tests
// (`fmus/{master,slave}_site_rapier/tests/c_abi.rs`, before `site_rapier_c_abi.rs`):
// `scenarios/contact-rigid.toml`.
/// The rigid-wall contact scenario's start values and its native site.
fn contact_case() -> (Vec<(String, modeldesc::Start)>, plant_rapier::RapierSite) {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../scenarios/contact-rigid.toml");
    let s = teleop_sim::scenario::Scenario::load(std::path::Path::new(path)).unwrap();
    (
        plant_fmu::start_values(&s, SIDE, plant_fmu::Backend::Rapier).unwrap(),
        plant_rapier::RapierSite::from_scenario(&s, SIDE).unwrap(),
    )
}
