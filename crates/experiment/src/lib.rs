//! softilc's experiments: a scenario file becomes a plan ([`Scenario`]: the twin, the model
//! view, the reference, the learning model, the input map, the controllers and the stop rule,
//! built and checked in one place), and the plan runs: the PD baseline and every controller on
//! the simulated twin or on the rig, speed series and sweeps, with `summary.json` and the
//! traces written as each trial ends. It draws no figures and knows no command line: a
//! [`RunObserver`] hears of every trial and of the end (the `softilc` command draws figures
//! and a progress bar there).
//!
//! ```
//! use softilc_experiment::{RunOptions, Silent, load_scenario, run_scenario};
//!
//! let dir = std::env::temp_dir().join(format!("softilc-experiment-doc-{}", std::process::id()));
//! std::fs::create_dir_all(&dir)?;
//! std::fs::write(dir.join("arm.ron"), r#"Robot(
//!     name: "arm", gravity: (0.0, 0.0, -9.81),
//!     segments: [(parametrization: DeltaPcc(d_delta: 1.0), length: 0.098, mass: 0.1,
//!                 inertia: (3e-5, 3e-5, 0.0), kappa: 10.0, kappa_dl: 2000.0, d: 0.5, d_dl: 20.0)],
//!     actuation: TipTendons(radius: 0.02),
//! )"#)?;
//! std::fs::write(dir.join("reach.ron"), r#"Scenario(
//!     name: "reach", robot: "arm.ron",
//!     reference: MinimumJerk(from: [0.0, 0.0, 0.0], to: [0.1, 0.0, 0.0], duration: 1.0),
//!     stop: (tolerance: 1e-3, max_iterations: 3),
//! )"#)?;
//! let scenario = load_scenario(&dir.join("reach.ron"))?;
//! let summary = run_scenario(&scenario, &RunOptions::simulated(dir.join("out")), &Silent)?;
//! let rms = summary.per_iteration().iter().map(|i| i.rms).collect::<Vec<_>>();
//! assert!(rms.last() < rms.first(), "the error fell: {rms:?}");
//! assert!(dir.join("out/summary.json").exists() && dir.join("out/traces/ilc/iteration-00.csv").exists());
//! # Ok::<(), anyhow::Error>(())
//! ```

mod certify;
mod hardware;
mod identification;
mod model_report;
mod output_error;
mod plan;
mod reach;
mod replay;
mod rig_file;
mod run;
mod speed_series;
mod sweep;
mod sweep_cells;
mod sweep_run;
mod sweep_slurm;
mod trace;
mod twin_plant;

pub use certify::{certify, certify_all, certify_variants};
pub use hardware::{
    HardwareTarget, MotorBus, calibrate, emulated_arm, rig_setup, tendon_drive, write_calibration,
};
pub use identification::{
    ExciteRequest, FreeParameter, Identified, IdentifyRequest, OUTPUT_ERROR_ITERATIONS,
    PARAMETER_NAMES, Sensing, Validation, absolute, excite, excite_on_hardware, free_parameters,
    identify_robot, read_trials, validate, value_of, with_values,
};
pub use model_report::{EnergyReport, ModelReport, ReportError, evaluate};
pub use plan::{ControllerSetup, InitialInput, Plan, Scenario, Target, load_scenario};
pub use reach::{
    BeyondSample, ComponentErrors, OUT_OF_REACH_FRACTION, ReferenceReach, component_scale,
    out_of_reach, reference_reach,
};
pub use rig_file::RigSetup;
pub use run::{RunObserver, RunOptions, Silent, run_scenario};
pub use speed_series::run_speed_series;
pub use sweep::{Combination, Sweep, SweepCell, SweepError, draw_samples, load_sweep};
pub use sweep_cells::CELL_SCENARIO;
pub use sweep_run::{SweepObserver, SweepOptions, run_sweep};
pub use sweep_slurm::{
    Collected, Emitted, MAX_ARRAY_TASKS, SLURM_SCRIPT, SlurmOptions, collect, emit_slurm,
};
pub use trace::summary_of;
pub use twin_plant::{TwinPlant, trial_data};
