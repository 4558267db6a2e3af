//! Law: the feature-map de-skew ([`model_matching::deskew::deskew_scene`], the affine expansion of
//! the de-skew map at each surface's centroid) equals the brute-force reference — every pixel of
//! the surface moved to the stamp with its own time ([`RangeFrame::ray`]) and the plane refitted —
//! to well below the range noise, on a simulated docking_demo frame (box_satellite closing at
//! 2.2 m/s at 60 m while the platform rolls, pitches and yaws; noise-free ranges, see below).
#![allow(clippy::unwrap_used)]
mod common;

use model_matching::deskew::deskew_scene;
use model_matching::scene::{RangeFrame, Scene, SceneSurface, SurfaceKind};
use nalgebra::{Matrix3, Point3, Vector3};

/// Least-squares plane through `points`: (unit normal towards the sensor, centroid).
fn fit_plane(points: &[Point3<f64>]) -> (Vector3<f64>, Point3<f64>) {
    let c = points.iter().fold(Vector3::zeros(), |a, p| a + p.coords) / points.len() as f64;
    let mut m = Matrix3::zeros();
    for p in points {
        let d = p.coords - c;
        m += d * d.transpose();
    }
    let e = m.symmetric_eigen();
    let k = e.eigenvalues.imin();
    let mut n: Vector3<f64> = e.eigenvectors.column(k).into();
    if n.dot(&c) > 0.0 {
        n = -n;
    }
    (n, Point3::from(c))
}

fn surface_points(frame: &RangeFrame, labels: &[u16], label: u16) -> Vec<Point3<f64>> {
    let mut out = Vec::new();
    for r in 0..frame.height {
        for c in 0..frame.width {
            if labels[r * frame.width + c] != label {
                continue;
            }
            if let (d, Some(rg)) = frame.ray(r, c) {
                out.push(Point3::from(d * rg));
            }
        }
    }
    out
}

#[test]
fn feature_map_deskew_matches_a_per_pixel_deskew_and_refit() {
    let mut sim = common::simulator("docking_demo.yaml");
    let t = 12.0;
    let frame = sim.generate(t);
    let stamp = fts_msgs::builtin_interfaces::Time {
        sec: 12,
        nanosec: 0,
    };
    let fp = scanner_driver::params::FrameParams::default();
    let msg = scanner_driver::messages::frame_messages(&frame, stamp, &fp, false);
    let mut raw =
        model_matching::convert::range_frame_from_msgs(&msg.range, &msg.scan_info).unwrap();
    // Noise-free ranges: a least-squares plane fit commutes with rigid motions, not with the shear
    // of the de-skew, so with range noise the refit of the moved points and the moved fit differ by
    // the fit's own noise (0.5 mrad here); without noise they differ only by the map's curvature.
    raw.range_m.clone_from(&frame.true_range_m);
    assert!(raw.has_timing());
    let motion = common::truth_motion(&frame.truth);
    let deskewed = RangeFrame {
        deskew: Some(motion),
        ..raw.clone()
    };
    // The target's faces (labels of object 0) with enough pixels for a fit.
    let mut labels: Vec<u16> = frame.labels.iter().copied().filter(|&l| l != 0).collect();
    labels.sort_unstable();
    labels.dedup();
    let mut checked = 0;
    for label in labels {
        let skewed = surface_points(&raw, &frame.labels, label);
        if skewed.len() < 300 {
            continue;
        }
        let reference = surface_points(&deskewed, &frame.labels, label);
        let (ns, cs) = fit_plane(&skewed);
        let (nd, cd) = fit_plane(&reference);
        let scene = Scene {
            surfaces: vec![SceneSurface {
                id: u32::from(label),
                kind: SurfaceKind::Plane {
                    normal: ns,
                    offset_m: ns.dot(&cs.coords),
                },
                normal: ns,
                centroid: cs,
                area_m2: 1.0,
                pixel_count: skewed.len() as u32,
                fit_rms_m: 0.0,
                normal_sigma_rad: 0.001,
                offset_sigma_m: 0.001,
                adjacent: Vec::new(),
            }],
            ..Scene::default()
        };
        let out = deskew_scene(&scene, &raw, &motion);
        let s = &out.surfaces[0];
        let SurfaceKind::Plane { normal, offset_m } = s.kind else {
            panic!("plane expected");
        };
        let skew_rad = ns.angle(&nd);
        let err_rad = normal.angle(&nd);
        // Offset error at the reference centroid, and the centroid itself.
        let err_m = (normal.dot(&cd.coords) - offset_m).abs();
        let centroid_m = (s.centroid - cd).norm();
        eprintln!(
            "label {label}: {} px, skew {:.3} mrad, residual {:.4} mrad, offset {:.3} mm, centroid {:.3} mm",
            skewed.len(),
            skew_rad * 1e3,
            err_rad * 1e3,
            err_m * 1e3,
            centroid_m * 1e3
        );
        // The de-skew moves the plane by the scan-motion tilt (several mrad at this speed)...
        assert!(
            skew_rad > 2e-3,
            "label {label}: skew {skew_rad} too small for a test"
        );
        // ...and the affine map agrees with the brute force within 1 % of it (the map's curvature over
        // a face is of order v t / R per metre: 1e-5 rad); the plane offset and centroid within 0.5 mm,
        // a tenth of the range noise at 60 m.
        assert!(
            err_rad < 0.01 * skew_rad,
            "label {label}: residual {err_rad} rad"
        );
        assert!(err_m < 5e-4, "label {label}: offset {err_m} m");
        assert!(centroid_m < 5e-4, "label {label}: centroid {centroid_m} m");
        checked += 1;
    }
    assert!(checked >= 1, "no face large enough to check");
}
