//! Behaviour of the matcher: explicit no-match results, tracking mode, symmetric models, malformed
//! input, message conversion, occlusion.
#![allow(clippy::unwrap_used)]
mod common;

use fts_msgs::std_msgs::Header;
use model_matching::convert::{model_match_msg, pose_msg, scene_from_feature_map};
use model_matching::evaluation::{pose_error, random_pose};
use model_matching::scene::Scene;
use model_matching::synthetic::SyntheticScanner;
use model_matching::{Mode, Prediction};
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

fn frame_of(
    id: &str,
    pose: &Isometry3<f64>,
    seed: u64,
) -> (Scene, model_matching::scene::RangeFrame) {
    let m = common::matcher();
    let model = m.models().iter().find(|x| x.id == id).unwrap();
    let scanner = SyntheticScanner::default();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let f = scanner.render(model, pose, &mut rng);
    let map = scanner.feature_map(model, pose, &f, &mut rng);
    (scene_from_feature_map(&map).unwrap().0, f.range)
}

#[test]
fn empty_feature_map_is_an_explicit_no_match() {
    let m = common::matcher();
    let out = m.match_frame(&Scene::default(), None, None);
    assert!(!out.matched);
    assert!(out.reason.contains("no surfaces"), "{}", out.reason);
    let msg = model_match_msg(&out, Header::default(), 0.001);
    assert!(!msg.matched && !msg.reason.is_empty() && msg.mode == "acquisition");
    assert!(pose_msg(&out, Header::default()).is_none());
}

#[test]
fn a_lone_plane_is_no_match_with_a_reason() {
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let pose = random_pose(&mut rng, 30.0, 0.02);
    let (mut scene, _) = frame_of("box_satellite", &pose, 3);
    scene.surfaces.truncate(1);
    scene.edges.clear();
    let out = common::matcher().match_frame(&scene, None, None);
    assert!(!out.matched);
    assert!(
        out.reason.contains("no consistent interpretation"),
        "{}",
        out.reason
    );
    assert_eq!(out.candidates.len(), 4, "every model is scored");
}

#[test]
fn matched_result_has_scores_for_every_model_runner_up_and_feature_points() {
    let pose = Isometry3::from_parts(
        Translation3::new(0.3, -0.2, 30.0),
        UnitQuaternion::from_euler_angles(0.5, -0.4, 2.2),
    );
    let (scene, range) = frame_of("box_satellite", &pose, 4);
    let m = common::matcher();
    let out = m.match_frame(&scene, Some(&range), None);
    assert!(out.matched, "{}", out.reason);
    let b = out.best.as_ref().unwrap();
    assert_eq!(b.model_id, "box_satellite");
    assert_eq!(out.candidates.len(), 4);
    let (runner, rs) = out.runner_up.clone().unwrap();
    assert_ne!(runner, "box_satellite");
    assert!(rs < b.score);
    // Within the Table 1 accuracy at 30 m: 0.3 deg and 1 % of range.
    let (att, pos) = pose_error(&b.equivalent_poses, &pose);
    assert!(
        att < 0.3f64.to_radians(),
        "attitude error {} deg",
        att.to_degrees()
    );
    assert!(pos < 0.3, "position error {pos} m");
    // Feature points are the model's, moved by the estimated pose.
    let dock = b
        .feature_points
        .iter()
        .find(|(n, _)| n == "docking_port")
        .unwrap()
        .1;
    assert!((dock - pose * nalgebra::Point3::new(0.95, 0.0, 0.0)).norm() < 0.05);
    // Covariance from the fit: symmetric, positive, not a constant.
    let c = b.covariance;
    assert!((c - c.transpose()).norm() < 1e-12 * c.norm().max(1.0));
    assert!(c.symmetric_eigen().eigenvalues.iter().all(|l| *l > 0.0));
    let msg = model_match_msg(&out, Header::default(), 0.01);
    assert_eq!(msg.model_id, "box_satellite");
    assert_eq!(msg.candidates.len(), 4);
    assert!(!msg.correspondences.is_empty() && !msg.feature_points.is_empty());
    assert_eq!(
        msg.equivalent_poses.len(),
        1,
        "box_satellite has no symmetry"
    );
    let p = pose_msg(&out, Header::default()).unwrap();
    assert!(
        (p.pose.covariance[0] - c[(0, 0)]).abs() < 1e-15
            && (p.pose.covariance[35] - c[(5, 5)]).abs() < 1e-15
    );
}

#[test]
fn tracking_is_seeded_and_falls_back_to_acquisition() {
    let pose = Isometry3::from_parts(
        Translation3::new(-0.2, 0.1, 30.0),
        UnitQuaternion::from_euler_angles(-1.0, 0.3, 0.7),
    );
    let (scene, range) = frame_of("box_satellite", &pose, 5);
    let m = common::matcher();
    let near = Isometry3::from_parts(
        Translation3::from(pose.translation.vector + Vector3::new(0.05, 0.02, -0.04)),
        UnitQuaternion::from_axis_angle(&Vector3::x_axis(), 0.02) * pose.rotation,
    );
    let out = m.match_frame(
        &scene,
        Some(&range),
        Some(&Prediction {
            model_id: "box_satellite".into(),
            scanner_from_target: near,
            motion: None,
        }),
    );
    assert!(out.matched && out.mode == Mode::Tracking, "{}", out.reason);
    let (att, _) = pose_error(&out.best.as_ref().unwrap().equivalent_poses, &pose);
    assert!(att < 0.3f64.to_radians());
    // A prediction 90 degrees off gates every face out: tracking fails, acquisition recovers.
    let far = Isometry3::from_parts(
        pose.translation,
        UnitQuaternion::from_axis_angle(&Vector3::z_axis(), 1.57) * pose.rotation,
    );
    let out = m.match_frame(
        &scene,
        Some(&range),
        Some(&Prediction {
            model_id: "box_satellite".into(),
            scanner_from_target: far,
            motion: None,
        }),
    );
    assert!(
        out.matched && out.mode == Mode::Acquisition,
        "{}",
        out.reason
    );
}

#[test]
fn symmetric_strut_reports_every_equivalent_pose() {
    let pose = Isometry3::from_parts(
        Translation3::new(0.0, 0.0, 10.0),
        UnitQuaternion::from_euler_angles(0.9, 0.6, 0.2),
    );
    let (scene, range) = frame_of("truss_strut", &pose, 6);
    let out = common::matcher().match_frame(&scene, Some(&range), None);
    assert!(out.matched, "{}", out.reason);
    let b = out.best.unwrap();
    assert_eq!(b.model_id, "truss_strut");
    let m = common::matcher();
    let model = m.models().iter().find(|x| x.id == "truss_strut").unwrap();
    assert!(
        model.symmetry.len() >= 4,
        "at least C4 about the strut axis"
    );
    assert_eq!(b.equivalent_poses.len(), model.symmetry.len());
    for (e, s) in b.equivalent_poses.iter().zip(&model.symmetry) {
        let rel = b.pose.rotation.inverse() * e.rotation;
        assert!(rel.angle_to(s) < 1e-9);
        assert!((e.translation.vector - b.pose.translation.vector).norm() < 1e-12);
    }
    // The truth is one of them, within the 10 m accuracy.
    let (att, _) = pose_error(&b.equivalent_poses, &pose);
    assert!(att < 1f64.to_radians(), "{} deg", att.to_degrees());
}

#[test]
fn partial_occlusion_still_matches() {
    let pose = Isometry3::from_parts(
        Translation3::new(0.2, 0.0, 30.0),
        UnitQuaternion::from_euler_angles(0.3, 0.8, -0.5),
    );
    let (scene, mut range) = frame_of("box_satellite", &pose, 7);
    // An occluder in front of the left third of the image: returns at 20 m there.
    let w = range.width;
    let mut hidden = 0;
    for r in 0..range.height {
        for c in 0..w / 2 {
            let v = &mut range.range_m[r * w + c];
            if v.is_finite() {
                hidden += 1;
            }
            *v = 20.0;
        }
    }
    assert!(hidden > 0);
    // The segmentation would not report the hidden surfaces: keep those whose centroid is right.
    let mut scene = scene;
    scene.surfaces.retain(|s| s.centroid.x / s.centroid.z > 0.0);
    let ids: Vec<u32> = scene.surfaces.iter().map(|s| s.id).collect();
    scene
        .edges
        .retain(|e| ids.contains(&e.surface_a) && ids.contains(&e.surface_b));
    let out = common::matcher().match_frame(&scene, Some(&range), None);
    if scene.surfaces.len() >= 2 {
        assert!(out.matched, "{}", out.reason);
        assert_eq!(out.best.unwrap().model_id, "box_satellite");
    }
}

/// [`box_satellite_map`], checked to convert without a refused surface, and its first surface.
fn clean_box_satellite_map(seed: u64) -> (fts_msgs::msg::FeatureMap, fts_msgs::msg::Surface) {
    let map = box_satellite_map(seed);
    let (_, report) = scene_from_feature_map(&map).unwrap();
    assert!(
        report.skipped_surfaces.is_empty(),
        "{:?}",
        report.skipped_surfaces
    );
    let first = map.surfaces[0].clone();
    (map, first)
}

/// The feature map of the box satellite at 30 m in a random attitude (noise seeded with `seed`).
fn box_satellite_map(seed: u64) -> fts_msgs::msg::FeatureMap {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let pose = random_pose(&mut rng, 30.0, 0.02);
    let m = common::matcher();
    let model = m.models().iter().find(|x| x.id == "box_satellite").unwrap();
    let scanner = SyntheticScanner::default();
    let f = scanner.render(model, &pose, &mut rng);
    scanner.feature_map(model, &pose, &f, &mut rng)
}

#[test]
fn malformed_surfaces_are_skipped_and_counted() {
    let mut map = box_satellite_map(8);
    let n = map.surfaces.len();
    map.surfaces[0].parameters[0] = f64::NAN;
    map.surfaces[1].parameters.pop();
    let (scene, report) = scene_from_feature_map(&map).unwrap();
    assert_eq!(scene.surfaces.len(), n - 2);
    assert_eq!(report.skipped_surfaces.len(), 2);
    assert!(
        report.skipped_surfaces[1].1.contains("parameters"),
        "{:?}",
        report.skipped_surfaces
    );
    // A well-formed quadric (segmentation's dish or cone) is no error: counted apart and left
    // out; a quadric with the wrong parameter count is malformed.
    map.surfaces[2].r#type = fts_msgs::msg::Surface::TYPE_QUADRIC;
    map.surfaces[2].parameters = vec![0.1; 10];
    map.surfaces[3].r#type = fts_msgs::msg::Surface::TYPE_QUADRIC;
    map.surfaces[3].parameters = vec![0.1; 9];
    let (scene, report) = scene_from_feature_map(&map).unwrap();
    assert_eq!(scene.surfaces.len(), n - 4);
    assert_eq!(report.ignored_quadrics, vec![map.surfaces[2].id]);
    assert_eq!(report.skipped_surfaces.len(), 3);
    assert!(report.skipped_surfaces[2].1.contains("quadric"));
    map.surfaces[3].id = map.surfaces[2].id;
    assert!(scene_from_feature_map(&map).is_err());
}

/// The reasons of the surfaces `scene_from_feature_map` skipped, after checking that exactly the
/// surface with `id` was skipped (the rest of the map is kept).
fn skipped_only(map: &fts_msgs::msg::FeatureMap, id: u32) -> String {
    let (scene, report) = scene_from_feature_map(map).unwrap();
    assert_eq!(
        report
            .skipped_surfaces
            .iter()
            .map(|s| s.0)
            .collect::<Vec<_>>(),
        vec![id],
        "{:?}",
        report.skipped_surfaces
    );
    assert_eq!(scene.surfaces.len(), map.surfaces.len() - 1);
    assert!(scene.surfaces.iter().all(|s| s.id != id));
    report.skipped_surfaces[0].1.clone()
}

fn vector3(v: &Vector3<f64>) -> fts_msgs::geometry_msgs::Vector3 {
    fts_msgs::geometry_msgs::Vector3 {
        x: v.x,
        y: v.y,
        z: v.z,
    }
}

#[test]
fn a_normal_that_disagrees_with_the_surface_parameters_is_skipped_and_counted() {
    use fts_msgs::msg::Surface;
    // Surface.msg: `normal` is the unit outward normal at the centroid, for planes the plane normal
    // of the parameters; for a cylinder it is radial (across the axis), for a sphere it points away
    // from the centre. Within 1e-3 (the unit-vector tolerance) it is the same direction.
    let (good, s0) = clean_box_satellite_map(10);
    assert_eq!(s0.r#type, Surface::TYPE_PLANE);
    let n = Vector3::new(s0.parameters[0], s0.parameters[1], s0.parameters[2]);
    let c = Vector3::new(s0.centroid.x, s0.centroid.y, s0.centroid.z);
    let across = n.cross(&Vector3::x()).normalize();
    let turned = |angle_rad: f64| n * angle_rad.cos() + across * angle_rad.sin();

    // Plane: the normal flipped (the audit's case), or 10° off; 0.5 mrad off is within tolerance.
    for bad in [-n, turned(10f64.to_radians())] {
        let mut map = good.clone();
        map.surfaces[0].normal = vector3(&bad);
        let why = skipped_only(&map, s0.id);
        assert!(why.contains("disagrees with the plane normal"), "{why}");
    }
    let mut map = good.clone();
    map.surfaces[0].normal = vector3(&turned(5e-4));
    assert!(
        scene_from_feature_map(&map)
            .unwrap()
            .1
            .skipped_surfaces
            .is_empty()
    );

    // Cylinder of radius 1 m through the centroid, axis across n: the radial normal there is n.
    let mut cyl = s0.clone();
    let p = c - n;
    cyl.r#type = Surface::TYPE_CYLINDER;
    cyl.parameters = vec![across.x, across.y, across.z, p.x, p.y, p.z, 1.0];
    cyl.parameter_covariance = (0..49)
        .map(|i| if i % 8 == 0 { 1e-6 } else { 0.0 })
        .collect();
    let mut map = good.clone();
    map.surfaces[0] = cyl.clone();
    assert!(
        scene_from_feature_map(&map)
            .unwrap()
            .1
            .skipped_surfaces
            .is_empty()
    );
    for bad in [across, -n] {
        map.surfaces[0].normal = vector3(&bad);
        let why = skipped_only(&map, s0.id);
        assert!(
            why.contains("disagrees with the cylinder's radial direction"),
            "{why}"
        );
    }

    // Sphere of radius 1 m centred behind the centroid: the outward normal there is n.
    let mut sph = s0.clone();
    sph.r#type = Surface::TYPE_SPHERE;
    sph.parameters = vec![p.x, p.y, p.z, 1.0];
    sph.parameter_covariance = (0..16)
        .map(|i| if i % 5 == 0 { 1e-6 } else { 0.0 })
        .collect();
    let mut map = good.clone();
    map.surfaces[0] = sph;
    assert!(
        scene_from_feature_map(&map)
            .unwrap()
            .1
            .skipped_surfaces
            .is_empty()
    );
    map.surfaces[0].normal = vector3(&-n);
    let why = skipped_only(&map, s0.id);
    assert!(
        why.contains("disagrees with the sphere's radial direction"),
        "{why}"
    );
}

#[test]
fn a_parameter_covariance_that_is_no_covariance_is_skipped_and_counted() {
    // Surface.msg: `parameter_covariance` is the row-major covariance of the parameters, len =
    // len(parameters)²; a covariance is symmetric positive semi-definite.
    let (good, s0) = clean_box_satellite_map(11);
    assert_eq!(s0.parameters.len(), 4);
    let diagonal = |v: f64| {
        (0..16)
            .map(|i| if i % 5 == 0 { v } else { 0.0 })
            .collect::<Vec<_>>()
    };
    let mut asymmetric = diagonal(1e-6);
    asymmetric[1] = 5e-7;
    let mut indefinite = diagonal(1e-6);
    (indefinite[1], indefinite[4]) = (1e-5, 1e-5);
    let mut nan = s0.parameter_covariance.clone();
    nan[3] = f64::NAN;
    for (cov, named) in [
        (vec![-1.0; 3], "has 3 entries, 4 parameters need 16"),
        (vec![], "has 0 entries"),
        (vec![1e-6; 17], "has 17 entries"),
        (nan, "non-finite parameter covariance"),
        (diagonal(-1e6), "negative variance"),
        (asymmetric, "not symmetric"),
        (indefinite, "not positive semi-definite"),
    ] {
        let mut map = good.clone();
        map.surfaces[0].parameter_covariance = cov.clone();
        let why = skipped_only(&map, s0.id);
        assert!(why.contains(named), "{cov:?}: {why}");
    }
    // Rounding noise is no reason: a rank-3 covariance (a plane's is) whose zero variance came out
    // 1e-16 of the largest one below zero, with an asymmetry at that level, is kept.
    let mut map = good.clone();
    let mut rank3 = diagonal(1e-6);
    rank3[15] = -1e-22;
    rank3[1] = 1e-22;
    map.surfaces[0].parameter_covariance = rank3;
    assert!(
        scene_from_feature_map(&map)
            .unwrap()
            .1
            .skipped_surfaces
            .is_empty()
    );
}

/// The reason of the one surface skipped when `edit` is applied to surface 0 of a good map.
fn reason_when(seed: u64, edit: impl FnOnce(&mut fts_msgs::msg::Surface)) -> String {
    let mut map = box_satellite_map(seed);
    edit(&mut map.surfaces[0]);
    let id = map.surfaces[0].id;
    skipped_only(&map, id)
}

/// `edit` applied to surface 0 of a good map leaves every surface in.
fn kept_when(seed: u64, edit: impl FnOnce(&mut fts_msgs::msg::Surface)) -> bool {
    let mut map = box_satellite_map(seed);
    edit(&mut map.surfaces[0]);
    let (scene, report) = scene_from_feature_map(&map).unwrap();
    report.skipped_surfaces.is_empty() && scene.surfaces.len() == map.surfaces.len()
}

#[test]
fn a_surface_of_no_pixels_or_of_an_impossible_area_is_skipped_and_counted() {
    use model_matching::convert::{MAX_RANGE_M, MAX_SURFACE_AREA_M2};
    // Surface.msg: a surface is a region of pixels (pixel_count) of visible area area_m2 [m²]; the
    // pixels are returns, within the scanner's range, and among the map's valid_pixels.
    assert!(kept_when(12, |_| ()));
    // The audit's case: 1e300 m² on no pixels (either alone is refused).
    let why = reason_when(12, |s| (s.area_m2, s.pixel_count) = (1e300, 0));
    assert!(
        why.contains("area_m2 = 1e300 is more than any surface"),
        "{why}"
    );
    let why = reason_when(12, |s| s.area_m2 = 1e300);
    assert!(why.contains("within the scanner's 10000 m range"), "{why}");
    let why = reason_when(12, |s| s.pixel_count = 0);
    assert!(
        why.contains("pixel_count = 0: a surface of no pixels"),
        "{why}"
    );
    for bad in [f64::INFINITY, f64::NAN, -1.0] {
        let why = reason_when(12, |s| s.area_m2 = bad);
        assert!(why.contains("is not finite and >= 0"), "{bad}: {why}");
    }
    // The bound is the sphere of the scanner's reach (4π R², R = 10 km): up to it an area is kept.
    assert_eq!(MAX_RANGE_M, 1e4);
    assert!((MAX_SURFACE_AREA_M2 - 1.2566e9).abs() < 1e5);
    assert!(kept_when(12, |s| s.area_m2 = MAX_SURFACE_AREA_M2));
    let why = reason_when(12, |s| s.area_m2 = MAX_SURFACE_AREA_M2 * 1.001);
    assert!(why.contains("more than any surface"), "{why}");
    // More pixels than the map has returns: the map's counts do not add up, and it is refused
    // whole (which surface is wrong cannot be told).
    let mut map = box_satellite_map(12);
    map.surfaces[0].pixel_count = map.valid_pixels + 1;
    let e = scene_from_feature_map(&map).unwrap_err();
    assert!(
        matches!(e, model_matching::convert::InputError::ImageSize(_)),
        "{e:?}"
    );
}

#[test]
fn a_fit_rms_that_is_no_length_is_skipped_and_counted() {
    // Surface.msg: fit_rms_m is the RMS of the point-to-surface residual [m]: finite and >= 0.
    for bad in [f64::NAN, -1e-3, f64::INFINITY, f64::NEG_INFINITY] {
        let why = reason_when(13, |s| s.fit_rms_m = bad);
        assert!(
            why.contains("fit_rms_m = ") && why.contains("is not a finite length >= 0"),
            "{bad}: {why}"
        );
    }
    assert!(kept_when(13, |s| s.fit_rms_m = 0.0));
    // The value is passed on as published, not clamped.
    let mut map = box_satellite_map(13);
    map.surfaces[0].fit_rms_m = 0.004;
    let (scene, _) = scene_from_feature_map(&map).unwrap();
    assert_eq!(scene.surfaces[0].fit_rms_m, 0.004);
}

#[test]
fn a_radius_that_disagrees_with_the_centroid_is_skipped_and_counted() {
    use fts_msgs::msg::Surface;
    // Surface.msg: the centroid is that of the visible region, on the cylinder (sphere) of radius r:
    // no farther than r (plus the fit's tolerance) from the axis (centre), and, the visible part facing
    // the scanner, at least r/2 from it. Surfaces as in the normal test: a cylinder and a sphere of
    // radius 1 m through the centroid of a face, whose radial direction there is the face's normal.
    let s0 = box_satellite_map(14).surfaces[0].clone();
    let n = Vector3::new(s0.parameters[0], s0.parameters[1], s0.parameters[2]);
    let c = Vector3::new(s0.centroid.x, s0.centroid.y, s0.centroid.z);
    let across = n.cross(&Vector3::x()).normalize();
    let p = c - n;
    let cylinder = |r: f64| {
        move |s: &mut Surface| {
            s.r#type = Surface::TYPE_CYLINDER;
            s.parameters = vec![across.x, across.y, across.z, p.x, p.y, p.z, r];
            s.parameter_covariance = (0..49)
                .map(|i| if i % 8 == 0 { 1e-6 } else { 0.0 })
                .collect();
        }
    };
    let sphere = |r: f64| {
        move |s: &mut Surface| {
            s.r#type = Surface::TYPE_SPHERE;
            s.parameters = vec![p.x, p.y, p.z, r];
            s.parameter_covariance = (0..16)
                .map(|i| if i % 5 == 0 { 1e-6 } else { 0.0 })
                .collect();
        }
    };
    // Within the fit RMS and 3σ of the parameters, and anywhere up to 2r, the radius is kept.
    for r in [1.0, 1.0 - s0.fit_rms_m, 1.5, 1.9] {
        assert!(kept_when(14, cylinder(r)), "cylinder {r}");
        assert!(kept_when(14, sphere(r)), "sphere {r}");
    }
    // The audit's 1e300 m, and radii the centroid's 1 m cannot be on.
    for (r, named) in [(1e300, "1e300"), (3.0, "3.0000"), (0.5, "0.5000")] {
        let why = reason_when(14, cylinder(r));
        assert!(
            why.contains(&format!(
                "cylinder radius {named} m disagrees with the centroid's distance 1.0000 m from the axis"
            )),
            "{r}: {why}"
        );
        let why = reason_when(14, sphere(r));
        assert!(
            why.contains(&format!(
                "sphere radius {named} m disagrees with the centroid's distance 1.0000 m from the centre"
            )),
            "{r}: {why}"
        );
    }
}

#[test]
fn a_feature_map_whose_image_size_cannot_hold_its_content_is_refused() {
    use model_matching::convert::InputError;
    // FeatureMap.msg: image_width × image_height is the range image the map was segmented from; its
    // surfaces and noise are regions of the image's valid_pixels.
    let good = box_satellite_map(15);
    assert!(good.image_width > 0 && good.image_height > 0);
    assert!(scene_from_feature_map(&good).is_ok());
    for (w, h) in [(0, 0), (0, good.image_height), (good.image_width, 0)] {
        let mut map = good.clone();
        (map.image_width, map.image_height) = (w, h);
        let e = scene_from_feature_map(&map).unwrap_err();
        assert!(matches!(e, InputError::ImageSize(_)), "{e:?}");
        assert!(
            e.to_string().contains(&format!(
                "image_width × image_height = {w}×{h} holds no pixels"
            )),
            "{e}"
        );
    }
    let mut map = good.clone();
    map.valid_pixels = map.image_width * map.image_height + 1;
    let e = scene_from_feature_map(&map).unwrap_err();
    assert!(e.to_string().contains("is more than the"), "{e}");
    // Surfaces and noise regions are disjoint regions of the valid pixels: their pixels cannot
    // outnumber them.
    let held: u32 = good.surfaces.iter().map(|s| s.pixel_count).sum::<u32>() + good.noise_pixels;
    assert!(held <= good.valid_pixels);
    let mut map = good.clone();
    map.noise_pixels += good.valid_pixels - held + 1;
    let e = scene_from_feature_map(&map).unwrap_err();
    assert!(
        e.to_string()
            .contains("the surfaces' pixel_count and noise_pixels add up to"),
        "{e}"
    );
    map.noise_pixels -= 1;
    assert!(scene_from_feature_map(&map).is_ok());
    // A map of nothing (no surfaces, no returns) needs no image.
    let mut empty = fts_msgs::msg::FeatureMap::default();
    assert!(scene_from_feature_map(&empty).is_ok());
    empty.valid_pixels = 1;
    assert!(scene_from_feature_map(&empty).is_err());
}

#[test]
fn a_vertex_whose_covariance_is_no_covariance_is_skipped_and_counted() {
    use fts_msgs::msg::Vertex;
    // Vertex.msg: a position and its row-major 3×3 covariance [m²] (finite, symmetric, positive
    // semi-definite: the check of the surfaces' parameter covariances).
    let mut map = box_satellite_map(16);
    let diagonal = |v: f64| {
        let mut c = [0.0; 9];
        (c[0], c[4], c[8]) = (v, v, v);
        c
    };
    let vertex = |id: u32, position_covariance: [f64; 9]| Vertex {
        id,
        position: map.surfaces[0].centroid,
        position_covariance,
        surface_ids: map.surfaces.iter().take(3).map(|s| s.id).collect(),
        edge_ids: Vec::new(),
    };
    let mut asymmetric = diagonal(1e-4);
    asymmetric[1] = 5e-5;
    let mut indefinite = diagonal(1e-4);
    (indefinite[1], indefinite[3]) = (1e-3, 1e-3);
    let mut nan = diagonal(1e-4);
    nan[5] = f64::NAN;
    let mut rank2 = diagonal(1e-4);
    rank2[8] = -1e-20;
    let mut nowhere = vertex(7, diagonal(1e-4));
    nowhere.position.y = f64::INFINITY;
    let vertices = vec![
        vertex(1, diagonal(1e-4)),
        vertex(2, diagonal(-1.0)),
        vertex(3, nan),
        vertex(4, asymmetric),
        vertex(5, indefinite),
        vertex(6, rank2),
        nowhere,
    ];
    map.vertices = vertices;
    let (scene, report) = scene_from_feature_map(&map).unwrap();
    assert!(report.skipped_surfaces.is_empty());
    assert_eq!(scene.vertices.len(), 2, "{:?}", report.skipped_vertices);
    assert_eq!(scene.vertices[0].covariance[(0, 0)], 1e-4);
    let reasons: Vec<(u32, &str)> = report
        .skipped_vertices
        .iter()
        .map(|(id, why)| (*id, why.as_str()))
        .collect();
    let expected = [
        (
            2,
            "position covariance has a negative variance (-1 at [0][0])",
        ),
        (3, "non-finite position covariance"),
        (4, "position covariance is not symmetric"),
        (5, "position covariance is not positive semi-definite"),
        (7, "non-finite position"),
    ];
    assert_eq!(reasons.len(), expected.len(), "{reasons:?}");
    for ((id, why), (want_id, want)) in reasons.iter().zip(expected) {
        assert_eq!(*id, want_id, "{reasons:?}");
        assert!(why.contains(want), "{id}: {why}");
    }
}

#[test]
fn an_edge_from_a_surface_to_itself_is_skipped_and_counted() {
    let mut map = box_satellite_map(9);
    assert!(!map.edges.is_empty());
    let (scene, report) = scene_from_feature_map(&map).unwrap();
    let edges = scene.edges.len();
    assert_eq!(report.skipped_edges, 0);
    map.edges[0].surface_b = map.edges[0].surface_a;
    let (scene, report) = scene_from_feature_map(&map).unwrap();
    assert_eq!((scene.edges.len(), report.skipped_edges), (edges - 1, 1));
}

#[test]
fn unknown_model_ids_are_rejected() {
    let e = model_matching::prepare_library(&common::library(), &["nope".into()]).unwrap_err();
    assert!(
        e.to_string().contains("nope") && e.to_string().contains("box_satellite"),
        "{e}"
    );
}

#[test]
fn a_vertex_of_fewer_than_three_or_of_unknown_surfaces_is_skipped_and_counted() {
    use fts_msgs::msg::Vertex;
    // Vertex.msg: "a point where three or more surfaces meet"; its surfaces are the map's.
    let mut map = box_satellite_map(17);
    let ids: Vec<u32> = map.surfaces.iter().map(|s| s.id).collect();
    assert!(ids.len() >= 3);
    let unknown = ids.iter().max().copied().unwrap_or(0) + 100;
    let mut c = [0.0; 9];
    (c[0], c[4], c[8]) = (1e-4, 1e-4, 1e-4);
    let vertex = |id: u32, surface_ids: Vec<u32>| Vertex {
        id,
        position: map.surfaces[0].centroid,
        position_covariance: c,
        surface_ids,
        edge_ids: Vec::new(),
    };
    map.vertices = vec![
        vertex(1, ids[..3].to_vec()),
        vertex(2, ids[..2].to_vec()),
        vertex(3, vec![ids[0], ids[1], ids[1]]),
        vertex(4, vec![ids[0], ids[1], unknown]),
    ];
    let (scene, report) = scene_from_feature_map(&map).unwrap();
    assert_eq!(scene.vertices.len(), 1, "{:?}", report.skipped_vertices);
    let reasons: Vec<(u32, String)> = report.skipped_vertices.clone();
    assert_eq!(reasons.len(), 3);
    assert!(
        reasons[0].0 == 2 && reasons[0].1.contains("names 2"),
        "{reasons:?}"
    );
    assert!(
        reasons[1].0 == 3 && reasons[1].1.contains("names 2"),
        "{reasons:?}"
    );
    assert_eq!(
        reasons[2],
        (4, format!("surface {unknown} is not in the map"))
    );
}

#[test]
fn a_surface_of_pixels_without_area_is_skipped_and_counted() {
    // Surface.msg: area_m2 is the surface's area, the sum of its pixels' footprints: a surface of
    // pixels has one.
    let (mut map, s0) = clean_box_satellite_map(18);
    assert!(s0.area_m2 > 0.0 && s0.pixel_count > 0);
    map.surfaces[0].area_m2 = 0.0;
    let (_, report) = scene_from_feature_map(&map).unwrap();
    assert_eq!(
        report.skipped_surfaces,
        vec![(
            s0.id,
            format!(
                "area_m2 = 0 for a surface of {} pixels (each pixel has a footprint)",
                s0.pixel_count
            )
        )]
    );
}
