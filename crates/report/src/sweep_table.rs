//! A sweep's report: `table.md` and, for a two-axis grid, `heatmap-SCENARIO.{png,svg}`,
//! drawn from the sweep file's spec and the sweep's `summary.json` alone.

use crate::figures::{HeatCell, HeatMap, heatmap_figure};
use anyhow::Result;
use softilc_files::{
    AxisSpec, SweepMeasure, SweepSpec, SweepSummary, SweepValue, cell_text, describe_overrides,
    short_number, write_atomically,
};
use std::path::Path;

/// Writes `out/table.md` and, for a two-axis grid, one heat map per scenario. A heat map
/// that cannot be drawn is returned as a warning (the numbers are on disk).
pub fn write_sweep_report(
    out: &Path,
    spec: &SweepSpec,
    summary: &SweepSummary,
) -> Result<Vec<String>> {
    write_atomically(&out.join("table.md"), table_md(spec, summary).as_bytes())?;
    let mut warnings = Vec::new();
    if let Some([rows, columns]) = spec.axes.as_deref() {
        for scenario in &summary.scenarios {
            let stem = out.join(format!("heatmap-{scenario}"));
            if let Err(e) = draw_heatmap(&stem, spec, summary, scenario, rows, columns) {
                warnings.push(format!("{} warning: {e:#}", spec.name));
            }
        }
    }
    Ok(warnings)
}

/// Markdown table text: no `|` or line breaks.
fn escape(text: &str) -> String {
    text.replace('|', "\\|").replace(['\n', '\r'], " ")
}

/// `table.md`: rows scenarios and columns cases; for a two-axis grid one table per scenario,
/// rows the first axis' values and columns the second's; else one row per cell.
fn table_md(spec: &SweepSpec, summary: &SweepSummary) -> String {
    let mut md = format!("# Sweep {}\n\n", spec.name);
    if !spec.description.is_empty() {
        md.push_str(&format!("{}\n\n", spec.description));
    }
    md.push_str(&format!(
        "From `{}`. Each cell: `✓ j=N, RMS x`: converged, N the first iteration below the \
         tolerance, x the final RMS; `✗ RMS x after N`: not converged in N iterations; `✗ (…)`: \
         stopped (diverged, a trial failed; the whole error is in `summary.json`). Measure: {:?}. \
         Each run is in `cells/SCENARIO/CELL/`.\n\n",
        summary.file, spec.measure
    ));
    let find = |scenario: &str, index: &[usize]| {
        summary
            .cells
            .iter()
            .find(|c| c.scenario == scenario && c.index == index)
            .map_or_else(|| "n/a".to_owned(), cell_text)
    };
    let row = |cells: Vec<String>| format!("| {} |\n", cells.join(" | "));
    let rule = |n: usize| format!("|{}\n", "---|".repeat(n));
    match (spec.axes.as_deref(), spec.cases.as_deref()) {
        (Some([a, b]), _) => {
            for scenario in &summary.scenarios {
                md.push_str(&format!(
                    "## {scenario}\n\nRows: `{}`; columns: `{}`.\n\n",
                    a.field, b.field
                ));
                let mut head = vec![format!("{} ↓ {} →", escape(&a.field), escape(&b.field))];
                head.extend(b.values.iter().map(|v| escape(&v.label())));
                md.push_str(&row(head));
                md.push_str(&rule(b.values.len() + 1));
                for (i, va) in a.values.iter().enumerate() {
                    let mut cells = vec![escape(&va.label())];
                    cells.extend((0..b.values.len()).map(|j| escape(&find(scenario, &[i, j]))));
                    md.push_str(&row(cells));
                }
                md.push('\n');
            }
        }
        (Some(axes), _) => {
            for scenario in &summary.scenarios {
                md.push_str(&format!("## {scenario}\n\n"));
                let mut head: Vec<String> = axes.iter().map(|a| escape(&a.field)).collect();
                head.push("result".into());
                md.push_str(&row(head));
                md.push_str(&rule(axes.len() + 1));
                for c in summary.cells.iter().filter(|c| c.scenario == *scenario) {
                    let mut cells: Vec<String> = c
                        .overrides
                        .0
                        .iter()
                        .map(|(_, v)| escape(&v.label()))
                        .collect();
                    cells.push(escape(&cell_text(c)));
                    md.push_str(&row(cells));
                }
                md.push('\n');
            }
        }
        (None, cases) => {
            let cases = cases.unwrap_or_default();
            let mut head = vec!["scenario".to_owned()];
            head.extend(cases.iter().map(|c| escape(&c.name)));
            md.push_str(&row(head));
            md.push_str(&rule(cases.len() + 1));
            for scenario in &summary.scenarios {
                let mut cells = vec![escape(scenario)];
                cells.extend((0..cases.len()).map(|k| escape(&find(scenario, &[k]))));
                md.push_str(&row(cells));
            }
            md.push('\n');
            md.push_str("Cases:\n\n");
            for c in cases {
                md.push_str(&format!(
                    "- {}: {}\n",
                    escape(&c.name),
                    describe_overrides(&c.set)
                ));
            }
        }
    }
    md
}

/// `heatmap-SCENARIO.{png,svg}` of a two-axis grid: rows the first axis (first value at the
/// bottom), columns the second.
fn draw_heatmap(
    stem: &Path,
    spec: &SweepSpec,
    summary: &SweepSummary,
    scenario: &str,
    rows: &AxisSpec,
    columns: &AxisSpec,
) -> Result<()> {
    let iterations = spec.measure == SweepMeasure::Iterations;
    let cells: Vec<Vec<HeatCell>> = (0..rows.values.len())
        .map(|i| {
            (0..columns.values.len())
                .map(|j| {
                    let found = summary
                        .cells
                        .iter()
                        .find(|c| c.scenario == scenario && c.index == [i, j]);
                    match found {
                        None => HeatCell::Mark("?".into()),
                        Some(c) if c.error.is_some() || !c.done => HeatCell::Mark("✗".into()),
                        Some(c) if iterations => match c.iterations_to_tolerance {
                            Some(j) => HeatCell::Value {
                                value: j as f64,
                                label: format!("j = {j}"),
                            },
                            None => HeatCell::Mark("—".into()),
                        },
                        // ✓: the run met its tolerance.
                        Some(c) => match c.final_rms {
                            Some(rms) => HeatCell::Value {
                                value: rms,
                                label: if c.converged {
                                    format!("✓ {}", short_number(rms))
                                } else {
                                    short_number(rms)
                                },
                            },
                            None => HeatCell::Mark("✗".into()),
                        },
                    }
                })
                .collect()
        })
        .collect();
    let labels = |a: &AxisSpec| a.values.iter().map(SweepValue::label).collect::<Vec<_>>();
    let (row_labels, column_labels) = (labels(rows), labels(columns));
    let title = format!(
        "{}: {scenario}, {}",
        spec.name,
        if iterations {
            "iterations to tolerance"
        } else {
            "final RMS error"
        }
    );
    // The marks that occur, with what they mean.
    let marks: Vec<(&str, &str)> = [
        ("✗", "stopped (error)"),
        ("—", "tolerance not met"),
        ("?", "no result"),
    ]
    .into_iter()
    .filter(|(m, _)| {
        cells
            .iter()
            .flatten()
            .any(|c| *c == HeatCell::Mark((*m).to_owned()))
    })
    .collect();
    heatmap_figure(
        stem,
        &HeatMap {
            title: &title,
            row_label: &rows.field,
            rows: &row_labels,
            column_label: &columns.field,
            columns: &column_labels,
            cells: &cells,
            scale_label: if iterations {
                "first j below tolerance"
            } else {
                "final RMS"
            },
            log_scale: !iterations,
            marks: &marks,
        },
    )
}
