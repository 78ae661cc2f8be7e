//! The true arm models the simulation integrates, for any number of joints `N`.
//!
//! A plant's arm is built from its parameters ([`ArmParameters`]): Craig's two-link point
//! masses ([`TwoLinkParams`], the closed-form [`TwoLinkArm`]) or a list of `N` planar links
//! (`[PlanarLink; N]`, the recursive [`PlanarArm`], task space `(x, y)` or `(x, y, φ)`). The
//! model ([`TrueArm`]) is any [`CartesianArm<N>`] that can also evaluate its joint-space terms
//! from given sines and cosines of the joint angles (the two-link arm's fast path; other arms
//! compute their own).

use std::fmt::Debug;
use teleop_core::{
    CartesianArm, JointTerms, PlanarArm, PlanarLink, PlanarTaskSpace, TwoLinkArm, TwoLinkParams,
    Vector,
};

/// A true arm model the plant integrates.
pub trait TrueArm<const N: usize>: CartesianArm<N> + Clone + Copy + Debug + PartialEq {
    /// [`CartesianArm::joint_terms`] at `q` with `trig[i] = q[i].sin_cos()` given (to a few
    /// ulp, e.g. by angle addition from a nearby pose). The default ignores `trig`.
    #[inline]
    fn joint_terms_with_trig(
        &self,
        q: &Vector<N>,
        trig: &[(f64, f64); N],
        qd: &Vector<N>,
    ) -> JointTerms<N> {
        let _ = trig;
        self.joint_terms(q, qd)
    }
}

impl TrueArm<2> for TwoLinkArm {
    #[inline]
    fn joint_terms_with_trig(
        &self,
        _q: &Vector<2>,
        trig: &[(f64, f64); 2],
        qd: &Vector<2>,
    ) -> JointTerms<2> {
        self.joint_terms_from_trig(trig, qd)
    }
}

impl<const N: usize> TrueArm<N> for PlanarArm<N> where PlanarArm<N>: PlanarTaskSpace<N> {}

/// The physical parameters of one true arm: what builds its [`TrueArm`].
pub trait ArmParameters<const N: usize>: Clone + Copy + Debug + PartialEq {
    /// The model these parameters build.
    type Model: TrueArm<N>;
    /// The model with an extra point mass `payload` (kg) at the end effector, under gravity
    /// `g` along −y.
    fn model(&self, payload: f64, gravity: f64) -> Self::Model;
    /// The link lengths from the base (m), for figures and animations.
    fn lengths(&self) -> [f64; N];
    /// Checks the parameters, describing the first bad one (`"m1 = -1"`, `"links[2].mass = 0"`).
    fn validate(&self) -> Result<(), String>;
}

impl ArmParameters<2> for TwoLinkParams {
    type Model = TwoLinkArm;

    fn model(&self, payload: f64, gravity: f64) -> TwoLinkArm {
        TwoLinkArm::new(self.with_payload(payload), gravity)
    }

    fn lengths(&self) -> [f64; 2] {
        [self.l1, self.l2]
    }

    fn validate(&self) -> Result<(), String> {
        TwoLinkParams::validate(self).map_err(|(name, v)| format!("{name} = {v}"))
    }
}

/// The links with a point mass `payload` added at the tip of the last one: its mass, centre
/// of mass (the weighted mean along the link) and inertia about the new centre (parallel-axis
/// theorem for both parts).
pub fn links_with_payload<const N: usize>(
    links: &[PlanarLink; N],
    payload: f64,
) -> [PlanarLink; N] {
    let mut out = *links;
    if payload == 0.0 || N == 0 {
        return out;
    }
    let last = &mut out[N - 1];
    let (m, c, l) = (last.mass, last.com, last.length);
    let total = m + payload;
    let com = (m * c + payload * l) / total;
    last.inertia += m * (c - com).powi(2) + payload * (l - com).powi(2);
    last.mass = total;
    last.com = com;
    out
}

impl<const N: usize> ArmParameters<N> for [PlanarLink; N]
where
    PlanarArm<N>: PlanarTaskSpace<N>,
{
    type Model = PlanarArm<N>;

    fn model(&self, payload: f64, gravity: f64) -> PlanarArm<N> {
        PlanarArm::new(links_with_payload(self, payload), gravity)
    }

    fn lengths(&self) -> [f64; N] {
        std::array::from_fn(|i| self[i].length)
    }

    fn validate(&self) -> Result<(), String> {
        PlanarArm::new(*self, 0.0)
            .validate()
            .map_err(|(i, name, v)| format!("links[{i}].{name} = {v}"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A payload at the tip of a point-mass link is the same point mass made heavier (the
    /// two-link arm's `with_payload`), and a rod's payload moves its centre of mass by the
    /// lever rule with the inertia of the parallel-axis theorem.
    #[test]
    fn payload_adds_a_point_mass_at_the_tip() {
        let links = [
            PlanarLink::point_mass(1.0, 0.5),
            PlanarLink::point_mass(2.0, 0.4),
        ];
        let p = links_with_payload(&links, 0.5);
        assert_eq!(p[0], links[0]);
        assert!((p[1].mass - 2.5).abs() < 1e-15);
        assert!((p[1].com - 0.4).abs() < 1e-15 && p[1].inertia.abs() < 1e-15);
        // Rod of 1 kg, 1 m (com 0.5, I = 1/12) plus 1 kg at 1 m: com 0.75, I about it
        // 1/12 + 1·0.25² + 1·0.25² = 1/12 + 1/8.
        let r = links_with_payload(&[PlanarLink::uniform_rod(1.0, 1.0)], 1.0);
        assert!((r[0].com - 0.75).abs() < 1e-15);
        assert!((r[0].inertia - (1.0 / 12.0 + 0.125)).abs() < 1e-15);
    }

    /// The link-list model of point masses and the closed form agree (the model's own test
    /// in `teleop-core` pins the terms; here the construction with payload and gravity).
    #[test]
    fn point_mass_links_build_the_two_link_arm() {
        let tl = TwoLinkParams {
            m1: 2.82,
            m2: 2.36,
            l1: 0.45,
            l2: 0.45,
        };
        let links = [
            PlanarLink::point_mass(2.82, 0.45),
            PlanarLink::point_mass(2.36, 0.45),
        ];
        let (a, b) = (tl.model(0.3, 9.81), links.model(0.3, 9.81));
        let q = Vector::<2>::new(0.4, 1.9);
        let qd = Vector::<2>::new(-0.7, 1.3);
        let (ta, tb) = (a.joint_terms(&q, &qd), b.joint_terms(&q, &qd));
        // Both are a few flops from the same numbers of order 1–20: agree to 1e-13.
        assert!((ta.inertia - tb.inertia).abs().max() < 1e-13);
        assert!((ta.coriolis - tb.coriolis).abs().max() < 1e-13);
        assert!((ta.gravity - tb.gravity).abs().max() < 1e-12);
        assert_eq!(links.lengths(), [0.45, 0.45]);
        assert!(
            [PlanarLink::point_mass(-1.0, 0.4); 3]
                .validate()
                .unwrap_err()
                .contains("links[0].mass")
        );
    }
}
