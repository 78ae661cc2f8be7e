//! The teleop command line: run scenarios, reproduce the paper's study.
//!
//! - `teleop run SCENARIO --out DIR`: one scenario → CSV, `summary.json`, PNG figures
//!   (`--animate`: also `arms.gif`, the arms in motion);
//! - `teleop paper --out DIR`: the paper's Section IV with and without observers, compared;
//! - `teleop stability-map --out DIR`: the sampled controller's stability by period and
//!   filter cutoff;
//! - `teleop sweep SWEEP.toml --out DIR`: a robustness sweep on every core;
//! - `teleop export-ssp SCENARIO --out FILE.ssp`: the scenario's three-FMU system as an SSP
//!   1.0 package for FMI hosts.
#![forbid(unsafe_code)]

mod animation;
#[cfg(test)]
mod cli_reference;
mod dispatch;
mod error;
mod export;
mod figures;
mod fmu_dir;
mod gif_file;
mod host_guard;
mod outputs;
mod paper;
mod progress;
mod report;
mod shipped;
mod stability;
mod sweep;

use clap::{Args, Parser, Subcommand};
use error::CliError;
use fmu_dir::FmuDir;
use outputs::Loaded;
use shipped::Source;
use std::path::PathBuf;
use std::process::ExitCode;
use teleop_sim::family::{ThreeLink, TwoLink};
use teleop_sim::scenario::{FilterFormName, Override};

/// Simulate the disturbance-observer-based 4-channel bilateral teleoperation controller
/// (two planar arms of two or three links, human hand, environment) from TOML scenario files.
#[derive(Debug, Parser)]
#[command(
    name = "teleop",
    version,
    long_about = "Simulate the disturbance-observer-based (DOB) 4-channel bilateral \
                  teleoperation controller of two planar arms (two or three links) with a human \
                  hand and an environment, from TOML scenario files or the scenarios shipped in \
                  the binary (`teleop scenarios` lists them; `teleop scenarios paper` prints \
                  one, every key commented).\n\nOutputs are plain files: a CSV of the trajectory (columns named \
                  like the FMU's variables), summary.json (error statistics, measured decay rate, \
                  the theorem conditions) and PNG figures like the paper's Figures 3-8.",
    after_help = "Exit status: 0 success; 1 invalid scenario, option or file error; 2 invalid \
                  command line; 3 a run stopped early (diverged, singular pose) — what it \
                  computed before is written, summary.json saying why and when.\n\nProgress bars go to stderr and are hidden when it is \
                  not a terminal."
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

/// `--set KEY=VALUE`, repeatable: changes to the scenario before it is validated.
#[derive(Debug, Clone, Args)]
struct Overrides {
    /// Change one scenario value before the run, e.g. --set controller.gains.lm=[30,30] or
    /// --set master.initial_q_deg[2]=95 (dotted keys, indices from 1; a number without an
    /// index sets every element; a bare word is a string). Repeatable, applied in order.
    #[arg(long = "set", value_name = "KEY=VALUE", value_parser = parse_override)]
    set: Vec<Override>,
}

/// `--fmu-dir DIR` of the commands that read the packaged FMUs.
#[derive(Debug, Clone, Args)]
struct FmuDirOption {
    /// Where the packaged FMUs are [default: the first of $TELEOP_FMU_DIR if set,
    /// target/fmu under the working directory if it exists, fmu in the teleop
    /// executable's directory if it exists, the source checkout's target/fmu].
    #[arg(long, value_name = "FMU_DIR")]
    fmu_dir: Option<PathBuf>,
}

impl FmuDirOption {
    /// The directory given, else [`FmuDir::search`].
    fn resolve(self) -> FmuDir {
        self.fmu_dir.map_or_else(FmuDir::search, FmuDir::given)
    }
}

#[derive(Debug, Subcommand)]
enum Command {
    /// List the scenarios shipped in the binary, or print one to copy and edit
    #[command(
        long_about = "Without NAME: list the scenarios shipped in the binary (the \
        files of the repository's scenarios/ directory), one per line with its description. \
        With NAME: print that scenario's TOML, every key commented, to standard output: \
        `teleop scenarios paper > my.toml` gives a file to edit and run with \
        `teleop run my.toml`.\n\nEvery command that takes a scenario (run, run-fmus, \
        export-ssp, stability-map --scenario) takes a shipped name where a file is expected; \
        a file of that name in the working directory wins."
    )]
    Scenarios {
        /// The shipped scenario to print (e.g. paper).
        name: Option<String>,
    },
    /// Run one scenario and write trajectory.csv, summary.json and figures into DIR.
    #[command(long_about = "Run one scenario and write into DIR:\n\
        \n  trajectory.csv          every recorded sample (header = column names)\
        \n  summary.json            final / RMS / post-settling max of Δx, Δf and d − dHat per \
        axis, the measured exponential decay rate of ‖Δx‖ and the bound κ2/κ1, the theorem \
        report, wall time\
        \n  position.png            x_m and x_s per axis, and Δx (cf. the paper's Figs. 3, 7)\
        \n  force.png               f_h and f_e per axis, and Δf (cf. Figs. 4, 8)\
        \n  disturbance_master.png  d and dHat per axis (cf. Fig. 5)\
        \n  disturbance_slave.png   d and dHat per axis (cf. Fig. 6)\
        \n  contact.png             with a wall: contact force vs hand force, penetration\
        \n  arms.gif                with --animate: the arms in motion (see below)\
        \n  arms.png                with --still SECONDS: one frame of that animation\
        \n\nThe animation shows the master (left) and the slave (right) in two panels of the \
        same metric scale (axes in metres): links as thick lines, joints as circles, the base, \
        the end-effector trail, the hand spring from its rest point to the master's end \
        effector, the environment's spring anchor or wall, and as arrows at the end effectors \
        the hand force f_h on the master, the environment's force −f_e on the slave and the \
        operator's exogenous force f_h* if the scenario has one (the \
        scale is stated in each panel), with the simulated time in the title. Frame k shows \
        t = k·speed/fps; joint angles and forces there are interpolated linearly between the \
        recorded samples. Frames are ⌊fps·duration/speed⌋ + 1, each 100/fps centiseconds \
        (rounded so that the total is exact to 1 cs).\
        \n\nPrints a summary table. A run that diverges prints the time and the signal, writes \
        what it computed up to the last sample before (trajectory.csv, figures, summary.json \
        with the reason and the time under \"stopped\") and exits with status 3.")]
    Run {
        /// Scenario: a TOML file, or the name of a shipped scenario (`teleop scenarios` lists
        /// them; an existing file of that name wins).
        scenario: PathBuf,
        /// Output directory (created if missing; files in it are overwritten) [default:
        /// out/<scenario file name without .toml>].
        #[arg(long, short, value_name = "DIR")]
        out: Option<PathBuf>,
        /// Also write arms.gif: the master and slave arms in motion, side by side.
        #[arg(long)]
        animate: bool,
        /// Frames per second of arms.gif (at most 50: GIF delays are whole centiseconds).
        #[arg(
            long,
            default_value_t = 25.0,
            requires = "animate",
            allow_hyphen_values = true
        )]
        fps: f64,
        /// Playback speed: simulated seconds per second of arms.gif (1 = real time, 0.25 =
        /// four times slower, 2 = twice as fast).
        #[arg(
            long,
            default_value_t = 1.0,
            requires = "animate",
            conflicts_with = "animate_duration",
            allow_hyphen_values = true
        )]
        speed: f64,
        /// Length of arms.gif in seconds instead of a speed: the whole run is played in
        /// SECONDS (speed = run duration / SECONDS).
        #[arg(
            long,
            value_name = "SECONDS",
            requires = "animate",
            allow_hyphen_values = true
        )]
        animate_duration: Option<f64>,
        /// Size of arms.gif and arms.png in pixels, WIDTHxHEIGHT (two panels side by side).
        #[arg(long, value_name = "WxH", default_value = "800x400", value_parser = parse_size)]
        animate_size: (u32, u32),
        /// Length of the end-effector trail in simulated seconds (0: no trail).
        #[arg(
            long,
            value_name = "SECONDS",
            default_value_t = 1.0,
            allow_hyphen_values = true
        )]
        trail: f64,
        /// Also write arms.png: the animation's frame at simulated time SECONDS.
        #[arg(long, value_name = "SECONDS", allow_hyphen_values = true)]
        still: Option<f64>,
        #[command(flatten)]
        overrides: Overrides,
    },
    /// Reproduce the paper's study: paper and paper-no-dob side by side.
    #[command(
        long_about = "Run the shipped scenarios paper (with disturbance observers) and \
        paper-no-dob (the conventional 4-channel scheme) into DIR/paper/ and \
        DIR/paper-no-dob/ (each like `teleop run`), then print a comparison table — \
        post-settling max and final |Δx|, |Δf| per axis, observer errors, the measured decay \
        rate against the bound κ2/κ1 — and write it to DIR/comparison.md. The two runs go in \
        parallel."
    )]
    Paper {
        /// Output directory.
        #[arg(long, short, value_name = "DIR")]
        out: PathBuf,
        /// Directory holding paper.toml and paper-no-dob.toml [default: the shipped
        /// scenarios paper and paper-no-dob].
        #[arg(long, value_name = "DIR")]
        scenarios: Option<PathBuf>,
        // The same changes to both scenarios.
        #[command(flatten)]
        overrides: Overrides,
    },
    /// Map the sampled controller's stability over controller period, filter cutoff and form.
    #[command(
        long_about = "Run the paper scenario (with observers) in sampled mode for every \
        controller period, first-order filter cutoff (the same cutoff on the measured \
        accelerations and forces) and filter form, plus no filter. A sampled controller sees \
        the previous sample's accelerations and forces, an algebraic loop whose gain exceeds one \
        here, so unfiltered runs diverge within milliseconds. Forms: zoh_state (the continuous \
        filter's state, read one period late) and digital (y_k = y_{k-1} + α (u_k − y_{k-1}), \
        includes the current sample). Each run is classified stable (no divergence and max \
        ‖Δx‖ < TOLERANCE for t ≥ AFTER), unsettled (bounded, larger error) or diverged (with \
        its time). The plant substep is the largest period/n ≤ 1e-4 s. Writes \
        DIR/stability.csv, DIR/stability.md (a table per form, with the base scenario's own run \
        as a reference) and DIR/stability.png (a grid per form coloured by outcome).\n\
        \nWith --coupling, the runs are the co-simulation master with each coupling named (the \
        hosts' couplings: sampled = fmpy's container and the native loop, ecos and libcosim = \
        Jacobi with one more period of delay, exact = the loop solved) over the native \
        controller and analytic sites, which the FMUs equal: one table per coupling and form, \
        and a coupling column in stability.csv."
    )]
    StabilityMap {
        /// Output directory.
        #[arg(long, short, value_name = "DIR")]
        out: PathBuf,
        /// Controller periods (s), comma-separated.
        #[arg(
            long,
            value_delimiter = ',',
            default_value = stability::DEFAULT_PERIODS
        )]
        periods: Vec<f64>,
        /// Filter cutoffs (Hz), comma-separated; "no filter" is always added.
        #[arg(long, value_delimiter = ',', default_value = stability::DEFAULT_CUTOFFS)]
        cutoffs: Vec<f64>,
        /// Filter forms, comma-separated: zoh_state, digital (one table each).
        #[arg(
            long,
            value_delimiter = ',',
            default_value = stability::DEFAULT_FORMS,
            value_parser = stability::parse_form
        )]
        forms: Vec<FilterFormName>,
        /// Couplings of the co-simulation master, comma-separated: sampled (alias native),
        /// ecos, libcosim, jacobi-N, exact (one set of tables each) [default: none, the
        /// scenario's own sampled loop].
        #[arg(long = "coupling", value_delimiter = ',', value_parser = parse_map_coupling)]
        couplings: Vec<teleop_sim::cosim::Coupling>,
        /// Duration of each run (s).
        #[arg(long, default_value_t = stability::DEFAULT_DURATION)]
        duration: f64,
        /// Start of the window where the position error must be small (s).
        /// (The exact continuous run still has max ‖Δx‖ = 0.055 m over t ≥ 1 s, hence 2 s.)
        #[arg(long, default_value_t = stability::DEFAULT_AFTER)]
        after: f64,
        /// Largest ‖Δx‖ (m) after AFTER for a stable run.
        #[arg(long, default_value_t = stability::DEFAULT_TOLERANCE)]
        tolerance: f64,
        /// Base scenario: a file or a shipped scenario's name [default: the shipped paper].
        #[arg(long, value_name = "FILE")]
        scenario: Option<PathBuf>,
    },
    /// Run a robustness sweep (distributions over scenario keys) on every core.
    #[command(
        long_about = "Run the sweep SWEEP.toml (a base scenario, fixed changes under \
        [set], and [[parameter]] distributions over any scenario key: uniform, normal, \
        log_uniform, list, grid; absolute or relative to the base value; see \
        sweeps/paper-robustness.toml) on every core (RAYON_NUM_THREADS to limit), with a \
        progress bar. Writes into DIR:\n\
        \n  runs.csv     one row per run: the drawn values, outcome (stable / diverged / \
        singular) with time and cause, post-settling metrics, converged, whether the theorem \
        conditions hold\
        \n  summary.md   failure rates, metric quantiles, converged share per parameter \
        quartile, how often the theorem conditions predict the outcome\
        \n  *.png        metric histograms, error vs parameter scatters, and the stability \
        map of a two-parameter grid\
        \n\nThe same file and seed give the same runs.csv on any number of threads. Finished \
        runs go to DIR/runs.journal as they end: run the same command again after an \
        interruption and it resumes, running only what is missing."
    )]
    Sweep {
        /// Sweep file (TOML).
        sweep: PathBuf,
        /// Output directory (created if missing; a journal in it is resumed).
        #[arg(long, short, value_name = "DIR")]
        out: PathBuf,
    },
    /// Run the scenario's three FMUs in the project's co-simulation master with a host's coupling.
    #[command(
        long_about = "Run the scenario's three FMUs (controller, master site, slave site) in \
        the project's co-simulation master with a host's coupling: `teleop run` of the scenario \
        with simulation.controller = \"fmu\", sites = \"fmu\", coupling = C and the FMUs of \
        FMU_DIR. Writes the same files as `teleop run` (trajectory.csv, summary.json, figures) \
        into DIR."
    )]
    RunFmus {
        /// Scenario: a TOML file, or the name of a shipped scenario (`teleop scenarios` lists
        /// them; an existing file of that name wins).
        scenario: PathBuf,
        /// How the FMUs exchange values: sampled (fmpy's container, the native sampled loop),
        /// ecos, libcosim (Jacobi with their initialization sweeps), jacobi-N (N input updates
        /// in initialization mode), all in sampled mode; exact (the loop solved: continuous
        /// mode) [default: the scenario's simulation.coupling, else its mode's default].
        #[arg(long, value_parser = parse_coupling)]
        coupling: Option<teleop_sim::cosim::Coupling>,
        /// Output directory: trajectory.csv, summary.json, figures [default: out/<scenario
        /// file name without .toml>-fmus].
        #[arg(long, short, value_name = "DIR")]
        out: Option<PathBuf>,
        #[command(flatten)]
        fmu_dir: FmuDirOption,
        #[command(flatten)]
        overrides: Overrides,
    },
    /// Export the scenario's system (controller, master site, slave site FMUs) as an SSP 1.0
    /// package for FMI hosts.
    #[command(
        long_about = "Export the scenario as an SSP 1.0 package FILE.ssp: SystemStructure.ssd \
        (the three FMUs, typed connectors, the connections with the sites' sensors listed \
        before the controller's commands, the DefaultExperiment with the scenario's duration \
        and the controller period as the step, libcosim's osp:FixedStepAlgorithm), one .ssv \
        parameter set per FMU named \"scenario\" with the scenario's start values, and the \
        FMUs under resources/ (read from FMU_DIR: dob_teleop.fmu, master_site.fmu, \
        slave_site.fmu; `cargo xtask package` builds them). It then prints the few lines \
        that run it in fmpy, Ecos and libcosim; the book's page docs/src/fmi/hosts.md has the \
        whole scripts.\n\
        \nA host runs the scenario as a sampled loop at the controller period, whatever its \
        mode. Before writing, the export runs it so in each host's coupling (fmpy's container: \
        sampled; Ecos, libcosim: Jacobi) and refuses a scenario that diverges in any of them, \
        such as a continuous-mode scenario without filters, naming the filter cutoffs the \
        stability map finds stable at that period; --force writes it anyway, with a warning."
    )]
    ExportSsp {
        /// Scenario: a TOML file, or the name of a shipped scenario (`teleop scenarios` lists
        /// them; an existing file of that name wins).
        scenario: PathBuf,
        /// The package to write.
        #[arg(long, short, value_name = "FILE.ssp")]
        out: PathBuf,
        #[command(flatten)]
        fmu_dir: FmuDirOption,
        /// Write the package even if the scenario diverges in a host's coupling.
        #[arg(long)]
        force: bool,
        #[command(flatten)]
        overrides: Overrides,
    },
}

fn execute(cli: Cli) -> Result<(), CliError> {
    match cli.command {
        Command::Scenarios { name: None } => print!("{}", shipped::listing()?),
        Command::Scenarios { name: Some(name) } => print!("{}", shipped::by_name(&name)?.text),
        Command::Run {
            scenario,
            out,
            animate,
            fps,
            speed,
            animate_duration,
            animate_size,
            trail,
            still,
            overrides,
        } => {
            let scenario = Source::resolve(&scenario)?;
            let out = out.unwrap_or_else(|| default_out(&scenario, ""));
            let any = outputs::load_any(&scenario, &overrides.set)?;
            let duration = any.settings().duration;
            let speed = match animate_duration {
                None => speed,
                Some(d) if d.is_finite() && d > 0.0 => duration / d,
                Some(d) => {
                    return Err(CliError::Option {
                        option: "animate-duration",
                        message: format!("{d} s must be positive and finite"),
                    });
                }
            };
            let arms = outputs::ArmsOutput {
                animate,
                still,
                options: animation::AnimationOptions {
                    fps,
                    speed,
                    width: animate_size.0,
                    height: animate_size.1,
                    trail,
                },
            };
            // Before the run: a bad option should not cost a simulation.
            arms.validate(duration)?;
            let bar = progress::simulated_time(duration, any.name());
            let mut arms_line = String::new();
            let mut files = match &any {
                Loaded::TwoLink(s) => {
                    let summary = outputs::run_to_dir_then(s, &out, &bar, |traj| {
                        arms_line = arms.write(&out, || outputs::animation_scene(s, traj))?;
                        Ok(())
                    })?;
                    print!("{}", report::run_table(&summary));
                    outputs::files_written(s)
                }
                Loaded::ThreeLink(s) => {
                    let summary = outputs::run_to_dir_then(s, &out, &bar, |traj| {
                        arms_line = arms.write(&out, || outputs::animation_scene_three(s, traj))?;
                        Ok(())
                    })?;
                    print!("{}", report::run_table(&summary));
                    outputs::files_written(s)
                }
            };
            print!("{arms_line}");
            files.extend(arms.files());
            println!("wrote {} in {}", files.join(", "), out.display());
        }
        Command::Paper {
            out,
            scenarios,
            overrides,
        } => {
            let sources = paper::sources(scenarios.as_deref())?;
            let study = paper::run(&sources, &out, &overrides.set)?;
            print!("{}", report::run_table(&study.with));
            print!("{}", report::run_table(&study.without));
            println!();
            print!("{}", study.table);
            println!("wrote {}", out.join("comparison.md").display());
        }
        Command::StabilityMap {
            out,
            periods,
            cutoffs,
            forms,
            couplings,
            duration,
            after,
            tolerance,
            scenario,
        } => {
            let source = match scenario {
                Some(path) => Source::resolve(&path)?,
                None => Source::Shipped(shipped::by_name("paper")?),
            };
            let base = match outputs::load_any(&source, &[])? {
                Loaded::TwoLink(s) => *s,
                Loaded::ThreeLink(_) => {
                    return Err(CliError::Scenario(stability::three_link_refusal(
                        &source.label(),
                    )));
                }
            };
            let settings = stability::MapSettings {
                periods,
                cutoffs,
                forms,
                couplings,
                duration,
                after,
                tolerance,
            };
            let (_, md) = stability::run(&base, &settings, &out)?;
            print!("{md}");
            println!(
                "wrote stability.csv, stability.md, stability.png in {}",
                out.display()
            );
        }
        Command::Sweep { sweep, out } => println!("{}", sweep::run(&sweep, &out)?),
        Command::RunFmus {
            scenario,
            coupling,
            out,
            fmu_dir,
            overrides,
        } => {
            let scenario = Source::resolve(&scenario)?;
            let out = out.unwrap_or_else(|| default_out(&scenario, "-fmus"));
            let fmus = FmuRun {
                scenario: &scenario,
                coupling,
                out: &out,
                fmu_dir: fmu_dir.resolve(),
            };
            match outputs::load_any(&scenario, &overrides.set)? {
                Loaded::TwoLink(s) => fmus.run::<2, TwoLink>(s.file)?,
                Loaded::ThreeLink(s) => fmus.run::<3, ThreeLink>(s.file)?,
            }
        }
        Command::ExportSsp {
            scenario,
            out,
            fmu_dir,
            force,
            overrides,
        } => {
            let dir = fmu_dir.resolve();
            let loaded = outputs::load_any(&Source::resolve(&scenario)?, &overrides.set)?;
            // Before the host runs: a missing FMU should not cost them.
            let fmus = match &loaded {
                Loaded::TwoLink(s) => dir.packaged::<2, TwoLink>(s.file.simulation.plant)?,
                Loaded::ThreeLink(s) => dir.packaged::<3, ThreeLink>(s.file.simulation.plant)?,
            };
            let checked = match host_guard::check(&loaded)? {
                host_guard::Verdict::Diverges(why) if !force => {
                    return Err(CliError::Export(why));
                }
                host_guard::Verdict::Diverges(why) => {
                    eprintln!("warning: written anyway (--force): {why}");
                    String::new()
                }
                host_guard::Verdict::Runs(runs) => host_guard::summary(&runs),
            };
            let (duration, period) = {
                let s = loaded.settings();
                (s.duration, s.controller_period)
            };
            match loaded {
                Loaded::TwoLink(s) => export::export_ssp(&s, &fmus, &out)?,
                Loaded::ThreeLink(s) => export::export_ssp(&s, &fmus, &out)?,
            }
            println!("wrote {}", out.display());
            print!(
                "{checked}{}",
                host_guard::how_to_run(&out, duration, period)
            );
        }
    }
    Ok(())
}

/// The output directory of a run without `--out`: `out/<file stem or shipped name><suffix>`
/// in the working directory (`teleop run paper` writes into `out/paper`).
fn default_out(scenario: &Source, suffix: &str) -> PathBuf {
    PathBuf::from("out").join(format!("{}{suffix}", scenario.stem()))
}

/// `teleop run-fmus`: `teleop run` with the three FMUs.
struct FmuRun<'a> {
    scenario: &'a Source,
    coupling: Option<teleop_sim::cosim::Coupling>,
    out: &'a std::path::Path,
    fmu_dir: FmuDir,
}

impl FmuRun<'_> {
    /// Runs `file` (of family `F`) with controller = "fmu", sites = "fmu", the coupling and
    /// the FMUs of the directory, validated again so that an inconsistent coupling is the
    /// same error naming the key.
    fn run<const N: usize, F: dispatch::Runs<N>>(
        &self,
        mut file: teleop_sim::scenario::ScenarioFile,
    ) -> Result<(), CliError> {
        use teleop_sim::scenario::{ControllerKind, CouplingName, SitesKind};
        let packaged = self.fmu_dir.packaged::<N, F>(file.simulation.plant)?;
        let sim = &mut file.simulation;
        sim.controller = ControllerKind::Fmu;
        sim.sites = SitesKind::Fmu;
        if let Some(c) = self.coupling {
            sim.coupling = Some(CouplingName(c));
        }
        sim.fmu = Some(packaged.controller);
        sim.master_site_fmu = Some(packaged.master);
        sim.slave_site_fmu = Some(packaged.slave);
        let s = file
            .build::<N, F>()
            .map_err(|e| CliError::Scenario(format!("{}: {e}", self.scenario.label())))?;
        let bar = progress::simulated_time(s.settings.duration, &s.file.name);
        let summary = outputs::run_to_dir(&s, self.out, &bar)?;
        print!("{}", report::run_table(&summary));
        let files = outputs::files_written(&s);
        println!("wrote {} in {}", files.join(", "), self.out.display());
        Ok(())
    }
}

/// A coupling of `stability-map --coupling`: those of [`parse_coupling`], and `native` for
/// `sampled` (the native sampled loop's coupling).
fn parse_map_coupling(text: &str) -> Result<teleop_sim::cosim::Coupling, String> {
    match text {
        "native" => Ok(teleop_sim::cosim::Coupling::Sampled),
        other => parse_coupling(other).map_err(|e| e.replace("(sampled,", "(sampled or native,")),
    }
}

/// A coupling by name (the names of `simulation.coupling`).
fn parse_coupling(text: &str) -> Result<teleop_sim::cosim::Coupling, String> {
    text.parse::<teleop_sim::scenario::CouplingName>()
        .map(|c| c.0)
}

/// `KEY=VALUE` of `--set`.
fn parse_override(text: &str) -> Result<Override, String> {
    text.parse()
}

/// `WIDTHxHEIGHT` in pixels.
fn parse_size(text: &str) -> Result<(u32, u32), String> {
    let bad = || format!("{text:?} is not WIDTHxHEIGHT in pixels, e.g. 800x400");
    let (w, h) = text.split_once(['x', 'X']).ok_or_else(bad)?;
    Ok((
        w.trim().parse().map_err(|_| bad())?,
        h.trim().parse().map_err(|_| bad())?,
    ))
}

fn main() -> ExitCode {
    match execute(Cli::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("teleop: error: {e}");
            ExitCode::from(e.exit_code())
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::CommandFactory;

    #[test]
    fn every_subcommand_has_its_own_short_and_long_description() {
        let cli = Cli::command();
        let mut seen = std::collections::BTreeSet::new();
        let mut count = 0;
        for sub in cli.get_subcommands() {
            let name = sub.get_name();
            let about = sub.get_about().map(|a| a.to_string()).unwrap_or_default();
            let long = sub
                .get_long_about()
                .map(|a| a.to_string())
                .unwrap_or_default();
            // `-h` shows the about in the command list: one line, one sentence.
            assert!(!about.is_empty(), "{name}: no about text");
            assert!(
                !about.contains('\n') && about.len() <= 110 && !about.trim_end().ends_with('.'),
                "{name}: the about is not one short line: {about:?}"
            );
            // `--help` shows the long text: there, and not the about again (nor it glued to
            // another text).
            assert!(long.len() > about.len(), "{name}: no long description");
            assert!(
                !long.contains(&about),
                "{name}: the long text repeats the about"
            );
            assert!(
                seen.insert(about.clone()),
                "{name}: the about of another command"
            );
            count += 1;
        }
        assert_eq!(
            count, 7,
            "scenarios, run, paper, stability-map, sweep, run-fmus, export-ssp"
        );
        // The top level: both arm families, not only the paper's two-link arms.
        let about = cli.get_about().unwrap().to_string();
        let long = cli.get_long_about().unwrap().to_string();
        for text in [&about, &long] {
            assert!(
                text.contains("two or three links") && !text.contains("two-link arms"),
                "{text}"
            );
        }
    }

    #[test]
    fn the_command_line_definition_is_consistent() {
        // clap's own checks: conflicting names, bad defaults, missing value names.
        Cli::command().debug_assert();
    }

    #[test]
    fn stability_defaults_are_the_briefs_grid() {
        let cli = Cli::try_parse_from(["teleop", "stability-map", "--out", "x"]).unwrap();
        match cli.command {
            Command::StabilityMap {
                periods,
                cutoffs,
                forms,
                duration,
                couplings,
                ..
            } => {
                assert_eq!(periods, vec![0.25e-3, 0.5e-3, 1e-3, 2e-3]);
                assert_eq!(cutoffs, vec![5.0, 10.0, 20.0, 30.0, 50.0, 100.0]);
                assert_eq!(
                    forms,
                    vec![FilterFormName::ZohState, FilterFormName::Digital]
                );
                assert_eq!(duration, 3.0);
                assert!(couplings.is_empty(), "{couplings:?}");
            }
            c => panic!("{c:?}"),
        }
    }

    #[test]
    fn an_unknown_filter_form_is_named() {
        let e = Cli::try_parse_from([
            "teleop",
            "stability-map",
            "--out",
            "x",
            "--forms",
            "bilinear",
        ])
        .unwrap_err()
        .to_string();
        assert!(
            e.contains("bilinear") && e.contains("zoh_state or digital"),
            "{e}"
        );
        let cli = Cli::try_parse_from([
            "teleop",
            "stability-map",
            "--out",
            "x",
            "--forms",
            "digital",
        ])
        .unwrap();
        match cli.command {
            Command::StabilityMap { forms, .. } => assert_eq!(forms, vec![FilterFormName::Digital]),
            c => panic!("{c:?}"),
        }
    }

    #[test]
    fn map_couplings_are_parsed_by_name() {
        use teleop_sim::cosim::Coupling;
        let parse = |list: &str| {
            Cli::try_parse_from(["teleop", "stability-map", "--out", "x", "--coupling", list])
        };
        match parse("native,ecos,libcosim,jacobi-1,exact,sampled")
            .unwrap()
            .command
        {
            Command::StabilityMap { couplings, .. } => assert_eq!(
                couplings,
                vec![
                    Coupling::Sampled,
                    Coupling::Jacobi { init_updates: 2 },
                    Coupling::Jacobi { init_updates: 3 },
                    Coupling::Jacobi { init_updates: 1 },
                    Coupling::Exact,
                    Coupling::Sampled,
                ]
            ),
            c => panic!("{c:?}"),
        }
        for bad in ["gauss-seidel", "jacobi-x", "jacobi"] {
            let e = parse(bad).unwrap_err().to_string();
            assert!(
                e.contains(bad) && e.contains("sampled or native, ecos, libcosim, exact"),
                "{bad}: {e}"
            );
        }
    }
}
