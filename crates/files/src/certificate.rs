//! The pre-flight certificate: the paper's conditions evaluated on the learning model along
//! the reference before any trial, each with a verdict (`summary.json`'s `certificate`,
//! `softilc check --certify`).

use serde::{Deserialize, Serialize};

/// What a condition came to.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Verdict {
    /// It holds everywhere it was evaluated.
    Holds,
    /// It fails somewhere (`time` says where). The conditions are sufficient, not necessary:
    /// a run may converge anyway.
    Fails,
    /// It does not apply to this scenario (`detail` says why).
    NotApplicable,
    /// It could not be evaluated (`detail` says what failed): not a pass, so `--strict`
    /// refuses it.
    Unknown,
}

impl Verdict {
    /// `holds`, `FAILS`, `n/a`.
    pub fn word(self) -> &'static str {
        match self {
            Verdict::Holds => "holds",
            Verdict::Fails => "FAILS",
            Verdict::NotApplicable => "n/a",
            Verdict::Unknown => "UNKNOWN",
        }
    }
}

/// One condition of the certificate.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ConditionSummary {
    /// What it is, e.g. `stability at rest`.
    pub name: String,
    /// Where the paper states it, e.g. `Prop. 1, eq. (6)`.
    pub source: String,
    /// The quantity measured, e.g. `λ_min ∂q(Kq + G)`.
    pub measure: String,
    /// Holds, fails, or does not apply.
    pub verdict: Verdict,
    /// The worst value of the measure (its unit in `measure`), where one was evaluated.
    pub value: Option<f64>,
    /// When along the reference the worst value is (s).
    pub time: Option<f64>,
    /// One sentence: what was found, or why it does not apply.
    pub detail: String,
}

/// A tendon's margin to its tension bounds over eq. (25)'s input (Assumption 2).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TendonMargin {
    /// Tendon (actuator input) index.
    pub tendon: usize,
    /// The smallest distance to a bound (N) of the tensions that give eq. (25)'s wrench, or
    /// come nearest to it within the bounds: ≥ 0, and 0 where the tendon sits at a bound.
    pub margin: f64,
    /// When (s).
    pub time: f64,
    /// Its tension then (N).
    pub tension: f64,
}

/// The certificate of one of a scenario's controllers (its own, or a variant).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CertificateSummary {
    /// The controller it was evaluated for (`ilc`: the scenario's own).
    pub controller: String,
    /// Every condition, in the paper's order.
    pub conditions: Vec<ConditionSummary>,
    /// Assumption 2 per tendon (empty for direct actuation).
    pub tendons: Vec<TendonMargin>,
}

impl CertificateSummary {
    /// The conditions that fail.
    pub fn failing(&self) -> Vec<&ConditionSummary> {
        (self.conditions.iter())
            .filter(|c| c.verdict == Verdict::Fails)
            .collect()
    }

    /// What `--strict` refuses: the conditions that fail or could not be evaluated.
    pub fn refused(&self) -> Vec<&ConditionSummary> {
        (self.conditions.iter())
            .filter(|c| matches!(c.verdict, Verdict::Fails | Verdict::Unknown))
            .collect()
    }

    /// In one line: `certificate: stability at rest holds, …, contraction on the model FAILS
    /// (1.31 at 2.40 s)`.
    pub fn line(&self) -> String {
        let parts: Vec<String> = (self.conditions.iter())
            .map(|c| match (c.verdict, c.value, c.time) {
                (Verdict::Fails, Some(v), Some(t)) => {
                    format!(
                        "{} FAILS ({}, worst at {t:.2} s)",
                        c.name,
                        crate::short_number(v)
                    )
                }
                (Verdict::Fails, Some(v), None) => {
                    format!("{} FAILS ({})", c.name, crate::short_number(v))
                }
                (verdict, _, _) => format!("{} {}", c.name, verdict.word()),
            })
            .collect();
        format!("certificate: {}", parts.join(", "))
    }

    /// A line per condition: verdict, name, source, worst value and when, and why.
    pub fn text(&self) -> String {
        let mut text = String::new();
        for c in &self.conditions {
            let at = match (c.value, c.time) {
                (Some(v), Some(t)) => {
                    format!(" {} = {} at {t:.2} s;", c.measure, crate::short_number(v))
                }
                (Some(v), None) => format!(" {} = {};", c.measure, crate::short_number(v)),
                _ => String::new(),
            };
            text.push_str(&format!(
                "  {:<5} {} ({}):{at} {}\n",
                c.verdict.word(),
                c.name,
                c.source,
                c.detail
            ));
        }
        text
    }
}
