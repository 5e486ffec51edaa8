//! The pre-flight certificate of every shipped scenario, and of each duration of a speed
//! series: each condition's verdict and worst value, next to whether the controller it was
//! evaluated for converged.

use super::common::{Runs, read_json};
use anyhow::{Result, bail};
use softilc_files::{CertificateSummary, ConditionSummary, Summary, Verdict};
use std::path::Path;

const INTRO: &str = "## The pre-flight certificate (`softilc check --certify`)\n\nThe paper's conditions on the learning model along the reference's inverse solution `q_d(t)`,\nevaluated before trial 0 for the scenario's own controller and each variant (each run's `summary.json`,\n`certificate` and `variant_certificates`; only eq. (27) depends on the law).\nEach entry: the verdict, then the worst value and when along the reference (s): `λ_min ∂q(Kq + G)`\nfor stability (Prop. 1, 2), `σ_min/σ_max` of `∂h M⁻¹ A P` for relative degree 2 (Assumption 1), the\nshare of samples where no tensions within the bounds give eq. (25)'s wrench for the feasible input\n(Assumption 2), `σ̄` for contraction (eq. 27). Tightest tendon: the tendon that comes closest to its\nbounds over the tensions that give eq. (25)'s wrench (or come nearest to it), its tension then, and\nwhen. The conditions are sufficient, not necessary; why each fails where the run converges anyway:\n`docs/learning.md`, \"The pre-flight certificate\".\n\n";

/// The table's condition columns, in the paper's order: the certificate's condition names
/// (`crates/experiment/src/certify.rs`'s `Named` constants; a name missing from a summary is an
/// error, so a rename there cannot empty a column here).
const COLUMNS: [&str; 6] = [
    "stability at rest",
    "stability along the reference",
    "relative degree 2",
    "feasible input",
    "contraction on the model",
    "contraction on the true plant",
];

/// The certificate section: one row per controller of every scenario (a speed series: of
/// every duration), why each condition that does not apply does not, and how the verdicts and
/// the runs compare.
pub(super) fn certificate_section(runs: &Runs, out: &Path) -> Result<String> {
    let mut reasons = Vec::new();
    let mut rows = Vec::new();
    for (name, summary) in &runs.summaries {
        let path = out.join(name).join("summary.json");
        rows.extend(scenario_rows(name, name, summary, &path, &mut reasons)?);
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
            let label = format!("{name}, t_f = {} s", point.duration);
            rows.extend(scenario_rows(&label, name, &summary, &path, &mut reasons)?);
        }
    }
    let mut table = format!(
        "{INTRO}| scenario | controller | converged | {} | tightest tendon |\n|---|---|---|{}---|\n",
        COLUMNS.join(" | "),
        "---|".repeat(COLUMNS.len())
    );
    for r in &rows {
        table.push_str(&r.text);
    }
    if !reasons.is_empty() {
        table.push_str("\nNot applicable:\n");
        for (i, why) in reasons.iter().enumerate() {
            table.push_str(&format!("- [{}] {why}.\n", i + 1));
        }
    }
    table.push_str(&format!("\n{}\n", comparison(&rows)));
    Ok(table)
}

/// How the certificate and the runs compare, counted over the rows whose run ended without an
/// error (a run stopped by one says nothing about convergence).
fn comparison(rows: &[Row]) -> String {
    let ran: Vec<&Row> = rows.iter().filter(|r| r.run != Outcome::Stopped).collect();
    let count = |keep: &dyn Fn(&Row) -> bool| ran.iter().filter(|r| keep(r)).count();
    let converged = |r: &Row| r.run == Outcome::Converged;
    let unknown = count(&|r| !r.fails && r.unknown);
    let mut text = format!(
        "Of {} runs, {} fail at least one condition and {} of those converged anyway; {} have every condition holding or not applicable and {} of those did not converge.",
        ran.len(),
        count(&|r| r.fails),
        count(&|r| r.fails && converged(r)),
        count(&|r| !r.fails && !r.unknown),
        count(&|r| !r.fails && !r.unknown && !converged(r)),
    );
    if unknown > 0 {
        text.push_str(&format!(
            " {unknown} could not evaluate a condition and fail none."
        ));
    }
    let stopped = rows.len() - ran.len();
    if stopped > 0 {
        text.push_str(&format!(
            " {stopped} stopped with an error or did not run (not counted)."
        ));
    }
    text
}

/// How the run of the certified controller ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Outcome {
    Converged,
    NotConverged,
    /// Stopped by an error, or not run at all.
    Stopped,
}

/// One table row and what the comparison needs of it.
struct Row {
    text: String,
    /// Some condition fails.
    fails: bool,
    /// Some condition could not be evaluated.
    unknown: bool,
    run: Outcome,
}

/// The rows of `summary` (read from `path`, of scenario `scenario`), labelled `label`: its
/// own controller's, then each variant's; the reasons of their not-applicable conditions are
/// numbered in `reasons`.
fn scenario_rows(
    label: &str,
    scenario: &str,
    summary: &Summary,
    path: &Path,
    reasons: &mut Vec<String>,
) -> Result<Vec<Row>> {
    let rerun = format!("run `cargo xtask experiment {scenario}` again");
    let Some(certificate) = &summary.certificate else {
        bail!(
            "{} has no certificate: it is from before the pre-flight certificate; {rerun}",
            path.display()
        );
    };
    let mut rows = vec![row(label, summary, certificate, path, reasons)?];
    for run in summary.runs.iter().skip(1) {
        let Some(variant) =
            (summary.variant_certificates.iter()).find(|c| c.controller == run.controller)
        else {
            bail!(
                "{} has no certificate of its variant {:?}; {rerun}",
                path.display(),
                run.controller
            );
        };
        rows.push(row(label, summary, variant, path, reasons)?);
    }
    Ok(rows)
}

/// The row of `certificate`, one of `summary`'s, labelled `label`.
fn row(
    label: &str,
    summary: &Summary,
    certificate: &CertificateSummary,
    path: &Path,
    reasons: &mut Vec<String>,
) -> Result<Row> {
    let run = summary
        .runs
        .iter()
        .find(|r| r.controller == certificate.controller);
    let (outcome, word) = match run {
        Some(r) if r.error.is_some() => (Outcome::Stopped, "stopped (error)"),
        Some(r) if r.converged => (Outcome::Converged, "yes"),
        Some(_) => (Outcome::NotConverged, "no"),
        None => (Outcome::Stopped, "not run"),
    };
    let mut text = format!("| {label} | {} | {word} |", certificate.controller);
    let mut feasible = Verdict::NotApplicable;
    for name in COLUMNS {
        let Some(condition) = certificate.conditions.iter().find(|c| c.name == name) else {
            bail!(
                "{}: the certificate has no condition {name:?}",
                path.display()
            );
        };
        if name == "feasible input" {
            feasible = condition.verdict;
        }
        text.push_str(&format!(" {} |", entry(condition, reasons)));
    }
    text.push_str(&format!(" {} |\n", tightest_tendon(certificate, feasible)));
    Ok(Row {
        text,
        fails: !certificate.failing().is_empty(),
        unknown: (certificate.conditions.iter()).any(|c| c.verdict == Verdict::Unknown),
        run: outcome,
    })
}

/// `holds (10.1)`, `**fails** (70 % beyond, 6.53 s)`, `n/a [2]` (the reason's number in
/// `reasons`: the detail up to its first colon).
fn entry(condition: &ConditionSummary, reasons: &mut Vec<String>) -> String {
    let word = match condition.verdict {
        Verdict::Holds => "holds",
        Verdict::Fails => "**fails**",
        Verdict::Unknown => "**unknown**",
        Verdict::NotApplicable => {
            let why = condition
                .detail
                .split(':')
                .next()
                .unwrap_or_default()
                .trim();
            let number = match reasons.iter().position(|r| r == why) {
                Some(i) => i + 1,
                None => {
                    reasons.push(why.to_owned());
                    reasons.len()
                }
            };
            return format!("n/a [{number}]");
        }
    };
    let Some(value) = condition.value else {
        return word.into();
    };
    let value = if condition.name == "feasible input" {
        share_text(value)
    } else {
        three_digits(value)
    };
    match condition.time {
        Some(t) => format!("{word} ({value}, {t:.2} s)"),
        None => format!("{word} ({value})"),
    }
}

/// A share of samples beyond the tendons: `70 % beyond`; `< 1 % beyond` for a few samples
/// and `> 99 % beyond` for all but a few, which a whole percent would show as none or all.
fn share_text(share: f64) -> String {
    let percent = 100.0 * share;
    let whole = format!("{percent:.0}");
    if percent > 0.0 && whole == "0" {
        "< 1 % beyond".into()
    } else if percent < 100.0 && whole == "100" {
        "> 99 % beyond".into()
    } else {
        format!("{whole} % beyond")
    }
}

/// `#2 at a bound (0 N), 3.78 s` or `#1 1.50 N from a bound (4.00 N), 0.25 s`: the tendon
/// nearest its bounds; `—` for direct actuation, `not evaluated` where Assumption 2 was not.
fn tightest_tendon(certificate: &CertificateSummary, feasible: Verdict) -> String {
    let nearest = (certificate.tendons.iter()).min_by(|a, b| a.margin.total_cmp(&b.margin));
    match nearest {
        None if feasible == Verdict::Unknown => "not evaluated".into(),
        None => "—".into(),
        Some(t) if t.margin <= 0.0 => format!(
            "#{} at a bound ({} N), {:.2} s",
            t.tendon,
            three_digits(t.tension),
            t.time
        ),
        Some(t) => format!(
            "#{} {} N from a bound ({} N), {:.2} s",
            t.tendon,
            three_digits(t.margin),
            three_digits(t.tension),
            t.time
        ),
    }
}

/// Three significant digits, `1e-3 ≤ |x| < 1e4` in plain decimals (`10.1`, `0.00157`), others
/// in exponent form (`2.54e-6`): a table column, not a result to re-read.
fn three_digits(x: f64) -> String {
    if !x.is_finite() {
        return format!("{x}");
    }
    // Rounded first, so that 9.996 is 10.0 (not 10.00).
    let rounded: f64 = format!("{x:.2e}").parse().unwrap_or(x);
    let a = rounded.abs();
    if a == 0.0 {
        "0".into()
    } else if (1e-3..1e4).contains(&a) {
        let decimals = (2 - a.log10().floor() as i32).max(0) as usize;
        format!("{rounded:.decimals$}")
    } else {
        format!("{rounded:.2e}")
    }
}
