//! The message edge: scanner topics into a frame (every malformation named), and the outputs.
#![allow(clippy::unwrap_used, missing_docs)]

use fts_msgs::image::pixels_from_image;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use segmentation::msgs::frame_to_messages;
use segmentation::synthetic::{Camera, Scene, render};
use segmentation::{RangeFrame, SegmentationError, SegmentationParams, segment};

/// The box on its wall at 64x48 pixels.
fn frame() -> RangeFrame {
    frame_of(64, 48, 1)
}

/// The box on its wall at `width` x `height` pixels, noise seeded with `seed`.
fn frame_of(width: usize, height: usize, seed: u64) -> RangeFrame {
    render(
        &Scene::box_on_wall(),
        &Camera {
            width,
            height,
            ..Camera::default()
        },
        &mut ChaCha8Rng::seed_from_u64(seed),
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
    // An image without pixels says so (not "0x0, expected 0x0" when ScanInfo is empty too).
    let (mut r0, mut info0) = (r.clone(), info.clone());
    (r0.width, r0.data) = (0, vec![]);
    (info0.width, info0.height) = (0, 0);
    assert!(matches!(
        check(
            &r0,
            &s,
            &refl,
            &info0,
            "image `range` is 0x48: it has no pixels"
        ),
        SegmentationError::Empty { .. }
    ));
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

/// The RViz markers of a feature map draw exactly its features: one closed boundary, one id
/// text and one normal arrow per surface, one segment per edge, one sphere per vertex, all in
/// the map's frame and stamp after a DELETEALL, with sizes of a fixed angle seen from the sensor.
#[test]
fn markers_draw_every_feature_of_the_map() {
    use fts_msgs::geometry_msgs::Point;
    use fts_msgs::visualization_msgs::Marker;
    use segmentation::markers::{self, feature_markers};
    use std::collections::BTreeSet;

    let seg = segment(&frame(), &SegmentationParams::default()).unwrap();
    let fm = seg.to_feature_map();
    assert!(fm.surfaces.len() >= 3 && !fm.edges.is_empty() && !fm.vertices.is_empty());
    let out = feature_markers(&fm);
    assert_eq!(out.skipped, 0);
    let all = &out.markers.markers;
    assert_eq!(all[0].action, Marker::DELETEALL);
    assert_eq!(
        all.len(),
        1 + 3 * fm.surfaces.len() + fm.edges.len() + fm.vertices.len()
    );
    let mut keys = BTreeSet::new();
    for m in all {
        assert_eq!(m.header, fm.header);
        let q = &m.pose.orientation;
        assert_eq!((q.x, q.y, q.z, q.w), (0.0, 0.0, 0.0, 1.0));
        assert!(keys.insert((m.ns.clone(), m.id)), "{} {} twice", m.ns, m.id);
    }
    let norm = |p: &Point| (p.x * p.x + p.y * p.y + p.z * p.z).sqrt();
    let of = |ns: &str, id: u32| {
        all.iter()
            .find(|m| m.ns == ns && m.id == id as i32)
            .unwrap_or_else(|| panic!("no marker {ns} {id}"))
    };
    for s in &fm.surfaces {
        let r = norm(&s.centroid);
        let line = of(markers::NS_SURFACES, s.id);
        assert_eq!(line.r#type, Marker::LINE_STRIP);
        assert_eq!(line.points[..s.boundary.len()], s.boundary[..]);
        assert_eq!(line.points.last(), s.boundary.first(), "closed");
        assert!((line.scale.x - markers::LINE_WIDTH_RAD * r).abs() < 1e-12);
        assert_eq!(line.color, markers::surface_color(s.id));
        let text = of(markers::NS_SURFACE_IDS, s.id);
        assert_eq!(text.r#type, Marker::TEXT_VIEW_FACING);
        assert_eq!(text.pose.position, s.centroid);
        assert!(
            text.text.starts_with(&format!("{} ", s.id)),
            "{}",
            text.text
        );
        let arrow = of(markers::NS_NORMALS, s.id);
        assert_eq!(arrow.points[0], s.centroid);
        let tip = &arrow.points[1];
        let d = [
            tip.x - s.centroid.x,
            tip.y - s.centroid.y,
            tip.z - s.centroid.z,
        ];
        let len = markers::NORMAL_LENGTH_RAD * r;
        let n = &s.normal;
        for (a, b) in d.iter().zip([n.x, n.y, n.z]) {
            assert!((a - len * b).abs() < 1e-9, "arrow {d:?} vs {len} x {n:?}");
        }
    }
    for e in &fm.edges {
        let line = of(markers::NS_EDGES, e.id);
        assert_eq!(line.r#type, Marker::LINE_LIST);
        assert_eq!(line.points, vec![e.start, e.end]);
        assert_eq!(line.color, markers::edge_color(e.r#type));
    }
    for v in &fm.vertices {
        let sphere = of(markers::NS_VERTICES, v.id);
        assert_eq!(sphere.r#type, Marker::SPHERE);
        assert_eq!(sphere.pose.position, v.position);
        let d = markers::VERTEX_DIAMETER_RAD * norm(&v.position);
        assert!((sphere.scale.x - d).abs() < 1e-12 && sphere.scale.z == sphere.scale.x);
    }
    // An empty map (a rejected frame) clears the display and draws nothing.
    let empty = fts_msgs::msg::FeatureMap {
        header: fm.header.clone(),
        ..Default::default()
    };
    let m = feature_markers(&empty).markers.markers;
    assert_eq!(m.len(), 1);
    assert_eq!(m[0].action, Marker::DELETEALL);
}

/// The display image: each surface's pixels in the colour of its markers, every other pixel by
/// its state.
#[test]
fn label_colour_image_paints_surfaces_as_their_markers_and_the_rest_by_state() {
    use segmentation::markers::{
        RGB8_FLAT_UNGROUPED, RGB8_INVALID, RGB8_ROOF, RGB8_STEP, surface_color, surface_rgb8,
    };
    use segmentation::{STATE_FLAT, STATE_ROOF, STATE_STEP};

    let seg = segment(&frame(), &SegmentationParams::default()).unwrap();
    let img = seg.labels_color_image();
    assert_eq!(img.encoding, "rgb8");
    assert_eq!((img.width, img.height, img.step), (64, 48, 3 * 64));
    assert_eq!(img.data.len(), 3 * 64 * 48);
    assert_eq!(img.header, seg.header());
    let mut by_state = [0usize; 4];
    for (k, (&l, &s)) in seg.labels.iter().zip(&seg.states).enumerate() {
        let rgb = &img.data[3 * k..3 * k + 3];
        let want = if l != 0 {
            surface_rgb8(u32::from(l))
        } else {
            by_state[s as usize] += 1;
            match s {
                STATE_STEP => RGB8_STEP,
                STATE_ROOF => RGB8_ROOF,
                STATE_FLAT => RGB8_FLAT_UNGROUPED,
                _ => RGB8_INVALID,
            }
        };
        assert_eq!(rgb, want, "pixel {k}: label {l}, state {s}");
    }
    // The frame has unlabelled roof or step pixels (the box's rims).
    assert!(by_state[STATE_ROOF as usize] + by_state[STATE_STEP as usize] > 0);
    // 8-bit rounding of the marker colour.
    for id in 1..20 {
        let (c, b) = (surface_color(id), surface_rgb8(id));
        for (x, y) in [c.r, c.g, c.b].iter().zip(b) {
            assert!((x * 255.0 - f32::from(y)).abs() <= 0.5, "{id}: {c:?} {b:?}");
        }
    }
}

/// The labelled cloud: one point per pixel (organised), in the reference frame (each row's
/// scanner ray turned by its attitude, times the range), NaN where there is no return; its
/// colour the label image's, its label and state the images'.
#[test]
fn labelled_cloud_holds_every_pixel_with_its_colour_label_and_state() {
    use fts_msgs::sensor_msgs::PointField;
    use nalgebra::{UnitQuaternion, Vector3};
    use segmentation::Segmenter;
    use segmentation::msgs::{CLOUD_POINT_STEP, labelled_cloud_fields};
    use segmentation::synthetic::without_returns_outside;

    // Returns cut to a band (pixels without return), rows turned about y by up to 10 mrad.
    let mut f = without_returns_outside(frame(), |i, _| (4..44).contains(&i));
    let h = f.height;
    for (i, q) in f.row_reference_from_scanner.iter_mut().enumerate() {
        *q = UnitQuaternion::from_euler_angles(0.0, 0.01 * (i as f64 / h as f64 - 0.5), 0.0);
    }
    let mut segmenter = Segmenter::new(SegmentationParams::default()).unwrap();
    let seg = segmenter.segment(&f).unwrap();
    let cloud = seg.labelled_cloud(segmenter.cloud()).unwrap();
    let (w, n) = (f.width, f.width * f.height);
    assert_eq!(cloud.header, seg.header());
    assert_eq!((cloud.width, cloud.height), (w as u32, h as u32));
    assert_eq!(cloud.point_step, 20);
    assert_eq!(cloud.row_step, 20 * w as u32);
    assert_eq!(cloud.data.len(), 20 * n);
    assert!(!cloud.is_bigendian && !cloud.is_dense);
    let fields: Vec<(&str, u32, u8)> = cloud
        .fields
        .iter()
        .map(|f| (f.name.as_str(), f.offset, f.datatype))
        .collect();
    assert_eq!(
        fields,
        [
            ("x", 0, PointField::FLOAT32),
            ("y", 4, PointField::FLOAT32),
            ("z", 8, PointField::FLOAT32),
            ("rgb", 12, PointField::FLOAT32),
            ("label", 16, PointField::UINT16),
            ("state", 18, PointField::UINT8),
        ]
    );
    assert!(cloud.fields.iter().all(|f| f.count == 1));
    assert_eq!(cloud.fields, labelled_cloud_fields());
    assert_eq!(cloud.point_step, CLOUD_POINT_STEP);
    let rgb8 = seg.labels_color_image().data;
    let f32_at = |b: &[u8], o: usize| f32::from_le_bytes(b[o..o + 4].try_into().unwrap());
    let (mut valid, mut labelled) = (0, 0);
    for (k, pt) in cloud.data.chunks_exact(20).enumerate() {
        let (i, j) = (k / w, k % w);
        let xyz = Vector3::new(f32_at(pt, 0), f32_at(pt, 4), f32_at(pt, 8));
        let r = f.range_m[k];
        if r.is_finite() && r > 0.0 {
            valid += 1;
            let want = f.row_reference_from_scanner[i] * f.ray_scanner(i, j) * f64::from(r);
            // f32 points of a few metres: rounding 1e-7 relative.
            let err = (xyz.cast::<f64>() - want).norm();
            assert!(
                err < 1e-5 * want.norm(),
                "pixel {k}: {xyz:?} against {want:?}"
            );
        } else {
            assert!(
                xyz.iter().all(|v| v.is_nan()),
                "pixel {k} has no return: {xyz:?}"
            );
        }
        // rgb: the float32 whose bits are 0x00RRGGBB (PCL, RViz), bytes b g r 0.
        let bits = f32_at(pt, 12).to_bits();
        let rgb = [(bits >> 16) as u8, (bits >> 8) as u8, bits as u8];
        assert_eq!(bits >> 24, 0);
        assert_eq!(rgb, rgb8[3 * k..3 * k + 3], "pixel {k}");
        let label = u16::from_le_bytes([pt[16], pt[17]]);
        assert_eq!(label, seg.labels[k], "pixel {k}");
        assert_eq!(pt[18], seg.states[k], "pixel {k}");
        labelled += usize::from(label != 0);
    }
    assert_eq!(valid, seg.valid_pixels as usize);
    assert!(valid < n && labelled > 0);
    // A back-projection of another frame is refused, naming the cloud.
    let other = segmentation::frame::back_project(&frame_of(32, 24, 2));
    match seg.labelled_cloud(&other) {
        Err(SegmentationError::Layout {
            image: "cloud",
            problem,
        }) => {
            assert!(
                problem.contains("768 points") && problem.contains("64x48"),
                "{problem}"
            )
        }
        r => panic!("expected a layout error, got {r:?}"),
    }
}

#[test]
fn ranges_outside_the_scan_window_are_no_returns() {
    let f = frame();
    let reference = segment(&f, &SegmentationParams::default()).unwrap();
    let (mut r, s, refl, mut info) = frame_to_messages(&f);
    let finite: Vec<f32> = f
        .range_m
        .iter()
        .copied()
        .filter(|v| v.is_finite())
        .collect();
    let (near, far) = finite
        .iter()
        .fold((f32::MAX, 0.0f32), |(a, b), &v| (a.min(v), b.max(v)));
    info.min_range_m = f64::from(near) - 0.001;
    info.max_range_m = f64::from(far) + 0.001;
    // Inside the window (the margin is 1 cm and 10 sigma): nothing gated, the same frame.
    let (back, gated) = RangeFrame::from_messages_gated(&r, &s, &refl, &info).unwrap();
    assert_eq!(gated, 0);
    assert_eq!(
        back,
        RangeFrame::from_messages(&r, &s, &refl, &info).unwrap()
    );
    // Three corrupted pixels: one beyond the window, one short of it, one at 1e12 m.
    let mut ranges: Vec<f32> = pixels_from_image(&r).unwrap();
    let valid: Vec<usize> = (0..ranges.len())
        .filter(|&i| ranges[i].is_finite())
        .collect();
    let bad = [valid[10], valid[valid.len() / 2], valid[valid.len() - 10]];
    ranges[bad[0]] = far + 5.0;
    ranges[bad[1]] = (near - 0.5).max(1e-3);
    ranges[bad[2]] = 1e12;
    r = fts_msgs::image::image_from_pixels(r.header.clone(), r.width, r.height, &ranges);
    let (gated_frame, gated) = RangeFrame::from_messages_gated(&r, &s, &refl, &info).unwrap();
    assert_eq!(gated, 3);
    for &i in &bad {
        assert!(gated_frame.range_m[i].is_nan(), "pixel {i} kept");
    }
    // The segmentation then sees three pixels without return, not a point 1e12 m away: the same
    // surfaces as the clean frame.
    let seg = segment(&gated_frame, &SegmentationParams::default()).unwrap();
    assert_eq!(seg.surfaces.len(), reference.surfaces.len());
    for (a, b) in seg.surfaces.iter().zip(&reference.surfaces) {
        assert!((a.pixel_count as i64 - b.pixel_count as i64).abs() <= 3);
    }
    // Without a window (a ScanInfo that leaves both at 0) only the absolute limit applies.
    info.min_range_m = 0.0;
    info.max_range_m = 0.0;
    let (_, gated) = RangeFrame::from_messages_gated(&r, &s, &refl, &info).unwrap();
    assert_eq!(gated, 1);
}

#[test]
fn parts_of_one_frame_must_name_one_frame() {
    let f = frame();
    let (r, s, refl, info) = frame_to_messages(&f);
    assert!(!r.header.frame_id.is_empty());
    let mut other = info.clone();
    other.header.frame_id = "base_link".into();
    let e = RangeFrame::from_messages(&r, &s, &refl, &other).unwrap_err();
    assert!(
        matches!(
            e,
            SegmentationError::FrameIdMismatch {
                image: "scan_info",
                ..
            }
        ),
        "{e}"
    );
    assert!(e.to_string().contains("'base_link'"), "{e}");
    let mut other = s.clone();
    other.header.frame_id = "elsewhere".into();
    assert!(matches!(
        RangeFrame::from_messages(&r, &other, &refl, &info),
        Err(SegmentationError::FrameIdMismatch {
            image: "range_sigma",
            ..
        })
    ));
    // An empty frame_id (an rclpy harness that leaves it unset) is not a mismatch.
    let mut unset = refl.clone();
    unset.header.frame_id.clear();
    assert!(RangeFrame::from_messages(&r, &s, &unset, &info).is_ok());
}

#[test]
fn raster_angles_must_be_strictly_monotonic() {
    let f = frame();
    let (r, s, refl, info) = frame_to_messages(&f);
    assert!(RangeFrame::from_messages(&r, &s, &refl, &info).is_ok());
    let mut equal = info.clone();
    equal.column_azimuth_rad = vec![0.1; f.width];
    let e = RangeFrame::from_messages(&r, &s, &refl, &equal).unwrap_err();
    assert!(
        matches!(
            e,
            SegmentationError::ScanInfoValue {
                field: "column_azimuth_rad",
                index: 1,
                ..
            }
        ),
        "{e}"
    );
    assert!(e.to_string().contains("strictly"), "{e}");
    let mut shuffled = info.clone();
    shuffled.row_elevation_rad.swap(3, 7);
    assert!(matches!(
        RangeFrame::from_messages(&r, &s, &refl, &shuffled),
        Err(SegmentationError::ScanInfoValue {
            field: "row_elevation_rad",
            ..
        })
    ));
    // Either direction is a raster (rows top to bottom, or a mirror scanning the other way).
    let mut reversed = info.clone();
    reversed.column_azimuth_rad.reverse();
    assert!(RangeFrame::from_messages(&r, &s, &refl, &reversed).is_ok());
}
