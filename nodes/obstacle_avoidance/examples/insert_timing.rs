//! CPU time per scan insertion on the benchmark's scans (`benches/common`), for a per-core figure
//! on a shared machine: criterion's wall-clock medians include time the process waited for a core,
//! this reads the thread's own CPU time (`/proc/thread-self/schedstat`, ns on a CPU).
//!
//! `cargo run --release -p obstacle_avoidance --example insert_timing [-- N]` (N scans per scene,
//! default 50). Prints per scene: median CPU and wall time per scan, points/s per core, the
//! insertion counters of the last scan.

#[path = "../benches/common/mod.rs"]
mod common;

use std::time::Instant;

use anyhow::{Context, Result};
use obstacle_avoidance::{OccupancyConfig, OccupancyMap};

/// CPU time of this thread [ns].
fn cpu_ns() -> Result<u64> {
    let s = std::fs::read_to_string("/proc/thread-self/schedstat")
        .context("reading /proc/thread-self/schedstat")?;
    s.split_whitespace()
        .next()
        .and_then(|v| v.parse().ok())
        .context("parsing /proc/thread-self/schedstat")
}

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn main() -> Result<()> {
    let n: usize = match std::env::args().nth(1) {
        Some(a) => a.parse().context("N must be a positive integer")?,
        None => 50,
    };
    anyhow::ensure!(n > 0, "N must be a positive integer");
    let setup = common::Setup::new();
    let loadavg = std::fs::read_to_string("/proc/loadavg").unwrap_or_default();
    println!("load average: {}", loadavg.trim());
    for (name, ranges) in &setup.scenes {
        let mut map = OccupancyMap::new(OccupancyConfig::default());
        let mut stamp = 0.0;
        // Warm-up: fill the map (steady state, as in the benchmark).
        for _ in 0..5 {
            stamp += 0.1;
            map.insert_scan(&setup.scan(ranges, stamp), &setup.opt, &setup.filter)?;
        }
        let (mut cpu, mut wall) = (Vec::with_capacity(n), Vec::with_capacity(n));
        let mut last = None;
        for _ in 0..n {
            stamp += 0.1;
            let scan = setup.scan(ranges, stamp);
            let (c0, w0) = (cpu_ns()?, Instant::now());
            let st = map.insert_scan(std::hint::black_box(&scan), &setup.opt, &setup.filter)?;
            wall.push(w0.elapsed().as_secs_f64());
            cpu.push((cpu_ns()? - c0) as f64 * 1e-9);
            last = Some(st);
        }
        let (c, w) = (median(&mut cpu), median(&mut wall));
        let pts = (common::W * common::H) as f64;
        println!(
            "{name}: cpu {:.2} ms/scan ({:.2} M points/s per core), wall {:.2} ms/scan ({:.2} M points/s)",
            c * 1e3,
            pts / c * 1e-6,
            w * 1e3,
            pts / w * 1e-6
        );
        if let Some(st) = last {
            println!("  {st:?}");
        }
        // Cells the approximations leave uncleared: the first scan into an empty map, exact vs
        // approximated (the approximated free cells are a subset of the exact ones).
        let first = |discretize, bracketed| -> Result<u64> {
            let cfg = OccupancyConfig::default()
                .with_discretize(discretize)
                .with_bracketed_start(bracketed);
            let mut m = OccupancyMap::new(cfg);
            Ok(
                m.insert_scan(&setup.scan(ranges, 1.0), &setup.opt, &setup.filter)?
                    .free_updates,
            )
        };
        let exact = first(false, 0.0)?;
        let bracketed = OccupancyConfig::default().bracketed_start_voxels;
        for (label, d, b) in [
            ("discretize", true, 0.0),
            ("bracketed start", false, bracketed),
            ("both (default)", true, bracketed),
        ] {
            let approx = first(d, b)?;
            println!(
                "  {label}: {approx} of {exact} free cells ({:.3} % missed)",
                100.0 * (exact as f64 - approx as f64) / exact as f64
            );
        }
    }
    Ok(())
}
