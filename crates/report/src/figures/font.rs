//! Text: the embedded DejaVu Sans, measured and (for PNG) rasterised here, and the figures' text
//! styles.

use std::sync::OnceLock;

use ab_glyph::{Font as _, FontRef, PxScale, ScaleFont as _};
use anyhow::{Context, Result};
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use plotters_backend::{BackendColor, BackendCoord, BackendTextStyle, DrawingErrorKind};

/// The family the SVG names; its layout is measured with DejaVu Sans, which most systems resolve it to.
const FONT: &str = "sans-serif";

/// DejaVu Sans, parsed once per process (the figures use the regular face only, which keeps the
/// binary ~0.7 MB lighter than embedding the bold one too).
pub(super) struct Fonts {
    pub(super) regular: FontRef<'static>,
}

pub(super) fn fonts() -> Result<&'static Fonts> {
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
pub(super) struct Embedded<B> {
    pub(super) inner: B,
    pub(super) fonts: &'static Fonts,
    pub(super) raster: bool,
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

/// The figures' text style: black, `size` in plotters' convention (1.24 em).
pub(super) fn font(size: f64) -> TextStyle<'static> {
    TextStyle::from((FONT, size).into_font()).color(&BLACK)
}

/// A figure's title, centred in `area`.
pub(super) fn draw_title<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    title: &str,
) -> DrawResult<(), DB> {
    let (w, h) = area.dim_in_pixel();
    let style = font(25.0).pos(Pos::new(HPos::Center, VPos::Center));
    area.draw_text(title, &style, (w as i32 / 2, h as i32 / 2))
}
