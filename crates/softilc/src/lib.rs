//! The softilc runner: robot files in RON, and the evaluation behind `softilc model`.
//! Only this crate (and the xtask) knows files, RON, JSON and the command line.
//!
//! ```
//! use softilc::{evaluate, parse_robot};
//! use std::path::Path;
//!
//! let text = r#"Robot(
//!     name: "one-delta", gravity: (0.0, 0.0, -9.81),
//!     segments: [(parametrization: DeltaPcc(d_delta: 1.0), length: 0.098, mass: 1.0,
//!                 inertia: (3e-4, 3e-4, 0.0), kappa: 10.0, kappa_dl: 2000.0, d: 5.0, d_dl: 20.0)],
//! )"#;
//! let robot = parse_robot(text, Path::new("inline.ron")).expect("valid robot");
//! let report = evaluate(&robot, &[0.1, 0.0, 0.0], None, None).expect("right length");
//! assert_eq!(report.M.len(), 3);
//! assert!(evaluate(&robot, &[0.1], None, None).is_err()); // says 3 values were expected
//! ```

pub mod figures;
mod hardware_run;
mod page;
mod report;
mod results_page;
mod robot_file;
mod run;
mod scenario;
mod sweep;
mod twin_plant;

pub use hardware_run::{
    EmulatorSummary, HardwareTarget, HwRequest, RigSummary, TimingSummary, emulate, emulated_arm,
    hw_command, tendon_drive,
};
pub use report::{EnergyReport, ModelReport, ReportError, evaluate};
pub use results_page::write_results_index;
pub use robot_file::{Robot, RobotFileError, RobotSpec, coordinate_names, load_robot, parse_robot};
pub use run::{
    BaselineSummary, IterationSummary, OUT_OF_REACH_FRACTION, RunOptions, RunSummary, SpeedPoint,
    SpeedSeriesSummary, Summary, out_of_reach, reference_beyond_limits, run_scenario,
    run_speed_series,
};
pub use scenario::{InitialInput, Scenario, ScenarioError, ScenarioSpec, load_scenario};
pub use sweep::{
    AxisSpec, AxisSummary, CaseSpec, CellSummary, Overrides, SWEEP_FIELDS, Sweep, SweepCell,
    SweepError, SweepMeasure, SweepOptions, SweepSpec, SweepSummary, SweepValue, apply_override,
    cell_text, load_sweep, run_sweep,
};
pub use twin_plant::TwinPlant;

/// The `.ron` files in `folder`, sorted by path (robot, scenario and sweep files).
pub fn ron_files(folder: &std::path::Path) -> anyhow::Result<Vec<std::path::PathBuf>> {
    use anyhow::Context as _;
    let mut paths: Vec<std::path::PathBuf> = std::fs::read_dir(folder)
        .with_context(|| format!("reading {}", folder.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "ron"))
        .collect();
    paths.sort();
    Ok(paths)
}
