//! Figures of a run, drawn like those of an ILC paper. Every function writes the same figure twice:
//! `<stem>.png` (a bitmap to look at) and `<stem>.svg` (vector, for print).
//!
//! - [`rms_figure`]: learning curves, the RMS tracking error versus the iteration j on a log scale.
//! - [`tracking_figure`]: reference and measured outputs versus time, one panel per output component.
//! - [`backbone_figure`]: backbone snapshots in two side views (x–z and y–z) at equal aspect ratio.
//! - [`heatmap_figure`]: a two-axis parameter sweep, one coloured cell per run, failed runs marked.
//! - [`path3d_figure`]: reference and measured tip paths in one 3D view at one scale (Cartesian tasks).
//!
//! Text is DejaVu Sans, embedded in the binary and rasterised with the pure-Rust `ab_glyph`, so no system
//! font library is needed; the SVG names the generic family `sans-serif` (its layout was measured with
//! DejaVu Sans, which most systems resolve it to). Odd data never panics: non-finite values (and absurdly large
//! ones, |v| > 1e150) are skipped and break the line there, empty series draw empty axes, and constant
//! data get a padded axis range. Errors (only I/O, in practice) name the file.
//!
//! ```no_run
//! use softilc::figures::{RmsSeries, rms_figure};
//! use std::path::Path;
//!
//! let ilc = [0.2, 0.05, 0.01, 0.004];
//! let series = [RmsSeries { label: "P-type ILC", rms: &ilc, sigma: &[], sigma_true_plant: &[] }];
//! rms_figure(Path::new("out/rms"), "Learning curve", &series, Some(0.1), Some(0.005))?;
//! // wrote out/rms.png and out/rms.svg
//! # Ok::<(), anyhow::Error>(())
//! ```

use std::ops::Range;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use ab_glyph::{Font as _, FontRef, PxScale, ScaleFont as _};
use anyhow::{Context, Result};
use plotters::backend::RGBPixel;
use plotters::coord::Shift;
use plotters::coord::ranged1d::{KeyPointHint, NoDefaultFormatting, ValueFormatter};
use plotters::element::DashedPathElement;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use plotters_backend::{BackendColor, BackendCoord, BackendTextStyle, DrawingErrorKind};

mod heatmap;
mod path3d;
pub use heatmap::{HeatCell, HeatMap, heatmap_figure};
pub use path3d::path3d_figure;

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

/// Output components versus time: the reference (dashed, black) and each measured output (solid, one colour
/// each; e.g. the ILC's last trial and the PD baseline), one panel per output component stacked vertically,
/// the panels' y axes labelled by `labels` (e.g. "φ (rad)", "θ (rad)", "δL (m)").
///
/// `reference[k]` and each output's `[k]` are the output vectors at sample k, taken at `time[k]` seconds;
/// the components index the inner vectors. Samples past the shortest of `time` and a series are left out,
/// as are missing components and non-finite values. There is one panel per component (the most of
/// `labels.len()` and the longest inner vector, at least 1 and at most 12); unlabelled ones are called
/// `y1`, `y2`, …. Writes `<stem>.png` and `<stem>.svg`, 900 px wide and 100 px + 230 px per panel high
/// (790 px for three panels).
pub fn tracking_figure(
    stem: &Path,
    title: &str,
    time: &[f64],
    reference: &[Vec<f64>],
    outputs: &[(&str, &[Vec<f64>])],
    labels: &[String],
) -> Result<()> {
    render(
        stem,
        &TrackingFigure {
            title,
            time,
            reference,
            outputs,
            labels,
        },
    )
}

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

// ---------------------------------------------------------------------------------------------------
// Rendering to both files

const FONT: &str = "sans-serif";
const WIDTH: u32 = 900;
const HEIGHT: u32 = 600;
const TITLE_HEIGHT: u32 = 44;
/// Larger magnitudes count as unusable: they would overflow the axis arithmetic.
const LIMIT: f64 = 1e150;
const MAX_PANELS: usize = 12;
const MAX_LEGEND_TIMES: usize = 12;

/// Matplotlib's "tab10" colours, the look of most papers' line plots.
const PALETTE: [RGBColor; 8] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(23, 190, 207),
];
const DARK_GREY: RGBColor = RGBColor(90, 90, 90);

/// A figure that can draw itself on any plotters backend.
trait Figure {
    fn size(&self) -> (u32, u32);
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<(), DB>;
}

fn render(stem: &Path, figure: &impl Figure) -> Result<()> {
    let png_path = with_extension(stem, "png");
    let svg_path = with_extension(stem, "svg");
    let (w, h) = figure.size();

    let png =
        draw_png(figure, w, h).with_context(|| format!("drawing figure {}", png_path.display()))?;
    std::fs::write(&png_path, png)
        .with_context(|| format!("writing figure {}", png_path.display()))?;

    let mut svg = String::new();
    draw_svg(figure, w, h, &mut svg)
        .with_context(|| format!("drawing figure {}", svg_path.display()))?;
    std::fs::write(&svg_path, svg)
        .with_context(|| format!("writing figure {}", svg_path.display()))?;
    Ok(())
}

/// `stem` + `.ext` (unlike `Path::with_extension`, keeps a dot already in the stem).
fn with_extension(stem: &Path, ext: &str) -> PathBuf {
    let mut name = stem.as_os_str().to_owned();
    name.push(".");
    name.push(ext);
    name.into()
}

fn draw_png(figure: &impl Figure, w: u32, h: u32) -> Result<Vec<u8>> {
    let fonts = fonts()?;
    let mut pixels = vec![255u8; w as usize * h as usize * 3];
    {
        let bitmap = BitMapBackend::<RGBPixel>::with_buffer_and_format(&mut pixels, (w, h))?;
        let root = Embedded {
            inner: bitmap,
            fonts,
            raster: true,
        }
        .into_drawing_area();
        figure.draw(&root)?;
        root.present()?;
    }
    let mut out = Vec::new();
    let mut encoder = png::Encoder::new(&mut out, w, h);
    encoder.set_color(png::ColorType::Rgb);
    encoder.set_depth(png::BitDepth::Eight);
    encoder.set_compression(png::Compression::Fast);
    let mut writer = encoder.write_header()?;
    writer.write_image_data(&pixels)?;
    writer.finish()?;
    Ok(out)
}

fn draw_svg(figure: &impl Figure, w: u32, h: u32, out: &mut String) -> Result<()> {
    let fonts = fonts()?;
    let root = Embedded {
        inner: SVGBackend::with_string(out, (w, h)),
        fonts,
        raster: false,
    }
    .into_drawing_area();
    figure.draw(&root)?;
    root.present()?;
    Ok(())
}

// ---------------------------------------------------------------------------------------------------
// Text: the embedded DejaVu Sans, measured and (for PNG) rasterised here

/// DejaVu Sans, parsed once per process (the figures use the regular face only, which keeps the
/// binary ~0.7 MB lighter than embedding the bold one too).
struct Fonts {
    regular: FontRef<'static>,
}

fn fonts() -> Result<&'static Fonts> {
    static FONTS: OnceLock<Option<Fonts>> = OnceLock::new();
    let fonts = FONTS.get_or_init(|| {
        let regular = FontRef::try_from_slice(dejavu::sans::regular()).ok()?;
        Some(Fonts { regular })
    });
    fonts
        .as_ref()
        .context("the embedded DejaVu Sans font could not be parsed")
}

/// Text laid out on one line: glyphs positioned from the pen origin (0, baseline 0), and the line's box.
struct Line {
    glyphs: Vec<ab_glyph::Glyph>,
    width: f32,
    ascent: f32,
    descent: f32,
}

impl Fonts {
    fn font<S: BackendTextStyle>(&self, _style: &S) -> &FontRef<'static> {
        &self.regular
    }

    /// Lays out `text` at plotters' size convention (its "size" is 1.24 em, as the SVG backend writes
    /// `font-size = size / 1.24`), so PNG and SVG text come out alike.
    fn layout<S: BackendTextStyle>(&self, text: &str, style: &S) -> Line {
        let font = self.font(style);
        let em = (style.size() / 1.24).max(1.0) as f32;
        let scale =
            PxScale::from(em * font.height_unscaled() / font.units_per_em().unwrap_or(2048.0));
        let scaled = font.as_scaled(scale);
        let mut glyphs = Vec::with_capacity(text.len());
        let mut x = 0.0;
        let mut previous = None;
        for c in text.chars() {
            let id = scaled.glyph_id(c);
            if let Some(p) = previous {
                x += scaled.kern(p, id);
            }
            glyphs.push(id.with_scale_and_position(scale, ab_glyph::point(x, 0.0)));
            x += scaled.h_advance(id);
            previous = Some(id);
        }
        Line {
            glyphs,
            width: x,
            ascent: scaled.ascent(),
            descent: scaled.descent(),
        }
    }
}

/// A plotters backend wrapper that measures text with the embedded font and, for bitmaps (`raster`),
/// draws it too, with correct side bearings, baseline and anchors (plotters' own `ab_glyph` text shifts
/// glyphs). Everything else is passed to `inner`.
struct Embedded<B> {
    inner: B,
    fonts: &'static Fonts,
    raster: bool,
}

impl<B: DrawingBackend> DrawingBackend for Embedded<B> {
    type ErrorType = B::ErrorType;

    fn get_size(&self) -> (u32, u32) {
        self.inner.get_size()
    }
    fn ensure_prepared(&mut self) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.inner.ensure_prepared()
    }
    fn present(&mut self) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.inner.present()
    }
    fn draw_pixel(
        &mut self,
        point: BackendCoord,
        color: BackendColor,
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.inner.draw_pixel(point, color)
    }
    fn draw_line<S: plotters_backend::BackendStyle>(
        &mut self,
        from: BackendCoord,
        to: BackendCoord,
        style: &S,
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.inner.draw_line(from, to, style)
    }
    fn draw_rect<S: plotters_backend::BackendStyle>(
        &mut self,
        upper_left: BackendCoord,
        bottom_right: BackendCoord,
        style: &S,
        fill: bool,
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.inner.draw_rect(upper_left, bottom_right, style, fill)
    }
    fn draw_path<S: plotters_backend::BackendStyle, I: IntoIterator<Item = BackendCoord>>(
        &mut self,
        path: I,
        style: &S,
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.inner.draw_path(path, style)
    }
    fn draw_circle<S: plotters_backend::BackendStyle>(
        &mut self,
        center: BackendCoord,
        radius: u32,
        style: &S,
        fill: bool,
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.inner.draw_circle(center, radius, style, fill)
    }
    fn fill_polygon<S: plotters_backend::BackendStyle, I: IntoIterator<Item = BackendCoord>>(
        &mut self,
        vert: I,
        style: &S,
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.inner.fill_polygon(vert, style)
    }
    fn blit_bitmap(
        &mut self,
        pos: BackendCoord,
        size: (u32, u32),
        src: &[u8],
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.inner.blit_bitmap(pos, size, src)
    }

    fn estimate_text_size<S: BackendTextStyle>(
        &self,
        text: &str,
        style: &S,
    ) -> Result<(u32, u32), DrawingErrorKind<Self::ErrorType>> {
        let line = self.fonts.layout(text, style);
        Ok((
            line.width.ceil().max(0.0) as u32,
            (line.ascent - line.descent).ceil().max(0.0) as u32,
        ))
    }

    fn draw_text<S: BackendTextStyle>(
        &mut self,
        text: &str,
        style: &S,
        pos: BackendCoord,
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        if !self.raster {
            return self.inner.draw_text(text, style, pos);
        }
        let color = style.color();
        if color.alpha == 0.0 {
            return Ok(());
        }
        let line = self.fonts.layout(text, style);
        let height = line.ascent - line.descent;
        let anchor = style.anchor();
        let dx = match anchor.h_pos {
            HPos::Left => 0.0,
            HPos::Center => -0.5 * line.width,
            HPos::Right => -line.width,
        };
        let top = match anchor.v_pos {
            VPos::Top => 0.0,
            VPos::Center => -0.5 * height,
            VPos::Bottom => -height,
        };
        let baseline = top + line.ascent;
        let transform = style.transform();
        let (w, h) = self.inner.get_size();
        let font = self.fonts.font(style);
        let mut pixels = Vec::new();
        for glyph in line.glyphs {
            let Some(outlined) = font.outline_glyph(glyph) else {
                continue;
            };
            let bounds = outlined.px_bounds();
            outlined.draw(|x, y, coverage| {
                if coverage > 0.01 {
                    let lx = (dx + bounds.min.x + x as f32).round() as i32;
                    let ly = (baseline + bounds.min.y + y as f32).round() as i32;
                    let (rx, ry) = transform.transform(lx, ly);
                    pixels.push(((pos.0 + rx, pos.1 + ry), coverage));
                }
            });
        }
        for ((x, y), coverage) in pixels {
            if x >= 0 && y >= 0 && x < w as i32 && y < h as i32 {
                self.inner
                    .draw_pixel((x, y), color.mix(f64::from(coverage.min(1.0))))?;
            }
        }
        Ok(())
    }
}

// ---------------------------------------------------------------------------------------------------
// Shared drawing helpers

fn font(size: f64) -> TextStyle<'static> {
    TextStyle::from((FONT, size).into_font()).color(&BLACK)
}

fn draw_title<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    title: &str,
) -> DrawResult<(), DB> {
    let (w, h) = area.dim_in_pixel();
    let style = font(25.0).pos(Pos::new(HPos::Center, VPos::Center));
    area.draw_text(title, &style, (w as i32 / 2, h as i32 / 2))
}

fn usable(v: f64) -> bool {
    v.is_finite() && v.abs() <= LIMIT
}

/// Splits a sequence of optional points into runs of consecutive present points.
fn runs(points: impl IntoIterator<Item = Option<(f64, f64)>>) -> Vec<Vec<(f64, f64)>> {
    let mut out: Vec<Vec<(f64, f64)>> = Vec::new();
    let mut current = Vec::new();
    for p in points {
        match p {
            Some(p) => current.push(p),
            None if !current.is_empty() => out.push(std::mem::take(&mut current)),
            None => {}
        }
    }
    if !current.is_empty() {
        out.push(current);
    }
    out
}

/// The smallest and largest of some values (`None` if there are none).
fn extent(values: impl IntoIterator<Item = f64>) -> Option<(f64, f64)> {
    values.into_iter().fold(None, |acc, v| match acc {
        None => Some((v, v)),
        Some((lo, hi)) => Some((lo.min(v), hi.max(v))),
    })
}

/// An axis range around `[lo, hi]` with 5 % room either side; a (nearly) constant range is widened by
/// 5 % of its value (±1 around zero) and no data gives `0..1`.
fn padded(range: Option<(f64, f64)>) -> (f64, f64) {
    let Some((lo, hi)) = range else {
        return (0.0, 1.0);
    };
    let scale = lo.abs().max(hi.abs());
    let span = hi - lo;
    if span <= 1e-9 * scale || span <= 0.0 {
        let c = 0.5 * (lo + hi);
        let p = 0.05 * c.abs();
        let p = if p > 1e-140 { p } else { 1.0 };
        return (c - p, c + p);
    }
    (lo - 0.05 * span, hi + 0.05 * span)
}

/// Ticks at multiples of a round step (1, 2 or 5 × 10^k, the one nearest to a `target`-th of the range,
/// at least `min_step`) inside `[lo, hi]`, and the number of decimals that shows them exactly.
fn nice_ticks(lo: f64, hi: f64, target: f64, min_step: f64) -> (Vec<f64>, usize) {
    let raw = ((hi - lo) / target).max(min_step);
    let mag = 10f64.powf(raw.log10().floor());
    let step = [1.0, 2.0, 5.0, 10.0]
        .iter()
        .map(|m| m * mag)
        .filter(|s| *s >= min_step)
        .min_by(|a, b| (a / raw).ln().abs().total_cmp(&(b / raw).ln().abs()))
        .unwrap_or(10.0 * mag);
    let first = (lo / step).ceil() as i64;
    let last = (hi / step).floor() as i64;
    let ticks = (first..=last.min(first + 100))
        .map(|k| k as f64 * step)
        .map(|v| if v == 0.0 { 0.0 } else { v })
        .collect();
    let decimals = (-(step.log10() + 1e-9).floor()).max(0.0) as usize;
    (ticks, decimals)
}

/// Formats a tick value with `decimals` decimals (scientific for tiny or huge values), with a real minus.
fn tick_label(v: f64, decimals: usize, scientific: bool) -> String {
    let s = if scientific {
        format!("{v:.1e}")
    } else {
        format!("{v:.decimals$}")
    };
    let s = if s
        .trim_start_matches('-')
        .chars()
        .all(|c| c == '0' || c == '.')
    {
        s.trim_start_matches('-').to_owned()
    } else {
        s
    };
    s.replace('-', "\u{2212}")
}

/// A linear axis: the padded range, with round ticks and their labels.
#[derive(Clone)]
struct Axis {
    lo: f64,
    hi: f64,
    ticks: Vec<f64>,
    decimals: usize,
    scientific: bool,
}

impl Axis {
    fn new((lo, hi): (f64, f64), target: f64, min_step: f64) -> Self {
        let (ticks, decimals) = nice_ticks(lo, hi, target, min_step);
        let big = lo.abs().max(hi.abs());
        let scientific = decimals > 5 || big >= 1e6;
        Axis {
            lo,
            hi,
            ticks,
            decimals,
            scientific,
        }
    }

    fn label(&self, v: f64) -> String {
        tick_label(v, self.decimals, self.scientific)
    }
}

/// `v` mapped linearly from `lo..hi` to the pixels `limit` (clamped to a few axis lengths around it).
fn map_linear(lo: f64, hi: f64, v: f64, limit: (i32, i32)) -> i32 {
    let t = ((v - lo) / (hi - lo)).clamp(-4.0, 5.0);
    let t = if t.is_nan() { 0.0 } else { t };
    limit.0 + (f64::from(limit.1 - limit.0) * t).round() as i32
}

impl Ranged for Axis {
    type FormatOption = NoDefaultFormatting;
    type ValueType = f64;
    fn map(&self, v: &f64, limit: (i32, i32)) -> i32 {
        map_linear(self.lo, self.hi, *v, limit)
    }
    fn key_points<H: KeyPointHint>(&self, hint: H) -> Vec<f64> {
        if hint.weight().allow_light_points() {
            Vec::new()
        } else {
            self.ticks.clone()
        }
    }
    fn range(&self) -> Range<f64> {
        self.lo..self.hi
    }
}

impl ValueFormatter<f64> for Axis {
    fn format(v: &f64) -> String {
        v.to_string()
    }
    fn format_ext(&self, v: &f64) -> String {
        self.label(*v)
    }
}

fn superscript(n: i64) -> String {
    n.to_string()
        .chars()
        .map(|c| match c {
            '-' => '\u{207B}',
            '0' => '\u{2070}',
            '1' => '\u{00B9}',
            '2' => '\u{00B2}',
            '3' => '\u{00B3}',
            d => char::from_u32(0x2070 + d.to_digit(10).unwrap_or(0)).unwrap_or(d),
        })
        .collect()
}

/// A log10 axis drawn as a linear axis of log10 values: its range (in decades) and ticks.
#[derive(Clone)]
struct LogAxis {
    lo: f64,
    hi: f64,
    bold: Vec<f64>,
    light: Vec<f64>,
}

impl LogAxis {
    /// Around positive values `[lo, hi]`, at least half a decade wide.
    fn new(range: Option<(f64, f64)>) -> Self {
        let (a, b) = match range {
            Some((lo, hi)) => (lo.log10(), hi.log10()),
            None => (-3.0, 0.0),
        };
        let pad = (0.05 * (b - a)).max(0.05);
        let (mut a, mut b) = (a - pad, b + pad);
        if b - a < 0.5 {
            let c = 0.5 * (a + b);
            (a, b) = (c - 0.25, c + 0.25);
        }
        let (bold, light) = Self::ticks(a, b);
        LogAxis {
            lo: a,
            hi: b,
            bold,
            light,
        }
    }

    fn ticks(a: f64, b: f64) -> (Vec<f64>, Vec<f64>) {
        let inside = |v: &f64| *v >= a && *v <= b;
        let at = |mantissas: &[f64]| -> Vec<f64> {
            let (e0, e1) = (a.floor() as i64, b.floor() as i64);
            (e0..=e1)
                .flat_map(|e| mantissas.iter().map(move |m| e as f64 + m.log10()))
                .filter(inside)
                .collect()
        };
        let all = at(&[1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0]);
        let (e0, e1) = (a.ceil() as i64, b.floor() as i64);
        if e1 - e0 >= 1 {
            let step = ((e1 - e0 + 1) as f64 / 8.0).ceil().max(1.0) as usize;
            let bold: Vec<f64> = (e0..=e1).step_by(step).map(|e| e as f64).collect();
            let light = if step == 1 {
                all
            } else {
                (e0..=e1).map(|e| e as f64).collect()
            };
            let light = light
                .into_iter()
                .filter(|v| !bold.iter().any(|b| (b - v).abs() < 1e-9))
                .collect();
            (bold, light)
        } else {
            let mut bold = at(&[1.0, 2.0, 5.0]);
            if bold.len() < 2 {
                bold = all.clone();
            }
            let light = all
                .into_iter()
                .filter(|v| !bold.iter().any(|b| (b - v).abs() < 1e-9))
                .collect();
            (bold, light)
        }
    }

    /// "10⁻²", "2×10⁻³", …
    fn label(v: f64) -> String {
        let e = (v + 1e-9).floor();
        let m = 10f64.powf(v - e).round();
        if m <= 1.0 {
            format!("10{}", superscript(e as i64))
        } else {
            format!("{m}×10{}", superscript(e as i64))
        }
    }
}

impl Ranged for LogAxis {
    type FormatOption = NoDefaultFormatting;
    type ValueType = f64;
    fn map(&self, v: &f64, limit: (i32, i32)) -> i32 {
        map_linear(self.lo, self.hi, *v, limit)
    }
    fn key_points<H: KeyPointHint>(&self, hint: H) -> Vec<f64> {
        if hint.weight().allow_light_points() {
            self.light.clone()
        } else {
            self.bold.clone()
        }
    }
    fn range(&self) -> Range<f64> {
        self.lo..self.hi
    }
}

impl ValueFormatter<f64> for LogAxis {
    fn format(v: &f64) -> String {
        Self::label(*v)
    }
}

/// The outline of a marker (circle, triangle, square, diamond by `shape`) of radius `r` around (0, 0),
/// in pixels: every marker is a filled polygon, so all series share one element type.
fn marker_outline(shape: usize, r: i32) -> Vec<(i32, i32)> {
    let rf = f64::from(r);
    let polar = |n: usize, radius: f64, phase: f64| -> Vec<(i32, i32)> {
        (0..n)
            .map(|k| {
                let a = phase + std::f64::consts::TAU * k as f64 / n as f64;
                (
                    (radius * a.cos()).round() as i32,
                    (radius * a.sin()).round() as i32,
                )
            })
            .collect()
    };
    match shape % 4 {
        0 => polar(16, rf, 0.0),
        1 => polar(3, rf * 1.35, -std::f64::consts::FRAC_PI_2),
        2 => vec![(-r, -r), (r, -r), (r, r), (-r, r)],
        _ => polar(4, rf * 1.35, 0.0),
    }
}

/// What a legend entry shows left of its text.
#[derive(Clone, Copy)]
enum Glyph {
    /// A solid line.
    Line(RGBColor),
    /// A solid line with a marker (`marker_outline` shape and radius).
    Marked(RGBColor, usize, i32),
    /// A dashed line: dash and gap length.
    Dashed(RGBColor, i32, i32),
}

const GLYPH_WIDTH: i32 = 30;

fn draw_glyph<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    glyph: Glyph,
    (x, y): (i32, i32),
) -> DrawResult<(), DB> {
    let line = vec![(x, y), (x + GLYPH_WIDTH, y)];
    match glyph {
        Glyph::Line(color) => area.draw(&PathElement::new(line, color.stroke_width(3))),
        Glyph::Marked(color, shape, r) => {
            area.draw(&PathElement::new(line, color.stroke_width(2)))?;
            area.draw(
                &(EmptyElement::at((x + GLYPH_WIDTH / 2, y))
                    + Polygon::new(marker_outline(shape, r), color.filled())),
            )
        }
        Glyph::Dashed(color, dash, gap) => area.draw(&DashedPathElement::new(
            line,
            dash,
            gap,
            color.stroke_width(2),
        )),
    }
}

/// The largest font size (15 px down to 11 px) at which `text` fits in `width` pixels, and the text,
/// shortened with "…" if it does not fit even at 11 px.
fn fit_text<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    text: &str,
    width: i32,
) -> (f64, String) {
    let fits = |t: &str, size: f64| {
        area.estimate_text_size(t, &font(size))
            .map_or(true, |(w, _)| w as i32 <= width)
    };
    for size in [16.0, 15.0, 14.0, 13.0, 12.0, 11.0] {
        if fits(text, size) {
            return (size, text.to_owned());
        }
    }
    let mut chars: Vec<char> = text.chars().collect();
    while !chars.is_empty() {
        chars.pop();
        let short: String = chars.iter().chain(['…'].iter()).collect();
        if fits(&short, 11.0) {
            return (11.0, short);
        }
    }
    (11.0, String::new())
}

/// A legend as a column of rows (glyph, then text) in `area`, starting `top` pixels down, under an
/// optional heading.
fn legend_column<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    top: i32,
    heading: Option<&str>,
    entries: &[(Glyph, String)],
) -> DrawResult<(), DB> {
    let left = 10;
    let text_x = left + GLYPH_WIDTH + 8;
    let width = area.dim_in_pixel().0 as i32 - text_x - 4;
    let mut y = top;
    if let Some(heading) = heading {
        let style = font(17.0).pos(Pos::new(HPos::Left, VPos::Center));
        area.draw_text(heading, &style, (left, y))?;
        y += 28;
    }
    for (glyph, text) in entries {
        draw_glyph(area, *glyph, (left, y))?;
        let (size, text) = fit_text(area, text, width);
        let style = font(size).pos(Pos::new(HPos::Left, VPos::Center));
        area.draw_text(&text, &style, (text_x, y))?;
        y += 26;
    }
    Ok(())
}

/// A legend as one centred row of entries (glyph, then text) across `area`; long texts shrink to fit.
fn legend_row<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    entries: &[(Glyph, String)],
) -> DrawResult<(), DB> {
    if entries.is_empty() {
        return Ok(());
    }
    let (w, h) = area.dim_in_pixel();
    let gap = 28;
    let per_entry = GLYPH_WIDTH + 8;
    let room = (w as i32 - 20 - entries.len() as i32 * (per_entry + gap)) / entries.len() as i32;
    let fitted: Vec<(f64, String, i32)> = entries
        .iter()
        .map(|(_, text)| {
            let (size, text) = fit_text(area, text, room.max(20));
            let width = area
                .estimate_text_size(&text, &font(size))
                .map_or(room, |(w, _)| w as i32);
            (size, text, width)
        })
        .collect();
    let total: i32 = fitted.iter().map(|(_, _, tw)| per_entry + tw).sum::<i32>()
        + gap * (entries.len() as i32 - 1);
    let mut x = (w as i32 - total).max(0) / 2;
    let y = h as i32 / 2;
    for ((glyph, _), (size, text, text_width)) in entries.iter().zip(fitted) {
        draw_glyph(area, *glyph, (x, y))?;
        let style = font(size).pos(Pos::new(HPos::Left, VPos::Center));
        area.draw_text(&text, &style, (x + per_entry, y))?;
        x += per_entry + text_width + gap;
    }
    Ok(())
}

// ---------------------------------------------------------------------------------------------------
// The RMS learning curves

struct RmsFigure<'a> {
    title: &'a str,
    series: &'a [RmsSeries<'a>],
    pd_rms: Option<f64>,
    tolerance: Option<f64>,
}

fn positive(v: f64) -> bool {
    usable(v) && v >= 1.0 / LIMIT
}

const LEGEND_WIDTH: u32 = 190;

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

// ---------------------------------------------------------------------------------------------------
// Tracking: outputs versus time

struct TrackingFigure<'a> {
    title: &'a str,
    time: &'a [f64],
    reference: &'a [Vec<f64>],
    outputs: &'a [(&'a str, &'a [Vec<f64>])],
    labels: &'a [String],
}

const LEGEND_ROW_HEIGHT: u32 = 30;
const PANEL_HEIGHT: u32 = 230;
const X_AXIS_EXTRA: u32 = 26;

impl TrackingFigure<'_> {
    fn panels(&self) -> usize {
        let widest = |data: &[Vec<f64>]| data.iter().map(Vec::len).max().unwrap_or(0);
        let outputs = self
            .outputs
            .iter()
            .map(|(_, d)| widest(d))
            .max()
            .unwrap_or(0);
        self.labels
            .len()
            .max(widest(self.reference))
            .max(outputs)
            .clamp(1, MAX_PANELS)
    }

    /// Component `c` of a series versus time, in runs of usable samples.
    fn component(&self, data: &[Vec<f64>], c: usize) -> Vec<Vec<(f64, f64)>> {
        runs(self.time.iter().zip(data).map(|(&t, v)| {
            let v = v.get(c).copied()?;
            (usable(t) && usable(v)).then_some((t, v))
        }))
    }
}

impl Figure for TrackingFigure<'_> {
    fn size(&self) -> (u32, u32) {
        (
            WIDTH,
            TITLE_HEIGHT + LEGEND_ROW_HEIGHT + X_AXIS_EXTRA + PANEL_HEIGHT * self.panels() as u32,
        )
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<(), DB> {
        root.fill(&WHITE)?;
        let (title_area, rest) = root.split_vertically(TITLE_HEIGHT);
        draw_title(&title_area, self.title)?;
        let (legend_area, body) = rest.split_vertically(LEGEND_ROW_HEIGHT);

        let mut legend: Vec<(Glyph, String)> = self
            .outputs
            .iter()
            .enumerate()
            .map(|(i, (name, _))| (Glyph::Line(PALETTE[i % PALETTE.len()]), (*name).to_owned()))
            .collect();
        legend.push((Glyph::Dashed(BLACK, 6, 4), "reference".to_owned()));
        legend_row(&legend_area, &legend)?;

        let m = self.panels();
        let breaks: Vec<u32> = (1..m as u32).map(|i| i * PANEL_HEIGHT).collect();
        let areas = body.split_by_breakpoints::<u32, u32, _, _>([], breaks);
        let t = Axis::new(
            padded(extent(self.time.iter().copied().filter(|t| usable(*t)))),
            10.0,
            0.0,
        );

        for (c, area) in areas.iter().enumerate() {
            let reference = self.component(self.reference, c);
            let outputs: Vec<_> = self
                .outputs
                .iter()
                .map(|(_, d)| self.component(d, c))
                .collect();
            let all = reference
                .iter()
                .chain(outputs.iter().flatten())
                .flatten()
                .map(|p| p.1);
            let y = Axis::new(padded(extent(all)), 5.0, 0.0);
            let bottom = c + 1 == m;

            let mut chart = ChartBuilder::on(area)
                .margin_left(12)
                .margin_right(24)
                .margin_top(10)
                .margin_bottom(if bottom { 8 } else { 4 })
                .x_label_area_size(if bottom { 30 + X_AXIS_EXTRA } else { 30 })
                .y_label_area_size(90)
                .build_cartesian_2d(t.clone(), y.clone())?;
            let fallback = format!("y{}", c + 1);
            let mut mesh = chart.configure_mesh();
            mesh.y_desc(self.labels.get(c).map_or(fallback.as_str(), String::as_str))
                .label_style(font(17.0))
                .axis_desc_style(font(20.0))
                .bold_line_style(BLACK.mix(0.12))
                .light_line_style(TRANSPARENT);
            if bottom {
                mesh.x_desc("t (s)");
            }
            mesh.draw()?;

            for (i, runs) in outputs.into_iter().enumerate() {
                let style = PALETTE[i % PALETTE.len()].stroke_width(2);
                for run in runs {
                    chart.draw_series(LineSeries::new(run, style))?;
                }
            }
            // The reference last, on top, so it stays visible where an output tracks it well.
            for run in reference {
                chart.draw_series(DashedLineSeries::new(run, 8, 5, BLACK.stroke_width(2)))?;
            }
        }
        Ok(())
    }
}

// ---------------------------------------------------------------------------------------------------
// Backbone snapshots

struct BackboneFigure<'a> {
    title: &'a str,
    shapes: &'a [(f64, Vec<[f64; 3]>)],
    axes: PageAxes,
}

const LIGHT: (f64, f64, f64) = (158.0, 202.0, 225.0);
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

impl Figure for BackboneFigure<'_> {
    fn size(&self) -> (u32, u32) {
        (WIDTH, HEIGHT)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<(), DB> {
        root.fill(&WHITE)?;
        let (title_area, body) = root.split_vertically(TITLE_HEIGHT);
        draw_title(&title_area, self.title)?;
        let (plots, legend_area) = body.split_horizontally(WIDTH - LEGEND_WIDTH + 40);
        let panels = plots.split_evenly((1, 2));

        // Time order (non-finite times last), light to dark.
        let mut order: Vec<usize> = (0..self.shapes.len()).collect();
        let key = |i: usize| {
            let t = self.shapes[i].0;
            if usable(t) { (0, t) } else { (1, 0.0) }
        };
        order.sort_by(|&a, &b| {
            let (ka, kb) = (key(a), key(b));
            ka.0.cmp(&kb.0).then(ka.1.total_cmp(&kb.1))
        });
        let n = order.len();
        let color_of = |rank: usize| {
            shade(if n > 1 {
                rank as f64 / (n - 1) as f64
            } else {
                1.0
            })
        };

        // Every point on the page: (across in view 0, across in view 1, up).
        let axes = self.axes;
        let page: Vec<Vec<[f64; 3]>> = self
            .shapes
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
            .collect();
        // One scale (metres per pixel) for both views and both axes; the base (origin) is always in view.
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
        let mut views = Vec::new();
        let (mut pw, mut ph) = (u32::MAX, u32::MAX);
        for area in &panels {
            let (caption, rest) = area.split_vertically(30);
            let probe = panel_builder(&rest).build_cartesian_2d(0.0..1.0, 0.0..1.0)?;
            let (w, h) = probe.plotting_area().dim_in_pixel();
            (pw, ph) = (pw.min(w), ph.min(h));
            views.push((caption, rest));
        }
        let (pw, ph) = (f64::from(pw.max(1)), f64::from(ph.max(1)));
        let scale = (spans[0].1 / pw).max(spans[1].1 / pw).max(spans[2].1 / ph) * 1.12;
        let scale = if scale.is_finite() && scale > 1e-140 {
            scale
        } else {
            0.1 / pw.min(ph)
        };
        let z = Axis::new(
            (spans[2].0 - 0.5 * scale * ph, spans[2].0 + 0.5 * scale * ph),
            6.0,
            0.0,
        );

        let up_name = PageAxes::name(axes.up);
        let y_desc = format!("{up_name} (m)");
        // The base plate on the side away from the arm: under a standing one, over a hanging one.
        let plate = if axes.up[2] < 0.0 {
            [(-14, -5), (14, 0)]
        } else {
            [(-14, 0), (14, 5)]
        };
        for (axis, (caption, rest)) in views.iter().enumerate() {
            let across_name = PageAxes::name(axes.across[axis]);
            let x_desc = format!("{across_name} (m)");
            let name = if across_name.chars().count() <= 2 && up_name.chars().count() <= 2 {
                format!(
                    "{across_name}–{} view",
                    up_name.trim_start_matches('\u{2212}')
                )
            } else {
                format!("view {}", axis + 1)
            };
            let (w, h) = caption.dim_in_pixel();
            let style = font(19.0).pos(Pos::new(HPos::Center, VPos::Center));
            caption.draw_text(&name, &style, (w as i32 / 2, h as i32 / 2))?;
            let c = spans[axis].0;
            let x = Axis::new((c - 0.5 * scale * pw, c + 0.5 * scale * pw), 5.0, 0.0);
            let mut chart = panel_builder(rest).build_cartesian_2d(x.clone(), z.clone())?;
            chart
                .configure_mesh()
                .x_desc(x_desc)
                .y_desc(&y_desc)
                .label_style(font(17.0))
                .axis_desc_style(font(20.0))
                .bold_line_style(BLACK.mix(0.12))
                .light_line_style(TRANSPARENT)
                .draw()?;
            // The base: a plate at the origin, under the shapes.
            chart.draw_series([
                EmptyElement::at((0.0, 0.0)) + Rectangle::new(plate, BLACK.filled())
            ])?;
            for (rank, &i) in order.iter().enumerate() {
                let color = color_of(rank);
                let projected = page[i]
                    .iter()
                    .map(|p| p.iter().all(|v| usable(*v)).then_some((p[axis], p[2])));
                let lines = runs(projected);
                let tip = lines.last().and_then(|r| r.last()).copied();
                for run in lines {
                    chart.draw_series(LineSeries::new(run, color.stroke_width(3)))?;
                }
                if let Some(tip) = tip {
                    chart.draw_series([Circle::new(tip, 4, color.filled())])?;
                }
            }
        }

        // The legend: one row per time (at most MAX_LEGEND_TIMES, evenly picked, first and last included).
        let times: Vec<f64> = order.iter().map(|&i| self.shapes[i].0).collect();
        let labels = time_labels(&times);
        let shown: Vec<usize> = if n <= MAX_LEGEND_TIMES {
            (0..n).collect()
        } else {
            let k = MAX_LEGEND_TIMES - 1;
            let mut v: Vec<usize> = (0..=k).map(|j| (j * (n - 1) + k / 2) / k).collect();
            v.dedup();
            v
        };
        let entries: Vec<(Glyph, String)> = shown
            .into_iter()
            .map(|rank| {
                (
                    Glyph::Marked(color_of(rank), 0, 4),
                    labels.get(rank).cloned().unwrap_or_default(),
                )
            })
            .collect();
        legend_column(&legend_area, 50, Some("snapshots"), &entries)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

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
    fn ticks_are_round_and_inside() {
        let (ticks, decimals) = nice_ticks(-0.013, 0.052, 5.0, 0.0);
        assert_eq!(decimals, 2);
        assert!(ticks.iter().all(|t| (-0.013..=0.052).contains(t)));
        let labels: Vec<String> = ticks
            .iter()
            .map(|t| tick_label(*t, decimals, false))
            .collect();
        assert_eq!(
            labels,
            [
                "\u{2212}0.01",
                "0.00",
                "0.01",
                "0.02",
                "0.03",
                "0.04",
                "0.05"
            ]
        );
        let (ticks, decimals) = nice_ticks(-0.3, 20.6, 10.0, 1.0);
        assert_eq!(decimals, 0);
        assert_eq!(
            ticks,
            [0.0, 2.0, 4.0, 6.0, 8.0, 10.0, 12.0, 14.0, 16.0, 18.0, 20.0]
        );
        // Iterations are whole numbers: never a step below 1.
        let (ticks, _) = nice_ticks(-0.03, 1.03, 10.0, 1.0);
        assert_eq!(ticks, [0.0, 1.0]);
    }

    #[test]
    fn constant_and_empty_ranges_are_padded() {
        assert_eq!(padded(None), (0.0, 1.0));
        assert_eq!(padded(Some((0.0, 0.0))), (-1.0, 1.0));
        let (lo, hi) = padded(Some((2.0, 2.0)));
        assert!(lo < 2.0 && hi > 2.0);
        let axis = LogAxis::new(Some((0.01, 0.01)));
        assert!(axis.lo < -2.0 && axis.hi > -2.0 && !axis.bold.is_empty());
    }

    #[test]
    fn log_labels_use_superscripts() {
        assert_eq!(LogAxis::label(-2.0), "10\u{207B}\u{00B2}");
        assert_eq!(LogAxis::label(2f64.log10() - 3.0), "2×10\u{207B}\u{00B3}");
        assert_eq!(LogAxis::label(0.0), "10\u{2070}");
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
