//! Development aid: segments one scanner_driver frame (`docking_approach`, t = 300 s) in a loop
//! and prints the mean time per frame of the whole pipeline and of phase 1 alone
//! (back-projection and local fits, their buffers reused as in `Segmenter`), for `perf record`
//! or quick before/after checks.
//! `cargo run --release -p segmentation --example profile -- WIDTH HEIGHT ITERATIONS`
//! (`STATES=0` skips the phase-1 loop; `FINGERPRINT=1` prints a hash of the result instead;
//! `HEMI=1` takes the frame of `hemisphere_sweep` at t = 0 s on its hemispheric raster, pi x pi
//! rad at WIDTH x HEIGHT, 512 x 256 in the scenario: a small target, most pixels without return).
use segmentation::{RangeFrame, SegmentationParams, Segmenter, eval_scanner, frame, local};
use std::time::Instant;

/// The hemisphere_sweep frame at t = 0 s on a pi x pi rad raster of `width` x `height`.
fn hemisphere_frame(width: u32, height: u32) -> Option<RangeFrame> {
    let params = scanner_driver::ScannerParams {
        width,
        height,
        fov_azimuth_rad: std::f64::consts::PI,
        fov_elevation_rad: std::f64::consts::PI,
        ..scanner_driver::ScannerParams::default()
    };
    eval_scanner::scenario_frame("hemisphere_sweep", params, 0.0)
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let arg = |k: usize, d: u32| args.get(k).and_then(|s| s.parse().ok()).unwrap_or(d);
    let (w, h, iters) = (arg(1, 256), arg(2, 256), arg(3, 200));
    // Phase 1 alone is timed too unless STATES=0 (for `perf record` of the whole pipeline).
    let state_iters = if std::env::var("STATES").is_ok_and(|v| v == "0") {
        0
    } else {
        iters
    };
    let hemi = std::env::var("HEMI").is_ok_and(|v| v == "1");
    let frame = if hemi {
        hemisphere_frame(w, h)
    } else {
        eval_scanner::docking_approach_frame(w, h)
    };
    let Some(rf) = frame else {
        eprintln!("cannot render the frame at {w}x{h}");
        return;
    };
    let params = SegmentationParams::default();
    {
        let cloud = frame::back_project(&rf);
        let lf = local::local_fits(&rf, &cloud, &params);
        let flat = lf
            .states()
            .iter()
            .filter(|&&s| s == segmentation::STATE_FLAT)
            .count();
        let cell = lf.plane_cell().iter().filter(|&&c| c != 0).count();
        println!("flat pixels {flat}, in fast-path cells {cell}");
    }
    let Ok(mut seg) = Segmenter::new(params.clone()) else {
        return;
    };
    // FINGERPRINT=1: an FNV-1a hash of the whole result (its Debug text: labels, surfaces,
    // edges, vertices...), to check that a speed-up leaves the output byte-identical.
    // The frame is segmented twice by the same `Segmenter` (the second time on the buffers the
    // first left), and both hashes must agree.
    if std::env::var("FINGERPRINT").is_ok_and(|v| v == "1") {
        let hash_of = |s: &segmentation::Segmentation| {
            format!("{s:?}")
                .bytes()
                .fold(0xcbf2_9ce4_8422_2325u64, |h, b| {
                    (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3)
                })
        };
        let first = seg.segment(&rf).map(|s| hash_of(&s));
        match seg.segment(&rf) {
            Ok(s) => {
                let hash = hash_of(&s);
                if first.as_ref().ok() != Some(&hash) {
                    eprintln!("a reused Segmenter changes the result: {first:?} then {hash:016x}");
                }
                println!(
                    "{w}x{h}: fingerprint {hash:016x} ({} surfaces, {} edges, {} vertices)",
                    s.surfaces.len(),
                    s.edges.len(),
                    s.vertices.len()
                );
            }
            Err(e) => eprintln!("{e}"),
        }
        return;
    }
    let t0 = Instant::now();
    let mut surfaces = 0;
    for _ in 0..iters {
        match seg.segment(&rf) {
            Ok(s) => surfaces += s.surfaces.len(),
            Err(e) => {
                eprintln!("{e}");
                return;
            }
        }
    }
    let total = t0.elapsed().as_secs_f64() / iters as f64;
    // Phase 1 with buffers reused from frame to frame, as `Segmenter` does.
    let (mut cloud, mut scratch) = (frame::Cloud::default(), local::LocalScratch::default());
    let mut fits = local::LocalFits::default();
    let t1 = Instant::now();
    for _ in 0..state_iters {
        frame::back_project_into(&rf, &mut cloud);
        local::local_fits_into(&rf, &cloud, &params, &mut scratch, &mut fits);
        surfaces += fits.states().len() & 1;
    }
    let states = t1.elapsed().as_secs_f64() / state_iters.max(1) as f64;
    println!(
        "{w}x{h}: segment {:.3} ms, states {:.3} ms, phase 2 {:.3} ms ({surfaces})",
        total * 1e3,
        states * 1e3,
        (total - states) * 1e3
    );
}
