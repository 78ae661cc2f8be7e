//! The three-link loop through the packaged three-link controller FMU (`dob_teleop_3link`,
//! value references read from its model description by name) with native three-link
//! analytic sites, in the co-simulation master (`teleop_system::system::run_parts::<3, _>`): bit for
//! bit the native `DobController<3, PlanarArm<3>, PlanarArm<3>>` in the sampled coupling, and
//! the exact coupling's loop solved from the FMU's directional derivatives.
//!
//! The arms are those of `simulation/tests/three_link_sampled.rs` (rods of the paper's kind with
//! nominal errors, acceleration terms off: stable in continuous and sampled mode).

#[path = "fmu_support.rs"]
mod support;

use teleop_core::{
    ControllerConfig, DobController, FilterCutoffs, FilterForm, PlanarArm, Switches,
};
use teleop_sim::analytic_site::AnalyticSite;
use teleop_sim::closed_loop::{Actuation, Trajectory};
use teleop_sim::cosim::{CosimRun, Coupling};
use teleop_sim::family::ThreeLink;
use teleop_sim::integrator::Integrator;
use teleop_sim::plant::Side;
use teleop_sim::site::SiteSpec;
use teleop_system::controller::planar_parameters;
use teleop_system::system::{ControllerPart, Parts, SitePart, SystemGrid, run_parts};

#[path = "../simulation/tests/support/three_link_arms.rs"]
mod arms;
use arms::{default_plant as plant, gains3, nominal};

fn config() -> ControllerConfig<3, PlanarArm<3>, PlanarArm<3>> {
    let n = nominal();
    ControllerConfig {
        master: n.master,
        slave: n.slave,
        gains: gains3(),
        switches: Switches {
            observer: true,
            acceleration_terms: false,
        },
        filters: FilterCutoffs {
            acceleration_hz: Some(20.0),
            force_hz: Some(20.0),
            form: FilterForm::ZohState,
        },
    }
}

fn site(side: Side) -> SitePart<'static, 3> {
    SitePart::native(
        AnalyticSite::new(&SiteSpec::of(&plant(), side), Integrator::Rk4, 1e-4).unwrap(),
    )
}

const GRID: SystemGrid = SystemGrid {
    duration: 0.2,
    period: 1e-3,
    output_interval: 1e-3,
    actuation: Actuation::Cartesian,
    divergence_limit: 1e6,
};

/// The three-link system with the FMU controller (`fmu`) or the native one.
fn run(fmu: bool, coupling: Coupling, grid: &SystemGrid) -> CosimRun<3> {
    let path = support::packaged().with_file_name("dob_teleop_3link.fmu");
    let controller = if fmu {
        ControllerPart::Fmu {
            path: &path,
            parameters: planar_parameters(&config()).unwrap(),
            instance_name: "controller",
        }
    } else {
        ControllerPart::Native(DobController::new(config()).unwrap())
    };
    run_parts::<3, ThreeLink>(
        Parts {
            controller,
            master: site(Side::Master),
            slave: site(Side::Slave),
        },
        &nominal(),
        grid,
        coupling,
        &mut |_| {},
    )
    .unwrap()
}

fn bits(t: &Trajectory<3>) -> Vec<Vec<u64>> {
    t.samples
        .iter()
        .map(|s| s.values_iter().map(f64::to_bits).collect())
        .collect()
}

/// The FMU is the native controller's code behind the C ABI, with the same parameters
/// (`planar_parameters` of the same configuration): in the sampled coupling it sees the same
/// inputs at every point and must give the same bits, over 200 periods.
#[test]
fn fmu_controller_with_native_sites_is_the_native_controller_bit_for_bit() {
    let native = run(false, Coupling::Sampled, &GRID);
    let fmu = run(true, Coupling::Sampled, &GRID);
    assert_eq!(native.trajectory.samples.len(), 201);
    assert_eq!(bits(&native.trajectory), bits(&fmu.trajectory));
    // The loop does something: the slave's tip closes on the master's (Δx from 0.50 m in x).
    let (a, b) = (
        &native.trajectory.samples[0],
        native.trajectory.samples.last().unwrap(),
    );
    assert!(
        b.dx[0].abs() < 0.9 * a.dx[0].abs(),
        "{:?} → {:?}",
        a.dx,
        b.dx
    );
}

/// The exact coupling through the FMU: the `6 × 6` loop is solved from the FMU's directional
/// derivatives (`fmi2GetDirectionalDerivative`, one unit seed per measured acceleration or
/// force) and the sites' feedthrough; the commands at the solution equal the affine
/// prediction to round-off (entries of order 1–100 N: 1e-9), and the run is the native
/// controller's exact coupling (its feedthrough from the same blocks, computed in process) to
/// round-off amplified over 200 periods of a contracting loop: 1e-9 m and N.
#[test]
fn exact_coupling_through_the_fmu_solves_the_loop() {
    let native = run(false, Coupling::Exact, &GRID);
    let fmu = run(true, Coupling::Exact, &GRID);
    eprintln!(
        "loop residuals: native {:e}, FMU {:e}",
        native.max_loop_residual, fmu.max_loop_residual
    );
    assert!(fmu.max_loop_residual < 1e-9, "{:e}", fmu.max_loop_residual);
    assert!(native.max_loop_residual < 1e-9);
    let d = native
        .trajectory
        .samples
        .iter()
        .zip(&fmu.trajectory.samples)
        .map(|(p, q)| {
            (p.slave.x - q.slave.x)
                .amax()
                .max((p.master.f - q.master.f).amax())
        })
        .fold(0.0, f64::max);
    assert!(d < 1e-9, "exact coupling, native vs FMU: {d:e}");
    // The exact coupling is not the sampled one (no period of delay in the loop).
    let sampled = run(true, Coupling::Sampled, &GRID);
    let (e, s) = (
        fmu.trajectory.samples.last().unwrap(),
        sampled.trajectory.samples.last().unwrap(),
    );
    assert!((e.slave.x - s.slave.x).amax() > 1e-6);
}

/// The two-link FMU is refused for three links, naming the variable that gives it away: the
/// value references are read by name, and a two-link FMU has no `master.q[3]`.
#[test]
fn an_fmu_of_another_joint_count_is_refused_by_name() {
    let two = fmi2_import::Fmu::open(support::packaged()).unwrap();
    let err = teleop_system::FmuController::<3>::with_parameters(two, &Default::default(), "x")
        .unwrap_err()
        .to_string();
    assert!(err.contains("master.q[3]"), "{err}");
    let three =
        fmi2_import::Fmu::open(support::packaged().with_file_name("dob_teleop_3link.fmu")).unwrap();
    let err = teleop_system::FmuController::<2>::with_parameters(three, &Default::default(), "x")
        .unwrap_err()
        .to_string();
    assert!(err.contains("master.q[3]"), "{err}");
}
