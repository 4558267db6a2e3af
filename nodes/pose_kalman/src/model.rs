//! Process models: constant velocity / Clohessy–Wiltshire translation and torque-free rotation.
//!
//! Translation. The state is the target's position `p` and velocity `v` (the time derivative of `p` as seen
//! in the reference frame) in the reference frame (by default `scanner_optical_frame`).
//! * Constant velocity (open space, paper section 2 "free from other significant gravitational forces"):
//!   the reference frame is taken as inertial and `p(t) = p0 + v0 t`.
//! * Clohessy–Wiltshire (orbital case): the chaser is on a circular orbit of mean motion `n` and holds a
//!   constant attitude in its LVLH (Hill) frame — x radial outward, y along-track, z orbit normal — so the
//!   reference frame is the fixed rotation `lvlh_from_reference` of LVLH, which itself rotates at
//!   `n` about its z axis. The closed-form Hill state-transition matrix is used (exact for the linearised
//!   relative dynamics; valid while the separation is small against the orbit radius).
//!
//! Rotation. The attitude is `scanner_from_target` and the rate state `w` is the target's angular velocity
//! with respect to inertial space, in target body axes. The torque-free motion of a rigid body is a constant
//! body rate when the body is spherically symmetric (equal principal inertias), which is what the model
//! assumes; for other bodies the precession of `w` enters as process noise. The reference frame rotates with
//! respect to inertial space at `omega_ref` (zero for constant velocity, `n` about LVLH z for
//! Clohessy–Wiltshire), so `q(t) = Exp(-omega_ref t) * q0 * Exp(w t)`, and the target's rate *relative to
//! the reference frame*, the paper's "attitude rate", is `w - R^T omega_ref`.
//!
//! Process noise: white accelerations with the power spectral densities `linear_accel_noise^2` [m^2/s^3]
//! along the line of sight (the direction of the target's position from the filter-frame origin: a
//! closing manoeuvre brakes along it) and `lateral_accel_noise^2` across it (on `v`, reference axes), and
//! `angular_accel_noise^2` [rad^2/s^3] (on `w`, body axes, isotropic). At the origin (no line of sight)
//! the linear noise is isotropic at `linear_accel_noise^2`. Until a track has converged the linear noise
//! is isotropic and the angular noise is `initial_angular_accel_noise^2`: the first frames of a track
//! (the matcher's acquisition frames can be biased well beyond their covariance) are forgotten quickly.
//! The discrete covariance is `Q = ∫ F(τ) G Qc Gᵀ F(τ)ᵀ dτ`, integrated by composite Simpson
//! quadrature over the exact transition (exact for constant velocity, where the integrand is quadratic).

use nalgebra::{Matrix3, Matrix6, SMatrix, UnitQuaternion, Vector3, Vector6};

use crate::params::{Params, ProcessModel};
use crate::so3;

/// Error-state covariance type (12 × 12, order of [`StateBlock`](crate::StateBlock)).
pub type Cov12 = SMatrix<f64, 12, 12>;

/// Nominal (mean) state.
#[derive(Debug, Clone, PartialEq)]
pub struct Nominal {
    /// Target position in the reference frame \[m\].
    pub position_m: Vector3<f64>,
    /// Target velocity in (and relative to) the reference frame [m/s].
    pub velocity_mps: Vector3<f64>,
    /// Attitude `reference_from_target` (`scanner_from_target`).
    pub attitude: UnitQuaternion<f64>,
    /// Target angular velocity with respect to inertial space, in target body axes [rad/s].
    pub inertial_rate_radps: Vector3<f64>,
}

/// Process model with its constants resolved from [`Params`].
#[derive(Debug, Clone)]
pub struct Model {
    kind: ProcessModel,
    n: f64,
    /// `lvlh_from_reference` rotation matrix.
    lvlh_from_ref: Matrix3<f64>,
    /// Angular velocity of the reference frame with respect to inertial space, reference axes [rad/s].
    omega_ref: Vector3<f64>,
    accel_psd: f64,
    lateral_accel_psd: f64,
    angular_accel_psd: f64,
    initial_angular_accel_psd: f64,
}

impl Model {
    /// Builds the model from validated parameters.
    pub fn new(p: &Params) -> Self {
        let [r, pi, y] = p.lvlh_from_reference_rpy_rad;
        let lvlh_from_ref = *UnitQuaternion::from_euler_angles(r, pi, y)
            .to_rotation_matrix()
            .matrix();
        let (n, omega_ref) = match p.process_model {
            ProcessModel::ConstantVelocity => (0.0, Vector3::zeros()),
            ProcessModel::ClohessyWiltshire => {
                let n = p.mean_motion_radps;
                (n, lvlh_from_ref.transpose() * Vector3::new(0.0, 0.0, n))
            }
        };
        Self {
            kind: p.process_model,
            n,
            lvlh_from_ref,
            omega_ref,
            accel_psd: p.linear_accel_noise_mps2_per_sqrt_hz.powi(2),
            lateral_accel_psd: p.lateral_accel_noise_mps2_per_sqrt_hz.powi(2),
            angular_accel_psd: p.angular_accel_noise_radps2_per_sqrt_hz.powi(2),
            initial_angular_accel_psd: p.initial_angular_accel_noise_radps2_per_sqrt_hz.powi(2),
        }
    }

    /// Angular velocity of the reference frame with respect to inertial space, reference axes [rad/s].
    pub fn reference_rate(&self) -> Vector3<f64> {
        self.omega_ref
    }

    /// Translational state-transition matrix over `tau` seconds, reference frame, order (p, v).
    pub fn translation_transition(&self, tau: f64) -> Matrix6<f64> {
        let mut phi = Matrix6::identity();
        if self.kind == ProcessModel::ConstantVelocity || self.n == 0.0 {
            phi.fixed_view_mut::<3, 3>(0, 3).fill_diagonal(tau);
            return phi;
        }
        let n = self.n;
        let (s, c) = (n * tau).sin_cos();
        let nt = n * tau;
        // 1 - cos, without cancellation for small n*tau.
        let omc = 2.0 * (0.5 * nt).sin().powi(2);
        // Hill frame: x radial, y along-track, z orbit normal. Rows/cols: x y z vx vy vz.
        let h = Matrix6::from_row_slice(&[
            4.0 - 3.0 * c,
            0.0,
            0.0,
            s / n,
            2.0 * omc / n,
            0.0, //
            6.0 * (s - nt),
            1.0,
            0.0,
            -2.0 * omc / n,
            (4.0 * s - 3.0 * nt) / n,
            0.0, //
            0.0,
            0.0,
            c,
            0.0,
            0.0,
            s / n, //
            3.0 * n * s,
            0.0,
            0.0,
            c,
            2.0 * s,
            0.0, //
            -6.0 * n * omc,
            0.0,
            0.0,
            -2.0 * s,
            4.0 * c - 3.0,
            0.0, //
            0.0,
            0.0,
            -n * s,
            0.0,
            0.0,
            c,
        ]);
        let mut t = Matrix6::zeros();
        t.fixed_view_mut::<3, 3>(0, 0)
            .copy_from(&self.lvlh_from_ref);
        t.fixed_view_mut::<3, 3>(3, 3)
            .copy_from(&self.lvlh_from_ref);
        phi.copy_from(&(t.transpose() * h * t));
        phi
    }

    /// Propagates the nominal state by `dt` seconds (any sign for the translation; the attitude uses the
    /// closed form `Exp(-omega_ref dt) q Exp(w dt)`).
    pub fn predict_nominal(&self, x: &Nominal, dt: f64) -> Nominal {
        let phi = self.translation_transition(dt);
        let pv = phi
            * Vector6::new(
                x.position_m.x,
                x.position_m.y,
                x.position_m.z,
                x.velocity_mps.x,
                x.velocity_mps.y,
                x.velocity_mps.z,
            );
        let attitude = so3::exp(&(-self.omega_ref * dt))
            * x.attitude
            * so3::exp(&(x.inertial_rate_radps * dt));
        Nominal {
            position_m: pv.fixed_rows::<3>(0).into_owned(),
            velocity_mps: pv.fixed_rows::<3>(3).into_owned(),
            attitude,
            inertial_rate_radps: x.inertial_rate_radps,
        }
    }

    /// Rotational error-state blocks over `tau`, ending at attitude `q_end`:
    /// `δθ(end) = A δθ + B δω`, `δω(end) = δω`.
    fn rotation_blocks(
        &self,
        tau: f64,
        q_end: &UnitQuaternion<f64>,
        w: &Vector3<f64>,
    ) -> (Matrix3<f64>, Matrix3<f64>) {
        let a = *so3::exp(&(-self.omega_ref * tau))
            .to_rotation_matrix()
            .matrix();
        let b = q_end.to_rotation_matrix().matrix() * so3::right_jacobian(&(w * tau)) * tau;
        (a, b)
    }

    /// Error-state transition matrix over `tau` seconds ending at attitude `q_end` with rate `w`.
    pub fn transition(&self, tau: f64, q_end: &UnitQuaternion<f64>, w: &Vector3<f64>) -> Cov12 {
        let mut f = Cov12::identity();
        f.fixed_view_mut::<6, 6>(0, 0)
            .copy_from(&self.translation_transition(tau));
        let (a, b) = self.rotation_blocks(tau, q_end, w);
        f.fixed_view_mut::<3, 3>(6, 6).copy_from(&a);
        f.fixed_view_mut::<3, 3>(6, 9).copy_from(&b);
        f
    }

    /// Continuous linear-acceleration noise PSD matrix for a target at `position` (reference axes):
    /// `linear` along the line of sight, `lateral` across it; isotropic `linear` without a position or
    /// at the origin.
    pub fn linear_accel_psd(&self, position: Option<&Vector3<f64>>) -> Matrix3<f64> {
        let Some(position) = position else {
            return Matrix3::identity() * self.accel_psd;
        };
        let n = position.norm();
        if !(n > 1e-6 && n.is_finite()) {
            return Matrix3::identity() * self.accel_psd;
        }
        let u = position / n;
        let uu = u * u.transpose();
        uu * self.accel_psd + (Matrix3::identity() - uu) * self.lateral_accel_psd
    }

    /// Discrete process-noise covariance over `dt >= 0` seconds ending at `q_end` with rate `w`, for a
    /// target at `position` (reference axes; sets the line of sight of the linear noise). `None`: a track
    /// that has not converged yet — isotropic linear noise and the initial angular noise
    /// (`initial_angular_accel_noise_radps2_per_sqrt_hz`), so that its velocity and rate forget the
    /// first frames.
    pub fn process_noise(
        &self,
        dt: f64,
        position: Option<&Vector3<f64>>,
        q_end: &UnitQuaternion<f64>,
        w: &Vector3<f64>,
    ) -> Cov12 {
        let mut q = Cov12::zeros();
        if dt <= 0.0 {
            return q;
        }
        let qc = self.linear_accel_psd(position);
        let angular_psd = if position.is_some() {
            self.angular_accel_psd
        } else {
            self.initial_angular_accel_psd
        };
        // Composite Simpson over tau in [0, dt]; enough intervals that each spans < 0.2 rad of orbit/rotation.
        let turn = (self.n + w.norm()) * dt;
        let m = (2 * ((turn / 0.2).ceil() as usize).clamp(1, 32)).max(2);
        let h = dt / m as f64;
        let mut qt = Matrix6::<f64>::zeros();
        let mut qr = Matrix6::<f64>::zeros();
        for k in 0..=m {
            let tau = k as f64 * h;
            let wk = if k == 0 || k == m {
                1.0
            } else if k % 2 == 1 {
                4.0
            } else {
                2.0
            };
            let phi = self.translation_transition(tau);
            let pv = phi.fixed_view::<6, 3>(0, 3);
            qt += wk * (pv * qc * pv.transpose());
            let (_, b) = self.rotation_blocks(tau, q_end, w);
            let mut g = SMatrix::<f64, 6, 3>::zeros();
            g.fixed_view_mut::<3, 3>(0, 0).copy_from(&b);
            g.fixed_view_mut::<3, 3>(3, 0).fill_diagonal(1.0);
            qr += wk * (g * g.transpose());
        }
        let scale = h / 3.0;
        q.fixed_view_mut::<6, 6>(0, 0).copy_from(&(qt * scale));
        q.fixed_view_mut::<6, 6>(6, 6)
            .copy_from(&(qr * (scale * angular_psd)));
        q
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    fn cw_params() -> Params {
        Params {
            process_model: ProcessModel::ClohessyWiltshire,
            mean_motion_radps: 0.0011,
            lvlh_from_reference_rpy_rad: [0.3, -0.2, 1.0],
            ..Params::default()
        }
    }

    #[test]
    fn cw_transition_composes_and_satisfies_hill_equations() {
        let m = Model::new(&Params {
            lvlh_from_reference_rpy_rad: [0.0; 3],
            ..cw_params()
        });
        // Semigroup law.
        let a = m.translation_transition(300.0) * m.translation_transition(700.0);
        assert_relative_eq!(
            a,
            m.translation_transition(1000.0),
            epsilon = 1e-9,
            max_relative = 1e-9
        );
        // d/dt of the state equals the Hill dynamics matrix times the state.
        let n: f64 = 0.0011;
        let x0 = Vector6::new(10.0, -4.0, 3.0, 0.01, -0.02, 0.005);
        let t = 500.0;
        let d = 1e-3;
        let xd = (m.translation_transition(t + d) * x0 - m.translation_transition(t - d) * x0)
            / (2.0 * d);
        let x = m.translation_transition(t) * x0;
        let acc = Vector3::new(
            3.0 * n * n * x[0] + 2.0 * n * x[4],
            -2.0 * n * x[3],
            -n * n * x[2],
        );
        assert_relative_eq!(
            xd.fixed_rows::<3>(0).into_owned(),
            x.fixed_rows::<3>(3).into_owned(),
            epsilon = 1e-8
        );
        assert_relative_eq!(xd.fixed_rows::<3>(3).into_owned(), acc, epsilon = 1e-9);
    }

    #[test]
    fn cw_tends_to_constant_velocity_for_small_n() {
        let mut p = cw_params();
        p.mean_motion_radps = 1e-9;
        let cw = Model::new(&p);
        let cv = Model::new(&Params::default());
        // Differences are O(n t) = 1e-8 (the Coriolis terms).
        assert_relative_eq!(
            cw.translation_transition(10.0),
            cv.translation_transition(10.0),
            epsilon = 1e-7
        );
    }

    #[test]
    fn rotation_transition_matches_finite_differences() {
        let m = Model::new(&cw_params());
        let x = Nominal {
            position_m: Vector3::new(1.0, 2.0, 20.0),
            velocity_mps: Vector3::new(0.01, 0.0, -0.02),
            attitude: UnitQuaternion::from_euler_angles(0.4, -1.0, 2.5),
            inertial_rate_radps: Vector3::new(0.05, -0.02, 0.1),
        };
        let dt = 3.0;
        let end = m.predict_nominal(&x, dt);
        let f = m.transition(dt, &end.attitude, &x.inertial_rate_radps);
        let h = 1e-6;
        for j in 6..12 {
            let mut y = x.clone();
            if j < 9 {
                let mut d = Vector3::zeros();
                d[j - 6] = h;
                y.attitude = so3::exp(&d) * y.attitude;
            } else {
                y.inertial_rate_radps[j - 9] += h;
            }
            let ye = m.predict_nominal(&y, dt);
            let dtheta = so3::log(&(ye.attitude * end.attitude.inverse())) / h;
            for i in 0..3 {
                assert_relative_eq!(f[(6 + i, j)], dtheta[i], epsilon = 1e-5);
            }
        }
    }

    #[test]
    fn constant_velocity_noise_is_the_closed_form() {
        let m = Model::new(&Params::default());
        let dt = 0.7;
        // Target along x: x is the line of sight, y and z are lateral.
        let q = m.process_noise(
            dt,
            Some(&Vector3::new(20.0, 0.0, 0.0)),
            &UnitQuaternion::identity(),
            &Vector3::zeros(),
        );
        let s = Params::default()
            .linear_accel_noise_mps2_per_sqrt_hz
            .powi(2);
        assert_relative_eq!(q[(0, 0)], s * dt.powi(3) / 3.0, max_relative = 1e-12);
        assert_relative_eq!(q[(0, 3)], s * dt.powi(2) / 2.0, max_relative = 1e-12);
        assert_relative_eq!(q[(3, 3)], s * dt, max_relative = 1e-12);
        let sl = Params::default()
            .lateral_accel_noise_mps2_per_sqrt_hz
            .powi(2);
        assert_relative_eq!(q[(1, 1)], sl * dt.powi(3) / 3.0, max_relative = 1e-12);
        assert_relative_eq!(q[(5, 5)], sl * dt, max_relative = 1e-12);
        assert!(q[(0, 1)].abs() < 1e-18 && q[(3, 4)].abs() < 1e-18);
        // At the origin: isotropic at the line-of-sight PSD.
        let q0 = m.process_noise(
            dt,
            Some(&Vector3::zeros()),
            &UnitQuaternion::identity(),
            &Vector3::zeros(),
        );
        assert_relative_eq!(q0[(4, 4)], s * dt, max_relative = 1e-12);
        // Not converged: isotropic linear noise, the initial angular noise.
        let qi = m.process_noise(dt, None, &UnitQuaternion::identity(), &Vector3::zeros());
        assert_relative_eq!(qi[(4, 4)], s * dt, max_relative = 1e-12);
        let si = Params::default()
            .initial_angular_accel_noise_radps2_per_sqrt_hz
            .powi(2);
        assert_relative_eq!(qi[(9, 9)], si * dt, max_relative = 1e-12);
        let s = Params::default()
            .angular_accel_noise_radps2_per_sqrt_hz
            .powi(2);
        assert_relative_eq!(q[(6, 6)], s * dt.powi(3) / 3.0, max_relative = 1e-12);
        assert_relative_eq!(q[(9, 9)], s * dt, max_relative = 1e-12);
    }
}
