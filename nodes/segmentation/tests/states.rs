//! Phase 1 on synthetic range images with known planes, steps and creases: the states are
//! exactly as constructed away from the discontinuities (farther than the window radius).
#![allow(clippy::unwrap_used, missing_docs)]

use nalgebra::Vector3;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use segmentation::synthetic::{Camera, Primitive, Scene, render};
use segmentation::{
    STATE_FLAT, STATE_INVALID, STATE_ROOF, STATE_STEP, SegmentationParams, segment,
};

fn cam() -> Camera {
    Camera {
        width: 96,
        height: 64,
        fov_az_rad: 0.6,
        fov_el_rad: 0.4,
        ..Camera::default()
    }
}

fn quad(corner: [f64; 3], u: [f64; 3], v: [f64; 3], id: u16) -> Primitive {
    Primitive::Quad {
        corner: Vector3::from(corner),
        u: Vector3::from(u),
        v: Vector3::from(v),
        id,
    }
}

/// Column distance of column j from the boundary between columns w/2-1 and w/2.
fn col_dist(j: usize, w: usize) -> usize {
    if j < w / 2 { w / 2 - 1 - j } else { j - w / 2 }
}

#[test]
fn tilted_plane_is_flat_everywhere() {
    // A plane tilted 40 deg about the vertical axis, 5 m away, covering the whole view.
    let (s, c) = 40f64.to_radians().sin_cos();
    let scene = Scene {
        primitives: vec![quad(
            [-20.0 * c, -10.0, 5.0 - 20.0 * s],
            [40.0 * c, 0.0, 40.0 * s],
            [0.0, 20.0, 0.0],
            1,
        )],
    };
    for seed in 0..3 {
        let r = render(&scene, &cam(), &mut ChaCha8Rng::seed_from_u64(seed));
        let seg = segment(&r.frame, &SegmentationParams::default()).unwrap();
        assert!(
            seg.states.iter().all(|&s| s == STATE_FLAT),
            "seed {seed}: non-flat pixels on a plane"
        );
        assert_eq!(seg.surfaces.len(), 1);
        assert_eq!(seg.surfaces[0].pixel_count as usize, 96 * 64);
    }
}

#[test]
fn convex_crease_is_roof_on_the_crease_and_flat_away_from_it() {
    // A wedge whose edge is the vertical line x = 0, z = 4: faces at +-45 deg (90 deg crease).
    let scene = Scene {
        primitives: vec![
            quad([0.0, -10.0, 4.0], [-8.0, 0.0, 8.0], [0.0, 20.0, 0.0], 1),
            quad([0.0, -10.0, 4.0], [8.0, 0.0, 8.0], [0.0, 20.0, 0.0], 2),
        ],
    };
    let p = SegmentationParams::default();
    let hr = p.window_radius_px as usize;
    let r = render(&scene, &cam(), &mut ChaCha8Rng::seed_from_u64(3));
    let seg = segment(&r.frame, &p).unwrap();
    let w = 96;
    for (k, &s) in seg.states.iter().enumerate() {
        let d = col_dist(k % w, w);
        if d == 0 {
            assert_eq!(s, STATE_ROOF, "pixel {k} on the crease");
        } else if d > hr {
            assert_eq!(s, STATE_FLAT, "pixel {k}, {d} px from the crease");
        } else {
            assert_ne!(s, STATE_STEP, "pixel {k} near a crease is not a step");
        }
    }
    assert_eq!(seg.surfaces.len(), 2);
    assert_eq!(seg.edges.len(), 1);
    let e = &seg.edges[0];
    assert_eq!(e.kind, segmentation::EdgeKind::ConvexRoof);
    assert!(
        (e.dihedral_angle_rad - std::f64::consts::FRAC_PI_2).abs() < 0.01,
        "dihedral {}",
        e.dihedral_angle_rad
    );
    // The edge line is the crease x = 0, z = 4, vertical.
    assert!(e.direction.x.abs() < 0.01 && e.direction.z.abs() < 0.01);
    for q in [e.start, e.end] {
        assert!(
            q.x.abs() < 0.01 && (q.z - 4.0).abs() < 0.01,
            "edge point {q:?}"
        );
    }
    // Visible extent: the view spans y = +-4 tan(0.2) at the crease.
    let len = (e.end - e.start).norm();
    let expected = 2.0 * 4.0 * 0.2f64.tan();
    assert!(
        (len - expected).abs() < 0.1 * expected,
        "edge length {len}, expected ~{expected}"
    );
}

#[test]
fn concave_crease_is_a_concave_roof() {
    let scene = Scene {
        primitives: vec![
            quad([0.0, -10.0, 4.0], [-8.0, 0.0, -6.0], [0.0, 20.0, 0.0], 1),
            quad([0.0, -10.0, 4.0], [8.0, 0.0, -6.0], [0.0, 20.0, 0.0], 2),
        ],
    };
    let r = render(&scene, &cam(), &mut ChaCha8Rng::seed_from_u64(4));
    let seg = segment(&r.frame, &SegmentationParams::default()).unwrap();
    let w = 96;
    let p = SegmentationParams::default();
    let (mut on, mut roof) = (0, 0);
    for (k, &s) in seg.states.iter().enumerate() {
        let d = col_dist(k % w, w);
        if d == 0 {
            on += 1;
            roof += (s == STATE_ROOF) as usize;
        } else if d > p.window_radius_px as usize {
            assert_eq!(s, STATE_FLAT, "pixel {k}, {d} px from the crease");
        }
    }
    // A shallow concave crease: the 3x3 second-scale refit of roof pixels (strict: residual below
    // the predicted variance, kept for thin curved struts) passes some crease pixels where the
    // noise cancels the small geometric residual (measured: 112 of 128 stay roof with this seed).
    // The crease still separates the faces: two surfaces and one concave edge.
    assert!(roof * 5 >= on * 4, "{roof} of {on} crease pixels are roof");
    assert_eq!(seg.surfaces.len(), 2);
    assert_eq!(seg.edges.len(), 1);
    assert_eq!(seg.edges[0].kind, segmentation::EdgeKind::ConcaveRoof);
}

#[test]
fn step_is_step_on_the_jump_and_flat_away_from_it() {
    // Front plane z = 3 left of x = 0, back plane z = 4.5 behind everything.
    let scene = Scene {
        primitives: vec![
            quad([-10.0, -10.0, 3.0], [10.0, 0.0, 0.0], [0.0, 20.0, 0.0], 1),
            quad([-20.0, -20.0, 4.5], [40.0, 0.0, 0.0], [0.0, 40.0, 0.0], 2),
        ],
    };
    let p = SegmentationParams::default();
    let hr = p.window_radius_px as usize;
    let r = render(&scene, &cam(), &mut ChaCha8Rng::seed_from_u64(5));
    let seg = segment(&r.frame, &p).unwrap();
    let w = 96;
    for (k, &s) in seg.states.iter().enumerate() {
        let d = col_dist(k % w, w);
        if d == 0 {
            assert_eq!(s, STATE_STEP, "pixel {k} at the jump");
        } else if d > hr {
            assert_eq!(s, STATE_FLAT, "pixel {k}, {d} px from the jump");
        } else {
            assert_ne!(s, STATE_ROOF, "pixel {k} near a jump is not a roof");
        }
    }
    assert_eq!(seg.surfaces.len(), 2);
    assert_eq!(seg.edges.len(), 1);
    let e = &seg.edges[0];
    assert_eq!(e.kind, segmentation::EdgeKind::OccludingStep);
    let front = seg.labels[(32 * w) + 10];
    assert_eq!(e.occluding_surface, front as u32);
    // The occluding edge is the front plane's border x = 0 at z = 3.
    for q in [e.start, e.end] {
        assert!(
            q.x.abs() < 0.03 && (q.z - 3.0).abs() < 0.01,
            "edge point {q:?}"
        );
    }
}

#[test]
fn no_return_is_invalid_and_a_plate_is_one_surface() {
    // A plate in the middle of empty space.
    let scene = Scene {
        primitives: vec![quad([-0.5, -0.5, 4.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], 1)],
    };
    let r = render(&scene, &cam(), &mut ChaCha8Rng::seed_from_u64(6));
    let seg = segment(&r.frame, &SegmentationParams::default()).unwrap();
    for (k, &s) in seg.states.iter().enumerate() {
        if r.labels[k] == 0 {
            assert_eq!(s, STATE_INVALID);
        } else {
            assert_ne!(s, STATE_INVALID);
            assert_ne!(s, STATE_ROOF, "a plate has no crease");
        }
    }
    assert_eq!(seg.surfaces.len(), 1);
    // Every plate pixel is reclaimed by the plate surface.
    let plate = r.labels.iter().filter(|&&l| l == 1).count();
    assert_eq!(seg.surfaces[0].pixel_count as usize, plate);
    assert!(
        (seg.surfaces[0].area_m2 - 1.0).abs() < 0.08,
        "area {}",
        seg.surfaces[0].area_m2
    );
}

#[test]
fn window_keeps_its_angular_footprint_at_finer_pitch() {
    // The window spans at least window_half_angle_rad either side: at a coarse pitch it is the
    // window_radius_px window, at 2.5x the default scanner's resolution it grows per axis.
    let p = SegmentationParams::default();
    let frame = |w: usize, h: usize, fov_az: f64, fov_el: f64| {
        let c = Camera {
            width: w,
            height: h,
            fov_az_rad: fov_az,
            fov_el_rad: fov_el,
            ..Camera::default()
        };
        let scene = Scene {
            primitives: vec![quad(
                [-20.0, -20.0, 5.0],
                [40.0, 0.0, 0.0],
                [0.0, 40.0, 0.0],
                1,
            )],
        };
        render(&scene, &c, &mut ChaCha8Rng::seed_from_u64(1)).frame
    };
    let coarse = segmentation::local::Window::of(&frame(96, 64, 0.6, 0.4), &p);
    assert_eq!((coarse.hx, coarse.hy, coarse.extra_px), (2, 2, 0));
    assert_eq!(coarse.min_points, p.min_window_points as usize);
    let fov = 20f64.to_radians();
    let fine = segmentation::local::Window::of(&frame(640, 480, fov, fov), &p);
    // Pitches 0.545 and 0.728 mrad: 2.7 mrad is 4.95 and 3.71 pixels.
    assert_eq!((fine.hx, fine.hy, fine.extra_px), (5, 4, 3));
    assert_eq!(fine.min_points, (9.0f64 * 99.0 / 25.0).ceil() as usize);
    let off = SegmentationParams {
        window_half_angle_rad: 0.0,
        ..p
    };
    let fixed = segmentation::local::Window::of(&frame(640, 480, fov, fov), &off);
    assert_eq!((fixed.hx, fixed.hy), (2, 2));
}

#[test]
fn cell_fast_path_agrees_with_per_pixel_fits() {
    // Brute-force reference: every pixel fitted (cell_size_px = 0). The fast path may only
    // differ next to a discontinuity, where a cell's block straddles it and the per-pixel
    // decision near the threshold can go either way; flat pixels of both share the plane.
    let scene = Scene::box_on_wall();
    let c = Camera {
        width: 160,
        height: 120,
        ..Camera::default()
    };
    let fast = SegmentationParams::default();
    let slow = SegmentationParams {
        cell_size_px: 0,
        ..fast.clone()
    };
    for seed in 0..3 {
        let r = render(&scene, &c, &mut ChaCha8Rng::seed_from_u64(seed));
        let a = segment(&r.frame, &fast).unwrap();
        let b = segment(&r.frame, &slow).unwrap();
        let (w, h) = (c.width, c.height);
        let near_edge = |k: usize| {
            let (i, j) = ((k / w) as i64, (k % w) as i64);
            (-3i64..=3).any(|di| {
                (-3i64..=3).any(|dj| {
                    let (y, x) = (i + di, j + dj);
                    y >= 0
                        && x >= 0
                        && (y as usize) < h
                        && (x as usize) < w
                        && b.states[y as usize * w + x as usize] != STATE_FLAT
                })
            })
        };
        let mut differ = 0;
        for k in 0..w * h {
            if a.states[k] != b.states[k] {
                differ += 1;
                assert!(
                    near_edge(k),
                    "seed {seed}: pixel {k} differs away from any edge"
                );
            }
        }
        assert!(differ * 100 <= w * h, "seed {seed}: {differ} pixels differ");
        assert_eq!(a.surfaces.len(), b.surfaces.len(), "seed {seed}");
    }
}
