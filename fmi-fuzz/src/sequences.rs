//! Valid call sequences built from the model description: the memcheck cycle harness and
//! the per-thread sequences of the determinism check. Both go through the executor, so every
//! call is also checked against the invariants.

use crate::action::*;
use crate::fmu::FmuFile;
use crate::rng::Rng;
use fmi2_import::ScalarType;

fn valid_instantiate(slot: u8, name: &str, logging_on: bool) -> Call {
    Call::Instantiate {
        slot,
        name: Some(name.to_owned()),
        fmu_type: fmi2_sys::fmi2CoSimulation,
        guid: Guid::Correct,
        resources: Resources::Unpacked,
        callbacks: Callbacks::FULL,
        visible: false,
        logging_on,
    }
}

fn setup(slot: u8) -> Vec<Call> {
    vec![
        Call::SetupExperiment {
            inst: Some(slot),
            tolerance_defined: 0,
            tolerance: R(0.0),
            start: R(0.0),
            stop_defined: 0,
            stop: R(0.0),
        },
        Call::EnterInitializationMode { inst: Some(slot) },
    ]
}

/// The Real inputs with their start values (0 when none is given).
fn inputs(fmu: &FmuFile) -> (Vec<u32>, Vec<f64>) {
    fmu.of_kind(ScalarType::Real)
        .filter(|v| v.causality == "input")
        .map(|v| (v.vr, v.real_start().unwrap_or(0.0)))
        .unzip()
}

fn reals(fmu: &FmuFile, causality: Option<&str>) -> Vec<u32> {
    fmu.of_kind(ScalarType::Real)
        .filter(|v| causality.is_none_or(|c| v.causality == c))
        .map(|v| v.vr)
        .collect()
}

fn set_inputs(slot: u8, vrs: &[u32], values: Vec<f64>) -> Call {
    Call::SetReal {
        inst: Some(slot),
        vrs: Refs::List(vrs.to_vec()),
        values: Vals::List(values.into_iter().map(R).collect()),
    }
}

fn step(slot: u8, h: f64) -> Call {
    Call::DoStep {
        inst: Some(slot),
        t: TimeArg::Current,
        h: StepArg::Abs(R(h)),
        no_set_prior: 0,
    }
}

fn get_all(slot: u8, vrs: &[u32]) -> Call {
    Call::GetReal {
        inst: Some(slot),
        vrs: Refs::List(vrs.to_vec()),
        out: Out::Canary,
    }
}

/// One cycle of the memcheck harness: instantiate, setup, initialize (inputs at their start
/// values), three 1 ms steps each followed by reading every Real, free.
pub fn cycle(fmu: &FmuFile) -> Vec<Action> {
    let (in_vrs, starts) = inputs(fmu);
    let all = reals(fmu, None);
    let mut calls = vec![valid_instantiate(0, "cycle", false)];
    calls.extend(setup(0));
    calls.push(set_inputs(0, &in_vrs, starts.clone()));
    calls.push(Call::ExitInitializationMode { inst: Some(0) });
    for _ in 0..3 {
        calls.push(set_inputs(0, &in_vrs, starts.clone()));
        calls.push(step(0, 1e-3));
        calls.push(get_all(0, &all));
    }
    calls.push(Call::FreeInstance { inst: Some(0) });
    calls.into_iter().map(Action::new).collect()
}

/// The sequence of one determinism thread: two instances driven in lockstep for `steps`
/// steps of 1 ms with inputs at their start values perturbed by up to 0.1 % (from `seed`),
/// reading every Real after each step; directional derivatives every 10 steps (if provided);
/// an FMU state taken at a third and restored at two thirds of the run, also through a
/// serialize / deserialize round trip (if the capabilities allow).
pub fn determinism(fmu: &FmuFile, seed: u64, steps: usize) -> Vec<Action> {
    let caps = fmu.capabilities;
    let mut rng = Rng::new(seed);
    let (in_vrs, starts) = inputs(fmu);
    let all = reals(fmu, None);
    let outputs = reals(fmu, Some("output"));
    let slots = [0u8, 1];
    let mut calls = Vec::new();
    for s in slots {
        calls.push(valid_instantiate(s, &format!("thread{seed}-{s}"), true));
        calls.extend(setup(s));
    }
    let perturbed = |rng: &mut Rng| -> Vec<f64> {
        starts
            .iter()
            .map(|x| x + 1e-3 * rng.uniform(-1.0, 1.0) * x.abs().max(1.0))
            .collect()
    };
    for s in slots {
        calls.push(set_inputs(s, &in_vrs, perturbed(&mut rng)));
        calls.push(Call::ExitInitializationMode { inst: Some(s) });
    }
    let handle = |s: u8, k: u32| 1000 * (s as u32 + 1) + k;
    for k in 0..steps {
        for s in slots {
            calls.push(set_inputs(s, &in_vrs, perturbed(&mut rng)));
            calls.push(step(s, 1e-3));
            calls.push(get_all(s, &all));
            if caps.directional_derivative && k % 10 == 0 && !in_vrs.is_empty() {
                let n = in_vrs.len().min(6);
                calls.push(Call::GetDirectionalDerivative {
                    inst: Some(s),
                    unknowns: Refs::List(outputs.clone()),
                    knowns: Refs::List(in_vrs[..n].to_vec()),
                    seeds: Vals::List((0..n).map(|_| R(rng.uniform(-1.0, 1.0))).collect()),
                    layout: DdLayout::Separate,
                });
            }
            if caps.get_and_set_state && k == steps / 3 {
                calls.push(Call::GetFMUstate {
                    inst: Some(s),
                    target: Slot::Fresh(handle(s, 0)),
                });
            }
            if caps.get_and_set_state && k == 2 * steps / 3 {
                let state = StateRef::Handle(handle(s, 0));
                calls.push(Call::SetFMUstate {
                    inst: Some(s),
                    state,
                });
                if caps.serialize_state {
                    calls.push(Call::SerializeFMUstate {
                        inst: Some(s),
                        state,
                        blob: handle(s, 0),
                        size: SizeArg::Exact,
                    });
                    calls.push(Call::DeSerializeFMUstate {
                        inst: Some(s),
                        source: Blob::Saved {
                            blob: handle(s, 0),
                            mutation: Mutation::None,
                        },
                        target: Slot::Fresh(handle(s, 1)),
                    });
                    let copy = StateRef::Handle(handle(s, 1));
                    calls.push(Call::SetFMUstate {
                        inst: Some(s),
                        state: copy,
                    });
                    calls.push(Call::FreeFMUstate {
                        inst: Some(s),
                        target: Slot::Existing(copy),
                    });
                }
                calls.push(Call::FreeFMUstate {
                    inst: Some(s),
                    target: Slot::Existing(state),
                });
            }
        }
    }
    for s in slots {
        calls.push(Call::Terminate { inst: Some(s) });
        calls.push(Call::FreeInstance { inst: Some(s) });
    }
    calls.into_iter().map(Action::new).collect()
}
