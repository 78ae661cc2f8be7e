// The controller FMUs' real-time step path through the C ABI (`fmi2SetReal` of all 12 N
// inputs, `fmi2DoStep`, `fmi2GetReal` of all 9 N outputs) and every other accessor (Boolean,
// Integer, the directional derivatives a master uses at each communication point, the status
// inquiry) perform no heap allocation. Included by `fmus/dob_teleop/tests/` and
// `fmus/dob_teleop_3link/tests/step_path_allocations.rs` with the FMU crate's `fmi2…`
// functions in scope, `Family` its arm family and `N` its number of joints.

use controller_fmu::ArmFamily;
use controller_fmu::binding::{InputSignal, OutputSignal, Side};
use controller_fmu::table::{input_vr_of, output_vr_of};
use fmi2_sys::*;
use std::ffi::CString;

include!("counting_allocator.rs");

fn vr(name: &str) -> u32 {
    <Family as ArmFamily<N>>::table()
        .by_name(name)
        .unwrap()
        .value_reference
}

#[test]
fn the_step_path_and_every_accessor_allocate_nothing() {
    let sink = fmi2_import::logging::LogSink::new();
    let functions = fmi2CallbackFunctions {
        logger: fmi2_import::logging::logger(),
        allocateMemory: None,
        freeMemory: None,
        stepFinished: None,
        componentEnvironment: sink.environment(),
    };
    let guid = CString::new(<Family as ArmFamily<N>>::table().description.guid()).unwrap();
    let inputs: Vec<u32> = Side::ALL
        .iter()
        .flat_map(|&side| {
            InputSignal::ALL
                .iter()
                .flat_map(move |&s| (0..N).map(move |k| input_vr_of(N, side, s, k)))
        })
        .collect();
    let outputs: Vec<u32> = OutputSignal::ALL
        .iter()
        .flat_map(|&s| (0..N).map(move |k| output_vr_of(N, s, k)))
        .collect();
    // 2 sides × 6 input signals and 9 output signals, N components each (the table layout).
    assert_eq!((inputs.len(), outputs.len()), (12 * N, 9 * N));
    let booleans = [vr("observer.enabled"), vr("accelerationTerms")];
    let knowns = [
        vr(&format!("master.xdd[{N}]")),
        vr("slave.fe[2]"),
        vr(&format!("master.q[{N}]")),
    ];
    let mut u = vec![0.0; inputs.len()];
    let mut y = vec![0.0; outputs.len()];
    let mut dy = vec![0.0; outputs.len()];
    let mut b = [0; 2];
    let mut n: [fmi2Integer; 0] = [];
    let mut t_reached = 0.0;
    let mut t = 0.0;
    // SAFETY: valid strings and callbacks; arrays of the stated lengths; one thread.
    unsafe {
        let c = fmi2Instantiate(
            c"alloc".as_ptr(),
            fmi2CoSimulation,
            guid.as_ptr(),
            std::ptr::null(),
            &functions,
            fmi2False,
            fmi2False,
        );
        assert!(!c.is_null());
        assert_eq!(fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0), fmi2OK);
        assert_eq!(fmi2EnterInitializationMode(c), fmi2OK);
        assert_eq!(fmi2ExitInitializationMode(c), fmi2OK);
        // Start from the start values (a valid pose) and perturb them a little each step.
        assert_eq!(
            fmi2GetReal(c, inputs.as_ptr(), inputs.len(), u.as_mut_ptr()),
            fmi2OK
        );
        let base = u.clone();
        let before = allocations();
        for step in 0..1000 {
            for (k, (v, b0)) in u.iter_mut().zip(&base).enumerate() {
                *v = b0 + 1e-3 * ((step * 7 + k) as f64).sin();
            }
            assert_eq!(
                fmi2SetReal(c, inputs.as_ptr(), inputs.len(), u.as_ptr()),
                fmi2OK
            );
            assert_eq!(fmi2DoStep(c, t, 1e-3, fmi2True), fmi2OK);
            t += 1e-3;
            assert_eq!(
                fmi2GetReal(c, outputs.as_ptr(), outputs.len(), y.as_mut_ptr()),
                fmi2OK
            );
            assert_eq!(
                fmi2GetBoolean(c, booleans.as_ptr(), 2, b.as_mut_ptr()),
                fmi2OK
            );
            assert_eq!(fmi2SetBoolean(c, booleans.as_ptr(), 2, b.as_ptr()), fmi2OK);
            assert_eq!(
                fmi2GetInteger(c, booleans.as_ptr(), 0, n.as_mut_ptr()),
                fmi2OK
            );
            assert_eq!(fmi2SetInteger(c, booleans.as_ptr(), 0, n.as_ptr()), fmi2OK);
            assert_eq!(
                fmi2GetDirectionalDerivative(
                    c,
                    outputs.as_ptr(),
                    outputs.len(),
                    knowns.as_ptr(),
                    knowns.len(),
                    [1.0, -0.5, 0.25].as_ptr(),
                    dy.as_mut_ptr()
                ),
                fmi2OK
            );
            assert_eq!(
                fmi2GetRealStatus(c, fmi2LastSuccessfulTime, &mut t_reached),
                fmi2OK
            );
        }
        let during = allocations() - before;
        // The counter works: an error path (unknown value reference) allocates its message.
        let probe = allocations();
        assert_eq!(
            fmi2GetReal(c, [9999u32].as_ptr(), 1, y.as_mut_ptr()),
            fmi2Error
        );
        assert!(allocations() > probe);
        fmi2FreeInstance(c);
        assert_eq!(during, 0, "allocations in 1000 steps with every accessor");
    }
    assert_eq!(b, [fmi2True, fmi2True]);
    // The last status inquiry read the time the FMU reached: the master's own sum of steps.
    assert_eq!(t_reached, t);
    sink.unregister();
}
