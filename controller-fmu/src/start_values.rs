//! The one mapping from a native controller configuration (what a scenario's `[controller]`
//! builds) to the controller FMU's parameter start values, by variable name and typed: the
//! SSP exporter, the FMU master and `teleop-system` all call it.

use modeldesc::Start;
use teleop_core::{ControllerConfig, FilterForm, TwoLinkArm};

/// The native configuration of the controller this FMU stands in for.
pub type Config = ControllerConfig<2, TwoLinkArm, TwoLinkArm>;

/// The parameter values (by variable name) that reproduce `config`.
///
/// Gravity and the singularity tolerance are one parameter each in the FMU, so both nominal
/// arms must agree on them. `theorem.violationIsWarning` is set: the native controller accepts
/// gains that violate Theorems 1–2 (it reports them), and so must its stand-in. The filter
/// form is passed as `filter.form` with the digital form's period as `filter.samplePeriod`
/// (the FMU's default period when the form is `zoh_state`). Errors name the field.
pub fn start_values(config: &Config) -> Result<Vec<(String, Start)>, String> {
    let (m, s) = (&config.master, &config.slave);
    for (what, a, b) in [
        ("gravity", m.gravity, s.gravity),
        (
            "singularity_tolerance",
            m.singularity_tolerance,
            s.singularity_tolerance,
        ),
    ] {
        if a != b {
            return Err(format!(
                "the FMU has one {what} for both nominal arms; master {a} != slave {b}"
            ));
        }
    }
    let f = &config.filters;
    let mut out: Vec<(String, Start)> = Vec::new();
    let mut real = |name: String, v: f64| out.push((name, Start::Real(v)));
    for (name, matrix) in config.gains.matrices() {
        for i in 0..2 {
            for j in 0..2 {
                real(format!("gains.{name}[{},{}]", i + 1, j + 1), matrix[(i, j)]);
            }
        }
    }
    real("gains.gamma".into(), config.gains.gamma);
    for (side, arm) in [("master", m), ("slave", s)] {
        let p = &arm.params;
        for (field, v) in [("m1", p.m1), ("m2", p.m2), ("l1", p.l1), ("l2", p.l2)] {
            real(format!("{side}.nominal.{field}"), v);
        }
    }
    real("gravity".into(), m.gravity);
    real("singularityTolerance".into(), m.singularity_tolerance);
    // The FMU's cutoff 0 means "off", the native `None`.
    real(
        "filter.accelerationCutoff".into(),
        f.acceleration_hz.unwrap_or(0.0),
    );
    real("filter.forceCutoff".into(), f.force_hz.unwrap_or(0.0));
    let (form, period) = match f.form {
        FilterForm::ZohState => (crate::table::FILTER_FORM_ZOH_STATE, 1e-3),
        FilterForm::Digital { period } => (crate::table::FILTER_FORM_DIGITAL, period),
    };
    real("filter.samplePeriod".into(), period);
    out.push(("filter.form".into(), Start::Enumeration(form)));
    for (name, v) in [
        ("observer.enabled", config.switches.observer),
        ("accelerationTerms", config.switches.acceleration_terms),
        ("theorem.violationIsWarning", true),
    ] {
        out.push((name.into(), Start::Boolean(v)));
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use teleop_core::{FilterCutoffs, Gains, Switches, TwoLinkParams};

    fn config() -> Config {
        let arm = |m| {
            TwoLinkArm::new(
                TwoLinkParams {
                    m1: m,
                    m2: 1.5,
                    l1: 0.5,
                    l2: 0.4,
                },
                9.81,
            )
        };
        Config {
            master: arm(2.0),
            slave: arm(3.0),
            gains: Gains::paper(),
            switches: Switches::default(),
            filters: FilterCutoffs::default(),
        }
    }

    /// Every mapped name is a parameter of the table with the same type, and every
    /// parameter of the table (Real or Boolean) is mapped.
    #[test]
    fn every_parameter_is_mapped_with_its_type() {
        let values = start_values(&config()).unwrap();
        let md = crate::description();
        for (name, v) in &values {
            let var = md.by_name(name).unwrap_or_else(|| panic!("{name}"));
            assert_eq!(var.causality, modeldesc::Causality::Parameter, "{name}");
            assert_eq!(var.kind, v.scalar_type(), "{name}");
        }
        let params = md
            .variables()
            .iter()
            .filter(|v| v.causality == modeldesc::Causality::Parameter)
            .count();
        assert_eq!(values.len(), params);
        let get = |n: &str| values.iter().find(|(m, _)| m == n).unwrap().1.clone();
        assert_eq!(get("master.nominal.m1"), Start::Real(2.0));
        assert_eq!(get("slave.nominal.m1"), Start::Real(3.0));
    }

    #[test]
    fn what_the_fmu_cannot_represent_is_refused_and_the_filter_form_passes() {
        let mut c = config();
        c.slave.gravity = 9.8;
        assert!(start_values(&c).unwrap_err().contains("gravity"));
        // The digital form passes through with its period.
        let mut c = config();
        c.filters.force_hz = Some(20.0);
        c.filters.form = FilterForm::Digital { period: 2e-3 };
        let v = start_values(&c).unwrap();
        let get = |n: &str| v.iter().find(|(m, _)| m == n).unwrap().1.clone();
        assert_eq!(get("filter.form"), Start::Enumeration(2));
        assert_eq!(get("filter.samplePeriod"), Start::Real(2e-3));
    }
}
