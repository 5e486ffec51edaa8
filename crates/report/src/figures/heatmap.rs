//! The heat map of a two-axis parameter sweep: one coloured square per cell, the value written
//! in it, a colour bar, and cells without a value (a failed run) drawn grey with a mark.

use std::ops::Range;
use std::path::Path;

use anyhow::Result;
use plotters::coord::Shift;
use plotters::coord::ranged1d::{KeyPointHint, NoDefaultFormatting, ValueFormatter};
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::axis::{Axis, LogAxis, map_linear, padded};
use super::data::{extent, positive, usable};
use super::font::{draw_title, font};
use super::legend::fit_text;
use super::render::{Figure, render};
use super::style::{HEIGHT, TITLE_HEIGHT, WIDTH};

/// One cell of a [`HeatMap`].
#[derive(Debug, Clone, PartialEq)]
pub enum HeatCell {
    /// A value: coloured on the scale and written in the cell as `label`.
    Value {
        /// Where on the colour scale (non-finite values are drawn as a `?` mark).
        value: f64,
        /// What the cell says, e.g. "0.0041" or "j = 3".
        label: String,
    },
    /// No value: the cell is grey and shows this mark (e.g. "✗" for a run that failed).
    Mark(String),
}

/// What [`heatmap_figure`] draws.
#[derive(Debug, Clone, Copy)]
pub struct HeatMap<'a> {
    /// Above the map.
    pub title: &'a str,
    /// The vertical axis' name (its values are `rows`).
    pub row_label: &'a str,
    /// The tick label of each row, bottom row first.
    pub rows: &'a [String],
    /// The horizontal axis' name (its values are `columns`).
    pub column_label: &'a str,
    /// The tick label of each column, left first.
    pub columns: &'a [String],
    /// `cells[r][c]`: row `r` (of `rows`), column `c` (of `columns`); missing cells are blank.
    pub cells: &'a [Vec<HeatCell>],
    /// The colour bar's heading, e.g. "final RMS".
    pub scale_label: &'a str,
    /// Colour by log10 of the value (values ≤ 0 then take the lowest colour).
    pub log_scale: bool,
    /// What each mark means, listed under the colour bar: `(mark, meaning)`.
    pub marks: &'a [(&'a str, &'a str)],
}

/// A heat map: rows bottom to top, columns left to right, each cell coloured by its value
/// (viridis, dark = low) with its label written in it; grey cells carry a mark instead. Writes
/// `<stem>.png` (900×600 px) and `<stem>.svg`.
pub fn heatmap_figure(stem: &Path, map: &HeatMap<'_>) -> Result<()> {
    render(stem, map)
}

/// Matplotlib's viridis at nine evenly spaced points.
const VIRIDIS: [(f64, f64, f64); 9] = [
    (68.0, 1.0, 84.0),
    (71.0, 44.0, 122.0),
    (59.0, 81.0, 139.0),
    (44.0, 113.0, 142.0),
    (33.0, 144.0, 141.0),
    (39.0, 173.0, 129.0),
    (92.0, 200.0, 99.0),
    (170.0, 220.0, 50.0),
    (253.0, 231.0, 37.0),
];
const MARK_GREY: RGBColor = RGBColor(205, 205, 205);
const SCALE_WIDTH: u32 = 200;
const BAR_STEPS: usize = 64;

/// The colour at `t` in [0, 1] (clamped; NaN is the low end).
fn viridis(t: f64) -> RGBColor {
    let t = if t.is_nan() { 0.0 } else { t.clamp(0.0, 1.0) };
    let x = t * (VIRIDIS.len() - 1) as f64;
    let i = (x.floor() as usize).min(VIRIDIS.len() - 2);
    let f = x - i as f64;
    let (a, b) = (VIRIDIS[i], VIRIDIS[i + 1]);
    let mix = |p: f64, q: f64| (p + f * (q - p)).round() as u8;
    RGBColor(mix(a.0, b.0), mix(a.1, b.1), mix(a.2, b.2))
}

/// Black on light colours, white on dark ones.
fn text_colour(background: RGBColor) -> RGBColor {
    let RGBColor(r, g, b) = background;
    let luminance = 0.299 * f64::from(r) + 0.587 * f64::from(g) + 0.114 * f64::from(b);
    if luminance > 140.0 { BLACK } else { WHITE }
}

/// Equal bands `0..n` along an axis, labelled at their centres.
#[derive(Clone)]
struct Bands {
    labels: Vec<String>,
}

impl Bands {
    fn len(&self) -> f64 {
        self.labels.len().max(1) as f64
    }
}

impl Ranged for Bands {
    type FormatOption = NoDefaultFormatting;
    type ValueType = f64;
    fn map(&self, v: &f64, limit: (i32, i32)) -> i32 {
        map_linear(0.0, self.len(), *v, limit)
    }
    fn key_points<H: KeyPointHint>(&self, hint: H) -> Vec<f64> {
        if hint.weight().allow_light_points() {
            Vec::new()
        } else {
            (0..self.labels.len()).map(|i| i as f64 + 0.5).collect()
        }
    }
    fn range(&self) -> Range<f64> {
        0.0..self.len()
    }
}

impl ValueFormatter<f64> for Bands {
    fn format(v: &f64) -> String {
        v.to_string()
    }
    fn format_ext(&self, v: &f64) -> String {
        let i = v.floor();
        if i >= 0.0 {
            self.labels.get(i as usize).cloned().unwrap_or_default()
        } else {
            String::new()
        }
    }
}

/// Where a value falls on the colour scale.
enum Scale {
    Log(LogAxis),
    Linear(Axis),
}

impl Scale {
    fn of(map: &HeatMap<'_>) -> Self {
        let values = map.cells.iter().flatten().filter_map(|c| match c {
            HeatCell::Value { value, .. } if usable(*value) => Some(*value),
            _ => None,
        });
        if map.log_scale {
            Scale::Log(LogAxis::new(extent(values.filter(|v| positive(*v)))))
        } else {
            Scale::Linear(Axis::new(padded(extent(values)), 6.0, 0.0))
        }
    }

    /// The axis position of `v` (log10 on a log scale).
    fn position(&self, v: f64) -> f64 {
        match self {
            Scale::Log(a) => {
                if positive(v) {
                    v.log10()
                } else {
                    a.lo
                }
            }
            Scale::Linear(_) => v,
        }
    }

    fn range(&self) -> (f64, f64) {
        match self {
            Scale::Log(a) => (a.lo, a.hi),
            Scale::Linear(a) => (a.lo, a.hi),
        }
    }

    fn colour(&self, v: f64) -> RGBColor {
        let (lo, hi) = self.range();
        viridis((self.position(v) - lo) / (hi - lo))
    }
}

/// A cell's colour and text.
fn look(cell: &HeatCell, scale: &Scale) -> (RGBColor, String) {
    match cell {
        HeatCell::Value { value, label } if usable(*value) => (scale.colour(*value), label.clone()),
        HeatCell::Value { .. } => (MARK_GREY, "?".to_owned()),
        HeatCell::Mark(mark) => (MARK_GREY, mark.clone()),
    }
}

impl Figure for HeatMap<'_> {
    fn size(&self) -> (u32, u32) {
        (WIDTH, HEIGHT)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<(), DB> {
        root.fill(&WHITE)?;
        let (title_area, body) = root.split_vertically(TITLE_HEIGHT);
        draw_title(&title_area, self.title)?;
        let (area, legend_area) = body.split_horizontally(WIDTH - SCALE_WIDTH);
        let scale = Scale::of(self);

        let x = Bands {
            labels: self.columns.to_vec(),
        };
        let y = Bands {
            labels: self.rows.to_vec(),
        };
        let mut chart = ChartBuilder::on(&area)
            .margin_left(12)
            .margin_right(12)
            .margin_top(10)
            .margin_bottom(8)
            .x_label_area_size(56)
            .y_label_area_size(100)
            .build_cartesian_2d(x.clone(), y.clone())?;
        chart
            .configure_mesh()
            .x_desc(self.column_label)
            .y_desc(self.row_label)
            .label_style(font(17.0))
            .axis_desc_style(font(20.0))
            .bold_line_style(TRANSPARENT)
            .light_line_style(TRANSPARENT)
            .draw()?;

        let (pw, ph) = chart.plotting_area().dim_in_pixel();
        let cell_width = (f64::from(pw) / x.len()) as i32;
        let cell_height = f64::from(ph) / y.len();
        for (r, row) in self.cells.iter().enumerate().take(self.rows.len().max(1)) {
            for (c, cell) in row.iter().enumerate().take(self.columns.len().max(1)) {
                let (colour, text) = look(cell, &scale);
                let (x0, y0) = (c as f64, r as f64);
                chart.draw_series([
                    Rectangle::new([(x0, y0), (x0 + 1.0, y0 + 1.0)], colour.filled()),
                    Rectangle::new([(x0, y0), (x0 + 1.0, y0 + 1.0)], WHITE.stroke_width(2)),
                ])?;
                let (size, text) = fit_text(&area, &text, (cell_width - 8).max(12));
                let size = if cell_height < 2.0 * size {
                    (0.5 * cell_height).max(8.0)
                } else {
                    size
                };
                let ink = text_colour(colour);
                let style = font(size)
                    .color(&ink)
                    .pos(Pos::new(HPos::Center, VPos::Center));
                chart.draw_series([
                    EmptyElement::at((x0 + 0.5, y0 + 0.5)) + Text::new(text, (0, 0), style)
                ])?;
            }
        }
        self.draw_scale(&legend_area, &scale)
    }
}

impl HeatMap<'_> {
    /// The colour bar (heading, gradient, ticks) and, under it, the marks' meanings.
    fn draw_scale<DB: DrawingBackend>(
        &self,
        area: &DrawingArea<DB, Shift>,
        scale: &Scale,
    ) -> DrawResult<(), DB> {
        let (w, h) = area.dim_in_pixel();
        let marks_height = 30 * self.marks.len() as u32 + 16;
        let (top, bottom) = area.split_vertically(h.saturating_sub(marks_height));
        let (heading, bar_area) = top.split_vertically(40);
        let (fitted, text) = fit_text(&heading, self.scale_label, w as i32 - 16);
        let style = font(fitted + 2.0).pos(Pos::new(HPos::Left, VPos::Center));
        heading.draw_text(&text, &style, (12, 24))?;

        let (lo, hi) = scale.range();
        let mut builder = ChartBuilder::on(&bar_area);
        builder
            .margin_left(12)
            .margin_right(8)
            .margin_top(6)
            .margin_bottom(8)
            .x_label_area_size(0)
            .right_y_label_area_size(100);
        let steps = (0..BAR_STEPS).map(|k| {
            let a = lo + (hi - lo) * k as f64 / BAR_STEPS as f64;
            let b = lo + (hi - lo) * (k + 1) as f64 / BAR_STEPS as f64;
            let t = (k as f64 + 0.5) / BAR_STEPS as f64;
            Rectangle::new([(0.0, a), (1.0, b)], viridis(t).filled())
        });
        match scale {
            Scale::Log(axis) => {
                let mut bar = builder.build_cartesian_2d(0.0..1.0, axis.clone())?;
                bar.configure_mesh()
                    .disable_x_mesh()
                    .disable_x_axis()
                    .label_style(font(16.0))
                    .bold_line_style(TRANSPARENT)
                    .light_line_style(TRANSPARENT)
                    .draw()?;
                bar.draw_series(steps)?;
            }
            Scale::Linear(axis) => {
                let mut bar = builder.build_cartesian_2d(0.0..1.0, axis.clone())?;
                bar.configure_mesh()
                    .disable_x_mesh()
                    .disable_x_axis()
                    .label_style(font(16.0))
                    .bold_line_style(TRANSPARENT)
                    .light_line_style(TRANSPARENT)
                    .draw()?;
                bar.draw_series(steps)?;
            }
        }

        let mut y = 16;
        for (mark, meaning) in self.marks {
            bottom.draw(&Rectangle::new(
                [(12, y - 11), (42, y + 11)],
                MARK_GREY.filled(),
            ))?;
            let centre = font(15.0).pos(Pos::new(HPos::Center, VPos::Center));
            bottom.draw_text(mark, &centre, (27, y))?;
            let (size, text) = fit_text(&bottom, meaning, w as i32 - 56);
            let left = font(size).pos(Pos::new(HPos::Left, VPos::Center));
            bottom.draw_text(&text, &left, (50, y))?;
            y += 30;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use ab_glyph::Font as _;
    use plotters::coord::ranged1d::{Ranged, ValueFormatter};
    use plotters::style::{BLACK, RGBColor, WHITE};

    use super::{Bands, text_colour, viridis};
    use crate::figures::font::fonts;

    #[test]
    fn viridis_runs_from_dark_to_light_and_clamps() {
        let lum =
            |c: RGBColor| 0.299 * f64::from(c.0) + 0.587 * f64::from(c.1) + 0.114 * f64::from(c.2);
        let steps: Vec<f64> = (0..=10).map(|k| lum(viridis(k as f64 / 10.0))).collect();
        assert!(steps.windows(2).all(|w| w[0] < w[1]), "{steps:?}");
        assert_eq!(viridis(-1.0), viridis(0.0));
        assert_eq!(viridis(2.0), viridis(1.0));
        assert_eq!(viridis(f64::NAN), viridis(0.0));
        assert_eq!(text_colour(viridis(0.0)), WHITE);
        assert_eq!(text_colour(viridis(1.0)), BLACK);
    }

    #[test]
    fn the_embedded_font_has_the_marks() {
        let fonts = fonts().expect("font");
        for c in ['✓', '✗', '—', 'κ'] {
            assert_ne!(fonts.regular.glyph_id(c).0, 0, "no glyph for {c}");
        }
    }

    #[test]
    fn band_labels_sit_at_the_centres() {
        let bands = Bands {
            labels: vec!["a".into(), "b".into()],
        };
        assert_eq!(bands.format_ext(&0.5), "a");
        assert_eq!(bands.format_ext(&1.5), "b");
        assert_eq!(bands.format_ext(&-0.5), "");
        assert_eq!(bands.format_ext(&7.5), "");
        assert_eq!(bands.map(&1.0, (0, 100)), 50);
    }
}
