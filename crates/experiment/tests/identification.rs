//! Identification on the twin (docs/identify.md): excite the hidden arm
//! `rig-delta-pcc-unknown.ron` (stiffness ×0.7, mass and inertia ×1.3, damping ×1.5 against
//! `rig-delta-pcc.ron`), fit from the nominal file, and compare with the truth; and the fit's
//! refusals.

use identify::{ExcitationSettings, FitOptions};
use softilc_experiment::{
    ExciteRequest, Identified, IdentifyRequest, OUTPUT_ERROR_ITERATIONS, Sensing, excite,
    identify_robot,
};
use std::path::{Path, PathBuf};

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn temp_dir(tag: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("softilc-identify-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("temp dir");
    dir
}

const START: &str = "scenarios/robots/rig-delta-pcc.ron";
const TRUTH: &str = "scenarios/robots/rig-delta-pcc-unknown.ron";
const FIVE: [&str; 5] = ["kappa", "d", "kappa_dl", "d_dl", "mass"];

fn robot(path: &str) -> softilc_files::Robot {
    softilc_files::load_robot(&repo().join(path)).expect("shipped robot")
}

/// κ, d, κ_δL, d_δL, m of the hidden arm.
fn truth() -> [f64; 5] {
    let s = &robot(TRUTH).spec.segments[0];
    [s.kappa, s.d, s.kappa_dl, s.d_dl, s.mass]
}

/// The default excitation (60 s) of the hidden arm, designed on the nominal file.
fn record(dir: &Path, seed: u64, sensing: Sensing) {
    excite(&ExciteRequest {
        robot: robot(START),
        plant: Some(robot(TRUTH)),
        settings: ExcitationSettings {
            seed,
            ..ExcitationSettings::default()
        },
        sensing,
        out: dir.to_path_buf(),
    })
    .expect("excitation on the twin");
}

fn request(data: &Path, validate: &Path, out: &Path, free: &[&str]) -> IdentifyRequest {
    IdentifyRequest {
        data: vec![data.to_path_buf()],
        robot: repo().join(START),
        free: free.iter().map(|s| s.to_string()).collect(),
        out: out.to_path_buf(),
        validate: vec![validate.to_path_buf()],
        smoothing: (25, 6),
        options: FitOptions::default(),
        dl_offset: false,
        output_error: None,
    }
}

/// Each fitted value's relative error against the truth, printed.
fn errors(found: &Identified) -> Vec<f64> {
    let truth = truth();
    (found.fit.names.iter().enumerate())
        .map(|(i, name)| {
            let rel = found.fit.values[i] / truth[i] - 1.0;
            eprintln!(
                "{name}: {:.6e} ± {:.1e} (truth {:.6e}): {:+.4} %",
                found.fit.values[i],
                found.fit.std_errors[i],
                truth[i],
                100.0 * rel
            );
            rel
        })
        .collect()
}

#[test]
fn noise_free_trials_give_every_parameter_within_a_tenth_of_a_percent() {
    let dir = temp_dir("noise-free");
    record(&dir.join("data"), 1, Sensing::default());
    record(&dir.join("held-out"), 2, Sensing::default());
    let out = dir.join("fitted.ron");
    let found = identify_robot(&request(
        &dir.join("data"),
        &dir.join("held-out"),
        &out,
        &FIVE,
    ))
    .expect("a fit");
    for (rel, name) in errors(&found).iter().zip(FIVE) {
        assert!(rel.abs() < 1e-3, "{name}: {:+.4} %", 100.0 * rel);
    }
    // The held-out trials: the fitted model reproduces them, the nominal one does not.
    for (fitted, start) in &found.validation {
        eprintln!(
            "fit % {:?} (nominal model {:?})",
            fitted.fit_percent, start.fit_percent
        );
        assert!(
            fitted.fit_percent.iter().all(|&f| f > 99.0),
            "{:?}",
            fitted.fit_percent
        );
        assert!(
            start.fit_percent.iter().any(|&f| f < 90.0),
            "{:?}",
            start.fit_percent
        );
    }
    // The fitted file is the start file with the values in place, and says where they came from.
    let text = std::fs::read_to_string(&out).expect("written");
    assert!(
        text.starts_with("// Fitted by `softilc identify` on 20"),
        "{text}"
    );
    assert!(text.contains("segments[0].kappa = 7.0"), "{text}");
    assert!(
        text.contains("// The rig's simulated twin"),
        "the start file's own comments stay"
    );
    let fitted = softilc_files::load_robot(&out).expect("the fitted file reads");
    assert!((fitted.spec.segments[0].kappa - 7.0).abs() < 7e-3);
    assert_eq!(
        fitted.name, "rig-delta-pcc",
        "the start file's name, for scenarios to use"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn realistic_sensing_gives_stiffness_and_damping_within_two_percent() {
    // The rig's IMU noise on the bends (σ = 0.005 rad) and its encoders' 15 µm on δL.
    let sensing = Sensing {
        angle_noise: 0.005,
        dl_step: 15e-6,
    };
    let dir = temp_dir("noisy");
    record(&dir.join("data"), 1, sensing);
    record(&dir.join("held-out"), 2, sensing);
    let found = identify_robot(&request(
        &dir.join("data"),
        &dir.join("held-out"),
        &dir.join("fitted.ron"),
        &FIVE,
    ))
    .expect("a fit");
    let rel = errors(&found);
    for (i, limit) in [0.02, 0.02, 0.02, 0.05, 0.02].iter().enumerate() {
        assert!(
            rel[i].abs() < *limit,
            "{}: {:+.3} %",
            FIVE[i],
            100.0 * rel[i]
        );
        // The standard error is honest: the truth lies within three of them.
        let se = found.fit.std_errors[i] / truth()[i];
        assert!(
            rel[i].abs() < 3.0 * se + 1e-4,
            "{}: {:+.3} % ± {:.3} %",
            FIVE[i],
            100.0 * rel[i],
            100.0 * se
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn what_the_data_cannot_separate_is_named_and_nothing_is_written() {
    // With noise, the tendon radius scales the bending moment as κ and d do: free motion
    // gives only their ratios, and gravity's share of the bend is too small to set the scale.
    let sensing = Sensing {
        angle_noise: 0.005,
        dl_step: 15e-6,
    };
    let dir = temp_dir("inseparable");
    record(&dir.join("data"), 1, sensing);
    let out = dir.join("fitted.ron");
    let mut six = FIVE.to_vec();
    six.push("tendon_radius");
    let err = identify_robot(&IdentifyRequest {
        validate: vec![],
        ..request(&dir.join("data"), &dir.join("data"), &out, &six)
    })
    .expect_err("the radius cannot be separated")
    .to_string();
    assert!(err.contains("tendon_radius to ±"), "{err}");
    assert!(err.contains("fix one of them"), "{err}");
    assert!(err.contains("nothing written"), "{err}");
    assert!(!out.exists(), "a refused fit writes nothing");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn bad_data_and_names_are_refused_naming_the_problem() {
    let dir = temp_dir("bad");
    let data = dir.join("data");
    excite(&ExciteRequest {
        robot: robot(START),
        plant: None,
        settings: ExcitationSettings {
            duration: 25.0,
            ..ExcitationSettings::default()
        },
        sensing: Sensing::default(),
        out: data.clone(),
    })
    .expect("excitation");
    let out = dir.join("fitted.ron");
    let attempt = |req: IdentifyRequest| identify_robot(&req).expect_err("refused").to_string();
    // Another robot's traces: three tendons, not four.
    let err = attempt(IdentifyRequest {
        robot: repo().join("scenarios/robots/rig3-delta-pcc.ron"),
        ..request(&data, &data, &out, &FIVE)
    });
    assert!(err.contains("traces of another robot"), "{err}");
    // A --free name the robot file does not have.
    let err = attempt(request(&data, &data, &out, &["kappa", "stiffness"]));
    assert!(err.contains("no parameter `stiffness`"), "{err}");
    // A time column that goes back.
    let file = data.join("trial-00-static.csv");
    let text = std::fs::read_to_string(&file).expect("trial");
    let mut lines: Vec<String> = text.lines().map(str::to_owned).collect();
    lines.swap(10, 11);
    std::fs::write(&file, lines.join("\n")).expect("write");
    let err = attempt(request(&data, &data, &out, &FIVE));
    assert!(
        err.contains("trial-00-static.csv:12: time") && err.contains("does not increase"),
        "{err}"
    );
    // Too little data: the first 0.3 s of a trial.
    lines.swap(10, 11);
    std::fs::write(&file, lines[..31].join("\n")).expect("write");
    std::fs::remove_file(data.join("trial-01-dynamic.csv")).ok();
    let err = attempt(request(&data, &data, &out, &FIVE));
    assert!(err.contains("samples"), "{err}");
    assert!(!out.exists());
    let _ = std::fs::remove_dir_all(&dir);
}

/// Output error removes what the smoothing costs equation error: with a coarse filter
/// (half-width 40, degree 2) the noise-free fit's damping and mass come out biased (d_δL
/// +2.6 %, mass −0.3 %); refined by Levenberg–Marquardt on the twin's simulation, every
/// parameter is back within 0.01 % and the simulation error falls at least tenfold on every
/// coordinate; the fitted file says so.
#[test]
fn output_error_removes_the_smoothing_bias_of_equation_error() {
    let dir = temp_dir("output-error");
    record(&dir.join("data"), 1, Sensing::default());
    let out = dir.join("fitted.ron");
    let coarse = |output_error: Option<usize>| IdentifyRequest {
        smoothing: (40, 2),
        validate: vec![],
        output_error,
        ..request(&dir.join("data"), &dir.join("data"), &out, &FIVE)
    };
    let biased = identify_robot(&coarse(None)).expect("equation error");
    let worst = errors(&biased).iter().fold(0.0f64, |m, r| m.max(r.abs()));
    assert!(
        worst > 0.01,
        "the coarse filter biases equation error ({worst})"
    );
    // Cut short, it says so and writes nothing.
    std::fs::remove_file(&out).expect("equation error wrote its fit");
    let err = identify_robot(&coarse(Some(1))).expect_err("one iteration is not enough");
    assert!(
        err.to_string().contains("did not converge in 1 iterations") && !out.exists(),
        "{err}"
    );
    let refined = identify_robot(&coarse(Some(OUTPUT_ERROR_ITERATIONS))).expect("output error");
    for (rel, name) in errors(&refined).iter().zip(FIVE) {
        assert!(rel.abs() < 1e-4, "{name}: {:+.4} %", 100.0 * rel);
    }
    let (iterations, from, to) = refined.refinement.clone().expect("refined");
    eprintln!("{iterations} iterations, simulation RMS {from:?} → {to:?}");
    assert!(
        from.iter().zip(&to).all(|(a, b)| *b * 10.0 < *a),
        "{from:?} → {to:?}"
    );
    let text = std::fs::read_to_string(&out).expect("written");
    assert!(
        text.contains("// Then output error (Levenberg–Marquardt"),
        "{text}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}
