//! `cargo xtask TASK`: the project's chores, written in Rust so they run wherever cargo does.
//!
//! - `ci`: the checks `.ci/run` makes (fmt, clippy with `-D warnings`, the README's tests).
//! - `robots`: loads every shipped robot and prints its size and rest-pose tip position.

use anyhow::{Context, Result, bail};
use std::path::{Path, PathBuf};
use std::process::Command;

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn cargo(args: &[&str]) -> Result<()> {
    eprintln!("$ cargo {}", args.join(" "));
    let status = Command::new(std::env::var("CARGO").unwrap_or_else(|_| "cargo".into()))
        .args(args)
        .current_dir(root())
        .status()
        .with_context(|| format!("running cargo {}", args.join(" ")))?;
    if !status.success() {
        bail!("cargo {} failed ({status})", args.join(" "));
    }
    Ok(())
}

fn robots() -> Result<()> {
    let dir = root().join("scenarios/robots");
    let mut paths: Vec<PathBuf> = std::fs::read_dir(&dir)
        .with_context(|| format!("reading {}", dir.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "ron"))
        .collect();
    paths.sort();
    println!("{:<30} {:>3} {:>3}  tip at rest (m)", "robot", "n", "m");
    for path in paths {
        let robot = softilc::load_robot(&path)?;
        let q = vec![0.0; robot.model.dof()];
        let tip = robot.model.chain().tip_pose(&q).position;
        println!(
            "{:<30} {:>3} {:>3}  [{:.4}, {:.4}, {:.4}]",
            robot.name,
            robot.model.dof(),
            robot.model.inputs(),
            tip.x,
            tip.y,
            tip.z
        );
    }
    Ok(())
}

fn main() -> Result<()> {
    let task = std::env::args().nth(1).unwrap_or_default();
    match task.as_str() {
        "ci" => {
            cargo(&["fmt", "--all", "--", "--check"])?;
            cargo(&[
                "clippy",
                "--workspace",
                "--all-targets",
                "--",
                "-D",
                "warnings",
            ])?;
            cargo(&["test", "--workspace"])
        }
        "robots" => robots(),
        other => bail!("unknown task {other:?}; tasks: ci, robots"),
    }
}
