//! The two-mirror raster: the angular model and per-pixel timing of a frame (`ScanInfo.msg`).
//!
//! The slow (elevation) mirror steps rows top to bottom; the fast (azimuth) mirror sweeps each row
//! left to right in `line_duty` of the row period, then flies back. Pixel (i, j) is measured at
//! `stamp + row_time_offset_s[i] + column_time_offset_s[j]`, `stamp` being the mid time of the scan.

use crate::params::ScannerParams;

/// Angles and times of every row and column.
#[derive(Debug, Clone, PartialEq)]
pub struct Raster {
    /// Columns.
    pub width: usize,
    /// Rows.
    pub height: usize,
    /// Azimuth of each column \[rad\], positive right, increasing with j.
    pub column_azimuth_rad: Vec<f64>,
    /// Elevation of each row \[rad\], positive up, row 0 at the top.
    pub row_elevation_rad: Vec<f64>,
    /// Start of row i relative to the mid-scan stamp \[s\].
    pub row_time_offset_s: Vec<f64>,
    /// Time of column j within a row \[s\] (centre of its dwell).
    pub column_time_offset_s: Vec<f64>,
    /// Row period \[s\].
    pub row_period_s: f64,
    /// Dwell time of one pixel \[s\].
    pub dwell_s: f64,
    /// Duration of the scan (height × row period) \[s\].
    pub scan_duration_s: f64,
    /// Frame period \[s\].
    pub frame_period_s: f64,
    sin_az: Vec<f64>,
    cos_az: Vec<f64>,
    sin_el: Vec<f64>,
    cos_el: Vec<f64>,
}

impl Raster {
    /// The raster of validated parameters.
    pub fn new(p: &ScannerParams) -> Raster {
        let (w, h) = (p.width as usize, p.height as usize);
        let frame_period_s = 1.0 / p.frame_rate_hz;
        let scan_duration_s = frame_period_s * p.scan_duty;
        let row_period_s = scan_duration_s / h as f64;
        let dwell_s = row_period_s * p.line_duty / w as f64;
        let column_azimuth_rad: Vec<f64> = (0..w)
            .map(|j| -0.5 * p.fov_azimuth_rad + (j as f64 + 0.5) * p.fov_azimuth_rad / w as f64)
            .collect();
        let row_elevation_rad: Vec<f64> = (0..h)
            .map(|i| 0.5 * p.fov_elevation_rad - (i as f64 + 0.5) * p.fov_elevation_rad / h as f64)
            .collect();
        Raster {
            width: w,
            height: h,
            row_time_offset_s: (0..h)
                .map(|i| i as f64 * row_period_s - 0.5 * scan_duration_s)
                .collect(),
            column_time_offset_s: (0..w).map(|j| (j as f64 + 0.5) * dwell_s).collect(),
            row_period_s,
            dwell_s,
            scan_duration_s,
            frame_period_s,
            sin_az: column_azimuth_rad.iter().map(|a| a.sin()).collect(),
            cos_az: column_azimuth_rad.iter().map(|a| a.cos()).collect(),
            sin_el: row_elevation_rad.iter().map(|a| a.sin()).collect(),
            cos_el: row_elevation_rad.iter().map(|a| a.cos()).collect(),
            column_azimuth_rad,
            row_elevation_rad,
        }
    }

    /// Unit look direction of pixel (i, j) in the optical frame:
    /// `[cos el sin az, −sin el, cos el cos az]`.
    #[inline]
    pub fn direction(&self, i: usize, j: usize) -> nalgebra::Vector3<f64> {
        nalgebra::Vector3::new(
            self.cos_el[i] * self.sin_az[j],
            -self.sin_el[i],
            self.cos_el[i] * self.cos_az[j],
        )
    }

    /// Time of pixel (i, j) relative to the stamp \[s\].
    #[inline]
    pub fn pixel_time_offset_s(&self, i: usize, j: usize) -> f64 {
        self.row_time_offset_s[i] + self.column_time_offset_s[j]
    }
}
