//! One co-simulation step of the packaged controller FMU as a C host runs it — dlopen of
//! `binaries/linux64/dob_teleop.so`, the raw function pointers, set all 24 inputs,
//! `fmi2DoStep(1 ms)`, get all 18 outputs — next to the native controller doing the same work
//! in the same run, and (when `FMI_REFERENCE_FEEDTHROUGH` points to its `.fmu`) the C
//! Reference-FMUs `Feedthrough` set 2 inputs / step / get 2 outputs as the C reference.
//!
//! The FMU evaluates the laws twice per step in this order (once for `fmi2DoStep` with the
//! new inputs, once for the outputs at the new state), so its native counterpart is
//! `evaluate + advance + evaluate`; the difference of the two is the layer's cost.
//!
//! `FMU_STEP_BASELINE` may name another build of `dob_teleop.fmu` (e.g. an older one) to measure
//! the same step on in the same run.
//!
//! The plant site FMUs `master_site` and `slave_site` are measured in the same run (set `f`,
//! `tau`, `fmi2DoStep(1 ms)`, get every output), with the controller FMU as the reference.
//!
//! `cargo bench -p teleop-tests --bench fmu_step` (packages the FMUs from the current sources
//! first).

#[path = "../fmu_support.rs"]
mod support;

use criterion::{Criterion, criterion_group, criterion_main};
use fmi2_import::library::{Functions, Library};
use fmi2_import::logging::{LogSink, logger};
use fmi2_sys::*;
use nalgebra::Vector2;
use std::ffi::CString;
use std::hint::black_box;
use std::sync::Arc;
use teleop_core::{
    ControllerConfig, ControllerState, DobController, FilterCutoffs, Gains, Measurement, Switches,
    TwoLinkArm, TwoLinkParams,
};
use teleop_sim::family::TwoLink;

/// A raw instance: the library, the callbacks and the sink stay alive with it.
struct Raw {
    f: Functions,
    c: fmi2Component,
    _callbacks: Box<fmi2CallbackFunctions>,
    sink: Arc<LogSink>,
    _lib: Library,
    _dir: Option<fmi2_import::archive::TempDir>,
}

impl Raw {
    /// Loads `.fmu` at `path`, instantiates (co-simulation, logging off) and initializes.
    fn open(path: &std::path::Path) -> Self {
        Self::open_with(path, &[])
    }

    /// As [`Raw::open`], with `starts` (parameter name, start value) set before
    /// initialization.
    fn open_with(path: &std::path::Path, starts: &[(String, modeldesc::Start)]) -> Self {
        let dir = fmi2_import::archive::extract(path).expect("unpacks");
        let xml = std::fs::read_to_string(dir.path().join("modelDescription.xml")).unwrap();
        let md = fmi2_import::ModelDescription::parse(&xml).unwrap();
        let so = dir
            .path()
            .join("binaries/linux64")
            .join(format!("{}.so", md.model_identifier));
        let lib = Library::load(&so).expect("dlopen");
        let f = *lib.functions();
        let sink = LogSink::new();
        let callbacks = Box::new(fmi2CallbackFunctions {
            logger: logger(),
            allocateMemory: None,
            freeMemory: None,
            stepFinished: None,
            componentEnvironment: sink.environment(),
        });
        let guid = CString::new(md.guid.as_str()).unwrap();
        // SAFETY: resolved FMI functions of the loaded library; valid strings and callbacks
        // that outlive the instance.
        let c = unsafe {
            let c = f.fmi2Instantiate.unwrap()(
                c"bench".as_ptr(),
                fmi2CoSimulation,
                guid.as_ptr(),
                std::ptr::null(),
                &*callbacks,
                fmi2False,
                fmi2False,
            );
            assert!(!c.is_null(), "{:?}", sink.messages());
            for (name, start) in starts {
                let r = [md.vr(name).expect("a variable of the FMU")];
                let status = match start {
                    modeldesc::Start::Real(v) => f.fmi2SetReal.unwrap()(c, r.as_ptr(), 1, v),
                    modeldesc::Start::Integer(v) | modeldesc::Start::Enumeration(v) => {
                        f.fmi2SetInteger.unwrap()(c, r.as_ptr(), 1, v)
                    }
                    other => panic!("{name}: unexpected start {other:?}"),
                };
                assert_eq!(status, fmi2OK, "{name}: {:?}", sink.messages());
            }
            assert_eq!(
                f.fmi2SetupExperiment.unwrap()(c, 0, 0.0, 0.0, 0, 0.0),
                fmi2OK
            );
            assert_eq!(f.fmi2EnterInitializationMode.unwrap()(c), fmi2OK);
            assert_eq!(f.fmi2ExitInitializationMode.unwrap()(c), fmi2OK);
            c
        };
        Self {
            f,
            c,
            _callbacks: callbacks,
            sink,
            _lib: lib,
            _dir: Some(dir),
        }
    }

    /// set `inputs` ← `u`, `fmi2DoStep(t, h)`, get `outputs` → `y`.
    #[inline]
    fn step(&self, inputs: &[u32], u: &[f64], t: f64, h: f64, outputs: &[u32], y: &mut [f64]) {
        // SAFETY: a live instance; arrays of the stated lengths.
        unsafe {
            let s1 = self.f.fmi2SetReal.unwrap()(self.c, inputs.as_ptr(), inputs.len(), u.as_ptr());
            let s2 = self.f.fmi2DoStep.unwrap()(self.c, t, h, fmi2True);
            let s3 = self.f.fmi2GetReal.unwrap()(
                self.c,
                outputs.as_ptr(),
                outputs.len(),
                y.as_mut_ptr(),
            );
            debug_assert_eq!((s1, s2, s3), (fmi2OK, fmi2OK, fmi2OK));
            black_box((s1, s2, s3));
        }
    }
}

impl Drop for Raw {
    fn drop(&mut self) {
        // SAFETY: a live instance, freed once.
        unsafe { self.f.fmi2FreeInstance.unwrap()(self.c) };
        self.sink.unregister();
    }
}

fn controller() -> DobController<2, TwoLinkArm, TwoLinkArm> {
    let arm = |m1, m2, l1, l2| TwoLinkArm::new(TwoLinkParams { m1, m2, l1, l2 }, 9.81);
    DobController::new(ControllerConfig {
        master: arm(2.82, 2.36, 0.62, 0.56),
        slave: arm(1.16, 1.29, 0.38, 0.52),
        gains: Gains::paper(),
        switches: Switches::default(),
        filters: FilterCutoffs::default(),
    })
    .unwrap()
}

/// The 24 inputs of step `k`: the FMU's start values moved a little, so that every step sees
/// new measurements (as in a closed loop).
fn inputs_at(base: &[f64; 24], k: u64, u: &mut [f64; 24]) {
    let w = 1e-4 * (k % 17) as f64;
    for (i, (v, b)) in u.iter_mut().zip(base).enumerate() {
        *v = b + w * (1.0 + i as f64 * 0.01);
    }
}

fn measurement(u: &[f64], o: usize) -> Measurement<2> {
    let v = |k: usize| Vector2::new(u[o + 2 * k], u[o + 2 * k + 1]);
    Measurement {
        q: v(0),
        qd: v(1),
        x: v(2),
        xd: v(3),
        xdd: v(4),
        force: v(5),
    }
}

/// Benchmarks one site FMU step (set the 4 inputs ≈ `u`, varied by up to 1e-3, doStep 1 ms,
/// get the 17 outputs and `extra` contact outputs) after `warmup` steps under `u`; with a
/// warm-up, the site must be in contact (contact.force, vr 150-151) before and after.
fn bench_site(
    group: &mut criterion::BenchmarkGroup<'_, criterion::measurement::WallTime>,
    site: &Raw,
    id: &str,
    extra: u32,
    u: [f64; 4],
    warmup: usize,
) {
    let ins = [0u32, 1, 2, 3];
    let outs: Vec<u32> = (100..=116).chain(150..150 + extra).collect();
    let mut yo = vec![0.0; outs.len()];
    let mut t = 0.0;
    // Checked steps first: the benchmark's steps only debug-assert.
    for _ in 0..=warmup {
        site.step(&ins, &u, t, 1e-3, &outs, &mut yo);
        t += 1e-3;
    }
    assert!(site.sink.is_empty(), "{id}: {:?}", site.sink.messages());
    let in_contact = |yo: &[f64]| yo[17].hypot(yo[18]) > 1.0;
    if warmup > 0 {
        assert!(
            in_contact(&yo),
            "{id}: not in contact after warm-up: {yo:?}"
        );
    }
    let mut k = 0u64;
    group.bench_function(
        format!(
            "FMU {id}: set 4, doStep (10 internal steps), get {}",
            outs.len()
        ),
        |b| {
            b.iter(|| {
                k += 1;
                let w = 1e-3 * (k % 17) as f64;
                site.step(
                    &ins,
                    &[u[0] + w, u[1], u[2], u[3] + w],
                    t,
                    1e-3,
                    &outs,
                    &mut yo,
                );
                t += 1e-3;
            })
        },
    );
    assert!(site.sink.is_empty(), "{id}: {:?}", site.sink.messages());
    if warmup > 0 {
        assert!(
            in_contact(&yo),
            "{id}: contact lost during the benchmark: {yo:?}"
        );
    }
}

fn benches(c: &mut Criterion) {
    let path = support::packaged();
    let fmu = Raw::open(path);
    let described = fmi2_import::Fmu::open(path).unwrap();
    let vrs = |causality: &str| -> Vec<u32> {
        let names = support::names_of(&described, causality);
        names.iter().map(|n| described.vr(n).unwrap()).collect()
    };
    let (inputs, outputs) = (vrs("input"), vrs("output"));
    assert_eq!((inputs.len(), outputs.len()), (24, 18));
    let mut base = [0.0; 24];
    // SAFETY: a live instance; arrays of 24.
    unsafe {
        assert_eq!(
            fmu.f.fmi2GetReal.unwrap()(fmu.c, inputs.as_ptr(), 24, base.as_mut_ptr()),
            fmi2OK
        );
    }
    let mut group = c.benchmark_group("co-simulation step (1 ms)");
    group.sample_size(60);
    group.measurement_time(std::time::Duration::from_secs(4));

    let mut u = [0.0; 24];
    let mut y = [0.0; 18];
    let (mut k, mut t) = (0u64, 0.0);
    group.bench_function("FMU dob_teleop: set 24, doStep, get 18", |b| {
        b.iter(|| {
            k += 1;
            inputs_at(&base, k, &mut u);
            fmu.step(&inputs, &u, t, 1e-3, &outputs, &mut y);
            t += 1e-3;
        })
    });
    assert!(fmu.sink.is_empty(), "{:?}", fmu.sink.messages());
    if let Some(p) = std::env::var_os("FMU_STEP_BASELINE") {
        let other = Raw::open(std::path::Path::new(&p));
        let (mut k, mut t) = (0u64, 0.0);
        group.bench_function(
            "FMU_STEP_BASELINE dob_teleop: set 24, doStep, get 18",
            |b| {
                b.iter(|| {
                    k += 1;
                    inputs_at(&base, k, &mut u);
                    other.step(&inputs, &u, t, 1e-3, &outputs, &mut y);
                    t += 1e-3;
                })
            },
        );
    }

    // The plant site FMUs (packaged next to dob_teleop.fmu): set f and tau, doStep(1 ms) =
    // 10 internal steps of the paper's 1e-4 s (RK4 on the analytic sites, one rapier pipeline
    // call each on the rapier ones), get every output. Value references as documented in
    // plant-fmu's table: inputs 0-3, outputs 100-116 (+ 150-152 on the slave), the same for
    // both backends. Free arm: the start values (the paper's), a small varying command.
    for (id, extra) in [
        ("master_site", 0u32),
        ("slave_site", 3),
        ("master_site_rapier", 0),
        ("slave_site_rapier", 3),
    ] {
        let site = Raw::open(&path.with_file_name(format!("{id}.fmu")));
        bench_site(&mut group, &site, id, extra, [1.0, -2.0, 0.1, 0.0], 0);
    }
    // The rapier slave in contact: the rigid wall of scenarios/contact-rigid.toml (0.1 m to
    // the right of the tip) with gravity 0, pushed by f = (30, 0) N: after 0.5 s the tip rests
    // against the wall, and the command holds it there (checked before and after).
    let contact =
        teleop_sim::scenario::Scenario::<2, TwoLink>::load(std::path::Path::new(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../scenarios/contact-rigid.toml"
        )))
        .expect("the contact scenario");
    let mut starts = plant_fmu::start_values(
        &contact,
        teleop_sim::plant::Side::Slave,
        plant_fmu::Backend::Rapier,
    )
    .expect("start values");
    starts.retain(|(n, _)| n != "gravity");
    starts.push(("gravity".into(), modeldesc::Start::Real(0.0)));
    let site = Raw::open_with(&path.with_file_name("slave_site_rapier.fmu"), &starts);
    bench_site(
        &mut group,
        &site,
        "slave_site_rapier (wall contact)",
        3,
        [30.0, 0.0, 0.0, 0.0],
        500,
    );

    let ctl = controller();
    let mut st = ControllerState::initial(&measurement(&base, 0), &measurement(&base, 12));
    let mut k = 0u64;
    group.bench_function("native: evaluate + advance", |b| {
        b.iter(|| {
            k += 1;
            inputs_at(&base, k, &mut u);
            let (m, s) = (measurement(&u, 0), measurement(&u, 12));
            let ev = ctl.evaluate(&st, &m, &s).unwrap();
            st = ctl.advance(&st, &m, &s, &ev, 1e-3).unwrap();
            black_box(&ev);
        })
    });
    let mut k = 0u64;
    group.bench_function(
        "native: evaluate + advance + evaluate (the FMU's work)",
        |b| {
            b.iter(|| {
                k += 1;
                inputs_at(&base, k, &mut u);
                let (m, s) = (measurement(&u, 0), measurement(&u, 12));
                let ev = ctl.evaluate(&st, &m, &s).unwrap();
                st = ctl.advance(&st, &m, &s, &ev, 1e-3).unwrap();
                black_box(ctl.evaluate(&st, &m, &s).unwrap());
            })
        },
    );

    match std::env::var_os("FMI_REFERENCE_FEEDTHROUGH") {
        None => eprintln!(
            "FMI_REFERENCE_FEEDTHROUGH is not set: the Reference-FMUs Feedthrough reference is \
             skipped (set it to the path of Feedthrough.fmu)"
        ),
        Some(p) => {
            let ft = Raw::open(std::path::Path::new(&p));
            // Float64_continuous_input/_output and Float64_discrete_input/_output.
            let (ins, outs) = ([7u32, 9], [8u32, 10]);
            let mut u2 = [0.0; 2];
            let mut y2 = [0.0; 2];
            let (mut k, mut t) = (0u64, 0.0);
            group.bench_function("C Reference-FMUs Feedthrough: set 2, doStep, get 2", |b| {
                b.iter(|| {
                    k += 1;
                    u2 = [k as f64 * 1e-3, 0.5];
                    ft.step(&ins, &u2, t, 1e-3, &outs, &mut y2);
                    t += 1e-3;
                })
            });
            assert!(ft.sink.is_empty(), "{:?}", ft.sink.messages());
        }
    }
    group.finish();
}

criterion_group!(fmu_step, benches);
criterion_main!(fmu_step);
