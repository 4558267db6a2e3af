//! `segmentation_eval`: renders scanner_driver scenarios and prints the Hoover et al. (1996)
//! metrics of the segmentation against the simulator's ground-truth labels.
//!
//! ```text
//! segmentation_eval [--scenario NAME|FILE]... [--time S]... [--width W] [--height H]
//!                   [--tolerance T] [--min-fraction F] [--params FILE] [--json]
//! ```
//! Defaults: scenarios docking_approach, fast_tumble, strut_retrieval; times 150 s, 300 s,
//! 450 s; 256x256; T = 0.8; large faces above 1% of the image; parameters from
//! `config/segmentation.yaml` if present.

use anyhow::{Context as _, bail};
use scanner_driver::scenario::Scenario;
use scanner_driver::{ScannerParams, Simulator};
use segmentation::SegmentationParams;
use segmentation::eval_scanner::evaluate_frame;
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
            "-h" | "--help" => {
                println!(
                    "usage: segmentation_eval [--scenario NAME|FILE]... [--time S]... [--width W] [--height H] [--tolerance T] [--min-fraction F] [--params FILE] [--json]"
                );
                return Ok(());
            }
            other => bail!("unknown argument `{other}` (try --help)"),
        }
    }
    if !(0.5..=1.0).contains(&tol) {
        bail!("--tolerance {tol}: must be in [0.5, 1]");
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
            "{:<24} {:>7} {:>5} {:>5} {:>5} {:>5} {:>5} {:>5} {:>5} {:>7} {:>9} {:>9}",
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
            "max [mrad]"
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
        for &t in &times {
            let frame = sim.generate(t);
            let e = match evaluate_frame(&frame, &params, tol, min_fraction) {
                Ok(e) => e,
                Err(err) => {
                    println!("{s:<24} {t:>7.1} rejected: {err}");
                    continue;
                }
            };
            let r = &e.report;
            large_gt += r.large.ground_truth_regions;
            large_correct += r.large.correct;
            if json {
                println!(
                    "{}",
                    serde_json::json!({"scenario": s, "time_s": t, "report": r})
                );
            } else {
                println!(
                    "{:<24} {:>7.1} {:>5} {:>5} {:>5} {:>5} {:>5} {:>5} {:>5} {:>7} {:>9.2} {:>9.2}",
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
                    r.max_normal_error_rad * 1e3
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
