//! A Monte Carlo sweep's outcome on one scenario: how many samples converged at each iteration
//! j (the first below the tolerance), and beside them the samples that did not converge, one
//! bar each.

use std::path::Path;

use anyhow::Result;
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::axis::Axis;
use super::font::{draw_title, font};
use super::render::{Figure, render};
use super::style::{DARK_GREY, HEIGHT, PALETTE, TITLE_HEIGHT, WIDTH};

/// What [`histogram_figure`] draws.
#[derive(Debug, Clone, Copy)]
pub struct Histogram<'a> {
    /// Above the chart.
    pub title: &'a str,
    /// `converged[j]`: samples whose first iteration below the tolerance was j.
    pub converged: &'a [usize],
    /// Samples that ran and did not converge (stopped runs among them): the grey bar.
    pub not_converged: usize,
}

/// Bars of samples per iteration j (blue) and one grey bar of those that did not converge,
/// right of them. Writes `<stem>.png` (900×600 px) and `<stem>.svg`.
pub fn histogram_figure(stem: &Path, histogram: &Histogram<'_>) -> Result<()> {
    render(stem, histogram)
}

impl Figure for Histogram<'_> {
    fn size(&self) -> (u32, u32) {
        (WIDTH, HEIGHT)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<(), DB> {
        root.fill(&WHITE)?;
        let (title_area, area) = root.split_vertically(TITLE_HEIGHT);
        draw_title(&title_area, self.title)?;
        // Bars at j = 0 … n−1, the grey one (if any) at n + 1, a gap between.
        let n = self.converged.len();
        let grey_at = n as f64 + 1.0;
        let right = match self.not_converged {
            0 => n.max(1) as f64 - 1.0,
            _ => grey_at,
        };
        let highest = (self.converged.iter().copied())
            .chain(std::iter::once(self.not_converged))
            .max()
            .unwrap_or(0)
            .max(1) as f64;
        let x = Axis::new((-0.7, right + 0.7), 12.0, 1.0);
        let y = Axis::new((0.0, 1.12 * highest), 6.0, 1.0);
        let mut chart = ChartBuilder::on(&area)
            .margin_left(12)
            .margin_right(20)
            .margin_top(6)
            .margin_bottom(8)
            .x_label_area_size(56)
            .y_label_area_size(86)
            .build_cartesian_2d(x, y)?;
        // Whole j under the blue bars; none under the grey one (its label says what it is).
        let j_label = |v: &f64| match v.fract() == 0.0 && *v >= 0.0 && *v < n as f64 {
            true => format!("{v}"),
            false => String::new(),
        };
        chart
            .configure_mesh()
            .disable_x_mesh()
            .x_label_formatter(&j_label)
            .x_desc("first iteration j below the tolerance")
            .y_desc("samples")
            .label_style(font(17.0))
            .axis_desc_style(font(20.0))
            .bold_line_style(BLACK.mix(0.12))
            .light_line_style(BLACK.mix(0.05))
            .draw()?;
        let bar = |at: f64, count: usize, colour: RGBColor| {
            Rectangle::new(
                [(at - 0.38, 0.0), (at + 0.38, count as f64)],
                colour.filled(),
            )
        };
        chart.draw_series(
            (self.converged.iter().enumerate())
                .filter(|(_, c)| **c > 0)
                .map(|(j, &c)| bar(j as f64, c, PALETTE[0])),
        )?;
        if self.not_converged > 0 {
            chart.draw_series(std::iter::once(bar(grey_at, self.not_converged, DARK_GREY)))?;
            let above = (grey_at, self.not_converged as f64 + 0.02 * highest);
            let label = font(16.0).pos(Pos::new(HPos::Center, VPos::Bottom));
            chart.draw_series(std::iter::once(Text::new("not converged", above, label)))?;
        }
        Ok(())
    }
}
