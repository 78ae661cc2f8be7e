//! The section every FMU's `documentation/index.html` has about the system it is part of:
//! how the three FMUs are wired, the algebraic loop and why the controller filters its
//! measurements, the filter settings that are stable in each coupling a host uses, and what
//! the default experiment runs. An FMU travels alone; its page is what a host's user reads.
//!
//! The figures are the stability map's (docs/src/theory/sampled-stability.md, "Per coupling")
//! at the 1 ms communication step of the DefaultExperiment.

use crate::docs_html::escape;

/// The identifiers of the system an FMU belongs to: the controller and the two sites of the
/// same family (suffix `_3link` or none) and backend (`_rapier` or none).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SystemIds {
    /// The controller FMU's identifier.
    pub controller: String,
    /// The master site FMU's.
    pub master: String,
    /// The slave site FMU's.
    pub slave: String,
    /// Whether the family is the three-link one.
    pub three_link: bool,
}

impl SystemIds {
    /// The system of the FMU `id` (every identifier is `dob_teleop{family}` or
    /// `{side}_site{backend}{family}`, docs/src/development/architecture.md).
    pub fn of(id: &str) -> Self {
        let three_link = id.ends_with("_3link");
        let family = if three_link { "_3link" } else { "" };
        let backend = if id.contains("_rapier") {
            "_rapier"
        } else {
            ""
        };
        Self {
            controller: format!("dob_teleop{family}"),
            master: format!("master_site{backend}{family}"),
            slave: format!("slave_site{backend}{family}"),
            three_link,
        }
    }
}

/// A box `width` characters wide with `title` centred in its top edge and `body` inside.
fn boxed(title: &str, body: &str, width: usize) -> [String; 3] {
    let dashes = width.saturating_sub(title.len() + 4);
    let left = dashes / 2;
    [
        format!(
            "+{} {title} {}+",
            "-".repeat(left),
            "-".repeat(dashes - left)
        ),
        format!("| {body:<w$} |", w = width.saturating_sub(4)),
        format!("+{}+", "-".repeat(width.saturating_sub(2))),
    ]
}

/// The wiring diagram (plain text in a `<pre>`): the controller above, the sites below, the
/// sensors going up and the commands going down on each side.
fn diagram(ids: &SystemIds) -> String {
    const SITE: usize = 36;
    const GAP: usize = 4;
    let top = boxed(
        &ids.controller,
        "laws (4)-(5), observers (18)-(19), filters on x'', fh, fe",
        2 * SITE + GAP,
    );
    let master = boxed(&ids.master, "master arm, operator's hand", SITE);
    let slave = boxed(&ids.slave, "slave arm, environment", SITE);
    let gap = " ".repeat(GAP);
    // Per site: the sensors go up at column UP, the commands down at column DOWN.
    const UP: usize = 4;
    const DOWN: usize = 28;
    let side = |sensors: &str, command: &str| -> [String; 3] {
        let line = |marks: [(usize, &str); 2], text: (usize, &str)| {
            let mut row = vec![' '; SITE];
            for (col, s) in marks.into_iter().chain([text]) {
                for (k, c) in s.chars().enumerate() {
                    if let Some(cell) = row.get_mut(col + k) {
                        *cell = c;
                    }
                }
            }
            row.into_iter().collect::<String>()
        };
        [
            line([(UP, "^"), (DOWN, "|")], (UP + 2, sensors)),
            line([(UP, "|"), (DOWN, "|")], (DOWN + 2, command)),
            line([(UP, "|"), (DOWN, "v")], (0, "")),
        ]
    };
    let m = side("q qd x xd xdd fh", "f");
    let s = side("q qd x xd xdd fe", "f");
    let mut out = String::new();
    for line in &top {
        out.push_str(line);
        out.push('\n');
    }
    for (a, b) in m.iter().zip(&s) {
        out.push_str(format!("{a}{gap}{b}").trim_end());
        out.push('\n');
    }
    for (a, b) in master.iter().zip(&slave) {
        out.push_str(&format!("{a}{gap}{b}\n"));
    }
    out
}

/// The section, as HTML.
pub fn section(id: &str, stop_time: f64, step: f64) -> String {
    let ids = SystemIds::of(id);
    let defaults = if ids.three_link {
        "The three-link FMUs' start values are the arms of scenarios/three-link.toml, which do \
         not make a stable sampled loop whatever the filters (with the joint friction \
         regularised at 1e-3 rad/s the wrist's fast friction mode grows by 1.64 per 1 ms held \
         command, and the tips start 0.5 m apart): run them with the parameter sets teleop \
         export-ssp writes for scenarios/three-link-sampled.toml."
    } else {
        "With their start values alone the three FMUs run the paper's sampled study (its arms, \
         friction, hand, environment and gains) with both filters at 20 Hz in the zoh_state \
         form, stable in every coupling below: after 5 s the position error stays within \
         2 mm with the observers, against an offset of at least 0.16 m without them."
    };
    format!(
        "<h2 id=\"system\">The teleoperation system</h2>\n\
         <p>This FMU is one of three that form the bilateral teleoperation system: the \
         controller <code>{c}</code> and the sites <code>{m}</code> (master arm and the \
         operator's hand) and <code>{s}</code> (slave arm and its environment). The sites' \
         sensors feed the controller's inputs; the controller's commands (the Cartesian forces \
         <code>master.f</code>, <code>slave.f</code>, or the joint torques <code>.tau</code>) \
         feed the sites' <code>f</code> (or <code>tau</code>). \
         <code>teleop export-ssp</code> writes the three as an SSP package.</p>\n\
         <pre>{diagram}</pre>\n\
         <h3 id=\"loop\">The algebraic loop, and why the filters exist</h3>\n\
         <p>Each command depends at once on the other side's acceleration (the acceleration \
         terms of C1, C4) and on the hand and environment forces, and a site's acceleration and \
         force depend at once on its command: in continuous time a loop without delay. A host \
         exchanges values once per communication step, so the controller reads the \
         accelerations and forces of the step before; for the paper's parameters that delayed \
         loop has a gain of about 3 and, unfiltered, diverges within milliseconds at any step. \
         The controller's first-order low-pass filters on the measured accelerations \
         (<code>filter.accelerationCutoff</code>) and forces (<code>filter.forceCutoff</code>) \
         bring the loop gain below one; a master that solves the loop from the FMUs' \
         directional derivatives needs none.</p>\n\
         <h3 id=\"stable-settings\">Stable filter cutoffs per coupling (1 ms step)</h3>\n\
         <table>\n<tr><th>coupling</th><th>hosts</th><th><code>zoh_state</code></th>\
         <th><code>digital</code></th><th>unfiltered</th></tr>\n\
         <tr><td>sampled: the sensors are transferred before the controller steps</td>\
         <td>fmpy's container FMU (sensor connections listed first)</td><td>5–30 Hz</td>\
         <td>5–50 Hz</td><td>diverges (0.007 s)</td></tr>\n\
         <tr><td>Jacobi: every FMU reads the values of the step before</td>\
         <td>Ecos, libcosim</td><td>5–30 Hz</td><td>5–20 Hz</td><td>diverges (0.012 s)</td></tr>\n\
         <tr><td>exact: the loop solved from directional derivatives</td>\
         <td>the project's own master</td><td>5–100 Hz</td><td>5–100 Hz</td><td>stable</td></tr>\n\
         </table>\n\
         <p><code>zoh_state</code> (the start value) is exact at any step; <code>digital</code> \
         needs every step to equal <code>filter.samplePeriod</code>. Halving the step about \
         doubles the stable cutoffs.</p>\n\
         <h3 id=\"default-experiment\">Default experiment</h3>\n\
         <p>From 0 to {stop_time} s with a communication step of {step} s. {defaults}</p>\n",
        c = ids.controller,
        m = ids.master,
        s = ids.slave,
        diagram = escape(&diagram(&ids)),
        defaults = escape(defaults),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_fmu_names_its_own_system() {
        let two = SystemIds::of("slave_site_rapier");
        assert_eq!(
            (
                two.controller.as_str(),
                two.master.as_str(),
                two.slave.as_str()
            ),
            ("dob_teleop", "master_site_rapier", "slave_site_rapier")
        );
        assert!(!two.three_link);
        let three = SystemIds::of("dob_teleop_3link");
        assert_eq!(
            (three.master.as_str(), three.slave.as_str()),
            ("master_site_3link", "slave_site_3link")
        );
        assert!(three.three_link);
    }

    #[test]
    fn the_diagrams_boxes_and_arrows_line_up() {
        let d = diagram(&SystemIds::of("master_site_rapier_3link"));
        let lines: Vec<Vec<char>> = d.lines().map(|l| l.chars().collect()).collect();
        assert_eq!(lines.len(), 9);
        // The controller's box spans both sites' boxes and the gap: 2 × 36 + 4.
        for l in &lines[..3] {
            assert_eq!(l.len(), 76);
            assert!(matches!((l[0], l[75]), ('+', '+') | ('|', '|')), "{l:?}");
        }
        // Each site's box edges at columns 0, 35 and 40, 75.
        for l in &lines[6..] {
            for col in [0, 35, 40, 75] {
                assert!(matches!(l[col], '+' | '|'), "column {col} of {l:?}");
            }
        }
        // The arrows: up at columns 4 and 44, down at 28 and 68, on the three middle lines.
        for (l, (up, down)) in lines[3..6].iter().zip([('^', '|'), ('|', '|'), ('|', 'v')]) {
            assert_eq!((l[4], l[44], l[28], l[68]), (up, up, down, down), "{l:?}");
        }
        assert!(d.contains("master_site_rapier_3link") && d.contains("dob_teleop_3link"));
    }

    #[test]
    fn the_section_has_the_diagram_the_loop_the_couplings_and_the_experiment() {
        let page = section("master_site", 10.0, 1e-3);
        for part in [
            "id=\"system\"",
            "<code>dob_teleop</code>",
            "id=\"loop\"",
            "filter.accelerationCutoff",
            "<td>Ecos, libcosim</td><td>5–30 Hz</td><td>5–20 Hz</td>",
            "From 0 to 10 s with a communication step of 0.001 s.",
            "both filters at 20 Hz",
        ] {
            assert!(page.contains(part), "{part:?} missing from {page}");
        }
        assert!(section("dob_teleop_3link", 10.0, 1e-3).contains("three-link-sampled.toml"));
    }
}
