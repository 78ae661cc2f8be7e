//! Progress bars on stderr (indicatif hides them when stderr is not a terminal).

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};

/// A bar over simulated time, in milliseconds, for a run of `duration` seconds.
pub fn simulated_time(duration: f64, label: &str) -> ProgressBar {
    let bar = ProgressBar::with_draw_target(Some(millis(duration)), ProgressDrawTarget::stderr());
    bar.set_style(
        ProgressStyle::with_template(
            "{prefix:>14} [{bar:40.cyan/blue}] {pos:>6}/{len} ms simulated, {elapsed} (eta {eta})",
        )
        .expect("valid template")
        .progress_chars("=> "),
    );
    bar.set_prefix(label.to_string());
    bar
}

/// A bar over `n` runs.
pub fn runs(n: u64, label: &str) -> ProgressBar {
    let bar = ProgressBar::with_draw_target(Some(n), ProgressDrawTarget::stderr());
    bar.set_style(
        ProgressStyle::with_template(
            "{prefix:>14} [{bar:40.cyan/blue}] {pos}/{len} runs, {elapsed} (eta {eta}) {msg}",
        )
        .expect("valid template")
        .progress_chars("=> "),
    );
    bar.set_prefix(label.to_string());
    bar
}

/// A bar over `n` frames being drawn and encoded.
pub fn frames(n: u64, label: &str) -> ProgressBar {
    let bar = ProgressBar::with_draw_target(Some(n), ProgressDrawTarget::stderr());
    bar.set_style(
        ProgressStyle::with_template(
            "{prefix:>14} [{bar:40.cyan/blue}] {pos}/{len} frames, {elapsed} (eta {eta})",
        )
        .expect("valid template")
        .progress_chars("=> "),
    );
    bar.set_prefix(label.to_string());
    bar
}

/// Simulated seconds as whole milliseconds for the bar (negative or non-finite → 0).
pub fn millis(t: f64) -> u64 {
    if t.is_finite() && t > 0.0 {
        (t * 1e3).round() as u64
    } else {
        0
    }
}
