//! Legends: the glyphs (line, marked line, dashed line) and entries in a column or a row, with
//! text shrunk (or shortened) to fit.

use plotters::coord::Shift;
use plotters::element::DashedPathElement;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::font::font;

/// The outline of a marker (circle, triangle, square, diamond by `shape`) of radius `r` around (0, 0),
/// in pixels: every marker is a filled polygon, so all series share one element type.
pub(super) fn marker_outline(shape: usize, r: i32) -> Vec<(i32, i32)> {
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
pub(super) enum Glyph {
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
pub(super) fn fit_text<DB: DrawingBackend>(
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
pub(super) fn legend_column<DB: DrawingBackend>(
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
pub(super) fn legend_row<DB: DrawingBackend>(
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
