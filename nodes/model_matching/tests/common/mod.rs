//! Shared helpers of the integration tests.
#![allow(dead_code, clippy::unwrap_used)]

use model_matching::{MatchParams, Matcher, prepare_library};

pub fn library() -> fts_models::ModelLibrary {
    fts_models::ModelLibrary::load_dir(concat!(env!("CARGO_MANIFEST_DIR"), "/../../config/models"))
        .unwrap()
}

pub fn matcher() -> Matcher {
    Matcher::new(
        MatchParams::default(),
        prepare_library(&library(), &[]).unwrap(),
    )
    .unwrap()
}

/// The scanner simulator on a scenario of `config/scenarios/` with default scanner parameters.
pub fn simulator(scenario_file: &str) -> scanner_driver::Simulator {
    let path = format!(
        "{}/../../config/scenarios/{scenario_file}",
        env!("CARGO_MANIFEST_DIR")
    );
    let scenario = scanner_driver::scenario::Scenario::load(&path).unwrap();
    scanner_driver::Simulator::new(scanner_driver::ScannerParams::default(), scenario).unwrap()
}

/// One simulated frame at `t_s` through the node chain's messages: the frame (with its truth), the
/// range frame for verification and the scene from the segmentation library's feature map (empty
/// when the segmentation rejects the frame).
pub fn segmented_frame(
    sim: &mut scanner_driver::Simulator,
    t_s: f64,
) -> (
    scanner_driver::Frame,
    model_matching::scene::RangeFrame,
    model_matching::scene::Scene,
) {
    let frame = sim.generate(t_s);
    let stamp = fts_msgs::builtin_interfaces::Time {
        sec: t_s.floor() as i32,
        nanosec: ((t_s - t_s.floor()) * 1e9) as u32,
    };
    let fp = scanner_driver::params::FrameParams::default();
    let msg = scanner_driver::messages::frame_messages(&frame, stamp, &fp, false);
    let seg_frame = segmentation::RangeFrame::from_messages(
        &msg.range,
        &msg.range_sigma,
        &msg.reflectance,
        &msg.scan_info,
    )
    .unwrap();
    let map = segmentation::segment(&seg_frame, &segmentation::SegmentationParams::default())
        .map(|s| s.to_feature_map())
        .unwrap_or_default();
    let (scene, report) = model_matching::convert::scene_from_feature_map(&map).unwrap();
    // Segmentation's own maps pass every input check of the conversion.
    assert!(
        report.skipped_surfaces.is_empty()
            && report.skipped_vertices.is_empty()
            && report.skipped_edges == 0,
        "segmentation's map at t = {t_s} s refused in part: {:?} {:?} {} edges",
        report.skipped_surfaces,
        report.skipped_vertices,
        report.skipped_edges
    );
    let range = model_matching::convert::range_frame_from_msgs(&msg.range, &msg.scan_info).unwrap();
    (frame, range, scene)
}

/// The simulator's true motion of the target relative to the scanner (reference optical axes),
/// exact (zero covariance).
pub fn truth_motion(
    truth: &scanner_driver::sim::TargetTruth,
) -> model_matching::deskew::TargetMotion {
    let r = truth.optical_from_target.rotation;
    model_matching::deskew::TargetMotion {
        origin_m: truth.optical_from_target.translation.vector.into(),
        velocity_m_s: r * truth.linear_velocity_m_s,
        angular_velocity_rad_s: r * truth.angular_velocity_rad_s,
        covariance: nalgebra::Matrix6::zeros(),
    }
}
