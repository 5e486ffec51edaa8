//! The RMS learning curves: the RMS tracking error versus the iteration j on a log scale, and
//! under it, where the law has an acceleration term, σ̄_j.

use std::path::Path;

use anyhow::Result;
use plotters::coord::Shift;
use plotters::prelude::*;

use super::axis::{Axis, LogAxis};
use super::data::{extent, positive, runs};
use super::font::{draw_title, font};
use super::legend::{Glyph, legend_column, marker_outline};
use super::render::{Figure, render};
use super::style::{DARK_GREY, HEIGHT, LEGEND_WIDTH, PALETTE, TITLE_HEIGHT, WIDTH};

/// One learning curve: `rms[j]` is the RMS tracking error of iteration (trial) j = 0, 1, ….
#[derive(Debug, Clone, Copy)]
pub struct RmsSeries<'a> {
    /// The legend entry, e.g. the controller's name.
    pub label: &'a str,
    /// The RMS error per iteration; values that are not finite and positive are left out.
    pub rms: &'a [f64],
    /// `σ̄_j` on the model per iteration (`None` where there was no update).
    pub sigma: &'a [Option<f64>],
    /// `σ̄_j` on the true plant per iteration (`None` where unknown).
    pub sigma_true_plant: &'a [Option<f64>],
}

/// Height of the σ̄ panel under the RMS panel, when one is drawn.
const SIGMA_PANEL_HEIGHT: u32 = 300;

/// RMS error versus iteration j (log-scale y axis), one line with markers per controller, and optional
/// horizontal dashed lines for the PD baseline's RMS error and for the stopping tolerance.
///
/// Where some `σ̄_j` is not 1 (a law with an acceleration term), a second panel below shows `σ̄_j` on
/// the model (solid) and on the true plant (dashed) with the line σ̄ = 1, eq. (27)'s bound.
///
/// Writes `<stem>.png` (900×600 px, 900×900 with the σ̄ panel) and `<stem>.svg`. Values that are not
/// finite and positive cannot be shown on a log axis and are left out (the line breaks there).
pub fn rms_figure(
    stem: &Path,
    title: &str,
    series: &[RmsSeries<'_>],
    pd_rms: Option<f64>,
    tolerance: Option<f64>,
) -> Result<()> {
    render(
        stem,
        &RmsFigure {
            title,
            series,
            pd_rms,
            tolerance,
        },
    )
}

struct RmsFigure<'a> {
    title: &'a str,
    series: &'a [RmsSeries<'a>],
    pd_rms: Option<f64>,
    tolerance: Option<f64>,
}

/// Iterations across, a log axis up.
type IterationChart<'a, DB> = ChartContext<'a, DB, Cartesian2d<Axis, LogAxis>>;

/// A chart of iterations `j = 0 … n−1` across and a log axis around the positive `values` up,
/// with its mesh drawn; returns it and its x axis.
fn iteration_chart<'a, DB: DrawingBackend>(
    area: &'a DrawingArea<DB, Shift>,
    n: usize,
    values: impl Iterator<Item = f64>,
    y_desc: &str,
) -> DrawResult<(IterationChart<'a, DB>, Axis), DB> {
    let y = LogAxis::new(extent(values.filter(|v| positive(*v))));
    let last = n.saturating_sub(1).max(1) as f64;
    let x = Axis::new((-0.03 * last, 1.03 * last), 10.0, 1.0);
    let mut chart = ChartBuilder::on(area)
        .margin_left(12)
        .margin_right(8)
        .margin_top(6)
        .margin_bottom(8)
        .x_label_area_size(56)
        .y_label_area_size(86)
        .build_cartesian_2d(x.clone(), y)?;
    chart
        .configure_mesh()
        .x_desc("iteration j")
        .y_desc(y_desc)
        .label_style(font(17.0))
        .axis_desc_style(font(20.0))
        .bold_line_style(BLACK.mix(0.12))
        .light_line_style(BLACK.mix(0.05))
        .draw()?;
    Ok((chart, x))
}

impl RmsFigure<'_> {
    /// Whether any σ̄ says more than "1" (the laws without an acceleration term have σ̄ ≡ 1).
    fn has_sigma_panel(&self) -> bool {
        self.series.iter().any(|s| {
            s.sigma
                .iter()
                .chain(s.sigma_true_plant)
                .flatten()
                .any(|&v| positive(v) && (v - 1.0).abs() > 1e-12)
        })
    }

    fn draw_sigma<DB: DrawingBackend>(&self, area: &DrawingArea<DB, Shift>) -> DrawResult<(), DB> {
        let (area, legend_area) = area.split_horizontally(WIDTH - LEGEND_WIDTH);
        let n = self
            .series
            .iter()
            .map(|s| s.sigma.len().max(s.sigma_true_plant.len()))
            .max()
            .unwrap_or(0);
        let values = self
            .series
            .iter()
            .flat_map(|s| s.sigma.iter().chain(s.sigma_true_plant).flatten().copied())
            .chain(std::iter::once(1.0));
        let (mut chart, x) = iteration_chart(&area, n, values, "σ̄ (eq. 27)")?;
        chart.draw_series(DashedLineSeries::new(
            vec![(x.lo, 0.0), (x.hi, 0.0)],
            3,
            4,
            BLACK.stroke_width(2),
        ))?;
        for (i, s) in self.series.iter().enumerate() {
            let color = PALETTE[i % PALETTE.len()];
            let points = |values: &[Option<f64>]| -> Vec<Option<(f64, f64)>> {
                values
                    .iter()
                    .enumerate()
                    .map(|(j, v)| v.filter(|&v| positive(v)).map(|v| (j as f64, v.log10())))
                    .collect()
            };
            for run in runs(points(s.sigma)) {
                chart.draw_series(LineSeries::new(run, color.stroke_width(2)))?;
            }
            for run in runs(points(s.sigma_true_plant)) {
                chart.draw_series(DashedLineSeries::new(run, 8, 5, color.stroke_width(2)))?;
            }
        }
        let entries = [
            (Glyph::Line(DARK_GREY), "on the model".to_owned()),
            (
                Glyph::Dashed(DARK_GREY, 8, 5),
                "on the true plant".to_owned(),
            ),
            (Glyph::Dashed(BLACK, 3, 4), "σ̄ = 1".to_owned()),
        ];
        legend_column(&legend_area, 26, Some("σ̄"), &entries)
    }
}

impl Figure for RmsFigure<'_> {
    fn size(&self) -> (u32, u32) {
        if self.has_sigma_panel() {
            (WIDTH, HEIGHT + SIGMA_PANEL_HEIGHT)
        } else {
            (WIDTH, HEIGHT)
        }
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<(), DB> {
        root.fill(&WHITE)?;
        let (title_area, body) = root.split_vertically(TITLE_HEIGHT);
        draw_title(&title_area, self.title)?;
        let body = if self.has_sigma_panel() {
            let (top, bottom) = body.split_vertically(HEIGHT - TITLE_HEIGHT);
            self.draw_sigma(&bottom)?;
            top
        } else {
            body
        };
        let (area, legend_area) = body.split_horizontally(WIDTH - LEGEND_WIDTH);

        let pd = self.pd_rms.filter(|v| positive(*v));
        let tol = self.tolerance.filter(|v| positive(*v));
        let n = self.series.iter().map(|s| s.rms.len()).max().unwrap_or(0);
        let values = self
            .series
            .iter()
            .flat_map(|s| s.rms.iter().copied())
            .chain(pd)
            .chain(tol);
        let (mut chart, x) = iteration_chart(&area, n, values, "RMS tracking error")?;

        let r = if n <= 30 {
            4
        } else if n <= 80 {
            3
        } else {
            2
        };
        let mut legend = Vec::new();
        for (value, label, color, dash, gap) in [
            (pd, "PD baseline", DARK_GREY, 10, 6),
            (tol, "tolerance", BLACK, 3, 4),
        ] {
            let Some(v) = value else { continue };
            let v = v.log10();
            let style = color.stroke_width(2);
            chart.draw_series(DashedLineSeries::new(
                vec![(x.lo, v), (x.hi, v)],
                dash,
                gap,
                style,
            ))?;
            legend.push((Glyph::Dashed(color, dash.min(8), gap), label.to_owned()));
        }
        let mut curves = Vec::new();
        for (i, s) in self.series.iter().enumerate() {
            let color = PALETTE[i % PALETTE.len()];
            let points: Vec<Option<(f64, f64)>> = s
                .rms
                .iter()
                .enumerate()
                .map(|(j, &v)| positive(v).then(|| (j as f64, v.log10())))
                .collect();
            for run in runs(points.iter().copied()) {
                chart.draw_series(LineSeries::new(run, color.stroke_width(2)))?;
            }
            let outline = marker_outline(i, r);
            chart.draw_series(
                points
                    .iter()
                    .flatten()
                    .map(|&p| EmptyElement::at(p) + Polygon::new(outline.clone(), color.filled())),
            )?;
            curves.push((Glyph::Marked(color, i, r), s.label.to_owned()));
        }
        curves.append(&mut legend);
        legend_column(&legend_area, 26, None, &curves)
    }
}
