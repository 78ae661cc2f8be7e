//! The three-link family: planar three-link arms in the task space `(x, y, φ)`
//! (`teleop_core::PlanarArm<3>`), FMU `dob_teleop_3link`, with the nominal parameters
//! `link[i].mass, link[i].length, link[i].com, link[i].inertia` of each arm.
//!
//! Its defaults are a three-link master and slave of the paper's kind: the Section IV arms
//! (point masses at the ends of links 1–2, with the paper's nominal and true values) with a
//! short wrist link, a uniform rod, as link 3, so that every field of `PlanarLink` is
//! exercised; the paper's gains times `I₃` (the `φ` channel gets the same gains as `x`, `y`).
//! Scenario files for three links map onto these variables elsewhere (`start_values` is the
//! two-link mapping).

use crate::binding::{LinkField, NominalParam, Side};
use crate::family::ArmFamily;
use crate::table::{Table, build_table};
use std::sync::LazyLock;
use teleop_core::{CartesianArm, Gains, Matrix, PlanarArm, PlanarLink, Vector};

/// Number of links.
pub const LINKS: usize = 3;

/// The three-link family (`DobController<3, PlanarArm<3>, PlanarArm<3>>`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ThreeLink;

/// Nominal master links: the paper's `m̂1m = 2.82 kg, l̂1m = 0.62 m`, `m̂2m = 2.36 kg,
/// l̂2m = 0.56 m` as end point masses, and a wrist rod of 0.5 kg, 0.15 m.
pub const NOMINAL_MASTER: [PlanarLink; LINKS] = [
    PlanarLink::point_mass(2.82, 0.62),
    PlanarLink::point_mass(2.36, 0.56),
    PlanarLink::uniform_rod(0.5, 0.15),
];

/// Nominal slave links: the paper's `m̂1s = 1.16 kg, l̂1s = 0.38 m`, `m̂2s = 1.29 kg,
/// l̂2s = 0.52 m`, and a wrist rod of 0.35 kg, 0.12 m.
pub const NOMINAL_SLAVE: [PlanarLink; LINKS] = [
    PlanarLink::point_mass(1.16, 0.38),
    PlanarLink::point_mass(1.29, 0.52),
    PlanarLink::uniform_rod(0.35, 0.12),
];

/// True master links (the paper's 2.3 kg, 0.5 m twice, and a 0.4 kg, 0.15 m wrist rod): the
/// arm the measurements come from, used only for the start values of the position inputs.
pub const TRUE_MASTER: [PlanarLink; LINKS] = [
    PlanarLink::point_mass(2.3, 0.5),
    PlanarLink::point_mass(2.3, 0.5),
    PlanarLink::uniform_rod(0.4, 0.15),
];

/// True slave links (the paper's 1.5 kg, 0.5 m twice, and a 0.3 kg, 0.12 m wrist rod).
pub const TRUE_SLAVE: [PlanarLink; LINKS] = [
    PlanarLink::point_mass(1.5, 0.5),
    PlanarLink::point_mass(1.5, 0.5),
    PlanarLink::uniform_rod(0.3, 0.12),
];

/// Initial master joint positions `(30°, 135°, −75°)`: the paper's two-link pose with the
/// wrist pointing up (`φ = 90°`) (rad).
pub const INITIAL_Q_MASTER: [f64; LINKS] = [30.0 * DEG, 135.0 * DEG, -75.0 * DEG];

/// Initial slave joint positions `(0, 90°, 15°)`: the paper's pose with the wrist at
/// `φ = 105°`, so that the `φ` channel starts with an error of 15° (rad).
pub const INITIAL_Q_SLAVE: [f64; LINKS] = [0.0, 90.0 * DEG, 15.0 * DEG];

const DEG: f64 = std::f64::consts::PI / 180.0;

/// Every nominal parameter of one arm: per link `mass, length, com, inertia`.
const NOMINAL_PARAMS: [NominalParam; 4 * LINKS] = {
    let mut out = [NominalParam::M1; 4 * LINKS];
    let mut k = 0;
    while k < 4 * LINKS {
        out[k] = NominalParam::Link {
            link: k / 4,
            field: LinkField::ALL[k % 4],
        };
        k += 1;
    }
    out
};

static TABLE: LazyLock<Table> = LazyLock::new(build_table::<LINKS, ThreeLink>);

impl ArmFamily<LINKS> for ThreeLink {
    type Arm = PlanarArm<LINKS>;
    type Params = [PlanarLink; LINKS];

    const NAME: &'static str = "three_link";
    const MODEL_NAME: &'static str = "DobTeleoperationController3Link";
    const IDENTIFIER_SUFFIX: &'static str = "_3link";
    const DESCRIPTION: &'static str = "Disturbance-observer-based 4-channel bilateral \
        teleoperation controller for two planar three-link arms (master and slave) in the task \
        space (x, y, phi): control laws (4)-(5), disturbance observers (18)-(19), conditions \
        of Theorems 1-2";
    const NOMINAL: &'static [NominalParam] = &NOMINAL_PARAMS;

    fn table() -> &'static Table {
        &TABLE
    }

    fn nominal_meta(side: Side, param: NominalParam) -> (&'static str, String) {
        let NominalParam::Link { link, field } = param else {
            return ("1", "(not a planar-link parameter)".into());
        };
        let (unit, what) = match field {
            LinkField::Mass => ("kg", "mass"),
            LinkField::Length => ("m", "length (joint to next joint or tip)"),
            LinkField::Com => (
                "m",
                "centre-of-mass distance from its joint, along the link",
            ),
            LinkField::Inertia => ("kg.m2", "rotational inertia about its centre of mass"),
        };
        (
            unit,
            format!("Nominal {} link-{} {what}", side.as_str(), link + 1),
        )
    }

    fn nominal_min(param: NominalParam) -> Option<f64> {
        // Inclusive bounds of the physical domain (mass and length must also be non-zero,
        // checked by the model); the centre of mass may lie anywhere along the link's line.
        match param {
            NominalParam::Link {
                field: LinkField::Com,
                ..
            } => None,
            _ => Some(0.0),
        }
    }

    fn nominal_default(side: Side) -> [PlanarLink; LINKS] {
        match side {
            Side::Master => NOMINAL_MASTER,
            Side::Slave => NOMINAL_SLAVE,
        }
    }

    fn zero_params() -> [PlanarLink; LINKS] {
        [PlanarLink {
            mass: 0.0,
            length: 0.0,
            com: 0.0,
            inertia: 0.0,
        }; LINKS]
    }

    fn param_mut(params: &mut [PlanarLink; LINKS], param: NominalParam) -> Option<&mut f64> {
        let NominalParam::Link { link, field } = param else {
            return None;
        };
        let l = params.get_mut(link)?;
        Some(match field {
            LinkField::Mass => &mut l.mass,
            LinkField::Length => &mut l.length,
            LinkField::Com => &mut l.com,
            LinkField::Inertia => &mut l.inertia,
        })
    }

    fn validate(params: &[PlanarLink; LINKS]) -> Result<(), (NominalParam, f64, &'static str)> {
        for (link, l) in params.iter().enumerate() {
            if let Err((name, value)) = l.validate() {
                let field = LinkField::ALL
                    .into_iter()
                    .find(|f| f.as_str() == name)
                    .unwrap_or(LinkField::Mass);
                let requirement = match field {
                    LinkField::Mass | LinkField::Length => "positive and finite",
                    LinkField::Com => "finite",
                    LinkField::Inertia => "non-negative and finite",
                };
                return Err((NominalParam::Link { link, field }, value, requirement));
            }
        }
        Ok(())
    }

    fn arm(
        links: [PlanarLink; LINKS],
        gravity: f64,
        singularity_tolerance: f64,
    ) -> PlanarArm<LINKS> {
        PlanarArm {
            links,
            gravity,
            singularity_tolerance,
        }
    }

    /// The paper's Section IV gains times `I₃`: `Kmv = Ksv = 10 I`, `Kmp = Ksp = 20 I`,
    /// `Cmf = Csf = I`, `Lm = Ls = 20 I`, `γ = 1`.
    fn default_gains() -> Gains<LINKS> {
        let i = Matrix::<LINKS>::identity();
        Gains {
            kmv: i * 10.0,
            kmp: i * 20.0,
            ksv: i * 10.0,
            ksp: i * 20.0,
            cmf: i,
            csf: i,
            lm: i * 20.0,
            ls: i * 20.0,
            gamma: 1.0,
        }
    }

    fn initial_q(side: Side) -> [f64; LINKS] {
        match side {
            Side::Master => INITIAL_Q_MASTER,
            Side::Slave => INITIAL_Q_SLAVE,
        }
    }

    fn initial_x(side: Side) -> [f64; LINKS] {
        let (links, q) = match side {
            Side::Master => (TRUE_MASTER, INITIAL_Q_MASTER),
            Side::Slave => (TRUE_SLAVE, INITIAL_Q_SLAVE),
        };
        let x = PlanarArm::new(links, crate::defaults::GRAVITY)
            .forward_kinematics(&Vector::<LINKS>::from(q));
        [x[0], x[1], x[2]]
    }

    /// `(x, y, φ)`: the third coordinate is the tip link's angle.
    fn is_angle(index: usize) -> bool {
        index == 2
    }

    /// `det J = l₁ l₂ sin q₂` for the `(x, y, φ)` task space, as for two links.
    fn length_scale(q: &Vector<LINKS>) -> f64 {
        1.0f64.min(q[1].sin().abs())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn initial_positions_are_the_forward_kinematics_of_the_true_arms() {
        // By hand: tip = Σ lᵢ (cos θᵢ, sin θᵢ), φ = θ₃. Master θ = (30°, 165°, 90°):
        // x = 0.5 cos 30° + 0.5 cos 165° + 0; y = 0.25 + 0.5 sin 165° + 0.15. Slave
        // θ = (0, 90°, 105°): x = 0.5 + 0.12 cos 105°, y = 0.5 + 0.12 sin 105°. A few ulps of
        // round-off, hence 1e-15.
        let cos165 = -(6f64.sqrt() + 2f64.sqrt()) / 4.0;
        let sin165 = (6f64.sqrt() - 2f64.sqrt()) / 4.0;
        let m = ThreeLink::initial_x(Side::Master);
        assert!((m[0] - 0.5 * (3f64.sqrt() / 2.0 + cos165)).abs() < 1e-15);
        assert!((m[1] - (0.25 + 0.5 * sin165 + 0.15)).abs() < 1e-15);
        assert!((m[2] - 90.0 * DEG).abs() < 1e-15);
        let s = ThreeLink::initial_x(Side::Slave);
        assert!((s[0] - (0.5 - 0.12 * sin165)).abs() < 1e-15); // cos 105° = −sin 15°
        assert!((s[1] - (0.5 + 0.12 * (6f64.sqrt() + 2f64.sqrt()) / 4.0)).abs() < 1e-15);
        assert!((s[2] - 105.0 * DEG).abs() < 1e-15);
    }

    #[test]
    fn nominal_parameters_are_per_link_mass_length_com_inertia() {
        let names: Vec<String> = ThreeLink::NOMINAL.iter().map(|p| p.name()).collect();
        assert_eq!(names.len(), 12);
        assert_eq!(names[0], "link[1].mass");
        assert_eq!(names[6], "link[2].com");
        assert_eq!(names[11], "link[3].inertia");
        // The wrist rod: I = m l² / 12 = 0.5 · 0.15² / 12.
        assert!((NOMINAL_MASTER[2].inertia - 0.5 * 0.0225 / 12.0).abs() < 1e-18);
        assert!(ThreeLink::validate(&NOMINAL_MASTER).is_ok());
        let mut bad = NOMINAL_SLAVE;
        bad[1].inertia = -1.0;
        assert_eq!(
            ThreeLink::validate(&bad),
            Err((
                NominalParam::Link {
                    link: 1,
                    field: LinkField::Inertia
                },
                -1.0,
                "non-negative and finite"
            ))
        );
    }
}
