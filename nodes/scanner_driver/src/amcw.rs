//! AMCW (phase-shift) ranging physics, section 3 of the ERIM 1988 paper.
//!
//! * Phase shift of the return: φ = 4π f R / c, measured modulo 2π.
//! * Ambiguity interval: Ra = c / 2f; a single frequency folds every range into [0, Ra).
//! * Two frequencies f(1), f(2) beat: Ra(B) = Ra(1) Ra(2) / |Ra(1) − Ra(2)|; the phase difference
//!   φ(1) − φ(2) measures the range coarsely over Ra(B), which picks the fold of the fine
//!   (higher-frequency) measurement ([`unwrap_two_frequency`]).
//! * S/N = I_sg² / (I_shl² + I_ss² + I_nep²) ([`NoiseBudget::snr`]); phase noise σ_φ = 1/√(S/N) \[rad\];
//!   range noise σ_R = (Ra / 2π) σ_φ with Ra of the finest frequency.

use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

/// Speed of light in vacuum \[m/s\].
pub const SPEED_OF_LIGHT_M_S: f64 = 299_792_458.0;
/// Elementary charge \[C\].
pub const ELEMENTARY_CHARGE_C: f64 = 1.602_176_634e-19;

/// Ambiguity interval Ra = c / 2f \[m\] of modulation frequency `f_hz`.
pub fn ambiguity_interval_m(f_hz: f64) -> f64 {
    SPEED_OF_LIGHT_M_S / (2.0 * f_hz)
}

/// Beat ambiguity interval Ra(B) = Ra(1) Ra(2) / |Ra(1) − Ra(2)| \[m\] (infinite for equal intervals).
pub fn beat_interval_m(ra1_m: f64, ra2_m: f64) -> f64 {
    ra1_m * ra2_m / (ra1_m - ra2_m).abs()
}

/// Phase shift 4π f R / c wrapped to [0, 2π) \[rad\].
pub fn phase_rad(range_m: f64, f_hz: f64) -> f64 {
    wrap_2pi(4.0 * PI * f_hz * range_m / SPEED_OF_LIGHT_M_S)
}

/// Wrap an angle to [0, 2π).
#[inline]
pub fn wrap_2pi(x: f64) -> f64 {
    // floor-based (cheaper than fmod); exact for the phases of ranges up to the km scale.
    let w = x - 2.0 * PI * (x * (0.5 / PI)).floor();
    if (0.0..2.0 * PI).contains(&w) {
        w
    } else {
        x.rem_euclid(2.0 * PI) % (2.0 * PI)
    }
}

/// Range \[m\] in [0, Ra) from a phase measured at frequency `f_hz`.
pub fn range_from_phase_m(phase_rad: f64, f_hz: f64) -> f64 {
    ambiguity_interval_m(f_hz) * wrap_2pi(phase_rad) / (2.0 * PI)
}

/// Unwrap two phase measurements: returns a range in [0, Ra(B)) with the precision of the
/// higher frequency. `phase_fine` is measured at `f_fine_hz` (the higher frequency), `phase_coarse`
/// at `f_coarse_hz`.
///
/// The beat phase φ_f − φ_c = 2π R / Ra(B) gives the coarse range R_B; the fine range is the fold
/// R_f + k Ra_f nearest to R_B. Correct while the beat-range error stays below Ra_f / 2.
pub fn unwrap_two_frequency(
    phase_fine: f64,
    f_fine_hz: f64,
    phase_coarse: f64,
    f_coarse_hz: f64,
) -> f64 {
    let ra_f = ambiguity_interval_m(f_fine_hz);
    let ra_b = beat_interval_m(ra_f, ambiguity_interval_m(f_coarse_hz));
    let r_beat = ra_b * wrap_2pi(phase_fine - phase_coarse) / (2.0 * PI);
    let r_fine = ra_f * wrap_2pi(phase_fine) / (2.0 * PI);
    let k = ((r_beat - r_fine) / ra_f).round();
    let r = r_fine + k * ra_f;
    if r < 0.0 {
        r + ra_b
    } else if r >= ra_b {
        r - ra_b
    } else {
        r
    }
}

/// One programmable modulation mode.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ModulationMode {
    /// Mode name, e.g. `acquisition`, `approach`, `docking`.
    pub name: String,
    /// One or two modulation frequencies \[Hz\]; with two, the higher sets the precision and the beat
    /// sets the unambiguous interval.
    pub frequencies_hz: Vec<f64>,
    /// Lower end of the range band this mode serves \[m\] (automatic selection).
    pub band_min_m: f64,
    /// Upper end of the range band this mode serves \[m\] (automatic selection).
    pub band_max_m: f64,
}

impl ModulationMode {
    /// The frequency that sets the range precision (the highest) \[Hz\].
    pub fn fine_frequency_hz(&self) -> f64 {
        self.frequencies_hz.iter().copied().fold(0.0, f64::max)
    }

    /// Ambiguity interval of every frequency \[m\].
    pub fn ambiguity_intervals_m(&self) -> Vec<f64> {
        self.frequencies_hz
            .iter()
            .map(|f| ambiguity_interval_m(*f))
            .collect()
    }

    /// Unambiguous interval \[m\]: Ra for one frequency, Ra(B) for two.
    pub fn unambiguous_interval_m(&self) -> f64 {
        match self.frequencies_hz.as_slice() {
            [f] => ambiguity_interval_m(*f),
            [a, b] => beat_interval_m(ambiguity_interval_m(*a), ambiguity_interval_m(*b)),
            _ => f64::NAN,
        }
    }

    /// Ambiguity interval of the fine frequency \[m\] (σ_R = Ra_fine σ_φ / 2π).
    pub fn fine_interval_m(&self) -> f64 {
        ambiguity_interval_m(self.fine_frequency_hz())
    }

    /// Simulate the measurement: noisy phases (σ_φ each, from the standard-normal draws `n1`, `n2`)
    /// wrapped as the phase meter does, then folded or unwrapped. Returns the measured range \[m\].
    pub fn measure(&self, range_m: f64, sigma_phase_rad: f64, n1: f64, n2: f64) -> f64 {
        match self.frequencies_hz.as_slice() {
            [f] => range_from_phase_m(phase_rad(range_m, *f) + sigma_phase_rad * n1, *f),
            [a, b] => {
                let (ff, fc) = if a >= b { (*a, *b) } else { (*b, *a) };
                let pf = wrap_2pi(phase_rad(range_m, ff) + sigma_phase_rad * n1);
                let pc = wrap_2pi(phase_rad(range_m, fc) + sigma_phase_rad * n2);
                unwrap_two_frequency(pf, ff, pc, fc)
            }
            _ => f64::NAN,
        }
    }
}

/// The modulation table with automatic selection by range band.
#[derive(Debug, Clone, PartialEq)]
pub struct ModeSelector {
    modes: Vec<ModulationMode>,
    current: usize,
    fixed: bool,
    frames_without_return: u32,
}

/// Frames without any valid return after which automatic selection falls back to the widest mode.
pub const REACQUIRE_AFTER_FRAMES: u32 = 5;

impl ModeSelector {
    /// `fixed`: a mode name to always use, or `None` for automatic selection (start in the mode with
    /// the largest unambiguous interval, as for acquisition).
    pub fn new(modes: Vec<ModulationMode>, fixed: Option<&str>) -> Option<ModeSelector> {
        if modes.is_empty() {
            return None;
        }
        let (current, is_fixed) = match fixed {
            Some(name) => (modes.iter().position(|m| m.name == name)?, true),
            None => (Self::widest(&modes), false),
        };
        Some(ModeSelector {
            modes,
            current,
            fixed: is_fixed,
            frames_without_return: 0,
        })
    }

    fn widest(modes: &[ModulationMode]) -> usize {
        let mut best = 0;
        for (k, m) in modes.iter().enumerate() {
            if m.unambiguous_interval_m() > modes[best].unambiguous_interval_m() {
                best = k;
            }
        }
        best
    }

    /// The mode for the next frame.
    pub fn current(&self) -> &ModulationMode {
        &self.modes[self.current]
    }

    /// All modes.
    pub fn modes(&self) -> &[ModulationMode] {
        &self.modes
    }

    /// Update after a frame from its median valid range (`None` without any valid return): keep the
    /// current mode while the median stays in its band (hysteresis through overlapping bands), else
    /// switch to the finest mode whose band holds it.
    pub fn update(&mut self, median_range_m: Option<f64>) {
        if self.fixed {
            return;
        }
        let Some(r) = median_range_m else {
            self.frames_without_return += 1;
            if self.frames_without_return >= REACQUIRE_AFTER_FRAMES {
                self.current = Self::widest(&self.modes);
            }
            return;
        };
        self.frames_without_return = 0;
        let cur = &self.modes[self.current];
        if r >= cur.band_min_m && r <= cur.band_max_m {
            return;
        }
        let mut best: Option<usize> = None;
        for (k, m) in self.modes.iter().enumerate() {
            if r >= m.band_min_m
                && r <= m.band_max_m
                && best.is_none_or(|b| m.fine_interval_m() < self.modes[b].fine_interval_m())
            {
                best = Some(k);
            }
        }
        self.current = best.unwrap_or_else(|| Self::widest(&self.modes));
    }
}

/// Link-budget and detector parameters (documented with defaults in `config/scanner_driver.yaml`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct Radiometry {
    /// Mean modulated laser power leaving the scanner \[W\].
    pub laser_power_w: f64,
    /// Receiver aperture diameter \[m\].
    pub aperture_diameter_m: f64,
    /// Transmission of the receive optics including the 820 nm filter, 0..1.
    pub optics_efficiency: f64,
    /// Detector responsivity at 820 nm (unity gain) \[A/W\].
    pub responsivity_a_w: f64,
    /// Avalanche photodiode gain M (cancels in S/N; kept for the currents' magnitude).
    pub apd_gain: f64,
    /// APD excess noise factor F (multiplies both shot-noise terms).
    pub excess_noise_factor: f64,
    /// Detector noise-equivalent power, referred to the optical input \[W/√Hz\].
    pub nep_w_sqrt_hz: f64,
    /// Noise bandwidth of the phase measurement \[Hz\]; 0 means half the pixel rate (1 / 2 dwell time).
    pub noise_bandwidth_hz: f64,
    /// Solar spectral irradiance at 820 nm \[W/m²/nm\] (AM0 ≈ 1.0); 0 for eclipse.
    pub solar_irradiance_w_m2_nm: f64,
    /// Optical band-pass filter width \[nm\].
    pub filter_bandwidth_nm: f64,
    /// Full angle of the receiver's instantaneous field of view \[rad\].
    pub receiver_ifov_rad: f64,
}

impl Default for Radiometry {
    fn default() -> Self {
        Radiometry {
            laser_power_w: 1.0,
            aperture_diameter_m: 0.15,
            optics_efficiency: 0.5,
            responsivity_a_w: 0.5,
            apd_gain: 50.0,
            excess_noise_factor: 4.0,
            nep_w_sqrt_hz: 5e-14,
            noise_bandwidth_hz: 0.0,
            solar_irradiance_w_m2_nm: 1.0,
            filter_bandwidth_nm: 10.0,
            receiver_ifov_rad: 2e-3,
        }
    }
}

/// Noise terms of one return \[A²\] and the resulting S/N.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NoiseBudget {
    /// Signal current I_sg \[A\].
    pub signal_current_a: f64,
    /// Signal shot noise I_shl² \[A²\].
    pub signal_shot_a2: f64,
    /// Solar-background shot noise I_ss² \[A²\].
    pub solar_shot_a2: f64,
    /// Detector NEP noise I_nep² \[A²\].
    pub nep_a2: f64,
}

impl NoiseBudget {
    /// S/N = I_sg² / (I_shl² + I_ss² + I_nep²) (power ratio).
    pub fn snr(&self) -> f64 {
        self.signal_current_a * self.signal_current_a
            / (self.signal_shot_a2 + self.solar_shot_a2 + self.nep_a2)
    }
}

/// Phase noise σ_φ = 1/√(S/N) \[rad\].
pub fn sigma_phase_rad(snr: f64) -> f64 {
    1.0 / snr.sqrt()
}

/// Range noise σ_R = (Ra / 2π) σ_φ \[m\].
pub fn sigma_range_m(ra_m: f64, snr: f64) -> f64 {
    ra_m / (2.0 * PI) * sigma_phase_rad(snr)
}

impl Radiometry {
    /// Receiver collecting area \[m²\].
    pub fn aperture_area_m2(&self) -> f64 {
        PI * 0.25 * self.aperture_diameter_m * self.aperture_diameter_m
    }

    /// Received laser power from a Lambertian surface \[W\]:
    /// P_r = P_t ρ cos θ_i A_r η / (π R²), or with a retro-reflector gain g in place of ρ cos θ_i.
    pub fn received_power_w(&self, apparent_reflectance: f64, range_m: f64) -> f64 {
        self.laser_power_w * apparent_reflectance * self.aperture_area_m2() * self.optics_efficiency
            / (PI * range_m * range_m)
    }

    /// Solar background collected from a sunlit Lambertian surface \[W\]:
    /// P_s = E_λ Δλ ρ cos θ_sun / π · A_r · Ω_ifov · η, with Ω_ifov = π (ifov/2)².
    pub fn solar_power_w(&self, reflectivity: f64, cos_sun: f64) -> f64 {
        let omega = PI * 0.25 * self.receiver_ifov_rad * self.receiver_ifov_rad;
        self.solar_irradiance_w_m2_nm * self.filter_bandwidth_nm * reflectivity * cos_sun.max(0.0)
            / PI
            * self.aperture_area_m2()
            * omega
            * self.optics_efficiency
    }

    /// Noise terms for received signal and background powers \[W\] in noise bandwidth `b_hz`:
    /// I_sg = M ℜ P_r; I_shl² = 2 q M² F ℜ P_r B; I_ss² = 2 q M² F ℜ P_s B; I_nep² = (M ℜ NEP)² B.
    pub fn budget(&self, p_signal_w: f64, p_solar_w: f64, b_hz: f64) -> NoiseBudget {
        let (m, r, f, q) = (
            self.apd_gain,
            self.responsivity_a_w,
            self.excess_noise_factor,
            ELEMENTARY_CHARGE_C,
        );
        NoiseBudget {
            signal_current_a: m * r * p_signal_w,
            signal_shot_a2: 2.0 * q * m * m * f * r * p_signal_w * b_hz,
            solar_shot_a2: 2.0 * q * m * m * f * r * p_solar_w * b_hz,
            nep_a2: (m * r * self.nep_w_sqrt_hz).powi(2) * b_hz,
        }
    }
}
