//! Occupancy: ray clearing against a brute-force segment walk, update rules, decay, memory bound,
//! range-image geometry with per-row attitude correction, sigma handling and the self filter.
#![allow(clippy::unwrap_used)]

mod common;

use std::collections::HashSet;

use nalgebra::{Isometry3, Point3, Vector3};
use obstacle_avoidance::{CellState, OccupancyConfig, OccupancyMap, Params, SelfFilter};
use proptest::prelude::*;

fn cfg() -> OccupancyConfig {
    OccupancyConfig::default()
}

#[test]
fn single_ray_free_then_occupied_then_unknown() {
    let mut m = OccupancyMap::new(cfg());
    let o = Point3::new(0.025, 0.025, 0.025);
    let st = m.insert_points(&o, &[Point3::new(2.025, 0.025, 0.025)], 10.0);
    assert_eq!(st.hits, 1);
    for x in 0..40 {
        assert_eq!(m.state([x, 0, 0]), CellState::Free, "cell {x}");
    }
    assert_eq!(m.state([40, 0, 0]), CellState::Occupied);
    assert_eq!(m.state([41, 0, 0]), CellState::Unknown);
    assert_eq!(m.state([20, 1, 0]), CellState::Unknown);
    assert_eq!(st.free_updates, 40);
    assert_eq!(m.occupied_voxels(), vec![[40, 0, 0]]);
}

proptest! {
    /// The DDA visits exactly the voxels a dense walk along the segment passes through.
    #[test]
    fn dda_matches_dense_walk(ox in -1.0f32..1.0, oy in -1.0f32..1.0, oz in -1.0f32..1.0,
                              px in -3.0f32..3.0, py in -3.0f32..3.0, pz in -3.0f32..3.0) {
        // Irrational offsets keep the segment off voxel boundary planes (exact ties are a measure-zero
        // case in which either neighbour is a correct answer).
        let o = Point3::new(ox + 0.001_234_5, oy + 0.002_345_6, oz + 0.003_456_7);
        let p = Point3::new(px + 0.004_321_1, py + 0.003_210_9, pz + 0.002_109_8);
        let r = (p - o).norm();
        // Within max_integration_range_m (6 m): a hit plus clearing to half a voxel before it.
        prop_assume!(r > 0.2 && r < 5.9);
        let mut m = OccupancyMap::new(cfg());
        m.insert_points(&o, &[p], 10.0);
        let res = 0.05f32;
        let clear = r - res / 2.0;
        let d = (p - o) / r;
        let mut walked = HashSet::new();
        // Walk to 1 mm short of the end: the traversal's f32 parameter accumulates ~1e-3 voxel of
        // rounding over 100+ steps, so a cell entered within that of the end is a tie.
        let n = ((clear - 0.001) / 0.0005) as usize;
        for k in 0..n {
            let q = o + d * (k as f32 * 0.0005);
            let f = q.coords / res;
            // skip samples within 1e-3 voxel of a boundary (ties)
            if f.iter().any(|c| (c - c.round()).abs() < 1e-3) { continue; }
            walked.insert([f.x.floor() as i32, f.y.floor() as i32, f.z.floor() as i32]);
        }
        let hit = m.voxel_of(&p);
        walked.remove(&hit);
        let mut free = HashSet::new();
        for v in &walked {
            prop_assert!(m.state(*v) != CellState::Unknown, "walked cell {:?} not updated", v);
        }
        // Count free cells in a box around the segment: no cell off the segment was touched.
        let lo = o.coords.inf(&p.coords) / res;
        let hi = o.coords.sup(&p.coords) / res;
        for x in (lo.x.floor() as i32 - 1)..=(hi.x.floor() as i32 + 1) {
            for y in (lo.y.floor() as i32 - 1)..=(hi.y.floor() as i32 + 1) {
                for z in (lo.z.floor() as i32 - 1)..=(hi.z.floor() as i32 + 1) {
                    if m.state([x, y, z]) == CellState::Free { free.insert([x, y, z]); }
                }
            }
        }
        // Cells the 0.5 mm walk missed must still touch the segment (clipped corners): f64 slab
        // test against the cube inflated by 20 µm (the f32 precision of the traversal over 4 m).
        let (o64, d64) = (o.cast::<f64>(), d.cast::<f64>());
        for v in free.difference(&walked) {
            let (mut t0, mut t1) = (0.0f64, f64::from(clear));
            for a in 0..3 {
                let lo = f64::from(v[a]) * 0.05 - 2e-5;
                let hi = f64::from(v[a] + 1) * 0.05 + 2e-5;
                if d64[a].abs() < 1e-12 {
                    if o64[a] < lo || o64[a] > hi { t0 = 1.0; t1 = 0.0; }
                } else {
                    let (ta, tb) = ((lo - o64[a]) / d64[a], (hi - o64[a]) / d64[a]);
                    t0 = t0.max(ta.min(tb));
                    t1 = t1.min(ta.max(tb));
                }
            }
            prop_assert!(t0 <= t1, "free cell {:?} does not touch the segment", v);
        }
    }
}

#[test]
fn occupied_wins_within_a_scan_and_updates_once() {
    let mut m = OccupancyMap::new(cfg());
    let o = Point3::new(0.025, 0.025, 0.025);
    // Ray A ends in cell 20; ray B passes through cell 20 to cell 40; many duplicates of A.
    let mut pts = vec![Point3::new(1.025, 0.025, 0.025); 10];
    pts.push(Point3::new(2.025, 0.025, 0.025));
    let st = m.insert_points(&o, &pts, 10.0);
    assert_eq!(m.state([20, 0, 0]), CellState::Occupied);
    assert_eq!(m.state([30, 0, 0]), CellState::Free);
    assert_eq!(st.occupied_updates, 2, "one update per cell per scan");
    // A second scan seeing through cell 20 lowers it: hit 0.85 + miss -0.405 > 0: still occupied.
    m.insert_points(&o, &[Point3::new(2.025, 0.025, 0.025)], 10.1);
    assert_eq!(m.state([20, 0, 0]), CellState::Occupied);
    // Three more misses: free.
    for k in 0..3 {
        m.insert_points(
            &o,
            &[Point3::new(2.025, 0.025, 0.025)],
            10.2 + 0.1 * k as f64,
        );
    }
    assert_eq!(m.state([20, 0, 0]), CellState::Free);
}

#[test]
fn decay_to_unknown_and_forgetting() {
    let mut c = cfg();
    c.decay_time_constant_s = 2.0;
    let mut m = OccupancyMap::new(c);
    let o = Point3::new(0.025, 0.025, 0.025);
    m.insert_points(&o, &[Point3::new(1.025, 0.025, 0.025)], 0.0);
    assert_eq!(m.state([20, 0, 0]), CellState::Occupied);
    assert!(m.brick_count() >= 3);
    // Observe an unrelated far-away cell much later: the first ray's cells are unknown again and
    // their bricks are forgotten (log-odds 0.85 * exp(-t/2) < 0.05 after t = 5.7 s).
    let st = m.insert_points(
        &Point3::new(100.0, 100.0, 100.0),
        &[Point3::new(100.5, 100.0, 100.0)],
        30.0,
    );
    assert_eq!(m.state([20, 0, 0]), CellState::Unknown);
    assert_eq!(m.state([5, 0, 0]), CellState::Unknown);
    assert!(st.bricks_forgotten >= 3, "{st:?}");
    assert!(m.occupied_voxels().len() == 1);
}

#[test]
fn memory_is_bounded() {
    let mut c = cfg();
    c.max_bricks = 64;
    let mut m = OccupancyMap::new(c);
    let o = Point3::new(0.0, 0.0, 0.0);
    let pts: Vec<Point3<f32>> = (0..2000)
        .map(|k| {
            let a = k as f32 * 0.7;
            let b = k as f32 * 0.3;
            Point3::new(
                5.0 * a.cos() * b.cos(),
                5.0 * a.sin() * b.cos(),
                5.0 * b.sin(),
            )
        })
        .collect();
    let mut dropped = 0;
    let mut evicted = 0;
    for s in 0..5 {
        let st = m.insert_points(&o, &pts, 1.0 + s as f64);
        dropped += st.capacity_dropped;
        evicted += st.bricks_evicted;
        assert!(m.brick_count() <= 64);
    }
    assert!(
        dropped > 0 && evicted > 0,
        "capacity losses are counted: {dropped} {evicted}"
    );
}

#[test]
fn sigma_weighting_and_rejection() {
    let model = common::telerobot();
    let poses = model.forward_kinematics(&model.default_positions());
    let opt = poses[model.link_index("scanner_optical_frame").unwrap()];
    let scene = common::Scene {
        spheres: vec![(Point3::new(3.0, 0.0, 0.45), 0.5)],
        robot: vec![],
    };
    let mut s = common::scan(&scene, &opt, 8, 8, 0.05, 0.05, &|_| 0.0, 0.05, 1.0);
    s.sigma[0] = 0.5; // above max_range_sigma_m = 0.1
    s.sigma[1] = f32::NAN;
    let mut m = OccupancyMap::new(cfg());
    let st = m.insert_scan(&s.view(), &opt, &SelfFilter::none()).unwrap();
    assert_eq!(st.too_noisy, 2);
    assert_eq!(st.hits, 62);
    // sigma 5 cm > voxel / sqrt(2 pi): one hit adds 0.85 * 0.02 / 0.05 = 0.34 > 0: occupied.
    assert!(!m.occupied_voxels().is_empty());
    // Clearing stops 2 sigma + half a voxel before the surface: cells 10 cm in front stay unknown
    // (never cleared) while 30 cm in front they are free.
    let front = |d: f32| m.state_at(&Point3::new(2.5 - d, 0.0, 0.45));
    assert_eq!(front(0.3), CellState::Free);
    assert_eq!(front(0.06), CellState::Unknown);
}

#[test]
fn scan_geometry_with_row_attitude_correction() {
    let model = common::telerobot();
    let poses = model.forward_kinematics(&model.default_positions());
    let opt = poses[model.link_index("scanner_optical_frame").unwrap()];
    let c = Point3::new(2.5, 0.6, 0.2);
    let r = 0.4;
    let scene = common::Scene {
        spheres: vec![(c, r)],
        robot: vec![],
    };
    // Platform yaws 0.2 rad over the 64 rows (attitude rate during the scan).
    let yaw = |i: usize| (i as f64 - 32.0) / 64.0 * 0.2;
    let s = common::scan(&scene, &opt, 96, 64, 0.6, 0.4, &yaw, 0.0, 5.0);
    let mut m = OccupancyMap::new(cfg());
    let st = m.insert_scan(&s.view(), &opt, &SelfFilter::none()).unwrap();
    assert!(st.hits > 200, "{st:?}");
    let hd = 0.05 * 3f32.sqrt() / 2.0;
    let occ = m.occupied_voxels();
    assert!(occ.len() > 100);
    for v in &occ {
        let p = m.voxel_center(*v).cast::<f64>();
        let dist = ((p - c).norm() - r).abs();
        assert!(
            dist <= f64::from(hd) + 1e-6,
            "voxel {v:?} is {dist} m off the sphere surface"
        );
    }
    // The sphere's centre was never observed free.
    assert_ne!(m.state_at(&c.cast()), CellState::Free);
    // Control: dropping the row correction misplaces the surface.
    let mut bad = s.view();
    let ident = vec![nalgebra::UnitQuaternion::identity(); 64];
    bad.row_reference_from_scanner = &ident;
    let mut m2 = OccupancyMap::new(cfg());
    m2.insert_scan(&bad, &opt, &SelfFilter::none()).unwrap();
    let off = m2
        .occupied_voxels()
        .iter()
        .filter(|v| {
            ((m2.voxel_center(**v).cast::<f64>() - c).norm() - r).abs() > f64::from(hd) + 1e-6
        })
        .count();
    assert!(off > 50, "without correction {off} voxels off the surface");
}

#[test]
fn self_filter_removes_the_robot() {
    let model = common::telerobot();
    let mut q = model.default_positions();
    // Raise the left arm into the scanner's view (shoulder pitch), bend the elbow.
    let pitch = model.joint_index("left_shoulder_pitch_joint").unwrap();
    q.0[pitch] = -0.5;
    q.0[model.joint_index("left_elbow_pitch_joint").unwrap()] = 0.3;
    let poses = model.forward_kinematics(&q);
    let opt = poses[model.link_index("scanner_optical_frame").unwrap()];
    let robot = common::robot_shapes(&model, &poses);
    let scene = common::Scene {
        spheres: vec![(Point3::new(3.0, -0.8, 0.3), 0.4)],
        robot: robot.clone(),
    };
    let s = common::scan(&scene, &opt, 120, 90, 0.9, 0.7, &|_| 0.0, 0.005, 1.0);
    let filter = SelfFilter::new(&model, &poses, Params::default().self_filter_padding_m);
    let mut m = OccupancyMap::new(cfg());
    let st = m.insert_scan(&s.view(), &opt, &filter).unwrap();
    assert!(st.self_filtered > 100, "{st:?}");
    assert!(st.hits > 100, "{st:?}");
    for v in m.occupied_voxels() {
        let p = m.voxel_center(v);
        for (iso, sh) in &robot {
            let d = parry3d::query::PointQuery::distance_to_point(sh.as_ref(), iso, &p, true);
            assert!(d > 0.03, "occupied voxel {v:?} {d} m from the robot");
        }
    }
    // Without the filter the arm shows up as obstacle.
    let mut m2 = OccupancyMap::new(cfg());
    m2.insert_scan(&s.view(), &opt, &SelfFilter::none())
        .unwrap();
    assert!(m2.occupied_voxels().len() > m.occupied_voxels().len() + 50);
    let _ = Vector3::<f32>::zeros();
}

#[test]
fn invalid_scans_are_rejected() {
    let model = common::telerobot();
    let poses = model.forward_kinematics(&model.default_positions());
    let opt = poses[model.link_index("scanner_optical_frame").unwrap()];
    let scene = common::Scene {
        spheres: vec![],
        robot: vec![],
    };
    let s = common::scan(&scene, &opt, 8, 8, 0.1, 0.1, &|_| 0.0, 0.0, 1.0);
    let mut m = OccupancyMap::new(cfg());
    let mut v = s.view();
    v.width = 9;
    assert!(m.insert_scan(&v, &opt, &SelfFilter::none()).is_err());
    let mut v = s.view();
    v.row_elevation_rad = &s.el[..7];
    assert!(m.insert_scan(&v, &opt, &SelfFilter::none()).is_err());
    let mut v = s.view();
    let nan = [f64::NAN; 8];
    v.column_azimuth_rad = &nan;
    let e = m.insert_scan(&v, &opt, &SelfFilter::none()).unwrap_err();
    assert!(e.to_string().contains("non-finite"), "{e}");
    // An empty scene: all pixels are "no return" and nothing is cleared.
    let st = m.insert_scan(&s.view(), &opt, &SelfFilter::none()).unwrap();
    assert_eq!(st.no_return, 64);
    assert_eq!(m.brick_count(), 0);
}

/// The law both clearing approximations obey: hits are identical, and every cell within 3.6 m of
/// the scanner (per axis) that `approx` marks free `exact` marks free too. Returns how many of
/// `exact`'s free cells there `approx` left uncleared.
fn free_cells_missed_by_subset(
    exact: &OccupancyMap,
    approx: &OccupancyMap,
    scanner: &Isometry3<f64>,
    name: &str,
) -> u64 {
    assert_eq!(approx.occupied_voxels(), exact.occupied_voxels(), "{name}");
    let o = Point3::from(scanner.translation.vector.cast::<f32>());
    let lo = exact.voxel_of(&(o - Vector3::repeat(3.6)));
    let hi = exact.voxel_of(&(o + Vector3::repeat(3.6)));
    let mut missed = 0u64;
    for x in lo[0]..=hi[0] {
        for y in lo[1]..=hi[1] {
            for z in lo[2]..=hi[2] {
                let v = [x, y, z];
                let (e, a) = (exact.state(v), approx.state(v));
                if a == CellState::Free {
                    assert_eq!(
                        e,
                        CellState::Free,
                        "{name}: cell {v:?} cleared only by the approximation"
                    );
                } else if e == CellState::Free {
                    missed += 1;
                }
            }
        }
    }
    missed
}

/// `discretize` (one clearing ray per end voxel, OctoMap's option) only drops rays: every cell it
/// clears the exact insertion clears too, hits are identical, and the cells it leaves uncleared
/// (those only a merged ray crossed: at the lateral edge of a bundle of returns, e.g. along a
/// silhouette, and near the surface where the merged rays diverge by up to a voxel) are a small,
/// measured fraction: 56 of 4155 (1.3 %) here, bound 2 %.
#[test]
fn discretize_is_a_bounded_subset_of_exact_clearing() {
    let model = common::telerobot();
    let poses = model.forward_kinematics(&model.default_positions());
    let opt = poses[model.link_index("scanner_optical_frame").unwrap()];
    let scene = common::Scene {
        spheres: vec![(Point3::new(2.8, 0.2, 0.4), 0.6)],
        robot: vec![],
    };
    // 0.29 deg pixels: ~1.1 cm at 2.2 m, about 20 returns per 5 cm end voxel.
    let s = common::scan(&scene, &opt, 160, 120, 0.4, 0.3, &|_| 0.0, 0.01, 1.0);
    let insert = |discretize| {
        let mut m = OccupancyMap::new(OccupancyConfig {
            discretize,
            bracketed_start_voxels: 0.0,
            ..cfg()
        });
        let st = m.insert_scan(&s.view(), &opt, &SelfFilter::none()).unwrap();
        (m, st)
    };
    let (exact, se) = insert(false);
    let (approx, sa) = insert(true);
    assert_eq!(se.rays_merged, 0);
    assert!(sa.rays_merged > 5_000, "{sa:?}");
    assert!(sa.cells_walked * 5 < se.cells_walked, "{sa:?} vs {se:?}");
    let missed = free_cells_missed_by_subset(&exact, &approx, &opt, "discretize");
    assert_eq!(sa.free_updates + missed, se.free_updates);
    assert!(
        missed * 50 < se.free_updates,
        "missed {missed} of {} free cells",
        se.free_updates
    );
}

/// `bracketed_start_voxels` (a finer ray starts where the coarser rays bracketing it in the image
/// are that far apart) only shortens rays: every cell it clears the exact insertion clears too,
/// hits are identical, and the cells it leaves uncleared (corners that only the finer ray clips
/// between its neighbours) are a tiny, measured fraction. Three scans: spheres at 1.5-3.6 m with
/// empty sky (no-return neighbours), independent random ranges 0.5-3.5 m (neighbours of every
/// length), and the same with 20 % of the pixels without a return. Measured at 1 voxel (default
/// and maximum): 0 of 4286, 10 of 93354 (0.011 %) and 5 of 88161 (0.006 %) missed; at 0.5 voxels
/// 0, 0 and 1; bound 0.5 %. (At 2 voxels the spheres lose 1.9 %: brackets of the coarse passes
/// are then far enough apart to leave whole cells between them, hence the maximum.)
#[test]
fn bracketed_start_is_a_bounded_subset_of_exact_clearing() {
    use rand::{Rng, SeedableRng};
    let model = common::telerobot();
    let poses = model.forward_kinematics(&model.default_positions());
    let opt = poses[model.link_index("scanner_optical_frame").unwrap()];
    let scene = common::Scene {
        spheres: vec![
            (Point3::new(2.4, 0.2, 0.4), 0.6),
            (Point3::new(1.6, -0.5, 0.3), 0.3),
            (Point3::new(3.2, -0.8, -0.4), 0.8),
        ],
        robot: vec![],
    };
    let spheres = common::scan(
        &scene,
        &opt,
        160,
        120,
        0.5,
        0.4,
        &|i| i as f64 * 1e-4,
        0.01,
        1.0,
    );
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
    let mut random = common::scan(&scene, &opt, 128, 128, 0.6, 0.6, &|_| 0.0, 0.01, 1.0);
    for r in &mut random.range {
        *r = rng.random_range(0.5..3.5);
    }
    let mut holes = common::scan(&scene, &opt, 128, 128, 0.6, 0.6, &|_| 0.0, 0.01, 1.0);
    for r in &mut holes.range {
        *r = if rng.random_bool(0.2) {
            f32::NAN
        } else {
            rng.random_range(0.5..3.5)
        };
    }
    for (name, s) in [
        ("spheres", &spheres),
        ("random", &random),
        ("holes", &holes),
    ] {
        for voxels in [0.5, 1.0] {
            let insert = |bracketed_start_voxels| {
                let mut m = OccupancyMap::new(OccupancyConfig {
                    discretize: false,
                    bracketed_start_voxels,
                    ..cfg()
                });
                let st = m.insert_scan(&s.view(), &opt, &SelfFilter::none()).unwrap();
                (m, st)
            };
            let (exact, se) = insert(0.0);
            let (approx, sa) = insert(voxels);
            assert_eq!(se.rays_bracketed, 0);
            assert!(sa.rays_bracketed * 2 > sa.hits, "{name}: {sa:?}");
            assert!(
                sa.cells_walked * 10 < se.cells_walked * 8,
                "{name}: {sa:?} vs {se:?}"
            );
            let missed = free_cells_missed_by_subset(&exact, &approx, &opt, name);
            assert_eq!(sa.free_updates + missed, se.free_updates, "{name}");
            println!(
                "{name} at {voxels} voxels: missed {missed} of {} free cells ({:.3} %), \
                 walked {} of {} cells",
                se.free_updates,
                100.0 * missed as f64 / se.free_updates as f64,
                sa.cells_walked,
                se.cells_walked
            );
            assert!(
                missed * 200 < se.free_updates,
                "{name}: missed {missed} of {} free cells",
                se.free_updates
            );
        }
    }
}
