//! Rendering a figure to both files: `<stem>.png` through plotters' bitmap backend and `<stem>.svg`
//! through its SVG backend, both wrapped in [`Embedded`] for the text.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use plotters::backend::RGBPixel;
use plotters::coord::Shift;
use plotters::prelude::*;

use super::font::{Embedded, fonts};

/// A figure that can draw itself on any plotters backend.
pub(super) trait Figure {
    /// Width and height, px.
    fn size(&self) -> (u32, u32);
    /// Draws the whole figure on `root`.
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<(), DB>;
}

/// Draws `figure` into `<stem>.png` and `<stem>.svg`.
pub(super) fn render(stem: &Path, figure: &impl Figure) -> Result<()> {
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
