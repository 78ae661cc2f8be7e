//! The controller FMU models through the C ABI, generic over the arm family: the real-time
//! step path (`fmi2SetReal` of all 12 N inputs, `fmi2DoStep`, `fmi2GetReal` of all 9 N
//! outputs) and every other accessor (Boolean, Integer, the directional derivatives a master
//! uses at each communication point, the status inquiry) perform no heap allocation.

use crate::counting::allocations;
use crate::instance::{CInstance, vr};
use controller_fmu::binding::{InputSignal, OutputSignal, Side};
use controller_fmu::table::{input_vr_of, output_vr_of};
use controller_fmu::{ControllerFamily, DobModel};
use fmi2_export::sys::*;

/// 1000 steps with every accessor, from the start values (a valid pose) perturbed a little
/// at each step.
pub fn the_step_path_and_every_accessor_allocate_nothing<const N: usize, F: ControllerFamily<N>>() {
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
    let vr = vr::<DobModel<N, F>>;
    let booleans = [vr("observer.enabled"), vr("accelerationTerms")];
    let knowns = [
        vr(&format!("master.xdd[{N}]")),
        vr("slave.fe[2]"),
        vr(&format!("master.q[{N}]")),
    ];
    let (mut u, mut y, mut dy) = (
        vec![0.0; inputs.len()],
        vec![0.0; outputs.len()],
        vec![0.0; outputs.len()],
    );
    let mut b = [0; 2];
    let (mut t, mut t_reached) = (0.0, 0.0);
    let c = CInstance::<DobModel<N, F>>::initialized(&[]);
    assert_eq!(c.get_real(&inputs, &mut u), fmi2OK);
    let base = u.clone();
    let before = allocations();
    for step in 0..1000 {
        for (k, (v, b0)) in u.iter_mut().zip(&base).enumerate() {
            *v = b0 + 1e-3 * ((step * 7 + k) as f64).sin();
        }
        assert_eq!(c.set_real(&inputs, &u), fmi2OK);
        assert_eq!(c.do_step(t, 1e-3), fmi2OK);
        t += 1e-3;
        assert_eq!(c.get_real(&outputs, &mut y), fmi2OK);
        assert_eq!(c.get_boolean(&booleans, &mut b), fmi2OK);
        assert_eq!(c.set_boolean(&booleans, &b), fmi2OK);
        assert_eq!(c.get_integer(&[], &mut []), fmi2OK);
        assert_eq!(c.set_integer(&[], &[]), fmi2OK);
        assert_eq!(
            c.directional_derivative(&outputs, &knowns, &[1.0, -0.5, 0.25], &mut dy),
            fmi2OK
        );
        assert_eq!(
            c.real_status(fmi2LastSuccessfulTime, &mut t_reached),
            fmi2OK
        );
    }
    let during = allocations() - before;
    // The counter works: an error path (an unknown value reference) allocates its message.
    let probe = allocations();
    assert_eq!(c.get_real(&[9999], &mut y[..1]), fmi2Error);
    assert!(allocations() > probe);
    assert_eq!(during, 0, "allocations in 1000 steps with every accessor");
    assert_eq!(b, [fmi2True, fmi2True]);
    // The last status inquiry read the time the FMU reached: the master's own sum of steps.
    assert_eq!(t_reached, t);
}
