//! Shared simulation for the integration tests: truth trajectories and synthetic matcher measurements.
#![allow(dead_code, clippy::unwrap_used)]

use nalgebra::{UnitQuaternion, Vector3};
use pose_kalman::{Estimate, Pose, PoseMeasurement, so3};
use rand::Rng;
use rand_distr::StandardNormal;

/// Truth state of the target (reference frame = inertial here).
#[derive(Debug, Clone)]
pub struct Truth {
    pub p: Vector3<f64>,
    pub v: Vector3<f64>,
    pub q: UnitQuaternion<f64>,
    /// Body rate [rad/s] (relative = inertial for an inertial reference frame).
    pub w: Vector3<f64>,
}

pub fn gauss3<R: Rng>(rng: &mut R) -> Vector3<f64> {
    Vector3::new(
        rng.sample(StandardNormal),
        rng.sample(StandardNormal),
        rng.sample(StandardNormal),
    )
}

/// A PoseWithCovariance covariance (row-major 6x6, x y z then rotation) with `pos_sigma_m` [m] on each
/// position axis and `rot_sigma_rad` [rad] on each rotation axis, uncorrelated.
pub fn diagonal_pose_covariance(pos_sigma_m: f64, rot_sigma_rad: f64) -> [f64; 36] {
    let mut cov = [0.0; 36];
    for i in 0..3 {
        cov[i * 7] = pos_sigma_m * pos_sigma_m;
        cov[(i + 3) * 7] = rot_sigma_rad * rot_sigma_rad;
    }
    cov
}

/// Propagates the truth by `dt` with white accelerations of the given amplitude spectral densities,
/// integrated in `substeps` (Euler–Maruyama on the rates, exact integration of position and attitude over
/// each substep).
pub fn propagate_truth<R: Rng>(
    rng: &mut R,
    x: &mut Truth,
    dt: f64,
    accel_asd: f64,
    ang_accel_asd: f64,
    substeps: usize,
) {
    let h = dt / substeps as f64;
    for _ in 0..substeps {
        let dv = gauss3(rng) * (accel_asd * h.sqrt());
        let dw = gauss3(rng) * (ang_accel_asd * h.sqrt());
        // Velocity changes linearly over the substep: position gets the mean velocity.
        x.p += (x.v + 0.5 * dv) * h;
        x.v += dv;
        let w_mid = x.w + 0.5 * dw;
        x.q *= so3::exp(&(w_mid * h));
        x.w += dw;
    }
}

/// Matcher-like single-frame noise: position sigma per axis `pos_base_m + pos_frac * range`, rotation sigma
/// per axis `rot_sigma_rad` (about the reference axes).
#[derive(Debug, Clone, Copy)]
pub struct Noise {
    pub pos_base_m: f64,
    pub pos_frac: f64,
    pub rot_sigma_rad: f64,
}

impl Noise {
    /// ~1 cm + 0.1% range, 0.2 deg: the model matcher's single-frame accuracy.
    pub fn matcher() -> Self {
        Self {
            pos_base_m: 0.01,
            pos_frac: 0.001,
            rot_sigma_rad: 0.2f64.to_radians(),
        }
    }
    pub fn pos_sigma(&self, p: &Vector3<f64>) -> f64 {
        self.pos_base_m + self.pos_frac * p.norm()
    }
    pub fn covariance(&self, p: &Vector3<f64>) -> [f64; 36] {
        let sp = self.pos_sigma(p).powi(2);
        let sr = self.rot_sigma_rad.powi(2);
        let mut c = [0.0; 36];
        for i in 0..3 {
            c[7 * i] = sp;
            c[7 * (i + 3)] = sr;
        }
        c
    }
    /// A noisy measurement of the pose (p, q) at `t`.
    pub fn measure<R: Rng>(
        &self,
        rng: &mut R,
        t: f64,
        p: &Vector3<f64>,
        q: &UnitQuaternion<f64>,
    ) -> PoseMeasurement {
        let pm = p + gauss3(rng) * self.pos_sigma(p);
        let qm = so3::exp(&(gauss3(rng) * self.rot_sigma_rad)) * q;
        PoseMeasurement {
            stamp_s: t,
            pose: Pose::new(pm, qm),
            covariance: self.covariance(p),
            equivalent_poses: vec![],
            odom_from_reference: None,
        }
    }
}

/// Full 12-dimensional error (truth minus estimate) in the filter's error-state convention.
pub fn error12(e: &Estimate, t: &Truth) -> nalgebra::SVector<f64, 12> {
    let s = &e.state;
    let dp = t.p - s.position_m;
    let dv = t.v - s.velocity_mps;
    let dth = so3::log(&(t.q * s.attitude.inverse()));
    let dw = t.w - s.inertial_rate_radps;
    let mut x = nalgebra::SVector::<f64, 12>::zeros();
    x.fixed_rows_mut::<3>(0).copy_from(&dp);
    x.fixed_rows_mut::<3>(3).copy_from(&dv);
    x.fixed_rows_mut::<3>(6).copy_from(&dth);
    x.fixed_rows_mut::<3>(9).copy_from(&dw);
    x
}

/// Chi-square quantile by the Wilson–Hilferty approximation (accurate to < 0.5% for dof >= 10).
pub fn chi2_quantile(dof: f64, z: f64) -> f64 {
    let a = 2.0 / (9.0 * dof);
    dof * (1.0 - a + z * a.sqrt()).powi(3)
}
