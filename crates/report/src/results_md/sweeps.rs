//! The shipped sweeps' sections: robustness and learning laws (named cases), gain tuning (a grid).

use super::common::{fmt4, read_json};
use anyhow::{Result, bail};
use softilc_files::{CellSummary, SweepSummary, SweepValue};
use std::path::Path;

const ROBUSTNESS_INTRO: &str = "## Robustness (`scenarios/sweeps/robustness.ron`)\n\nEach scenario's shipped default law against a true plant that differs from its model (`plant.scale`,\nnoise on y and ẏ, an initial-state error), and the paper's eq. (34) law on the nominal plant. Each cell:\n`✓ j = N, x`: converged, N the first iteration below the tolerance, x the final RMS; `✗ x after N`: not\nconverged in the scenario's N iterations. Why each fails or holds: `docs/learning.md`, \"Robustness\".\n\n";

const LAWS_INTRO: &str = "## Learning laws (`scenarios/sweeps/laws.ron`)\n\nThe shipped default law, norm-optimal ILC and the gradient law on the trial linearisation (at their\nschema defaults: `NormOptimal()`, `Gradient()`), and the paper's eq. (34), each with the scenario's\nown stop rule and budget. Cells as above (Regulation's measure is the final-time error; its cells\nshow the RMS). How the trial-domain laws work and where they fail: `docs/learning.md`,\n\"Norm-optimal ILC\".\n\n";

/// A finished sweep's `out/sweep-NAME/summary.json`, or an error saying how to make it.
fn sweep_summary(out: &Path, name: &str) -> Result<SweepSummary> {
    let path = out.join(format!("sweep-{name}")).join("summary.json");
    if !path.is_file() {
        bail!(
            "{} is missing: run `cargo xtask sweep {name}` first",
            path.display()
        );
    }
    let summary: SweepSummary = read_json(&path)?;
    if !summary.complete {
        bail!(
            "{} is from a sweep that did not finish: run `cargo xtask sweep {name}` again",
            path.display()
        );
    }
    Ok(summary)
}

/// One cell as a table entry: converged (iterations to tolerance), or not, and the final RMS.
fn cell_entry(cell: &CellSummary) -> String {
    let rms = fmt4(cell.final_rms);
    if let Some(error) = &cell.error {
        let short: String = error.chars().take(48).collect();
        return format!("✗ stopped ({short}…)");
    }
    match (cell.converged, cell.iterations_to_tolerance) {
        (true, Some(j)) => format!("✓ j = {j}, {rms}"),
        _ => format!("✗ {rms} after {}", cell.iterations),
    }
}

/// The robustness table: rows the scenarios, columns the cases of `scenarios/sweeps/robustness.ron`.
pub(super) fn robustness_section(out: &Path) -> Result<String> {
    Ok(cases_section(
        &sweep_summary(out, "robustness")?,
        ROBUSTNESS_INTRO,
    ))
}

/// The learning laws side by side: the cases of `scenarios/sweeps/laws.ron`.
pub(super) fn laws_section(out: &Path) -> Result<String> {
    Ok(cases_section(&sweep_summary(out, "laws")?, LAWS_INTRO))
}

/// The distinct values of `key` over the cells, in the order they first appear.
fn first_seen(cells: &[CellSummary], key: fn(&CellSummary) -> &str) -> Vec<&str> {
    let mut seen: Vec<&str> = Vec::new();
    for c in cells {
        let k = key(c);
        if !seen.contains(&k) {
            seen.push(k);
        }
    }
    seen
}

/// A named-case sweep's table: rows the scenarios, columns the cases (in the cells' order, `n/a`
/// where a case does not apply), a count of converged cells per case, `intro` above it.
fn cases_section(summary: &SweepSummary, intro: &str) -> String {
    let cells = &summary.cells;
    let cases = first_seen(cells, |c| &c.cell);
    let scenarios = first_seen(cells, |c| &c.scenario);
    let mut out = String::from(intro);
    out.push_str(&format!("| scenario | {} |\n", cases.join(" | ")));
    out.push_str(&format!("|---|{}\n", "---|".repeat(cases.len())));
    let mut survived = vec![0usize; cases.len()];
    let mut applicable = vec![0usize; cases.len()];
    for scenario in &scenarios {
        let mut row = Vec::with_capacity(cases.len());
        for (i, case) in cases.iter().enumerate() {
            let cell = cells
                .iter()
                .find(|c| c.scenario == *scenario && c.cell == *case);
            survived[i] += usize::from(cell.is_some_and(|c| c.converged));
            applicable[i] += usize::from(cell.is_some());
            row.push(cell.map_or("n/a".to_owned(), cell_entry));
        }
        out.push_str(&format!("| {scenario} | {} |\n", row.join(" | ")));
    }
    let counts: Vec<String> = survived
        .iter()
        .zip(&applicable)
        .map(|(n, of)| format!("{n} of {of}"))
        .collect();
    out.push_str(&format!("| **converged** | {} |\n", counts.join(" | ")));
    out.push_str(&format!(
        "\n{} cells in {:.1} s on {} parallel jobs.\n",
        cells.len(),
        summary.wall_time,
        summary.jobs
    ));
    out
}

/// An axis value as JSON writes it (`5.0`, not `5`): the table's row and column labels.
fn json_label(value: &SweepValue) -> String {
    serde_json::to_string(value).unwrap_or_else(|_| value.label())
}

/// The value a cell sets `field` to.
fn value_of<'a>(cell: &'a CellSummary, field: &str) -> Option<&'a SweepValue> {
    cell.overrides
        .0
        .iter()
        .find(|(f, _)| f == field)
        .map(|(_, v)| v)
}

/// Gain tuning: the K_P × K_V sweep on Track as a table of iterations to tolerance.
pub(super) fn tuning_section(out: &Path) -> Result<String> {
    let summary = sweep_summary(out, "track-gains")?;
    let [rows, columns] = summary.axes.as_slice() else {
        bail!(
            "sweep track-gains has {} axes, the table needs two",
            summary.axes.len()
        );
    };
    let labels: Vec<String> = columns.values.iter().map(json_label).collect();
    let (kp, kv) = (&rows.field, &columns.field);
    let mut out = format!(
        "## Gain tuning (`scenarios/sweeps/track-gains.ron`)\n\nThe default law on Track over {kp} × {kv}: first iteration below the tolerance (and final RMS); the\nheat map is `out/sweep-track-gains/heatmap-track.svg`.\n\n| {kp} ↓ {kv} → | {} |\n|---|{}\n",
        labels.join(" | "),
        "---|".repeat(labels.len())
    );
    for row in &rows.values {
        let entries: Vec<String> = columns
            .values
            .iter()
            .map(|column| {
                summary
                    .cells
                    .iter()
                    .find(|c| value_of(c, kp) == Some(row) && value_of(c, kv) == Some(column))
                    .map_or("—".to_owned(), cell_entry)
            })
            .collect();
        out.push_str(&format!(
            "| {} | {} |\n",
            json_label(row),
            entries.join(" | ")
        ));
    }
    Ok(out)
}
