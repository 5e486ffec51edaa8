//! What the command line shows and draws while a run goes on: a progress bar or a line per
//! iteration on stderr, and the figures and page of each run as it ends.

use indicatif::{MultiProgress, ProgressBar, ProgressStyle};
use softilc_experiment::{RunObserver, Scenario, SweepObserver};
use softilc_files::{
    ComponentSummary, RunTraces, Summary, SweepSpec, SweepSummary, components_text,
};
use std::collections::HashMap;
use std::io::IsTerminal;
use std::path::Path;
use std::sync::{Mutex, PoisonError};

/// How a run reports progress on stderr: a bar on a terminal, one line per iteration when
/// stderr is a pipe or file (logs, CI), nothing with `--quiet`.
enum Progress {
    Bar(ProgressBar),
    Lines,
    Quiet,
}

impl Progress {
    fn start(
        quiet: bool,
        bars: &MultiProgress,
        scenario: &str,
        controller: &str,
        iterations: usize,
    ) -> Self {
        if quiet {
            return Progress::Quiet;
        }
        if !std::io::stderr().is_terminal() {
            return Progress::Lines;
        }
        let bar = bars.add(ProgressBar::new(iterations as u64));
        bar.set_style(
            ProgressStyle::with_template("{prefix} [{bar:24}] j {pos}/{len}  {msg}")
                .unwrap_or_else(|_| ProgressStyle::default_bar())
                .progress_chars("=> "),
        );
        bar.set_prefix(format!("{scenario:>16} {controller:<16}"));
        Progress::Bar(bar)
    }

    /// One trial's line; `outputs` names the output's components and their units.
    fn iteration(
        &self,
        prefix: (&str, &str),
        report: &ilc::IterationReport,
        outputs: &[ComponentSummary],
    ) {
        let sigma = match (report.contraction, report.plant_contraction) {
            (Some(model), Some(truth)) if (model - truth).abs() > 5e-4 * model.abs() => {
                format!("  σ̄ {model:.3} (true plant {truth:.3})")
            }
            (Some(model), _) => format!("  σ̄ {model:.3}"),
            (None, _) => String::new(),
        };
        let predicted = report
            .predicted_rms
            .map_or(String::new(), |p| format!(" (predicted {p:.5})"))
            + if report.rejected { " rejected" } else { "" };
        let m = &report.metrics;
        let figures = format!(
            "RMS {:.5}{predicted}  max {:.5}{sigma}  per component: RMS {}; final {}",
            m.rms,
            m.max_error,
            components_text(&m.rms_component, outputs),
            components_text(&m.final_error_component, outputs),
        );
        match self {
            Progress::Bar(bar) => {
                bar.set_position(report.iteration as u64 + 1);
                bar.set_message(figures);
            }
            Progress::Lines => eprintln!(
                "{:>16} {:<16} j = {:>2}  {figures}",
                prefix.0, prefix.1, report.iteration
            ),
            Progress::Quiet => {}
        }
    }

    fn finish(&self) {
        if let Progress::Bar(bar) = self {
            // Leaves the bar where the run stopped (converged early, or failed).
            bar.abandon();
        }
    }
}

/// The command line's [`RunObserver`]: progress on stderr (unless quiet), each controller's
/// learning curve as it ends, and every figure and the page when the run ends.
pub struct Reporter {
    quiet: bool,
    /// Whether a controller that stops with an error is said, also when quiet.
    errors: bool,
    /// Whether the figures and the page are drawn.
    figures: bool,
    bars: MultiProgress,
    progress: Mutex<HashMap<String, Progress>>,
    /// Held while a figure is drawn: two controllers never write the same file at once.
    drawing: Mutex<()>,
}

impl Reporter {
    /// A reporter; `quiet` shows no progress and no notes (a controller's error and a figure
    /// that cannot be drawn are still said).
    pub fn new(quiet: bool) -> Self {
        Self {
            quiet,
            errors: true,
            figures: true,
            bars: MultiProgress::new(),
            progress: Mutex::new(HashMap::new()),
            drawing: Mutex::new(()),
        }
    }

    /// The same, drawing no figures and no page when `figures` is false (`--no-figures`).
    pub fn with_figures(self, figures: bool) -> Self {
        Self { figures, ..self }
    }

    /// A sweep cell's reporter: no progress, no notes, no errors (the sweep's line for the
    /// cell says how it ended); the figures and page only when asked.
    fn cell(figures: bool) -> Self {
        Self {
            errors: false,
            figures,
            ..Self::new(true)
        }
    }

    /// A line on stderr, above the progress bars on a terminal.
    fn say(&self, line: &str) {
        if std::io::stderr().is_terminal() {
            self.bars
                .println(line)
                .unwrap_or_else(|_| eprintln!("{line}"));
        } else {
            eprintln!("{line}");
        }
    }

    /// A figure that cannot be drawn is a warning: the summary and traces are on disk.
    fn draw(&self, scenario: &Scenario, figure: impl FnOnce() -> anyhow::Result<()>) {
        let _drawing = self.drawing.lock().unwrap_or_else(PoisonError::into_inner);
        if let Err(e) = figure() {
            eprintln!("{:>16} warning: {e:#}", scenario.spec.name);
        }
    }
}

impl RunObserver for Reporter {
    fn controller_started(&self, scenario: &Scenario, controller: &str, budget: usize) {
        let bar = Progress::start(
            self.quiet,
            &self.bars,
            &scenario.spec.name,
            controller,
            budget,
        );
        let mut progress = self.progress.lock().unwrap_or_else(PoisonError::into_inner);
        progress.insert(controller.to_owned(), bar);
    }

    fn iteration(&self, scenario: &Scenario, controller: &str, report: &ilc::IterationReport) {
        let progress = self.progress.lock().unwrap_or_else(PoisonError::into_inner);
        if let Some(bar) = progress.get(controller) {
            let outputs = scenario.output_components();
            bar.iteration((&scenario.spec.name, controller), report, &outputs);
        }
    }

    fn note(&self, line: &str) {
        if !self.quiet {
            self.say(line);
        }
    }

    fn controller_failed(&self, scenario: &Scenario, controller: &str, error: &str) {
        if self.errors {
            self.say(&format!(
                "{:>16} {controller:<16} error: {error}",
                scenario.spec.name
            ));
        }
    }

    fn controller_finished(
        &self,
        scenario: &Scenario,
        controller: &str,
        out: &Path,
        summary: &Summary,
    ) {
        let progress = self.progress.lock().unwrap_or_else(PoisonError::into_inner);
        if let Some(bar) = progress.get(controller) {
            bar.finish();
        }
        drop(progress);
        if !self.figures {
            return;
        }
        let tolerance = scenario.stop_rule().tolerance.aggregate();
        let dir = out.join("figures");
        self.draw(scenario, || {
            create_dir(&dir)?;
            softilc_report::draw_rms_figure(&dir, summary, tolerance)
        });
    }

    fn run_finished(
        &self,
        scenario: &Scenario,
        out: &Path,
        summary: &Summary,
        traces: Option<&RunTraces>,
    ) {
        if !self.figures {
            return;
        }
        if let Some(traces) = traces {
            let tolerance = scenario.stop_rule().tolerance.aggregate();
            let dir = out.join("figures");
            self.draw(scenario, || {
                create_dir(&dir)?;
                softilc_report::draw_run_figures(&dir, &scenario.robot, summary, traces, tolerance)
            });
        }
        softilc_report::write_page_or_warn(out, &scenario.path, summary);
    }
}

/// The command line's [`SweepObserver`]: each cell's figures and page when asked (a quiet
/// [`Reporter`] per cell), a line per finished cell (unless quiet), then the sweep's table,
/// figures and page.
pub struct SweepReporter {
    quiet: bool,
    figures: bool,
}

impl SweepReporter {
    /// A reporter; `quiet` shows no line per cell; `figures` draws each cell's figures and page.
    pub fn new(quiet: bool, figures: bool) -> Self {
        Self { quiet, figures }
    }
}

impl SweepObserver for SweepReporter {
    fn cell_observer(&self) -> Box<dyn RunObserver + '_> {
        Box::new(Reporter::cell(self.figures))
    }

    fn cell_finished(&self, line: &str) {
        if !self.quiet {
            eprintln!("{line}");
        }
    }

    fn sweep_finished(
        &self,
        spec: &SweepSpec,
        out: &Path,
        summary: &SweepSummary,
    ) -> anyhow::Result<()> {
        for warning in softilc_report::write_sweep_report(out, spec, summary)? {
            eprintln!("{warning}");
        }
        Ok(())
    }
}

fn create_dir(dir: &Path) -> anyhow::Result<()> {
    use anyhow::Context as _;
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))
}
