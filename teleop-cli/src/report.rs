//! Text tables: the summary of one run and the paper's with/without-observer comparison.

use std::fmt::Write;
use teleop_sim::summary::{AxisStats, SignalStats, Summary};

/// A number in scientific notation with 3 significant decimals.
pub fn sci(v: f64) -> String {
    format!("{v:.3e}")
}

/// An optional number, `n/a` when absent.
pub fn opt(v: Option<f64>) -> String {
    v.map_or_else(|| "n/a".to_string(), sci)
}

fn row(out: &mut String, label: &str, a: String, b: String) {
    let _ = writeln!(out, "  {label:<40} {a:>12} {b:>12}");
}

/// A row of three axes (three-link task space).
fn row3(out: &mut String, label: &str, a: String, b: String, c: String) {
    let _ = writeln!(out, "  {label:<40} {a:>12} {b:>12} {c:>12}");
}

fn signal_rows(out: &mut String, name: &str, unit: &str, s: &SignalStats) {
    let (a, b): (&AxisStats, &AxisStats) = (&s.axis1, &s.axis2);
    if let Some(c) = &s.axis3 {
        let rot = if unit == "m" { "rad" } else { "N·m" };
        let label = |what: &str| format!("{name} {what} ({unit}; {rot})");
        row3(
            out,
            &label("max |.| after settle"),
            opt(a.max_abs_after_settle),
            opt(b.max_abs_after_settle),
            opt(c.max_abs_after_settle),
        );
        row3(
            out,
            &label("final"),
            sci(a.final_value),
            sci(b.final_value),
            sci(c.final_value),
        );
        row3(out, &label("RMS"), sci(a.rms), sci(b.rms), sci(c.rms));
        return;
    }
    row(
        out,
        &format!("{name} max |.| after settle ({unit})"),
        opt(a.max_abs_after_settle),
        opt(b.max_abs_after_settle),
    );
    row(
        out,
        &format!("{name} final ({unit})"),
        sci(a.final_value),
        sci(b.final_value),
    );
    row(out, &format!("{name} RMS ({unit})"), sci(a.rms), sci(b.rms));
}

/// The short table `teleop run` prints.
pub fn run_table<const N: usize>(s: &Summary<N>) -> String {
    let mut out = String::new();
    let _ = writeln!(
        out,
        "{}: {} mode, {} plant, {} controller, observer {}; {} samples to t = {} s in {:.2} s wall",
        s.scenario,
        serde_name(&s.mode),
        serde_name(&s.plant),
        serde_name(&s.controller),
        if s.observer { "on" } else { "off" },
        s.samples,
        s.end_time,
        s.wall_time_s
    );
    let _ = writeln!(out, "  (settle time {} s)", s.settle_time);
    if N > 2 {
        row3(
            &mut out,
            "",
            "axis 1".into(),
            "axis 2".into(),
            "axis 3".into(),
        );
    } else {
        row(&mut out, "", "axis 1".into(), "axis 2".into());
    }
    signal_rows(&mut out, "Δx", "m", &s.position_error);
    signal_rows(&mut out, "Δf", "N", &s.force_error);
    signal_rows(&mut out, "master d−dHat", "N", &s.observer_error_master);
    signal_rows(&mut out, "slave d−dHat", "N", &s.observer_error_slave);
    let _ = writeln!(out, "  {}", decay_line(s));
    let _ = writeln!(
        out,
        "  theorem conditions: {}",
        match s.theorem.first_failure() {
            None => "all hold".to_string(),
            Some(c) => format!("{} fails ({})", c.id, c.statement),
        }
    );
    out
}

/// "measured decay rate … vs bound …".
pub fn decay_line<const N: usize>(s: &Summary<N>) -> String {
    let bound = opt(s.rate_bound);
    match &s.decay {
        Some(d) => format!(
            "decay rate of ‖Δx‖: {:.3} 1/s (fit over [{}, {:.3}] s, {} samples, R² {:.3}{}); bound κ2/κ1 = {bound} 1/s",
            d.rate,
            d.window_start,
            d.window_end,
            d.samples,
            d.r_squared,
            if d.reached_threshold {
                String::new()
            } else {
                format!(
                    "; ‖Δx‖ never fell below {:e} of its initial value",
                    d.threshold
                )
            }
        ),
        None => format!(
            "decay rate of ‖Δx‖: not measurable (‖Δx(0)‖ = 0 or too few samples); bound κ2/κ1 = {bound} 1/s"
        ),
    }
}

/// The Markdown table comparing a run with and one without the observers.
pub fn comparison_markdown(with: &Summary<2>, without: &Summary<2>) -> String {
    let mut out = String::new();
    let _ = writeln!(
        out,
        "# Paper study: with vs without the disturbance observers\n\n\
         Scenarios `{}` and `{}`; post-settling statistics over t ≥ {} s (with) / {} s (without).\n",
        with.scenario, without.scenario, with.settle_time, without.settle_time
    );
    let _ = writeln!(
        out,
        "| quantity | with observer ({}) | without observer ({}) |",
        with.scenario, without.scenario
    );
    let _ = writeln!(out, "|---|---:|---:|");
    let mut line = |label: String, a: String, b: String| {
        let _ = writeln!(out, "| {label} | {a} | {b} |");
    };
    type Pick = fn(&Summary<2>) -> &SignalStats;
    let signals: [(&str, &str, &str, Pick); 4] = [
        ("", "Δx", "m", |s| &s.position_error),
        ("", "Δf", "N", |s| &s.force_error),
        ("master ", "(d − dHat)", "N", |s| &s.observer_error_master),
        ("slave ", "(d − dHat)", "N", |s| &s.observer_error_slave),
    ];
    for (side, sym, unit, pick) in signals {
        for i in 0..2 {
            let (a, b) = (pick(with).axis(i), pick(without).axis(i));
            line(
                format!("max \\|{side}{sym}[{}]\\| after settling ({unit})", i + 1),
                opt(a.max_abs_after_settle),
                opt(b.max_abs_after_settle),
            );
            line(
                format!("final \\|{side}{sym}[{}]\\| ({unit})", i + 1),
                sci(a.final_value.abs()),
                sci(b.final_value.abs()),
            );
        }
    }
    let rate = |s: &Summary<2>| {
        s.decay.map_or("n/a".to_string(), |d| {
            format!(
                "{:.3} (R² {:.3}, [{}, {:.3}] s)",
                d.rate, d.r_squared, d.window_start, d.window_end
            )
        })
    };
    line(
        "measured decay rate of ‖Δx‖ (1/s)".into(),
        rate(with),
        rate(without),
    );
    line(
        "bound κ2/κ1 of Remark 4 (1/s)".into(),
        opt(with.rate_bound),
        opt(without.rate_bound),
    );
    line(
        "wall time (s)".into(),
        format!("{:.2}", with.wall_time_s),
        format!("{:.2}", without.wall_time_s),
    );
    let _ = writeln!(
        out,
        "\nThe decay rate is the least-squares slope of ln ‖Δx(t)‖ from the first sample to the \
         first time ‖Δx‖ falls below 1e-3 of its initial value or twice its post-settling maximum \
         (the floor set by the residual disturbance), whichever is larger, or the run's end; the \
         bound holds when measured ≥ κ2/κ1. Theorems 1 and 2 assume the observers: without them the \
         bound is shown for reference only."
    );
    out
}

/// The serde name of an enum value (as written in scenario files), e.g. `continuous`.
pub fn serde_name<T: serde::Serialize>(v: &T) -> String {
    match serde_json::to_value(v) {
        Ok(serde_json::Value::String(s)) => s,
        Ok(v) => v.to_string(),
        Err(e) => format!("<{e}>"),
    }
}
