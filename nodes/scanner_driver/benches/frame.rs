//! Frame generation on the default scene (config/scenarios/docking_approach.yaml, 256×256, default
//! parameters, seeded) at four points of the approach: 100 m (t = 0 s, few pixels hit), 30 m
//! (t = 100 s), 5 m (t = 300 s, ~80 % hit) and 3 m (t = 550 s, every pixel hits).
//! Throughput is in simulated returns (pixels) per second; hits, the modulation mode and the accuracy
//! (rms range error against truth vs the rms model σ) are printed once per case. Also the
//! conversion of one frame into its messages (`messages_256x256`).
#![allow(missing_docs)] // criterion_group! generates undocumented items

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use fts_msgs::builtin_interfaces::Time;
use fts_msgs::std_msgs::Header;
use scanner_driver::messages::{frame_messages, point_cloud};
use scanner_driver::params::FrameParams;
use scanner_driver::scenario::Scenario;
use scanner_driver::{ScannerParams, Simulator};
use std::hint::black_box;

/// config/scenarios/docking_approach.yaml (None, after a message, if it does not load).
fn docking_scenario() -> Option<Scenario> {
    let root = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../config/scenarios/docking_approach.yaml"
    );
    Scenario::load(root)
        .map_err(|e| eprintln!("cannot load {root}: {e}"))
        .ok()
}

fn frames(c: &mut Criterion) {
    let Some(scenario) = docking_scenario() else {
        return;
    };
    let params = ScannerParams::default();
    let n = (params.width * params.height) as u64;
    let mut g = c.benchmark_group("frame_256x256");
    g.throughput(Throughput::Elements(n));
    for (label, t) in [
        ("t0_100m", 0.0),
        ("t100_30m", 100.0),
        ("t300_5m", 300.0),
        ("t550_3m", 550.0),
    ] {
        let Ok(mut sim) = Simulator::new(params.clone(), scenario.clone()) else {
            eprintln!("cannot build the simulator");
            return;
        };
        let _ = sim.generate(t); // let the automatic modulation settle
        let f = sim.generate(t);
        let (mut se, mut ss, mut m) = (0.0f64, 0.0f64, 0usize);
        for k in 0..f.range_m.len() {
            if !f.range_m[k].is_nan() {
                se += (f.range_m[k] as f64 - f.true_range_m[k] as f64).powi(2);
                ss += (f.range_sigma_m[k] as f64).powi(2);
                m += 1;
            }
        }
        eprintln!(
            "{label}: accuracy over {m} valid pixels: rms range error {:.2} mm, rms model sigma {:.2} mm",
            1e3 * (se / m.max(1) as f64).sqrt(),
            1e3 * (ss / m.max(1) as f64).sqrt()
        );
        eprintln!(
            "{label}: {} of {n} pixels hit, {} valid, mode {}",
            n - f.stats.no_return_pixels as u64,
            f.stats.valid_pixels,
            f.mode.name
        );
        g.bench_function(label, |b| b.iter(|| black_box(sim.generate(black_box(t)))));
    }
    g.finish();
}

/// The messages of one frame (t = 300 s, 5 m: most pixels hit): every topic's message with the
/// point cloud, and the point cloud alone.
fn messages(c: &mut Criterion) {
    let Some(scenario) = docking_scenario() else {
        return;
    };
    let Ok(mut sim) = Simulator::new(ScannerParams::default(), scenario) else {
        eprintln!("cannot build the simulator");
        return;
    };
    let f = sim.generate(300.0);
    let frames = FrameParams::default();
    let stamp = Time {
        sec: 300,
        nanosec: 0,
    };
    let header = Header {
        stamp,
        frame_id: frames.optical.clone(),
    };
    let mut g = c.benchmark_group("messages_256x256");
    g.bench_function("all_with_points", |b| {
        b.iter(|| frame_messages(black_box(&f), stamp, &frames, true))
    });
    g.bench_function("points", |b| {
        b.iter(|| point_cloud(black_box(&f), header.clone()))
    });
    g.finish();
}

criterion_group!(benches, frames, messages);
criterion_main!(benches);
