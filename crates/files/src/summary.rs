//! The files a run writes: `summary.json` of a run, of a speed series and of a sweep; these
//! types are the schema (serialised by the runs, read back by the reports).

use crate::certificate::CertificateSummary;
use crate::samples::{MonteCarloSummary, Quantiles, SamplesSpec, wilson_interval};
use crate::scenario::LawSpec;
use crate::sweep::{Overrides, SweepMeasure, SweepValue};
use serde::{Deserialize, Serialize};

/// One cell in a sweep's `summary.json`.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct CellSummary {
    /// Scenario name.
    pub scenario: String,
    /// Cell name.
    pub cell: String,
    /// On a grid, the index of each axis' value; for cases, the case's index.
    #[serde(default)]
    pub index: Vec<usize>,
    /// Its run's folder, relative to the sweep's output folder.
    pub folder: String,
    /// Field → value.
    pub overrides: Overrides,
    /// Whether the run has ended (false while pending or running).
    pub done: bool,
    /// Whether the stopping tolerance was met.
    pub converged: bool,
    /// Trials run.
    pub iterations: usize,
    /// The first `j` whose stop measure (RMS or final error) is below the tolerance.
    pub iterations_to_tolerance: Option<usize>,
    /// The last trial's RMS error.
    pub final_rms: Option<f64>,
    /// The last trial's final-time error.
    pub final_error: Option<f64>,
    /// Why the run stopped early (diverged, a trial failed) or failed.
    pub error: Option<String>,
    /// The cell's wall time (s).
    pub seconds: Option<f64>,
}

impl CellSummary {
    /// A cell not run yet: named, placed, its overrides; no outcome.
    pub fn not_run(
        scenario: String,
        cell: String,
        index: Vec<usize>,
        folder: String,
        overrides: Overrides,
    ) -> CellSummary {
        CellSummary {
            scenario,
            cell,
            index,
            folder,
            overrides,
            done: false,
            converged: false,
            iterations: 0,
            iterations_to_tolerance: None,
            final_rms: None,
            final_error: None,
            error: None,
            seconds: None,
        }
    }

    /// The same cell, not run: its outcome cleared.
    pub fn cleared(&self) -> CellSummary {
        let c = self.clone();
        CellSummary::not_run(c.scenario, c.cell, c.index, c.folder, c.overrides)
    }
}

/// One axis in a sweep's `summary.json`.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct AxisSummary {
    /// The field.
    pub field: String,
    /// Its values.
    pub values: Vec<SweepValue>,
}

/// A sweep's `summary.json`, rewritten as each cell ends.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct SweepSummary {
    /// Sweep name.
    pub sweep: String,
    /// Its description.
    pub description: String,
    /// The sweep file.
    pub file: String,
    /// What the table and heat map show.
    pub measure: SweepMeasure,
    /// The overrides of every cell.
    pub set: Overrides,
    /// The grid's axes (empty for cases).
    pub axes: Vec<AxisSummary>,
    /// The cases' names (empty for a grid).
    pub cases: Vec<String>,
    /// A Monte Carlo sweep's samples: their count, seed and distributions.
    #[serde(default)]
    pub samples: Option<SamplesSpec>,
    /// A Monte Carlo sweep's result per scenario, over the cells that finished (all of them
    /// once `complete`; the table says when some have not).
    #[serde(default)]
    pub monte_carlo: Vec<MonteCarloSummary>,
    /// The scenarios' names.
    pub scenarios: Vec<String>,
    /// Every cell, in the sweep's order (not the order they finish).
    pub cells: Vec<CellSummary>,
    /// True once every cell has ended (false while running, or after an I/O failure).
    pub complete: bool,
    /// Cells run at once.
    pub jobs: usize,
    /// Wall time so far (s).
    pub wall_time: f64,
    /// Cells whose results were taken from their folders, not run (`--resume`, `collect`).
    #[serde(default)]
    pub reused: usize,
}

/// Each scenario's [`MonteCarloSummary`] from its cells (`cells` in the sweep's order).
pub fn monte_carlo(scenarios: &[String], cells: &[CellSummary]) -> Vec<MonteCarloSummary> {
    scenarios
        .iter()
        .map(|scenario| {
            let mine: Vec<&CellSummary> =
                cells.iter().filter(|c| c.scenario == *scenario).collect();
            let finished: Vec<&&CellSummary> = mine.iter().filter(|c| c.done).collect();
            let converged = finished.iter().filter(|c| c.converged).count();
            let iterations: Vec<f64> = (finished.iter())
                .filter(|c| c.converged)
                .filter_map(|c| c.iterations_to_tolerance.map(|j| j as f64))
                .collect();
            let final_rms: Vec<f64> = finished.iter().filter_map(|c| c.final_rms).collect();
            let n = finished.len();
            MonteCarloSummary {
                scenario: scenario.clone(),
                samples: mine.len(),
                finished: n,
                converged,
                stopped: finished.iter().filter(|c| c.error.is_some()).count(),
                fraction: (n > 0).then(|| converged as f64 / n as f64),
                interval: (n > 0).then(|| wilson_interval(converged, n)),
                iterations: Quantiles::of(&iterations),
                final_rms: Quantiles::of(&final_rms),
            }
        })
        .collect()
}

/// A number in a table or heat map: four significant digits, scientific when tiny or huge.
pub fn short_number(x: f64) -> String {
    if !x.is_finite() {
        return format!("{x}");
    }
    let a = x.abs();
    if a == 0.0 {
        "0".into()
    } else if !(1e-3..1e4).contains(&a) {
        format!("{x:.2e}")
    } else {
        let decimals = (3 - a.log10().floor() as i32).max(0) as usize;
        format!("{x:.decimals$}")
    }
}

/// A number with its unit, as a person reads it: `0.002200 m` (four significant digits).
pub fn quantity(x: f64, unit: &str) -> String {
    match unit {
        "" => short_number(x),
        unit => format!("{} {unit}", short_number(x)),
    }
}

/// Values per component, each named and in its unit: `Δx 0.003100 rad, δL 0.002200 m`
/// (`c0`, `c1`, … with no unit where `components` does not name them).
pub fn components_text(values: &[f64], components: &[ComponentSummary]) -> String {
    (values.iter().enumerate())
        .map(|(i, &x)| match components.get(i) {
            Some(c) => format!("{} {}", c.name, quantity(x, &c.unit)),
            None => format!("c{i} {}", short_number(x)),
        })
        .collect::<Vec<_>>()
        .join(", ")
}

/// A cell's outcome in a line: `✓ j=3, RMS 0.004123` (converged, `j` the first iteration
/// below the tolerance), `✗ RMS 0.02 after 10` (not converged in 10 iterations), `✗ (iteration
/// 3: …)` (stopped: its error, shortened).
pub fn cell_text(cell: &CellSummary) -> String {
    if !cell.done {
        return "not run".into();
    }
    let rms = cell.final_rms.map_or("—".to_owned(), short_number);
    match (&cell.error, cell.converged, cell.iterations_to_tolerance) {
        (Some(e), _, _) => {
            let mut text: String = e.chars().take(60).collect();
            if e.chars().count() > 60 {
                text.push('…');
            }
            format!("✗ ({text})")
        }
        (None, true, Some(j)) => format!("✓ j={j}, RMS {rms}"),
        (None, _, _) => format!("✗ RMS {rms} after {}", cell.iterations),
    }
}

/// One iteration in `summary.json`.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct IterationSummary {
    /// `j`.
    pub iteration: usize,
    /// RMS error.
    pub rms: f64,
    /// Max error.
    pub max_error: f64,
    /// Final-time error.
    pub final_error: f64,
    /// λ-norm.
    pub lambda_norm: f64,
    /// Whether the trial met the stop rule's tolerance (false in files written before it was
    /// recorded).
    #[serde(default)]
    pub met: bool,
    /// RMS error per output component, each in its unit ([`Summary::outputs`]).
    #[serde(default)]
    pub rms_component: Vec<f64>,
    /// `|e_i(t_f)|` per output component, each in its unit ([`Summary::outputs`]).
    #[serde(default)]
    pub final_error_component: Vec<f64>,
    /// `σ̄_j` of the update from this trial on the model (`null` on the last).
    pub sigma: Option<f64>,
    /// `σ̄_j` with the true plant's gain along the measured trial (`null` on the last trial
    /// and on hardware, whose dynamics are unknown).
    pub sigma_true_plant: Option<f64>,
    /// Samples at which the actuator limits cost input: the limited tensions deliver less (or
    /// other) than the requested `v` (a tendon merely resting at a limit does not count).
    pub saturated_samples: usize,
    /// The RMS error the linear model predicted for this trial from the previous one
    /// (NormOptimal and Gradient only; `null` on the first trial).
    pub predicted_rms: Option<f64>,
    /// NormOptimal and Gradient: this trial was worse than the best one, so the next update
    /// starts again from the best trial, more cautiously.
    pub rejected: bool,
    /// `max_t ‖v − W (u − ū)‖` over the trial: what the limits cost at worst (N·m and N for
    /// tendons; 0 for direct actuation).
    pub shortfall_max: f64,
    /// `sqrt(mean_t ‖v − W (u − ū)‖²)` over the trial.
    pub shortfall_rms: f64,
    /// `max_t |v_i − (W (u − ū))_i|` per input component ([`Summary::inputs`]: `τx`, `τy`,
    /// `fz` in N·m, N·m, N for tendons).
    pub shortfall_max_component: Vec<f64>,
    /// Samples at which the update after this trial asked for a wrench the tendons cannot
    /// give, so that it was made realisable (the limits cost the learning there; 0 on the last
    /// trial and for direct actuation).
    #[serde(default)]
    pub projected_samples: usize,
    /// `max_t |v_i − v'_i|` per input component of that update: what the limits withheld
    /// (N·m, N·m, N; empty where nothing was projected).
    #[serde(default)]
    pub withheld_max_component: Vec<f64>,
}

/// One controller's learning run.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct RunSummary {
    /// Controller name ("ilc" or the variant's).
    pub controller: String,
    /// Initial guess.
    pub initial_guess: String,
    /// The law in the scenario file's words, defaults filled in.
    pub law: LawSpec,
    /// Whether the stopping tolerance was met.
    pub converged: bool,
    /// Trials run.
    pub iterations: usize,
    /// Per-iteration figures.
    pub per_iteration: Vec<IterationSummary>,
    /// Why the run stopped early, if it did (diverged, trial failed).
    pub error: Option<String>,
    /// The out-of-reach line, when the tension limits decided the result.
    pub out_of_reach: Option<String>,
}

impl RunSummary {
    /// σ̄ on the model and on the true plant, per iteration.
    pub fn sigmas(&self) -> (Vec<Option<f64>>, Vec<Option<f64>>) {
        self.per_iteration
            .iter()
            .map(|i| (i.sigma, i.sigma_true_plant))
            .unzip()
    }
}

/// PD baseline figures.
#[derive(Debug, Clone, Copy, Serialize, Deserialize)]
pub struct BaselineSummary {
    /// `K_P`.
    pub kp: f64,
    /// `K_V`.
    pub kv: f64,
    /// RMS error.
    pub rms: f64,
    /// Max error.
    pub max_error: f64,
    /// Final-time error.
    pub final_error: f64,
}

/// One component of the output or of the controller input: its name and SI unit.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct ComponentSummary {
    /// Name (`Δx`, `δL`, `x`, `τx`).
    pub name: String,
    /// Unit (`rad`, `m`, `N·m`, `N`; `mixed` where the component adds several).
    pub unit: String,
}

/// `summary.json` of a run: the scenario's controller first, then its variants.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Summary {
    /// Scenario name.
    pub scenario: String,
    /// Its description.
    pub description: String,
    /// The output's components, in `y`'s order: what the per-component errors are of.
    #[serde(default)]
    pub outputs: Vec<ComponentSummary>,
    /// The controller input's components, in `v`'s order: what the per-component shortfall
    /// is of.
    #[serde(default)]
    pub inputs: Vec<ComponentSummary>,
    /// Every controller run (the scenario's and its variants).
    pub runs: Vec<RunSummary>,
    /// PD baseline, where the scenario has one.
    pub pd_baseline: Option<BaselineSummary>,
    /// Why the PD baseline failed, if it did.
    pub pd_error: Option<String>,
    /// False while the run is still going (the file is rewritten after every iteration).
    pub complete: bool,
    /// The devices, timing per trial and faults, when the trials ran on hardware.
    pub rig: Option<RigSummary>,
    /// The paper's conditions on the model along the reference, evaluated before trial 0 for
    /// the scenario's own controller (what the run's line says and `--strict` refuses).
    #[serde(default)]
    pub certificate: Option<CertificateSummary>,
    /// The same for each variant controller, by its `controller` name (only eq. (27)
    /// differs: it is the law's).
    #[serde(default)]
    pub variant_certificates: Vec<CertificateSummary>,
}

/// One duration of a speed series in `summary.json`.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct SpeedPoint {
    /// Reference duration (s).
    pub duration: f64,
    /// The run's folder, relative to the series' output folder.
    pub folder: String,
    /// Whether the scenario's controller converged.
    pub converged: bool,
    /// Its trial count.
    pub iterations: usize,
    /// Its RMS at `j = 0`.
    pub rms_first: Option<f64>,
    /// Its last RMS.
    pub rms_final: Option<f64>,
    /// PD baseline RMS, where the scenario has one.
    pub pd_rms: Option<f64>,
    /// Why the run stopped early, if it did.
    pub error: Option<String>,
}

/// `summary.json` of a speed series: the scenario replayed at several durations.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct SpeedSeriesSummary {
    /// Scenario name.
    pub scenario: String,
    /// Its description.
    pub description: String,
    /// One entry per duration, fastest first, as each run ends.
    pub speed_series: Vec<SpeedPoint>,
    /// False while the series is still going.
    pub complete: bool,
}

/// One trial's timing in `summary.json` (seconds).
#[derive(Debug, Clone, Copy, Serialize, Deserialize)]
pub struct TimingSummary {
    /// Position among the trials run (the controller's iterations, then the PD trial).
    pub trial: usize,
    /// The iteration the learning gave the trial.
    pub iteration: usize,
    /// Samples.
    pub samples: usize,
    /// Mean achieved period (s).
    pub period_mean: f64,
    /// 99th percentile of the start-time error (s).
    pub jitter_p99: f64,
    /// Largest start-time error (s).
    pub jitter_max: f64,
    /// Cycles that overran the period.
    pub overruns: usize,
    /// Mean work per cycle, wire included (s).
    pub work_mean: f64,
    /// Mean time from the encoders' read to the command written (s; 0 in files written
    /// before it was recorded).
    #[serde(default)]
    pub input_delay_mean: f64,
}

/// How the emulator kept real time.
#[derive(Debug, Clone, Copy, Serialize, Deserialize)]
pub struct EmulatorSummary {
    /// Simulated seconds per second of physics compute (≥ 1 keeps real time).
    pub realtime_margin: f64,
    /// Longest physics step's compute (s).
    pub worst_step: f64,
    /// Largest lag of the arm behind the wall clock (s).
    pub worst_lag: f64,
}

/// The hardware part of `summary.json`.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub struct RigSummary {
    /// "emulated" or "rig".
    pub mode: String,
    /// Motor bus port.
    pub motors: String,
    /// IMU port.
    pub imu: String,
    /// What opening the devices found (latency timer, return delay), and faults.
    pub notes: Vec<String>,
    /// Per trial, in the order run.
    pub trials: Vec<TimingSummary>,
    /// The emulator's real-time figures (emulated runs).
    pub emulator: Option<EmulatorSummary>,
}

/// One trial as the figures need it: sample times (s), outputs `y` and configurations `q`
/// per sample (`q` empty for a reference).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct TrialTrace {
    /// Sample times (s).
    pub time: Vec<f64>,
    /// Output per sample.
    pub y: Vec<Vec<f64>>,
    /// Configuration per sample.
    pub q: Vec<Vec<f64>>,
}

/// What a finished run's figures are drawn from, beside its summary: the reference, the
/// scenario's controller's last trial and the PD baseline's trial.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RunTraces {
    /// The sampled reference.
    pub reference: TrialTrace,
    /// The scenario's controller's last trial.
    pub last: Option<TrialTrace>,
    /// The PD baseline's trial.
    pub pd: Option<TrialTrace>,
}

impl Summary {
    /// The scenario's own controller's run (`runs[0]`), which the top-line figures are of.
    pub fn controller(&self) -> Option<&RunSummary> {
        self.runs.first()
    }

    /// Whether the scenario's controller converged.
    pub fn converged(&self) -> bool {
        self.controller().is_some_and(|r| r.converged)
    }

    /// The scenario's controller's trial count.
    pub fn iterations(&self) -> usize {
        self.controller().map_or(0, |r| r.iterations)
    }

    /// The scenario's controller's per-iteration figures.
    pub fn per_iteration(&self) -> &[IterationSummary] {
        self.controller().map_or(&[], |r| &r.per_iteration)
    }
}

impl RunSummary {
    /// The RMS error per iteration.
    pub fn rms(&self) -> Vec<f64> {
        self.per_iteration.iter().map(|i| i.rms).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::{GainSpec, GainValue, TermsSpec};

    fn law(gain: GainSpec) -> LawSpec {
        LawSpec {
            gain,
            kp: GainValue::PerOutput(vec![10.0, 10.0, 500.0]),
            kv: GainValue::Uniform(0.5),
            acceleration_weight: 1.0,
            feedback_terms: TermsSpec::Direct,
            inverse_damping: 0.3,
        }
    }

    #[test]
    fn the_law_is_recorded_in_the_scenarios_words() {
        let paper = law(GainSpec::Paper {
            zeta: 0.5,
            inertia_bound: Some(2.0),
        });
        let json = serde_json::to_value(&paper).expect("JSON");
        assert_eq!(
            json,
            serde_json::json!({
                "gain": {"Paper": {"zeta": 0.5, "inertia_bound": 2.0}},
                "kp": [10.0, 10.0, 500.0],
                "kv": 0.5,
                "acceleration_weight": 1.0,
                "feedback_terms": "Direct",
                "inverse_damping": 0.3,
            })
        );
        let back: LawSpec = serde_json::from_value(json).expect("reads back");
        assert_eq!(back, paper);
        // As a scenario's controller writes it; b_M not given is not written.
        assert_eq!(
            paper.to_ron(),
            "gain: Paper(zeta: 0.5, inertia_bound: 2.0), kp: [10.0, 10.0, 500.0], kv: 0.5, acceleration_weight: 1.0, feedback_terms: Direct, inverse_damping: 0.3"
        );
        let bare = law(GainSpec::Paper {
            zeta: 0.5,
            inertia_bound: None,
        });
        assert!(bare.to_ron().starts_with("gain: Paper(zeta: 0.5), kp:"));
        assert_eq!(
            serde_json::to_value(law(GainSpec::InputInverse)).expect("JSON")["gain"],
            "InputInverse"
        );
    }

    #[test]
    fn quantities_carry_their_units() {
        let components = [("Δx", "rad"), ("δL", "m")].map(|(n, u)| ComponentSummary {
            name: n.to_owned(),
            unit: u.to_owned(),
        });
        assert_eq!(
            components_text(&[0.0031415926, 0.0022], &components),
            "Δx 0.003142 rad, δL 0.002200 m"
        );
        assert_eq!(quantity(76.100000000001, "N"), "76.10 N");
        assert_eq!(
            components_text(&[1.0, 2.0, 3.0], &components[..1]),
            "Δx 1.000 rad, c1 2.000, c2 3.000"
        );
    }
}
