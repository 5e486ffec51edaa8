//! `softilc index`: `docs/results.md` as one self-contained page, `OUT/index.html`, with a
//! relative link to every run's own page (every scenario's run, each duration of a speed
//! series, each cell of the shipped sweeps). `cargo xtask results` writes it.

use crate::page::escape;
use anyhow::{Context, Result};
use softilc_files::write_atomically;
use std::path::{Path, PathBuf};

/// The names (file stems) of the `.ron` files in `folder`, sorted; none if it does not exist.
fn ron_stems(folder: &Path) -> Result<Vec<String>> {
    if !folder.is_dir() {
        return Ok(Vec::new());
    }
    softilc_files::ron_stems(folder)
}

/// A run's `summary.json`, or `null` where there is none (a run not made yet has no page).
fn summary(path: &Path) -> serde_json::Value {
    std::fs::read_to_string(path)
        .ok()
        .and_then(|text| serde_json::from_str(&text).ok())
        .unwrap_or_default()
}

/// The run folders under `out`, relative to it, grouped under a heading.
fn run_pages(scenarios: &Path, out: &Path) -> Result<Vec<(String, Vec<String>)>> {
    let mut runs = Vec::new();
    let mut groups = Vec::new();
    for name in ron_stems(scenarios)? {
        match summary(&out.join(&name).join("summary.json"))["speed_series"].as_array() {
            Some(points) => groups.push((
                format!("{name} (speed series)"),
                points
                    .iter()
                    .filter_map(|p| p["folder"].as_str())
                    .map(|f| format!("{name}/{f}"))
                    .collect(),
            )),
            None => runs.push(name),
        }
    }
    groups.insert(0, ("Scenarios".to_owned(), runs));
    for sweep in ron_stems(&scenarios.join("sweeps"))? {
        // The sweep's own page, then the cells that drew one (`--figures`): a Monte Carlo
        // sweep's thousands of cells have none.
        let folder = format!("sweep-{sweep}");
        let mut pages = vec![folder.clone()];
        if let Some(cells) = summary(&out.join(&folder).join("summary.json"))["cells"].as_array() {
            pages.extend(
                (cells.iter())
                    .filter_map(|c| c["folder"].as_str())
                    .map(|f| format!("{folder}/{f}"))
                    .filter(|f| out.join(f).join("index.html").is_file()),
            );
        }
        groups.push((
            format!("Sweep {sweep} (the sweep, then its cells' pages)"),
            pages,
        ));
    }
    Ok(groups)
}

/// Writes `out/index.html` from the Markdown file `markdown` (tables rendered), linking the
/// pages of the runs of the scenarios in `scenarios` (and its `sweeps/`) found under `out`;
/// a run without a page on disk is listed without a link. Returns the page's path.
pub fn write_results_index(markdown: &Path, scenarios: &Path, out: &Path) -> Result<PathBuf> {
    use pulldown_cmark::{Options, Parser, html};
    let text = std::fs::read_to_string(markdown)
        .with_context(|| format!("reading {}", markdown.display()))?;
    let mut body = String::new();
    html::push_html(&mut body, Parser::new_ext(&text, Options::ENABLE_TABLES));
    let mut links = String::from("<section id=\"run-pages\"><h2>Run pages</h2>\n");
    for (heading, folders) in run_pages(scenarios, out)? {
        links.push_str(&format!(
            "<h3>{}</h3><ul class=\"runs\">\n",
            escape(&heading)
        ));
        for folder in folders {
            let page = format!("{folder}/index.html");
            let name = escape(&folder);
            if out.join(&page).is_file() {
                links.push_str(&format!(
                    "<li><a href=\"{}\">{name}</a></li>\n",
                    escape(&page)
                ));
            } else {
                links.push_str(&format!("<li>{name} (no page: not run)</li>\n"));
            }
        }
        links.push_str("</ul>\n");
    }
    links.push_str("</section>\n");
    let style = "body{font-family:sans-serif;margin:1.5em auto;max-width:1100px;padding:0 1em;color:#222}\
        code{background:#f3f3f3;padding:0 .2em}table{border-collapse:collapse;margin:.5em 0 1.5em}\
        th,td{border:1px solid #ccc;padding:.2em .6em}th{background:#f3f3f3}\
        ul.runs{columns:3;font-size:90%}";
    let page = format!(
        "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>softilc results</title><style>{style}</style></head><body>\n{body}{links}</body></html>\n"
    );
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let path = out.join("index.html");
    write_atomically(&path, page.as_bytes())?;
    Ok(path)
}
