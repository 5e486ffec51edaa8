//! The figures of a run, drawn from its summary and its last trials: `figures/rms`,
//! `tracking`, `backbone` and, for a tip-position output, `path3d`.

use crate::figures;
use anyhow::Result;
use kinematics::{OutputMap, Parametrization};
use softilc_files::{Robot, RunTraces, Summary, TrialTrace, coordinate_names};
use std::path::Path;

/// Backbone snapshots of the last trial in `figures/backbone`.
const BACKBONE_SNAPSHOTS: usize = 8;
/// Points along each backbone snapshot.
const BACKBONE_POINTS: usize = 20;

/// Axis labels of the output components.
fn output_labels(robot: &Robot, p: usize) -> Vec<String> {
    let model = &robot.model;
    let unit = |name: &str| {
        if name.starts_with('δ') {
            format!("{name} (m)")
        } else if name.starts_with('φ') || name.starts_with('θ') || name.starts_with("Σθ") {
            format!("{name} (rad)")
        } else {
            name.to_owned()
        }
    };
    match &robot.output {
        OutputMap::Identity => coordinate_names(model).iter().map(|n| unit(n)).collect(),
        OutputMap::Sum => {
            let delta = model.segments().first().is_some_and(|s| {
                matches!(
                    s.segment.parametrization(),
                    Parametrization::DeltaPcc { .. }
                )
            });
            let names = if delta {
                ["ΣΔx", "ΣΔy", "δL"]
            } else {
                ["φ", "Σθ", "δL"]
            };
            names.iter().map(|n| unit(n)).collect()
        }
        OutputMap::TipPosition => ["x (m)", "y (m)", "z (m)"].map(String::from).to_vec(),
        OutputMap::Linear(_) => (0..p).map(|i| format!("y{i}")).collect(),
    }
}

/// What `figures/rms` shows, copied out of the summary so that drawing holds no lock.
/// One controller's curves: name, RMS, σ̄ on the model, σ̄ on the true plant.
type Curve = (String, Vec<f64>, Vec<Option<f64>>, Vec<Option<f64>>);

struct RmsCurves {
    title: String,
    curves: Vec<Curve>,
    pd_rms: Option<f64>,
}

impl RmsCurves {
    fn of(summary: &Summary) -> Self {
        Self {
            title: format!("{}: RMS error per iteration", summary.scenario),
            curves: summary
                .runs
                .iter()
                .map(|r| {
                    let (sigma, truth) = r.sigmas();
                    (r.controller.clone(), r.rms(), sigma, truth)
                })
                .collect(),
            pd_rms: summary.pd_baseline.map(|b| b.rms),
        }
    }

    /// `figures/rms`: every controller's learning curve, the PD RMS and the tolerance.
    fn draw(&self, dir: &Path, tolerance: Option<f64>) -> Result<()> {
        let series: Vec<figures::RmsSeries<'_>> = self
            .curves
            .iter()
            .map(|(label, rms, sigma, truth)| figures::RmsSeries {
                label,
                rms,
                sigma,
                sigma_true_plant: truth,
            })
            .collect();
        figures::rms_figure(
            &dir.join("rms"),
            &self.title,
            &series,
            self.pd_rms,
            tolerance,
        )
    }
}

/// `figures/rms` of `summary`: every controller's learning curve, the PD RMS and the
/// stopping `tolerance` (none for one per component, which the aggregate RMS is not held to).
pub fn draw_rms_figure(dir: &Path, summary: &Summary, tolerance: Option<f64>) -> Result<()> {
    RmsCurves::of(summary).draw(dir, tolerance)
}

/// Every figure of a finished run into `dir`: `rms`, then those of the last trial.
pub fn draw_run_figures(
    dir: &Path,
    robot: &Robot,
    summary: &Summary,
    traces: &RunTraces,
    tolerance: Option<f64>,
) -> Result<()> {
    draw_rms_figure(dir, summary, tolerance)?;
    match &traces.last {
        Some(last) => draw_last_trial(dir, robot, &summary.scenario, traces, last),
        None => Ok(()),
    }
}

/// `figures/tracking` and `figures/backbone` of the scenario's controller's last trial (and
/// the PD trial beside it); `figures/path3d` too when the output is the tip position.
fn draw_last_trial(
    dir: &Path,
    robot: &Robot,
    name: &str,
    traces: &RunTraces,
    last: &TrialTrace,
) -> Result<()> {
    let reference = &traces.reference;
    let p = reference.y.first().map_or(0, Vec::len);
    let mut outputs: Vec<(&str, &[Vec<f64>])> = vec![("ILC, last iteration", &last.y)];
    if let Some(pd) = &traces.pd {
        outputs.push(("PD", &pd.y));
    }
    figures::tracking_figure(
        &dir.join("tracking"),
        &format!("{name}: output against the reference"),
        &reference.time,
        &reference.y,
        &outputs,
        &output_labels(robot, p),
    )?;
    let g = robot.model.gravity();
    figures::backbone_figure(
        &dir.join("backbone"),
        &format!("{name}: backbone, last iteration"),
        &backbone_snapshots(robot, last),
        [g.x, g.y, g.z],
    )?;
    if robot.output == OutputMap::TipPosition {
        let points =
            |ys: &[Vec<f64>]| -> Vec<[f64; 3]> { ys.iter().map(|y| [y[0], y[1], y[2]]).collect() };
        figures::path3d_figure(
            &dir.join("path3d"),
            &format!("{name}: tip path, last iteration"),
            robot.model.gravity().into(),
            &points(&reference.y),
            &[("ILC, last iteration", &points(&last.y))],
        )?;
    }
    Ok(())
}

/// The backbone at evenly spaced samples of `trial`, first and last included: (time, points
/// in the base frame).
fn backbone_snapshots(robot: &Robot, trial: &TrialTrace) -> Vec<(f64, Vec<[f64; 3]>)> {
    let chain = robot.model.chain();
    let samples = trial.q.len();
    let snapshots = BACKBONE_SNAPSHOTS.min(samples);
    (0..snapshots)
        .map(|i| {
            let k = if snapshots > 1 {
                i * (samples - 1) / (snapshots - 1)
            } else {
                0
            };
            let points = chain
                .backbone(&trial.q[k], BACKBONE_POINTS)
                .iter()
                .map(|v| [v.x, v.y, v.z])
                .collect();
            (trial.time[k], points)
        })
        .collect()
}
