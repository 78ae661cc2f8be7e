//! The controller's table against the brief and the paper: counts, value-reference layout,
//! bindings, start values (Section IV typed in independently).

use super::*;

fn variables() -> &'static [Variable] {
    TABLE.description.variables()
}

fn binding(name: &str) -> Binding {
    let i = TABLE
        .description
        .index_of(by_name(name).unwrap().value_reference)
        .unwrap();
    TABLE.bindings[i]
}

#[test]
fn counts_per_group_match_the_brief() {
    // 2 sides × 6 signals × 2 components; 9 outputs × 2; 8 gains × 4 + γ + 8 nominal
    // + gravity + tolerance + 3 switches + 2 filter cutoffs + filter form and period; Kv, Kp
    // (4 each) + κ1, κ2, rate, holds.
    let count = |c: Causality| variables().iter().filter(|v| v.causality == c).count();
    assert_eq!(count(Causality::Input), 24);
    assert_eq!(count(Causality::Output), 18);
    assert_eq!(count(Causality::Parameter), 32 + 1 + 8 + 2 + 3 + 2 + 2);
    assert_eq!(count(Causality::CalculatedParameter), 12);
    assert_eq!(variables().len(), 104);
    assert_eq!(TABLE.bindings.len(), 104);
}

#[test]
fn value_references_are_grouped_dense_and_ascending() {
    let vrs: Vec<u32> = variables().iter().map(|v| v.value_reference).collect();
    assert!(
        vrs.windows(2).all(|w| w[0] < w[1]),
        "ascending, hence unique"
    );
    for (c, base) in [
        (Causality::Input, INPUT_VR_BASE),
        (Causality::Output, OUTPUT_VR_BASE),
        (Causality::Parameter, PARAMETER_VR_BASE),
        (Causality::CalculatedParameter, CALCULATED_VR_BASE),
    ] {
        let group: Vec<u32> = variables()
            .iter()
            .filter(|v| v.causality == c)
            .map(|v| v.value_reference)
            .collect();
        let expected: Vec<u32> = (base..base + group.len() as u32).collect();
        assert_eq!(group, expected, "{c:?} dense from {base}");
    }
    for vr in [24, 99, 118, 199, 250, 399, 412, 10_000, u32::MAX] {
        assert_eq!(TABLE.description.by_vr(vr), None, "vr {vr}");
    }
}

#[test]
fn bindings_match_names_and_vr_helpers() {
    for (v, b) in variables().iter().zip(&TABLE.bindings) {
        match *b {
            Binding::Input {
                side,
                signal,
                index,
            } => {
                assert_eq!(v.value_reference, input_vr(side, signal, index));
                assert!(v.name.starts_with(side.name()), "{}", v.name);
                assert!(v.name.ends_with(&format!("[{}]", index + 1)), "{}", v.name);
            }
            Binding::Output { signal, index } => {
                assert_eq!(v.value_reference, output_vr(signal, index));
                assert!(v.name.ends_with(&format!("[{}]", index + 1)), "{}", v.name);
            }
            Binding::Gain { gain, row, col } => assert_eq!(
                v.name,
                format!("gains.{}[{},{}]", gain.as_str(), row + 1, col + 1)
            ),
            Binding::Switch(_) | Binding::Calculated(CalcId::ConditionsHold) => {
                assert_eq!(v.kind, ScalarType::Boolean, "{}", v.name)
            }
            Binding::FilterForm => assert_eq!(v.kind, ScalarType::Enumeration, "{}", v.name),
            _ => assert_eq!(v.kind, ScalarType::Real, "{}", v.name),
        }
    }
    // Typed in from the layout: master signals 0–11, slave 12–23, outputs from 100.
    assert_eq!(by_name("master.fh[2]").unwrap().value_reference, 11);
    assert_eq!(by_name("slave.fe[1]").unwrap().value_reference, 22);
    assert_eq!(by_name("error.df[2]").unwrap().value_reference, 117);
    assert_eq!(
        by_name("theorem.conditionsHold").unwrap().value_reference,
        411
    );
    assert_eq!(
        binding("slave.xdd[1]"),
        Binding::Input {
            side: Side::Slave,
            signal: InputSignal::Xdd,
            index: 0
        }
    );
}

#[test]
fn start_values_are_the_papers() {
    // Section IV, typed in from the text: Kmv = Ksv = 10 I, Kmp = Ksp = 20 I,
    // Cmf = Csf = I, Lm = Ls = 20 I, γ = 1; nominal parameters; q0m = (30°, 135°).
    let start = |name: &str| by_name(name).unwrap().start_real().unwrap();
    for (gain, diag) in [
        ("Kmv", 10.0),
        ("Ksv", 10.0),
        ("Kmp", 20.0),
        ("Ksp", 20.0),
        ("Cmf", 1.0),
        ("Csf", 1.0),
        ("Lm", 20.0),
        ("Ls", 20.0),
    ] {
        for (i, j) in [(1, 1), (1, 2), (2, 1), (2, 2)] {
            let expect = if i == j { diag } else { 0.0 };
            assert_eq!(start(&format!("gains.{gain}[{i},{j}]")), expect, "{gain}");
        }
    }
    assert_eq!(start("gains.gamma"), 1.0);
    for (name, value) in [
        ("master.nominal.m1", 2.82),
        ("master.nominal.m2", 2.36),
        ("master.nominal.l1", 0.62),
        ("master.nominal.l2", 0.56),
        ("slave.nominal.m1", 1.16),
        ("slave.nominal.m2", 1.29),
        ("slave.nominal.l1", 0.38),
        ("slave.nominal.l2", 0.52),
        ("gravity", 9.81),
        ("singularityTolerance", 1e-3),
        // The stability map's choice at 1 ms (ControllerFamily::FILTER_CUTOFF_HZ), both filters on.
        ("filter.accelerationCutoff", 20.0),
        ("filter.forceCutoff", 20.0),
        ("filter.samplePeriod", 1e-3),
    ] {
        assert_eq!(start(name), value, "{name}");
    }
    // Degrees to radians, a few ulps of round-off.
    assert!((start("master.q[1]") - std::f64::consts::FRAC_PI_6).abs() < 1e-15);
    assert!((start("master.q[2]") - 0.75 * std::f64::consts::PI).abs() < 1e-15);
    assert_eq!(start("slave.q[1]"), 0.0);
    assert!((start("slave.q[2]") - std::f64::consts::FRAC_PI_2).abs() < 1e-15);
    // Slave FK with l1 = l2 = 0.5 at (0, 90°) is (0.5, 0.5); cos(π/2) round-off ~6e-17.
    assert!((start("slave.x[1]") - 0.5).abs() < 1e-15);
    assert!((start("slave.x[2]") - 0.5).abs() < 1e-15);
    for name in [
        "master.qd[1]",
        "slave.xdd[2]",
        "master.fh[1]",
        "slave.fe[2]",
    ] {
        assert_eq!(start(name), 0.0, "{name}");
    }
    let boolean = |name: &str| by_name(name).unwrap().start_boolean().unwrap();
    assert!(boolean("observer.enabled"));
    assert!(boolean("accelerationTerms"));
    assert!(!boolean("theorem.violationIsWarning"));
    // Bounds: physical domains only.
    assert_eq!(by_name("slave.nominal.m2").unwrap().min, Some(0.0));
    assert_eq!(by_name("singularityTolerance").unwrap().max, Some(1.0));
    assert_eq!(by_name("master.q[1]").unwrap().min, None);
}

#[test]
fn the_table_fits_the_layer() {
    assert_eq!(
        fmi2_export::check_model::<crate::ControllerModel>(),
        Vec::<String>::new()
    );
}

#[test]
fn the_identifier_is_the_stem_and_the_familys_name_finds_the_description() {
    // The two-link family appends nothing.
    assert_eq!(description().model_identifier(), "dob_teleop");
    let found = crate::description_of("two_link").map(|d| d.guid());
    assert_eq!(found, Some(description().guid()));
    assert!(crate::description_of("four_link").is_none());
}

/// The three-link table: the same generator with `N = 3` and the planar links' parameters.
mod three_link {
    use super::*;
    use crate::family::{ControllerFamily, ThreeLink};

    fn table() -> &'static Table {
        ThreeLink::table()
    }

    fn var(name: &str) -> &'static Variable {
        table()
            .by_name(name)
            .unwrap_or_else(|| panic!("no variable {name}"))
    }

    #[test]
    fn counts_and_value_reference_layout_fit() {
        // 2 sides × 6 signals × 3; 9 outputs × 3; 8 gains × 9 + γ + 2 × 3 links × 4 fields
        // + gravity + tolerance + 3 switches + 2 cutoffs + form + period; Kv, Kp (9 each)
        // + κ1, κ2, rate, holds.
        let vars = table().description.variables();
        let group = |c: Causality| -> Vec<u32> {
            vars.iter()
                .filter(|v| v.causality == c)
                .map(|v| v.value_reference)
                .collect()
        };
        let dense = |base: u32, n: u32| (base..base + n).collect::<Vec<u32>>();
        assert_eq!(group(Causality::Input), dense(INPUT_VR_BASE, 36));
        assert_eq!(group(Causality::Output), dense(OUTPUT_VR_BASE, 27));
        let params = 72 + 1 + 24 + 2 + 3 + 2 + 2;
        assert_eq!(
            group(Causality::Parameter),
            dense(PARAMETER_VR_BASE, params)
        );
        assert_eq!(
            group(Causality::CalculatedParameter),
            dense(CALCULATED_VR_BASE, 22)
        );
        // Each group ends before the next one starts.
        const { assert!(INPUT_VR_BASE + 36 <= OUTPUT_VR_BASE) };
        const { assert!(OUTPUT_VR_BASE + 27 <= PARAMETER_VR_BASE) };
        assert!(PARAMETER_VR_BASE + params <= CALCULATED_VR_BASE);
        assert_eq!(table().bindings.len(), vars.len());
        // Typed in from the layout: master signals 0–17 (fh 15–17), slave 18–35.
        assert_eq!(var("master.fh[3]").value_reference, 17);
        assert_eq!(var("slave.q[1]").value_reference, 18);
        assert_eq!(var("slave.fe[3]").value_reference, 35);
        assert_eq!(var("error.df[3]").value_reference, 126);
        assert_eq!(var("gains.Kmv[3,3]").value_reference, 208);
        assert_eq!(var("gains.gamma").value_reference, 272);
        assert_eq!(var("master.nominal.link[1].mass").value_reference, 273);
        assert_eq!(var("slave.nominal.link[3].inertia").value_reference, 296);
        assert_eq!(var("theorem.Kp[3,3]").value_reference, 417);
        assert_eq!(var("theorem.conditionsHold").value_reference, 421);
        assert_eq!(
            table().binding("master.nominal.link[2].com"),
            Some(Binding::Nominal {
                side: Side::Master,
                // Link 2 (index 1) of 4 fields each, its third field: 1 · 4 + 2.
                index: 6
            })
        );
    }

    #[test]
    fn the_angular_axis_has_angular_units() {
        let unit = |name: &str| var(name).unit.clone().unwrap_or_default();
        // Joint signals are angles on every axis; task signals only on the third.
        assert_eq!(unit("master.q[3]"), "rad");
        assert_eq!(unit("master.x[1]"), "m");
        assert_eq!(unit("master.x[3]"), "rad");
        assert_eq!(unit("slave.xd[3]"), "rad/s");
        assert_eq!(unit("slave.xdd[3]"), "rad/s2");
        assert_eq!(unit("master.fh[3]"), "N.m");
        assert_eq!(unit("master.f[3]"), "N.m");
        assert_eq!(unit("master.tau[1]"), "N.m");
        assert_eq!(unit("error.dx[3]"), "rad");
        assert_eq!(unit("error.dx[2]"), "m");
        // Gains: [x_i]/[x_j] per s or s², [f_i]/[f_j] per s, [x_i] s⁻² / [f_j] (rad = 1).
        assert_eq!(unit("gains.Kmv[3,3]"), "1/s");
        assert_eq!(unit("gains.Kmv[1,3]"), "m/s");
        assert_eq!(unit("gains.Kmv[3,1]"), "1/(m.s)");
        assert_eq!(unit("gains.Ksp[2,3]"), "m/s2");
        assert_eq!(unit("gains.Ksp[3,2]"), "1/(m.s2)");
        assert_eq!(unit("gains.Lm[1,3]"), "1/(m.s)");
        assert_eq!(unit("gains.Lm[3,1]"), "m/s");
        assert_eq!(unit("gains.Cmf[1,1]"), "1/kg");
        assert_eq!(unit("gains.Cmf[3,3]"), "1/(kg.m2)");
        assert_eq!(unit("gains.Csf[1,3]"), "1/(kg.m)");
        assert_eq!(unit("theorem.Kp[3,1]"), "1/(m.s2)");
        assert_eq!(unit("master.nominal.link[3].inertia"), "kg.m2");
        assert_eq!(unit("slave.nominal.link[2].com"), "m");
    }

    #[test]
    fn start_values_are_the_documented_three_link_arms() {
        let start = |name: &str| var(name).start_real().unwrap();
        // The paper's gains times I₃, typed in.
        for (gain, diag) in [("Kmv", 10.0), ("Ksp", 20.0), ("Csf", 1.0), ("Ls", 20.0)] {
            for i in 1..=3 {
                for j in 1..=3 {
                    let expect = if i == j { diag } else { 0.0 };
                    assert_eq!(start(&format!("gains.{gain}[{i},{j}]")), expect);
                }
            }
        }
        // Links: point masses of Section IV's nominal values, then the wrist rod.
        assert_eq!(start("master.nominal.link[1].mass"), 2.82);
        assert_eq!(start("master.nominal.link[2].length"), 0.56);
        assert_eq!(start("master.nominal.link[2].com"), 0.56);
        assert_eq!(start("slave.nominal.link[1].inertia"), 0.0);
        assert_eq!(start("slave.nominal.link[3].com"), 0.15); // half the 0.3 m wrist rod
        // The nominal slave wrist, a uniform rod of 0.96 kg and 0.3 m: I = m l² / 12, to
        // round-off (a few ulps of 7.2e-3).
        assert!((start("slave.nominal.link[3].inertia") - 0.96 * 0.09 / 12.0).abs() < 1e-17);
        let deg = std::f64::consts::PI / 180.0;
        assert_eq!(start("master.q[3]"), -75.0 * deg);
        assert_eq!(start("slave.q[3]"), 15.0 * deg);
        // The centre of mass may lie anywhere on the link's line: no bound; the rest ≥ 0.
        assert_eq!(var("master.nominal.link[1].com").min, None);
        assert_eq!(var("master.nominal.link[1].inertia").min, Some(0.0));
        assert_eq!(var("master.nominal.link[1].mass").min, Some(0.0));
    }

    #[test]
    fn the_table_fits_the_layer() {
        assert_eq!(
            fmi2_export::check_model::<crate::ThreeLinkModel>(),
            Vec::<String>::new()
        );
    }

    #[test]
    fn the_identifier_is_the_stem_with_the_suffix_and_the_name_finds_it() {
        let md = &table().description;
        assert_eq!(md.model_identifier(), "dob_teleop_3link");
        let found = crate::description_of("three_link").map(|d| d.guid());
        assert_eq!(found, Some(md.guid()));
    }
}

/// The name lists a host connects by are the tables' own variables, in value-reference order.
#[test]
fn input_and_command_names_are_the_tables_in_order() {
    use crate::family::{ControllerFamily, ThreeLink};
    fn check(table: &Table, dim: usize) {
        let of = |c: Causality| -> Vec<String> {
            table
                .description
                .variables()
                .iter()
                .filter(|v| v.causality == c)
                .map(|v| v.name.clone())
                .collect()
        };
        assert_eq!(input_names(dim), of(Causality::Input));
        let outputs = of(Causality::Output);
        // The commands are the first six output vectors (error.* follow).
        assert_eq!(
            output_names(dim, OutputSignal::COMMANDS),
            outputs[..6 * dim]
        );
        assert_eq!(outputs[6 * dim], "error.dx[1]");
    }
    check(&TABLE, 2);
    check(ThreeLink::table(), 3);
    // Typed in from the layout: the master's six signals of two components, then the slave.
    assert_eq!(input_names(2)[11], "master.fh[2]");
    assert_eq!(input_names(3)[18], "slave.q[1]");
}
