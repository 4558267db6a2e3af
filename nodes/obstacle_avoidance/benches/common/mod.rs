//! The insertion benchmark's scans, shared by `benches/occupancy.rs` and
//! `examples/insert_timing.rs`: the telerobot's scanner (URDF pose), 256 x 256 pixels over
//! +-45 deg, range sigma 1 cm, a slow per-row attitude drift.
//! - `structured`: a background shell at 5 m and three spheres at 1.5-3 m (coherent rays);
//! - `random_1_5m`: independent uniform ranges in [1, 5] m (incoherent, worst case for caches).
#![allow(dead_code)]

use std::path::Path;

use nalgebra::{Isometry3, UnitQuaternion, Vector3};
use obstacle_avoidance::{MeshResolver, RangeScan, RobotModel, SelfFilter};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Columns.
pub const W: usize = 256;
/// Rows.
pub const H: usize = 256;

/// Everything a scan refers to.
pub struct Setup {
    pub opt: Isometry3<f64>,
    pub filter: SelfFilter,
    pub az: Vec<f64>,
    pub el: Vec<f64>,
    pub rowq: Vec<UnitQuaternion<f64>>,
    pub sigma: Vec<f32>,
    pub scenes: Vec<(&'static str, Vec<f32>)>,
}

impl Setup {
    pub fn new() -> Self {
        let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../urdf/fts_telerobot.urdf");
        let model = RobotModel::load(&p, &MeshResolver::for_urdf_file(&p)).expect("URDF");
        let poses = model.forward_kinematics(&model.default_positions());
        let opt = poses[model.link_index("scanner_optical_frame").expect("frame")];
        let filter = SelfFilter::new(&model, &poses, 0.05);
        let (az, el) = angles();
        let rowq = (0..H)
            .map(|i| UnitQuaternion::from_euler_angles(0.0, (i as f64 - 128.0) * 1e-4, 0.0))
            .collect();
        let sigma = vec![0.01f32; W * H];
        let mut rng = ChaCha8Rng::seed_from_u64(42);
        let random: Vec<f32> = (0..W * H).map(|_| rng.random_range(1.0..5.0)).collect();
        let scenes = vec![
            ("structured", structured(&az, &el)),
            ("random_1_5m", random),
        ];
        Self {
            opt,
            filter,
            az,
            el,
            rowq,
            sigma,
            scenes,
        }
    }

    /// The scan of `ranges` at `stamp_s`.
    pub fn scan<'a>(&'a self, ranges: &'a [f32], stamp_s: f64) -> RangeScan<'a> {
        RangeScan {
            width: W,
            height: H,
            range_m: ranges,
            range_sigma_m: Some(&self.sigma),
            column_azimuth_rad: &self.az,
            row_elevation_rad: &self.el,
            row_reference_from_scanner: &self.rowq,
            stamp_s,
        }
    }
}

fn angles() -> (Vec<f64>, Vec<f64>) {
    let half = 45f64.to_radians();
    let az = (0..W)
        .map(|j| -half + 2.0 * half * (j as f64 + 0.5) / W as f64)
        .collect();
    let el = (0..H)
        .map(|i| half - 2.0 * half * (i as f64 + 0.5) / H as f64)
        .collect();
    (az, el)
}

fn structured(az: &[f64], el: &[f64]) -> Vec<f32> {
    let spheres = [
        (Vector3::new(0.3, -0.2, 2.0), 0.5),
        (Vector3::new(-0.6, 0.3, 1.5), 0.3),
        (Vector3::new(0.8, 0.4, 3.0), 0.8),
    ];
    let mut r = vec![5.0f32; W * H];
    for i in 0..H {
        for j in 0..W {
            let d = Vector3::new(
                el[i].cos() * az[j].sin(),
                -el[i].sin(),
                el[i].cos() * az[j].cos(),
            );
            let mut best = 5.0f64;
            for (c, rad) in &spheres {
                let b = -d.dot(c);
                let disc = b * b - (c.norm_squared() - rad * rad);
                if disc >= 0.0 {
                    let t = -b - disc.sqrt();
                    if t > 0.0 && t < best {
                        best = t;
                    }
                }
            }
            r[i * W + j] = best as f32;
        }
    }
    r
}
