//! `softilc excite` and `softilc identify`: the library's identification, and what the
//! command line prints and draws of it (docs/identify.md).

use anyhow::{Context, Result, bail};
use softilc_experiment::{ExciteRequest, Identified, IdentifyRequest, Sensing};
use softilc_files::{
    FittedParameter, IdentificationSummary, SensingSummary, StudyController, StudyRun,
    ValidationSummary,
};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::AtomicBool;

/// `softilc excite`'s options, as given.
#[derive(Debug, Clone)]
pub struct ExciteArgs {
    /// The robot file the excitation is designed for.
    pub robot: PathBuf,
    /// The arm recorded (default: the robot).
    pub plant: Option<PathBuf>,
    /// Output folder.
    pub out: PathBuf,
    /// Seconds of excitation in all.
    pub duration: f64,
    /// Seed of the multisines' phases (and the sensor noise).
    pub seed: u64,
    /// Sensor noise added on the twin.
    pub sensing: Sensing,
    /// Tension limits (N).
    pub tension_limits: (f64, f64),
    /// Tension every tendon keeps (N).
    pub base_tension: f64,
    /// Record through these devices (and the interrupt that stops a trial there) instead of
    /// on the twin.
    pub hardware: Option<(crate::HardwareTarget, Arc<AtomicBool>)>,
}

/// Records the trials, on the twin or through the devices, and prints the files written.
pub fn excite(args: &ExciteArgs) -> Result<()> {
    let settings = identify::ExcitationSettings {
        duration: args.duration,
        seed: args.seed,
        limits: args.tension_limits,
        base: args.base_tension,
        ..identify::ExcitationSettings::default()
    };
    let written = match &args.hardware {
        Some((target, interrupt)) => {
            if args.sensing != Sensing::default() {
                bail!(
                    "--angle-noise and --dl-step add sensor noise on the twin; the rig's (or the emulated) sensors have their own"
                );
            }
            softilc_experiment::excite_on_hardware(
                &args.robot,
                args.plant.as_deref(),
                &settings,
                target,
                &args.out,
                interrupt.clone(),
            )?
        }
        None => softilc_experiment::excite(&ExciteRequest {
            robot: softilc_files::load_robot(&args.robot)?,
            plant: args
                .plant
                .as_deref()
                .map(softilc_files::load_robot)
                .transpose()?,
            settings,
            sensing: args.sensing,
            out: args.out.clone(),
        })?,
    };
    for path in written {
        println!("{}", path.display());
    }
    Ok(())
}

/// `softilc identify`: fits, prints the table, draws the validation figures.
pub fn identify(request: &IdentifyRequest) -> Result<Identified> {
    if request.data.is_empty() {
        bail!("identify: give at least one folder of trials (from `softilc excite`)");
    }
    let found = softilc_experiment::identify_robot(request)?;
    print!("{}", table(&found, &request.out));
    for (k, (fitted, start)) in found.validation.iter().enumerate() {
        let stem = figure_stem(&request.out, k);
        let (time, measured) = &fitted.measured;
        let rows = |q: &[nalgebra::DVector<f64>]| -> Vec<Vec<f64>> {
            q.iter().map(|v| v.iter().copied().collect()).collect()
        };
        let measured = rows(measured);
        let (fit_rows, start_rows) = (rows(&fitted.simulated), rows(&start.simulated));
        let labels: Vec<String> = found.coordinates.clone();
        softilc_report::figures::tracking_figure(
            &stem,
            &format!("Validation: {}", short(&fitted.trial)),
            time,
            &[],
            &[
                ("measured", &measured[..]),
                ("fitted model", &fit_rows[..]),
                ("start model", &start_rows[..]),
            ],
            &labels,
        )
        .with_context(|| format!("drawing {}", stem.display()))?;
        println!("figure {}.png", stem.display());
    }
    Ok(found)
}

/// The file name of `path` (for titles).
fn short(path: &str) -> String {
    Path::new(path)
        .file_name()
        .map_or_else(|| path.to_owned(), |n| n.to_string_lossy().into_owned())
}

fn figure_stem(out: &Path, k: usize) -> PathBuf {
    let stem = out
        .file_stem()
        .map_or_else(|| "fitted".into(), |s| s.to_string_lossy().into_owned());
    out.with_file_name(format!("{stem}-validation-{k:02}"))
}

/// The fit as a table: each parameter with its start, fitted value, standard error; the
/// condition number; the validation.
pub fn table(found: &Identified, out: &Path) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "{} samples ({:.1} s), {} equations, condition number {:.3e}, standard errors widened ×{:.1} for correlated residuals",
        found.samples,
        found.seconds,
        found.fit.rows,
        found.fit.condition,
        found.fit.inflation.sqrt()
    );
    if let Some(line) = found.refinement_line() {
        let _ = writeln!(s, "then {line}");
    }
    let _ = writeln!(
        s,
        "{:<22} {:>13} {:>13} {:>11} {:>8}",
        "parameter", "start", "fitted", "± std err", "rel"
    );
    for ((p, start), (v, e)) in (found.free.iter().zip(&found.start))
        .zip(found.fit.values.iter().zip(&found.fit.std_errors))
    {
        let _ = writeln!(
            s,
            "{:<22} {:>13.6e} {:>13.6e} {:>11.2e} {:>7.2}%",
            p.path,
            start,
            v,
            e,
            100.0 * e / v.abs()
        );
    }
    for (name, v, e) in found.data_terms() {
        let _ = writeln!(s, "{name:<22} {:>13} {v:>13.6e} {e:>11.2e}", "—");
    }
    for (fitted, start) in &found.validation {
        let cells: Vec<String> = (found.coordinates.iter().enumerate())
            .map(|(i, c)| {
                format!(
                    "{c} {:.1} % (start {:.1} %)",
                    fitted.fit_percent[i], start.fit_percent[i]
                )
            })
            .collect();
        let _ = writeln!(
            s,
            "validation {}: fit {}",
            short(&fitted.trial),
            cells.join(", ")
        );
    }
    let _ = writeln!(s, "wrote {}", out.display());
    s
}

/// The parameters an identification study fits (the tendon radius is geometry, measured).
pub const STUDY_FREE: [&str; 5] = ["kappa", "d", "kappa_dl", "d_dl", "mass"];

/// One controller's learning in a study.
fn controller_numbers(run: &softilc_files::RunSummary) -> StudyController {
    let largest = |f: fn(&softilc_files::IterationSummary) -> Option<f64>| {
        run.per_iteration.iter().filter_map(f).reduce(f64::max)
    };
    StudyController {
        controller: run.controller.clone(),
        converged: run.converged,
        iterations: run.iterations,
        to_tolerance: (run.per_iteration.iter())
            .position(|r| r.met)
            .map(|j| j + 1),
        rms: run.per_iteration.iter().map(|r| r.rms).collect(),
        sigma_model_max: largest(|r| r.sigma),
        sigma_true_plant_max: largest(|r| r.sigma_true_plant),
        error: run.error.clone(),
    }
}

/// `cargo xtask identify NAME`: the loop closed on the twin for `scenario`, whose
/// `plant.robot` is the arm to find. Excites that arm (60 s, and 60 s held out) with the
/// rig's sensing, fits [`STUDY_FREE`] from the scenario's robot file, then learns the
/// scenario three times against the same arm: with the nominal model, with the fitted one,
/// and with the truth itself. Writes `out/summary.json` (and every run's own folder).
pub fn identification_study(
    scenario_path: &Path,
    out: &Path,
    sensing: Sensing,
) -> Result<IdentificationSummary> {
    let scenario = crate::load_scenario(scenario_path)?;
    let folder = scenario_path.parent().unwrap_or(Path::new("."));
    let Some(plant_file) = scenario.spec.plant.robot.clone() else {
        bail!(
            "{}: an identification study needs the arm to find as plant.robot",
            scenario_path.display()
        );
    };
    let robot_path = folder.join(&scenario.spec.robot);
    let plant_path = folder.join(&plant_file);
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    for (seed, name) in [(1, "data"), (2, "held-out")] {
        eprintln!(
            "identify: exciting {} (seed {seed}) into {}",
            plant_path.display(),
            out.join(name).display()
        );
        excite(&ExciteArgs {
            robot: robot_path.clone(),
            plant: Some(plant_path.clone()),
            out: out.join(name),
            duration: 60.0,
            seed,
            sensing,
            tension_limits: (0.1, 100.0),
            base_tension: 2.0,
            hardware: None,
        })?;
    }
    let fitted_path = out.join("fitted.ron");
    let started = std::time::Instant::now();
    let found = identify(&IdentifyRequest {
        data: vec![out.join("data")],
        robot: robot_path.clone(),
        free: STUDY_FREE.map(String::from).to_vec(),
        out: fitted_path.clone(),
        validate: vec![out.join("held-out")],
        smoothing: (25, 6),
        options: identify::FitOptions::default(),
        dl_offset: false,
        output_error: None,
    })?;
    let fit_seconds = started.elapsed().as_secs_f64();
    let truth = softilc_files::load_robot(&plant_path)?;
    let free = softilc_experiment::free_parameters(&truth.spec, &found.fit.names)?;
    let true_values: Vec<f64> = free
        .iter()
        .map(|p| softilc_experiment::value_of(&truth.spec, p))
        .collect();
    let mut runs = Vec::new();
    for (name, model) in [
        ("nominal", robot_path.clone()),
        ("fitted", fitted_path.clone()),
        ("matched", plant_path.clone()),
    ] {
        let mut spec = scenario.spec.clone();
        spec.robot = softilc_experiment::absolute(&model)?;
        spec.plant.robot = Some(softilc_experiment::absolute(&plant_path)?);
        let variant = crate::Scenario::from_spec(spec, scenario_path)?;
        eprintln!(
            "identify: learning {} with the {name} model",
            scenario.spec.name
        );
        let summary = crate::run_scenario(
            &variant,
            &crate::RunOptions::simulated(out.join(format!("run-{name}")), true),
        )?;
        runs.push(StudyRun {
            model: name.into(),
            controllers: summary.runs.iter().map(controller_numbers).collect(),
        });
    }
    let summary = IdentificationSummary {
        scenario: scenario.spec.name.clone(),
        robot: robot_path.display().to_string(),
        plant: plant_path.display().to_string(),
        sensing: SensingSummary {
            angle_noise: sensing.angle_noise,
            dl_step: sensing.dl_step,
        },
        excitation_seconds: found.seconds,
        fit_seconds,
        condition: found.fit.condition,
        parameters: (found.free.iter().enumerate())
            .map(|(i, p)| FittedParameter {
                name: p.path.clone(),
                start: found.start[i],
                fitted: found.fit.values[i],
                std_error: found.fit.std_errors[i],
                truth: true_values[i],
                relative_error: found.fit.values[i] / true_values[i] - 1.0,
            })
            .collect(),
        coordinates: found.coordinates.clone(),
        validation: found
            .validation
            .iter()
            .map(|(fitted, start)| ValidationSummary {
                trial: short(&fitted.trial),
                fit_percent: fitted.fit_percent.clone(),
                start_fit_percent: start.fit_percent.clone(),
            })
            .collect(),
        runs,
    };
    softilc_files::write_json_atomically(&out.join("summary.json"), &summary)?;
    Ok(summary)
}
