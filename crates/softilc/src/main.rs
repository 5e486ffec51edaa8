//! `softilc`: the command line of the softilc project.

use anyhow::{Context, Result};
use clap::{Parser, Subcommand};
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

/// `println!` that returns an error instead of panicking, and stops quietly when the reader
/// has gone (`softilc check … | head`).
macro_rules! out {
    ($($arg:tt)*) => {
        write_line(format_args!($($arg)*))?
    };
}

fn write_line(line: std::fmt::Arguments) -> Result<()> {
    use std::io::Write;
    let mut stdout = std::io::stdout().lock();
    match writeln!(stdout, "{line}") {
        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => std::process::exit(0),
        r => r.context("writing to stdout"),
    }
}

/// The exit codes, as `--help` shows them (the README's "Exit status" says the same).
const EXIT_STATUS: &str = "\
Exit status:
  0  done; softilc run: the scenario's controller converged (at every duration of a speed
     series); softilc sweep: every cell ran, whatever it converged to
  1  error: a file or plan refused (what softilc check refuses), the scenario's controller
     stopped with an error (a trial or an update failed, a device fault, Ctrl-C), any trial
     on the rig failed, a sweep cell that ran no trial, an output not written; the reason is
     on stderr, every controller's error with its name (also with --quiet)
  2  the command line itself is wrong (usage)
  3  softilc run: every trial ran, but the scenario's controller did not reach the tolerance
     within max_iterations
A scenario's variants are comparisons (the shipped `paper` variants do not converge by
design): each one's outcome is on stderr and in summary.json, not in the status.";

#[derive(Parser)]
#[command(
    name = "softilc",
    version,
    about = "Model, simulate and learn to control tendon-driven continuum soft robots",
    after_help = EXIT_STATUS
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Load and validate scenario files without running them: one line each (robot, samples,
    /// trials), or an error naming the file and field. It builds each run's plan (the twin,
    /// every controller's initial input) as `softilc run` does, so it refuses what a run would
    /// refuse before its first trial. Exits 1 if any file is refused.
    Check {
        /// Scenario files (RON).
        #[arg(required = true)]
        scenarios: Vec<PathBuf>,
        /// One JSON object per line instead of text (with `cost`, a relative run cost).
        #[arg(long)]
        json: bool,
        /// Also evaluate the paper's conditions on the model along the reference (Prop. 1 at
        /// rest and along q_d, Assumption 1's rank, Assumption 2's tensions, eq. (27)'s σ̄ on
        /// the model and the true plant), each with a verdict.
        #[arg(long)]
        certify: bool,
        /// With --certify: a failing condition fails the file (exit 1), for CI and hardware.
        #[arg(long, requires = "certify")]
        strict: bool,
    },
    /// List the robot files in a folder: degrees of freedom, inputs, tip position at rest.
    Robots {
        /// Folder of robot files (RON).
        #[arg(default_value = "scenarios/robots")]
        folder: PathBuf,
    },
    /// Write OUT/index.html: a Markdown results file as one self-contained page, linking the
    /// page of every run of the scenarios in SCENARIOS (and its sweeps/) found under OUT.
    Index {
        /// The Markdown file, e.g. docs/results.md.
        #[arg(long)]
        markdown: PathBuf,
        /// The scenarios folder whose runs to link.
        #[arg(long, default_value = "scenarios")]
        scenarios: PathBuf,
        /// The output folder the runs were written to.
        #[arg(default_value = "out")]
        out: PathBuf,
    },
    /// Write docs/results.md from the runs' and the shipped sweeps' summary.json under OUT:
    /// every run, the paper's claims checked, the speed series and the sweeps' tables.
    Results {
        /// The output folder the runs and sweeps were written to.
        #[arg(long, default_value = "out")]
        out: PathBuf,
        /// The scenarios folder whose runs to report.
        #[arg(long, default_value = "scenarios")]
        scenarios: PathBuf,
        /// The Markdown file to write, e.g. docs/results.md.
        #[arg(long)]
        markdown: PathBuf,
    },
    /// Evaluate the model of a robot at one state: M, C, G, K, D, A, tip pose and Jacobian, energies.
    Model {
        /// Robot file (RON), e.g. scenarios/robots/two-pcc-upright.ron.
        #[arg(long)]
        robot: PathBuf,
        /// Configuration q, comma separated (rad, m).
        #[arg(
            long,
            value_delimiter = ',',
            allow_hyphen_values = true,
            required = true
        )]
        q: Vec<f64>,
        /// Velocity q̇, comma separated (default zero).
        #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
        qdot: Option<Vec<f64>>,
        /// Actuator inputs u (N or N·m), comma separated; adds q̈ to the output.
        #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
        u: Option<Vec<f64>>,
        /// Print one JSON object instead of text.
        #[arg(long)]
        json: bool,
    },
    /// Record identification trials of an arm on its twin (docs/identify.md): static holds at
    /// several tension patterns, then a 0.1–4 Hz multisine on every tendon; one CSV per trial
    /// (t, q, q̇, applied tensions) and excitation.json in --out.
    Excite {
        /// Robot file the excitation is designed for (its tendons, limits, stiffness).
        robot: PathBuf,
        /// Output folder.
        #[arg(long)]
        out: PathBuf,
        /// Robot file of the arm recorded, if not the robot itself (a hidden truth to find).
        #[arg(long)]
        plant: Option<PathBuf>,
        /// Seconds of excitation in all.
        #[arg(long, default_value_t = 60.0)]
        duration: f64,
        /// Seed of the multisines' phases and the sensor noise.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// σ of white noise on the bend coordinates (rad), as the rig's IMU adds.
        #[arg(long, default_value_t = 0.0)]
        angle_noise: f64,
        /// Quantisation of δL (m), as the rig's encoders give it (15e-6 on the paper's rig).
        #[arg(long, default_value_t = 0.0)]
        dl_step: f64,
        /// Tension limits LO,HI (N).
        #[arg(long, value_delimiter = ',', default_values_t = [0.1, 100.0])]
        tension_limits: Vec<f64>,
        /// Tension every tendon keeps (N).
        #[arg(long, default_value_t = 2.0)]
        base_tension: f64,
        #[command(flatten)]
        hardware: HardwareArgs,
    },
    /// Fit a robot file's physical parameters to recorded trials by equation error (docs/
    /// identify.md): prints each with its standard error, refuses what the data cannot
    /// separate, validates on held-out trials, and writes the fitted robot file.
    Identify {
        /// Folders of trials (from `softilc excite`, or the rig in the same format).
        #[arg(required = true)]
        data: Vec<PathBuf>,
        /// The robot file the fit starts from; its other values stay.
        #[arg(long)]
        robot: PathBuf,
        /// Parameters to fit, comma separated: kappa, d, kappa_dl, d_dl, mass, tendon_radius
        /// (segments[i].NAME on a robot of several segments).
        #[arg(long, value_delimiter = ',', required = true)]
        free: Vec<String>,
        /// The fitted robot file to write.
        #[arg(long)]
        out: PathBuf,
        /// Folders of held-out trials: fit % per coordinate, and a figure each.
        #[arg(long)]
        validate: Vec<PathBuf>,
        /// Savitzky–Golay half-width (samples) and degree, HALF,DEGREE.
        #[arg(long, value_delimiter = ',', default_values_t = [25, 6])]
        smoothing: Vec<usize>,
        /// The equations integrated over windows of this many samples.
        #[arg(long, default_value_t = 100)]
        window: usize,
        /// Refuse a parameter whose relative standard error is above this.
        #[arg(long, default_value_t = 0.1)]
        max_uncertainty: f64,
        /// Also fit a constant force on every δL row: for data from the rig (or the emulators),
        /// whose δL is measured from a calibration that rests on the start model. Gravity's
        /// force is then constant too: fix the mass (weigh the arm) and leave it out of --free.
        #[arg(long)]
        dl_offset: bool,
        /// Take a held input's delay as excitation.json's `input_delay` (the host's measure)
        /// instead of fitting it (the default for data from the rig: the devices' own latency
        /// is not in the host's clock, and a delay unmodelled reads as damping).
        #[arg(long)]
        fixed_delay: bool,
        /// Refine the equation-error estimate by output error: Levenberg–Marquardt on the
        /// twin's simulation of the recorded inputs (seconds per iteration for a minute of
        /// data; docs/identify.md).
        #[arg(long)]
        output_error: bool,
    },
    /// The loop closed on the twin (`cargo xtask identify NAME`): excite the scenario's
    /// plant.robot with the rig's sensing, fit the scenario's robot file to it, and learn the
    /// scenario with the nominal, the fitted and the true model; summary.json in --out.
    IdentifyStudy {
        /// Scenario whose plant.robot is the arm to find, e.g. scenarios/identify/disturbance.ron.
        scenario: PathBuf,
        /// Output folder.
        #[arg(long)]
        out: PathBuf,
        /// σ of the IMU noise on the bends (rad).
        #[arg(long, default_value_t = 0.005)]
        angle_noise: f64,
        /// Encoder quantisation of δL (m).
        #[arg(long, default_value_t = 15e-6)]
        dl_step: f64,
    },
    /// Run a scenario (RON) on its simulated twin: learning runs, PD baseline, results in --out.
    #[command(after_help = EXIT_STATUS)]
    Run {
        /// Scenario file, e.g. scenarios/disturbance.ron.
        scenario: PathBuf,
        /// Output folder (summary.json, traces/).
        #[arg(long)]
        out: PathBuf,
        /// No progress output.
        #[arg(long)]
        quiet: bool,
        /// No figures and no page: summary.json (and the traces) only.
        #[arg(long)]
        no_figures: bool,
        /// No trial traces on the simulated twin (traces/): summary.json keeps every trial's
        /// figures. A run on the rig always keeps them.
        #[arg(long)]
        no_traces: bool,
        /// Refuse the run before trial 0 if a condition of its certificate fails (`softilc
        /// check --certify` shows them); without, a failing condition is a warning.
        #[arg(long)]
        strict: bool,
        #[command(flatten)]
        hardware: HardwareArgs,
    },
    /// Run a sweep (RON): its scenarios over a grid of overrides, named cases or Monte Carlo
    /// samples, one cell per run, cells side by side; summary.json, table.md, figures,
    /// index.html and cells/ in --out. Or write it for a SLURM cluster (--emit slurm DIR), and
    /// merge what the cluster finished (softilc sweep collect DIR).
    #[command(after_help = EXIT_STATUS)]
    Sweep(SweepArgs),
    /// Emulate the rig's devices on two pseudo-terminals, backed by the simulated arm: prints
    /// `motors /dev/pts/N` and `imu /dev/pts/M`, then answers until interrupted.
    Emulate {
        /// Robot file (RON) of the simulated arm (one tendon-driven segment).
        #[arg(long, default_value = "scenarios/robots/rig-delta-pcc.ron")]
        robot: PathBuf,
        /// Fault of the motor bus, KIND@SECONDS[xCOUNT] (KIND: garbage, drop, truncate, crc,
        /// hardware-error, silence).
        #[arg(long)]
        motor_fault: Option<String>,
        /// Fault of the IMU, as --motor-fault.
        #[arg(long)]
        imu_fault: Option<String>,
        /// Rig file (RON) to emulate: motor ids, models, spools, winding directions, IMU
        /// [default: the shipped scenarios/rigs/paper-rig.ron].
        #[arg(long)]
        rig: Option<PathBuf>,
        /// IMU mounting on the tip: rotation vector RX,RY,RZ (rad) of the sensor in the tip
        /// frame [default: the rig file's `imu.mount`].
        #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
        imu_mount: Option<Vec<f64>>,
        /// Standard deviation of the IMU's orientation noise (rad).
        #[arg(long, default_value_t = 0.0)]
        imu_noise: f64,
    },
    /// Talk to the rig's devices directly.
    Hw {
        #[command(subcommand)]
        command: HwCommand,
    },
}

#[derive(clap::Args)]
#[command(args_conflicts_with_subcommands = true, subcommand_negates_reqs = true)]
struct SweepArgs {
    #[command(subcommand)]
    command: Option<SweepCommand>,
    /// Sweep file, e.g. scenarios/sweeps/track-gains.ron.
    #[arg(required = true)]
    sweep: Option<PathBuf>,
    /// Output folder (summary.json, table.md, heatmap-SCENARIO.{png,svg} or
    /// histogram-SCENARIO.{png,svg}, samples.csv, index.html, robots/, cells/).
    #[arg(long, required_unless_present = "emit")]
    out: Option<PathBuf>,
    /// Cells run at once (default: one per core).
    #[arg(long)]
    jobs: Option<usize>,
    /// Keep every cell whose folder in --out holds a finished run of the same scenario file
    /// (a sweep that was killed, or one a cluster ran in part); run the others afresh.
    #[arg(long, requires = "out")]
    resume: bool,
    /// Each cell also draws its figures and page (off by default: they cost more than a
    /// short cell's simulation).
    #[arg(long)]
    figures: bool,
    /// Each cell also writes its trial traces (traces/; off by default).
    #[arg(long)]
    traces: bool,
    /// Write the sweep for a cluster instead of running it: `--emit slurm DIR` writes every
    /// cell's scenario file under DIR and DIR/sweep.sbatch, one job array running `softilc
    /// run` on each cell; submit it with sbatch, then `softilc sweep collect DIR`.
    #[arg(long, num_args = 2, value_names = ["ENGINE", "DIR"], conflicts_with_all = ["out", "jobs"])]
    emit: Option<Vec<String>>,
    /// With --emit: cells each array task runs in turn (default: as few as keep the array
    /// within 1000 tasks, SLURM's default MaxArraySize).
    #[arg(long, requires = "emit")]
    cells_per_task: Option<usize>,
    /// No line per finished cell.
    #[arg(long)]
    quiet: bool,
}

#[derive(Subcommand)]
enum SweepCommand {
    /// Merge the finished cells of a sweep folder (written by --emit slurm, or a local sweep's
    /// --out) into its summary.json, table.md, figures and index.html, as a local sweep writes
    /// them. Exits 1, naming them and the array tasks to resubmit, if any cell has not finished.
    Collect {
        /// The sweep folder.
        dir: PathBuf,
    },
}

#[derive(clap::Args)]
struct HardwareArgs {
    /// Run the trials through the emulated devices (the whole hardware path, in this process).
    #[arg(long, conflicts_with_all = ["port", "imu"])]
    emulated: bool,
    /// The motors' serial port: run the trials on the real rig.
    #[arg(long, requires = "imu")]
    port: Option<String>,
    /// The IMU's serial port.
    #[arg(long, requires = "port")]
    imu: Option<String>,
    /// With --emulated: a fault of the motor bus, KIND@SECONDS[xCOUNT].
    #[arg(long, requires = "emulated")]
    motor_fault: Option<String>,
    /// With --emulated: a fault of the IMU, KIND@SECONDS[xCOUNT].
    #[arg(long, requires = "emulated")]
    imu_fault: Option<String>,
    /// IMU mounting on the tip: rotation vector RX,RY,RZ (rad) of the sensor in the tip
    /// frame [default: the rig file's `imu.mount`].
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
    imu_mount: Option<Vec<f64>>,
    /// Rig file (RON): motor ids, models, spools, winding directions, IMU [default: the
    /// shipped scenarios/rigs/paper-rig.ron].
    #[arg(long)]
    rig: Option<PathBuf>,
}

/// The rig file at `path`, or the shipped paper rig.
fn load_rig(path: Option<&std::path::Path>) -> Result<softilc_files::Rig> {
    match path {
        Some(p) => Ok(softilc_files::load_rig(p)?),
        None => Ok(softilc_files::paper_rig()),
    }
}

/// The IMU mounting: `--imu-mount` if given, else the rig file's.
fn mount_or(values: Option<&[f64]>, rig: &softilc_files::Rig) -> Result<[f64; 3]> {
    match values {
        Some(v) => mount(v),
        None => {
            let m = rig.spec.imu.mount;
            Ok([m.0, m.1, m.2])
        }
    }
}

fn mount(values: &[f64]) -> Result<[f64; 3]> {
    match values {
        [x, y, z] if values.iter().all(|v| v.is_finite()) => Ok([*x, *y, *z]),
        _ => anyhow::bail!("--imu-mount needs three finite numbers RX,RY,RZ (rad), got {values:?}"),
    }
}

#[derive(Subcommand)]
enum HwCommand {
    /// List the motors on a bus: id, model, firmware, return delay, mode; and the latency
    /// timer; then a rig-file draft of what answered.
    Scan {
        /// Serial port of the motors.
        #[arg(long)]
        port: String,
        /// Rig file whose bus baud rate to use [default: the paper rig's 1 Mbps].
        #[arg(long)]
        rig: Option<PathBuf>,
        /// Highest id to try.
        #[arg(long, default_value_t = 20)]
        max_id: u8,
    },
    /// Ping one motor.
    Ping {
        /// Serial port of the motors.
        #[arg(long)]
        port: String,
        /// Rig file whose bus baud rate to use [default: the paper rig's 1 Mbps].
        #[arg(long)]
        rig: Option<PathBuf>,
        /// Motor id.
        #[arg(long)]
        id: u8,
    },
    /// Calibrate with the arm at rest and straight: IMU attitude and pulley angles, as JSON.
    Calibrate {
        /// Serial port of the motors.
        #[arg(long)]
        port: String,
        /// Serial port of the IMU.
        #[arg(long)]
        imu: String,
        /// Scenario whose robot, pre-tension and tension limits to use.
        #[arg(long, default_value = "scenarios/disturbance.ron")]
        scenario: PathBuf,
        /// Where to write the calibration (JSON).
        #[arg(long, default_value = "out/rig-calibration.json")]
        out: PathBuf,
        /// Rig file (RON) [default: the shipped scenarios/rigs/paper-rig.ron].
        #[arg(long)]
        rig: Option<PathBuf>,
    },
}

/// Parses KIND@SECONDS[xCOUNT].
fn fault(spec: &str) -> Result<hardware::FaultPlan> {
    let (kind, rest) = spec
        .split_once('@')
        .with_context(|| format!("fault `{spec}`: expected KIND@SECONDS[xCOUNT]"))?;
    let kind = hardware::FaultKind::named(kind).with_context(|| {
        let names: Vec<&str> = hardware::FaultKind::ALL.iter().map(|k| k.name()).collect();
        format!(
            "fault `{spec}`: unknown kind `{kind}` ({})",
            names.join(", ")
        )
    })?;
    let (seconds, count) = match rest.split_once('x') {
        Some((s, c)) => (
            s,
            Some(
                c.parse::<u32>()
                    .with_context(|| format!("fault `{spec}`: count `{c}`"))?,
            ),
        ),
        None => (rest, None),
    };
    let seconds: f64 = seconds
        .parse()
        .with_context(|| format!("fault `{spec}`: seconds `{seconds}`"))?;
    if !(seconds.is_finite() && seconds >= 0.0) {
        anyhow::bail!("fault `{spec}`: seconds must be >= 0");
    }
    Ok(hardware::FaultPlan {
        kind,
        after: std::time::Duration::from_secs_f64(seconds),
        count,
    })
}

impl HardwareArgs {
    fn target(&self) -> Result<Option<softilc::HardwareTarget>> {
        if !(self.emulated || self.port.is_some()) {
            if self.rig.is_some() || self.imu_mount.is_some() {
                anyhow::bail!(
                    "--rig and --imu-mount describe hardware: give --emulated or --port P --imu I too"
                );
            }
            return Ok(None);
        }
        let rig = load_rig(self.rig.as_deref())?;
        let imu_mount = mount_or(self.imu_mount.as_deref(), &rig)?;
        if self.emulated {
            return Ok(Some(softilc::HardwareTarget::Emulated {
                motor_fault: self.motor_fault.as_deref().map(fault).transpose()?,
                imu_fault: self.imu_fault.as_deref().map(fault).transpose()?,
                imu_mount,
                rig,
            }));
        }
        Ok(match (&self.port, &self.imu) {
            (Some(motors), Some(imu)) => Some(softilc::HardwareTarget::Rig {
                motors: motors.clone(),
                imu: imu.clone(),
                imu_mount,
                rig,
            }),
            _ => None,
        })
    }
}

/// A flag set on Ctrl-C or SIGTERM.
fn interrupt_flag() -> Result<Arc<AtomicBool>> {
    let flag = Arc::new(AtomicBool::new(false));
    let set = flag.clone();
    ctrlc::set_handler(move || set.store(true, Ordering::SeqCst))
        .context("installing the Ctrl-C handler")?;
    Ok(flag)
}

/// What `softilc check` reports of one scenario.
#[derive(serde::Serialize)]
struct ScenarioCheck {
    file: String,
    scenario: String,
    robot: String,
    dof: usize,
    inputs: usize,
    samples: usize,
    /// Learning runs (the controller and its variants) and a PD baseline.
    controllers: usize,
    baseline: bool,
    max_iterations: usize,
    speed_series: usize,
    /// samples × trials × series × dof²: only to order runs, longest first.
    cost: usize,
    /// With --certify: the paper's conditions, each with its verdict.
    #[serde(skip_serializing_if = "Option::is_none")]
    certificate: Option<softilc::CertificateSummary>,
    /// With --certify: the same for each variant controller (its own eq. 27; `--strict` does
    /// not look at these: a variant is a comparison, not the run).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    variant_certificates: Vec<softilc::CertificateSummary>,
    /// With --certify: the conditions --strict refuses at a speed series' other durations.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    refused_in_series: Vec<String>,
}

fn check(path: &std::path::Path, certify: bool) -> Result<ScenarioCheck> {
    let s = softilc::load_scenario(path)?;
    // The plans `softilc run` builds before its first trial: on the twin (the rig's are its
    // first controller's), at each duration of a speed series.
    let plan = s.plan(softilc::Target::Twin)?;
    // With --certify, what --strict refuses at any duration of a speed series, too.
    let mut refused = Vec::new();
    for &duration in &s.spec.speed_series {
        let retimed = s.with_duration(duration)?;
        let retimed_plan = retimed.plan(softilc::Target::Twin)?;
        if certify {
            let c = softilc::certify(&retimed, &retimed_plan);
            refused.extend((c.refused().iter()).map(|r| format!("t_f = {duration} s: {}", r.name)));
        }
    }
    // Every controller's at once (the model along the path evaluated once for all).
    let certificates = match certify {
        true => softilc::certify_all(&s, &plan).0,
        false => Vec::new(),
    };
    // As many as a trial has (both ends of the reference included).
    let samples = plan.reference.len();
    let controllers = s.controllers().len();
    let baseline = s.baseline().is_some();
    let trials = controllers * s.spec.stop.max_iterations + usize::from(baseline);
    let series = s.spec.speed_series.len().max(1);
    let dof = s.robot.model.dof();
    Ok(ScenarioCheck {
        file: path.display().to_string(),
        scenario: s.spec.name.clone(),
        robot: s.robot.name.clone(),
        dof,
        inputs: s.robot.model.inputs(),
        samples,
        controllers,
        baseline,
        max_iterations: s.spec.stop.max_iterations,
        speed_series: s.spec.speed_series.len(),
        cost: samples * trials * series * dof * dof,
        certificate: certificates.first().cloned(),
        variant_certificates: certificates.into_iter().skip(1).collect(),
        refused_in_series: refused,
    })
}

fn robots(folder: &std::path::Path) -> Result<()> {
    let paths = softilc::ron_files(folder)?;
    out!("{:<30} {:>3} {:>3}  tip at rest (m)", "robot", "n", "m");
    for path in paths {
        let robot = softilc::load_robot(&path)?;
        let q = vec![0.0; robot.model.dof()];
        let tip = robot.model.chain().tip_pose(&q).position;
        out!(
            "{:<30} {:>3} {:>3}  [{:.4}, {:.4}, {:.4}]",
            robot.name,
            robot.model.dof(),
            robot.model.inputs(),
            tip.x,
            tip.y,
            tip.z
        );
    }
    Ok(())
}

/// Runs the command: what it ended with (an `Err` is an error, exit 1).
fn run(cli: Cli) -> Result<softilc::Outcome> {
    let done = |result: Result<()>| result.map(|()| softilc::Outcome::Done);
    match cli.command {
        Command::Check {
            scenarios,
            json,
            certify,
            strict,
        } => done(check_all(&scenarios, json, certify, strict)),
        Command::Robots { folder } => done(robots(&folder)),
        Command::Index {
            markdown,
            scenarios,
            out,
        } => {
            let page = softilc::write_results_index(&markdown, &scenarios, &out)?;
            eprintln!("wrote {}", page.display());
            Ok(softilc::Outcome::Done)
        }
        Command::Results {
            out,
            scenarios,
            markdown,
        } => {
            let text = softilc_report::results_markdown(&out, &scenarios)?;
            softilc_files::write_atomically(&markdown, text.as_bytes())?;
            eprintln!("wrote {}", markdown.display());
            Ok(softilc::Outcome::Done)
        }
        Command::Model {
            robot,
            q,
            qdot,
            u,
            json,
        } => done(model(&robot, &q, qdot.as_deref(), u.as_deref(), json)),
        Command::Emulate {
            robot,
            motor_fault,
            imu_fault,
            rig,
            imu_mount,
            imu_noise,
        } => done(emulate(
            &robot,
            motor_fault,
            imu_fault,
            &load_rig(rig.as_deref())?,
            imu_mount.as_deref(),
            imu_noise,
        )),
        Command::Excite {
            robot,
            out,
            plant,
            duration,
            seed,
            angle_noise,
            dl_step,
            tension_limits,
            base_tension,
            hardware,
        } => done((|| {
            let [lo, hi] = tension_limits[..] else {
                anyhow::bail!("--tension-limits needs LO,HI (N), got {tension_limits:?}");
            };
            softilc::excite(&softilc::ExciteArgs {
                robot,
                plant,
                out,
                duration,
                seed,
                sensing: softilc::Sensing {
                    angle_noise,
                    dl_step,
                },
                tension_limits: (lo, hi),
                base_tension,
                hardware: hardware
                    .target()?
                    .map(|target| interrupt_flag().map(|flag| (target, flag)))
                    .transpose()?,
            })
        })()),
        Command::Identify {
            data,
            robot,
            free,
            out,
            validate,
            smoothing,
            window,
            max_uncertainty,
            dl_offset,
            fixed_delay,
            output_error,
        } => done((|| {
            let [half, degree] = smoothing[..] else {
                anyhow::bail!("--smoothing needs HALF,DEGREE, got {smoothing:?}");
            };
            if window < 2 {
                anyhow::bail!("--window needs at least 2 samples, got {window}");
            }
            softilc::identify(&softilc::IdentifyRequest {
                data,
                robot,
                free,
                out,
                validate,
                smoothing: (half, degree),
                options: identify::FitOptions {
                    form: identify::Form::Integrated {
                        window,
                        stride: (window / 10).max(1),
                    },
                    max_relative_error: max_uncertainty,
                    constant_forces: Vec::new(),
                    fit_input_delay: !fixed_delay,
                },
                dl_offset,
                output_error: output_error.then_some(softilc::OUTPUT_ERROR_ITERATIONS),
            })
            .map(|_| ())
        })()),
        Command::IdentifyStudy {
            scenario,
            out,
            angle_noise,
            dl_step,
        } => done(
            softilc::identification_study(
                &scenario,
                &out,
                softilc::Sensing {
                    angle_noise,
                    dl_step,
                },
            )
            .map(|_| ()),
        ),
        Command::Hw { command } => done(softilc::hw_command(
            hw_request(command)?,
            &*interrupt_flag()?,
        )),
        Command::Sweep(args) => sweep_command(args),
        Command::Run {
            scenario,
            out,
            quiet,
            no_figures,
            no_traces,
            strict,
            hardware,
        } => run_scenario(
            &scenario,
            RunFlags {
                out,
                quiet,
                figures: !no_figures,
                traces: !no_traces,
                strict,
            },
            &hardware,
        ),
    }
}

/// `softilc check`: every file checked (and certified, if asked), the failures counted.
fn check_all(scenarios: &[PathBuf], json: bool, certify: bool, strict: bool) -> Result<()> {
    let mut failed = 0;
    for path in scenarios {
        match check(path, certify) {
            Ok(c) => {
                if json {
                    out!(
                        "{}",
                        serde_json::to_string(&c).context("serialising the check")?
                    );
                } else {
                    out!(
                        "{}: ok: {} on {} ({} dof, {} inputs), {} samples, {} controller(s){} × {} trials",
                        c.file,
                        c.scenario,
                        c.robot,
                        c.dof,
                        c.inputs,
                        c.samples,
                        c.controllers,
                        if c.baseline { " and PD" } else { "" },
                        c.max_iterations
                    );
                    if let Some(certificate) = &c.certificate {
                        out!(
                            "{}: {}\n{}",
                            c.file,
                            certificate.line(),
                            certificate.text().trim_end()
                        );
                    }
                    for variant in &c.variant_certificates {
                        out!(
                            "{}: variant {}: {}",
                            c.file,
                            variant.controller,
                            variant.line()
                        );
                    }
                }
                let refused = c.certificate.as_ref().map_or(0, |k| k.refused().len())
                    + c.refused_in_series.len();
                if strict && refused > 0 {
                    failed += 1;
                    eprintln!(
                        "error: {}: --strict: {refused} condition(s) of the certificate fail or could not be evaluated{}",
                        c.file,
                        match c.refused_in_series.as_slice() {
                            [] => String::new(),
                            series => format!(" ({})", series.join(", ")),
                        }
                    );
                }
            }
            Err(e) => {
                failed += 1;
                eprintln!("error: {e:#}");
            }
        }
    }
    if failed > 0 {
        anyhow::bail!(
            "{failed} of {} scenario(s) failed the check",
            scenarios.len()
        );
    }
    Ok(())
}

/// `softilc model`: one evaluation, as text or JSON.
fn model(
    robot: &std::path::Path,
    q: &[f64],
    qdot: Option<&[f64]>,
    u: Option<&[f64]>,
    json: bool,
) -> Result<()> {
    let robot = softilc::load_robot(robot)?;
    let report = softilc::evaluate(&robot, q, qdot, u)
        .with_context(|| format!("evaluating robot {}", robot.name))?;
    if json {
        out!(
            "{}",
            serde_json::to_string(&report).context("serialising the report")?
        );
    } else {
        out!("{}", report.to_text().trim_end());
    }
    Ok(())
}

/// `softilc emulate`: the devices on pseudo-terminals until Ctrl-C.
fn emulate(
    robot: &std::path::Path,
    motor_fault: Option<String>,
    imu_fault: Option<String>,
    rig: &softilc_files::Rig,
    imu_mount: Option<&[f64]>,
    imu_noise: f64,
) -> Result<()> {
    let stop = interrupt_flag()?;
    let faults = (
        motor_fault.as_deref().map(fault).transpose()?,
        imu_fault.as_deref().map(fault).transpose()?,
    );
    if !(imu_noise.is_finite() && imu_noise >= 0.0) {
        anyhow::bail!("--imu-noise must be a standard deviation >= 0 (rad), got {imu_noise}");
    }
    let m = mount_or(imu_mount, rig)?;
    let mounting = rig::ImuMounting {
        sensor_in_tip: nalgebra::UnitQuaternion::from_scaled_axis(nalgebra::Vector3::from(m)),
        noise: imu_noise,
        ..rig::ImuMounting::default()
    };
    softilc::emulate(robot, rig, faults, mounting, &stop)
}

fn hw_request(command: HwCommand) -> Result<softilc::HwRequest> {
    Ok(match command {
        HwCommand::Scan { port, rig, max_id } => softilc::HwRequest::Scan {
            port,
            baud: load_rig(rig.as_deref())?.spec.motors.baud,
            max_id,
        },
        HwCommand::Ping { port, rig, id } => softilc::HwRequest::Ping {
            port,
            baud: load_rig(rig.as_deref())?.spec.motors.baud,
            id,
        },
        HwCommand::Calibrate {
            port,
            imu,
            scenario,
            out,
            rig,
        } => softilc::HwRequest::Calibrate {
            port,
            imu,
            scenario,
            out,
            rig: Box::new(load_rig(rig.as_deref())?),
        },
    })
}

/// `softilc sweep`: run, emit or collect.
fn sweep_command(args: SweepArgs) -> Result<softilc::Outcome> {
    if let Some(SweepCommand::Collect { dir }) = args.command {
        return collect(&dir);
    }
    let file = args.sweep.context("a sweep file is needed")?;
    if let Some(emit) = &args.emit {
        let [engine, dir] = emit.as_slice() else {
            anyhow::bail!("--emit takes an engine and a folder: --emit slurm DIR");
        };
        if engine != "slurm" {
            anyhow::bail!("--emit {engine:?}: the engine it writes for is slurm");
        }
        let sweep = softilc::load_sweep(&file)?;
        let emitted = softilc::emit_slurm(
            &sweep,
            &softilc::SlurmOptions {
                dir: PathBuf::from(dir),
                softilc: std::env::current_exe().context("finding this softilc")?,
                cells_per_task: args.cells_per_task,
                traces: args.traces,
                figures: args.figures,
            },
        )?;
        if !args.quiet {
            eprintln!(
                "{}: {} cells as {} array task(s) of {} cell(s); submit with `sbatch {}`, then `softilc sweep collect {}`",
                sweep.spec.name,
                emitted.cells,
                emitted.tasks,
                emitted.cells_per_task,
                emitted.script.display(),
                emitted.dir.display()
            );
        }
        return Ok(softilc::Outcome::Done);
    }
    let out = args.out.context("--out is needed")?;
    if args.jobs == Some(0) {
        anyhow::bail!("--jobs must be at least 1");
    }
    let sweep = softilc::load_sweep(&file)?;
    let mut options = softilc::SweepOptions::new(out.clone());
    options.quiet = args.quiet;
    options.resume = args.resume;
    options.figures = args.figures;
    options.traces = args.traces;
    if let Some(jobs) = args.jobs {
        options.jobs = jobs;
    }
    let summary = softilc::run_sweep(&sweep, &options)?;
    report_cells(&summary);
    if !args.quiet {
        let converged = summary.cells.iter().filter(|c| c.converged).count();
        let stopped = summary.cells.iter().filter(|c| c.error.is_some()).count();
        let kept = match summary.reused {
            0 => String::new(),
            n => format!(", {n} kept from before"),
        };
        eprintln!(
            "{}: {} cells ({converged} converged, {stopped} stopped{kept}) in {:.1} s on {} jobs; results in {}",
            summary.sweep,
            summary.cells.len(),
            summary.wall_time,
            summary.jobs,
            out.display()
        );
        print_monte_carlo(&summary);
    }
    Ok(softilc::Outcome::of_sweep(&summary))
}

/// Every cell that ran no trial, with its error (also when quiet).
fn report_cells(summary: &softilc::SweepSummary) {
    for c in &summary.cells {
        if let (Some(e), 0) = (&c.error, c.iterations) {
            eprintln!(
                "{}: cell {} {}: error: {e}",
                summary.sweep, c.scenario, c.cell
            );
        }
    }
}

/// A Monte Carlo sweep's result per scenario, one line each.
fn print_monte_carlo(summary: &softilc::SweepSummary) {
    for m in &summary.monte_carlo {
        let (Some(fraction), Some((low, high))) = (m.fraction, m.interval) else {
            continue;
        };
        let iterations = m.iterations.map_or("—".to_owned(), |q| {
            format!("median {}, 95 % ≤ {}", q.median, q.p95)
        });
        eprintln!(
            "{}: {}: {} of {} converged ({:.1} %, 95 % interval {:.2} … {:.2} %); iterations to tolerance {iterations}",
            summary.sweep,
            m.scenario,
            m.converged,
            m.finished,
            100.0 * fraction,
            100.0 * low,
            100.0 * high
        );
    }
}

/// `softilc sweep collect DIR`.
fn collect(dir: &std::path::Path) -> Result<softilc::Outcome> {
    let collected = softilc::collect_sweep(dir)?;
    let summary = &collected.summary;
    report_cells(summary);
    let missing: Vec<&softilc::CellSummary> = summary.cells.iter().filter(|c| !c.done).collect();
    eprintln!(
        "{}: {} of {} cells collected into {}",
        summary.sweep,
        summary.cells.len() - missing.len(),
        summary.cells.len(),
        dir.join("summary.json").display()
    );
    print_monte_carlo(summary);
    if missing.is_empty() {
        return Ok(softilc::Outcome::of_sweep(summary));
    }
    let names: Vec<String> = (missing.iter().take(5))
        .map(|c| format!("{} {}", c.scenario, c.cell))
        .collect();
    let more = match missing.len() {
        n if n > 5 => format!(" and {} more", n - 5),
        _ => String::new(),
    };
    let resubmit = match collected.unfinished_tasks.as_slice() {
        [] => String::new(),
        tasks => format!(
            "; resubmit their tasks with `sbatch --array={} {}`",
            tasks
                .iter()
                .map(|t| t.to_string())
                .collect::<Vec<_>>()
                .join(","),
            dir.join(softilc::SLURM_SCRIPT).display()
        ),
    };
    anyhow::bail!(
        "{} cell(s) have no finished run: {}{more}{resubmit}",
        missing.len(),
        names.join(", ")
    )
}

/// Where a run goes and what it writes.
struct RunFlags {
    out: PathBuf,
    quiet: bool,
    figures: bool,
    traces: bool,
    strict: bool,
}

/// `softilc run`: a scenario (or its speed series) on the twin or the rig.
fn run_scenario(
    file: &std::path::Path,
    flags: RunFlags,
    hardware: &HardwareArgs,
) -> Result<softilc::Outcome> {
    let RunFlags {
        out,
        quiet,
        figures,
        traces,
        strict,
    } = flags;
    let scenario = softilc::load_scenario(file)?;
    let target = hardware.target()?;
    let interrupt = if target.is_some() {
        interrupt_flag()?
    } else {
        Arc::new(AtomicBool::new(false))
    };
    if target.is_some() && !scenario.spec.speed_series.is_empty() {
        anyhow::bail!("speed series run on the simulated twin only");
    }
    let options = softilc::RunOptions {
        out: out.clone(),
        quiet,
        hardware: target,
        interrupt,
        figures,
        traces,
        strict,
    };
    if !scenario.spec.speed_series.is_empty() {
        let series = softilc::run_speed_series(&scenario, &options)?;
        if !quiet {
            print_speed_series(&series);
        }
        return Ok(softilc::Outcome::of_speed_series(&series));
    }
    let summary = softilc::run_scenario(&scenario, &options)?;
    let outcome = softilc::Outcome::of_run(&summary);
    if !quiet {
        let last = summary.per_iteration().last().map_or(f64::NAN, |r| r.rms);
        let controller = summary.controller().map_or("", |r| r.controller.as_str());
        eprintln!(
            "{}: {} after {} iterations (RMS {last:.5}); results in {}",
            summary.scenario,
            match outcome {
                softilc::Outcome::Done => "converged".to_owned(),
                softilc::Outcome::NotConverged => "not converged".to_owned(),
                softilc::Outcome::Error => format!("{controller} stopped with an error"),
            },
            summary.iterations(),
            out.display()
        );
    }
    Ok(outcome)
}

fn print_speed_series(series: &softilc::SpeedSeriesSummary) {
    for p in &series.speed_series {
        eprintln!(
            "{}: t_f = {} s: {} after {} iterations (RMS {:.5}, PD {:.5})",
            series.scenario,
            p.duration,
            if p.converged {
                "converged"
            } else if p.error.is_some() {
                "stopped with an error"
            } else {
                "not converged"
            },
            p.iterations,
            p.rms_final.unwrap_or(f64::NAN),
            p.pd_rms.unwrap_or(f64::NAN)
        );
        if let Some(e) = &p.error {
            eprintln!("{}: t_f = {} s: {e}", series.scenario, p.duration);
        }
    }
}

fn main() -> ExitCode {
    match run(Cli::parse()) {
        Ok(outcome) => ExitCode::from(outcome.code()),
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::from(softilc::Outcome::Error.code())
        }
    }
}
