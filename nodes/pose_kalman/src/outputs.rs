//! Outputs: the paper's Table 1 quantities with 1σ, and ROS-layout pose / twist covariances.
//!
//! Conventions (those of `msgs/fts_msgs/msg/DockingState.msg`):
//! * range `|p|`, range rate `p·v/|p|`, with `p` the target origin in the reference frame;
//! * azimuth `atan2(x, z)` (positive right), elevation `atan2(-y, sqrt(x² + z²))` (positive up), in the
//!   optical reference frame, and their time derivatives;
//! * roll, pitch, yaw of `R = body_from_reference * reference_from_target = Rz(yaw) Ry(pitch) Rx(roll)`
//!   (aerospace 3-2-1), the body axes being x forward, y left, z up (`scanner_link`); the paper's
//!   "direction cosine matrix converted into pitch, roll, yaw". At pitch = ±90° roll and yaw are not
//!   separable and their σ grow without bound (the filter itself has no such singularity);
//! * attitude rate: angular velocity of the target relative to the reference frame, target body axes.
//!
//! The 1σ come from linearised propagation `Σ_y = J P Jᵀ`, the Jacobian `J` of the output with respect to
//! the 12-dimensional error state taken by central differences on the nominal state (angle outputs
//! differenced modulo 2π).

use nalgebra::{SMatrix, UnitQuaternion, Vector3};

use crate::model::{Cov12, Nominal};
use crate::platform::PlatformMotion;
use crate::so3;

/// Track status, as the strings of DockingState.status.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Status {
    /// Not yet converged since (re)initialisation: fewer than `tracking_after_measurements` measurements, or
    /// the velocity (or, with the attitude measured, body-rate) 1σ still above `converged_velocity_sigma_mps`
    /// (`converged_angular_rate_sigma_radps`). Latched: once converged a track does not return to it.
    Initialising,
    /// Measurements arriving.
    Tracking,
    /// No accepted measurement for more than `coasting_after_s`: prediction only.
    Coasting,
    /// No accepted measurement for more than `reinit_timeout_s`: estimate not valid.
    Lost,
}

impl Status {
    /// The DockingState.status string.
    pub fn as_str(self) -> &'static str {
        match self {
            Status::Initialising => "initialising",
            Status::Tracking => "tracking",
            Status::Coasting => "coasting",
            Status::Lost => "lost",
        }
    }
}

/// A value with its 1σ.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Quantity {
    /// The value.
    pub value: f64,
    /// Its 1σ (same unit).
    pub sigma: f64,
}

/// The paper's Table 1 quantities (units in the names).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct DockingQuantities {
    /// Range \[m\].
    pub range_m: Quantity,
    /// Range rate [m/s].
    pub range_rate_mps: Quantity,
    /// Azimuth \[rad\].
    pub azimuth_rad: Quantity,
    /// Elevation \[rad\].
    pub elevation_rad: Quantity,
    /// Azimuth rate [rad/s].
    pub azimuth_rate_radps: Quantity,
    /// Elevation rate [rad/s].
    pub elevation_rate_radps: Quantity,
    /// Roll \[rad\].
    pub roll_rad: Quantity,
    /// Pitch \[rad\].
    pub pitch_rad: Quantity,
    /// Yaw \[rad\].
    pub yaw_rad: Quantity,
    /// Attitude rate, target body axes, relative to the reference frame [rad/s].
    pub attitude_rate_radps: [Quantity; 3],
}

/// Number of Table 1 values from [`table1_values`].
pub const TABLE1_LEN: usize = 12;
/// Indices in [`table1_values`] that are angles (differenced modulo 2π).
const ANGLE_OUTPUTS: [usize; 5] = [2, 3, 6, 7, 8];

/// The Table 1 values `[range, range_rate, azimuth, elevation, azimuth_rate, elevation_rate, roll, pitch,
/// yaw, rate_x, rate_y, rate_z]` from position `p`, velocity `v` (reference frame), attitude
/// `reference_from_target` and the body rate relative to the reference frame.
pub fn table1_values(
    p: &Vector3<f64>,
    v: &Vector3<f64>,
    reference_from_target: &UnitQuaternion<f64>,
    relative_rate_radps: &Vector3<f64>,
    body_from_reference: &UnitQuaternion<f64>,
) -> [f64; TABLE1_LEN] {
    let range = p.norm();
    let range_rate = if range > 0.0 { p.dot(v) / range } else { 0.0 };
    let h2 = p.x * p.x + p.z * p.z;
    let h = h2.sqrt();
    let az = p.x.atan2(p.z);
    let el = (-p.y).atan2(h);
    let az_rate = if h2 > 0.0 {
        (p.z * v.x - p.x * v.z) / h2
    } else {
        0.0
    };
    let el_rate = if h > 0.0 && range > 0.0 {
        let hdot = (p.x * v.x + p.z * v.z) / h;
        (-h * v.y + p.y * hdot) / (range * range)
    } else {
        0.0
    };
    let (roll, pitch, yaw) = (body_from_reference * reference_from_target).euler_angles();
    [
        range,
        range_rate,
        az,
        el,
        az_rate,
        el_rate,
        roll,
        pitch,
        yaw,
        relative_rate_radps.x,
        relative_rate_radps.y,
        relative_rate_radps.z,
    ]
}

/// A filter estimate at one time: the state, its covariance and what is needed to express outputs.
#[derive(Debug, Clone, PartialEq)]
pub struct Estimate {
    /// Time of the estimate \[s\].
    pub stamp_s: f64,
    /// Track status.
    pub status: Status,
    /// Time since the last accepted measurement \[s\].
    pub time_since_measurement_s: f64,
    /// Nominal state.
    pub state: Nominal,
    /// Error-state covariance (order of [`StateBlock`](crate::StateBlock)).
    pub covariance: Cov12,
    /// Angular velocity of the reference frame with respect to inertial space, reference axes [rad/s].
    pub reference_rate_radps: Vector3<f64>,
    /// Rotation from the reference frame to the roll/pitch/yaw body axes.
    pub body_from_reference: UnitQuaternion<f64>,
    /// True when `state` and `covariance` are in the platform-stabilised frame (odom axes and origin)
    /// rather than the reference frame: the Table 1 outputs and ROS covariances are then in odom and need
    /// [`Estimate::to_reference`] first.
    pub stabilised: bool,
    /// False while the track has had only position (centroid) measurements: the attitude, body rate and
    /// their covariance are then placeholders, and [`Estimate::docking`] reports roll, pitch, yaw and the
    /// attitude rates as NaN (unavailable).
    pub attitude_valid: bool,
}

impl Estimate {
    /// True unless the track is lost.
    pub fn is_valid(&self) -> bool {
        self.status != Status::Lost
    }

    /// Angular velocity of the target relative to the reference frame, target body axes [rad/s].
    pub fn relative_rate_radps(&self) -> Vector3<f64> {
        relative_rate(&self.state, &self.reference_rate_radps)
    }

    /// The estimate expressed in the reference frame at its time, given the platform's motion then
    /// (`odom_from_reference` with its angular velocity ω and origin velocity u, odom axes). With
    /// `p_o = t + R p`: `p = Rᵀ (p_o - t)`, `v = Rᵀ (v_o - u) - (Rᵀω) × p`, attitude `Rᵀ q_o`, body rate
    /// unchanged (it is w.r.t. inertial space), reference-frame rate `Rᵀ (ω_model + ω)`; the covariance by
    /// the exact Jacobian of that map (the platform motion is taken as exact: TF carries no covariance).
    /// An unstabilised estimate is returned unchanged.
    pub fn to_reference(&self, platform: &PlatformMotion) -> Estimate {
        if !self.stabilised {
            return self.clone();
        }
        let t = &platform.odom_from_reference;
        let rt = t.rotation.inverse();
        let rtm = *rt.to_rotation_matrix().matrix();
        let w_ref = rt * platform.angular_velocity_radps;
        let x = &self.state;
        let p = rt * (x.position_m - t.translation.vector);
        let v = rt * (x.velocity_mps - platform.linear_velocity_mps) - w_ref.cross(&p);
        let mut j = Cov12::zeros();
        j.fixed_view_mut::<3, 3>(0, 0).copy_from(&rtm);
        j.fixed_view_mut::<3, 3>(3, 0)
            .copy_from(&(-so3::skew(&w_ref) * rtm));
        j.fixed_view_mut::<3, 3>(3, 3).copy_from(&rtm);
        j.fixed_view_mut::<3, 3>(6, 6).copy_from(&rtm);
        j.fixed_view_mut::<3, 3>(9, 9)
            .copy_from(&nalgebra::Matrix3::identity());
        let mut cov = j * self.covariance * j.transpose();
        cov = (cov + cov.transpose()) * 0.5;
        Estimate {
            stamp_s: self.stamp_s,
            status: self.status,
            time_since_measurement_s: self.time_since_measurement_s,
            state: Nominal {
                position_m: p,
                velocity_mps: v,
                attitude: rt * x.attitude,
                inertial_rate_radps: x.inertial_rate_radps,
            },
            covariance: cov,
            reference_rate_radps: rt
                * (self.reference_rate_radps + platform.angular_velocity_radps),
            body_from_reference: self.body_from_reference,
            stabilised: false,
            attitude_valid: self.attitude_valid,
        }
    }

    /// Pose covariance in the ROS PoseWithCovariance layout (row-major 6×6 over x, y, z, rotation about the
    /// reference x, y, z) [m², rad²].
    pub fn pose_covariance(&self) -> [f64; 36] {
        const IDX: [usize; 6] = [0, 1, 2, 6, 7, 8];
        let mut out = [0.0; 36];
        for (i, a) in IDX.iter().enumerate() {
            for (j, b) in IDX.iter().enumerate() {
                out[6 * i + j] = self.covariance[(*a, *b)];
            }
        }
        if !self.attitude_valid {
            mark_rotation_unmeasured(&mut out);
        }
        out
    }

    /// Twist in the target body frame (nav_msgs/Odometry convention: `child_frame_id` axes): linear velocity
    /// `Rᵀ v` [m/s], angular velocity relative to the reference frame [rad/s], and its 6×6 covariance
    /// (row-major, linear then angular).
    pub fn body_twist(&self) -> (Vector3<f64>, Vector3<f64>, [f64; 36]) {
        let omega = self.reference_rate_radps;
        let f = |x: &Nominal| -> [f64; 6] {
            let lin = x.attitude.inverse() * x.velocity_mps;
            let ang = relative_rate(x, &omega);
            [lin.x, lin.y, lin.z, ang.x, ang.y, ang.z]
        };
        let y = f(&self.state);
        let cov = propagate::<6>(&self.state, &self.covariance, &f, &[]);
        let mut out = [0.0; 36];
        for i in 0..6 {
            for j in 0..6 {
                out[6 * i + j] = cov[(i, j)];
            }
        }
        if !self.attitude_valid {
            mark_rotation_unmeasured(&mut out);
        }
        (
            Vector3::new(y[0], y[1], y[2]),
            Vector3::new(y[3], y[4], y[5]),
            out,
        )
    }

    /// The Table 1 quantities with their 1σ; without an attitude measurement yet (`attitude_valid` false)
    /// roll, pitch, yaw and the attitude rates are NaN, value and σ.
    pub fn docking(&self) -> DockingQuantities {
        let omega = self.reference_rate_radps;
        let b = self.body_from_reference;
        let f = |x: &Nominal| -> [f64; TABLE1_LEN] {
            table1_values(
                &x.position_m,
                &x.velocity_mps,
                &x.attitude,
                &relative_rate(x, &omega),
                &b,
            )
        };
        let y = f(&self.state);
        let cov = propagate::<TABLE1_LEN>(&self.state, &self.covariance, &f, &ANGLE_OUTPUTS);
        let valid = self.attitude_valid;
        let q = |i: usize| {
            if !valid && i >= 6 {
                return Quantity {
                    value: f64::NAN,
                    sigma: f64::NAN,
                };
            }
            Quantity {
                value: y[i],
                sigma: cov[(i, i)].max(0.0).sqrt(),
            }
        };
        DockingQuantities {
            range_m: q(0),
            range_rate_mps: q(1),
            azimuth_rad: q(2),
            elevation_rad: q(3),
            azimuth_rate_radps: q(4),
            elevation_rate_radps: q(5),
            roll_rad: q(6),
            pitch_rad: q(7),
            yaw_rad: q(8),
            attitude_rate_radps: [q(9), q(10), q(11)],
        }
    }
}

/// Variance [rad², (rad/s)²] written for the angular block of a 6×6 ROS covariance while the attitude has
/// not been measured: the coarse-centroid contract's "not measured" (`docs/architecture.md`).
pub const UNMEASURED_ANGULAR_VARIANCE: f64 = 1e6;

/// Angular rows and columns of a row-major 6×6 (linear, angular) covariance set to "not measured":
/// diagonal [`UNMEASURED_ANGULAR_VARIANCE`], no correlation.
fn mark_rotation_unmeasured(c: &mut [f64; 36]) {
    for i in 3..6 {
        for j in 0..6 {
            c[6 * i + j] = 0.0;
            c[6 * j + i] = 0.0;
        }
        c[7 * i] = UNMEASURED_ANGULAR_VARIANCE;
    }
}

fn relative_rate(x: &Nominal, omega_ref: &Vector3<f64>) -> Vector3<f64> {
    x.inertial_rate_radps - x.attitude.inverse() * omega_ref
}

/// Applies the error-state increment `dx` to the nominal state.
fn boxplus(x: &Nominal, i: usize, h: f64) -> Nominal {
    let mut y = x.clone();
    let mut d = Vector3::zeros();
    d[i % 3] = h;
    match i / 3 {
        0 => y.position_m += d,
        1 => y.velocity_mps += d,
        2 => y.attitude = so3::exp(&d) * y.attitude,
        _ => y.inertial_rate_radps += d,
    }
    y
}

/// `J P Jᵀ` with `J` by central differences of `f` over the 12 error-state components.
fn propagate<const M: usize>(
    x: &Nominal,
    p: &Cov12,
    f: &dyn Fn(&Nominal) -> [f64; M],
    angles: &[usize],
) -> SMatrix<f64, M, M> {
    let scale = [
        x.position_m.norm().max(1.0),
        x.velocity_mps.norm().max(1e-2),
        1.0,
        x.inertial_rate_radps.norm().max(1e-2),
    ];
    let mut j = SMatrix::<f64, M, 12>::zeros();
    for c in 0..12 {
        let h = 1e-6 * scale[c / 3];
        let yp = f(&boxplus(x, c, h));
        let ym = f(&boxplus(x, c, -h));
        for r in 0..M {
            let mut d = yp[r] - ym[r];
            if angles.contains(&r) {
                d = so3::wrap_angle(d);
            }
            j[(r, c)] = d / (2.0 * h);
        }
    }
    j * p * j.transpose()
}
