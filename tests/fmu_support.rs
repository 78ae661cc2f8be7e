//! Shared helpers of the FMU tests: the packaged FMU built from the current sources, a ready
//! instance, input trajectories, value references by name.
#![allow(dead_code)] // each test binary uses a subset

use fmi2_import::{Fmu, Instance, InstanceOptions};
use std::path::PathBuf;
use std::sync::OnceLock;

/// Packages every FMU from the current sources (`cargo xtask package`, release; a no-op
/// rebuild when nothing changed), once per test binary, so that no test ever loads a stale
/// binary; returns the path of `dob_teleop.fmu`. A failure names the command.
pub fn packaged() -> &'static PathBuf {
    static PATH: OnceLock<PathBuf> = OnceLock::new();
    PATH.get_or_init(|| {
        let workspace = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
        let cargo = std::env::var_os("CARGO").unwrap_or_else(|| "cargo".into());
        let mut cmd = std::process::Command::new(cargo);
        cmd.current_dir(&workspace).args([
            "run",
            "--quiet",
            "--release",
            "-p",
            "xtask",
            "--",
            "package",
        ]);
        let out = cmd
            .output()
            .unwrap_or_else(|e| panic!("could not start {cmd:?}: {e}"));
        assert!(
            out.status.success(),
            "{cmd:?} failed ({}):\n{}",
            out.status,
            String::from_utf8_lossy(&out.stderr)
        );
        let path = teleop_system::default_fmu_path();
        assert!(path.is_file(), "{cmd:?} did not write {}", path.display());
        path
    })
}

/// The packaged FMU, built from the current sources and opened once per test binary.
pub fn fmu() -> &'static Fmu {
    static FMU: OnceLock<Fmu> = OnceLock::new();
    FMU.get_or_init(|| {
        let path = packaged();
        Fmu::open(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
    })
}

/// The value reference of `name`.
pub fn vr(name: &str) -> u32 {
    fmu().vr(name).unwrap()
}

/// Value references of several names.
pub fn vrs(names: &[String]) -> Vec<u32> {
    names.iter().map(|n| vr(n)).collect()
}

/// Every input name, in the order of `teleop_system::controller::input_names`.
pub fn inputs() -> Vec<String> {
    teleop_system::controller::input_names()
}

/// Every output name (all nine signals, both components).
pub fn outputs() -> Vec<String> {
    let mut out = Vec::new();
    for s in [
        "master.f",
        "master.tau",
        "master.dHat",
        "slave.f",
        "slave.tau",
        "slave.dHat",
        "error.dx",
        "error.dxd",
        "error.df",
    ] {
        for i in 1..=2 {
            out.push(format!("{s}[{i}]"));
        }
    }
    out
}

/// A new instance in `instantiated`.
pub fn instance(name: &str) -> Instance {
    fmu().instantiate(&InstanceOptions::new(name)).unwrap()
}

/// A new instance through initialization with the start values (`stepComplete` at t = 0),
/// after `params` (name, value) were set in initialization mode.
pub fn ready(name: &str, params: &[(&str, f64)]) -> Instance {
    let mut i = instance(name);
    i.setup_experiment(0.0, None).unwrap();
    i.enter_initialization_mode().unwrap();
    for (n, v) in params {
        i.set_real(&[vr(n)], &[*v]).unwrap();
    }
    i.exit_initialization_mode().unwrap();
    i
}

/// A smooth input vector at time `t` (seed `k` varies the phases), in [`inputs`] order:
/// poses near the paper's initial poses (far from the singularities), moderate rates,
/// accelerations and forces.
pub fn input_at(t: f64, k: f64) -> [f64; 24] {
    let mut u = [0.0; 24];
    let base = [0.52, 2.36, 0.0, 1.57]; // master q, slave q (rad)
    for side in 0..2 {
        let o = 12 * side;
        for i in 0..2 {
            let w = 1.0 + 0.3 * i as f64 + 0.2 * side as f64 + 0.1 * k;
            u[o + i] = base[2 * side + i] + 0.2 * (w * t).sin(); // q
            u[o + 2 + i] = 0.2 * w * (w * t).cos(); // qd
            u[o + 4 + i] = 0.4 + 0.1 * (w * t + 0.3).sin(); // x
            u[o + 6 + i] = 0.1 * w * (w * t + 0.3).cos(); // xd
            u[o + 8 + i] = -0.1 * w * w * (w * t + 0.3).sin(); // xdd
            u[o + 10 + i] = 5.0 * (0.7 * w * t + k).cos(); // fh / fe
        }
    }
    u
}

/// Asserts that the instance's directional derivatives of every output `outs` with respect to
/// every input `ins` (names `out_names`, `in_names`, for messages) equal central differences
/// at the inputs `u`, which `set` applies and `read` reads back the outputs of; `u` is left
/// applied. `label` starts each message.
#[allow(clippy::too_many_arguments)]
pub fn assert_directional_derivatives_are_central_differences(
    i: &mut Instance,
    ins: &[u32],
    outs: &[u32],
    in_names: &[String],
    out_names: &[String],
    u: &[f64],
    set: impl Fn(&mut Instance, &[f64]),
    read: impl Fn(&mut Instance) -> Vec<f64>,
    label: &str,
) {
    set(i, u);
    let y0 = read(i);
    let scale = y0.iter().fold(1.0f64, |a, v| a.max(v.abs()));
    for (j, &known) in ins.iter().enumerate() {
        let mut dd = vec![0.0; outs.len()];
        i.get_directional_derivative(outs, &[known], &[1.0], &mut dd)
            .unwrap();
        // Central difference with δ = 1e-5·max(1, |u|): truncation δ² |y'''| / 6 ≈ 1e-11
        // relative, round-off ε |y| / δ ≈ 2e-11·|y|max.
        let delta = 1e-5 * u[j].abs().max(1.0);
        let mut up = u.to_vec();
        up[j] += delta;
        set(i, &up);
        let yp = read(i);
        let mut dn = u.to_vec();
        dn[j] -= delta;
        set(i, &dn);
        let ym = read(i);
        set(i, u);
        for r in 0..outs.len() {
            let fd = (yp[r] - ym[r]) / (2.0 * delta);
            // Relative 1e-6, with an absolute floor of 1e3 times the round-off of the
            // difference quotient (entries that are exactly zero).
            let floor = 1e3 * f64::EPSILON * scale / delta;
            assert!(
                (dd[r] - fd).abs() <= 1e-6 * fd.abs().max(dd[r].abs()) + floor,
                "{label}: d {} / d {}: directional {} vs central {fd}",
                out_names[r],
                in_names[j],
                dd[r]
            );
        }
    }
}
