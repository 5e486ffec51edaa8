//! One CSV file per trial (`traces/CONTROLLER/iteration-NN.csv`, `traces/pd.csv`), and the
//! summary line of a trial.

use anyhow::{Context, Result};
use ilc::{ErrorMetrics, IterationReport, Reference, TrialData};
use nalgebra::DVector;
use softilc_files::{IterationSummary, TrialTrace};
use std::io::Write;
use std::path::Path;

/// Writes one trial's trace: time, reference, output, error, `q`, the applied input and the
/// feedforward (`t,y_d0…,y0…,e0…,q0…,v0…,u_ff0…`).
pub(crate) fn write_trace(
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
        row.extend(
            reference
                .error(k, &trial.y[k])
                .iter()
                .map(|x| format!("{x:.9e}")),
        );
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

/// Removes the `iteration-NN.csv` of an earlier run into the same folder, so that a shorter run
/// never leaves a longer one's last trials beside its own (other files are left alone).
pub(crate) fn remove_old_traces(dir: &Path) -> Result<()> {
    let entries = std::fs::read_dir(dir).with_context(|| format!("reading {}", dir.display()))?;
    for entry in entries.flatten() {
        let name = entry.file_name();
        let name = name.to_string_lossy();
        let ours = name
            .strip_prefix("iteration-")
            .and_then(|n| n.strip_suffix(".csv"))
            .is_some_and(|n| !n.is_empty() && n.chars().all(|c| c.is_ascii_digit()));
        if ours {
            std::fs::remove_file(entry.path())
                .with_context(|| format!("removing {}", entry.path().display()))?;
        }
    }
    Ok(())
}

/// A trial's line in summary.json's `per_iteration`. `plant_is_model`: the twin's dynamics
/// are the model's, so σ̄ on the plant is σ̄ (not for trial-domain laws, whose σ̄ is the
/// linear model's prediction).
pub fn summary_of(report: &IterationReport, plant_is_model: bool) -> IterationSummary {
    let ErrorMetrics {
        rms,
        max_error,
        final_error,
        lambda_norm,
        ref rms_component,
        ref final_error_component,
    } = report.metrics;
    IterationSummary {
        iteration: report.iteration,
        rms,
        max_error,
        final_error,
        lambda_norm,
        met: report.met,
        rms_component: rms_component.clone(),
        final_error_component: final_error_component.clone(),
        sigma: report.contraction,
        sigma_true_plant: report
            .plant_contraction
            .or(report.contraction.filter(|_| plant_is_model)),
        saturated_samples: report.saturated_samples,
        predicted_rms: report.predicted_rms,
        rejected: report.rejected,
        shortfall_max: report.shortfall.max,
        shortfall_rms: report.shortfall.rms,
        shortfall_max_component: report.shortfall.max_component.clone(),
        projected_samples: report.projection.as_ref().map_or(0, |p| p.samples),
        withheld_max_component: (report.projection.as_ref())
            .filter(|p| p.samples > 0)
            .map_or_else(Vec::new, |p| p.withheld_max.clone()),
    }
}

/// A trial as the figures see it (time, outputs and configurations per sample).
pub(crate) fn trial_trace(trial: &TrialData) -> TrialTrace {
    TrialTrace {
        time: trial.time.clone(),
        y: columns(&trial.y),
        q: columns(&trial.q),
    }
}

/// The reference as a trace (no configurations).
pub(crate) fn reference_trace(reference: &Reference) -> TrialTrace {
    TrialTrace {
        time: reference.time.clone(),
        y: columns(&reference.y),
        q: Vec::new(),
    }
}

fn columns(v: &[DVector<f64>]) -> Vec<Vec<f64>> {
    v.iter().map(|x| x.iter().copied().collect()).collect()
}
