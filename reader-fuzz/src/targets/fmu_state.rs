//! Serialized FMU states through the layer's decoder (`fmi2DeSerializeFMUstate` of the safe
//! instance API, the code behind the C function), then restored and stepped: for the
//! controller FMUs and the analytic site FMUs (the rapier sites do not serialize).
//!
//! The seeds are states each model serializes in several life cycles (instantiated, in
//! initialization mode, after steps, terminated); mutations change the life cycle, a real,
//! a flag or the length, and reseal the checksum in most cases so that the layer's and the
//! model's checks behind it are reached.

use crate::driver::{INTERESTING_REALS, Target, Verdict, mutate_bytes};
use fmi_fuzz::rng::Rng;
use fmi2_export::fmu_state::crc32;
use fmi2_export::{Environment, Instance, Model, Status};
use std::marker::PhantomData;

/// The serialized states of model `M`.
pub struct FmuStates<M> {
    name: &'static str,
    seeds: Vec<Vec<u8>>,
    model: PhantomData<fn() -> M>,
}

fn instance<M: Model>() -> Instance<M> {
    let env = Environment {
        instance_name: "reader-fuzz".into(),
        resource_location: None,
        logging_on: true,
    };
    Instance::<M>::instantiate(env, M::description().guid()).unwrap_or_else(|e| panic!("{e}"))
}

fn serialized<M: Model>(i: &mut Instance<M>) -> Vec<u8> {
    let mut h = None;
    assert_eq!(
        i.get_fmu_state(&mut h),
        Status::Ok,
        "{:?}",
        i.take_messages()
    );
    let h = h.unwrap_or_else(|| panic!("no state"));
    assert_eq!(i.serialize_fmu_state(h, usize::MAX), Status::Ok);
    i.serialized().to_vec()
}

impl<M: Model> FmuStates<M> {
    /// States of `M` in four life cycles.
    pub fn new(name: &'static str) -> Self {
        let mut i = instance::<M>();
        let mut seeds = vec![serialized(&mut i)];
        assert_eq!(i.setup_experiment(None, 0.5, Some(3.0)), Status::Ok);
        assert_eq!(i.enter_initialization_mode(), Status::Ok);
        seeds.push(serialized(&mut i));
        assert!(
            i.exit_initialization_mode().is_success(),
            "{:?}",
            i.take_messages()
        );
        for _ in 0..5 {
            let t = i.time();
            assert!(
                i.do_step(t, 1e-3, false).is_success(),
                "{:?}",
                i.take_messages()
            );
        }
        seeds.push(serialized(&mut i));
        assert_eq!(i.terminate(), Status::Ok);
        seeds.push(serialized(&mut i));
        Self {
            name,
            seeds,
            model: PhantomData,
        }
    }
}

/// Where the layer's payload starts: magic 8, version 2, GUID length 1, the GUID, length 4.
fn payload_at(b: &[u8]) -> usize {
    b.get(10).map_or(0, |g| 15 + usize::from(*g))
}

impl<M: Model> Target for FmuStates<M> {
    fn name(&self) -> &'static str {
        self.name
    }

    fn seeds(&self) -> &[Vec<u8>] {
        &self.seeds
    }

    fn mutate(&self, input: &[u8], rng: &mut Rng) -> Vec<u8> {
        let p = payload_at(input);
        let mut b = input.to_vec();
        if b.len() < p + 30 {
            return mutate_bytes(input, rng);
        }
        let body = b.len() - 4 - p;
        // The layer's fields (28 bytes) and at least one real after them, else bytes only.
        if body < 36 {
            return mutate_bytes(input, rng);
        }
        match rng.below(6) {
            // The life cycle, any code (8 states and beyond).
            0 => b[p] = rng.below(10) as u8,
            // A real of the layer (time, start, stop) or of the model, 8-byte aligned in both.
            1 | 2 => {
                let at = if rng.chance(0.3) {
                    p + *rng.pick(&[1, 9, 18])
                } else {
                    p + 28 + 8 * rng.index((body - 28) / 8)
                };
                if at + 8 <= b.len() - 4 {
                    b[at..at + 8].copy_from_slice(&rng.pick(&INTERESTING_REALS).to_le_bytes());
                }
            }
            // A flag byte (the model payloads end with their flags).
            3 => {
                let at = p + body - 1 - rng.index(8.min(body));
                b[at] = rng.below(3) as u8;
            }
            4 => b[p + rng.index(body)] ^= 1 << rng.below(8),
            _ => {
                b = mutate_bytes(&b, rng);
                if rng.chance(0.5) && b.len() >= p + 4 {
                    let len = (b.len() - p - 4) as u32;
                    b[p - 4..p].copy_from_slice(&len.to_le_bytes());
                }
            }
        }
        if rng.chance(0.9) && b.len() >= 4 {
            let n = b.len() - 4;
            let crc = crc32(&b[..n]);
            b[n..].copy_from_slice(&crc.to_le_bytes());
        }
        b
    }

    /// An accepted state promises a restore, a step and outputs that are finite, or errors
    /// with a message; never `fmi2Fatal` (a panic inside the model).
    fn read(&self, input: &[u8]) -> Verdict {
        let mut i = instance::<M>();
        let refused = |i: &mut Instance<M>, s: Status| {
            let m = i.take_messages();
            if s == Status::Fatal {
                Verdict::Broken(format!("fmi2Fatal: {m:?}"))
            } else {
                Verdict::Refused(m.last().map(|m| m.text.clone()).unwrap_or_default())
            }
        };
        let mut h = None;
        let s = i.deserialize_fmu_state(input, &mut h);
        if !s.is_success() {
            return refused(&mut i, s);
        }
        let Some(h) = h else {
            return Verdict::Broken("accepted without a state".into());
        };
        let s = i.set_fmu_state(h);
        if !s.is_success() {
            return refused(&mut i, s);
        }
        let reals: Vec<u32> = M::description()
            .variables()
            .iter()
            .filter(|v| v.kind == modeldesc::ScalarType::Real)
            .map(|v| v.value_reference)
            .collect();
        let mut values = vec![0.0; reals.len()];
        let s = i.get_real(&reals, &mut values);
        if s.is_success() && values.iter().any(|v| !v.is_finite()) {
            return Verdict::Broken(format!("a non-finite output after restore: {values:?}"));
        }
        let t = i.time();
        let s = i.do_step(t, 1e-3, false);
        if s == Status::Fatal {
            return refused(&mut i, s);
        }
        Verdict::Accepted
    }
}

/// A target per serializing model.
pub fn all() -> Vec<Box<dyn Target>> {
    vec![
        Box::new(FmuStates::<controller_fmu::ControllerModel>::new(
            "fmu-state dob_teleop",
        )),
        Box::new(FmuStates::<controller_fmu::ThreeLinkModel>::new(
            "fmu-state dob_teleop_3link",
        )),
        Box::new(FmuStates::<plant_fmu::MasterSiteModel>::new(
            "fmu-state master_site",
        )),
        Box::new(FmuStates::<plant_fmu::SlaveSiteModel>::new(
            "fmu-state slave_site",
        )),
        Box::new(FmuStates::<plant_fmu::MasterSite3LinkModel>::new(
            "fmu-state master_site_3link",
        )),
        Box::new(FmuStates::<plant_fmu::SlaveSite3LinkModel>::new(
            "fmu-state slave_site_3link",
        )),
    ]
}
