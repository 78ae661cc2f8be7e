//! The linear stability of a three-link scenario's loop at its initial state: the eigenvalues
//! of the continuous loop (a finite-difference Jacobian of `evaluate_continuous`, plant and
//! controller states, filters in their continuous form) and the spectral radius of the
//! sampled controller's delayed loop gain (`loop_coupling`, README "Sampled controller:
//! stable region"). Issue 10's open problem: the three-link DOB loop with 20 Hz filters has
//! an unstable pair at ≈ 2.6 Hz already in continuous time, so the sampled runs diverge.
//!
//! ```sh
//! cargo run --release -p teleop-examples --example three_link_loop_modes -- scenarios/three-link.toml
//! ```

use teleop_sim::closed_loop::{
    Actuation, LoopState, coupled_initial_state, evaluate_continuous, loop_coupling,
};
use teleop_sim::scenario::ThreeLinkScenario;

/// Plant (2 × 3 joints × position, velocity) and controller states of the three-link loop.
const STATES: usize = 30;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let path = std::env::args()
        .nth(1)
        .ok_or("usage: three_link_loop_modes SCENARIO.toml (a three-link scenario)")?;
    let s = ThreeLinkScenario::load(std::path::Path::new(&path))?;
    // The continuous loop has the continuous filter only; the delayed gain below is the
    // sampled controller's, in the file's filter form.
    let mut continuous = s.controller;
    continuous.filters.form = teleop_core::FilterForm::ZohState;
    let c = teleop_core::DobController::new(continuous)?;
    let sampled = teleop_core::DobController::new(s.controller)?;
    let plant = s.analytic_plant()?;
    let act = Actuation::Cartesian;

    // Continuous loop: J = ∂(rate)/∂(state), forward differences with a relative step of
    // 1e-6 (about √ε of the states' scale: truncation and round-off both ≈ 1e-6 relative).
    let y0 = LoopState {
        joints: plant.joint_states(),
        ctrl: coupled_initial_state(&plant, &c, act)?,
    };
    let v0 = y0.to_vector::<STATES>();
    let rate = |v: &nalgebra::SVector<f64, STATES>| {
        evaluate_continuous(&plant, &c, act, &LoopState::from_vector(v), 0.0)
            .map(|e| e.rate.to_vector::<STATES>())
    };
    let r0 = rate(&v0)?;
    let mut j = nalgebra::SMatrix::<f64, STATES, STATES>::zeros();
    for k in 0..STATES {
        let e = 1e-6 * (1.0 + v0[k].abs());
        let mut v = v0;
        v[k] += e;
        j.set_column(k, &((rate(&v)? - r0) / e));
    }
    let mut ev: Vec<_> = j.complex_eigenvalues().iter().copied().collect();
    ev.sort_by(|a, b| b.re.total_cmp(&a.re));
    println!("{path}: continuous loop at t = 0 (1/s; Hz = im / 2π)");
    for z in ev.iter().take(6) {
        println!("  {:>12.4} {:+12.4}i", z.re, z.im);
    }
    let fastest = ev.iter().map(|z| z.norm()).fold(0.0, f64::max);
    println!("  fastest |λ| = {fastest:.3e} 1/s (stiff friction sets it)");

    // Sampled controller: the delayed acceleration/force loop gain over one held period.
    let joints = plant.joint_states();
    let resp = plant.responses(&joints, 0.0)?;
    let s0 = plant.sensors_at_zero_acceleration(&joints, &resp, 0.0);
    let (m0, sl0) = (s0.master.measurement(), s0.slave.measurement());
    let ev0 = sampled.evaluate(&teleop_core::ControllerState::initial(&m0, &sl0), &m0, &sl0)?;
    let g = loop_coupling::<3, 6, _, _>(&plant, &sampled, act, &resp, &ev0).gain;
    let rho = g
        .complex_eigenvalues()
        .iter()
        .map(|z| z.norm())
        .fold(0.0, f64::max);
    println!("  delayed loop gain: spectral radius {rho:.4} (> 1: the sampled loop diverges)");
    Ok(())
}
