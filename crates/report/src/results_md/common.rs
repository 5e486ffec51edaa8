//! What `results_md` and its sections share: the scenarios' summaries, reading a JSON file, and
//! the four-decimal figure format. A leaf: it imports nothing from its parent or siblings.

use anyhow::{Context, Result};
use serde::de::DeserializeOwned;
use softilc_files::{SpeedSeriesSummary, Summary};
use std::collections::BTreeMap;
use std::path::Path;

/// Every scenario's `summary.json`, by scenario name: runs and speed series apart.
pub(super) struct Runs {
    pub(super) summaries: BTreeMap<String, Summary>,
    pub(super) series: BTreeMap<String, SpeedSeriesSummary>,
}

impl Runs {
    /// The run of `controller` in scenario `name`, if both exist.
    pub(super) fn run(&self, name: &str, controller: &str) -> Option<&softilc_files::RunSummary> {
        self.summaries
            .get(name)
            .and_then(|s| s.runs.iter().find(|r| r.controller == controller))
    }

    /// The PD baseline's RMS of scenario `name`.
    pub(super) fn pd(&self, name: &str) -> Option<f64> {
        self.summaries
            .get(name)
            .and_then(|s| s.pd_baseline.map(|b| b.rms))
    }
}

/// Reads and parses a JSON file as `T`, the error naming the file.
pub(super) fn read_json<T: DeserializeOwned>(path: &Path) -> Result<T> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    serde_json::from_str(&text).with_context(|| format!("parsing {}", path.display()))
}

/// A figure to four decimals, or "—" where there is none.
pub(super) fn fmt4(x: Option<f64>) -> String {
    x.map_or("—".to_owned(), |v| format!("{v:.4}"))
}
