//! softilc's experiments: a scenario file becomes a plan ([`Scenario`]: the twin, the model
//! view, the reference, the learning model, the input map, the controllers and the stop rule,
//! built and checked in one place), and the plan runs: the PD baseline and every controller on
//! the simulated twin or on the rig, speed series and sweeps, with `summary.json` and the
//! traces written as each trial ends. It draws no figures and knows no command line: a
//! [`RunObserver`] hears of every trial and of the end (the `softilc` command draws figures
//! and a progress bar there).
//!
//! ```no_run
//! use softilc_experiment::{RunOptions, Silent, load_scenario, run_scenario};
//!
//! let scenario = load_scenario("scenarios/track.ron".as_ref())?;
//! let summary = run_scenario(&scenario, &RunOptions::simulated("out/track".into()), &Silent)?;
//! println!("converged: {} after {} trials", summary.converged(), summary.iterations());
//! # Ok::<(), anyhow::Error>(())
//! ```

mod hardware;
mod model_report;
mod plan;
mod reach;
mod run;
mod speed_series;
mod sweep;
mod trace;
mod twin_plant;

pub use hardware::{HardwareTarget, HwRequest, emulate, emulated_arm, hw_command, tendon_drive};
pub use model_report::{EnergyReport, ModelReport, ReportError, evaluate};
pub use plan::{ControllerSetup, InitialInput, Scenario, load_scenario};
pub use reach::{OUT_OF_REACH_FRACTION, out_of_reach, reference_beyond_limits};
pub use run::{RunObserver, RunOptions, Silent, run_scenario};
pub use speed_series::run_speed_series;
pub use sweep::{Sweep, SweepCell, SweepError, SweepObserver, SweepOptions, load_sweep, run_sweep};
pub use twin_plant::TwinPlant;
