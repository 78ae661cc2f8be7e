//! The packaged controller FMUs through the C ABI (dlopen via `fmi2-import`, function types of
//! `fmi2-sys`), one module per arm family running the same tests: identity and exported
//! symbols, life cycles, several instances and threads, FMU states, every error case, equality
//! with the native controller of the documented defaults, directional derivatives against
//! central differences, the declared capabilities.

#[path = "fmu_support.rs"]
mod support;

use controller_fmu::{ArmFamily, ControllerFamily, ThreeLink, TwoLink};
use fmi2_import::{Fmu, HostError, Instance, InstanceOptions, Status};
use fmi2_sys::{fmi2DoStepStatus, fmi2LastSuccessfulTime, fmi2ModelExchange};
use teleop_core::{
    ControllerConfig, ControllerState, DobController, FilterCutoffs, FilterForm, Gains, Matrix,
    Measurement, PlanarArm, PlanarLink, Switches, TwoLinkArm, TwoLinkParams, Vector,
};
use teleop_sim::arm_model::ArmParameters;

/// A controller FMU under test: its family, and what the suite types in from the FMU's
/// documented defaults (its page `fmus/<id>/README.md` and the family's defaults), so that the
/// native controller is built independently of the FMU's table.
trait Controller<const N: usize> {
    /// The arm family.
    type Family: ControllerFamily<N>;
    /// The joint positions the input trajectory moves around (master, slave): the documented
    /// initial poses, away from the singular `sin q2 = 0`.
    const BASE_Q: [[f64; N]; 2];
    /// The native controller of the documented defaults with `filters`.
    fn native(filters: FilterCutoffs) -> DobController<N, Arm<N, Self>, Arm<N, Self>>;
}

type Arm<const N: usize, C> = <<C as Controller<N>>::Family as ArmFamily<N>>::Arm;

/// `dob_teleop`: the paper's nominal Section IV arms and gains, g = 9.81, tolerance 1e-3.
struct TwoLinks;

impl Controller<2> for TwoLinks {
    type Family = TwoLink;
    const BASE_Q: [[f64; 2]; 2] = [[0.52, 2.36], [0.0, 1.57]];
    fn native(filters: FilterCutoffs) -> DobController<2, TwoLinkArm, TwoLinkArm> {
        let arm = |m1, m2, l1, l2| TwoLinkArm::new(TwoLinkParams { m1, m2, l1, l2 }, 9.81);
        DobController::new(ControllerConfig {
            master: arm(2.82, 2.36, 0.62, 0.56),
            slave: arm(1.16, 1.29, 0.38, 0.52),
            gains: Gains::paper(),
            switches: Switches::default(),
            filters,
        })
        .unwrap()
    }
}

/// `dob_teleop_3link`: point-mass links 1–2 of Section IV and a uniform wrist rod, the
/// paper's gains times I₃, g = 9.81, tolerance 1e-3.
struct ThreeLinks;

impl Controller<3> for ThreeLinks {
    type Family = ThreeLink;
    const BASE_Q: [[f64; 3]; 2] = [[0.52, 2.36, -1.31], [0.0, 1.57, 0.26]];
    fn native(filters: FilterCutoffs) -> DobController<3, PlanarArm<3>, PlanarArm<3>> {
        let arm = |links| PlanarArm::new(links, 9.81);
        let (p, r) = (PlanarLink::point_mass, PlanarLink::uniform_rod);
        let i = Matrix::<3>::identity();
        DobController::new(ControllerConfig {
            master: arm([p(2.82, 0.62), p(2.36, 0.56), r(1.2, 0.3)]),
            slave: arm([p(1.16, 0.38), p(1.29, 0.52), r(0.96, 0.3)]),
            gains: Gains {
                kmv: i * 10.0,
                kmp: i * 20.0,
                ksv: i * 10.0,
                ksp: i * 20.0,
                cmf: i,
                csf: i,
                lm: i * 20.0,
                ls: i * 20.0,
                gamma: 1.0,
            },
            switches: Switches::default(),
            filters,
        })
        .unwrap()
    }
}

/// The packaged FMU of `C`'s family, found by the identifier its model states.
fn fmu<const N: usize, C: Controller<N>>() -> &'static Fmu {
    support::packaged_fmu(
        <C::Family as ControllerFamily<N>>::table()
            .description
            .model_identifier(),
    )
}

fn vr<const N: usize, C: Controller<N>>(name: &str) -> u32 {
    fmu::<N, C>()
        .vr(name)
        .unwrap_or_else(|e| panic!("no variable {name}: {e}"))
}

fn vrs<const N: usize, C: Controller<N>>(names: &[String]) -> Vec<u32> {
    names.iter().map(|n| vr::<N, C>(n)).collect()
}

/// The names of the variables of `causality`, in value-reference order.
fn names<const N: usize, C: Controller<N>>(causality: &str) -> Vec<String> {
    support::names_of(fmu::<N, C>(), causality)
}

fn instance<const N: usize, C: Controller<N>>(name: &str) -> Instance {
    fmu::<N, C>()
        .instantiate(&InstanceOptions::new(name))
        .unwrap()
}

/// An instance through initialization (`stepComplete` at t = 0) with `params` set in
/// initialization mode.
fn ready<const N: usize, C: Controller<N>>(name: &str, params: &[(&str, f64)]) -> Instance {
    let mut i = instance::<N, C>(name);
    i.setup_experiment(0.0, None).unwrap();
    i.enter_initialization_mode().unwrap();
    for (n, v) in params {
        i.set_real(&[vr::<N, C>(n)], &[*v]).unwrap();
    }
    i.exit_initialization_mode().unwrap();
    i
}

/// A smooth input vector at `t` (seed `k` varies the phases) in input order: poses near
/// [`Controller::BASE_Q`], moderate rates, accelerations and forces.
fn input_at<const N: usize, C: Controller<N>>(t: f64, k: f64) -> Vec<f64> {
    let mut u = vec![0.0; 12 * N];
    for (side, base) in C::BASE_Q.iter().enumerate() {
        let o = 6 * N * side;
        for i in 0..N {
            let w = 1.0 + 0.3 * i as f64 + 0.2 * side as f64 + 0.1 * k;
            u[o + i] = base[i] + 0.2 * (w * t).sin(); // q
            u[o + N + i] = 0.2 * w * (w * t).cos(); // qd
            u[o + 2 * N + i] = 0.4 + 0.1 * (w * t + 0.3).sin(); // x
            u[o + 3 * N + i] = 0.1 * w * (w * t + 0.3).cos(); // xd
            u[o + 4 * N + i] = -0.1 * w * w * (w * t + 0.3).sin(); // xdd
            u[o + 5 * N + i] = 5.0 * (0.7 * w * t + k).cos(); // fh / fe
        }
    }
    u
}

fn set_inputs<const N: usize, C: Controller<N>>(i: &mut Instance, u: &[f64]) {
    i.set_real(&vrs::<N, C>(&names::<N, C>("input")), u)
        .unwrap();
}

fn read_outputs<const N: usize, C: Controller<N>>(i: &mut Instance) -> Vec<f64> {
    let v = vrs::<N, C>(&names::<N, C>("output"));
    let mut out = vec![0.0; v.len()];
    i.get_real(&v, &mut out).unwrap();
    out
}

/// `n` steps of `h` from `t0` with inputs `input_at(t, k)`; the outputs after each input set.
fn drive<const N: usize, C: Controller<N>>(
    i: &mut Instance,
    t0: f64,
    n: usize,
    h: f64,
    k: f64,
) -> Vec<Vec<f64>> {
    let mut t = t0;
    let mut rows = Vec::with_capacity(n);
    for _ in 0..n {
        set_inputs::<N, C>(i, &input_at::<N, C>(t, k));
        rows.push(read_outputs::<N, C>(i));
        i.do_step(t, h).unwrap();
        t += h;
    }
    rows
}

fn bits(rows: &[Vec<f64>]) -> Vec<Vec<u64>> {
    rows.iter()
        .map(|r| r.iter().map(|v| v.to_bits()).collect())
        .collect()
}

/// The failed call of a result that must be an FMI error.
fn call_error<T: std::fmt::Debug>(r: Result<T, HostError>) -> fmi2_import::CallError {
    match r {
        Err(HostError::Call(c)) => c,
        other => panic!("expected an FMI call error, got {other:?}"),
    }
}

/// Asserts an `fmi2Error` whose logged messages mention every needle.
fn assert_error<T: std::fmt::Debug>(r: Result<T, HostError>, needles: &[&str]) {
    let c = call_error(r);
    assert_eq!(c.status, Status::Error, "{c}");
    for n in needles {
        assert!(c.mentions(n), "message should mention {n:?}: {c}");
    }
    assert!(
        c.messages
            .iter()
            .any(|m| m.status == Status::Error && m.category == "logStatusError"),
        "{c}"
    );
}

/// The measurements of both arms in the input vector `u`.
fn measurements<const N: usize>(u: &[f64]) -> (Measurement<N>, Measurement<N>) {
    let side = |o: usize| {
        let v = |k: usize| Vector::<N>::from_fn(|r, _| u[o + N * k + r]);
        Measurement {
            q: v(0),
            qd: v(1),
            x: v(2),
            xd: v(3),
            xdd: v(4),
            force: v(5),
        }
    };
    (side(0), side(6 * N))
}

/// The first-order filters at `cutoff` Hz (0: off) in the continuous form.
fn filters(cutoff: f64) -> FilterCutoffs {
    if cutoff == 0.0 {
        return FilterCutoffs::default();
    }
    FilterCutoffs {
        acceleration_hz: Some(cutoff),
        force_hz: Some(cutoff),
        form: FilterForm::ZohState,
    }
}

/// The name of nominal parameter `k` of `side` (`master.nominal.m1`,
/// `slave.nominal.link[2].mass`).
fn nominal<const N: usize, C: Controller<N>>(side: &str, k: usize) -> String {
    format!("{side}.nominal.{}", parameter::<N, C>(k).name.fmu_name())
}

/// Scalar parameter `k` of the family's arm.
fn parameter<const N: usize, C: Controller<N>>(k: usize) -> teleop_sim::arm_model::ArmParameter {
    <<C::Family as ArmFamily<N>>::Params as ArmParameters<N>>::parameter(k).unwrap()
}

/// Asserts that the instance's directional derivatives of every output `outs` with respect to
/// every input `ins` (names `out_names`, `in_names`, for messages) equal central differences
/// at the inputs `u`, which `set` applies and `read` reads back the outputs of; `u` is left
/// applied. `label` starts each message.
#[allow(clippy::too_many_arguments)]
fn assert_directional_derivatives_are_central_differences(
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

fn identity_and_exported_symbols_are_exactly_the_cosimulation_set<
    const N: usize,
    C: Controller<N>,
>() {
    let f = fmu::<N, C>();
    assert_eq!(f.version(), fmi2_sys::FMI2_VERSION);
    assert_eq!(f.types_platform(), fmi2_sys::FMI2_TYPES_PLATFORM);
    // The packaged description is the model's own.
    let own = &<C::Family as ControllerFamily<N>>::table().description;
    assert_eq!(f.description().model_identifier, own.model_identifier());
    assert_eq!(f.description().guid, own.guid());
    assert!(f.description().capability("canGetAndSetFMUstate"));
    assert!(f.description().capability("providesDirectionalDerivative"));
    // N components of every task-space signal, N×N gains.
    for name in [
        format!("master.x[{N}]"),
        format!("slave.fe[{N}]"),
        format!("master.f[{N}]"),
        format!("error.dx[{N}]"),
        format!("gains.Kmv[{N},{N}]"),
        format!("gains.Cmf[1,{N}]"),
        format!("theorem.Kv[{N},{N}]"),
    ] {
        vr::<N, C>(&name);
    }
    assert!(f.vr(&format!("master.x[{}]", N + 1)).is_err());
    assert_eq!(names::<N, C>("input").len(), 12 * N);
    assert_eq!(names::<N, C>("output").len(), 9 * N);
    let out = std::process::Command::new("nm")
        .args(["-D", "--defined-only"])
        .arg(f.library_path())
        .output()
        .expect("nm (binutils) runs");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    // Every dynamic symbol the library defines, whatever its type (functions `T`, data ...).
    let mut defined: Vec<String> = String::from_utf8_lossy(&out.stdout)
        .lines()
        .filter_map(|l| l.split_whitespace().last().map(str::to_owned))
        .collect();
    defined.sort();
    let mut expected: Vec<String> = fmi2_sys::COSIMULATION_FUNCTIONS
        .iter()
        .map(|s| s.to_string())
        .collect();
    expected.sort();
    assert_eq!(defined, expected);
}

fn full_life_cycle_with_terminate_reset_and_reinitialization<const N: usize, C: Controller<N>>() {
    let mut i = instance::<N, C>("life-cycle");
    assert_eq!(i.setup_experiment(0.0, Some(1.0)).unwrap(), Status::Ok);
    i.enter_initialization_mode().unwrap();
    set_inputs::<N, C>(&mut i, &input_at::<N, C>(0.0, 0.0));
    assert_eq!(i.exit_initialization_mode().unwrap(), Status::Ok);
    let first = drive::<N, C>(&mut i, 0.0, 200, 1e-3, 0.0);
    // fmi2GetRealStatus(fmi2LastSuccessfulTime) is the time reached: 200 steps of 1 ms,
    // accumulated by the FMU as t + h exactly as here.
    let mut t = 0.0;
    for _ in 0..200 {
        t += 1e-3;
    }
    assert_eq!(i.real_status(fmi2LastSuccessfulTime).unwrap(), t);
    i.terminate().unwrap();
    // After terminate, stepping is an illegal call naming function and state.
    assert_error(
        i.do_step(t, 1e-3),
        &["illegal call sequence", "fmi2DoStep", "terminated"],
    );
    // Reset: back to instantiated with the start values; the same run gives the same bits.
    i.reset().unwrap();
    i.setup_experiment(0.0, Some(1.0)).unwrap();
    i.enter_initialization_mode().unwrap();
    set_inputs::<N, C>(&mut i, &input_at::<N, C>(0.0, 0.0));
    i.exit_initialization_mode().unwrap();
    let again = drive::<N, C>(&mut i, 0.0, 200, 1e-3, 0.0);
    assert_eq!(bits(&first), bits(&again));
    // The observers moved (the run is not trivially constant): dHat differs from its start 0.
    let mut d = [0.0];
    i.get_real(&[vr::<N, C>("master.dHat[1]")], &mut d).unwrap();
    assert!(d[0].abs() > 1e-6, "{}", d[0]);
}

fn two_instances_are_independent<const N: usize, C: Controller<N>>() {
    let mut a = ready::<N, C>("two-a", &[]);
    let mut b = ready::<N, C>("two-b", &[("gains.Lm[1,1]", 40.0)]);
    let ra = drive::<N, C>(&mut a, 0.0, 100, 1e-3, 1.0);
    let rb = drive::<N, C>(&mut b, 0.0, 100, 1e-3, 1.0);
    // Same inputs, different observer gain: the estimates differ (master.dHat[1] is output
    // 2N: after master.f and master.tau)...
    assert_ne!(ra[99][2 * N], rb[99][2 * N]);
    // ...and `a` alone, interleaved with nothing, reproduces its own run bit for bit.
    let mut c = ready::<N, C>("two-c", &[]);
    assert_eq!(bits(&drive::<N, C>(&mut c, 0.0, 100, 1e-3, 1.0)), bits(&ra));
}

fn instances_stepped_concurrently_equal_sequential_runs<const N: usize, C: Controller<N>>() {
    let seeds = [0.0, 1.0, 2.0, 3.0];
    let sequential: Vec<_> = seeds
        .iter()
        .map(|&k| drive::<N, C>(&mut ready::<N, C>("seq", &[]), 0.0, 300, 1e-3, k))
        .collect();
    let instances: Vec<Instance> = seeds.iter().map(|_| ready::<N, C>("par", &[])).collect();
    let parallel: Vec<_> = std::thread::scope(|s| {
        let handles: Vec<_> = instances
            .into_iter()
            .zip(seeds)
            .map(|(mut inst, k)| s.spawn(move || drive::<N, C>(&mut inst, 0.0, 300, 1e-3, k)))
            .collect();
        handles.into_iter().map(|h| h.join().unwrap()).collect()
    });
    for (a, b) in sequential.iter().zip(&parallel) {
        assert_eq!(bits(a), bits(b));
    }
}

fn fmu_state_get_set_and_serialize_round_trips_are_bit_exact<const N: usize, C: Controller<N>>() {
    let mut i = ready::<N, C>("state", &[("filter.accelerationCutoff", 20.0)]);
    drive::<N, C>(&mut i, 0.0, 150, 1e-3, 0.5);
    let t1 = i.real_status(fmi2LastSuccessfulTime).unwrap();
    let s = i.get_fmu_state().unwrap();
    let bytes = i.serialize_fmu_state(&s).unwrap();
    let original = drive::<N, C>(&mut i, t1, 100, 1e-3, 0.5);
    // Restore the in-memory state: the continuation repeats bit for bit.
    i.set_fmu_state(&s).unwrap();
    assert_eq!(i.real_status(fmi2LastSuccessfulTime).unwrap(), t1);
    assert_eq!(
        bits(&drive::<N, C>(&mut i, t1, 100, 1e-3, 0.5)),
        bits(&original)
    );
    // Through the serialized bytes, into the same and into another instance.
    let d = i.deserialize_fmu_state(&bytes).unwrap();
    assert_eq!(i.serialize_fmu_state(&d).unwrap(), bytes);
    i.set_fmu_state(&d).unwrap();
    assert_eq!(
        bits(&drive::<N, C>(&mut i, t1, 100, 1e-3, 0.5)),
        bits(&original)
    );
    let mut other = instance::<N, C>("state-other");
    let d2 = other.deserialize_fmu_state(&bytes).unwrap();
    other.set_fmu_state(&d2).unwrap();
    assert_eq!(
        bits(&drive::<N, C>(&mut other, t1, 100, 1e-3, 0.5)),
        bits(&original)
    );
    // Overwriting an existing state (fmi2GetFMUstate with a non-null state).
    let mut s2 = i.get_fmu_state().unwrap();
    let t2 = i.real_status(fmi2LastSuccessfulTime).unwrap();
    drive::<N, C>(&mut i, t2, 10, 1e-3, 0.5);
    i.update_fmu_state(&mut s2).unwrap();
    let t3 = i.real_status(fmi2LastSuccessfulTime).unwrap();
    i.set_fmu_state(&s2).unwrap();
    assert_eq!(i.real_status(fmi2LastSuccessfulTime).unwrap(), t3);
    i.free_fmu_state(s).unwrap();
    i.free_fmu_state(d).unwrap();
    // A state of another instance is refused by the host before reaching the FMU.
    assert!(matches!(
        i.set_fmu_state(&d2),
        Err(HostError::Argument { .. })
    ));
}

/// CRC-32 (IEEE 802.3, reflected, polynomial 0xEDB88320), bitwise: an implementation
/// independent of the FMU's, to forge well-formed but foreign or future-version states.
fn crc32(bytes: &[u8]) -> u32 {
    let mut crc = !0u32;
    for &b in bytes {
        crc ^= u32::from(b);
        for _ in 0..8 {
            crc = if crc & 1 != 0 {
                (crc >> 1) ^ 0xEDB8_8320
            } else {
                crc >> 1
            };
        }
    }
    !crc
}

fn reseal(mut b: Vec<u8>) -> Vec<u8> {
    let n = b.len() - 4;
    let c = crc32(&b[..n]);
    b[n..].copy_from_slice(&c.to_le_bytes());
    b
}

fn bad_serialized_states_are_refused_naming_the_problem<const N: usize, C: Controller<N>>() {
    // The standard check value of CRC-32: "123456789" → 0xCBF43926.
    assert_eq!(crc32(b"123456789"), 0xCBF4_3926);
    let mut i = ready::<N, C>("bad-state", &[]);
    drive::<N, C>(&mut i, 0.0, 10, 1e-3, 0.0);
    let s = i.get_fmu_state().unwrap();
    let good = i.serialize_fmu_state(&s).unwrap();
    // The FMU's own checksum is the standard CRC-32 of everything before it.
    assert_eq!(reseal(good.clone()), good);
    let mut corrupted = good.clone();
    let mid = corrupted.len() / 2;
    corrupted[mid] ^= 0x40;
    assert_error(
        i.deserialize_fmu_state(&corrupted),
        &["corrupted", "CRC-32"],
    );
    let mut i = ready::<N, C>("bad-state-2", &[]);
    assert_error(
        i.deserialize_fmu_state(&good[..good.len() - 7]),
        &["truncated"],
    );
    let mut i = ready::<N, C>("bad-state-3", &[]);
    // Layout: magic (8), version (2), GUID length (1), GUID: change one GUID character.
    let mut foreign = good.clone();
    foreign[12] = if foreign[12] == b'0' { b'1' } else { b'0' };
    let guid = fmu::<N, C>().description().guid.clone();
    assert_error(
        i.deserialize_fmu_state(&reseal(foreign)),
        &["belongs to FMU", &guid],
    );
    let mut i = ready::<N, C>("bad-state-4", &[]);
    let mut future = good.clone();
    future[8..10].copy_from_slice(&99u16.to_le_bytes());
    assert_error(i.deserialize_fmu_state(&reseal(future)), &["version 99"]);
    let mut i = ready::<N, C>("bad-state-5", &[]);
    assert_error(
        i.deserialize_fmu_state(b"not a state at all, just some bytes"),
        &["magic"],
    );
}

fn refusals_name_the_variable<const N: usize, C: Controller<N>>() {
    let vr = vr::<N, C>;
    let mut i = ready::<N, C>("vr-errors", &[]);
    assert_error(
        i.set_real(&[9999], &[1.0]),
        &["unknown value reference 9999"],
    );
    let mut i = ready::<N, C>("vr-errors-2", &[]);
    let mut out = [0.0];
    assert_error(
        i.get_real(&[vr("observer.enabled")], &mut out),
        &["observer.enabled", "Boolean", "fmi2GetReal"],
    );
    let mut i = ready::<N, C>("vr-errors-3", &[]);
    let mut b = [false];
    assert_error(
        i.get_boolean(&[vr("master.q[1]")], &mut b),
        &["master.q[1]", "Real"],
    );
    // A fixed parameter after initialization; a tunable one is accepted.
    let mut i = ready::<N, C>("vr-errors-4", &[]);
    assert_eq!(
        i.set_real(&[vr("gains.Kmv[1,1]")], &[12.0]).unwrap(),
        Status::Ok
    );
    let fixed = nominal::<N, C>("master", 1);
    assert_error(
        i.set_real(&[vr(&fixed)], &[3.0]),
        &[&fixed, "fixed parameter"],
    );
    let mut i = ready::<N, C>("vr-errors-5", &[]);
    assert_error(
        i.set_real(&[vr("master.f[1]")], &[1.0]),
        &["master.f[1]", "output"],
    );
    // NaN and infinite inputs are refused and the value is unchanged.
    for (name, bad) in [
        ("master.q[1]", f64::NAN),
        (&*format!("slave.xdd[{N}]"), f64::INFINITY),
    ] {
        let mut i = ready::<N, C>("vr-errors-6", &[]);
        let q = vr(name);
        let mut before = [0.0];
        i.get_real(&[q], &mut before).unwrap();
        assert_error(i.set_real(&[q], &[bad]), &[name, "not finite"]);
        let mut after = [0.0];
        // Getters remain allowed in the error state (FMI 2.0.4 state machine).
        i.get_real(&[q], &mut after).unwrap();
        assert_eq!(before[0].to_bits(), after[0].to_bits());
    }
    // Below a declared minimum (the masses' 0): refused by the layer, naming variable and value.
    let mut i = instance::<N, C>("min");
    i.setup_experiment(0.0, None).unwrap();
    i.enter_initialization_mode().unwrap();
    let last = nominal::<N, C>(
        "slave",
        <<C::Family as ArmFamily<N>>::Params as ArmParameters<N>>::PARAMETER_COUNT - 1,
    );
    assert_error(i.set_real(&[vr(&last)], &[-1.0]), &[&last, "-1"]);
    // On the bound but outside the domain (a massless link): initialization names it.
    let mut i = instance::<N, C>("massless");
    i.setup_experiment(0.0, None).unwrap();
    i.enter_initialization_mode().unwrap();
    let mass = parameter::<N, C>(0).name.fmu_name();
    i.set_real(&[vr(&format!("master.nominal.{mass}"))], &[0.0])
        .unwrap();
    assert_error(
        i.exit_initialization_mode(),
        &[&format!("nominal master parameter {mass} = 0"), "positive"],
    );
    // Integer and String: there are none; an empty call is fine, any vr is refused.
    let mut i = ready::<N, C>("vr-errors-7", &[]);
    assert_eq!(i.get_integer(&[], &mut []).unwrap(), Status::Ok);
    assert_error(
        i.get_integer(&[0], &mut [0]),
        &["fmi2GetInteger", "Integer"],
    );
    let mut i = ready::<N, C>("vr-errors-8", &[]);
    assert_error(
        i.set_string(&[12345], &["x"]),
        &["unknown value reference 12345"],
    );
}

fn step_errors_size_communication_point_singular_pose<const N: usize, C: Controller<N>>() {
    let vr = vr::<N, C>;
    for h in [0.0, -1e-3, f64::NAN] {
        let mut i = ready::<N, C>("step-size", &[]);
        assert_error(i.do_step(0.0, h), &["fmi2DoStep", "step size"]);
    }
    let mut i = ready::<N, C>("step-time", &[]);
    assert_error(i.do_step(0.5, 1e-3), &["currentCommunicationPoint", "0.5"]);
    // Within the documented tolerance 1e-9·max(1, |t|) a drifted point is accepted.
    let mut i = ready::<N, C>("step-time-2", &[]);
    assert_eq!(i.do_step(0.0 + 5e-10, 1e-3).unwrap(), Status::Ok);
    // A stretched slave elbow (q2 = 0, det J = l1 l2 sin q2 = 0): |sin q2| below the
    // tolerance, at getReal and doStep.
    let mut i = ready::<N, C>("singular", &[]);
    i.set_real(&[vr("slave.q[2]")], &[0.0]).unwrap();
    let mut f = [0.0];
    assert_error(
        i.get_real(&[vr(&format!("slave.f[{N}]"))], &mut f),
        &["slave", "singular", "sin"],
    );
    let mut i = ready::<N, C>("singular-2", &[]);
    i.set_real(&[vr("master.q[2]")], &[std::f64::consts::PI])
        .unwrap();
    assert_error(i.do_step(0.0, 1e-3), &["master", "singular"]);
    // An input that would make an output non-finite (N̂x is quadratic in q').
    let mut i = ready::<N, C>("overflow", &[]);
    let qd = format!("master.qd[{N}]");
    assert_error(i.set_real(&[vr(&qd)], &[1e300]), &[&qd, "refused"]);
}

fn theorem_violation_is_an_error_or_with_the_switch_a_warning<const N: usize, C: Controller<N>>() {
    let vr = vr::<N, C>;
    // γ = 20 > λmin(Kv) = 10 with the default gains: condition T1.2 fails.
    let mut i = instance::<N, C>("theorem");
    i.setup_experiment(0.0, None).unwrap();
    i.enter_initialization_mode().unwrap();
    i.set_real(&[vr("gains.gamma")], &[20.0]).unwrap();
    assert_error(i.exit_initialization_mode(), &["T1.2", "Kv"]);
    let mut i = instance::<N, C>("theorem-warning");
    i.setup_experiment(0.0, None).unwrap();
    i.enter_initialization_mode().unwrap();
    i.set_real(&[vr("gains.gamma")], &[20.0]).unwrap();
    i.set_boolean(&[vr("theorem.violationIsWarning")], &[true])
        .unwrap();
    assert_eq!(i.exit_initialization_mode().unwrap(), Status::Warning);
    let log = i.log();
    assert!(
        log.iter().any(|m| m.status == Status::Warning
            && m.category == "logStatusWarning"
            && m.message.contains("T1.2")),
        "{log:?}"
    );
    // The calculated parameter reports it too.
    let mut ok = [true];
    i.get_boolean(&[vr("theorem.conditionsHold")], &mut ok)
        .unwrap();
    assert!(!ok[0]);
    // Cmf singular (every entry 1, rank 1): Kv of (14) does not exist, an error whatever the
    // switch.
    let mut i = instance::<N, C>("no-kv");
    i.setup_experiment(0.0, None).unwrap();
    i.enter_initialization_mode().unwrap();
    i.set_boolean(&[vr("theorem.violationIsWarning")], &[true])
        .unwrap();
    let cmf: Vec<u32> = (1..=N)
        .flat_map(|r| (1..=N).map(move |c| format!("gains.Cmf[{r},{c}]")))
        .map(|n| vr(&n))
        .collect();
    i.set_real(&cmf, &vec![1.0; N * N]).unwrap();
    assert_error(i.exit_initialization_mode(), &["Cmf"]);
}

fn the_theorem_report_of_the_defaults<const N: usize, C: Controller<N>>() {
    // With Kmv = Ksv = 10 I, Kmp = Ksp = 20 I, Cmf = Csf = I, Lm = Ls = 20 I, γ = 1 on every
    // axis, (14)–(15) give Kv = 10 I and Kp = 20 I; κ1 = max{1, λmax(Kp + γ Kv)} = 30 and
    // κ2 = min{λmin(Kv − γ I), γ λmin(Kp), λmin(Lm), λmin(Ls)} = 9 (Remark 4): rate 0.3.
    let mut i = ready::<N, C>("report", &[]);
    for (matrix, diagonal) in [("Kv", 10.0), ("Kp", 20.0)] {
        let names: Vec<String> = (1..=N)
            .flat_map(|r| (1..=N).map(move |c| format!("theorem.{matrix}[{r},{c}]")))
            .collect();
        let mut m = vec![0.0; N * N];
        i.get_real(&vrs::<N, C>(&names), &mut m).unwrap();
        for (k, v) in m.iter().enumerate() {
            let expect = if k % (N + 1) == 0 { diagonal } else { 0.0 };
            // (14)–(15) evaluate products and an inverse of diagonal matrices: a few ulps.
            assert!((v - expect).abs() < 1e-12, "{}: {v}", names[k]);
        }
    }
    let mut rate = [0.0];
    i.get_real(&[vr::<N, C>("theorem.rateBound")], &mut rate)
        .unwrap();
    assert!((rate[0] - 0.3).abs() < 1e-12, "{}", rate[0]);
}

fn illegal_sequences_unsupported_functions_and_status_queries<const N: usize, C: Controller<N>>() {
    let vr = vr::<N, C>;
    let mut i = instance::<N, C>("sequence");
    assert_error(
        i.do_step(0.0, 1e-3),
        &["illegal call sequence: fmi2DoStep may not be called in state instantiated"],
    );
    let mut i = instance::<N, C>("sequence-2");
    assert_error(
        i.exit_initialization_mode(),
        &["fmi2ExitInitializationMode", "instantiated"],
    );
    let mut i = ready::<N, C>("unsupported", &[]);
    assert_error(
        i.set_real_input_derivatives(&[vr("master.q[1]")], &[1], &[0.0]),
        &["canInterpolateInputs"],
    );
    let mut i = ready::<N, C>("unsupported-2", &[]);
    let mut d = [0.0];
    assert_error(
        i.get_real_output_derivatives(&[vr("master.f[1]")], &[1], &mut d),
        &["maxOutputDerivativeOrder"],
    );
    let mut i = ready::<N, C>("unsupported-3", &[]);
    assert_eq!(call_error(i.cancel_step()).status, Status::Error);
    let mut i = ready::<N, C>("status", &[]);
    i.do_step(0.0, 2.5e-3).unwrap();
    assert_eq!(i.real_status(fmi2LastSuccessfulTime).unwrap(), 2.5e-3);
    let c = call_error(i.status(fmi2DoStepStatus));
    assert_eq!(c.status, Status::Discard);
    assert!(!c.messages.is_empty(), "{c}");
}

fn instantiate_refuses_other_types_and_foreign_guids_and_messages_are_well_formed<
    const N: usize,
    C: Controller<N>,
>() {
    let f = fmu::<N, C>();
    let mut me = InstanceOptions::new("model-exchange");
    me.fmu_type = fmi2ModelExchange;
    let c = call_error(f.instantiate(&me));
    assert!(c.mentions("fmi2CoSimulation"), "{c}");
    // A GUID with `%`: the logger is a printf format, so it must arrive as `%%`.
    let mut foreign = InstanceOptions::new("foreign-guid");
    foreign.guid = Some("{100%-not-this-fmu}".into());
    let c = call_error(f.instantiate(&foreign));
    let m = c
        .messages
        .iter()
        .find(|m| m.message.contains("{100%-not-this-fmu}"))
        .expect("named");
    assert!(m.raw.contains("{100%%-not-this-fmu}"), "{m:?}");
    assert!(!m.unformatted_conversions, "{m:?}");
    // The instance name is copied: the host overwrites its buffer right after
    // fmi2Instantiate, yet later messages carry the original name.
    let mut i = ready::<N, C>("copied-name-%d", &[]);
    let _ = i.do_step(7.0, 1e-3);
    let log = i.log();
    assert!(!log.is_empty());
    assert!(
        log.iter().all(|m| m.instance_name == "copied-name-%d"),
        "{log:?}"
    );
    assert!(log.iter().all(|m| !m.unformatted_conversions), "{log:?}");
    // componentEnvironment came back: no message of these instances went astray.
    assert!(
        fmi2_import::logging::stray_messages()
            .iter()
            .all(|m| m.instance_name != "copied-name-%d" && m.instance_name != "foreign-guid")
    );
}

fn debug_logging_categories_filter_messages<const N: usize, C: Controller<N>>() {
    let mut opts = InstanceOptions::new("logging");
    opts.logging_on = true;
    let mut i = fmu::<N, C>().instantiate(&opts).unwrap();
    i.set_debug_logging(true, &["logCalls"]).unwrap();
    i.setup_experiment(0.0, None).unwrap();
    assert!(
        i.log()
            .iter()
            .any(|m| m.category == "logCalls" && m.message.contains("fmi2SetupExperiment"))
    );
    i.set_debug_logging(false, &[]).unwrap();
    i.clear_log();
    i.enter_initialization_mode().unwrap();
    assert!(
        i.log().iter().all(|m| m.category != "logCalls"),
        "{:?}",
        i.log()
    );
    // An unknown category is reported (a warning naming it, once warnings are on again:
    // `false` with no category switched every category off).
    i.set_debug_logging(true, &[]).unwrap();
    i.clear_log();
    assert_eq!(
        i.set_debug_logging(true, &["noSuchCategory"]).unwrap(),
        Status::Warning
    );
    assert!(
        i.log().iter().any(|m| m.message.contains("noSuchCategory")),
        "{:?}",
        i.log()
    );
}

fn outputs_equal_the_native_controller_bit_for_bit<const N: usize, C: Controller<N>>() {
    for cutoff in [0.0, 20.0] {
        let c = C::native(filters(cutoff));
        let mut i = instance::<N, C>("native-equality");
        i.setup_experiment(0.0, None).unwrap();
        i.enter_initialization_mode().unwrap();
        i.set_real(
            &[
                vr::<N, C>("filter.accelerationCutoff"),
                vr::<N, C>("filter.forceCutoff"),
            ],
            &[cutoff, cutoff],
        )
        .unwrap();
        let u0 = input_at::<N, C>(0.0, 0.3);
        set_inputs::<N, C>(&mut i, &u0);
        i.exit_initialization_mode().unwrap();
        let (m0, s0) = measurements::<N>(&u0);
        let mut st = ControllerState::initial(&m0, &s0);
        let mut t = 0.0;
        for k in 0..500 {
            // Variable steps between 0.5 and 1.5 ms.
            let h = 1e-3 * (1.0 + 0.5 * (0.37 * k as f64).sin());
            let u = input_at::<N, C>(t, 0.3);
            let (m, s) = measurements::<N>(&u);
            set_inputs::<N, C>(&mut i, &u);
            let got = read_outputs::<N, C>(&mut i);
            let ev = c.evaluate(&st, &m, &s).unwrap();
            let o = ev.output;
            let want: Vec<f64> = [
                o.fm, o.tau_m, o.dhat_m, o.fs, o.tau_s, o.dhat_s, o.dx, o.dxd, o.df,
            ]
            .iter()
            .flat_map(|v| v.iter().copied().collect::<Vec<_>>())
            .collect();
            assert_eq!(got.len(), want.len());
            // The same arithmetic in the same order: equal bits.
            assert_eq!(bits(&[got]), bits(&[want]), "cutoff {cutoff}, step {k}");
            st = c.advance(&st, &m, &s, &ev, h).unwrap();
            i.do_step(t, h).unwrap();
            t += h;
        }
        // The run is not trivial: the last axis's slave estimate moved away from its start 0.
        let mut d = [0.0];
        i.get_real(&[vr::<N, C>(&format!("slave.dHat[{N}]"))], &mut d)
            .unwrap();
        assert!(d[0].abs() > 1e-6, "{}", d[0]);
    }
}

fn directional_derivatives_equal_central_differences_for_every_pair<
    const N: usize,
    C: Controller<N>,
>() {
    for cutoff in [0.0, 20.0] {
        let mut i = instance::<N, C>("directional");
        i.setup_experiment(0.0, None).unwrap();
        i.enter_initialization_mode().unwrap();
        i.set_real(
            &[
                vr::<N, C>("filter.accelerationCutoff"),
                vr::<N, C>("filter.forceCutoff"),
            ],
            &[cutoff, cutoff],
        )
        .unwrap();
        i.exit_initialization_mode().unwrap();
        // A state away from the start: observers and filters moved.
        drive::<N, C>(&mut i, 0.0, 50, 1e-3, 0.7);
        let (inputs, outputs) = (names::<N, C>("input"), names::<N, C>("output"));
        assert_directional_derivatives_are_central_differences(
            &mut i,
            &vrs::<N, C>(&inputs),
            &vrs::<N, C>(&outputs),
            &inputs,
            &outputs,
            &input_at::<N, C>(0.05, 0.7),
            |i, u| set_inputs::<N, C>(i, u),
            read_outputs::<N, C>,
            &format!("cutoff {cutoff}"),
        );
    }
}

fn every_declared_capability_holds_in_the_packaged_binary<const N: usize, C: Controller<N>>() {
    // The flags are read from the packaged modelDescription.xml and each is checked by what
    // the binary does, not against the code that wrote them.
    let d = fmu::<N, C>().description();
    let flag = |name: &str| d.capability(name);
    let number = |name: &str| d.capabilities.get(name).map(String::as_str);
    // canBeInstantiatedOnlyOncePerProcess = false: two instances live at the same time.
    assert!(!flag("canBeInstantiatedOnlyOncePerProcess"));
    let mut a = ready::<N, C>("caps-a", &[]);
    let mut b = ready::<N, C>("caps-b", &[]);
    // canHandleVariableCommunicationStepSize: steps of 1, 2.5 and 0.3 ms in a row.
    assert!(flag("canHandleVariableCommunicationStepSize"));
    drive::<N, C>(&mut a, 0.0, 1, 1e-3, 0.0);
    a.do_step(1e-3, 2.5e-3).unwrap();
    a.do_step(3.5e-3, 3e-4).unwrap();
    // canGetAndSetFMUstate / canSerializeFMUstate: a state taken, serialized, restored.
    assert!(flag("canGetAndSetFMUstate") && flag("canSerializeFMUstate"));
    let s = a.get_fmu_state().unwrap();
    let bytes = a.serialize_fmu_state(&s).unwrap();
    let r = b.deserialize_fmu_state(&bytes).unwrap();
    b.set_fmu_state(&r).unwrap();
    assert_eq!(b.real_status(fmi2LastSuccessfulTime).unwrap(), 3.8e-3);
    // providesDirectionalDerivative: ∂error.dx[1]/∂master.x[1] = 1 exactly (Δx = xm − xs).
    assert!(flag("providesDirectionalDerivative"));
    let mut dd = [0.0];
    a.get_directional_derivative(
        &[vr::<N, C>("error.dx[1]")],
        &[vr::<N, C>("master.x[1]")],
        &[1.0],
        &mut dd,
    )
    .unwrap();
    assert_eq!(dd, [1.0]);
    // canInterpolateInputs = false, maxOutputDerivativeOrder = 0: both functions refuse.
    assert!(!flag("canInterpolateInputs"));
    assert_error(
        a.set_real_input_derivatives(&[vr::<N, C>("master.q[1]")], &[1], &[0.0]),
        &["canInterpolateInputs"],
    );
    assert_eq!(number("maxOutputDerivativeOrder"), Some("0"));
    let mut b = ready::<N, C>("caps-c", &[]);
    assert_error(
        b.get_real_output_derivatives(&[vr::<N, C>("master.f[1]")], &[1], &mut dd),
        &["maxOutputDerivativeOrder"],
    );
    // canRunAsynchronuously = false: fmi2DoStep completes, no step is ever pending.
    assert!(!flag("canRunAsynchronuously"));
    let mut c = ready::<N, C>("caps-d", &[]);
    assert_eq!(c.do_step(0.0, 1e-3).unwrap(), Status::Ok);
    assert_eq!(
        call_error(c.status(fmi2DoStepStatus)).status,
        Status::Discard
    );
    assert_eq!(call_error(c.cancel_step()).status, Status::Error);
}

fn the_round_one_defects_are_gone_from_the_packaged_binary<const N: usize, C: Controller<N>>() {
    // A blank instance name is refused (FMI 2.0 requires a non-empty name).
    let c = call_error(fmu::<N, C>().instantiate(&InstanceOptions::new("  ")));
    assert!(c.mentions("empty or blank"), "{c}");
    // An input that would make an output non-finite is refused; the old value is kept.
    let mut i = ready::<N, C>("non-finite", &[]);
    let qd = vr::<N, C>("master.qd[1]");
    assert_error(
        i.set_real(&[qd], &[1e300]),
        &["master.qd[1] = 1e300", "refused"],
    );
    let mut v = [f64::NAN];
    i.get_real(&[qd], &mut v).unwrap();
    assert_eq!(v, [0.0]);
    // fmi2DoStep past a defined stop time is an error.
    let mut i = instance::<N, C>("stop-time");
    i.setup_experiment(0.0, Some(2e-3)).unwrap();
    i.enter_initialization_mode().unwrap();
    i.exit_initialization_mode().unwrap();
    i.do_step(0.0, 1e-3).unwrap();
    i.do_step(1e-3, 1e-3).unwrap();
    assert_error(i.do_step(2e-3, 1e-3), &["after the stop time"]);
}

/// Each test above as a `#[test]` of one controller FMU: `$family` modules of `$n` joints.
macro_rules! controller_fmu_tests {
    ($($module:ident: $n:literal, $case:ty;)*) => {$(
        mod $module {
            use super::*;
            controller_fmu_tests!(@tests $n, $case:
                identity_and_exported_symbols_are_exactly_the_cosimulation_set,
                full_life_cycle_with_terminate_reset_and_reinitialization,
                two_instances_are_independent,
                instances_stepped_concurrently_equal_sequential_runs,
                fmu_state_get_set_and_serialize_round_trips_are_bit_exact,
                bad_serialized_states_are_refused_naming_the_problem,
                refusals_name_the_variable,
                step_errors_size_communication_point_singular_pose,
                theorem_violation_is_an_error_or_with_the_switch_a_warning,
                the_theorem_report_of_the_defaults,
                illegal_sequences_unsupported_functions_and_status_queries,
                instantiate_refuses_other_types_and_foreign_guids_and_messages_are_well_formed,
                debug_logging_categories_filter_messages,
                outputs_equal_the_native_controller_bit_for_bit,
                directional_derivatives_equal_central_differences_for_every_pair,
                every_declared_capability_holds_in_the_packaged_binary,
                the_round_one_defects_are_gone_from_the_packaged_binary,
            );
        }
    )*};
    (@tests $n:literal, $case:ty: $($test:ident),* $(,)?) => {$(
        #[test]
        fn $test() {
            super::$test::<$n, $case>();
        }
    )*};
}

controller_fmu_tests! {
    two_link: 2, TwoLinks;
    three_link: 3, ThreeLinks;
}

/// Each family's FMU has a GUID of its own and refuses the other's serialized states, naming
/// the GUID they carry.
#[test]
fn the_controller_fmus_refuse_each_others_states() {
    let (two, three) = (fmu::<2, TwoLinks>(), fmu::<3, ThreeLinks>());
    assert_ne!(two.description().guid, three.description().guid);
    let mut a = ready::<2, TwoLinks>("two-link-state", &[]);
    let s = a.get_fmu_state().unwrap();
    let foreign = a.serialize_fmu_state(&s).unwrap();
    let mut b = ready::<3, ThreeLinks>("three-link-state", &[]);
    assert_error(
        b.deserialize_fmu_state(&foreign),
        &["belongs to FMU", &two.description().guid],
    );
}
