//! Run summaries: tracking and observer error statistics, the measured exponential decay
//! rate of the position error, the theorem report and the run's identity (`summary.json`).
//!
//! Every statistic is computed over the recorded samples of a [`Trajectory`] (uniform output
//! grid), so it describes the CSV the run wrote:
//!
//! - **final**: the value at the last sample;
//! - **RMS**: `sqrt(Σ vₖ² / n)` over all `n` samples (a discrete mean; on a uniform grid it is
//!   the time-RMS up to the end-point weighting, a relative difference of order `1/n`);
//! - **post-settling max**: `max |vₖ|` over samples with `tₖ ≥ settle_time`
//!   (`[summary] settle_time` of the scenario); `None` when the run ends before that time.
//!
//! ## The measured decay rate
//!
//! Theorem 2 with Remark 4 guarantees `‖e(t)‖ ≤ c e^{−(κ2/κ1) t}` for the stacked error
//! (position, velocity, observer errors). The rate that a run actually shows is measured from the
//! position error norm `‖Δx(t)‖ = ‖xm − xs‖` (the same quantity the paper plots) by a
//! least-squares fit of a straight line to `ln ‖Δx(tₖ)‖` against `tₖ`:
//!
//! ```text
//! slope = Σ (tₖ − t̄)(yₖ − ȳ) / Σ (tₖ − t̄)²,   yₖ = ln ‖Δx(tₖ)‖,   rate = −slope
//! ```
//!
//! The window runs from the first sample to the first sample where `‖Δx‖` falls below
//! `max(`[`DECAY_THRESHOLD`]` × ‖Δx(t₀)‖, `[`FLOOR_FACTOR`]` × floor)` (included), or to the run's
//! end if it never does. The floor is the largest `‖Δx‖` after the settle time: past that point
//! the error sits at the level set by the residual (slowly varying) disturbance, not on the
//! exponential transient, and including it would flatten the fit. The window, the number of samples and the
//! fit's `R²` are reported with the rate, so a poor exponential fit is visible. This is a
//! measurement of the whole transient (oscillation included), not a bound: it is meaningful to
//! compare it with `κ2/κ1` only as "measured ≥ bound".

use crate::closed_loop::{Sample, Trajectory};
use crate::family::ArmFamily;
use crate::scenario::{ControllerKind, ModeName, PlantKind, Scenario};
use serde::Serialize;
use teleop_core::TheoremReport;
use teleop_core::Vector;

/// The decay window ends when `‖Δx‖` falls below this fraction of its initial value.
pub const DECAY_THRESHOLD: f64 = 1e-3;

/// …or below this multiple of the post-settling floor of `‖Δx‖`, whichever is larger.
pub const FLOOR_FACTOR: f64 = 2.0;

/// Why a summary cannot be computed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SummaryError {
    /// The trajectory has no samples.
    #[error("the trajectory has no samples")]
    Empty,
    /// A recorded value is not finite (a run never records one; a hand-made trajectory might).
    #[error("{signal} is not finite at t = {time} s")]
    NonFinite {
        /// Which signal (e.g. `error.dx[1]`).
        signal: String,
        /// Sample time (s).
        time: f64,
    },
}

/// Statistics of one scalar signal.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct AxisStats {
    /// Value at the last sample.
    #[serde(rename = "final")]
    pub final_value: f64,
    /// Root mean square over every sample.
    pub rms: f64,
    /// `max |v|` over samples at or after the settle time; `None` if the run ends before it.
    pub max_abs_after_settle: Option<f64>,
}

/// Statistics of a task-space signal, axis 1 (x), axis 2 (y) and, for three links, axis 3
/// (φ; absent from the JSON of a two-link run).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SignalStats {
    /// Axis 1.
    pub axis1: AxisStats,
    /// Axis 2.
    pub axis2: AxisStats,
    /// Axis 3 (`φ` of a three-link task space).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub axis3: Option<AxisStats>,
}

impl SignalStats {
    /// Statistics of `signal(sample)` over `samples`; `name` (e.g. `error.dx`) names a
    /// non-finite value in the error.
    pub fn of<const N: usize>(
        samples: &[Sample<N>],
        settle_time: f64,
        name: &str,
        signal: impl Fn(&Sample<N>) -> Vector<N>,
    ) -> Result<Self, SummaryError> {
        let last = samples.last().ok_or(SummaryError::Empty)?;
        let mut sum_sq = [0.0; N];
        let mut max_after: [Option<f64>; N] = [None; N];
        // Output times are multiples of the output interval computed in floating point;
        // a relative slack of 1e-9 keeps the sample *at* the settle time in the window.
        let settle = settle_time - 1e-9 * settle_time.abs().max(1.0);
        for s in samples {
            let v = signal(s);
            for i in 0..N {
                if !v[i].is_finite() {
                    return Err(SummaryError::NonFinite {
                        signal: format!("{name}[{}]", i + 1),
                        time: s.time,
                    });
                }
                sum_sq[i] += v[i] * v[i];
                if s.time >= settle {
                    let m = max_after[i].get_or_insert(0.0);
                    *m = m.max(v[i].abs());
                }
            }
        }
        let n = samples.len() as f64;
        let fin = signal(last);
        let axis = |i: usize| AxisStats {
            final_value: fin[i],
            rms: (sum_sq[i] / n).sqrt(),
            max_abs_after_settle: max_after[i],
        };
        Ok(Self {
            axis1: axis(0),
            axis2: axis(1),
            axis3: (N > 2).then(|| axis(2)),
        })
    }

    /// Axis `i` (0, 1, or 2 when there is a third).
    ///
    /// # Panics
    /// If there is no axis `i`.
    pub fn axis(&self, i: usize) -> &AxisStats {
        match (i, &self.axis3) {
            (0, _) => &self.axis1,
            (1, _) => &self.axis2,
            (2, Some(a)) => a,
            _ => panic!("axis index {i} out of range"),
        }
    }
}

/// The measured exponential decay rate of `‖Δx‖` (see the module docs for the method).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct DecayFit {
    /// `−slope` of the least-squares line through `ln ‖Δx‖` (1/s).
    pub rate: f64,
    /// First time of the fit window (s): the first sample.
    pub window_start: f64,
    /// Last time of the fit window (s).
    pub window_end: f64,
    /// Whether `‖Δx‖` fell below `threshold × ‖Δx(t₀)‖` (else the window ends with the run).
    pub reached_threshold: bool,
    /// The threshold as a fraction of `‖Δx(t₀)‖` (from [`DECAY_THRESHOLD`] or the floor).
    pub threshold: f64,
    /// `‖Δx‖` at the window start (m).
    pub initial_norm: f64,
    /// `‖Δx‖` at the window end (m).
    pub end_norm: f64,
    /// Samples in the window.
    pub samples: usize,
    /// Coefficient of determination of the line fit (1 = exactly exponential).
    pub r_squared: f64,
}

impl DecayFit {
    /// Fits the decay of `norms` (positive at the start) sampled at `times`.
    ///
    /// Returns `None` when there are fewer than two samples in the window, when the initial
    /// norm is zero (nothing to decay) or when a value in the window is not finite.
    pub fn fit(times: &[f64], norms: &[f64], floor: f64) -> Option<Self> {
        let n0 = *norms.first()?;
        if !(n0.is_finite() && n0 > 0.0) || times.len() != norms.len() {
            return None;
        }
        let limit = (DECAY_THRESHOLD * n0).max(FLOOR_FACTOR * floor);
        let below = norms.iter().position(|&n| n < limit);
        let end = below.unwrap_or(norms.len() - 1);
        if end < 1 {
            return None;
        }
        let (t, v) = (&times[..=end], &norms[..=end]);
        // Every norm in the window before `end` is ≥ limit > 0; the one at `end` is < limit but
        // could be exactly zero, whose logarithm does not exist.
        if v.iter().any(|&x| !(x.is_finite() && x > 0.0)) || t.iter().any(|x| !x.is_finite()) {
            return None;
        }
        let m = t.len() as f64;
        let y: Vec<f64> = v.iter().map(|x| x.ln()).collect();
        let t_mean = t.iter().sum::<f64>() / m;
        let y_mean = y.iter().sum::<f64>() / m;
        let (mut stt, mut sty, mut syy) = (0.0, 0.0, 0.0);
        for (ti, yi) in t.iter().zip(&y) {
            let (dt, dy) = (ti - t_mean, yi - y_mean);
            stt += dt * dt;
            sty += dt * dy;
            syy += dy * dy;
        }
        if stt <= 0.0 {
            return None;
        }
        let slope = sty / stt;
        let ss_res = (syy - slope * sty).max(0.0);
        // A constant ln‖Δx‖ is fitted exactly by a flat line.
        let r_squared = if syy > 0.0 { 1.0 - ss_res / syy } else { 1.0 };
        Some(Self {
            rate: -slope,
            window_start: t[0],
            window_end: t[end],
            reached_threshold: below.is_some(),
            threshold: limit / n0,
            initial_norm: n0,
            end_norm: v[end],
            samples: end + 1,
            r_squared,
        })
    }
}

/// Everything `summary.json` holds about one run.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Summary<const N: usize> {
    /// Scenario name.
    pub scenario: String,
    /// Continuous or sampled.
    pub mode: ModeName,
    /// Plant that ran.
    pub plant: PlantKind,
    /// Controller implementation that ran.
    pub controller: ControllerKind,
    /// Whether the disturbance observers were on.
    pub observer: bool,
    /// Scenario end time (s).
    pub duration: f64,
    /// Time of the last recorded sample (s).
    pub end_time: f64,
    /// Number of recorded samples.
    pub samples: usize,
    /// Wall-clock time of the run (s).
    pub wall_time_s: f64,
    /// Post-settling statistics start here (s).
    pub settle_time: f64,
    /// Position error `Δx = xm − xs` (m), CSV `error.dx`.
    pub position_error: SignalStats,
    /// Force error `Δf = fh − fe` (N), CSV `error.df`.
    pub force_error: SignalStats,
    /// Master observer error `d − d̂` (N).
    pub observer_error_master: SignalStats,
    /// Slave observer error `d − d̂` (N).
    pub observer_error_slave: SignalStats,
    /// Remark 4's minimum exponential rate `κ2/κ1` (1/s), if it exists.
    pub rate_bound: Option<f64>,
    /// Measured decay rate of `‖Δx‖`; `None` if it cannot be fitted (see [`DecayFit::fit`]).
    pub decay: Option<DecayFit>,
    /// Theorems 1 and 2 for the scenario's gains.
    pub theorem: TheoremReport<N>,
}

/// What a summary records about the run besides its trajectory.
#[derive(Debug, Clone, PartialEq)]
pub struct RunIdentity {
    /// Scenario name.
    pub scenario: String,
    /// Continuous or sampled.
    pub mode: ModeName,
    /// Plant that ran.
    pub plant: PlantKind,
    /// Controller implementation that ran.
    pub controller: ControllerKind,
    /// Whether the disturbance observers were on.
    pub observer: bool,
    /// Scenario end time (s).
    pub duration: f64,
    /// `[summary] settle_time` (s).
    pub settle_time: f64,
}

impl RunIdentity {
    /// The identity of a run of `s`.
    pub fn of<const N: usize, F: ArmFamily<N>>(s: &Scenario<N, F>) -> Self {
        let sim = &s.file.simulation;
        Self {
            scenario: s.file.name.clone(),
            mode: sim.mode,
            plant: sim.plant,
            controller: sim.controller,
            observer: s.controller.switches.observer,
            duration: s.settings.duration,
            settle_time: s.file.summary.settle_time,
        }
    }
}

impl<const N: usize> Summary<N> {
    /// Summarises a finished run of `scenario`; `report` is the controller's
    /// [`TheoremReport`] and `wall_time_s` the run's wall-clock time.
    pub fn new<F: ArmFamily<N>>(
        traj: &Trajectory<N>,
        scenario: &Scenario<N, F>,
        report: &TheoremReport<N>,
        wall_time_s: f64,
    ) -> Result<Self, SummaryError> {
        Summary::from_run(traj, &RunIdentity::of(scenario), report, wall_time_s)
    }

    /// Summarises a finished run of `N` joints per arm with its identity `id`.
    pub fn from_run(
        traj: &Trajectory<N>,
        id: &RunIdentity,
        report: &TheoremReport<N>,
        wall_time_s: f64,
    ) -> Result<Self, SummaryError> {
        let s = &traj.samples;
        let last = s.last().ok_or(SummaryError::Empty)?;
        let settle = id.settle_time;
        let stats = |name, f: fn(&Sample<N>) -> Vector<N>| SignalStats::of(s, settle, name, f);
        let times: Vec<f64> = s.iter().map(|x| x.time).collect();
        let norms: Vec<f64> = s.iter().map(|x| x.dx.norm()).collect();
        let floor = times
            .iter()
            .zip(&norms)
            .filter(|(t, _)| **t >= settle)
            .map(|(_, n)| *n)
            .fold(0.0, f64::max);
        Ok(Self {
            scenario: id.scenario.clone(),
            mode: id.mode,
            plant: id.plant,
            controller: id.controller,
            observer: id.observer,
            duration: id.duration,
            end_time: last.time,
            samples: s.len(),
            wall_time_s,
            settle_time: settle,
            position_error: stats("error.dx", |x| x.dx)?,
            force_error: stats("error.df", |x| x.df)?,
            observer_error_master: stats("master.d-dHat", |x| x.master.d - x.master.dhat)?,
            observer_error_slave: stats("slave.d-dHat", |x| x.slave.d - x.slave.dhat)?,
            rate_bound: report.rate_bound,
            decay: DecayFit::fit(&times, &norms, floor),
            theorem: *report,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::closed_loop::SideSample;
    use crate::family::TwoLink;
    use crate::plant::ContactReport;
    use nalgebra::Vector2;

    fn side() -> SideSample<2> {
        SideSample {
            q: Vector2::zeros(),
            x: Vector2::zeros(),
            force: Vector2::zeros(),
            f: Vector2::zeros(),
            d: Vector2::zeros(),
            dhat: Vector2::zeros(),
        }
    }

    fn sample(time: f64) -> Sample<2> {
        Sample {
            time,
            master: side(),
            slave: side(),
            dx: Vector2::zeros(),
            dxd: Vector2::zeros(),
            df: Vector2::zeros(),
            contact: ContactReport::default(),
        }
    }

    /// `n + 1` samples on `[0, t_end]`, filled by `fill`.
    fn trajectory(n: usize, t_end: f64, fill: impl Fn(&mut Sample<2>)) -> Trajectory<2> {
        Trajectory {
            samples: (0..=n)
                .map(|k| {
                    let mut s = sample(t_end * k as f64 / n as f64);
                    fill(&mut s);
                    s
                })
                .collect(),
        }
    }

    #[test]
    fn sine_rms_is_amplitude_over_root_two() {
        let (a, f, n, t_end) = (0.3, 2.0, 10_000, 5.0); // 10 whole periods
        let traj = trajectory(n, t_end, |s| {
            s.df = Vector2::new(a * (2.0 * std::f64::consts::PI * f * s.time).sin(), 0.0);
        });
        let st = SignalStats::of(&traj.samples, 0.0, "df", |x| x.df).unwrap();
        // Σ_{k<n} sin²(2π·10k/n) = n/2 exactly (n > 20); the end point adds sin(20π)² = 0 to
        // the sum and 1 to the count: RMS = A √(n / (2(n+1))). Only rounding differs.
        let exact = a * (n as f64 / (2.0 * (n as f64 + 1.0))).sqrt();
        assert!((st.axis1.rms - exact).abs() < 1e-12, "{}", st.axis1.rms);
        // …which is A/√2 to a relative 1/(2n) = 5e-5.
        assert!((st.axis1.rms / (a / 2f64.sqrt()) - 1.0).abs() < 6e-5);
        assert_eq!(st.axis2.rms, 0.0);
        // The maximum of A sin over samples includes t = 1/(4f) = 0.125 s = sample 250 exactly.
        assert!((st.axis1.max_abs_after_settle.unwrap() - a).abs() < 1e-12);
    }

    #[test]
    fn final_and_post_settling_maximum_of_a_decaying_signal() {
        // v(t) = 2 e^{−t}: the largest |v| after ts = 3 s is at the first sample t = 3 s.
        let traj = trajectory(1000, 10.0, |s| {
            s.dx = Vector2::new(0.0, -2.0 * (-s.time).exp());
        });
        let st = SignalStats::of(&traj.samples, 3.0, "dx", |x| x.dx).unwrap();
        // Sample 300 is at 10·300/1000 = 3.0 s, possibly a rounding below 3 s: the slack keeps it.
        assert!((st.axis2.max_abs_after_settle.unwrap() - 2.0 * (-3.0f64).exp()).abs() < 1e-14);
        assert!((st.axis2.final_value + 2.0 * (-10.0f64).exp()).abs() < 1e-18);
        // Settling after the end: no post-settling samples, reported as None (never NaN).
        let st = SignalStats::of(&traj.samples, 11.0, "dx", |x| x.dx).unwrap();
        assert_eq!(st.axis1.max_abs_after_settle, None);
    }

    #[test]
    fn non_finite_values_are_named() {
        let mut traj = trajectory(10, 1.0, |_| {});
        traj.samples[4].df[1] = f64::NAN;
        let e = SignalStats::of(&traj.samples, 0.0, "error.df", |x| x.df).unwrap_err();
        assert_eq!(
            e,
            SummaryError::NonFinite {
                signal: "error.df[2]".into(),
                time: traj.samples[4].time
            }
        );
        assert_eq!(
            SignalStats::of(&[], 0.0, "x", |x: &Sample<2>| x.dx),
            Err(SummaryError::Empty)
        );
    }

    #[test]
    fn exponential_decay_gives_its_rate_and_window() {
        // Δx = A e^{−λt} (cos θ, sin θ): ‖Δx‖ = A e^{−λt} falls below 1e-3 A at
        // t* = ln(1000)/λ = 3.4539 s; the window ends at the first grid point past t*.
        let (a, lambda, theta) = (0.2, 2.0, 0.7f64);
        let dt = 1e-3;
        let traj = trajectory(10_000, 10.0, |s| {
            s.dx = Vector2::new(theta.cos(), theta.sin()) * a * (-lambda * s.time).exp();
        });
        let times: Vec<f64> = traj.samples.iter().map(|s| s.time).collect();
        let norms: Vec<f64> = traj.samples.iter().map(|s| s.dx.norm()).collect();
        let fit = DecayFit::fit(&times, &norms, 0.0).unwrap();
        // ln‖Δx‖ is exactly linear: only rounding in ln and the sums (~1e-12 relative).
        assert!((fit.rate - lambda).abs() < 1e-9, "{}", fit.rate);
        assert!(fit.r_squared > 1.0 - 1e-12);
        let t_star = 1000f64.ln() / lambda;
        assert!(fit.reached_threshold);
        assert!(fit.window_end >= t_star && fit.window_end < t_star + dt + 1e-12);
        assert_eq!(fit.samples, (fit.window_end / dt).round() as usize + 1);
        assert_eq!(fit.window_start, 0.0);
        assert!((fit.initial_norm - a).abs() < 1e-15);
    }

    #[test]
    fn slow_decay_uses_the_whole_run() {
        // λ = 0.3 over 10 s: e^{−3} = 0.05 never reaches 1e-3, so the window is the whole run.
        let traj = trajectory(1000, 10.0, |s| {
            s.dx = Vector2::new(0.5 * (-0.3 * s.time).exp(), 0.0)
        });
        let times: Vec<f64> = traj.samples.iter().map(|s| s.time).collect();
        let norms: Vec<f64> = traj.samples.iter().map(|s| s.dx.norm()).collect();
        let fit = DecayFit::fit(&times, &norms, 0.0).unwrap();
        assert!(!fit.reached_threshold);
        assert_eq!(fit.window_end, 10.0);
        assert_eq!(fit.samples, 1001);
        assert!((fit.rate - 0.3).abs() < 1e-9);
        // Nothing to decay from: no fit.
        assert_eq!(DecayFit::fit(&[0.0, 1.0], &[0.0, 0.0], 0.0), None);
        // A decay e^{−2t} onto a floor of 1e-2: with the floor the window stops at ‖Δx‖ < 2e-2
        // (t = ln(50)/2 ≈ 1.96 s) and the rate is exactly 2.
        let times: Vec<f64> = (0..=1000).map(|k| k as f64 * 0.01).collect();
        let norms: Vec<f64> = times.iter().map(|t| (-2.0 * t).exp().max(1e-2)).collect();
        let fit = DecayFit::fit(&times, &norms, 1e-2).unwrap();
        assert!((fit.rate - 2.0).abs() < 1e-9, "{}", fit.rate);
        assert!((fit.window_end - 1.96).abs() < 0.011, "{}", fit.window_end);
    }

    #[test]
    fn oscillating_decay_is_fitted_with_a_lower_r_squared() {
        // ‖Δx‖ = e^{−t}(1.5 + sin 4t)/1.5: the envelope decays at 1/s; the log-periodic ripple
        // biases the slope and lowers R². The window ends where the ripple's trough first takes
        // ‖Δx‖ below 1e-3. numpy's least squares on the same samples (`np.linalg.lstsq` of
        // ln‖Δx‖ against [t, 1] over samples 0..=5844) gives the window end 5.844 s, the rate
        // 1.0284460880981583 and R² 0.911841261800521; the two sums differ only in rounding
        // order (≈ 1e-13 relative over 5845 terms).
        let traj = trajectory(10_000, 10.0, |s| {
            let n = (-s.time).exp() * (1.5 + (4.0 * s.time).sin()) / 1.5;
            s.dx = Vector2::new(0.0, n);
        });
        let times: Vec<f64> = traj.samples.iter().map(|s| s.time).collect();
        let norms: Vec<f64> = traj.samples.iter().map(|s| s.dx.norm()).collect();
        let fit = DecayFit::fit(&times, &norms, 0.0).unwrap();
        assert_eq!(fit.samples, 5845);
        assert!((fit.window_end - 5.844).abs() < 1e-12, "{}", fit.window_end);
        assert!(
            (fit.rate - 1.028_446_088_098_158_3).abs() < 1e-10,
            "{}",
            fit.rate
        );
        assert!(
            (fit.r_squared - 0.911_841_261_800_521).abs() < 1e-10,
            "{}",
            fit.r_squared
        );
    }

    #[test]
    fn summary_of_the_paper_scenario_with_known_signals() {
        let scenario = Scenario::<2, TwoLink>::parse(include_str!("../../scenarios/paper.toml"))
            .expect("paper.toml");
        let report = TheoremReport::new(&scenario.controller.gains);
        // Observer error d − d̂ = (1, −2) e^{−20 t} (Lm = 20 I), Δf = (0.1, 0.0) constant.
        let traj = trajectory(1000, 10.0, |s| {
            let e = (-20.0 * s.time).exp();
            s.master.d = Vector2::new(1.0, -2.0) * e;
            s.df = Vector2::new(0.1, 0.0);
            s.dx = Vector2::new(0.3, 0.4) * (-0.5 * s.time).exp();
        });
        let sum = Summary::new(&traj, &scenario, &report, 0.25).unwrap();
        assert_eq!(sum.scenario, "paper");
        assert_eq!(sum.samples, 1001);
        assert_eq!(sum.settle_time, 5.0);
        assert!(sum.observer);
        // κ2/κ1 = min(10 − 1, 1·20, 20, 20) / max(1, 20 + 1·10) = 9/30
        // (docs/src/paper/departures.md, item 3).
        assert!((sum.rate_bound.unwrap() - 0.3).abs() < 1e-12);
        let m = sum.observer_error_master;
        // After 5 s, 2 e^{−100} ≈ 7e-44: the post-settling maximum is that at t = 5 s.
        assert!((m.axis2.max_abs_after_settle.unwrap() - 2.0 * (-100f64).exp()).abs() < 1e-55);
        // RMS of e^{−20t} on a 0.01 s grid: Σ e^{−0.4k} = 1/(1 − e^{−0.4}) (geometric series,
        // the tail beyond 1000 terms is e^{−400}).
        let rms = (1.0 / (1.0 - (-0.4f64).exp()) / 1001.0).sqrt();
        assert!((m.axis1.rms - rms).abs() < 1e-14, "{}", m.axis1.rms);
        assert!((sum.force_error.axis1.rms - 0.1).abs() < 1e-15);
        let fit = sum.decay.unwrap();
        assert!((fit.rate - 0.5).abs() < 1e-9);
        assert!((fit.initial_norm - 0.5).abs() < 1e-15);
        let json = serde_json::to_value(&sum).unwrap();
        assert_eq!(json["mode"], "continuous");
        assert_eq!(json["plant"], "analytic");
        assert_eq!(json["theorem"]["all_hold"], true);
        assert_eq!(
            json["position_error"]["axis1"]["final"],
            sum.position_error.axis1.final_value
        );
    }
}
