//! The figures' shared look: their sizes and colours. A leaf: it imports only external crates.

use plotters::style::RGBColor;

/// Width of every figure, px.
pub(super) const WIDTH: u32 = 900;
/// Height of the figures that are not stacked panels, px.
pub(super) const HEIGHT: u32 = 600;
/// The title's band at the top, px.
pub(super) const TITLE_HEIGHT: u32 = 44;
/// The legend column right of the RMS and σ̄ charts, px (the backbone figure's is narrower).
pub(super) const LEGEND_WIDTH: u32 = 190;

/// Matplotlib's "tab10" colours, the look of most papers' line plots.
pub(super) const PALETTE: [RGBColor; 8] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(23, 190, 207),
];
/// The PD baseline's and the σ̄ legend's grey.
pub(super) const DARK_GREY: RGBColor = RGBColor(90, 90, 90);
