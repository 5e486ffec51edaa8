//! `softilc excite` and `softilc identify` (docs/identify.md): identification trials recorded
//! on the twin and written as CSV, read back and checked, fitted by equation error, validated
//! by simulating held-out trials, and the fitted robot file written.

use crate::replay::{replay, tension_driven};
use anyhow::{Context, Result, anyhow, bail};
use identify::{ExcitationSettings, Fit, Free, Trial};
use nalgebra::DVector;
use rand::SeedableRng;
use rand::rngs::StdRng;
use rand_distr::{Distribution, Normal};
use sim::Integrator;
use softilc_files::{ActuationSpec, Robot, RobotSpec, coordinate_names};
use std::io::Write as _;
use std::path::{Path, PathBuf};

/// What the sensors add to the recorded `q` on the twin: the rig's IMU noise on the bends, its
/// encoders' quantisation on `δL`.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Sensing {
    /// Standard deviation of white noise on every bend coordinate (rad).
    pub angle_noise: f64,
    /// Quantisation step of every `δL` (m); 0: none.
    pub dl_step: f64,
}

/// `softilc excite`'s request.
#[derive(Debug, Clone)]
pub struct ExciteRequest {
    /// The robot the excitation is designed for.
    pub robot: Robot,
    /// The arm that is recorded (default: the robot itself).
    pub plant: Option<Robot>,
    /// The excitation.
    pub settings: ExcitationSettings,
    /// Sensor noise added to the recorded `q`.
    pub sensing: Sensing,
    /// Output directory.
    pub out: PathBuf,
}

/// The trial files' header: `t`, `q…`, `qdot…`, `u…`.
fn header(dof: usize, inputs: usize) -> String {
    let mut h = vec!["t".to_string()];
    h.extend((0..dof).map(|i| format!("q{i}")));
    h.extend((0..dof).map(|i| format!("qdot{i}")));
    h.extend((0..inputs).map(|i| format!("u{i}")));
    h.join(",")
}

/// Writes `excitation.json`: what every recording says (robot, settings, trials, columns,
/// coordinates, the input's hold between samples), then `extra`'s fields.
fn write_manifest(
    out: &Path,
    robot: &Robot,
    settings: &ExcitationSettings,
    trials: &[identify::ExcitationTrial],
    hold: &str,
    extra: serde_json::Value,
) -> Result<()> {
    let mut manifest = serde_json::json!({
        "robot": robot.name,
        "sample_period": settings.sample_period,
        "duration": settings.duration,
        "seed": settings.seed,
        "tension_limits": [settings.limits.0, settings.limits.1],
        "band_hz": [settings.band.0, settings.band.1],
        "input_hold": hold,
        "trials": trials.iter().map(|t| &t.name).collect::<Vec<_>>(),
        "columns": header(robot.model.dof(), robot.model.inputs()),
        "coordinates": coordinate_names(&robot.model),
    });
    if let (Some(base), serde_json::Value::Object(more)) = (manifest.as_object_mut(), extra) {
        base.extend(more);
    }
    let path = out.join("excitation.json");
    std::fs::write(&path, serde_json::to_string_pretty(&manifest)?)
        .with_context(|| format!("writing {}", path.display()))
}

/// Whether coordinate `i` of `model` is an elongation `δL` (the rest are bends).
fn is_elongation(names: &[String], i: usize) -> bool {
    names.get(i).is_some_and(|n| n.starts_with("δL"))
}

/// Records the identification trials on the twin into `request.out`, one CSV per trial as it
/// finishes, and `excitation.json`; returns the files written.
pub fn excite(request: &ExciteRequest) -> Result<Vec<PathBuf>> {
    let robot = &request.robot;
    let plant = request.plant.as_ref().unwrap_or(robot);
    let (n, m) = (robot.model.dof(), robot.model.inputs());
    if plant.model.dof() != n || plant.model.inputs() != m {
        bail!(
            "the plant {} has {} coordinates and {} inputs, the robot {} has {n} and {m}: record an arm of the robot's kind",
            plant.name,
            plant.model.dof(),
            plant.model.inputs(),
            robot.name
        );
    }
    let trials = identify::design(&robot.model, &request.settings)
        .map_err(|e| anyhow!("{}: {e}", robot.name))?;
    std::fs::create_dir_all(&request.out)
        .with_context(|| format!("creating {}", request.out.display()))?;
    // Trials start at rest where the first tensions hold the arm, straight: no transient the
    // sampling cannot resolve (the axial mode rings at ~12 Hz).
    let mut initial_q = vec![0.0; n];
    if n == 3 {
        initial_q[2] = rig::rest_elongation(&plant.model, request.settings.base)
            .map_err(|e| anyhow!("{}: {e}", plant.name))?;
    }
    let twin = tension_driven(
        &plant.model,
        request.settings.sample_period,
        Integrator::Esdirk34 {
            rtol: 1e-8,
            atol: 1e-10,
        },
        // At this tolerance a second takes a few thousand steps.
        20_000 * (request.settings.duration.ceil() as usize).max(1),
        initial_q,
    );
    let names = coordinate_names(&robot.model);
    let mut written = Vec::new();
    let mut rng = StdRng::seed_from_u64(request.settings.seed ^ 0x5EED_0F1D);
    let noise = Normal::new(0.0, request.sensing.angle_noise.max(0.0))
        .map_err(|e| anyhow!("angle noise: {e}"))?;
    for (k, trial) in trials.iter().enumerate() {
        let record = twin
            .run_trial(k, &trial.tensions, None)
            .map_err(|e| anyhow!("excitation trial {k} ({}): {e}", trial.name))?;
        let measured: Vec<DVector<f64>> = record
            .q
            .iter()
            .map(|q| {
                DVector::from_fn(n, |i, _| {
                    if is_elongation(&names, i) {
                        let step = request.sensing.dl_step;
                        if step > 0.0 {
                            (q[i] / step).round() * step
                        } else {
                            q[i]
                        }
                    } else if request.sensing.angle_noise > 0.0 {
                        q[i] + noise.sample(&mut rng)
                    } else {
                        q[i]
                    }
                })
            })
            .collect();
        let rates = rig::central_differences(&measured, request.settings.sample_period);
        let path = request.out.join(format!("trial-{k:02}-{}.csv", trial.name));
        write_trial(&path, &record.time, &measured, &rates, &record.u)?;
        written.push(path);
    }
    write_manifest(
        &request.out,
        robot,
        &request.settings,
        &trials,
        // The twin's inputs go linearly from sample to sample.
        "linear",
        serde_json::json!({
            "plant": plant.name,
            "sensing": {"angle_noise": request.sensing.angle_noise, "dl_step": request.sensing.dl_step},
        }),
    )?;
    Ok(written)
}

fn write_trial(
    path: &Path,
    time: &[f64],
    q: &[DVector<f64>],
    qdot: &[DVector<f64>],
    u: &[DVector<f64>],
) -> Result<()> {
    let file =
        std::fs::File::create(path).with_context(|| format!("creating {}", path.display()))?;
    let mut f = std::io::BufWriter::new(file);
    let (n, m) = (
        q.first().map_or(0, DVector::len),
        u.first().map_or(0, DVector::len),
    );
    writeln!(f, "{}", header(n, m))?;
    for k in 0..time.len() {
        let mut row = vec![format!("{:.6}", time[k])];
        row.extend(q[k].iter().map(|x| format!("{x:.12e}")));
        row.extend(qdot[k].iter().map(|x| format!("{x:.12e}")));
        row.extend(u[k].iter().map(|x| format!("{x:.12e}")));
        writeln!(f, "{}", row.join(","))?;
    }
    f.flush()
        .with_context(|| format!("writing {}", path.display()))
}

/// Reads every `trial-*.csv` of `dir` for a robot of `dof` coordinates and `inputs` inputs;
/// errors name the file and line.
pub fn read_trials(dir: &Path, dof: usize, inputs: usize) -> Result<Vec<Trial>> {
    let mut paths: Vec<PathBuf> = std::fs::read_dir(dir)
        .with_context(|| format!("reading {}", dir.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            p.file_name()
                .and_then(|n| n.to_str())
                .is_some_and(|n| n.starts_with("trial-") && n.ends_with(".csv"))
        })
        .collect();
    paths.sort();
    if paths.is_empty() {
        bail!(
            "{}: no trial-*.csv (record some with `softilc excite`)",
            dir.display()
        );
    }
    let hold = input_hold(dir)?;
    paths
        .iter()
        .map(|p| read_trial(p, dof, inputs).map(|t| Trial { hold, ..t }))
        .collect()
}

/// The input's hold between samples, from `excitation.json`'s `input_hold` (`linear`, the
/// twin's, when the file or the field is absent; `zero-order` from the rig) and, for a held
/// input, `input_delay` (s from the encoders' read to the command, 0 when absent).
fn input_hold(dir: &Path) -> Result<identify::Hold> {
    let path = dir.join("excitation.json");
    if !path.is_file() {
        return Ok(identify::Hold::Linear);
    }
    let text =
        std::fs::read_to_string(&path).with_context(|| format!("reading {}", path.display()))?;
    let value: serde_json::Value =
        serde_json::from_str(&text).with_context(|| format!("parsing {}", path.display()))?;
    match value.get("input_hold").and_then(|v| v.as_str()) {
        None | Some("linear") => Ok(identify::Hold::Linear),
        Some("zero-order") => {
            let delay = match value.get("input_delay") {
                None => 0.0,
                Some(d) => d
                    .as_f64()
                    .filter(|d| d.is_finite() && *d >= 0.0)
                    .ok_or_else(|| {
                        anyhow!(
                            "{}: input_delay `{d}` is not a number of seconds >= 0",
                            path.display()
                        )
                    })?,
            };
            let period = value.get("sample_period").and_then(|p| p.as_f64());
            if let Some(period) = period.filter(|p| delay >= *p) {
                bail!(
                    "{}: input_delay {delay} s is not below the sample period {period} s",
                    path.display()
                );
            }
            Ok(identify::Hold::ZeroOrder { delay })
        }
        Some(other) => bail!(
            "{}: input_hold `{other}` is neither `linear` nor `zero-order`",
            path.display()
        ),
    }
}

fn read_trial(path: &Path, dof: usize, inputs: usize) -> Result<Trial> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    let mut lines = text.lines();
    let expected = header(dof, inputs);
    let got = lines.next().unwrap_or("");
    if got.trim() != expected {
        let columns = got.split(',').count();
        bail!(
            "{}:1: columns `{}` ({columns}), the robot needs `{expected}` ({}): traces of another robot?",
            path.display(),
            got.trim(),
            1 + 2 * dof + inputs
        );
    }
    let width = 1 + 2 * dof + inputs;
    let (mut time, mut q, mut u) = (Vec::new(), Vec::new(), Vec::new());
    for (k, line) in lines.enumerate() {
        let at = k + 2;
        if line.trim().is_empty() {
            continue;
        }
        let values: Vec<f64> = line
            .split(',')
            .map(|v| v.trim().parse::<f64>())
            .collect::<Result<_, _>>()
            .map_err(|e| anyhow!("{}:{at}: not a number ({e})", path.display()))?;
        if values.len() != width {
            bail!(
                "{}:{at}: {} values, the header has {width}",
                path.display(),
                values.len()
            );
        }
        if let Some(i) = values.iter().position(|v| !v.is_finite()) {
            bail!("{}:{at}: column {} is not finite", path.display(), i + 1);
        }
        if let Some(&last) = time.last()
            && values[0] <= last
        {
            bail!(
                "{}:{at}: time {} s does not increase (the line before says {last} s)",
                path.display(),
                values[0]
            );
        }
        time.push(values[0]);
        q.push(DVector::from_column_slice(&values[1..1 + dof]));
        u.push(DVector::from_column_slice(&values[1 + 2 * dof..]));
    }
    Ok(Trial {
        name: path.display().to_string(),
        time,
        q,
        u,
        hold: identify::Hold::Linear,
    })
}

/// A robot-file parameter `identify` can fit: a segment's `kappa`, `d`, `kappa_dl`, `d_dl`,
/// `mass`, or the tendons' `tendon_radius`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Field {
    Kappa,
    D,
    KappaDl,
    DDl,
    Mass,
    TendonRadius,
}

/// A free parameter: the field, its segment, and its path in the robot file.
#[derive(Debug, Clone, PartialEq)]
pub struct FreeParameter {
    field: Field,
    segment: usize,
    /// The name as given.
    pub name: String,
    /// The robot file's field path (`segments[0].kappa`, `actuation.radius`).
    pub path: String,
}

/// The names `identify` knows.
pub const PARAMETER_NAMES: [&str; 6] = ["kappa", "d", "kappa_dl", "d_dl", "mass", "tendon_radius"];

/// Parses `--free` names against `spec`: `kappa` (a one-segment robot) or `segments[i].kappa`.
pub fn free_parameters(spec: &RobotSpec, names: &[String]) -> Result<Vec<FreeParameter>> {
    let mut out: Vec<FreeParameter> = Vec::new();
    for name in names {
        let (segment, field_name) = match name.strip_prefix("segments[") {
            Some(rest) => {
                let (index, field) = rest
                    .split_once("].")
                    .ok_or_else(|| anyhow!("--free {name}: expected segments[i].NAME"))?;
                let i: usize = index
                    .parse()
                    .map_err(|_| anyhow!("--free {name}: `{index}` is not a segment index"))?;
                (Some(i), field)
            }
            None => (None, name.as_str()),
        };
        let field = match field_name {
            "kappa" => Field::Kappa,
            "d" => Field::D,
            "kappa_dl" => Field::KappaDl,
            "d_dl" => Field::DDl,
            "mass" => Field::Mass,
            "tendon_radius" => Field::TendonRadius,
            other => bail!(
                "--free {name}: the robot file has no parameter `{other}` that identify fits (one of {})",
                PARAMETER_NAMES.join(", ")
            ),
        };
        let (segment, path) = if field == Field::TendonRadius {
            match &spec.actuation {
                Some(ActuationSpec::TipTendons(_) | ActuationSpec::RoutedTendons(_)) => {
                    (0, "actuation.radius".to_string())
                }
                _ => bail!("--free {name}: robot {} has no tendons", spec.name),
            }
        } else {
            let segment = match (segment, spec.segments.len()) {
                (Some(i), count) if i < count => i,
                (Some(i), count) => {
                    bail!(
                        "--free {name}: robot {} has {count} segments, no segment {i}",
                        spec.name
                    )
                }
                (None, 1) => 0,
                (None, count) => bail!(
                    "--free {name}: robot {} has {count} segments; name one, e.g. segments[0].{field_name}",
                    spec.name
                ),
            };
            (segment, format!("segments[{segment}].{field_name}"))
        };
        if out.iter().any(|f| f.path == path) {
            bail!("--free {name}: given twice");
        }
        out.push(FreeParameter {
            field,
            segment,
            name: name.clone(),
            path,
        });
    }
    if out.is_empty() {
        bail!(
            "--free: name at least one parameter ({})",
            PARAMETER_NAMES.join(", ")
        );
    }
    Ok(out)
}

fn slot<'a>(spec: &'a mut RobotSpec, p: &FreeParameter) -> &'a mut f64 {
    match p.field {
        Field::TendonRadius => match &mut spec.actuation {
            Some(ActuationSpec::TipTendons(t) | ActuationSpec::RoutedTendons(t)) => &mut t.radius,
            _ => unreachable!("free_parameters checked the tendons"),
        },
        field => {
            let s = &mut spec.segments[p.segment];
            match field {
                Field::Kappa => &mut s.kappa,
                Field::D => &mut s.d,
                Field::KappaDl => &mut s.kappa_dl,
                Field::DDl => &mut s.d_dl,
                Field::Mass => &mut s.mass,
                Field::TendonRadius => unreachable!(),
            }
        }
    }
}

/// `spec` with the free parameters set to `values`.
pub fn with_values(spec: &RobotSpec, free: &[FreeParameter], values: &[f64]) -> RobotSpec {
    let mut spec = spec.clone();
    for (p, v) in free.iter().zip(values) {
        *slot(&mut spec, p) = *v;
    }
    spec
}

/// The value the robot file gives a parameter.
pub fn value_of(spec: &RobotSpec, p: &FreeParameter) -> f64 {
    *slot(&mut spec.clone(), p)
}

/// How a fitted model reproduces one held-out trial: fit % and NRMSE per coordinate.
#[derive(Debug, Clone, PartialEq)]
pub struct Validation {
    /// The trial's file.
    pub trial: String,
    /// Fit % per coordinate.
    pub fit_percent: Vec<f64>,
    /// NRMSE per coordinate.
    pub nrmse: Vec<f64>,
    /// The simulated `q` (for figures).
    pub simulated: Vec<DVector<f64>>,
    /// The trial's sample times and measured `q` (for figures).
    pub measured: (Vec<f64>, Vec<DVector<f64>>),
}

/// Simulates `model` with the trial's recorded inputs from its first measured `q` at rest and
/// compares the configurations.
pub fn validate(model: &dynamics::Model, trial: &Trial) -> Result<Validation> {
    let (simulated, _) = replay(model, trial, trial.q[0].as_slice())?;
    let n = model.dof();
    let mut fit_percent = Vec::with_capacity(n);
    let mut nrmse = Vec::with_capacity(n);
    for i in 0..n {
        let measured: Vec<f64> = trial.q.iter().map(|q| q[i]).collect();
        let simulated: Vec<f64> = simulated.iter().map(|q| q[i]).collect();
        let (f, e) = identify::fit_quality(&measured, &simulated);
        fit_percent.push(f);
        nrmse.push(e);
    }
    Ok(Validation {
        trial: trial.name.clone(),
        fit_percent,
        nrmse,
        simulated,
        measured: (trial.time.clone(), trial.q.clone()),
    })
}

/// Output error's Levenberg–Marquardt iterations at most (`softilc identify --output-error`):
/// it converged in 3–5 on every data set measured (docs/identify.md).
pub const OUTPUT_ERROR_ITERATIONS: usize = 20;

/// `softilc identify`'s request.
#[derive(Debug, Clone)]
pub struct IdentifyRequest {
    /// Folders of recorded trials to fit.
    pub data: Vec<PathBuf>,
    /// The robot file the fit starts from (its other values stay).
    pub robot: PathBuf,
    /// The parameters to fit.
    pub free: Vec<String>,
    /// Where the fitted robot file goes.
    pub out: PathBuf,
    /// Folders of held-out trials.
    pub validate: Vec<PathBuf>,
    /// Savitzky–Golay half-width (samples) and degree.
    pub smoothing: (usize, usize),
    /// How the equations are written, and the largest relative standard error accepted.
    pub options: identify::FitOptions,
    /// Fit a constant force on every `δL` row as well: data from the rig, whose `δL` is
    /// measured from a calibration that rests on the start model (docs/identify.md).
    pub dl_offset: bool,
    /// Refine the equation-error estimate by output error within this many Levenberg–Marquardt
    /// iterations ([`OUTPUT_ERROR_ITERATIONS`] from the command line; docs/identify.md);
    /// `None`: equation error alone.
    pub output_error: Option<usize>,
}

/// What `identify` found.
#[derive(Debug, Clone)]
pub struct Identified {
    /// The free parameters.
    pub free: Vec<FreeParameter>,
    /// Their values in the start file.
    pub start: Vec<f64>,
    /// The fit.
    pub fit: Fit,
    /// Samples used.
    pub samples: usize,
    /// Seconds of data.
    pub seconds: f64,
    /// Held-out trials: the fitted model's validation, and the start model's.
    pub validation: Vec<(Validation, Validation)>,
    /// Coordinate names.
    pub coordinates: Vec<String>,
    /// The output-error refinement, when asked for: iterations, and the simulation error's
    /// RMS per coordinate from the equation-error estimate and at the end.
    pub refinement: Option<(usize, Vec<f64>, Vec<f64>)>,
}

impl Identified {
    /// What the fit found of the data rather than the arm (the constant forces of
    /// `--dl-offset`): name, value, standard error.
    pub fn data_terms(&self) -> impl Iterator<Item = (&str, f64, f64)> {
        (self
            .fit
            .names
            .iter()
            .zip(&self.fit.values)
            .zip(&self.fit.std_errors))
        .skip(self.free.len())
        .map(|((n, v), e)| (n.as_str(), *v, *e))
    }

    /// The output-error refinement in one line (the table and the fitted file's header),
    /// `None` without one.
    pub fn refinement_line(&self) -> Option<String> {
        let (iterations, from, to) = self.refinement.as_ref()?;
        let list = |values: &[f64]| {
            let cells: Vec<String> = values.iter().map(|v| format!("{v:.3e}")).collect();
            format!("[{}]", cells.join(", "))
        };
        Some(format!(
            "output error (Levenberg–Marquardt, {iterations} iterations): simulation RMS per coordinate {} from {}",
            list(to),
            list(from)
        ))
    }
}

/// Fits, validates and writes the fitted robot file (only when everything succeeded).
pub fn identify_robot(request: &IdentifyRequest) -> Result<Identified> {
    let text = std::fs::read_to_string(&request.robot)
        .with_context(|| format!("reading robot file {}", request.robot.display()))?;
    let robot = softilc_files::parse_robot(&text, &request.robot)?;
    let spec = robot.spec.clone();
    let free = free_parameters(&spec, &request.free)?;
    let start: Vec<f64> = free.iter().map(|p| value_of(&spec, p)).collect();
    let (dof, inputs) = (robot.model.dof(), robot.model.inputs());
    let mut trials = Vec::new();
    for dir in &request.data {
        trials.extend(read_trials(dir, dof, inputs)?);
    }
    let filter = identify::smooth::SavitzkyGolay::new(request.smoothing.0, request.smoothing.1)
        .map_err(|e| anyhow!("--smoothing: {e}"))?;
    let samples = identify::differentiate(&trials, &filter)?;
    let seconds: f64 = trials
        .iter()
        .map(|t| t.time.last().copied().unwrap_or(0.0) - t.time.first().copied().unwrap_or(0.0))
        .sum();
    let build = |values: &[f64]| -> Result<dynamics::Model, String> {
        with_values(&spec, &free, values).build().map(|r| r.model)
    };
    let guesses: Vec<Free> = (free.iter().zip(&start))
        .map(|(p, &s)| Free {
            name: p.name.clone(),
            start: s,
        })
        .collect();
    let names = coordinate_names(&robot.model);
    let mut options = request.options.clone();
    if request.dl_offset {
        options.constant_forces.extend(
            (names.iter().enumerate())
                .filter(|(_, n)| n.starts_with("δL"))
                .map(|(i, n)| (i, format!("constant force on {n} (N)"))),
        );
    }
    let mut fit = identify::equation_error(&samples, &guesses, &build, &options)
        .map_err(|e| anyhow!("identify: {e}; nothing written"))?;
    let fitted_delay = (fit.names.iter().zip(&fit.values))
        .find(|(name, _)| name.as_str() == identify::INPUT_DELAY)
        .map(|(_, v)| *v);
    // Held inputs are replayed with the delay the fit found (the devices' latency is the
    // same on every trial of the rig).
    let with_delay = |mut trial: Trial| {
        if let (Some(d), identify::Hold::ZeroOrder { delay }) = (fitted_delay, &mut trial.hold) {
            *delay = d;
        }
        trial
    };
    let mut refinement = None;
    if let Some(max_iterations) = request.output_error {
        let offsets: Vec<(usize, String)> = (options.constant_forces.iter())
            .map(|&(c, _)| (c, format!("offset of {} (m)", names[c])))
            .collect();
        let replayed: Vec<Trial> = trials.iter().cloned().map(with_delay).collect();
        let refined = crate::output_error::refine(
            &replayed,
            &guesses,
            &build,
            &fit,
            &offsets,
            options.max_relative_error,
            max_iterations,
        )
        .map_err(|e| anyhow!("identify: {e}; nothing written"))?;
        refinement = Some((refined.iterations, refined.rms_start, refined.rms));
        let mut refined_fit = refined.fit;
        // The held input's delay stays equation error's, reported with the rest.
        if let Some(i) = fit.names.iter().position(|n| n == identify::INPUT_DELAY) {
            refined_fit.names.push(identify::INPUT_DELAY.to_string());
            refined_fit.values.push(fit.values[i]);
            refined_fit.std_errors.push(fit.std_errors[i]);
        }
        fit = refined_fit;
    }
    let fitted_spec = with_values(&spec, &free, &fit.values);
    let fitted = fitted_spec
        .build()
        .map_err(|e| anyhow!("the fitted robot does not build ({e}); nothing written"))?;
    let mut validation = Vec::new();
    for dir in &request.validate {
        for trial in read_trials(dir, dof, inputs)? {
            let trial = with_delay(trial);
            let with_fit = validate(&fitted.model, &trial)?;
            let with_start = validate(&robot.model, &trial)?;
            validation.push((with_fit, with_start));
        }
    }
    let identified = Identified {
        free,
        start,
        fit,
        samples: samples.q.len(),
        seconds,
        validation,
        coordinates: names,
        refinement,
    };
    let written = fitted_file(&text, &robot, request, &identified)?;
    softilc_files::parse_robot(&written, &request.out)
        .map_err(|e| anyhow!("the fitted file does not read back ({e}); nothing written"))?;
    if let Some(parent) = request.out.parent().filter(|p| !p.as_os_str().is_empty()) {
        std::fs::create_dir_all(parent)
            .with_context(|| format!("creating {}", parent.display()))?;
    }
    softilc_files::write_atomically(&request.out, written.as_bytes())
        .with_context(|| format!("writing {}", request.out.display()))?;
    Ok(identified)
}

/// Today's date (UTC) as `YYYY-MM-DD` (days-from-civil inverted; no calendar crate needed).
fn today() -> String {
    let days = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs() / 86_400) as i64;
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let day = doy - (153 * mp + 2) / 5 + 1;
    let month = if mp < 10 { mp + 3 } else { mp - 9 };
    let year = yoe + era * 400 + i64::from(month <= 2);
    format!("{year:04}-{month:02}-{day:02}")
}

/// The start file's text with the fitted values in place and a header saying how they came.
fn fitted_file(
    text: &str,
    robot: &Robot,
    request: &IdentifyRequest,
    found: &Identified,
) -> Result<String> {
    let spans = softilc_files::FieldSpans::of_ron(text);
    let mut edits: Vec<(usize, usize, String)> = Vec::new();
    for (p, v) in found.free.iter().zip(&found.fit.values) {
        let at = spans.get(&p.path).ok_or_else(|| {
            anyhow!(
                "{}: {} is not written in the file",
                request.robot.display(),
                p.path
            )
        })?;
        let (start, end) = value_span(text, at.line, at.column).ok_or_else(|| {
            anyhow!(
                "{}:{}:{}: {} has no number to replace",
                request.robot.display(),
                at.line,
                at.column,
                p.path
            )
        })?;
        edits.push((start, end, format!("{v}")));
    }
    edits.sort_by_key(|e| std::cmp::Reverse(e.0));
    let mut body = text.to_string();
    for (start, end, value) in edits {
        body.replace_range(start..end, &value);
    }
    let data: Vec<String> = request
        .data
        .iter()
        .map(|d| d.display().to_string())
        .collect();
    let mut head = format!(
        "// Fitted by `softilc identify` on {} from {} ({} samples, {:.1} s), starting from {}:\n",
        today(),
        data.join(", "),
        found.samples,
        found.seconds,
        request.robot.display()
    );
    for ((p, s), (v, e)) in (found.free.iter().zip(&found.start))
        .zip(found.fit.values.iter().zip(&found.fit.std_errors))
    {
        head.push_str(&format!(
            "//   {} = {v:.6e} ± {e:.2e} (start {s})\n",
            p.path
        ));
    }
    for (name, v, e) in found.data_terms() {
        head.push_str(&format!(
            "//   {name} = {v:.4e} ± {e:.2e} (of the data, not written)\n"
        ));
    }
    head.push_str(&format!(
        "// Equation error, weighted least squares: condition number {:.3e}, {} equations.\n",
        found.fit.condition, found.fit.rows
    ));
    if let Some(line) = found.refinement_line() {
        head.push_str(&format!("// Then {line}.\n"));
    }
    for (fit, _) in &found.validation {
        let quality: Vec<String> = (found.coordinates.iter().zip(&fit.fit_percent))
            .map(|(c, f)| format!("{c} {f:.1} %"))
            .collect();
        head.push_str(&format!(
            "// Validation on {}: fit {}.\n",
            fit.trial,
            quality.join(", ")
        ));
    }
    let _ = robot;
    Ok(head + &body)
}

/// The byte range of the number after the field name at `line:column` (1-based, characters).
fn value_span(text: &str, line: usize, column: usize) -> Option<(usize, usize)> {
    let line_start = text
        .split_inclusive('\n')
        .take(line - 1)
        .map(str::len)
        .sum::<usize>();
    let name_at = line_start
        + text[line_start..]
            .char_indices()
            .nth(column - 1)
            .map(|(i, _)| i)?;
    let colon = name_at + text[name_at..].find(':')?;
    let rest = &text[colon + 1..];
    let skip = rest.len() - rest.trim_start().len();
    let start = colon + 1 + skip;
    let len = text[start..]
        .find(|c: char| !(c.is_ascii_digit() || "+-.eE_".contains(c)))
        .unwrap_or(text.len() - start);
    (len > 0).then_some((start, start + len))
}

/// `p` as an absolute path, for a generated scenario's robot fields (which are read relative
/// to the scenario file, and an absolute path is read as it is).
pub fn absolute(p: &Path) -> Result<String> {
    Ok(std::fs::canonicalize(p)
        .with_context(|| format!("resolving {}", p.display()))?
        .display()
        .to_string())
}

/// `softilc excite --emulated | --port P --imu I`: the same trials through the rig's devices
/// (or the emulated ones, backed by `plant`): calibration first, torque off between trials as
/// in learning, each trial held at its first tensions for the settling time; `q` as the
/// estimator gives it (IMU and encoders), the tensions as the drive's map delivers them. The
/// files are those of [`excite`], plus `rig` (timings, notes) in `excitation.json`.
pub fn excite_on_hardware(
    robot_path: &Path,
    plant_path: Option<&Path>,
    settings: &ExcitationSettings,
    target: &crate::HardwareTarget,
    out: &Path,
    interrupt: std::sync::Arc<std::sync::atomic::AtomicBool>,
) -> Result<Vec<PathBuf>> {
    let robot = softilc_files::load_robot(robot_path)?;
    let trials =
        identify::design(&robot.model, settings).map_err(|e| anyhow!("{}: {e}", robot.name))?;
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    // The trials as a scenario of the rig: the robot, the plant behind the emulators, the
    // drive's pre-tension at the base tension (so v = W (u − ū) gives back u) and the limits.
    let outputs = robot.model.dof();
    let zeros = vec!["0.0"; outputs].join(", ");
    let longest = trials.iter().map(|t| t.tensions.len()).max().unwrap_or(1);
    let plant = plant_path
        .map(|p| absolute(p).map(|p| format!("plant: (robot: {p:?}),")))
        .transpose()?
        .unwrap_or_default();
    let text = format!(
        "Scenario(name: \"excite-{}\", robot: {:?}, {plant} reference: Constant(from: [{zeros}], value: [{zeros}], duration: {}), controller: (pretension: {}, tension_limits: ({}, {})), simulation: (sample_period: {}))",
        robot.name,
        absolute(robot_path)?,
        (longest - 1) as f64 * settings.sample_period,
        settings.base,
        settings.limits.0,
        settings.limits.1,
        settings.sample_period
    );
    let scenario_path = out.join("excitation-scenario.ron");
    std::fs::write(&scenario_path, &text)
        .with_context(|| format!("writing {}", scenario_path.display()))?;
    let spec = softilc_files::parse_scenario_spec(&text, &scenario_path)?;
    let scenario = crate::Scenario::from_spec(spec, &scenario_path)?;
    let twin = scenario.twin().map_err(|e| anyhow!("{e}"))?;
    let inputs = scenario.input_map();
    let (Some(map), Some(w)) = (inputs.tension_map(), inputs.wrench_map()) else {
        bail!("{}: excitation on the rig needs tendons", robot.name);
    };
    let mut session = crate::hardware::open_session(&scenario, &twin, target, interrupt)?;
    let mut written = Vec::new();
    let m = robot.model.inputs();
    for (k, trial) in trials.iter().enumerate() {
        let base = DVector::from_element(m, settings.base);
        let v: Vec<DVector<f64>> = trial.tensions.iter().map(|u| &w * (u - &base)).collect();
        let plant = session
            .plant
            .as_mut()
            .ok_or_else(|| anyhow!("the rig was released"))?;
        let data = plant.trial(k, &v, None).map_err(|e| {
            anyhow!(
                "excitation trial {k} ({}): {e}; trials before it are in {}",
                trial.name,
                out.display()
            )
        })?;
        // The tensions the motors were sent (their current unit is 0.48 N of tension on the
        // rig's spools), else the ones asked for.
        let applied: Vec<DVector<f64>> = data.applied.clone().unwrap_or_else(|| {
            (data.input.iter())
                .map(|v| {
                    let mut u = vec![0.0; m];
                    map.tensions(v.as_slice(), &mut u);
                    DVector::from_vec(u)
                })
                .collect()
        });
        let path = out.join(format!("trial-{k:02}-{}.csv", trial.name));
        write_trial(&path, &data.time, &data.q, &data.qdot, &applied)?;
        written.push(path);
    }
    let rig = session.snapshot();
    session.release_rig();
    // How late each period's tensions start after its configuration was read, over the
    // excitation's samples (the fit's input delay).
    let (delay, samples) = (rig.trials.iter()).fold((0.0, 0usize), |(d, n), t| {
        (d + t.input_delay_mean * t.samples as f64, n + t.samples)
    });
    let input_delay = delay / samples.max(1) as f64;
    write_manifest(
        out,
        &robot,
        settings,
        &trials,
        // Each period's currents stay until the next: the tensions are a staircase.
        "zero-order",
        serde_json::json!({
            "plant": plant_path.map(|p| p.display().to_string()),
            "target": match target {
                crate::HardwareTarget::Emulated { .. } => "emulated",
                crate::HardwareTarget::Rig { .. } => "rig",
            },
            "input_delay": input_delay,
            "rig": rig,
        }),
    )?;
    Ok(written)
}
