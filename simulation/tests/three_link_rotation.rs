//! The hand's rotational inertia `Jφ` on the three-link task space's `φ`
//! (`rotation = { inertia, damping, stiffness }`): the plant's attached inertia is per axis,
//! `diag(mh, mh, Jφ)`, so a free hand on an (almost) massless arm answers a torque step on
//! `φ` as `Jφ φ'' + bφ φ' + kφ φ = τ`, and the loop inertia `E` gains `Cmf Jh` on `φ`.

use teleop_sim::family::ThreeLink;
use teleop_sim::plant::{Command, Commands, Plant};
use teleop_sim::scenario::{Scenario, loop_inertia_margin};

/// `scenarios/three-link.toml` with `edits` (exact substring replacements) applied.
fn scenario(edits: &[(&str, &str)]) -> Scenario<3, ThreeLink> {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../scenarios/three-link.toml");
    let mut text = std::fs::read_to_string(path).unwrap();
    for (from, to) in edits {
        assert!(text.contains(from), "{from} not in three-link.toml");
        text = text.replace(from, to);
    }
    Scenario::<3, ThreeLink>::parse(&text).unwrap()
}

/// Master links of 1 µg-scale mass and inertia (the arm's own inertia ≲ 1e-6 kg·m², against
/// `Jφ` = 0.05), no gravity, no friction, 0.4 N·m on `φ` from t = 0, the hand with
/// `Jφ = 0.05 kg·m²`, `bφ = 0.5 N·m·s/rad`, `kφ = 5 N·m/rad`.
fn free_hand(inertia: f64) -> Scenario<3, ThreeLink> {
    let tiny = "{ mass = 1e-6, length = 0.5, com = 0.25, inertia = 1e-9 }";
    let tiny3 = "{ mass = 1e-6, length = 0.3, com = 0.15, inertia = 1e-9 }";
    let arm = format!(
        "[master.arm]                 # true links, base first (mass kg, length m, com m, inertia kg m²)\nlinks = [\n    {tiny},\n    {tiny},\n    {tiny3},\n]\n"
    );
    let rotation = format!(
        "rotation = {{ inertia = {inertia}, damping = 0.5, stiffness = 5.0 }}   # N m s/rad, N m/rad"
    );
    scenario(&[
        ("gravity = 9.81", "gravity = 0.0"),
        // The controller is not run; its loop check does not apply to a massless arm.
        ("acceleration_terms = true", "acceleration_terms = false"),
        ("integrator = \"rosenbrock\"", "integrator = \"rk4\""),
        (
            "step = 1e-3                  # the W-method's interval (s), error-controlled steps inside",
            "step = 1e-4",
        ),
        (
            "constant_disturbance = [0.0, 0.0, 0.0]",
            "constant_disturbance = [0.0, 0.0, 0.4]",
        ),
        (
            "[master.arm]                 # true links, base first (mass kg, length m, com m, inertia kg m²)\nlinks = [\n    { mass = 2.3, length = 0.5, com = 0.25, inertia = 0.04791666666666667 },\n    { mass = 2.3, length = 0.5, com = 0.25, inertia = 0.04791666666666667 },\n    { mass = 1.0, length = 0.3, com = 0.15, inertia = 0.0075 },\n]\n",
            &arm,
        ),
        (
            "coulomb = [0.49, 0.49, 0.049]\nstatic = [3.5, 3.5, 0.35]\nviscous = [0.15, 0.15, 0.015]",
            "coulomb = [0.0, 0.0, 0.0]\nstatic = [0.0, 0.0, 0.0]\nviscous = [0.0, 0.0, 0.0]",
        ),
        (
            "rotation = { damping = 0.5, stiffness = 5.0 }   # N m s/rad, N m/rad",
            &rotation,
        ),
    ])
}

#[test]
fn free_hand_phi_step_follows_the_rotational_impedance_closed_form() {
    let (jphi, b, k, tau) = (0.05_f64, 0.5_f64, 5.0_f64, 0.4_f64);
    let s = free_hand(jphi);
    let mut plant = s.analytic_plant().unwrap();
    plant.set_commands(&Commands {
        master: Command::CartesianForce(teleop_core::Vector::<3>::zeros()),
        slave: Command::CartesianForce(teleop_core::Vector::<3>::zeros()),
    });
    let x0 = plant.sensors().master.x;
    // Underdamped: ωn = √(k/J) = 10 rad/s, ζ = b / (2 √(k J)) = 0.5.
    let wn = (k / jphi).sqrt();
    let zeta = b / (2.0 * (k * jphi).sqrt());
    let wd = wn * (1.0 - zeta * zeta).sqrt();
    let closed = |t: f64| {
        tau / k
            * (1.0
                - (-zeta * wn * t).exp()
                    * ((wd * t).cos() + zeta / (1.0 - zeta * zeta).sqrt() * (wd * t).sin()))
    };
    let (dt, mut worst, mut worst_xy) = (1e-4, 0.0_f64, 0.0_f64);
    for i in 1..=20_000 {
        plant.step(dt).unwrap();
        let x = plant.sensors().master.x;
        worst = worst.max((x[2] - x0[2] - closed(i as f64 * dt)).abs());
        worst_xy = worst_xy.max((x - x0).fixed_rows::<2>(0).norm());
    }
    // The arm's own inertia (≲ 1e-6 kg·m² against Jφ = 0.05) perturbs the response by about
    // 2e-5 of its 0.08 rad amplitude (≈ 2e-6 rad); RK4 at ωn h = 1e-3 adds ≈ 1e-12. 1e-5 rad
    // leaves a margin of 5 and fails for a missing or doubled Jφ (errors of order 0.08 rad).
    assert!(worst < 1e-5, "φ vs closed form: {worst:e} rad");
    // Only φ is pushed and the task-space inertia is diagonal: x, y stay at rest up to the
    // arm's own coupling terms (same ≈ 1e-6 relative scale).
    assert!(worst_xy < 1e-6, "x, y moved {worst_xy:e} m");
}

#[test]
fn rotational_inertia_adds_cmf_jh_to_the_loop_inertia() {
    // E = [[M̂xm⁻¹ Mxm + Cmf Ih, −I + Cmf Ie], [−I + Csf Ih, M̂xs⁻¹ Mxs + Csf Ie]] with
    // Ih = diag(mh, mh, Jh): Jh = 0.3 adds Cmf Jh = 0.3 at (φm, φm) and Csf Jh = 0.3 at
    // (φs, φm) (Cmf = Csf = 1 in the file) and nothing else.
    let with = |jh: f64| {
        let r = format!("rotation = {{ inertia = {jh}, damping = 0.5, stiffness = 5.0 }}");
        let from = "rotation = { damping = 0.5, stiffness = 5.0 }";
        scenario(&[(from, &r)]).initial_loop_inertia().unwrap()
    };
    let (e0, e1) = (with(0.0), with(0.3));
    let d = &e1 - &e0;
    for i in 0..6 {
        for j in 0..6 {
            let expect = if j == 2 && (i == 2 || i == 5) {
                0.3
            } else {
                0.0
            };
            // One addition to O(1) entries: a few ulp.
            assert!(
                (d[(i, j)] - expect).abs() < 1e-14,
                "E[{i},{j}] moved {}",
                d[(i, j)]
            );
        }
    }
    // And it moves E's smallest real part away from zero for the file's nominal errors.
    assert!(loop_inertia_margin(&e1) > loop_inertia_margin(&e0));
}

#[test]
fn scenario_rotation_inertia_is_optional_and_checked() {
    // Omitted: 0 (every earlier file loads unchanged); given: read into the hand.
    let from = "rotation = { damping = 0.5, stiffness = 5.0 }";
    assert_eq!(scenario(&[]).plant.hand.rotation.inertia, 0.0);
    let s = scenario(&[(
        from,
        "rotation = { inertia = 0.02, damping = 0.5, stiffness = 5.0 }",
    )]);
    assert_eq!(s.plant.hand.attached().rotational, 0.02);
    // A negative inertia is an error naming the key.
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../scenarios/three-link.toml");
    let text = std::fs::read_to_string(path).unwrap().replace(
        from,
        "rotation = { inertia = -1.0, damping = 0.5, stiffness = 5.0 }",
    );
    let e = Scenario::<3, ThreeLink>::parse(&text).unwrap_err();
    assert!(e.contains("hand.rotation") && e.contains("inertia"), "{e}");
}
