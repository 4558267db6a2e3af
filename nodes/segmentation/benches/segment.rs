//! Segmentation speed: full phases 1 and 2 (states, grouping, fits, feature map) on seeded
//! synthetic frames of a box in front of a wall plus a strut, at 256x256 and 640x480; and
//! phase 1 alone at both sizes.
#![allow(missing_docs)]

use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::Vector3;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use segmentation::synthetic::{Camera, Primitive, Scene, render};
use segmentation::{SegmentationParams, frame, local, segment};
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

fn bench(c: &mut Criterion) {
    let params = SegmentationParams::default();
    for (w, h) in [(256usize, 256usize), (640, 480)] {
        let cam = Camera {
            width: w,
            height: h,
            fov_az_rad: 0.7 * w as f64 / h as f64,
            fov_el_rad: 0.7,
            ..Camera::default()
        };
        let frame_data = render(&scene(), &cam, &mut ChaCha8Rng::seed_from_u64(1)).frame;
        c.bench_function(&format!("segment_{w}x{h}"), |b| {
            b.iter(|| segment(black_box(&frame_data), black_box(&params)).map(|s| s.surfaces.len()))
        });
        c.bench_function(&format!("states_{w}x{h}"), |b| {
            b.iter(|| {
                let cloud = frame::back_project(black_box(&frame_data));
                local::local_fits(&frame_data, &cloud, &params).states.len()
            })
        });
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
