//! The pre-flight certificate: every shipped scenario certifies, as docs/results.md says; four
//! constructed scenarios each fail the condition they were built to fail (and the weak arm
//! does collapse); a true plant heavier or lighter than the model gives eq. (27)'s
//! `σ̄ = |1 − ζ/s|`; the certificate is in a run's summary, said before trial 0, and
//! `--strict` refuses.

use softilc::{CertificateSummary, Verdict, certify, load_scenario};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn temp_dir(tag: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("softilc-cert-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("temp dir");
    dir
}

/// `softilc ARGS…`, run to its end.
fn softilc(args: &[&std::ffi::OsStr]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_softilc"))
        .args(args)
        .output()
        .expect("runs")
}

fn certificate_of(path: &Path) -> CertificateSummary {
    let scenario = load_scenario(path).unwrap_or_else(|e| panic!("{e}"));
    let plan = scenario.plan(softilc::Target::Twin).expect("plan");
    certify(&scenario, &plan)
}

fn named<'a>(c: &'a CertificateSummary, name: &str) -> &'a softilc::ConditionSummary {
    c.conditions
        .iter()
        .find(|c| c.name == name)
        .unwrap_or_else(|| panic!("no condition {name}"))
}

fn verdict(c: &CertificateSummary, name: &str) -> Verdict {
    named(c, name).verdict
}

/// The conditions in `except` fail; every other one holds or does not apply (none unknown).
fn only_fails(c: &CertificateSummary, except: &[&str]) {
    for condition in &c.conditions {
        let expected = except.contains(&condition.name.as_str());
        assert_ne!(condition.verdict, Verdict::Unknown, "{}", c.text());
        assert_eq!(
            condition.verdict == Verdict::Fails,
            expected,
            "{}: {:?} ({})\n{}",
            condition.name,
            condition.verdict,
            condition.detail,
            c.text()
        );
    }
}

/// The row labelled `label` of `controller` in docs/results.md's certificate table, each cell
/// by its column's header.
fn results_md_row(results: &str, label: &str, controller: &str) -> BTreeMap<String, String> {
    let section = (results.split("## The pre-flight certificate").nth(1))
        .and_then(|rest| rest.split("\n## ").next())
        .expect("docs/results.md has a certificate section");
    let cells = |line: &str| -> Vec<String> {
        (line.trim().trim_matches('|').split('|'))
            .map(|c| c.trim().to_owned())
            .collect()
    };
    let header = (section.lines())
        .find(|l| l.starts_with("| scenario |"))
        .expect("the certificate table's header");
    let row = (section.lines())
        .find(|l| l.starts_with(&format!("| {label} | {controller} | ")))
        .unwrap_or_else(|| {
            panic!("docs/results.md has no certificate row for {label}, {controller}")
        });
    let (header, row_cells) = (cells(header), cells(row));
    assert_eq!(header.len(), row_cells.len(), "{label}: {row}");
    header.into_iter().zip(row_cells).collect()
}

/// The number of rows of docs/results.md's certificate table.
fn results_md_table_rows(results: &str) -> usize {
    (results.split("## The pre-flight certificate").nth(1))
        .and_then(|rest| rest.split("\n## ").next())
        .map_or(0, |section| {
            (section.lines())
                .filter(|l| l.starts_with("| ") && !l.starts_with("| scenario |"))
                .count()
        })
}

/// docs/results.md's row `label` of `c`'s controller shows certificate `c`: each condition's
/// verdict, and its worst value and time to the table's digits.
fn assert_results_md_shows(results: &str, label: &str, c: &CertificateSummary) {
    let row = results_md_row(results, label, &c.controller);
    let stale =
        "docs/results.md is stale; regenerate it (docs/learning.md, \"Results on the twin\")";
    for k in &c.conditions {
        let cell = (row.get(&k.name)).unwrap_or_else(|| panic!("no column {:?}", k.name));
        let word = (cell.split([' ', '(']).next())
            .unwrap_or_default()
            .replace("**", "");
        assert_eq!(
            word,
            k.verdict.word().to_lowercase(),
            "{label}, {}: {cell}; {stale}",
            k.name
        );
        let Some(value) = k.value.filter(|_| k.verdict != Verdict::NotApplicable) else {
            continue;
        };
        let Some((_, inside)) = cell.split_once(" (") else {
            panic!(
                "{label}, {}: {cell} shows no value, the certificate has {value}; {stale}",
                k.name
            );
        };
        let mut parts = inside.trim_end_matches(')').split(", ");
        let shown = parts.next().unwrap_or_default();
        let close = match shown.strip_suffix(" % beyond") {
            Some("< 1") => value > 0.0 && value < 0.005,
            Some("> 99") => (0.995..1.0).contains(&value),
            Some(percent) => percent
                .parse::<f64>()
                .is_ok_and(|p| (p - 100.0 * value).abs() <= 0.5),
            // Three significant digits.
            None => shown
                .parse::<f64>()
                .is_ok_and(|v| (v - value).abs() <= 0.01 * value.abs()),
        };
        assert!(
            close,
            "{label}, {}: {cell} against {value}; {stale}",
            k.name
        );
        // When, only where it fails: a minimum on a plateau (the arm at rest at both ends)
        // may sit at either end by a last bit.
        if let (Verdict::Fails, Some(time), Some(at)) = (k.verdict, k.time, parts.next()) {
            let at: f64 = at.trim_end_matches(" s").parse().expect("a time");
            assert!(
                (at - time).abs() <= 0.006,
                "{label}, {}: {cell} against {time} s; {stale}",
                k.name
            );
        }
    }
}

/// Every shipped scenario certifies: Prop. 1 and Assumption 1 hold on all of them, nothing is
/// unknown, and Assumption 2 fails exactly on the tendon-driven ones; docs/results.md's table
/// (generated from the runs) shows the same, a speed series at each of its durations.
#[test]
fn every_shipped_scenario_certifies_as_docs_results_md_tables_it() {
    let results = std::fs::read_to_string(repo().join("docs/results.md")).expect("results.md");
    let mut files = softilc::ron_files(&repo().join("scenarios")).expect("scenarios");
    files.sort();
    let mut rows = 0;
    for file in files {
        let c = certificate_of(&file);
        assert_eq!(c.conditions.len(), 6, "{}", file.display());
        println!("{}: {}", file.display(), c.line());
        let name = file.file_stem().unwrap_or_default().to_string_lossy();
        let scenario = load_scenario(&file).unwrap_or_else(|e| panic!("{e}"));
        if scenario.spec.speed_series.is_empty() {
            assert_results_md_shows(&results, &name, &c);
            rows += 1;
            let plan = scenario.plan(softilc::Target::Twin).expect("plan");
            for variant in softilc::certify_variants(&scenario, &plan) {
                assert_results_md_shows(&results, &name, &variant);
                rows += 1;
                // Eq. (34) over-reaches on every shipped arm (and its runs do not converge).
                if variant.controller.starts_with("paper") {
                    assert_eq!(
                        verdict(&variant, "contraction on the model"),
                        Verdict::Fails,
                        "{name}, {}: {}",
                        variant.controller,
                        variant.text()
                    );
                }
            }
        }
        for &duration in &scenario.spec.speed_series {
            let retimed = scenario.with_duration(duration).expect("retimed");
            let plan = retimed.plan(softilc::Target::Twin).expect("plan");
            let label = format!("{name}, t_f = {duration} s");
            assert_results_md_shows(&results, &label, &certify(&retimed, &plan));
            rows += 1;
            for variant in softilc::certify_variants(&retimed, &plan) {
                assert_results_md_shows(&results, &label, &variant);
                rows += 1;
            }
        }
        // Prop. 1 holds on every shipped arm: they hang, or are stiff enough upright.
        for name in [
            "stability at rest",
            "stability along the reference",
            "relative degree 2",
        ] {
            assert_eq!(verdict(&c, name), Verdict::Holds, "{}", c.text());
        }
        assert!(
            c.conditions.iter().all(|k| k.verdict != Verdict::Unknown),
            "{}",
            c.text()
        );
        // Tendons that only pull cannot give the δL each bend compresses: every tendon
        // scenario's reference is partly out of reach; direct actuation has no bounds.
        let expected = match c.tendons.is_empty() {
            true => Verdict::NotApplicable,
            false => Verdict::Fails,
        };
        assert_eq!(verdict(&c, "feasible input"), expected, "{}", c.text());
        // The shipped default laws have no acceleration term, or are trial-domain laws.
        assert_eq!(
            verdict(&c, "contraction on the model"),
            Verdict::NotApplicable
        );
    }
    // No row beyond those: a removed scenario or controller leaves none behind.
    assert_eq!(
        results_md_table_rows(&results),
        rows,
        "docs/results.md's certificate table has rows no shipped controller makes; regenerate it"
    );
}

/// A one-segment ΔPCC arm, tendon-driven, `gravity_z` along its base z (−9.81: upright).
fn arm(dir: &Path, name: &str, kappa: f64, payload: f64, gravity_z: f64, actuation: &str) {
    arm_damped(dir, name, (kappa, 5.0), payload, gravity_z, actuation);
}

/// The same with its bending stiffness and damping `(κ, d)`.
fn arm_damped(
    dir: &Path,
    name: &str,
    (kappa, d): (f64, f64),
    payload: f64,
    gravity_z: f64,
    actuation: &str,
) {
    let payloads = if payload > 0.0 {
        format!("payloads: [(mass: {payload})],")
    } else {
        String::new()
    };
    std::fs::write(
        dir.join(format!("{name}.ron")),
        format!(
            r#"Robot(
    name: "{name}",
    gravity: (0.0, 0.0, {gravity_z}),
    segments: [(parametrization: DeltaPcc(d_delta: 1.0), length: 0.098, mass: 1.0,
                inertia: (3e-4, 3e-4, 0.0), kappa: {kappa}, kappa_dl: 10000.0, d: {d}, d_dl: 100.0)],
    {payloads}
    actuation: {actuation},
    output: Identity,
)"#
        ),
    )
    .expect("robot");
}

const TENDONS: &str = "TipTendons(radius: 0.05, angles_deg: [0.0, 90.0, 180.0, 270.0])";

/// A gentle motion within the tendons' reach (Track's, on the shipped limits, is not: its δL
/// needs less compression than its bends take).
const TRACK: &str =
    "MinimumJerk(from: [0.0, 0.0, -0.002], to: [0.05, 0.02, -0.003], duration: 5.0)";

/// A scenario on `robot` tracking Track's motion; `controller` its controller's fields.
fn scenario(dir: &Path, name: &str, robot: &str, controller: &str, plant: &str) -> PathBuf {
    scenario_with(dir, name, robot, controller, plant, TRACK)
}

fn scenario_with(
    dir: &Path,
    name: &str,
    robot: &str,
    controller: &str,
    plant: &str,
    reference: &str,
) -> PathBuf {
    let path = dir.join(format!("{name}-scenario.ron"));
    std::fs::write(
        &path,
        format!(
            r#"Scenario(
    name: "{name}",
    robot: "{robot}.ron",
    plant: ({plant}),
    reference: {reference},
    controller: ({controller}),
    stop: (tolerance: 0.005, max_iterations: 3),
)"#
        ),
    )
    .expect("scenario");
    path
}

#[test]
fn a_soft_arm_too_weak_for_its_payload_fails_proposition_1_and_collapses() {
    let dir = temp_dir("weak");
    // Lightly damped (d = 0.5), so that the fall shows within seconds.
    arm_damped(&dir, "weak", (0.2, 0.5), 1.0, -9.81, TENDONS);
    arm_damped(&dir, "stiff", (10.0, 0.5), 1.0, -9.81, TENDONS);
    let weak = certificate_of(&scenario(&dir, "weak", "weak", "initial_guess: Zero", ""));
    only_fails(
        &weak,
        &["stability at rest", "stability along the reference"],
    );
    let stiff = certificate_of(&scenario(&dir, "stiff", "stiff", "initial_guess: Zero", ""));
    assert_eq!(
        verdict(&stiff, "stability at rest"),
        Verdict::Holds,
        "{}",
        stiff.text()
    );
    // The simulated arms upright and straight with no learned input (the pre-tension
    // only), nudged by 0.01 rad: the weak one falls, the stiff one stays up.
    let fall = |name: &str| {
        let s = load_scenario(&scenario_with(
            &dir,
            &format!("{name}-nudged"),
            name,
            "initial_guess: Zero",
            "initial_error: [0.01, 0.0, 0.0]",
            "Constant(from: [0.0, 0.0, 0.0], value: [0.0, 0.0, 0.0], duration: 10.0)",
        ))
        .expect("scenario");
        let plan = s.plan(softilc::Target::Twin).expect("plan");
        let zero = vec![nalgebra::DVector::zeros(plan.model.controls()); plan.reference.len()];
        match plan.twin.run_trial(0, &zero, None) {
            Ok(trial) => trial.q.iter().map(|q| q[0].abs()).fold(0.0, f64::max),
            Err(_) => f64::INFINITY,
        }
    };
    let (weak_bend, stiff_bend) = (fall("weak"), fall("stiff"));
    // The nudge grows tenfold within the 10 s in the weak arm (|λ_min| ≈ 0.2 N·m/rad against
    // d = 0.5: a time constant of about 2.5 s), and dies out in the stiff one.
    assert!(weak_bend > 0.1, "the weak arm falls: max |Δx| {weak_bend}");
    assert!(
        stiff_bend < 0.02,
        "the stiff arm stays up: max |Δx| {stiff_bend}"
    );
}

#[test]
fn an_output_the_actuation_cannot_reach_fails_assumption_1() {
    let dir = temp_dir("rank");
    // Direct actuation on Δx and Δy only: nothing drives δL.
    arm(
        &dir,
        "no-dl",
        10.0,
        0.0,
        9.81,
        "Direct(matrix: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 0.0]])",
    );
    let c = certificate_of(&scenario(&dir, "no-dl", "no-dl", "initial_guess: Zero", ""));
    only_fails(&c, &["relative degree 2"]);
}

#[test]
fn a_reference_beyond_the_tension_limits_fails_assumption_2() {
    let dir = temp_dir("limits");
    arm(&dir, "rig", 10.0, 0.0, 9.81, TENDONS);
    let c = certificate_of(&scenario(
        &dir,
        "weak-tendons",
        "rig",
        "initial_guess: Zero, tension_limits: (0.1, 8.0)",
        "",
    ));
    only_fails(&c, &["feasible input"]);
    // The nearest tensions hold some tendon at its bound.
    assert!(
        c.tendons.iter().any(|t| t.margin.abs() < 1e-9),
        "{:?}",
        c.tendons
    );
    // With the shipped limits the same reference is within reach.
    let shipped = certificate_of(&scenario(&dir, "rig", "rig", "initial_guess: Zero", ""));
    assert_eq!(
        verdict(&shipped, "feasible input"),
        Verdict::Holds,
        "{}",
        shipped.text()
    );
}

#[test]
fn the_papers_eq_34_gain_fails_eq_27() {
    let dir = temp_dir("paper");
    arm(&dir, "rig", 10.0, 0.0, 9.81, TENDONS);
    let c = certificate_of(&scenario(
        &dir,
        "paper",
        "rig",
        "gain: Paper(zeta: 0.5), kp: 25.0, kv: 1.0, acceleration_weight: 1.0, initial_guess: Zero",
        "",
    ));
    only_fails(&c, &["contraction on the model"]);
    let sigma = named(&c, "contraction on the model").value.expect("σ̄");
    assert!(sigma > 1.0, "{sigma}");
    // ModelInverse with ζ = 0.5 is eq. (27) by construction: σ̄ = 1 − ζ.
    let inverse = certificate_of(&scenario(
        &dir,
        "inverse",
        "rig",
        "gain: ModelInverse(zeta: 0.5), acceleration_weight: 1.0, initial_guess: Zero",
        "",
    ));
    let s = named(&inverse, "contraction on the model")
        .value
        .expect("σ̄");
    assert!((s - 0.5).abs() < 1e-9, "{s}");
    assert_eq!(
        verdict(&inverse, "contraction on the model"),
        Verdict::Holds
    );
}

/// Eq. (27) on a true plant heavier or lighter than the model: `ModelInverse` inverts the
/// model's gain, and a plant with every mass ×s has `M` ×s (the same `A`, `∂h`), so its gain
/// is the model's / s and `σ̄ = |1 − ζ / s|` at every sample. A law with `w = 0` has no eq.
/// (27) on any plant.
#[test]
fn eq_27_on_a_true_plant_that_is_not_the_model() {
    let dir = temp_dir("plant");
    arm(&dir, "rig", 10.0, 0.0, 9.81, TENDONS);
    let inverse = "gain: ModelInverse(zeta: 0.5), acceleration_weight: 1.0, initial_guess: Zero";
    for (name, mass, sigma, expected) in [
        ("heavier", 2.0, 0.75, Verdict::Holds),
        ("lighter", 0.2, 1.5, Verdict::Fails),
    ] {
        let plant = format!("scale: (mass: {mass})");
        let c = certificate_of(&scenario(&dir, name, "rig", inverse, &plant));
        let on_plant = named(&c, "contraction on the true plant");
        let value = on_plant.value.expect("σ̄ on the plant");
        assert!(
            (value - sigma).abs() < 1e-9,
            "{name}: {value}\n{}",
            c.text()
        );
        assert_eq!(on_plant.verdict, expected, "{name}\n{}", c.text());
        // The model is the model: its σ̄ is 1 − ζ whatever the plant.
        let on_model = named(&c, "contraction on the model").value.expect("σ̄");
        assert!((on_model - 0.5).abs() < 1e-9, "{on_model}");
    }
    let no_acceleration_term = certificate_of(&scenario(
        &dir,
        "default",
        "rig",
        "initial_guess: Zero",
        "scale: (mass: 0.2)",
    ));
    let on_plant = named(&no_acceleration_term, "contraction on the true plant");
    assert_eq!(on_plant.verdict, Verdict::NotApplicable);
    assert!(on_plant.detail.contains("w = 0"), "{}", on_plant.detail);
}

#[test]
fn a_run_says_its_certificate_and_strict_refuses_a_failing_one() {
    let dir = temp_dir("run");
    arm(&dir, "rig", 10.0, 0.0, 9.81, TENDONS);
    let file = scenario(
        &dir,
        "weak-tendons",
        "rig",
        "initial_guess: Zero, tension_limits: (0.1, 8.0)",
        "",
    );
    let out = dir.join("out");
    let run = softilc(&[
        "run".as_ref(),
        file.as_os_str(),
        "--out".as_ref(),
        out.as_os_str(),
    ]);
    let stderr = String::from_utf8_lossy(&run.stderr);
    let line = stderr
        .lines()
        .position(|l| l.contains("certificate:"))
        .expect("a certificate line");
    let first_trial = stderr
        .lines()
        .position(|l| l.contains("j =  0"))
        .expect("trial 0");
    assert!(line < first_trial, "{stderr}");
    assert!(stderr.contains("feasible input FAILS"), "{stderr}");
    let summary: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("summary.json")).expect("summary"))
            .expect("json");
    let conditions = summary["certificate"]["conditions"]
        .as_array()
        .expect("conditions");
    let feasible = conditions
        .iter()
        .find(|c| c["name"] == "feasible input")
        .expect("A2");
    assert_eq!(feasible["verdict"], "fails");
    let page = std::fs::read_to_string(out.join("index.html")).expect("page");
    assert!(
        page.contains("id=\"certificate\"") && page.contains("<td>feasible input</td>"),
        "the page's certificate table"
    );
    // --strict: refused before any trial, the reason on stderr.
    let strict = softilc(&[
        "run".as_ref(),
        file.as_os_str(),
        "--out".as_ref(),
        dir.join("strict").as_os_str(),
        "--strict".as_ref(),
    ]);
    assert_eq!(strict.status.code(), Some(1));
    let text = String::from_utf8_lossy(&strict.stderr);
    assert!(
        text.contains("--strict") && text.contains("feasible input"),
        "{text}"
    );
    assert!(!dir.join("strict/summary.json").exists(), "no trial ran");
    // A speed series is refused whole, before any trial at any duration.
    let text = std::fs::read_to_string(&file).expect("scenario");
    let series = dir.join("series-scenario.ron");
    std::fs::write(
        &series,
        text.replace(
            "name: \"weak-tendons\",",
            "name: \"series\", speed_series: [5.0, 2.5],",
        ),
    )
    .expect("series");
    let refused = softilc(&[
        "run".as_ref(),
        series.as_os_str(),
        "--out".as_ref(),
        dir.join("series").as_os_str(),
        "--strict".as_ref(),
    ]);
    assert_eq!(
        refused.status.code(),
        Some(1),
        "{}",
        String::from_utf8_lossy(&refused.stderr)
    );
    for d in ["duration-5s", "duration-2.5s"] {
        assert!(
            !dir.join("series").join(d).join("summary.json").exists(),
            "{d} ran"
        );
    }
    // softilc check --certify prints it; --strict fails the file.
    let check = softilc(&["check".as_ref(), file.as_os_str(), "--certify".as_ref()]);
    assert!(check.status.success());
    let text = String::from_utf8_lossy(&check.stdout);
    assert!(
        text.contains("FAILS feasible input (Assumption 2)"),
        "{text}"
    );
    let strict = softilc(&[
        "check".as_ref(),
        file.as_os_str(),
        "--certify".as_ref(),
        "--strict".as_ref(),
    ]);
    assert_eq!(strict.status.code(), Some(1));
}

/// A variant controller gets its own certificate, for its own law: in the summary, on the
/// page and from `check --certify`; a failing one does not make `--strict` refuse the run,
/// which is the scenario's own controller's.
#[test]
fn a_variant_is_certified_for_its_own_law_and_strict_ignores_it() {
    let dir = temp_dir("variant");
    arm(&dir, "rig", 10.0, 0.0, 9.81, TENDONS);
    // Track's gentle motion (within the tendons' reach: every own condition holds or is n/a).
    let file = scenario(&dir, "variant", "rig", "initial_guess: Zero", "");
    let text = std::fs::read_to_string(&file).expect("scenario");
    std::fs::write(
        &file,
        text.replace(
            "name: \"variant\",",
            "name: \"variant\", variants: [(name: \"paper\", gain: Paper(zeta: 0.5), kp: 25.0, kv: 1.0, acceleration_weight: 1.0)],",
        ),
    )
    .expect("variant scenario");
    let out = dir.join("out");
    let run = softilc(&[
        "run".as_ref(),
        file.as_os_str(),
        "--out".as_ref(),
        out.as_os_str(),
        "--strict".as_ref(),
        "--no-traces".as_ref(),
    ]);
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert!(!stderr.contains("--strict"), "refused: {stderr}");
    let summary: softilc::Summary =
        serde_json::from_slice(&std::fs::read(out.join("summary.json")).expect("summary"))
            .expect("summary.json");
    let own = summary.certificate.as_ref().expect("the own certificate");
    assert_eq!(
        verdict(own, "contraction on the model"),
        Verdict::NotApplicable
    );
    let [variant] = summary.variant_certificates.as_slice() else {
        panic!(
            "one variant certificate: {:?}",
            summary.variant_certificates
        );
    };
    assert_eq!(variant.controller, "paper");
    assert_eq!(verdict(variant, "contraction on the model"), Verdict::Fails);
    // The law-free conditions are the same for both.
    for name in ["stability at rest", "relative degree 2", "feasible input"] {
        assert_eq!(named(own, name), named(variant, name), "{name}");
    }
    let page = std::fs::read_to_string(out.join("index.html")).expect("page");
    assert!(
        page.contains("Variant <code>paper</code>: certificate:")
            && page.contains("contraction on the model FAILS"),
        "the page's variant line"
    );
    let check = softilc(&["check".as_ref(), file.as_os_str(), "--certify".as_ref()]);
    let text = String::from_utf8_lossy(&check.stdout);
    assert!(
        text.contains("variant paper: certificate:")
            && text.contains("contraction on the model FAILS"),
        "{text}"
    );
}
