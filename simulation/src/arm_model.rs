//! The true arm models the simulation integrates, for any number of joints `N`.
//!
//! A plant's arm is built from its parameters ([`ArmParameters`]): Craig's two-link point
//! masses ([`TwoLinkParams`], the closed-form [`TwoLinkArm`]) or a list of `N` planar links
//! (`[PlanarLink; N]`, the recursive [`PlanarArm`], task space `(x, y)` or `(x, y, φ)`). The
//! model ([`TrueArm`]) is any [`CartesianArm<N>`] that can also evaluate its joint-space terms
//! from given sines and cosines of the joint angles (the two-link arm's fast path; other arms
//! compute their own).

use crate::interaction::AttachedInertia;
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

/// A field of a planar link ([`PlanarLink`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum LinkField {
    /// `mass` (kg).
    Mass,
    /// `length` (m), from the link's joint to the next joint or the tip.
    Length,
    /// `com`, the centre of mass's distance from the link's joint, along the link (m).
    Com,
    /// `inertia` about the centre of mass (kg·m²).
    Inertia,
}

impl LinkField {
    /// Every field, in parameter order.
    pub const ALL: [LinkField; 4] = [Self::Mass, Self::Length, Self::Com, Self::Inertia];

    /// The field's name in [`PlanarLink`] and in variable names.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Mass => "mass",
            Self::Length => "length",
            Self::Com => "com",
            Self::Inertia => "inertia",
        }
    }

    fn value_mut(self, link: &mut PlanarLink) -> &mut f64 {
        match self {
            Self::Mass => &mut link.mass,
            Self::Length => &mut link.length,
            Self::Com => &mut link.com,
            Self::Inertia => &mut link.inertia,
        }
    }

    /// What the field must be: the domain [`PlanarLink::validate`] checks.
    fn requirement(self) -> &'static str {
        match self {
            Self::Mass | Self::Length => "positive and finite",
            Self::Com => "finite",
            Self::Inertia => "non-negative and finite",
        }
    }
}

/// The name of one scalar parameter of an arm.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum ParameterName {
    /// A parameter of its own name (the two-link `m1`, `m2`, `l1`, `l2`).
    Named(&'static str),
    /// A field of link `link` (0-based from the base) of a link list.
    Link {
        /// The link, from 0 at the base.
        link: usize,
        /// The field.
        field: LinkField,
    },
}

impl ParameterName {
    /// The name in FMU variables: `m1`, or `link[1].mass` (1-based FMI array index).
    pub fn fmu_name(&self) -> String {
        match self {
            Self::Named(name) => (*name).to_string(),
            Self::Link { link, field } => format!("link[{}].{}", link + 1, field.as_str()),
        }
    }
}

/// The name in scenario files and messages: `m1`, or `links[0].mass` (0-based, the index
/// into the `links` list).
impl std::fmt::Display for ParameterName {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Named(name) => f.write_str(name),
            Self::Link { link, field } => write!(f, "links[{link}].{}", field.as_str()),
        }
    }
}

/// One scalar parameter of an arm: what FMU tables, scenario keys and sweeps name.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ArmParameter {
    /// Its name.
    pub name: ParameterName,
    /// Its unit (FMI spelling: `"kg"`, `"m"`, `"kg.m2"`).
    pub unit: &'static str,
    /// What it is (`"link-1 point mass"`; for a link field the field only, see
    /// [`ArmParameter::description`]).
    pub what: &'static str,
    /// The inclusive lower bound of its domain (`None`: unbounded); the model may also refuse
    /// the bound itself (a mass must not be zero).
    pub lower_bound: Option<f64>,
}

impl ArmParameter {
    /// What it is, with the link: `"link-1 point mass"`, `"link-2 mass"`.
    pub fn description(&self) -> String {
        match self.name {
            ParameterName::Named(_) => self.what.to_string(),
            ParameterName::Link { link, .. } => format!("link-{} {}", link + 1, self.what),
        }
    }
}

/// A parameter outside its domain.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
#[error("{name} = {value} must be {requirement}")]
pub struct ParameterError {
    /// Which parameter.
    pub name: ParameterName,
    /// Its value.
    pub value: f64,
    /// What it must be (`"positive and finite"`).
    pub requirement: &'static str,
}

/// One rigid body of an arm as a multibody engine builds it, in its link's frame (joint at
/// the origin, the link along `+x`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LinkBody {
    /// Mass (kg).
    pub mass: f64,
    /// Centre of mass along the link, from the joint (m).
    pub com: f64,
    /// Rotational inertia about the centre of mass (kg·m²).
    pub inertia: f64,
    /// The share of the mass that has weight (1: all; the rest is inertia only).
    pub gravity_scale: f64,
}

/// The bodies of one arm with its payload and the inertia the hand or environment attaches.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LinkBodies<const N: usize> {
    /// The `N` links from the base.
    pub links: [LinkBody; N],
    /// A body welded at the tip of the last link (its frame's origin is the tip) carrying
    /// what the links do not take of the attached inertia; `None` when nothing is left.
    pub tip: Option<LinkBody>,
}

/// The physical parameters of one arm: what builds its [`TrueArm`] (true with a payload,
/// nominal without), its bodies for a multibody engine, and the list of its scalar
/// parameters.
pub trait ArmParameters<const N: usize>:
    Clone + Copy + Debug + PartialEq + Send + Sync + 'static
{
    /// The model these parameters build.
    type Model: TrueArm<N>;
    /// How many scalar parameters one arm has ([`ArmParameters::parameter`]).
    const PARAMETER_COUNT: usize;

    /// The model with an extra point mass `payload` (kg) at the end effector, under gravity
    /// `g` along −y.
    fn model(&self, payload: f64, gravity: f64) -> Self::Model;
    /// The controller's nominal model: no payload, the pose refused within
    /// `singularity_tolerance` of a singularity.
    fn nominal_model(&self, gravity: f64, singularity_tolerance: f64) -> Self::Model;
    /// The link lengths from the base (m), for figures and animations.
    fn lengths(&self) -> [f64; N];
    /// Checks the parameters, naming the first bad one.
    fn validate(&self) -> Result<(), ParameterError>;
    /// The bodies a multibody engine builds with `payload` (kg, with weight) and `attached`
    /// (inertia only) at the tip.
    fn link_bodies(&self, payload: f64, attached: &AttachedInertia) -> LinkBodies<N>;
    /// Scalar parameter `index` (`< PARAMETER_COUNT`), in the order of FMU value references.
    fn parameter(index: usize) -> Option<ArmParameter>;
    /// The value of scalar parameter `index`, to read or set.
    fn value_mut(&mut self, index: usize) -> Option<&mut f64>;
    /// Every parameter zero (the template an FMU state decoder fills).
    fn zero() -> Self;
    /// The parameters of `links` (a scenario file's general form of an arm), or the first
    /// link (0-based) and field they cannot hold, with the reason.
    fn from_links(links: &[PlanarLink; N]) -> Result<Self, (usize, &'static str, String)>;

    /// The value of scalar parameter `index`.
    fn value(&self, index: usize) -> Option<f64> {
        let mut copy = *self;
        copy.value_mut(index).map(|v| *v)
    }
}

/// The two-link arm's parameters, in order.
const TWO_LINK_PARAMETERS: [ArmParameter; 4] = [
    two_link_parameter("m1", "kg", "link-1 point mass"),
    two_link_parameter("m2", "kg", "link-2 point mass"),
    two_link_parameter("l1", "m", "link-1 length"),
    two_link_parameter("l2", "m", "link-2 length"),
];

const fn two_link_parameter(
    name: &'static str,
    unit: &'static str,
    what: &'static str,
) -> ArmParameter {
    ArmParameter {
        name: ParameterName::Named(name),
        unit,
        what,
        lower_bound: Some(0.0),
    }
}

impl ArmParameters<2> for TwoLinkParams {
    type Model = TwoLinkArm;
    const PARAMETER_COUNT: usize = 4;

    fn model(&self, payload: f64, gravity: f64) -> TwoLinkArm {
        TwoLinkArm::new(self.with_payload(payload), gravity)
    }

    fn nominal_model(&self, gravity: f64, singularity_tolerance: f64) -> TwoLinkArm {
        let mut arm = TwoLinkArm::new(*self, gravity);
        arm.singularity_tolerance = singularity_tolerance;
        arm
    }

    fn lengths(&self) -> [f64; 2] {
        [self.l1, self.l2]
    }

    fn validate(&self) -> Result<(), ParameterError> {
        TwoLinkParams::validate(self).map_err(|(name, value)| ParameterError {
            name: ParameterName::Named(name),
            value,
            requirement: "positive and finite",
        })
    }

    /// Craig's point masses with zero rotational inertia at the distal ends — `m1` at the
    /// elbow, `m2 + payload` at the tip — so that the engine's joint-space mass matrix
    /// `Σ Jᵢᵀ diag(mᵢ, mᵢ, 0) Jᵢ` is exactly [`TwoLinkArm`]'s. The attached point mass `m_a`
    /// sits at the same point as link 2's: it is merged into link 2 with the gravity scale
    /// `(m2 + payload)/(m2 + payload + m_a)`, so that the weight stays that of `m2 + payload`.
    fn link_bodies(&self, payload: f64, attached: &AttachedInertia) -> LinkBodies<2> {
        let tip_mass = self.m2 + payload;
        let m_a = attached.mass;
        LinkBodies {
            links: [
                LinkBody {
                    mass: self.m1,
                    com: self.l1,
                    inertia: 0.0,
                    gravity_scale: 1.0,
                },
                LinkBody {
                    mass: tip_mass + m_a,
                    com: self.l2,
                    inertia: 0.0,
                    gravity_scale: tip_mass / (tip_mass + m_a),
                },
            ],
            tip: None,
        }
    }

    fn parameter(index: usize) -> Option<ArmParameter> {
        TWO_LINK_PARAMETERS.get(index).copied()
    }

    fn value_mut(&mut self, index: usize) -> Option<&mut f64> {
        Some(match index {
            0 => &mut self.m1,
            1 => &mut self.m2,
            2 => &mut self.l1,
            3 => &mut self.l2,
            _ => return None,
        })
    }

    /// Point masses at the link ends only: `com = length`, `inertia = 0`.
    fn from_links(links: &[PlanarLink; 2]) -> Result<Self, (usize, &'static str, String)> {
        for (i, l) in links.iter().enumerate() {
            if l.com != l.length {
                return Err((
                    i,
                    "com",
                    format!(
                        "{} must equal the length {}: two-link arms are point masses at the \
                         link ends",
                        l.com, l.length
                    ),
                ));
            }
            if l.inertia != 0.0 {
                return Err((
                    i,
                    "inertia",
                    format!(
                        "{} must be 0: two-link arms are point masses at the link ends",
                        l.inertia
                    ),
                ));
            }
        }
        Ok(TwoLinkParams {
            m1: links[0].mass,
            m2: links[1].mass,
            l1: links[0].length,
            l2: links[1].length,
        })
    }

    fn zero() -> Self {
        TwoLinkParams {
            m1: 0.0,
            m2: 0.0,
            l1: 0.0,
            l2: 0.0,
        }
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
    const PARAMETER_COUNT: usize = 4 * N;

    fn model(&self, payload: f64, gravity: f64) -> PlanarArm<N> {
        PlanarArm::new(links_with_payload(self, payload), gravity)
    }

    fn nominal_model(&self, gravity: f64, singularity_tolerance: f64) -> PlanarArm<N> {
        PlanarArm {
            links: *self,
            gravity,
            singularity_tolerance,
        }
    }

    fn lengths(&self) -> [f64; N] {
        std::array::from_fn(|i| self[i].length)
    }

    fn validate(&self) -> Result<(), ParameterError> {
        for (link, l) in self.iter().enumerate() {
            if let Err((name, value)) = l.validate() {
                let field = LinkField::ALL
                    .into_iter()
                    .find(|f| f.as_str() == name)
                    .unwrap_or(LinkField::Mass);
                return Err(ParameterError {
                    name: ParameterName::Link { link, field },
                    value,
                    requirement: field.requirement(),
                });
            }
        }
        Ok(())
    }

    /// Link `i` has mass `mᵢ` at `(rᵢ, 0)` with rotational inertia `Iᵢ` about it, the payload
    /// merged into the last link ([`links_with_payload`], as the analytic model does). The
    /// attached inertia cannot be merged into the last link (its weightless share would move
    /// the link's weight off its centre of mass), so it is a body of its own at the tip: mass
    /// `m_a`, angular inertia `Jφ` (it turns with the last link at `φ'`, so this adds exactly
    /// `Jᵀ diag(m_a, m_a, Jφ) J`), no weight.
    fn link_bodies(&self, payload: f64, attached: &AttachedInertia) -> LinkBodies<N> {
        let links = links_with_payload(self, payload);
        let rotational = if attached.has_rotation::<N>() {
            attached.rotational
        } else {
            0.0
        };
        LinkBodies {
            links: std::array::from_fn(|i| LinkBody {
                mass: links[i].mass,
                com: links[i].com,
                inertia: links[i].inertia,
                gravity_scale: 1.0,
            }),
            tip: (attached.mass > 0.0 || rotational > 0.0).then_some(LinkBody {
                mass: attached.mass,
                com: 0.0,
                inertia: rotational,
                gravity_scale: 0.0,
            }),
        }
    }

    fn parameter(index: usize) -> Option<ArmParameter> {
        if index >= 4 * N {
            return None;
        }
        let field = LinkField::ALL[index % 4];
        let (unit, what) = match field {
            LinkField::Mass => ("kg", "mass"),
            LinkField::Length => ("m", "length (joint to next joint or tip)"),
            LinkField::Com => (
                "m",
                "centre-of-mass distance from its joint, along the link",
            ),
            LinkField::Inertia => ("kg.m2", "rotational inertia about its centre of mass"),
        };
        Some(ArmParameter {
            name: ParameterName::Link {
                link: index / 4,
                field,
            },
            unit,
            what,
            // The centre of mass may lie anywhere along the link's line.
            lower_bound: (field != LinkField::Com).then_some(0.0),
        })
    }

    fn value_mut(&mut self, index: usize) -> Option<&mut f64> {
        let link = self.get_mut(index / 4)?;
        Some(LinkField::ALL.get(index % 4)?.value_mut(link))
    }

    fn zero() -> Self {
        [PlanarLink {
            mass: 0.0,
            length: 0.0,
            com: 0.0,
            inertia: 0.0,
        }; N]
    }

    fn from_links(links: &[PlanarLink; N]) -> Result<Self, (usize, &'static str, String)> {
        Ok(*links)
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
                .to_string()
                .contains("links[0].mass")
        );
    }

    /// Every parameter index reads and writes the field its name names, and the list is as
    /// long as `PARAMETER_COUNT`.
    #[test]
    fn the_parameter_list_names_each_field_once() {
        let mut two = TwoLinkParams::zero();
        for i in 0..TwoLinkParams::PARAMETER_COUNT {
            *two.value_mut(i).unwrap() = i as f64 + 1.0;
        }
        assert_eq!(
            two,
            TwoLinkParams {
                m1: 1.0,
                m2: 2.0,
                l1: 3.0,
                l2: 4.0
            }
        );
        assert!(TwoLinkParams::parameter(4).is_none() && two.value(4).is_none());
        let p = TwoLinkParams::parameter(2).unwrap();
        assert_eq!((p.name.fmu_name(), p.unit), ("l1".to_string(), "m"));
        let mut links = <[PlanarLink; 3]>::zero();
        *links.value_mut(6).unwrap() = 0.25;
        assert_eq!(links[1].com, 0.25);
        let p = <[PlanarLink; 3]>::parameter(6).unwrap();
        assert_eq!(p.name.to_string(), "links[1].com");
        assert_eq!(p.name.fmu_name(), "link[2].com");
        assert_eq!(
            p.description(),
            "link-2 centre-of-mass distance from its joint, along the link"
        );
        assert_eq!(p.lower_bound, None);
        assert_eq!(<[PlanarLink; 3]>::parameter(11).unwrap().unit, "kg.m2");
        assert!(<[PlanarLink; 3]>::parameter(12).is_none());
    }

    /// The two-link bodies carry the attached mass with a gravity scale that keeps the weight
    /// of the arm's own mass; link lists put it on a weightless tip body (hand-computed).
    #[test]
    fn link_bodies_keep_the_weight_of_the_arm_and_payload_only() {
        let tl = TwoLinkParams {
            m1: 2.0,
            m2: 1.0,
            l1: 0.5,
            l2: 0.4,
        };
        let attached = AttachedInertia {
            mass: 3.0,
            rotational: 0.2,
        };
        let b = tl.link_bodies(1.0, &attached);
        // m2 + payload = 2 kg with weight, 3 kg more inertia only: 5 kg, scale 2/5.
        assert_eq!(b.links[1].mass, 5.0);
        assert_eq!(b.links[1].gravity_scale, 0.4);
        assert_eq!((b.links[0].com, b.links[1].com), (0.5, 0.4));
        assert!(b.tip.is_none());
        let links = [PlanarLink::uniform_rod(1.0, 1.0); 3];
        let b = links.link_bodies(0.0, &attached);
        assert_eq!(
            b.links[2],
            LinkBody {
                mass: 1.0,
                com: 0.5,
                inertia: 1.0 / 12.0,
                gravity_scale: 1.0
            }
        );
        let tip = b.tip.unwrap();
        assert_eq!((tip.mass, tip.inertia, tip.gravity_scale), (3.0, 0.2, 0.0));
        // Two planar links have no rotation coordinate: Jφ is not attached.
        let two = [PlanarLink::uniform_rod(1.0, 1.0); 2].link_bodies(0.0, &attached);
        assert_eq!(two.tip.unwrap().inertia, 0.0);
        assert!(links.link_bodies(0.0, &AttachedInertia::ZERO).tip.is_none());
    }
}
