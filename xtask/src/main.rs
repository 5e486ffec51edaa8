//! `cargo xtask TASK`: the project's chores, written in Rust so they run wherever cargo does.
//!
//! - `ci`: the checks `.ci/run` makes (fmt, clippy with `-D warnings`, the README's tests).
//! - `robots`: loads every shipped robot and prints its size and rest-pose tip position.
//! - `experiment NAME|all [--quiet] [--emulated | --port P --imu I]`: replays
//!   `scenarios/NAME.ron` with `softilc run`: on the simulated twin (results in `out/NAME/`),
//!   through the emulated devices (`out/NAME-emulated/`) or on the rig (`out/NAME-rig/`).
//! - `sweep NAME [--jobs N] [--quiet]`: runs `scenarios/sweeps/NAME.ron` with `softilc sweep`
//!   (results in `out/sweep-NAME/`: summary.json, table.md, heat maps).
//!
//! A thin orchestrator: it does not link the model. Every task that runs something first
//! builds the `softilc` binary in the dev profile, the profile the tests use, with the features
//! the tests resolve, so the README's two commands build the tree once between them.
//! - `results`: regenerates `docs/results.md` from `out/*/summary.json` (run `experiment all`
//!   first): one row per scenario and the paper's Sec. V-D claims checked against the numbers;
//!   and `out/index.html` (`softilc index`), the same as a page linking every run's own
//!   `out/…/index.html`.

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

fn experiment() -> Result<()> {
    let args: Vec<String> = std::env::args().skip(2).collect();
    let quiet = args.iter().any(|a| a == "--quiet");
    // Hardware flags go to `softilc run` as given: --emulated, or --port P --imu I.
    let mut hardware: Vec<String> = Vec::new();
    let mut positional = Vec::new();
    let mut it = args.iter();
    while let Some(a) = it.next() {
        match a.as_str() {
            "--quiet" => {}
            "--emulated" => hardware.push(a.clone()),
            "--port" | "--imu" | "--motor-fault" | "--imu-fault" => {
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
            "usage: cargo xtask experiment NAME|all [--quiet] [--emulated | --port P --imu I]; scenarios: {}",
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
    std::thread::scope(|scope| {
        for _ in 0..workers.min(names.len()) {
            scope.spawn(|| {
                // The lock is taken and released inside `next`, never held across a run.
                let next = || queue.lock().ok().and_then(|mut q| q.next());
                while let Some(n) = next() {
                    if let Err(e) = run_one(&bin, n, quiet, names.len() > 1, &hardware) {
                        eprintln!("{n}: {e:#}");
                        if let Ok(mut f) = failed.lock() {
                            f.push(n.clone());
                        }
                    }
                }
            });
        }
    });
    let failed = failed
        .into_inner()
        .unwrap_or_else(std::sync::PoisonError::into_inner);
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
/// is the terminal's (a progress bar).
fn run_one(bin: &Path, name: &str, quiet: bool, pipe: bool, hardware: &[String]) -> Result<()> {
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
    if !status.success() {
        bail!("softilc run failed ({status})");
    }
    Ok(())
}

/// The shipped sweeps (`scenarios/sweeps/*.ron`), by name.
fn sweep_names() -> Result<Vec<String>> {
    ron_stems("scenarios/sweeps")
}

/// `cargo xtask sweep NAME [--jobs N] [--quiet]`: `softilc sweep scenarios/sweeps/NAME.ron
/// --out out/sweep-NAME`.
fn sweep() -> Result<()> {
    let args: Vec<String> = std::env::args().skip(2).collect();
    let mut passed: Vec<String> = Vec::new();
    let mut positional = Vec::new();
    let mut it = args.iter();
    while let Some(a) = it.next() {
        match a.as_str() {
            "--quiet" => passed.push(a.clone()),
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
            "usage: cargo xtask sweep NAME [--jobs N] [--quiet]; sweeps: {}",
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
    if !status.success() {
        bail!("softilc sweep failed ({status})");
    }
    Ok(())
}

/// The figures of one controller run in a summary.
struct Run {
    converged: bool,
    rms: Vec<f64>,
    error: Option<String>,
}

fn runs_of(summary: &serde_json::Value) -> Vec<(String, Run)> {
    summary["runs"]
        .as_array()
        .map(|runs| {
            runs.iter()
                .map(|r| {
                    let rms = r["per_iteration"]
                        .as_array()
                        .map(|v| v.iter().filter_map(|i| i["rms"].as_f64()).collect())
                        .unwrap_or_default();
                    let name = r["controller"].as_str().unwrap_or("?").to_owned();
                    (
                        name,
                        Run {
                            converged: r["converged"].as_bool().unwrap_or(false),
                            rms,
                            error: r["error"].as_str().map(str::to_owned),
                        },
                    )
                })
                .collect()
        })
        .unwrap_or_default()
}

fn results() -> Result<()> {
    let mut table = String::from(
        "| scenario | controller | converged | iterations | RMS j = 0 | RMS final | PD RMS |\n|---|---|---|---|---|---|---|\n",
    );
    let mut summaries = std::collections::BTreeMap::new();
    let mut series = std::collections::BTreeMap::new();
    for name in scenario_names()? {
        let path = root().join("out").join(&name).join("summary.json");
        let Ok(text) = std::fs::read_to_string(&path) else {
            bail!(
                "{} is missing: run `cargo xtask experiment all` first",
                path.display()
            );
        };
        let summary: serde_json::Value =
            serde_json::from_str(&text).with_context(|| format!("parsing {}", path.display()))?;
        if summary.get("speed_series").is_some() {
            series.insert(name, summary);
            continue;
        }
        let pd = summary["pd_baseline"]["rms"]
            .as_f64()
            .map_or("—".to_owned(), |x| format!("{x:.4}"));
        for (controller, run) in runs_of(&summary) {
            let first = run
                .rms
                .first()
                .map_or("—".to_owned(), |x| format!("{x:.4}"));
            let last = run.rms.last().map_or("—".to_owned(), |x| format!("{x:.4}"));
            let converged = match (&run.error, run.converged) {
                (Some(_), _) => "stopped (error)",
                (None, true) => "yes",
                (None, false) => "no",
            };
            table.push_str(&format!(
                "| {name} | {controller} | {converged} | {} | {first} | {last} | {pd} |\n",
                run.rms.len()
            ));
        }
        summaries.insert(name, summary);
    }
    let main_run = |name: &str, controller: &str| -> Option<Run> {
        summaries.get(name).and_then(|s| {
            runs_of(s)
                .into_iter()
                .find(|(c, _)| c == controller)
                .map(|(_, r)| r)
        })
    };
    let pd = |name: &str| {
        summaries
            .get(name)
            .and_then(|s| s["pd_baseline"]["rms"].as_f64())
    };
    let fmt = |x: Option<f64>| x.map_or("—".to_owned(), |v| format!("{v:.4}"));
    let last = |r: &Option<Run>| r.as_ref().and_then(|r| r.rms.last().copied());
    let first = |r: &Option<Run>| r.as_ref().and_then(|r| r.rms.first().copied());
    let mut claims =
        String::from("| claim (Sec. V-D) | reproduced on the twin | numbers |\n|---|---|---|\n");
    let converged: Vec<&String> = summaries
        .keys()
        .filter(|n| main_run(n, "ilc").is_some_and(|r| r.converged))
        .collect();
    claims.push_str(&format!(
        "| the controller converges on every case | {} | default ILC meets its tolerance on {} of {} scenarios{} |\n",
        if converged.len() == summaries.len() { "yes" } else { "no" },
        converged.len(),
        summaries.len(),
        {
            let open: Vec<String> = summaries.keys().filter(|n| !converged.contains(n)).cloned().collect();
            let verb = if open.len() == 1 { " does not" } else { " do not" };
            if open.is_empty() { String::new() } else { format!(" ({}{verb})", open.join(", ")) }
        }
    ));
    let (mb, zero) = (
        first(&main_run("initial-guess-model", "ilc")),
        first(&main_run("initial-guess-zero", "ilc")),
    );
    let (mb2, zero2) = (
        first(&main_run("sim-2pcc", "model-based")),
        first(&main_run("sim-2pcc", "ilc")),
    );
    let lowers =
        mb.zip(zero).is_some_and(|(a, b)| a < b) && mb2.zip(zero2).is_some_and(|(a, b)| a < b);
    claims.push_str(&format!(
        "| a model-based u₀ lowers the first RMS | {} | Initial Guess {} (eq. 25) vs {} (u₀ = 0); 2PCC {} vs {} |\n",
        if lowers { "yes" } else { "no" }, fmt(mb), fmt(zero), fmt(mb2), fmt(zero2)
    ));
    let beats: Vec<String> = ["initial-guess-pd", "sim-2pcc", "sim-poly"]
        .iter()
        .map(|n| {
            format!(
                "{n}: ILC {} vs PD {}",
                fmt(last(&main_run(n, "ilc"))),
                fmt(pd(n))
            )
        })
        .collect();
    let ilc_better = ["initial-guess-pd", "sim-2pcc", "sim-poly"]
        .iter()
        .all(|n| {
            last(&main_run(n, "ilc"))
                .zip(pd(n))
                .is_some_and(|(a, b)| a < b)
        });
    claims.push_str(&format!(
        "| ILC beats PD | {} | {} |\n",
        if ilc_better { "yes" } else { "partly" },
        beats.join("; ")
    ));
    let mut speed_table = String::new();
    // (duration, ILC final RMS, PD RMS, converged, iterations) per point of the series.
    type Point = (f64, Option<f64>, Option<f64>, bool, u64);
    let points: Vec<Point> = series
        .get("speed-series")
        .and_then(|s| s["speed_series"].as_array())
        .map(|v| {
            v.iter()
                .map(|p| {
                    (
                        p["duration"].as_f64().unwrap_or(f64::NAN),
                        p["rms_final"].as_f64(),
                        p["pd_rms"].as_f64(),
                        p["converged"].as_bool().unwrap_or(false),
                        p["iterations"].as_u64().unwrap_or(0),
                    )
                })
                .collect()
        })
        .unwrap_or_default();
    if !points.is_empty() {
        speed_table.push_str("| duration (s) | ILC converged | iterations | ILC final RMS | PD RMS | PD − ILC | PD / ILC |\n|---|---|---|---|---|---|---|\n");
        for &(d, ilc, pd, conv, its) in &points {
            let gap = ilc.zip(pd).map(|(i, p)| p - i);
            let ratio = ilc.zip(pd).map(|(i, p)| p / i);
            speed_table.push_str(&format!(
                "| {d} | {} | {its} | {} | {} | {} | {} |\n",
                if conv { "yes" } else { "no" },
                fmt(ilc),
                fmt(pd),
                fmt(gap),
                ratio.map_or("—".into(), |r| format!("{r:.1}×"))
            ));
        }
    }
    // Fastest first: "more so" means the gap PD − ILC grows as the duration shrinks.
    let compared: Vec<(f64, f64, f64)> = points
        .iter()
        .filter_map(|&(d, i, p, _, _)| i.zip(p).map(|(i, p)| (d, p - i, p / i)))
        .collect();
    let grows = |pick: fn(&(f64, f64, f64)) -> f64| {
        compared.len() >= 3 && compared.windows(2).all(|w| pick(&w[0]) > pick(&w[1]))
    };
    match (compared.first(), compared.last()) {
        (Some(fast), Some(slow)) if compared.len() >= 3 => claims.push_str(&format!(
            "| … more so at higher speed | {} | speed series ({} durations): PD − ILC {:.4} at {} s vs {:.4} at {} s; PD / ILC {:.1}× vs {:.1}× |\n",
            match (grows(|c| c.1), grows(|c| c.2)) {
                (true, true) => "yes",
                (true, false) | (false, true) => "partly",
                (false, false) => "no",
            },
            compared.len(),
            fast.1,
            fast.0,
            slow.1,
            slow.0,
            fast.2,
            slow.2,
        )),
        _ => claims.push_str(
            "| … more so at higher speed | not measured | `speed-series` has fewer than three durations with both ILC and PD figures |\n",
        ),
    }
    let dist = main_run("disturbance", "ilc");
    // The hits show (the RMS of each hit iteration rises above the one before) and the
    // learning recovers (it converges after them).
    let shown = |rms: &[f64]| {
        [2usize, 4]
            .iter()
            .all(|&j| j < rms.len() && rms[j] > rms[j - 1])
    };
    let hit = dist.as_ref().map(|r| {
        let rms = &r.rms;
        let at = |j: usize| rms.get(j).copied();
        format!(
            "RMS j = 1: {}, 2: {} (hit), 3: {}, 4: {} (hit), 5: {}; final {} after {} iterations",
            fmt(at(1)),
            fmt(at(2)),
            fmt(at(3)),
            fmt(at(4)),
            fmt(at(5)),
            fmt(rms.last().copied()),
            rms.len()
        )
    });
    claims.push_str(&format!(
        "| the hits at j = 2 and 4 show, and are recovered | {} | {} |\n",
        if dist.as_ref().is_some_and(|r| r.converged && shown(&r.rms)) {
            "yes"
        } else {
            "no"
        },
        hit.unwrap_or_default()
    ));
    let (load, free) = (main_run("track-load", "ilc"), main_run("track", "ilc"));
    claims.push_str(&format!(
        "| the 200 g load is learned | {} | Track with load {} → {} ({} its) vs without {} |\n",
        if load.as_ref().is_some_and(|r| r.converged) {
            "yes"
        } else {
            "no"
        },
        fmt(first(&load)),
        fmt(last(&load)),
        load.as_ref().map_or(0, |r| r.rms.len()),
        fmt(last(&free))
    ));
    let (two, poly) = (main_run("sim-2pcc", "ilc"), main_run("sim-poly", "ilc"));
    claims.push_str(&format!(
        "| the underactuated 2PCC and Poly are tracked | {} | 2PCC {} → {}; Poly {} → {} |\n",
        if two
            .as_ref()
            .zip(poly.as_ref())
            .is_some_and(|(a, b)| a.converged && b.converged)
        {
            "yes"
        } else {
            "partly"
        },
        fmt(first(&two)),
        fmt(last(&two)),
        fmt(first(&poly)),
        fmt(last(&poly))
    ));
    let robustness = robustness_section()?;
    let laws = laws_section()?;
    let tuning = tuning_section()?;
    let text = format!(
        "# Results on the simulated twin\n\nGenerated by `cargo xtask results` from `out/*/summary.json` (after `cargo xtask experiment all`,\n`cargo xtask sweep robustness`, `cargo xtask sweep laws` and `cargo xtask sweep track-gains`); do not edit by hand. How the\ndefaults were chosen, and what is open: `docs/learning.md`.\n\n## Every run\n\n{table}\n## The paper's claims\n\n{claims}\n## Speed series (`scenarios/speed-series.ron`)\n\nThe same path at each duration, ILC (eq. 25 start, default law) against PD output feedback.\n\n{speed_table}\n{robustness}\n{laws}\n{tuning}"
    );
    let path = root().join("docs/results.md");
    std::fs::write(&path, &text).with_context(|| format!("writing {}", path.display()))?;
    eprintln!("wrote {}", path.display());
    // The page version, through softilc (which renders Markdown for its run pages too).
    let bin = build_softilc(true)?;
    run_softilc(&bin, &["index", "--markdown", "docs/results.md", "out"])
}

/// A sweep's `summary.json` (`out/sweep-NAME/`), or an error saying how to make it.
fn sweep_summary(name: &str) -> Result<serde_json::Value> {
    let path = root().join(format!("out/sweep-{name}/summary.json"));
    let text = std::fs::read_to_string(&path).with_context(|| {
        format!(
            "{} is missing: run `cargo xtask sweep {name}` first",
            path.display()
        )
    })?;
    let summary: serde_json::Value =
        serde_json::from_str(&text).with_context(|| format!("parsing {}", path.display()))?;
    if summary["complete"] != true {
        bail!(
            "{} is from a sweep that did not finish: run `cargo xtask sweep {name}` again",
            path.display()
        );
    }
    Ok(summary)
}

/// One sweep cell as a table entry: converged (iterations to tolerance), or not, and the final RMS.
fn cell_entry(cell: &serde_json::Value) -> String {
    let rms = cell["final_rms"]
        .as_f64()
        .map_or("—".to_owned(), |x| format!("{x:.4}"));
    if let Some(error) = cell["error"].as_str() {
        let short: String = error.chars().take(48).collect();
        return format!("✗ stopped ({short}…)");
    }
    match (
        cell["converged"].as_bool(),
        cell["iterations_to_tolerance"].as_u64(),
    ) {
        (Some(true), Some(j)) => format!("✓ j = {j}, {rms}"),
        _ => format!("✗ {rms} after {}", cell["iterations"].as_u64().unwrap_or(0)),
    }
}

/// The robustness table: rows the scenarios, columns the cases of `scenarios/sweeps/robustness.ron`.
fn robustness_section() -> Result<String> {
    cases_section(
        "robustness",
        "## Robustness (`scenarios/sweeps/robustness.ron`)\n\nEach scenario's shipped default law against a true plant that differs from its model (`plant.scale`,\nnoise on y and ẏ, an initial-state error), and the paper's eq. (34) law on the nominal plant. Each cell:\n`✓ j = N, x`: converged, N the first iteration below the tolerance, x the final RMS; `✗ x after N`: not\nconverged in the scenario's N iterations. Why each fails or holds: `docs/learning.md`, \"Robustness\".\n\n",
    )
}

/// The learning laws side by side: the cases of `scenarios/sweeps/laws.ron`.
fn laws_section() -> Result<String> {
    cases_section(
        "laws",
        "## Learning laws (`scenarios/sweeps/laws.ron`)\n\nThe shipped default law, norm-optimal ILC and the gradient law on the trial linearisation (at their\nschema defaults: `NormOptimal()`, `Gradient()`), and the paper's eq. (34), each with the scenario's\nown stop rule and budget. Cells as above (Regulation's measure is the final-time error; its cells\nshow the RMS). How the trial-domain laws work and where they fail: `docs/learning.md`,\n\"Norm-optimal ILC\".\n\n",
    )
}

/// A table of a named-case sweep: rows the scenarios, columns the cases, `intro` above it.
fn cases_section(sweep: &str, intro: &str) -> Result<String> {
    let summary = sweep_summary(sweep)?;
    let cells = summary["cells"].as_array().cloned().unwrap_or_default();
    let mut cases: Vec<String> = Vec::new();
    let mut scenarios: Vec<String> = Vec::new();
    for c in &cells {
        let (scenario, case) = (
            c["scenario"].as_str().unwrap_or("").to_owned(),
            c["cell"].as_str().unwrap_or("").to_owned(),
        );
        if !scenarios.contains(&scenario) {
            scenarios.push(scenario);
        }
        if !cases.contains(&case) {
            cases.push(case);
        }
    }
    let mut out = String::from(intro);
    out.push_str(&format!("| scenario | {} |\n", cases.join(" | ")));
    out.push_str(&format!("|---|{}\n", "---|".repeat(cases.len())));
    let mut survived = vec![0usize; cases.len()];
    let mut applicable = vec![0usize; cases.len()];
    for scenario in &scenarios {
        let row: Vec<String> = cases
            .iter()
            .enumerate()
            .map(|(i, case)| {
                let cell = cells
                    .iter()
                    .find(|c| c["scenario"] == scenario.as_str() && c["cell"] == case.as_str());
                if cell.is_some_and(|c| c["converged"] == true) {
                    survived[i] += 1;
                }
                applicable[i] += usize::from(cell.is_some());
                cell.map_or("n/a".to_owned(), cell_entry)
            })
            .collect();
        out.push_str(&format!("| {scenario} | {} |\n", row.join(" | ")));
    }
    out.push_str(&format!(
        "| **converged** | {} |\n",
        survived
            .iter()
            .zip(&applicable)
            .map(|(n, of)| format!("{n} of {of}"))
            .collect::<Vec<_>>()
            .join(" | ")
    ));
    let wall = summary["wall_time"].as_f64().unwrap_or(f64::NAN);
    out.push_str(&format!(
        "\n{} cells in {wall:.1} s on {} parallel jobs.\n",
        cells.len(),
        summary["jobs"].as_u64().unwrap_or(1)
    ));
    Ok(out)
}

/// Gain tuning: the K_P × K_V sweep on Track as a table of iterations to tolerance.
fn tuning_section() -> Result<String> {
    let summary = sweep_summary("track-gains")?;
    let axes = summary["axes"].as_array().cloned().unwrap_or_default();
    let values = |i: usize| -> Vec<serde_json::Value> {
        axes.get(i)
            .and_then(|a| a["values"].as_array().cloned())
            .unwrap_or_default()
    };
    let name = |i: usize| {
        axes.get(i)
            .and_then(|a| a["field"].as_str())
            .unwrap_or("?")
            .to_owned()
    };
    let (rows, columns) = (values(0), values(1));
    let cells = summary["cells"].as_array().cloned().unwrap_or_default();
    let mut out = format!(
        "## Gain tuning (`scenarios/sweeps/track-gains.ron`)\n\nThe default law on Track over {} × {}: first iteration below the tolerance (and final RMS); the\nheat map is `out/sweep-track-gains/heatmap-track.svg`.\n\n| {} ↓ {} → | {} |\n|---|{}\n",
        name(0),
        name(1),
        name(0),
        name(1),
        columns
            .iter()
            .map(|v| v.to_string())
            .collect::<Vec<_>>()
            .join(" | "),
        "---|".repeat(columns.len())
    );
    for row in &rows {
        let entries: Vec<String> = columns
            .iter()
            .map(|column| {
                cells
                    .iter()
                    .find(|c| c["overrides"][name(0)] == *row && c["overrides"][name(1)] == *column)
                    .map_or("—".to_owned(), cell_entry)
            })
            .collect();
        out.push_str(&format!("| {row} | {} |\n", entries.join(" | ")));
    }
    Ok(out)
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
        "results" => results(),
        "sweep" => sweep(),
        other => bail!("unknown task {other:?}; tasks: ci, robots, experiment, sweep, results"),
    }
}
