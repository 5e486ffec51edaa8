//! `cargo xtask TASK`: the project's chores, written in Rust so they run wherever cargo does.
//!
//! - `ci`: the checks `.ci/run` makes (fmt, clippy with `-D warnings`, the README's tests).
//! - `robots`: loads every shipped robot and prints its size and rest-pose tip position.
//! - `experiment NAME|all [--quiet]`: replays `scenarios/NAME.ron` on the simulated twin with
//!   the release build of `softilc run`, results in `out/NAME/`.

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

/// The shipped scenarios, by name.
fn scenario_names() -> Result<Vec<String>> {
    let dir = root().join("scenarios");
    let mut names: Vec<String> = std::fs::read_dir(&dir)
        .with_context(|| format!("reading {}", dir.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "ron"))
        .filter_map(|p| p.file_stem().and_then(|s| s.to_str()).map(str::to_owned))
        .collect();
    names.sort();
    Ok(names)
}

fn experiment() -> Result<()> {
    let args: Vec<String> = std::env::args().skip(2).collect();
    let quiet = args.iter().any(|a| a == "--quiet");
    let Some(name) = args.iter().find(|a| !a.starts_with("--")) else {
        bail!(
            "usage: cargo xtask experiment NAME|all [--quiet]; scenarios: {}",
            scenario_names()?.join(", ")
        );
    };
    let names = if name == "all" {
        scenario_names()?
    } else {
        vec![name.clone()]
    };
    let known = scenario_names()?;
    if let Some(unknown) = names.iter().find(|n| !known.contains(n)) {
        bail!("no scenario {unknown:?}; scenarios: {}", known.join(", "));
    }
    cargo(&["build", "--release", "--quiet", "-p", "softilc"])?;
    let bin = root().join("target/release/softilc");
    let start = std::time::Instant::now();
    let mut failed = Vec::new();
    for n in &names {
        let scenario = format!("scenarios/{n}.ron");
        let out = format!("out/{n}");
        let mut cmd = Command::new(&bin);
        cmd.args(["run", &scenario, "--out", &out])
            .current_dir(root());
        if quiet {
            cmd.arg("--quiet");
        }
        let status = cmd
            .status()
            .with_context(|| format!("running {}", bin.display()))?;
        if !status.success() {
            failed.push(n.clone());
        }
    }
    eprintln!(
        "{} scenario(s) in {:.1} s; results in out/",
        names.len(),
        start.elapsed().as_secs_f64()
    );
    if !failed.is_empty() {
        bail!("failed: {}", failed.join(", "));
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
        "experiment" => experiment(),
        other => bail!("unknown task {other:?}; tasks: ci, robots, experiment"),
    }
}
