//! Frame generation on the default scene (config/scenarios/docking_approach.yaml, 256×256, default
//! parameters, seeded) at four points of the approach: 100 m (t = 0 s, few pixels hit), 30 m
//! (t = 100 s), 5 m (t = 300 s, ~80 % hit) and 3 m (t = 550 s, every pixel hits).
//! Throughput is in simulated returns (pixels) per second; hits are printed once per case.
#![allow(missing_docs)] // criterion_group! generates undocumented items

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use scanner_driver::scenario::Scenario;
use scanner_driver::{ScannerParams, Simulator};
use std::hint::black_box;

fn frames(c: &mut Criterion) {
    let root = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../config/scenarios/docking_approach.yaml"
    );
    let Ok(scenario) = Scenario::load(root) else {
        eprintln!("cannot load {root}");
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
        let f = sim.generate(t);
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

criterion_group!(benches, frames);
criterion_main!(benches);
