//! `index.html`: one self-contained page per run, rendered from the [`Summary`] and the SVG
//! figures the run wrote. Nothing on it is fetched: the style is inline, the figures are inlined
//! SVG markup, and the only links are relative ones to the run's own files.

use anyhow::Result;
use softilc_files::{
    ComponentSummary, RunSummary, Summary, quantity, short_number, write_atomically,
};
use std::fmt::Write as _;
use std::path::Path;

/// The figures every run is expected to draw, in page order (any other `figures/*.svg` follows).
const EXPECTED_FIGURES: [&str; 3] = ["rms", "tracking", "backbone"];

/// What a column's numbers are measured in.
#[derive(Clone, Copy, PartialEq)]
enum Unit {
    /// A count, a ratio or a flag.
    None,
    /// The output's (the error's norm adds its components' units).
    Output,
    /// The controller input's (the shortfall's norm adds its components' units).
    Input,
}

/// The per-iteration columns in page order, with their headings and units; a scalar field of
/// the summary's iteration entries not named here gets a column of its own after these, headed
/// by its name. The per-component lists are tabled apart ([`PER_COMPONENT`]).
const COLUMNS: [(&str, &str, Unit); 13] = [
    ("iteration", "j", Unit::None),
    ("rms", "RMS", Unit::Output),
    ("predicted_rms", "predicted RMS", Unit::Output),
    ("max_error", "max error", Unit::Output),
    ("final_error", "final error", Unit::Output),
    ("lambda_norm", "λ-norm", Unit::Output),
    ("sigma", "σ̄ (model)", Unit::None),
    ("sigma_true_plant", "σ̄ (true plant)", Unit::None),
    ("saturated_samples", "saturated samples", Unit::None),
    ("projected_samples", "samples the limits cut", Unit::None),
    ("shortfall_max", "wrench shortfall max", Unit::Input),
    ("shortfall_rms", "wrench shortfall RMS", Unit::Input),
    ("rejected", "rejected", Unit::None),
];

/// The per-component lists of an iteration entry, with the heading of each component's
/// column and whose components they are of.
const PER_COMPONENT: [(&str, &str, Unit); 4] = [
    ("rms_component", "RMS", Unit::Output),
    ("final_error_component", "final", Unit::Output),
    ("shortfall_max_component", "shortfall max", Unit::Input),
    ("withheld_max_component", "withheld max", Unit::Input),
];

/// Shown for a value the summary does not have (`null`, or no such field).
const MISSING: &str = "—";

const STYLE: &str = "body{font-family:sans-serif;margin:1.5em auto;max-width:1000px;padding:0 1em;color:#222}\
h1{margin-bottom:.2em}code{background:#f3f3f3;padding:0 .2em}\
code{overflow-wrap:anywhere}pre{white-space:pre-wrap;overflow-wrap:anywhere}\
table{border-collapse:collapse;margin:.5em 0 1.5em;display:block;max-width:100%;overflow-x:auto}th,td{border:1px solid #ccc;padding:.2em .6em;text-align:right}\
th{background:#f3f3f3}td:first-child,th:first-child{text-align:left}\
figure{margin:1em 0}figure svg{max-width:100%;height:auto}\
.error,p.missing{color:#a00;background:#fff3f3;border-left:4px solid #a00;padding:.3em .6em}\
.status-incomplete{color:#a00}.status-complete{color:#060}";

/// `text` with `&`, `<`, `>`, `"` and `'` replaced by entities: safe in element content and in
/// quoted attribute values.
pub(crate) fn escape(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    for c in text.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&#39;"),
            c => out.push(c),
        }
    }
    out
}

/// A number as the page shows it: four significant digits, scientific when tiny or huge.
fn number(x: f64) -> String {
    short_number(x)
}

/// The unit of a norm over `components`: theirs where they share one, else each once
/// (`rad, m`: the norm adds them).
fn norm_unit(components: &[ComponentSummary]) -> String {
    let mut units: Vec<&str> = Vec::new();
    for c in components {
        if !units.contains(&c.unit.as_str()) {
            units.push(&c.unit);
        }
    }
    units.join(", ")
}

/// `heading (unit)`, or the heading alone without a unit.
fn with_unit(heading: &str, unit: &str) -> String {
    match unit {
        "" => heading.to_owned(),
        unit => format!("{heading} ({unit})"),
    }
}

fn optional(x: Option<f64>) -> String {
    x.map_or(MISSING.to_owned(), number)
}

/// One cell of a per-iteration row, from the entry's JSON value (already escaped).
fn cell(value: Option<&serde_json::Value>) -> String {
    use serde_json::Value;
    match value {
        None | Some(Value::Null) => MISSING.to_owned(),
        Some(Value::Number(n)) => match (n.as_u64(), n.as_i64(), n.as_f64()) {
            (Some(u), _, _) => u.to_string(),
            (None, Some(i), _) => i.to_string(),
            (None, None, Some(x)) => number(x),
            (None, None, None) => escape(&n.to_string()),
        },
        Some(Value::Bool(b)) => if *b { "yes" } else { "no" }.to_owned(),
        Some(Value::String(s)) => escape(s),
        Some(other) => escape(&other.to_string()),
    }
}

/// The figure stems to show: the expected ones, then every other `*.svg` in `figure_dir`, sorted.
fn figure_stems(figure_dir: &Path) -> Vec<String> {
    let mut stems: Vec<String> = EXPECTED_FIGURES.iter().map(|s| (*s).to_owned()).collect();
    let mut others: Vec<String> = std::fs::read_dir(figure_dir)
        .map(|entries| {
            entries
                .flatten()
                .filter_map(|e| {
                    let name = e.file_name().to_string_lossy().into_owned();
                    name.strip_suffix(".svg").map(str::to_owned)
                })
                .filter(|stem| !stem.is_empty() && !stems.contains(stem))
                .collect()
        })
        .unwrap_or_default();
    others.sort();
    stems.append(&mut others);
    stems
}

/// The `<svg>…</svg>` element of a figure file: whatever precedes it (an XML declaration, a
/// doctype) is dropped; `None` if the file holds no SVG element.
fn svg_element(text: &str) -> Option<&str> {
    let start = text.find("<svg")?;
    let end = text.rfind("</svg>")? + "</svg>".len();
    (end > start).then(|| &text[start..end])
}

/// A name usable in an `id`: ASCII letters, digits, `-` and `_`; anything else becomes `-`.
fn slug(name: &str) -> String {
    name.chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' || c == '_' {
                c
            } else {
                '-'
            }
        })
        .collect()
}

fn figures_section(html: &mut String, figure_dir: &Path) {
    html.push_str("<section id=\"figures\"><h2>Figures</h2>\n");
    for stem in figure_stems(figure_dir) {
        let path = figure_dir.join(format!("{stem}.svg"));
        let id = slug(&stem);
        let name = escape(&stem);
        let svg = std::fs::read_to_string(&path)
            .map_err(|e| e.to_string())
            .and_then(|text| {
                svg_element(&text)
                    .map(str::to_owned)
                    .ok_or_else(|| "the file holds no <svg> element".to_owned())
            });
        match svg {
            Ok(svg) => {
                let _ = writeln!(
                    html,
                    "<figure class=\"plot\" id=\"figure-{id}\" data-figure=\"{name}\">{svg}\n<figcaption><code>figures/{name}.svg</code> (<a href=\"figures/{name}.png\">PNG</a>)</figcaption></figure>"
                );
            }
            Err(e) => {
                let _ = writeln!(
                    html,
                    "<figure class=\"plot missing\" id=\"figure-{id}\" data-figure=\"{name}\"><p class=\"missing\">Figure <code>figures/{name}.svg</code> is missing: {}</p></figure>",
                    escape(&e)
                );
            }
        }
    }
    html.push_str("</section>\n");
}

fn runs_section(html: &mut String, summary: &Summary) {
    html.push_str("<section id=\"runs\"><h2>Per iteration</h2>\n");
    for (index, run) in summary.runs.iter().enumerate() {
        let controller = escape(&run.controller);
        let status = match (&run.error, run.converged) {
            (Some(_), _) => "stopped (error)",
            (None, true) => "converged",
            (None, false) => "did not converge",
        };
        let _ = writeln!(
            html,
            "<section class=\"run\" id=\"run-{index}\"><h3>{controller}</h3>\n<p>{status} after {} iteration(s); initial guess <code>{}</code>; traces in <a href=\"traces/{}/\"><code>traces/{controller}/</code></a></p>\n<p>Law, as a scenario's <code>controller</code> writes it: <code class=\"law\">{}</code></p>",
            run.iterations,
            escape(&run.initial_guess),
            escape(&run.controller),
            escape(&run.law.to_ron()),
        );
        if let Some(error) = &run.error {
            let _ = writeln!(html, "<p class=\"error\">Error: {}</p>", escape(error));
        }
        if let Some(line) = &run.out_of_reach {
            let _ = writeln!(html, "<p class=\"error\">{}</p>", escape(line));
        }
        let rows: Vec<serde_json::Map<String, serde_json::Value>> = run
            .per_iteration
            .iter()
            .map(|i| match serde_json::to_value(i) {
                Ok(serde_json::Value::Object(map)) => map,
                _ => serde_json::Map::new(),
            })
            .collect();
        let unit = |u: Unit| match u {
            Unit::None => String::new(),
            Unit::Output => norm_unit(&summary.outputs),
            Unit::Input => norm_unit(&summary.inputs),
        };
        let mut columns: Vec<(String, String)> = COLUMNS
            .iter()
            .map(|(key, heading, u)| ((*key).to_owned(), with_unit(heading, &unit(*u))))
            .collect();
        let mut extra: Vec<String> = rows
            .iter()
            .flat_map(|r| r.keys())
            .filter(|k| !COLUMNS.iter().any(|(c, _, _)| c == k))
            .filter(|k| !PER_COMPONENT.iter().any(|(c, _, _)| c == k))
            .cloned()
            .collect();
        extra.sort();
        extra.dedup();
        columns.extend(extra.into_iter().map(|k| (k.clone(), k)));
        let _ = write!(
            html,
            "<table class=\"iterations\" data-controller=\"{controller}\"><thead><tr>"
        );
        for (_, heading) in &columns {
            let _ = write!(html, "<th>{}</th>", escape(heading));
        }
        html.push_str("</tr></thead><tbody>\n");
        for row in &rows {
            html.push_str("<tr class=\"iteration\">");
            for (key, _) in &columns {
                let _ = write!(html, "<td>{}</td>", cell(row.get(key)));
            }
            html.push_str("</tr>\n");
        }
        html.push_str("</tbody></table>\n");
        if rows.is_empty() {
            html.push_str("<p>No trial finished.</p>\n");
        }
        components_table(html, summary, run);
        html.push_str("</section>\n");
    }
    html.push_str("</section>\n");
}

/// A run's errors per output component and shortfall per input component, each column in its
/// component's unit (nothing for a run without trials).
fn components_table(html: &mut String, summary: &Summary, run: &RunSummary) {
    let lists = |i: &softilc_files::IterationSummary| -> [Vec<f64>; 4] {
        [
            i.rms_component.clone(),
            i.final_error_component.clone(),
            i.shortfall_max_component.clone(),
            i.withheld_max_component.clone(),
        ]
    };
    // Each list's width: the widest an iteration has (older summaries have none).
    let widths: Vec<usize> = (0..PER_COMPONENT.len())
        .map(|k| {
            (run.per_iteration.iter().map(|i| lists(i)[k].len()))
                .max()
                .unwrap_or(0)
        })
        .collect();
    if run.per_iteration.is_empty() || widths.iter().all(|w| *w == 0) {
        return;
    }
    let _ = write!(
        html,
        "<table class=\"components\" data-controller=\"{}\"><thead><tr><th>j</th>",
        escape(&run.controller)
    );
    for ((_, heading, of), &width) in PER_COMPONENT.iter().zip(&widths) {
        let components = match of {
            Unit::Input => &summary.inputs,
            _ => &summary.outputs,
        };
        for c in 0..width {
            let (name, unit) = components
                .get(c)
                .map_or((format!("{c}"), ""), |c| (c.name.clone(), c.unit.as_str()));
            let _ = write!(
                html,
                "<th>{}</th>",
                escape(&with_unit(&format!("{heading} {name}"), unit))
            );
        }
    }
    html.push_str("</tr></thead><tbody>\n");
    for i in &run.per_iteration {
        let _ = write!(html, "<tr><td>{}</td>", i.iteration);
        for (list, &width) in lists(i).iter().zip(&widths) {
            for c in 0..width {
                let _ = write!(html, "<td>{}</td>", optional(list.get(c).copied()));
            }
        }
        html.push_str("</tr>\n");
    }
    html.push_str("</tbody></table>\n");
}

fn baseline_section(html: &mut String, summary: &Summary) {
    html.push_str("<section id=\"pd-baseline\"><h2>PD baseline</h2>\n");
    let unit = norm_unit(&summary.outputs);
    match (&summary.pd_baseline, &summary.pd_error) {
        (Some(pd), _) => {
            let _ = writeln!(
                html,
                "<p>PD output feedback, K<sub>P</sub> = {}, K<sub>V</sub> = {}: RMS {}, max error {}, final error {} (<a href=\"traces/pd.csv\"><code>traces/pd.csv</code></a>).</p>",
                number(pd.kp),
                number(pd.kv),
                escape(&quantity(pd.rms, &unit)),
                escape(&quantity(pd.max_error, &unit)),
                escape(&quantity(pd.final_error, &unit))
            );
            let rms = escape(&with_unit("RMS", &unit));
            let _ = writeln!(
                html,
                "<table class=\"comparison\"><thead><tr><th>controller</th><th>{rms} first</th><th>{rms} last</th><th>PD {rms}</th><th>PD / last</th></tr></thead><tbody>"
            );
            for run in &summary.runs {
                let first = run.per_iteration.first().map(|i| i.rms);
                let last = run.per_iteration.last().map(|i| i.rms);
                let ratio = last
                    .filter(|&l| l > 0.0)
                    .map_or(MISSING.to_owned(), |l| format!("{:.1}×", pd.rms / l));
                let _ = writeln!(
                    html,
                    "<tr><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{ratio}</td></tr>",
                    escape(&run.controller),
                    optional(first),
                    optional(last),
                    number(pd.rms)
                );
            }
            html.push_str("</tbody></table>\n");
        }
        (None, Some(error)) => {
            let _ = writeln!(
                html,
                "<p class=\"error\">PD baseline: {}</p>",
                escape(error)
            );
        }
        (None, None) => html.push_str("<p>This scenario has no PD baseline.</p>\n"),
    }
    html.push_str("</section>\n");
}

/// The pre-flight certificate: a row per condition with its verdict, worst value and when.
fn certificate_section(html: &mut String, summary: &Summary) {
    let Some(certificate) = &summary.certificate else {
        return;
    };
    let _ = writeln!(
        html,
        "<section id=\"certificate\"><h2>Certificate (before trial 0)</h2>\n<p>The paper's conditions on the model along the reference, for controller <code>{}</code>. They are sufficient, not necessary: a run may converge where one fails.</p>\n<table><tr><th>condition</th><th>source</th><th>verdict</th><th>measure</th><th>worst</th><th>at (s)</th><th>why</th></tr>",
        escape(&certificate.controller)
    );
    for c in &certificate.conditions {
        let _ = writeln!(
            html,
            "<tr class=\"verdict-{}\"><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td></tr>",
            serde_json::to_value(c.verdict)
                .ok()
                .and_then(|v| v.as_str().map(str::to_owned))
                .unwrap_or_default(),
            escape(&c.name),
            escape(&c.source),
            c.verdict.word(),
            escape(&c.measure),
            optional(c.value),
            c.time.map_or("—".to_owned(), |t| format!("{t:.2}")),
            escape(&c.detail)
        );
    }
    html.push_str("</table>\n");
    // A variant differs only in its law: eq. (27).
    for variant in &summary.variant_certificates {
        let _ = writeln!(
            html,
            "<p class=\"variant-certificate\">Variant <code>{}</code>: {}</p>",
            escape(&variant.controller),
            escape(&variant.line())
        );
    }
    html.push_str("</section>\n");
}

/// The page of a run: `summary` as it stands, the scenario file it came from and the SVG
/// figures in `figure_dir` (a missing one is said on the page).
pub fn render(summary: &Summary, scenario_path: &Path, figure_dir: &Path) -> String {
    let name = escape(&summary.scenario);
    let mut html = format!(
        "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>{name}: softilc run</title><style>{STYLE}</style></head><body>\n"
    );
    let _ = writeln!(
        html,
        "<header><h1 id=\"scenario\">{name}</h1>\n<p id=\"description\">{}</p>\n<p>Scenario file <code id=\"scenario-path\">{}</code>; results in <a href=\"summary.json\"><code>summary.json</code></a>.</p>",
        escape(&summary.description),
        escape(&scenario_path.display().to_string())
    );
    let (class, status) = if summary.complete {
        (
            "complete",
            "Complete: every controller finished.".to_owned(),
        )
    } else {
        (
            "incomplete",
            "Incomplete: the run stopped with an error, or is still going.".to_owned(),
        )
    };
    let _ = writeln!(
        html,
        "<p id=\"status\" class=\"status-{class}\">{status}</p>"
    );
    let errors: Vec<String> = summary
        .runs
        .iter()
        .filter_map(|r| {
            r.error
                .as_ref()
                .map(|e| format!("<li>{}: {}</li>", escape(&r.controller), escape(e)))
        })
        .chain(
            summary
                .pd_error
                .iter()
                .map(|e| format!("<li>pd: {}</li>", escape(e))),
        )
        .collect();
    if !errors.is_empty() {
        let _ = writeln!(
            html,
            "<div id=\"errors\" class=\"error\"><strong>Errors</strong><ul>{}</ul></div>",
            errors.concat()
        );
    }
    html.push_str("</header>\n");
    certificate_section(&mut html, summary);
    figures_section(&mut html, figure_dir);
    runs_section(&mut html, summary);
    baseline_section(&mut html, summary);
    if let Some(rig) = &summary.rig {
        let json = serde_json::to_string_pretty(rig).unwrap_or_default();
        let _ = writeln!(
            html,
            "<section id=\"rig\"><h2>Hardware</h2><details><summary>devices, timing per trial, faults (as in summary.json)</summary><pre>{}</pre></details></section>",
            escape(&json)
        );
    }
    html.push_str("</body></html>\n");
    html
}

/// Writes `out/index.html` for `summary` (atomically); a page that cannot be written is a
/// warning, never a lost run (the summary and traces are already on disk).
pub fn write_or_warn(out: &Path, scenario_path: &Path, summary: &Summary) {
    let write = || -> Result<()> {
        let html = render(summary, scenario_path, &out.join("figures"));
        write_atomically(&out.join("index.html"), html.as_bytes())
    };
    if let Err(e) = write() {
        eprintln!("{:>16} warning: {e:#}", summary.scenario);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use softilc_files::{
        BaselineSummary, GainSpec, GainValue, IterationSummary, LawSpec, TermsSpec,
    };

    fn iteration(j: usize, sigma: Option<f64>) -> IterationSummary {
        IterationSummary {
            iteration: j,
            rms: 0.1 / (j + 1) as f64,
            max_error: 0.2,
            final_error: 0.05,
            lambda_norm: 0.3,
            met: false,
            rms_component: vec![0.06 / (j + 1) as f64, 0.08 / (j + 1) as f64, 0.0],
            final_error_component: vec![0.03, 0.04, 0.0],
            sigma,
            sigma_true_plant: None,
            saturated_samples: 3,
            predicted_rms: None,
            rejected: false,
            shortfall_max: 0.0,
            shortfall_rms: 0.0,
            shortfall_max_component: vec![0.0; 3],
            projected_samples: 0,
            withheld_max_component: Vec::new(),
        }
    }

    fn run(controller: &str, iterations: usize, error: Option<&str>) -> RunSummary {
        let per_iteration: Vec<IterationSummary> = (0..iterations)
            .map(|j| iteration(j, (j + 1 < iterations).then_some(0.5)))
            .collect();
        RunSummary {
            controller: controller.to_owned(),
            initial_guess: "Model".to_owned(),
            law: LawSpec {
                gain: GainSpec::NormOptimal {
                    q: GainValue::PerOutput(vec![1.0, 1.0, 1e4]),
                    r: GainValue::Uniform(1e-4),
                },
                kp: GainValue::Uniform(15.0),
                kv: GainValue::Uniform(0.5),
                acceleration_weight: 0.0,
                feedback_terms: TermsSpec::ThroughGain,
                inverse_damping: 0.3,
            },
            converged: error.is_none(),
            iterations,
            per_iteration,
            error: error.map(str::to_owned),
            out_of_reach: None,
        }
    }

    fn summary() -> Summary {
        let runs = vec![run("ilc", 4, None), run("paper", 2, Some("diverged"))];
        Summary {
            scenario: "track".to_owned(),
            description: "a path".to_owned(),
            outputs: [("Δx", "rad"), ("Δy", "rad"), ("δL", "m")]
                .map(|(name, unit)| ComponentSummary {
                    name: name.to_owned(),
                    unit: unit.to_owned(),
                })
                .to_vec(),
            inputs: [("τx", "N·m"), ("τy", "N·m"), ("fz", "N")]
                .map(|(name, unit)| ComponentSummary {
                    name: name.to_owned(),
                    unit: unit.to_owned(),
                })
                .to_vec(),
            runs,
            pd_baseline: Some(BaselineSummary {
                kp: 2.0,
                kv: 0.5,
                rms: 0.2,
                max_error: 0.3,
                final_error: 0.1,
            }),
            pd_error: None,
            complete: true,
            rig: None,
            certificate: None,
            variant_certificates: Vec::new(),
        }
    }

    fn temp_dir(name: &str) -> std::path::PathBuf {
        let dir = std::env::temp_dir().join(format!("softilc-page-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).expect("temp dir");
        dir
    }

    #[test]
    fn escapes_markup_in_every_text() {
        assert_eq!(
            escape(r#"<a href="x">'&'</a>"#),
            "&lt;a href=&quot;x&quot;&gt;&#39;&amp;&#39;&lt;/a&gt;"
        );
        let mut s = summary();
        s.scenario = "<script>alert(1)</script>".to_owned();
        s.description = "a & b".to_owned();
        s.runs[1].controller = "p\"aper".to_owned();
        s.runs[1].error = Some("<b>boom</b>".to_owned());
        s.pd_baseline = None;
        s.pd_error = Some("<i>no pd</i>".to_owned());
        let html = render(
            &s,
            Path::new("scenarios/<x>.ron"),
            Path::new("/nonexistent"),
        );
        assert!(!html.contains("<script>"));
        assert!(html.contains("&lt;script&gt;alert(1)&lt;/script&gt;"));
        assert!(html.contains("a &amp; b"));
        assert!(html.contains("data-controller=\"p&quot;aper\""));
        assert!(html.contains("&lt;b&gt;boom&lt;/b&gt;"));
        assert!(!html.contains("<b>boom"));
        assert!(html.contains("&lt;i&gt;no pd&lt;/i&gt;"));
        assert!(html.contains("scenarios/&lt;x&gt;.ron"));
    }

    #[test]
    fn a_missing_figure_is_reported_on_the_page() {
        let dir = temp_dir("missing");
        std::fs::write(
            dir.join("rms.svg"),
            "<?xml version=\"1.0\"?>\n<svg width=\"10\" height=\"10\"><text>rms</text></svg>\n",
        )
        .expect("write");
        std::fs::write(dir.join("extra.svg"), "<svg><rect/></svg>").expect("write");
        std::fs::write(dir.join("backbone.svg"), "not a figure").expect("write");
        let html = render(&summary(), Path::new("s.ron"), &dir);
        assert!(html.contains(
            "id=\"figure-rms\" data-figure=\"rms\"><svg width=\"10\" height=\"10\"><text>rms</text></svg>"
        ));
        assert!(!html.contains("<?xml"));
        assert!(html.contains("id=\"figure-extra\""));
        let missing = |stem: &str| {
            html.contains(&format!(
                "<figure class=\"plot missing\" id=\"figure-{stem}\""
            ))
        };
        assert!(missing("tracking"));
        assert!(missing("backbone"));
        assert!(html.contains("holds no &lt;svg&gt; element"));
        // No figure folder at all: every expected figure is said to be missing.
        let html = render(&summary(), Path::new("s.ron"), &dir.join("absent"));
        assert_eq!(html.matches("class=\"plot missing\"").count(), 3);
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn every_iteration_row_and_the_errors_are_on_the_page() {
        let s = summary();
        let html = render(
            &s,
            Path::new("scenarios/track.ron"),
            Path::new("/nonexistent"),
        );
        for run in &s.runs {
            let table = html
                .split(&format!("data-controller=\"{}\"", run.controller))
                .nth(1)
                .and_then(|rest| rest.split("</table>").next())
                .expect("a table per controller");
            assert_eq!(
                table.matches("<tr class=\"iteration\">").count(),
                run.per_iteration.len()
            );
        }
        assert!(html.contains("<th>λ-norm (rad, m)</th>"));
        assert!(html.contains("<th>σ̄ (true plant)</th>"));
        // The last row has no σ̄, and no row has σ̄ on the true plant (then saturated,
        // projected samples, shortfall max and RMS, rejected).
        assert!(html.contains(
            "<td>0.5000</td><td>—</td><td>3</td><td>0</td><td>0</td><td>0</td><td>no</td>"
        ));
        assert!(
            html.contains(
                "<td>—</td><td>—</td><td>3</td><td>0</td><td>0</td><td>0</td><td>no</td>"
            )
        );
        assert!(html.contains("<p class=\"error\">Error: diverged</p>"));
        assert!(html.contains("id=\"pd-baseline\""));
        assert!(
            html.contains(
                "<td>ilc</td><td>0.1000</td><td>0.02500</td><td>0.2000</td><td>8.0×</td>"
            )
        );
        assert!(html.contains("scenarios/track.ron"));
        assert!(html.contains("status-complete"));
    }

    /// The longest run of digits after a decimal point in `text`.
    fn longest_fraction(text: &str) -> usize {
        let mut longest = 0;
        for part in text.split('.').skip(1) {
            longest = longest.max(part.chars().take_while(char::is_ascii_digit).count());
        }
        longest
    }

    #[test]
    fn numbers_have_their_precision_and_their_units() {
        let mut s = summary();
        // Issue 18: the shortfall column printed 2.2033593117868043 and ran off the page.
        assert!(format!("{}", 2.2 + 3.4e-15).len() > 16);
        for i in &mut s.runs[0].per_iteration {
            i.shortfall_max = 76.10000000000001;
            i.shortfall_rms = 0.1 + 0.2;
            i.shortfall_max_component = vec![2.2 + 3.4e-15, 1.6 + 3e-16, 76.1];
            i.rms_component = vec![std::f64::consts::PI / 1e3, 0.001, 0.0022];
        }
        let html = render(&s, Path::new("s.ron"), Path::new("/nonexistent"));
        assert!(longest_fraction(&html) <= 6, "{}", longest_fraction(&html));
        assert!(!html.contains("2.200000"), "{html}");
        // Four significant digits, the unit in the heading.
        assert!(
            html.contains("<td>2.200</td><td>1.600</td><td>76.10</td>"),
            "{html}"
        );
        assert!(html.contains("<th>shortfall max τx (N·m)</th><th>shortfall max τy (N·m)</th><th>shortfall max fz (N)</th>"));
        assert!(html.contains("<th>RMS Δx (rad)</th><th>RMS Δy (rad)</th><th>RMS δL (m)</th>"));
        assert!(html.contains("<td>0.003142</td><td>0.001000</td><td>0.002200</td>"));
        assert!(html.contains("<th>final δL (m)</th>"));
        // A norm over rad and m says both; the shortfall's over N·m and N.
        assert!(html.contains("<th>RMS (rad, m)</th>"));
        assert!(html.contains("<th>wrench shortfall max (N·m, N)</th>"));
        assert!(html.contains("RMS 0.2000 rad, m, max error 0.3000 rad, m"));
        // No list is dumped into a cell.
        assert!(!html.contains("<td>[") && !html.contains("<th>shortfall_max_component"));
        // The law in the scenario's words, not a Debug dump.
        assert!(html.contains(
            "<code class=\"law\">gain: NormOptimal(q: [1.0, 1.0, 10000.0], r: 0.0001), kp: 15.0, kv: 0.5, acceleration_weight: 0.0, feedback_terms: ThroughGain, inverse_damping: 0.3</code>"
        ), "{html}");
        assert!(!html.contains("LawSpec") && !html.contains("Uniform"));
    }

    #[test]
    fn the_page_is_written_atomically_beside_the_summary() {
        let dir = temp_dir("write");
        write_or_warn(&dir, Path::new("s.ron"), &summary());
        let html = std::fs::read_to_string(dir.join("index.html")).expect("index.html");
        assert!(html.starts_with("<!DOCTYPE html>"));
        assert!(!dir.join("index.html.tmp").exists());
        let _ = std::fs::remove_dir_all(&dir);
    }
}
