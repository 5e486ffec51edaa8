//! Sweeps at scale: Monte Carlo samples, a sweep killed with SIGKILL and resumed, and a sweep
//! handed to SLURM as a job array (its script run here task by task, as the nodes would) and
//! collected into the same files as the sweep run here.

use softilc::{Distribution, FieldMap, SamplesSpec, SweepValue, draw_samples, load_sweep};
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::time::{Duration, Instant};

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn temp_dir(tag: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("softilc-scale-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("temp dir");
    dir
}

/// A Monte Carlo sweep over Track, `n` samples: κ and mass uncertain, and the trial budget
/// drawn from 1–4 (one trial never reaches Track's tolerance: some samples fail).
fn monte_carlo(dir: &Path, n: usize) -> PathBuf {
    let track = repo().join("scenarios/track.ron");
    let file = dir.join("mc.ron");
    std::fs::write(
        &file,
        format!(
            r#"Sweep(
    name: "mc",
    scenarios: [{:?}],
    samples: (n: {n}, seed: 7, draw: {{
        "plant.scale.kappa": Uniform(0.7, 1.3),
        "plant.scale.mass": Normal(1.0, 0.1),
        "stop.max_iterations": Integer(1, 4),
    }}),
)"#,
            track.to_str().expect("utf-8 path")
        ),
    )
    .expect("write sweep");
    file
}

fn softilc(args: &[&std::ffi::OsStr]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_softilc"))
        .args(args)
        .output()
        .expect("softilc runs")
}

fn sweep(file: &Path, out: &Path, extra: &[&str]) -> Output {
    let mut args: Vec<&std::ffi::OsStr> = vec![
        "sweep".as_ref(),
        file.as_os_str(),
        "--out".as_ref(),
        out.as_os_str(),
    ];
    args.extend(extra.iter().map(std::ffi::OsStr::new));
    softilc(&args)
}

/// `softilc sweep FILE --emit slurm DIR EXTRA…`.
fn emit_slurm(file: &Path, dir: &Path, extra: &[&str]) -> Output {
    let mut args: Vec<&std::ffi::OsStr> = vec![
        "sweep".as_ref(),
        file.as_os_str(),
        "--emit".as_ref(),
        "slurm".as_ref(),
        dir.as_os_str(),
    ];
    args.extend(extra.iter().map(std::ffi::OsStr::new));
    softilc(&args)
}

/// `softilc sweep collect DIR`.
fn collect(dir: &Path) -> Output {
    softilc(&["sweep".as_ref(), "collect".as_ref(), dir.as_os_str()])
}

/// Array task `t` of the emitted `dir` as SLURM runs it: the script with its task id, with
/// `softilc` as the command line it runs.
fn array_task(dir: &Path, t: usize, softilc: &std::ffi::OsStr) -> Output {
    Command::new("bash")
        .arg(dir.join("sweep.sbatch"))
        .env("SLURM_ARRAY_TASK_ID", t.to_string())
        .env("SOFTILC", softilc)
        .output()
        .expect("bash runs")
}

fn read_json(path: &Path) -> serde_json::Value {
    serde_json::from_slice(
        &std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display())),
    )
    .expect("JSON")
}

/// A sweep's summary without what depends on how it ran (jobs, wall time, cells kept, each
/// cell's seconds): what must be equal bit for bit, however the cells were run.
fn results(out: &Path) -> serde_json::Value {
    let mut s = read_json(&out.join("summary.json"));
    let object = s.as_object_mut().expect("object");
    for key in ["jobs", "wall_time", "reused"] {
        object.remove(key);
    }
    for cell in object["cells"].as_array_mut().expect("cells") {
        cell.as_object_mut().expect("cell").remove("seconds");
    }
    s
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

#[test]
fn each_sample_is_drawn_from_its_own_stream_within_its_distribution() {
    let spec = |n: usize, seed: u64| SamplesSpec {
        n,
        seed,
        draw: FieldMap(vec![
            ("plant.scale.kappa".into(), Distribution::Uniform(0.7, 1.3)),
            ("plant.scale.mass".into(), Distribution::Normal(1.0, 0.1)),
            ("controller.kp".into(), Distribution::LogUniform(1.0, 100.0)),
            ("plant.seed".into(), Distribution::Integer(3.0, 5.0)),
        ]),
    };
    let many = draw_samples(&spec(4000, 1));
    // Sample k's values do not depend on n (its name's padding does).
    let few = draw_samples(&spec(10, 1));
    let values = |cells: &[softilc::Combination]| -> Vec<softilc::Overrides> {
        cells.iter().map(|(_, o, _)| o.clone()).collect()
    };
    assert_eq!(values(&few), values(&many[..10]));
    assert_eq!(
        (few[3].0.as_str(), many[42].0.as_str()),
        ("sample-00003", "sample-00042")
    );
    // The draws themselves, pinned: a change of generator or algorithm (rand's StdRng is
    // ChaCha12; rand_distr's Normal) changes every Monte Carlo result, and must be seen.
    let pinned = [
        1.278176916765422,
        0.938891149724214,
        1.3183644299464834,
        3.0,
    ];
    let first: Vec<SweepValue> = pinned.iter().map(|&x| SweepValue::Number(x)).collect();
    assert_eq!(
        few[0]
            .1
            .0
            .iter()
            .map(|(_, v)| v.clone())
            .collect::<Vec<_>>(),
        first
    );
    assert_ne!(draw_samples(&spec(10, 2))[0].1, few[0].1, "another seed");
    let column = |field: usize| -> Vec<f64> {
        many.iter()
            .map(|(_, o, _)| match &o.0[field].1 {
                SweepValue::Number(x) => *x,
                other => panic!("{other:?}"),
            })
            .collect()
    };
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    let n = many.len() as f64;
    // Uniform(0.7, 1.3): inside, mean 1 (σ of the mean 0.173/√n: 4.3σ is 0.012).
    let kappa = column(0);
    assert!(kappa.iter().all(|k| (0.7..1.3).contains(k)));
    assert!((mean(&kappa) - 1.0).abs() < 4.3 * 0.3 / 3f64.sqrt() / n.sqrt());
    // Normal(1, 0.1): mean within 4.3σ/√n, standard deviation within 5 %.
    let mass = column(1);
    let m = mean(&mass);
    let sd = (mass.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
    assert!((m - 1.0).abs() < 4.3 * 0.1 / n.sqrt(), "{m}");
    assert!((sd - 0.1).abs() < 0.005, "{sd}");
    // LogUniform(1, 100): log10 uniform on [0, 2), median near 10.
    let kp = column(2);
    assert!(kp.iter().all(|k| (1.0..100.0).contains(k)));
    let below_ten = kp.iter().filter(|k| **k < 10.0).count() as f64 / n;
    assert!((below_ten - 0.5).abs() < 0.04, "{below_ten}");
    // Integer(3, 5): whole numbers 3, 4 and 5, each about a third.
    let seeds = column(3);
    for v in [3.0, 4.0, 5.0] {
        let share = seeds.iter().filter(|s| **s == v).count() as f64 / n;
        assert!((share - 1.0 / 3.0).abs() < 0.04, "{v}: {share}");
    }
    assert!(seeds.iter().all(|s| [3.0, 4.0, 5.0].contains(s)));
}

#[test]
fn a_monte_carlo_sweep_reports_the_fraction_converged_its_interval_and_quantiles() {
    let dir = temp_dir("mc");
    let file = monte_carlo(&dir, 10);
    let loaded = load_sweep(&file).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(loaded.cells.len(), 10);
    let out = dir.join("out");
    let run = sweep(&file, &out, &["--jobs", "2"]);
    assert!(run.status.success(), "{}", stderr(&run));
    let s = read_json(&out.join("summary.json"));
    let cells = s["cells"].as_array().expect("cells");
    let converged = cells.iter().filter(|c| c["converged"] == true).count();
    let budget_one = cells
        .iter()
        .filter(|c| c["overrides"]["stop.max_iterations"] == 1.0)
        .count();
    assert!(budget_one > 0 && converged > 0, "the draw has both kinds");
    assert!(
        converged <= cells.len() - budget_one,
        "one trial never converges"
    );
    let mc = &s["monte_carlo"][0];
    assert_eq!(mc["scenario"], "track");
    assert_eq!(
        (mc["finished"].as_u64(), mc["converged"].as_u64()),
        (Some(10), Some(converged as u64))
    );
    let fraction = mc["fraction"].as_f64().expect("fraction");
    assert_eq!(fraction, converged as f64 / 10.0);
    let (low, high) = softilc::wilson_interval(converged, 10);
    assert_eq!(mc["interval"], serde_json::json!([low, high]));
    assert!(low < fraction && fraction < high);
    // The quantiles are values of the converged cells' first iteration below the tolerance.
    let js: Vec<f64> = cells
        .iter()
        .filter(|c| c["converged"] == true)
        .map(|c| c["iterations_to_tolerance"].as_f64().expect("j"))
        .collect();
    let median = mc["iterations"]["median"].as_f64().expect("median");
    assert!(js.contains(&median));
    assert_eq!(
        mc["iterations"]["max"].as_f64(),
        js.iter().copied().reduce(f64::max)
    );
    // The table, one row per sample in samples.csv, the histogram and the page.
    let table = std::fs::read_to_string(out.join("table.md")).expect("table");
    assert!(
        table.contains(&format!("{converged} of 10 converged")),
        "{table}"
    );
    let csv = std::fs::read_to_string(out.join("samples.csv")).expect("csv");
    assert_eq!(csv.lines().count(), 11, "{csv}");
    assert!(
        csv.starts_with("scenario,sample,plant.scale.kappa,plant.scale.mass,stop.max_iterations,")
    );
    assert!(out.join("histogram-track.png").is_file());
    let page = std::fs::read_to_string(out.join("index.html")).expect("page");
    assert!(
        page.contains("<svg") && page.contains("<table>"),
        "the page holds the figure and table"
    );
    // No figures or traces per cell unless asked: the cell keeps its scenario and summary.
    let cell = out.join("cells/track/sample-00000");
    let mut files: Vec<String> = std::fs::read_dir(&cell)
        .expect("cell folder")
        .map(|e| e.expect("entry").file_name().to_string_lossy().into_owned())
        .collect();
    files.sort();
    assert_eq!(files, ["scenario.ron", "summary.json"]);
    // The cell's own file runs alone, to the same result.
    let alone = dir.join("alone");
    let run = softilc(&[
        "run".as_ref(),
        cell.join("scenario.ron").as_os_str(),
        "--out".as_ref(),
        alone.as_os_str(),
        "--quiet".as_ref(),
    ]);
    assert!(matches!(run.status.code(), Some(0 | 3)), "{}", stderr(&run));
    assert_eq!(
        read_json(&alone.join("summary.json"))["runs"][0]["per_iteration"],
        read_json(&cell.join("summary.json"))["runs"][0]["per_iteration"]
    );
    assert!(alone.join("figures/rms.svg").is_file() && alone.join("traces").is_dir());
}

/// The finished cells' folders (their summary says complete), with their summary's bytes and
/// when it was written (a rerun writes the same bytes: the runs are deterministic).
fn finished(out: &Path) -> Vec<(PathBuf, Vec<u8>, std::time::SystemTime)> {
    let mut found = Vec::new();
    for entry in std::fs::read_dir(out.join("cells/track"))
        .into_iter()
        .flatten()
    {
        let folder = entry.expect("entry").path();
        let path = folder.join("summary.json");
        if let (Ok(bytes), Ok(meta)) = (std::fs::read(&path), std::fs::metadata(&path))
            && serde_json::from_slice::<serde_json::Value>(&bytes)
                .is_ok_and(|s| s["complete"] == true)
        {
            found.push((folder, bytes, meta.modified().expect("mtime")));
        }
    }
    found.sort();
    found
}

#[test]
fn a_sweep_killed_with_sigkill_resumes_and_runs_only_what_did_not_finish() {
    let dir = temp_dir("resume");
    let file = monte_carlo(&dir, 8);
    let whole = dir.join("whole");
    assert!(
        sweep(&file, &whole, &["--jobs", "2", "--quiet"])
            .status
            .success()
    );

    let out = dir.join("out");
    let mut child = Command::new(env!("CARGO_BIN_EXE_softilc"))
        .args([
            "sweep".as_ref(),
            file.as_os_str(),
            "--out".as_ref(),
            out.as_os_str(),
        ])
        .args(["--jobs", "1", "--quiet"])
        .spawn()
        .expect("spawns");
    let began = Instant::now();
    while finished(&out).len() < 3 && began.elapsed() < Duration::from_secs(120) {
        std::thread::sleep(Duration::from_millis(20));
    }
    child.kill().expect("SIGKILL");
    child.wait().expect("reaped");
    let done = finished(&out);
    assert!(
        (3..8).contains(&done.len()),
        "killed part-way: {} cells finished",
        done.len()
    );
    // A cell whose run was half-written when killed: its summary cut in the middle.
    let (cut, bytes, _) = &done[0];
    std::fs::write(cut.join("summary.json"), &bytes[..bytes.len() / 2]).expect("cut");
    let kept = &done[1..];
    // Past the file system's clock tick: a rerun's summary would be written later.
    std::thread::sleep(Duration::from_millis(50));

    let resumed = sweep(&file, &out, &["--jobs", "2", "--resume"]);
    let text = stderr(&resumed);
    assert!(resumed.status.success(), "{text}");
    assert!(
        text.contains(&format!("{} kept from before", kept.len())),
        "{text}"
    );
    assert_eq!(read_json(&out.join("summary.json"))["reused"], kept.len());
    for (folder, bytes, written) in kept {
        let path = folder.join("summary.json");
        assert_eq!(&std::fs::read(&path).expect("kept"), bytes);
        assert_eq!(
            std::fs::metadata(&path)
                .and_then(|m| m.modified())
                .expect("mtime"),
            *written,
            "{} was run again",
            folder.display()
        );
    }
    assert_eq!(finished(&out).len(), 8, "the cut cell ran again");
    assert_eq!(results(&out), results(&whole), "as if never killed");
    for file in [
        "table.md",
        "samples.csv",
        "index.html",
        "histogram-track.svg",
    ] {
        assert_eq!(
            std::fs::read(out.join(file)).expect("resumed"),
            std::fs::read(whole.join(file)).expect("whole"),
            "{file}"
        );
    }

    // Everything finished: a second resume runs nothing, and the folder collects as it is.
    let again = sweep(&file, &out, &["--resume"]);
    assert!(again.status.success() && stderr(&again).contains("8 kept from before"));
    let collected = collect(&out);
    assert!(collected.status.success(), "{}", stderr(&collected));
    assert_eq!(results(&out), results(&whole));
    // One stale cell (its scenario file is not the cell's any more) is the one run again.
    let stale = &done[1].0;
    std::fs::write(stale.join("scenario.ron"), "// edited\n").expect("edit");
    let one = sweep(&file, &out, &["--resume"]);
    assert!(
        stderr(&one).contains("7 kept from before"),
        "{}",
        stderr(&one)
    );
    let rewritten = std::fs::read_to_string(stale.join("scenario.ron")).expect("rewritten");
    assert!(rewritten.contains("Scenario("), "{rewritten}");
    assert_eq!(results(&out), results(&whole));
    // A changed sweep changes every cell's scenario file: nothing is kept.
    let text = std::fs::read_to_string(&file).expect("sweep");
    std::fs::write(
        &file,
        text.replace(
            "name: \"mc\",",
            "name: \"mc\", set: {\"controller.kp\": 12.0},",
        ),
    )
    .expect("edit");
    let changed = sweep(&file, &out, &["--resume", "--quiet"]);
    assert!(changed.status.success(), "{}", stderr(&changed));
    assert_eq!(read_json(&out.join("summary.json"))["reused"], 0);
}

#[test]
fn an_emitted_job_array_collects_to_the_local_sweep_bit_for_bit() {
    let dir = temp_dir("slurm");
    let file = monte_carlo(&dir, 7);
    let local = dir.join("local");
    assert!(
        sweep(&file, &local, &["--jobs", "2", "--quiet"])
            .status
            .success()
    );

    let array = dir.join("array");
    let emit = emit_slurm(&file, &array, &["--cells-per-task", "3"]);
    let text = stderr(&emit);
    assert!(emit.status.success(), "{text}");
    assert!(
        text.contains("7 cells as 3 array task(s) of 3 cell(s)"),
        "{text}"
    );
    let script = std::fs::read_to_string(array.join("sweep.sbatch")).expect("script");
    assert!(script.contains("#SBATCH --array=0-2"), "{script}");
    assert!(script.contains("--no-figures --no-traces"), "{script}");
    let emitted = read_json(&array.join("summary.json"));
    assert_eq!(emitted["complete"], false);

    // Each array task as SLURM runs it: the script with its task id.
    let task = |t: usize| {
        let run = array_task(&array, t, env!("CARGO_BIN_EXE_softilc").as_ref());
        assert!(run.status.success(), "task {t}: {}", stderr(&run));
    };
    task(0);
    task(2);
    // Task 1 has not run: collect merges what finished, names what did not, and fails.
    let partial = collect(&array);
    let text = stderr(&partial);
    assert_eq!(partial.status.code(), Some(1), "{text}");
    assert!(text.contains("4 of 7 cells collected"), "{text}");
    assert!(text.contains("sbatch --array=1 "), "{text}");
    assert_eq!(read_json(&array.join("summary.json"))["complete"], false);
    let table = std::fs::read_to_string(array.join("table.md")).expect("table");
    assert!(table.contains("Partial: 3 of 7 cells"), "{table}");
    // Emitting again keeps what finished (task 1's cells are still to run).
    let again = emit_slurm(&file, &array, &["--cells-per-task", "3", "--quiet"]);
    assert!(again.status.success(), "{}", stderr(&again));
    let partial = collect(&array);
    assert!(
        stderr(&partial).contains("4 of 7 cells collected"),
        "{}",
        stderr(&partial)
    );

    task(1);
    let collected = collect(&array);
    assert!(collected.status.success(), "{}", stderr(&collected));
    assert_eq!(results(&array), results(&local));
    for file in [
        "table.md",
        "samples.csv",
        "index.html",
        "histogram-track.svg",
        "histogram-track.png",
    ] {
        assert_eq!(
            std::fs::read(array.join(file)).expect("collected"),
            std::fs::read(local.join(file)).expect("local"),
            "{file}"
        );
    }
    // A cluster's folder resumes here like a local one: nothing left to run.
    let resumed = sweep(&file, &array, &["--resume"]);
    assert!(
        stderr(&resumed).contains("7 kept from before"),
        "{}",
        stderr(&resumed)
    );
}

#[test]
fn a_collected_grid_draws_the_local_heat_map_and_table() {
    let dir = temp_dir("grid");
    let file = dir.join("grid.ron");
    std::fs::write(
        &file,
        format!(
            r#"Sweep(
    name: "grid",
    scenarios: [{:?}],
    set: {{"stop.max_iterations": 2}},
    axes: [
        (field: "controller.kp", values: [5.0, 20.0]),
        (field: "controller.kv", values: [0.5, 1]),
    ],
)"#,
            repo()
                .join("scenarios/track.ron")
                .to_str()
                .expect("utf-8 path")
        ),
    )
    .expect("write sweep");
    let local = dir.join("local");
    assert!(sweep(&file, &local, &["--quiet"]).status.success());
    let array = dir.join("array");
    let emit = emit_slurm(&file, &array, &["--quiet"]);
    assert!(emit.status.success(), "{}", stderr(&emit));
    for t in 0..4 {
        let run = array_task(&array, t, env!("CARGO_BIN_EXE_softilc").as_ref());
        assert!(run.status.success(), "task {t}: {}", stderr(&run));
    }
    let collected = collect(&array);
    assert!(collected.status.success(), "{}", stderr(&collected));
    assert_eq!(results(&array), results(&local));
    for file in [
        "table.md",
        "index.html",
        "heatmap-track.svg",
        "heatmap-track.png",
    ] {
        assert_eq!(
            std::fs::read(array.join(file)).expect("collected"),
            std::fs::read(local.join(file)).expect("local"),
            "{file}"
        );
    }
}

#[test]
fn bad_emit_and_collect_requests_say_what_is_wrong() {
    let dir = temp_dir("bad");
    let file = monte_carlo(&dir, 2);
    let engine = softilc(&[
        "sweep".as_ref(),
        file.as_os_str(),
        "--emit".as_ref(),
        "pbs".as_ref(),
        dir.join("x").as_os_str(),
    ]);
    assert_eq!(engine.status.code(), Some(1));
    assert!(stderr(&engine).contains("slurm"), "{}", stderr(&engine));
    let nothing = collect(&dir);
    assert_eq!(nothing.status.code(), Some(1));
    assert!(
        stderr(&nothing).contains("summary.json"),
        "{}",
        stderr(&nothing)
    );
    let zero = emit_slurm(&file, &dir.join("y"), &["--cells-per-task", "0"]);
    assert_eq!(zero.status.code(), Some(1));
    assert!(stderr(&zero).contains("at least 1"), "{}", stderr(&zero));
    // The job script's paths cannot be quoted in #SBATCH lines: such a folder is refused.
    let spaced = emit_slurm(&file, &dir.join("a b"), &[]);
    assert_eq!(spaced.status.code(), Some(1));
    assert!(
        stderr(&spaced).contains("cannot quote"),
        "{}",
        stderr(&spaced)
    );
    // A task fails only for a cell that left no finished run: a run that stopped (exit 1)
    // with its summary complete is a result. Fake `softilc`s stand in for the two.
    let array = dir.join("array");
    let emit = emit_slurm(&file, &array, &["--quiet"]);
    assert!(emit.status.success(), "{}", stderr(&emit));
    let fake = |name: &str, body: &str| {
        let path = dir.join(name);
        std::fs::write(&path, format!("#!/usr/bin/env bash\n{body}\n")).expect("fake");
        use std::os::unix::fs::PermissionsExt;
        std::fs::set_permissions(&path, std::fs::Permissions::from_mode(0o755)).expect("chmod");
        path
    };
    let stopped = fake(
        "stopped.sh",
        r#"printf '{\n  "complete": true\n}\n' > "$4/summary.json"; exit 1"#,
    );
    let failed = fake("failed.sh", "exit 1");
    let task = |softilc: &Path| array_task(&array, 0, softilc.as_os_str());
    let run = task(&failed);
    assert!(!run.status.success());
    assert!(
        stderr(&run).contains("left no finished run"),
        "{}",
        stderr(&run)
    );
    let run = task(&stopped);
    assert!(run.status.success(), "{}", stderr(&run));
    // A draw the field cannot take names the sample, the field and the value.
    let text = std::fs::read_to_string(&file).expect("sweep");
    std::fs::write(
        &file,
        text.replace("Normal(1.0, 0.1)", "Uniform(-1.0, -0.5)"),
    )
    .expect("edit");
    let negative = sweep(&file, &dir.join("z"), &[]);
    let text = stderr(&negative);
    assert_eq!(negative.status.code(), Some(1));
    assert!(
        text.contains("sample-") && text.contains("plant.scale.mass takes a number > 0"),
        "{text}"
    );
}
