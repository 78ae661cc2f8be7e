//! Robustness sweeps of the teleoperation loop.
//!
//! A sweep file (TOML) names a base scenario, fixed changes to it, and distributions over any
//! of its keys; every run is that scenario with one draw of the parameters. The same sweep file
//! and seed give the same runs whatever the number of threads or machines: each run's draw
//! depends only on `(seed, run index, parameter index)` ([`sample`]), each run is a pure
//! function of its scenario, and `runs.csv` is written in run order.
//!
//! - [`spec`]: the sweep file, its validation (errors name the key) and the runs' scenarios;
//! - [`sample`]: the counter-based random numbers and the distributions;
//! - [`outcome`]: one run simulated and classified (stable / diverged / singular), its metrics;
//! - [`row`]: one row of `runs.csv`, written from a run's result and verified when read back;
//! - [`journal`]: `runs.csv` and the append-only journal that makes a sweep resumable;
//! - [`execute`]: all pending runs on every core (rayon), with a progress callback;
//! - [`report`]: `summary.md` (failure rates, quantiles, theorem prediction) and [`figures`].
#![forbid(unsafe_code)]

pub mod execute;
pub mod figures;
pub mod journal;
pub mod outcome;
pub mod report;
pub mod row;
pub mod sample;
pub mod spec;

pub use execute::{SweepError, run_sweep};
pub use spec::Sweep;
