//! Failures that show: `softilc run`'s exit status says converged (0), error (1) or finished
//! but not converged (3); every controller's error is on stderr with its name, also with
//! `--quiet`; `softilc check` refuses what a run would refuse before its first trial; a
//! missing file is named by its kind, with its cause once.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn softilc() -> Command {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_softilc"));
    cmd.current_dir(repo());
    cmd
}

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn temp_dir(tag: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("softilc-failures-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("temp dir");
    dir
}

fn robot(file: &str) -> String {
    repo()
        .join("scenarios/robots")
        .join(file)
        .display()
        .to_string()
}

/// A 0.3 s reach of the paper's 2PCC (directly driven: no tendon map), learned by
/// norm-optimal ILC: RMS 0.134 at j = 0, 0.006 at j = 1 (tolerance 0.01), 0.3 s of CPU.
fn reach(max_iterations: usize, extra: &str) -> String {
    format!(
        r#"Scenario(
    name: "reach",
    description: "a short 2PCC reach",
    robot: "{}",
    reference: MinimumJerk(from: [0.0, 0.02, 0.0], to: [0.1, 0.2, -0.005], duration: 0.3),
    controller: (gain: NormOptimal(q: [1.0, 1.0, 1e4]), kp: [10.0, 10.0, 500.0], kv: [0.5, 0.5, 5.0], initial_guess: Zero),
    stop: (tolerance: 0.01, max_iterations: {max_iterations}),
    simulation: (pcc_min_bend: 1e-8),
    {extra}
)"#,
        robot("two-pcc-upright.ron")
    )
}

fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
    let path = dir.join(name);
    std::fs::write(&path, text).expect("write scenario");
    path
}

fn run(scenario: &Path, out: &Path) -> Output {
    softilc()
        .arg("run")
        .arg(scenario)
        .arg("--out")
        .arg(out)
        .arg("--quiet")
        .output()
        .expect("softilc runs")
}

fn check(scenario: &Path) -> Output {
    softilc()
        .arg("check")
        .arg(scenario)
        .output()
        .expect("softilc runs")
}

fn stderr(out: &Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

#[test]
fn the_exit_status_says_converged_not_converged_or_error() {
    let dir = temp_dir("status");
    let converged = run(&write(&dir, "ok.ron", &reach(8, "")), &dir.join("ok"));
    assert_eq!(converged.status.code(), Some(0), "{}", stderr(&converged));
    // One trial, RMS 0.134 > 0.01: every trial ran, none met the tolerance.
    let one = run(&write(&dir, "one.ron", &reach(1, "")), &dir.join("one"));
    assert_eq!(one.status.code(), Some(3), "{}", stderr(&one));
    let summary = std::fs::read_to_string(dir.join("one/summary.json")).expect("summary");
    let summary: serde_json::Value = serde_json::from_str(&summary).expect("json");
    assert_eq!(summary["runs"][0]["converged"], false);
    assert_eq!(summary["runs"][0]["iterations"], 1);
    let missing = run(&dir.join("missing.ron"), &dir.join("missing"));
    assert_eq!(missing.status.code(), Some(1), "{}", stderr(&missing));
    // clap's own usage error keeps its 2, apart from every outcome.
    let usage = softilc().args(["run"]).output().expect("softilc runs");
    assert_eq!(usage.status.code(), Some(2));
    let help = softilc()
        .args(["run", "--help"])
        .output()
        .expect("softilc runs");
    let help = String::from_utf8_lossy(&help.stdout);
    assert!(
        help.contains("Exit status") && help.contains("3  softilc run"),
        "{help}"
    );
}

/// The only controller's first trial fails (the 2PCC starts at θ = 0, the Pcc singularity):
/// the run is an error, said on stderr with the controller's name even with `--quiet`.
#[test]
fn a_controller_that_fails_in_its_first_trial_is_an_error_named_on_stderr() {
    let dir = temp_dir("first-trial");
    let text = reach(3, "").replace("from: [0.0, 0.02, 0.0]", "from: [0.0, 0.0, 0.0]");
    let out = run(&write(&dir, "singular.ron", &text), &dir.join("out"));
    let err = stderr(&out);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(
        err.contains("reach") && err.contains("ilc") && err.contains("Pcc singularity"),
        "{err}"
    );
    assert!(!err.contains("converged"), "{err}");
}

/// A variant is a comparison: its error is said with its name, the status is the scenario's
/// controller's (which converged).
#[test]
fn a_variant_that_diverges_is_named_and_leaves_the_status_to_the_controller() {
    let dir = temp_dir("variant");
    let text = reach(
        8,
        r#"variants: [(name: "wild", gain: Identity, kp: 1e5, kv: 0.0)],"#,
    );
    let out = run(&write(&dir, "variant.ron", &text), &dir.join("out"));
    let err = stderr(&out);
    assert_eq!(out.status.code(), Some(0), "{err}");
    let line = err
        .lines()
        .find(|l| l.contains("wild"))
        .unwrap_or_else(|| panic!("the variant's error is on stderr: {err}"));
    assert!(line.contains("error: trial failed: iteration "), "{line}");
    assert!(!err.lines().any(|l| l.contains(" ilc ")), "{err}");
}

/// Eq. (25) for a tip path that no configuration reaches (1 m above an arm of 0.098 m):
/// `check` refuses it as `run` does, before any trial, naming the controller and the field.
#[test]
fn check_refuses_an_initial_guess_that_cannot_be_built_as_run_does() {
    let dir = temp_dir("guess");
    let text = format!(
        r#"Scenario(
    name: "far",
    description: "a tip path out of reach, from eq. (25)",
    robot: "{}",
    reference: MinimumJerk(from: [0.0, 0.0, 0.098], to: [0.0, 0.0, 1.0], duration: 1.0),
    initial_q: [0.0, 0.0, 0.0],
    controller: (gain: NormOptimal(q: 1e4, r: [1e-3, 1e-3, 1e-6]), kp: 0.0, kv: 0.0, initial_guess: Zero),
    variants: [(name: "eq25", initial_guess: ModelBased)],
    stop: (tolerance: 0.001, max_iterations: 2),
)"#,
        robot("rig-delta-pcc-tip.ron")
    );
    let path = write(&dir, "far.ron", &text);
    // The reference (line 5, column 5) leaves the workspace, so eq. (25) has no `q_d`.
    let located = format!(
        "{}:5:5: initial_guess: ModelBased: the reference leaves the workspace at t = ",
        path.display()
    );
    let checked = check(&path);
    let err = stderr(&checked);
    assert_eq!(checked.status.code(), Some(1), "{err}");
    assert!(err.contains(&located), "{err}");
    let out = run(&path, &dir.join("out"));
    let err = stderr(&out);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(err.contains(&located), "{err}");
    assert!(
        !dir.join("out/traces/ilc/iteration-00.csv").exists(),
        "no trial ran"
    );
}

/// A Q-filter above Nyquist was left out without a word; now both commands refuse it.
#[test]
fn a_q_filter_above_nyquist_is_refused_by_check_and_run() {
    let dir = temp_dir("q-filter");
    let text = reach(2, "").replace(
        "initial_guess: Zero",
        "initial_guess: Zero, q_filter_hz: 80.0",
    );
    let path = write(&dir, "filter.ron", &text);
    for out in [check(&path), run(&path, &dir.join("out"))] {
        let err = stderr(&out);
        assert_eq!(out.status.code(), Some(1), "{err}");
        assert!(
            err.contains("controller.q_filter_hz: 80 Hz")
                && err.contains("Nyquist frequency 50 Hz"),
            "{err}"
        );
    }
}

/// Each level names its own file kind, and the cause appears once.
#[test]
fn a_missing_file_is_named_by_its_kind_with_its_cause_once() {
    let dir = temp_dir("missing");
    let cause = "No such file or directory";
    let out = run(Path::new("nope.ron"), &dir.join("out"));
    let err = stderr(&out);
    assert!(
        err.contains("cannot read scenario file nope.ron: "),
        "{err}"
    );
    assert_eq!(err.matches(cause).count(), 1, "{err}");
    let text = reach(2, "").replace(&robot("two-pcc-upright.ron"), "robots/none.ron");
    let scenario = write(&dir, "no-robot.ron", &text);
    let err = stderr(&check(&scenario));
    let robot_path = dir.join("robots/none.ron");
    assert!(
        err.contains(&format!(
            "{}: cannot read robot file {}: ",
            scenario.display(),
            robot_path.display()
        )),
        "{err}"
    );
    assert_eq!(err.matches(cause).count(), 1, "{err}");
    let sweep = write(
        &dir,
        "sweep.ron",
        r#"Sweep(name: "s", description: "d", scenarios: ["gone.ron"], cases: [(name: "a", set: {})])"#,
    );
    let out = softilc()
        .arg("sweep")
        .arg(&sweep)
        .arg("--out")
        .arg(dir.join("sweep"))
        .output()
        .expect("softilc runs");
    let err = stderr(&out);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(
        err.contains(&format!(
            "{}: cannot read scenario file {}: ",
            sweep.display(),
            dir.join("gone.ron").display()
        )),
        "{err}"
    );
    assert_eq!(err.matches(cause).count(), 1, "{err}");
}

/// A sweep's cells that do not converge are its findings (exit 0); a cell that ran no trial
/// is an error, said on stderr with `--quiet` too.
#[test]
fn a_sweep_exits_with_an_error_only_for_a_cell_that_ran_no_trial() {
    let dir = temp_dir("sweep");
    write(&dir, "reach.ron", &reach(1, ""));
    let singular = reach(1, "")
        .replace("name: \"reach\"", "name: \"singular\"")
        .replace("from: [0.0, 0.02, 0.0]", "from: [0.0, 0.0, 0.0]");
    write(&dir, "singular.ron", &singular);
    let sweep = |name: &str, scenario: &str| {
        let file = write(
            &dir,
            &format!("{name}.ron"),
            &format!(
                r#"Sweep(name: "{name}", description: "d", scenarios: ["{scenario}"], cases: [(name: "one", set: {{}})])"#
            ),
        );
        softilc()
            .arg("sweep")
            .arg(&file)
            .arg("--out")
            .arg(dir.join(name))
            .args(["--quiet", "--jobs", "1"])
            .output()
            .expect("softilc runs")
    };
    let findings = sweep("findings", "reach.ron");
    assert_eq!(findings.status.code(), Some(0), "{}", stderr(&findings));
    let broken = sweep("broken", "singular.ron");
    let err = stderr(&broken);
    assert_eq!(broken.status.code(), Some(1), "{err}");
    assert!(
        err.contains("cell singular one: error:") && err.contains("Pcc singularity"),
        "{err}"
    );
}
