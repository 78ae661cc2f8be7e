//! Arm families: everything that depends on which arms the system has, defined once per
//! family.
//!
//! A family ([`ArmFamily<N>`]) fixes the number of joints `N` of each arm, the arm model (one
//! type for the true arm and the controller's nominal one, [`ArmFamily::Arm`]) and its
//! parameters ([`ArmFamily::Params`], with the scalar parameter list every table reads), the
//! task coordinates, the FMU identifier suffix from which every model identifier is composed,
//! the defaults (FMU start values and the family's default arms) and the sizes of the loop
//! solves (`2N`, `4N`, `10N`: stable Rust cannot compute them from `N`, so each family names
//! them once in [`ArmFamily::with_sizes`]).
//!
//! Everything above this module is generic in `(N, F: ArmFamily<N>)`. A choice made at run
//! time (a scenario file naming its arms) goes through [`visit`], the only place that lists
//! the families. Adding a family is one file implementing [`ArmFamily`] and one line in the
//! [`families!`] list below.
//!
//! The two families: [`TwoLink`] (the paper's Section IV arms, Craig's point masses, task
//! space `(x, y)`) and [`ThreeLink`] (planar three-link arms of distributed links, task space
//! `(x, y, φ)`).

mod three_link;
mod two_link;

pub use three_link::ThreeLink;
pub use two_link::TwoLink;

use crate::arm_model::ArmParameters;
use crate::friction::StribeckFriction;
use crate::interaction::RotationalImpedance;
use crate::plant::{PlantKind, Side};
use nalgebra::{Const, DimMin};
use std::fmt::Debug;
use teleop_core::Gains;

/// One task coordinate of a family's end effector.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Coordinate {
    /// Its name in variable names and figures (`"x"`, `"y"`, `"phi"`).
    pub name: &'static str,
    /// Its unit (`"m"`, `"rad"`).
    pub unit: &'static str,
    /// Whether it is an angle (its force is a torque, N·m; its gains act per radian).
    pub is_angle: bool,
}

impl Coordinate {
    /// The tip's `x` (m).
    pub const X: Self = Self {
        name: "x",
        unit: "m",
        is_angle: false,
    };
    /// The tip's `y` (m).
    pub const Y: Self = Self {
        name: "y",
        unit: "m",
        is_angle: false,
    };
    /// The tip link's absolute angle `φ = q₁ + … + q_N` (rad).
    pub const PHI: Self = Self {
        name: "phi",
        unit: "rad",
        is_angle: true,
    };
}

/// The defaults of one arm of a family.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ArmDefaults<const N: usize, P> {
    /// The true arm (what the plant integrates; the FMU's measurements come from it).
    pub true_arm: P,
    /// The controller's nominal arm (the paper's hatted values).
    pub nominal: P,
    /// Initial joint angles (rad).
    pub initial_q: [f64; N],
    /// Joint friction.
    pub friction: StribeckFriction<N>,
}

/// A family's defaults: the start values of its FMUs and the arms of its default scenario.
#[derive(Debug, Clone, PartialEq)]
pub struct FamilyDefaults<const N: usize, P> {
    /// The master arm.
    pub master: ArmDefaults<N, P>,
    /// The slave arm.
    pub slave: ArmDefaults<N, P>,
    /// The controller's gains (the paper's Section IV values on each axis).
    pub gains: Gains<N>,
    /// The hand's rotational impedance on the angle coordinates ([`RotationalImpedance::NONE`]
    /// without any).
    pub hand_rotation: RotationalImpedance,
    /// The environment's rotational impedance on the angle coordinates.
    pub environment_rotation: RotationalImpedance,
}

impl<const N: usize, P> FamilyDefaults<N, P> {
    /// The defaults of one arm.
    pub fn arm(&self, side: Side) -> &ArmDefaults<N, P> {
        match side {
            Side::Master => &self.master,
            Side::Slave => &self.slave,
        }
    }
}

/// Code that needs the loop sizes of a family: `N2 = 2N` (both arms' task vectors), `N4 = 4N`
/// (the controller's feedthrough inputs) and `N10 = 10N` (the continuous loop's state: both
/// arms' joint states and the controller's state).
pub trait SizeVisitor<const N: usize> {
    /// What the code returns.
    type Output;
    /// Runs the code with the sizes given.
    fn visit<const N2: usize, const N4: usize, const N10: usize>(self) -> Self::Output
    where
        Const<N2>: DimMin<Const<N2>, Output = Const<N2>>,
        Const<N10>: DimMin<Const<N10>, Output = Const<N10>>;
}

/// A family of arms with `N` joints each (see the module docs).
pub trait ArmFamily<const N: usize>:
    Debug + Clone + Copy + PartialEq + Eq + Default + Send + Sync + 'static
{
    /// The arm model, true and nominal (the nominal one is built without payload).
    type Arm: crate::arm_model::TrueArm<N> + Send + Sync + 'static;
    /// The physical parameters of one arm.
    type Params: ArmParameters<N, Model = Self::Arm>;

    /// The family's name in scenario files and commands (`"two_link"`).
    const NAME: &'static str;
    /// A label for people (`"two-link"`).
    const LABEL: &'static str;
    /// What every model identifier of the family ends with (`""`, `"_3link"`).
    const FMU_SUFFIX: &'static str;
    /// The task coordinates, in order.
    const COORDINATES: [Coordinate; N];

    /// The defaults (one set: the FMU start values and the family's default arms).
    fn defaults() -> FamilyDefaults<N, Self::Params>;

    /// Runs `v` with the family's loop sizes.
    fn with_sizes<V: SizeVisitor<N>>(v: V) -> V::Output;

    /// The controller FMU's model identifier (`dob_teleop`, `dob_teleop_3link`).
    fn controller_identifier() -> String {
        format!("dob_teleop{}", Self::FMU_SUFFIX)
    }

    /// The site FMU's model identifier of `side` on `plant` (`master_site`,
    /// `slave_site_rapier_3link`, …).
    fn site_identifier(side: Side, plant: PlantKind) -> String {
        let backend = match plant {
            PlantKind::Analytic => "",
            PlantKind::Rapier => "_rapier",
        };
        format!("{}_site{backend}{}", side.name(), Self::FMU_SUFFIX)
    }

    /// Whether task coordinate `index` is an angle.
    fn is_angle(index: usize) -> bool {
        Self::COORDINATES.get(index).is_some_and(|c| c.is_angle)
    }
}

/// Code run for a family chosen at run time ([`visit`]).
pub trait FamilyVisitor {
    /// What the code returns.
    type Output;
    /// Runs the code for family `F` of `N` joints.
    fn visit<const N: usize, F: ArmFamily<N>>(self) -> Self::Output;
}

/// A family name no family has.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown arm family {name:?} (known: {})", NAMES.join(", "))]
pub struct UnknownFamily {
    /// The name asked for.
    pub name: String,
}

/// The registry: each family once, with its number of joints. [`visit`], [`NAMES`] and
/// [`JOINTS`] are
/// made from this list and nothing else lists the families.
macro_rules! families {
    ($($n:literal => $family:ty),* $(,)?) => {
        /// Runs `v` for the family called `name`.
        pub fn visit<V: FamilyVisitor>(name: &str, v: V) -> Result<V::Output, UnknownFamily> {
            $(
                if name == <$family as ArmFamily<$n>>::NAME {
                    return Ok(v.visit::<$n, $family>());
                }
            )*
            Err(UnknownFamily { name: name.to_string() })
        }

        /// Every family's name, in registration order.
        pub const NAMES: &[&str] = &[$(<$family as ArmFamily<$n>>::NAME),*];

        /// Every family's number of joints, in the order of [`NAMES`].
        pub const JOINTS: &[usize] = &[$($n),*];
    };
}

families! {
    2 => TwoLink,
    3 => ThreeLink,
}

#[cfg(test)]
mod tests {
    use super::*;

    struct Describe;

    impl FamilyVisitor for Describe {
        type Output = (usize, &'static str, String);
        fn visit<const N: usize, F: ArmFamily<N>>(self) -> Self::Output {
            (
                N,
                F::LABEL,
                F::site_identifier(Side::Slave, PlantKind::Rapier),
            )
        }
    }

    #[test]
    fn the_registry_finds_each_family_by_name_and_refuses_others() {
        assert_eq!(NAMES, ["two_link", "three_link"]);
        assert_eq!(
            visit("two_link", Describe).unwrap(),
            (2, "two-link", "slave_site_rapier".to_string())
        );
        assert_eq!(
            visit("three_link", Describe).unwrap(),
            (3, "three-link", "slave_site_rapier_3link".to_string())
        );
        let e = visit("four_link", Describe).unwrap_err();
        assert_eq!(
            e.to_string(),
            "unknown arm family \"four_link\" (known: two_link, three_link)"
        );
    }

    #[test]
    fn model_identifiers_are_composed_from_the_suffix() {
        assert_eq!(TwoLink::controller_identifier(), "dob_teleop");
        assert_eq!(ThreeLink::controller_identifier(), "dob_teleop_3link");
        assert_eq!(
            TwoLink::site_identifier(Side::Master, PlantKind::Analytic),
            "master_site"
        );
        assert_eq!(
            ThreeLink::site_identifier(Side::Master, PlantKind::Analytic),
            "master_site_3link"
        );
        assert!(!TwoLink::is_angle(1) && ThreeLink::is_angle(2) && !ThreeLink::is_angle(3));
    }

    struct Sizes;

    impl<const N: usize> SizeVisitor<N> for Sizes {
        type Output = [usize; 3];
        fn visit<const N2: usize, const N4: usize, const N10: usize>(self) -> [usize; 3]
        where
            Const<N2>: DimMin<Const<N2>, Output = Const<N2>>,
            Const<N10>: DimMin<Const<N10>, Output = Const<N10>>,
        {
            [N2, N4, N10]
        }
    }

    #[test]
    fn loop_sizes_are_two_four_and_ten_times_the_joints() {
        assert_eq!(TwoLink::with_sizes(Sizes), [4, 8, 20]);
        assert_eq!(ThreeLink::with_sizes(Sizes), [6, 12, 30]);
    }
}
