//! Scenario (issue 7): a free-flying object drifts towards the left arm. Range images are built from
//! the ScanInfo angular model at 10 Hz; the node state integrates them at the current joint state and
//! reports. The object must be reported approaching (warning, distance falling at the drift speed)
//! and stop must be raised while the true gap is still positive.
#![allow(clippy::unwrap_used)]

mod common;

use nalgebra::{Isometry3, Point3};
use obstacle_avoidance::{ClearanceStatus, ObstacleAvoidance, Params};
use parry3d::shape::Ball;

#[test]
fn drifting_object_warns_then_stops_before_contact() {
    let model = common::telerobot();
    let mut node = ObstacleAvoidance::new(model.clone(), Params::default()).unwrap();
    // Arm slightly bent (joint state from the robot), so the scanner sees its forearm.
    let names: Vec<String> = ["left_shoulder_pitch_joint", "left_elbow_pitch_joint"]
        .iter()
        .map(|s| s.to_string())
        .collect();
    node.update_joint_state(&names, &[-0.2, 0.4]).unwrap();
    let poses = node.link_poses();
    let opt = node.base_from_scanner();
    let robot = common::robot_shapes(&model, &poses);

    // Object: ball r = 0.20 m, starting 0.9 m to the left of the forearm, drifting at 0.25 m/s in -y.
    let fore = model.link_index("left_forearm_roll_link").unwrap();
    let target = poses[fore] * Point3::new(0.0, 0.0, 0.2);
    let radius = 0.20;
    let speed = 0.25;
    let start = target + nalgebra::Vector3::new(0.0, 0.9 + radius, 0.25);
    let true_gap = |c: &Point3<f64>| {
        let ball = Ball::new(radius as f32);
        let iso = Isometry3::translation(c.x as f32, c.y as f32, c.z as f32);
        robot
            .iter()
            .map(|(i, s)| parry3d::query::distance(&iso, &ball, i, s.as_ref()).unwrap())
            .fold(f32::INFINITY, f32::min) as f64
    };

    let mut history = Vec::new();
    let mut first_warning = None;
    let mut first_stop = None;
    for k in 0..60 {
        let t = 100.0 + 0.1 * k as f64;
        let c = start - nalgebra::Vector3::new(0.0, speed * 0.1 * k as f64, 0.0);
        let scene = common::Scene {
            spheres: vec![(c, radius)],
            robot: robot.clone(),
        };
        let scan = common::scan(&scene, &opt, 160, 120, 0.9, 0.6, &|_| 0.0, 0.005, t);
        let st = node.insert_scan(&scan.view()).unwrap();
        assert!(st.self_filtered > 0, "the arm is in view and filtered");
        let r = node.report();
        let left = r
            .links
            .iter()
            .filter(|l| l.link_name.starts_with("left_"))
            .min_by(|a, b| a.distance_m.total_cmp(&b.distance_m))
            .unwrap()
            .clone();
        let gap = true_gap(&c);
        history.push((t, left.distance_m, gap));
        if first_warning.is_none() && left.status >= ClearanceStatus::Warning {
            first_warning = Some((k, gap));
        }
        if r.stop {
            first_stop = Some((k, gap, left.clone()));
            break;
        }
        // The reported distance tracks the true gap within voxel quantisation: a surface point can
        // sit anywhere in its 5 cm voxel, so the cube is up to one voxel diagonal (8.7 cm) closer;
        // it can be farther only where the closest surface part is not seen (5 cm allowed).
        if left.distance_m.is_finite() {
            assert!(
                left.distance_m <= gap + 0.05,
                "scan {k}: reported {} true {gap}",
                left.distance_m
            );
            assert!(
                left.distance_m >= gap - 0.087,
                "scan {k}: reported {} true {gap}",
                left.distance_m
            );
        }
    }
    let (kw, gw) = first_warning.expect("warning raised");
    let (ks, gs, worst) = first_stop.expect("stop raised");
    assert!(kw < ks, "warning (scan {kw}) before stop (scan {ks})");
    assert!(gw > 0.2, "warning at a true gap of {gw} m");
    assert!(gs > 0.0, "stop raised before contact (true gap {gs} m)");
    assert!(
        gs < 0.10 + 0.05 + 0.025,
        "stop not far earlier than the margin: {gs}"
    );
    assert!(
        worst.point_on_obstacle.y > worst.point_on_link.y,
        "obstacle is on the +y side"
    );
    // Approaching: the finite reported distances fall at the drift speed (least-squares slope).
    let pts: Vec<(f64, f64)> = history
        .iter()
        .filter(|h| h.1.is_finite())
        .map(|h| (h.0, h.1))
        .collect();
    assert!(pts.len() >= 5, "{history:?}");
    let n = pts.len() as f64;
    let (mt, md) = (
        pts.iter().map(|p| p.0).sum::<f64>() / n,
        pts.iter().map(|p| p.1).sum::<f64>() / n,
    );
    let slope = pts.iter().map(|p| (p.0 - mt) * (p.1 - md)).sum::<f64>()
        / pts.iter().map(|p| (p.0 - mt).powi(2)).sum::<f64>();
    eprintln!(
        "warning at scan {kw} (true gap {gw:.3} m), stop at scan {ks} (true gap {gs:.3} m, reported {:.3} m), closing {slope:.3} m/s",
        worst.distance_m
    );
    assert!(
        (slope + speed).abs() < 0.3 * speed,
        "closing speed {slope} m/s, drift {speed} m/s"
    );
    // Stop is latched by the node binary; the library keeps reporting stop at the next check.
    assert!(node.report().stop);
}
