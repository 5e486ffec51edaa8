//! The `softilc model`, `check` and `robots` commands: their contracts and their errors.

use std::path::PathBuf;
use std::process::Command;

/// Fails the test with the command's stderr unless it succeeded.
fn assert_success(out: &std::process::Output) {
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

fn softilc() -> Command {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_softilc"));
    cmd.current_dir(PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../.."));
    cmd
}

#[test]
fn json_has_every_key_of_the_contract() {
    let out = softilc()
        .args([
            "model",
            "--robot",
            "scenarios/robots/rig-delta-pcc.ron",
            "--q",
            "0.1,-0.05,-0.002",
            "--qdot",
            "-0.3,0.2,0.0",
            "--u",
            "1,2,1,0.5",
            "--json",
        ])
        .output()
        .expect("runs");
    assert_success(&out);
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("one JSON object");
    for key in [
        "n",
        "M",
        "C",
        "C_qdot",
        "G",
        "K",
        "D",
        "A",
        "tip_position",
        "tip_rotation",
        "tip_jacobian",
        "energy",
        "qddot",
    ] {
        assert!(v.get(key).is_some(), "missing {key}");
    }
    for key in ["kinetic", "gravity", "elastic"] {
        assert!(v["energy"][key].is_f64());
    }
    assert_eq!(v["M"].as_array().map(Vec::len), Some(3));
    assert_eq!(v["A"][0].as_array().map(Vec::len), Some(4));
}

#[test]
fn text_output_is_readable() {
    let out = softilc()
        .args([
            "model",
            "--robot",
            "scenarios/robots/two-pcc-upright.ron",
            "--q",
            "0,0.5,0,0,0.5,0",
        ])
        .output()
        .expect("runs");
    assert!(out.status.success());
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("M =") && text.contains("energy: kinetic"));
    assert!(!text.contains("qddot"));
}

#[test]
fn wrong_q_length_names_the_expected_length() {
    let out = softilc()
        .args([
            "model",
            "--robot",
            "scenarios/robots/two-pcc-upright.ron",
            "--q",
            "0.1,0.2",
            "--json",
        ])
        .output()
        .expect("runs");
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("q has 2 values") && err.contains("expects 6"),
        "{err}"
    );
    assert!(!err.contains("panicked"));
}

#[test]
fn malformed_robot_file_gets_line_and_column() {
    let dir = std::env::temp_dir().join(format!("softilc-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let file = dir.join("broken.ron");
    std::fs::write(&file, "Robot(\n    name: \"x\",\n    gravity: (0.0, 0.0, -9.81),\n    segments: [ (parametrization: Pcc, lenght: 0.3) ],\n)\n").expect("write");
    let out = softilc()
        .args(["model", "--robot"])
        .arg(&file)
        .args(["--q", "0,0,0"])
        .output()
        .expect("runs");
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("broken.ron:4:"), "{err}");
    assert!(err.contains("lenght"), "{err}");
    assert!(!err.contains("panicked"));
}

#[test]
fn singular_configuration_and_missing_file_are_errors_not_panics() {
    // Straight Pcc: φ has no inertia, so q̈ is undefined.
    let out = softilc()
        .args([
            "model",
            "--robot",
            "scenarios/robots/rig-pcc.ron",
            "--q",
            "0,0,0",
            "--u",
            "1,1,1,1",
        ])
        .output()
        .expect("runs");
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("singular"), "{err}");
    let out = softilc()
        .args(["model", "--robot", "no/such/robot.ron", "--q", "0"])
        .output()
        .expect("runs");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success() && err.contains("no/such/robot.ron"),
        "{err}"
    );
}

#[test]
fn every_shipped_robot_loads_and_evaluates() {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/robots");
    let mut count = 0;
    for entry in std::fs::read_dir(&dir).expect("robots folder") {
        let path = entry.expect("entry").path();
        let robot = softilc::load_robot(&path).unwrap_or_else(|e| panic!("{e}"));
        let stem = path.file_stem().and_then(|s| s.to_str()).expect("name");
        assert_eq!(robot.name, stem, "files are named after their robot");
        let q: Vec<f64> = (0..robot.model.dof())
            .map(|k| 0.05 + 0.01 * k as f64)
            .collect();
        let report = softilc::evaluate(&robot, &q, None, None).expect("evaluates");
        assert!(report.M.iter().flatten().all(|x| x.is_finite()));
        count += 1;
    }
    assert!(count >= 5);
}

/// `softilc check` validates every shipped scenario without running it, one JSON line each
/// (xtask orders `experiment all` by its `cost`), and a bad file fails the command, named.
#[test]
fn check_reports_each_scenario_and_names_a_bad_file() {
    let scenarios: Vec<String> =
        softilc::ron_files(&PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../scenarios"))
            .expect("scenarios folder")
            .iter()
            .map(|p| {
                format!(
                    "scenarios/{}",
                    p.file_name().unwrap_or_default().to_string_lossy()
                )
            })
            .collect();
    assert!(scenarios.len() >= 10, "{scenarios:?}");
    let out = softilc()
        .arg("check")
        .arg("--json")
        .args(&scenarios)
        .output()
        .expect("runs");
    assert_success(&out);
    let lines: Vec<serde_json::Value> = String::from_utf8_lossy(&out.stdout)
        .lines()
        .map(|l| serde_json::from_str(l).expect("one JSON object per line"))
        .collect();
    assert_eq!(lines.len(), scenarios.len());
    let disturbance = lines
        .iter()
        .find(|c| c["scenario"] == "disturbance")
        .expect("disturbance checked");
    // 3 s at 10 ms (both ends: a trial's 301 samples), the ΔPCC arm's 3 coordinates,
    // 2 controllers × 10 trials, no PD.
    assert_eq!(disturbance["samples"], 301);
    assert_eq!(disturbance["dof"], 3);
    assert_eq!(disturbance["cost"], 301 * 2 * 10 * 9);

    let dir = std::env::temp_dir().join(format!("softilc-check-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let bad = dir.join("no-robot.ron");
    std::fs::write(&bad, "Scenario(name: \"x\")\n").expect("write");
    let out = softilc()
        .args(["check", "scenarios/track.ron"])
        .arg(&bad)
        .output()
        .expect("runs");
    assert!(!out.status.success());
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stdout.contains("scenarios/track.ron: ok"), "{stdout}");
    assert!(
        stderr.contains("no-robot.ron") && stderr.contains("robot"),
        "{stderr}"
    );
    assert!(stderr.contains("1 of 2 scenario(s) failed"), "{stderr}");
}

/// `softilc robots` lists every robot file with its size; a missing folder is an error.
#[test]
fn robots_lists_the_shipped_robots() {
    let out = softilc().arg("robots").output().expect("runs");
    assert_success(&out);
    let text = String::from_utf8_lossy(&out.stdout);
    let rig = text
        .lines()
        .find(|l| l.starts_with("rig-delta-pcc "))
        .expect("the rig twin is listed");
    let fields: Vec<&str> = rig.split_whitespace().collect();
    assert_eq!(&fields[1..3], &["3", "4"], "{rig}");
    let out = softilc()
        .args(["robots", "no/such/folder"])
        .output()
        .expect("runs");
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("no/such/folder"));
}

/// `softilc index`: the Markdown rendered (a table becomes a table, `<` and `&` in text escaped),
/// a run whose page is on disk linked, one without listed as not run, a sweep's cells linked
/// under their own heading; a missing Markdown file is an error naming it.
#[test]
fn index_renders_the_results_and_links_every_run_page() {
    let dir = std::env::temp_dir().join(format!("softilc-cli-index-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let (scenarios, out) = (dir.join("scenarios"), dir.join("out"));
    std::fs::create_dir_all(scenarios.join("sweeps")).expect("dir");
    for file in ["ran.ron", "not-run.ron", "sweeps/gains.ron"] {
        std::fs::write(scenarios.join(file), "()").expect("write");
    }
    std::fs::create_dir_all(out.join("ran")).expect("dir");
    std::fs::write(out.join("ran/index.html"), "<html></html>").expect("write");
    std::fs::create_dir_all(out.join("sweep-gains/kp-10")).expect("dir");
    std::fs::write(
        out.join("sweep-gains/summary.json"),
        r#"{"cells": [{"folder": "kp-10"}, {"folder": "kp-20"}]}"#,
    )
    .expect("write");
    std::fs::write(out.join("sweep-gains/kp-10/index.html"), "<html></html>").expect("write");
    let markdown = dir.join("results.md");
    std::fs::write(
        &markdown,
        "# Results\n\n| case | RMS |\n|---|---|\n| a < b & c | 0.1 |\n",
    )
    .expect("write");
    let run = softilc()
        .arg("index")
        .arg("--markdown")
        .arg(&markdown)
        .arg("--scenarios")
        .arg(&scenarios)
        .arg(&out)
        .output()
        .expect("runs");
    assert_success(&run);
    let page = std::fs::read_to_string(out.join("index.html")).expect("page written");
    assert!(
        page.contains("<table>") && page.contains("<td>0.1</td>"),
        "{page}"
    );
    assert!(
        page.contains("a &lt; b &amp; c"),
        "text in a cell is escaped: {page}"
    );
    assert!(
        page.contains("<a href=\"ran/index.html\">ran</a>"),
        "{page}"
    );
    assert!(page.contains("not-run (no page: not run)"), "{page}");
    assert!(page.contains("Sweep gains (the sweep"), "{page}");
    assert!(
        page.contains("sweep-gains (no page: not run)"),
        "the sweep's own page: {page}"
    );
    assert!(
        !page.contains("kp-20"),
        "a cell without a page is not listed: {page}"
    );
    assert!(
        page.contains("<a href=\"sweep-gains/kp-10/index.html\">"),
        "{page}"
    );
    let missing = softilc()
        .args(["index", "--markdown", "no-such-results.md"])
        .arg(&out)
        .output()
        .expect("runs");
    assert!(!missing.status.success());
    let stderr = String::from_utf8_lossy(&missing.stderr);
    assert!(stderr.contains("no-such-results.md"), "{stderr}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn results_without_runs_fails_naming_the_missing_summary() {
    let dir = std::env::temp_dir().join(format!("softilc-cli-results-{}", std::process::id()));
    let markdown = dir.join("results.md");
    let out = softilc()
        .args(["results", "--out"])
        .arg(dir.join("no-runs"))
        .arg("--markdown")
        .arg(&markdown)
        .output()
        .expect("runs");
    assert!(!out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("summary.json is missing: run `cargo xtask experiment all` first"),
        "{stderr}"
    );
    assert!(!markdown.exists(), "nothing written on an error");
}
