//! Running a scenario: every controller on the twin, results written as they arrive.

use crate::scenario::{ControllerSetup, Scenario};
use crate::twin_plant::TwinPlant;
use anyhow::{Context, Result};
use ilc::{ErrorMetrics, IterationReport, Learner, Reference, TrialData, initial_guess};
use nalgebra::DVector;
use serde::Serialize;
use std::io::Write;
use std::path::{Path, PathBuf};

/// One iteration in `summary.json`.
#[derive(Debug, Clone, Serialize)]
pub struct IterationSummary {
    /// `j`.
    pub iteration: usize,
    /// RMS error.
    pub rms: f64,
    /// Max error.
    pub max_error: f64,
    /// Final-time error.
    pub final_error: f64,
    /// λ-norm.
    pub lambda_norm: f64,
    /// `σ̄_j` of the update from this trial (`null` on the last).
    pub sigma: Option<f64>,
    /// Samples with a saturated actuator.
    pub saturated_samples: usize,
}

/// One controller's learning run.
#[derive(Debug, Clone, Serialize)]
pub struct RunSummary {
    /// Controller name ("ilc" or the variant's).
    pub controller: String,
    /// Initial guess.
    pub initial_guess: String,
    /// The law, as configured.
    pub law: String,
    /// Whether the stopping tolerance was met.
    pub converged: bool,
    /// Trials run.
    pub iterations: usize,
    /// Per-iteration figures.
    pub per_iteration: Vec<IterationSummary>,
    /// Why the run stopped early, if it did (diverged, trial failed).
    pub error: Option<String>,
}

/// PD baseline figures.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct BaselineSummary {
    /// `K_P`.
    pub kp: f64,
    /// `K_V`.
    pub kv: f64,
    /// RMS error.
    pub rms: f64,
    /// Max error.
    pub max_error: f64,
    /// Final-time error.
    pub final_error: f64,
}

/// `summary.json`: the scenario's controller first (its figures also at the top level).
#[derive(Debug, Clone, Serialize)]
pub struct Summary {
    /// Scenario name.
    pub scenario: String,
    /// Its description.
    pub description: String,
    /// Whether the scenario's controller converged.
    pub converged: bool,
    /// Its trial count.
    pub iterations: usize,
    /// Its per-iteration figures.
    pub per_iteration: Vec<IterationSummary>,
    /// Every controller run (the scenario's and its variants).
    pub runs: Vec<RunSummary>,
    /// PD baseline, where the scenario has one.
    pub pd_baseline: Option<BaselineSummary>,
    /// False while the run is still going (the file is rewritten after every iteration).
    pub complete: bool,
}

/// Output settings.
#[derive(Debug, Clone)]
pub struct RunOptions {
    /// Output folder (created).
    pub out: PathBuf,
    /// No progress lines.
    pub quiet: bool,
}

fn write_atomically(path: &Path, bytes: &[u8]) -> Result<()> {
    let tmp = path.with_extension("json.tmp");
    std::fs::write(&tmp, bytes).with_context(|| format!("writing {}", tmp.display()))?;
    std::fs::rename(&tmp, path).with_context(|| format!("replacing {}", path.display()))
}

fn write_trace(
    path: &Path,
    reference: &Reference,
    trial: &TrialData,
    feedforward: &[DVector<f64>],
) -> Result<()> {
    let mut f = std::io::BufWriter::new(
        std::fs::File::create(path).with_context(|| format!("creating {}", path.display()))?,
    );
    let p = reference.y.first().map_or(0, DVector::len);
    let n = trial.q.first().map_or(0, DVector::len);
    let m = trial.input.first().map_or(0, DVector::len);
    let mut header = vec!["t".to_string()];
    header.extend((0..p).map(|i| format!("y_d{i}")));
    header.extend((0..p).map(|i| format!("y{i}")));
    header.extend((0..p).map(|i| format!("e{i}")));
    header.extend((0..n).map(|i| format!("q{i}")));
    header.extend((0..m).map(|i| format!("v{i}")));
    header.extend((0..feedforward.first().map_or(0, DVector::len)).map(|i| format!("u_ff{i}")));
    writeln!(f, "{}", header.join(","))?;
    for k in 0..trial.time.len() {
        let mut row = vec![format!("{:.6}", trial.time[k])];
        let yd = &reference.y[k];
        row.extend(yd.iter().map(|x| format!("{x:.9e}")));
        row.extend(trial.y[k].iter().map(|x| format!("{x:.9e}")));
        row.extend((yd - &trial.y[k]).iter().map(|x| format!("{x:.9e}")));
        row.extend(trial.q[k].iter().map(|x| format!("{x:.9e}")));
        row.extend(trial.input[k].iter().map(|x| format!("{x:.9e}")));
        if let Some(u) = feedforward.get(k) {
            row.extend(u.iter().map(|x| format!("{x:.9e}")));
        }
        writeln!(f, "{}", row.join(","))?;
    }
    f.flush()
        .with_context(|| format!("writing {}", path.display()))
}

fn summary_of(report: &IterationReport) -> IterationSummary {
    let ErrorMetrics {
        rms,
        max_error,
        final_error,
        lambda_norm,
    } = report.metrics;
    IterationSummary {
        iteration: report.iteration,
        rms,
        max_error,
        final_error,
        lambda_norm,
        sigma: report.contraction,
        saturated_samples: report.saturated_samples,
    }
}

/// Runs every controller of `scenario` on its twin, writing `summary.json` and
/// `traces/CONTROLLER/iteration-NN.csv` into `options.out` as each trial ends.
pub fn run_scenario(scenario: &Scenario, options: &RunOptions) -> Result<Summary> {
    let out = &options.out;
    std::fs::create_dir_all(out.join("traces"))
        .with_context(|| format!("creating {}", out.display()))?;
    let twin = scenario
        .twin()
        .map_err(anyhow::Error::msg)
        .with_context(|| format!("building the twin of {}", scenario.path.display()))?;
    let trajectory = scenario.trajectory();
    let samples = twin.samples(trajectory.duration());
    let reference = Reference::sample(samples, twin.settings.sample_period, |t| {
        trajectory.sample(t)
    });
    let model = scenario.learning_model();
    let desired = model
        .desired_configurations(&reference)
        .map(|[q, _, _]| q)
        .unwrap_or_else(|_| reference.y.clone());
    let mut summary = Summary {
        scenario: scenario.spec.name.clone(),
        description: scenario.spec.description.clone(),
        converged: false,
        iterations: 0,
        per_iteration: Vec::new(),
        runs: Vec::new(),
        pd_baseline: None,
        complete: false,
    };
    let summary_path = out.join("summary.json");
    let save = |s: &Summary| {
        write_atomically(
            &summary_path,
            &serde_json::to_vec_pretty(s).expect("summary serialises"),
        )
    };
    let lambda = scenario.spec.controller.lambda.unwrap_or(1.0);
    for (index, setup) in scenario.controllers().into_iter().enumerate() {
        let ControllerSetup {
            name,
            law,
            initial_guess: guess,
        } = setup;
        let inertia_bound = match law.gain {
            ilc::LearningGain::Paper {
                inertia_bound: Some(b),
                ..
            } => b,
            _ => model.inertia_bound(&desired),
        };
        let learner = Learner {
            model: model.clone(),
            law,
            reference: reference.clone(),
            stop: scenario.stop_rule(),
            q_filter: scenario
                .spec
                .controller
                .q_filter_hz
                .and_then(|hz| ilc::QFilter::new(hz, twin.settings.sample_period)),
            lambda,
            inertia_bound,
        };
        let mut plant = TwinPlant {
            twin: twin.clone(),
            reference: trajectory.clone(),
        };
        let trace_dir = out.join("traces").join(&name);
        std::fs::create_dir_all(&trace_dir)
            .with_context(|| format!("creating {}", trace_dir.display()))?;
        summary.runs.push(RunSummary {
            controller: name.clone(),
            initial_guess: format!("{guess:?}"),
            law: format!("{law:?}"),
            converged: false,
            iterations: 0,
            per_iteration: Vec::new(),
            error: None,
        });
        save(&summary)?;
        let u0 = match initial_guess(guess, &model, &reference) {
            Ok(u) => u,
            Err(e) => {
                summary.runs[index].error = Some(format!("initial guess: {e}"));
                save(&summary)?;
                continue;
            }
        };
        let quiet = options.quiet;
        let result = learner.run(&mut plant, u0, |report, trial, input| {
            let path = trace_dir.join(format!("iteration-{:02}.csv", report.iteration));
            write_trace(&path, &reference, trial, input).map_err(|e| format!("{e:#}"))?;
            let run = &mut summary.runs[index];
            run.per_iteration.push(summary_of(report));
            run.iterations = run.per_iteration.len();
            if index == 0 {
                summary.per_iteration = run.per_iteration.clone();
                summary.iterations = run.iterations;
            }
            save(&summary).map_err(|e| format!("{e:#}"))?;
            if !quiet {
                let sigma = report.contraction.map_or(String::new(), |s| format!("  σ̄ {s:.3}"));
                eprintln!("{:>16} {:<16} j = {:>2}  RMS {:.5}  max {:.5}{sigma}", scenario.spec.name, name, report.iteration, report.metrics.rms, report.metrics.max_error);
                if law.acceleration_weight != 0.0 && report.contraction.is_some_and(|s| s >= 1.0) {
                    eprintln!("{:>16} {:<16} warning: σ̄ = {:.3} ≥ 1, eq. (27) does not hold; convergence is not guaranteed", "", name, report.contraction.unwrap_or(0.0));
                }
            }
            Ok(())
        });
        let run = &mut summary.runs[index];
        match result {
            Ok(outcome) => run.converged = outcome.converged,
            Err(e) => {
                if !quiet {
                    eprintln!("{:>16} {:<16} stopped: {e}", scenario.spec.name, name);
                }
                run.error = Some(e.to_string());
            }
        }
        if index == 0 {
            summary.converged = summary.runs[0].converged;
        }
        save(&summary)?;
    }
    if let Some(gains) = scenario.baseline() {
        let mut plant = TwinPlant {
            twin: twin.clone(),
            reference: trajectory.clone(),
        };
        match ilc::pd_baseline(&mut plant, &reference, model.controls(), gains, lambda) {
            Ok((m, trial)) => {
                let zero = vec![DVector::zeros(model.controls()); reference.len()];
                write_trace(
                    &out.join("traces").join("pd.csv"),
                    &reference,
                    &trial,
                    &zero,
                )?;
                summary.pd_baseline = Some(BaselineSummary {
                    kp: gains.kp,
                    kv: gains.kv,
                    rms: m.rms,
                    max_error: m.max_error,
                    final_error: m.final_error,
                });
                if !options.quiet {
                    eprintln!(
                        "{:>16} {:<16} RMS {:.5}  max {:.5}",
                        scenario.spec.name, "pd", m.rms, m.max_error
                    );
                }
            }
            Err(e) => eprintln!(
                "{:>16} {:<16} PD baseline failed: {e}",
                scenario.spec.name, "pd"
            ),
        }
    }
    summary.complete = true;
    save(&summary)?;
    Ok(summary)
}
