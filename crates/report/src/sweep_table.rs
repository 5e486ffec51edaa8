//! A sweep's report: `table.md`, for a two-axis grid `heatmap-SCENARIO.{png,svg}`, for a
//! Monte Carlo sweep `histogram-SCENARIO.{png,svg}` and `samples.csv`, and `index.html` (the
//! table and figures as one self-contained page), drawn from the sweep file's spec and the
//! sweep's `summary.json` alone: the same files whether the cells ran here or on a cluster.

use crate::figures::{HeatCell, HeatMap, Histogram, heatmap_figure, histogram_figure};
use anyhow::Result;
use softilc_files::{
    AxisSpec, MonteCarloSummary, Quantiles, SweepMeasure, SweepSpec, SweepSummary, SweepValue,
    cell_text, describe_overrides, short_number, write_atomically,
};
use std::path::Path;

/// Writes `out/table.md`, the figures (a heat map per scenario of a two-axis grid, a
/// histogram per scenario of a Monte Carlo sweep, with its `samples.csv`) and `out/index.html`.
/// A figure that cannot be drawn is returned as a warning (the numbers are on disk).
pub fn write_sweep_report(
    out: &Path,
    spec: &SweepSpec,
    summary: &SweepSummary,
) -> Result<Vec<String>> {
    let table = table_md(spec, summary);
    write_atomically(&out.join("table.md"), table.as_bytes())?;
    let mut warnings = Vec::new();
    let mut figures = Vec::new();
    if let Some([rows, columns]) = spec.axes.as_deref() {
        for scenario in &summary.scenarios {
            let stem = format!("heatmap-{scenario}");
            match draw_heatmap(&out.join(&stem), spec, summary, scenario, rows, columns) {
                Ok(()) => figures.push(stem),
                Err(e) => warnings.push(format!("{} warning: {e:#}", spec.name)),
            }
        }
    }
    if summary.samples.is_some() {
        write_atomically(&out.join("samples.csv"), samples_csv(summary).as_bytes())?;
        for result in &summary.monte_carlo {
            let stem = format!("histogram-{}", result.scenario);
            match draw_histogram(&out.join(&stem), spec, summary, result) {
                Ok(()) => figures.push(stem),
                Err(e) => warnings.push(format!("{} warning: {e:#}", spec.name)),
            }
        }
    }
    write_atomically(
        &out.join("index.html"),
        page(spec, &table, out, &figures).as_bytes(),
    )?;
    Ok(warnings)
}

/// `index.html`: the table, rendered, and every figure's SVG inline (no file it links to).
fn page(spec: &SweepSpec, table: &str, out: &Path, figures: &[String]) -> String {
    use pulldown_cmark::{Options, Parser, html};
    let mut body = String::new();
    html::push_html(&mut body, Parser::new_ext(table, Options::ENABLE_TABLES));
    for stem in figures {
        if let Ok(svg) = std::fs::read_to_string(out.join(format!("{stem}.svg"))) {
            body.push_str(&format!("<figure id=\"{stem}\">{svg}</figure>\n"));
        }
    }
    format!(
        "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>Sweep {}</title>\n\
         <style>body{{font-family:sans-serif;max-width:1100px;margin:2em auto;padding:0 1em}}\
         table{{border-collapse:collapse}}td,th{{border:1px solid #ccc;padding:.25em .5em}}\
         figure{{margin:1em 0}}svg{{max-width:100%;height:auto}}</style></head>\n<body>\n{body}</body></html>\n",
        html_escape(&spec.name)
    )
}

fn html_escape(text: &str) -> String {
    text.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
}

/// `samples.csv`: one row per cell, its drawn values and its outcome (empty where none).
fn samples_csv(summary: &SweepSummary) -> String {
    let fields: Vec<&str> = (summary.samples.iter())
        .flat_map(|s| s.draw.0.iter().map(|(f, _)| f.as_str()))
        .collect();
    let mut csv = format!(
        "scenario,sample,{},done,converged,iterations,iterations_to_tolerance,final_rms,final_error,error\n",
        fields.join(",")
    );
    let number = |x: Option<f64>| x.map_or(String::new(), |x| format!("{x}"));
    for c in &summary.cells {
        let values: Vec<String> = (fields.iter())
            .map(|f| {
                c.overrides
                    .0
                    .iter()
                    .find(|(g, _)| g == f)
                    .map_or(String::new(), |(_, v)| v.label())
            })
            .collect();
        let error = c.error.as_deref().map_or(String::new(), |e| {
            format!("\"{}\"", e.replace('"', "\"\"").replace(['\n', '\r'], " "))
        });
        csv.push_str(&format!(
            "{},{},{},{},{},{},{},{},{},{}\n",
            c.scenario,
            c.index.first().copied().unwrap_or(0),
            values.join(","),
            c.done,
            c.converged,
            c.iterations,
            c.iterations_to_tolerance
                .map_or(String::new(), |j| j.to_string()),
            number(c.final_rms),
            number(c.final_error),
            error
        ));
    }
    csv
}

/// `histogram-SCENARIO.{png,svg}`: the scenario's samples per iteration to converge.
fn draw_histogram(
    stem: &Path,
    spec: &SweepSpec,
    summary: &SweepSummary,
    result: &MonteCarloSummary,
) -> Result<()> {
    let mut converged = Vec::new();
    for c in (summary.cells.iter()).filter(|c| c.scenario == result.scenario && c.converged) {
        if let Some(j) = c.iterations_to_tolerance {
            if converged.len() <= j {
                converged.resize(j + 1, 0);
            }
            converged[j] += 1;
        }
    }
    let title = format!(
        "{}: {}, {}",
        spec.name,
        result.scenario,
        fraction_text(result)
    );
    histogram_figure(
        stem,
        &Histogram {
            title: &title,
            converged: &converged,
            not_converged: result.finished - result.converged,
        },
    )
}

/// `9,412 of 10,000 converged (94.1 %, 95 % CI 93.6–94.6 %)`.
fn fraction_text(m: &MonteCarloSummary) -> String {
    match (m.fraction, m.interval) {
        (Some(f), Some((lo, hi))) => format!(
            "{} of {} converged ({:.1} %, 95 % CI {:.2}–{:.2} %)",
            m.converged,
            m.finished,
            100.0 * f,
            100.0 * lo,
            100.0 * hi
        ),
        _ => format!("none of {} finished", m.samples),
    }
}

/// `min / 5 % / 25 % / median / 75 % / 95 % / max`.
fn quantiles_text(q: Option<Quantiles>, format: impl Fn(f64) -> String) -> String {
    q.map_or("—".to_owned(), |q| {
        [q.min, q.p05, q.p25, q.median, q.p75, q.p95, q.max]
            .map(&format)
            .join(" / ")
    })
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
    if let Some(samples) = &spec.samples {
        md.push_str(&format!(
            "{} samples, seed {}: {}.\n\n",
            samples.n,
            samples.seed,
            (samples.draw.0.iter())
                .map(|(f, d)| format!("`{f}` ~ {d:?}"))
                .collect::<Vec<_>>()
                .join(", ")
        ));
        md.push_str(
            "Converged: the fraction of finished samples that met the tolerance, with its 95 % \
             Wilson interval. Quantiles (min / 5 % / 25 % / median / 75 % / 95 % / max, each a \
             sample's value): of the first iteration below the tolerance over the converged \
             samples, and of the final RMS over all finished ones. Every sample is a row of \
             `samples.csv`.\n\n",
        );
        let missing = summary.cells.iter().filter(|c| !c.done).count();
        if missing > 0 {
            md.push_str(&format!(
                "**Partial: {missing} of {} cells have not finished.** The figures below are over \
                 the finished ones only; the missing ones (killed, out of time) may well be the \
                 slow ones that do not converge.\n\n",
                summary.cells.len()
            ));
        }
        md.push_str(&row(vec![
            "scenario".into(),
            "converged".into(),
            "stopped".into(),
            "iterations to tolerance".into(),
            "final RMS".into(),
        ]));
        md.push_str(&rule(5));
        for m in &summary.monte_carlo {
            md.push_str(&row(vec![
                escape(&m.scenario),
                fraction_text(m),
                m.stopped.to_string(),
                quantiles_text(m.iterations, |x| format!("{x}")),
                quantiles_text(m.final_rms, short_number),
            ]));
        }
        md.push('\n');
        return md;
    }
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
