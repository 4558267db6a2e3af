//! The message edge: scanner topics into a frame (every malformation named), and the outputs.
#![allow(clippy::unwrap_used, missing_docs)]

use fts_msgs::image::pixels_from_image;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use segmentation::msgs::frame_to_messages;
use segmentation::synthetic::{Camera, Scene, render};
use segmentation::{RangeFrame, SegmentationError, SegmentationParams, segment};

fn frame() -> RangeFrame {
    render(
        &Scene::box_on_wall(),
        &Camera {
            width: 64,
            height: 48,
            ..Camera::default()
        },
        &mut ChaCha8Rng::seed_from_u64(1),
    )
    .frame
}

#[test]
fn round_trip_through_messages() {
    let f = frame();
    let (r, s, refl, info) = frame_to_messages(&f);
    let back = RangeFrame::from_messages(&r, &s, &refl, &info).unwrap();
    assert_eq!(back.width, f.width);
    assert_eq!(back.stamp, f.stamp);
    assert_eq!(back.frame_id, f.frame_id);
    for (a, b) in back.range_m.iter().zip(&f.range_m) {
        assert_eq!(a.to_bits(), b.to_bits());
    }
    for (a, b) in back
        .row_reference_from_scanner
        .iter()
        .zip(&f.row_reference_from_scanner)
    {
        assert!(a.angle_to(b) < 1e-12);
    }
}

#[test]
fn malformed_inputs_are_named() {
    let f = frame();
    let (r, s, refl, info) = frame_to_messages(&f);
    let check = |r: &_, s: &_, refl: &_, info: &_, want: &str| {
        let e = RangeFrame::from_messages(r, s, refl, info).unwrap_err();
        assert!(e.to_string().contains(want), "expected `{want}` in `{e}`");
        e
    };
    let mut bad = r.clone();
    bad.encoding = "16UC1".into();
    assert!(matches!(
        check(&bad, &s, &refl, &info, "range"),
        SegmentationError::Encoding { .. }
    ));
    let mut bad = s.clone();
    bad.width = 32;
    check(&r, &bad, &refl, &info, "range_sigma");
    let mut bad = refl.clone();
    bad.step = 10;
    check(&r, &s, &bad, &info, "reflectance");
    let mut bad = refl.clone();
    bad.is_bigendian = 7;
    check(&r, &s, &bad, &info, "is_bigendian");
    let mut bad = s.clone();
    bad.header.stamp.nanosec += 1;
    assert!(matches!(
        check(&r, &bad, &refl, &info, "range_sigma"),
        SegmentationError::StampMismatch { .. }
    ));
    let mut bad = info.clone();
    bad.header.stamp.sec += 1;
    check(&r, &s, &refl, &bad, "scan_info");
    let mut bad = info.clone();
    bad.row_elevation_rad.pop();
    check(&r, &s, &refl, &bad, "row_elevation_rad");
    let mut bad = info.clone();
    bad.column_time_offset_s.push(0.0);
    check(&r, &s, &refl, &bad, "column_time_offset_s");
    let mut bad = info.clone();
    bad.row_reference_from_scanner[3].w = 2.0;
    check(&r, &s, &refl, &bad, "row_reference_from_scanner");
    let mut bad = info.clone();
    bad.column_azimuth_rad[5] = f64::NAN;
    check(&r, &s, &refl, &bad, "column_azimuth_rad");
    let mut bad = info.clone();
    bad.width = 10;
    check(&r, &s, &refl, &bad, "scan_info");
}

#[test]
fn all_invalid_frame_is_an_error_not_a_panic() {
    let mut f = frame();
    f.range_m.iter_mut().for_each(|r| *r = f32::NAN);
    assert_eq!(
        segment(&f, &SegmentationParams::default()).unwrap_err(),
        SegmentationError::AllInvalid
    );
}

#[test]
fn bad_sigmas_are_counted_not_fatal() {
    let mut f = frame();
    f.range_sigma_m[100] = f32::NAN;
    f.range_sigma_m[200] = -1.0;
    let seg = segment(&f, &SegmentationParams::default()).unwrap();
    assert_eq!(seg.sanitized_sigma_pixels, 2);
}

#[test]
fn outputs_are_consistent() {
    let f = frame();
    let seg = segment(&f, &SegmentationParams::default()).unwrap();
    let states = seg.states_image();
    assert_eq!(states.encoding, "mono8");
    assert_eq!(states.header.stamp.sec, f.stamp.sec);
    let labels_img = seg.labels_image();
    assert_eq!(labels_img.encoding, "16UC1");
    let labels: Vec<u16> = pixels_from_image(&labels_img).unwrap();
    let fm = seg.to_feature_map();
    assert_eq!(fm.header.frame_id, "scanner_optical_frame");
    assert_eq!((fm.image_width, fm.image_height), (64, 48));
    for s in &fm.surfaces {
        assert_eq!(
            s.pixel_count as usize,
            labels.iter().filter(|&&l| l as u32 == s.id).count()
        );
        assert_eq!(s.parameter_covariance.len(), s.parameters.len().pow(2));
        assert!(s.boundary.len() >= 3);
        assert!(s.area_m2 > 0.0 && s.mean_reflectance > 0.0);
        if s.r#type == fts_msgs::msg::Surface::TYPE_PLANE {
            let n = (s.parameters[0].powi(2) + s.parameters[1].powi(2) + s.parameters[2].powi(2))
                .sqrt();
            assert!((n - 1.0).abs() < 1e-9);
            // Towards the sensor: the centroid is on the far side of the plane's normal.
            let c = &s.centroid;
            assert!(s.parameters[0] * c.x + s.parameters[1] * c.y + s.parameters[2] * c.z < 0.0);
        }
    }
    for e in &fm.edges {
        assert!(fm.surfaces.iter().any(|s| s.id == e.surface_a));
        let d = &e.direction;
        assert!(((d.x * d.x + d.y * d.y + d.z * d.z).sqrt() - 1.0).abs() < 1e-9);
    }
    for v in &fm.vertices {
        assert_eq!(v.surface_ids.len(), 3);
        assert_eq!(v.edge_ids.len(), 3);
        // Symmetric covariance.
        assert!((v.position_covariance[1] - v.position_covariance[3]).abs() < 1e-15);
    }
}
