//! Development aid: prints ground truth and segmentation of one scanner_driver frame as ASCII.
//! `cargo run -p segmentation --example inspect -- SCENARIO TIME [LABEL]`; the resolution comes
//! from the environment (`INSPECT_WIDTH`, `INSPECT_HEIGHT`, default the scanner's).
use scanner_driver::scenario::Scenario;
use scanner_driver::{ScannerParams, Simulator};
use segmentation::SegmentationParams;
use segmentation::eval_scanner::evaluate_frame;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let name = args
        .get(1)
        .cloned()
        .unwrap_or_else(|| "docking_approach".into());
    let t: f64 = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(300.0);
    let path = format!(
        "{}/../../config/scenarios/{name}.yaml",
        env!("CARGO_MANIFEST_DIR")
    );
    let Ok(sc) = Scenario::load(&path) else {
        return;
    };
    let env = |k: &str| std::env::var(k).ok().and_then(|v| v.parse::<u32>().ok());
    let mut sp = ScannerParams::default();
    sp.width = env("INSPECT_WIDTH").unwrap_or(sp.width);
    sp.height = env("INSPECT_HEIGHT").unwrap_or(sp.height);
    let Ok(mut sim) = Simulator::new(sp, sc) else {
        return;
    };
    for t0 in [150.0, 300.0, 450.0] {
        if t0 < t {
            sim.generate(t0);
        }
    }
    let f = sim.generate(t);
    let e = match evaluate_frame(&f, &SegmentationParams::default(), 0.8, 0.01) {
        Ok(e) => e,
        Err(err) => {
            eprintln!("{err}");
            return;
        }
    };
    let w = e.range_frame.width;
    let h = e.range_frame.height;
    let mut gt_sizes = std::collections::BTreeMap::new();
    for &l in &e.truth_labels {
        *gt_sizes.entry(l).or_insert(0) += 1;
    }
    println!("gt sizes {gt_sizes:?}");
    println!("{:?}", e.report);
    for s in &e.segmentation.surfaces {
        println!(
            "surf {} px {} dof {} rms {:.4} exp {:.4}",
            s.id,
            s.pixel_count,
            s.fit.model.dof(),
            s.fit.rms_m,
            s.fit.expected_rms_m
        );
    }
    let mut st = [0usize; 4];
    for s in &e.segmentation.states {
        st[*s as usize] += 1;
    }
    println!(
        "states {st:?} noise {} {}",
        e.segmentation.noise_regions, e.segmentation.noise_pixels
    );
    if let Some(lab) = args.get(3).and_then(|s| s.parse::<u16>().ok()) {
        let cloud = segmentation::frame::back_project(&e.range_frame);
        let lf =
            segmentation::local::local_fits(&e.range_frame, &cloud, &SegmentationParams::default());
        let mut v: Vec<(f64, f64, f64, f32)> = (0..w * h)
            .filter(|&k| e.truth_labels[k] == lab && lf.residual_m2()[k].is_finite())
            .map(|k| {
                (
                    f64::from(lf.residual_m2()[k] / lf.expected_m2()[k]),
                    f64::from(lf.expected_m2()[k].sqrt()),
                    f64::from(cloud.sigma[k]),
                    e.range_frame.range_m[k],
                )
            })
            .collect();
        v.sort_by(|a, b| a.0.total_cmp(&b.0));
        for q in [0.1, 0.5, 0.9] {
            println!("label {lab} q{q}: {:?}", v[(v.len() as f64 * q) as usize]);
        }
        let tr: Vec<(f32, f32)> = (0..w * h)
            .filter(|&k| e.truth_labels[k] == lab)
            .take(12)
            .map(|k| {
                (
                    e.range_frame.range_m[k] - f.true_range_m[k],
                    e.range_frame.range_sigma_m[k],
                )
            })
            .collect();
        println!("errors vs sigma {tr:?}");
    }
    if let Some(row) = env("INSPECT_ROW") {
        let cloud = segmentation::frame::back_project(&e.range_frame);
        let lf =
            segmentation::local::local_fits(&e.range_frame, &cloud, &SegmentationParams::default());
        println!("window {:?}", lf.window());
        for j in 0..w {
            let k = row as usize * w + j;
            if lf.states()[k] != 0 {
                println!(
                    "col {j} state {} res/exp {:.2} nvar {:.2e} exp {:.2e}",
                    lf.states()[k],
                    lf.residual_m2()[k] / lf.expected_m2()[k],
                    lf.normal_var_rad2()[k],
                    lf.expected_m2()[k]
                );
            }
        }
    }
    let ch = |l: u16| {
        if l == 0 {
            ' '
        } else {
            (b'A' + ((l - 1) % 26) as u8) as char
        }
    };
    for i in (0..h).step_by(4) {
        let a: String = (0..w)
            .step_by(4)
            .map(|j| ch(e.truth_labels[i * w + j]))
            .collect();
        let b: String = (0..w)
            .step_by(4)
            .map(|j| {
                let k = i * w + j;
                let l = e.segmentation.labels[k];
                if l == 0 {
                    match e.segmentation.states[k] {
                        0 => ' ',
                        1 => '.',
                        2 => 'r',
                        _ => 's',
                    }
                } else {
                    ch(l)
                }
            })
            .collect();
        println!("{a} | {b}");
    }
}

/// Development aid: phase-1 statistics along image row `INSPECT_ROW` of the frame.
#[allow(dead_code)]
fn row_stats() {}
