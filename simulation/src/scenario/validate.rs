//! Checks of single values, each naming the field it checks.

use super::*;
use crate::interaction::Xy;
use nalgebra::Vector2;
use teleop_core::{FilterCutoffs, FilterForm, PlanarLink, TwoLinkParams, Vector};

pub(super) fn positive(field: &str, v: f64) -> Result<f64, ScenarioError> {
    if v.is_finite() && v > 0.0 {
        Ok(v)
    } else {
        Err(bad(field, format!("{v} must be positive and finite")))
    }
}

pub(super) fn non_negative(field: &str, v: f64) -> Result<f64, ScenarioError> {
    if v.is_finite() && v >= 0.0 {
        Ok(v)
    } else {
        Err(bad(field, format!("{v} must be finite and ≥ 0")))
    }
}

pub(super) fn params(field: &str, p: &TwoLinkParams) -> Result<(), ScenarioError> {
    p.validate().map_err(|(name, v)| {
        bad(
            format!("{field}.{name}"),
            format!("{v} must be positive and finite"),
        )
    })
}

pub(super) fn vec2(a: &Xy) -> Vector2<f64> {
    Vector2::new(a[0], a[1])
}

pub(super) fn finite_xy(field: &str, a: &Xy) -> Result<Vector2<f64>, ScenarioError> {
    if a.iter().all(|v| v.is_finite()) {
        Ok(vec2(a))
    } else {
        Err(bad(field, format!("{a:?} must be finite")))
    }
}

pub(super) fn unit_normal(field: &str, a: &Xy) -> Result<Vector2<f64>, ScenarioError> {
    let n = finite_xy(field, a)?;
    let len = n.norm();
    if len < 1e-12 {
        return Err(bad(field, "normal must be a non-zero vector"));
    }
    Ok(n / len)
}

/// The measurement filters of `[controller.filters]` in `mode` at the controller `period`,
/// naming the key of the first problem.
pub(super) fn filter_cutoffs(
    f: &FiltersSection,
    mode: ModeName,
    period: f64,
) -> Result<FilterCutoffs, ScenarioError> {
    let form = match (f.form, mode) {
        (None, mode) => FilterFormName::default_for(mode),
        (Some(FilterFormName::Digital), ModeName::Continuous) => {
            return Err(bad(
                "controller.filters.form",
                "the digital form is a discrete-time filter at the controller period and \
                     continuous mode has no period: use form = \"zoh_state\" (the continuous \
                     filter) or mode = \"sampled\"",
            ));
        }
        (Some(form), _) => form,
    };
    let filters = FilterCutoffs {
        acceleration_hz: f.acceleration_hz,
        force_hz: f.force_hz,
        form: match form {
            FilterFormName::ZohState => FilterForm::ZohState,
            FilterFormName::Digital => FilterForm::Digital { period },
        },
    };
    filters.validate().map_err(|(n, v)| {
        bad(
            format!("controller.filters.{n}"),
            format!("{v} must be positive"),
        )
    })?;
    Ok(filters)
}

/// `v` as a vector of `N`, or an error naming `field` and both lengths.
pub(super) fn vector<const N: usize>(field: &str, v: &[f64]) -> Result<Vector<N>, ScenarioError> {
    if v.len() != N {
        return Err(bad(
            field,
            format!("needs {N} entries, one per joint or axis (got {})", v.len()),
        ));
    }
    if !v.iter().all(|x| x.is_finite()) {
        return Err(bad(field, format!("{v:?} must be finite")));
    }
    Ok(Vector::<N>::from_fn(|i, _| v[i]))
}

/// The links of `section` as `N` validated [`PlanarLink`]s.
pub(super) fn links<const N: usize>(
    field: &str,
    section: &LinksSection,
) -> Result<[PlanarLink; N], ScenarioError> {
    let l = &section.links;
    if l.len() != N {
        return Err(bad(
            format!("{field}.links"),
            format!(
                "{} links: this scenario family has arms of {N} links (two-link arms use \
                 [master.true] with m1, m2, l1, l2)",
                l.len()
            ),
        ));
    }
    let out: [PlanarLink; N] = std::array::from_fn(|i| PlanarLink {
        mass: l[i].mass,
        length: l[i].length,
        com: l[i].com,
        inertia: l[i].inertia,
    });
    for (i, link) in out.iter().enumerate() {
        link.validate().map_err(|(name, v)| {
            bad(
                format!("{field}.links[{i}].{name}"),
                format!("{v} is out of range (mass, length > 0; inertia ≥ 0; all finite)"),
            )
        })?;
    }
    Ok(out)
}
