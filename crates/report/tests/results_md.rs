//! `results_markdown` over a tiny hand-written `out/` folder: the rows it should make, and a
//! renamed field an error naming the file.

use anyhow::Result;
use softilc_report::results_markdown;
use std::path::{Path, PathBuf};

/// One iteration of a run's `per_iteration`, every field the schema requires.
fn iteration(j: usize, rms: f64) -> String {
    format!(
        r#"{{"iteration": {j}, "rms": {rms}, "max_error": {rms}, "final_error": {rms},
            "lambda_norm": {rms}, "sigma": null, "sigma_true_plant": null,
            "saturated_samples": 0, "predicted_rms": null, "rejected": false,
            "shortfall_max": 0.0, "shortfall_rms": 0.0, "shortfall_max_component": []}}"#
    )
}

/// A certificate condition of `name`: `verdict` with `value` at `time`, and why.
fn condition(
    name: &str,
    verdict: &str,
    value: Option<f64>,
    time: Option<f64>,
    detail: &str,
) -> String {
    let json = |x: Option<f64>| x.map_or("null".to_owned(), |v| v.to_string());
    format!(
        r#"{{"name": "{name}", "source": "", "measure": "", "verdict": "{verdict}",
            "value": {}, "time": {}, "detail": "{detail}"}}"#,
        json(value),
        json(time)
    )
}

/// The certificate of the "ilc" controller: the rest holds, `feasible` the feasible input's
/// verdict (70 % beyond at 6.5 s when it fails), eq. (27) not applicable, two tendons.
fn certificate(feasible: &str) -> String {
    let share = (feasible == "fails").then_some(0.7);
    let conditions = [
        condition("stability at rest", "holds", Some(10.1), None, ""),
        condition(
            "stability along the reference",
            "holds",
            Some(10.05),
            Some(5.0),
            "",
        ),
        condition("relative degree 2", "holds", Some(0.00157), Some(2.25), ""),
        condition("feasible input", feasible, share, share.map(|_| 6.5), ""),
        condition(
            "contraction on the model",
            "not_applicable",
            None,
            None,
            "the law has no acceleration term (w = 0): sigma = 1",
        ),
        condition(
            "contraction on the true plant",
            "not_applicable",
            None,
            None,
            "the true plant is the model (no plant.scale, robot or payload)",
        ),
    ];
    format!(
        r#"{{"controller": "ilc", "conditions": [{}],
            "tendons": [{{"tendon": 0, "margin": 1.5, "time": 0.25, "tension": 4.0}},
                        {{"tendon": 1, "margin": 0.0, "time": 3.75, "tension": 0.0}}]}}"#,
        conditions.join(", ")
    )
}

/// A run's `summary.json`: the "ilc" controller with these RMS per iteration, a PD baseline,
/// a certificate whose feasible input fails.
fn run_summary(name: &str, rms: &[f64], converged: bool, pd: f64) -> String {
    let iterations: Vec<String> = rms
        .iter()
        .enumerate()
        .map(|(j, &r)| iteration(j, r))
        .collect();
    format!(
        r#"{{"scenario": "{name}", "description": "", "complete": true, "rig": null, "pd_error": null,
            "certificate": {},
            "pd_baseline": {{"kp": 10.0, "kv": 0.5, "rms": {pd}, "max_error": {pd}, "final_error": {pd}}},
            "runs": [{{"controller": "ilc", "initial_guess": "ModelBased", "law": {{"gain": "InputInverse", "kp": 15.0,
                       "kv": 0.5, "acceleration_weight": 0.0, "feedback_terms": "ThroughGain",
                       "inverse_damping": 0.0}},
                       "converged": {converged}, "iterations": {}, "error": null, "out_of_reach": null,
                       "per_iteration": [{}]}}]}}"#,
        certificate("fails"),
        rms.len(),
        iterations.join(", ")
    )
}

/// A converged sweep cell of `scenario`, `cell`, with these overrides.
fn cell(scenario: &str, cell: &str, overrides: &str, j: usize, rms: f64) -> String {
    format!(
        r#"{{"scenario": "{scenario}", "cell": "{cell}", "index": [0], "folder": "cells/x",
            "overrides": {overrides}, "done": true, "converged": true, "iterations": {},
            "iterations_to_tolerance": {j}, "final_rms": {rms}, "final_error": {rms},
            "error": null, "seconds": 1.0}}"#,
        j + 1
    )
}

/// A finished sweep's `summary.json`.
fn sweep_summary(name: &str, axes: &str, cells: &[String]) -> String {
    format!(
        r#"{{"sweep": "{name}", "description": "", "file": "", "measure": "FinalRms", "set": {{}},
            "axes": {axes}, "cases": [], "scenarios": [], "cells": [{}],
            "complete": true, "jobs": 2, "wall_time": 3.31}}"#,
        cells.join(", ")
    )
}

fn write(path: &Path, text: &str) -> Result<()> {
    if let Some(parent) = path.parent() {
        std::fs::create_dir_all(parent)?;
    }
    Ok(std::fs::write(path, text)?)
}

/// A fresh folder with `scenarios/` (track, disturbance hit at j = 1 and 3) and `out/`.
fn fake_tree(test: &str) -> Result<PathBuf> {
    let root =
        std::env::temp_dir().join(format!("softilc-results-md-{}-{test}", std::process::id()));
    let _ = std::fs::remove_dir_all(&root);
    let scenarios = root.join("scenarios");
    let out = root.join("out");
    write(
        &scenarios.join("disturbance.ron"),
        r#"Scenario(
    name: "disturbance",
    robot: "robots/rig-delta-pcc.ron",
    reference: MinimumJerk(from: [0.0, 0.0, 0.0], to: [0.1, 0.0, 0.0], duration: 1.0),
    plant: (hits: [(iterations: [3, 1], start: 0.2, end: 0.4, force: (-20.0, 0.0, 0.0))]),
)"#,
    )?;
    // Only its name counts: the report does not read the other scenario files.
    write(&scenarios.join("track.ron"), "Scenario(name: \"track\")")?;
    write(
        &out.join("track/summary.json"),
        &run_summary("track", &[0.1, 0.02, 0.004], true, 0.2),
    )?;
    write(
        &out.join("disturbance/summary.json"),
        &run_summary(
            "disturbance",
            &[0.02, 0.03, 0.008, 0.03, 0.006, 0.004],
            true,
            0.3,
        ),
    )?;
    let nominal = [cell("track", "nominal", "{}", 2, 0.0041)];
    write(
        &out.join("sweep-robustness/summary.json"),
        &sweep_summary("robustness", "[]", &nominal),
    )?;
    write(
        &out.join("sweep-laws/summary.json"),
        &sweep_summary("laws", "[]", &nominal),
    )?;
    let gains = [
        cell(
            "track",
            "a",
            r#"{"controller.kp": 5.0, "controller.kv": 0.5}"#,
            3,
            0.0042,
        ),
        cell(
            "track",
            "b",
            r#"{"controller.kp": 10.0, "controller.kv": 0.5}"#,
            2,
            0.0031,
        ),
    ];
    let axes = r#"[{"field": "controller.kp", "values": [5.0, 10.0]},
                   {"field": "controller.kv", "values": [0.5]}]"#;
    write(
        &out.join("sweep-track-gains/summary.json"),
        &sweep_summary("track-gains", axes, &gains),
    )?;
    Ok(root)
}

#[test]
fn a_tiny_out_folder_makes_the_expected_rows() -> Result<()> {
    let root = fake_tree("rows")?;
    let text = results_markdown(&root.join("out"), &root.join("scenarios"))?;
    let expected = [
        "| track | ilc | yes | 3 | 0.1000 | 0.0040 | 0.2000 |",
        "| disturbance | ilc | yes | 6 | 0.0200 | 0.0040 | 0.3000 |",
        "| the controller converges on every case | yes | default ILC meets its tolerance on 2 of 2 scenarios |",
        // The hit iterations are the scenario file's (1 and 3), not the shipped 2 and 4.
        "| the hits at j = 1 and 3 show, and are recovered | yes | RMS j = 0: 0.0200, 1: 0.0300 (hit), 2: 0.0080, 3: 0.0300 (hit), 4: 0.0060; final 0.0040 after 6 iterations |",
        "| the 200 g load is learned | no | Track with load — → — (0 its) vs without 0.0040 |",
        "| … more so at higher speed | not measured |",
        "| scenario | nominal |",
        "| track | ✓ j = 2, 0.0041 |",
        "| **converged** | 1 of 1 |",
        "1 cells in 3.3 s on 2 parallel jobs.",
        "| controller.kp ↓ controller.kv → | 0.5 |",
        "| 5.0 | ✓ j = 3, 0.0042 |",
        "| 10.0 | ✓ j = 2, 0.0031 |",
        "| scenario | controller | converged | stability at rest | stability along the reference | relative degree 2 | feasible input | contraction on the model | contraction on the true plant | tightest tendon |",
        "| track | ilc | yes | holds (10.1) | holds (10.1, 5.00 s) | holds (0.00157, 2.25 s) | **fails** (70 % beyond, 6.50 s) | n/a [1] | n/a [2] | #1 at a bound (0 N), 3.75 s |",
        "- [1] the law has no acceleration term (w = 0).\n- [2] the true plant is the model (no plant.scale, robot or payload).\n",
        "Of 2 runs, 2 fail at least one condition and 2 of those converged anyway; 0 have every condition holding or not applicable and 0 of those did not converge.",
    ];
    for row in expected {
        assert!(text.contains(row), "missing {row:?} in:\n{text}");
    }
    std::fs::remove_dir_all(&root)?;
    Ok(())
}

#[test]
fn a_renamed_field_is_an_error_naming_the_file() -> Result<()> {
    let root = fake_tree("renamed")?;
    let path = root.join("out/track/summary.json");
    let text = std::fs::read_to_string(&path)?.replace("\"per_iteration\"", "\"per_iter\"");
    std::fs::write(&path, text)?;
    let error = results_markdown(&root.join("out"), &root.join("scenarios"))
        .expect_err("a summary without per_iteration must not be read as one without iterations");
    let message = format!("{error:#}");
    assert!(
        message.contains(&path.display().to_string()) && message.contains("per_iteration"),
        "{message}"
    );
    std::fs::remove_dir_all(&root)?;
    Ok(())
}

#[test]
fn a_summary_without_a_certificate_is_an_error_naming_the_file() -> Result<()> {
    let root = fake_tree("no-certificate")?;
    let path = root.join("out/track/summary.json");
    let mut value: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&path)?)?;
    value
        .as_object_mut()
        .expect("a summary is an object")
        .remove("certificate");
    std::fs::write(&path, serde_json::to_string(&value)?)?;
    let error = results_markdown(&root.join("out"), &root.join("scenarios"))
        .expect_err("a run from before the certificate must not make a table without it");
    let message = format!("{error:#}");
    assert!(
        message.contains(&path.display().to_string())
            && message.contains("no certificate")
            && message.contains("cargo xtask experiment track"),
        "{message}"
    );
    std::fs::remove_dir_all(&root)?;
    Ok(())
}

#[test]
fn each_duration_of_a_speed_series_gets_its_certificate_row() -> Result<()> {
    let root = fake_tree("speed-series")?;
    write(
        &root.join("scenarios/speed-series.ron"),
        "Scenario(name: \"speed-series\")",
    )?;
    let series = root.join("out/speed-series");
    let point = |duration: f64, folder: &str, converged: bool| {
        format!(
            r#"{{"duration": {duration}, "folder": "{folder}", "converged": {converged},
                "iterations": 3, "rms_first": 0.1, "rms_final": 0.004, "pd_rms": 0.2,
                "error": null}}"#
        )
    };
    write(
        &series.join("summary.json"),
        &format!(
            r#"{{"scenario": "speed-series", "description": "", "complete": true,
                "speed_series": [{}, {}]}}"#,
            point(1.25, "duration-1.25", false),
            point(10.0, "duration-10", true)
        ),
    )?;
    // The fast duration's feasible input holds: it did not converge with none failing.
    let mut fast: serde_json::Value =
        serde_json::from_str(&run_summary("speed-series", &[0.1, 0.05], false, 0.2))?;
    fast["certificate"]["conditions"][3] =
        serde_json::from_str(&condition("feasible input", "holds", Some(0.0), None, ""))?;
    write(
        &series.join("duration-1.25/summary.json"),
        &serde_json::to_string(&fast)?,
    )?;
    write(
        &series.join("duration-10/summary.json"),
        &run_summary("speed-series", &[0.1, 0.004], true, 0.2),
    )?;
    let text = results_markdown(&root.join("out"), &root.join("scenarios"))?;
    for row in [
        "| speed-series, t_f = 1.25 s | ilc | no | holds (10.1) | holds (10.1, 5.00 s) | holds (0.00157, 2.25 s) | holds (0 % beyond) | n/a [1] | n/a [2] | #1 at a bound (0 N), 3.75 s |",
        "| speed-series, t_f = 10 s | ilc | yes | holds (10.1) | holds (10.1, 5.00 s) | holds (0.00157, 2.25 s) | **fails** (70 % beyond, 6.50 s) | n/a [1] | n/a [2] | #1 at a bound (0 N), 3.75 s |",
        "Of 4 runs, 3 fail at least one condition and 3 of those converged anyway; 1 have every condition holding or not applicable and 1 of those did not converge.",
    ] {
        assert!(text.contains(row), "missing {row:?} in:\n{text}");
    }
    // A duration whose run folder is gone is an error naming it.
    std::fs::remove_dir_all(series.join("duration-10"))?;
    let error = results_markdown(&root.join("out"), &root.join("scenarios"))
        .expect_err("a missing duration must not drop its row");
    assert!(format!("{error:#}").contains("duration-10"), "{error:#}");
    std::fs::remove_dir_all(&root)?;
    Ok(())
}

/// What a condition not evaluated, a stopped run, a few samples beyond, direct actuation and
/// a value at a rounding edge read as in the table, and how they are counted.
#[test]
fn unknown_stopped_few_beyond_and_direct_actuation_read_as_such() -> Result<()> {
    let root = fake_tree("edges")?;
    let edit = |name: &str, change: &dyn Fn(&mut serde_json::Value)| -> Result<()> {
        let path = root.join("out").join(name).join("summary.json");
        let mut value: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&path)?)?;
        change(&mut value);
        Ok(std::fs::write(&path, serde_json::to_string(&value)?)?)
    };
    // Track: Assumption 2 could not be evaluated, so no tendon margins; a σ_min/σ_max that
    // rounds up to a new digit.
    edit("track", &|v| {
        let c = &mut v["certificate"];
        c["conditions"][2]["value"] = 9.996.into();
        c["conditions"][3] = serde_json::from_str(&condition(
            "feasible input",
            "unknown",
            None,
            None,
            "the model along the reference could not be evaluated: M is singular",
        ))
        .expect("condition");
        c["tendons"] = serde_json::json!([]);
    })?;
    // Disturbance: stopped by an error; one sample in 1000 beyond.
    edit("disturbance", &|v| {
        v["runs"][0]["error"] = "trial failed".into();
        v["certificate"]["conditions"][3]["value"] = 0.001.into();
    })?;
    let text = results_markdown(&root.join("out"), &root.join("scenarios"))?;
    for row in [
        "| track | ilc | yes | holds (10.1) | holds (10.1, 5.00 s) | holds (10.0, 2.25 s) | **unknown** | n/a [1] | n/a [2] | not evaluated |",
        "| disturbance | ilc | stopped (error) | holds (10.1) | holds (10.1, 5.00 s) | holds (0.00157, 2.25 s) | **fails** (< 1 % beyond, 6.50 s) |",
        "Of 1 runs, 0 fail at least one condition and 0 of those converged anyway; 0 have every condition holding or not applicable and 0 of those did not converge. 1 could not evaluate a condition and fail none. 1 stopped with an error or did not run (not counted).",
    ] {
        assert!(text.contains(row), "missing {row:?} in:\n{text}");
    }
    // Direct actuation: no tendons, Assumption 2 not applicable.
    edit("track", &|v| {
        v["certificate"]["conditions"][3] = serde_json::from_str(&condition(
            "feasible input",
            "not_applicable",
            None,
            None,
            "direct actuation has no bounds in the scenario: sup u = 3 at 1 s",
        ))
        .expect("condition");
    })?;
    let text = results_markdown(&root.join("out"), &root.join("scenarios"))?;
    let row = "| n/a [3] | n/a [1] | n/a [2] | — |";
    assert!(text.contains(row), "missing {row:?} in:\n{text}");
    assert!(
        text.contains("- [3] direct actuation has no bounds in the scenario.\n"),
        "{text}"
    );
    std::fs::remove_dir_all(&root)?;
    Ok(())
}

/// A variant's certificate gets its own row under its scenario's; a summary with a variant
/// run and no certificate of it is an error naming both.
#[test]
fn a_variant_gets_its_own_row_and_a_missing_one_is_an_error() -> Result<()> {
    let root = fake_tree("variant")?;
    let path = root.join("out/track/summary.json");
    let mut value: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&path)?)?;
    let mut paper = value["runs"][0].clone();
    paper["controller"] = "paper".into();
    paper["converged"] = false.into();
    value["runs"]
        .as_array_mut()
        .expect("runs is an array")
        .push(paper);
    std::fs::write(&path, serde_json::to_string(&value)?)?;
    let error = results_markdown(&root.join("out"), &root.join("scenarios"))
        .expect_err("a variant without its certificate must not lose its row");
    let message = format!("{error:#}");
    assert!(
        message.contains(&path.display().to_string()) && message.contains("\"paper\""),
        "{message}"
    );
    let mut variant = value["certificate"].clone();
    variant["controller"] = "paper".into();
    variant["conditions"][4] = serde_json::from_str(&condition(
        "contraction on the model",
        "fails",
        Some(315.2),
        Some(1.0),
        "",
    ))?;
    value["variant_certificates"] = serde_json::json!([variant]);
    std::fs::write(&path, serde_json::to_string(&value)?)?;
    let text = results_markdown(&root.join("out"), &root.join("scenarios"))?;
    for row in [
        "| track | ilc | yes | holds (10.1) |",
        "| track | paper | no | holds (10.1) | holds (10.1, 5.00 s) | holds (0.00157, 2.25 s) | **fails** (70 % beyond, 6.50 s) | **fails** (315, 1.00 s) | n/a [2] |",
        "Of 3 runs, 3 fail at least one condition and 2 of those converged anyway;",
    ] {
        assert!(text.contains(row), "missing {row:?} in:\n{text}");
    }
    std::fs::remove_dir_all(&root)?;
    Ok(())
}

/// A share that a whole percent would round to none or to all is shown as `< 1 %` or `> 99 %`
/// (one sample in 200 included, which rounds half to even to 0).
#[test]
fn a_share_near_none_or_all_is_not_rounded_to_it() -> Result<()> {
    let root = fake_tree("shares")?;
    for (name, share) in [("track", 0.997), ("disturbance", 0.005)] {
        let path = root.join("out").join(name).join("summary.json");
        let mut value: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&path)?)?;
        value["certificate"]["conditions"][3]["value"] = share.into();
        std::fs::write(&path, serde_json::to_string(&value)?)?;
    }
    let text = results_markdown(&root.join("out"), &root.join("scenarios"))?;
    for cell in [
        "| track | ilc | yes | holds (10.1) | holds (10.1, 5.00 s) | holds (0.00157, 2.25 s) | **fails** (> 99 % beyond, 6.50 s) |",
        "| disturbance | ilc | yes | holds (10.1) | holds (10.1, 5.00 s) | holds (0.00157, 2.25 s) | **fails** (< 1 % beyond, 6.50 s) |",
    ] {
        assert!(text.contains(cell), "missing {cell:?} in:\n{text}");
    }
    std::fs::remove_dir_all(&root)?;
    Ok(())
}
