//! The site FMU models through the C ABI, generic over the model `M`, its number of joints
//! `N` and its native site `S` (analytic or rapier):
//! - bit for bit the native site over a recorded command sequence, for each case;
//! - allocations: fmi2SetReal, fmi2GetReal and the directional derivatives allocate nothing;
//!   fmi2DoStep nothing on the analytic backend, and on rapier only within rapier's pipeline
//!   (all of it returned within the step);
//! - on rapier: a restored FMU state gives a bit-identical future and serialization is
//!   refused, the directional derivatives are the affine response before the first step and
//!   zero after it, and an unsupported deserialization changes no state.

use crate::counting::{allocation_counts, allocations};
use crate::instance::{CInstance, description, vr, vrs_of};
use fmi2_export::Model;
use fmi2_export::sys::*;
use modeldesc::{Causality, Start};
use plant_fmu::Backend;
use teleop_sim::plant::Side;
use teleop_sim::site::{Site, SiteCommand};

/// One run of a site FMU: the parameters set at initialization, the native site they
/// define (built without the FMU's table) and the commands it is driven with.
pub struct Case<S> {
    /// What the case shows, for messages.
    pub what: &'static str,
    /// The parameters (by name) set in initialization mode.
    pub starts: Vec<(String, Start)>,
    /// The native site.
    pub native: S,
    /// The command of each period.
    pub command: fn(usize) -> Vec<f64>,
    /// Periods of 1 ms to run.
    pub steps: usize,
    /// Whether the run reaches a wall (a penetration at some step).
    pub reaches_wall: bool,
}

/// `(name, Real start)` pairs as starts.
pub fn reals(values: &[(&str, f64)]) -> Vec<(String, Start)> {
    values
        .iter()
        .map(|(n, v)| (n.to_string(), Start::Real(*v)))
        .collect()
}

/// A smooth sequence of the size the controller commands in the paper scenario, every input
/// non-zero: `f = (8 sin 3t, −5 + 2 cos 5t, 0.05 sin 4t)`, `tau = (0.5 sin 2t, −0.3 cos 7t,
/// 0.02 cos 3t)` (the third components, for three joints, a small torque on `φ` and on the
/// wrist, whose inertia is small).
pub fn smooth_command<const N: usize>(k: usize) -> Vec<f64> {
    let t = k as f64 * 1e-3;
    let f = [
        8.0 * (3.0 * t).sin(),
        -5.0 + 2.0 * (5.0 * t).cos(),
        0.05 * (4.0 * t).sin(),
    ];
    let tau = [
        0.5 * (2.0 * t).sin(),
        -0.3 * (7.0 * t).cos(),
        0.02 * (3.0 * t).cos(),
    ];
    f[..N].iter().chain(&tau[..N]).copied().collect()
}

/// A push of about 30 N along +x (a slave 0.1 m left of a wall meets it within ~0.3 s), every
/// input varying: `f[1] = 30 + 5 sin 3t`, `f[2] = −2 + 2 cos 5t`, the rest as
/// [`smooth_command`].
pub fn push_command<const N: usize>(k: usize) -> Vec<f64> {
    let t = k as f64 * 1e-3;
    let mut u = smooth_command::<N>(k);
    u[0] = 30.0 + 5.0 * (3.0 * t).sin();
    u[1] = -2.0 + 2.0 * (5.0 * t).cos();
    u
}

fn site_command<const N: usize>(u: &[f64]) -> SiteCommand<N> {
    SiteCommand {
        f: nalgebra::SVector::<f64, N>::from_fn(|i, _| u[i]),
        tau: nalgebra::SVector::<f64, N>::from_fn(|i, _| u[N + i]),
    }
}

/// The input names `f[1..N]`, `tau[1..N]` in the order of the command.
fn input_vrs<M: Model, const N: usize>() -> Vec<u32> {
    ["f", "tau"]
        .iter()
        .flat_map(|n| (1..=N).map(move |i| vr::<M>(&format!("{n}[{i}]"))))
        .collect()
}

/// The outputs the native site reports: `q, qd, x, xd, xdd` and the measured force, and on
/// the slave the contact force and penetration.
fn compared_outputs<const N: usize>(side: Side) -> Vec<String> {
    let force = match side {
        Side::Master => "fh",
        Side::Slave => "fe",
    };
    let mut vectors = vec!["q", "qd", "x", "xd", "xdd", force];
    if side == Side::Slave {
        vectors.push("contact.force");
    }
    let mut names: Vec<String> = vectors
        .iter()
        .flat_map(|n| (1..=N).map(move |i| format!("{n}[{i}]")))
        .collect();
    if side == Side::Slave {
        names.push("contact.penetration".into());
    }
    names
}

/// Sets the command of period `k`, steps 1 ms and returns the outputs `outputs`.
fn step<M: Model>(
    f: &CInstance<M>,
    k: usize,
    u: &[f64],
    inputs: &[u32],
    outputs: &[u32],
) -> Vec<f64> {
    let mut y = vec![0.0; outputs.len()];
    assert_eq!(f.set_real(inputs, u), fmi2OK, "{}", f.log());
    assert_eq!(f.do_step(k as f64 * 1e-3, 1e-3), fmi2OK, "{}", f.log());
    assert_eq!(f.get_real(outputs, &mut y), fmi2OK, "{}", f.log());
    y
}

/// Bit for bit the native site of each case over its command sequence.
pub fn equals_the_native_site<M: Model, const N: usize, S: Site<N>>(cases: Vec<Case<S>>) {
    for case in cases {
        let mut native = case.native;
        let side = native.side();
        let names = compared_outputs::<N>(side);
        let outputs: Vec<u32> = names.iter().map(|n| vr::<M>(n)).collect();
        let inputs = input_vrs::<M, N>();
        assert_eq!(
            inputs,
            vrs_of::<M>(Causality::Input),
            "every input is f or tau"
        );
        let f = CInstance::<M>::initialized(&case.starts);
        let q0 = native.sensors().q;
        let (mut moved, mut deepest, mut pushed) = (0.0f64, 0.0f64, 0.0f64);
        for k in 0..case.steps {
            let u = (case.command)(k);
            native.set_command(&site_command::<N>(&u));
            native.step(1e-3).unwrap();
            let y = step(&f, k, &u, &inputs, &outputs);
            let s = native.sensors();
            let contact = native.contact();
            let mut want: Vec<f64> = [s.q, s.qd, s.x, s.xd, s.xdd, s.force]
                .iter()
                .flat_map(|v| v.iter().copied().collect::<Vec<_>>())
                .collect();
            if side == Side::Slave {
                want.extend(contact.force.iter());
                want.push(contact.penetration);
            }
            assert_eq!(want.len(), y.len());
            for (j, w) in want.iter().enumerate() {
                assert_eq!(
                    y[j].to_bits(),
                    w.to_bits(),
                    "{}: {} at step {k}: {} vs {w}",
                    case.what,
                    names[j],
                    y[j]
                );
            }
            moved = moved.max((s.q - q0).norm());
            deepest = deepest.max(contact.penetration);
            if contact.penetration > 0.0 {
                pushed = pushed.max(contact.force.norm());
            }
        }
        assert!(
            moved > 1e-2,
            "{}: the commands move the arm ({moved} rad)",
            case.what
        );
        assert_eq!(
            deepest > 0.0,
            case.reaches_wall,
            "{}: the run reaches a wall iff it has one (deepest {deepest} m)",
            case.what
        );
        if case.reaches_wall {
            // The commands push with 5–35 N: the wall must push back with more than 5 N.
            assert!(
                pushed > 5.0,
                "{}: the wall's largest force {pushed} N",
                case.what
            );
        }
    }
}

/// fmi2SetReal, fmi2GetReal and the directional derivatives allocate nothing; fmi2DoStep
/// allocates nothing on the analytic backend and, on rapier, only in rapier's pipeline and
/// returns all of it (live memory the same after every step). Measured over every step on
/// the analytic backend, from step 300 on on rapier (the slave of a push case is then at its
/// wall: the narrow phase's pair and manifold storage is built and reused).
pub fn allocations_on_the_step_path<M: Model, const N: usize, S>(case: Case<S>, backend: Backend) {
    let warm_up = match backend {
        Backend::Analytic => 0,
        Backend::Rapier => 300,
    };
    let f = CInstance::<M>::initialized(&case.starts);
    let inputs = input_vrs::<M, N>();
    let outputs = vrs_of::<M>(Causality::Output);
    let seed: Vec<f64> = [1.0, -0.5, 0.25, 0.1, 0.05, -0.02][..2 * N].to_vec();
    let (mut y, mut dy) = (vec![0.0; outputs.len()], vec![0.0; outputs.len()]);
    // Reserved up front: the test's own pushes must not show in the counts.
    let measured = case.steps - warm_up;
    let (mut step_calls, mut live_after) =
        (Vec::with_capacity(measured), Vec::with_capacity(measured));
    let mut other_calls = 0;
    for k in 0..case.steps {
        let u = (case.command)(k);
        let a0 = allocation_counts();
        assert_eq!(f.set_real(&inputs, &u), fmi2OK);
        let a1 = allocation_counts();
        assert_eq!(f.do_step(k as f64 * 1e-3, 1e-3), fmi2OK, "{}", f.log());
        let a2 = allocation_counts();
        assert_eq!(f.get_real(&outputs, &mut y), fmi2OK);
        assert_eq!(
            f.directional_derivative(&outputs, &inputs, &seed, &mut dy),
            fmi2OK
        );
        let a3 = allocation_counts();
        if k >= warm_up {
            other_calls += (a1.0 - a0.0) + (a3.0 - a2.0);
            step_calls.push(a2.0 - a1.0);
            live_after.push(a3.1);
        }
    }
    let id = description::<M>().model_identifier();
    assert_eq!(
        other_calls, 0,
        "{id}: fmi2SetReal / fmi2GetReal / directional derivatives allocate"
    );
    let (lo, hi) = (
        step_calls.iter().min().unwrap(),
        step_calls.iter().max().unwrap(),
    );
    match backend {
        Backend::Analytic => assert_eq!(*hi, 0, "{id}: fmi2DoStep allocates"),
        Backend::Rapier => {
            // 1 ms of 1e-4 s internal steps: 10 pipeline calls per fmi2DoStep.
            let mean = step_calls.iter().sum::<usize>() as f64 / step_calls.len() as f64;
            println!(
                "{id}: allocations per fmi2DoStep (1 ms = 10 internal steps): min {lo}, mean \
                 {mean:.1}, max {hi} ({:.1} per internal step)",
                mean / 10.0
            );
            assert!(
                *lo > 0,
                "{id}: rapier's pipeline allocates: the counter must see it"
            );
        }
    }
    let (first, last) = (live_after[0], *live_after.last().unwrap());
    assert_eq!(
        first, last,
        "{id}: live bytes grew over {measured} steps: {first} -> {last}"
    );
    // The counter works: an error path (an unknown value reference) allocates its message.
    let probe = allocations();
    assert_eq!(f.get_real(&[9999], &mut [0.0]), fmi2Error);
    assert!(allocations() > probe);
}

/// Rapier: the future after fmi2SetFMUstate is bit-identical to the one after
/// fmi2GetFMUstate; serialization is refused (`canSerializeFMUstate = false`).
pub fn a_restored_state_gives_a_bit_identical_future<M: Model, const N: usize, S>(case: Case<S>) {
    let f = CInstance::<M>::initialized(&case.starts);
    let inputs = input_vrs::<M, N>();
    let outputs = vrs_of::<M>(Causality::Output);
    let run = |ks: std::ops::Range<usize>| -> Vec<Vec<u64>> {
        ks.map(|k| {
            let y = step(&f, k, &(case.command)(k), &inputs, &outputs);
            y.iter().map(|v| v.to_bits()).collect()
        })
        .collect()
    };
    run(0..300);
    let mut state: fmi2FMUstate = std::ptr::null_mut();
    assert_eq!(f.get_fmu_state(&mut state), fmi2OK);
    let reference = run(300..500);
    assert_eq!(f.set_fmu_state(state), fmi2OK);
    assert_eq!(run(300..500), reference);
    let mut size = 0usize;
    assert_ne!(f.serialized_fmu_state_size(state, &mut size), fmi2OK);
    assert_eq!(f.free_fmu_state(&mut state), fmi2OK);
}

/// Rapier: `∂x''/∂f[1]` before the first step is the affine response of the native site (two
/// evaluations), after a step exactly zero (`x''` is then the one realised by the step).
pub fn directional_derivatives_are_the_affine_response_then_zero<
    M: Model,
    const N: usize,
    S: Site<N>,
>(
    case: Case<S>,
) {
    let mut native = case.native;
    let f = CInstance::<M>::initialized(&case.starts);
    let unknowns: Vec<u32> = (1..=N).map(|i| vr::<M>(&format!("xdd[{i}]"))).collect();
    let knowns = [vr::<M>("f[1]")];
    let mut d = vec![0.0; N];
    assert_eq!(
        f.directional_derivative(&unknowns, &knowns, &[1.0], &mut d),
        fmi2OK
    );
    let a = native.sensors().xdd;
    let mut unit = vec![0.0; 2 * N];
    unit[0] = 1.0;
    native.set_command(&site_command::<N>(&unit));
    let b = native.sensors().xdd;
    for i in 0..N {
        // x'' is affine in f: exact up to the round-off of two N×N products and a difference
        // of accelerations of ~10 m/s².
        assert!(
            (d[i] - (b[i] - a[i])).abs() < 1e-12 * (1.0 + a.norm()),
            "{d:?} vs {}",
            b - a
        );
    }
    assert!(d[0].abs() > 0.0);
    let outputs = vrs_of::<M>(Causality::Output);
    step(&f, 0, &(case.command)(0), &input_vrs::<M, N>(), &outputs);
    assert_eq!(
        f.directional_derivative(&unknowns, &knowns, &[1.0], &mut d),
        fmi2OK
    );
    assert_eq!(
        d,
        vec![0.0; N],
        "after a step x'' is realised, not a response"
    );
}

/// Rapier, the fuzzer's finding (`fmi-fuzz run --seed 1`, minimized to 3 calls):
/// `fmi2DeSerializeFMUstate` with a NULL buffer on this FMU (`canSerializeFMUstate = false`)
/// moved the instance to the error state (the NULL argument was refused before the missing
/// capability), so a following `fmi2GetInteger`, illegal when only instantiated, answered
/// fmi2OK. An unsupported state function must answer fmi2Error and change no state.
pub fn an_unsupported_deserialize_changes_no_state<M: Model>() {
    let f = CInstance::<M>::instantiate(c"site");
    let mut state: fmi2FMUstate = std::ptr::null_mut();
    assert_eq!(f.deserialize_null_fmu_state(20, &mut state), fmi2Error);
    assert!(state.is_null());
    assert!(f.log().contains("canSerializeFMUstate"), "{}", f.log());
    // Still instantiated: getting a variable is illegal, setting up is legal.
    assert_eq!(
        f.get_integer(&[vr::<M>("rapier.substeps")], &mut [0]),
        fmi2Error
    );
    assert_eq!(f.setup_experiment(None), fmi2OK);
}
