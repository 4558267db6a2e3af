//! Distances against brute force over every obstacle cube, self-collision and its allowed-collision
//! matrix, and the predictive trajectory check.
#![allow(clippy::unwrap_used)]

use std::path::Path;

use nalgebra::Point3;
use obstacle_avoidance::{
    AllowReason, CheckConfig, Checker, ClearanceStatus, MeshResolver, ObstacleIndex,
    OccupancyConfig, OccupancyMap, RobotModel, Trajectory, TrajectoryPoint,
};
use proptest::prelude::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn telerobot() -> RobotModel {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../urdf/fts_telerobot.urdf");
    RobotModel::load(&p, &MeshResolver::for_urdf_file(&p)).unwrap()
}
fn ur5() -> RobotModel {
    let f = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures");
    let p = f.join("ur5/ur5.urdf");
    RobotModel::load(
        &p,
        &MeshResolver::for_urdf_file(&p).with_package("ur_description", f.join("ur_description")),
    )
    .unwrap()
}
fn checker(m: RobotModel, base: &str) -> Checker {
    Checker::new(m, base, CheckConfig::default()).unwrap()
}
fn random_q(c: &Checker, rng: &mut ChaCha8Rng) -> obstacle_avoidance::JointPositions {
    let m = c.model();
    let mut q = m.default_positions();
    for (k, j) in m.joints().iter().enumerate() {
        q.0[k] = match j.limits {
            Some((lo, hi)) => rng.random_range(lo..=hi),
            None => rng.random_range(-3.0..3.0),
        };
    }
    m.resolve_mimics(&mut q);
    q
}

/// Voxel centres on a 5 cm grid, clustered around the arm workspace.
fn random_voxels(rng: &mut ChaCha8Rng, n: usize, lo: [f32; 3], hi: [f32; 3]) -> Vec<Point3<f32>> {
    let r = 0.05f32;
    (0..n)
        .map(|_| {
            let v: [i32; 3] = std::array::from_fn(|a| {
                let x = rng.random_range(lo[a]..hi[a]);
                (x / r).floor() as i32
            });
            Point3::new(
                (v[0] as f32 + 0.5) * r,
                (v[1] as f32 + 0.5) * r,
                (v[2] as f32 + 0.5) * r,
            )
        })
        .collect()
}

fn check_against_brute_force(c: &Checker, seed: u64, n_vox: usize, lo: [f32; 3], hi: [f32; 3]) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let vox = random_voxels(&mut rng, n_vox, lo, hi);
    let idx = ObstacleIndex::from_centers(0.05, &vox);
    let q = random_q(c, &mut rng);
    let poses = c.link_poses(&q);
    let qr = c.config().query_radius_m as f32;
    for (l, placed) in c.placed_links(&poses) {
        let brute = idx.closest_brute_force(&placed).unwrap();
        let fast = idx.closest(&placed, qr);
        let name = &c.model().links()[l].name;
        if brute <= qr {
            let h = fast.unwrap_or_else(|| panic!("{name}: brute {brute} but fast found nothing"));
            // Same exact kernel (GJK, f32): agreement to 1e-5 m.
            assert!(
                (h.distance - brute.max(0.0)).abs() < 1e-5,
                "{name}: fast {} brute {brute}",
                h.distance
            );
            if h.distance > 1e-3 {
                let gap = (h.point_on_link - h.point_on_obstacle).norm();
                assert!(
                    (gap - h.distance).abs() < 2e-3,
                    "{name}: closest points {gap} apart, distance {}",
                    h.distance
                );
            }
        } else {
            assert!(
                fast.is_none(),
                "{name}: fast {:?} but brute {brute} > {qr}",
                fast
            );
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(24))]
    #[test]
    fn telerobot_distances_match_brute_force(seed in any::<u64>(), n in 1usize..1500) {
        let c = checker(telerobot(), "base_link");
        check_against_brute_force(&c, seed, n, [-0.5, -2.0, -1.5], [2.5, 2.0, 1.5]);
    }

    #[test]
    fn ur5_mesh_distances_match_brute_force(seed in any::<u64>(), n in 1usize..800) {
        let c = checker(ur5(), "base_link");
        check_against_brute_force(&c, seed, n, [-1.0, -1.0, -0.5], [1.0, 1.0, 1.0]);
    }
}

/// A fully occupied brick is indexed as one box; distances still equal the brute force over its
/// 512 cubes (exact closest point: the box face).
#[test]
fn full_bricks_and_map_index() {
    let mut map = OccupancyMap::new(OccupancyConfig::default());
    for x in 0..8 {
        for y in 0..8 {
            for z in 0..8 {
                map.set_occupied([40 + x, -4 + y, -4 + z]); // x 2.0..2.4 m, y/z -0.2..0.2 m
            }
        }
    }
    map.set_occupied([30, 12, 0]);
    let idx = ObstacleIndex::build(&map, None);
    assert_eq!(idx.occupied_count(), 513);
    let c = checker(telerobot(), "base_link");
    let poses = c.link_poses(&c.model().default_positions());
    for (_, placed) in c.placed_links(&poses) {
        let b = idx.closest_brute_force(&placed).unwrap();
        if let Some(h) = idx.closest(&placed, 1.0) {
            assert!((h.distance - b.max(0.0)).abs() < 1e-5);
        } else {
            assert!(b > 1.0);
        }
    }
}

#[test]
fn acm_from_urdf() {
    let c = checker(telerobot(), "base_link");
    let m = c.model();
    let l = |n: &str| m.link_index(n).unwrap();
    let acm = c.acm();
    assert_eq!(
        acm.get(l("left_shoulder_roll_link"), l("left_shoulder_pitch_link")),
        Some(AllowReason::Adjacent)
    );
    assert_eq!(
        acm.get(l("base_link"), l("scanner_link")),
        Some(AllowReason::Rigid)
    );
    assert_eq!(
        acm.get(l("base_link"), l("left_arm_mount")),
        Some(AllowReason::Rigid)
    );
    // Mount (rigid on the body) and first arm link are adjacent.
    assert!(
        acm.get(l("left_arm_mount"), l("left_shoulder_roll_link"))
            .is_some()
    );
    // Arm against arm and arm against body are checked.
    assert_eq!(
        acm.get(l("left_end_effector"), l("right_end_effector")),
        None
    );
    assert_eq!(acm.get(l("left_forearm_roll_link"), l("base_link")), None);
    assert!(c.self_pairs().contains(&(
        l("left_wrist_pitch_link").min(l("right_wrist_pitch_link")),
        l("left_wrist_pitch_link").max(l("right_wrist_pitch_link"))
    )));
    // No checked pair collides at the default pose.
    let idx = ObstacleIndex::empty(0.05);
    let r = c.check(&idx, &m.default_positions(), false);
    assert!(!r.stop, "{:?}", r.worst());
}

/// Folding the left arm across the body brings its hand onto the right arm: self-collision stop.
#[test]
fn self_collision_between_arms() {
    let c = checker(telerobot(), "base_link");
    let m = c.model();
    let mut q = m.default_positions();
    // Left shoulder pitch rotates the arm about the mount's y (base -z after the mount rotation);
    // find the angle that swings the left arm onto the right one by scanning.
    let j = m.joint_index("left_shoulder_roll_joint").unwrap();
    let p = m.joint_index("left_shoulder_pitch_joint").unwrap();
    let idx = ObstacleIndex::empty(0.05);
    let mut found = None;
    for k in 0..=40 {
        for roll in [-std::f64::consts::FRAC_PI_2, std::f64::consts::FRAC_PI_2] {
            q.0[j] = roll;
            q.0[p] = -1.0 + 2.0 * k as f64 / 40.0;
            let r = c.check(&idx, &q, false);
            if let Some(e) = r.self_collisions.iter().find(|e| {
                e.status == ClearanceStatus::Collision
                    && e.link_name.starts_with("left")
                    && e.obstacle.starts_with("right")
            }) {
                found = Some(e.clone());
            }
        }
    }
    let e = found.expect("some swing of the left arm hits the right arm");
    assert!(e.self_collision && e.distance_m == 0.0);
}

fn arm_names(side: &str) -> Vec<String> {
    [
        "shoulder_roll",
        "shoulder_pitch",
        "upper_arm_roll",
        "elbow_pitch",
        "forearm_roll",
        "wrist_pitch",
        "wrist_roll",
    ]
    .iter()
    .map(|j| format!("{side}_{j}_joint"))
    .collect()
}

/// A block of voxels in the left arm's swing: the trajectory check finds the first colliding time
/// and link, consistent with a finely sampled direct search.
#[test]
fn trajectory_first_collision() {
    let c = checker(telerobot(), "base_link");
    let m = c.model();
    let start = m.default_positions();
    let pj = m.joint_index("left_shoulder_pitch_joint").unwrap();
    // Block of 5x5x5 voxels where the left tool frame is at shoulder pitch 0.8 rad.
    let mut q = start.clone();
    q.0[pj] = 0.8;
    let tool = c.link_poses(&q)[m.link_index("left_tool_frame").unwrap()]
        .translation
        .vector;
    let mut vox = Vec::new();
    for dx in -2..=2 {
        for dy in -2..=2 {
            for dz in -2..=2 {
                let v = [
                    (tool.x / 0.05).floor() as i32 + dx,
                    (tool.y / 0.05).floor() as i32 + dy,
                    (tool.z / 0.05).floor() as i32 + dz,
                ];
                vox.push(Point3::new(
                    (v[0] as f32 + 0.5) * 0.05,
                    (v[1] as f32 + 0.5) * 0.05,
                    (v[2] as f32 + 0.5) * 0.05,
                ));
            }
        }
    }
    let idx = ObstacleIndex::from_centers(0.05, &vox);
    assert!(!c.check(&idx, &start, false).stop);
    let names = arm_names("left");
    let mut pos = vec![0.0; 7];
    pos[1] = 1.2;
    let traj = Trajectory {
        joint_names: names.clone(),
        points: vec![TrajectoryPoint {
            positions: pos.clone(),
            time_from_start_s: 4.0,
        }],
    };
    let v = c.check_trajectory(&idx, &traj, &start, false).unwrap();
    assert!(!v.collision_free, "{v:?}");
    assert!(v.first_colliding_link.starts_with("left_"), "{v:?}");
    assert_eq!(v.obstacle, "occupancy");
    // Reference: 4000 uniform samples; the first stop time must agree within the sampling step.
    let mut t_ref = None;
    for i in 0..=4000 {
        let s = i as f64 / 4000.0;
        let mut q = start.clone();
        q.0[pj] = s * pos[1];
        if c.check(&idx, &q, false).stop {
            t_ref = Some(4.0 * s);
            break;
        }
    }
    let t_ref = t_ref.unwrap();
    assert!(
        t_ref < 4.0 * 0.8 / 1.2,
        "stop before the hand reaches the block centre"
    );
    // Each sample moves link points by at most 2.5 cm; with ~2 m reach that is >= 0.0125 rad of
    // the 1.2 rad pitch, i.e. samples are at most ~0.042 s apart here.
    let dt = 4.0 * 0.025 / 1.2 / 1.5;
    assert!(
        v.first_collision_time_s >= t_ref - 1e-3 && v.first_collision_time_s <= t_ref + dt,
        "{} vs {t_ref}",
        v.first_collision_time_s
    );
    // The opposite swing is clear.
    let away = Trajectory {
        joint_names: names,
        points: vec![TrajectoryPoint {
            positions: pos.iter().map(|p| -p).collect(),
            time_from_start_s: 4.0,
        }],
    };
    let v2 = c.check_trajectory(&idx, &away, &start, false).unwrap();
    assert!(v2.collision_free, "{v2:?}");
    assert!(v2.samples_checked > 10);
}

#[test]
fn trajectory_samples_bound_link_motion() {
    let c = checker(telerobot(), "base_link");
    let m = c.model();
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    for _ in 0..50 {
        let qa = random_q(&c, &mut rng);
        let qb = random_q(&c, &mut rng);
        let bound = c.motion_bound(&qa, &qb);
        // Actual displacement of shape sample points along the straight joint-space path, per
        // 1/200 step, never exceeds the bound / 200.
        let n = 200;
        let mut prev = c.link_poses(&qa);
        for i in 1..=n {
            let s = i as f64 / n as f64;
            let q = obstacle_avoidance::JointPositions(
                qa.0.iter()
                    .zip(&qb.0)
                    .map(|(a, b)| a + s * (b - a))
                    .collect(),
            );
            let cur = c.link_poses(&q);
            for (l, link) in m.links().iter().enumerate() {
                let Some(bs) = link.bounding_sphere else {
                    continue;
                };
                let c0 = bs.center.cast::<f64>();
                for d in [
                    nalgebra::Vector3::x(),
                    nalgebra::Vector3::y(),
                    nalgebra::Vector3::z(),
                    -nalgebra::Vector3::x(),
                ] {
                    let p = c0 + d * f64::from(bs.radius);
                    let moved = (cur[l] * p - prev[l] * p).norm();
                    assert!(
                        moved <= bound / n as f64 + 1e-9,
                        "link {} moved {moved} > {}",
                        link.name,
                        bound / n as f64
                    );
                }
            }
            prev = cur;
        }
    }
}

#[test]
fn trajectory_rejections() {
    let c = checker(telerobot(), "base_link");
    let idx = ObstacleIndex::empty(0.05);
    let q = c.model().default_positions();
    let pt = |p: Vec<f64>, t: f64| TrajectoryPoint {
        positions: p,
        time_from_start_s: t,
    };
    let cases = vec![
        Trajectory {
            joint_names: vec!["nope".into()],
            points: vec![pt(vec![0.0], 1.0)],
        },
        Trajectory {
            joint_names: vec!["left_finger_b_joint".into()],
            points: vec![pt(vec![0.0], 1.0)],
        },
        Trajectory {
            joint_names: vec!["left_elbow_pitch_joint".into()],
            points: vec![pt(vec![0.0, 1.0], 1.0)],
        },
        Trajectory {
            joint_names: vec!["left_elbow_pitch_joint".into()],
            points: vec![pt(vec![f64::NAN], 1.0)],
        },
        Trajectory {
            joint_names: vec!["left_elbow_pitch_joint".into()],
            points: vec![pt(vec![0.1], 2.0), pt(vec![0.2], 1.0)],
        },
        Trajectory {
            joint_names: vec!["left_elbow_pitch_joint".into()],
            points: vec![],
        },
        // 2.6 rad of a 1 m-reach joint needs > 20,000 samples of 2.5 cm? No: ~100; use a huge spin instead.
        Trajectory {
            joint_names: vec![
                "left_wrist_roll_joint".into(),
                "left_shoulder_roll_joint".into(),
            ],
            points: vec![pt(vec![1e4, 2.9], 1.0)],
        },
    ];
    for t in cases {
        let e = c.check_trajectory(&idx, &t, &q, false);
        assert!(e.is_err(), "{t:?} accepted: {e:?}");
    }
}
