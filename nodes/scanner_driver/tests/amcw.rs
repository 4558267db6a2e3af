//! Closed forms of the AMCW measurement (ERIM 1988, section 3) and of the noise model.
#![allow(clippy::unwrap_used)]

use proptest::prelude::*;
use scanner_driver::amcw::*;
use std::f64::consts::PI;

#[test]
fn ambiguity_interval_is_c_over_2f() {
    assert!((ambiguity_interval_m(10e6) - 14.989_622_9).abs() < 1e-6);
    assert!((ambiguity_interval_m(1e6) - 149.896_229).abs() < 1e-5);
    for f in [1e5, 3.3e6, 30e6, 1e9] {
        assert!((ambiguity_interval_m(f) * 2.0 * f - SPEED_OF_LIGHT_M_S).abs() < 1e-6);
    }
}

#[test]
fn beat_interval_matches_the_paper_and_the_beat_frequency() {
    let (r1, r2) = (ambiguity_interval_m(9e6), ambiguity_interval_m(10e6));
    // Ra(B) = Ra(1) Ra(2) / (Ra(1) - Ra(2)) with Ra(1) > Ra(2) ...
    assert!((beat_interval_m(r1, r2) - r1 * r2 / (r1 - r2)).abs() < 1e-9);
    // ... which is the ambiguity interval of the beat frequency f(B) = |f(1) - f(2)|.
    assert!((beat_interval_m(r1, r2) - ambiguity_interval_m(1e6)).abs() < 1e-6);
    assert_eq!(beat_interval_m(r1, r2), beat_interval_m(r2, r1));
}

#[test]
fn phase_is_4_pi_f_r_over_c_wrapped() {
    let f = 10e6;
    let ra = ambiguity_interval_m(f);
    assert!((phase_rad(0.25 * ra, f) - PI / 2.0).abs() < 1e-12);
    assert!((phase_rad(1.25 * ra, f) - PI / 2.0).abs() < 1e-9);
    assert!(phase_rad(ra, f) < 1e-9 || (phase_rad(ra, f) - 2.0 * PI).abs() < 1e-9);
    // Single frequency folds the range into [0, Ra).
    let m = ModulationMode {
        name: "x".into(),
        frequencies_hz: vec![f],
        band_min_m: 0.0,
        band_max_m: 1.0,
    };
    for r in [0.3, 14.0, 16.0, 40.0, 101.7] {
        let got = m.measure(r, 0.0, 0.0, 0.0);
        assert!((got - r.rem_euclid(ra)).abs() < 1e-9, "{r} -> {got}");
    }
}

#[test]
fn two_frequency_unwrapping_is_exact_everywhere_inside_the_beat_interval_without_noise() {
    let m = ModulationMode {
        name: "x".into(),
        frequencies_hz: vec![10e6, 9e6],
        band_min_m: 0.0,
        band_max_m: 1.0,
    };
    let rb = m.unambiguous_interval_m();
    let n = 200_000;
    for k in 0..n {
        let r = rb * (k as f64 + 0.5) / n as f64;
        let got = m.measure(r, 0.0, 0.0, 0.0);
        assert!((got - r).abs() < 1e-7, "{r} -> {got}");
    }
    // Beyond Ra(B) the range folds as hardware does.
    assert!((m.measure(rb + 3.0, 0.0, 0.0, 0.0) - 3.0).abs() < 1e-6);
}

fn circular_error(a: f64, b: f64, period: f64) -> f64 {
    let e = (a - b).rem_euclid(period);
    e.min(period - e)
}

proptest! {
    /// At high S/N (σ_φ = 1 mrad, draws up to ±4σ) unwrapping picks the right fold everywhere in
    /// [0, Ra(B)): the error is exactly the fine-frequency phase noise, (Ra_fine / 2π) σ_φ n1.
    #[test]
    fn unwrapping_is_correct_at_high_snr(
        frac in 0.0f64..1.0,
        n1 in -4.0f64..4.0,
        n2 in -4.0f64..4.0,
        mode in 0usize..3,
    ) {
        let freqs = [(1e6, 0.9e6), (10e6, 9e6), (30e6, 27e6)][mode];
        let m = ModulationMode { name: "x".into(), frequencies_hz: vec![freqs.0, freqs.1], band_min_m: 0.0, band_max_m: 1.0 };
        let rb = m.unambiguous_interval_m();
        let r = frac * rb;
        let sphi = 1e-3;
        let got = m.measure(r, sphi, n1, n2);
        let expect = m.fine_interval_m() / (2.0 * PI) * sphi * n1.abs();
        prop_assert!(circular_error(got, r, rb) <= expect + 1e-9 * rb, "r {} got {} err {} > {}", r, got, circular_error(got, r, rb), expect);
        prop_assert!((0.0..rb).contains(&got));
    }
}

#[test]
fn sigma_range_is_ra_over_2pi_times_one_over_root_snr() {
    assert!((sigma_phase_rad(1e4) - 0.01).abs() < 1e-15);
    let ra = ambiguity_interval_m(30e6);
    assert!((sigma_range_m(ra, 1e4) - ra / (2.0 * PI) * 0.01).abs() < 1e-15);
}

#[test]
fn noise_terms_match_their_closed_forms() {
    let r = Radiometry::default();
    let (p, ps, b) = (1e-8, 3e-9, 2e5);
    let nb = r.budget(p, ps, b);
    let (m, resp, f, q) = (
        r.apd_gain,
        r.responsivity_a_w,
        r.excess_noise_factor,
        ELEMENTARY_CHARGE_C,
    );
    assert!((nb.signal_current_a - m * resp * p).abs() < 1e-20);
    assert!((nb.signal_shot_a2 / (2.0 * q * m * m * f * resp * p * b) - 1.0).abs() < 1e-12);
    assert!((nb.solar_shot_a2 / (2.0 * q * m * m * f * resp * ps * b) - 1.0).abs() < 1e-12);
    assert!((nb.nep_a2 / ((m * resp * r.nep_w_sqrt_hz).powi(2) * b) - 1.0).abs() < 1e-12);
    let snr = nb.signal_current_a.powi(2) / (nb.signal_shot_a2 + nb.solar_shot_a2 + nb.nep_a2);
    assert!((nb.snr() / snr - 1.0).abs() < 1e-12);
    // Limits: shot-noise limited S/N = ℜP / (2qFB), independent of the APD gain;
    // NEP limited S/N = (P / NEP)² / B.
    let shot = Radiometry {
        nep_w_sqrt_hz: 0.0,
        ..r.clone()
    }
    .budget(p, 0.0, b)
    .snr();
    assert!((shot / (resp * p / (2.0 * q * f * b)) - 1.0).abs() < 1e-12);
    let shot_m = Radiometry {
        nep_w_sqrt_hz: 0.0,
        apd_gain: 7.0,
        ..r.clone()
    }
    .budget(p, 0.0, b)
    .snr();
    assert!((shot_m / shot - 1.0).abs() < 1e-12);
    let nep = Radiometry {
        excess_noise_factor: 0.0,
        ..r.clone()
    }
    .budget(p, 0.0, b)
    .snr();
    assert!((nep / ((p / r.nep_w_sqrt_hz).powi(2) / b) - 1.0).abs() < 1e-12);
}

#[test]
fn received_power_follows_lambert_and_inverse_square() {
    let r = Radiometry::default();
    let p = r.received_power_w(0.5, 10.0);
    let a = PI * 0.25 * r.aperture_diameter_m.powi(2);
    assert!((p - r.laser_power_w * 0.5 * a * r.optics_efficiency / (PI * 100.0)).abs() < 1e-18);
    assert!((r.received_power_w(0.5, 20.0) * 4.0 / p - 1.0).abs() < 1e-12);
    assert!((r.received_power_w(0.25, 10.0) * 2.0 / p - 1.0).abs() < 1e-12);
    // Solar background: E Δλ ρ cosθ / π · A · π (ifov/2)² · η; none from the unlit side.
    let ps = r.solar_power_w(0.5, 0.8);
    let omega = PI * (r.receiver_ifov_rad / 2.0).powi(2);
    let expect = r.solar_irradiance_w_m2_nm * r.filter_bandwidth_nm * 0.5 * 0.8 / PI
        * a
        * omega
        * r.optics_efficiency;
    assert!((ps / expect - 1.0).abs() < 1e-12);
    assert_eq!(r.solar_power_w(0.5, -0.3), 0.0);
}

#[test]
fn automatic_mode_selection_follows_the_range_band() {
    let modes = scanner_driver::params::ModulationParams::default().modes();
    let mut s = ModeSelector::new(modes, None).unwrap();
    assert_eq!(s.current().name, "acquisition");
    s.update(Some(900.0));
    assert_eq!(s.current().name, "acquisition");
    s.update(Some(130.0)); // still inside the acquisition band (hysteresis)
    assert_eq!(s.current().name, "acquisition");
    s.update(Some(100.0));
    assert_eq!(s.current().name, "approach");
    s.update(Some(11.0));
    assert_eq!(s.current().name, "approach");
    s.update(Some(5.0));
    assert_eq!(s.current().name, "docking");
    for _ in 0..REACQUIRE_AFTER_FRAMES {
        s.update(None);
    }
    assert_eq!(s.current().name, "acquisition");
    let fixed = ModeSelector::new(
        scanner_driver::params::ModulationParams::default().modes(),
        Some("docking"),
    )
    .unwrap();
    assert_eq!(fixed.current().name, "docking");
    assert!(ModeSelector::new(vec![], None).is_none());
}
