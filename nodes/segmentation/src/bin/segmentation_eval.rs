//! `segmentation_eval`: renders scanner_driver scenarios and prints the Hoover et al. (1996)
//! metrics of the segmentation against the simulator's ground-truth labels.
//!
//! ```text
//! segmentation_eval [--scenario NAME|FILE]... [--time S]... [--width W] [--height H]
//!                   [--tolerance T] [--min-fraction F] [--params FILE] [--json]
//!                   [--export DIR] [--external DIR [--suffix NAME]] [--repeat N]
//! ```
//! Defaults: scenarios docking_approach, fast_tumble, strut_retrieval; times 150 s, 300 s,
//! 450 s; 256x256; T = 0.8; large faces above 1% of the image; parameters from
//! `config/segmentation.yaml` if present.
//!
//! Another segmenter is scored on the same frames in two steps (file formats:
//! `segmentation::exchange`). `--export DIR` writes, per frame, `DIR/<scenario>_<t>_<W>x<H>`
//! followed by `.points.f32` (the back-projected points), `.truth.u16` and
//! `.truth_normals.txt` (ground truth), and `.fts.labels.u16` and `.fts.normals.txt` (our
//! segmentation, in the form the other program is to write). `--external DIR --suffix NAME`
//! then scores `<frame>.NAME.labels.u16` (and `<frame>.NAME.normals.txt` when present)
//! instead of segmenting; `--suffix fts` reproduces our own figures.
//!
//! `--repeat N` also segments each frame N more times with one reused `Segmenter` (as the node
//! does) and adds the median of those times per frame (column `ms`, JSON `segment_ms`): the
//! speed of a parameter set beside its accuracy. Like any timing on a shared machine, compare
//! such figures only with runs made at the same time.

use anyhow::{Context as _, bail};
use scanner_driver::scenario::Scenario;
use scanner_driver::{ScannerParams, Simulator};
use segmentation::eval::{HooverReport, hoover_metrics};
use segmentation::eval_scanner::{
    evaluate_frame, plane_normals, range_frame_of, truth_plane_normals,
};
use segmentation::{SegmentationParams, Segmenter};
use segmentation::{exchange, frame};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

fn workspace_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn scenario_path(s: &str) -> PathBuf {
    let p = PathBuf::from(s);
    if p.exists() {
        return p;
    }
    workspace_root()
        .join("config/scenarios")
        .join(format!("{s}.yaml"))
}

fn load_params(path: Option<&str>) -> anyhow::Result<SegmentationParams> {
    let default = workspace_root().join("config/segmentation.yaml");
    let path = match path {
        Some(p) => PathBuf::from(p),
        None if default.exists() => default,
        None => return Ok(SegmentationParams::default()),
    };
    let text =
        std::fs::read_to_string(&path).with_context(|| format!("reading {}", path.display()))?;
    let doc: serde_yaml_ng::Value =
        serde_yaml_ng::from_str(&text).with_context(|| format!("parsing {}", path.display()))?;
    let node = doc
        .get("segmentation")
        .and_then(|v| v.get("ros__parameters"))
        .cloned()
        .unwrap_or(doc);
    let p: SegmentationParams = serde_yaml_ng::from_value(node)
        .with_context(|| format!("parameters in {}", path.display()))?;
    p.validate()?;
    Ok(p)
}

fn main() -> anyhow::Result<()> {
    let mut scenarios = Vec::new();
    let mut times = Vec::new();
    let (mut width, mut height, mut tol, mut min_fraction) = (256u32, 256u32, 0.8f64, 0.01f64);
    let mut params_file = None;
    let mut json = false;
    let (mut export, mut external, mut suffix) = (None, None, String::from("external"));
    let mut repeat = 0usize;
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        let mut val = |name: &str| args.next().with_context(|| format!("{name} needs a value"));
        match a.as_str() {
            "--scenario" => scenarios.push(val("--scenario")?),
            "--time" => times.push(val("--time")?.parse::<f64>().context("--time")?),
            "--width" => width = val("--width")?.parse().context("--width")?,
            "--height" => height = val("--height")?.parse().context("--height")?,
            "--tolerance" => tol = val("--tolerance")?.parse().context("--tolerance")?,
            "--min-fraction" => {
                min_fraction = val("--min-fraction")?.parse().context("--min-fraction")?
            }
            "--params" => params_file = Some(val("--params")?),
            "--json" => json = true,
            "--export" => export = Some(PathBuf::from(val("--export")?)),
            "--external" => external = Some(PathBuf::from(val("--external")?)),
            "--suffix" => suffix = val("--suffix")?,
            "--repeat" => repeat = val("--repeat")?.parse::<usize>().context("--repeat")?,
            "-h" | "--help" => {
                println!(
                    "usage: segmentation_eval [--scenario NAME|FILE]... [--time S]... [--width W] [--height H] [--tolerance T] [--min-fraction F] [--params FILE] [--json] [--export DIR] [--external DIR [--suffix NAME]] [--repeat N]"
                );
                return Ok(());
            }
            other => bail!("unknown argument `{other}` (try --help)"),
        }
    }
    if !(0.5..=1.0).contains(&tol) {
        bail!("--tolerance {tol}: must be in [0.5, 1]");
    }
    if export.is_some() && external.is_some() {
        bail!("--export and --external exclude each other (export first, then score)");
    }
    if suffix.is_empty() || suffix.contains(['/', '\\']) {
        bail!("--suffix `{suffix}`: must be a non-empty name without path separators");
    }
    if repeat > 0 && external.is_some() {
        bail!("--repeat times our segmentation; --external scores files instead");
    }
    if let Some(dir) = &export {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    }
    if scenarios.is_empty() {
        scenarios = vec![
            "docking_approach".into(),
            "fast_tumble".into(),
            "strut_retrieval".into(),
        ];
    }
    if times.is_empty() {
        times = vec![150.0, 300.0, 450.0];
    }
    let params = load_params(params_file.as_deref())?;
    let (mut large_gt, mut large_correct) = (0u32, 0u32);
    if !json {
        println!(
            "{:<24} {:>7} {:>5} {:>5} {:>5} {:>5} {:>5} {:>5} {:>5} {:>7} {:>9} {:>9}{}",
            "scenario",
            "t [s]",
            "GT",
            "corr",
            "over",
            "under",
            "miss",
            "noise",
            "L>1%",
            "L corr",
            "mean [mrad]",
            "max [mrad]",
            if repeat > 0 { "        ms" } else { "" }
        );
    }
    for s in &scenarios {
        let path = scenario_path(s);
        let scenario = Scenario::load(&path)
            .with_context(|| format!("loading scenario {}", path.display()))?;
        let sp = ScannerParams {
            width,
            height,
            ..ScannerParams::default()
        };
        sp.validate().context("scanner parameters")?;
        let mut sim = Simulator::new(sp, scenario).context("building the simulator")?;
        let stem = path
            .file_stem()
            .map_or_else(|| s.clone(), |f| f.to_string_lossy().into_owned());
        for &t in &times {
            let frame = sim.generate(t);
            let base = format!("{stem}_{t}_{width}x{height}");
            let mut segment_ms = None;
            let report = match &external {
                Some(dir) => score_external(&frame, &dir.join(&base), &suffix, tol, min_fraction)?,
                None => {
                    let e = match evaluate_frame(&frame, &params, tol, min_fraction) {
                        Ok(e) => e,
                        Err(err) => {
                            println!("{s:<24} {t:>7.1} rejected: {err}");
                            continue;
                        }
                    };
                    if let Some(dir) = &export {
                        export_frame(&e, &dir.join(&base))?;
                    }
                    if repeat > 0 {
                        segment_ms = Some(median_segment_ms(&e.range_frame, &params, repeat)?);
                    }
                    e.report
                }
            };
            let r = &report;
            large_gt += r.large.ground_truth_regions;
            large_correct += r.large.correct;
            if json {
                println!(
                    "{}",
                    serde_json::json!({"scenario": s, "time_s": t, "report": r, "segment_ms": segment_ms})
                );
            } else {
                println!(
                    "{:<24} {:>7.1} {:>5} {:>5} {:>5} {:>5} {:>5} {:>5} {:>5} {:>7} {:>9.2} {:>9.2}{}",
                    s,
                    t,
                    r.all.ground_truth_regions,
                    r.all.correct,
                    r.all.over_segmented,
                    r.all.under_segmented,
                    r.all.missed,
                    r.all.noise,
                    r.large.ground_truth_regions,
                    r.large.correct,
                    r.mean_normal_error_rad * 1e3,
                    r.max_normal_error_rad * 1e3,
                    segment_ms.map_or_else(String::new, |ms| format!(" {ms:>9.3}"))
                );
            }
        }
    }
    if !json {
        let frac = if large_gt > 0 {
            100.0 * large_correct as f64 / large_gt as f64
        } else {
            100.0
        };
        println!(
            "faces > {:.1}% of the image correctly detected at T = {tol}: {large_correct}/{large_gt} = {frac:.1}%",
            min_fraction * 100.0
        );
    }
    Ok(())
}

/// `base` with `ext` appended (`base.ext`, keeping the dots of `base`'s time).
fn with_ext(base: &Path, ext: &str) -> PathBuf {
    let mut p = base.as_os_str().to_owned();
    p.push(".");
    p.push(ext);
    PathBuf::from(p)
}

fn write(path: PathBuf, bytes: impl AsRef<[u8]>) -> anyhow::Result<()> {
    std::fs::write(&path, bytes).with_context(|| format!("writing {}", path.display()))
}

/// The exchange files of one evaluated frame (`--export`).
fn export_frame(e: &segmentation::eval_scanner::EvaluatedFrame, base: &Path) -> anyhow::Result<()> {
    let cloud = frame::back_project(&e.range_frame);
    write(
        with_ext(base, "points.f32"),
        exchange::encode_points(&cloud),
    )?;
    write(
        with_ext(base, "truth.u16"),
        exchange::encode_labels(&e.truth_labels),
    )?;
    write(
        with_ext(base, "truth_normals.txt"),
        exchange::encode_normals(&e.truth_normals),
    )?;
    let seg = &e.segmentation;
    write(
        with_ext(base, "fts.labels.u16"),
        exchange::encode_labels(&seg.labels),
    )?;
    write(
        with_ext(base, "fts.normals.txt"),
        exchange::encode_normals(&plane_normals(seg)),
    )
}

/// Hoover metrics of another segmenter's labels for `frame` (`--external`).
fn score_external(
    frame: &scanner_driver::Frame,
    base: &Path,
    suffix: &str,
    tol: f64,
    min_fraction: f64,
) -> anyhow::Result<HooverReport> {
    let (rf, truth) = range_frame_of(frame).context("converting the frame")?;
    let path = with_ext(base, &format!("{suffix}.labels.u16"));
    let bytes = std::fs::read(&path).with_context(|| format!("reading {}", path.display()))?;
    let labels = exchange::decode_labels(&bytes, rf.width, rf.height)
        .with_context(|| format!("{}", path.display()))?;
    let npath = with_ext(base, &format!("{suffix}.normals.txt"));
    let normals = match std::fs::read_to_string(&npath) {
        Ok(text) => {
            exchange::decode_normals(&text).with_context(|| format!("{}", npath.display()))?
        }
        Err(err) if err.kind() == std::io::ErrorKind::NotFound => BTreeMap::new(),
        Err(err) => return Err(err).with_context(|| format!("reading {}", npath.display())),
    };
    let truth_normals = truth_plane_normals(frame);
    Ok(hoover_metrics(
        &labels,
        &truth,
        tol,
        min_fraction,
        &truth_normals,
        &normals,
    ))
}

/// Median time [ms] of `n` segmentations of `frame` by one reused [`Segmenter`] (`--repeat`).
fn median_segment_ms(
    frame: &segmentation::RangeFrame,
    params: &SegmentationParams,
    n: usize,
) -> anyhow::Result<f64> {
    let mut seg = Segmenter::new(params.clone()).context("parameters")?;
    let mut ms = Vec::with_capacity(n);
    for _ in 0..n {
        let t0 = std::time::Instant::now();
        seg.segment(frame).context("segmenting again")?;
        ms.push(t0.elapsed().as_secs_f64() * 1e3);
    }
    ms.sort_by(f64::total_cmp);
    Ok(ms[n / 2])
}
