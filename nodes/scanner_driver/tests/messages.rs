//! Frame → ROS messages: encodings, sizes, shared stamps, frame ids, values round-trip, TF chain.
#![allow(clippy::unwrap_used)]

mod common;
use common::repo;
use fts_msgs::builtin_interfaces::Time;
use fts_msgs::image::pixels_from_image;
use nalgebra::Isometry3;
use scanner_driver::messages::{POINT_STEP, frame_messages, static_transforms};
use scanner_driver::params::FrameParams;
use scanner_driver::scenario::Scenario;
use scanner_driver::{ScannerParams, Simulator};

#[test]
fn frame_messages_carry_the_frame_exactly() {
    let sc = Scenario::load(repo().join("config/scenarios/docking_approach.yaml")).unwrap();
    let p = ScannerParams {
        width: 64,
        height: 48,
        ..ScannerParams::default()
    };
    let mut sim = Simulator::new(p.clone(), sc).unwrap();
    let f = sim.generate(300.0);
    let stamp = Time::from_secs_f64(1000.0 + f.stamp_s);
    let frames = FrameParams::default();
    let m = frame_messages(&f, stamp, &frames, true);
    for (img, enc) in [
        (&m.range, "32FC1"),
        (&m.reflectance, "32FC1"),
        (&m.range_sigma, "32FC1"),
        (&m.labels, "16UC1"),
    ] {
        assert_eq!(img.encoding, enc);
        assert_eq!((img.width, img.height), (64, 48));
        assert_eq!(img.header.stamp, stamp);
        assert_eq!(img.header.frame_id, "scanner_optical_frame");
        assert_eq!(img.is_bigendian, 0);
    }
    let range: Vec<f32> = pixels_from_image(&m.range).unwrap();
    assert_eq!(
        range.iter().map(|x| x.to_bits()).collect::<Vec<_>>(),
        f.range_m.iter().map(|x| x.to_bits()).collect::<Vec<_>>()
    );
    let labels: Vec<u16> = pixels_from_image(&m.labels).unwrap();
    assert_eq!(labels, f.labels);
    let si = &m.scan_info;
    assert_eq!(si.header.stamp, stamp);
    assert_eq!((si.width, si.height), (64, 48));
    assert_eq!(si.column_azimuth_rad.len(), 64);
    assert_eq!(si.row_elevation_rad.len(), 48);
    assert_eq!(si.row_time_offset_s.len(), 48);
    assert_eq!(si.column_time_offset_s.len(), 64);
    assert_eq!(si.row_reference_from_scanner.len(), 48);
    assert_eq!(si.valid_pixels, f.stats.valid_pixels);
    assert_eq!(
        si.modulation_frequencies_hz.len(),
        si.ambiguity_intervals_m.len()
    );
    assert!(
        (si.ambiguity_intervals_m[0] - 299_792_458.0 / (2.0 * si.modulation_frequencies_hz[0]))
            .abs()
            < 1e-9
    );
    // Pixel times straddle the stamp: first pixel before, last after, symmetric within one dwell.
    let first = si.row_time_offset_s[0] + si.column_time_offset_s[0];
    let last = si.row_time_offset_s[47] + si.column_time_offset_s[63];
    assert!(first < 0.0 && last > 0.0 && first > -si.scan_duration_s / 2.0 - 1e-12);
    // Point cloud: organised, 24-byte points, equal to Frame::point.
    let pc = m.points.as_ref().unwrap();
    assert_eq!(pc.point_step, POINT_STEP);
    assert_eq!(pc.data.len(), (64 * 48 * POINT_STEP) as usize);
    let names: Vec<&str> = pc.fields.iter().map(|f| f.name.as_str()).collect();
    assert_eq!(names, ["x", "y", "z", "reflectance", "range_sigma", "t"]);
    let rd = |k: usize, c: usize| {
        f32::from_le_bytes(
            pc.data[k * 24 + c * 4..k * 24 + c * 4 + 4]
                .try_into()
                .unwrap(),
        )
    };
    let mut seen = 0;
    for i in 0..48 {
        for j in 0..64 {
            let k = i * 64 + j;
            match f.point(i, j) {
                Some(p) => {
                    seen += 1;
                    assert!(
                        (rd(k, 0) as f64 - p.x).abs() < 1e-5
                            && (rd(k, 1) as f64 - p.y).abs() < 1e-5
                            && (rd(k, 2) as f64 - p.z).abs() < 1e-5
                    );
                }
                None => assert!(rd(k, 0).is_nan()),
            }
            assert!((rd(k, 5) as f64 - f.raster.pixel_time_offset_s(i, j)).abs() < 1e-7);
        }
    }
    assert!(seen > 100);
    // Truth odometry and the TF chain odom → base_link → scanner_link → optical → target_truth
    // reproduces odom ← target of the simulator at the stamp.
    assert_eq!(m.truth.child_frame_id, "target_truth");
    let opt_from_target = m.truth.pose.pose.to_isometry().unwrap();
    assert!(
        (opt_from_target.translation.vector - f.truth.optical_from_target.translation.vector)
            .norm()
            < 1e-12
    );
    let st = static_transforms(stamp, &frames, [0.6, 0.0, 0.45], [0.0; 3]);
    let chain: Isometry3<f64> = m.tf.transforms[0].transform.to_isometry().unwrap()
        * st.transforms[0].transform.to_isometry().unwrap()
        * st.transforms[1].transform.to_isometry().unwrap()
        * m.tf.transforms[1].transform.to_isometry().unwrap();
    let expect = sim.odom_from_object(0, f.stamp_s);
    assert!((chain.translation.vector - expect.translation.vector).norm() < 1e-9);
    assert!(chain.rotation.angle_to(&expect.rotation) < 1e-9);
    assert_eq!(m.tf.transforms[0].header.frame_id, "odom");
    assert_eq!(m.tf.transforms[0].child_frame_id, "base_link");
    assert_eq!(st.transforms[1].child_frame_id, "scanner_optical_frame");
}
