//! The obstacle evaluation on `hemisphere_sweep` (a strut and a CubeSat close on the arms; the
//! scanner's raster covers the front hemisphere): stop must be raised before the true contact,
//! never with a true gap well outside the stop margin, and the reported clearance must agree with
//! the exact clearance within the voxel quantisation.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::{Path, PathBuf};

use fts_bringup::node_params::{self, ParamsFiles};
use fts_bringup::obstacle_eval::{ObstacleEvalConfig, run_obstacles};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

#[test]
fn hemisphere_sweep_stops_before_contact() {
    let scenario = root().join("config/scenarios/hemisphere_sweep.yaml");
    let files = ParamsFiles::for_scenario(&root(), &scenario, &[]);
    let mut scanner: scanner_driver::ScannerParams =
        node_params::load(&files, "scanner_driver").unwrap();
    assert!(
        scanner.fov_azimuth_rad > 3.1,
        "the scenario's params file gives a hemispheric raster"
    );
    // A coarser raster than the scenario's 512 x 256 keeps the test short: 25 mrad per pixel is
    // 2.5 cm at 1 m, still finer than the 5 cm voxels.
    scanner.width = 128;
    scanner.height = 64;
    let obstacles = node_params::load(&files, "obstacle_avoidance").unwrap();
    let frames = 300; // 30 s: the strut reaches the right arm at ~27 s
    let eval = run_obstacles(&ObstacleEvalConfig {
        scenario,
        frames,
        scanner,
        obstacles,
        root: root(),
    })
    .unwrap();
    for l in eval.lines() {
        eprintln!("{l}");
    }
    let contact = eval
        .samples
        .iter()
        .find(|s| s.true_m <= 0.0)
        .expect("an object reaches the arm within the run");
    let stop = eval.samples.iter().find(|s| s.stop).expect("stop raised");
    assert!(
        stop.t_s < contact.t_s,
        "stop at {} s, contact at {} s",
        stop.t_s,
        contact.t_s
    );
    assert_eq!(eval.false_stops(), 0);
    assert_eq!(eval.missed_stops(), 0);
    // A surface point may lie anywhere in its voxel: the reported distance (to the voxel cube) is
    // at most one voxel diagonal shorter than the truth, plus the range noise (sigma < 1 mm at a
    // few metres, 3 sigma allowed); it may be longer only where the closest part of the object is
    // not seen by the raster, bounded here by one pixel footprint at 3 m plus a voxel.
    let diag = eval.voxel_m * 3f64.sqrt();
    let errors = eval.clearance_errors();
    assert!(errors.len() > 50, "{} checks near the arm", errors.len());
    for e in &errors {
        assert!(
            e.is_finite(),
            "an object within the query radius was not reported"
        );
        assert!(*e >= -diag - 0.003, "reported {e} m closer than the truth");
        assert!(
            *e <= 3.0 * 0.025 + eval.voxel_m,
            "reported {e} m farther than the truth"
        );
    }
}
