//! From the parameter values to a site: every value checked, every refusal naming the
//! variable (the layer has already refused NaN, infinities and values outside the declared
//! `min`/`max`).

use crate::table::{MAX_PROFILE_POINTS, Table, enum_item};
use nalgebra::Vector2;
use plant_rapier::{FrictionScheme, RapierSettings, RapierSite};
use teleop_core::{CartesianArm, TwoLinkParams, Vector};
use teleop_sim::analytic_site::AnalyticSite;
use teleop_sim::family::{ArmFamily, TwoLink};
use teleop_sim::friction::StribeckFriction;
use teleop_sim::integrator::Integrator;
use teleop_sim::interaction::{
    Environment, ForceProfile, Hand, Impedance, RotationalImpedance, Wall,
};
use teleop_sim::plant::{ArmSpec, Side};
use teleop_sim::site::{SiteInteraction, SiteSpec};

/// The parameter values of one instance, by their positions in the table.
#[derive(Debug, Clone, PartialEq)]
pub struct ParameterValues {
    /// Real parameters.
    pub reals: Vec<f64>,
    /// Integer and Enumeration parameters.
    pub ints: Vec<i32>,
}

impl ParameterValues {
    /// The table's start values.
    pub fn start(table: &Table) -> Self {
        Self {
            reals: table.real_starts.clone(),
            ints: table.int_starts.clone(),
        }
    }
}

/// Reads parameter values by name.
pub(crate) struct Reader<'a> {
    t: &'a Table,
    p: &'a ParameterValues,
}

impl Reader<'_> {
    pub(crate) fn r(&self, name: &str) -> f64 {
        self.p.reals[self.t.real(name)]
    }
    /// `name[1]` … `name[N]`.
    fn vector<const N: usize>(&self, name: &str) -> Vector<N> {
        Vector::<N>::from_fn(|i, _| self.r(&format!("{name}[{}]", i + 1)))
    }
    fn xy(&self, name: &str) -> Vector2<f64> {
        Vector2::new(self.r(&format!("{name}[1]")), self.r(&format!("{name}[2]")))
    }
    fn arr(&self, name: &str) -> [f64; 2] {
        let v = self.xy(name);
        [v[0], v[1]]
    }
    pub(crate) fn positive(&self, name: &str) -> Result<f64, String> {
        let v = self.r(name);
        if v > 0.0 {
            Ok(v)
        } else {
            Err(format!("{name} = {v} must be positive"))
        }
    }
    fn item(&self, name: &str, ty: &str) -> Result<&'static str, String> {
        let v = self.p.ints[self.t.int(name)];
        enum_item(ty, v).ok_or_else(|| format!("{name} = {v} is not an item of {ty}"))
    }

    fn profile(&self, prefix: &str) -> Result<ForceProfile, String> {
        let n = |s: &str| format!("{prefix}.{s}");
        let p = match self.item(&n("kind"), "ForceProfileKind")? {
            "zero" => ForceProfile::Zero,
            "constant" => ForceProfile::Constant {
                value: self.arr(&n("value")),
            },
            "step" => ForceProfile::Step {
                time: self.r(&n("time")),
                before: self.arr(&n("before")),
                after: self.arr(&n("after")),
            },
            "sine" => ForceProfile::Sine {
                amplitude: self.arr(&n("amplitude")),
                frequency_hz: self.r(&n("frequency")),
                phase_deg: self.r(&n("phase")),
                offset: self.arr(&n("offset")),
            },
            _ => {
                let points = self.p.ints[self.t.int(&n("points"))];
                let count = usize::try_from(points)
                    .ok()
                    .filter(|k| (1..=MAX_PROFILE_POINTS).contains(k))
                    .ok_or_else(|| {
                        format!(
                            "{} = {points} must be 1 to {MAX_PROFILE_POINTS}",
                            n("points")
                        )
                    })?;
                let times: Vec<f64> = (1..=count)
                    .map(|k| self.r(&n(&format!("times[{k}]"))))
                    .collect();
                if !times.windows(2).all(|w| w[1] > w[0]) {
                    return Err(format!(
                        "{}[1..{count}] = {times:?} must be strictly increasing",
                        n("times")
                    ));
                }
                let values = (1..=count)
                    .map(|k| {
                        [
                            self.r(&n(&format!("values[{k},1]"))),
                            self.r(&n(&format!("values[{k},2]"))),
                        ]
                    })
                    .collect();
                ForceProfile::PiecewiseLinear { times, values }
            }
        };
        p.validate().map_err(|m| format!("{prefix}: {m}"))?;
        Ok(p)
    }

    fn rest<const N: usize>(&self, prefix: &str, initial: Vector<N>) -> Result<Vector<N>, String> {
        Ok(
            match self.item(&format!("{prefix}.rest.kind"), "RestKind")? {
                "initial" => initial,
                _ => self.vector(&format!("{prefix}.rest")),
            },
        )
    }

    /// The rotational inertia and spring-damper on `φ`: none for two links (no `φ` axis, no variables).
    fn rotation<const N: usize>(&self, prefix: &str) -> Result<RotationalImpedance, String> {
        if N < 3 {
            return Ok(RotationalImpedance::NONE);
        }
        let rot = RotationalImpedance {
            inertia: self.r(&format!("{prefix}.rotation.inertia")),
            damping: self.r(&format!("{prefix}.rotation.damping")),
            stiffness: self.r(&format!("{prefix}.rotation.stiffness")),
        };
        rot.validate()
            .map_err(|m| format!("{prefix}.rotation.{m}"))?;
        Ok(rot)
    }

    fn impedance(&self, prefix: &str) -> Result<Impedance, String> {
        let imp = Impedance {
            mass: self.r(&format!("{prefix}.mass")),
            damping: self.r(&format!("{prefix}.damping")),
            stiffness: self.r(&format!("{prefix}.stiffness")),
        };
        imp.validate()
            .map_err(|m| format!("{prefix}.mass/damping/stiffness: {m}"))?;
        Ok(imp)
    }
}

/// The two-link site specification the parameters define, or why there is none (naming
/// the variable).
pub fn site_spec(table: &Table, values: &ParameterValues) -> Result<SiteSpec<2, TwoLink>, String> {
    site_spec_with(table, values, |r| {
        Ok(TwoLinkParams {
            m1: r.positive("arm.m1")?,
            m2: r.positive("arm.m2")?,
            l1: r.positive("arm.l1")?,
            l2: r.positive("arm.l2")?,
        })
    })
}

/// The site specification of an arm with `N` joints whose parameters `arm_params` reads
/// (the rest, friction per joint, the hand or environment, is the same for every arm).
pub(crate) fn site_spec_with<const N: usize, F: ArmFamily<N>>(
    table: &Table,
    values: &ParameterValues,
    arm_params: impl FnOnce(&Reader) -> Result<F::Params, String>,
) -> Result<SiteSpec<N, F>, String> {
    let r = Reader {
        t: table,
        p: values,
    };
    let params = arm_params(&r)?;
    let c = r.vector::<N>("friction.coulomb");
    let s = r.vector::<N>("friction.static");
    let v = r.vector::<N>("friction.viscous");
    let vs = r.vector::<N>("friction.stribeckVelocity");
    let friction = StribeckFriction::from_columns([&c, &s, &v, &vs], r.r("friction.epsilon"))
        .map_err(|m| format!("friction.*: {m}"))?;
    let arm = ArmSpec::<N, F> {
        params,
        payload: r.r("arm.payload"),
        friction,
        initial_q: r.vector("arm.initialQ"),
        disturbance: r.vector("arm.disturbance"),
    };
    let gravity = r.r("gravity");
    let model = arm.arm(gravity);
    model
        .check_pose(&arm.initial_q)
        .map_err(|e| format!("arm.initialQ: singular initial pose: {e}"))?;
    let x0 = model.forward_kinematics(&arm.initial_q);
    let interaction = match table.side {
        Side::Master => SiteInteraction::Hand(Hand {
            impedance: r.impedance("hand")?,
            rest: r.rest("hand", x0)?,
            exogenous: r.profile("hand.exogenous")?,
            rotation: r.rotation::<N>("hand")?,
        }),
        Side::Slave => {
            SiteInteraction::Environment(match r.item("environment.kind", "EnvironmentKind")? {
                "spring_damper" => Environment::SpringDamper {
                    impedance: r.impedance("environment")?,
                    rest: r.rest("environment", x0)?,
                    exogenous: r.profile("environment.exogenous")?,
                    rotation: r.rotation::<N>("environment")?,
                },
                kind @ ("compliant_wall" | "rigid_wall") => {
                    let normal = r.xy("environment.wall.normal");
                    let norm = normal.norm();
                    if !(norm > 0.0 && norm.is_finite()) {
                        return Err(format!(
                            "environment.wall.normal = [{}, {}] must be a non-zero vector",
                            normal[0], normal[1]
                        ));
                    }
                    let wall = Wall {
                        point: r.xy("environment.wall.point"),
                        normal: normal / norm,
                        // A rigid wall's contact is the solver's: no penalty stiffness.
                        stiffness: if kind == "rigid_wall" {
                            r.r("environment.wall.stiffness")
                        } else {
                            r.positive("environment.wall.stiffness")?
                        },
                        damping: r.r("environment.wall.damping"),
                    };
                    if kind == "rigid_wall" {
                        Environment::RigidWall(wall)
                    } else {
                        Environment::CompliantWall(wall)
                    }
                }
                _ => Environment::Free,
            })
        }
    };
    Ok(SiteSpec {
        gravity,
        arm,
        interaction,
    })
}

/// The integrator and internal step of the analytic backend.
pub fn analytic_integrator(
    table: &Table,
    values: &ParameterValues,
) -> Result<(Integrator, f64), String> {
    let r = Reader {
        t: table,
        p: values,
    };
    let step = r.positive("integrator.step")?;
    let integrator = match r.item("integrator.kind", "IntegratorKind")? {
        "rk4" => Integrator::Rk4,
        _ => Integrator::Rosenbrock {
            tolerance: r.positive("integrator.tolerance")?,
        },
    };
    Ok((integrator, step))
}

/// The analytic two-link site the parameters define, at rest in its initial pose at
/// `start_time`.
pub fn analytic_site(
    table: &Table,
    values: &ParameterValues,
    start_time: f64,
) -> Result<AnalyticSite<2, TwoLink>, String> {
    analytic_site_of(table, values, site_spec(table, values)?, start_time)
}

/// The analytic site of `spec` with the integrator the parameters define, at rest in its
/// initial pose at `start_time`.
pub(crate) fn analytic_site_of<const N: usize, F: ArmFamily<N>>(
    table: &Table,
    values: &ParameterValues,
    spec: SiteSpec<N, F>,
    start_time: f64,
) -> Result<AnalyticSite<N, F>, String> {
    if matches!(
        spec.interaction,
        SiteInteraction::Environment(Environment::RigidWall(_))
    ) {
        return Err(
            "environment.kind = rigid_wall needs a contact solver: use the rapier \
                    site FMU, or compliant_wall"
                .into(),
        );
    }
    let (integrator, step) = analytic_integrator(table, values)?;
    AnalyticSite::new(&spec, integrator, step)
        .and_then(|s| s.starting_at(start_time))
        .map_err(|e| e.to_string())
}

/// Rapier's options and the internal step of the rapier backend, each refusal naming the
/// variable.
pub fn rapier_settings(
    table: &Table,
    values: &ParameterValues,
) -> Result<(RapierSettings, f64), String> {
    let r = Reader {
        t: table,
        p: values,
    };
    let count = |name: &str| -> Result<usize, String> {
        let v = values.ints[table.int(name)];
        usize::try_from(v)
            .ok()
            .filter(|&n| n >= 1)
            .ok_or_else(|| format!("{name} = {v} must be at least 1"))
    };
    let step = r.positive("integrator.step")?;
    let settings = RapierSettings {
        substeps: count("rapier.substeps")?,
        solver_iterations: count("rapier.solverIterations")?,
        friction_scheme: match r.item("rapier.frictionScheme", "FrictionScheme")? {
            "explicit" => FrictionScheme::Explicit,
            _ => FrictionScheme::LinearlyImplicit,
        },
        contact_natural_frequency: r.positive("rapier.contact.naturalFrequency")?,
        contact_damping_ratio: r.positive("rapier.contact.dampingRatio")?,
        tip_radius: r.positive("rapier.tipRadius")?,
    };
    Ok((settings, step))
}

/// The rapier site the parameters define, at rest in its initial pose at `start_time`.
pub fn rapier_site(
    table: &Table,
    values: &ParameterValues,
    start_time: f64,
) -> Result<RapierSite<2, TwoLink>, String> {
    rapier_site_of(table, values, site_spec(table, values)?, start_time)
}

/// The rapier site of `spec` (any arm rapier builds) with the options the parameters define,
/// at rest in its initial pose at `start_time`.
pub(crate) fn rapier_site_of<const N: usize, F: ArmFamily<N>>(
    table: &Table,
    values: &ParameterValues,
    spec: SiteSpec<N, F>,
    start_time: f64,
) -> Result<RapierSite<N, F>, String> {
    let (settings, step) = rapier_settings(table, values)?;
    RapierSite::new(&spec, settings, step)
        .map_err(|e| e.to_string())?
        .starting_at(start_time)
        .map_err(|e| e.to_string())
}
