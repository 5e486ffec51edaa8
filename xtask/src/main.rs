//! `cargo xtask TASK`: the project's chores, written in Rust so they run wherever cargo does.
//!
//! - `ci`: the checks `.ci/run` makes (fmt, clippy with `-D warnings`, the README's tests).
//! - `robots`: loads every shipped robot and prints its size and rest-pose tip position.
//! - `experiment NAME|all [--quiet] [--emulated | --port P --imu I] [--rig FILE]`: replays
//!   `scenarios/NAME.ron` with `softilc run`: on the simulated twin (results in `out/NAME/`),
//!   through the emulated devices (`out/NAME-emulated/`) or on the rig (`out/NAME-rig/`).
//!   `experiment NAME` exits with `softilc run`'s status (0 converged, 1 error, 3 not
//!   converged); `experiment all` regenerates the results, in which a controller that does
//!   not converge is a result (the speed series' fastest durations do not, by design): it
//!   names those and exits 0, and exits 1 if any scenario ended with an error.
//! - `sweep NAME [--jobs N] [--quiet] [--resume] [--figures] [--traces]`: runs
//!   `scenarios/sweeps/NAME.ron` with `softilc sweep` and those flags (results in
//!   `out/sweep-NAME/`: summary.json, table.md, figures, index.html), with its status.
//!
//! A thin orchestrator: it does not link the model. Every task that runs something first
//! builds the `softilc` binary in the dev profile, the profile the tests use, with the features
//! the tests resolve, so the README's two commands build the tree once between them.
//! - `identify NAME`: the identification study `scenarios/identify/NAME.ron` with `softilc
//!   identify-study` (results in `out/identify-NAME/`: the trials, `fitted.ron`, the three
//!   learning runs, `summary.json`).
//! - `results`: `softilc results` regenerates `docs/results.md` from `out/*/summary.json` (run
//!   `experiment all` and the sweeps first): one row per scenario and the paper's Sec. V-D
//!   claims checked against the numbers; and `out/index.html` (`softilc index`), the same as a
//!   page linking every run's own `out/…/index.html`.

use anyhow::{Context, Result, bail};
use std::path::{Path, PathBuf};
use std::process::{Command, ExitCode};

/// `softilc run`'s status for a run whose every trial ran but whose controller did not
/// converge (`softilc --help`: 0 converged, 1 error, 2 usage, 3 not converged).
const NOT_CONVERGED: i32 = 3;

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
    let bin = build_softilc(false)?;
    run_softilc(&bin, &["robots", "scenarios/robots"])
}

/// Builds `softilc` (dev profile, cargo's progress shown unless `quiet`) and returns its path.
///
/// It builds the workspace's binaries and examples, not `-p softilc` alone: with examples
/// selected, cargo resolves features as `cargo test --workspace` does (dev-dependencies on:
/// criterion and proptest turn on features of `either`, `serde_core`, `memchr`, …), so the
/// tests then reuse every dependency built here; `-p softilc` alone resolved them otherwise
/// and about 60 dependencies were built twice.
fn build_softilc(quiet: bool) -> Result<PathBuf> {
    let mut args = vec!["build", "--workspace", "--bins", "--examples"];
    if quiet {
        args.push("--quiet");
    }
    cargo(&args)?;
    let target = std::env::var_os("CARGO_TARGET_DIR")
        .map(PathBuf::from)
        .map_or_else(|| root().join("target"), |t| root().join(t));
    Ok(target.join("debug").join("softilc"))
}

fn run_softilc(bin: &Path, args: &[&str]) -> Result<()> {
    let status = Command::new(bin)
        .args(args)
        .current_dir(root())
        .status()
        .with_context(|| format!("running {}", bin.display()))?;
    if !status.success() {
        bail!("softilc {} failed ({status})", args.first().unwrap_or(&""));
    }
    Ok(())
}

/// The shipped scenarios, by name.
fn scenario_names() -> Result<Vec<String>> {
    ron_stems("scenarios")
}

/// The names (file stems) of the `.ron` files in `folder` (relative to the repository), sorted.
fn ron_stems(folder: &str) -> Result<Vec<String>> {
    let dir = root().join(folder);
    let mut names: Vec<String> = std::fs::read_dir(&dir)
        .with_context(|| format!("reading {}", dir.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "ron"))
        .filter_map(|p| p.file_stem().and_then(|s| s.to_str()).map(str::to_owned))
        .collect();
    names.sort();
    Ok(names)
}

/// `cargo xtask experiment`: its exit status (see the module's documentation).
fn experiment() -> Result<ExitCode> {
    let args: Vec<String> = std::env::args().skip(2).collect();
    let quiet = args.iter().any(|a| a == "--quiet");
    // Hardware flags go to `softilc run` as given: --emulated, or --port P --imu I, and
    // --rig FILE, --imu-mount, the faults.
    let mut hardware: Vec<String> = Vec::new();
    let mut positional = Vec::new();
    let mut it = args.iter();
    while let Some(a) = it.next() {
        match a.as_str() {
            "--quiet" => {}
            "--emulated" => hardware.push(a.clone()),
            "--port" | "--imu" | "--motor-fault" | "--imu-fault" | "--rig" | "--imu-mount" => {
                let Some(value) = it.next() else {
                    bail!("{a} needs a value");
                };
                hardware.extend([a.clone(), value.clone()]);
            }
            flag if flag.starts_with("--") => bail!("unknown flag {flag}"),
            _ => positional.push(a.clone()),
        }
    }
    let Some(name) = positional.first() else {
        bail!(
            "usage: cargo xtask experiment NAME|all [--quiet] [--emulated | --port P --imu I] [--rig FILE]; scenarios: {}",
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
    let bin = build_softilc(quiet)?;
    let start = std::time::Instant::now();
    // One scenario per core at a time; side by side, each child's stderr is read line by line
    // (so it prints lines, not a progress bar) and passed on whole: lines never mix.
    // One rig (or emulator pair, in real time) runs one scenario at a time.
    let workers = if hardware.is_empty() {
        std::thread::available_parallelism().map_or(1, |n| n.get())
    } else {
        1
    };
    let mut names = names;
    let costs = cost_estimates(&bin, &names)?;
    names.sort_by_key(|n| std::cmp::Reverse(costs.get(n).copied().unwrap_or(0)));
    let queue = std::sync::Mutex::new(names.iter());
    let failed = std::sync::Mutex::new(Vec::new());
    let not_converged = std::sync::Mutex::new(Vec::new());
    let push = |list: &std::sync::Mutex<Vec<String>>, name: &str| {
        if let Ok(mut l) = list.lock() {
            l.push(name.to_owned());
        }
    };
    std::thread::scope(|scope| {
        for _ in 0..workers.min(names.len()) {
            scope.spawn(|| {
                // The lock is taken and released inside `next`, never held across a run.
                let next = || queue.lock().ok().and_then(|mut q| q.next());
                while let Some(n) = next() {
                    match run_one(&bin, n, quiet, names.len() > 1, &hardware) {
                        Ok(true) => {}
                        Ok(false) => push(&not_converged, n),
                        Err(e) => {
                            eprintln!("{n}: {e:#}");
                            push(&failed, n);
                        }
                    }
                }
            });
        }
    });
    let take = |list: std::sync::Mutex<Vec<String>>| {
        let mut l = list
            .into_inner()
            .unwrap_or_else(std::sync::PoisonError::into_inner);
        l.sort();
        l
    };
    let (failed, not_converged) = (take(failed), take(not_converged));
    eprintln!(
        "{} scenario(s) in {:.1} s; results in out/",
        names.len(),
        start.elapsed().as_secs_f64()
    );
    if !not_converged.is_empty() {
        eprintln!("not converged: {}", not_converged.join(", "));
    }
    if !failed.is_empty() {
        bail!("failed: {}", failed.join(", "));
    }
    if name != "all" && !not_converged.is_empty() {
        return Ok(ExitCode::from(NOT_CONVERGED as u8));
    }
    Ok(ExitCode::SUCCESS)
}

/// A rough cost of each scenario (`softilc check --json`), to start the long ones first; a
/// scenario that fails the check stops everything here, before any run.
fn cost_estimates(bin: &Path, names: &[String]) -> Result<std::collections::HashMap<String, u64>> {
    let files: Vec<String> = names.iter().map(|n| format!("scenarios/{n}.ron")).collect();
    let output = Command::new(bin)
        .args(["check", "--json"])
        .args(&files)
        .current_dir(root())
        .stderr(std::process::Stdio::inherit())
        .output()
        .with_context(|| format!("running {} check", bin.display()))?;
    if !output.status.success() {
        bail!("softilc check failed ({})", output.status);
    }
    let mut costs = std::collections::HashMap::new();
    for (name, line) in names
        .iter()
        .zip(String::from_utf8_lossy(&output.stdout).lines())
    {
        let check: serde_json::Value =
            serde_json::from_str(line).with_context(|| format!("softilc check: {line}"))?;
        costs.insert(name.clone(), check["cost"].as_u64().unwrap_or(0));
    }
    Ok(costs)
}

/// `softilc run scenarios/NAME.ron --out out/NAME` (`out/NAME-emulated`, `out/NAME-rig` on
/// hardware); with `pipe`, its stderr is passed on line by line (runs side by side), else it
/// is the terminal's (a progress bar). Whether the scenario's controller converged; an error
/// for any status but 0 and [`NOT_CONVERGED`].
fn run_one(bin: &Path, name: &str, quiet: bool, pipe: bool, hardware: &[String]) -> Result<bool> {
    use std::io::BufRead;
    let out = match hardware.first().map(String::as_str) {
        None => format!("out/{name}"),
        Some("--emulated") => format!("out/{name}-emulated"),
        Some(_) => format!("out/{name}-rig"),
    };
    let mut cmd = Command::new(bin);
    cmd.args(["run", &format!("scenarios/{name}.ron"), "--out", &out])
        .args(hardware)
        .current_dir(root());
    if pipe {
        cmd.stderr(std::process::Stdio::piped());
    }
    if quiet {
        cmd.arg("--quiet");
    }
    let mut child = cmd
        .spawn()
        .with_context(|| format!("running {}", bin.display()))?;
    if let Some(stderr) = child.stderr.take() {
        // Bytes, not `lines()`: a non-UTF-8 line is shown lossily instead of ending the read
        // (which would leave the child blocked on a full pipe).
        for line in std::io::BufReader::new(stderr).split(b'\n') {
            let Ok(line) = line else { break };
            eprintln!("{}", String::from_utf8_lossy(&line));
        }
    }
    let status = child.wait().context("waiting for the run")?;
    match status.code() {
        Some(0) => Ok(true),
        Some(NOT_CONVERGED) => Ok(false),
        _ => bail!("softilc run failed ({status})"),
    }
}

/// The shipped sweeps (`scenarios/sweeps/*.ron`), by name.
fn sweep_names() -> Result<Vec<String>> {
    ron_stems("scenarios/sweeps")
}

/// `cargo xtask sweep NAME [--jobs N] [--quiet] [--resume] [--figures] [--traces]`: `softilc
/// sweep scenarios/sweeps/NAME.ron --out out/sweep-NAME` with those flags, with its exit status.
fn sweep() -> Result<ExitCode> {
    let args: Vec<String> = std::env::args().skip(2).collect();
    let mut passed: Vec<String> = Vec::new();
    let mut positional = Vec::new();
    let mut it = args.iter();
    while let Some(a) = it.next() {
        match a.as_str() {
            "--quiet" | "--resume" | "--figures" | "--traces" => passed.push(a.clone()),
            "--jobs" => {
                let Some(n) = it.next() else {
                    bail!("--jobs needs a value");
                };
                passed.extend([a.clone(), n.clone()]);
            }
            flag if flag.starts_with("--") => bail!("unknown flag {flag}"),
            _ => positional.push(a.clone()),
        }
    }
    let known = sweep_names()?;
    let Some(name) = positional.first() else {
        bail!(
            "usage: cargo xtask sweep NAME [--jobs N] [--quiet] [--resume] [--figures] [--traces]; sweeps: {}",
            known.join(", ")
        );
    };
    if !known.contains(name) {
        bail!("no sweep {name:?}; sweeps: {}", known.join(", "));
    }
    let bin = build_softilc(passed.iter().any(|a| a == "--quiet"))?;
    let status = Command::new(&bin)
        .args([
            "sweep",
            &format!("scenarios/sweeps/{name}.ron"),
            "--out",
            &format!("out/sweep-{name}"),
        ])
        .args(&passed)
        .current_dir(root())
        .status()
        .with_context(|| format!("running {}", bin.display()))?;
    match status.code() {
        Some(0) => Ok(ExitCode::SUCCESS),
        Some(code) => {
            eprintln!("softilc sweep failed ({status})");
            Ok(ExitCode::from(u8::try_from(code).unwrap_or(1)))
        }
        None => bail!("softilc sweep failed ({status})"),
    }
}

/// `identify NAME`: `softilc identify-study scenarios/identify/NAME.ron --out
/// out/identify-NAME` (excite the scenario's hidden arm, fit, learn with each model).
fn identify() -> Result<()> {
    let known = ron_stems("scenarios/identify")?;
    let Some(name) = std::env::args().nth(2) else {
        bail!(
            "usage: cargo xtask identify NAME; studies: {}",
            known.join(", ")
        );
    };
    if !known.contains(&name) {
        bail!(
            "no study {name:?} in scenarios/identify; studies: {}",
            known.join(", ")
        );
    }
    let bin = build_softilc(false)?;
    run_softilc(
        &bin,
        &[
            "identify-study",
            &format!("scenarios/identify/{name}.ron"),
            "--out",
            &format!("out/identify-{name}"),
        ],
    )
}

/// `softilc results --markdown docs/results.md` (every run's and the shipped sweeps'
/// `summary.json` under `out/`), then `softilc index`: the same as `out/index.html`.
fn results() -> Result<()> {
    let bin = build_softilc(true)?;
    run_softilc(&bin, &["results", "--markdown", "docs/results.md"])?;
    run_softilc(&bin, &["index", "--markdown", "docs/results.md", "out"])
}

fn main() -> ExitCode {
    match task() {
        Ok(code) => code,
        Err(e) => {
            eprintln!("Error: {e:?}");
            ExitCode::FAILURE
        }
    }
}

fn task() -> Result<ExitCode> {
    let done = |result: Result<()>| result.map(|()| ExitCode::SUCCESS);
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
            done(cargo(&["test", "--workspace"]))
        }
        "robots" => done(robots()),
        "experiment" => experiment(),
        "results" => done(results()),
        "sweep" => sweep(),
        "identify" => done(identify()),
        other => {
            bail!("unknown task {other:?}; tasks: ci, robots, experiment, sweep, identify, results")
        }
    }
}
