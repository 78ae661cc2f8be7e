//! The random call-sequence generator: from a seed and the tracked world, the next action.
//!
//! About 70 % of the calls are "progress" calls, drawn among the functions the tracked state
//! allows (so instances reach every state: initialization, steps, termination, errors, resets,
//! restores), the rest uniformly among all 34 functions (out-of-order life cycles). About a
//! fifth of the calls get one corrupted argument: NULL, short, aliased or garbage arrays,
//! unknown, duplicate or wrong-type value references, NaN / ±∞ / huge / subnormal values,
//! stale and foreign FMU-state pointers, too-small serialization buffers, mutated
//! serializations, skipped or repeated communication points, steps past the stop time, huge
//! and negative step sizes, invalid instantiation arguments. Every length declared to the FMU
//! is backed by host memory of that length (the executor guarantees it).

use crate::action::*;
use crate::executor::{MAX_SLOTS, World};
use crate::fmu::{Capabilities, FmuFile};
use crate::oracle::{self, Func, Life};
use crate::rng::Rng;
use fmi2_import::ScalarType;

/// Variables of one type, by role.
#[derive(Debug, Clone, Default)]
struct Typed {
    all: Vec<u32>,
    before_init: Vec<(u32, f64)>,
    after_init: Vec<(u32, f64)>,
    inputs: Vec<u32>,
    outputs: Vec<u32>,
}

fn typed(fmu: &FmuFile, kind: ScalarType) -> Typed {
    let mut t = Typed::default();
    for v in fmu.of_kind(kind) {
        t.all.push(v.vr);
        let start = v.real_start().unwrap_or(0.0);
        if v.settable_before_init() {
            t.before_init.push((v.vr, start));
        }
        if v.settable_after_init() {
            t.after_init.push((v.vr, start));
        }
        match v.causality.as_str() {
            "input" => t.inputs.push(v.vr),
            "output" => t.outputs.push(v.vr),
            _ => {}
        }
    }
    t
}

/// Special Real values: the ones FMUs get wrong.
const SPECIAL: [f64; 14] = [
    f64::NAN,
    f64::INFINITY,
    f64::NEG_INFINITY,
    1e300,
    -1e300,
    f64::MAX,
    f64::MIN,
    1e154,
    5e-324,
    1e-310,
    -0.0,
    1e20,
    -1e20,
    1e6,
];

/// The generator.
#[derive(Debug, Clone)]
pub struct Generator {
    rng: Rng,
    real: Typed,
    int: Typed,
    boolean: Typed,
    string: Typed,
    caps: Capabilities,
    categories: Vec<String>,
    max_vr: u32,
    max_instances: usize,
    next_handle: u32,
    next_blob: u32,
    names: u64,
}

impl Generator {
    /// A generator for `fmu` seeded with `seed`.
    pub fn new(fmu: &FmuFile, seed: u64) -> Self {
        let caps = fmu.capabilities;
        Self {
            rng: Rng::new(seed),
            real: typed(fmu, ScalarType::Real),
            int: typed(fmu, ScalarType::Integer),
            boolean: typed(fmu, ScalarType::Boolean),
            string: typed(fmu, ScalarType::String),
            caps,
            categories: fmu.log_categories.clone(),
            max_vr: fmu.max_vr(),
            max_instances: if caps.only_one_instance { 1 } else { 5 },
            next_handle: 0,
            next_blob: 0,
            names: 0,
        }
    }

    /// The next action for the current world.
    pub fn next(&mut self, world: &World) -> Action {
        let live = world.live_slots();
        let free = (0..MAX_SLOTS as u8).find(|s| world.instance(*s).is_none());
        if let Some(slot) = free
            && (live.is_empty() || (live.len() < self.max_instances && self.rng.chance(0.03)))
        {
            return Action::new(self.instantiate(slot));
        }
        if self.rng.chance(0.01) {
            let call = if self.rng.chance(0.5) {
                Call::GetVersion
            } else {
                Call::GetTypesPlatform
            };
            return Action::new(call);
        }
        let slot = *self.rng.pick(&live);
        let life = world.instance(slot).and_then(|m| m.model.life);
        // At a defined stop time, stepping on is the interesting call.
        let at_stop = world.instance(slot).is_some_and(|m| {
            m.model
                .stop
                .is_some_and(|s| m.model.time >= s - 1e-9 * s.abs().max(1.0))
        });
        let func = if life == Some(Life::StepComplete) && at_stop && self.rng.chance(0.5) {
            Func::DoStep
        } else if self.rng.chance(0.7) {
            self.progress(life)
        } else {
            *self.rng.pick(&INSTANCE_FUNCTIONS)
        };
        let inst = if self.rng.chance(0.01) {
            None
        } else {
            Some(slot)
        };
        let corrupt = self.rng.chance(0.2);
        let call = self.call(func, inst, slot, life, corrupt, world);
        let reenter = (self.rng.chance(0.06) && func != Func::FreeInstance).then(|| self.recall());
        Action { call, reenter }
    }

    /// A function the state allows, weighted towards the main co-simulation loop.
    fn progress(&mut self, life: Option<Life>) -> Func {
        let Some(life) = life else {
            return if self.rng.chance(0.7) {
                Func::Reset
            } else {
                Func::FreeInstance
            };
        };
        let boost = |f: Func| match (life, f) {
            (
                Life::Error | Life::Terminated | Life::StepFailed | Life::StepCanceled,
                Func::Reset,
            ) => 6.0,
            (Life::Error, Func::SetFMUstate) => 3.0,
            (Life::Fatal, Func::FreeInstance) => 10.0,
            _ => 1.0,
        };
        let weights: Vec<f64> = INSTANCE_FUNCTIONS
            .iter()
            .map(|&f| {
                let supported = !oracle::unsupported(f, &self.caps);
                if oracle::allowed(f, life) && supported {
                    weight(f) * boost(f)
                } else {
                    0.0
                }
            })
            .collect();
        if weights.iter().all(|w| *w <= 0.0) {
            return Func::FreeInstance;
        }
        INSTANCE_FUNCTIONS[self.rng.weighted(&weights)]
    }

    fn name(&mut self) -> String {
        self.names += 1;
        format!("fuzz{}", self.names)
    }

    fn instantiate(&mut self, slot: u8) -> Call {
        let mut name = Some(self.name());
        let mut fmu_type = fmi2_sys::fmi2CoSimulation;
        let mut guid = Guid::Correct;
        let mut resources = Resources::Unpacked;
        let mut callbacks = Callbacks::FULL;
        if self.rng.chance(0.25) {
            match self.rng.below(13) {
                0 => name = None,
                1 => name = Some(String::new()),
                2 => name = Some(" \t ".into()),
                3 => name = Some(format!("{}%s%d%n%%", self.name())),
                4 => name = Some("n".repeat(2000)),
                5 => guid = Guid::Null,
                6 => guid = Guid::Text("{00000000-0000-0000-0000-000000000000}".into()),
                7 => guid = Guid::Text(String::new()),
                8 => {
                    fmu_type = if self.caps.model_exchange {
                        7
                    } else {
                        fmi2_sys::fmi2ModelExchange
                    }
                }
                9 => callbacks.null_struct = true,
                10 => callbacks.logger = false,
                11 => {
                    if self.caps.no_memory_management {
                        callbacks.memory = false;
                    } else {
                        callbacks.step_finished = false;
                    }
                }
                _ => {
                    resources = if self.rng.chance(0.5) {
                        Resources::Null
                    } else {
                        Resources::Text("not a URI %s".into())
                    }
                }
            }
        }
        Call::Instantiate {
            slot,
            name,
            fmu_type,
            guid,
            resources,
            callbacks,
            visible: self.rng.chance(0.2),
            logging_on: self.rng.chance(0.3),
        }
    }

    fn recall(&mut self) -> ReCall {
        match self.rng.below(3) {
            0 if !self.real.all.is_empty() => ReCall::GetReal {
                vr: *self.rng.pick(&self.real.all),
            },
            1 if !self.real.after_init.is_empty() => {
                let (vr, start) = *self.rng.pick(&self.real.after_init);
                ReCall::SetReal {
                    vr,
                    value: R(self.near(start)),
                }
            }
            _ => ReCall::GetRealStatus,
        }
    }

    /// A value near `start` (relative perturbation up to 1 %).
    fn near(&mut self, start: f64) -> f64 {
        if self.rng.chance(0.3) {
            return start;
        }
        start + self.rng.uniform(-0.01, 0.01) * start.abs().max(1.0)
    }

    fn special(&mut self) -> f64 {
        *self.rng.pick(&SPECIAL)
    }

    /// A random subset (1..=max elements, in random order, without repetition) of `from`.
    fn subset(&mut self, from: &[u32], max: usize) -> Vec<u32> {
        if from.is_empty() {
            return Vec::new();
        }
        let n = if self.rng.chance(0.1) {
            from.len()
        } else {
            1 + self.rng.index(from.len().min(max))
        };
        let mut pool = from.to_vec();
        let mut out = Vec::with_capacity(n);
        for _ in 0..n {
            let i = self.rng.index(pool.len());
            out.push(pool.swap_remove(i));
        }
        out
    }

    /// A value-reference list with one corruption.
    fn corrupt_refs(&mut self, good: Vec<u32>, wrong_type: &[u32]) -> Refs {
        let mut v = good;
        match self.rng.below(6) {
            0 => v.push(self.max_vr.saturating_add(1 + self.rng.below(1000) as u32)),
            1 => v.push(u32::MAX),
            2 => {
                if let Some(&x) = v.first() {
                    v.push(x);
                    v.push(x);
                }
            }
            3 if !wrong_type.is_empty() => v.push(*self.rng.pick(wrong_type)),
            4 => return Refs::Null(1 + self.rng.index(4)),
            _ => return Refs::List(Vec::new()),
        }
        Refs::List(v)
    }

    fn output_mode(&mut self, corrupt: bool) -> Out {
        if corrupt && self.rng.chance(0.5) {
            if self.rng.chance(0.5) {
                Out::Null
            } else {
                Out::AliasRefs
            }
        } else if self.rng.chance(0.3) {
            Out::Uninit
        } else {
            Out::Canary
        }
    }

    fn other_types(&self, kind: ScalarType) -> Vec<u32> {
        let mut v = Vec::new();
        for (k, t) in [
            (ScalarType::Real, &self.real),
            (ScalarType::Integer, &self.int),
            (ScalarType::Boolean, &self.boolean),
            (ScalarType::String, &self.string),
        ] {
            if k != kind {
                v.extend(&t.all);
            }
        }
        v
    }

    fn get_refs(&mut self, kind: ScalarType, corrupt: bool) -> (Refs, Out) {
        let all = self.typed(kind).all.clone();
        let good = self.subset(&all, 8);
        let out = self.output_mode(corrupt);
        let refs = if corrupt && (out == Out::Canary || self.rng.chance(0.5)) {
            let wrong = self.other_types(kind);
            self.corrupt_refs(good, &wrong)
        } else {
            Refs::List(good)
        };
        // nvr = 0 with NULL arrays is valid: exercise it.
        if refs.is_empty() && self.rng.chance(0.5) {
            return (Refs::Null(0), Out::Null);
        }
        (refs, out)
    }

    fn typed(&self, kind: ScalarType) -> &Typed {
        match kind {
            ScalarType::Real => &self.real,
            ScalarType::Boolean => &self.boolean,
            ScalarType::String => &self.string,
            _ => &self.int,
        }
    }

    /// Settable variables of `kind` for `life`, with a corrupted choice when asked.
    fn set_refs(
        &mut self,
        kind: ScalarType,
        life: Option<Life>,
        corrupt: bool,
    ) -> (Refs, Vec<f64>) {
        let settable = match life {
            Some(Life::Instantiated | Life::InitializationMode) => {
                self.typed(kind).before_init.clone()
            }
            _ => self.typed(kind).after_init.clone(),
        };
        let vrs: Vec<u32> = settable.iter().map(|p| p.0).collect();
        let chosen = self.subset(&vrs, 8);
        let starts: Vec<f64> = chosen
            .iter()
            .map(|vr| settable.iter().find(|p| p.0 == *vr).map_or(0.0, |p| p.1))
            .collect();
        if corrupt && self.rng.chance(0.5) {
            let mut wrong = self.typed(kind).outputs.clone();
            wrong.extend(self.other_types(kind));
            let refs = self.corrupt_refs(chosen, &wrong);
            let n = refs.len();
            let starts = (0..n)
                .map(|i| starts.get(i).copied().unwrap_or(0.0))
                .collect();
            return (refs, starts);
        }
        (Refs::List(chosen), starts)
    }

    fn live_handles(&self, world: &World, slot: u8, own: bool) -> Vec<u32> {
        world
            .handles
            .iter()
            .filter(|(_, h)| h.alive && (!own || h.owner == Some(slot)))
            .map(|(id, _)| *id)
            .collect()
    }

    fn bad_state(&mut self, world: &World) -> StateRef {
        let stale: Vec<u32> = world
            .handles
            .iter()
            .filter(|(_, h)| !h.alive)
            .map(|(id, _)| *id)
            .collect();
        match self.rng.below(3) {
            0 if !stale.is_empty() => StateRef::Handle(*self.rng.pick(&stale)),
            1 => StateRef::Foreign(*self.rng.pick(&[0u8, 0xff, 0x44, 0x5a])),
            _ => StateRef::Null,
        }
    }

    /// A live state of `slot` (sometimes of another instance), or an invalid one if none.
    fn good_state(&mut self, world: &World, slot: u8) -> Option<StateRef> {
        let own = self.live_handles(world, slot, true);
        let any = self.live_handles(world, slot, false);
        if !any.is_empty() && (own.is_empty() || self.rng.chance(0.05)) && self.rng.chance(0.5) {
            return Some(StateRef::Handle(*self.rng.pick(&any)));
        }
        (!own.is_empty()).then(|| StateRef::Handle(*self.rng.pick(&own)))
    }

    fn state_arg(&mut self, world: &World, slot: u8, corrupt: bool) -> StateRef {
        if !corrupt && let Some(s) = self.good_state(world, slot) {
            return s;
        }
        self.bad_state(world)
    }

    fn fresh(&mut self) -> Slot {
        self.next_handle += 1;
        Slot::Fresh(self.next_handle)
    }

    fn time_step(&mut self) -> f64 {
        match self.rng.below(4) {
            0 | 1 => 1e-3,
            2 => 1e-4,
            _ => self.rng.uniform(1e-5, 2e-2),
        }
    }

    #[allow(clippy::too_many_lines)] // one arm per FMI function
    fn call(
        &mut self,
        func: Func,
        inst: Option<u8>,
        slot: u8,
        life: Option<Life>,
        corrupt: bool,
        world: &World,
    ) -> Call {
        let model = world.instance(slot).map(|m| m.model);
        match func {
            Func::FreeInstance => Call::FreeInstance { inst },
            Func::SetDebugLogging => {
                let mut categories: Vec<Option<String>> = if self.rng.chance(0.4) {
                    Vec::new()
                } else {
                    let n = 1 + self.rng.index(self.categories.len().max(1));
                    (0..n)
                        .filter(|_| !self.categories.is_empty())
                        .map(|_| Some(self.rng.pick(&self.categories).clone()))
                        .collect()
                };
                let mut null_array = false;
                if corrupt {
                    match self.rng.below(4) {
                        0 => categories.push(Some("noSuchCategory".into())),
                        1 => categories.push(Some("%s%n%d".into())),
                        2 => categories.push(None),
                        _ => {
                            null_array = true;
                            categories.push(Some("logAll".into()));
                        }
                    }
                }
                Call::SetDebugLogging {
                    inst,
                    // Mostly on: silencing an instance suspends the message check for it.
                    logging_on: if self.rng.chance(0.85) { 1 } else { 0 },
                    categories,
                    null_array,
                }
            }
            Func::SetupExperiment => {
                let start = match self.rng.below(3) {
                    0 | 1 => 0.0,
                    _ => self.rng.uniform(-5.0, 5.0),
                };
                let stop_defined = self.rng.chance(0.4);
                let mut stop = start + self.rng.uniform(0.005, 0.3);
                let mut start_v = start;
                let mut tolerance = 1e-6;
                if corrupt {
                    match self.rng.below(4) {
                        0 => start_v = self.special(),
                        1 => stop = start - 1.0,
                        2 => stop = f64::NAN,
                        _ => tolerance = if self.rng.chance(0.5) { -1.0 } else { f64::NAN },
                    }
                }
                Call::SetupExperiment {
                    inst,
                    tolerance_defined: self.rng.chance(0.5) as i32,
                    tolerance: R(tolerance),
                    start: R(start_v),
                    stop_defined: (stop_defined || corrupt) as i32,
                    stop: R(stop),
                }
            }
            Func::EnterInitializationMode => Call::EnterInitializationMode { inst },
            Func::ExitInitializationMode => Call::ExitInitializationMode { inst },
            Func::Terminate => Call::Terminate { inst },
            Func::Reset => Call::Reset { inst },
            Func::CancelStep => Call::CancelStep { inst },
            Func::GetReal | Func::GetInteger | Func::GetBoolean | Func::GetString => {
                let kind = match func {
                    Func::GetReal => ScalarType::Real,
                    Func::GetInteger => ScalarType::Integer,
                    Func::GetBoolean => ScalarType::Boolean,
                    _ => ScalarType::String,
                };
                let (vrs, out) = self.get_refs(kind, corrupt);
                match func {
                    Func::GetReal => Call::GetReal { inst, vrs, out },
                    Func::GetInteger => Call::GetInteger { inst, vrs, out },
                    Func::GetBoolean => Call::GetBoolean { inst, vrs, out },
                    _ => Call::GetString { inst, vrs, out },
                }
            }
            Func::SetReal => {
                let (vrs, starts) = self.set_refs(ScalarType::Real, life, corrupt);
                let mut values: Vec<R> = starts.iter().map(|s| R(self.near(*s))).collect();
                if corrupt && !values.is_empty() && self.rng.chance(0.7) {
                    let i = self.rng.index(values.len());
                    values[i] = R(self.special());
                }
                let values = if corrupt && self.rng.chance(0.1) {
                    Vals::Null
                } else {
                    Vals::List(values)
                };
                Call::SetReal { inst, vrs, values }
            }
            Func::SetInteger | Func::SetBoolean => {
                let kind = if func == Func::SetInteger {
                    ScalarType::Integer
                } else {
                    ScalarType::Boolean
                };
                let (vrs, starts) = self.set_refs(kind, life, corrupt);
                let mut values: Vec<i32> = starts
                    .iter()
                    .map(|s| {
                        if kind == ScalarType::Boolean {
                            self.rng.below(2) as i32
                        } else {
                            *s as i32 + self.rng.below(3) as i32 - 1
                        }
                    })
                    .collect();
                if corrupt && !values.is_empty() {
                    let i = self.rng.index(values.len());
                    values[i] = *self.rng.pick(&[2, -1, i32::MAX, i32::MIN]);
                }
                let values = Vals::List(values);
                if func == Func::SetInteger {
                    Call::SetInteger { inst, vrs, values }
                } else {
                    Call::SetBoolean { inst, vrs, values }
                }
            }
            Func::SetString => {
                let (vrs, _) = self.set_refs(ScalarType::String, life, corrupt);
                let n = vrs.len();
                let values = (0..n)
                    .map(|_| match self.rng.below(if corrupt { 5 } else { 3 }) {
                        0 => Some("text".to_owned()),
                        1 => Some(String::new()),
                        2 => Some("%s%n".to_owned()),
                        3 => None,
                        _ => Some("s".repeat(5000)),
                    })
                    .collect();
                Call::SetString {
                    inst,
                    vrs,
                    values: Vals::List(values),
                }
            }
            Func::GetFMUstate => {
                let target = if corrupt {
                    match self.rng.below(3) {
                        0 => Slot::NullPtr,
                        _ => Slot::Existing(self.bad_state(world)),
                    }
                } else if let Some(s) = self
                    .good_state(world, slot)
                    .filter(|_| self.rng.chance(0.25))
                {
                    Slot::Existing(s)
                } else {
                    self.fresh()
                };
                // Existing(NULL) means "a new state" too: use a fresh id instead so it is tracked.
                let target = if target == Slot::Existing(StateRef::Null) {
                    self.fresh()
                } else {
                    target
                };
                Call::GetFMUstate { inst, target }
            }
            Func::SetFMUstate => Call::SetFMUstate {
                inst,
                state: self.state_arg(world, slot, corrupt),
            },
            Func::FreeFMUstate => {
                let target = if corrupt && self.rng.chance(0.3) {
                    Slot::NullPtr
                } else if !corrupt && self.rng.chance(0.1) {
                    Slot::Existing(StateRef::Null)
                } else {
                    Slot::Existing(self.state_arg(world, slot, corrupt))
                };
                Call::FreeFMUstate { inst, target }
            }
            Func::SerializedFMUstateSize => {
                let bad_state = corrupt && self.rng.chance(0.7);
                Call::SerializedFMUstateSize {
                    inst,
                    state: self.state_arg(world, slot, bad_state),
                    null_size: corrupt && !bad_state,
                }
            }
            Func::SerializeFMUstate => {
                self.next_blob += 1;
                let size = if corrupt && self.rng.chance(0.6) {
                    match self.rng.below(3) {
                        0 => SizeArg::Less(1 + self.rng.below(16) as u32),
                        1 => SizeArg::Less(u32::MAX),
                        _ => SizeArg::NullPtr(1 + self.rng.below(64) as u32),
                    }
                } else if self.rng.chance(0.3) {
                    SizeArg::More(self.rng.below(64) as u32)
                } else {
                    SizeArg::Exact
                };
                let bad_state = corrupt && self.rng.chance(0.4);
                Call::SerializeFMUstate {
                    inst,
                    state: self.state_arg(world, slot, bad_state),
                    blob: self.next_blob,
                    size,
                }
            }
            Func::DeSerializeFMUstate => {
                let blobs: Vec<u32> = world.blobs.keys().copied().collect();
                // One corruption at a time: of the bytes or of the target.
                let corrupt_target = corrupt && self.rng.chance(0.3);
                let corrupt = corrupt && !corrupt_target;
                let source = if !blobs.is_empty() && (!corrupt || self.rng.chance(0.6)) {
                    let mutation = if corrupt {
                        match self.rng.below(3) {
                            0 => Mutation::Truncate(1 + self.rng.below(8) as u32),
                            1 => Mutation::Extend(1 + self.rng.below(8) as u32),
                            _ => Mutation::Flip {
                                at: self.rng.next_u64() as u32,
                                bit: self.rng.below(8) as u8,
                            },
                        }
                    } else {
                        Mutation::None
                    };
                    Blob::Saved {
                        blob: *self.rng.pick(&blobs),
                        mutation,
                    }
                } else if self.rng.chance(0.8) {
                    Blob::Garbage {
                        len: self.rng.below(600) as u32,
                        seed: self.rng.next_u64(),
                    }
                } else {
                    Blob::NullPtr(self.rng.below(32) as u32)
                };
                let target = if corrupt_target {
                    if self.rng.chance(0.3) {
                        Slot::NullPtr
                    } else {
                        Slot::Existing(self.bad_state(world))
                    }
                } else if let Some(s) = self
                    .good_state(world, slot)
                    .filter(|_| self.rng.chance(0.2))
                {
                    Slot::Existing(s)
                } else {
                    self.fresh()
                };
                let target = if target == Slot::Existing(StateRef::Null) {
                    self.fresh()
                } else {
                    target
                };
                Call::DeSerializeFMUstate {
                    inst,
                    source,
                    target,
                }
            }
            Func::GetDirectionalDerivative => {
                let outputs = self.real.outputs.clone();
                let inputs = self.real.inputs.clone();
                let mut unknowns = Refs::List(self.subset(&outputs, 6));
                let mut knowns = Refs::List(self.subset(&inputs, 6));
                let mut seeds: Vec<R> = (0..knowns.len())
                    .map(|_| R(self.rng.uniform(-1.0, 1.0)))
                    .collect();
                let mut layout = if self.rng.chance(0.3) {
                    DdLayout::Aliased
                } else {
                    DdLayout::Separate
                };
                let mut seeds_null = false;
                if corrupt {
                    match self.rng.below(6) {
                        0 => unknowns = self.corrupt_refs(unknowns.list().to_vec(), &inputs),
                        1 => knowns = self.corrupt_refs(knowns.list().to_vec(), &outputs),
                        2 if !seeds.is_empty() => {
                            let i = self.rng.index(seeds.len());
                            seeds[i] = R(self.special());
                        }
                        3 => layout = DdLayout::NullOut,
                        4 => seeds_null = true,
                        _ => {
                            let s = R(self.special());
                            seeds.iter_mut().for_each(|x| *x = s);
                        }
                    }
                }
                Call::GetDirectionalDerivative {
                    inst,
                    unknowns,
                    knowns,
                    seeds: if seeds_null {
                        Vals::Null
                    } else {
                        Vals::List(seeds)
                    },
                    layout,
                }
            }
            Func::SetRealInputDerivatives => {
                let inputs = self.real.inputs.clone();
                let vrs = Refs::List(self.subset(&inputs, 4));
                let n = vrs.len();
                Call::SetRealInputDerivatives {
                    inst,
                    vrs,
                    orders: Vals::List(vec![if corrupt { 0 } else { 1 }; n]),
                    values: Vals::List((0..n).map(|_| R(self.rng.uniform(-1.0, 1.0))).collect()),
                }
            }
            Func::GetRealOutputDerivatives => {
                let outputs = self.real.outputs.clone();
                let vrs = Refs::List(self.subset(&outputs, 4));
                let n = vrs.len();
                Call::GetRealOutputDerivatives {
                    inst,
                    vrs,
                    orders: Vals::List(vec![if corrupt { 7 } else { 1 }; n]),
                    out: self.output_mode(corrupt),
                }
            }
            Func::DoStep => {
                let mut t = TimeArg::Current;
                let mut h = StepArg::Abs(R(self.time_step()));
                let has_stop = model.is_some_and(|m| m.stop.is_some());
                if has_stop && self.rng.chance(0.25) {
                    h = StepArg::ToStop(R(0.0));
                }
                if corrupt {
                    let prev = model.map_or(1e-3, |m| (m.time - m.prev_time).max(1e-6));
                    match self.rng.below(9) {
                        0 => t = TimeArg::Shift(R(prev)),
                        1 => t = TimeArg::Shift(R(-prev)),
                        2 => t = TimeArg::Abs(R(f64::NAN)),
                        3 => h = StepArg::Abs(R(0.0)),
                        4 => h = StepArg::Abs(R(-1e-3)),
                        5 => h = StepArg::Abs(R(*self.rng.pick(&[f64::NAN, f64::INFINITY]))),
                        6 => h = StepArg::Abs(R(*self.rng.pick(&[1e6, 1e300, 1e-300]))),
                        _ => h = StepArg::ToStop(R(self.rng.uniform(1e-3, 1.0))),
                    }
                }
                Call::DoStep {
                    inst,
                    t,
                    h,
                    no_set_prior: self.rng.chance(0.2) as i32,
                }
            }
            Func::GetStatus
            | Func::GetRealStatus
            | Func::GetIntegerStatus
            | Func::GetBooleanStatus
            | Func::GetStringStatus => {
                let kind = if corrupt && self.rng.chance(0.5) {
                    *self.rng.pick(&[4, 99, u32::MAX])
                } else if func == Func::GetRealStatus && self.rng.chance(0.7) {
                    fmi2_sys::fmi2LastSuccessfulTime
                } else {
                    self.rng.below(4) as u32
                };
                let null_value = corrupt && self.rng.chance(0.5);
                match func {
                    Func::GetStatus => Call::GetStatus {
                        inst,
                        kind,
                        null_value,
                    },
                    Func::GetRealStatus => Call::GetRealStatus {
                        inst,
                        kind,
                        null_value,
                    },
                    Func::GetIntegerStatus => Call::GetIntegerStatus {
                        inst,
                        kind,
                        null_value,
                    },
                    Func::GetBooleanStatus => Call::GetBooleanStatus {
                        inst,
                        kind,
                        null_value,
                    },
                    _ => Call::GetStringStatus {
                        inst,
                        kind,
                        null_value,
                    },
                }
            }
            Func::GetTypesPlatform | Func::GetVersion | Func::Instantiate => Call::GetVersion,
        }
    }
}

/// The functions that take an instance: [`Func::ALL`] without `fmi2GetTypesPlatform`,
/// `fmi2GetVersion` and `fmi2Instantiate`, in the same order.
const INSTANCE_FUNCTIONS: [Func; 31] = {
    let mut out = [Func::SetDebugLogging; 31];
    let (mut i, mut k) = (0, 0);
    while i < Func::ALL.len() {
        match Func::ALL[i] {
            Func::GetTypesPlatform | Func::GetVersion | Func::Instantiate => {}
            f => {
                out[k] = f;
                k += 1;
            }
        }
        i += 1;
    }
    assert!(k == 31, "every function but three takes an instance");
    out
};

/// Relative frequency of a function among progress calls.
fn weight(f: Func) -> f64 {
    match f {
        Func::DoStep => 10.0,
        Func::SetReal | Func::GetReal => 6.0,
        Func::SetupExperiment | Func::EnterInitializationMode => 3.0,
        Func::ExitInitializationMode => 4.0,
        Func::GetDirectionalDerivative => 2.0,
        Func::GetFMUstate | Func::SetFMUstate => 1.5,
        Func::FreeFMUstate | Func::SerializeFMUstate | Func::DeSerializeFMUstate => 1.0,
        Func::SetBoolean | Func::GetBoolean => 1.0,
        Func::SerializedFMUstateSize | Func::Reset => 0.6,
        Func::Terminate | Func::SetDebugLogging => 0.5,
        Func::FreeInstance => 0.3,
        _ => 0.3,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn instance_functions_are_the_34_minus_the_instance_less_ones() {
        let mut all: Vec<Func> = INSTANCE_FUNCTIONS.to_vec();
        all.extend([Func::GetTypesPlatform, Func::GetVersion, Func::Instantiate]);
        all.sort();
        all.dedup();
        assert_eq!(all.len(), 34);
        assert!(INSTANCE_FUNCTIONS.iter().all(|f| f.has_instance()));
    }
}
