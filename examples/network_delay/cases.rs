//! The three scenarios: their operating points, the predicted and the simulated critical
//! round-trip delays, and the critical delay seen from each scenario's own start.

use std::fmt::Write;
use teleop_core::TwoLinkArm;
use teleop_core::split::{MasterSide, SlaveSide, split};
use teleop_sim::closed_loop::{NominalModels, SimError, Trajectory};
use teleop_sim::delay_stability::simulate::{
    Growth, Probe, growth, largest_stable_near, probe_run, round_trip,
};
use teleop_sim::delay_stability::{DelayLoop, OperatingPoint, Prediction, plant_at, spectrum};
use teleop_sim::family::TwoLink;
use teleop_sim::interaction::{Environment, Wall};
use teleop_sim::network::run_scenario;
use teleop_sim::plant::{Plant, PlantSpec};
use teleop_sim::scenario::Scenario;

const DIR: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../scenarios");

/// The bisections' relative resolution: 1 % (or one period).
pub const RESOLUTION: f64 = 0.01;

/// The longest round trip tried (periods).
pub const MAX_PERIODS: usize = 20_000;

/// One scenario of the study.
pub struct Case {
    /// Name in the tables.
    pub name: &'static str,
    /// The scenario, in sampled mode.
    pub scenario: Scenario<2, TwoLink>,
    /// The time of its operating point (s): where the zero-delay run rests.
    pub op_time: f64,
    /// Whether the plant is rapier's.
    pub rapier: bool,
}

/// What the study found for one scenario.
pub struct CaseResult {
    /// Name in the tables.
    pub name: &'static str,
    /// The scenario.
    pub scenario: Scenario<2, TwoLink>,
    /// Whether the plant is rapier's.
    pub rapier: bool,
    /// The simulated largest stable round trip about the operating point (periods).
    pub simulated: Option<usize>,
}

fn load(file: &str, edits: &[(&str, &str)]) -> Result<Scenario<2, TwoLink>, String> {
    let mut text = std::fs::read_to_string(format!("{DIR}/{file}")).map_err(|e| e.to_string())?;
    for (a, b) in edits {
        if !text.contains(a) {
            return Err(format!("{file}: no `{a}` to replace"));
        }
        text = text.replacen(a, b, 1);
    }
    Scenario::<2, TwoLink>::parse(&text)
}

/// The paper scenario in sampled mode as the project runs it (1 kHz, the W-method at 1 ms,
/// 20 Hz digital filters), the compliant wall at 1 kHz with 20 Hz digital filters (its file is
/// continuous), the rigid wall as its file has it.
pub fn cases() -> Result<Vec<Case>, String> {
    let filters = (
        "[controller.filters]",
        "[controller.filters]\nacceleration_hz = 20.0\nforce_hz = 20.0",
    );
    Ok(vec![
        Case {
            name: "paper (sampled)",
            scenario: load(
                "paper.toml",
                &[
                    ("mode = \"continuous\"", "mode = \"sampled\""),
                    ("step = 1e-4", "step = 1e-3"),
                    ("integrator = \"rk4\"", "integrator = \"rosenbrock\""),
                    filters,
                ],
            )?,
            op_time: 10.0,
            rapier: false,
        },
        Case {
            name: "compliant wall (sampled)",
            scenario: load(
                "contact-compliant.toml",
                &[
                    (
                        "mode = \"continuous\"",
                        "mode = \"sampled\"\ncontroller_period = 1e-3",
                    ),
                    filters,
                ],
            )?,
            op_time: 5.0,
            rapier: false,
        },
        Case {
            name: "rigid wall (rapier)",
            scenario: load("contact-rigid.toml", &[])?,
            op_time: 5.0,
            rapier: true,
        },
    ])
}

/// The plant of `spec` for a case: analytic with the scenario's integrator, or rapier.
pub fn plant(
    case_rapier: bool,
    s: &Scenario<2, TwoLink>,
    spec: &PlantSpec<2, TwoLink>,
) -> Result<Box<dyn Plant<2>>, SimError> {
    if case_rapier {
        let settings = plant_rapier::RapierSettings::from(&s.file.rapier);
        Ok(Box::new(
            plant_rapier::RapierPlant::new(spec, settings)
                .map_err(|e| SimError::Settings(format!("rapier plant: {e}")))?,
        ))
    } else {
        Ok(Box::new(
            teleop_sim::analytic_plant::AnalyticPlant::new(spec)?
                .with_integrator(s.settings.integrator),
        ))
    }
}

/// The analytic model of a case's plant: rapier's rigid wall is its soft contact, a spring of
/// `m_eff (2π f)²` and a damper of `2 ζ m_eff 2π f` along the normal (`m_eff = 1/(nᵀ Mx⁻¹ n)`
/// of the slave at `q`), its surface the tip radius in front of the wall.
pub fn model_plant(
    s: &Scenario<2, TwoLink>,
    q_slave: &nalgebra::Vector2<f64>,
) -> Result<PlantSpec<2, TwoLink>, String> {
    let mut spec = s.plant.clone();
    if let Environment::RigidWall(w) = spec.environment {
        use teleop_core::CartesianArm;
        let r = &s.file.rapier;
        let arm = spec.slave.arm(spec.gravity);
        let model = arm
            .cartesian(q_slave, &nalgebra::Vector2::zeros())
            .map_err(|e| e.to_string())?;
        let m_eff = 1.0 / (w.normal.transpose() * model.mx_inv * w.normal)[(0, 0)];
        let omega = std::f64::consts::TAU * r.contact_natural_frequency;
        spec.environment = Environment::CompliantWall(Wall {
            point: w.point + w.normal * r.tip_radius,
            normal: w.normal,
            stiffness: m_eff * omega * omega,
            damping: 2.0 * r.contact_damping_ratio * m_eff * omega,
        });
    }
    Ok(spec)
}

/// The analytic model of a case's plant and its operating point: from the rest of a zero-delay
/// run of the model (rapier's rigid wall as its soft contact, [`model_plant`], at the slave's
/// initial pose, then again at the operating pose), polished by Newton's method.
pub fn operating_point(
    case: &Case,
) -> Result<(PlantSpec<2, TwoLink>, OperatingPoint<2>), Box<dyn std::error::Error>> {
    let s = &case.scenario;
    let mut twin = Case {
        name: case.name,
        scenario: s.clone(),
        op_time: case.op_time,
        rapier: false,
    };
    twin.scenario.plant = model_plant(s, &s.plant.slave.initial_q)?;
    eprintln!("{}: reference run", case.name);
    let reference = from_start(&twin, 0, s.settings.duration)?;
    let at = reference
        .samples
        .iter()
        .min_by(|a, b| {
            (a.time - case.op_time)
                .abs()
                .total_cmp(&(b.time - case.op_time).abs())
        })
        .ok_or("empty reference run")?;
    let (master, slave) = split(s.controller)?;
    let mut op = OperatingPoint::guess_from(at);
    let mut model = twin.scenario.plant.clone();
    for _ in 0..2 {
        model = model_plant(s, &op.slave.joints.q)?;
        op =
            DelayLoop::new(&model, master.clone(), slave.clone(), case.op_time).equilibrium(&op)?;
    }
    Ok((model, op))
}

/// Runs about an operating point: the plant there with the disturbance applied.
pub struct About<'a> {
    rapier: bool,
    scenario: &'a Scenario<2, TwoLink>,
    op: &'a OperatingPoint<2>,
    kicked: PlantSpec<2, TwoLink>,
    nominal: NominalModels<2, TwoLinkArm>,
    probe: Probe,
}

impl<'a> About<'a> {
    /// Runs of `duration` seconds about `op` on the scenario's plant.
    pub fn new(
        rapier: bool,
        scenario: &'a Scenario<2, TwoLink>,
        op: &'a OperatingPoint<2>,
        duration: f64,
    ) -> Self {
        let probe = Probe {
            duration,
            windows: 24,
            ..Probe::default()
        };
        let mut kicked = plant_at(&scenario.plant, op);
        kicked.slave.initial_q[0] += probe.kick;
        Self {
            rapier,
            scenario,
            op,
            kicked,
            nominal: NominalModels {
                master: scenario.controller.master,
                slave: scenario.controller.slave,
            },
            probe,
        }
    }

    /// One run with a round trip of `d` periods.
    pub fn run(
        &self,
        sides: (&MasterSide<2, TwoLinkArm>, &SlaveSide<2, TwoLinkArm>),
        d: usize,
    ) -> Result<Growth, SimError> {
        let s = self.scenario;
        let mut p = plant(self.rapier, s, &self.kicked)?;
        probe_run::<2, TwoLink, _>(
            p.as_mut(),
            sides,
            self.op,
            d,
            &s.settings,
            &self.nominal,
            &self.probe,
        )
    }

    /// The largest stable round trip (periods), bisected to [`RESOLUTION`] from a bracket
    /// about `guess` that the runs confirm ([`largest_stable_near`]).
    pub fn critical(
        &self,
        sides: (&MasterSide<2, TwoLinkArm>, &SlaveSide<2, TwoLinkArm>),
        guess: usize,
    ) -> Result<Option<usize>, SimError> {
        largest_stable_near(
            |d| Ok(self.run(sides, d)?.stable()),
            guess,
            MAX_PERIODS,
            RESOLUTION,
        )
    }
}

/// The scenario over a lossless link with a round trip of `d` periods, from its own start,
/// for `duration` seconds; a contact scenario keeps its push held to the end (no release), so
/// that the run ends at the operating point it is compared with.
pub fn from_start(case: &Case, d: usize, duration: f64) -> Result<Trajectory<2>, SimError> {
    let mut s = case.scenario.clone();
    s.settings.duration = duration;
    if case.op_time < s.settings.duration
        && let teleop_sim::interaction::ForceProfile::PiecewiseLinear { times, values } =
            &mut s.plant.hand.exogenous
    {
        // Up to the operating point's time, then held.
        let keep = times.iter().take_while(|&&t| t <= case.op_time).count();
        times.truncate(keep);
        values.truncate(keep);
    }
    let mut p = plant(case.rapier, &s, &s.plant)?;
    run_scenario(
        &s,
        &round_trip(d, s.settings.controller_period),
        p.as_mut(),
        &mut |_| {},
    )
}

/// How long the runs from a scenario's start last (s): the transient, then long enough for
/// the slow modes' growth or decay to show (24 windows of 5 s, longer than the slowest
/// crossing's period).
pub const FROM_START: f64 = 120.0;

fn fmt_crossing(p: &Prediction, unit: f64, freq_unit: f64) -> String {
    match p.crossing {
        Some(c) => format!(
            "{:.2} ms at {:.3} Hz",
            c.delay * unit * 1e3,
            c.frequency * freq_unit / std::f64::consts::TAU
        ),
        None => "none".into(),
    }
}

/// Runs the cases whose names start with one of `only` (every case if `only` is empty),
/// writes their tables to `md` and returns what the later sections need.
pub fn run_all(
    probe_duration: f64,
    only: &[String],
    md: &mut String,
) -> Result<Vec<CaseResult>, Box<dyn std::error::Error>> {
    let mut results = Vec::new();
    writeln!(
        md,
        "| scenario | operating point | zero-delay radius (sampled) | predicted, continuous (Padé 1, 2, 4, 6, 8) | predicted, sampled | crossing root's modulus at d, d + 1 | simulated (growth at d, d + 1) | from the start |"
    )?;
    writeln!(md, "|---|---|---|---|---|---|---|---|")?;
    let chosen = |c: &Case| only.is_empty() || only.iter().any(|o| c.name.starts_with(o.as_str()));
    for case in cases()?.into_iter().filter(chosen) {
        let s = &case.scenario;
        let h = s.settings.controller_period;
        let (master, slave) = split(s.controller)?;
        let (model, op) = operating_point(&case)?;
        let l = DelayLoop::new(&model, master.clone(), slave.clone(), case.op_time);
        eprintln!("{}: operating point {:?}", case.name, op);
        let cont = l.continuous(&op)?;
        let (cm, cs) = l.continuous_models(&op)?;
        let pade: Vec<String> = match cont.crossing {
            Some(c) => [1, 2, 4, 6, 8]
                .iter()
                .map(|&n| {
                    spectrum::pade_critical_delay(&cm, &cs, n, c.delay)
                        .map_or("-".into(), |t| format!("{:.2}", t * 1e3))
                })
                .collect(),
            None => vec![],
        };
        let samp = l.sampled(&op, h)?;
        let (sm, ss) = l.sampled_models(&op, h)?;
        let predicted = samp.crossing.map(|c| c.delay.ceil() as usize - 1);
        // The crossing root followed to the whole delays on either side of the crossing.
        let radii = samp.crossing.zip(predicted).map(|(c, d)| {
            let z0 = nalgebra::Complex::from_polar(1.0, c.frequency);
            let r = |d| spectrum::sampled_root(&sm, &ss, d, z0).map_or(f64::NAN, |z| z.norm());
            (r(d), r(d + 1))
        });
        eprintln!(
            "{}: continuous {cont:?}, sampled {samp:?}, radii {radii:?}",
            case.name
        );
        // Simulation about the operating point.
        let about = About::new(case.rapier, s, &op, probe_duration);
        let run = |d: usize| -> Result<_, SimError> {
            let g = about.run((&master, &slave), d)?;
            eprintln!("{}: d = {d}: {g:?}", case.name);
            Ok(g)
        };
        // The bracket starts at the prediction (the first whole delay past the crossing);
        // every delay reported is decided by the runs.
        let guess = predicted.map_or(1000, |d| d + 1);
        let simulated =
            largest_stable_near(|d| Ok(run(d)?.stable()), guess, MAX_PERIODS, RESOLUTION)?;
        let ms = |d: usize| d as f64 * h * 1e3;
        let simulated_cell = match simulated {
            Some(d) => format!(
                "{} ms ({:.3}, {:.3} 1/s)",
                ms(d),
                run(d)?.rate,
                run(d + 1)?.rate
            ),
            None => "unstable at 0".into(),
        };
        let start = largest_stable_near(
            |d| {
                let g = growth(from_start(&case, d, FROM_START), 24)?;
                eprintln!("{}: from the start, d = {d}: {g:?}", case.name);
                Ok(g.stable())
            },
            simulated.unwrap_or(guess),
            MAX_PERIODS,
            RESOLUTION,
        )?;
        writeln!(
            md,
            "| {} | t = {} s | {:.4} | {} ({}) | {} | {} | {} | {} |",
            case.name,
            case.op_time,
            samp.zero_delay,
            fmt_crossing(&cont, 1.0, 1.0),
            pade.join(", "),
            fmt_crossing(&samp, h, 1.0 / h),
            radii.map_or("-".into(), |(a, b)| format!("{a:.5}, {b:.5}")),
            simulated_cell,
            start.map_or("unstable at 0".into(), |d| format!("{} ms", ms(d))),
        )?;
        results.push(CaseResult {
            name: case.name,
            scenario: case.scenario.clone(),
            rapier: case.rapier,
            simulated,
        });
    }
    Ok(results)
}
