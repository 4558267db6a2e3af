//! Simulate frames of a scenario and print their statistics:
//! `cargo run -p scanner_driver --example frame_stats -- [scenario.yaml] [t_start_s ...]`.
use scanner_driver::scenario::Scenario;
use scanner_driver::{ScannerParams, Simulator};

fn main() -> Result<(), scanner_driver::ScannerError> {
    let mut args = std::env::args().skip(1);
    let root = concat!(env!("CARGO_MANIFEST_DIR"), "/../../");
    let scenario = args
        .next()
        .unwrap_or_else(|| format!("{root}config/scenarios/docking_approach.yaml"));
    let times: Vec<f64> = args.filter_map(|a| a.parse().ok()).collect();
    let mut sim = Simulator::new(ScannerParams::default(), Scenario::load(&scenario)?)?;
    for t in if times.is_empty() {
        vec![0.0, 100.0, 300.0, 550.0]
    } else {
        times
    } {
        // Two frames per time so automatic mode selection can settle.
        let _ = sim.generate(t);
        let f = sim.generate(t + 0.1);
        let s = &f.stats;
        let mut err: Vec<f64> = Vec::new();
        for k in 0..f.range_m.len() {
            if !f.range_m[k].is_nan() {
                err.push((f.range_m[k] - f.true_range_m[k]) as f64);
            }
        }
        let rms = (err.iter().map(|e| e * e).sum::<f64>() / err.len().max(1) as f64).sqrt();
        println!(
            "t {:7.1} s  mode {:<11} valid {:6} gated {:6} near {:4} none {:6} retro {:4}  S/N dB {:6.1}/{:6.1}/{:6.1}  median R {:8.2} m  rms err {:.4} m  target at {:.2} m",
            f.stamp_s,
            f.mode.name,
            s.valid_pixels,
            s.gated_pixels,
            s.near_pixels,
            s.no_return_pixels,
            s.retro_pixels,
            s.snr_min_db,
            s.snr_median_db,
            s.snr_max_db,
            s.median_range_m,
            rms,
            f.truth.optical_from_target.translation.vector.norm()
        );
    }
    Ok(())
}
