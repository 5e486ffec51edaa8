//! Sweeps: loading and checking every cell before any runs, what a sweep writes, and
//! `softilc sweep`.

use ilc::OutputGain;
use softilc::{SweepOptions, SweepValue, apply_override, load_scenario, load_sweep, run_sweep};
use std::path::{Path, PathBuf};
use std::process::Command;

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn temp_dir(tag: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("softilc-sweep-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("temp dir");
    dir
}

/// A shipped scenario's path as a RON string.
fn scenario(name: &str) -> String {
    let path = repo().join(format!("scenarios/{name}.ron"));
    format!("{:?}", path.to_str().expect("utf-8 path"))
}

/// Writes `dir/NAME.ron` and returns its path.
fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
    let file = dir.join(format!("{name}.ron"));
    std::fs::write(&file, text).expect("write sweep");
    file
}

/// A 2 × 2 grid (K_P × K_V) over Track, two trials per cell.
fn grid_sweep(dir: &Path) -> PathBuf {
    write(
        dir,
        "grid",
        &format!(
            r#"Sweep(
    name: "grid",
    scenarios: [{}],
    set: {{"stop.max_iterations": 2}},
    axes: [
        (field: "controller.kp", values: [5.0, 20.0]),
        (field: "controller.kv", values: [0.5, 1]),
    ],
)"#,
            scenario("track")
        ),
    )
}

fn read_json(path: &Path) -> serde_json::Value {
    serde_json::from_slice(
        &std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display())),
    )
    .expect("JSON")
}

fn options(out: PathBuf, jobs: usize) -> SweepOptions {
    // Each cell with its traces, figures and page (as --traces --figures ask).
    SweepOptions {
        out,
        jobs,
        quiet: true,
        resume: false,
        figures: true,
        traces: true,
    }
}

#[test]
fn a_grid_runs_every_cell_into_its_folder_with_summary_table_and_heat_map() {
    let dir = temp_dir("grid");
    let sweep = load_sweep(&grid_sweep(&dir)).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(sweep.cells.len(), 4);
    // The overrides reach the law; each cell runs the scenario's controller only.
    let first = &sweep.cells[0];
    assert_eq!(first.name, "kp=5_kv=0.5");
    let controllers = first.scenario_run.controllers();
    assert_eq!(controllers.len(), 1, "variants are dropped");
    assert_eq!(controllers[0].law.kp, OutputGain::Uniform(5.0));
    assert_eq!(controllers[0].law.kv, OutputGain::Uniform(0.5));
    assert_eq!(first.scenario_run.stop_rule().max_iterations, 2);
    assert!(first.scenario_run.baseline().is_none());

    let out = dir.join("out");
    let summary = run_sweep(&sweep, &options(out.clone(), 2)).unwrap_or_else(|e| panic!("{e:#}"));
    assert!(summary.complete);
    let json = read_json(&out.join("summary.json"));
    assert_eq!(json["complete"], true);
    assert_eq!(json["jobs"], 2);
    assert!(json["wall_time"].as_f64().is_some_and(|t| t > 0.0));
    let cells = json["cells"].as_array().expect("cells");
    assert_eq!(cells.len(), 4);
    let names: Vec<&str> = cells
        .iter()
        .map(|c| c["cell"].as_str().expect("name"))
        .collect();
    assert_eq!(
        names,
        ["kp=5_kv=0.5", "kp=5_kv=1", "kp=20_kv=0.5", "kp=20_kv=1"]
    );
    for c in cells {
        assert_eq!(c["done"], true);
        assert_eq!(c["iterations"], 2);
        assert!(c["error"].is_null(), "{c}");
        let folder = out.join(c["folder"].as_str().expect("folder"));
        let run = read_json(&folder.join("summary.json"));
        assert_eq!(run["runs"].as_array().map(Vec::len), Some(1));
        assert!(run["pd_baseline"].is_null());
        let last = run["runs"][0]["per_iteration"][1]["rms"]
            .as_f64()
            .expect("rms");
        assert_eq!(
            c["final_rms"].as_f64(),
            Some(last),
            "the cell's own figures"
        );
        assert!(folder.join("traces/ilc/iteration-01.csv").exists());
        assert!(folder.join("figures/rms.svg").exists() && folder.join("index.html").exists());
        assert!(folder.join("scenario.ron").exists(), "the cell's own file");
        // Not converged in two trials at 0.005: no j reached the tolerance.
        assert_eq!(c["converged"], false);
        assert!(c["iterations_to_tolerance"].is_null());
    }
    assert_eq!(cells[2]["overrides"]["controller.kp"], 20.0);
    assert_eq!(cells[2]["overrides"]["controller.kv"], 0.5);
    // A higher K_P learns faster on Track (the error after the first update is lower).
    let rms = |i: usize| cells[i]["final_rms"].as_f64().expect("rms");
    assert!(rms(2) < rms(0), "{} vs {}", rms(2), rms(0));

    let table = std::fs::read_to_string(out.join("table.md")).expect("table");
    assert!(
        table.contains("| controller.kp ↓ controller.kv → | 0.5 | 1 |"),
        "{table}"
    );
    let rows: Vec<&str> = table
        .lines()
        .filter(|l| l.starts_with("| 5 |") || l.starts_with("| 20 |"))
        .collect();
    assert_eq!(rows.len(), 2, "{table}");
    assert!(
        rows.iter().all(|r| r.matches("RMS").count() == 2),
        "{table}"
    );

    let png = std::fs::read(out.join("heatmap-track.png")).expect("png");
    assert!(png.starts_with(b"\x89PNG\r\n\x1a\n"));
    let svg = std::fs::read_to_string(out.join("heatmap-track.svg")).expect("svg");
    assert!(
        svg.contains("<rect") && svg.contains("controller.kv"),
        "the cells and the axes"
    );
    assert!(!svg.contains('✗'), "no cell failed");
    let page = std::fs::read_to_string(out.join("index.html")).expect("the sweep's page");
    assert!(
        page.contains("<table>") && page.contains("<svg"),
        "table and heat map"
    );
}

#[test]
fn one_job_and_two_jobs_give_the_same_numbers() {
    let dir = temp_dir("jobs");
    let sweep = load_sweep(&grid_sweep(&dir)).unwrap_or_else(|e| panic!("{e}"));
    let one = run_sweep(&sweep, &options(dir.join("one"), 1)).unwrap_or_else(|e| panic!("{e:#}"));
    let two = run_sweep(&sweep, &options(dir.join("two"), 2)).unwrap_or_else(|e| panic!("{e:#}"));
    assert_eq!((one.jobs, two.jobs), (1, 2));
    for (a, b) in one.cells.iter().zip(&two.cells) {
        assert_eq!(a.cell, b.cell);
        assert_eq!(a.final_rms, b.final_rms, "{}", a.cell);
        assert_eq!(a.final_error, b.final_error, "{}", a.cell);
        assert_eq!(a.iterations, b.iterations);
        assert_eq!(a.iterations_to_tolerance, b.iterations_to_tolerance);
    }
    let table = |d: &str| std::fs::read_to_string(dir.join(d).join("table.md")).expect("table");
    assert_eq!(table("one"), table("two"));
}

#[test]
fn cases_run_on_several_scenarios_and_a_failing_cell_is_recorded() {
    let dir = temp_dir("cases");
    let file = write(
        &dir,
        "cases",
        &format!(
            r#"Sweep(
    name: "cases",
    description: "two scenarios, three cases",
    scenarios: [{}, {}],
    set: {{"stop.max_iterations": 1}},
    cases: [
        (name: "nominal", set: {{}}),
        (name: "eq. (34)", set: {{"law": "paper"}}),
        (name: "pushed", set: {{"plant.initial_error": [100.0, 0.0, 0.0]}}),
    ],
    measure: Iterations,
)"#,
            scenario("track"),
            scenario("sim-2pcc")
        ),
    );
    let sweep = load_sweep(&file).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(sweep.scenarios, ["track", "sim-2pcc"]);
    assert_eq!(sweep.cells.len(), 6);
    // `law` makes the variant's settings the controller's.
    let law = |i: usize| sweep.cells[i].scenario_run.controllers()[0].law.clone();
    assert_eq!(
        law(1).kp,
        OutputGain::Uniform(25.0),
        "track's paper variant"
    );
    assert_eq!(
        law(4).kp,
        OutputGain::Uniform(50.0),
        "sim-2pcc's paper variant"
    );
    assert!(matches!(
        law(1).gain,
        ilc::LearningGain::Pointwise(ilc::PointwiseGain::Paper { zeta, .. }) if zeta == 0.5
    ));
    assert_eq!(law(1).acceleration_weight, 1.0);
    assert_eq!(
        law(0).acceleration_weight,
        0.0,
        "the nominal case keeps the controller"
    );

    let out = dir.join("out");
    let summary = run_sweep(&sweep, &options(out.clone(), 2)).unwrap_or_else(|e| panic!("{e:#}"));
    assert!(summary.complete, "a failed cell is a result");
    let failed: Vec<String> = summary
        .cells
        .iter()
        .filter(|c| c.error.is_some())
        .map(|c| format!("{}/{}", c.scenario, c.cell))
        .collect();
    assert_eq!(failed, ["sim-2pcc/pushed"]);
    let pushed = &summary.cells[5];
    assert!(
        pushed
            .error
            .as_deref()
            .is_some_and(|e| e.contains("trial failed")),
        "{pushed:?}"
    );
    assert!(out.join("cells/sim-2pcc/eq. (34)/summary.json").exists());

    let table = std::fs::read_to_string(out.join("table.md")).expect("table");
    assert!(
        table.contains("| scenario | nominal | eq. (34) | pushed |"),
        "{table}"
    );
    let row = |name: &str| {
        table
            .lines()
            .find(|l| l.starts_with(&format!("| {name} |")))
            .unwrap_or_else(|| panic!("no row {name}: {table}"))
            .to_owned()
    };
    assert_eq!(
        row("track").matches('✗').count(),
        3,
        "one trial converges nowhere"
    );
    assert!(
        row("sim-2pcc").contains("✗ (trial failed: iteration 0"),
        "{table}"
    );
    assert!(
        !out.join("heatmap-track.png").exists(),
        "cases have no heat map"
    );
}

#[test]
fn a_failed_cell_is_grey_in_the_heat_map() {
    let dir = temp_dir("grey");
    let file = write(
        &dir,
        "grey",
        &format!(
            r#"Sweep(
    name: "grey",
    scenarios: [{}],
    set: {{"stop.max_iterations": 1}},
    axes: [
        (field: "plant.initial_error", values: [[0.0, 0.0, 0.0], [100.0, 0.0, 0.0]]),
        (field: "plant.seed", values: [3]),
    ],
)"#,
            scenario("sim-2pcc")
        ),
    );
    let sweep = load_sweep(&file).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(sweep.cells[1].name, "initial_error=100,0,0_seed=3");
    let out = dir.join("out");
    let summary = run_sweep(&sweep, &options(out.clone(), 2)).unwrap_or_else(|e| panic!("{e:#}"));
    assert!(summary.cells[0].error.is_none() && summary.cells[1].error.is_some());
    let svg = std::fs::read_to_string(out.join("heatmap-sim-2pcc.svg")).expect("svg");
    assert!(
        svg.contains('✗') && svg.contains("stopped (error)"),
        "the failed cell is marked"
    );
    assert!(out.join("heatmap-sim-2pcc.png").exists());
}

/// The error of loading a sweep over Track whose grid sets `field` to `value` (RON).
fn error_of(dir: &Path, name: &str, field: &str, value: &str) -> String {
    let file = write(
        dir,
        name,
        &format!(
            r#"Sweep(name: "{name}", scenarios: [{}], axes: [(field: "{field}", values: [{value}])])"#,
            scenario("track")
        ),
    );
    load_sweep(&file)
        .map(|_| ())
        .expect_err("a bad override")
        .to_string()
}

#[test]
fn bad_overrides_fail_before_anything_runs_and_name_the_file_and_field() {
    let dir = temp_dir("errors");
    for (name, field, value, says) in [
        (
            "unknown",
            "controller.kpp",
            "1.0",
            "unknown field \"controller.kpp\"",
        ),
        (
            "kind",
            "controller.kp",
            "\"high\"",
            "takes a number or a list of numbers",
        ),
        (
            "kind-name",
            "stop.tolerance",
            "\"tight\"",
            "takes a number > 0, or a list of numbers > 0",
        ),
        (
            "tolerance-length",
            "stop.tolerance",
            "[0.1, 0.2]",
            "stop.tolerance has 2 entries, the robot's output has 3 components",
        ),
        ("variant", "law", "\"papr\"", "no variant \"papr\""),
        (
            "gain-syntax",
            "controller.gain",
            "\"NormOptimal(r: )\"",
            "controller.gain \"NormOptimal(r: )\": Unexpected char",
        ),
        (
            "gain-weights",
            "controller.gain",
            "\"NormOptimal(r: [1.0, 1.0])\"",
            "r has 2 weights, the controller input has 3",
        ),
        ("law-kind", "law", "2.0", "not the number 2"),
        (
            "scale",
            "plant.scale.kappa",
            "0.0",
            "takes a number > 0, got 0",
        ),
        (
            "scale-negative",
            "plant.scale.tendon_radius",
            "-1.0",
            "got -1",
        ),
        (
            "iterations",
            "stop.max_iterations",
            "2.5",
            "a whole number >= 1",
        ),
        ("noise", "plant.measurement_noise", "-0.1", ">= 0"),
        ("length", "controller.kv", "[1.0, 2.0]", "kv has 2 entries"),
    ] {
        let err = error_of(&dir, name, field, value);
        assert!(err.contains(&format!("{name}.ron")), "{name}: {err}");
        assert!(err.contains(field), "{name}: names the field: {err}");
        assert!(err.contains(says), "{name}: {err}");
    }
}

#[test]
fn a_cell_error_about_an_overridden_field_names_no_line_of_the_scenario() {
    let dir = temp_dir("cell-location");
    let robot = repo().join("scenarios/robots/rig-delta-pcc.ron");
    // The base file's noise (line 5) is valid; the cell's two values are not.
    let base = format!(
        "Scenario(\n  name: \"noisy\",\n  robot: {robot:?},\n  reference: MinimumJerk(from: [-0.05, 0.01, 0.0], to: [0.15, 0.2, -5e-3], duration: 2.0),\n  plant: (measurement_noise: 0.001),\n  controller: (kp: 15.0, kv: 0.5, initial_guess: Zero),\n)\n"
    );
    let scenario = write(&dir, "noisy", &base);
    load_scenario(&scenario).expect("the base scenario loads");
    let sweep = write(
        &dir,
        "cell",
        &format!(
            r#"Sweep(name: "cell", scenarios: [{scenario:?}], axes: [(field: "plant.measurement_noise", values: [[0.1, 0.1]])])"#
        ),
    );
    let err = load_sweep(&sweep)
        .map(|_| ())
        .expect_err("2 of 3")
        .to_string();
    assert!(
        err.contains("plant.measurement_noise = 0.1,0.1")
            && err.contains("noisy.ron: plant.measurement_noise has 2 entries"),
        "names the override and the scenario, at no line: {err}"
    );
    // The same value in the scenario file itself is located.
    let file = write(&dir, "located", &base.replace("0.001", "[0.1, 0.1]"));
    let err = load_scenario(&file).expect_err("2 of 3").to_string();
    assert!(
        err.contains("located.ron:5:11: plant.measurement_noise"),
        "{err}"
    );
}

#[test]
fn the_sweep_file_itself_is_checked() {
    let dir = temp_dir("file");
    let track = scenario("track");
    let cases = |body: &str| format!(r#"Sweep(name: "x", scenarios: [{track}], {body})"#);
    for (name, text, says) in [
        (
            "syntax",
            format!("Sweep(\n  name: \"x\",\n  scenarios: [{track}],\n  cases: [(name: \"a\"],\n)"),
            "syntax.ron:4:",
        ),
        (
            "typo",
            format!("Sweep(\n  name: \"x\",\n  scenaros: [{track}],\n)"),
            "typo.ron:3:",
        ),
        (
            "both",
            cases(r#"axes: [(field: "plant.seed", values: [1])], cases: [(name: "a")]"#),
            "exactly one of axes",
        ),
        ("neither", cases(""), "exactly one of axes"),
        (
            "no-values",
            cases(r#"axes: [(field: "plant.seed", values: [])]"#),
            "has no values",
        ),
        (
            "twice",
            cases(r#"axes: [(field: "plant.seed", values: [1, 1.0])]"#),
            "lists 1 twice",
        ),
        (
            "same-axis",
            cases(
                r#"axes: [(field: "plant.seed", values: [1]), (field: "plant.seed", values: [2])]"#,
            ),
            "given twice",
        ),
        (
            "case-names",
            cases(r#"cases: [(name: "a"), (name: "a")]"#),
            "\"a\" is used twice",
        ),
        (
            "folder",
            cases(r#"cases: [(name: "a/b")]"#),
            "plain folder name",
        ),
        (
            "set-twice",
            cases(r#"cases: [(name: "a", set: {"plant.seed": 1, "plant.seed": 2})]"#),
            "set twice",
        ),
        (
            "value",
            cases(r#"axes: [(field: "plant.seed", values: [true])]"#),
            "a number, a list of numbers or a name",
        ),
        (
            "missing-scenario",
            r#"Sweep(name: "x", scenarios: ["nowhere.ron"], cases: [(name: "a")])"#.to_owned(),
            "nowhere.ron",
        ),
    ] {
        let file = write(&dir, name, &text);
        let err = load_sweep(&file).map(|_| ()).expect_err(name).to_string();
        assert!(err.contains(&format!("{name}.ron")), "{name}: {err}");
        assert!(err.contains(says), "{name}: {err}");
    }
}

#[test]
fn overrides_set_the_typed_scenario() {
    let track = load_scenario(&repo().join("scenarios/track.ron")).expect("track");
    let mut spec = track.spec.clone();
    assert!(spec.plant.scale.is_none());
    apply_override(&mut spec, "plant.scale.kappa", &SweepValue::Number(0.7)).expect("kappa");
    let scale = spec.plant.scale.expect("created");
    assert_eq!(
        [
            scale.kappa.0,
            scale.mass.0,
            scale.damping.0,
            scale.kappa_dl.0,
            scale.tendon_radius.0
        ],
        [0.7, 1.0, 1.0, 1.0, 1.0]
    );
    apply_override(&mut spec, "plant.scale.mass", &SweepValue::Number(1.2)).expect("mass");
    let scale = spec.plant.scale.expect("kept");
    assert_eq!((scale.kappa.0, scale.mass.0), (0.7, 1.2), "factors add up");
    for (field, value) in [
        ("controller.kp", SweepValue::List(vec![1.0, 2.0, 3.0])),
        ("controller.acceleration_weight", SweepValue::Number(0.5)),
        ("controller.q_filter_hz", SweepValue::Number(4.0)),
        ("controller.pretension", SweepValue::Number(2.0)),
        ("stop.max_iterations", SweepValue::Number(3.0)),
        ("stop.tolerance", SweepValue::Number(0.01)),
        (
            "plant.measurement_noise",
            SweepValue::List(vec![1e-3, 1e-3, 0.0]),
        ),
        ("plant.actuator_noise", SweepValue::Number(0.05)),
        (
            "plant.initial_error",
            SweepValue::List(vec![0.01, 0.0, 0.0]),
        ),
        ("plant.seed", SweepValue::Number(7.0)),
    ] {
        apply_override(&mut spec, field, &value).unwrap_or_else(|e| panic!("{field}: {e}"));
    }
    assert_eq!(spec.controller.kp.component(2), 3.0);
    assert_eq!(spec.controller.acceleration_weight, 0.5);
    assert_eq!(spec.controller.q_filter_hz, Some(4.0));
    assert_eq!(spec.controller.pretension, Some(2.0));
    assert_eq!(
        (spec.stop.max_iterations, &spec.stop.tolerance),
        (3, &softilc_files::GainValue::Uniform(0.01))
    );
    assert_eq!(spec.plant.measurement_noise.component(0), 1e-3);
    assert_eq!(spec.plant.actuator_noise, 0.05);
    assert_eq!(spec.plant.initial_error, [0.01, 0.0, 0.0]);
    assert_eq!(spec.plant.seed, 7);
    apply_override(
        &mut spec,
        "controller.q_filter_hz",
        &SweepValue::Name("off".into()),
    )
    .expect("off");
    assert_eq!(spec.controller.q_filter_hz, None);
    // "ilc" keeps the controller; a variant replaces what it sets.
    apply_override(&mut spec, "law", &SweepValue::Name("ilc".into())).expect("ilc");
    assert_eq!(spec.controller.kp.component(0), 1.0);
    apply_override(&mut spec, "law", &SweepValue::Name("paper".into())).expect("paper");
    assert_eq!(spec.controller.kp.component(0), 25.0);
    assert_eq!(spec.controller.acceleration_weight, 1.0);
    // A failed override leaves the field as it was.
    let before = spec.stop.tolerance.clone();
    assert!(apply_override(&mut spec, "stop.tolerance", &SweepValue::Number(f64::NAN)).is_err());
    let negative = SweepValue::List(vec![0.01, -1.0, 0.01]);
    assert!(apply_override(&mut spec, "stop.tolerance", &negative).is_err());
    assert_eq!(spec.stop.tolerance, before);
    // One tolerance per output component.
    let per_component = SweepValue::List(vec![0.01, 0.01, 1e-3]);
    apply_override(&mut spec, "stop.tolerance", &per_component).expect("a list");
    assert_eq!(
        spec.stop.tolerance,
        softilc_files::GainValue::PerOutput(vec![0.01, 0.01, 1e-3])
    );
}

#[test]
fn every_shipped_sweep_loads_and_is_named_after_its_file() {
    let dir = repo().join("scenarios/sweeps");
    let mut count = 0;
    for entry in std::fs::read_dir(&dir).expect("scenarios/sweeps") {
        let path = entry.expect("entry").path();
        if path.extension().is_none_or(|x| x != "ron") {
            continue;
        }
        let sweep = load_sweep(&path).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(
            Some(sweep.spec.name.as_str()),
            path.file_stem().and_then(|x| x.to_str())
        );
        assert!(!sweep.cells.is_empty());
        count += 1;
    }
    assert!(count >= 1);
    let gains = load_sweep(&dir.join("track-gains.ron")).expect("track-gains");
    assert_eq!(gains.cells.len(), 25, "5 K_P × 5 K_V");
    assert!(
        gains.cells.iter().any(|c| c.name == "kp=10_kv=0.5"),
        "the shipped gains are a cell"
    );
}

fn softilc() -> Command {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_softilc"));
    cmd.current_dir(repo());
    cmd
}

#[test]
fn softilc_sweep_runs_a_sweep_and_reports_bad_files() {
    let dir = temp_dir("cli");
    let file = write(
        &dir,
        "cli",
        &format!(
            r#"Sweep(
    name: "cli",
    scenarios: [{}],
    set: {{"stop.max_iterations": 1}},
    axes: [(field: "controller.kp", values: [5.0, 10.0])],
)"#,
            scenario("track")
        ),
    );
    let out = dir.join("out");
    let run = softilc()
        .arg("sweep")
        .arg(&file)
        .arg("--out")
        .arg(&out)
        .args(["--jobs", "2"])
        .output()
        .expect("runs");
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert!(run.status.success(), "{stderr}");
    assert!(
        stderr.contains("[2/2]") && stderr.contains("2 cells"),
        "{stderr}"
    );
    let summary = read_json(&out.join("summary.json"));
    assert_eq!(summary["complete"], true);
    assert_eq!(summary["cells"].as_array().map(Vec::len), Some(2));
    let table = std::fs::read_to_string(out.join("table.md")).expect("table");
    assert!(
        table.contains("| controller.kp | result |"),
        "one axis: a row per cell: {table}"
    );
    assert!(
        !out.join("heatmap-track.svg").exists(),
        "one axis: no heat map"
    );

    let quiet = softilc()
        .arg("sweep")
        .arg(&file)
        .arg("--out")
        .arg(dir.join("quiet"))
        .args(["--jobs", "1", "--quiet"])
        .output()
        .expect("runs");
    assert!(quiet.status.success());
    assert!(
        quiet.stderr.is_empty(),
        "{}",
        String::from_utf8_lossy(&quiet.stderr)
    );

    let zero = softilc()
        .arg("sweep")
        .arg(&file)
        .arg("--out")
        .arg(dir.join("zero"))
        .args(["--jobs", "0"])
        .output()
        .expect("runs");
    assert!(!zero.status.success());
    assert!(String::from_utf8_lossy(&zero.stderr).contains("--jobs must be at least 1"));

    let bad = write(
        &dir,
        "bad",
        &format!(
            r#"Sweep(name: "bad", scenarios: [{}], cases: [(name: "a", set: {{"controller.kp": "x"}})])"#,
            scenario("track")
        ),
    );
    let failed = softilc()
        .arg("sweep")
        .arg(&bad)
        .arg("--out")
        .arg(dir.join("bad-out"))
        .output()
        .expect("runs");
    let stderr = String::from_utf8_lossy(&failed.stderr);
    assert!(!failed.status.success());
    assert!(
        stderr.contains("bad.ron") && stderr.contains("controller.kp"),
        "{stderr}"
    );
    assert!(
        !dir.join("bad-out").exists(),
        "nothing runs before every cell is checked"
    );
}

#[test]
fn a_case_applies_only_to_the_scenarios_it_names_and_the_others_read_not_applicable() {
    let dir = temp_dir("only");
    let text = format!(
        r#"Sweep(
    name: "only",
    scenarios: [{}, {}],
    set: {{"stop.max_iterations": 1}},
    cases: [
        (name: "nominal", set: {{}}),
        (name: "radius", set: {{"plant.scale.tendon_radius": 0.9}}, only: ["track"]),
    ],
)"#,
        scenario("track"),
        scenario("sim-2pcc")
    );
    let sweep = load_sweep(&write(&dir, "only", &text)).unwrap_or_else(|e| panic!("{e}"));
    let names: Vec<(String, String)> = sweep
        .cells
        .iter()
        .map(|c| (c.scenario.clone(), c.name.clone()))
        .collect();
    assert_eq!(names.len(), 3, "{names:?}");
    assert!(!names.contains(&("sim-2pcc".into(), "radius".into())));
    let out = dir.join("out");
    run_sweep(&sweep, &options(out.clone(), 2)).unwrap_or_else(|e| panic!("{e:#}"));
    let table = std::fs::read_to_string(out.join("table.md")).expect("table");
    let row = table
        .lines()
        .find(|l| l.starts_with("| sim-2pcc"))
        .expect("2PCC row");
    assert!(row.trim_end().ends_with("| n/a |"), "{row}");
    // Without `only`, the radius of a robot without tendons is an error naming the field.
    let err = load_sweep(&write(
        &dir,
        "everywhere",
        &text.replace(r#", only: ["track"]"#, ""),
    ))
    .map(|_| ())
    .expect_err("2PCC has no tendons")
    .to_string();
    assert!(
        err.contains("tendon_radius") && err.contains("no tendons"),
        "{err}"
    );
    let err = load_sweep(&write(
        &dir,
        "unknown",
        &text.replace(r#"["track"]"#, r#"["trak"]"#),
    ))
    .map(|_| ())
    .expect_err("no such scenario")
    .to_string();
    assert!(err.contains("trak"), "{err}");
}
