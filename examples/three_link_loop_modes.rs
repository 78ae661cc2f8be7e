//! The linear stability of a three-link scenario's loop at its initial state:
//!
//! - the smallest real part of the loop inertia `E` (`scenario::loop_inertia`);
//! - the eigenvalues of the continuous loop (a finite-difference Jacobian of
//!   `evaluate_continuous`, plant and controller states with the filters in their continuous
//!   form);
//! - the spectral radius of the sampled loop's one-period map on the analytic plant: a
//!   finite difference of one controller period of the sampled state update (read the
//!   sensors under the held command, evaluate and advance the controller, hold its new
//!   command over the plant's substeps), with the held command part of the state. Above one,
//!   the sampled run grows; `ln ρ / h` is the equivalent continuous rate;
//! - the spectral radius of the delayed loop gain (`loop_coupling`,
//!   docs/src/theory/sampled-stability.md), the unfiltered sampled loop's algebraic part.
//!
//! `--at=T` linearises the sampled map at the state its own iteration reaches at `T` (s).
//! Arguments after the file are overrides `KEY=VALUE` of the file's TOML (dotted keys, the
//! value in TOML syntax), so a scan is a shell loop:
//!
//! ```sh
//! cargo run -p teleop-examples --example three_link_loop_modes -- scenarios/three-link.toml \
//!     hand.rotation.inertia=0.05 'controller.filters.acceleration_hz=20.0'
//! ```

use nalgebra::{DMatrix, SMatrix, SVector};
use teleop_sim::closed_loop::{
    Actuation, LoopState, coupled_initial_state, evaluate_continuous, loop_coupling,
};
use teleop_sim::family::ThreeLink;
use teleop_sim::plant::{Command, Commands, Plant};
use teleop_sim::scenario::{Scenario, loop_inertia_margin};

/// Plant (2 × 3 joints × position, velocity) and controller states of the three-link loop.
const STATES: usize = 30;
/// [`STATES`] plus the held Cartesian commands `fm`, `fs` of the sampled loop.
const SAMPLED: usize = STATES + 6;

/// Sets `key` (dotted) of `doc` to `value` (TOML syntax), creating tables on the way.
fn set(doc: &mut toml::Table, key: &str, value: &str) -> Result<(), String> {
    let parsed: toml::Table =
        toml::from_str(&format!("v = {value}")).map_err(|e| format!("{key}: {e}"))?;
    let mut parts: Vec<&str> = key.split('.').collect();
    let last = parts.pop().ok_or("empty key")?;
    let mut t = doc;
    for p in parts {
        t = t
            .entry(p)
            .or_insert_with(|| toml::Value::Table(toml::Table::new()))
            .as_table_mut()
            .ok_or_else(|| format!("{key}: {p} is not a table"))?;
    }
    t.insert(last.into(), parsed["v"].clone());
    Ok(())
}

/// A matrix's eigenvalues, or NaN when the Schur iteration does not converge (nalgebra's
/// `complex_eigenvalues` can loop forever on some structured matrices; 1e-12 is far below
/// the finite differences' 1e-6 relative error).
fn eigenvalues(m: DMatrix<f64>) -> Vec<nalgebra::Complex<f64>> {
    let n = m.nrows();
    match nalgebra::linalg::Schur::try_new(m, 1e-12, 1_000_000) {
        Some(s) => s.complex_eigenvalues().iter().copied().collect(),
        None => vec![nalgebra::Complex::new(f64::NAN, f64::NAN); n],
    }
}

/// The largest modulus among a matrix's eigenvalues; where the Schur iteration fails, the
/// growth of `m^k v` over 20,000 powers (its `k`-th root tends to the spectral radius; the
/// error of its logarithm is about ln(condition)/k).
fn radius(m: DMatrix<f64>) -> f64 {
    let ev = eigenvalues(m.clone());
    if ev.iter().all(|z| z.re.is_finite()) {
        return ev.iter().map(|z| z.norm()).fold(0.0, f64::max);
    }
    let mut v = DMatrix::<f64>::from_element(m.nrows(), 1, 1.0);
    let mut log = 0.0;
    let k = 20_000;
    for _ in 0..k {
        v = &m * v;
        let n = v.norm();
        log += n.ln();
        v /= n;
    }
    (log / k as f64).exp()
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let path = args.next().ok_or(
        "usage: three_link_loop_modes SCENARIO.toml [KEY=VALUE …] (a three-link scenario)",
    )?;
    let mut doc: toml::Table = toml::from_str(&std::fs::read_to_string(&path)?)?;
    // `--at=T`: linearise the sampled map at the state its own iteration reaches at T (s).
    let mut at = 0.0;
    let mut overrides: Vec<String> = Vec::new();
    for a in args {
        match a.strip_prefix("--at=") {
            Some(t) => at = t.parse()?,
            None => overrides.push(a),
        }
    }
    for o in &overrides {
        let (k, v) = o.split_once('=').ok_or(format!("{o}: not KEY=VALUE"))?;
        set(&mut doc, k, v)?;
    }
    let s = Scenario::<3, ThreeLink>::parse(&toml::to_string(&doc)?)?;
    println!("{path} {}", overrides.join(" "));
    let margin = loop_inertia_margin(&s.initial_loop_inertia()?);
    println!("  loop inertia E: smallest real part {margin:.4}");

    // The continuous loop has the continuous filter only; the sampled map below uses the
    // file's filter form.
    let mut continuous = s.controller;
    continuous.filters.form = teleop_core::FilterForm::ZohState;
    let c = teleop_core::DobController::new(continuous)?;
    let sampled = teleop_core::DobController::new(s.controller)?;
    let mut plant = s.analytic_plant()?;
    let act = Actuation::Cartesian;

    // Continuous loop: J = ∂(rate)/∂(state), forward differences with a relative step of
    // 1e-6 (about √ε of the states' scale: truncation and round-off both ≈ 1e-6 relative).
    let y0 = LoopState {
        joints: plant.joint_states(),
        ctrl: coupled_initial_state(&plant, &c, act)?,
    };
    let v0 = y0.to_vector::<STATES>();
    let rate = |v: &SVector<f64, STATES>| {
        evaluate_continuous(&plant, &c, act, &LoopState::from_vector(v), 0.0)
            .map(|e| e.rate.to_vector::<STATES>())
    };
    let r0 = rate(&v0)?;
    let mut j = SMatrix::<f64, STATES, STATES>::zeros();
    for k in 0..STATES {
        let e = 1e-6 * (1.0 + v0[k].abs());
        let mut v = v0;
        v[k] += e;
        j.set_column(k, &((rate(&v)? - r0) / e));
    }
    let mut ev = eigenvalues(DMatrix::from_iterator(STATES, STATES, j.iter().copied()));
    ev.sort_by(|a, b| b.re.total_cmp(&a.re));
    println!("  continuous loop at t = 0 (1/s; Hz = im / 2π), largest real parts:");
    for z in ev.iter().take(4) {
        println!("    {:>12.4} {:+12.4}i", z.re, z.im);
    }
    let fastest = ev.iter().map(|z| z.norm()).fold(0.0, f64::max);
    println!("    fastest |λ| = {fastest:.3e} 1/s (stiff friction sets it)");

    // Sampled loop: one controller period as a map of (joints, controller state, held
    // command), from the rest state with the controller started on the zero-command reading.
    let grid = s.settings.sampled_grid()?;
    let h = s.settings.controller_period;
    let dt = h / grid.substeps as f64;
    let joints0 = plant.joint_states();
    let s0 = plant.sensors();
    let ctrl0 =
        teleop_core::ControllerState::initial(&s0.master.measurement(), &s0.slave.measurement());
    let z0v = LoopState {
        joints: joints0,
        ctrl: ctrl0,
    }
    .to_vector::<STATES>();
    let z0 = SVector::<f64, SAMPLED>::from_fn(|i, _| if i < STATES { z0v[i] } else { 0.0 });
    let mut period = |z: &SVector<f64, SAMPLED>| -> Result<SVector<f64, SAMPLED>, String> {
        let y = LoopState::<3>::from_vector(&z.fixed_rows::<STATES>(0).into_owned());
        let u = |i: usize| teleop_core::Vector::<3>::from_fn(|r, _| z[STATES + 3 * i + r]);
        plant
            .set_joint_states(0.0, y.joints)
            .map_err(|e| e.to_string())?;
        plant.set_commands(&Commands {
            master: Command::CartesianForce(u(0)),
            slave: Command::CartesianForce(u(1)),
        });
        let sensors = plant.sensors();
        let (m, sl) = (sensors.master.measurement(), sensors.slave.measurement());
        let e = sampled
            .evaluate(&y.ctrl, &m, &sl)
            .map_err(|e| e.to_string())?;
        let ctrl = sampled
            .advance(&y.ctrl, &m, &sl, &e, h)
            .map_err(|e| e.to_string())?;
        plant.set_commands(&Commands {
            master: Command::CartesianForce(e.output.fm),
            slave: Command::CartesianForce(e.output.fs),
        });
        for _ in 0..grid.substeps {
            plant.step(dt).map_err(|e| e.to_string())?;
        }
        let next = LoopState {
            joints: plant.joint_states(),
            ctrl,
        }
        .to_vector::<STATES>();
        Ok(SVector::<f64, SAMPLED>::from_fn(|i, _| match i {
            i if i < STATES => next[i],
            i if i < STATES + 3 => e.output.fm[i - STATES],
            i => e.output.fs[i - STATES - 3],
        }))
    };
    let mut z0 = z0;
    for _ in 0..(at / h).round() as usize {
        z0 = period(&z0)?;
    }
    let f0 = period(&z0)?;
    let mut jm = DMatrix::<f64>::zeros(SAMPLED, SAMPLED);
    for k in 0..SAMPLED {
        // Same step rule as above; the map is smooth away from friction's stick switch.
        let e = 1e-6 * (1.0 + z0[k].abs());
        let mut z = z0;
        z[k] += e;
        jm.set_column(k, &((period(&z)? - f0) / e));
    }
    let rho_map = radius(jm.clone());
    // Where the dominant mode lives: 2,000 powers of the map from a uniform vector (the
    // other modes decay relative to it by (|μ₂|/ρ)^2000), its share per group of states.
    let mut v = DMatrix::<f64>::from_element(SAMPLED, 1, 1.0);
    for _ in 0..2000 {
        v = &jm * v;
        let n = v.norm();
        v /= n;
    }
    let groups = [
        "q_m", "q_s", "q̇_m", "q̇_s", "d̂m", "d̂s", "acc_m", "acc_s", "fh", "fe", "fm", "fs",
    ];
    let shares: Vec<String> = groups
        .iter()
        .enumerate()
        .map(|(g, name)| format!("{name} {:.2}", v.rows(3 * g, 3).norm()))
        .collect();
    println!(
        "  dominant mode of the map (norm per state group): {}",
        shares.join(", ")
    );
    let axis = |a: usize| (0..12).map(|g| v[3 * g + a].powi(2)).sum::<f64>().sqrt();
    println!(
        "  dominant mode per axis: x {:.2}, y {:.2}, φ {:.2}",
        axis(0),
        axis(1),
        axis(2)
    );
    println!(
        "  sampled one-period map ({h:e} s, {} plant substeps) at t = {at} s (max |q̇| {:.3} \
         rad/s): spectral radius {rho_map:.6} (rate ln ρ / h = {:.3} 1/s; > 1 grows)",
        grid.substeps,
        z0.rows(6, 6).amax(),
        rho_map.ln() / h
    );

    // The delayed loop gain over one held period (unfiltered algebraic part).
    plant.set_joint_states(0.0, joints0)?;
    let resp = plant.responses(&joints0, 0.0)?;
    let zs = plant.sensors_at_zero_acceleration(&joints0, &resp, 0.0);
    let (m0, sl0) = (zs.master.measurement(), zs.slave.measurement());
    let ev0 = sampled.evaluate(&teleop_core::ControllerState::initial(&m0, &sl0), &m0, &sl0)?;
    let g = loop_coupling::<3, 6, _, _>(&plant, &sampled, act, &resp, &ev0).gain;
    let rho = radius(DMatrix::from_iterator(6, 6, g.iter().copied()));
    println!("  delayed loop gain: spectral radius {rho:.4}");
    println!(
        "SUMMARY margin_E={margin:.4} cont_max_re={:.4} cont_im={:.3} map_rho={rho_map:.6} map_rate={:.3} gain_rho={rho:.4}",
        ev[0].re,
        ev[0].im.abs(),
        rho_map.ln() / h
    );
    Ok(())
}
