//! `learn_model`: build a model file from range scans of an object taken at known poses (the paper's
//! "models built from range data taken under controlled conditions").
//!
//! The object under controlled conditions is simulated: `--reference` is rendered by the crate's
//! synthetic scanner from `--views` directions spread evenly over the sphere (Fibonacci lattice, random
//! roll) at `--range-m`, each scan segmented by the segmentation library, and the feature maps with the
//! known poses are turned into a model by `model_matching::learn`, then carved against the same scans
//! (`LearntModel::carve`: surfaces the beams went through are phantoms of the segmentation and are
//! dropped; every surface's counts are printed). Writes `<out>.yaml` and `<out>.obj`.
//! Only the named feature points are copied from the reference (they are a designer's choice).
//!
//! ```text
//! learn_model --reference config/models/box_satellite.yaml --out /tmp/box_satellite_learnt \
//!             [--id box_satellite_learnt] [--views 24] [--range-m 25] [--seed 1]
//! ```

use anyhow::{Context, bail};
use model_matching::MatchModel;
use model_matching::evaluation::segment_synthetic;
use model_matching::learn::{LearnSettings, learn};
use model_matching::synthetic::SyntheticScanner;
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::path::PathBuf;

fn main() -> anyhow::Result<()> {
    let mut reference: Option<PathBuf> = None;
    let mut out: Option<PathBuf> = None;
    let mut id: Option<String> = None;
    let mut views = 24usize;
    let mut range_m = 25.0f64;
    let mut seed = 1u64;
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        let mut val = || args.next().with_context(|| format!("{a} needs a value"));
        match a.as_str() {
            "--reference" => reference = Some(val()?.into()),
            "--out" => out = Some(val()?.into()),
            "--id" => id = Some(val()?),
            "--views" => views = val()?.parse().context("--views")?,
            "--range-m" => range_m = val()?.parse().context("--range-m")?,
            "--seed" => seed = val()?.parse().context("--seed")?,
            "-h" | "--help" => {
                println!(
                    "learn_model --reference MODEL.yaml --out PATH_WITHOUT_EXT [--id ID] [--views N] [--range-m R] [--seed S]"
                );
                return Ok(());
            }
            other => bail!("unknown argument `{other}` (see --help)"),
        }
    }
    let reference = reference.context("--reference MODEL.yaml is required")?;
    let out = out.context("--out PATH is required")?;
    if views < 4 || !(range_m.is_finite() && range_m > 0.0) {
        bail!("--views must be >= 4 and --range-m > 0");
    }
    let object = fts_models::ObjectModel::from_yaml_file(&reference)?;
    let id = id.unwrap_or_else(|| format!("{}_learnt", object.id));
    let truth = MatchModel::new(&object)?;
    let scanner = SyntheticScanner::default();
    let seg = segmentation::SegmentationParams::default();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let golden = std::f64::consts::PI * (3.0 - 5f64.sqrt());
    let mut maps = Vec::new();
    let mut frames = Vec::new();
    for k in 0..views {
        let z = 1.0 - 2.0 * (k as f64 + 0.5) / views as f64;
        let r = (1.0 - z * z).sqrt();
        let d = Vector3::new(
            r * (golden * k as f64).cos(),
            r * (golden * k as f64).sin(),
            z,
        );
        let look = UnitQuaternion::rotation_between(&d, &-Vector3::z()).unwrap_or_else(|| {
            UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI)
        });
        let roll = UnitQuaternion::from_axis_angle(
            &Vector3::z_axis(),
            rng.random_range(-std::f64::consts::PI..std::f64::consts::PI),
        );
        let pose = Isometry3::from_parts(Translation3::new(0.0, 0.0, range_m), roll * look);
        let frame = scanner.render(&truth, &pose, &mut rng);
        let map = segment_synthetic(&scanner, &frame, &seg)
            .map_err(|e| anyhow::anyhow!("segmenting view {k}: {e}"))?;
        maps.push((map, pose));
        frames.push((frame.range, pose));
    }
    let settings = LearnSettings::default();
    let mut learnt = learn(&maps, &settings)?;
    // Space carving against the same scans: drop surfaces the scanner saw through.
    let scans: Vec<_> = frames.iter().map(|(f, p)| (f, *p)).collect();
    let counts = learnt.carve_counts(&scans, &settings);
    let names: Vec<String> = (0..learnt.planes.len())
        .map(|k| format!("face_{k}"))
        .chain((0..learnt.cylinders.len()).map(|k| format!("cylinder_{k}")))
        .chain((0..learnt.spheres.len()).map(|k| format!("sphere_{k}")))
        .collect();
    for (name, c) in names.iter().zip(&counts) {
        println!(
            "  {name}: confirmed by {} beams, seen through by {} ({:.0} %), hidden from {}",
            c.confirmed,
            c.see_through,
            100.0 * c.see_through_fraction(),
            c.occluded
        );
    }
    let dropped = learnt.carve(&scans, &settings);
    println!(
        "carving dropped {} phantom surfaces: {:?}",
        dropped.len(),
        dropped.iter().map(|d| d.0).collect::<Vec<_>>()
    );
    let obj_name = format!(
        "{}.obj",
        out.file_name()
            .and_then(|s| s.to_str())
            .context("--out must end in a file name")?
    );
    let fps: Vec<_> = object
        .feature_points
        .iter()
        .map(|(k, v)| (k.clone(), *v))
        .collect();
    let (yaml, obj) = learnt.to_files(
        &id,
        &format!(
            "Learnt from {views} simulated scans of {} at {range_m} m",
            object.id
        ),
        &obj_name,
        &fps,
    );
    let yaml_path = out.with_extension("yaml");
    let obj_path = out.with_extension("obj");
    std::fs::write(&obj_path, obj).with_context(|| format!("writing {}", obj_path.display()))?;
    std::fs::write(&yaml_path, yaml).with_context(|| format!("writing {}", yaml_path.display()))?;
    // Prove the file loads as a model.
    let check = fts_models::ObjectModel::from_yaml_file(&yaml_path)?;
    println!(
        "learnt `{}`: {} planar faces, {} cylinders, {} spheres -> {} faces; wrote {} and {}",
        check.id,
        learnt.planes.len(),
        learnt.cylinders.len(),
        learnt.spheres.len(),
        check.faces.len(),
        yaml_path.display(),
        obj_path.display()
    );
    Ok(())
}
