//! The paper's claims, each checked against the twin's runs: one row of the claims table each.

use super::common::{Runs, fmt4};
use anyhow::{Result, bail};
use softilc_files::{RunSummary, SpeedPoint};
use std::path::Path;

/// What the paper claims, in its words and numbers (Sec. V-D); the table's first column.
struct PaperClaims {
    /// The section the claims are from.
    section: &'static str,
    converges: &'static str,
    model_guess_lowers: &'static str,
    beats_pd: &'static str,
    more_at_speed: &'static str,
    /// `{hits}`: the hit iterations, as the Disturbance scenario file has them.
    hits_recovered: &'static str,
    load_learned: &'static str,
    underactuated: &'static str,
    high_gain: &'static str,
}

/// The paper's claims (Sec. V-D): the one place they are written.
const PAPER_CLAIMS: PaperClaims = PaperClaims {
    section: "Sec. V-D",
    converges: "the controller converges on every case",
    model_guess_lowers: "a model-based u₀ lowers the first RMS",
    beats_pd: "ILC beats PD",
    more_at_speed: "… more so at higher speed",
    hits_recovered: "the hits at j = {hits} show, and are recovered",
    load_learned: "the 200 g load is learned",
    underactuated: "the underactuated 2PCC and Poly are tracked",
    high_gain: "higher gains converge faster (2PCC, Table I)",
};

/// The scenarios with a PD baseline the "ILC beats PD" row compares on.
const PD_SCENARIOS: [&str; 3] = ["initial-guess-pd", "sim-2pcc", "sim-poly"];

/// The iterations the Disturbance scenario hits the tip in, sorted, from its `plant.hits`.
pub(super) fn disturbance_hits(file: &Path) -> Result<Vec<usize>> {
    let spec = softilc_files::read_scenario_spec(file)?;
    let mut hits: Vec<usize> = spec
        .plant
        .hits
        .iter()
        .flat_map(|h| h.iterations.iter().copied())
        .collect();
    hits.sort_unstable();
    hits.dedup();
    if hits.is_empty() {
        bail!("{} has no plant.hits to check", file.display());
    }
    Ok(hits)
}

/// The claims table: one row per claim in [`PAPER_CLAIMS`].
pub(super) fn claims_table(runs: &Runs, points: &[SpeedPoint], hits: &[usize]) -> String {
    let mut table = format!(
        "| claim ({}) | reproduced on the twin | numbers |\n|---|---|---|\n",
        PAPER_CLAIMS.section
    );
    let rows = [
        converges_row(runs),
        model_guess_row(runs),
        beats_pd_row(runs),
        speed_row(points),
        hits_row(runs, hits),
        load_row(runs),
        underactuated_row(runs),
        high_gain_row(runs),
    ];
    for (claim, verdict, numbers) in rows {
        table.push_str(&format!("| {claim} | {verdict} | {numbers} |\n"));
    }
    table
}

/// A claims table row: the claim, whether the twin reproduces it, the numbers.
type Row = (String, &'static str, String);

fn rms_first(run: Option<&RunSummary>) -> Option<f64> {
    run.and_then(|r| r.per_iteration.first().map(|i| i.rms))
}

fn rms_last(run: Option<&RunSummary>) -> Option<f64> {
    run.and_then(|r| r.per_iteration.last().map(|i| i.rms))
}

fn yes_or(yes: bool, otherwise: &'static str) -> &'static str {
    if yes { "yes" } else { otherwise }
}

fn converges_row(runs: &Runs) -> Row {
    let open: Vec<&str> = runs
        .summaries
        .keys()
        .filter(|n| !runs.run(n, "ilc").is_some_and(|r| r.converged))
        .map(String::as_str)
        .collect();
    let total = runs.summaries.len();
    let which = match open.len() {
        0 => String::new(),
        1 => format!(" ({} does not)", open.join(", ")),
        _ => format!(" ({} do not)", open.join(", ")),
    };
    (
        PAPER_CLAIMS.converges.to_owned(),
        yes_or(open.is_empty(), "no"),
        format!(
            "default ILC meets its tolerance on {} of {total} scenarios{which}",
            total - open.len()
        ),
    )
}

fn model_guess_row(runs: &Runs) -> Row {
    let (mb, zero) = (
        rms_first(runs.run("initial-guess-model", "ilc")),
        rms_first(runs.run("initial-guess-zero", "ilc")),
    );
    let (mb2, zero2) = (
        rms_first(runs.run("sim-2pcc", "model-based")),
        rms_first(runs.run("sim-2pcc", "ilc")),
    );
    let lower = |a: Option<f64>, b: Option<f64>| a.zip(b).is_some_and(|(a, b)| a < b);
    (
        PAPER_CLAIMS.model_guess_lowers.to_owned(),
        yes_or(lower(mb, zero) && lower(mb2, zero2), "no"),
        format!(
            "Initial Guess {} (eq. 25) vs {} (u₀ = 0); 2PCC {} vs {}",
            fmt4(mb),
            fmt4(zero),
            fmt4(mb2),
            fmt4(zero2)
        ),
    )
}

fn beats_pd_row(runs: &Runs) -> Row {
    let pairs: Vec<(&str, Option<f64>, Option<f64>)> = PD_SCENARIOS
        .iter()
        .map(|&n| (n, rms_last(runs.run(n, "ilc")), runs.pd(n)))
        .collect();
    let better = pairs
        .iter()
        .all(|(_, ilc, pd)| ilc.zip(*pd).is_some_and(|(a, b)| a < b));
    let numbers: Vec<String> = pairs
        .iter()
        .map(|(n, ilc, pd)| format!("{n}: ILC {} vs PD {}", fmt4(*ilc), fmt4(*pd)))
        .collect();
    (
        PAPER_CLAIMS.beats_pd.to_owned(),
        yes_or(better, "partly"),
        numbers.join("; "),
    )
}

/// Fastest first: "more so" means the gap PD − ILC (and the ratio) grows as the duration
/// shrinks; three durations at least make a trend.
fn speed_row(points: &[SpeedPoint]) -> Row {
    let claim = PAPER_CLAIMS.more_at_speed.to_owned();
    // (duration, PD − ILC, PD / ILC) where both were measured.
    let compared: Vec<(f64, f64, f64)> = points
        .iter()
        .filter_map(|p| {
            let (i, pd) = p.rms_final.zip(p.pd_rms)?;
            Some((p.duration, pd - i, pd / i))
        })
        .collect();
    let (Some(fast), Some(slow)) = (compared.first(), compared.last()) else {
        return not_measured(claim);
    };
    if compared.len() < 3 {
        return not_measured(claim);
    }
    let grows =
        |pick: fn(&(f64, f64, f64)) -> f64| compared.windows(2).all(|w| pick(&w[0]) > pick(&w[1]));
    let verdict = match (grows(|c| c.1), grows(|c| c.2)) {
        (true, true) => "yes",
        (true, false) | (false, true) => "partly",
        (false, false) => "no",
    };
    let numbers = format!(
        "speed series ({} durations): PD − ILC {:.4} at {} s vs {:.4} at {} s; PD / ILC {:.1}× vs {:.1}×",
        compared.len(),
        fast.1,
        fast.0,
        slow.1,
        slow.0,
        fast.2,
        slow.2,
    );
    (claim, verdict, numbers)
}

/// The shipped law's high gains (`sim-2pcc-high-gain`) against its default ones (`sim-2pcc`):
/// both must converge, the high gains in fewer trials (docs/learning.md, "High gains").
fn high_gain_row(runs: &Runs) -> Row {
    let trials = |name: &str| {
        runs.run(name, "ilc")
            .filter(|r| r.converged)
            .map(|r| r.iterations)
    };
    let (high, default) = (trials("sim-2pcc-high-gain"), trials("sim-2pcc"));
    let show =
        |n: Option<usize>| n.map_or_else(|| "not converged".to_owned(), |n| format!("{n} trials"));
    (
        PAPER_CLAIMS.high_gain.to_owned(),
        yes_or(high.zip(default).is_some_and(|(h, d)| h < d), "no"),
        format!(
            "default law, high gains {} vs default gains {} (eq. 34's own high gains do not converge)",
            show(high),
            show(default)
        ),
    )
}

fn not_measured(claim: String) -> Row {
    (
        claim,
        "not measured",
        "`speed-series` has fewer than three durations with both ILC and PD figures".to_owned(),
    )
}

/// `2`, `2 and 4`, `1, 2 and 4`.
fn spoken_list(items: &[usize]) -> String {
    let words: Vec<String> = items.iter().map(usize::to_string).collect();
    match words.split_last() {
        Some((last, rest)) if !rest.is_empty() => format!("{} and {last}", rest.join(", ")),
        _ => words.concat(),
    }
}

/// The hits show (each hit iteration's RMS rises above the one before) and the learning
/// recovers (it converges after them).
fn hits_row(runs: &Runs, hits: &[usize]) -> Row {
    let claim = PAPER_CLAIMS
        .hits_recovered
        .replace("{hits}", &spoken_list(hits));
    let run = runs.run("disturbance", "ilc");
    // A hit shows when its trial is worse than the best the learning had reached before it
    // (the trial after a hit carries the correction the hit taught, which the next hit's push
    // partly cancels); recovered means the run still meets its tolerance.
    let shown = |rms: &[f64]| {
        hits.iter().all(|&j| {
            j >= 1
                && j < rms.len()
                && rms[j] > rms[..j].iter().copied().fold(f64::INFINITY, f64::min)
        })
    };
    let verdict = yes_or(run.is_some_and(|r| r.converged && shown(&r.rms())), "no");
    let numbers = run.map_or_else(String::new, |r| {
        let rms = r.rms();
        let (from, to) = (hits[0].saturating_sub(1), hits[hits.len() - 1] + 1);
        let each: Vec<String> = (from..=to)
            .map(|j| {
                let mark = if hits.contains(&j) { " (hit)" } else { "" };
                format!("{j}: {}{mark}", fmt4(rms.get(j).copied()))
            })
            .collect();
        format!(
            "RMS j = {}; final {} after {} iterations",
            each.join(", "),
            fmt4(rms.last().copied()),
            rms.len()
        )
    });
    (claim, verdict, numbers)
}

fn load_row(runs: &Runs) -> Row {
    let (load, free) = (runs.run("track-load", "ilc"), runs.run("track", "ilc"));
    (
        PAPER_CLAIMS.load_learned.to_owned(),
        yes_or(load.is_some_and(|r| r.converged), "no"),
        format!(
            "Track with load {} → {} ({} its) vs without {}",
            fmt4(rms_first(load)),
            fmt4(rms_last(load)),
            load.map_or(0, |r| r.per_iteration.len()),
            fmt4(rms_last(free))
        ),
    )
}

fn underactuated_row(runs: &Runs) -> Row {
    let (two, poly) = (runs.run("sim-2pcc", "ilc"), runs.run("sim-poly", "ilc"));
    (
        PAPER_CLAIMS.underactuated.to_owned(),
        yes_or(
            two.zip(poly)
                .is_some_and(|(a, b)| a.converged && b.converged),
            "partly",
        ),
        format!(
            "2PCC {} → {}; Poly {} → {}",
            fmt4(rms_first(two)),
            fmt4(rms_last(two)),
            fmt4(rms_first(poly)),
            fmt4(rms_last(poly))
        ),
    )
}
