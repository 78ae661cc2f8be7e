//! End-to-end tests of the `teleop` binary (std::process::Command only), on short runs.

mod support;
use std::path::{Path, PathBuf};
use support::{TempDir, teleop, text};

const PAPER: &str = include_str!("../../scenarios/paper.toml");
const PAPER_NO_DOB: &str = include_str!("../../scenarios/paper-no-dob.toml");

/// A decoded RGB(A) PNG: width, height, pixels as RGB.
struct Image {
    width: usize,
    height: usize,
    rgb: Vec<[u8; 3]>,
}

impl Image {
    fn read(path: &Path) -> Self {
        let decoder = png::Decoder::new(std::fs::File::open(path).unwrap());
        let mut reader = decoder.read_info().unwrap();
        let mut buf = vec![0; reader.output_buffer_size()];
        let info = reader.next_frame(&mut buf).unwrap();
        let channels = info.color_type.samples();
        assert!(
            channels >= 3,
            "{}: colour type {:?}",
            path.display(),
            info.color_type
        );
        let rgb = buf[..info.buffer_size()]
            .chunks(channels)
            .map(|c| [c[0], c[1], c[2]])
            .collect();
        Self {
            width: info.width as usize,
            height: info.height as usize,
            rgb,
        }
    }

    fn at(&self, x: usize, y: usize) -> [u8; 3] {
        self.rgb[y * self.width + x]
    }

    /// Share of pixels that are not white.
    fn ink(&self) -> f64 {
        self.rgb.iter().filter(|p| **p != [255, 255, 255]).count() as f64 / self.rgb.len() as f64
    }

    /// Pixels of exactly this colour in columns `x0..x1`, rows `y0..y1`: their mean row.
    fn mean_row(
        &self,
        colour: [u8; 3],
        (x0, x1): (usize, usize),
        (y0, y1): (usize, usize),
    ) -> Option<f64> {
        let rows: Vec<usize> = (y0..y1)
            .flat_map(|y| (x0..x1).map(move |x| (x, y)))
            .filter(|&(x, y)| self.at(x, y) == colour)
            .map(|(_, y)| y)
            .collect();
        (!rows.is_empty()).then(|| rows.iter().sum::<usize>() as f64 / rows.len() as f64)
    }

    fn count(&self, colour: [u8; 3]) -> usize {
        self.rgb.iter().filter(|p| **p == colour).count()
    }
}

/// The curve colours of teleop-cli's figures (axis 1 / 2 of errors, master / slave).
const BLUE: [u8; 3] = [0, 90, 181];
const ORANGE: [u8; 3] = [220, 50, 32];
const GREEN: [u8; 3] = [0, 140, 70];
const PURPLE: [u8; 3] = [130, 60, 160];

/// The paper scenario shortened to 0.5 s (settling window from 0.25 s) to keep tests fast.
fn short(text: &str) -> String {
    assert!(text.contains("duration = 10.0") && text.contains("settle_time = 5.0"));
    text.replacen("duration = 10.0", "duration = 0.5", 1)
        .replacen("settle_time = 5.0", "settle_time = 0.25", 1)
}

fn write(dir: &Path, name: &str, contents: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, contents).unwrap();
    p
}

#[test]
fn help_explains_every_command() {
    let o = teleop(&["--help".as_ref()]);
    assert!(o.status.success());
    let out = text(&o.stdout);
    for word in ["run", "paper", "stability-map", "Exit status"] {
        assert!(out.contains(word), "{word} missing from:\n{out}");
    }
    let o = teleop(&["run".as_ref(), "--help".as_ref()]);
    let out = text(&o.stdout);
    assert!(out.contains("summary.json"));
    for word in [
        "arms.gif",
        "--animate",
        "--fps",
        "--speed",
        "--animate-duration",
        "--animate-size",
        "--trail",
        "--still",
        "interpolated linearly",
    ] {
        assert!(out.contains(word), "{word} missing from run --help:\n{out}");
    }
}

#[test]
fn run_writes_csv_summary_and_figures() {
    let tmp = TempDir::new("run");
    let scenario = write(&tmp.0, "short.toml", &short(PAPER));
    let out = tmp.0.join("out");
    let o = teleop(&[
        "run".as_ref(),
        scenario.as_os_str(),
        "--out".as_ref(),
        out.as_os_str(),
    ]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    assert!(text(&o.stdout).contains("decay rate of ‖Δx‖"));
    // Without --animate / --still, no animation.
    assert!(!out.join("arms.gif").exists() && !out.join("arms.png").exists());
    // 0.5 s at output_interval 1 ms: 501 samples, one header line.
    let csv = std::fs::read_to_string(out.join("trajectory.csv")).unwrap();
    let rows = teleop_sim::record::read_csv(&csv).unwrap();
    assert_eq!(rows.len(), 501);
    assert_eq!(rows[500][0], 0.5);
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(json["samples"], 501);
    assert_eq!(json["mode"], "continuous");
    assert_eq!(json["scenario"], "paper");
    assert!(json["stopped"].is_null(), "a run that reached its duration");
    // What wrote it: the layout's version, the package version and the commit built from.
    assert_eq!(json["schema_version"], 1);
    assert_eq!(json["tool"]["name"], "teleop");
    assert_eq!(json["tool"]["version"], env!("CARGO_PKG_VERSION"));
    let head = std::process::Command::new("git")
        .args(["rev-parse", "HEAD"])
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .ok()
        .filter(|o| o.status.success())
        .map_or("unknown".to_owned(), |o| text(&o.stdout).trim().to_owned());
    assert_eq!(json["tool"]["commit"], head.as_str());
    // The summary's final Δx is the CSV's last error.dx row (same f64, shortest round trip).
    let dx_col = teleop_sim::record::COLUMNS
        .iter()
        .position(|c| *c == "error.dx[1]")
        .unwrap();
    assert_eq!(
        json["position_error"]["axis1"]["final"].as_f64().unwrap(),
        rows[500][dx_col]
    );
    // Figures: 1200 px wide, 80 px of title plus 340 px per panel (three for positions and
    // forces, two for the disturbances), drawn (not blank, not flooded), with their curves.
    for (png, panels, colours) in [
        ("position.png", 3, [BLUE, ORANGE, GREEN, PURPLE].as_slice()),
        ("force.png", 3, [BLUE, ORANGE, GREEN, PURPLE].as_slice()),
        ("disturbance_master.png", 2, [BLUE, ORANGE].as_slice()),
        ("disturbance_slave.png", 2, [BLUE, ORANGE].as_slice()),
    ] {
        let img = Image::read(&out.join(png));
        assert_eq!((img.width, img.height), (1200, 80 + 340 * panels), "{png}");
        let ink = img.ink();
        assert!(
            (0.02..0.6).contains(&ink),
            "{png}: {:.1} % ink",
            100.0 * ink
        );
        for c in colours {
            assert!(
                img.count(*c) > 300,
                "{png}: colour {c:?} has {} pixels",
                img.count(*c)
            );
        }
    }
    // Where the curves start, from the forward kinematics alone (l1 = l2 = 0.5 m): master at
    // (30°, 135°) is at x = (−0.050, 0.379) m, the slave at (0°, 90°) at (0.5, 0.5) m. So at
    // the left of the first panel (axis 1) the master's curve lies below the slave's, and in
    // the error panel Δx[1] = −0.550 m lies below Δx[2] = −0.121 m. Rows grow downwards;
    // the left quarter of each panel holds no legend (drawn at the upper right).
    let img = Image::read(&out.join("position.png"));
    let third = (img.height - 80) / 3;
    // Columns 90..130: just right of the y axis, at the first samples.
    let panel = |i: usize| (80 + i * third, 80 + (i + 1) * third);
    let start = |c, i| img.mean_row(c, (90, 130), panel(i)).unwrap();
    assert!(
        start(BLUE, 0) > start(ORANGE, 0) + 20.0,
        "x_m[1] below x_s[1] at t = 0"
    );
    assert!(
        start(BLUE, 1) > start(ORANGE, 1) + 5.0,
        "x_m[2] below x_s[2] at t = 0"
    );
    assert!(
        start(GREEN, 2) > start(PURPLE, 2) + 20.0,
        "Δx[1] below Δx[2] at t = 0"
    );
    // No wall in the paper scenario: no contact figure.
    assert!(!out.join("contact.png").exists());
}

/// The end-effector dot's colour in arms.gif (used for nothing else).
const TIP: [u8; 3] = [230, 0, 126];

#[test]
fn animate_writes_arms_gif_with_the_frames_fps_and_speed_ask_for() {
    let tmp = TempDir::new("animate");
    let scenario = write(&tmp.0, "short.toml", &short(PAPER));
    let out = tmp.0.join("out");
    let o = teleop(&[
        "run".as_ref(),
        scenario.as_os_str(),
        "--out".as_ref(),
        out.as_os_str(),
        "--animate".as_ref(),
        "--fps".as_ref(),
        "20".as_ref(),
        "--speed".as_ref(),
        "0.5".as_ref(),
        "--animate-size".as_ref(),
        "640x320".as_ref(),
        "--still".as_ref(),
        "0.25".as_ref(),
    ]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let stdout = text(&o.stdout);
    assert!(
        stdout.contains("arms.gif") && stdout.contains("arms.png"),
        "{stdout}"
    );
    let mut options = gif::DecodeOptions::new();
    options.set_color_output(gif::ColorOutput::RGBA);
    let mut d = options
        .read_info(std::fs::File::open(out.join("arms.gif")).unwrap())
        .unwrap();
    assert_eq!((d.width(), d.height()), (640, 320));
    let mut delays = Vec::new();
    let mut first = None;
    while let Some(f) = d.read_next_frame().unwrap() {
        if first.is_none() {
            assert_eq!((f.left, f.top, f.width, f.height), (0, 0, 640, 320));
            first = Some(f.buffer.to_vec());
        }
        delays.push(f.delay);
    }
    // 0.5 s simulated at half speed is 1 s of playback: 20 fps × 1 s frames after the first
    // (both ends shown), each 100/20 = 5 cs.
    assert_eq!(delays.len(), 21);
    assert!(delays.iter().all(|&d| d == 5), "{delays:?}");
    // The end-effector dot is in both panels (left: master, right: slave).
    let first = first.unwrap();
    let tips = |x0: usize, x1: usize| {
        (0..320usize)
            .flat_map(|y| (x0..x1).map(move |x| (x, y)))
            .filter(|&(x, y)| first[4 * (y * 640 + x)..4 * (y * 640 + x) + 3] == TIP)
            .count()
    };
    // A filled dot of radius 5 px covers ≈ π·5² ≈ 78 px, part of it antialiased.
    assert!(
        tips(0, 320) > 30 && tips(320, 640) > 30,
        "{} {}",
        tips(0, 320),
        tips(320, 640)
    );
    let still = Image::read(&out.join("arms.png"));
    assert_eq!((still.width, still.height), (640, 320));
    assert!(still.count(TIP) > 30);
}

#[test]
fn bad_animation_options_are_named_before_the_run() {
    let tmp = TempDir::new("animate-bad");
    let scenario = write(&tmp.0, "short.toml", &short(PAPER));
    let out = tmp.0.join("out");
    for (extra, name) in [
        (&["--animate", "--fps", "0"][..], "--fps"),
        (&["--animate", "--fps", "nan"][..], "--fps"),
        (&["--animate", "--speed=-1"][..], "--speed"),
        (&["--animate", "--speed", "inf"][..], "--speed"),
        (
            &["--animate", "--animate-duration", "0"][..],
            "--animate-duration",
        ),
        (
            &["--animate", "--animate-size", "12x5"][..],
            "--animate-size",
        ),
        (&["--animate", "--trail=-1"][..], "--trail"),
        (&["--still", "99"][..], "--still"),
    ] {
        let mut args: Vec<&std::ffi::OsStr> = vec![
            "run".as_ref(),
            scenario.as_os_str(),
            "--out".as_ref(),
            out.as_os_str(),
        ];
        args.extend(extra.iter().map(|a| std::ffi::OsStr::new(*a)));
        let o = teleop(&args);
        let err = text(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{extra:?}: {err}");
        assert!(err.contains(name), "{extra:?}: {err}");
        assert!(!out.exists(), "{extra:?}: ran anyway");
    }
    // Animation options without --animate are a command-line error (status 2).
    let o = teleop(&[
        "run".as_ref(),
        scenario.as_os_str(),
        "--out".as_ref(),
        out.as_os_str(),
        "--fps".as_ref(),
        "10".as_ref(),
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o.stderr));
}

#[test]
fn a_wall_scenario_also_draws_the_contact_figure() {
    let tmp = TempDir::new("contact");
    let text_in = include_str!("../../scenarios/contact-compliant.toml")
        .replacen("duration = 10.0", "duration = 0.3", 1)
        .replacen("settle_time = 5.0", "settle_time = 0.1", 1);
    let scenario = write(&tmp.0, "contact.toml", &text_in);
    let out = tmp.0.join("out");
    let o = teleop(&[
        "run".as_ref(),
        scenario.as_os_str(),
        "--out".as_ref(),
        out.as_os_str(),
        "--still".as_ref(),
        "0.3".as_ref(),
    ]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    assert!(text(&o.stdout).contains("contact.png"));
    // The still of the arms draws the wall (brown, with hatching) in the slave's panel only.
    const WALL: [u8; 3] = [110, 80, 50];
    let still = Image::read(&out.join("arms.png"));
    let wall_in = |x0: usize, x1: usize| {
        (0..still.height)
            .flat_map(|y| (x0..x1).map(move |x| (x, y)))
            .filter(|&(x, y)| still.at(x, y) == WALL)
            .count()
    };
    let half = still.width / 2;
    assert!(
        wall_in(half, still.width) > 100,
        "{}",
        wall_in(half, still.width)
    );
    assert_eq!(wall_in(0, half), 0);
    // Three panels (force per axis, penetration): the hand force (blue), the contact force
    // (orange) and the penetration (green) are drawn.
    let img = Image::read(&out.join("contact.png"));
    assert_eq!((img.width, img.height), (1200, 80 + 340 * 3));
    assert!((0.02..0.6).contains(&img.ink()));
    for c in [BLUE, ORANGE, GREEN] {
        assert!(img.count(c) > 300, "contact.png: colour {c:?}");
    }
    let csv = std::fs::read_to_string(out.join("trajectory.csv")).unwrap();
    assert!(
        csv.lines()
            .next()
            .unwrap()
            .ends_with("contact.force[1],contact.force[2],contact.penetration")
    );
}

#[test]
fn unknown_key_and_missing_file_are_reported() {
    let tmp = TempDir::new("errors");
    let bad = write(
        &tmp.0,
        "bad.toml",
        &PAPER.replacen("mass = 11.6", "mass = 11.6\nstiffnes = 1.0", 1),
    );
    let out = tmp.0.join("out");
    let o = teleop(&[
        "run".as_ref(),
        bad.as_os_str(),
        "--out".as_ref(),
        out.as_os_str(),
    ]);
    assert_eq!(o.status.code(), Some(1));
    let err = text(&o.stderr);
    assert!(
        err.contains("stiffnes") && err.contains("bad.toml"),
        "{err}"
    );
    let missing = tmp.0.join("nope.toml");
    let o = teleop(&[
        "run".as_ref(),
        missing.as_os_str(),
        "--out".as_ref(),
        out.as_os_str(),
    ]);
    assert_eq!(o.status.code(), Some(1));
    let err = text(&o.stderr);
    assert!(
        err.contains("cannot read") && err.contains("nope.toml"),
        "{err}"
    );
    assert!(!out.exists());
}

#[test]
fn a_diverging_run_writes_what_it_computed_and_exits_3() {
    // Sampled, unfiltered: the one-sample-late algebraic loop has gain > 1
    // (docs/src/theory/sampled-stability.md), the stability map's diverging cell.
    let tmp = TempDir::new("diverge");
    let text_in = short(PAPER).replacen("mode = \"continuous\"", "mode = \"sampled\"", 1);
    let scenario = write(&tmp.0, "sampled.toml", &text_in);
    let out = tmp.0.join("out");
    let o = teleop(&[
        "run".as_ref(),
        scenario.as_os_str(),
        "--out".as_ref(),
        out.as_os_str(),
    ]);
    assert_eq!(o.status.code(), Some(3), "{}", text(&o.stderr));
    let err = text(&o.stderr);
    // "diverged at t = 0.007000 s: ...": the time as printed, to the microsecond.
    let at = err.find("diverged at t = ").expect("the time") + "diverged at t = ".len();
    let t_div: f64 = err[at..].split(' ').next().unwrap().parse().unwrap();
    assert!(t_div > 0.0, "{err}");
    // The CSV ends at the last output sample (every 1 ms) before the divergence.
    let csv = std::fs::read_to_string(out.join("trajectory.csv")).unwrap();
    let rows = teleop_sim::record::read_csv(&csv).unwrap();
    let last = rows.last().unwrap()[0];
    assert!(
        last < t_div && last >= t_div - 1e-3 - 1e-9,
        "last sample {last} s, divergence {t_div} s"
    );
    assert_eq!(rows.len(), (last / 1e-3).round() as usize + 1);
    // Every written value is finite (the diverged sample is not among them).
    assert!(rows.iter().flatten().all(|v| v.is_finite()));
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    let stopped = &json["stopped"];
    assert!(
        (stopped["time"].as_f64().unwrap() - t_div).abs() <= 1e-6,
        "{stopped}"
    );
    let reason = stopped["reason"].as_str().unwrap();
    assert!(
        reason.contains("diverged at t =") && err.contains(reason),
        "{reason}"
    );
    assert_eq!(json["samples"], rows.len());
    for png in ["position.png", "force.png", "disturbance_master.png"] {
        assert!(out.join(png).exists(), "{png}");
    }
}

#[test]
fn fmu_controller_with_a_missing_fmu_names_the_file() {
    let tmp = TempDir::new("fmu");
    let text_in = short(PAPER)
        .replacen("mode = \"continuous\"", "mode = \"sampled\"", 1)
        .replacen(
            "controller = \"native\"",
            "controller = \"fmu\"\nfmu = \"no/such/dir/missing.fmu\"",
            1,
        );
    let scenario = write(&tmp.0, "fmu.toml", &text_in);
    let out = tmp.0.join("out");
    let o = teleop(&[
        "run".as_ref(),
        scenario.as_os_str(),
        "--out".as_ref(),
        out.as_os_str(),
    ]);
    assert_eq!(o.status.code(), Some(1), "{}", text(&o.stderr));
    assert!(
        text(&o.stderr).contains("missing.fmu"),
        "{}",
        text(&o.stderr)
    );
}

#[test]
fn site_fmus_in_continuous_mode_with_a_missing_fmu_name_the_file() {
    // Continuous mode through the site FMUs: the exact coupling in the co-simulation master.
    let tmp = TempDir::new("sites");
    let text_in = short(PAPER).replacen(
        "controller = \"native\"",
        "sites = \"fmu\"\nmaster_site_fmu = \"no/such/dir/missing_site.fmu\"",
        1,
    );
    let scenario = write(&tmp.0, "sites.toml", &text_in);
    let out = tmp.0.join("out");
    let o = teleop(&[
        "run".as_ref(),
        scenario.as_os_str(),
        "--out".as_ref(),
        out.as_os_str(),
    ]);
    assert_eq!(o.status.code(), Some(1), "{}", text(&o.stderr));
    assert!(
        text(&o.stderr).contains("missing_site.fmu"),
        "{}",
        text(&o.stderr)
    );
    assert!(!out.join("trajectory.csv").exists());
}

#[test]
fn paper_writes_both_runs_and_the_comparison() {
    let tmp = TempDir::new("paper");
    write(&tmp.0, "paper.toml", &short(PAPER));
    write(&tmp.0, "paper-no-dob.toml", &short(PAPER_NO_DOB));
    let out = tmp.0.join("out");
    let o = teleop(&[
        "paper".as_ref(),
        "--out".as_ref(),
        out.as_os_str(),
        "--scenarios".as_ref(),
        tmp.0.as_os_str(),
        // The same change to both scenarios: 0.3 s instead of the files' 0.5 s.
        "--set".as_ref(),
        "simulation.duration=0.3".as_ref(),
    ]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let md = std::fs::read_to_string(out.join("comparison.md")).unwrap();
    assert!(md.contains("with observer (paper)") && md.contains("without observer (paper-no-dob)"));
    assert!(md.contains("bound κ2/κ1"));
    for d in ["paper", "paper-no-dob"] {
        let json: serde_json::Value = serde_json::from_str(
            &std::fs::read_to_string(out.join(d).join("summary.json")).unwrap(),
        )
        .unwrap();
        // 0.3 s at 1 ms: 301 samples.
        assert_eq!(json["samples"], 301, "{d}");
    }
}

#[test]
fn set_changes_the_run_as_the_edited_file_does_and_names_unknown_keys() {
    let tmp = TempDir::new("set");
    let base = write(&tmp.0, "short.toml", &short(PAPER));
    // The same two changes made by hand in a copy of the file.
    let edited_text = short(PAPER)
        .replacen("lm = [20.0, 20.0]", "lm = [30.0, 30.0]", 1)
        .replacen(
            "initial_q_deg = [30.0, 135.0]",
            "initial_q_deg = [30.0, 95.0]",
            1,
        );
    assert_ne!(edited_text, short(PAPER), "both edits found");
    let edited = write(&tmp.0, "edited.toml", &edited_text);
    let run = |scenario: &Path, out: &str, sets: &[&str]| {
        let out = tmp.0.join(out);
        let mut args: Vec<&std::ffi::OsStr> = vec![
            "run".as_ref(),
            scenario.as_os_str(),
            "--out".as_ref(),
            out.as_os_str(),
        ];
        for s in sets {
            args.push("--set".as_ref());
            args.push(s.as_ref());
        }
        let o = teleop(&args);
        (o, out)
    };
    let csv = |dir: &Path| std::fs::read_to_string(dir.join("trajectory.csv")).unwrap();
    let (o, by_set) = run(
        &base,
        "set",
        &["controller.gains.lm=[30,30]", "master.initial_q_deg[2]=95"],
    );
    assert!(o.status.success(), "{}", text(&o.stderr));
    let (o, by_hand) = run(&edited, "hand", &[]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let (o, unchanged) = run(&base, "base", &[]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    // The same scenario, so the same deterministic run to the bit; and not the base run.
    assert_eq!(csv(&by_set), csv(&by_hand));
    assert_ne!(csv(&by_set), csv(&unchanged));
    // summary.json holds the scenario as run, after the overrides: the hand-edited file's.
    let as_run = |dir: &Path| -> teleop_sim::scenario::ScenarioFile {
        let json: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap())
                .unwrap();
        serde_json::from_value(json["scenario_as_run"].clone()).unwrap()
    };
    let edited_file = teleop_sim::scenario::parse_file(&edited_text).unwrap();
    assert_eq!(as_run(&by_set), edited_file);
    assert_eq!(as_run(&by_hand), edited_file);
    assert_ne!(as_run(&unchanged), edited_file);
    // An unknown key and a value that does not parse are refused before the run, naming it:
    // a value that is no TOML is a bad command line (status 2), the others bad scenarios (1).
    for (set, named, status) in [
        ("controller.gains.lmm=[30,30]", "controller.gains.lmm", 1),
        ("controller.gains.lm=[30,", "controller.gains.lm", 2),
        ("simulation.mode=sample", "simulation.mode", 1),
    ] {
        let (o, out) = run(&base, "refused", &[set]);
        assert_eq!(o.status.code(), Some(status), "{set}");
        let err = text(&o.stderr);
        assert!(err.contains(named), "{set}: {err}");
        assert!(!out.exists(), "{set}");
    }
}

#[test]
fn run_without_out_writes_into_out_slash_the_scenario_name() {
    let tmp = TempDir::new("default-out");
    let scenario = write(&tmp.0, "my-run.toml", &short(PAPER));
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_teleop"))
        .arg("run")
        .arg(&scenario)
        .current_dir(&tmp.0)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", text(&o.stderr));
    let dir = tmp.0.join("out").join("my-run");
    for file in ["trajectory.csv", "summary.json", "position.png"] {
        assert!(dir.join(file).is_file(), "{file} not in {}", dir.display());
    }
}
