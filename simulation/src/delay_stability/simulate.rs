//! The critical delay in simulation: the networked sampled loop
//! ([`crate::network::run_networked`]) started at the operating point with a small disturbance,
//! the disturbance's growth or decay measured, the largest stable round trip bisected.
//!
//! A run starts with the arms at the operating point's joint angles (one joint of the slave
//! moved by a small angle: the disturbance), at rest, the exogenous forces held, each side's
//! controller at its operating state and the plant holding the operating commands (so the
//! first readings are the equilibrium's, not those of a zero command). Its speed — the
//! end effectors' displacement per period, `|Δx_m| + |Δx_s|` over `h` — is split into windows;
//! the disturbance grows at the rate fitted to the logarithm of the windows' peaks over the
//! second half of the run. A run that diverges (a signal beyond the divergence limit, an arm at
//! a singular pose) is unstable.

use super::OperatingPoint;
use crate::closed_loop::{LoopSettings, NominalModels, Sample, SimError, Trajectory};
use crate::network::{NetworkSpec, NetworkedController, run_networked};
use crate::plant::{Command, Commands, Plant};
use teleop_core::split::{MasterSide, SlaveSide};

/// How a run is judged.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Probe {
    /// Duration of each run (s): long enough for the slowest mode near the boundary to show.
    pub duration: f64,
    /// Windows the speed's peaks are taken over.
    pub windows: usize,
    /// The disturbance: the slave's first joint moved by this angle (rad).
    pub kick: f64,
}

impl Default for Probe {
    fn default() -> Self {
        Self {
            duration: 20.0,
            windows: 20,
            kick: 1e-6,
        }
    }
}

/// What a run showed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Growth {
    /// The disturbance's growth rate (1/s): negative when it decays.
    pub rate: f64,
    /// When the run diverged, if it did (s).
    pub diverged_at: Option<f64>,
    /// Peak speed in the second window and in the last one (m/s).
    pub peaks: (f64, f64),
}

impl Growth {
    /// Whether the disturbance decays.
    pub fn stable(&self) -> bool {
        self.diverged_at.is_none() && self.rate < 0.0
    }

    fn diverged(time: f64) -> Self {
        Self {
            rate: f64::INFINITY,
            diverged_at: Some(time),
            peaks: (f64::NAN, f64::NAN),
        }
    }
}

/// The end effectors' speed per recorded interval, `(|Δx_m| + |Δx_s|) / Δt`, at each
/// interval's end.
pub fn speeds<const N: usize>(samples: &[Sample<N>]) -> Vec<(f64, f64)> {
    samples
        .windows(2)
        .map(|w| {
            let dt = w[1].time - w[0].time;
            let d = (w[1].master.x - w[0].master.x).norm() + (w[1].slave.x - w[0].slave.x).norm();
            (w[1].time, d / dt)
        })
        .collect()
}

/// The peaks of `speeds` in `windows` equal windows, and the growth rate fitted (least
/// squares) to their logarithms over the second half. Peaks at the round-off floor
/// (`< 1e-13` m/s) mean the disturbance has died out: rate −∞.
pub fn envelope(speeds: &[(f64, f64)], windows: usize) -> (f64, Vec<(f64, f64)>) {
    let n = speeds.len() / windows.max(1);
    let peaks: Vec<(f64, f64)> = (0..windows)
        .filter(|_| n > 0)
        .map(|w| {
            let part = &speeds[w * n..(w + 1) * n];
            let t = 0.5 * (part[0].0 + part[n - 1].0);
            (t, part.iter().map(|p| p.1).fold(0.0, f64::max))
        })
        .collect();
    if peaks.iter().any(|p| p.1 < 1e-13) {
        return (f64::NEG_INFINITY, peaks);
    }
    let half = &peaks[peaks.len() / 2..];
    if half.len() < 2 {
        return (f64::NAN, peaks);
    }
    let k = half.len() as f64;
    let mt = half.iter().map(|p| p.0).sum::<f64>() / k;
    let ml = half.iter().map(|p| p.1.ln()).sum::<f64>() / k;
    let num: f64 = half.iter().map(|p| (p.0 - mt) * (p.1.ln() - ml)).sum();
    let den: f64 = half.iter().map(|p| (p.0 - mt).powi(2)).sum();
    (num / den, peaks)
}

/// A lossless link with a round trip of `d` periods of `h`: `⌈d/2⌉` to the slave, `⌊d/2⌋`
/// back (only the round trip matters for stability, [`super::spectrum`]).
pub fn round_trip(d: usize, h: f64) -> NetworkSpec {
    let to_slave = d.div_ceil(2);
    NetworkSpec::constant(to_slave as f64 * h, (d - to_slave) as f64 * h)
}

/// The growth of a run's disturbance, or its divergence.
pub fn growth<const N: usize>(
    run: Result<Trajectory<N>, SimError>,
    windows: usize,
) -> Result<Growth, SimError> {
    match run {
        Ok(t) => {
            let (rate, peaks) = envelope(&speeds(&t.samples), windows);
            let pick = |i: usize| peaks.get(i).map_or(f64::NAN, |p| p.1);
            Ok(Growth {
                rate,
                diverged_at: None,
                peaks: (pick(1), pick(peaks.len().saturating_sub(1))),
            })
        }
        Err(SimError::Diverged { time, .. }) | Err(SimError::Controller { time, .. }) => {
            Ok(Growth::diverged(time))
        }
        Err(SimError::Plant(crate::plant::PlantError::Arm { time, .. })) => {
            Ok(Growth::diverged(time))
        }
        Err(e) => Err(e),
    }
}

/// One run at the operating point `op` with a round trip of `d` periods on `plant` (built at
/// the operating point, [`super::plant_at`], with the disturbance applied): the plant is
/// given the operating commands before the start, the sides start at their operating states.
#[allow(clippy::too_many_arguments)]
pub fn probe_run<const N: usize, F, P>(
    plant: &mut P,
    sides: (&MasterSide<N, F::Arm>, &SlaveSide<N, F::Arm>),
    op: &OperatingPoint<N>,
    d: usize,
    settings: &LoopSettings,
    nominal: &NominalModels<N, F::Arm>,
    probe: &Probe,
) -> Result<Growth, SimError>
where
    F: crate::family::ArmFamily<N>,
    P: Plant<N> + ?Sized,
{
    let h = settings.controller_period;
    plant.set_commands(&Commands {
        master: Command::CartesianForce(op.master.command),
        slave: Command::CartesianForce(op.slave.command),
    });
    let mut c = NetworkedController::new(sides.0.clone(), sides.1.clone(), round_trip(d, h), h)?
        .starting_from(op.master.state, op.slave.state);
    let mut s = *settings;
    s.duration = probe.duration;
    s.output_interval = h;
    growth(
        run_networked::<N, F, _>(plant, &mut c, nominal, &s, &mut |_| {}),
        probe.windows,
    )
}

/// [`probe_run`] in the co-simulation master's exact coupling ([`crate::cosim::Coupling::Exact`]:
/// each side's acceleration–force loop solved at every period, the other side's messages
/// delayed by the channels) on two sites built at the operating point; `settings` give the
/// period and the actuation (their coupling, periods and recording are set here).
#[allow(clippy::too_many_arguments)]
pub fn probe_exact<const N: usize, F, Ms, Ss>(
    master: &mut Ms,
    slave: &mut Ss,
    sides: (&MasterSide<N, F::Arm>, &SlaveSide<N, F::Arm>),
    op: &OperatingPoint<N>,
    d: usize,
    settings: &crate::cosim::CosimSettings,
    nominal: &NominalModels<N, F::Arm>,
    probe: &Probe,
) -> Result<Growth, SimError>
where
    F: crate::family::ArmFamily<N>,
    Ms: crate::cosim::SiteComponent<N>,
    Ss: crate::cosim::SiteComponent<N>,
{
    use crate::cosim::{Components, CosimSettings, Coupling, run};
    let h = settings.period;
    let mut c = NetworkedController::new(sides.0.clone(), sides.1.clone(), round_trip(d, h), h)?
        .starting_from(op.master.state, op.slave.state);
    let s = CosimSettings {
        coupling: Coupling::Exact,
        periods: (probe.duration / h).round() as usize,
        record_every: 1,
        ..*settings
    };
    let components = Components {
        controller: &mut c,
        master,
        slave,
    };
    growth(
        run::<N, F, _, _, _>(components, nominal, &s, &mut |_| {}).map(|r| r.trajectory),
        probe.windows,
    )
}

/// The largest `d` for which `stable(d)` holds, for a `stable` that holds up to some `d` and
/// fails beyond, to within the relative `resolution` (the result `d` is stable, some delay
/// at most `max(1, resolution · d')` above it is not, `d'` that delay): `None` if it fails at
/// 0; `Some(max)` if it holds at `max`. Doubles from 1, then bisects.
pub fn largest_stable(
    mut stable: impl FnMut(usize) -> Result<bool, SimError>,
    max: usize,
    resolution: f64,
) -> Result<Option<usize>, SimError> {
    if !stable(0)? {
        return Ok(None);
    }
    climb(&mut stable, 0, 1, max, |d| 2 * d, resolution)
}

/// [`largest_stable`] started from a guess `guess` (a prediction): the bracket
/// `[0.9 guess, 1.1 guess]` is checked (stable at its lower end, unstable at its upper end;
/// widened by halving the lower end or by 1.25 steps of the upper end until it holds), then
/// bisected. Every delay it reports is decided by `stable`, the guess only saves runs; like
/// [`largest_stable`] it assumes `stable` holds up to some delay and fails beyond.
pub fn largest_stable_near(
    mut stable: impl FnMut(usize) -> Result<bool, SimError>,
    guess: usize,
    max: usize,
    resolution: f64,
) -> Result<Option<usize>, SimError> {
    if !stable(0)? {
        return Ok(None);
    }
    let mut lo = ((0.9 * guess as f64).floor() as usize).min(max);
    while lo > 0 && !stable(lo)? {
        lo /= 2;
    }
    let hi = ((1.1 * guess as f64).ceil() as usize).max(lo + 1);
    climb(
        &mut stable,
        lo,
        hi,
        max,
        |d| ((d as f64 * 1.25).ceil() as usize).max(d + 1),
        resolution,
    )
}

/// From `lo` (stable) raises `hi` by `grow` until it is unstable (`Some(max)` if stable at
/// `max`), then bisects.
fn climb(
    stable: &mut impl FnMut(usize) -> Result<bool, SimError>,
    mut lo: usize,
    mut hi: usize,
    max: usize,
    grow: impl Fn(usize) -> usize,
    resolution: f64,
) -> Result<Option<usize>, SimError> {
    loop {
        if hi >= max {
            if stable(max)? {
                return Ok(Some(max));
            }
            hi = max;
            break;
        }
        if !stable(hi)? {
            break;
        }
        lo = hi;
        hi = grow(hi);
    }
    bisect(stable, lo, hi, resolution).map(Some)
}

/// Bisects `[lo, hi]` (`lo` stable, `hi` not) to within `max(1, resolution · hi)`.
fn bisect(
    stable: &mut impl FnMut(usize) -> Result<bool, SimError>,
    mut lo: usize,
    mut hi: usize,
    resolution: f64,
) -> Result<usize, SimError> {
    while (hi - lo) as f64 > (resolution * hi as f64).max(1.0) {
        let mid = lo + (hi - lo) / 2;
        if stable(mid)? {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    Ok(lo)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_envelope_rate_is_the_exponential_rate() {
        // Speed e^{σt} |sin(ωt)| sampled at 1 kHz: the peaks of 1 s windows grow at σ (the
        // peak in a window of many periods is within (ω h)² / 8 of the envelope's value at
        // its time, a bias the fit's slope does not see).
        for sigma in [-0.7, 0.05, 0.3] {
            let s: Vec<(f64, f64)> = (0..20_000)
                .map(|k| {
                    let t = k as f64 * 1e-3;
                    (t, (sigma * t).exp() * (25.0 * t).sin().abs())
                })
                .collect();
            let (rate, peaks) = envelope(&s, 20);
            assert_eq!(peaks.len(), 20);
            // Each window's peak sits at its end for growth and its start for decay: the
            // fitted slope is σ to the spread of those positions within one 40 ms period.
            assert!((rate - sigma).abs() < 0.01, "σ {sigma}: {rate}");
        }
        // A disturbance that dies out to round-off.
        let s: Vec<(f64, f64)> = (0..2000)
            .map(|k| (k as f64, if k < 1000 { 1.0 } else { 0.0 }))
            .collect();
        assert_eq!(envelope(&s, 10).0, f64::NEG_INFINITY);
    }

    #[test]
    fn the_largest_stable_delay_is_found_by_doubling_and_bisection() {
        for limit in [0usize, 1, 2, 5, 37, 64, 100, 999] {
            let mut calls = 0;
            let got = largest_stable(
                |d| {
                    calls += 1;
                    Ok(d <= limit)
                },
                1000,
                0.0,
            )
            .unwrap();
            assert_eq!(got, Some(limit));
            // log2 doublings and as many halvings, plus the zero check.
            assert!(calls <= 2 * 11 + 1, "{limit}: {calls} calls");
            // To 5 %: the bisection stops with lo ≤ limit < hi, hi − lo ≤ max(1, 0.05 hi),
            // so hi ≤ lo / 0.95 and the first unstable delay is within 0.05 lo / 0.95 (or 1).
            let got = largest_stable(|d| Ok(d <= limit), 1000, 0.05)
                .unwrap()
                .unwrap();
            let gap = (limit + 1 - got) as f64;
            assert!(
                got <= limit && gap <= (0.05 * got as f64 / 0.95).max(1.0),
                "{limit}: {got}"
            );
        }
        assert_eq!(largest_stable(|_| Ok(false), 10, 0.0).unwrap(), None);
        // From a guess: exact for guesses far off on either side, in fewer runs when close.
        for (limit, guess) in [(37usize, 40usize), (37, 5), (37, 300), (0, 10), (999, 900)] {
            let mut calls = 0;
            let got = largest_stable_near(
                |d| {
                    calls += 1;
                    Ok(d <= limit)
                },
                guess,
                1000,
                0.0,
            )
            .unwrap();
            assert_eq!(got, Some(limit), "guess {guess}");
            if guess == 40 {
                // 0, 36, 44, then [37, 44] halved three times.
                assert!(calls <= 6, "{calls} calls");
            }
        }
        assert_eq!(
            largest_stable_near(|_| Ok(true), 5, 10, 0.0).unwrap(),
            Some(10)
        );
        assert_eq!(largest_stable(|_| Ok(true), 10, 0.0).unwrap(), Some(10));
        // The round trip is split ⌈d/2⌉, ⌊d/2⌋.
        let s = round_trip(5, 1e-3);
        assert_eq!((s.to_slave.delay, s.to_master.delay), (3e-3, 2e-3));
    }
}
