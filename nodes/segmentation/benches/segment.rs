//! Segmentation speed: full phases 1 and 2 (states, grouping, fits, feature map) and phase 1
//! alone, on
//! - a seeded synthetic frame (a box in front of a wall plus a strut) at 256x256 and 640x480;
//! - a realistic scanner_driver frame (scenario `docking_approach` at t = 300 s: the satellite
//!   fills most of the view, AMCW noise, platform motion during the scan) at the scanner's
//!   default 256x256 and at 640x480 over the same field of view;
//! - a cone frustum in front of a wall (256x256 over 20 deg), with and without the general
//!   quadric order: the cost of the quadric on a frame where it is found (one quadric instead
//!   of 5-7 facets);
//! - the node's messages of a segmented scanner frame (feature map, markers, the three images,
//!   the labelled cloud), built after each frame (`outputs_*`).
#![allow(missing_docs)]

use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::{Rotation3, Vector3};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use segmentation::markers::feature_markers;
use segmentation::synthetic::{Camera, Primitive, Scene, render};
use segmentation::{
    RangeFrame, SegmentationParams, Segmenter, eval_scanner, frame, local, segment,
};
use std::hint::black_box;

fn scene() -> Scene {
    let mut s = Scene::box_on_wall();
    s.primitives.push(Primitive::Cylinder {
        base: Vector3::new(-1.5, -1.0, 3.5),
        axis: Vector3::new(0.3, 1.0, 0.1).normalize(),
        radius_m: 0.12,
        length_m: 2.5,
        id: 30,
    });
    s
}

fn synthetic_frame(w: usize, h: usize) -> RangeFrame {
    let cam = Camera {
        width: w,
        height: h,
        fov_az_rad: 0.7 * w as f64 / h as f64,
        fov_el_rad: 0.7,
        ..Camera::default()
    };
    render(&scene(), &cam, &mut ChaCha8Rng::seed_from_u64(1)).frame
}

fn bench(c: &mut Criterion) {
    let params = SegmentationParams::default();
    let mut frames: Vec<(String, RangeFrame)> = Vec::new();
    for (w, h) in [(256usize, 256usize), (640, 480)] {
        frames.push((format!("{w}x{h}"), synthetic_frame(w, h)));
        match eval_scanner::docking_approach_frame(w as u32, h as u32) {
            Some(f) => frames.push((format!("scanner_{w}x{h}"), f)),
            None => eprintln!("scanner frame {w}x{h} could not be rendered; skipped"),
        }
    }
    for (name, frame_data) in &frames {
        c.bench_function(&format!("segment_{name}"), |b| {
            b.iter(|| segment(black_box(frame_data), black_box(&params)).map(|s| s.surfaces.len()))
        });
        c.bench_function(&format!("states_{name}"), |b| {
            b.iter(|| {
                let cloud = frame::back_project(black_box(frame_data));
                local::local_fits(frame_data, &cloud, &params)
                    .states()
                    .len()
            })
        });
    }
}

/// Phase 1 with the reusable buffers (`frame::back_project_into`, `local::local_fits_into`):
/// what a node processing frame after frame pays, without allocating and faulting in ~60 B of
/// fresh memory per pixel.
fn bench_states_reuse(c: &mut Criterion) {
    let params = SegmentationParams::default();
    for (w, h) in [(256u32, 256u32), (640, 480)] {
        let Some(f) = eval_scanner::docking_approach_frame(w, h) else {
            continue;
        };
        let mut cloud = frame::Cloud::default();
        let mut scratch = local::LocalScratch::default();
        let mut fits = local::LocalFits::default();
        c.bench_function(&format!("states_reuse_scanner_{w}x{h}"), |b| {
            b.iter(|| {
                frame::back_project_into(black_box(&f), &mut cloud);
                local::local_fits_into(&f, &cloud, &params, &mut scratch, &mut fits);
                fits.states().len()
            })
        });
    }
}

/// The docking frame at 256x256 and 640x480 (those that render), each with a [`Segmenter`] of
/// the default parameters.
fn scanner_frames() -> Vec<(u32, u32, RangeFrame, Segmenter)> {
    [(256u32, 256u32), (640, 480)]
        .into_iter()
        .filter_map(|(w, h)| {
            let f = eval_scanner::docking_approach_frame(w, h)?;
            let segmenter = Segmenter::new(SegmentationParams::default()).ok()?;
            Some((w, h, f, segmenter))
        })
        .collect()
}

/// The whole pipeline with a [`Segmenter`] keeping every phase's buffers between frames (what
/// a node segmenting frame after frame pays; `segment_*` allocates them per call).
fn bench_segment_reuse(c: &mut Criterion) {
    for (w, h, f, mut segmenter) in scanner_frames() {
        c.bench_function(&format!("segment_reuse_scanner_{w}x{h}"), |b| {
            b.iter(|| segmenter.segment(black_box(&f)).map(|s| s.surfaces.len()))
        });
    }
}

/// A cone frustum 6 m away (20 deg half angle, 1.2 m long) in front of a wall at 8 m, as in
/// `tests/quadrics.rs` and `tests/test_segmentation_node.py`.
fn cone_frame() -> RangeFrame {
    let scene = Scene {
        primitives: vec![
            Primitive::Cone {
                apex: Vector3::new(-0.8, 0.1, 6.0),
                axis: Rotation3::from_euler_angles(0.2, 0.0, 0.1) * Vector3::x(),
                half_angle_rad: 20f64.to_radians(),
                near_m: 0.4,
                far_m: 1.6,
                id: 1,
            },
            Primitive::Quad {
                corner: Vector3::new(-4.0, -4.0, 8.0),
                u: Vector3::new(8.0, 0.0, 0.0),
                v: Vector3::new(0.0, 8.0, 0.0),
                id: 2,
            },
        ],
    };
    let cam = Camera {
        width: 256,
        height: 256,
        fov_az_rad: 20f64.to_radians(),
        fov_el_rad: 20f64.to_radians(),
        ..Camera::default()
    };
    render(&scene, &cam, &mut ChaCha8Rng::seed_from_u64(1)).frame
}

fn bench_quadric(c: &mut Criterion) {
    let f = cone_frame();
    for (name, fit_quadrics) in [("", true), ("_no_quadrics", false)] {
        let params = SegmentationParams {
            fit_quadrics,
            ..SegmentationParams::default()
        };
        let Ok(mut segmenter) = Segmenter::new(params) else {
            continue;
        };
        c.bench_function(&format!("segment_reuse_cone_256x256{name}"), |b| {
            b.iter(|| segmenter.segment(black_box(&f)).map(|s| s.surfaces.len()))
        });
    }
}

/// The messages the node builds from one segmented frame: what publishing costs on top of the
/// segmentation, before serialisation.
fn bench_outputs(c: &mut Criterion) {
    for (w, h, f, mut segmenter) in scanner_frames() {
        let Ok(seg) = segmenter.segment(&f) else {
            continue;
        };
        let map = seg.to_feature_map();
        c.bench_function(&format!("outputs_feature_map_{w}x{h}"), |b| {
            b.iter(|| black_box(&seg).to_feature_map().surfaces.len())
        });
        c.bench_function(&format!("outputs_markers_{w}x{h}"), |b| {
            b.iter(|| feature_markers(black_box(&map)).markers.markers.len())
        });
        c.bench_function(&format!("outputs_states_labels_{w}x{h}"), |b| {
            b.iter(|| {
                let s = black_box(&seg);
                s.states_image().data.len() + s.labels_image().data.len()
            })
        });
        c.bench_function(&format!("outputs_labels_color_{w}x{h}"), |b| {
            b.iter(|| black_box(&seg).labels_color_image().data.len())
        });
        c.bench_function(&format!("outputs_cloud_{w}x{h}"), |b| {
            b.iter(|| {
                black_box(&seg)
                    .labelled_cloud(segmenter.cloud())
                    .map(|c| c.data.len())
            })
        });
    }
}

criterion_group!(
    benches,
    bench,
    bench_states_reuse,
    bench_segment_reuse,
    bench_quadric,
    bench_outputs
);
criterion_main!(benches);
