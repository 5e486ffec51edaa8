//! softilc's files, typed: robot, scenario, sweep and rig files (RON) as their specs, with
//! `file:line:column` errors, and the summaries a run writes (`summary.json`). Nothing runs
//! here: a robot file becomes a [`dynamics::Model`], a scenario file a [`ScenarioSpec`] that
//! `softilc-experiment` turns into a plan.
//!
//! ```
//! use softilc_files::{parse_robot, parse_scenario_spec};
//! use std::path::Path;
//!
//! let robot = parse_robot(r#"Robot(
//!     name: "one-delta", gravity: (0.0, 0.0, -9.81),
//!     segments: [(parametrization: DeltaPcc(d_delta: 1.0), length: 0.098, mass: 1.0,
//!                 inertia: (3e-4, 3e-4, 0.0), kappa: 10.0, kappa_dl: 2000.0, d: 5.0, d_dl: 20.0)],
//! )"#, Path::new("inline.ron")).expect("valid robot");
//! assert_eq!(robot.model.dof(), 3);
//!
//! let error = parse_scenario_spec("Scenario(name: \"x\", robot: 3)", Path::new("bad.ron"))
//!     .expect_err("robot is a file name");
//! assert!(error.to_string().starts_with("bad.ron:1:")); // file:line:column
//! ```

mod certificate;
mod field_map;
mod identification;
mod rig;
mod robot;
mod samples;
mod scenario;
mod spans;
mod summary;
mod sweep;
mod write;

pub use certificate::*;
pub use identification::*;
pub use rig::*;
pub use robot::*;
pub use samples::*;
pub use scenario::*;
pub use spans::{FieldSpans, Position};
pub use summary::*;
pub use sweep::*;
pub use write::{write_atomically, write_json_atomically};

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

/// The names (file stems) of the `.ron` files in `folder`, sorted.
pub fn ron_stems(folder: &std::path::Path) -> anyhow::Result<Vec<String>> {
    let mut names: Vec<String> = ron_files(folder)?
        .iter()
        .filter_map(|p| p.file_stem().and_then(|s| s.to_str()).map(str::to_owned))
        .collect();
    names.sort();
    Ok(names)
}
