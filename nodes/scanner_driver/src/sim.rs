//! The simulated scanner: ray casting of the scenario through the raster, with the target pose and
//! platform attitude evaluated at each pixel's time, then the AMCW measurement and noise model.
//!
//! # Ray casting (see `/work/shared/reference/raycast-performance.md`)
//! Each object is triangulated once ([`fts_models::ObjectModel::triangulate`], chord error
//! `chord_error_m`) into a parry3d `TriMesh`; per-triangle normals, plane offsets, labels and
//! reflectivities are precomputed in f64. Every ray is moved into the object's body frame and cast with
//! `cast_local_ray` (SIMD BVH traversal), after a bounding-sphere rejection; the range is then
//! recomputed in f64 against the hit triangle's plane (parry works in f32).
//!
//! # Pose sampling (`pose_sampling`)
//! `per_row_linear`: `body_from_optical` is evaluated exactly at the first and last pixel time of each
//! row and interpolated linearly (origin, and rotation matrix applied to the look direction) in
//! between. Over one row (≈ 0.35 ms at 256×256, 10 Hz) the rotation changes by ω·Δt; the linear
//! interpolation of a rotation errs by ≤ (ω Δt)²/8 rad in direction, i.e. ≤ 2e-10 rad at 6°/s — far
//! below the range noise (tested against `per_pixel` in `tests/physics.rs`). Translation with
//! constant velocity or glideslope is interpolated to the same order.
//!
//! # Measurement model (per pixel)
//! * Apparent reflectance a = ρ cos θ_i (Lambertian), or the gain g of a retro-reflector hit.
//! * P_r = P_t a A_r η / (π R²); solar background P_s from the sunlit facing side (no shadowing
//!   by other parts is modelled); S/N from [`crate::amcw::Radiometry::budget`].
//! * Phases of each modulation tone get independent N(0, σ_φ²) noise, σ_φ = 1/√(S/N) (per-tone S/N);
//!   then folded (one tone) or unwrapped (two tones) as the hardware does: σ_R = Ra_fine σ_φ / 2π.
//! * Reflectance channel: a (1 + σ_φ n), clipped to [0, 1]; retro-reflectors saturate at 1.
//! * Gating: range and σ are NaN where there is no return, the hit is nearer than `min_range_m`, or
//!   S/N < `snr_threshold_db` (the paper's reflectance gating). Labels mark every surface hit.

use crate::amcw::{ModeSelector, ModulationMode, sigma_phase_rad};
use crate::error::ScannerError;
use crate::motion::{AttitudeTrack, PlatformProfile};
use crate::params::ScannerParams;
use crate::raster::Raster;
use crate::scenario::Scenario;
use fts_models::RetroReflector;
use nalgebra::{Isometry3, Matrix3, Point3, Translation3, UnitQuaternion, Vector3};
use parry3d::query::Ray;
use parry3d::shape::{CompositeShapeRef, TriMesh};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;

/// `base_link ← scanner_optical_frame` rotation of the optical convention: rpy (−π/2, 0, −π/2).
pub fn link_from_optical() -> UnitQuaternion<f64> {
    UnitQuaternion::from_euler_angles(
        -std::f64::consts::FRAC_PI_2,
        0.0,
        -std::f64::consts::FRAC_PI_2,
    )
}

#[derive(Debug, Clone, Copy)]
struct TriInfo {
    normal: Vector3<f64>,
    offset: f64,
    label: u16,
    reflectivity: f64,
}

/// The nearest return of a pixel: range \[m\], triangle, sun and look direction in the body frame.
struct Hit {
    range: f64,
    info: TriInfo,
    sun: Vector3<f64>,
    retro_gain: Option<f64>,
    dir: Vector3<f64>,
}

struct RayObject {
    mesh: TriMesh,
    tris: Vec<TriInfo>,
    center: Vector3<f64>,
    radius: f64,
    retro: Vec<RetroReflector>,
}

/// Where the platform attitude comes from.
#[derive(Debug, Clone, PartialEq)]
pub enum PlatformAttitude {
    /// The scenario's roll/pitch/yaw profile.
    Profile(PlatformProfile),
    /// Samples from an IMU (identity until the first arrives).
    External(AttitudeTrack),
}

/// Counts and S/N summary of one frame.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct FrameStats {
    /// Pixels with a valid range.
    pub valid_pixels: u32,
    /// Pixels with a return whose S/N was below threshold.
    pub gated_pixels: u32,
    /// Pixels whose hit was nearer than `min_range_m`.
    pub near_pixels: u32,
    /// Pixels without any return.
    pub no_return_pixels: u32,
    /// Pixels that hit a retro-reflector.
    pub retro_pixels: u32,
    /// S/N over pixels with a return \[dB\] (NaN without any).
    pub snr_min_db: f32,
    /// Median S/N \[dB\].
    pub snr_median_db: f32,
    /// Largest S/N \[dB\].
    pub snr_max_db: f32,
    /// Median valid range \[m\] (NaN without any).
    pub median_range_m: f64,
    /// Whether the platform attitude was available (false: external source with no sample yet).
    pub attitude_available: bool,
    /// External (IMU) attitude: the largest distance of the frame's first and last pixel times
    /// from the samples held (after the newest or before the oldest) \[s\]; 0 when the samples
    /// cover the scan, and with the scenario's profile.
    pub attitude_gap_s: f64,
    /// Whether `attitude_gap_s` exceeds `imu_timeout_s`: part of the frame uses the attitude held
    /// at that limit, not extrapolated further.
    pub attitude_stale: bool,
}

/// Ground truth of the target (`objects[0]`) at the frame stamp.
#[derive(Debug, Clone, PartialEq)]
pub struct TargetTruth {
    /// Model id.
    pub model_id: String,
    /// `scanner_optical_frame ← target` at the stamp.
    pub optical_from_target: Isometry3<f64>,
    /// Velocity of the target origin relative to the optical frame, in target axes \[m/s\].
    pub linear_velocity_m_s: Vector3<f64>,
    /// Angular velocity of the target relative to the optical frame, in target axes \[rad/s\].
    pub angular_velocity_rad_s: Vector3<f64>,
}

/// One simulated frame, all images row-major (row 0 at the top).
#[derive(Debug, Clone, PartialEq)]
pub struct Frame {
    /// Frame counter from 0.
    pub frame_index: u64,
    /// Mid-scan time on the simulator clock \[s\] (shared by every image of the frame).
    pub stamp_s: f64,
    /// Angles and times.
    pub raster: Raster,
    /// Measured range \[m\], NaN where invalid.
    pub range_m: Vec<f32>,
    /// Apparent reflectance 0..1 (0 without a return).
    pub reflectance: Vec<f32>,
    /// 1σ range uncertainty \[m\], NaN where range is NaN.
    pub range_sigma_m: Vec<f32>,
    /// Label (object label offset + face id) of the surface hit, 0 for none.
    pub labels: Vec<u16>,
    /// S/N of each return \[dB\], NaN without a return.
    pub snr_db: Vec<f32>,
    /// Noise-free range of the surface hit \[m\], NaN without a return (truth, for evaluation).
    pub true_range_m: Vec<f32>,
    /// Per row: maps optical-frame vectors at the row's middle time into the optical frame at the stamp.
    pub row_reference_from_scanner: Vec<UnitQuaternion<f64>>,
    /// Modulation mode used.
    pub mode: ModulationMode,
    /// Counts and S/N summary.
    pub stats: FrameStats,
    /// `odom ← base_link` at the stamp.
    pub odom_from_base_link: UnitQuaternion<f64>,
    /// `base_link ← scanner_optical_frame` (fixed).
    pub base_link_from_optical: Isometry3<f64>,
    /// Target truth at the stamp.
    pub truth: TargetTruth,
    /// Nearest range the receiver sees \[m\] (parameter).
    pub min_range_m: f64,
    /// Farthest range simulated \[m\] (parameter).
    pub max_range_m: f64,
    /// Gating threshold \[dB\] (parameter).
    pub snr_threshold_db: f64,
}

impl Frame {
    /// Pixel index of row `i`, column `j`.
    pub fn index(&self, i: usize, j: usize) -> usize {
        i * self.raster.width + j
    }

    /// 3D point of pixel (i, j) in the optical frame at the stamp (platform motion during the scan
    /// corrected with the row's `row_reference_from_scanner`), or `None` where the range is invalid.
    ///
    /// The correction is a rotation (the `ScanInfo` contract): the displacement of the scanner on its
    /// lever arm about base_link (|ω| × 0.75 m × |t − stamp|, 0.1 mm at 3 mrad/s) and the rotation
    /// within one row are not corrected.
    pub fn point(&self, i: usize, j: usize) -> Option<Point3<f64>> {
        let r = self.range_m[self.index(i, j)];
        if r.is_nan() {
            return None;
        }
        Some(Point3::from(
            self.row_reference_from_scanner[i] * (self.raster.direction(i, j) * r as f64),
        ))
    }
}

/// The scanner simulator.
pub struct Simulator {
    params: ScannerParams,
    raster: Raster,
    scenario: Scenario,
    objects: Vec<RayObject>,
    selector: ModeSelector,
    platform: PlatformAttitude,
    base_from_optical: Isometry3<f64>,
    bandwidth_hz: f64,
    snr_threshold: f64,
    frame_index: u64,
    per_pixel: bool,
}

#[derive(Clone, Copy)]
struct RowPose {
    o0: Vector3<f64>,
    d_o: Vector3<f64>,
    r0: Matrix3<f64>,
    d_r: Matrix3<f64>,
    sun: Vector3<f64>,
}

impl Simulator {
    /// Build the simulator from validated parameters and a loaded scenario.
    pub fn new(params: ScannerParams, scenario: Scenario) -> Result<Simulator, ScannerError> {
        params.validate()?;
        let raster = Raster::new(&params);
        let mut objects = Vec::new();
        for o in &scenario.objects {
            let tm = o.model.triangulate(params.chord_error_m);
            let verts: Vec<parry3d::math::Point<f32>> = tm
                .vertices
                .iter()
                .map(|p| parry3d::math::Point::new(p.x as f32, p.y as f32, p.z as f32))
                .collect();
            let mesh =
                TriMesh::new(verts, tm.triangles.clone()).map_err(|e| ScannerError::Mesh {
                    model: o.model.id.clone(),
                    message: e.to_string(),
                })?;
            let mut tris = Vec::with_capacity(tm.triangles.len());
            for (t, tri) in tm.triangles.iter().enumerate() {
                let [a, b, c] = tri.map(|i| tm.vertices[i as usize]);
                let n = (b - a).cross(&(c - a));
                let n = if n.norm() > 0.0 {
                    n.normalize()
                } else {
                    Vector3::z()
                };
                let face = tm.face_of_triangle[t];
                let f = o.model.face(face).ok_or_else(|| ScannerError::Mesh {
                    model: o.model.id.clone(),
                    message: format!("triangle {t} names face {face}"),
                })?;
                tris.push(TriInfo {
                    normal: n,
                    offset: n.dot(&a.coords),
                    label: o.label_offset + face,
                    reflectivity: f.reflectivity,
                });
            }
            let center = tm
                .vertices
                .iter()
                .fold(Vector3::zeros(), |s, p| s + p.coords)
                / tm.vertices.len().max(1) as f64;
            let mut radius = tm
                .vertices
                .iter()
                .map(|p| (p.coords - center).norm())
                .fold(0.0, f64::max);
            for r in &o.model.retro_reflectors {
                radius = radius.max((r.position.coords - center).norm() + r.radius_m);
            }
            objects.push(RayObject {
                mesh,
                tris,
                center,
                radius: radius * (1.0 + 1e-6) + 1e-6,
                retro: o.model.retro_reflectors.clone(),
            });
        }
        let fixed = (params.modulation.mode != "auto").then(|| params.modulation.mode.clone());
        let selector =
            ModeSelector::new(params.modulation.modes(), fixed.as_deref()).ok_or_else(|| {
                crate::error::invalid(
                    "modulation.mode",
                    &params.modulation.mode,
                    "must name a mode of the table",
                )
            })?;
        let m = &params.scanner_mount_xyz_m;
        let rpy = &params.scanner_mount_rpy_rad;
        let base_from_optical =
            Isometry3::from_parts(
                Translation3::new(m[0], m[1], m[2]),
                UnitQuaternion::from_euler_angles(rpy[0], rpy[1], rpy[2]),
            ) * Isometry3::from_parts(Translation3::identity(), link_from_optical());
        let bandwidth_hz = if params.radiometry.noise_bandwidth_hz > 0.0 {
            params.radiometry.noise_bandwidth_hz
        } else {
            0.5 / raster.dwell_s
        };
        let platform = if params.attitude_source == "imu" {
            PlatformAttitude::External(
                AttitudeTrack::new(4096).with_limits(params.imu_timeout_s, params.imu_clock_jump_s),
            )
        } else {
            PlatformAttitude::Profile(scenario.platform.clone())
        };
        Ok(Simulator {
            snr_threshold: 10f64.powf(params.snr_threshold_db / 10.0),
            per_pixel: params.pose_sampling == "per_pixel",
            params,
            raster,
            scenario,
            objects,
            selector,
            platform,
            base_from_optical,
            bandwidth_hz,
            frame_index: 0,
        })
    }

    /// The parameters.
    pub fn params(&self) -> &ScannerParams {
        &self.params
    }

    /// The scenario.
    pub fn scenario(&self) -> &Scenario {
        &self.scenario
    }

    /// The raster.
    pub fn raster(&self) -> &Raster {
        &self.raster
    }

    /// Noise bandwidth in use \[Hz\].
    pub fn noise_bandwidth_hz(&self) -> f64 {
        self.bandwidth_hz
    }

    /// The modulation mode the next frame will use.
    pub fn current_mode(&self) -> &ModulationMode {
        self.selector.current()
    }

    /// `base_link ← scanner_optical_frame`.
    pub fn base_from_optical(&self) -> Isometry3<f64> {
        self.base_from_optical
    }

    /// Replace the platform attitude source.
    pub fn set_platform_attitude(&mut self, p: PlatformAttitude) {
        self.platform = p;
    }

    /// The platform attitude source.
    pub fn platform_attitude_mut(&mut self) -> &mut PlatformAttitude {
        &mut self.platform
    }

    /// `odom ← base_link` at simulator time `t` (scenario time for the profile; the IMU track is on
    /// the simulator clock), and whether it was available.
    pub fn odom_from_base(&self, t_sim: f64) -> (UnitQuaternion<f64>, bool) {
        match &self.platform {
            PlatformAttitude::Profile(p) => (p.at(self.scenario.scenario_time(t_sim)), true),
            PlatformAttitude::External(track) => match track.at(t_sim) {
                Some(q) => (q, true),
                None => (UnitQuaternion::identity(), false),
            },
        }
    }

    /// With an external (IMU) attitude, the largest distance of `t_sim_a` and `t_sim_b` from the
    /// samples held \[s\] and whether it exceeds the staleness limit; `(0, false)` with the profile
    /// or before the first sample.
    pub fn attitude_gap_s(&self, t_sim_a: f64, t_sim_b: f64) -> (f64, bool) {
        match &self.platform {
            PlatformAttitude::Profile(_) => (0.0, false),
            PlatformAttitude::External(track) => [t_sim_a, t_sim_b]
                .iter()
                .filter_map(|&t| track.sample(t))
                .fold((0.0, false), |(g, st), s| (g.max(s.gap_s), st || s.stale)),
        }
    }

    fn odom_from_optical(&self, t_sim: f64) -> Isometry3<f64> {
        Isometry3::from_parts(Translation3::identity(), self.odom_from_base(t_sim).0)
            * self.base_from_optical
    }

    /// The triangle mesh object `k` is rendered from (its body frame; truth geometry for evaluation).
    pub fn object_mesh(&self, k: usize) -> Option<&TriMesh> {
        self.objects.get(k).map(|o| &o.mesh)
    }

    /// `odom ← object k` at simulator time `t`.
    pub fn odom_from_object(&self, k: usize, t_sim: f64) -> Isometry3<f64> {
        // Scenario time wraps; the wrap point is taken once per frame by the caller through `t_sim`.
        self.scenario.objects[k]
            .motion
            .pose(self.scenario.scenario_time(t_sim))
    }

    fn body_from_optical(&self, k: usize, t: f64) -> Isometry3<f64> {
        self.odom_from_object(k, t).inverse() * self.odom_from_optical(t)
    }

    fn row_pose(&self, k: usize, ta: f64, tb: f64) -> RowPose {
        let a = self.body_from_optical(k, ta);
        let b = if tb == ta {
            a
        } else {
            self.body_from_optical(k, tb)
        };
        let (r0, r1) = (
            a.rotation.to_rotation_matrix().into_inner(),
            b.rotation.to_rotation_matrix().into_inner(),
        );
        let tm = 0.5 * (ta + tb);
        let sun = self.odom_from_object(k, tm).rotation.inverse()
            * self.scenario.sun_direction_odom.into_inner();
        RowPose {
            o0: a.translation.vector,
            d_o: b.translation.vector - a.translation.vector,
            r0,
            d_r: r1 - r0,
            sun,
        }
    }

    /// Simulate the frame whose scan starts at simulator time `t_start_s`.
    pub fn generate(&mut self, t_start_s: f64) -> Frame {
        let (w, h) = (self.raster.width, self.raster.height);
        let n = w * h;
        let mode = self.selector.current().clone();
        let ra_fine = mode.fine_interval_m();
        let stamp = t_start_s + 0.5 * self.raster.scan_duration_s;
        let mut rng = ChaCha8Rng::seed_from_u64(self.params.seed);
        rng.set_stream(self.frame_index);
        let mut range_m = vec![f32::NAN; n];
        let mut reflectance = vec![0f32; n];
        let mut range_sigma_m = vec![f32::NAN; n];
        let mut labels = vec![0u16; n];
        let mut snr_db = vec![f32::NAN; n];
        let mut true_range_m = vec![f32::NAN; n];
        let (attitude_gap_s, attitude_stale) = self.attitude_gap_s(
            stamp + self.raster.pixel_time_offset_s(0, 0),
            stamp
                + self
                    .raster
                    .pixel_time_offset_s(h.saturating_sub(1), w.saturating_sub(1)),
        );
        let mut stats = FrameStats {
            attitude_available: self.odom_from_base(stamp).1,
            attitude_gap_s,
            attitude_stale,
            ..Default::default()
        };
        let rad = self.params.radiometry.clone();
        let (min_r, max_r) = (self.params.min_range_m, self.params.max_range_m);
        let nobj = self.objects.len();
        let mut poses: Vec<RowPose> = Vec::with_capacity(nobj);
        let inv_w = if w > 1 { 1.0 / (w - 1) as f64 } else { 0.0 };
        for i in 0..h {
            let ta = stamp + self.raster.pixel_time_offset_s(i, 0);
            let tb = stamp + self.raster.pixel_time_offset_s(i, w - 1);
            if !self.per_pixel {
                poses.clear();
                for k in 0..nobj {
                    poses.push(self.row_pose(k, ta, tb));
                }
            }
            for j in 0..w {
                let d = self.raster.direction(i, j);
                let s = j as f64 * inv_w;
                if self.per_pixel {
                    let t = stamp + self.raster.pixel_time_offset_s(i, j);
                    poses.clear();
                    for k in 0..nobj {
                        poses.push(self.row_pose(k, t, t));
                    }
                }
                // Nearest hit over objects: (range, tri info, sun in body, retro gain).
                let mut best: Option<Hit> = None;
                for (k, obj) in self.objects.iter().enumerate() {
                    let p = &poses[k];
                    let o = p.o0 + p.d_o * s;
                    let dir = (p.r0 * d + p.d_r * d * s).normalize();
                    let v = obj.center - o;
                    let tca = v.dot(&dir);
                    let limit = best.as_ref().map_or(max_r, |b| b.range);
                    if tca + obj.radius < 0.0
                        || tca - obj.radius > limit
                        || v.norm_squared() - tca * tca > obj.radius * obj.radius
                    {
                        continue;
                    }
                    let ray = Ray::new(
                        parry3d::math::Point::new(o.x as f32, o.y as f32, o.z as f32),
                        parry3d::math::Vector::new(dir.x as f32, dir.y as f32, dir.z as f32),
                    );
                    let mut surface: Option<(f64, TriInfo)> = None;
                    if let Some((tri, toi)) =
                        CompositeShapeRef(&obj.mesh).cast_local_ray(&ray, limit as f32, true)
                    {
                        let info = obj.tris[tri as usize];
                        let den = info.normal.dot(&dir);
                        let r = if den.abs() > 1e-6 {
                            (info.offset - info.normal.dot(&o)) / den
                        } else {
                            toi as f64
                        };
                        if r < limit {
                            surface = Some((r, info));
                        }
                    }
                    let surface_r = surface.map_or(limit, |x| x.0);
                    let mut retro_hit: Option<(f64, f64)> = None;
                    for rr in &obj.retro {
                        let c = rr.position.coords - o;
                        let t = c.dot(&dir);
                        if t > 0.0
                            && t < surface_r + 2.0 * rr.radius_m
                            && t < limit
                            && (c - dir * t).norm_squared() <= rr.radius_m * rr.radius_m
                            && retro_hit.is_none_or(|x| t < x.0)
                        {
                            retro_hit = Some((t, rr.gain));
                        }
                    }
                    if let Some((t, gain)) = retro_hit {
                        let info = surface.map_or(
                            TriInfo {
                                normal: -dir,
                                offset: 0.0,
                                label: 0,
                                reflectivity: 1.0,
                            },
                            |x| x.1,
                        );
                        best = Some(Hit {
                            range: t,
                            info,
                            sun: p.sun,
                            retro_gain: Some(gain),
                            dir,
                        });
                    } else if let Some((r, info)) = surface {
                        best = Some(Hit {
                            range: r,
                            info,
                            sun: p.sun,
                            retro_gain: None,
                            dir,
                        });
                    }
                }
                let idx = i * w + j;
                let Some(Hit {
                    range: r,
                    info,
                    sun,
                    retro_gain: retro,
                    dir,
                }) = best
                else {
                    stats.no_return_pixels += 1;
                    continue;
                };
                labels[idx] = info.label;
                true_range_m[idx] = r as f32;
                if r < min_r {
                    stats.near_pixels += 1;
                    continue;
                }
                // Incidence on the side facing the scanner (plates are two-sided).
                let c = info.normal.dot(&dir);
                let (n_face, cos_i) = (if c > 0.0 { -info.normal } else { info.normal }, c.abs());
                let apparent = match retro {
                    Some(g) => {
                        stats.retro_pixels += 1;
                        g
                    }
                    None => info.reflectivity * cos_i,
                };
                let p_sig = rad.received_power_w(apparent, r);
                let cos_sun = n_face.dot(&sun);
                let p_sun = rad.solar_power_w(info.reflectivity, cos_sun);
                let snr = rad.budget(p_sig, p_sun, self.bandwidth_hz).snr();
                snr_db[idx] = (10.0 * snr.log10()) as f32;
                let sphi = sigma_phase_rad(snr);
                let n3: f64 = rng.sample(StandardNormal);
                reflectance[idx] = if retro.is_some() {
                    1.0
                } else {
                    (apparent * (1.0 + sphi * n3)).clamp(0.0, 1.0) as f32
                };
                if snr < self.snr_threshold {
                    stats.gated_pixels += 1;
                    continue;
                }
                let n1: f64 = rng.sample(StandardNormal);
                let n2: f64 = rng.sample(StandardNormal);
                range_m[idx] = mode.measure(r, sphi, n1, n2) as f32;
                range_sigma_m[idx] = (ra_fine / (2.0 * std::f64::consts::PI) * sphi) as f32;
                stats.valid_pixels += 1;
            }
        }
        // S/N summary (median by selection, not a sort) and median range.
        let mut snr_list: Vec<f32> = snr_db.iter().copied().filter(|x| !x.is_nan()).collect();
        if snr_list.is_empty() {
            stats.snr_min_db = f32::NAN;
            stats.snr_max_db = f32::NAN;
            stats.snr_median_db = f32::NAN;
        } else {
            stats.snr_min_db = snr_list.iter().copied().fold(f32::INFINITY, f32::min);
            stats.snr_max_db = snr_list.iter().copied().fold(f32::NEG_INFINITY, f32::max);
            let m = snr_list.len() / 2;
            stats.snr_median_db = *snr_list.select_nth_unstable_by(m, f32::total_cmp).1;
        }
        let mut rv: Vec<f32> = range_m.iter().copied().filter(|x| !x.is_nan()).collect();
        stats.median_range_m = if rv.is_empty() {
            f64::NAN
        } else {
            let m = rv.len() / 2;
            *rv.select_nth_unstable_by(m, f32::total_cmp).1 as f64
        };
        self.selector
            .update((!rv.is_empty()).then_some(stats.median_range_m));
        let q_ref = self.odom_from_optical(stamp).rotation;
        let row_reference_from_scanner = (0..h)
            .map(|i| {
                let t = stamp + self.raster.pixel_time_offset_s(i, w / 2);
                q_ref.inverse() * self.odom_from_optical(t).rotation
            })
            .collect();
        let truth = self.truth(stamp);
        let frame = Frame {
            frame_index: self.frame_index,
            stamp_s: stamp,
            raster: self.raster.clone(),
            range_m,
            reflectance,
            range_sigma_m,
            labels,
            snr_db,
            true_range_m,
            row_reference_from_scanner,
            mode,
            stats,
            odom_from_base_link: self.odom_from_base(stamp).0,
            base_link_from_optical: self.base_from_optical,
            truth,
            min_range_m: self.params.min_range_m,
            max_range_m: self.params.max_range_m,
            snr_threshold_db: self.params.snr_threshold_db,
        };
        self.frame_index += 1;
        frame
    }

    /// `scanner_optical_frame ← target` at simulator time `t`.
    pub fn optical_from_target(&self, t: f64) -> Isometry3<f64> {
        self.odom_from_optical(t).inverse() * self.odom_from_object(0, t)
    }

    /// Truth of the target at simulator time `t` (velocities by central differences over ±1 ms).
    pub fn truth(&self, t: f64) -> TargetTruth {
        let h = 1e-3;
        let (a, m, b) = (
            self.optical_from_target(t - h),
            self.optical_from_target(t),
            self.optical_from_target(t + h),
        );
        let v_opt = (b.translation.vector - a.translation.vector) / (2.0 * h);
        let w_body = (a.rotation.inverse() * b.rotation).scaled_axis() / (2.0 * h);
        TargetTruth {
            model_id: self.scenario.objects[0].model.id.clone(),
            optical_from_target: m,
            linear_velocity_m_s: m.rotation.inverse() * v_opt,
            angular_velocity_rad_s: w_body,
        }
    }
}
