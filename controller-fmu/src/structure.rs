//! Which knowns each output and calculated parameter depends on (`<ModelStructure>`).
//!
//! The dependencies are not listed by hand: `input_dependency` and `parameter_dependency`
//! state the structure of the laws (4)–(5) of `teleop_core::controller` and of (14)–(15) and
//! Remark 4 once, in terms of [`Binding`]s, and `Structure::new` applies them to every pair
//! of variables. With `Δx = xm − xs`, `Δf = fh − fe`:
//!
//! - `fm = M̂xm(qm) [α x''s − Kmv Δx' − Kmp Δx + Cmf Δf] + N̂xm(qm, q'm) − fh − d̂m` depends on
//!   master `q, qd, x, xd, fh` and slave `x, xd, xdd, fe`; `τm = Ĵm(qm)ᵀ fm` likewise;
//! - `fs` and `τs` mirror it (slave `q, qd, x, xd, fe`, master `x, xd, xdd, fh`);
//! - `d̂m`, `d̂s` are states: they depend on no input at a communication point;
//! - `Δx`, `Δx'`, `Δf` depend on the same component of the two sides' `x`, `xd`, force.
//!
//! With a filter on, the filtered signals have no direct feedthrough; the listed dependency is
//! then structurally present with a zero partial derivative (FMI allows a superset).
//!
//! The lists are structural for any `CartesianArm`. For the point-mass two-link arm one
//! partial vanishes identically although listed: the distal torque `τ[2] = m2 l2 e12 × (a + g)`
//! does not depend on the own joint velocities (nor, at initialization, on `m1`, `l1`). For
//! the planar three-link arm in `(x, y, φ)` the wrist torque `τ[3]` is likewise the moment
//! about joint 3 of the last link's inertial and gravity forces, fixed by the commanded tip
//! acceleration and `φ''`: its centripetal force `m3 (l3 − r3) φ'² e3` points along the link
//! through joint 3, so `τ[3]` does not depend on the own joint velocities either. The tests
//! check every other listed partial to be non-zero and every unlisted one to be zero.

use crate::binding::{Binding, CalcId, GainId, InputSignal, OutputSignal, Side, SwitchId};
use modeldesc::{Causality, DependencyKind, Initial, ModelStructure, Unknown, Variable};

/// Whether an unknown's component couples to every component of a known or to the same one.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Coupling {
    /// Through a full matrix (`M̂x`, `Ĵᵀ`, gains).
    Full,
    /// Component-wise (`Δx = xm − xs`).
    SameIndex,
}

/// How output `out` depends on input `signal` of `side` at a communication point, if at all.
fn input_dependency(
    out: OutputSignal,
    side: Side,
    signal: InputSignal,
) -> Option<(Coupling, DependencyKind)> {
    use InputSignal::*;
    use OutputSignal::*;
    // `own` is the side whose command it is; `other` the opposite one.
    let command = |own: Side| {
        let used = if side == own {
            // M̂x(q), N̂x(q, qd) of the own nominal model; Δx, Δx' and the own force.
            matches!(signal, Q | Qd | X | Xd | Force)
        } else {
            // Δx, Δx', the other side's acceleration through α (C1, C4) and force via Δf.
            matches!(signal, X | Xd | Xdd | Force)
        };
        // Every factor contains M̂x(q) or Ĵ(q) of a measured q: no constant structure.
        used.then_some((Coupling::Full, DependencyKind::Dependent))
    };
    match out {
        Fm | TauM => command(Side::Master),
        Fs | TauS => command(Side::Slave),
        DhatM | DhatS => None,
        Dx => (signal == X).then_some((Coupling::SameIndex, DependencyKind::Constant)),
        Dxd => (signal == Xd).then_some((Coupling::SameIndex, DependencyKind::Constant)),
        // ±1, or 0 when `filter.forceCutoff` (a fixed parameter) turns the filter on.
        Df => (signal == Force).then_some((Coupling::SameIndex, DependencyKind::Fixed)),
    }
}

/// What an initial unknown is, for [`parameter_dependency`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Role {
    Output(OutputSignal),
    Calculated(CalcId),
}

/// Whether `unknown` depends, during initialization, on the parameter bound to `param`.
///
/// At initialization the observer states are `0` and the filter states equal the measurements
/// (`ControllerState::initial`), so observer switches, `Lm`, `Ls`, `γ` and filter cutoffs do
/// not change the outputs; `singularityTolerance` only decides between a value and an error.
fn parameter_dependency(unknown: Role, param: &Binding) -> bool {
    use GainId::*;
    let all_pd_and_force = |g: GainId| matches!(g, Kmv | Kmp | Ksv | Ksp | Cmf | Csf);
    match (unknown, *param) {
        (Role::Output(out), p) => {
            let own = match out {
                OutputSignal::Fm | OutputSignal::TauM => Side::Master,
                OutputSignal::Fs | OutputSignal::TauS => Side::Slave,
                _ => return false,
            };
            match p {
                // (4) uses Kmv, Kmp, Cmf; (5) uses Ksv, Ksp, Csf.
                Binding::Gain { gain, .. } => match own {
                    Side::Master => matches!(gain, Kmv | Kmp | Cmf),
                    Side::Slave => matches!(gain, Ksv | Ksp | Csf),
                },
                Binding::Nominal { side, .. } => side == own,
                Binding::Gravity => true,
                Binding::Switch(SwitchId::AccelerationTerms) => true,
                _ => false,
            }
        }
        // (14): Kv = P Kmv + Q Ksv with P, Q functions of Cmf, Csf: entry (i, j) reads column j
        // of Kmv, Ksv and every entry of Cmf, Csf. (15) likewise with Kmp, Ksp.
        (Role::Calculated(CalcId::Kv { col, .. }), Binding::Gain { gain, col: c, .. }) => {
            matches!(gain, Cmf | Csf) || (matches!(gain, Kmv | Ksv) && c == col)
        }
        (Role::Calculated(CalcId::Kp { col, .. }), Binding::Gain { gain, col: c, .. }) => {
            matches!(gain, Cmf | Csf) || (matches!(gain, Kmp | Ksp) && c == col)
        }
        // κ1 = max{1, λmax(Kp + γ Kv)}.
        (Role::Calculated(CalcId::Kappa1), Binding::Gain { gain, .. }) => all_pd_and_force(gain),
        // κ2 adds λmin(Lm), λmin(Ls); the rate bound and the conditions use all of them.
        (
            Role::Calculated(CalcId::Kappa2 | CalcId::RateBound | CalcId::ConditionsHold),
            Binding::Gain { .. },
        ) => true,
        (
            Role::Calculated(
                CalcId::Kappa1 | CalcId::Kappa2 | CalcId::RateBound | CalcId::ConditionsHold,
            ),
            Binding::Gamma,
        ) => true,
        (Role::Calculated(_), _) => false,
    }
}

/// How the unknown bound to `unknown` depends on the known bound to `known` at communication
/// points (outputs on inputs); `None` if it does not.
fn output_dependency(unknown: &Binding, known: &Binding) -> Option<DependencyKind> {
    let (
        Binding::Output { signal, index },
        Binding::Input {
            side,
            signal: input,
            index: k,
        },
    ) = (*unknown, *known)
    else {
        return None;
    };
    let (coupling, kind) = input_dependency(signal, side, input)?;
    (coupling == Coupling::Full || index == k).then_some(kind)
}

/// Whether the initial unknown bound to `unknown` depends on the known `known` (bound to
/// `kb`).
fn initial_dependency(unknown: &Binding, known: &Variable, kb: &Binding) -> bool {
    match *unknown {
        Binding::Output { signal, .. } => match known.causality {
            Causality::Input => output_dependency(unknown, kb).is_some(),
            Causality::Parameter => parameter_dependency(Role::Output(signal), kb),
            _ => false,
        },
        Binding::Calculated(id) => {
            known.causality == Causality::Parameter
                && parameter_dependency(Role::Calculated(id), kb)
        }
        _ => false,
    }
}

/// `<ModelStructure>` of the variables (bound index for index), with the lists in
/// `ModelVariables` order as FMI requires: every output with the inputs it depends on at
/// communication points and their kinds, every initial unknown (outputs and calculated
/// parameters) with the inputs and parameters it depends on during initialization.
pub fn model_structure(variables: &[Variable], bindings: &[Binding]) -> ModelStructure {
    let pairs = || variables.iter().zip(bindings);
    let mut s = ModelStructure::default();
    for (v, b) in pairs() {
        if v.causality == Causality::Output {
            let (deps, kinds): (Vec<u32>, Vec<DependencyKind>) = pairs()
                .filter(|(k, _)| k.causality == Causality::Input)
                .filter_map(|(k, kb)| output_dependency(b, kb).map(|d| (k.value_reference, d)))
                .unzip();
            s.outputs.push(Unknown {
                vr: v.value_reference,
                dependencies: Some(deps),
                kinds: Some(kinds),
            });
        }
        if is_initial_unknown(v) {
            s.initial_unknowns.push(Unknown {
                vr: v.value_reference,
                dependencies: Some(
                    pairs()
                        .filter(|(k, kb)| initial_dependency(b, k, kb))
                        .map(|(k, _)| k.value_reference)
                        .collect(),
                ),
                kinds: None,
            });
        }
    }
    s
}

/// FMI 2.0 `InitialUnknowns` for co-simulation: outputs with `initial` approx or calculated,
/// and every calculated parameter (no states are exposed).
pub fn is_initial_unknown(v: &Variable) -> bool {
    match v.causality {
        Causality::Output => v.initial != Some(Initial::Exact),
        Causality::CalculatedParameter => true,
        _ => false,
    }
}

fn unknown_in(list: &[Unknown], vr: u32) -> Option<&Unknown> {
    list.iter().find(|u| u.vr == vr)
}

/// Value references of the inputs output `vr` depends on at communication points, ascending;
/// `None` if `vr` is not an output. An empty list means it depends on no input (`d̂`).
pub fn output_dependencies(vr: u32) -> Option<&'static [u32]> {
    unknown_in(&crate::table::description().structure().outputs, vr)?
        .dependencies
        .as_deref()
}

/// The `dependenciesKind` of each entry of [`output_dependencies`].
pub fn output_dependency_kinds(vr: u32) -> Option<&'static [DependencyKind]> {
    unknown_in(&crate::table::description().structure().outputs, vr)?
        .kinds
        .as_deref()
}

/// Value references of the knowns (inputs and parameters) the initial unknown `vr` depends on
/// during initialization, ascending; `None` if `vr` is not an initial unknown.
pub fn initial_dependencies(vr: u32) -> Option<&'static [u32]> {
    unknown_in(
        &crate::table::description().structure().initial_unknowns,
        vr,
    )?
    .dependencies
    .as_deref()
}

#[cfg(test)]
mod tests {
    //! The declared dependencies are checked against `teleop_core` itself: perturbing a known
    //! must change exactly the unknowns declared to depend on it (at a generic point, where no
    //! structural dependency vanishes by accident).
    use super::*;
    use crate::binding::FilterId;
    use crate::family::ControllerFamily;
    use crate::table::{TABLE, by_name};
    use modeldesc::{ScalarType as ScalarKind, Start as StartValue};
    use teleop_sim::arm_model::ArmParameters;

    fn variables() -> &'static [Variable] {
        TABLE.description.variables()
    }

    fn binding_of(v: &Variable) -> Binding {
        TABLE.bindings[TABLE.description.index_of(v.value_reference).unwrap()]
    }
    use teleop_core::{
        ControllerConfig, ControllerState, DobController, FilterCutoffs, Gains, Matrix,
        Measurement, Switches, TheoremReport, TwoLinkArm, TwoLinkParams, Vector,
    };

    type Config = ControllerConfig<2, TwoLinkArm, TwoLinkArm>;

    /// Writes a parameter value into a controller configuration, the way an FMU setter does.
    fn apply(cfg: &mut Config, binding: Binding, value: StartValue) {
        let real = || match value {
            StartValue::Real(v) => v,
            _ => panic!("non-Real value for a Real binding"),
        };
        let boolean = || match value {
            StartValue::Boolean(b) => b,
            _ => panic!("non-Boolean value for a Boolean binding"),
        };
        let off_if_zero = |v: f64| (v != 0.0).then_some(v);
        match binding {
            Binding::Gain { gain, row, col } => {
                gain.matrix_mut(&mut cfg.gains)[(row, col)] = real()
            }
            Binding::Gamma => cfg.gains.gamma = real(),
            Binding::Nominal { side, index } => {
                let arm = match side {
                    Side::Master => &mut cfg.master,
                    Side::Slave => &mut cfg.slave,
                };
                if let Some(v) = arm.params.value_mut(index) {
                    *v = real();
                }
                // Rebuilt, so that its constant products follow the parameter.
                let tolerance = arm.singularity_tolerance;
                *arm = TwoLinkArm::new(arm.params, arm.gravity);
                arm.singularity_tolerance = tolerance;
            }
            Binding::Gravity => {
                // Rebuilt, so that their constant products follow gravity.
                let g = real();
                for arm in [&mut cfg.master, &mut cfg.slave] {
                    let tolerance = arm.singularity_tolerance;
                    *arm = TwoLinkArm::new(arm.params, g);
                    arm.singularity_tolerance = tolerance;
                }
            }
            Binding::SingularityTolerance => {
                cfg.master.singularity_tolerance = real();
                cfg.slave.singularity_tolerance = real();
            }
            Binding::Switch(SwitchId::ObserverEnabled) => cfg.switches.observer = boolean(),
            Binding::Switch(SwitchId::AccelerationTerms) => {
                cfg.switches.acceleration_terms = boolean()
            }
            // Not part of the controller: it decides how the FMU reports the theorem.
            Binding::Switch(SwitchId::ViolationIsWarning) => {
                let _ = boolean();
            }
            Binding::FilterCutoff(FilterId::Acceleration) => {
                cfg.filters.acceleration_hz = off_if_zero(real())
            }
            Binding::FilterCutoff(FilterId::Force) => cfg.filters.force_hz = off_if_zero(real()),
            Binding::FilterForm => {
                let digital = matches!(value, StartValue::Enumeration(2));
                cfg.filters.form = if digital {
                    teleop_core::FilterForm::Digital { period: 1e-3 }
                } else {
                    teleop_core::FilterForm::ZohState
                };
            }
            Binding::FilterPeriod => {
                if let teleop_core::FilterForm::Digital { period } = &mut cfg.filters.form {
                    *period = real();
                }
            }
            other => panic!("{other:?} is not a parameter"),
        }
    }

    /// The configuration the parameters' start values describe.
    fn start_config() -> Config {
        let arm = TwoLinkParams {
            m1: f64::NAN,
            m2: f64::NAN,
            l1: f64::NAN,
            l2: f64::NAN,
        };
        let mut cfg = Config {
            master: TwoLinkArm::new(arm, f64::NAN),
            slave: TwoLinkArm::new(arm, f64::NAN),
            gains: Gains {
                gamma: f64::NAN,
                ..Gains::paper()
            },
            switches: Switches {
                observer: false,
                acceleration_terms: false,
            },
            filters: FilterCutoffs {
                acceleration_hz: Some(1.0),
                force_hz: Some(1.0),
                form: teleop_core::FilterForm::ZohState,
            },
        };
        for v in variables()
            .iter()
            .filter(|v| v.causality == Causality::Parameter)
        {
            apply(&mut cfg, binding_of(v), v.start.clone().unwrap());
        }
        cfg
    }

    fn measurement(values: [f64; 12]) -> Measurement<2> {
        let v = |i: usize| Vector::<2>::new(values[i], values[i + 1]);
        Measurement {
            q: v(0),
            qd: v(2),
            x: v(4),
            xd: v(6),
            xdd: v(8),
            force: v(10),
        }
    }

    /// A generic operating point: no zero, no symmetry, away from singular poses.
    fn generic_point() -> [Measurement<2>; 2] {
        [
            measurement([
                0.4, 1.9, 0.3, -0.2, 0.1, 0.5, 0.05, -0.1, 0.7, -0.3, 1.5, -2.0,
            ]),
            measurement([
                0.2, 1.4, -0.1, 0.25, 0.3, 0.45, 0.02, 0.04, -0.5, 0.9, 0.8, 1.1,
            ]),
        ]
    }

    fn input_mut(m: &mut [Measurement<2>; 2], binding: Binding) -> &mut f64 {
        let Binding::Input {
            side,
            signal,
            index,
        } = binding
        else {
            panic!("{binding:?} is not an input");
        };
        let m = &mut m[side as usize];
        let v = match signal {
            InputSignal::Q => &mut m.q,
            InputSignal::Qd => &mut m.qd,
            InputSignal::X => &mut m.x,
            InputSignal::Xd => &mut m.xd,
            InputSignal::Xdd => &mut m.xdd,
            InputSignal::Force => &mut m.force,
        };
        &mut v[index]
    }

    /// Every output in `variables()` order.
    fn outputs(cfg: &Config, state: &ControllerState<2>, m: &[Measurement<2>; 2]) -> Vec<f64> {
        let c = DobController::new(*cfg).unwrap();
        let out = c.evaluate(state, &m[0], &m[1]).unwrap().output;
        variables()
            .iter()
            .filter_map(|v| match binding_of(v) {
                Binding::Output { signal, index } => Some(signal.value(&out)[index]),
                _ => None,
            })
            .collect()
    }

    /// The distal joint torque of a point-mass two-link arm is the moment of the end-effector
    /// mass's inertial and gravity force about the elbow, `τ2 = m2 l2 (e12 × (a + g))`, for the
    /// commanded Cartesian acceleration `a`: it is independent of the joint velocities, of `m1`
    /// and of `l1` although `fm` and `Ĵᵀ` separately depend on them. The declared dependency is
    /// structural (any `CartesianArm`), so a vanishing partial is allowed exactly here.
    fn distal_torque_identity(out: &Variable, known: &Variable) -> bool {
        let own = match binding_of(out) {
            Binding::Output {
                signal: OutputSignal::TauM,
                index: 1,
            } => Side::Master,
            Binding::Output {
                signal: OutputSignal::TauS,
                index: 1,
            } => Side::Slave,
            _ => return false,
        };
        matches!(
            binding_of(known),
            Binding::Input { side, signal: InputSignal::Qd, .. } if side == own
        ) || matches!(
            binding_of(known),
            // m1 and l1 (`TwoLinkParams`' parameters 0 and 2).
            Binding::Nominal { side, index: 0 | 2 } if side == own
        )
    }

    fn output_vars() -> Vec<&'static Variable> {
        variables()
            .iter()
            .filter(|v| v.causality == Causality::Output)
            .collect()
    }

    #[test]
    fn start_values_configure_the_papers_controller() {
        let cfg = start_config();
        let nominal = |m1, m2, l1, l2| TwoLinkArm::new(TwoLinkParams { m1, m2, l1, l2 }, 9.81);
        assert_eq!(cfg.master, nominal(2.82, 2.36, 0.62, 0.56));
        assert_eq!(cfg.slave, nominal(1.16, 1.29, 0.38, 0.52));
        assert_eq!(cfg.gains, Gains::paper());
        assert_eq!(cfg.switches, Switches::default());
        // Both filters on at the family's default cutoff, in the FMU's default form.
        let on = FilterCutoffs {
            acceleration_hz: Some(20.0),
            force_hz: Some(20.0),
            form: teleop_core::FilterForm::ZohState,
        };
        assert_eq!(cfg.filters, on);
    }

    #[test]
    fn output_dependencies_are_exactly_what_the_laws_read() {
        // The unfiltered dependencies (the listed superset); filters only zero some partials.
        let cfg = Config {
            filters: FilterCutoffs::default(),
            ..start_config()
        };
        let base = generic_point();
        let state = ControllerState {
            dhat_m: Vector::<2>::new(1.0, -2.0),
            dhat_s: Vector::<2>::new(0.5, 0.3),
            ..ControllerState::initial(&base[0], &base[1])
        };
        let y0 = outputs(&cfg, &state, &base);
        let h = 1e-4;
        for input in variables()
            .iter()
            .filter(|v| v.causality == Causality::Input)
        {
            let mut m = base;
            *input_mut(&mut m, binding_of(input)) += h;
            let y = outputs(&cfg, &state, &m);
            for (k, out) in output_vars().into_iter().enumerate() {
                let deps = output_dependencies(out.value_reference).unwrap();
                let kinds = output_dependency_kinds(out.value_reference).unwrap();
                let slope = (y[k] - y0[k]) / h;
                match deps.iter().position(|&d| d == input.value_reference) {
                    // An input a law does not read leaves the output bit for bit unchanged.
                    None => assert_eq!(y[k], y0[k], "{} on {}", out.name, input.name),
                    Some(_) if distal_torque_identity(out, input) => {
                        // Identically zero, up to round-off in J^T (M_x J^-1 ...) of O(10) N·m.
                        assert!(
                            slope.abs() < 1e-8,
                            "{} on {}: {slope}",
                            out.name,
                            input.name
                        );
                    }
                    Some(p) => {
                        // Generic point: every structural partial is well away from zero.
                        assert!(slope.abs() > 1e-6, "{} on {}", out.name, input.name);
                        if kinds[p] != DependencyKind::Dependent {
                            // ±1 (filters off); the difference of two O(1) numbers over
                            // h = 1e-4 loses ~1e-12 relative.
                            assert!((slope.abs() - 1.0).abs() < 1e-9, "{}", out.name);
                        }
                    }
                }
            }
        }
    }

    /// The same check for the three-link table: an input a law does not read leaves an
    /// output bit for bit unchanged, and every declared partial is well away from zero at a
    /// generic point, except the wrist identity of the module docs.
    #[test]
    fn three_link_output_dependencies_are_exactly_what_the_laws_read() {
        use crate::ThreeLinkModel;
        let table = <crate::family::ThreeLink as ControllerFamily<3>>::table();
        let vars = table.description.variables();
        // The structure lists the unfiltered dependencies; the start values' filters (off
        // here) only zero some of them (module docs).
        let mut p = *ThreeLinkModel::new().parameters();
        (p.acceleration_cutoff_hz, p.force_cutoff_hz) = (0.0, 0.0);
        let c = p.build().unwrap();
        let generic = |o: f64| {
            let v = |k: f64| {
                Vector::<3>::from_fn(|r, _| 0.3 + 0.17 * (o + 3.1 * k + 1.7 * r as f64).sin())
            };
            let mut m = Measurement {
                q: v(0.0),
                qd: v(1.0),
                x: v(2.0),
                xd: v(3.0),
                xdd: v(4.0),
                force: v(5.0) * 4.0,
            };
            m.q[1] += 1.2; // away from sin q2 = 0
            m
        };
        let base = [generic(0.0), generic(0.9)];
        let state = ControllerState {
            dhat_m: Vector::<3>::new(1.0, -2.0, 0.4),
            dhat_s: Vector::<3>::new(0.5, 0.3, -0.2),
            ..ControllerState::initial(&base[0], &base[1])
        };
        let eval = |m: &[Measurement<3>; 2]| -> Vec<f64> {
            let out = c.evaluate(&state, &m[0], &m[1]).unwrap().output;
            vars.iter()
                .zip(&table.bindings)
                .filter_map(|(_, b)| match *b {
                    Binding::Output { signal, index } => Some(signal.value(&out)[index]),
                    _ => None,
                })
                .collect()
        };
        let outs: Vec<&Variable> = vars
            .iter()
            .filter(|v| v.causality == Causality::Output)
            .collect();
        let out_bindings: Vec<Binding> = table
            .bindings
            .iter()
            .copied()
            .filter(|b| matches!(b, Binding::Output { .. }))
            .collect();
        let y0 = eval(&base);
        let h = 1e-4;
        let (mut checked, mut wrist_zero) = (0, 0);
        for (input, b) in vars.iter().zip(&table.bindings) {
            let Binding::Input {
                side,
                signal,
                index,
            } = *b
            else {
                continue;
            };
            let mut m = base;
            let mi = &mut m[side as usize];
            let v = match signal {
                InputSignal::Q => &mut mi.q,
                InputSignal::Qd => &mut mi.qd,
                InputSignal::X => &mut mi.x,
                InputSignal::Xd => &mut mi.xd,
                InputSignal::Xdd => &mut mi.xdd,
                InputSignal::Force => &mut mi.force,
            };
            v[index] += h;
            let y = eval(&m);
            for (k, out) in outs.iter().enumerate() {
                let u = unknown_in(&table.description.structure().outputs, out.value_reference)
                    .unwrap();
                let deps = u.dependencies.as_deref().unwrap();
                let slope = (y[k] - y0[k]) / h;
                // The wrist identity (module docs): τ[3] of a side reads no own joint velocity.
                let wrist = matches!(
                    (out_bindings[k], signal),
                    (
                        Binding::Output {
                            signal: OutputSignal::TauM | OutputSignal::TauS,
                            index: 2,
                        },
                        InputSignal::Qd,
                    )
                ) && (side == Side::Master)
                    == matches!(
                        out_bindings[k],
                        Binding::Output {
                            signal: OutputSignal::TauM,
                            ..
                        }
                    );
                if deps.contains(&input.value_reference) && wrist {
                    // Identically zero, up to round-off in Jᵀ (M̂x ...) of O(10) N·m.
                    assert!(
                        slope.abs() < 1e-8,
                        "{} on {}: {slope}",
                        out.name,
                        input.name
                    );
                    wrist_zero += 1;
                } else if deps.contains(&input.value_reference) {
                    assert!(
                        slope.abs() > 1e-6,
                        "{} on {}: {slope}",
                        out.name,
                        input.name
                    );
                    checked += 1;
                } else {
                    assert_eq!(y[k], y0[k], "{} on {}", out.name, input.name);
                }
            }
        }
        // 4 commands × 3 × (5 own + 4 other signals) × 3 + 3 differences × 3 × 2 sides, of
        // which the two wrist torques on their side's three joint velocities vanish.
        assert_eq!(wrist_zero, 2 * 3);
        assert_eq!(checked + wrist_zero, 4 * 3 * 9 * 3 + 3 * 3 * 2);
    }

    #[test]
    fn fixed_force_error_kind_is_zero_with_the_force_filter_on() {
        // `error.df` is declared `fixed`: its factor is 1 with the filter off (checked above)
        // and 0 with `filter.forceCutoff` > 0, where the law reads the filter state.
        let mut cfg = start_config();
        cfg.filters.force_hz = Some(20.0);
        let base = generic_point();
        let state = ControllerState::initial(&base[0], &base[1]);
        let y0 = outputs(&cfg, &state, &base);
        let mut m = base;
        m[0].force[0] += 1e-3;
        let y = outputs(&cfg, &state, &m);
        let df1 = output_vars()
            .iter()
            .position(|v| v.name == "error.df[1]")
            .unwrap();
        assert_eq!(y[df1], y0[df1]);
    }

    #[test]
    fn named_dependencies_match_the_brief() {
        let names = |vr: Option<&[u32]>| -> Vec<String> {
            vr.unwrap()
                .iter()
                .map(|&vr| TABLE.description.by_vr(vr).unwrap().name.clone())
                .collect()
        };
        let vr = |name: &str| by_name(name).unwrap().value_reference;
        let expand = |list: &[&str]| -> Vec<String> {
            list.iter()
                .flat_map(|n| [format!("{n}[1]"), format!("{n}[2]")])
                .collect()
        };
        let master_cmd = expand(&[
            "master.q",
            "master.qd",
            "master.x",
            "master.xd",
            "master.fh",
            "slave.x",
            "slave.xd",
            "slave.xdd",
            "slave.fe",
        ]);
        let mut sorted = master_cmd.clone();
        sorted.sort_by_key(|n| vr(n));
        for out in [
            "master.f[1]",
            "master.f[2]",
            "master.tau[1]",
            "master.tau[2]",
        ] {
            assert_eq!(names(output_dependencies(vr(out))), sorted, "{out}");
        }
        let mut slave_cmd = expand(&[
            "slave.q",
            "slave.qd",
            "slave.x",
            "slave.xd",
            "slave.fe",
            "master.x",
            "master.xd",
            "master.xdd",
            "master.fh",
        ]);
        slave_cmd.sort_by_key(|n| vr(n));
        assert_eq!(names(output_dependencies(vr("slave.tau[2]"))), slave_cmd);
        for out in ["master.dHat[1]", "slave.dHat[2]"] {
            assert_eq!(output_dependencies(vr(out)), Some(&[][..]), "{out}");
        }
        assert_eq!(
            names(output_dependencies(vr("error.dx[2]"))),
            ["master.x[2]", "slave.x[2]"]
        );
        assert_eq!(
            names(output_dependencies(vr("error.dxd[1]"))),
            ["master.xd[1]", "slave.xd[1]"]
        );
        assert_eq!(
            names(output_dependencies(vr("error.df[1]"))),
            ["master.fh[1]", "slave.fe[1]"]
        );
        assert_eq!(output_dependencies(vr("gains.gamma")), None);
        assert_eq!(output_dependencies(100_000), None);
    }

    #[test]
    fn initial_output_dependencies_on_parameters_are_exactly_what_the_laws_read() {
        let base = generic_point();
        let state = ControllerState::initial(&base[0], &base[1]);
        let cfg0 = start_config();
        let y0 = outputs(&cfg0, &state, &base);
        for p in variables()
            .iter()
            .filter(|v| v.causality == Causality::Parameter)
        {
            let mut cfg = cfg0;
            let changed = match p.start.clone().unwrap() {
                StartValue::Real(v) => StartValue::Real(v + 0.1 * v.abs().max(1.0)),
                StartValue::Boolean(b) => StartValue::Boolean(!b),
                // The other item of the two-item FilterForm.
                StartValue::Enumeration(v) => StartValue::Enumeration(3 - v),
                other => panic!("{other:?}"),
            };
            apply(&mut cfg, binding_of(p), changed);
            let y = outputs(&cfg, &state, &base);
            for (k, out) in output_vars().into_iter().enumerate() {
                let declared = initial_dependencies(out.value_reference)
                    .unwrap()
                    .contains(&p.value_reference);
                if !declared {
                    assert_eq!(y[k], y0[k], "{} on {}", out.name, p.name);
                } else if distal_torque_identity(out, p) {
                    // Round-off only (see `distal_torque_identity`), outputs of O(10) N·m.
                    assert!((y[k] - y0[k]).abs() < 1e-12, "{} on {}", out.name, p.name);
                } else {
                    // A 10 % parameter change moves every dependent output by far more.
                    assert!((y[k] - y0[k]).abs() > 1e-6, "{} on {}", out.name, p.name);
                }
            }
        }
        // Initial unknowns that are outputs read the same inputs as at communication points.
        for out in output_vars() {
            let inputs: Vec<u32> = initial_dependencies(out.value_reference)
                .unwrap()
                .iter()
                .copied()
                .filter(|&vr| TABLE.description.by_vr(vr).unwrap().causality == Causality::Input)
                .collect();
            assert_eq!(inputs, output_dependencies(out.value_reference).unwrap());
        }
    }

    #[test]
    fn calculated_parameter_dependencies_follow_14_15_and_remark_4() {
        // Full, unsymmetric gains so that no entry's influence vanishes by structure.
        let m = |a, b, c, d| Matrix::<2>::new(a, b, c, d);
        let gains = Gains {
            kmv: m(10.0, 1.0, 0.5, 12.0),
            kmp: m(20.0, -1.0, 2.0, 18.0),
            ksv: m(9.0, 0.4, -0.6, 11.0),
            ksp: m(21.0, 1.5, 0.5, 19.0),
            cmf: m(1.0, 0.2, 0.1, 1.5),
            csf: m(0.8, -0.1, 0.3, 1.2),
            lm: m(20.0, 0.0, 0.0, 22.0),
            ls: m(18.0, 0.0, 0.0, 25.0),
            gamma: 1.2,
        };
        let values = |g: &Gains<2>| {
            let r = TheoremReport::new(g);
            let (kv, kp) = (r.kv.unwrap(), r.kp.unwrap());
            variables()
                .iter()
                .filter_map(|v| match binding_of(v) {
                    Binding::Calculated(CalcId::Kv { row, col }) => Some(kv[(row, col)]),
                    Binding::Calculated(CalcId::Kp { row, col }) => Some(kp[(row, col)]),
                    Binding::Calculated(CalcId::Kappa1) => r.kappa1,
                    Binding::Calculated(CalcId::Kappa2) => r.kappa2,
                    Binding::Calculated(CalcId::RateBound) => r.rate_bound,
                    Binding::Calculated(CalcId::ConditionsHold) => {
                        Some(f64::from(u8::from(r.all_hold())))
                    }
                    _ => None,
                })
                .collect::<Vec<f64>>()
        };
        let calc: Vec<&Variable> = variables()
            .iter()
            .filter(|v| v.causality == Causality::CalculatedParameter)
            .collect();
        let v0 = values(&gains);
        for p in variables()
            .iter()
            .filter(|v| v.causality == Causality::Parameter)
        {
            let mut g = gains;
            match binding_of(p) {
                Binding::Gain { gain, row, col } => gain.matrix_mut(&mut g)[(row, col)] += 0.05,
                Binding::Gamma => g.gamma += 0.05,
                _ => {
                    // Nothing but gains enters (14)-(15) and Remark 4.
                    for c in &calc {
                        assert!(
                            !initial_dependencies(c.value_reference)
                                .unwrap()
                                .contains(&p.value_reference),
                            "{} on {}",
                            c.name,
                            p.name
                        );
                    }
                    continue;
                }
            }
            let v = values(&g);
            for (k, c) in calc.iter().enumerate() {
                let declared = initial_dependencies(c.value_reference)
                    .unwrap()
                    .contains(&p.value_reference);
                let moved = v[k] != v0[k];
                if matches!(
                    binding_of(c),
                    Binding::Calculated(CalcId::Kv { .. } | CalcId::Kp { .. })
                ) {
                    // Linear in Kmv.. (14)-(15): exact structure at a generic point.
                    assert_eq!(moved, declared, "{} on {}", c.name, p.name);
                } else {
                    // min/max pick one active term: a declared dependency may be locally
                    // inactive, an undeclared one must never act.
                    assert!(declared || !moved, "{} on {}", c.name, p.name);
                }
            }
        }
        let kinds: Vec<ScalarKind> = calc.iter().map(|c| c.kind).collect();
        assert_eq!(kinds.last(), Some(&ScalarKind::Boolean));
    }
}
