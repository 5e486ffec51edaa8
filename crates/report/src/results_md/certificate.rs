//! The pre-flight certificate of every shipped scenario, and of each duration of a speed
//! series: each condition's verdict and worst value, next to whether the controller it was
//! evaluated for converged.

use super::common::{Runs, read_json};
use anyhow::{Result, bail};
use softilc_files::{CertificateSummary, ConditionSummary, Summary, Verdict};
use std::path::Path;

const INTRO: &str = "## The pre-flight certificate (`softilc check --certify`)\n\nThe paper's conditions on the learning model along the reference's inverse solution `q_d(t)`,\nevaluated before trial 0 for the scenario's own controller (each run's `summary.json`, `certificate`).\nEach entry: the verdict, then the worst value and when along the reference (s). Feasible input: the\nshare of samples where no tensions within the bounds give eq. (25)'s wrench; tightest tendon: the\nsmallest distance of any tendon's tension to its bounds (N). The conditions are sufficient, not\nnecessary; why each fails where the run converges anyway: `docs/learning.md`, \"The pre-flight\ncertificate\".\n\n";

/// The table's condition columns: the certificate's condition name, the column's header.
const COLUMNS: [(&str, &str); 6] = [
    ("stability at rest", "stability at rest (λ_min)"),
    ("stability along the reference", "along q_d (λ_min)"),
    ("relative degree 2", "relative degree 2 (σ_min/σ_max)"),
    ("feasible input", "feasible input"),
    ("contraction on the model", "σ̄ model"),
    ("contraction on the true plant", "σ̄ true plant"),
];

/// The certificate section: one row per scenario (a speed series: one per duration) and a
/// count of the runs that converged although a condition fails, or did not although all hold.
pub(super) fn certificate_section(runs: &Runs, out: &Path) -> Result<String> {
    let mut rows = Vec::new();
    for (name, summary) in &runs.summaries {
        let path = out.join(name).join("summary.json");
        rows.push(row(name, summary, &path)?);
    }
    for (name, series) in &runs.series {
        for point in &series.speed_series {
            let path = out.join(name).join(&point.folder).join("summary.json");
            if !path.is_file() {
                bail!(
                    "{} is missing: run `cargo xtask experiment {name}` again",
                    path.display()
                );
            }
            let summary: Summary = read_json(&path)?;
            rows.push(row(
                &format!("{name} ({} s)", point.duration),
                &summary,
                &path,
            )?);
        }
    }
    let mut header = String::from("| scenario | controller | converged |");
    let mut rule = String::from("|---|---|---|");
    for (_, title) in COLUMNS {
        header.push_str(&format!(" {title} |"));
        rule.push_str("---|");
    }
    header.push_str(" tightest tendon |\n");
    rule.push_str("---|\n");
    let mut table = format!("{INTRO}{header}{rule}");
    for r in &rows {
        table.push_str(&r.text);
    }
    let failing = rows.iter().filter(|r| r.fails).count();
    let converged_anyway = rows.iter().filter(|r| r.fails && r.converged).count();
    let holds_not_converged = rows.iter().filter(|r| !r.fails && !r.converged).count();
    table.push_str(&format!(
        "\n{failing} of {} rows fail at least one condition, and {converged_anyway} of those converged anyway; \
         {holds_not_converged} with no failing condition did not converge.\n",
        rows.len()
    ));
    Ok(table)
}

/// One table row and what the closing count needs of it.
struct Row {
    text: String,
    /// Some condition fails (or could not be evaluated).
    fails: bool,
    /// The controller the certificate is for converged.
    converged: bool,
}

fn row(label: &str, summary: &Summary, path: &Path) -> Result<Row> {
    let Some(certificate) = &summary.certificate else {
        bail!(
            "{} has no certificate: it is from before the pre-flight certificate; run `cargo xtask experiment all` again",
            path.display()
        );
    };
    let run = summary
        .runs
        .iter()
        .find(|r| r.controller == certificate.controller);
    let (converged, word) = match run {
        Some(r) if r.error.is_some() => (false, "stopped (error)"),
        Some(r) if r.converged => (true, "yes"),
        Some(_) => (false, "no"),
        None => (false, "not run"),
    };
    let mut text = format!("| {label} | {} | {word} |", certificate.controller);
    for (name, _) in COLUMNS {
        let Some(condition) = certificate.conditions.iter().find(|c| c.name == name) else {
            bail!(
                "{}: the certificate has no condition {name:?}",
                path.display()
            );
        };
        text.push_str(&format!(" {} |", entry(condition)));
    }
    text.push_str(&format!(" {} |\n", tightest_tendon(certificate)));
    Ok(Row {
        text,
        fails: !certificate.refused().is_empty(),
        converged,
    })
}

/// `holds (10.1)`, `**fails** (70 % beyond, 6.53 s)`, `n/a`.
fn entry(condition: &ConditionSummary) -> String {
    let word = match condition.verdict {
        Verdict::Holds => "holds",
        Verdict::Fails => "**fails**",
        Verdict::NotApplicable => return "n/a".into(),
        Verdict::Unknown => "**unknown**",
    };
    let Some(value) = condition.value else {
        return word.into();
    };
    let value = if condition.name == "feasible input" {
        format!("{:.0} % beyond", 100.0 * value)
    } else {
        three_digits(value)
    };
    match condition.time {
        Some(t) => format!("{word} ({value}, {t:.2} s)"),
        None => format!("{word} ({value})"),
    }
}

/// `#2: 0 N at 3.78 s`, the tendon nearest its bounds; `—` for direct actuation.
fn tightest_tendon(certificate: &CertificateSummary) -> String {
    certificate
        .tendons
        .iter()
        .min_by(|a, b| a.margin.total_cmp(&b.margin))
        .map_or("—".into(), |t| {
            format!(
                "#{}: {} N at {:.2} s",
                t.tendon,
                three_digits(t.margin),
                t.time
            )
        })
}

/// Three significant digits, `1e-3 ≤ |x| < 1e4` in plain decimals (`10.1`, `0.00157`), others
/// in exponent form (`2.54e-6`): a table column, not a result to re-read.
fn three_digits(x: f64) -> String {
    let a = x.abs();
    if !x.is_finite() {
        format!("{x}")
    } else if a == 0.0 {
        "0".into()
    } else if (1e-3..1e4).contains(&a) {
        let decimals = (2 - a.log10().floor() as i32).max(0) as usize;
        format!("{x:.decimals$}")
    } else {
        format!("{x:.2e}")
    }
}
