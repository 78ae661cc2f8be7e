//! The arms in motion: master and slave side by side, one RGB frame per instant.
//!
//! Pure rendering: an arm geometry (base, link lengths), per-sample joint angles of any length
//! `N`, the interaction forces and the surroundings (hand spring, environment anchor or wall)
//! → frames. Nothing here knows the two-link scenario (the glue is in [`crate::outputs`]) or the
//! GIF format (in [`crate::gif_file`]).
//!
//! Frame `k` shows simulated time `t₀ + k · speed / fps`; joint angles and forces there are
//! interpolated linearly between the two recorded samples around it (1 ms apart in a run).

use crate::figures::{FONT, ensure_font};
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

/// A point or vector in the plane (m, or N for forces).
pub type Point = [f64; 2];

/// A planar serial chain of revolute links: where its base is and how long its links are.
#[derive(Debug, Clone, PartialEq)]
pub struct ArmGeometry {
    base: Point,
    lengths: Vec<f64>,
}

impl ArmGeometry {
    /// An arm with its first joint at `base` (m) and links of `lengths` (m, at least one, each
    /// positive and finite).
    pub fn new(base: Point, lengths: Vec<f64>) -> Result<Self, AnimationError> {
        if !base.iter().all(|v| v.is_finite()) {
            return Err(AnimationError::Scene(format!(
                "arm base {base:?} is not finite"
            )));
        }
        if lengths.is_empty() {
            return Err(AnimationError::Scene(
                "an arm needs at least one link".into(),
            ));
        }
        if let Some((i, l)) = lengths
            .iter()
            .enumerate()
            .find(|(_, l)| !(l.is_finite() && **l > 0.0))
        {
            return Err(AnimationError::Scene(format!(
                "link {} length {l} must be positive and finite",
                i + 1
            )));
        }
        Ok(Self { base, lengths })
    }

    /// Number of links (and joints).
    pub fn links(&self) -> usize {
        self.lengths.len()
    }

    /// Forward kinematics: the base, every further joint and the end effector (`N + 1`
    /// points). Link `i` points at the absolute angle `θᵢ = q₁ + … + qᵢ` from the x axis.
    ///
    /// `q` must have [`Self::links`] entries ([`Scene::check`] ensures it for a scene).
    pub fn points(&self, q: &[f64]) -> Vec<Point> {
        debug_assert_eq!(q.len(), self.lengths.len());
        let mut p = self.base;
        let mut theta = 0.0;
        let mut out = Vec::with_capacity(q.len() + 1);
        out.push(p);
        for (qi, l) in q.iter().zip(&self.lengths) {
            theta += qi;
            p = [p[0] + l * theta.cos(), p[1] + l * theta.sin()];
            out.push(p);
        }
        out
    }

    /// The end effector's position for joint angles `q`.
    pub fn tip(&self, q: &[f64]) -> Point {
        *self.points(q).last().expect("at least the base")
    }
}

/// A straight wall: the half-plane behind `point` seen along the unit `normal`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WallLine {
    /// A point on the surface (m).
    pub point: Point,
    /// Unit outward normal, pointing into free space.
    pub normal: Point,
}

/// A force drawn as an arrow at the end effector, one value per sample.
#[derive(Debug, Clone, PartialEq)]
pub struct ForceTrack {
    /// Legend text, e.g. `f_h (hand on master)`.
    pub label: String,
    /// The force at each sample of [`Scene::times`] (N).
    pub values: Vec<Point>,
}

/// One arm through the run, with what surrounds it.
#[derive(Debug, Clone, PartialEq)]
pub struct ArmTrack {
    /// Panel caption (`master`, `slave`).
    pub label: String,
    /// Base and links.
    pub geometry: ArmGeometry,
    /// Joint angles at each sample of [`Scene::times`] (rad), [`ArmGeometry::links`] each.
    pub q: Vec<Vec<f64>>,
    /// The interaction force on the end effector (hand or environment).
    pub force: ForceTrack,
    /// A further force on the end effector (the operator's exogenous force), if any.
    pub extra_force: Option<ForceTrack>,
    /// Where a spring attached to the end effector is anchored (hand rest point, environment
    /// rest point), if any.
    pub spring_anchor: Option<Point>,
    /// A wall in front of the arm, if any.
    pub wall: Option<WallLine>,
}

/// Both arms over the recorded samples.
#[derive(Debug, Clone, PartialEq)]
pub struct Scene {
    /// Title (the scenario's name).
    pub title: String,
    /// Sample times (s), strictly increasing.
    pub times: Vec<f64>,
    /// Left panel.
    pub master: ArmTrack,
    /// Right panel.
    pub slave: ArmTrack,
}

impl Scene {
    /// Checks that every track has one finite value per sample of the right length and that
    /// the times increase strictly.
    pub fn check(&self) -> Result<(), AnimationError> {
        let bad = |m: String| Err(AnimationError::Scene(m));
        if self.times.len() < 2 {
            return bad(format!(
                "need at least two samples, got {}",
                self.times.len()
            ));
        }
        if let Some(w) = self
            .times
            .windows(2)
            .find(|w| !(w[0].is_finite() && w[1].is_finite() && w[1] > w[0]))
        {
            return bad(format!(
                "sample times must increase strictly: {} then {}",
                w[0], w[1]
            ));
        }
        let n = self.times.len();
        for arm in [&self.master, &self.slave] {
            let name = &arm.label;
            if arm.q.len() != n {
                return bad(format!(
                    "{name}: {} joint-angle rows for {n} samples",
                    arm.q.len()
                ));
            }
            if let Some((k, q)) =
                arm.q.iter().enumerate().find(|(_, q)| {
                    q.len() != arm.geometry.links() || !q.iter().all(|v| v.is_finite())
                })
            {
                return bad(format!(
                    "{name}: sample {k}: joint angles {q:?} must be {} finite values",
                    arm.geometry.links()
                ));
            }
            for f in std::iter::once(&arm.force).chain(arm.extra_force.as_ref()) {
                if f.values.len() != n {
                    return bad(format!(
                        "{name}: {}: {} values for {n} samples",
                        f.label,
                        f.values.len()
                    ));
                }
                if let Some(k) = f.values.iter().position(|v| !finite(v)) {
                    return bad(format!("{name}: {}: sample {k} is not finite", f.label));
                }
            }
            if let Some(a) = arm.spring_anchor.filter(|a| !finite(a)) {
                return bad(format!("{name}: spring anchor {a:?} is not finite"));
            }
            if let Some(w) = arm.wall {
                let len = w.normal[0].hypot(w.normal[1]);
                if !(finite(&w.point) && (len - 1.0).abs() < 1e-9) {
                    return bad(format!(
                        "{name}: wall {w:?} needs a finite point and unit normal"
                    ));
                }
            }
        }
        Ok(())
    }
}

fn finite(p: &Point) -> bool {
    p[0].is_finite() && p[1].is_finite()
}

/// How the animation is sampled and drawn.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AnimationOptions {
    /// Frames per second of playback (0 < fps ≤ [`MAX_FPS`]).
    pub fps: f64,
    /// Simulated seconds per second of playback (1 = real time; 0.5 = slow motion).
    pub speed: f64,
    /// Canvas width (px).
    pub width: u32,
    /// Canvas height (px).
    pub height: u32,
    /// Length of the end-effector trail (simulated s; 0 = none).
    pub trail: f64,
}

/// The highest frame rate: GIF delays are whole centiseconds and viewers slow down delays
/// below 2 cs, so 50 fps is the fastest that plays as written.
pub const MAX_FPS: f64 = 50.0;
/// The smallest canvas that leaves room for two panels with axes.
pub const MIN_SIZE: (u32, u32) = (320, 160);
/// The largest canvas (GIF sizes are 16 bit; anything larger is an error in practice).
pub const MAX_SIZE: (u32, u32) = (4000, 4000);

impl Default for AnimationOptions {
    fn default() -> Self {
        Self {
            fps: 25.0,
            speed: 1.0,
            width: 800,
            height: 400,
            trail: 1.0,
        }
    }
}

impl AnimationOptions {
    /// Checks every option, naming the first bad one by its command-line name.
    pub fn validate(&self) -> Result<(), AnimationError> {
        let bad =
            |option: &'static str, message: String| Err(AnimationError::Option { option, message });
        if !(self.fps.is_finite() && self.fps > 0.0 && self.fps <= MAX_FPS) {
            return bad(
                "fps",
                format!("{} must be a number in (0, {MAX_FPS}]", self.fps),
            );
        }
        if !(self.speed.is_finite() && self.speed > 0.0) {
            return bad(
                "speed",
                format!("{} must be positive and finite", self.speed),
            );
        }
        if !(self.trail.is_finite() && self.trail >= 0.0) {
            return bad("trail", format!("{} must be finite and ≥ 0", self.trail));
        }
        let (w, h) = (self.width, self.height);
        if w < MIN_SIZE.0 || h < MIN_SIZE.1 || w > MAX_SIZE.0 || h > MAX_SIZE.1 {
            return bad(
                "animate-size",
                format!(
                    "{w}x{h} must be between {}x{} and {}x{}",
                    MIN_SIZE.0, MIN_SIZE.1, MAX_SIZE.0, MAX_SIZE.1
                ),
            );
        }
        Ok(())
    }
}

/// Why an animation cannot be made.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum AnimationError {
    /// An option is out of range.
    #[error("--{option}: {message}")]
    Option {
        /// Its command-line name.
        option: &'static str,
        /// What is wrong.
        message: String,
    },
    /// The scene is inconsistent.
    #[error("animation: {0}")]
    Scene(String),
    /// Drawing failed.
    #[error("animation: drawing failed: {0}")]
    Draw(String),
}

/// Where a panel's plotting area is on the canvas and which part of the plane it shows.
///
/// A point `(x, y)` lands at the pixel
/// `(x_px.0 + (x − x.0)/(x.1 − x.0) · (x_px.1 − x_px.0), y_px.1 − (y − y.0)/(y.1 − y.0) · (y_px.1 − y_px.0))`
/// (rounded down); metres per pixel are the same along x and y and in both panels.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PanelLayout {
    /// Plotting area columns `[start, end)` on the canvas (px).
    pub x_px: (i32, i32),
    /// Plotting area rows `[start, end)` on the canvas (px), top to bottom.
    pub y_px: (i32, i32),
    /// Shown x range (m).
    pub x: (f64, f64),
    /// Shown y range (m).
    pub y: (f64, f64),
}

impl PanelLayout {
    /// Metres per pixel (the same along both axes).
    pub fn metres_per_pixel(&self) -> f64 {
        (self.x.1 - self.x.0) / f64::from(self.x_px.1 - self.x_px.0)
    }
}

/// The scale of the force arrows: `newtons` N are drawn `metres` m long.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ForceScale {
    /// The reference force (N), a 1-2-5 number.
    pub newtons: f64,
    /// Its arrow length (m), a 1-2-5 number.
    pub metres: f64,
}

impl ForceScale {
    /// A scale that draws `largest` (N) about `target` (m) long, with round reference values.
    fn for_largest(largest: f64, target: f64) -> Option<Self> {
        if !(largest > 0.0 && largest.is_finite()) {
            return None;
        }
        let newtons = nice_below(largest);
        let metres = nice_nearest(target * newtons / largest);
        Some(Self { newtons, metres })
    }

    /// Arrow length per newton (m/N).
    pub fn metres_per_newton(&self) -> f64 {
        self.metres / self.newtons
    }

    /// The legend text, e.g. `arrows: 10 N = 5 cm`.
    pub fn legend(&self) -> String {
        let cm = self.metres * 100.0;
        format!(
            "arrows: {} N = {} cm",
            trim_number(self.newtons),
            trim_number(cm)
        )
    }
}

/// The largest 1-2-5 number (× 10ᵏ) not above `v > 0`.
fn nice_below(v: f64) -> f64 {
    let e = v.log10().floor();
    let base = 10f64.powf(e);
    let m = v / base;
    let n = if m >= 5.0 {
        5.0
    } else if m >= 2.0 {
        2.0
    } else {
        1.0
    };
    n * base
}

/// The 1-2-5 number (× 10ᵏ) nearest to `v > 0` on a log scale.
fn nice_nearest(v: f64) -> f64 {
    let e = v.log10().floor();
    let base = 10f64.powf(e);
    let m = v / base;
    // Geometric midpoints between 1, 2, 5, 10.
    let n = if m < 2f64.sqrt() {
        1.0
    } else if m < 10f64.sqrt() {
        2.0
    } else if m < 50f64.sqrt() {
        5.0
    } else {
        10.0
    };
    n * base
}

/// A 1-2-5 number without float noise (`0.30000000000000004` → `0.3`).
fn trim_number(v: f64) -> String {
    let decimals = (-v.log10().floor()).max(0.0) as usize;
    format!("{v:.decimals$}")
}

/// Colours of the frame (exact RGB values, so a test can find the end effector).
pub mod colours {
    use plotters::style::RGBColor;
    /// Master links.
    pub const MASTER: RGBColor = RGBColor(0, 90, 181);
    /// Slave links.
    pub const SLAVE: RGBColor = RGBColor(220, 50, 32);
    /// Master trail.
    pub const MASTER_TRAIL: RGBColor = RGBColor(140, 180, 225);
    /// Slave trail.
    pub const SLAVE_TRAIL: RGBColor = RGBColor(240, 165, 150);
    /// Joints and base.
    pub const JOINT: RGBColor = RGBColor(40, 40, 40);
    /// The end-effector dot: used for nothing else.
    pub const TIP: RGBColor = RGBColor(230, 0, 126);
    /// Springs and their anchors.
    pub const SPRING: RGBColor = RGBColor(0, 140, 70);
    /// The interaction force arrow.
    pub const FORCE: RGBColor = RGBColor(130, 60, 160);
    /// The exogenous force arrow.
    pub const EXTRA_FORCE: RGBColor = RGBColor(0, 150, 160);
    /// The wall and its hatching (brown: no blend of the other colours).
    pub const WALL: RGBColor = RGBColor(110, 80, 50);
    /// Light grid lines.
    pub const GRID: RGBColor = RGBColor(235, 235, 235);
    /// Every colour above plus black and white: the base of the GIF palette.
    pub const ALL: [RGBColor; 13] = [
        RGBColor(255, 255, 255),
        RGBColor(0, 0, 0),
        MASTER,
        SLAVE,
        MASTER_TRAIL,
        SLAVE_TRAIL,
        JOINT,
        TIP,
        SPRING,
        FORCE,
        EXTRA_FORCE,
        WALL,
        GRID,
    ];
}

/// Height of the title row (px).
const TITLE_HEIGHT: u32 = 30;
/// Link line width (px).
const LINK_WIDTH: u32 = 6;
/// Joint circle radius (px).
const JOINT_RADIUS: i32 = 6;
/// End-effector dot radius (px).
const TIP_RADIUS: i32 = 5;
/// Longest force arrow as a share of the shorter side of the view.
const ARROW_SHARE: f64 = 0.3;
/// At most this many points per trail (decimated evenly).
const TRAIL_POINTS: usize = 400;

/// A scene ready to be drawn frame by frame.
#[derive(Debug)]
pub struct Animation<'a> {
    scene: &'a Scene,
    options: AnimationOptions,
    layout: [PanelLayout; 2],
    scale: Option<ForceScale>,
    tips: [Vec<Point>; 2],
    frames: usize,
}

impl<'a> Animation<'a> {
    /// Checks the scene and the options and lays out the panels: both show the same region
    /// (every position either arm reaches in the run, its base and surroundings, with a margin)
    /// at the same metres per pixel.
    pub fn new(scene: &'a Scene, options: AnimationOptions) -> Result<Self, AnimationError> {
        options.validate()?;
        scene.check()?;
        ensure_font().map_err(AnimationError::Draw)?;
        let arms = [&scene.master, &scene.slave];
        let tips = arms.map(|a| a.q.iter().map(|q| a.geometry.tip(q)).collect::<Vec<_>>());
        // Bounding box of everything that must be visible.
        let mut lo = [f64::INFINITY; 2];
        let mut hi = [f64::NEG_INFINITY; 2];
        let mut include = |p: &Point| {
            for i in 0..2 {
                lo[i] = lo[i].min(p[i]);
                hi[i] = hi[i].max(p[i]);
            }
        };
        for arm in arms {
            // Every joint of every 10th sample (1 ms apart: nothing moves far in 10 ms) and
            // every tip below.
            for q in arm.q.iter().step_by(10) {
                arm.geometry.points(q).iter().for_each(&mut include);
            }
            arm.geometry
                .points(arm.q.last().expect("checked: two samples"))
                .iter()
                .for_each(&mut include);
            arm.spring_anchor.iter().for_each(&mut include);
            if let Some(w) = &arm.wall {
                include(&w.point);
            }
        }
        tips.iter().flatten().for_each(&mut include);
        let reach: f64 = arms
            .iter()
            .map(|a| a.geometry.lengths.iter().sum::<f64>())
            .fold(0.0, f64::max);
        // Margin: 12 % of the reach, at least room for the joints and springs.
        let pad = 0.12 * reach;
        let centre = [0.5 * (lo[0] + hi[0]), 0.5 * (lo[1] + hi[1])];
        let half = [0.5 * (hi[0] - lo[0]) + pad, 0.5 * (hi[1] - lo[1]) + pad];
        let plot = plot_areas(options.width, options.height)?;
        // One scale for both panels: the largest metres per pixel either needs.
        let mpp = plot
            .iter()
            .map(|(xp, yp)| {
                (2.0 * half[0] / f64::from(xp.1 - xp.0)).max(2.0 * half[1] / f64::from(yp.1 - yp.0))
            })
            .fold(0.0, f64::max);
        let layout = plot.map(|(x_px, y_px)| {
            let hx = 0.5 * mpp * f64::from(x_px.1 - x_px.0);
            let hy = 0.5 * mpp * f64::from(y_px.1 - y_px.0);
            PanelLayout {
                x_px,
                y_px,
                x: (centre[0] - hx, centre[0] + hx),
                y: (centre[1] - hy, centre[1] + hy),
            }
        });
        let largest = arms
            .iter()
            .flat_map(|a| std::iter::once(&a.force).chain(a.extra_force.as_ref()))
            .flat_map(|f| f.values.iter())
            .map(|v| v[0].hypot(v[1]))
            .fold(0.0, f64::max);
        let span = (layout[0].x.1 - layout[0].x.0).min(layout[0].y.1 - layout[0].y.0);
        let scale = ForceScale::for_largest(largest, ARROW_SHARE * span);
        let duration = scene.times[scene.times.len() - 1] - scene.times[0];
        // Both ends included: a 10 s run at 25 fps is 251 frames, the last at t = 10 s.
        let frames = (duration / options.speed * options.fps + 1e-9).floor() as usize + 1;
        Ok(Self {
            scene,
            options,
            layout,
            scale,
            tips,
            frames,
        })
    }

    /// Number of frames: `⌊fps · duration / speed⌋ + 1` (the first at the first sample).
    pub fn frame_count(&self) -> usize {
        self.frames
    }

    /// Simulated time of frame `k` (s).
    pub fn frame_time(&self, k: usize) -> f64 {
        self.scene.times[0] + k as f64 * self.options.speed / self.options.fps
    }

    /// The two panels' layout (master, slave).
    #[cfg(test)]
    pub fn layout(&self) -> &[PanelLayout; 2] {
        &self.layout
    }

    /// The force arrows' scale (`None` when no force acts in the whole run).
    pub fn force_scale(&self) -> Option<ForceScale> {
        self.scale
    }

    /// The options it was made with.
    #[cfg(test)]
    pub fn options(&self) -> &AnimationOptions {
        &self.options
    }

    /// Bytes of one RGB frame.
    pub fn frame_bytes(&self) -> usize {
        self.options.width as usize * self.options.height as usize * 3
    }

    /// Draws frame `k` into `rgb` ([`Self::frame_bytes`] long, row-major RGB).
    pub fn render(&self, k: usize, rgb: &mut [u8]) -> Result<(), AnimationError> {
        self.render_at(self.frame_time(k), rgb)
    }

    /// Draws the instant `t` (clamped to the recorded span) into `rgb`.
    pub fn render_at(&self, t: f64, rgb: &mut [u8]) -> Result<(), AnimationError> {
        if rgb.len() != self.frame_bytes() {
            return Err(AnimationError::Draw(format!(
                "frame buffer of {} bytes, need {}",
                rgb.len(),
                self.frame_bytes()
            )));
        }
        let times = &self.scene.times;
        let t = t.clamp(times[0], times[times.len() - 1]);
        let (i, w) = bracket(times, t);
        let e = |e: DrawingAreaErrorKind<_>| AnimationError::Draw(e.to_string());
        let (width, height) = (self.options.width, self.options.height);
        let root = BitMapBackend::with_buffer(rgb, (width, height)).into_drawing_area();
        root.fill(&WHITE).map_err(e)?;
        let (title, body) = root.split_vertically(TITLE_HEIGHT);
        title
            .draw_text(
                &format!("{}   t = {:.2} s", self.scene.title, t),
                &(FONT, 20)
                    .into_font()
                    .color(&BLACK)
                    .pos(Pos::new(HPos::Center, VPos::Center)),
                (width as i32 / 2, TITLE_HEIGHT as i32 / 2),
            )
            .map_err(e)?;
        let halves = body.split_evenly((1, 2));
        let arms = [&self.scene.master, &self.scene.slave];
        let look = [
            (colours::MASTER, colours::MASTER_TRAIL),
            (colours::SLAVE, colours::SLAVE_TRAIL),
        ];
        for s in 0..2 {
            let arm = arms[s];
            let layout = &self.layout[s];
            let mut chart = panel_chart(&halves[s], &arm.label, layout).map_err(e)?;
            chart
                .configure_mesh()
                .x_desc("x (m)")
                .y_desc("y (m)")
                .label_style((FONT, 12))
                .axis_desc_style((FONT, 14))
                .light_line_style(colours::GRID)
                .bold_line_style(RGBColor(215, 215, 215))
                .x_labels(6)
                .y_labels(6)
                .draw()
                .map_err(e)?;
            let area = chart.plotting_area();
            let view = (layout.x, layout.y);
            let mpp = layout.metres_per_pixel();
            let q = lerp_vec(&arm.q[i], &arm.q[(i + 1).min(arm.q.len() - 1)], w);
            let joints = arm.geometry.points(&q);
            let tip = *joints.last().expect("base and tip");
            // Every polyline as separate segments, each clipped to the view: plotters joins
            // thick segments with unlimited miters, which spike at the zigzag's sharp turns.
            let line = |pts: &[Point], style: ShapeStyle| -> Result<(), AnimationError> {
                for p in pts.windows(2) {
                    if let Some((a, b)) = clip_segment(p[0], p[1], view) {
                        area.draw(&PathElement::new(vec![tuple(a), tuple(b)], style))
                            .map_err(e)?;
                    }
                }
                Ok(())
            };
            // Environment first, so the arm is drawn over it.
            if let Some(wall) = &arm.wall {
                for (a, b) in wall_segments(wall, view, mpp) {
                    line(&[a, b], colours::WALL.stroke_width(2))?;
                }
            }
            if let Some(anchor) = arm.spring_anchor {
                line(
                    &spring_path(anchor, tip, 5.0 * mpp),
                    colours::SPRING.stroke_width(2),
                )?;
                area.draw(&Cross::new(
                    tuple(anchor),
                    6,
                    colours::SPRING.stroke_width(2),
                ))
                .map_err(e)?;
            }
            // The trail: recorded tips of the last `trail` seconds, ending at the current tip.
            if self.options.trail > 0.0 {
                let from = times.partition_point(|&s| s < t - self.options.trail);
                let recent = &self.tips[s][from.min(i)..=i];
                let stride = recent.len().div_ceil(TRAIL_POINTS).max(1);
                let mut pts: Vec<Point> = recent.iter().step_by(stride).copied().collect();
                pts.push(tip);
                line(&pts, look[s].1.stroke_width(2))?;
            }
            // Links as thick lines, joints as circles, the base as a filled triangle.
            line(&joints, look[s].0.stroke_width(LINK_WIDTH))?;
            let base = tuple(joints[0]);
            area.draw(
                &(EmptyElement::at(base)
                    + Polygon::new(vec![(0, 0), (-10, 16), (10, 16)], colours::JOINT.filled())
                    + PathElement::new(vec![(-16, 16), (16, 16)], colours::JOINT.stroke_width(3))),
            )
            .map_err(e)?;
            for p in &joints[..joints.len() - 1] {
                area.draw(&Circle::new(tuple(*p), JOINT_RADIUS, WHITE.filled()))
                    .map_err(e)?;
                area.draw(&Circle::new(
                    tuple(*p),
                    JOINT_RADIUS,
                    colours::JOINT.stroke_width(2),
                ))
                .map_err(e)?;
            }
            // Forces as arrows from the end effector.
            let forces: Vec<(&ForceTrack, RGBColor)> =
                std::iter::once((&arm.force, colours::FORCE))
                    .chain(arm.extra_force.as_ref().map(|f| (f, colours::EXTRA_FORCE)))
                    .collect();
            if let Some(scale) = self.scale {
                let k = scale.metres_per_newton();
                for (f, colour) in &forces {
                    let v = lerp(f.values[i], f.values[(i + 1).min(f.values.len() - 1)], w);
                    let head = [tip[0] + k * v[0], tip[1] + k * v[1]];
                    for (a, b) in arrow(tip, head, mpp) {
                        line(&[a, b], colour.stroke_width(3))?;
                    }
                }
            }
            area.draw(&Circle::new(tuple(tip), TIP_RADIUS, colours::TIP.filled()))
                .map_err(e)?;
            // Legend in the plotting area's top-left corner: a swatch and a text per line.
            let text = area.strip_coord_spec();
            let mut lines: Vec<(String, Option<RGBColor>)> = vec![(
                match self.scale {
                    Some(s) => s.legend(),
                    None => "no force in this run".into(),
                },
                None,
            )];
            for (f, colour) in &forces {
                lines.push((f.label.clone(), Some(*colour)));
            }
            if self.options.trail > 0.0 {
                lines.push((
                    format!("trail: last {} s", trim_float(self.options.trail)),
                    Some(look[s].1),
                ));
            }
            for (row, (label, swatch)) in lines.iter().enumerate() {
                let y = 4 + 15 * row as i32;
                let x = if let Some(c) = swatch {
                    text.draw(&PathElement::new(
                        vec![(6, y + 7), (22, y + 7)],
                        c.stroke_width(3),
                    ))
                    .map_err(e)?;
                    28
                } else {
                    6
                };
                text.draw_text(label, &(FONT, 13).into_font().color(&BLACK), (x, y))
                    .map_err(e)?;
            }
        }
        root.present().map_err(e)?;
        Ok(())
    }
}

type Chart<'b, 'c> = ChartContext<
    'c,
    BitMapBackend<'b>,
    Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>,
>;

/// A panel's chart: caption, label areas and the shown ranges (the same for every frame, so
/// the pixel layout is too).
fn panel_chart<'b, 'c>(
    area: &'c DrawingArea<BitMapBackend<'b>, plotters::coord::Shift>,
    caption: &str,
    layout: &PanelLayout,
) -> Result<Chart<'b, 'c>, DrawingAreaErrorKind<<BitMapBackend<'b> as DrawingBackend>::ErrorType>> {
    ChartBuilder::on(area)
        .caption(caption, (FONT, 16))
        .margin(6)
        .margin_right(14)
        .x_label_area_size(36)
        .y_label_area_size(46)
        .build_cartesian_2d(layout.x.0..layout.x.1, layout.y.0..layout.y.1)
}

/// Columns and rows `[start, end)` of a plotting area (px).
type PixelRect = ((i32, i32), (i32, i32));

/// The plotting areas' pixel ranges of both panels on a `width × height` canvas, found by
/// laying out the charts once on a scratch buffer.
fn plot_areas(width: u32, height: u32) -> Result<[PixelRect; 2], AnimationError> {
    let mut scratch = vec![255u8; width as usize * height as usize * 3];
    let root = BitMapBackend::with_buffer(&mut scratch, (width, height)).into_drawing_area();
    let (_, body) = root.split_vertically(TITLE_HEIGHT);
    let halves = body.split_evenly((1, 2));
    let unit = PanelLayout {
        x_px: (0, 1),
        y_px: (0, 1),
        x: (0.0, 1.0),
        y: (0.0, 1.0),
    };
    let mut out = [((0, 0), (0, 0)); 2];
    for (s, half) in halves.iter().enumerate() {
        let chart =
            panel_chart(half, "master", &unit).map_err(|e| AnimationError::Draw(e.to_string()))?;
        let (x, y) = chart.plotting_area().get_pixel_range();
        if x.end - x.start < 20 || y.end - y.start < 20 {
            return Err(AnimationError::Option {
                option: "animate-size",
                message: format!("{width}x{height} leaves no room for the panels"),
            });
        }
        out[s] = ((x.start, x.end), (y.start, y.end));
    }
    Ok(out)
}

/// The sample index `i` and weight `w` with `t = (1 − w) tᵢ + w tᵢ₊₁` (`t` within the span).
fn bracket(times: &[f64], t: f64) -> (usize, f64) {
    let j = times.partition_point(|&s| s <= t);
    if j >= times.len() {
        return (times.len() - 1, 0.0);
    }
    let i = j.saturating_sub(1);
    if j == 0 {
        return (0, 0.0);
    }
    (i, (t - times[i]) / (times[j] - times[i]))
}

fn lerp(a: Point, b: Point, w: f64) -> Point {
    [a[0] + w * (b[0] - a[0]), a[1] + w * (b[1] - a[1])]
}

fn lerp_vec(a: &[f64], b: &[f64], w: f64) -> Vec<f64> {
    a.iter().zip(b).map(|(x, y)| x + w * (y - x)).collect()
}

fn tuple(p: Point) -> (f64, f64) {
    (p[0], p[1])
}

fn trim_float(v: f64) -> String {
    let s = format!("{v:.3}");
    s.trim_end_matches('0').trim_end_matches('.').to_string()
}

type View = ((f64, f64), (f64, f64));

/// The part of segment `a → b` inside the view (Liang–Barsky), if any.
fn clip_segment(a: Point, b: Point, ((x0, x1), (y0, y1)): View) -> Option<(Point, Point)> {
    let d = [b[0] - a[0], b[1] - a[1]];
    let (mut t0, mut t1) = (0.0f64, 1.0f64);
    for (p, q) in [
        (-d[0], a[0] - x0),
        (d[0], x1 - a[0]),
        (-d[1], a[1] - y0),
        (d[1], y1 - a[1]),
    ] {
        if p == 0.0 {
            if q < 0.0 {
                return None;
            }
        } else {
            let r = q / p;
            if p < 0.0 {
                t0 = t0.max(r);
            } else {
                t1 = t1.min(r);
            }
        }
    }
    (t0 <= t1).then(|| (lerp(a, b, t0), lerp(a, b, t1)))
}

/// A zigzag spring from `a` to `b`: straight leads of 15 % at each end, eight coils of
/// amplitude `amp` (m) across the middle.
fn spring_path(a: Point, b: Point, amp: f64) -> Vec<Point> {
    let d = [b[0] - a[0], b[1] - a[1]];
    let len = d[0].hypot(d[1]);
    if len < 1e-12 {
        return vec![a, b];
    }
    let n = [-d[1] / len, d[0] / len];
    let at = |s: f64, side: f64| {
        [
            a[0] + s * d[0] + side * amp * n[0],
            a[1] + s * d[1] + side * amp * n[1],
        ]
    };
    let mut pts = vec![a, at(0.15, 0.0)];
    let zigs = 16;
    for k in 0..zigs {
        let s = 0.15 + 0.7 * (k as f64 + 0.5) / zigs as f64;
        pts.push(at(s, if k % 2 == 0 { 1.0 } else { -1.0 }));
    }
    pts.push(at(0.85, 0.0));
    pts.push(b);
    pts
}

/// An arrow from `from` to `to` as segments: the shaft and a two-stroke head of about 10 px.
fn arrow(from: Point, to: Point, mpp: f64) -> Vec<(Point, Point)> {
    let d = [to[0] - from[0], to[1] - from[1]];
    let len = d[0].hypot(d[1]);
    if len < 2.0 * mpp {
        return Vec::new(); // shorter than two pixels: nothing to show
    }
    let u = [d[0] / len, d[1] / len];
    let h = (10.0 * mpp).min(0.5 * len);
    let wing = |s: f64| {
        [
            to[0] - h * u[0] + s * 0.5 * h * -u[1],
            to[1] - h * u[1] + s * 0.5 * h * u[0],
        ]
    };
    vec![(from, to), (to, wing(1.0)), (to, wing(-1.0))]
}

/// The wall's surface within the view and short hatches behind it (every 12 px).
fn wall_segments(w: &WallLine, view: View, mpp: f64) -> Vec<(Point, Point)> {
    let t = [-w.normal[1], w.normal[0]];
    let span = (view.0.1 - view.0.0).hypot(view.1.1 - view.1.0);
    let a = [w.point[0] - span * t[0], w.point[1] - span * t[1]];
    let b = [w.point[0] + span * t[0], w.point[1] + span * t[1]];
    let Some((a, b)) = clip_segment(a, b, view) else {
        return Vec::new();
    };
    let mut out = vec![(a, b)];
    let len = (b[0] - a[0]).hypot(b[1] - a[1]);
    let step = 12.0 * mpp;
    let depth = 10.0 * mpp;
    let mut s = 0.5 * step;
    while s < len {
        let p = lerp(a, b, s / len);
        // A hatch goes behind the surface (against the normal) and along it.
        let q = [
            p[0] - depth * w.normal[0] - 0.6 * depth * t[0],
            p[1] - depth * w.normal[1] - 0.6 * depth * t[1],
        ];
        if let Some(seg) = clip_segment(p, q, view) {
            out.push(seg);
        }
        s += step;
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A scene of two arms following `qm(t)`, `qs(t)` sampled every 10 ms over `duration`.
    fn scene(
        master: ArmGeometry,
        slave: ArmGeometry,
        qm: impl Fn(f64) -> Vec<f64>,
        qs: impl Fn(f64) -> Vec<f64>,
        duration: f64,
    ) -> Scene {
        let times: Vec<f64> = (0..=(duration * 100.0).round() as usize)
            .map(|k| k as f64 * 0.01)
            .collect();
        let track = |label: &str, geometry: ArmGeometry, q: &dyn Fn(f64) -> Vec<f64>| ArmTrack {
            label: label.into(),
            geometry,
            q: times.iter().map(|&t| q(t)).collect(),
            force: ForceTrack {
                label: "push".into(),
                values: times.iter().map(|&t| [10.0 * t.sin(), 5.0]).collect(),
            },
            extra_force: None,
            spring_anchor: Some([0.2, 0.3]),
            wall: None,
        };
        Scene {
            title: "test".into(),
            master: track("master", master, &qm),
            slave: track("slave", slave, &qs),
            times,
        }
    }

    /// The mean pixel of exactly `colour` inside panel `p`'s plotting area.
    fn centroid(rgb: &[u8], width: usize, p: &PanelLayout, colour: RGBColor) -> Option<(f64, f64)> {
        let (mut sx, mut sy, mut n) = (0.0, 0.0, 0usize);
        for y in p.y_px.0..p.y_px.1 {
            for x in p.x_px.0..p.x_px.1 {
                let i = 3 * (y as usize * width + x as usize);
                if rgb[i..i + 3] == [colour.0, colour.1, colour.2] {
                    sx += f64::from(x);
                    sy += f64::from(y);
                    n += 1;
                }
            }
        }
        (n > 0).then(|| (sx / n as f64, sy / n as f64))
    }

    /// Where the layout's documented linear map puts `(x, y)`.
    fn to_pixel(p: &PanelLayout, (x, y): (f64, f64)) -> (f64, f64) {
        (
            f64::from(p.x_px.0) + (x - p.x.0) / (p.x.1 - p.x.0) * f64::from(p.x_px.1 - p.x_px.0),
            f64::from(p.y_px.1) - (y - p.y.0) / (p.y.1 - p.y.0) * f64::from(p.y_px.1 - p.y_px.0),
        )
    }

    /// The drawn dot's centre against the expected pixel: the map rounds down (up to 1 px)
    /// and a filled circle's raster is symmetric to half a pixel, so 2 px.
    const PIXEL_TOLERANCE: f64 = 2.0;

    fn assert_tip_at(rgb: &[u8], a: &Animation, panel: usize, expected: (f64, f64)) {
        let p = &a.layout()[panel];
        let (px, py) = to_pixel(p, expected);
        let (cx, cy) = centroid(rgb, a.options().width as usize, p, colours::TIP)
            .unwrap_or_else(|| panic!("no end-effector dot in panel {panel}"));
        assert!(
            (cx - px).abs() <= PIXEL_TOLERANCE && (cy - py).abs() <= PIXEL_TOLERANCE,
            "panel {panel}: dot at ({cx:.1}, {cy:.1}), forward kinematics at ({px:.1}, {py:.1})"
        );
    }

    #[test]
    fn forward_kinematics_is_the_sum_of_link_vectors() {
        let g = ArmGeometry::new([0.1, -0.2], vec![0.5, 0.4, 0.3]).unwrap();
        let (q1, q2, q3) = (0.3_f64, -1.1_f64, 0.7_f64);
        let p = g.points(&[q1, q2, q3]);
        let elbow = [0.1 + 0.5 * q1.cos(), -0.2 + 0.5 * q1.sin()];
        let tip = [
            elbow[0] + 0.4 * (q1 + q2).cos() + 0.3 * (q1 + q2 + q3).cos(),
            elbow[1] + 0.4 * (q1 + q2).sin() + 0.3 * (q1 + q2 + q3).sin(),
        ];
        assert_eq!(p.len(), 4);
        // A few additions of O(1) terms: 1e-15.
        for (a, b) in [(p[1], elbow), (p[3], tip)] {
            assert!(
                (a[0] - b[0]).abs() < 1e-15 && (a[1] - b[1]).abs() < 1e-15,
                "{a:?} {b:?}"
            );
        }
    }

    #[test]
    fn the_tip_is_drawn_where_forward_kinematics_puts_it_two_links() {
        let d = std::f64::consts::PI / 180.0;
        let m = ArmGeometry::new([0.0, 0.0], vec![0.5, 0.5]).unwrap();
        let s = ArmGeometry::new([0.1, -0.05], vec![0.4, 0.6]).unwrap();
        let sc = scene(
            m,
            s,
            |_| vec![30.0 * d, 45.0 * d],
            |_| vec![-20.0 * d, 100.0 * d],
            0.5,
        );
        let a = Animation::new(&sc, AnimationOptions::default()).unwrap();
        let mut rgb = vec![0; a.frame_bytes()];
        a.render(3, &mut rgb).unwrap();
        let (c30, s30, c75, s75) = (
            (30.0 * d).cos(),
            (30.0 * d).sin(),
            (75.0 * d).cos(),
            (75.0 * d).sin(),
        );
        assert_tip_at(&rgb, &a, 0, (0.5 * c30 + 0.5 * c75, 0.5 * s30 + 0.5 * s75));
        let (cm20, sm20, c80, s80) = (
            (-20.0 * d).cos(),
            (-20.0 * d).sin(),
            (80.0 * d).cos(),
            (80.0 * d).sin(),
        );
        assert_tip_at(
            &rgb,
            &a,
            1,
            (0.1 + 0.4 * cm20 + 0.6 * c80, -0.05 + 0.4 * sm20 + 0.6 * s80),
        );
    }

    #[test]
    fn a_three_link_trajectory_renders_and_its_tip_follows_forward_kinematics() {
        let q = |t: f64| vec![0.3 + 0.5 * t.sin(), 0.8 * (2.0 * t).cos(), -0.6 + 0.4 * t];
        let geometry = || ArmGeometry::new([0.0, 0.0], vec![0.4, 0.3, 0.2]).unwrap();
        let sc = scene(geometry(), geometry(), q, move |t| q(t + 0.5), 2.0);
        let a = Animation::new(&sc, AnimationOptions::default()).unwrap();
        // 2 s at 25 fps, both ends: 51 frames, frame k at 0.04 k s (on the 10 ms samples).
        assert_eq!(a.frame_count(), 51);
        let mut rgb = vec![0; a.frame_bytes()];
        for k in [0, 30, 50] {
            a.render(k, &mut rgb).unwrap();
            let t = 0.04 * k as f64;
            for (panel, t) in [(0, t), (1, t + 0.5)] {
                let (q1, q2, q3) = (0.3 + 0.5 * t.sin(), 0.8 * (2.0 * t).cos(), -0.6 + 0.4 * t);
                let x = 0.4 * q1.cos() + 0.3 * (q1 + q2).cos() + 0.2 * (q1 + q2 + q3).cos();
                let y = 0.4 * q1.sin() + 0.3 * (q1 + q2).sin() + 0.2 * (q1 + q2 + q3).sin();
                assert_tip_at(&rgb, &a, panel, (x, y));
            }
        }
    }

    #[test]
    fn master_and_slave_may_have_different_link_counts() {
        // One link against five: the five-link arm's joint angles are (0.1 rad + 10°, 10°,
        // 10°, 10°, 10°), so link k points at 0.1 rad + 10° k and the tip is at
        // Σ 0.2 (cos, sin)(0.1 + 10° k), k = 1..5.
        let d = std::f64::consts::PI / 180.0;
        let one = ArmGeometry::new([0.0, 0.0], vec![0.8]).unwrap();
        let five = ArmGeometry::new([0.0, 0.0], vec![0.2; 5]).unwrap();
        let sc = scene(
            one,
            five,
            |t| vec![0.5 * t],
            |_| {
                let mut q = vec![10.0 * d; 5];
                q[0] = 0.1 + 10.0 * d;
                q
            },
            1.0,
        );
        let a = Animation::new(&sc, AnimationOptions::default()).unwrap();
        let mut rgb = vec![0; a.frame_bytes()];
        a.render(25, &mut rgb).unwrap(); // t = 1 s
        assert_tip_at(&rgb, &a, 0, (0.8 * 0.5f64.cos(), 0.8 * 0.5f64.sin()));
        let (x, y) = (1..=5).fold((0.0, 0.0), |(x, y), k| {
            let th = 0.1 + 10.0 * d * k as f64;
            (x + 0.2 * th.cos(), y + 0.2 * th.sin())
        });
        assert_tip_at(&rgb, &a, 1, (x, y));
    }

    #[test]
    fn both_panels_share_one_scale_equal_along_x_and_y() {
        let g = || ArmGeometry::new([0.0, 0.0], vec![0.5, 0.5]).unwrap();
        let sc = scene(g(), g(), |t| vec![t, 1.0], |_| vec![0.0, 1.5], 1.0);
        for (w, h) in [(800, 400), (641, 333)] {
            let o = AnimationOptions {
                width: w,
                height: h,
                ..AnimationOptions::default()
            };
            let a = Animation::new(&sc, o).unwrap();
            let [m, s] = a.layout();
            let along_y = |p: &PanelLayout| (p.y.1 - p.y.0) / f64::from(p.y_px.1 - p.y_px.0);
            let mpp = m.metres_per_pixel();
            // Ranges are built from one metres-per-pixel value: equal to rounding (1e-12).
            for v in [s.metres_per_pixel(), along_y(m), along_y(s)] {
                assert!((v - mpp).abs() <= 1e-12 * mpp, "{v} vs {mpp}");
            }
        }
    }

    #[test]
    fn frame_count_follows_fps_duration_and_speed() {
        let g = || ArmGeometry::new([0.0, 0.0], vec![0.5, 0.5]).unwrap();
        let sc = scene(g(), g(), |_| vec![0.1, 1.0], |_| vec![0.2, 1.0], 2.0);
        for (fps, speed, frames) in [(25.0, 1.0, 51), (10.0, 0.5, 41), (20.0, 4.0, 11)] {
            let o = AnimationOptions {
                fps,
                speed,
                ..AnimationOptions::default()
            };
            let a = Animation::new(&sc, o).unwrap();
            assert_eq!(a.frame_count(), frames, "fps {fps}, speed {speed}");
            assert!((a.frame_time(frames - 1) - 2.0).abs() < 1e-12);
        }
    }

    #[test]
    fn bad_options_are_rejected_by_name() {
        let d = AnimationOptions::default();
        let cases: [(AnimationOptions, &str); 8] = [
            (AnimationOptions { fps: 0.0, ..d }, "fps"),
            (AnimationOptions { fps: f64::NAN, ..d }, "fps"),
            (AnimationOptions { fps: 60.0, ..d }, "fps"),
            (AnimationOptions { speed: -1.0, ..d }, "speed"),
            (
                AnimationOptions {
                    speed: f64::INFINITY,
                    ..d
                },
                "speed",
            ),
            (
                AnimationOptions {
                    trail: f64::NAN,
                    ..d
                },
                "trail",
            ),
            (AnimationOptions { width: 10, ..d }, "animate-size"),
            (AnimationOptions { height: 5000, ..d }, "animate-size"),
        ];
        for (o, name) in cases {
            match o.validate() {
                Err(AnimationError::Option { option, .. }) => assert_eq!(option, name, "{o:?}"),
                other => panic!("{o:?}: {other:?}"),
            }
        }
        assert_eq!(d.validate(), Ok(()));
    }

    #[test]
    fn an_inconsistent_scene_is_rejected_naming_what() {
        let g = || ArmGeometry::new([0.0, 0.0], vec![0.5, 0.5]).unwrap();
        let mut sc = scene(g(), g(), |_| vec![0.1, 1.0], |_| vec![0.2, 1.0], 0.2);
        sc.slave.q[3] = vec![0.1, 0.2, 0.3];
        let e = Animation::new(&sc, AnimationOptions::default())
            .unwrap_err()
            .to_string();
        assert!(e.contains("slave") && e.contains("sample 3"), "{e}");
        sc.slave.q[3] = vec![0.1, f64::NAN];
        assert!(Animation::new(&sc, AnimationOptions::default()).is_err());
        let e = ArmGeometry::new([0.0, 0.0], vec![0.5, -1.0])
            .unwrap_err()
            .to_string();
        assert!(e.contains("link 2"), "{e}");
    }

    #[test]
    fn force_scales_are_round_and_keep_the_longest_arrow_near_its_target() {
        for (largest, target) in [(37.0, 0.2), (0.8, 0.15), (1234.0, 0.3)] {
            let s = ForceScale::for_largest(largest, target).unwrap();
            let drawn = largest * s.metres_per_newton();
            // The force's 1-2-5 rounding cancels (the length is scaled by it); the length's
            // 1-2-5 rounding to the nearest on a log scale is off by at most √10/2 ≈ 1.58.
            assert!(
                drawn > target / 1.6 && drawn < target * 1.6,
                "{s:?}: {drawn}"
            );
            assert!(s.newtons <= largest);
        }
        assert_eq!(
            ForceScale {
                newtons: 10.0,
                metres: 0.05
            }
            .legend(),
            "arrows: 10 N = 5 cm"
        );
        assert_eq!(ForceScale::for_largest(0.0, 0.2), None);
    }
}
