//! What a run's observer hears, and when: every trial after it is on disk, each controller's
//! end after its last trial, the run's end last; the PD baseline first when a controller
//! starts from its trial.

use softilc_experiment::{RunObserver, RunOptions, Scenario, load_scenario, run_scenario};
use softilc_files::{RunTraces, Summary};
use std::path::{Path, PathBuf};
use std::sync::Mutex;

/// Records every event as a line; checks at each trial that the summary on disk holds it.
#[derive(Default)]
struct Recorder {
    events: Mutex<Vec<String>>,
}

impl Recorder {
    fn push(&self, event: String) {
        self.events.lock().expect("not poisoned").push(event);
    }

    fn events(&self) -> Vec<String> {
        self.events.lock().expect("not poisoned").clone()
    }
}

impl RunObserver for Recorder {
    fn controller_started(&self, _: &Scenario, controller: &str, budget: usize) {
        self.push(format!("start {controller} {budget}"));
    }

    fn iteration(&self, scenario: &Scenario, controller: &str, report: &ilc::IterationReport) {
        let out = scenario.path.parent().expect("folder").join("out");
        let text = std::fs::read_to_string(out.join("summary.json")).expect("summary on disk");
        let summary: Summary = serde_json::from_str(&text).expect("a whole summary");
        let run = summary
            .runs
            .iter()
            .find(|r| r.controller == controller)
            .expect("the controller's run");
        assert_eq!(
            run.per_iteration.len(),
            report.iteration + 1,
            "trial {} of {controller} is on disk before the observer hears of it",
            report.iteration
        );
        let trace = out
            .join("traces")
            .join(controller)
            .join(format!("iteration-{:02}.csv", report.iteration));
        assert!(trace.exists(), "{} is written first", trace.display());
        self.push(format!("trial {controller} {}", report.iteration));
    }

    fn note(&self, line: &str) {
        if line.contains(" pd ") {
            self.push("pd".to_owned());
        }
    }

    fn controller_finished(&self, _: &Scenario, controller: &str, _: &Path, summary: &Summary) {
        let run = summary.runs.iter().find(|r| r.controller == controller);
        let trials = run.map_or(0, |r| r.iterations);
        self.push(format!("end {controller} {trials}"));
    }

    fn run_finished(&self, _: &Scenario, _: &Path, summary: &Summary, traces: Option<&RunTraces>) {
        assert!(summary.complete, "the last save says complete");
        let traces = traces.expect("a run that succeeded has its last trials");
        assert_eq!(
            traces.last.as_ref().map(|t| t.time.len()),
            Some(traces.reference.time.len()),
            "the last trial has a sample per reference sample"
        );
        self.push("done".to_owned());
    }
}

fn temp_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("softilc-observer-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("temp dir");
    dir
}

/// A one-segment arm reaching over 1 s, three trials at most, a PD baseline and one variant.
fn scenario(dir: &Path, guess: &str) -> Scenario {
    std::fs::write(
        dir.join("arm.ron"),
        r#"Robot(
    name: "arm", gravity: (0.0, 0.0, -9.81),
    segments: [(parametrization: DeltaPcc(d_delta: 1.0), length: 0.098, mass: 0.1,
                inertia: (3e-5, 3e-5, 0.0), kappa: 10.0, kappa_dl: 2000.0, d: 0.5, d_dl: 20.0)],
    actuation: TipTendons(radius: 0.02),
)"#,
    )
    .expect("robot file");
    let text = format!(
        r#"Scenario(
    name: "reach", robot: "arm.ron",
    reference: MinimumJerk(from: [0.0, 0.0, 0.0], to: [0.1, 0.0, 0.0], duration: 1.0),
    controller: (initial_guess: {guess}),
    variants: [(name: "slow", gain: ModelInverse(zeta: 0.5))],
    baseline: (kp: 5.0, kv: 0.5),
    stop: (tolerance: 1e-9, max_iterations: 3),
)"#
    );
    std::fs::write(dir.join("reach.ron"), text).expect("scenario file");
    load_scenario(&dir.join("reach.ron")).expect("a valid scenario")
}

fn run(name: &str, guess: &str) -> Vec<String> {
    let dir = temp_dir(name);
    let scenario = scenario(&dir, guess);
    let recorder = Recorder::default();
    let summary = run_scenario(
        &scenario,
        &RunOptions::simulated(dir.join("out")),
        &recorder,
    )
    .expect("the run succeeds");
    assert_eq!(summary.runs.len(), 2, "the controller and its variant");
    assert!(summary.pd_baseline.is_some());
    let _ = std::fs::remove_dir_all(&dir);
    recorder.events()
}

/// `events` restricted to one controller's.
fn of<'a>(events: &'a [String], controller: &str) -> Vec<&'a str> {
    events
        .iter()
        .filter(|e| e.split(' ').nth(1) == Some(controller))
        .map(String::as_str)
        .collect()
}

#[test]
fn every_controller_is_heard_start_trials_end_and_the_run_ends_last() {
    let events = run("order", "ModelBased");
    for controller in ["ilc", "slow"] {
        assert_eq!(
            of(&events, controller),
            [
                format!("start {controller} 3"),
                format!("trial {controller} 0"),
                format!("trial {controller} 1"),
                format!("trial {controller} 2"),
                format!("end {controller} 3"),
            ],
            "{events:?}"
        );
    }
    assert_eq!(events.iter().filter(|e| *e == "pd").count(), 1);
    assert_eq!(
        events.last().map(String::as_str),
        Some("done"),
        "{events:?}"
    );
}

#[test]
fn a_controller_that_starts_from_the_baseline_runs_after_it() {
    let events = run("baseline-first", "Baseline");
    let pd = events.iter().position(|e| e == "pd").expect("the PD trial");
    let first_start = events
        .iter()
        .position(|e| e.starts_with("start "))
        .expect("a controller");
    assert!(pd < first_start, "{events:?}");
}
