//! Motion of the scene: target translation (constant velocity, glideslope approach or
//! Clohessy–Wiltshire relative orbit), target attitude (constant body rate: tumble), and the platform
//! (scanner carrier) attitude, either a roll/pitch/yaw profile or samples received from an IMU.
//!
//! Frames: `odom` is the chaser's local frame; `base_link` sits at its origin and only rotates
//! (`odom_from_base_link`). Target poses are `odom_from_target`. With Clohessy–Wiltshire motion,
//! `odom` is the chaser's Hill (LVLH) frame: x radial (away from the Earth), y along-track, z orbit normal.

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

/// Translation of an object in `odom`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum Translation {
    /// p(t) = p0 + v t.
    Linear {
        /// p0 \[m\].
        position_m: [f64; 3],
        /// v \[m/s\].
        #[serde(default)]
        velocity_m_s: [f64; 3],
    },
    /// Glideslope approach: p(t) = p_f + (p0 − p_f) e^(−t/τ) (closing speed proportional to the
    /// remaining distance, as in a standard docking glideslope).
    Glideslope {
        /// p0 \[m\].
        start_position_m: [f64; 3],
        /// p_f \[m\].
        final_position_m: [f64; 3],
        /// τ \[s\].
        time_constant_s: f64,
    },
    /// Clohessy–Wiltshire relative orbit in the Hill frame with mean motion n.
    ClohessyWiltshire {
        /// Initial relative position \[m\].
        position_m: [f64; 3],
        /// Initial relative velocity \[m/s\].
        velocity_m_s: [f64; 3],
        /// Mean motion n of the reference orbit \[rad/s\] (LEO ≈ 0.00113).
        mean_motion_rad_s: f64,
    },
}

impl Translation {
    /// Position \[m\] and velocity \[m/s\] at time `t` \[s\].
    pub fn state(&self, t: f64) -> (Vector3<f64>, Vector3<f64>) {
        match self {
            Translation::Linear {
                position_m,
                velocity_m_s,
            } => {
                let v = Vector3::from(*velocity_m_s);
                (Vector3::from(*position_m) + v * t, v)
            }
            Translation::Glideslope {
                start_position_m,
                final_position_m,
                time_constant_s,
            } => {
                let (p0, pf) = (
                    Vector3::from(*start_position_m),
                    Vector3::from(*final_position_m),
                );
                let e = (-t / time_constant_s).exp();
                (pf + (p0 - pf) * e, -(p0 - pf) * e / *time_constant_s)
            }
            Translation::ClohessyWiltshire {
                position_m,
                velocity_m_s,
                mean_motion_rad_s,
            } => cw_state(
                Vector3::from(*position_m),
                Vector3::from(*velocity_m_s),
                *mean_motion_rad_s,
                t,
            ),
        }
    }
}

/// Closed-form Clohessy–Wiltshire solution (x radial, y along-track, z cross-track).
pub fn cw_state(
    p0: Vector3<f64>,
    v0: Vector3<f64>,
    n: f64,
    t: f64,
) -> (Vector3<f64>, Vector3<f64>) {
    if n == 0.0 {
        return (p0 + v0 * t, v0);
    }
    let (s, c) = (n * t).sin_cos();
    let (x0, y0, z0) = (p0.x, p0.y, p0.z);
    let (u0, w0, q0) = (v0.x, v0.y, v0.z);
    let x = (4.0 - 3.0 * c) * x0 + s / n * u0 + 2.0 / n * (1.0 - c) * w0;
    let y =
        6.0 * (s - n * t) * x0 + y0 - 2.0 / n * (1.0 - c) * u0 + (4.0 * s - 3.0 * n * t) / n * w0;
    let z = z0 * c + q0 / n * s;
    let vx = 3.0 * n * s * x0 + c * u0 + 2.0 * s * w0;
    let vy = 6.0 * n * (c - 1.0) * x0 - 2.0 * s * u0 + (4.0 * c - 3.0) * w0;
    let vz = -z0 * n * s + q0 * c;
    (Vector3::new(x, y, z), Vector3::new(vx, vy, vz))
}

/// Attitude of an object: q(t) = q0 · exp(ω_body t) (a constant body rate: spin or tumble about a fixed axis).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Attitude {
    /// Initial roll, pitch, yaw of the body in `odom` \[rad\].
    pub rpy_rad: [f64; 3],
    /// Body-frame angular velocity \[rad/s\].
    pub angular_velocity_rad_s: [f64; 3],
}

impl Default for Attitude {
    fn default() -> Self {
        Attitude {
            rpy_rad: [0.0; 3],
            angular_velocity_rad_s: [0.0; 3],
        }
    }
}

impl Attitude {
    /// `odom_from_body` rotation at `t`.
    pub fn at(&self, t: f64) -> UnitQuaternion<f64> {
        let q0 =
            UnitQuaternion::from_euler_angles(self.rpy_rad[0], self.rpy_rad[1], self.rpy_rad[2]);
        q0 * UnitQuaternion::from_scaled_axis(Vector3::from(self.angular_velocity_rad_s) * t)
    }
}

/// Complete motion of one object.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObjectMotion {
    /// Translation.
    pub translation: Translation,
    /// Attitude.
    #[serde(default)]
    pub attitude: Attitude,
}

impl ObjectMotion {
    /// `odom_from_target` at `t` \[s\].
    pub fn pose(&self, t: f64) -> Isometry3<f64> {
        Isometry3::from_parts(
            Translation3::from(self.translation.state(t).0),
            self.attitude.at(t),
        )
    }
}

/// Platform roll/pitch/yaw profile: angle_k(t) = offset_k + rate_k t + amplitude_k sin(2π f_k t + phase_k).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PlatformProfile {
    /// Constant roll, pitch, yaw \[rad\].
    pub offset_rpy_rad: [f64; 3],
    /// Constant rates \[rad/s\].
    pub rate_rpy_rad_s: [f64; 3],
    /// Oscillation amplitudes \[rad\].
    pub amplitude_rpy_rad: [f64; 3],
    /// Oscillation frequencies \[Hz\].
    pub frequency_hz: [f64; 3],
    /// Oscillation phases \[rad\].
    pub phase_rad: [f64; 3],
}

impl Default for PlatformProfile {
    fn default() -> Self {
        PlatformProfile {
            offset_rpy_rad: [0.0; 3],
            rate_rpy_rad_s: [0.0; 3],
            amplitude_rpy_rad: [0.0; 3],
            frequency_hz: [0.0; 3],
            phase_rad: [0.0; 3],
        }
    }
}

impl PlatformProfile {
    /// `odom_from_base_link` rotation at `t`.
    pub fn at(&self, t: f64) -> UnitQuaternion<f64> {
        let a = |k: usize| {
            self.offset_rpy_rad[k]
                + self.rate_rpy_rad_s[k] * t
                + self.amplitude_rpy_rad[k]
                    * (2.0 * std::f64::consts::PI * self.frequency_hz[k] * t + self.phase_rad[k])
                        .sin()
        };
        UnitQuaternion::from_euler_angles(a(0), a(1), a(2))
    }
}

/// Default of [`AttitudeTrack`]'s staleness limit (parameter `imu_timeout_s`) \[s\].
pub const DEFAULT_IMU_TIMEOUT_S: f64 = 0.5;
/// Default of [`AttitudeTrack`]'s clock-jump limit (parameter `imu_clock_jump_s`) \[s\].
pub const DEFAULT_IMU_CLOCK_JUMP_S: f64 = 2.0;

/// Platform attitude received from outside (an IMU): timestamped orientations, interpolated by slerp
/// between samples and extrapolated with the nearest sample's angular velocity beyond them, for at
/// most `timeout_s`; farther out the attitude reached at that limit is held (and reported stale).
#[derive(Debug, Clone, PartialEq)]
pub struct AttitudeTrack {
    samples: std::collections::VecDeque<(f64, UnitQuaternion<f64>, Vector3<f64>)>,
    capacity: usize,
    timeout_s: f64,
    clock_jump_s: f64,
}

impl Default for AttitudeTrack {
    fn default() -> Self {
        AttitudeTrack::new(2)
    }
}

/// Why an attitude sample was refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum AttitudeSampleError {
    /// NaN or infinite time, orientation or rate.
    #[error("attitude sample has a non-finite value")]
    NonFinite,
    /// The orientation quaternion has (near) zero norm.
    #[error("attitude quaternion has zero norm")]
    ZeroQuaternion,
    /// Older than the newest sample held (by no more than the clock-jump limit).
    #[error("attitude sample at {0} s is older than the newest held")]
    OutOfOrder(f64),
}

/// What [`AttitudeTrack::push`] did with an accepted sample.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum AttitudePush {
    /// Appended after the samples held.
    Appended,
    /// The sample was older than the newest held by more than the clock-jump limit (a clock jump,
    /// a restarted IMU, a looping bag, or a sample stamped in the future before it): every sample
    /// held was dropped and the track restarted from this one.
    Restarted {
        /// Stamp of the newest sample that was held \[s\].
        previous_newest_s: f64,
        /// Number of samples dropped.
        dropped: usize,
    },
}

/// The attitude read from an [`AttitudeTrack`] at one time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrackAttitude {
    /// `odom_from_base_link`.
    pub rotation: UnitQuaternion<f64>,
    /// How far the time lies outside the samples held (after the newest or before the oldest)
    /// \[s\]; 0 between them.
    pub gap_s: f64,
    /// Whether `gap_s` exceeds the staleness limit: the attitude is held at the limit, not
    /// extrapolated further.
    pub stale: bool,
}

impl AttitudeTrack {
    /// A track holding up to `capacity` samples (≥ 2), with the default staleness limit
    /// [`DEFAULT_IMU_TIMEOUT_S`] and clock-jump limit [`DEFAULT_IMU_CLOCK_JUMP_S`].
    pub fn new(capacity: usize) -> AttitudeTrack {
        AttitudeTrack {
            samples: Default::default(),
            capacity: capacity.max(2),
            timeout_s: DEFAULT_IMU_TIMEOUT_S,
            clock_jump_s: DEFAULT_IMU_CLOCK_JUMP_S,
        }
    }

    /// Sets the limits: `timeout_s` \[s\], how far beyond the samples the attitude is extrapolated
    /// before it is held; `clock_jump_s` \[s\], how much older than the newest sample a sample must
    /// be to restart the track rather than be refused as out of order. Non-finite or negative
    /// values are taken as 0 (validated parameters never are).
    pub fn with_limits(mut self, timeout_s: f64, clock_jump_s: f64) -> AttitudeTrack {
        let clean = |x: f64| if x.is_finite() && x > 0.0 { x } else { 0.0 };
        self.timeout_s = clean(timeout_s);
        self.clock_jump_s = clean(clock_jump_s);
        self
    }

    /// The staleness limit \[s\].
    pub fn timeout_s(&self) -> f64 {
        self.timeout_s
    }

    /// Add a sample: time \[s\], orientation `odom_from_base_link` (x, y, z, w; normalised here), body rate \[rad/s\].
    ///
    /// A sample older than the newest held is refused ([`AttitudeSampleError::OutOfOrder`]) unless
    /// it is older by more than the clock-jump limit: then the track restarts from it
    /// ([`AttitudePush::Restarted`]).
    pub fn push(
        &mut self,
        t: f64,
        xyzw: [f64; 4],
        rate_rad_s: [f64; 3],
    ) -> Result<AttitudePush, AttitudeSampleError> {
        if !t.is_finite() || xyzw.iter().chain(rate_rad_s.iter()).any(|x| !x.is_finite()) {
            return Err(AttitudeSampleError::NonFinite);
        }
        let q = nalgebra::Quaternion::new(xyzw[3], xyzw[0], xyzw[1], xyzw[2]);
        let Some(q) = UnitQuaternion::try_new(q, 1e-9) else {
            return Err(AttitudeSampleError::ZeroQuaternion);
        };
        let mut outcome = AttitudePush::Appended;
        if let Some(&(newest, _, _)) = self.samples.back() {
            if newest - t > self.clock_jump_s {
                outcome = AttitudePush::Restarted {
                    previous_newest_s: newest,
                    dropped: self.samples.len(),
                };
                self.samples.clear();
            } else if newest > t {
                return Err(AttitudeSampleError::OutOfOrder(t));
            }
        }
        if self.samples.len() == self.capacity {
            self.samples.pop_front();
        }
        self.samples.push_back((t, q, Vector3::from(rate_rad_s)));
        Ok(outcome)
    }

    /// Number of samples held.
    pub fn len(&self) -> usize {
        self.samples.len()
    }

    /// Whether no sample has arrived.
    pub fn is_empty(&self) -> bool {
        self.samples.is_empty()
    }

    /// Orientation at `t`, or `None` before the first sample arrives (see [`Self::sample`]).
    pub fn at(&self, t: f64) -> Option<UnitQuaternion<f64>> {
        self.sample(t).map(|s| s.rotation)
    }

    /// Orientation at `t` with how far `t` lies outside the samples, or `None` before the first
    /// sample arrives. Outside the samples the nearest one is extrapolated with its rate for at
    /// most the staleness limit; beyond it the attitude at the limit is held.
    pub fn sample(&self, t: f64) -> Option<TrackAttitude> {
        let first = self.samples.front()?;
        let last = self.samples.back()?;
        let outside = |s: &(f64, UnitQuaternion<f64>, Vector3<f64>), dt: f64| {
            let gap_s = dt.abs();
            let held = dt.clamp(-self.timeout_s, self.timeout_s);
            TrackAttitude {
                rotation: s.1 * UnitQuaternion::from_scaled_axis(s.2 * held),
                gap_s,
                stale: gap_s > self.timeout_s,
            }
        };
        if t <= first.0 {
            return Some(outside(first, t - first.0));
        }
        if t >= last.0 {
            return Some(outside(last, t - last.0));
        }
        let k = self.samples.partition_point(|s| s.0 <= t);
        let (a, b) = (&self.samples[k - 1], &self.samples[k]);
        let s = if b.0 > a.0 {
            (t - a.0) / (b.0 - a.0)
        } else {
            0.0
        };
        Some(TrackAttitude {
            rotation: a.1.slerp(&b.1, s),
            gap_s: 0.0,
            stale: false,
        })
    }
}
