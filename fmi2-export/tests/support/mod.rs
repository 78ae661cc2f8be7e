//! Test models of the layer: `Accumulator` (every variable type, FMU states, directional
//! derivatives, discards, warnings, and switches that make it misbehave on purpose) and
//! `Stateless` (no FMU state, no derivatives).
#![allow(dead_code)] // each test binary uses a subset

use fmi2_export::values::{check_integer, check_real};
use fmi2_export::*;
use modeldesc::*;
use std::sync::LazyLock;
use std::sync::atomic::{AtomicBool, Ordering};

pub const U: u32 = 0;
pub const Y: u32 = 1;
pub const X: u32 = 2;
pub const K: u32 = 3;
pub const MODE: u32 = 4;
pub const LIMIT: u32 = 5;
pub const ENABLED: u32 = 6;
pub const LABEL: u32 = 7;
pub const CRASH: u32 = 8;
pub const GAIN2: u32 = 9;
pub const BLOCK: u32 = 10;

/// Set while a `do_step` with `block = true` waits; the step returns once [`RELEASE`] is set.
pub static ENTERED: AtomicBool = AtomicBool::new(false);
/// Lets a blocked `do_step` return.
pub static RELEASE: AtomicBool = AtomicBool::new(false);

fn capabilities(states: bool) -> CoSimulationCapabilities {
    CoSimulationCapabilities {
        needs_execution_tool: false,
        can_handle_variable_communication_step_size: true,
        can_interpolate_inputs: false,
        max_output_derivative_order: 0,
        can_run_asynchronuously: false,
        can_be_instantiated_only_once_per_process: false,
        can_not_use_memory_management_functions: true,
        can_get_and_set_fmu_state: states,
        can_serialize_fmu_state: states,
        provides_directional_derivative: states,
    }
}

fn identity(id: &str) -> Identity {
    Identity {
        model_name: id.into(),
        model_identifier: id.into(),
        description: "a test model of fmi2-export".into(),
        version: "1".into(),
        generation_tool: "fmi2-export tests".into(),
    }
}

static ACCUMULATOR: LazyLock<ModelDescription> = LazyLock::new(|| {
    use Causality as C;
    use ScalarType as T;
    use Variability as V;
    let param = |name: &str, vr, kind, var, start| {
        Variable::new(name, vr, kind, C::Parameter, var)
            .initial(Initial::Exact)
            .start(start)
    };
    let out = |name: &str, vr| {
        Variable::new(name, vr, T::Real, C::Output, V::Continuous).initial(Initial::Calculated)
    };
    let spec = Spec {
        identity: identity("accumulator"),
        naming: NamingConvention::Structured,
        capabilities: capabilities(true),
        units: vec![],
        enumerations: vec![EnumerationType {
            name: "Mode".into(),
            description: String::new(),
            items: vec![
                EnumerationItem {
                    name: "integrate".into(),
                    value: 1,
                    description: String::new(),
                },
                EnumerationItem {
                    name: "hold".into(),
                    value: 2,
                    description: String::new(),
                },
            ],
        }],
        log_categories: logging::categories(),
        default_experiment: None,
        variables: vec![
            Variable::new("u", U, T::Real, C::Input, V::Continuous)
                .start(Start::Real(0.0))
                .min(-100.0)
                .max(100.0),
            out("y", Y).description("x + k u"),
            out("x", X).description("the integral of u"),
            param("k", K, T::Real, V::Tunable, Start::Real(2.0))
                .min(0.0)
                .max(10.0),
            param(
                "mode",
                MODE,
                T::Enumeration,
                V::Fixed,
                Start::Enumeration(1),
            )
            .declared_type("Mode"),
            param("limit", LIMIT, T::Integer, V::Fixed, Start::Integer(100))
                .min(1.0)
                .max(1000.0),
            param(
                "enabled",
                ENABLED,
                T::Boolean,
                V::Tunable,
                Start::Boolean(true),
            ),
            param(
                "label",
                LABEL,
                T::String,
                V::Fixed,
                Start::String("acc".into()),
            ),
            param(
                "crash",
                CRASH,
                T::Boolean,
                V::Tunable,
                Start::Boolean(false),
            ),
            Variable::new("gain2", GAIN2, T::Real, C::CalculatedParameter, V::Tunable)
                .initial(Initial::Calculated),
            param(
                "block",
                BLOCK,
                T::Boolean,
                V::Tunable,
                Start::Boolean(false),
            ),
        ],
        structure: ModelStructure {
            outputs: vec![
                Unknown {
                    vr: Y,
                    dependencies: Some(vec![U]),
                    kinds: Some(vec![DependencyKind::Tunable]),
                },
                Unknown {
                    vr: X,
                    dependencies: Some(vec![]),
                    kinds: None,
                },
            ],
            initial_unknowns: vec![
                Unknown {
                    vr: Y,
                    dependencies: Some(vec![U, K]),
                    kinds: None,
                },
                Unknown {
                    vr: X,
                    dependencies: Some(vec![]),
                    kinds: None,
                },
                Unknown {
                    vr: GAIN2,
                    dependencies: Some(vec![K]),
                    kinds: None,
                },
            ],
        },
    };
    ModelDescription::new(spec).expect("the accumulator's description is valid")
});

/// `x' = u` (when enabled and in mode `integrate`), `y = x + k u`.
#[derive(Debug, Clone, PartialEq)]
pub struct Accumulator {
    pub u: f64,
    pub x: f64,
    pub k: f64,
    pub mode: i32,
    pub limit: i32,
    pub enabled: bool,
    pub label: String,
    pub crash: bool,
    pub block: bool,
}

impl Accumulator {
    fn var(i: usize) -> &'static Variable {
        &ACCUMULATOR.variables()[i]
    }
    fn vr(i: usize) -> u32 {
        Self::var(i).value_reference
    }
}

fn encode_real(out: &mut Vec<u8>, v: f64) {
    out.extend_from_slice(&v.to_bits().to_le_bytes());
}

impl Model for Accumulator {
    type State = Accumulator;

    fn description() -> &'static ModelDescription {
        &ACCUMULATOR
    }

    fn instantiate(_env: &Environment) -> Result<Self, ModelError> {
        Ok(Self {
            u: 0.0,
            x: 0.0,
            k: 2.0,
            mode: 1,
            limit: 100,
            enabled: true,
            label: "acc".into(),
            crash: false,
            block: false,
        })
    }

    fn exit_initialization_mode(&mut self, log: &mut Log) -> Result<(), ModelError> {
        if self.k == 0.0 {
            log.warning("k = 0 makes y independent of u");
        }
        Ok(())
    }

    fn do_step(&mut self, step: &Step, log: &mut Log) -> Result<(), ModelError> {
        if self.crash {
            panic!("crash requested at t = {} (100% on purpose)", step.time);
        }
        if self.block {
            ENTERED.store(true, Ordering::SeqCst);
            let start = std::time::Instant::now();
            while !RELEASE.load(Ordering::SeqCst) && start.elapsed().as_secs() < 20 {
                std::thread::yield_now();
            }
        }
        if self.enabled && self.mode == 1 {
            let next = self.x + self.u * step.size;
            if next.abs() > f64::from(self.limit) {
                return Err(ModelError::discard(format!(
                    "x would reach {next}, beyond the limit {}",
                    self.limit
                )));
            }
            self.x = next;
        }
        log.event(|| format!("x = {}", self.x));
        Ok(())
    }

    fn get_real(
        &mut self,
        vars: &[usize],
        values: &mut [f64],
        _: &mut Log,
    ) -> Result<(), ModelError> {
        for (&i, v) in vars.iter().zip(values) {
            *v = match Self::vr(i) {
                U => self.u,
                // A label "nan" makes y NaN: the layer must refuse to return it.
                Y if self.label == "nan" => f64::NAN,
                Y => self.x + self.k * self.u,
                X => self.x,
                K => self.k,
                GAIN2 => 2.0 * self.k,
                other => return Err(ModelError::new(format!("vr {other} is not Real"))),
            };
        }
        Ok(())
    }

    fn set_real(&mut self, vars: &[usize], values: &[f64], _: &mut Log) -> Result<(), ModelError> {
        for (&i, &v) in vars.iter().zip(values) {
            match Self::vr(i) {
                U => self.u = v,
                K => self.k = v,
                other => return Err(ModelError::new(format!("vr {other} is not settable"))),
            }
        }
        Ok(())
    }

    fn get_integer(
        &mut self,
        vars: &[usize],
        values: &mut [i32],
        _: &mut Log,
    ) -> Result<(), ModelError> {
        for (&i, v) in vars.iter().zip(values) {
            *v = if Self::vr(i) == MODE {
                self.mode
            } else {
                self.limit
            };
        }
        Ok(())
    }

    fn set_integer(
        &mut self,
        vars: &[usize],
        values: &[i32],
        _: &mut Log,
    ) -> Result<(), ModelError> {
        for (&i, &v) in vars.iter().zip(values) {
            if Self::vr(i) == MODE {
                self.mode = v;
            } else {
                self.limit = v;
            }
        }
        Ok(())
    }

    fn get_boolean(
        &mut self,
        vars: &[usize],
        values: &mut [bool],
        _: &mut Log,
    ) -> Result<(), ModelError> {
        for (&i, v) in vars.iter().zip(values) {
            *v = match Self::vr(i) {
                ENABLED => self.enabled,
                CRASH => self.crash,
                _ => self.block,
            };
        }
        Ok(())
    }

    fn set_boolean(
        &mut self,
        vars: &[usize],
        values: &[bool],
        _: &mut Log,
    ) -> Result<(), ModelError> {
        for (&i, &v) in vars.iter().zip(values) {
            match Self::vr(i) {
                ENABLED => self.enabled = v,
                CRASH => self.crash = v,
                _ => self.block = v,
            }
        }
        Ok(())
    }

    fn get_string(
        &mut self,
        vars: &[usize],
        values: &mut Vec<String>,
        _: &mut Log,
    ) -> Result<(), ModelError> {
        values.extend(vars.iter().map(|_| self.label.clone()));
        Ok(())
    }

    fn set_string(
        &mut self,
        vars: &[usize],
        values: &[String],
        _: &mut Log,
    ) -> Result<(), ModelError> {
        if let Some(v) = values.get(vars.len().saturating_sub(1)) {
            self.label = v.clone();
        }
        Ok(())
    }

    fn directional_derivative(
        &mut self,
        unknowns: &[usize],
        knowns: &[usize],
        seed: &[f64],
        out: &mut [f64],
        _: &mut Log,
    ) -> Result<(), ModelError> {
        // Only y depends on an input: ∂y/∂u = k.
        let du: f64 = knowns.iter().zip(seed).map(|(_, s)| s).sum();
        for (&i, o) in unknowns.iter().zip(out) {
            *o = if Self::vr(i) == Y { self.k * du } else { 0.0 };
        }
        Ok(())
    }

    fn get_state(&mut self) -> Result<Self::State, ModelError> {
        Ok(self.clone())
    }

    fn set_state(&mut self, state: &Self::State, _: &mut Log) -> Result<(), ModelError> {
        *self = state.clone();
        Ok(())
    }

    fn encode_state(s: &Self::State, out: &mut Vec<u8>) {
        for v in [s.u, s.x, s.k] {
            encode_real(out, v);
        }
        out.extend_from_slice(&s.mode.to_le_bytes());
        out.extend_from_slice(&s.limit.to_le_bytes());
        out.extend_from_slice(&[u8::from(s.enabled), u8::from(s.crash), u8::from(s.block)]);
        out.extend_from_slice(s.label.as_bytes());
    }

    fn decode_state(
        b: &[u8],
        _: &fmi2_export::fmu_state::LayerState,
        _: &mut Log,
    ) -> Result<Self::State, ModelError> {
        if b.len() < 35 {
            return Err(ModelError::new(format!(
                "payload of {} bytes, at least 35",
                b.len()
            )));
        }
        let real =
            |at: usize| f64::from_bits(u64::from_le_bytes(b[at..at + 8].try_into().unwrap()));
        let int = |at: usize| i32::from_le_bytes(b[at..at + 4].try_into().unwrap());
        let flag = |at: usize| match b[at] {
            0 => Ok(false),
            1 => Ok(true),
            x => Err(ModelError::new(format!("flag byte {x}"))),
        };
        let md = &*ACCUMULATOR;
        let var = |vr| md.by_vr(vr).unwrap();
        let s = Accumulator {
            u: real(0),
            x: real(8),
            k: real(16),
            mode: int(24),
            limit: int(28),
            enabled: flag(32)?,
            crash: flag(33)?,
            block: flag(34)?,
            label: String::from_utf8(b[35..].to_vec()).map_err(|_| ModelError::new("label"))?,
        };
        // Validated like the setters' values.
        check_real(var(U), s.u).map_err(ModelError::new)?;
        check_real(var(K), s.k).map_err(ModelError::new)?;
        if !s.x.is_finite() {
            return Err(ModelError::new(format!("x = {} is not finite", s.x)));
        }
        check_integer(md, var(MODE), s.mode).map_err(ModelError::new)?;
        check_integer(md, var(LIMIT), s.limit).map_err(ModelError::new)?;
        Ok(s)
    }
}

static STATELESS: LazyLock<ModelDescription> = LazyLock::new(|| {
    use Causality as C;
    use ScalarType as T;
    use Variability as V;
    let spec = Spec {
        identity: identity("stateless"),
        naming: NamingConvention::Structured,
        capabilities: capabilities(false),
        units: vec![],
        enumerations: vec![],
        log_categories: logging::categories(),
        default_experiment: None,
        variables: vec![
            Variable::new("u", 0, T::Real, C::Input, V::Continuous).start(Start::Real(1.0)),
            Variable::new("y", 1, T::Real, C::Output, V::Continuous).initial(Initial::Calculated),
        ],
        structure: ModelStructure {
            outputs: vec![Unknown {
                vr: 1,
                dependencies: Some(vec![0]),
                kinds: Some(vec![DependencyKind::Constant]),
            }],
            initial_unknowns: vec![Unknown {
                vr: 1,
                dependencies: Some(vec![0]),
                kinds: None,
            }],
        },
    };
    ModelDescription::new(spec).expect("valid")
});

/// `y = u`, with no FMU state and no directional derivatives (like a plant whose physics
/// engine cannot copy its state): only the required methods are implemented.
#[derive(Debug)]
pub struct Stateless {
    u: f64,
}

impl Model for Stateless {
    type State = ();

    fn description() -> &'static ModelDescription {
        &STATELESS
    }

    fn instantiate(_: &Environment) -> Result<Self, ModelError> {
        Ok(Self { u: 1.0 })
    }

    fn exit_initialization_mode(&mut self, _: &mut Log) -> Result<(), ModelError> {
        Ok(())
    }

    fn do_step(&mut self, _: &Step, _: &mut Log) -> Result<(), ModelError> {
        Ok(())
    }

    fn get_real(
        &mut self,
        vars: &[usize],
        values: &mut [f64],
        _: &mut Log,
    ) -> Result<(), ModelError> {
        values[..vars.len()].fill(self.u);
        Ok(())
    }

    fn set_real(&mut self, _: &[usize], values: &[f64], _: &mut Log) -> Result<(), ModelError> {
        if let Some(&v) = values.last() {
            self.u = v;
        }
        Ok(())
    }
}

/// A fresh instance of `M` through the safe API.
pub fn instance<M: Model>(logging_on: bool) -> Instance<M> {
    Instance::<M>::instantiate(
        Environment {
            instance_name: "test".into(),
            resource_location: None,
            logging_on,
        },
        M::description().guid(),
    )
    .expect("instantiates")
}

/// `M` through initialization (`stepComplete` at t = 0, stop time `stop`).
pub fn ready<M: Model>(stop: Option<f64>) -> Instance<M> {
    let mut i = instance::<M>(false);
    assert_eq!(i.setup_experiment(None, 0.0, stop), Status::Ok);
    assert_eq!(i.enter_initialization_mode(), Status::Ok);
    assert_eq!(i.exit_initialization_mode(), Status::Ok);
    i.take_messages();
    i
}

/// The text of the last message, or "" if none.
pub fn last_message<M: Model>(i: &mut Instance<M>) -> String {
    i.take_messages()
        .last()
        .map(|m| m.text.clone())
        .unwrap_or_default()
}
