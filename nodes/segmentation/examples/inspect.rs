//! Prints the segmentation of the benchmark scene (development aid).
use nalgebra::Vector3;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use segmentation::synthetic::{Camera, Primitive, Scene, render};
use segmentation::{SegmentationParams, segment};

fn main() {
    let mut s = Scene::box_on_wall();
    s.primitives.push(Primitive::Cylinder {
        base: Vector3::new(-1.5, -1.0, 3.5),
        axis: Vector3::new(0.3, 1.0, 0.1).normalize(),
        radius_m: 0.12,
        length_m: 2.5,
        id: 30,
    });
    let w = 256;
    let cam = Camera {
        width: w,
        height: 256,
        fov_az_rad: 0.7,
        fov_el_rad: 0.7,
        ..Camera::default()
    };
    let r = render(&s, &cam, &mut ChaCha8Rng::seed_from_u64(1));
    let seg = match segment(&r.frame, &SegmentationParams::default()) {
        Ok(s) => s,
        Err(e) => {
            eprintln!("{e}");
            return;
        }
    };
    for s in &seg.surfaces {
        println!(
            "surf {} px {} dof {} rms {:.4} exp {:.4}",
            s.id,
            s.pixel_count,
            s.fit.model.dof(),
            s.fit.rms_m,
            s.fit.expected_rms_m
        );
    }
    println!(
        "edges {} vertices {} noise {} {}",
        seg.edges.len(),
        seg.vertices.len(),
        seg.noise_regions,
        seg.noise_pixels
    );
    let mut counts = [0usize; 4];
    for s in &seg.states {
        counts[*s as usize] += 1;
    }
    println!("states {counts:?}");
}
