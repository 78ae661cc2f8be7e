//! The native controller's real-time step path allocates nothing on the heap (the FMUs' step
//! paths through the C ABI: `tests/fmu_c_abi.rs`).
//!
//! A counting global allocator (`support/counting.rs`) wraps the system allocator and counts,
//! per thread, every allocation; the count of the test's thread must not move across thousands of controller
//! steps (evaluate the laws, advance the observers, with filters on and off and with a varying
//! step size). Per-thread counting keeps the test harness's own threads out of the figure.

#[path = "support/counting.rs"]
mod counting;

use counting::allocations;
use nalgebra::Vector2;
use teleop_core::{
    ControllerConfig, ControllerState, DobController, FilterCutoffs, FilterForm, Gains,
    Measurement, Switches, TwoLinkArm, TwoLinkParams,
};

fn arm(m1: f64, m2: f64, l1: f64, l2: f64) -> TwoLinkArm {
    TwoLinkArm::new(TwoLinkParams { m1, m2, l1, l2 }, 9.81)
}

#[test]
fn the_counter_sees_allocations() {
    let before = allocations();
    let v = std::hint::black_box(vec![1u8; 16]);
    assert!(allocations() > before && v.len() == 16);
}

#[test]
fn native_controller_step_does_not_allocate() {
    for filters in [
        FilterCutoffs::default(),
        FilterCutoffs {
            acceleration_hz: Some(20.0),
            force_hz: Some(30.0),
            form: FilterForm::ZohState,
        },
        FilterCutoffs {
            acceleration_hz: Some(20.0),
            force_hz: Some(30.0),
            form: FilterForm::Digital { period: 1e-3 },
        },
    ] {
        let c = DobController::new(ControllerConfig {
            master: arm(2.82, 2.36, 0.62, 0.56),
            slave: arm(1.16, 1.29, 0.38, 0.52),
            gains: Gains::paper(),
            switches: Switches::default(),
            filters,
        })
        .unwrap();
        let mut m = Measurement::zeros();
        let mut s = Measurement::zeros();
        let mut st = ControllerState::initial(&m, &s);
        let before = allocations();
        let mut checksum = 0.0;
        for k in 0..5000 {
            let t = k as f64 * 1e-3;
            m.q = Vector2::new(0.5 + 0.1 * t.sin(), 2.3 + 0.05 * t.cos());
            m.xdd = Vector2::new(t.cos(), -t.sin());
            m.force = Vector2::new(-10.0 * t.sin(), 3.0);
            s.q = Vector2::new(0.1 * t.cos(), 1.5 + 0.1 * t.sin());
            s.x = Vector2::new(0.5, 0.5 + 0.01 * t);
            let ev = c.evaluate(&st, &m, &s).unwrap();
            let feed = c.feedthrough(&ev);
            // Variable step sizes, 0.5 ms to 1.5 ms (the digital filters take their period).
            let h = match filters.form {
                FilterForm::ZohState => 1e-3 * (1.0 + 0.5 * (k as f64 * 0.37).sin()),
                FilterForm::Digital { period } => period,
            };
            st = c.advance(&st, &m, &s, &ev, h).unwrap();
            checksum += ev.output.fm[0] + feed.fm_fh[(0, 0)] + st.dhat_m[1];
        }
        let after = allocations();
        // Keeps the work from being optimised away.
        std::hint::black_box(checksum);
        assert_eq!(after - before, 0, "heap allocations on the step path");
    }
}
