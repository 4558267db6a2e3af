//! Parameters of the segmentation (the struct `ros2 param` shows, loaded from
//! `config/segmentation.yaml`).

use crate::SegmentationError;
use serde::{Deserialize, Serialize};

/// Every tunable of VISTA phases 1 and 2. Defaults are those of `config/segmentation.yaml`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct SegmentationParams {
    /// Half size of the local plane-fit window [px]: the window is (2h+1)x(2h+1). Default 2.
    pub window_radius_px: u32,
    /// Angular half size of the local plane-fit window [rad]: the window spans at least this
    /// angle either side of the pixel, so that it covers the same metric footprint whatever the
    /// resolution (at 640x480 over the scanner's 20 deg field the noise would otherwise swamp a
    /// 5x5 window). Per axis the radius is `max(window_radius_px, round(this / pixel pitch))`,
    /// at most 7 px. 0 disables the scaling. Default 0.0027 (2 px at the default scanner's
    /// 1.36 mrad pitch).
    pub window_half_angle_rad: f64,
    /// Side of the cells of phase 1's fast path [px]: a cell whose block (the cell grown by
    /// the window radius) is all valid, jump-free and one plane within noise has all its pixels
    /// flat with that plane, without a fit per pixel (CAPE-style); the other cells' pixels are
    /// fitted one by one. 0 fits every pixel. Default 8.
    pub cell_size_px: u32,
    /// Fewest valid points in a (2h+1)^2 window for a local plane estimate; a valid pixel with
    /// fewer is a step (its range jumps to "no return"). A window enlarged by
    /// `window_half_angle_rad` needs proportionally more. Default 9.
    pub min_window_points: u32,
    /// A pixel is flat when the mean squared residual of its window's plane fit is at most this
    /// multiple of the variance the range-noise model predicts along the normal. Default 3.0.
    pub flat_residual_factor: f64,
    /// Noise floor added to every predicted point-to-surface sigma [m] (quantisation, model
    /// error). Default 0.001.
    pub residual_floor_m: f64,
    /// Steepest incidence angle still treated as a continuous surface [rad]: neighbouring ranges
    /// differing by more than `r * pixel_angle * tan(max_incidence_angle_rad)` are a step.
    /// Default 1.40 (80 deg).
    pub max_incidence_angle_rad: f64,
    /// A range jump is a step only if it also exceeds this many combined range sigmas.
    /// Default 6.0.
    pub step_jump_sigma_factor: f64,
    /// Smallest range jump that is a step [m]. Default 0.02.
    pub step_min_jump_m: f64,
    /// Largest angle between the local normals of two adjacent flat pixels of one surface [rad].
    /// Default 0.2.
    pub grow_normal_angle_rad: f64,
    /// Largest distance of a neighbour from a pixel's local plane, in predicted sigmas, for the
    /// two to grow into one surface. Default 4.0.
    pub grow_distance_sigma_factor: f64,
    /// A surface model (plane, cylinder, sphere) is accepted when its RMS residual is at most this
    /// multiple of the RMS predicted by the noise model (plus the floor). Default 2.0.
    pub model_accept_factor: f64,
    /// Largest normal angle between two adjacent surfaces that may be merged [rad]; the merged
    /// fit must also be accepted. Default 0.35.
    pub merge_normal_angle_rad: f64,
    /// Try cylinders when a plane does not fit a smooth region (Besl-Jain variable order).
    /// Default true.
    pub fit_cylinders: bool,
    /// Try spheres when neither plane nor cylinder fits. Default true.
    pub fit_spheres: bool,
    /// Try a general quadric (cone, paraboloid such as a dish antenna, ellipsoid, hyperboloid)
    /// when no plane, cylinder or sphere fits; a quadric whose region meets one of its singular
    /// points (a plane pair's crease, a cone's apex) is refused. Default true.
    pub fit_quadrics: bool,
    /// Largest cylinder or sphere radius accepted [m], and largest smallest curvature radius of a
    /// general quadric at its centroid; beyond it a surface is treated as planar pieces.
    /// Default 50.0.
    pub max_curved_radius_m: f64,
    /// A cylinder or sphere is refused for a region whose local normals form two tight groups
    /// [-]: when, for the best split of the normals in two, the larger robust spread of a group
    /// is below this fraction of the distance between the groups' medians. Two tight groups
    /// are two planes meeting at a crease (joined through a few flat pixels across it), which
    /// a curved model fits within noise on a small object (a 0.1 m body at 10 m); the region
    /// is then split into planes. A curved surface's normals sweep continuously: a uniform arc
    /// of a cylinder gives 0.31, a 0.05 m tube at 10 m 0.22; two faces of a 0.1 m cubesat
    /// body at 10 m with 7 mm noise 0.05-0.27, median 0.09, 95 % below 0.19 (measured).
    /// 0 disables. 0..=0.3. Default 0.2.
    pub crease_spread_ratio: f64,
    /// Smallest number of pixels of a surface [px], counted on the final region (its flat core,
    /// merged pieces and the boundary pixels it reclaimed); smaller regions are reported as
    /// noise. Default 30.
    pub min_surface_pixels: u32,
    /// Fewest flat pixels of a smooth component (or of a piece of a split one) that is kept as a
    /// candidate surface [px]: it may merge with neighbours and reclaim boundary pixels, and
    /// becomes a surface only if it then has `min_surface_pixels`. A facet 5-8 px wide has few
    /// flat pixels (the fit window straddles its rims), so judging it by its flat core alone
    /// drops it. Below `min_core_pixels` a component is noise at once. Components smaller than
    /// `min_surface_pixels` are tried as planes only. 3..=min_surface_pixels. Default 10.
    pub min_core_pixels: u32,
    /// How many pixels surfaces grow back into their boundary (non-flat) pixels, with the
    /// `window_radius_px` window; a window enlarged by `window_half_angle_rad` widens the
    /// discontinuity band, and the growth with it. Default 3.
    pub boundary_growth_px: u32,
    /// A boundary pixel joins a surface when within this many predicted sigmas of its fit.
    /// Default 4.0.
    pub boundary_sigma_factor: f64,
    /// Largest run of unlabelled valid pixels between two surfaces that are still adjacent [px].
    /// Default 3.
    pub adjacency_max_gap_px: u32,
    /// Fewest contact pixels for an edge between two surfaces. Default 3.
    pub min_edge_pixels: u32,
    /// Half size of the window in which three surfaces meeting make a vertex [px]. Default 3.
    pub vertex_window_px: u32,
    /// Douglas-Peucker tolerance of the boundary polygon, in image pixels [px]. Default 1.0.
    pub polygon_tolerance_px: f64,
    /// Gauss-Newton iterations of the curved-surface fits. Default 30.
    pub max_fit_iterations: u32,
    /// Node only: frames (stamps) buffered while waiting for all four scanner topics of the same
    /// stamp; the oldest incomplete frame is dropped (and counted) beyond it. Default 8.
    pub max_pending_frames: u32,
}

impl Default for SegmentationParams {
    fn default() -> Self {
        Self {
            window_radius_px: 2,
            window_half_angle_rad: 0.0027,
            cell_size_px: 8,
            min_window_points: 9,
            flat_residual_factor: 3.0,
            residual_floor_m: 0.001,
            max_incidence_angle_rad: 1.40,
            step_jump_sigma_factor: 6.0,
            step_min_jump_m: 0.02,
            grow_normal_angle_rad: 0.2,
            grow_distance_sigma_factor: 4.0,
            model_accept_factor: 2.0,
            merge_normal_angle_rad: 0.35,
            fit_cylinders: true,
            fit_spheres: true,
            fit_quadrics: true,
            max_curved_radius_m: 50.0,
            crease_spread_ratio: 0.2,
            min_surface_pixels: 30,
            min_core_pixels: 10,
            boundary_growth_px: 3,
            boundary_sigma_factor: 4.0,
            adjacency_max_gap_px: 3,
            min_edge_pixels: 3,
            vertex_window_px: 3,
            polygon_tolerance_px: 1.0,
            max_fit_iterations: 30,
            max_pending_frames: 8,
        }
    }
}

fn check_f(
    name: &'static str,
    v: f64,
    ok: bool,
    allowed: &'static str,
) -> Result<(), SegmentationError> {
    if ok && v.is_finite() {
        Ok(())
    } else {
        Err(SegmentationError::Parameter {
            name,
            value: v.to_string(),
            allowed,
        })
    }
}

fn check_u(
    name: &'static str,
    v: u32,
    lo: u32,
    hi: u32,
    allowed: &'static str,
) -> Result<(), SegmentationError> {
    if (lo..=hi).contains(&v) {
        Ok(())
    } else {
        Err(SegmentationError::Parameter {
            name,
            value: v.to_string(),
            allowed,
        })
    }
}

impl SegmentationParams {
    /// Checks every parameter; the error names the first one out of range.
    pub fn validate(&self) -> Result<(), SegmentationError> {
        check_u("window_radius_px", self.window_radius_px, 1, 7, "1..=7")?;
        let n = (2 * self.window_radius_px + 1).pow(2);
        if self.min_window_points < 4 || self.min_window_points > n {
            return Err(SegmentationError::Parameter {
                name: "min_window_points",
                value: self.min_window_points.to_string(),
                allowed: "4..=(2*window_radius_px+1)^2",
            });
        }
        let p = self;
        check_u("cell_size_px", p.cell_size_px, 0, 64, "0..=64")?;
        check_f(
            "window_half_angle_rad",
            p.window_half_angle_rad,
            (0.0..=0.1).contains(&p.window_half_angle_rad),
            "0..=0.1 rad",
        )?;
        check_f(
            "flat_residual_factor",
            p.flat_residual_factor,
            p.flat_residual_factor >= 1.0,
            ">= 1",
        )?;
        check_f(
            "residual_floor_m",
            p.residual_floor_m,
            p.residual_floor_m >= 0.0 && p.residual_floor_m <= 1.0,
            "0..=1 m",
        )?;
        check_f(
            "max_incidence_angle_rad",
            p.max_incidence_angle_rad,
            p.max_incidence_angle_rad > 0.0 && p.max_incidence_angle_rad < 1.5625,
            "(0, 1.5625) rad (below 89.5 deg)",
        )?;
        check_f(
            "step_jump_sigma_factor",
            p.step_jump_sigma_factor,
            p.step_jump_sigma_factor >= 1.0,
            ">= 1",
        )?;
        check_f(
            "step_min_jump_m",
            p.step_min_jump_m,
            p.step_min_jump_m >= 0.0,
            ">= 0 m",
        )?;
        check_f(
            "grow_normal_angle_rad",
            p.grow_normal_angle_rad,
            p.grow_normal_angle_rad > 0.0 && p.grow_normal_angle_rad < 1.5,
            "(0, 1.5) rad",
        )?;
        check_f(
            "grow_distance_sigma_factor",
            p.grow_distance_sigma_factor,
            p.grow_distance_sigma_factor >= 1.0,
            ">= 1",
        )?;
        check_f(
            "model_accept_factor",
            p.model_accept_factor,
            p.model_accept_factor >= 1.0,
            ">= 1",
        )?;
        check_f(
            "merge_normal_angle_rad",
            p.merge_normal_angle_rad,
            p.merge_normal_angle_rad >= 0.0 && p.merge_normal_angle_rad < 1.5,
            "[0, 1.5) rad",
        )?;
        check_f(
            "max_curved_radius_m",
            p.max_curved_radius_m,
            p.max_curved_radius_m > 0.0,
            "> 0 m",
        )?;
        check_f(
            "crease_spread_ratio",
            p.crease_spread_ratio,
            (0.0..=0.3).contains(&p.crease_spread_ratio),
            "0..=0.3",
        )?;
        check_u(
            "min_surface_pixels",
            p.min_surface_pixels,
            3,
            1_000_000,
            "3..=1000000",
        )?;
        if p.min_core_pixels < 3 || p.min_core_pixels > p.min_surface_pixels {
            return Err(SegmentationError::Parameter {
                name: "min_core_pixels",
                value: p.min_core_pixels.to_string(),
                allowed: "3..=min_surface_pixels",
            });
        }
        check_u("boundary_growth_px", p.boundary_growth_px, 0, 16, "0..=16")?;
        check_f(
            "boundary_sigma_factor",
            p.boundary_sigma_factor,
            p.boundary_sigma_factor >= 1.0,
            ">= 1",
        )?;
        check_u(
            "adjacency_max_gap_px",
            p.adjacency_max_gap_px,
            0,
            16,
            "0..=16",
        )?;
        check_u(
            "min_edge_pixels",
            p.min_edge_pixels,
            1,
            100_000,
            "1..=100000",
        )?;
        check_u("vertex_window_px", p.vertex_window_px, 1, 16, "1..=16")?;
        check_f(
            "polygon_tolerance_px",
            p.polygon_tolerance_px,
            p.polygon_tolerance_px >= 0.0,
            ">= 0 px",
        )?;
        check_u(
            "max_fit_iterations",
            p.max_fit_iterations,
            1,
            1000,
            "1..=1000",
        )?;
        check_u("max_pending_frames", p.max_pending_frames, 1, 64, "1..=64")?;
        Ok(())
    }
}
