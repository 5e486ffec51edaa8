//! The 3D path of a Cartesian task: the reference and the measured tip paths in one perspective
//! view at one scale on all three axes, with their shadows on the floor of the box.

use std::ops::Range;
use std::path::Path;

use anyhow::Result;
use plotters::coord::Shift;
use plotters::coord::ranged1d::{KeyPointHint, NoDefaultFormatting, ValueFormatter};
use plotters::coord::ranged3d::Cartesian3d;
use plotters::element::DashedPathElement;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::axis::Axis;
use super::data::{extent, usable};
use super::font::{draw_title, font};
use super::legend::{Glyph, legend_row};
use super::render::{Figure, render};
use super::style::{PALETTE, TITLE_HEIGHT, WIDTH};

/// Tip paths in 3D (metres, base frame): the reference dashed black, each measured path solid in
/// its own colour, in one perspective view. The three axes share one scale (a circle looks like a
/// circle); z is the vertical axis, drawn with `gravity` (m/s², base frame) pointing down the
/// picture: on a hanging robot (`gravity` along +z) up is −z and the axis, labelled with z
/// itself, reads downwards. Each path's shadow is drawn on the floor of the box (light), and a
/// dot marks where each path starts.
///
/// `paths` are `(legend label, points)`. Non-finite points are left out (the line breaks there);
/// no data draws an empty box. Writes `<stem>.png` and `<stem>.svg`, 900×760 px.
pub fn path3d_figure(
    stem: &Path,
    title: &str,
    gravity: [f64; 3],
    reference: &[[f64; 3]],
    paths: &[(&str, &[[f64; 3]])],
) -> Result<()> {
    render(
        stem,
        &Path3dFigure {
            title,
            up: if gravity[2] > 0.0 { -1.0 } else { 1.0 },
            reference,
            paths,
        },
    )
}

const PATH3D_HEIGHT: u32 = 760;
const LEGEND_HEIGHT: u32 = 44;
const SHADOW: RGBColor = RGBColor(200, 200, 200);

struct Path3dFigure<'a> {
    title: &'a str,
    /// +1: up in the picture is +z; −1: up is −z.
    up: f64,
    reference: &'a [[f64; 3]],
    paths: &'a [(&'a str, &'a [[f64; 3]])],
}

/// The vertical axis: the values drawn are `up · z`, the labels say `z`.
#[derive(Clone)]
struct Vertical(Axis, f64);

impl Ranged for Vertical {
    type FormatOption = NoDefaultFormatting;
    type ValueType = f64;
    fn map(&self, v: &f64, limit: (i32, i32)) -> i32 {
        self.0.map(v, limit)
    }
    fn key_points<H: KeyPointHint>(&self, hint: H) -> Vec<f64> {
        self.0.key_points(hint)
    }
    fn range(&self) -> Range<f64> {
        self.0.range()
    }
}

impl ValueFormatter<f64> for Vertical {
    fn format(v: &f64) -> String {
        v.to_string()
    }
    fn format_ext(&self, v: &f64) -> String {
        self.0.label(self.1 * v)
    }
}

/// Runs of consecutive usable points, as drawing coordinates `(x, up · z, y)`.
fn runs3d(points: &[[f64; 3]], up: f64) -> Vec<Vec<(f64, f64, f64)>> {
    let mut out: Vec<Vec<(f64, f64, f64)>> = Vec::new();
    let mut current = Vec::new();
    for p in points {
        if p.iter().all(|v| usable(*v)) {
            current.push((p[0], up * p[2], p[1]));
        } else if !current.is_empty() {
            out.push(std::mem::take(&mut current));
        }
    }
    if !current.is_empty() {
        out.push(current);
    }
    out
}

/// The box the paths are drawn in: one half-width for all three axes, around each axis' own centre.
struct Bounds {
    x: Axis,
    y: Axis,
    height: Vertical,
    /// The half-width, m.
    half: f64,
}

/// The chart the paths are drawn on: x across, `up · z` up, y into the picture.
type Chart3d<'a, DB> = ChartContext<'a, DB, Cartesian3d<Axis, Vertical, Axis>>;

impl Path3dFigure<'_> {
    /// The box around every usable point, the reference's too.
    fn bounds(&self) -> Bounds {
        let all = || {
            self.paths
                .iter()
                .flat_map(|(_, p)| p.iter())
                .chain(self.reference)
                .filter(|p| p.iter().all(|v| usable(*v)))
        };
        let centre_span = |axis: usize| {
            extent(all().map(|p| p[axis])).map_or((0.0, 0.0), |(lo, hi)| (0.5 * (lo + hi), hi - lo))
        };
        let spans = [centre_span(0), centre_span(1), centre_span(2)];
        let half = 0.54 * spans.iter().map(|s| s.1).fold(0.0, f64::max);
        let half = if half.is_finite() && half > 1e-12 {
            half
        } else {
            0.01
        };
        let axis = |c: f64| Axis::new((c - half, c + half), 4.0, 0.0);
        Bounds {
            x: axis(spans[0].0),
            y: axis(spans[1].0),
            height: Vertical(axis(self.up * spans[2].0), self.up),
            half,
        }
    }

    /// The box's grid and tick labels, and the axis names at the far ends of three box edges.
    fn draw_axes<DB: DrawingBackend>(
        &self,
        chart: &mut Chart3d<'_, DB>,
        b: &Bounds,
    ) -> DrawResult<(), DB> {
        let (x, y, height, up) = (&b.x, &b.y, &b.height, self.up);
        let floor = height.0.lo;
        // plotters' 3D axes call the plain formatter; these give the round, real-minus labels.
        let (x_label, y_label) = (|v: &f64| x.label(*v), |v: &f64| y.label(*v));
        let height_label = |v: &f64| height.0.label(up * v);
        chart
            .configure_axes()
            .x_formatter(&x_label)
            .y_formatter(&height_label)
            .z_formatter(&y_label)
            .label_style(font(15.0))
            .bold_grid_style(BLACK.mix(0.15))
            .light_grid_style(TRANSPARENT)
            .max_light_lines(0)
            .draw()?;

        let name_style = font(19.0).pos(Pos::new(HPos::Center, VPos::Center));
        let outside = 0.18 * b.half;
        chart.draw_series([
            Text::new(
                "x (m)",
                (x.hi + outside, floor, y.lo - outside),
                name_style.clone(),
            ),
            Text::new(
                "y (m)",
                (x.lo - outside, floor, y.hi + outside),
                name_style.clone(),
            ),
            Text::new(
                if up < 0.0 { "z (m), down" } else { "z (m)" },
                (x.lo, height.0.hi + 1.6 * outside, y.lo),
                name_style,
            ),
        ])?;
        Ok(())
    }

    /// The shadows on the floor (under everything), the paths, the reference and the start dots.
    fn draw_paths<DB: DrawingBackend>(
        &self,
        chart: &mut Chart3d<'_, DB>,
        floor: f64,
    ) -> DrawResult<(), DB> {
        let up = self.up;
        let shadows = self.paths.iter().map(|(_, p)| *p).chain([self.reference]);
        for points in shadows {
            for run in runs3d(points, up) {
                let flat = run.into_iter().map(|(a, _, c)| (a, floor, c));
                chart.draw_series(LineSeries::new(flat, SHADOW.stroke_width(2)))?;
            }
        }
        for (i, (_, points)) in self.paths.iter().enumerate() {
            for run in runs3d(points, up) {
                chart.draw_series(LineSeries::new(run, colour(i).stroke_width(3)))?;
            }
        }
        for run in runs3d(self.reference, up) {
            chart.draw_series([DashedPathElement::new(run, 7, 5, BLACK.stroke_width(2))])?;
        }
        let starts = self
            .paths
            .iter()
            .enumerate()
            .filter_map(|(i, (_, p))| runs3d(p, up).first().map(|r| (r[0], colour(i))))
            .chain(runs3d(self.reference, up).first().map(|r| (r[0], BLACK)));
        for (p, c) in starts {
            chart.draw_series([Circle::new(p, 5, c.filled())])?;
        }
        Ok(())
    }

    /// The reference, each path, and the shadows.
    fn legend_entries(&self) -> Vec<(Glyph, String)> {
        let mut entries = vec![(Glyph::Dashed(BLACK, 7, 5), "reference".to_owned())];
        entries.extend(
            self.paths
                .iter()
                .enumerate()
                .map(|(i, (label, _))| (Glyph::Line(colour(i)), (*label).to_owned())),
        );
        entries.push((Glyph::Line(SHADOW), "on the floor".to_owned()));
        entries
    }
}

/// Path `i`'s colour.
fn colour(i: usize) -> RGBColor {
    PALETTE[i % PALETTE.len()]
}

impl Figure for Path3dFigure<'_> {
    fn size(&self) -> (u32, u32) {
        (WIDTH, PATH3D_HEIGHT)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<(), DB> {
        root.fill(&WHITE)?;
        let (title_area, body) = root.split_vertically(TITLE_HEIGHT);
        draw_title(&title_area, self.title)?;
        let (plot, legend_area) =
            body.split_vertically(PATH3D_HEIGHT - TITLE_HEIGHT - LEGEND_HEIGHT);

        let bounds = self.bounds();
        let mut chart = ChartBuilder::on(&plot).margin(24).build_cartesian_3d(
            bounds.x.clone(),
            bounds.height.clone(),
            bounds.y.clone(),
        )?;
        chart.with_projection(|mut p| {
            p.yaw = 0.62;
            p.pitch = 0.32;
            p.scale = 0.82;
            p.into_matrix()
        });
        self.draw_axes(&mut chart, &bounds)?;
        self.draw_paths(&mut chart, bounds.height.0.lo)?;
        legend_row(&legend_area, &self.legend_entries())
    }
}
