//! One run written to a directory: `trajectory.csv`, `summary.json`, the figures and, on
//! request, the arms' animation.

use crate::animation::{
    Animation, AnimationError, AnimationOptions, ArmGeometry, ArmTrack, ForceTrack, Scene, WallLine,
};
use crate::dispatch::Runs;
use crate::error::CliError;
use crate::figures;
use crate::gif_file::GifWriter;
use crate::progress::millis;
use crate::shipped::Source;
use indicatif::ProgressBar;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::time::Instant;
use teleop_core::TheoremReport;
use teleop_sim::closed_loop::SimError;
use teleop_sim::closed_loop::Trajectory;
use teleop_sim::family::{ArmFamily, ThreeLink, TwoLink};
use teleop_sim::record::write_csv_n;
use teleop_sim::scenario::{Override, Scenario, ScenarioVisitor};
use teleop_sim::summary::Summary;

/// The files a successful run writes into its directory.
pub const RUN_FILES: [&str; 6] = [
    "trajectory.csv",
    "summary.json",
    "position.png",
    "force.png",
    "disturbance_master.png",
    "disturbance_slave.png",
];

/// `contact.png`, written in addition when the slave meets a wall.
pub const CONTACT_FILE: &str = "contact.png";

/// Whether the scenario's environment is a wall (then [`CONTACT_FILE`] is drawn).
pub fn has_wall<const N: usize>(environment: &teleop_sim::interaction::Environment<N>) -> bool {
    matches!(
        environment,
        teleop_sim::interaction::Environment::CompliantWall(_)
            | teleop_sim::interaction::Environment::RigidWall(_)
    )
}

/// The files a successful run of `scenario` writes.
pub fn files_written<const N: usize, F: ArmFamily<N>>(
    scenario: &Scenario<N, F>,
) -> Vec<&'static str> {
    let mut f = RUN_FILES.to_vec();
    if has_wall(&scenario.plant.environment) {
        f.push(CONTACT_FILE);
    }
    f
}

/// Loads a two-link scenario (a file or a shipped one) with `overrides`, mapping the
/// loader's message (which names the file or shipped name and the offending key or field)
/// to [`CliError::Scenario`]; a scenario of another family is an error naming the family
/// this command needs.
pub fn load(source: &Source, overrides: &[Override]) -> Result<Scenario<2, TwoLink>, CliError> {
    match source {
        Source::File(path) => Scenario::<2, TwoLink>::load_with(path, overrides),
        Source::Shipped(s) => teleop_sim::scenario::parse_file_with(s.text, overrides)
            .and_then(|f| f.build().map_err(|e| e.to_string()))
            .map_err(|e| format!("{}: {e}", source.label())),
    }
    .map_err(CliError::Scenario)
}

/// A scenario of a family the commands that are not generic yet run.
pub enum Loaded {
    /// The paper's two-link arms.
    TwoLink(Box<Scenario<2, TwoLink>>),
    /// Arms of three links.
    ThreeLink(Box<Scenario<3, ThreeLink>>),
}

impl Loaded {
    /// The scenario's name.
    pub fn name(&self) -> &str {
        match self {
            Self::TwoLink(s) => &s.file.name,
            Self::ThreeLink(s) => &s.file.name,
        }
    }

    /// The loop settings.
    pub fn settings(&self) -> &teleop_sim::closed_loop::LoopSettings {
        match self {
            Self::TwoLink(s) => &s.settings,
            Self::ThreeLink(s) => &s.settings,
        }
    }
}

/// The registry's dispatch into [`Loaded`].
struct Load;

impl ScenarioVisitor for Load {
    type Output = Result<Loaded, String>;
    fn visit<const N: usize, F: ArmFamily<N>>(self, s: Scenario<N, F>) -> Self::Output {
        let any: Box<dyn std::any::Any> = Box::new(s);
        match any.downcast::<Scenario<2, TwoLink>>() {
            Ok(s) => Ok(Loaded::TwoLink(s)),
            Err(any) => any
                .downcast::<Scenario<3, ThreeLink>>()
                .map(Loaded::ThreeLink)
                .map_err(|_| format!("the {} family runs in no command yet", F::NAME)),
        }
    }
}

/// Loads a scenario of any arm family (a file or a shipped one), with `overrides` (`--set`)
/// applied; errors name the file or the shipped name.
pub fn load_any(source: &Source, overrides: &[Override]) -> Result<Loaded, CliError> {
    match source {
        Source::File(path) => teleop_sim::scenario::load_with(path, overrides, Load),
        Source::Shipped(s) => teleop_sim::scenario::parse_with(s.text, overrides, Load)
            .map_err(|e| format!("{}: {e}", source.label())),
    }
    .and_then(|r| r.map_err(|e| format!("{}: {e}", source.label())))
    .map_err(CliError::Scenario)
}

/// Runs `scenario` and writes its outputs into `dir` (created if missing).
pub fn run_to_dir<const N: usize, F: Runs<N>>(
    scenario: &Scenario<N, F>,
    dir: &Path,
    bar: &ProgressBar,
) -> Result<Summary<N>, CliError> {
    run_to_dir_then(scenario, dir, bar, |_| Ok(()))
}

/// [`run_to_dir`], then `more` with the trajectory (e.g. the animation) once the files are
/// written.
///
/// A run that stops early at a known time (divergence, singular pose, a controller error)
/// still writes what it computed before: the CSV up to the last output sample before that
/// time, the figures, and `summary.json` with the reason and the time under `stopped`; then
/// it returns the error. The loops keep no partial trajectory, so that part is run again to
/// its last sample: the same deterministic computation, the same numbers.
pub fn run_to_dir_then<const N: usize, F: Runs<N>>(
    scenario: &Scenario<N, F>,
    dir: &Path,
    bar: &ProgressBar,
    more: impl FnOnce(&Trajectory<N>) -> Result<(), CliError>,
) -> Result<Summary<N>, CliError> {
    let started = Instant::now();
    let result = F::simulate(scenario, &mut |t| bar.set_position(millis(t)));
    let wall = started.elapsed().as_secs_f64();
    match result {
        Ok(traj) => {
            bar.finish();
            let summary = write_run(scenario, dir, &traj, wall, None)?;
            more(&traj)?;
            Ok(summary)
        }
        Err(e) => {
            bar.abandon();
            if let Some(time) = stop_time(&e)
                && let Some(cut) = cut_before(scenario, time)
                && let Ok(traj) = F::simulate(&cut, &mut |_| {})
            {
                let stopped = Stopped {
                    time,
                    reason: e.to_string(),
                };
                // The stop stays the error (exit status 3) even if its files cannot be written.
                let last = traj.samples.last().map_or(0.0, |s| s.time);
                match write_run(scenario, dir, &traj, wall, Some(stopped)) {
                    Ok(_) => eprintln!(
                        "teleop: wrote the run up to t = {last} s (the last sample before the \
                         stop) in {}",
                        dir.display()
                    ),
                    Err(w) => eprintln!("teleop: the run up to t = {last} s not written: {w}"),
                }
            }
            Err(e)
        }
    }
}

/// Why and when a run stopped early, as `summary.json` records it under `stopped`.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Stopped {
    /// Simulated time of the stop (s).
    pub time: f64,
    /// The error, as printed.
    pub reason: String,
}

/// The version of `summary.json`'s layout: raised when a key changes meaning or goes away.
pub const SUMMARY_SCHEMA_VERSION: u32 = 1;

/// The program that wrote a `summary.json`.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Tool {
    /// `teleop`.
    pub name: &'static str,
    /// The package version.
    pub version: &'static str,
    /// The git commit it was built from (`build.rs`), "unknown" outside a checkout.
    pub commit: &'static str,
}

/// This program.
pub const TOOL: Tool = Tool {
    name: env!("CARGO_PKG_NAME"),
    version: env!("CARGO_PKG_VERSION"),
    commit: env!("TELEOP_GIT_COMMIT"),
};

/// `summary.json`: the run's summary, whether it stopped early, what wrote it and the scenario
/// as run (after `--set` and `run-fmus`'s changes).
#[derive(serde::Serialize)]
struct SummaryFile<'a, const N: usize> {
    schema_version: u32,
    tool: Tool,
    #[serde(flatten)]
    summary: &'a Summary<N>,
    /// `null` for a run that reached its duration.
    stopped: Option<Stopped>,
    /// Every key of the scenario file, defaults filled in.
    scenario_as_run: &'a teleop_sim::scenario::ScenarioFile,
}

/// Writes the CSV, `summary.json` and the figures of `traj`, a run of `scenario`.
fn write_run<const N: usize, F: ArmFamily<N>>(
    scenario: &Scenario<N, F>,
    dir: &Path,
    traj: &Trajectory<N>,
    wall: f64,
    stopped: Option<Stopped>,
) -> Result<Summary<N>, CliError> {
    let report = TheoremReport::new(&scenario.controller.gains);
    let summary = Summary::new(traj, scenario, &report, wall)?;
    std::fs::create_dir_all(dir).map_err(CliError::io(dir))?;
    let csv = dir.join("trajectory.csv");
    let f = File::create(&csv).map_err(CliError::io(&csv))?;
    write_csv_n(traj, BufWriter::new(f)).map_err(CliError::io(&csv))?;
    let file = SummaryFile {
        schema_version: SUMMARY_SCHEMA_VERSION,
        tool: TOOL,
        summary: &summary,
        stopped,
        scenario_as_run: &scenario.file,
    };
    write_json(&dir.join("summary.json"), &file)?;
    figures::draw_run(dir, &scenario.file.name, traj)?;
    if has_wall(&scenario.plant.environment) {
        figures::draw_contact(dir, &scenario.file.name, traj)?;
    }
    Ok(summary)
}

/// The simulated time at which a run stopped, for the errors that have one.
fn stop_time(e: &CliError) -> Option<f64> {
    match e {
        CliError::Simulation { source, .. } => match source {
            SimError::Diverged { time, .. }
            | SimError::Controller { time, .. }
            | SimError::External { time, .. } => Some(*time),
            SimError::Plant(_) | SimError::Settings(_) => None,
        },
        _ => None,
    }
}

/// `scenario` ending at its last output sample strictly before `time` (samples are at whole
/// output intervals from 0), or `None` if that is the first sample: a run needs at least one
/// interval.
fn cut_before<const N: usize, F: ArmFamily<N>>(
    scenario: &Scenario<N, F>,
    time: f64,
) -> Option<Scenario<N, F>> {
    let interval = scenario.settings.output_interval;
    // Intervals strictly before `time`; the relative 1e-9 counts a stop *at* a sample time
    // (written with rounding) as that sample, which is then not written.
    let k = ((time / interval) * (1.0 - 1e-9)).ceil() - 1.0;
    if k.is_nan() || k < 1.0 {
        return None;
    }
    let mut cut = scenario.clone();
    let duration = k * interval;
    cut.settings.duration = duration;
    cut.file.simulation.duration = duration;
    Some(cut)
}

/// `arms.gif`, written by `teleop run --animate`.
pub const ANIMATION_FILE: &str = "arms.gif";
/// `arms.png`, one frame, written by `teleop run --still SECONDS`.
pub const STILL_FILE: &str = "arms.png";

/// The arms of a two-link scenario's run as an animation scene: bases at the origin, the true
/// link lengths, the recorded joint angles; the hand force `fh` on the master with the hand
/// spring from its rest point (and the operator's exogenous force when the scenario has one);
/// on the slave the force the environment exerts, `−fe`, with the environment's spring anchor
/// or wall.
pub fn animation_scene(
    scenario: &Scenario<2, TwoLink>,
    traj: &Trajectory<2>,
) -> Result<Scene, CliError> {
    let p = &scenario.plant;
    scene_of(
        &scenario.file.name,
        [
            vec![p.master.params.l1, p.master.params.l2],
            vec![p.slave.params.l1, p.slave.params.l2],
        ],
        &p.hand,
        &p.environment,
        traj,
    )
}

/// [`animation_scene`] of a three-link scenario's run (the forces drawn on `x, y`).
pub fn animation_scene_three(
    scenario: &Scenario<3, ThreeLink>,
    traj: &Trajectory<3>,
) -> Result<Scene, CliError> {
    let p = &scenario.plant;
    let lengths = |a: &[teleop_core::PlanarLink; 3]| a.iter().map(|l| l.length).collect();
    scene_of(
        &scenario.file.name,
        [lengths(&p.master.params), lengths(&p.slave.params)],
        &p.hand,
        &p.environment,
        traj,
    )
}

/// The scene of a run of arms of `N` links with these true lengths, hand and environment.
fn scene_of<const N: usize>(
    title: &str,
    lengths: [Vec<f64>; 2],
    hand: &teleop_sim::interaction::Hand<N>,
    environment: &teleop_sim::interaction::Environment<N>,
    traj: &Trajectory<N>,
) -> Result<Scene, CliError> {
    use teleop_sim::interaction::{Environment, ForceProfile};
    let [lm, ls] = lengths;
    let geometry = |l: Vec<f64>| ArmGeometry::new([0.0, 0.0], l).map_err(animation_error);
    let xy = |v: &teleop_core::Vector<N>| [v[0], v[1]];
    let s = &traj.samples;
    let times: Vec<f64> = s.iter().map(|x| x.time).collect();
    let track =
        |label: &str, f: &dyn Fn(&teleop_sim::closed_loop::Sample<N>) -> [f64; 2]| ForceTrack {
            label: label.into(),
            values: s.iter().map(f).collect(),
        };
    let profile = |label: &str, profile: &ForceProfile, sign: f64| {
        (*profile != ForceProfile::Zero).then(|| ForceTrack {
            label: label.into(),
            values: times
                .iter()
                .map(|&t| (profile.at::<2>(t) * sign).into())
                .collect(),
        })
    };
    let (anchor, wall, env_extra) = match environment {
        Environment::SpringDamper {
            rest, exogenous, ..
        } => (
            Some(xy(rest)),
            None,
            profile("−f_e*: exogenous, on slave", exogenous, -1.0),
        ),
        Environment::CompliantWall(w) | Environment::RigidWall(w) => (
            None,
            Some(WallLine {
                point: w.point.into(),
                normal: w.normal.into(),
            }),
            None,
        ),
        Environment::Free => (None, None, None),
    };
    Ok(Scene {
        title: title.to_string(),
        times: times.clone(),
        master: ArmTrack {
            label: "master".into(),
            geometry: geometry(lm)?,
            q: s.iter().map(|x| x.master.q.as_slice().to_vec()).collect(),
            force: track("f_h: hand on master", &|x| xy(&x.master.force)),
            extra_force: profile("f_h*: operator's exogenous force", &hand.exogenous, 1.0),
            spring_anchor: Some(xy(&hand.rest)),
            wall: None,
        },
        slave: ArmTrack {
            label: "slave".into(),
            geometry: geometry(ls)?,
            q: s.iter().map(|x| x.slave.q.as_slice().to_vec()).collect(),
            force: track("−f_e: environment on slave", &|x| xy(&x.contact.force)),
            extra_force: env_extra,
            spring_anchor: anchor,
            wall,
        },
    })
}

/// What `teleop run` draws of the arms besides the usual outputs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ArmsOutput {
    /// Write [`ANIMATION_FILE`].
    pub animate: bool,
    /// Write [`STILL_FILE`] at this simulated time (s).
    pub still: Option<f64>,
    /// Frame rate, speed, size, trail.
    pub options: AnimationOptions,
}

impl ArmsOutput {
    /// Checks the options and the still's time against the scenario's duration.
    pub fn validate(&self, duration: f64) -> Result<(), CliError> {
        self.options.validate().map_err(animation_error)?;
        if let Some(t) = self.still {
            let d = duration;
            if !(t.is_finite() && (0.0..=d).contains(&t)) {
                return Err(CliError::Option {
                    option: "still",
                    message: format!("{t} s must be within the run, 0 to {d} s"),
                });
            }
        }
        Ok(())
    }

    /// The files these outputs add.
    pub fn files(&self) -> Vec<&'static str> {
        let mut f = Vec::new();
        if self.animate {
            f.push(ANIMATION_FILE);
        }
        if self.still.is_some() {
            f.push(STILL_FILE);
        }
        f
    }

    /// Draws the requested files of `traj` into `dir`, with a progress bar while encoding;
    /// returns a line for the user (frames, playback time, arrow scale), empty if nothing was
    /// requested.
    pub fn write(
        &self,
        dir: &Path,
        scene: impl FnOnce() -> Result<Scene, CliError>,
    ) -> Result<String, CliError> {
        if !self.animate && self.still.is_none() {
            return Ok(String::new());
        }
        let scene = scene()?;
        let animation = Animation::new(&scene, self.options).map_err(animation_error)?;
        let mut rgb = vec![255u8; animation.frame_bytes()];
        let size = (self.options.width, self.options.height);
        if let Some(t) = self.still {
            let path = dir.join(STILL_FILE);
            animation.render_at(t, &mut rgb).map_err(animation_error)?;
            write_png(&path, size, &rgb)?;
        }
        if self.animate {
            let path = dir.join(ANIMATION_FILE);
            let n = animation.frame_count();
            let file = File::create(&path).map_err(CliError::io(&path))?;
            let colours = crate::animation::colours::ALL.map(|c| [c.0, c.1, c.2]);
            let mut gif = GifWriter::new(BufWriter::new(file), size, self.options.fps, n, &colours)
                .map_err(CliError::io(&path))?;
            let bar = crate::progress::frames(n as u64, ANIMATION_FILE);
            for k in 0..n {
                animation.render(k, &mut rgb).map_err(animation_error)?;
                gif.push(&rgb).map_err(CliError::io(&path))?;
                bar.inc(1);
            }
            gif.finish()
                .and_then(|mut w| w.flush())
                .map_err(CliError::io(&path))?;
            bar.finish();
        }
        let scale = animation
            .force_scale()
            .map_or_else(|| "no force".into(), |s| s.legend());
        Ok(format!(
            "arms: {} frames at {} fps ({:.2} s of playback at speed {}), {scale}\n",
            animation.frame_count(),
            self.options.fps,
            animation.frame_count() as f64 / self.options.fps,
            self.options.speed
        ))
    }
}

/// An RGB buffer as a PNG.
fn write_png(path: &Path, (w, h): (u32, u32), rgb: &[u8]) -> Result<(), CliError> {
    use plotters::prelude::{BitMapBackend, DrawingBackend};
    let fail = |message: String| CliError::Figure {
        path: path.to_path_buf(),
        message,
    };
    let mut png = BitMapBackend::new(path, (w, h));
    png.blit_bitmap((0, 0), (w, h), rgb)
        .map_err(|e| fail(e.to_string()))?;
    png.present().map_err(|e| fail(e.to_string()))
}

/// An animation error as the CLI's: a bad option keeps its name.
fn animation_error(e: AnimationError) -> CliError {
    match e {
        AnimationError::Option { option, message } => CliError::Option { option, message },
        other => CliError::Figure {
            path: PathBuf::from(ANIMATION_FILE),
            message: other.to_string(),
        },
    }
}

/// Writes `value` as pretty JSON.
pub fn write_json(path: &Path, value: &impl serde::Serialize) -> Result<(), CliError> {
    let f = File::create(path).map_err(CliError::io(path))?;
    serde_json::to_writer_pretty(BufWriter::new(f), value)
        .map_err(|e| CliError::io(path)(std::io::Error::other(e)))
}

/// Writes a text file.
pub fn write_text(path: PathBuf, text: &str) -> Result<(), CliError> {
    std::fs::write(&path, text).map_err(CliError::io(path))
}

#[cfg(test)]
mod tests {
    use super::*;
    use teleop_sim::scenario::Scenario;

    fn short(text: &str, duration: &str) -> Scenario<2, TwoLink> {
        let text = text
            .replacen("duration = 10.0", &format!("duration = {duration}"), 1)
            .replacen("settle_time = 5.0", "settle_time = 0.01", 1);
        Scenario::<2, TwoLink>::parse(&text).unwrap()
    }

    #[test]
    fn the_scene_puts_each_tip_where_the_plant_recorded_it() {
        // The plant computes x with its own two-link model; the scene's forward kinematics
        // from the recorded q and the true lengths must agree to rounding (1e-12 m).
        let s = short(include_str!("../../scenarios/paper.toml"), "0.05");
        let traj = TwoLink::simulate(&s, &mut |_| {}).unwrap();
        let scene = animation_scene(&s, &traj).unwrap();
        scene.check().unwrap();
        for (k, sample) in traj.samples.iter().enumerate() {
            for (arm, x) in [
                (&scene.master, sample.master.x),
                (&scene.slave, sample.slave.x),
            ] {
                let tip = arm.geometry.tip(&arm.q[k]);
                assert!(
                    (tip[0] - x[0]).abs() < 1e-12 && (tip[1] - x[1]).abs() < 1e-12,
                    "{} at sample {k}: {tip:?} vs {x:?}",
                    arm.label
                );
            }
        }
        // Both springs rest at the initial tips (scenario: rest = "initial"), computed by the
        // scenario loader with its own kinematics: equal to the last bit or so (1e-15 m).
        let x0 = traj.samples[0];
        for (anchor, x) in [
            (scene.master.spring_anchor, x0.master.x),
            (scene.slave.spring_anchor, x0.slave.x),
        ] {
            let a = anchor.expect("a spring");
            assert!(
                (a[0] - x[0]).abs() < 1e-15 && (a[1] - x[1]).abs() < 1e-15,
                "{a:?} {x:?}"
            );
        }
        assert!(scene.slave.wall.is_none() && scene.master.extra_force.is_none());
    }

    #[test]
    fn a_wall_scenario_has_its_wall_and_the_exogenous_push() {
        let s = short(
            include_str!("../../scenarios/contact-compliant.toml"),
            "0.05",
        );
        let traj = TwoLink::simulate(&s, &mut |_| {}).unwrap();
        let scene = animation_scene(&s, &traj).unwrap();
        // contact-compliant.toml: point = [0.6, 0.5], normal = [-1, 0]; the operator's
        // exogenous force is a ramp.
        assert_eq!(
            scene.slave.wall,
            Some(WallLine {
                point: [0.6, 0.5],
                normal: [-1.0, 0.0]
            })
        );
        assert!(scene.slave.spring_anchor.is_none());
        assert!(scene.master.extra_force.is_some());
    }
}
