//! Figures of a run, drawn like those of an ILC paper. Every function writes the same figure twice:
//! `<stem>.png` (a bitmap to look at) and `<stem>.svg` (vector, for print).
//!
//! - [`rms_figure`]: learning curves, the RMS tracking error versus the iteration j on a log scale.
//! - [`tracking_figure`]: reference and measured outputs versus time, one panel per output component.
//! - [`backbone_figure`]: backbone snapshots in two side views (x–z and y–z) at equal aspect ratio.
//! - [`heatmap_figure`]: a two-axis parameter sweep, one coloured cell per run, failed runs marked.
//! - [`histogram_figure`]: a Monte Carlo sweep, samples per iteration to converge, the others grey.
//! - [`path3d_figure`]: reference and measured tip paths in one 3D view at one scale (Cartesian tasks).
//!
//! Text is DejaVu Sans, embedded in the binary and rasterised with the pure-Rust `ab_glyph`, so no system
//! font library is needed; the SVG names the generic family `sans-serif` (its layout was measured with
//! DejaVu Sans, which most systems resolve it to). Odd data never panics: non-finite values (and absurdly large
//! ones, |v| > 1e150) are skipped and break the line there, empty series draw empty axes, and constant
//! data get a padded axis range. Errors (only I/O, in practice) name the file.
//!
//! ```no_run
//! use softilc_report::figures::{RmsSeries, rms_figure};
//! use std::path::Path;
//!
//! let ilc = [0.2, 0.05, 0.01, 0.004];
//! let series = [RmsSeries { label: "P-type ILC", rms: &ilc, sigma: &[], sigma_true_plant: &[] }];
//! rms_figure(Path::new("out/rms"), "Learning curve", &series, Some(0.1), Some(0.005))?;
//! // wrote out/rms.png and out/rms.svg
//! # Ok::<(), anyhow::Error>(())
//! ```

mod axis;
mod backbone;
mod data;
mod font;
mod heatmap;
mod histogram;
mod legend;
mod path3d;
mod render;
mod rms;
mod style;
mod tracking;

pub use backbone::{PageAxes, backbone_figure};
pub use heatmap::{HeatCell, HeatMap, heatmap_figure};
pub use histogram::{Histogram, histogram_figure};
pub use path3d::path3d_figure;
pub use rms::{RmsSeries, rms_figure};
pub use tracking::tracking_figure;
