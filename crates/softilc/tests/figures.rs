//! The figures module: every figure is written as a PNG of the documented size and an SVG, with its data
//! lines and labels in it; odd data (NaN, empty, constant) still give valid files, and an unwritable path
//! is an error naming the file.

use softilc::figures::{RmsSeries, backbone_figure, rms_figure, tracking_figure};
use std::path::{Path, PathBuf};

/// Gravity of a standing robot (base frame): the page's up is the base z axis.
const UPRIGHT: [f64; 3] = [0.0, 0.0, -9.81];

/// A fresh, empty directory under the system temp dir, unique to this process and test.
fn out_dir(test: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("softilc-figures-{}-{test}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("create the test directory");
    dir
}

/// Removes a passing test's directory (a failing one keeps its files to look at).
fn clean(dir: &Path) {
    let _ = std::fs::remove_dir_all(dir);
}

fn with_ext(stem: &Path, ext: &str) -> PathBuf {
    let mut name = stem.as_os_str().to_owned();
    name.push(".");
    name.push(ext);
    name.into()
}

/// Checks the PNG signature and the IHDR chunk and returns (width, height) from it.
fn png_size(bytes: &[u8]) -> (u32, u32) {
    assert!(
        bytes.len() > 33,
        "a PNG has at least a signature and an IHDR chunk, got {} bytes",
        bytes.len()
    );
    assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n", "PNG signature");
    assert_eq!(&bytes[8..12], &[0, 0, 0, 13], "IHDR length");
    assert_eq!(&bytes[12..16], b"IHDR", "the first chunk is IHDR");
    let be = |b: &[u8]| u32::from_be_bytes([b[0], b[1], b[2], b[3]]);
    (be(&bytes[16..20]), be(&bytes[20..24]))
}

/// The decoded RGB pixels (with the `png` crate softilc already depends on).
fn png_pixels(bytes: &[u8]) -> Vec<[u8; 3]> {
    let decoder = png::Decoder::new(std::io::Cursor::new(bytes));
    let mut reader = decoder.read_info().expect("a decodable PNG");
    let mut buf = vec![0; reader.output_buffer_size().expect("a sane PNG size")];
    let info = reader.next_frame(&mut buf).expect("a decodable frame");
    assert_eq!(info.color_type, png::ColorType::Rgb);
    buf[..info.buffer_size()]
        .chunks_exact(3)
        .map(|p| [p[0], p[1], p[2]])
        .collect()
}

/// Reads `<stem>.png` and `<stem>.svg`, checks the PNG size and returns (pixels, svg text).
fn read_figure(stem: &Path, width: u32, height: u32) -> (Vec<[u8; 3]>, String) {
    let png = std::fs::read(with_ext(stem, "png")).expect("the PNG was written");
    assert_eq!(png_size(&png), (width, height), "{}: size", stem.display());
    let pixels = png_pixels(&png);
    assert_eq!(pixels.len(), (width * height) as usize);
    let svg = std::fs::read_to_string(with_ext(stem, "svg")).expect("the SVG was written");
    assert!(
        svg.starts_with("<svg"),
        "{}: an SVG document",
        stem.display()
    );
    assert!(
        svg.contains(&format!("width=\"{width}\" height=\"{height}\"")),
        "{}: SVG size",
        stem.display()
    );
    assert!(
        svg.trim_end().ends_with("</svg>"),
        "{}: a complete SVG",
        stem.display()
    );
    (pixels, svg)
}

fn count_colour(pixels: &[[u8; 3]], rgb: [u8; 3]) -> usize {
    pixels.iter().filter(|p| **p == rgb).count()
}

fn non_white(pixels: &[[u8; 3]]) -> usize {
    pixels.iter().filter(|p| **p != [255, 255, 255]).count()
}

const BLUE: [u8; 3] = [31, 119, 180];
const ORANGE: [u8; 3] = [255, 127, 14];

/// Samples of vectors: `[k]` is the output vector at sample k.
type Samples = Vec<Vec<f64>>;

/// Time, reference, a good (ILC) and a poor (PD) output: three components, `n` samples.
fn tracking_data(n: usize) -> (Vec<f64>, Samples, Samples, Samples) {
    let time: Vec<f64> = (0..n).map(|k| k as f64 * 0.002).collect();
    let reference: Vec<Vec<f64>> = time
        .iter()
        .map(|t| {
            vec![
                0.4 * (1.0 - (-3.0 * t).exp()),
                0.6 * (2.0 * t).sin(),
                0.004 * (1.0 - (1.5 * t).cos()),
            ]
        })
        .collect();
    let ilc = reference
        .iter()
        .map(|r| vec![r[0] * 0.98, r[1] * 0.97, r[2] * 1.02])
        .collect();
    let pd = reference
        .iter()
        .map(|r| vec![r[0] * 0.8, r[1] * 0.7 - 0.05, r[2] * 0.8])
        .collect();
    (time, reference, ilc, pd)
}

fn labels() -> Vec<String> {
    vec![
        "φ (rad)".to_owned(),
        "θ (rad)".to_owned(),
        "δL (m)".to_owned(),
    ]
}

/// A bending backbone at a few times: polylines from the base (origin) up, in metres.
fn shapes(count: usize, points: usize) -> Vec<(f64, Vec<[f64; 3]>)> {
    (0..count)
        .map(|i| {
            let kappa = 2.0 + 4.0 * i as f64;
            let phi = 0.3 * i as f64;
            let shape = (0..=points)
                .map(|k| {
                    let s = 0.2 * k as f64 / points as f64;
                    let r = (1.0 - (kappa * s).cos()) / kappa;
                    [r * phi.cos(), r * phi.sin(), (kappa * s).sin() / kappa]
                })
                .collect();
            (0.5 * i as f64, shape)
        })
        .collect()
}

#[test]
fn rms_figure_draws_curves_lines_and_legend() {
    let dir = out_dir("rms");
    let stem = dir.join("rms.v2"); // a dot in the stem is kept: rms.v2.png
    let a: Vec<f64> = (0..12).map(|j| 0.1 * 0.6f64.powi(j)).collect();
    let b: Vec<f64> = (0..12).map(|j| 0.1 * 0.8f64.powi(j)).collect();
    let series = [
        RmsSeries {
            label: "P-type ILC",
            rms: &a,
            sigma: &[],
            sigma_true_plant: &[],
        },
        RmsSeries {
            label: "model <based>",
            rms: &b,
            sigma: &[],
            sigma_true_plant: &[],
        },
    ];
    rms_figure(&stem, "Learning curves", &series, Some(0.05), Some(1e-3)).expect("rms figure");

    let (pixels, svg) = read_figure(&stem, 900, 600);
    assert!(non_white(&pixels) > 5_000, "the PNG is not blank");
    assert!(
        count_colour(&pixels, BLUE) > 200,
        "the first curve is drawn in blue"
    );
    assert!(
        count_colour(&pixels, ORANGE) > 200,
        "the second curve is drawn in orange"
    );
    for text in [
        "Learning curves",
        "P-type ILC",
        "model &lt;based&gt;",
        "PD baseline",
        "tolerance",
        "iteration j",
    ] {
        assert!(svg.contains(text), "the SVG has the text {text:?}");
    }
    assert!(
        svg.matches("stroke=\"#1F77B4\"").count() >= 2,
        "the SVG has the blue curve and its legend line"
    );
    assert!(
        svg.contains("<polyline"),
        "the SVG has polylines for the data"
    );
    assert!(svg.contains("10⁻²"), "log-scale tick labels");
    clean(&dir);
}

#[test]
fn rms_figure_adds_a_sigma_panel_when_sigma_says_more_than_one() {
    let dir = out_dir("rms-sigma");
    let rms: Vec<f64> = (0..6).map(|j| 0.1 * 0.5f64.powi(j)).collect();
    let model: Vec<Option<f64>> = (0..6).map(|j| (j < 5).then_some(0.5)).collect();
    let truth: Vec<Option<f64>> = (0..6).map(|j| (j < 5).then_some(1.4)).collect();
    let ones: Vec<Option<f64>> = (0..6).map(|j| (j < 5).then_some(1.0)).collect();
    let flat = [RmsSeries {
        label: "w = 0",
        rms: &rms,
        sigma: &ones,
        sigma_true_plant: &ones,
    }];
    rms_figure(&dir.join("flat"), "σ̄ ≡ 1", &flat, None, None).expect("figure");
    read_figure(&dir.join("flat"), 900, 600);
    let series = [RmsSeries {
        label: "model inverse",
        rms: &rms,
        sigma: &model,
        sigma_true_plant: &truth,
    }];
    rms_figure(&dir.join("sigma"), "with σ̄", &series, None, Some(1e-3)).expect("figure");
    let (pixels, svg) = read_figure(&dir.join("sigma"), 900, 900);
    assert!(
        count_colour(&pixels, BLUE) > 400,
        "curve and σ̄ lines in blue"
    );
    for text in ["σ̄ (eq. 27)", "on the model", "on the true plant", "σ̄ = 1"] {
        assert!(svg.contains(text), "the SVG has the text {text:?}");
    }
    clean(&dir);
}

#[test]
fn tracking_figure_has_one_panel_per_component() {
    let dir = out_dir("tracking");
    let (time, reference, ilc, pd) = tracking_data(1500);
    let outputs: [(&str, &[Vec<f64>]); 2] = [("ILC j = 9", &ilc), ("PD baseline", &pd)];
    let stem = dir.join("tracking");
    tracking_figure(&stem, "Tracking", &time, &reference, &outputs, &labels())
        .expect("tracking figure");
    let (pixels, svg) = read_figure(&stem, 900, 100 + 3 * 230);
    assert!(
        count_colour(&pixels, BLUE) > 500 && count_colour(&pixels, ORANGE) > 500,
        "both outputs are drawn"
    );
    for text in [
        "Tracking",
        "φ (rad)",
        "θ (rad)",
        "δL (m)",
        "t (s)",
        "ILC j = 9",
        "PD baseline",
        "reference",
    ] {
        assert!(svg.contains(text), "the SVG has the text {text:?}");
    }
    assert!(
        svg.matches("<polyline").count() >= 6,
        "one polyline per output and panel at least"
    );

    // One component: one panel, a shorter figure; unlabelled components get a name.
    let single: Vec<Vec<f64>> = reference.iter().map(|r| vec![r[0]]).collect();
    let stem = dir.join("single");
    tracking_figure(&stem, "One", &time, &single, &[("out", &single)], &[]).expect("one panel");
    let (_, svg) = read_figure(&stem, 900, 100 + 230);
    assert!(svg.contains("y1"));
    clean(&dir);
}

#[test]
fn backbone_figure_draws_both_views_at_equal_scale() {
    let dir = out_dir("backbone");
    let stem = dir.join("backbone");
    backbone_figure(&stem, "Snapshots", &shapes(5, 30), UPRIGHT).expect("backbone figure");
    let (pixels, svg) = read_figure(&stem, 900, 600);
    assert!(
        count_colour(&pixels, [8, 48, 107]) > 100,
        "the last shape is dark blue"
    );
    assert!(
        count_colour(&pixels, [158, 202, 225]) > 100,
        "the first shape is light blue"
    );
    for text in [
        "Snapshots",
        "x–z view",
        "y–z view",
        "x (m)",
        "y (m)",
        "z (m)",
        "t = 0.0 s",
        "t = 2.0 s",
    ] {
        assert!(svg.contains(text), "the SVG has the text {text:?}");
    }

    // A single L-shaped backbone, 0.1 m along x then 0.05 m up: its x–z polyline must be twice as wide
    // as it is tall in pixels, whatever the panel's proportions.
    let stem = dir.join("aspect");
    let l_shape = vec![[0.0, 0.0, 0.0], [0.1, 0.0, 0.0], [0.1, 0.0, 0.05]];
    backbone_figure(&stem, "Aspect", &[(1.0, l_shape)], UPRIGHT).expect("backbone figure");
    let (_, svg) = read_figure(&stem, 900, 600);
    let line = svg
        .lines()
        .find(|l| l.starts_with("<polyline") && l.contains("stroke=\"#08306B\""))
        .expect("the shape's polyline in the SVG");
    let points: Vec<(f64, f64)> = line
        .split("points=\"")
        .nth(1)
        .expect("a points attribute")
        .split('"')
        .next()
        .expect("points")
        .split_whitespace()
        .map(|p| {
            let (x, y) = p.split_once(',').expect("x,y");
            (x.parse().expect("x"), y.parse().expect("y"))
        })
        .collect();
    assert_eq!(points.len(), 3);
    let width = (points[1].0 - points[0].0).abs();
    let height = (points[2].1 - points[1].1).abs();
    assert!(
        width > 50.0,
        "the shape is drawn at a visible size ({width} px)"
    );
    assert!(
        (width - 2.0 * height).abs() <= 2.0,
        "equal aspect: {width} px wide, {height} px tall"
    );
    clean(&dir);
}

#[test]
fn odd_data_gives_valid_files() {
    let dir = out_dir("odd");
    let nan = [
        f64::NAN,
        0.1,
        f64::INFINITY,
        0.05,
        -1.0,
        0.0,
        f64::NAN,
        0.01,
        1e300,
    ];
    let constant = [0.2; 6];
    let empty: [f64; 0] = [];
    let all_nan = [f64::NAN; 4];

    let series = [
        RmsSeries {
            label: "with NaN",
            rms: &nan,
            sigma: &[],
            sigma_true_plant: &[],
        },
        RmsSeries {
            label: "constant",
            rms: &constant,
            sigma: &[],
            sigma_true_plant: &[],
        },
        RmsSeries {
            label: "empty",
            rms: &empty,
            sigma: &[],
            sigma_true_plant: &[],
        },
        RmsSeries {
            label: "all NaN",
            rms: &all_nan,
            sigma: &[],
            sigma_true_plant: &[],
        },
    ];
    rms_figure(
        &dir.join("rms-odd"),
        "odd",
        &series,
        Some(f64::NAN),
        Some(-1.0),
    )
    .expect("odd RMS data");
    let (_, svg) = read_figure(&dir.join("rms-odd"), 900, 600);
    assert!(svg.contains("with NaN") && svg.contains("<polyline"));
    rms_figure(&dir.join("rms-none"), "", &[], None, None).expect("no series at all");
    read_figure(&dir.join("rms-none"), 900, 600);
    rms_figure(
        &dir.join("rms-constant"),
        "constant",
        &series[1..2],
        Some(0.2),
        Some(0.2),
    )
    .expect("all equal");
    read_figure(&dir.join("rms-constant"), 900, 600);

    // Tracking: empty, NaN-riddled, ragged, mismatched lengths, constant zero components.
    tracking_figure(&dir.join("tracking-empty"), "empty", &[], &[], &[], &[])
        .expect("empty tracking data");
    read_figure(&dir.join("tracking-empty"), 900, 100 + 230);
    let time = [0.0, 0.1, f64::NAN, 0.3, 0.4, 0.5];
    let reference = vec![
        vec![0.0, 1.0],
        vec![f64::NAN, 1.0],
        vec![0.2],
        vec![],
        vec![0.4, f64::INFINITY, 7.0],
    ];
    let flat = vec![vec![0.0, 0.0]; 9];
    let outputs: [(&str, &[Vec<f64>]); 2] = [("flat", &flat), ("none", &[])];
    tracking_figure(
        &dir.join("tracking-odd"),
        "odd",
        &time,
        &reference,
        &outputs,
        &labels()[..1],
    )
    .expect("odd tracking");
    let (_, svg) = read_figure(&dir.join("tracking-odd"), 900, 100 + 3 * 230);
    assert!(svg.contains("φ (rad)") && svg.contains("y2") && svg.contains("y3"));

    // Backbones: none, empty shapes, NaN points and times, all at the origin.
    backbone_figure(&dir.join("backbone-none"), "none", &[], UPRIGHT).expect("no shapes");
    read_figure(&dir.join("backbone-none"), 900, 600);
    let odd = vec![
        (
            f64::NAN,
            vec![[0.0, 0.0, 0.0], [f64::NAN, 0.0, 0.1], [0.0, 0.01, 0.2]],
        ),
        (0.5, vec![]),
        (0.25, vec![[0.0; 3]; 4]),
        (1.0, vec![[f64::INFINITY, 0.0, 0.0]]),
    ];
    backbone_figure(&dir.join("backbone-odd"), "odd", &odd, UPRIGHT).expect("odd shapes");
    let (_, svg) = read_figure(&dir.join("backbone-odd"), 900, 600);
    assert!(svg.contains("t = ?") && svg.contains("t = 0.25 s"));
    backbone_figure(
        &dir.join("backbone-origin"),
        "origin",
        &[(0.0, vec![[0.0; 3]; 3])],
        UPRIGHT,
    )
    .expect("all at the origin");
    read_figure(&dir.join("backbone-origin"), 900, 600);
    clean(&dir);
}

#[test]
fn a_hanging_robot_is_drawn_hanging() {
    // Gravity along +z of the base (the rig): page up is −z, so a straight arm along +z is drawn
    // below its base, and the vertical axis says so.
    let dir = out_dir("hanging");
    let stem = dir.join("backbone");
    let straight = vec![[0.0, 0.0, 0.0], [0.0, 0.0, 0.05], [0.01, 0.0, 0.098]];
    backbone_figure(&stem, "Hanging", &[(0.0, straight)], [0.0, 0.0, 9.81]).expect("figure");
    let (_, svg) = read_figure(&stem, 900, 600);
    assert!(
        svg.contains("\u{2212}z (m)") && svg.contains("x–z view"),
        "labels"
    );
    let line = svg
        .lines()
        .find(|l| l.starts_with("<polyline") && l.contains("stroke=\"#08306B\""))
        .expect("the shape's polyline in the SVG");
    let ys: Vec<f64> = line
        .split("points=\"")
        .nth(1)
        .expect("a points attribute")
        .split('"')
        .next()
        .expect("points")
        .split_whitespace()
        .map(|xy| {
            xy.split(',')
                .nth(1)
                .expect("x,y")
                .parse()
                .expect("a number")
        })
        .collect();
    // SVG y grows down the page: the tip (last point) is lower than the base (first).
    assert!(ys[ys.len() - 1] > ys[0] + 50.0, "{ys:?}");
    clean(&dir);
}

#[test]
fn unwritable_path_is_an_error_naming_the_file() {
    let dir = out_dir("unwritable");
    let blocker = dir.join("a-file");
    std::fs::write(&blocker, "not a directory").expect("write the blocking file");
    let stem = blocker.join("missing").join("fig");
    let png = with_ext(&stem, "png").display().to_string();

    let errors = [
        rms_figure(&stem, "t", &[], None, None).expect_err("cannot write under a file"),
        tracking_figure(&stem, "t", &[], &[], &[], &[]).expect_err("cannot write under a file"),
        backbone_figure(&stem, "t", &[], UPRIGHT).expect_err("cannot write under a file"),
    ];
    for err in errors {
        let message = format!("{err:#}");
        assert!(message.contains(&png), "the error names {png}: {message}");
    }
    assert!(!with_ext(&stem, "svg").exists());
    clean(&dir);
}
