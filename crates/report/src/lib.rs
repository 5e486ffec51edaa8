//! softilc's reports, drawn from the summaries and traces a run wrote and nothing else (no
//! learning, no simulation): the figures (PNG and SVG through plotters, text from an embedded
//! font), a sweep's table and heat maps, a run's self-contained page, the results page and
//! `docs/results.md` (read from the summaries as the `softilc-files` types).
//!
//! ```
//! use softilc_report::figures::{RmsSeries, rms_figure};
//!
//! let dir = std::env::temp_dir().join(format!("softilc-report-doc-{}", std::process::id()));
//! std::fs::create_dir_all(&dir)?;
//! let series = RmsSeries { label: "ilc", rms: &[0.1, 0.02, 0.004], sigma: &[], sigma_true_plant: &[] };
//! rms_figure(&dir.join("rms"), "RMS error per iteration", &[series], None, Some(0.005))?;
//! assert!(dir.join("rms.svg").exists() && dir.join("rms.png").exists());
//! # Ok::<(), anyhow::Error>(())
//! ```

pub mod figures;
mod page;
mod results_md;
mod results_page;
mod run_figures;
mod sweep_table;

pub use page::{render as render_page, write_or_warn as write_page_or_warn};
pub use results_md::results_markdown;
pub use results_page::write_results_index;
pub use run_figures::{draw_rms_figure, draw_run_figures};
pub use sweep_table::write_sweep_report;
