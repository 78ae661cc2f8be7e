//! Checks of single values, each naming the field it checks.

use super::*;
use crate::arm_model::ArmParameters;
use crate::family::ArmFamily;
use crate::interaction::Xy;
use nalgebra::Vector2;
use teleop_core::{FilterCutoffs, FilterForm, Matrix, PlanarLink, TwoLinkParams, Vector, theorem};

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

/// `links` as `N` validated [`PlanarLink`]s, naming `{field}.links[i].key`.
pub(super) fn links<const N: usize>(
    field: &str,
    links: &[LinkSection],
) -> Result<[PlanarLink; N], ScenarioError> {
    if links.len() != N {
        return Err(bad(
            format!("{field}.links"),
            format!(
                "{} links: these arms have {N} (as many as the master's arm)",
                links.len()
            ),
        ));
    }
    let out: [PlanarLink; N] = std::array::from_fn(|i| PlanarLink {
        mass: links[i].mass,
        length: links[i].length,
        com: links[i].com,
        inertia: links[i].inertia,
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

/// The two-link spelling `m1, m2, l1, l2` as links (point masses at the link ends), checked
/// naming `{field}.m1` …
fn point_masses<const N: usize>(
    field: &str,
    p: &TwoLinkParams,
) -> Result<[PlanarLink; N], ScenarioError> {
    params(field, p)?;
    let two = [
        PlanarLink::point_mass(p.m1, p.l1),
        PlanarLink::point_mass(p.m2, p.l2),
    ];
    <[PlanarLink; N]>::try_from(&two[..]).map_err(|_| {
        bad(
            field,
            format!(
                "m1, m2, l1, l2 spell arms of 2 links; these arms have {N}: give links = [...]"
            ),
        )
    })
}

/// The number of joints of an arm section: its `arm.links`, 2 for the two-link spelling.
pub(super) fn joints(a: &ArmSection) -> Option<usize> {
    match (&a.arm, &a.true_params) {
        (Some(l), None) => Some(l.links.len()),
        (None, Some(_)) => Some(2),
        _ => None,
    }
}

/// The true arm of `[side]` as links: `[side.arm] links` or the two-link `[side.true]`.
pub(super) fn true_links<const N: usize>(
    side: &str,
    a: &ArmSection,
) -> Result<[PlanarLink; N], ScenarioError> {
    match (&a.arm, &a.true_params) {
        (Some(l), None) => links::<N>(&format!("{side}.arm"), &l.links),
        (None, Some(p)) => point_masses::<N>(&format!("{side}.true"), p),
        (Some(_), Some(_)) => Err(bad(
            format!("{side}.true"),
            format!("the arm is given twice: keep [{side}.arm] or [{side}.true]"),
        )),
        (None, None) => Err(bad(
            side,
            format!(
                "needs its arm: [{side}.arm] with links = [...] (or, for two-link arms, \
                 [{side}.true] with m1, m2, l1, l2)"
            ),
        )),
    }
}

/// The nominal arm `[field]` as links: `links = [...]` or the two-link `m1, m2, l1, l2`.
pub(super) fn nominal_links<const N: usize>(
    field: &str,
    n: &NominalSection,
) -> Result<[PlanarLink; N], ScenarioError> {
    let keys = [("m1", n.m1), ("m2", n.m2), ("l1", n.l1), ("l2", n.l2)];
    let spelled = keys.iter().any(|(_, v)| v.is_some());
    match (&n.links, spelled) {
        (Some(l), false) => links::<N>(field, l),
        (None, true) => {
            let mut v = [0.0; 4];
            for (slot, (key, value)) in v.iter_mut().zip(keys) {
                *slot = value.ok_or_else(|| {
                    bad(
                        format!("{field}.{key}"),
                        "missing (the two-link spelling needs m1, m2, l1, l2)",
                    )
                })?;
            }
            let [m1, m2, l1, l2] = v;
            point_masses::<N>(field, &TwoLinkParams { m1, m2, l1, l2 })
        }
        (Some(_), true) => Err(bad(
            field,
            "the arm is given twice: keep links = [...] or m1, m2, l1, l2",
        )),
        (None, false) => Err(bad(
            field,
            "needs links = [...] (or, for two-link arms, m1, m2, l1, l2)",
        )),
    }
}

/// The links as the family's parameters, naming `{field}.links[i].key` of a link they
/// cannot hold.
pub(super) fn family_params<const N: usize, F: ArmFamily<N>>(
    field: &str,
    links: &[PlanarLink; N],
) -> Result<F::Params, ScenarioError> {
    F::Params::from_links(links)
        .map_err(|(i, key, why)| bad(format!("{field}.links[{i}].{key}"), why))
}

/// Gain `field` as an `N × N` matrix: finite and positive definite.
pub(super) fn gain<const N: usize>(field: &str, g: &GainList) -> Result<Matrix<N>, ScenarioError> {
    let m = match g {
        GainList::Diagonal(d) => Matrix::<N>::from_diagonal(&vector::<N>(field, d)?),
        GainList::Full(rows) => {
            if rows.len() != N || rows.iter().any(|r| r.len() != N) {
                return Err(bad(
                    field,
                    format!(
                        "a {N} × {N} matrix needs {N} rows of {N} entries (got {} rows of \
                         {:?} entries)",
                        rows.len(),
                        rows.iter().map(Vec::len).collect::<Vec<_>>()
                    ),
                ));
            }
            Matrix::<N>::from_fn(|i, j| rows[i][j])
        }
    };
    if !m.iter().all(|v| v.is_finite()) {
        return Err(bad(field, "entries must be finite"));
    }
    let lmin = theorem::sym_eig_min(&m);
    if lmin <= 0.0 {
        return Err(bad(
            field,
            format!("not positive definite (smallest eigenvalue of its symmetric part {lmin:.6})"),
        ));
    }
    Ok(m)
}
