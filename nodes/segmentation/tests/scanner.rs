//! On frames of the scanner_driver simulator, through its own message conversion (exactly what
//! the node receives): the default satellite, a strut, platform rotation during the scan (with
//! and without the egocentric correction), and the Hoover metrics over three scenarios.
#![allow(clippy::unwrap_used, missing_docs)]

use scanner_driver::motion::PlatformProfile;
use scanner_driver::scenario::Scenario;
use scanner_driver::sim::PlatformAttitude;
use scanner_driver::{ScannerParams, Simulator};
use segmentation::eval_scanner::{EvaluatedFrame, evaluate_frame};
use segmentation::{SegmentationParams, SurfaceModel, segment};
use std::path::PathBuf;

fn sim(name: &str) -> Simulator {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join(format!("../../config/scenarios/{name}.yaml"));
    Simulator::new(ScannerParams::default(), Scenario::load(path).unwrap()).unwrap()
}

fn eval(sim: &mut Simulator, t: f64) -> EvaluatedFrame {
    let f = sim.generate(t);
    evaluate_frame(&f, &SegmentationParams::default(), 0.8, 0.01).unwrap()
}

#[test]
fn default_satellite_every_large_face_one_surface_with_normals_within_noise() {
    let mut s = sim("docking_approach");
    for t in [150.0, 450.0] {
        let e = eval(&mut s, t);
        let r = &e.report;
        assert!(r.large.ground_truth_regions >= 3, "t = {t}: {r:?}");
        assert_eq!(
            r.large.correct, r.large.ground_truth_regions,
            "t = {t}: {r:?}"
        );
        for &(gt, sid) in &r.correct_pairs {
            let Some(truth) = e.truth_normals.get(&gt) else {
                continue;
            };
            let surf = &e.segmentation.surfaces[sid as usize - 1];
            let SurfaceModel::Plane { normal, .. } = surf.fit.model else {
                continue;
            };
            // Predicted tangent-plane sd of the normal from the fit covariance; 4 sigma, plus
            // the simulator's tessellation (chord error 0.5 mm over the face) as a floor.
            let sd: f64 = (0..3)
                .map(|k| surf.fit.covariance[(k, k)])
                .sum::<f64>()
                .sqrt();
            let err = normal.dot(truth).clamp(-1.0, 1.0).acos();
            assert!(
                err <= 4.0 * sd + 1e-3,
                "t = {t}, face {gt}: normal error {err} rad, predicted sd {sd}"
            );
        }
    }
}

#[test]
fn strut_is_found_as_one_cylinder_with_radius_within_2_percent() {
    let mut s = sim("strut_retrieval");
    let mut checked = 0;
    for t in [150.0, 300.0, 450.0] {
        let e = eval(&mut s, t);
        // The tube is the largest ground-truth region of the strut.
        let mut sizes = std::collections::BTreeMap::new();
        for &l in &e.truth_labels {
            if l != 0 {
                *sizes.entry(l).or_insert(0usize) += 1;
            }
        }
        let (&tube, _) = sizes.iter().max_by_key(|(_, n)| **n).unwrap();
        let Some(&(_, sid)) = e.report.correct_pairs.iter().find(|(g, _)| *g == tube) else {
            panic!("t = {t}: tube not detected: {:?}", e.report);
        };
        let surf = &e.segmentation.surfaces[sid as usize - 1];
        let SurfaceModel::Cylinder { radius_m, .. } = surf.fit.model else {
            panic!("t = {t}: tube fitted as {:?}", surf.fit.model);
        };
        assert!(
            (radius_m - 0.1).abs() <= 0.002,
            "t = {t}: radius {radius_m} m, model 0.1 m"
        );
        checked += 1;
    }
    assert_eq!(checked, 3);
}

fn rotating(name: &str) -> Simulator {
    let mut s = sim(name);
    // Pitch and yaw oscillating by 30 mrad at 3 Hz: up to 0.57 rad/s during the scan, which
    // turns the scanner by a few degrees between its first and last row.
    s.set_platform_attitude(PlatformAttitude::Profile(PlatformProfile {
        amplitude_rpy_rad: [0.0, 0.03, 0.03],
        frequency_hz: [0.0, 3.0, 3.0],
        ..PlatformProfile::default()
    }));
    s
}

/// The largest ground-truth face of a frame and its pixel count.
fn largest_face(labels: &[u16]) -> (u16, usize) {
    let mut sizes = std::collections::BTreeMap::new();
    for &l in labels.iter().filter(|&&l| l != 0) {
        *sizes.entry(l).or_insert(0usize) += 1;
    }
    sizes.into_iter().max_by_key(|(_, n)| *n).unwrap()
}

/// Whether some surface is an accepted plane covering >= 80% of ground-truth face `face`.
fn one_plane(seg: &segmentation::Segmentation, truth: &[u16], face: u16, face_px: usize) -> bool {
    seg.surfaces.iter().any(|s| {
        let overlap = (0..seg.labels.len())
            .filter(|&k| seg.labels[k] as u32 == s.id && truth[k] == face)
            .count();
        matches!(s.fit.model, SurfaceModel::Plane { .. })
            && s.fit.rms_m <= 2.0 * s.fit.expected_rms_m
            && overlap * 10 >= face_px * 8
    })
}

#[test]
fn platform_rotation_with_correction_keeps_faces_planar() {
    let mut s = rotating("docking_approach");
    let e = eval(&mut s, 450.0);
    let r = &e.report;
    assert_eq!(r.large.correct, r.large.ground_truth_regions, "{r:?}");
    let (face, face_px) = largest_face(&e.truth_labels);
    assert!(
        one_plane(&e.segmentation, &e.truth_labels, face, face_px),
        "face {face} not one plane: {r:?}"
    );
    for &(gt, sid) in &r.correct_pairs {
        if e.truth_normals.contains_key(&gt) {
            let f = &e.segmentation.surfaces[sid as usize - 1].fit;
            assert!(
                matches!(f.model, SurfaceModel::Plane { .. }) && f.rms_m <= 2.0 * f.expected_rms_m,
                "face {gt}: {f:?}"
            );
        }
    }
}

#[test]
fn platform_rotation_without_correction_breaks_the_faces() {
    let mut s = rotating("docking_approach");
    let e = eval(&mut s, 450.0);
    let (face, face_px) = largest_face(&e.truth_labels);
    // The same frame with the recorded attitude ignored: rows back-projected as if the
    // platform had not turned during the scan.
    let mut frame = e.range_frame.clone();
    frame
        .row_reference_from_scanner
        .iter_mut()
        .for_each(|q| *q = nalgebra::UnitQuaternion::identity());
    let seg = segment(&frame, &SegmentationParams::default()).unwrap();
    assert!(
        !one_plane(&seg, &e.truth_labels, face, face_px),
        "face {face} ({face_px} px) still one plane without the egocentric correction"
    );
}

#[test]
fn hoover_large_faces_at_least_95_percent_on_three_scenarios() {
    let (mut gt, mut correct) = (0, 0);
    for name in ["docking_approach", "fast_tumble", "strut_retrieval"] {
        let mut s = sim(name);
        for t in [150.0, 300.0, 450.0] {
            let r = eval(&mut s, t).report;
            gt += r.large.ground_truth_regions;
            correct += r.large.correct;
        }
    }
    assert!(gt >= 20);
    assert!(
        correct as f64 >= 0.95 * gt as f64,
        "{correct} of {gt} large faces correctly detected"
    );
}
