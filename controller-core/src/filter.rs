//! First-order low-pass filters on the measured accelerations and forces.
//!
//! Off by default, as in the paper. A sampled controller that feeds back accelerations and
//! forces measured one sample earlier forms a loop whose gain exceeds one for the paper's
//! parameters (docs/src/theory/sampled-stability.md); these filters break it. Two forms of the same
//! first-order low-pass with cutoff `ωc = 2π fc` ([`FilterForm`]):
//!
//! - **`zoh_state`**: the continuous filter `y' = ωc (u − y)`. The law reads the state `y`
//!   (no direct feedthrough); a sampled controller advances it exactly over each period with
//!   the input held, so the sample taken at `t_k` first reaches the law at `t_{k+1}`. It is
//!   the only form in continuous time, and it takes any step size.
//! - **`digital`**: `y_k = y_{k−1} + α (u_k − y_{k−1})` with `α = 1 − e^{−ωc h}` and `h` the
//!   controller period: what a real sampled controller runs. The law reads `y_k`, which
//!   includes the current sample with weight `α` (direct feedthrough `α`), one period less
//!   delay than `zoh_state`. It is a discrete-time system tied to its period.
//!
//! Both have the same pole `e^{−ωc h}` per period and unit DC gain.

use std::f64::consts::PI;

/// Which discrete form the first-order low-pass filters take (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum FilterForm {
    /// The continuous filter's state, advanced exactly over each step with the input held;
    /// the law reads the state (no feedthrough).
    #[default]
    ZohState,
    /// The digital low-pass that includes the current sample,
    /// `y_k = y_{k−1} + α (u_k − y_{k−1})`, `α = 1 − e^{−ωc h}`.
    Digital {
        /// The sample period `h` the filter runs at (s); every step must have this length.
        period: f64,
    },
}

/// Cutoff frequencies (Hz) and the form of the filters; a `None` cutoff leaves that signal
/// unfiltered.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct FilterCutoffs {
    /// Cutoff of the filters on `x''_m`, `x''_s`.
    pub acceleration_hz: Option<f64>,
    /// Cutoff of the filters on `f_h`, `f_e`.
    pub force_hz: Option<f64>,
    /// The form of both filters.
    pub form: FilterForm,
}

impl FilterCutoffs {
    /// Checks that every cutoff present is finite and positive, and so is a digital form's
    /// period, naming the bad value (`acceleration_hz`, `force_hz` or `period`).
    pub fn validate(&self) -> Result<(), (&'static str, f64)> {
        for (name, v) in [
            ("acceleration_hz", self.acceleration_hz),
            ("force_hz", self.force_hz),
        ] {
            if let Some(v) = v
                && !(v.is_finite() && v > 0.0)
            {
                return Err((name, v));
            }
        }
        if let FilterForm::Digital { period } = self.form
            && !(period.is_finite() && period > 0.0)
        {
            return Err(("period", period));
        }
        Ok(())
    }
}

/// `ωc = 2π fc` (rad/s).
pub fn angular(cutoff_hz: f64) -> f64 {
    2.0 * PI * cutoff_hz
}

/// The fraction `1 − exp(−ωc h)` by which the state moves toward a held input over `h`; also
/// the digital form's `α` for the period `h`.
pub fn zoh_blend(cutoff_hz: f64, h: f64) -> f64 {
    -(-angular(cutoff_hz) * h).exp_m1()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn zoh_blend_is_the_exact_step_response() {
        // y(h) = u (1 − e^{−ωh}) from y(0) = 0; at h = 1/ω the state reaches 1 − 1/e.
        let fc = 30.0;
        let h = 1.0 / angular(fc);
        assert!((zoh_blend(fc, h) - (1.0 - (-1.0f64).exp())).abs() < 1e-15);
        // Composition: two half steps equal one full step.
        let a = zoh_blend(fc, 1e-3);
        let b = zoh_blend(fc, 5e-4);
        assert!((a - (1.0 - (1.0 - b) * (1.0 - b))).abs() < 1e-15);
    }

    #[test]
    fn invalid_cutoff_is_named() {
        let f = FilterCutoffs {
            acceleration_hz: Some(20.0),
            force_hz: Some(-1.0),
            form: FilterForm::ZohState,
        };
        assert_eq!(f.validate(), Err(("force_hz", -1.0)));
        let f = FilterCutoffs {
            acceleration_hz: Some(20.0),
            force_hz: None,
            form: FilterForm::Digital { period: 0.0 },
        };
        assert_eq!(f.validate(), Err(("period", 0.0)));
    }
}
