//! Parameters of the matcher (`config/model_matching.yaml`, key `model_matching: ros__parameters:`).

use serde::{Deserialize, Serialize};

/// Every parameter of the model matcher. Angles in radians, lengths in metres.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct MatchParams {
    /// Model library: files `*.yaml` in this directory are loaded (relative paths are resolved against the
    /// working directory by the binary). Default `config/models`.
    pub model_directory: String,
    /// Model ids to use from the directory; empty = all. Default empty.
    pub model_ids: Vec<String>,
    /// Scene surfaces with fewer pixels are ignored. Default 12.
    pub min_surface_pixels: u32,
    /// At most this many scene surfaces (the largest by area) enter the interpretation tree. Default 8.
    pub max_scene_surfaces: usize,
    /// Minimum number of scene surfaces matched to model faces for a hypothesis. Default 2.
    pub min_matched_surfaces: usize,
    /// Tolerance on the angle between two surface normals (or axes) beyond its measured uncertainty
    /// [rad]. Default 0.07 (4 deg).
    pub normal_angle_tolerance_rad: f64,
    /// Tolerance on distances between surfaces (centroid-to-plane ranges, offsets) [m]. Default 0.08.
    pub distance_tolerance_m: f64,
    /// A scene surface may be at most this factor larger than the model face it is matched to
    /// (segmentation spill-over at edges) [-]. Default 1.3.
    pub area_tolerance_factor: f64,
    /// Relative tolerance on cylinder and sphere radii [-]. Default 0.25.
    pub radius_tolerance_factor: f64,
    /// Whether a roof edge of the scene must be a model edge of the same convexity. Default true.
    pub use_edge_constraints: bool,
    /// Cap on complete interpretations evaluated per model (the tree is depth first, best-first
    /// ordered). Default 512.
    pub max_hypotheses_per_model: usize,
    /// Cap on interpretation-tree nodes expanded per model (guards the worst case). Default 20000.
    pub max_tree_nodes_per_model: usize,
    /// Hypotheses per model screened by a quick verification (`screening_samples` pixels) against the
    /// range points, best feature-level rank first; the screening decides which are verified in full
    /// (feature-level ranks are ties whenever several interpretations explain the same surfaces).
    /// Default 48.
    pub screened_hypotheses_per_model: usize,
    /// Pixels sampled by the quick screening verification. Default 160.
    pub screening_samples: usize,
    /// Starts over a full turn about a rotation the feature fit leaves free (1σ above 0.2 rad: a
    /// strut whose end fittings were not segmented), verified on the range points in acquisition;
    /// 1 = only the fit's own start; at most 360. Default 16 (22.5° apart).
    pub free_rotation_starts: usize,
    /// Hypotheses per model verified against the range points in full (after the screening).
    /// Default 8.
    pub verified_hypotheses_per_model: usize,
    /// Gauss-Newton iterations of the pose refinement, [1, 100]. Default 10 (it converges in
    /// 3-5 on the benchmark scenes).
    pub refinement_iterations: usize,
    /// Floor on the 1-sigma uncertainty of a scene plane normal used by the fit [rad]. Default 0.002.
    pub min_normal_sigma_rad: f64,
    /// Floor on the 1-sigma uncertainty of a scene plane offset / point used by the fit [m]. Default 0.003.
    pub min_offset_sigma_m: f64,
    /// Refine the pose by point-to-plane least squares on the verified range points. Default true.
    pub refine_with_range_points: bool,
    /// Approximate number of range pixels sampled for verification per hypothesis. Default 1500.
    pub verification_samples: usize,
    /// Range agreement tolerance for an inlier: `range_tolerance_m + range_tolerance_fraction * range`
    /// [m]. Default 0.05.
    pub range_tolerance_m: f64,
    /// Range-proportional part of the inlier tolerance [-]. Default 0.002.
    pub range_tolerance_fraction: f64,
    /// Weight of a predicted surface where the scanner got no return (dark surface or gating) relative to
    /// a see-through violation [0..1]. Default 0.5.
    pub missing_return_weight: f64,
    /// Minimum score of the best model for a match [0..1]. Default 0.5.
    pub min_score: f64,
    /// Minimum inlier fraction of the range points for a match [0..1]. Default 0.5.
    pub min_inlier_fraction: f64,
    /// Tracking: gate on the angle between a predicted model normal and a scene normal [rad].
    /// Default 0.15.
    pub tracking_angle_gate_rad: f64,
    /// Tracking: gate on the distance between a predicted model plane and a scene centroid [m].
    /// Default 0.3.
    pub tracking_distance_gate_m: f64,
    /// Tracking: fall back to an exhaustive acquisition when the seeded search fails. Default true.
    pub tracking_fallback_to_acquisition: bool,
    /// Tracking: a prediction older than this is ignored and the matcher acquires [s]. Default 2.0.
    pub tracking_max_prediction_age_s: f64,
    /// Two poses closer than this (rotation) are one hypothesis / one symmetric copy [rad]. Default 0.05.
    pub duplicate_pose_angle_rad: f64,
    /// Two poses closer than this (translation) are one hypothesis [m]. Default 0.1.
    pub duplicate_pose_distance_m: f64,
    /// Minimum angle between the edges of a feature-point triangle (three-point construction) [rad].
    /// Default 0.05.
    pub min_triangle_angle_rad: f64,
    /// Honest covariance: number of verification samples whose range errors are correlated (mixed
    /// pixels along segmentation boundaries and edges act on patches, not on single pixels). The
    /// point-to-plane information (noise scale from the median absolute residual) is divided by it,
    /// i.e. the fit counts `N_eff = N / point_fit_correlation_samples` independent samples [-, >= 1].
    /// Default 1 (independent samples: the median-absolute-residual scale leaves out the mixed pixels
    /// whose correlated errors the old mean-square scale needed 2 for), calibrated with fts_eval after
    /// the scan-motion de-skew and the 0.5 mm mesh (2026-12-16, 30 s: single-frame NEES median
    /// docking_approach 4.3, docking_demo 4.5, fast_tumble 5.7, strut_retrieval 3.8, hemisphere_sweep
    /// 4.5, wide_bearing 6.4; honest 5.35).
    pub point_fit_correlation_samples: f64,
    /// Honest covariance: 1-sigma model-error floor on each position axis, added to the fit covariance
    /// (mesh/model mismatch that no number of samples averages away) [m]. Default 0: with the de-skew
    /// and the 0.5 mm verification mesh the simulated scenarios show no error the fit does not
    /// explain (a 0.2 mm floor already makes hemisphere_sweep's NEES 0.5). Set it to the real target's
    /// model mismatch.
    pub pose_position_floor_m: f64,
    /// Range-proportional part of the position floor: `pose_position_floor_m +
    /// pose_position_floor_fraction * range` (beam footprint) [-]. Default 0 (no range trend in the
    /// simulated scenarios at 5-90 m).
    pub pose_position_floor_fraction: f64,
    /// Honest covariance: 1-sigma model-error floor on each rotation axis, added to the fit covariance
    /// [rad]. Default 0 (as `pose_position_floor_m`: nothing left to cover in simulation once the
    /// scan-motion tilt, which the old 0.0003 partly covered, is de-skewed).
    pub pose_attitude_floor_rad: f64,
    /// Scan motion without a prediction (acquisition, nothing to de-skew with): each component of the
    /// target's velocity relative to the scanner is taken as uniform in ± this [m/s], and the pose
    /// error it causes during the scan ([`crate::deskew::residual_covariance`]) is added to the
    /// reported covariance. With a prediction the points are de-skewed and only the prediction's
    /// velocity uncertainty is added. Default 0.7 (docking_demo's 30 s glideslope closes at 0.67 m/s
    /// at 20 m; the slowest scenarios at 0.05 m/s are over-covered, which costs acquisition frames
    /// only). 0 disables the term.
    pub acquisition_max_relative_speed_m_s: f64,
    /// Coarse centroid measurement of an unresolved target when no model matches (long range).
    pub coarse: crate::coarse::CoarseParams,
}

impl Default for MatchParams {
    fn default() -> Self {
        Self {
            model_directory: "config/models".into(),
            model_ids: Vec::new(),
            min_surface_pixels: 12,
            max_scene_surfaces: 8,
            min_matched_surfaces: 2,
            normal_angle_tolerance_rad: 0.07,
            distance_tolerance_m: 0.08,
            area_tolerance_factor: 1.3,
            radius_tolerance_factor: 0.25,
            use_edge_constraints: true,
            max_hypotheses_per_model: 512,
            max_tree_nodes_per_model: 20_000,
            screened_hypotheses_per_model: 48,
            screening_samples: 160,
            free_rotation_starts: 16,
            verified_hypotheses_per_model: 8,
            refinement_iterations: 10,
            min_normal_sigma_rad: 0.002,
            min_offset_sigma_m: 0.003,
            refine_with_range_points: true,
            verification_samples: 1500,
            range_tolerance_m: 0.05,
            range_tolerance_fraction: 0.002,
            missing_return_weight: 0.5,
            min_score: 0.5,
            min_inlier_fraction: 0.5,
            tracking_angle_gate_rad: 0.15,
            tracking_distance_gate_m: 0.3,
            tracking_fallback_to_acquisition: true,
            tracking_max_prediction_age_s: 2.0,
            duplicate_pose_angle_rad: 0.05,
            duplicate_pose_distance_m: 0.1,
            min_triangle_angle_rad: 0.05,
            point_fit_correlation_samples: 1.0,
            pose_position_floor_m: 0.0,
            pose_position_floor_fraction: 0.0,
            pose_attitude_floor_rad: 0.0,
            acquisition_max_relative_speed_m_s: 0.7,
            coarse: crate::coarse::CoarseParams::default(),
        }
    }
}

/// A parameter outside its allowed range.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("parameter `{name}` = {value} is invalid: must be {allowed}")]
pub struct ParamError {
    /// Parameter name.
    pub name: &'static str,
    /// Offending value, formatted.
    pub value: String,
    /// The allowed range.
    pub allowed: &'static str,
}

impl MatchParams {
    /// Check every parameter against its allowed range.
    ///
    /// # Errors
    /// The first [`ParamError`] found, naming the parameter, its value and the allowed range.
    pub fn validate(&self) -> Result<(), ParamError> {
        fn pos(name: &'static str, v: f64) -> Result<(), ParamError> {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(ParamError {
                    name,
                    value: v.to_string(),
                    allowed: "finite and > 0",
                })
            }
        }
        fn nonneg(name: &'static str, v: f64) -> Result<(), ParamError> {
            if v.is_finite() && v >= 0.0 {
                Ok(())
            } else {
                Err(ParamError {
                    name,
                    value: v.to_string(),
                    allowed: "finite and >= 0",
                })
            }
        }
        fn unit(name: &'static str, v: f64) -> Result<(), ParamError> {
            if (0.0..=1.0).contains(&v) {
                Ok(())
            } else {
                Err(ParamError {
                    name,
                    value: v.to_string(),
                    allowed: "in [0, 1]",
                })
            }
        }
        fn at_least(
            name: &'static str,
            v: usize,
            min: usize,
            allowed: &'static str,
        ) -> Result<(), ParamError> {
            if v >= min {
                Ok(())
            } else {
                Err(ParamError {
                    name,
                    value: v.to_string(),
                    allowed,
                })
            }
        }
        if self.model_directory.trim().is_empty() {
            return Err(ParamError {
                name: "model_directory",
                value: "\"\"".into(),
                allowed: "a non-empty path",
            });
        }
        at_least("max_scene_surfaces", self.max_scene_surfaces, 1, ">= 1")?;
        if self.max_scene_surfaces > 16 {
            return Err(ParamError {
                name: "max_scene_surfaces",
                value: self.max_scene_surfaces.to_string(),
                allowed: "<= 16 (the interpretation tree grows exponentially)",
            });
        }
        at_least("min_matched_surfaces", self.min_matched_surfaces, 1, ">= 1")?;
        if self.min_matched_surfaces > self.max_scene_surfaces {
            return Err(ParamError {
                name: "min_matched_surfaces",
                value: self.min_matched_surfaces.to_string(),
                allowed: "<= max_scene_surfaces",
            });
        }
        pos(
            "normal_angle_tolerance_rad",
            self.normal_angle_tolerance_rad,
        )?;
        if self.normal_angle_tolerance_rad >= std::f64::consts::FRAC_PI_2 {
            return Err(ParamError {
                name: "normal_angle_tolerance_rad",
                value: self.normal_angle_tolerance_rad.to_string(),
                allowed: "in (0, pi/2)",
            });
        }
        pos("distance_tolerance_m", self.distance_tolerance_m)?;
        if !(self.area_tolerance_factor.is_finite() && self.area_tolerance_factor >= 1.0) {
            return Err(ParamError {
                name: "area_tolerance_factor",
                value: self.area_tolerance_factor.to_string(),
                allowed: "finite and >= 1",
            });
        }
        unit("radius_tolerance_factor", self.radius_tolerance_factor)?;
        at_least(
            "max_hypotheses_per_model",
            self.max_hypotheses_per_model,
            1,
            ">= 1",
        )?;
        at_least(
            "max_tree_nodes_per_model",
            self.max_tree_nodes_per_model,
            1,
            ">= 1",
        )?;
        at_least(
            "screened_hypotheses_per_model",
            self.screened_hypotheses_per_model,
            1,
            ">= 1",
        )?;
        at_least("screening_samples", self.screening_samples, 16, ">= 16")?;
        // Every start is verified: finer than a degree only costs time.
        if !(1..=360).contains(&self.free_rotation_starts) {
            return Err(ParamError {
                name: "free_rotation_starts",
                value: self.free_rotation_starts.to_string(),
                allowed: "in [1, 360]",
            });
        }
        at_least(
            "verified_hypotheses_per_model",
            self.verified_hypotheses_per_model,
            1,
            ">= 1",
        )?;
        if !(1..=100).contains(&self.refinement_iterations) {
            return Err(ParamError {
                name: "refinement_iterations",
                value: self.refinement_iterations.to_string(),
                allowed: "in [1, 100]",
            });
        }
        pos("min_normal_sigma_rad", self.min_normal_sigma_rad)?;
        pos("min_offset_sigma_m", self.min_offset_sigma_m)?;
        at_least(
            "verification_samples",
            self.verification_samples,
            16,
            ">= 16",
        )?;
        pos("range_tolerance_m", self.range_tolerance_m)?;
        nonneg("range_tolerance_fraction", self.range_tolerance_fraction)?;
        unit("missing_return_weight", self.missing_return_weight)?;
        unit("min_score", self.min_score)?;
        unit("min_inlier_fraction", self.min_inlier_fraction)?;
        pos("tracking_angle_gate_rad", self.tracking_angle_gate_rad)?;
        pos("tracking_distance_gate_m", self.tracking_distance_gate_m)?;
        pos(
            "tracking_max_prediction_age_s",
            self.tracking_max_prediction_age_s,
        )?;
        pos("duplicate_pose_angle_rad", self.duplicate_pose_angle_rad)?;
        self.coarse.validate()?;
        pos("duplicate_pose_distance_m", self.duplicate_pose_distance_m)?;
        pos("min_triangle_angle_rad", self.min_triangle_angle_rad)?;
        if !(self.point_fit_correlation_samples >= 1.0
            && self.point_fit_correlation_samples.is_finite())
        {
            return Err(ParamError {
                name: "point_fit_correlation_samples",
                value: self.point_fit_correlation_samples.to_string(),
                allowed: ">= 1 and finite",
            });
        }
        nonneg("pose_position_floor_m", self.pose_position_floor_m)?;
        nonneg(
            "pose_position_floor_fraction",
            self.pose_position_floor_fraction,
        )?;
        nonneg("pose_attitude_floor_rad", self.pose_attitude_floor_rad)?;
        nonneg(
            "acquisition_max_relative_speed_m_s",
            self.acquisition_max_relative_speed_m_s,
        )?;
        Ok(())
    }

    /// Parse the `model_matching: ros__parameters:` section of a YAML parameter file.
    ///
    /// # Errors
    /// YAML syntax, unknown keys or an invalid value ([`crate::MatchError::Params`]).
    pub fn from_ros_yaml(text: &str) -> Result<Self, crate::MatchError> {
        #[derive(Deserialize)]
        #[serde(deny_unknown_fields)]
        #[allow(non_snake_case)]
        struct Node {
            ros__parameters: MatchParams,
        }
        #[derive(Deserialize)]
        #[serde(deny_unknown_fields)]
        struct File {
            model_matching: Node,
        }
        let file: File = serde_yaml_ng::from_str(text)
            .map_err(|e| crate::MatchError::ParamsYaml(e.to_string()))?;
        file.model_matching.ros__parameters.validate()?;
        Ok(file.model_matching.ros__parameters)
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_valid() {
        MatchParams::default().validate().unwrap();
    }

    #[test]
    fn shipped_config_parses_and_equals_defaults() {
        let text = include_str!("../../../config/model_matching.yaml");
        let p = MatchParams::from_ros_yaml(text).unwrap();
        assert_eq!(p, MatchParams::default());
    }

    #[test]
    fn invalid_values_are_named() {
        let p = MatchParams {
            min_score: 1.5,
            ..Default::default()
        };
        let e = p.validate().unwrap_err();
        assert_eq!(e.name, "min_score");
        assert!(
            e.to_string().contains("1.5") && e.to_string().contains("[0, 1]"),
            "{e}"
        );
        let p = MatchParams {
            normal_angle_tolerance_rad: f64::NAN,
            ..Default::default()
        };
        assert_eq!(p.validate().unwrap_err().name, "normal_angle_tolerance_rad");
        let p = MatchParams {
            max_scene_surfaces: 40,
            ..Default::default()
        };
        assert_eq!(p.validate().unwrap_err().name, "max_scene_surfaces");
        for bad in [0, 361] {
            let p = MatchParams {
                free_rotation_starts: bad,
                ..Default::default()
            };
            assert_eq!(p.validate().unwrap_err().name, "free_rotation_starts");
        }
    }

    #[test]
    fn unknown_keys_and_bad_yaml_are_rejected() {
        let e =
            MatchParams::from_ros_yaml("model_matching:\n  ros__parameters:\n    min_scroe: 0.5\n")
                .unwrap_err();
        assert!(e.to_string().contains("min_scroe"), "{e}");
        assert!(MatchParams::from_ros_yaml("model_matching: [").is_err());
        let e = MatchParams::from_ros_yaml(
            "model_matching:\n  ros__parameters:\n    min_score: -1.0\n",
        )
        .unwrap_err();
        assert!(e.to_string().contains("min_score"), "{e}");
    }

    #[test]
    fn refinement_iterations_are_bounded() {
        for (n, ok) in [
            (0, false),
            (1, true),
            (100, true),
            (101, false),
            (1_000_000_000, false),
        ] {
            let p = MatchParams {
                refinement_iterations: n,
                ..MatchParams::default()
            };
            let r = p.validate();
            assert_eq!(r.is_ok(), ok, "{n}: {r:?}");
            if let Err(e) = r {
                assert_eq!(
                    (e.name, e.allowed),
                    ("refinement_iterations", "in [1, 100]")
                );
            }
        }
    }
}
