//! Scenario files and `softilc run`: loading, errors, and what a run writes.

use std::path::PathBuf;
use std::process::Command;

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn temp_dir(tag: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("softilc-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("temp dir");
    dir
}

#[test]
fn every_shipped_scenario_loads_and_builds_its_twin() {
    let mut count = 0;
    for entry in std::fs::read_dir(repo().join("scenarios")).expect("scenarios folder") {
        let path = entry.expect("entry").path();
        if path.extension().is_none_or(|x| x != "ron") {
            continue;
        }
        let s = softilc::load_scenario(&path).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(
            Some(s.spec.name.as_str()),
            path.file_stem().and_then(|x| x.to_str()),
            "files are named after their scenario"
        );
        let twin = s
            .twin()
            .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        assert_eq!(twin.initial_q.len(), twin.model.dof());
        assert!(!s.controllers().is_empty());
        count += 1;
    }
    assert_eq!(
        count, 15,
        "the twelve cases of the paper, the speed series, Cartesian tracking and Track on three tendons"
    );
}

#[test]
fn malformed_scenarios_name_file_line_and_column() {
    let dir = temp_dir("bad-scenario");
    let file = dir.join("bad.ron");
    std::fs::write(&file, "Scenario(\n  name: \"bad\",\n  robot: \"x.ron\",\n  reference: MinimumJerk(from: [0.0], to: [1.0], duration: 1.0),\n  controler: (),\n)\n").expect("write");
    let err = softilc::load_scenario(&file)
        .expect_err("typo in a key")
        .to_string();
    assert!(err.contains("bad.ron:5:"), "{err}");
    let file = dir.join("no-robot.ron");
    let text = std::fs::read_to_string(repo().join("scenarios/track.ron"))
        .expect("track")
        .replace("robots/rig-delta-pcc.ron", "robots/missing.ron");
    std::fs::write(&file, text).expect("write");
    let err = softilc::load_scenario(&file)
        .expect_err("missing robot")
        .to_string();
    assert!(err.contains("missing.ron"), "{err}");
}

/// `softilc run SCENARIO --out OUT --quiet`.
fn run_quietly(scenario: &std::path::Path, out: &std::path::Path) -> std::process::ExitStatus {
    Command::new(env!("CARGO_BIN_EXE_softilc"))
        .arg("run")
        .arg(scenario)
        .arg("--out")
        .arg(out)
        .arg("--quiet")
        .status()
        .expect("runs")
}

fn read_summary(out: &std::path::Path) -> serde_json::Value {
    serde_json::from_slice(&std::fs::read(out.join("summary.json")).expect("summary"))
        .expect("JSON")
}

/// A run that finished exits 0 where its controller converged, else 3 (`softilc --help`).
fn assert_finished(status: std::process::ExitStatus, out: &std::path::Path) {
    let summary = read_summary(out);
    let converged = match summary["speed_series"].as_array() {
        Some(points) => points.iter().all(|p| p["converged"] == true),
        None => summary["runs"][0]["converged"] == true,
    };
    assert_eq!(
        status.code(),
        Some(if converged { 0 } else { 3 }),
        "{summary}"
    );
}

fn short_track(dir: &std::path::Path, iterations: usize) -> PathBuf {
    let robot = repo().join("scenarios/robots/rig-delta-pcc.ron");
    let text = std::fs::read_to_string(repo().join("scenarios/track.ron"))
        .expect("track")
        .replace(
            "robots/rig-delta-pcc.ron",
            robot.to_str().expect("utf-8 path"),
        )
        .replace(
            "max_iterations: 10",
            &format!("max_iterations: {iterations}"),
        );
    let file = dir.join("short.ron");
    std::fs::write(&file, text).expect("write");
    file
}

#[test]
fn a_run_writes_the_summary_and_a_trace_per_iteration() {
    let dir = temp_dir("run");
    let scenario = short_track(&dir, 3);
    let out = dir.join("out");
    let status = run_quietly(&scenario, &out);
    assert_finished(status, &out);
    let summary = read_summary(&out);
    assert_eq!(summary["scenario"], "track");
    assert_eq!(summary["complete"], true);
    assert_eq!(summary["runs"][0]["iterations"], 3);
    let per = summary["runs"][0]["per_iteration"]
        .as_array()
        .expect("per-iteration figures");
    for key in ["rms", "max_error", "final_error", "lambda_norm", "sigma"] {
        assert!(per[0].get(key).is_some(), "missing {key}");
    }
    let rms: Vec<f64> = per
        .iter()
        .map(|r| r["rms"].as_f64().expect("rms"))
        .collect();
    assert!(rms[2] < rms[0], "learning lowers the error: {rms:?}");
    assert_eq!(
        summary["runs"].as_array().map(Vec::len),
        Some(2),
        "the scenario's controller and the paper variant"
    );
    let trace = std::fs::read_to_string(out.join("traces/ilc/iteration-02.csv")).expect("trace");
    assert!(trace.starts_with("t,y_d0,y_d1,y_d2,y0,"));
    assert_eq!(trace.lines().count(), 502, "header and 501 samples");
    for figure in ["rms", "tracking", "backbone"] {
        let png = std::fs::read(out.join(format!("figures/{figure}.png"))).expect("png");
        assert!(
            png.starts_with(b"\x89PNG\r\n\x1a\n"),
            "{figure}.png is a PNG"
        );
        let svg = std::fs::read_to_string(out.join(format!("figures/{figure}.svg"))).expect("svg");
        assert!(svg.contains("<polyline"), "{figure}.svg has data lines");
    }
    // index.html: the figures inlined, a row per iteration, nothing fetched.
    let page = std::fs::read_to_string(out.join("index.html")).expect("index.html");
    for figure in ["rms", "tracking", "backbone"] {
        let inline = page
            .split(&format!("<figure class=\"plot\" id=\"figure-{figure}\""))
            .nth(1)
            .expect("the figure is on the page");
        assert!(inline.contains("<svg") && inline.contains("<polyline"));
    }
    assert!(!page.contains("class=\"plot missing\""));
    assert!(!page.contains("<img") && !page.contains("<script") && !page.contains("src="));
    let ilc = page
        .split("data-controller=\"ilc\"")
        .nth(1)
        .and_then(|t| t.split("</table>").next())
        .expect("the ilc table");
    assert_eq!(ilc.matches("<tr class=\"iteration\">").count(), 3);
    assert!(page.contains("short.ron"), "the scenario file is named");
}

#[test]
fn a_shorter_run_into_the_same_folder_leaves_no_older_traces() {
    let dir = temp_dir("rerun");
    let out = dir.join("out");
    assert_finished(run_quietly(&short_track(&dir, 3), &out), &out);
    assert!(out.join("traces/ilc/iteration-02.csv").exists());
    std::fs::write(out.join("traces/ilc/notes.txt"), "mine").expect("a user's file");
    assert_finished(run_quietly(&short_track(&dir, 1), &out), &out);
    assert!(out.join("traces/ilc/iteration-00.csv").exists());
    assert!(!out.join("traces/ilc/iteration-01.csv").exists());
    assert!(!out.join("traces/ilc/iteration-02.csv").exists());
    assert!(
        out.join("traces/ilc/notes.txt").exists(),
        "other files are left alone"
    );
}

#[test]
fn a_failing_run_keeps_what_it_recorded_and_says_why() {
    // Regulation on a PCC *plant* (a simulated arm that really is singular at straight), with
    // the plain inverse, reaches the Pcc singularity in a later iteration.
    let dir = temp_dir("regulation");
    let robots = repo().join("scenarios/robots");
    let text = std::fs::read_to_string(repo().join("scenarios/regulation.ron"))
        .expect("regulation")
        .replace("    plant: (robot: \"robots/rig-delta-pcc.ron\"),\n", "")
        .replace(
            "tension_limits: (0.1, 200.0))",
            "tension_limits: (0.1, 100.0), inverse_damping: 0.0)",
        )
        .replace(
            "    stop: (",
            "    simulation: (pcc_min_bend: 1e-8),\n    stop: (",
        )
        .replace("\"robots/", &format!("\"{}/", robots.display()));
    assert!(!text.contains("plant:") && text.contains("inverse_damping: 0.0"));
    let file = dir.join("regulation.ron");
    std::fs::write(&file, text).expect("write");
    let out = dir.join("out");
    let status = run_quietly(&file, &out);
    assert_eq!(
        status.code(),
        Some(1),
        "a controller that stopped is an error, the run's own bookkeeping is not lost"
    );
    let summary = read_summary(&out);
    assert_eq!(
        summary["complete"], true,
        "a controller that failed is a finished run, not a crash"
    );
    let run = &summary["runs"][0];
    let error = run["error"].as_str().expect("the failure is recorded");
    assert!(
        error.contains("Pcc singularity") && error.contains("iteration"),
        "{error}"
    );
    assert!(
        !run["per_iteration"].as_array().expect("figures").is_empty(),
        "earlier iterations are kept"
    );
    assert!(out.join("traces/ilc/iteration-00.csv").exists());
    let page = std::fs::read_to_string(out.join("index.html")).expect("index.html");
    assert!(page.contains("Pcc singularity"), "the page shows the error");
}

#[test]
fn gains_may_be_given_per_output_component_and_their_length_is_checked() {
    let dir = temp_dir("gains");
    let track = std::fs::read_to_string(short_track(&dir, 2)).expect("track");
    let file = dir.join("per-output.ron");
    std::fs::write(
        &file,
        track.replace(
            "kp: 10.0, kv: 2.0",
            "kp: [10.0, 10.0, 500.0], kv: [0.5, 0.5, 25.0]",
        ),
    )
    .expect("write");
    let s = softilc::load_scenario(&file).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(
        s.controllers()[0].law.kp,
        ilc::OutputGain::PerOutput(nalgebra::DVector::from_vec(vec![10.0, 10.0, 500.0]))
    );
    std::fs::write(
        &file,
        track.replace("kp: 10.0, kv: 2.0", "kp: [10.0, 10.0], kv: 0.5"),
    )
    .expect("write");
    let err = softilc::load_scenario(&file)
        .expect_err("two gains for three outputs")
        .to_string();
    assert!(
        err.contains("per-output.ron") && err.contains("kp has 2 entries"),
        "{err}"
    );
}

#[test]
fn a_speed_series_replays_the_task_at_each_duration_into_its_own_folder() {
    let dir = temp_dir("speed");
    let track = std::fs::read_to_string(short_track(&dir, 2)).expect("track");
    let file = dir.join("series.ron");
    std::fs::write(
        &file,
        track.replace(
            "variants:",
            "baseline: (kp: 10.0, kv: 1.0), speed_series: [5.0, 2.5], variants:",
        ),
    )
    .expect("write");
    let out = dir.join("out");
    let status = run_quietly(&file, &out);
    assert_finished(status, &out);
    let summary = read_summary(&out);
    assert_eq!(summary["complete"], true);
    let points = summary["speed_series"].as_array().expect("series");
    let durations: Vec<f64> = points
        .iter()
        .map(|p| p["duration"].as_f64().expect("duration"))
        .collect();
    assert_eq!(durations, [2.5, 5.0], "fastest first");
    for (point, samples) in points.iter().zip([251, 501]) {
        let folder = out.join(point["folder"].as_str().expect("folder"));
        let trace =
            std::fs::read_to_string(folder.join("traces/ilc/iteration-01.csv")).expect("trace");
        assert_eq!(trace.lines().count(), samples + 1, "retimed reference");
        assert!(point["pd_rms"].as_f64().is_some_and(|x| x > 0.0));
        assert!(point["rms_final"].as_f64().is_some_and(|x| x > 0.0));
    }
    std::fs::write(
        &file,
        track.replace("variants:", "speed_series: [0.001], variants:"),
    )
    .expect("write");
    let err = softilc::load_scenario(&file)
        .expect_err("shorter than a sample")
        .to_string();
    assert!(err.contains("speed_series"), "{err}");
    std::fs::write(
        &file,
        track.replace("variants:", "speed_series: [2.5, 5.0, 2.5], variants:"),
    )
    .expect("write");
    let err = softilc::load_scenario(&file)
        .expect_err("one folder per duration")
        .to_string();
    assert!(err.contains("2.5 s twice"), "{err}");
}

#[test]
fn variant_names_are_plain_and_distinct_folder_names() {
    // Controllers run side by side, each writing traces/NAME/: two may not share a folder.
    let dir = temp_dir("variant-names");
    let track = std::fs::read_to_string(short_track(&dir, 2)).expect("track");
    let file = dir.join("names.ron");
    for (name, expected) in [
        ("ilc", "used twice"),
        ("pd", "used twice"),
        ("../escape", "plain folder name"),
        ("", "plain folder name"),
    ] {
        std::fs::write(
            &file,
            track.replace("(name: \"paper\"", &format!("(name: {name:?}")),
        )
        .expect("write");
        let err = softilc::load_scenario(&file).expect_err(name).to_string();
        assert!(err.contains(expected), "{name:?}: {err}");
    }
}

#[test]
fn progress_is_a_line_per_iteration_off_a_terminal_and_nothing_when_quiet() {
    // Under test stderr is a pipe, so the run prints lines (a terminal gets a bar instead).
    let dir = temp_dir("progress");
    let scenario = short_track(&dir, 2);
    let run = |quiet: bool| {
        let out = dir.join(if quiet { "quiet" } else { "loud" });
        let mut cmd = Command::new(env!("CARGO_BIN_EXE_softilc"));
        cmd.arg("run").arg(&scenario).arg("--out").arg(&out);
        if quiet {
            cmd.arg("--quiet");
        }
        let output = cmd.output().expect("runs");
        assert_finished(output.status, &out);
        String::from_utf8(output.stderr).expect("utf-8")
    };
    let loud = run(false);
    for line in [
        "ilc              j =  0  RMS",
        "ilc              j =  1  RMS",
    ] {
        assert!(loud.contains(line), "missing {line:?} in\n{loud}");
    }
    assert!(
        loud.contains("paper") && loud.contains("warning: σ̄"),
        "{loud}"
    );
    assert_eq!(run(true), "", "--quiet prints nothing");
}

/// The operator's push in Disturbance is felt: each hit iteration's RMS rises above the one
/// before, the next falls below it again, and the learning still converges (paper Fig. 7b).
#[test]
fn disturbance_shows_its_hits_and_recovers() {
    let mut scenario = softilc::load_scenario(&repo().join("scenarios/disturbance.ron"))
        .expect("shipped scenario");
    scenario.spec.variants.clear();
    let summary = softilc::run_scenario(
        &scenario,
        &softilc::RunOptions::simulated(temp_dir("hits"), true),
    )
    .expect("simulated run");
    let rms: Vec<f64> = summary.per_iteration().iter().map(|r| r.rms).collect();
    // A hit trial is worse than the best the learning had reached before it. (The trial after
    // a hit carries the correction the hit taught; the next hit's push partly cancels it.)
    for j in [2, 4] {
        let best = rms[..j].iter().copied().fold(f64::INFINITY, f64::min);
        assert!(
            rms[j] > 1.5 * best,
            "the hit at j = {j} does not show: {rms:?}"
        );
    }
    // Recovered: after the last hit the error falls back below the tolerance (a fifth of the
    // first hit's), and the run went on through both hits although eq. (25) on the exact
    // model met the tolerance at j = 0 (`stop.min_iterations`).
    assert!(rms[0] < 0.005, "{rms:?}");
    let last = *rms.last().expect("trials");
    assert!(
        rms.len() >= 7 && last < 0.005 && last < rms[2] / 5.0,
        "{rms:?}"
    );
    assert!(summary.converged(), "{rms:?}");
}

/// Poly (sim-poly, the scenario's own controller: the default law from u₀ = 0) converges below
/// its tolerance and below its PD baseline, monotonically (docs/learning.md, "Poly"); with the
/// spring on φ the twin had before (`κ_φ = 10`) it stalled: 0.29 after 8 trials, 0.28 at best
/// (j = 9), 0.31 after 15.
#[test]
fn poly_converges_below_its_pd_baseline() {
    let mut scenario =
        softilc::load_scenario(&repo().join("scenarios/sim-poly.ron")).expect("shipped scenario");
    scenario.spec.variants.clear();
    let summary = softilc::run_scenario(
        &scenario,
        &softilc::RunOptions::simulated(temp_dir("poly"), true),
    )
    .expect("simulated run");
    let rms: Vec<f64> = summary.per_iteration().iter().map(|r| r.rms).collect();
    let pd = summary.pd_baseline.expect("sim-poly has a PD baseline").rms;
    assert!(summary.converged(), "{rms:?}");
    let last = *rms.last().expect("trials");
    assert!(last < 0.05 && last < pd, "ILC {last} against PD {pd}");
    assert!(rms.windows(2).all(|w| w[1] < w[0]), "monotone: {rms:?}");
}

// `initial_guess: Baseline`: the learning starts from the input the scenario's PD baseline
// applied, so that trial 0 replays the feedback trial open loop.

/// A 2 s Track on the rig twin with PD (100, 2), written into `dir`.
fn baseline_guess_scenario(
    dir: &std::path::Path,
    guess: &str,
    baseline: bool,
    variant: &str,
) -> PathBuf {
    let robot = repo().join("scenarios/robots/rig-delta-pcc.ron");
    let baseline = if baseline {
        "baseline: (kp: 100.0, kv: 2.0),"
    } else {
        ""
    };
    let text = format!(
        "Scenario(\n  name: \"guess\",\n  robot: {robot:?},\n  reference: MinimumJerk(from: [-0.05, 0.01, 0.0], to: [0.15, 0.2, -5e-3], duration: 2.0),\n  controller: (kp: 15.0, kv: 0.5, initial_guess: {guess}),\n  stop: (tolerance: 1e-9, max_iterations: 2),\n  {baseline}\n  variants: [{variant}],\n)\n"
    );
    let file = dir.join("guess.ron");
    std::fs::write(&file, text).expect("write");
    file
}

#[test]
fn trial_zero_from_the_baseline_replays_the_feedback_trial() {
    let dir = temp_dir("baseline-guess");
    let file = baseline_guess_scenario(
        &dir,
        "Baseline",
        true,
        "(name: \"zero\", initial_guess: Zero)",
    );
    let s = softilc::load_scenario(&file).expect("loads");
    let setups = s.controllers();
    assert_eq!(setups[0].initial_guess, softilc::InitialInput::Baseline);
    let summary = softilc::run_scenario(&s, &softilc::RunOptions::simulated(dir.join("out"), true))
        .expect("runs");
    let pd = summary.pd_baseline.expect("the baseline ran").rms;
    let from_pd = &summary.runs[0];
    let from_zero = &summary.runs[1];
    assert_eq!(from_pd.initial_guess, "Baseline");
    assert!(from_pd.error.is_none(), "{:?}", from_pd.error);
    let first = from_pd.per_iteration[0].rms;
    // The PD trial's error is far from the zero input's, so that matching it says something.
    let zero = from_zero.per_iteration[0].rms;
    assert!((zero - pd).abs() > 0.2 * pd, "zero input {zero} vs PD {pd}");
    // Open loop, the recorded input reproduces the closed-loop trial (the twin is
    // deterministic; what remains is the input's linear interpolation between samples).
    assert!(
        (first - pd).abs() < 1e-3 * pd,
        "trial 0 from the baseline {first} against the PD trial {pd}"
    );
    // And the learning goes on from there.
    assert_eq!(from_pd.per_iteration.len(), 2);
    assert!(from_pd.per_iteration[1].rms < first);
    // The recorded input is what trial 0 applied: the trace's feedforward equals PD's v.
    let read = |path: PathBuf| std::fs::read_to_string(path).expect("trace");
    let pd_trace = read(dir.join("out/traces/pd.csv"));
    let ilc_trace = read(dir.join("out/traces/ilc/iteration-00.csv"));
    let column = |text: &str, name: &str| -> Vec<f64> {
        let mut lines = text.lines();
        let header: Vec<&str> = lines.next().expect("header").split(',').collect();
        let i = header.iter().position(|h| *h == name).expect(name);
        lines
            .map(|l| {
                l.split(',')
                    .nth(i)
                    .expect("column")
                    .parse()
                    .expect("number")
            })
            .collect()
    };
    // Each sample's wrench as the PD trial's saturating drive delivered it (the learning
    // starts from what the arm received, which is realisable).
    let map = s.input_map();
    let pd_v: Vec<Vec<f64>> = (0..3)
        .map(|i| column(&pd_trace, &format!("v{i}")))
        .collect();
    let ilc_u: Vec<Vec<f64>> = (0..3)
        .map(|i| column(&ilc_trace, &format!("u_ff{i}")))
        .collect();
    for k in 0..pd_v[0].len() {
        let v = [pd_v[0][k], pd_v[1][k], pd_v[2][k]];
        let delivered = map.delivered_saturating(&v);
        for i in 0..3 {
            // The traces print 10 significant digits.
            assert!(
                (delivered[i] - ilc_u[i][k]).abs() <= 1e-8 * (1.0 + delivered[i].abs()),
                "sample {k}: {delivered:?} vs {:?}",
                [ilc_u[0][k], ilc_u[1][k], ilc_u[2][k]]
            );
        }
    }
}

#[test]
fn a_baseline_guess_without_a_baseline_is_an_error() {
    let dir = temp_dir("baseline-guess-missing");
    let err = softilc::load_scenario(&baseline_guess_scenario(&dir, "Baseline", false, ""))
        .expect_err("no baseline to start from")
        .to_string();
    // file:line:column of the controller's `initial_guess`, as the parser's errors.
    assert!(
        err.contains("guess.ron:5:35: the controller has"),
        "names the controller's line and column: {err}"
    );
    assert!(err.contains("initial_guess: Baseline"), "{err}");
    assert!(err.contains("no baseline"), "{err}");
    let err = softilc::load_scenario(&baseline_guess_scenario(
        &dir,
        "Zero",
        false,
        "(name: \"from-pd\", initial_guess: Baseline)",
    ))
    .expect_err("a variant with no baseline to start from")
    .to_string();
    assert!(
        err.contains("guess.ron:8:32: variant \"from-pd\" has"),
        "names the variant's field: {err}"
    );
    assert!(err.contains("no baseline"), "{err}");
    // With a baseline both load.
    softilc::load_scenario(&baseline_guess_scenario(
        &dir,
        "Baseline",
        true,
        "(name: \"from-pd\", initial_guess: Baseline)",
    ))
    .expect("loads");
}
