//! Phase 1 speed, part by part, on the realistic scanner_driver frame (scenario
//! `docking_approach` at t = 300 s) at 256x256 and 640x480, with reused buffers (what a node
//! pays frame after frame): back-projection alone, local fits alone, and both.
//!
//! Before timing, prints an FNV-1a fingerprint of every phase-1 output per frame (states, jumps,
//! cells, and the bits of normals, residuals, expected variances, normal variances, points and
//! rays), so that two builds can be checked to give byte-identical results; with
//! `PHASE1_DUMP=<dir>` it also writes each frame's state image there (`states_WxH.u8`) to count
//! the pixels that differ.
#![allow(missing_docs)]

use criterion::{Criterion, criterion_group, criterion_main};
use segmentation::{SegmentationParams, eval_scanner, frame, local};
use std::hint::black_box;

/// FNV-1a over bytes.
fn fnv(bytes: impl IntoIterator<Item = u8>) -> u64 {
    bytes.into_iter().fold(0xcbf2_9ce4_8422_2325, |h, b| {
        (h ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01b3)
    })
}

fn f32_bytes(v: &[f32]) -> impl Iterator<Item = u8> + '_ {
    v.iter().flat_map(|x| x.to_bits().to_le_bytes())
}

fn vec32_bytes(v: &[nalgebra::Vector3<f32>]) -> impl Iterator<Item = u8> + '_ {
    v.iter()
        .flat_map(|x| [x.x, x.y, x.z])
        .flat_map(|x| x.to_bits().to_le_bytes())
}

fn fingerprint(name: &str, cloud: &frame::Cloud, fits: &local::LocalFits) {
    let count = |s: u8| fits.states().iter().filter(|&&x| x == s).count();
    eprintln!(
        "{name}: invalid/flat/roof/step {}/{}/{}/{}",
        count(local::STATE_INVALID),
        count(local::STATE_FLAT),
        count(local::STATE_ROOF),
        count(local::STATE_STEP)
    );
    eprintln!(
        "{name}: states {:016x} jumps {:016x}/{:016x} cells {:016x}",
        fnv(fits.states().iter().copied()),
        fnv(fits.jump_right().iter().map(|&b| b as u8)),
        fnv(fits.jump_down().iter().map(|&b| b as u8)),
        fnv(fits.plane_cell().iter().flat_map(|c| c.to_le_bytes())),
    );
    eprintln!(
        "{name}: normals {:016x} residual {:016x} expected {:016x} normal_var {:016x}",
        fnv(vec32_bytes(fits.normals())),
        fnv(f32_bytes(fits.residual_m2())),
        fnv(f32_bytes(fits.expected_m2())),
        fnv(f32_bytes(fits.normal_var_rad2())),
    );
    eprintln!(
        "{name}: points {:016x} rays {:016x} sigma {:016x} origin {:?}",
        fnv(vec32_bytes(&cloud.points)),
        fnv(vec32_bytes(&cloud.rays)),
        fnv(f32_bytes(&cloud.sigma)),
        cloud.origin
    );
    if let Ok(dir) = std::env::var("PHASE1_DUMP") {
        let path = std::path::Path::new(&dir).join(format!("states_{name}.u8"));
        if let Err(e) = std::fs::write(&path, fits.states()) {
            eprintln!("cannot write {}: {e}", path.display());
        }
    }
}

fn bench_phase1(c: &mut Criterion) {
    let params = SegmentationParams::default();
    for (w, h) in [(256u32, 256u32), (640, 480)] {
        let Some(f) = eval_scanner::docking_approach_frame(w, h) else {
            eprintln!("scanner frame {w}x{h} could not be rendered; skipped");
            continue;
        };
        let mut cloud = frame::Cloud::default();
        let mut scratch = local::LocalScratch::default();
        let mut fits = local::LocalFits::default();
        c.bench_function(&format!("phase1_back_project_{w}x{h}"), |b| {
            b.iter(|| {
                frame::back_project_into(black_box(&f), &mut cloud);
                cloud.points.len()
            })
        });
        frame::back_project_into(&f, &mut cloud);
        local::local_fits_into(&f, &cloud, &params, &mut scratch, &mut fits);
        fingerprint(&format!("{w}x{h}"), &cloud, &fits);
        c.bench_function(&format!("phase1_local_fits_{w}x{h}"), |b| {
            b.iter(|| {
                local::local_fits_into(black_box(&f), &cloud, &params, &mut scratch, &mut fits);
                fits.states().len()
            })
        });
        c.bench_function(&format!("phase1_both_{w}x{h}"), |b| {
            b.iter(|| {
                frame::back_project_into(black_box(&f), &mut cloud);
                local::local_fits_into(&f, &cloud, &params, &mut scratch, &mut fits);
                fits.states().len()
            })
        });
    }
}

criterion_group!(benches, bench_phase1);
criterion_main!(benches);
