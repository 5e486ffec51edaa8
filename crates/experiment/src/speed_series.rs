//! A scenario replayed at several durations.

use crate::plan::{Scenario, Target};
use crate::run::{RunObserver, RunOptions, run_scenario};
use anyhow::{Context, Result};
use softilc_files::{SpeedPoint, SpeedSeriesSummary, write_json_atomically};

/// Runs `scenario` once per duration of its `speed_series` (fastest first) into
/// `options.out/duration-D s/`, with `options.out/summary.json` rewritten after every run.
pub fn run_speed_series(
    scenario: &Scenario,
    options: &RunOptions,
    observer: &dyn RunObserver,
) -> Result<SpeedSeriesSummary> {
    let out = &options.out;
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let mut durations = scenario.spec.speed_series.clone();
    durations.sort_by(f64::total_cmp);
    let mut series = SpeedSeriesSummary {
        scenario: scenario.spec.name.clone(),
        description: scenario.spec.description.clone(),
        speed_series: Vec::new(),
        complete: false,
    };
    let path = out.join("summary.json");
    let save = |s: &SpeedSeriesSummary| write_json_atomically(&path, s);
    save(&series)?;
    // Every retimed scenario is checked, and its plan built, before the first run starts.
    let retimed: Vec<(f64, Scenario)> = durations
        .iter()
        .map(|&d| scenario.with_duration(d).map(|s| (d, s)))
        .collect::<Result<_, _>>()?;
    for (duration, s) in &retimed {
        let plan = s.plan(Target::on_hardware(options.hardware.is_some()))?;
        // --strict refuses the whole series before any trial, whichever duration fails.
        if options.strict {
            crate::run::refuse_if_strict(s, &crate::certify::certify(s, &plan))
                .map_err(|e| e.context(format!("t_f = {duration} s")))?;
        }
    }
    let mut failures = Vec::new();
    for (duration, retimed) in retimed {
        let folder = format!("duration-{duration}s");
        let run = run_scenario(
            &retimed,
            &RunOptions {
                out: out.join(&folder),
                ..options.clone()
            },
            observer,
        );
        let point = match run {
            Ok(summary) => SpeedPoint {
                duration,
                folder,
                converged: summary.converged(),
                iterations: summary.iterations(),
                rms_first: summary.per_iteration().first().map(|r| r.rms),
                rms_final: summary.per_iteration().last().map(|r| r.rms),
                pd_rms: summary.pd_baseline.map(|b| b.rms),
                error: summary.runs.first().and_then(|r| r.error.clone()),
            },
            // A failed run (I/O, a panic) is recorded and the series goes on.
            Err(e) => {
                failures.push(format!("{duration} s: {e:#}"));
                SpeedPoint {
                    duration,
                    folder,
                    converged: false,
                    iterations: 0,
                    rms_first: None,
                    rms_final: None,
                    pd_rms: None,
                    error: Some(format!("run failed: {e:#}")),
                }
            }
        };
        series.speed_series.push(point);
        save(&series)?;
    }
    series.complete = true;
    save(&series)?;
    if !failures.is_empty() {
        anyhow::bail!("speed series: {}", failures.join("; "));
    }
    Ok(series)
}
