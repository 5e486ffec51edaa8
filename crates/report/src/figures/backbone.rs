//! Backbone snapshots: the shapes at a few times in two side views at one equal scale, light to
//! dark with time, the base at the origin.

use std::path::Path;

use anyhow::Result;
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::axis::{Axis, tick_label};
use super::data::{extent, runs, usable};
use super::font::{draw_title, font};
use super::legend::{Glyph, legend_column};
use super::render::{Figure, render};
use super::style::{HEIGHT, LEGEND_WIDTH, TITLE_HEIGHT, WIDTH};

/// A sequence of backbone shapes, each a polyline of 3D points in the base frame (metres) at the time
/// (seconds) it is paired with, drawn like a paper's snapshots: two side-by-side projections at one and
/// the same equal scale (so shapes are not distorted), colour running from light to dark with time, the
/// base drawn at the origin, and a legend naming the times (at most 12 of them, evenly picked).
///
/// `gravity` (base frame, as the robot file gives it) decides the projection ([`PageAxes::for_gravity`]):
/// page up is `−ĝ`, so a hanging arm hangs and a standing one stands; the two views are the planes
/// through `−ĝ` and the base x and y axes (x–z and y–z for gravity along ±z, the vertical axis
/// labelled `z` or `−z`).
///
/// Non-finite points are left out (the polyline breaks there). Writes `<stem>.png` (900×600 px) and
/// `<stem>.svg`.
pub fn backbone_figure(
    stem: &Path,
    title: &str,
    shapes: &[(f64, Vec<[f64; 3]>)],
    gravity: [f64; 3],
) -> Result<()> {
    render(
        stem,
        &BackboneFigure {
            title,
            shapes,
            axes: PageAxes::for_gravity(gravity),
        },
    )
}

/// How the backbone figure lays the base frame on the page: unit vectors in the base frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PageAxes {
    /// The horizontal axis of the first and of the second view.
    pub across: [[f64; 3]; 2],
    /// Page up in both views: `−ĝ` (the base z axis without gravity).
    pub up: [f64; 3],
}

impl PageAxes {
    /// Page up `−ĝ`; the horizontal axes are the base x and y axes made orthogonal to it (Gram–Schmidt;
    /// the base z axis replaces one that is parallel to gravity). For `g = (0, 0, −9.81)` this is
    /// x, y across and z up; for a hanging robot, `g = (0, 0, 9.81)`, x, y across and −z up.
    pub fn for_gravity(gravity: [f64; 3]) -> Self {
        let norm = |v: [f64; 3]| dot(v, v).sqrt();
        let scaled = |v: [f64; 3], k: f64| [v[0] * k, v[1] * k, v[2] * k];
        let g = norm(gravity);
        let up = if g.is_finite() && g > 0.0 {
            scaled(gravity, -1.0 / g)
        } else {
            [0.0, 0.0, 1.0]
        };
        // v minus its parts along `basis`, normalised; `None` when (nearly) in their span.
        let orthogonal = |v: [f64; 3], basis: &[[f64; 3]]| {
            let mut w = v;
            for b in basis {
                let k = dot(w, *b);
                w = [w[0] - k * b[0], w[1] - k * b[1], w[2] - k * b[2]];
            }
            let n = norm(w);
            (n > 1e-6).then(|| scaled(w, 1.0 / n))
        };
        let candidates = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
        let mut across = Vec::with_capacity(2);
        for c in candidates {
            let mut basis = vec![up];
            basis.extend(across.iter().copied());
            if across.len() < 2
                && let Some(a) = orthogonal(c, &basis)
            {
                across.push(a);
            }
        }
        PageAxes {
            across: [across[0], across[1]],
            up,
        }
    }

    /// `p` (base frame) on the page of view `view` (0 or 1): (horizontal, up), metres.
    pub fn project(&self, view: usize, p: [f64; 3]) -> (f64, f64) {
        (dot(self.across[view.min(1)], p), dot(self.up, p))
    }

    /// The axis's name: `x`, `−z`, … for a base axis, else its components.
    fn name(axis: [f64; 3]) -> String {
        for (i, n) in ["x", "y", "z"].iter().enumerate() {
            if (axis[i].abs() - 1.0).abs() < 1e-9 {
                return if axis[i] > 0.0 {
                    (*n).to_owned()
                } else {
                    format!("\u{2212}{n}")
                };
            }
        }
        format!("({:.2}, {:.2}, {:.2})·p", axis[0], axis[1], axis[2])
    }
}

fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// At most this many times in the legend (evenly picked, first and last included).
const MAX_LEGEND_TIMES: usize = 12;
/// The legend is this much narrower than the RMS figure's, px: the two views need the room.
const LEGEND_NARROWER: u32 = 40;
/// Height of a view's caption ("x–z view"), px.
const CAPTION_HEIGHT: u32 = 30;
/// The shapes fill at most 1/1.12 of a plotting area's side: room at the edges.
const ROOM: f64 = 1.12;
/// Scales (m/px) below this mean the shapes have no extent.
const MIN_SCALE: f64 = 1e-140;
/// What the smaller side of a view spans when the shapes have no extent, m.
const FALLBACK_SPAN: f64 = 0.1;
/// About this many ticks on the vertical axis.
const UP_TICKS: f64 = 6.0;
/// About this many ticks on a horizontal axis.
const ACROSS_TICKS: f64 = 5.0;
/// Half the base plate's width, px.
const PLATE_HALF_WIDTH: i32 = 14;
/// The base plate's thickness, px.
const PLATE_THICKNESS: i32 = 5;
/// A view's caption size, px (plotters' text size).
const CAPTION_FONT: f64 = 19.0;
/// Tick label size, px.
const LABEL_FONT: f64 = 17.0;
/// Axis name size, px.
const AXIS_NAME_FONT: f64 = 20.0;
/// Opacity of the grid lines at the ticks.
const GRID_ALPHA: f64 = 0.12;
/// A shape's line width, px.
const SHAPE_WIDTH: u32 = 3;
/// The dot at a shape's tip and the legend's marker: radius, px.
const TIP_RADIUS: i32 = 4;
/// The legend's marker: `marker_outline`'s circle, like the tip dots.
const CIRCLE_MARKER: usize = 0;
/// Where the legend starts below the top of the body, px.
const LEGEND_TOP: i32 = 50;

/// What [`backbone_figure`] draws.
struct BackboneFigure<'a> {
    title: &'a str,
    shapes: &'a [(f64, Vec<[f64; 3]>)],
    axes: PageAxes,
}

/// The first time's shade (light blue, RGB).
const LIGHT: (f64, f64, f64) = (158.0, 202.0, 225.0);
/// The last time's shade (dark blue, RGB).
const DARK: (f64, f64, f64) = (8.0, 48.0, 107.0);

/// Light blue to dark blue as `f` runs from 0 to 1.
fn shade(f: f64) -> RGBColor {
    let f = if f.is_finite() {
        f.clamp(0.0, 1.0)
    } else {
        1.0
    };
    let mix = |a: f64, b: f64| (a + f * (b - a)).round() as u8;
    RGBColor(
        mix(LIGHT.0, DARK.0),
        mix(LIGHT.1, DARK.1),
        mix(LIGHT.2, DARK.2),
    )
}

/// Times with the fewest decimals (at most 3) that show them all exactly.
fn time_labels(times: &[f64]) -> Vec<String> {
    let exact = |p: usize| {
        let scale = 10f64.powi(p as i32);
        times
            .iter()
            .filter(|t| usable(**t))
            .all(|t| ((t * scale).round() - t * scale).abs() < 1e-6 * scale.max(t.abs()))
    };
    let p = (0..=3).find(|&p| exact(p)).unwrap_or(3);
    times
        .iter()
        .map(|t| {
            if usable(*t) {
                format!("t = {} s", tick_label(*t, p, false))
            } else {
                "t = ?".to_owned()
            }
        })
        .collect()
}

/// The chart layout of one backbone view (built twice: once to measure the plotting area).
fn panel_builder<'a, 'b, DB: DrawingBackend>(
    area: &'a DrawingArea<DB, Shift>,
) -> ChartBuilder<'a, 'b, DB> {
    let mut b = ChartBuilder::on(area);
    b.margin_left(8)
        .margin_right(16)
        .margin_top(6)
        .margin_bottom(8)
        .x_label_area_size(52)
        .y_label_area_size(82);
    b
}

/// The colour of the shape of time rank `rank` among `n`: light (first) to dark (last).
fn rank_shade(rank: usize, n: usize) -> RGBColor {
    shade(if n > 1 {
        rank as f64 / (n - 1) as f64
    } else {
        1.0
    })
}

/// The ranks the legend shows: all of `0..n`, or [`MAX_LEGEND_TIMES`] evenly picked.
fn legend_ranks(n: usize) -> Vec<usize> {
    if n <= MAX_LEGEND_TIMES {
        (0..n).collect()
    } else {
        let k = MAX_LEGEND_TIMES - 1;
        let mut v: Vec<usize> = (0..=k).map(|j| (j * (n - 1) + k / 2) / k).collect();
        v.dedup();
        v
    }
}

/// A view's caption: "x–z view" for base axes, else "view 1" or "view 2".
fn view_caption(across_name: &str, up_name: &str, view: usize) -> String {
    if across_name.chars().count() <= 2 && up_name.chars().count() <= 2 {
        format!(
            "{across_name}–{} view",
            up_name.trim_start_matches('\u{2212}')
        )
    } else {
        format!("view {}", view + 1)
    }
}

/// Each view's caption and chart areas, and a plotting area's size (px).
type Views<DB> = (
    Vec<(DrawingArea<DB, Shift>, DrawingArea<DB, Shift>)>,
    (f64, f64),
);

/// The two views' areas and the smaller plotting area of the two, which sets the scale (built
/// once here to measure it).
fn view_areas<DB: DrawingBackend>(plots: &DrawingArea<DB, Shift>) -> DrawResult<Views<DB>, DB> {
    let mut views = Vec::new();
    let (mut pw, mut ph) = (u32::MAX, u32::MAX);
    for area in &plots.split_evenly((1, 2)) {
        let (caption, rest) = area.split_vertically(CAPTION_HEIGHT);
        let probe = panel_builder(&rest).build_cartesian_2d(0.0..1.0, 0.0..1.0)?;
        let (w, h) = probe.plotting_area().dim_in_pixel();
        (pw, ph) = (pw.min(w), ph.min(h));
        views.push((caption, rest));
    }
    Ok((views, (f64::from(pw.max(1)), f64::from(ph.max(1)))))
}

/// One scale (metres per pixel) for both views and both axes, so the shapes keep their proportions;
/// the base (origin) is always in view.
struct Frame {
    /// The middle of the points and the base along across 0, across 1 and up, m.
    centres: [f64; 3],
    /// Metres per pixel.
    scale: f64,
    /// The plotting area's width, px.
    width: f64,
    /// The vertical axis, shared by both views.
    up: Axis,
}

impl Frame {
    /// Fits the page points `page` into plotting areas `pw × ph` px.
    fn new(page: &[Vec<[f64; 3]>], (pw, ph): (f64, f64)) -> Self {
        let usable_points = || {
            page.iter()
                .flat_map(|s| s.iter())
                .filter(|p| p.iter().all(|v| usable(*v)))
        };
        let centre_span = |axis: usize| {
            let (lo, hi) =
                extent(usable_points().map(|p| p[axis]).chain([0.0])).unwrap_or((0.0, 0.0));
            (0.5 * (lo + hi), hi - lo)
        };
        let spans = [centre_span(0), centre_span(1), centre_span(2)];
        let scale = (spans[0].1 / pw).max(spans[1].1 / pw).max(spans[2].1 / ph) * ROOM;
        let scale = if scale.is_finite() && scale > MIN_SCALE {
            scale
        } else {
            FALLBACK_SPAN / pw.min(ph)
        };
        let up = Axis::new(
            (spans[2].0 - 0.5 * scale * ph, spans[2].0 + 0.5 * scale * ph),
            UP_TICKS,
            0.0,
        );
        Frame {
            centres: [spans[0].0, spans[1].0, spans[2].0],
            scale,
            width: pw,
            up,
        }
    }

    /// The horizontal axis of view `view` (0 or 1).
    fn across(&self, view: usize) -> Axis {
        let c = self.centres[view];
        let half = 0.5 * self.scale * self.width;
        Axis::new((c - half, c + half), ACROSS_TICKS, 0.0)
    }
}

impl BackboneFigure<'_> {
    /// Shape indices in time order (non-finite times last): the rank sets the shade.
    fn time_order(&self) -> Vec<usize> {
        let mut order: Vec<usize> = (0..self.shapes.len()).collect();
        let key = |i: usize| {
            let t = self.shapes[i].0;
            if usable(t) { (0, t) } else { (1, 0.0) }
        };
        order.sort_by(|&a, &b| {
            let (ka, kb) = (key(a), key(b));
            ka.0.cmp(&kb.0).then(ka.1.total_cmp(&kb.1))
        });
        order
    }

    /// Every point on the page: (across in view 0, across in view 1, up), m.
    fn page_points(&self) -> Vec<Vec<[f64; 3]>> {
        let axes = self.axes;
        self.shapes
            .iter()
            .map(|(_, s)| {
                s.iter()
                    .map(|&p| {
                        [
                            dot(axes.across[0], p),
                            dot(axes.across[1], p),
                            dot(axes.up, p),
                        ]
                    })
                    .collect()
            })
            .collect()
    }

    /// The base plate around the origin, px: on the side away from the arm (under a standing one,
    /// over a hanging one).
    fn plate(&self) -> [(i32, i32); 2] {
        let (w, t) = (PLATE_HALF_WIDTH, PLATE_THICKNESS);
        if self.axes.up[2] < 0.0 {
            [(-w, -t), (w, 0)]
        } else {
            [(-w, 0), (w, t)]
        }
    }

    /// View `view`: its caption, axes, the base and the shapes in time order (later on top).
    fn draw_view<DB: DrawingBackend>(
        &self,
        view: usize,
        (caption, area): &(DrawingArea<DB, Shift>, DrawingArea<DB, Shift>),
        frame: &Frame,
        page: &[Vec<[f64; 3]>],
        order: &[usize],
    ) -> DrawResult<(), DB> {
        let up_name = PageAxes::name(self.axes.up);
        let across_name = PageAxes::name(self.axes.across[view]);
        let (w, h) = caption.dim_in_pixel();
        let style = font(CAPTION_FONT).pos(Pos::new(HPos::Center, VPos::Center));
        let name = view_caption(&across_name, &up_name, view);
        caption.draw_text(&name, &style, (w as i32 / 2, h as i32 / 2))?;
        let mut chart =
            panel_builder(area).build_cartesian_2d(frame.across(view), frame.up.clone())?;
        chart
            .configure_mesh()
            .x_desc(format!("{across_name} (m)"))
            .y_desc(format!("{up_name} (m)"))
            .label_style(font(LABEL_FONT))
            .axis_desc_style(font(AXIS_NAME_FONT))
            .bold_line_style(BLACK.mix(GRID_ALPHA))
            .light_line_style(TRANSPARENT)
            .draw()?;
        // The base first, under the shapes.
        chart.draw_series([
            EmptyElement::at((0.0, 0.0)) + Rectangle::new(self.plate(), BLACK.filled())
        ])?;
        for (rank, &i) in order.iter().enumerate() {
            let color = rank_shade(rank, order.len());
            let projected = page[i]
                .iter()
                .map(|p| p.iter().all(|v| usable(*v)).then_some((p[view], p[2])));
            let lines = runs(projected);
            let tip = lines.last().and_then(|r| r.last()).copied();
            for run in lines {
                chart.draw_series(LineSeries::new(run, color.stroke_width(SHAPE_WIDTH)))?;
            }
            if let Some(tip) = tip {
                chart.draw_series([Circle::new(tip, TIP_RADIUS, color.filled())])?;
            }
        }
        Ok(())
    }

    /// The legend: one row per shown time, in the shapes' shades.
    fn draw_legend<DB: DrawingBackend>(
        &self,
        area: &DrawingArea<DB, Shift>,
        order: &[usize],
    ) -> DrawResult<(), DB> {
        let n = order.len();
        let times: Vec<f64> = order.iter().map(|&i| self.shapes[i].0).collect();
        let labels = time_labels(&times);
        let entries: Vec<(Glyph, String)> = legend_ranks(n)
            .into_iter()
            .map(|rank| {
                (
                    Glyph::Marked(rank_shade(rank, n), CIRCLE_MARKER, TIP_RADIUS),
                    labels.get(rank).cloned().unwrap_or_default(),
                )
            })
            .collect();
        legend_column(area, LEGEND_TOP, Some("snapshots"), &entries)
    }
}

impl Figure for BackboneFigure<'_> {
    fn size(&self) -> (u32, u32) {
        (WIDTH, HEIGHT)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<(), DB> {
        root.fill(&WHITE)?;
        let (title_area, body) = root.split_vertically(TITLE_HEIGHT);
        draw_title(&title_area, self.title)?;
        let (plots, legend_area) = body.split_horizontally(WIDTH - LEGEND_WIDTH + LEGEND_NARROWER);
        let order = self.time_order();
        let page = self.page_points();
        let (views, plotting) = view_areas(&plots)?;
        let frame = Frame::new(&page, plotting);
        for (view, areas) in views.iter().enumerate() {
            self.draw_view(view, areas, &frame, &page, &order)?;
        }
        self.draw_legend(&legend_area, &order)
    }
}

#[cfg(test)]
mod tests {
    use std::path::Path;

    use super::{PageAxes, dot, time_labels};

    #[test]
    fn page_up_is_against_gravity() {
        // The rig hangs: gravity along +z of the base frame, the straight arm along +z.
        let robots = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/robots");
        for file in ["rig-delta-pcc.ron", "rig-pcc.ron", "two-pcc-upright.ron"] {
            let robot = softilc_files::load_robot(&robots.join(file)).expect("robot");
            let g = robot.model.gravity();
            let axes = PageAxes::for_gravity([g.x, g.y, g.z]);
            let n = robot.model.dof();
            // Slightly bent (a PCC model is singular when straight), both views.
            let q: Vec<f64> = (0..n)
                .map(|i| if i % 3 == 1 { 0.05 } else { 0.01 })
                .collect();
            let backbone = robot.model.chain().backbone(&q, 10);
            let tip = backbone.last().expect("points");
            let tip = [tip.x, tip.y, tip.z];
            for view in 0..2 {
                let (_, base_up) = axes.project(view, [0.0; 3]);
                let (_, tip_up) = axes.project(view, tip);
                let hanging = g.z > 0.0;
                assert_eq!(tip_up < base_up - 0.05, hanging, "{file}: view {view}");
                assert_eq!(tip_up > base_up + 0.05, !hanging, "{file}: view {view}");
            }
        }
        // Orthonormal for any gravity, including one along a base axis and none at all.
        for g in [
            [0.0, 0.0, 9.81],
            [9.81, 0.0, 0.0],
            [1.0, -2.0, 3.0],
            [0.0; 3],
        ] {
            let a = PageAxes::for_gravity(g);
            let v = [a.across[0], a.across[1], a.up];
            for i in 0..3 {
                for j in 0..3 {
                    let expected = if i == j { 1.0 } else { 0.0 };
                    assert!((dot(v[i], v[j]) - expected).abs() < 1e-12, "{g:?}");
                }
            }
        }
        let hanging = PageAxes::for_gravity([0.0, 0.0, 9.81]);
        assert_eq!(hanging.up, [0.0, 0.0, -1.0]);
        assert_eq!(hanging.across, [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]);
        assert_eq!(PageAxes::name(hanging.up), "\u{2212}z");
    }

    #[test]
    fn time_labels_use_the_fewest_exact_decimals() {
        assert_eq!(
            time_labels(&[0.0, 0.5, 1.25]),
            ["t = 0.00 s", "t = 0.50 s", "t = 1.25 s"]
        );
        assert_eq!(
            time_labels(&[0.0, 1.0, f64::NAN]),
            ["t = 0 s", "t = 1 s", "t = ?"]
        );
    }
}
