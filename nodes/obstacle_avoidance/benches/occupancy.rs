#![allow(missing_docs)]
//! Occupancy insertion with ray clearing (points/s). The scans (`common`) are integrated into a
//! persistent map (steady state: each iteration is the next frame, 0.1 s later).

mod common;

use std::hint::black_box;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use obstacle_avoidance::{OccupancyConfig, OccupancyMap};

fn bench(c: &mut Criterion) {
    let setup = common::Setup::new();
    let mut g = c.benchmark_group("occupancy_insert");
    g.throughput(Throughput::Elements((common::W * common::H) as u64));
    g.sample_size(20);
    for (name, ranges) in &setup.scenes {
        let mut map = OccupancyMap::new(OccupancyConfig::default());
        let mut stamp = 0.0;
        g.bench_function(*name, |b| {
            b.iter(|| {
                stamp += 0.1;
                let scan = setup.scan(ranges, stamp);
                black_box(
                    map.insert_scan(black_box(&scan), &setup.opt, &setup.filter)
                        .expect("scan"),
                )
            })
        });
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
