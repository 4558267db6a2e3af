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
    let good = box_satellite_map(10);
    let (_, report) = scene_from_feature_map(&good).unwrap();
    assert!(
        report.skipped_surfaces.is_empty(),
        "{:?}",
        report.skipped_surfaces
    );
    let s0 = good.surfaces[0].clone();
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
    let good = box_satellite_map(11);
    let (_, report) = scene_from_feature_map(&good).unwrap();
    assert!(
        report.skipped_surfaces.is_empty(),
        "{:?}",
        report.skipped_surfaces
    );
    let s0 = good.surfaces[0].clone();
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
