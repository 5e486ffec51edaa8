//! The identification studies' section: `out/identify-NAME/summary.json` of every study in
//! `scenarios/identify/` (docs/identify.md).

use super::common::{fmt4, read_json};
use anyhow::{Result, bail};
use softilc_files::IdentificationSummary;
use std::fmt::Write as _;
use std::path::Path;

const INTRO: &str = "## Identification (`cargo xtask identify NAME`)\n\nEach study excites a hidden arm (the scenario's `plant.robot`) on the twin with the rig's sensing, fits the scenario's robot file to it by equation error (`softilc identify`, docs/identify.md), and learns the scenario with the nominal, the fitted and the true (matched) model against that same arm.\n\n";

/// The section, one block per study; a study never run is an error naming its command.
pub(super) fn identification_section(out: &Path, scenarios: &Path) -> Result<String> {
    let mut s = INTRO.to_owned();
    let folder = scenarios.join("identify");
    let names = if folder.is_dir() {
        softilc_files::ron_stems(&folder)?
    } else {
        Vec::new()
    };
    for name in names {
        let path = out.join(format!("identify-{name}")).join("summary.json");
        if !path.is_file() {
            bail!(
                "{} is missing: run `cargo xtask identify {name}` first",
                path.display()
            );
        }
        let study: IdentificationSummary = read_json(&path)?;
        s.push_str(&block(&study));
    }
    Ok(s)
}

fn file_name(path: &str) -> &str {
    Path::new(path)
        .file_name()
        .and_then(|n| n.to_str())
        .unwrap_or(path)
}

fn block(study: &IdentificationSummary) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "### `{}`\n\nThe hidden arm `{}`, excited for {:.0} s (σ = {} rad on the bends, {} µm steps on δL), fitted from `{}` in {:.1} s (condition number {:.1}).\n",
        study.scenario,
        file_name(&study.plant),
        study.excitation_seconds,
        study.sensing.angle_noise,
        study.sensing.dl_step * 1e6,
        file_name(&study.robot),
        study.fit_seconds,
        study.condition
    );
    s.push_str(
        "| parameter | start | fitted ± std. error | truth | error |\n|---|---|---|---|---|\n",
    );
    for p in &study.parameters {
        let _ = writeln!(
            s,
            "| `{}` | {} | {:.5} ± {:.2} % | {} | {:+.3} % |",
            p.name,
            p.start,
            p.fitted,
            100.0 * p.std_error / p.fitted.abs(),
            p.truth,
            100.0 * p.relative_error
        );
    }
    s.push('\n');
    let coordinates = study.coordinates.join(", ");
    let _ = writeln!(
        s,
        "| held-out trial | fit % ({coordinates}), fitted model | start model |\n|---|---|---|"
    );
    for v in &study.validation {
        let list = |x: &[f64]| {
            x.iter()
                .map(|f| format!("{f:.1}"))
                .collect::<Vec<_>>()
                .join(", ")
        };
        let _ = writeln!(
            s,
            "| {} | {} | {} |",
            v.trial,
            list(&v.fit_percent),
            list(&v.start_fit_percent)
        );
    }
    s.push('\n');
    s.push_str("| controller | model | trials to the tolerance | RMS j = 0 | trials run | RMS last | σ̄ on the model (max) | σ̄ on the arm (max) |\n|---|---|---|---|---|---|---|---|\n");
    let controllers: Vec<&str> = study
        .runs
        .first()
        .map(|r| {
            r.controllers
                .iter()
                .map(|c| c.controller.as_str())
                .collect()
        })
        .unwrap_or_default();
    for controller in controllers {
        for run in &study.runs {
            let Some(c) = run.controllers.iter().find(|c| c.controller == controller) else {
                continue;
            };
            let trials = c
                .to_tolerance
                .map_or_else(|| "not reached".to_string(), |n| n.to_string());
            let ran = if c.converged {
                c.iterations.to_string()
            } else {
                format!("{} (not converged)", c.iterations)
            };
            let _ = writeln!(
                s,
                "| {controller} | {} | {trials} | {} | {ran} | {} | {} | {} |",
                run.model,
                fmt4(c.rms.first().copied()),
                fmt4(c.rms.last().copied()),
                fmt4(c.sigma_model_max),
                fmt4(c.sigma_true_plant_max)
            );
        }
    }
    s.push('\n');
    s
}
