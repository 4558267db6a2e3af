//! The error-state (multiplicative) extended Kalman filter on relative pose and motion.
//!
//! Paper section 2: "it is advisable to feed the measurements into a Kalman filter. This provides for
//! continuous prediction of spacecraft motion and estimation of probable errors in location."
//!
//! * Nominal state: [`Nominal`] (position, velocity, attitude quaternion, body rate); error state of
//!   dimension 12 in the order of [`StateBlock`], with the attitude error a rotation vector on the left in
//!   reference axes (no Euler angles anywhere in the filter, so any attitude works).
//! * Update: Joseph form `P = (I-KH) P (I-KH)ᵀ + K R Kᵀ`, error injection, the ESKF reset Jacobian, and
//!   symmetrisation.
//! * Input checks (robot_localization style): non-finite stamps, poses or covariances and degenerate
//!   quaternions are rejected; variances below the floors (zero, negative) are raised and counted; a
//!   covariance that is not positive definite after that has its correlations dropped (counted). A
//!   covariance that carries no information — position 1σ above [`Params::max_measurement_std_m`] in every
//!   direction, or, for a full pose, attitude 1σ above π rad in every direction — is rejected
//!   ([`Rejection::Uninformative`], counted): fusing it would change nothing but keep the track "valid".
//! * Mahalanobis gate at [`Params::mahalanobis_gate_chi2`] (6 degrees of freedom).
//! * Symmetry: a measurement may carry the model's symmetry-equivalent poses; the one nearest the prediction
//!   (smallest Mahalanobis distance) is used, so the estimate never flips between them. The measurement
//!   covariance is applied unchanged to the chosen equivalent (the rotation covariance is in reference axes,
//!   which a body-fixed symmetry leaves unchanged).
//! * Late measurements (policy): the filter keeps the measurements of the last [`Params::history_s`] seconds
//!   with the state before each. A measurement older than the newest one but inside that window is inserted
//!   in stamp order and the filter is re-run from the stored state before it (robot_localization's
//!   "smooth lagged data"). Older ones are rejected and counted; one older than the newest by more than
//!   `max(history_s, reinit_timeout_s)` is taken as the clock jumping back (below). A measurement with the
//!   same stamp as one already accepted is a duplicate (counted, ignored) — this is how the pose and the
//!   match of the same frame combine.
//! * Re-initialisation: once [`Params::reinit_timeout_s`] has passed without an accepted measurement (the
//!   track is lost), the next valid one initialises the filter afresh (position and attitude from the
//!   measurement and its covariance, relative velocity and rate zero with the initial sigmas), whatever its
//!   stamp.
//! * Outlier stamps (policy): while the track is not lost at the time a measurement is processed (the
//!   `now_s` of [`PoseFilter::process_at`]; [`PoseFilter::process`] takes the stamp itself), a measurement
//!   that would end it by its stamp alone — later than the newest accepted one by more than
//!   `reinit_timeout_s` (a future stamp), or older than the newest by more than
//!   `max(history_s, reinit_timeout_s)` (a zero or stale stamp, a clock jumping back) — is rejected
//!   ([`Rejection::StampJump`], counted) and leaves the track, its history and its time line alone. Only
//!   when [`Params::stamp_jump_confirmations`] consecutive such measurements agree on a new time line
//!   (stamps increasing, each within `reinit_timeout_s` of the previous: a clock reset, a restarted source)
//!   is the track re-initialised, once, on them (the first initialises, the others update;
//!   [`Counters::stamp_jump_reinitialisations`]).

use std::collections::VecDeque;

use nalgebra::{
    Isometry3, Matrix3, Matrix6, Quaternion, SMatrix, UnitQuaternion, Vector3, Vector6,
};

use crate::model::{Cov12, Model, Nominal};
use crate::outputs::{Estimate, Status};
use crate::params::Params;
use crate::platform::PlatformMotion;
use crate::{Error, so3};

/// Named blocks of the 12-dimensional error state (offset of each 3-vector).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StateBlock {
    /// Position error, reference frame \[m\].
    Position = 0,
    /// Velocity error, reference frame [m/s].
    Velocity = 3,
    /// Attitude error, rotation vector in reference axes (left) \[rad\].
    Attitude = 6,
    /// Body angular-rate error, target axes [rad/s].
    AngularRate = 9,
}

impl StateBlock {
    /// Index of the first component of the block in the error state.
    pub fn offset(self) -> usize {
        self as usize
    }
}

/// A pose: position and orientation (`reference_from_target`) as it comes from a message (the quaternion may
/// be unnormalised or invalid; the filter checks it).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pose {
    /// Position of the target origin in the reference frame \[m\].
    pub position_m: Vector3<f64>,
    /// Orientation `reference_from_target` (x, y, z, w as in geometry_msgs/Quaternion).
    pub orientation: Quaternion<f64>,
}

impl Pose {
    /// A pose from a position and a unit quaternion.
    pub fn new(position_m: Vector3<f64>, orientation: UnitQuaternion<f64>) -> Self {
        Self {
            position_m,
            orientation: orientation.into_inner(),
        }
    }
}

/// One pose measurement (geometry_msgs/PoseWithCovarianceStamped, plus the symmetry-equivalent poses of a
/// fts_msgs/ModelMatch when available).
#[derive(Debug, Clone, PartialEq)]
pub struct PoseMeasurement {
    /// Measurement time \[s\] (the header stamp).
    pub stamp_s: f64,
    /// The measured pose.
    pub pose: Pose,
    /// Row-major 6×6 covariance over (x, y, z, rotation about x, y, z) — the ROS PoseWithCovariance layout;
    /// rotations about the fixed axes of the reference frame [m², rad²].
    pub covariance: [f64; 36],
    /// Poses equivalent to `pose` under the model's symmetry (may include `pose`; may be empty).
    pub equivalent_poses: Vec<Pose>,
    /// `odom_from_reference` at `stamp_s`: the pose of the measurement frame in the chaser's non-rotating
    /// local frame `odom` (platform attitude and scanner lever arm, from TF). With it the filter runs in
    /// the platform-stabilised frame (odom axes and origin), so the platform's roll, pitch and yaw do not
    /// appear as target motion; without it (`None`) the reference frame itself is taken as inertial (the
    /// filter frame is the reference frame). A track keeps one kind: a measurement of the other kind
    /// re-initialises the filter (counted in [`Counters::frame_changes`]).
    pub odom_from_reference: Option<Isometry3<f64>>,
}

/// Why a measurement was not used. Each is counted in [`Counters`].
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum Rejection {
    /// Non-finite or degenerate input.
    #[error("invalid measurement: {0}")]
    Invalid(String),
    /// Failed the Mahalanobis gate.
    #[error(
        "outlier: squared Mahalanobis distance {mahalanobis_d2:.3} exceeds the gate {gate:.3} (mahalanobis_gate_chi2)"
    )]
    Gated {
        /// Squared Mahalanobis distance of the nearest equivalent pose.
        mahalanobis_d2: f64,
        /// The gate.
        gate: f64,
    },
    /// Older than the re-filtering window.
    #[error(
        "late measurement: {age_s:.3} s older than the newest, beyond history_s = {history_s} s"
    )]
    TooOld {
        /// How much older than the newest measurement \[s\].
        age_s: f64,
        /// The window \[s\].
        history_s: f64,
    },
    /// The stamp is implausibly far from the time line of a track that is not lost (see the module
    /// documentation: outlier stamps).
    #[error(
        "stamp {stamp_s:.3} s is {jump_s:+.3} s from the track's newest measurement while the track is not lost: rejected as an outlier stamp ({seen} of the {needed} consecutive measurements on a new time line that re-initialise, stamp_jump_confirmations)"
    )]
    StampJump {
        /// The measurement's stamp \[s\].
        stamp_s: f64,
        /// Its distance from the track's time line (the newest accepted measurement, forward; the newest
        /// measurement, backward) \[s\].
        jump_s: f64,
        /// Consecutive measurements on this new time line so far, this one included.
        seen: u32,
        /// [`Params::stamp_jump_confirmations`].
        needed: u32,
    },
    /// Same stamp as a measurement already accepted.
    #[error("duplicate: a measurement with stamp {stamp_s} s was already accepted")]
    Duplicate {
        /// The stamp \[s\].
        stamp_s: f64,
    },
    /// The innovation covariance or the updated covariance was not positive definite.
    #[error("numerical failure: {0}")]
    Numerical(&'static str),
    /// The covariance says the measurement tells nothing (see the module documentation: input checks).
    #[error("uninformative covariance: {0}")]
    Uninformative(String),
}

/// How a measurement was used.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Accepted {
    /// It (re-)initialised the filter.
    Initialised {
        /// True when a previous track existed (timeout or clock jump).
        reinitialised: bool,
    },
    /// It updated the filter.
    Updated {
        /// Squared Mahalanobis distance of the innovation.
        mahalanobis_d2: f64,
        /// Index of the pose used: 0 is `pose`, `i >= 1` is `equivalent_poses[i - 1]`.
        pose_index: usize,
        /// True when it arrived late and the filter was re-run from the stored state before it.
        refiltered: bool,
    },
}

/// Counters for `/diagnostics`; never reset except by [`PoseFilter::reset`].
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Counters {
    /// Measurements given to [`PoseFilter::process`].
    pub received: u64,
    /// Used (initialisations and updates).
    pub accepted: u64,
    /// Rejected as non-finite or degenerate.
    pub rejected_invalid: u64,
    /// Rejected as carrying no information ([`Rejection::Uninformative`]).
    pub rejected_uninformative: u64,
    /// Rejected by the Mahalanobis gate.
    pub rejected_outlier: u64,
    /// Rejected as older than the re-filtering window.
    pub rejected_late: u64,
    /// Ignored as duplicates of an accepted stamp.
    pub duplicates: u64,
    /// Rejected as outlier stamps ([`Rejection::StampJump`]).
    pub rejected_stamp_jump: u64,
    /// Re-initialisations on [`Params::stamp_jump_confirmations`] consecutive measurements agreeing on a new
    /// time line (a clock reset or a restarted source; also in `reinitialisations`).
    pub stamp_jump_reinitialisations: u64,
    /// Rejected for a numerical failure.
    pub rejected_numerical: u64,
    /// Late measurements inserted in order with the filter re-run.
    pub refiltered: u64,
    /// Variances raised to the floors (zero, negative or tiny).
    pub floored_variances: u64,
    /// Covariances not positive definite whose correlations were dropped.
    pub repaired_covariances: u64,
    /// Quaternions that were normalised (norm off 1 by more than 1e-3).
    pub renormalised_quaternions: u64,
    /// Invalid equivalent poses dropped from otherwise valid measurements.
    pub dropped_equivalent_poses: u64,
    /// Updates that used a symmetry-equivalent pose rather than the primary one.
    pub equivalent_pose_used: u64,
    /// First initialisations.
    pub initialisations: u64,
    /// Re-initialisations (timeout without accepted measurements or clock jump back).
    pub reinitialisations: u64,
    /// Re-initialisations because a measurement with `odom_from_reference` followed one without, or the
    /// reverse (the filter frame changed).
    pub frame_changes: u64,
    /// Re-initialisations of a track that was still initialising when the adaptive noise scale went up
    /// (its velocity and rate came from overconfident measurements; also in `reinitialisations`).
    pub unconfirmed_reinitialisations: u64,
    /// Changes of the adaptive measurement-covariance scale (see [`Params::adaptive_measurement_noise`]).
    pub noise_scale_changes: u64,
    /// Re-acquisitions: a fresh track started from `reacquire_after_gated` consecutive gated measurements
    /// replaced the current one (also in `reinitialisations`).
    pub reacquisitions: u64,
    /// Position-only updates from centroid measurements (rotation variance ≥
    /// [`UNMEASURED_ROTATION_VARIANCE_RAD2`]).
    pub position_only_updates: u64,
    /// Attitude initialisations: the first full pose measurement of a track that had only centroid
    /// measurements until then.
    pub attitude_initialisations: u64,
}

/// A measurement whose rotation variances are all at least this \[rad²\] does not measure the attitude
/// (the coarse centroid contract of `docs/architecture.md`: model_matching sends 1e6): it updates the
/// position only, with the 3-dof gate [`Params::position_only_gate_chi2`], and never sets the attitude.
pub const UNMEASURED_ROTATION_VARIANCE_RAD2: f64 = 1e3;
/// Attitude variance per axis of a track that has had no attitude measurement yet \[rad²\] (π²: unknown).
const UNKNOWN_ATTITUDE_VARIANCE_RAD2: f64 = std::f64::consts::PI * std::f64::consts::PI;

/// Sanitised measurement.
#[derive(Debug, Clone)]
struct Clean {
    stamp_s: f64,
    /// Candidate poses in the filter frame.
    candidates: Vec<(Vector3<f64>, UnitQuaternion<f64>)>,
    /// Covariance in the filter frame, as given (before any scaling).
    r: Matrix6<f64>,
    /// True when the measurement was brought into the platform-stabilised (odom) frame.
    stabilised: bool,
    /// True when it measures the position only (rotation variances ≥ [`UNMEASURED_ROTATION_VARIANCE_RAD2`]).
    position_only: bool,
}

/// Filter state at a time.
#[derive(Debug, Clone)]
struct State {
    t_s: f64,
    x: Nominal,
    p: Cov12,
    last_accepted_s: f64,
    accepted_since_init: u32,
    /// The state is in the platform-stabilised (odom) frame.
    stabilised: bool,
    /// Adaptive measurement-covariance scale (variance factor, >= 1).
    noise_scale: f64,
    /// Squared Mahalanobis distances since the last adaptation step.
    nis: Vec<f64>,
    /// The attitude has been measured (false while the track has had centroid measurements only).
    attitude_measured: bool,
    /// Gated measurements since the last accepted one.
    consecutive_gated: u32,
    /// The convergence criteria were met (latched until re-initialisation; see [`PoseFilter::estimate`]).
    converged: bool,
    /// Accepted full-pose measurements in a row with innovations within `converged_innovation_chi2`.
    consistent_run: u32,
}

#[derive(Debug, Clone)]
struct Entry {
    m: Clean,
    before: Option<State>,
    accepted: bool,
}

/// The pose filter: owns the state, the measurement history and the counters.
///
/// # Example
/// ```
/// use nalgebra::{UnitQuaternion, Vector3};
/// use pose_kalman::{Params, PoseFilter, PoseMeasurement, Pose};
/// let mut f = PoseFilter::new(&Params::default()).unwrap();
/// let mut cov = [0.0; 36];
/// for i in 0..3 { cov[i * 7] = 1e-4; cov[(i + 3) * 7] = 1e-5; }
/// for k in 0..10 {
///     let t = 0.1 * k as f64;
///     let m = PoseMeasurement {
///         stamp_s: t,
///         pose: Pose::new(Vector3::new(0.0, 0.0, 20.0 - 0.1 * t), UnitQuaternion::identity()),
///         covariance: cov,
///         equivalent_poses: vec![],
///         odom_from_reference: None,
///     };
///     f.process(&m).unwrap();
/// }
/// let e = f.estimate(1.0).unwrap();
/// let d = e.docking();
/// assert!((d.range_m.value - 19.9).abs() < 0.02);
/// assert!((d.range_rate_mps.value + 0.1).abs() < 0.05);
/// ```
#[derive(Debug, Clone)]
pub struct PoseFilter {
    params: Params,
    model: Model,
    body_from_reference: UnitQuaternion<f64>,
    state: Option<State>,
    history: VecDeque<Entry>,
    /// Consecutive outlier-stamp measurements that may start a new time line (oldest first).
    new_timeline: Vec<Clean>,
    counters: Counters,
}

/// Maximum number of measurements kept for re-filtering, whatever `history_s`.
const MAX_HISTORY: usize = 4096;
/// Stamps closer than this are the same stamp \[s\].
const SAME_STAMP_S: f64 = 1e-9;
/// Median of the chi-square distribution with 6 degrees of freedom.
const CHI2_6_MEDIAN: f64 = 5.348_120_627;
/// The adaptive scale changes only when the window's median NIS is off its expectation by more than this
/// factor (either way): about 3σ of the median of 20 χ²₆ samples, so an honest covariance is left alone.
const ADAPT_DEADBAND: f64 = 1.5;

fn symmetrise<const N: usize>(m: &mut SMatrix<f64, N, N>) {
    let t = m.transpose();
    *m = (*m + t) * 0.5;
}

impl PoseFilter {
    /// Builds a filter after validating the parameters.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] from [`Params::validate`].
    pub fn new(params: &Params) -> Result<Self, Error> {
        params.validate()?;
        let [r, p, y] = params.body_from_reference_rpy_rad;
        Ok(Self {
            params: params.clone(),
            model: Model::new(params),
            body_from_reference: UnitQuaternion::from_euler_angles(r, p, y),
            state: None,
            history: VecDeque::new(),
            new_timeline: Vec::new(),
            counters: Counters::default(),
        })
    }

    /// Replaces the parameters while keeping the state, history and counters (for run-time tuning of
    /// noise, gate, floors and timeouts). A changed process model, mean motion or LVLH rotation takes
    /// effect from the next prediction on; the rate state keeps its meaning (rate w.r.t. inertial space).
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] from [`Params::validate`]; the filter is then unchanged.
    pub fn set_params(&mut self, params: &Params) -> Result<(), Error> {
        let next = Self::new(params)?;
        self.params = next.params;
        self.model = next.model;
        self.body_from_reference = next.body_from_reference;
        self.prune();
        Ok(())
    }

    /// The parameters in use.
    pub fn params(&self) -> &Params {
        &self.params
    }

    /// The counters.
    pub fn counters(&self) -> &Counters {
        &self.counters
    }

    /// True once a measurement has initialised the filter.
    pub fn is_initialised(&self) -> bool {
        self.state.is_some()
    }

    /// Time of the filter state (the newest accepted measurement) \[s\].
    pub fn state_time_s(&self) -> Option<f64> {
        self.state.as_ref().map(|s| s.t_s)
    }

    /// Time of the newest accepted measurement \[s\].
    pub fn last_accepted_s(&self) -> Option<f64> {
        self.state.as_ref().map(|s| s.last_accepted_s)
    }

    /// Forgets the state, history and counters.
    pub fn reset(&mut self) {
        self.state = None;
        self.history.clear();
        self.new_timeline.clear();
        self.counters = Counters::default();
    }

    /// Processes one measurement at the time of its own stamp: [`Self::process_at`] with `now_s =
    /// m.stamp_s` (for replays and in-process pipelines, where a measurement is processed when it is
    /// stamped). A future stamp cannot then be told from the end of a long gap, and re-initialises a track
    /// as the first measurement after `reinit_timeout_s` does; a stamp far in the past is an outlier stamp.
    ///
    /// # Errors
    /// The [`Rejection`] that kept the measurement out; it is counted in [`Counters`].
    pub fn process(&mut self, m: &PoseMeasurement) -> Result<Accepted, Rejection> {
        self.process_at(m, m.stamp_s)
    }

    /// Processes one measurement (see the module documentation for the policies) at time `now_s` on the
    /// stamps' clock (the node's ROS time when it is received): a track with an accepted measurement within
    /// `reinit_timeout_s` of `now_s` is not lost, and a single measurement whose stamp is far from its time
    /// line is rejected as an outlier stamp rather than restarting it. A non-finite `now_s` is taken as the
    /// stamp ([`Self::process`]).
    ///
    /// # Errors
    /// The [`Rejection`] that kept the measurement out; it is counted in [`Counters`].
    pub fn process_at(&mut self, m: &PoseMeasurement, now_s: f64) -> Result<Accepted, Rejection> {
        self.counters.received += 1;
        let clean = match self.sanitise(m) {
            Ok(c) => c,
            Err(e) => {
                let r = Err(e);
                self.count(&r);
                return r;
            }
        };
        let now_s = if now_s.is_finite() {
            now_s
        } else {
            clean.stamp_s
        };
        if let Some(jump_s) = self.stamp_jump(&clean, now_s) {
            let result = self.off_timeline(clean, jump_s);
            self.count(&result);
            return result;
        }
        self.new_timeline.clear();
        let frame_change = self
            .state
            .as_ref()
            .is_some_and(|s| s.stabilised != clean.stabilised);
        let scale_before = self.state.as_ref().map(|s| s.noise_scale);
        let position_only = clean.position_only;
        let had_attitude = self.state.as_ref().map(|s| s.attitude_measured);
        let unconfirmed = self.state.as_ref().is_some_and(|s| {
            s.accepted_since_init < self.params.tracking_after_measurements
                && clean.stamp_s - s.last_accepted_s <= self.params.reinit_timeout_s
        });
        let latest = self.history.back().map(|e| e.m.stamp_s);
        let result = match latest {
            Some(latest) if clean.stamp_s <= latest + SAME_STAMP_S => {
                self.process_late(clean, latest)
            }
            _ => {
                let before = self.state.clone();
                let recent = self.recent_rejected(self.history.len());
                let (state, result) = self.step(before.as_ref(), &clean, &recent);
                if let Some(s) = state {
                    self.state = Some(s);
                }
                self.history.push_back(Entry {
                    m: clean,
                    before,
                    accepted: result.is_ok(),
                });
                self.prune();
                result
            }
        };
        self.count(&result);
        if position_only && matches!(result, Ok(Accepted::Updated { .. })) {
            self.counters.position_only_updates += 1;
        }
        if had_attitude == Some(false)
            && matches!(result, Ok(Accepted::Updated { .. }))
            && self.state.as_ref().is_some_and(|s| s.attitude_measured)
        {
            self.counters.attitude_initialisations += 1;
        }
        if matches!(result, Ok(Accepted::Initialised { .. })) {
            if self
                .state
                .as_ref()
                .is_some_and(|s| s.accepted_since_init > 1)
            {
                self.counters.reacquisitions += 1;
            } else if frame_change {
                self.counters.frame_changes += 1;
            } else if unconfirmed {
                self.counters.unconfirmed_reinitialisations += 1;
            }
        }
        if let (Some(a), Some(b)) = (scale_before, self.state.as_ref().map(|s| s.noise_scale))
            && a != b
        {
            self.counters.noise_scale_changes += 1;
        }
        result
    }

    /// The adaptive measurement-covariance scale in use (variance factor; 1 without adaptation).
    pub fn noise_scale(&self) -> f64 {
        self.state.as_ref().map_or(1.0, |s| s.noise_scale)
    }

    /// True when the track is in the platform-stabilised (odom) frame.
    pub fn is_stabilised(&self) -> bool {
        self.state.as_ref().is_some_and(|s| s.stabilised)
    }

    fn count(&mut self, r: &Result<Accepted, Rejection>) {
        let c = &mut self.counters;
        match r {
            Ok(a) => {
                c.accepted += 1;
                match a {
                    Accepted::Initialised { reinitialised } => {
                        if *reinitialised {
                            c.reinitialisations += 1;
                        } else {
                            c.initialisations += 1;
                        }
                    }
                    Accepted::Updated {
                        pose_index,
                        refiltered,
                        ..
                    } => {
                        if *pose_index > 0 {
                            c.equivalent_pose_used += 1;
                        }
                        if *refiltered {
                            c.refiltered += 1;
                        }
                    }
                }
            }
            Err(Rejection::Invalid(_)) => c.rejected_invalid += 1,
            Err(Rejection::Uninformative(_)) => c.rejected_uninformative += 1,
            Err(Rejection::Gated { .. }) => c.rejected_outlier += 1,
            Err(Rejection::TooOld { .. }) => c.rejected_late += 1,
            Err(Rejection::Duplicate { .. }) => c.duplicates += 1,
            Err(Rejection::StampJump { .. }) => c.rejected_stamp_jump += 1,
            Err(Rejection::Numerical(_)) => c.rejected_numerical += 1,
        }
    }

    /// The measurements rejected in a row just before history entry `end` (oldest first), at most
    /// `reacquire_after_gated` of them.
    fn recent_rejected(&self, end: usize) -> Vec<Clean> {
        let n = self.params.reacquire_after_gated as usize;
        if n < 2 {
            return Vec::new();
        }
        let mut v: Vec<Clean> = self
            .history
            .range(..end.min(self.history.len()))
            .rev()
            .take_while(|e| !e.accepted)
            .take(n)
            .map(|e| e.m.clone())
            .collect();
        v.reverse();
        v
    }

    /// The jump of `m`'s stamp off the time line of a track that is not lost at `now_s` (module
    /// documentation: outlier stamps), or `None` when `m` is on it, when there is no track or when the
    /// track is lost.
    fn stamp_jump(&self, m: &Clean, now_s: f64) -> Option<f64> {
        let s = self.state.as_ref()?;
        let timeout = self.params.reinit_timeout_s;
        if now_s - s.last_accepted_s > timeout {
            return None;
        }
        let forward = m.stamp_s - s.last_accepted_s;
        if forward > timeout {
            return Some(forward);
        }
        let latest = self.history.back().map_or(s.t_s, |e| e.m.stamp_s);
        let back = latest - m.stamp_s;
        (back > self.params.history_s.max(timeout)).then_some(-back)
    }

    /// An outlier-stamp measurement (`jump_s` off the track's time line): rejected, unless it completes a
    /// run of [`Params::stamp_jump_confirmations`] consecutive ones on a new time line, which then
    /// re-initialises the track.
    fn off_timeline(&mut self, m: Clean, jump_s: f64) -> Result<Accepted, Rejection> {
        let timeout = self.params.reinit_timeout_s;
        match self.new_timeline.last() {
            Some(last) if (m.stamp_s - last.stamp_s).abs() <= SAME_STAMP_S => {
                return Err(Rejection::Duplicate { stamp_s: m.stamp_s });
            }
            Some(last) if m.stamp_s > last.stamp_s && m.stamp_s - last.stamp_s <= timeout => {}
            _ => self.new_timeline.clear(),
        }
        let stamp_s = m.stamp_s;
        self.new_timeline.push(m);
        let needed = self.params.stamp_jump_confirmations.max(1);
        let seen = u32::try_from(self.new_timeline.len()).unwrap_or(u32::MAX);
        if seen < needed {
            return Err(Rejection::StampJump {
                stamp_s,
                jump_s,
                seen,
                needed,
            });
        }
        // A new time line: start again on it, as if the filter had started with these measurements (the
        // adaptive noise scale, which describes the sensor, is kept).
        let run = std::mem::take(&mut self.new_timeline);
        let previous = self.state.take();
        self.history.clear();
        let mut state: Option<State> = None;
        for c in run {
            let before = state.clone();
            let (next, r) = match &state {
                None => (
                    Some(self.initialise(&c, previous.as_ref())),
                    Ok(Accepted::Initialised {
                        reinitialised: true,
                    }),
                ),
                Some(s) => self.step(Some(s), &c, &[]),
            };
            if next.is_some() {
                state = next;
            }
            self.history.push_back(Entry {
                m: c,
                before,
                accepted: r.is_ok(),
            });
        }
        self.state = state;
        self.prune();
        self.counters.stamp_jump_reinitialisations += 1;
        Ok(Accepted::Initialised {
            reinitialised: true,
        })
    }

    fn prune(&mut self) {
        let Some(latest) = self.history.back().map(|e| e.m.stamp_s) else {
            return;
        };
        while self.history.len() > 1
            && (self.history.len() > MAX_HISTORY
                || self
                    .history
                    .front()
                    .is_some_and(|e| e.m.stamp_s < latest - self.params.history_s))
        {
            self.history.pop_front();
        }
    }

    fn process_late(&mut self, clean: Clean, latest: f64) -> Result<Accepted, Rejection> {
        let age_s = latest - clean.stamp_s;
        let window = self.params.history_s;
        if age_s > window.max(self.params.reinit_timeout_s) {
            // Clock jumped back (simulation restart, bag loop): start again from this measurement.
            let had = self.state.is_some();
            self.state = None;
            self.history.clear();
            let (state, result) = self.step(None, &clean, &[]);
            self.state = state;
            self.history.push_back(Entry {
                m: clean,
                before: None,
                accepted: result.is_ok(),
            });
            return result.map(|a| match a {
                Accepted::Initialised { .. } => Accepted::Initialised { reinitialised: had },
                other => other,
            });
        }
        if age_s > window {
            return Err(Rejection::TooOld {
                age_s,
                history_s: window,
            });
        }
        // Duplicate of an accepted stamp; a rejected entry of the same stamp is replaced.
        if let Some(i) = self
            .history
            .iter()
            .position(|e| (e.m.stamp_s - clean.stamp_s).abs() <= SAME_STAMP_S)
        {
            if self.history[i].accepted {
                return Err(Rejection::Duplicate {
                    stamp_s: clean.stamp_s,
                });
            }
            let _ = self.history.remove(i);
        }
        let k = self
            .history
            .iter()
            .position(|e| e.m.stamp_s > clean.stamp_s)
            .unwrap_or(self.history.len());
        let start = if k < self.history.len() {
            self.history[k].before.clone()
        } else {
            self.state.clone()
        };
        self.history.insert(
            k,
            Entry {
                m: clean,
                before: None,
                accepted: false,
            },
        );
        let mut state = start;
        let mut own: Option<Result<Accepted, Rejection>> = None;
        for i in k..self.history.len() {
            self.history[i].before = state.clone();
            let recent = self.recent_rejected(i);
            let (next, r) = self.step(state.as_ref(), &self.history[i].m, &recent);
            self.history[i].accepted = r.is_ok();
            if next.is_some() {
                state = next;
            }
            if i == k {
                own = Some(r);
            }
        }
        self.state = state;
        self.prune();
        match own {
            Some(Ok(Accepted::Updated {
                mahalanobis_d2,
                pose_index,
                ..
            })) => Ok(Accepted::Updated {
                mahalanobis_d2,
                pose_index,
                refiltered: true,
            }),
            Some(r) => r,
            None => Err(Rejection::Numerical("late measurement not replayed")),
        }
    }

    /// One filter step from `state` (pure): initialise, re-initialise or predict + update.
    /// `recent`: the measurements rejected since the last accepted one, oldest first (for re-acquisition).
    fn step(
        &self,
        state: Option<&State>,
        m: &Clean,
        recent: &[Clean],
    ) -> (Option<State>, Result<Accepted, Rejection>) {
        match state {
            None => (
                Some(self.initialise(m, None)),
                Ok(Accepted::Initialised {
                    reinitialised: false,
                }),
            ),
            Some(s)
                if m.stamp_s - s.last_accepted_s > self.params.reinit_timeout_s
                    || s.stabilised != m.stabilised =>
            {
                (
                    Some(self.initialise(m, Some(s))),
                    Ok(Accepted::Initialised {
                        reinitialised: true,
                    }),
                )
            }
            Some(s) => {
                let pred = self.predict(s, m.stamp_s);
                match self.update(pred, m) {
                    Ok((mut next, d2, idx)) => {
                        if !m.position_only {
                            self.adapt(&mut next, d2);
                        }
                        next.consecutive_gated = 0;
                        if !m.position_only {
                            next.consistent_run = if d2 <= self.params.converged_innovation_chi2 {
                                next.consistent_run.saturating_add(1)
                            } else {
                                0
                            };
                        }
                        next.converged = next.converged || self.is_converged(&next);
                        (
                            Some(next),
                            Ok(Accepted::Updated {
                                mahalanobis_d2: d2,
                                pose_index: idx,
                                refiltered: false,
                            }),
                        )
                    }
                    Err(e) => {
                        // A gated measurement still counts as evidence about the measurement noise:
                        // a consistently overconfident stream is otherwise all gated and never learnt.
                        if let Rejection::Gated { mahalanobis_d2, .. } = e {
                            let mut kept = s.clone();
                            if !m.position_only {
                                self.adapt(&mut kept, mahalanobis_d2);
                            }
                            kept.consecutive_gated = kept.consecutive_gated.saturating_add(1);
                            // A lone outlier rejected by the gate (a flipped or mis-identified frame)
                            // says nothing against the state and leaves the consistency run alone;
                            // a second in a row may be the state going wrong, and restarts it.
                            if !m.position_only && kept.consecutive_gated > 1 {
                                kept.consistent_run = 0;
                            }
                            if let Some(fresh) = self.reacquire(&kept, recent, m) {
                                return (
                                    Some(fresh),
                                    Ok(Accepted::Initialised {
                                        reinitialised: true,
                                    }),
                                );
                            }
                            // A track still initialising whose velocity and rate came from two or three
                            // measurements weighted with a covariance now known to be too small (the
                            // adaptive scale just went up) is started again from this measurement,
                            // rather than coasting on a wrong rate until reinit_timeout_s.
                            if kept.accepted_since_init < self.params.tracking_after_measurements
                                && kept.noise_scale > s.noise_scale
                            {
                                return (
                                    Some(self.initialise(m, Some(&kept))),
                                    Ok(Accepted::Initialised {
                                        reinitialised: true,
                                    }),
                                );
                            }
                            (Some(kept), Err(e))
                        } else {
                            (None, Err(e))
                        }
                    }
                }
            }
        }
    }

    /// Re-acquisition (see [`Params::reacquire_after_gated`]): once `kept` has gated that many measurements in
    /// a row, a fresh track is initialised on the first of them (`recent` holds the earlier ones) and
    /// updated with the rest; it is returned when it accepts every one. Two-point (and more) initialisation:
    /// the fresh track's velocity and rate come from the agreeing measurements themselves.
    fn reacquire(&self, kept: &State, recent: &[Clean], m: &Clean) -> Option<State> {
        let n = self.params.reacquire_after_gated as usize;
        if n < 2 || (kept.consecutive_gated as usize) < n || recent.len() + 1 < n {
            return None;
        }
        let window = &recent[recent.len() + 1 - n..];
        let mut fresh = self.initialise(&window[0], Some(kept));
        for c in window[1..].iter().chain(std::iter::once(m)) {
            let pred = self.predict(&fresh, c.stamp_s);
            let (next, _, _) = self.update(pred, c).ok()?;
            fresh = next;
        }
        fresh.converged = self.is_converged(&fresh);
        Some(fresh)
    }

    /// The attitude error of a pose measured at an uncertain instant of its frame
    /// ([`Params::measurement_time_sigma_s`]): the attitude moves at `a = R w - omega_ref` (filter axes,
    /// rad/s), so a time error `δt` of 1σ `σt` is a rotation error `a δt` of covariance
    /// `σt² E[a aᵀ] = σt² (â âᵀ + R P_ww Rᵀ)`, with `â` from the predicted attitude and rate `x` and
    /// `P_ww` the rate covariance (body axes); it is added to the rotation block of `r` (reference axes, as
    /// the filter's attitude error). While the rate is unknown (a new track) the term is isotropic,
    /// `σt² P_ww`; once it is known, it is along the spin axis.
    fn add_timing_covariance(&self, r: &mut Matrix6<f64>, x: &Nominal, p_ww: &Matrix3<f64>) {
        let ts2 = self.params.measurement_time_sigma_s.powi(2);
        if ts2 == 0.0 {
            return;
        }
        let rot: Matrix3<f64> = *x.attitude.to_rotation_matrix().matrix();
        let a = rot * x.inertial_rate_radps - self.model.reference_rate();
        let mut block = r.fixed_view_mut::<3, 3>(3, 3);
        block += (a * a.transpose() + rot * p_ww * rot.transpose()) * ts2;
    }

    /// Variance factor applied to the measurement covariance in state `s`.
    fn r_scale(&self, s: Option<&State>) -> f64 {
        self.params.measurement_covariance_scale * s.map_or(1.0, |s| s.noise_scale)
    }

    /// Adaptive measurement noise (robust covariance matching): the squared Mahalanobis distances of the
    /// last `adaptive_noise_window` measurements (accepted or gated) are collected; when the window is
    /// full its median is compared with the χ²₆ median, and if it is off by more than [`ADAPT_DEADBAND`]
    /// the scale is multiplied by the ratio, within `[1, max_adaptive_noise_scale]`. The median ignores
    /// sporadic outliers (up to half the window), which the gate keeps rejecting, and gross outliers
    /// (d² beyond the gate even at the largest scale) are not counted at all; the scale never goes
    /// below 1, so the filter never trusts a measurement more than its sender does. Limitation: moderate
    /// outliers in more than half of the measurements for a whole window do inflate the scale (the
    /// median's breakdown point).
    fn adapt(&self, s: &mut State, d2: f64) {
        // An innovation too large for any allowed scale to explain (beyond the gate even at
        // max_adaptive_noise_scale) is a gross outlier — a symmetry flip, a wrong match — and is no
        // evidence about the noise level: it is left out, so even a stream of mostly such outliers
        // cannot inflate the covariance.
        // While the track is still initialising it is itself unconfirmed (its velocity and rate may
        // be the cause of the large innovations), so every distance counts then.
        let limit = self.params.mahalanobis_gate_chi2 * self.params.max_adaptive_noise_scale;
        let initialising = s.accepted_since_init < self.params.tracking_after_measurements;
        if !self.params.adaptive_measurement_noise
            || !d2.is_finite()
            || (!initialising && d2 * s.noise_scale > limit)
        {
            return;
        }
        s.nis.push(d2);
        if s.nis.len() < self.params.adaptive_noise_window as usize {
            return;
        }
        let mut v = std::mem::take(&mut s.nis);
        v.sort_by(f64::total_cmp);
        let n = v.len();
        let median = if n % 2 == 1 {
            v[n / 2]
        } else {
            0.5 * (v[n / 2 - 1] + v[n / 2])
        };
        let ratio = median / CHI2_6_MEDIAN;
        if !(1.0 / ADAPT_DEADBAND..=ADAPT_DEADBAND).contains(&ratio) {
            s.noise_scale =
                (s.noise_scale * ratio).clamp(1.0, self.params.max_adaptive_noise_scale);
        }
        // The window starts afresh (its distances were computed with the old scale).
        s.nis = Vec::with_capacity(v.capacity());
    }

    /// A fresh state from `m`; the adaptive noise scale learnt by a previous track is kept (it describes
    /// the sensor, not the track).
    fn initialise(&self, m: &Clean, previous: Option<&State>) -> State {
        let (pos, att) = m.candidates[0];
        let rel_zero = att.inverse() * self.model.reference_rate();
        let noise_scale = previous.map_or(1.0, |s| s.noise_scale);
        let nis = previous.map_or_else(Vec::new, |s| s.nis.clone());
        let mut r = m.r * (self.params.measurement_covariance_scale * noise_scale);
        let x = Nominal {
            position_m: pos,
            velocity_mps: Vector3::zeros(),
            attitude: att,
            inertial_rate_radps: rel_zero,
        };
        let sw = self.params.initial_angular_rate_sigma_radps.powi(2);
        if !m.position_only {
            self.add_timing_covariance(&mut r, &x, &(Matrix3::identity() * sw));
        }
        let mut p = Cov12::zeros();
        for (i, a) in [0usize, 1, 2, 6, 7, 8].iter().enumerate() {
            for (j, b) in [0usize, 1, 2, 6, 7, 8].iter().enumerate() {
                p[(*a, *b)] = r[(i, j)];
            }
        }
        if m.position_only {
            // The attitude is unknown: no correlation with the position, π² per axis.
            p.fixed_view_mut::<3, 3>(6, 0).fill(0.0);
            p.fixed_view_mut::<3, 3>(0, 6).fill(0.0);
            p.fixed_view_mut::<3, 3>(6, 6)
                .copy_from(&(Matrix3::identity() * UNKNOWN_ATTITUDE_VARIANCE_RAD2));
        }
        let sv = self.params.initial_velocity_sigma_mps.powi(2);
        for i in 0..3 {
            p[(3 + i, 3 + i)] = sv;
            p[(9 + i, 9 + i)] = sw;
        }
        State {
            t_s: m.stamp_s,
            x,
            p,
            last_accepted_s: m.stamp_s,
            accepted_since_init: 1,
            stabilised: m.stabilised,
            noise_scale,
            nis,
            attitude_measured: !m.position_only,
            consecutive_gated: 0,
            converged: false,
            consistent_run: 0,
        }
    }

    /// The convergence criteria (status `initialising` until they are met once): at least
    /// `tracking_after_measurements` accepted, the velocity 1σ at most `converged_velocity_sigma_mps` on every
    /// axis and, once the attitude is measured, the body-rate 1σ at most `converged_angular_rate_sigma_radps`
    /// and the last `converged_consistent_measurements` full-pose innovations within `converged_innovation_chi2`.
    fn is_converged(&self, s: &State) -> bool {
        let sv = self.params.converged_velocity_sigma_mps.powi(2);
        let sw = self.params.converged_angular_rate_sigma_radps.powi(2);
        s.accepted_since_init >= self.params.tracking_after_measurements
            && (3..6).all(|i| s.p[(i, i)] <= sv)
            && (!s.attitude_measured || (9..12).all(|i| s.p[(i, i)] <= sw))
            && (!s.attitude_measured
                || s.consistent_run >= self.params.converged_consistent_measurements)
    }

    /// First attitude of a track that had centroid measurements only: the attitude (and a zero relative rate)
    /// from the full measurement `m`, with its rotation covariance and the initial rate sigma, uncorrelated
    /// with position and velocity, which are kept. The position part of `m` then updates the position.
    fn initialise_attitude(&self, s: &mut State, m: &Clean) {
        let (_, att) = m.candidates[0];
        s.x.attitude = att;
        s.x.inertial_rate_radps = att.inverse() * self.model.reference_rate();
        let sw = self.params.initial_angular_rate_sigma_radps.powi(2);
        let mut r = m.r * self.r_scale(Some(s));
        self.add_timing_covariance(&mut r, &s.x, &(Matrix3::identity() * sw));
        for i in 6..12 {
            for j in 0..12 {
                s.p[(i, j)] = 0.0;
                s.p[(j, i)] = 0.0;
            }
        }
        s.p.fixed_view_mut::<3, 3>(6, 6)
            .copy_from(&r.fixed_view::<3, 3>(3, 3));
        for i in 9..12 {
            s.p[(i, i)] = sw;
        }
        s.attitude_measured = true;
        s.converged = false;
    }

    fn predict(&self, s: &State, t_s: f64) -> State {
        let dt = t_s - s.t_s;
        if dt <= 0.0 {
            return s.clone();
        }
        let x = self.model.predict_nominal(&s.x, dt);
        // Until the track has converged its velocity and rate still carry the start-up frames (the
        // matcher's first ones can be biased by centimetres and tenths of a degree while claiming
        // millimetres and hundredths): isotropic linear noise and the larger initial angular noise let
        // them forget those; once converged, the small lateral noise and the nominal angular noise.
        let los = s.converged.then_some(&s.x.position_m);
        let f = self
            .model
            .transition(dt, &x.attitude, &s.x.inertial_rate_radps);
        let q = self
            .model
            .process_noise(dt, los, &x.attitude, &s.x.inertial_rate_radps);
        let mut p = f * s.p * f.transpose() + q;
        symmetrise(&mut p);
        State {
            t_s,
            x,
            p,
            last_accepted_s: s.last_accepted_s,
            accepted_since_init: s.accepted_since_init,
            stabilised: s.stabilised,
            noise_scale: s.noise_scale,
            nis: s.nis.clone(),
            attitude_measured: s.attitude_measured,
            consecutive_gated: s.consecutive_gated,
            converged: s.converged,
            consistent_run: s.consistent_run,
        }
    }

    /// Position-only update (a centroid measurement, or the position part of the first full measurement
    /// of a track without attitude): H selects the position, 3-dof gate.
    fn update_position(&self, mut s: State, m: &Clean) -> Result<(State, f64, usize), Rejection> {
        let mut pht = SMatrix::<f64, 12, 3>::zeros();
        for j in 0..3 {
            pht.set_column(j, &s.p.column(j));
        }
        let hph: Matrix3<f64> = pht.fixed_view::<3, 3>(0, 0).into_owned();
        let r_eff: Matrix3<f64> = m.r.fixed_view::<3, 3>(0, 0) * self.r_scale(Some(&s));
        let mut sm = hph + r_eff;
        symmetrise(&mut sm);
        let chol = sm.cholesky().ok_or(Rejection::Numerical(
            "innovation covariance not positive definite",
        ))?;
        let r = m.candidates[0].0 - s.x.position_m;
        let d2 = r.dot(&chol.solve(&r));
        if !d2.is_finite() {
            return Err(Rejection::Numerical("non-finite Mahalanobis distance"));
        }
        if d2 > self.params.position_only_gate_chi2 {
            return Err(Rejection::Gated {
                mahalanobis_d2: d2,
                gate: self.params.position_only_gate_chi2,
            });
        }
        let k: SMatrix<f64, 12, 3> = chol.solve(&pht.transpose()).transpose();
        let dx = k * r;
        let mut ikh = Cov12::identity();
        for c in 0..3 {
            for i in 0..12 {
                ikh[(i, c)] -= k[(i, c)];
            }
        }
        let p = ikh * s.p * ikh.transpose() + k * r_eff * k.transpose();
        inject(&mut s, &dx, p)?;
        s.last_accepted_s = m.stamp_s;
        s.accepted_since_init = s.accepted_since_init.saturating_add(1);
        Ok((s, d2, 0))
    }

    fn update(&self, mut s: State, m: &Clean) -> Result<(State, f64, usize), Rejection> {
        if m.position_only {
            return self.update_position(s, m);
        }
        if !s.attitude_measured {
            self.initialise_attitude(&mut s, m);
            return self.update_position(s, m);
        }
        const IDX: [usize; 6] = [0, 1, 2, 6, 7, 8];
        // P Hᵀ (12×6) and H P Hᵀ (6×6): H selects position and attitude.
        let mut pht = SMatrix::<f64, 12, 6>::zeros();
        for (j, c) in IDX.iter().enumerate() {
            pht.set_column(j, &s.p.column(*c));
        }
        let mut hph = Matrix6::zeros();
        for (i, r) in IDX.iter().enumerate() {
            hph.set_row(i, &pht.row(*r));
        }
        let mut r_eff = m.r * self.r_scale(Some(&s));
        let p_ww: Matrix3<f64> = s.p.fixed_view::<3, 3>(9, 9).into_owned();
        self.add_timing_covariance(&mut r_eff, &s.x, &p_ww);
        let mut sm = hph + r_eff;
        symmetrise(&mut sm);
        let chol = sm.cholesky().ok_or(Rejection::Numerical(
            "innovation covariance not positive definite",
        ))?;
        let residual = |(pos, att): &(Vector3<f64>, UnitQuaternion<f64>)| {
            let dp = pos - s.x.position_m;
            let dth = so3::log(&(att * s.x.attitude.inverse()));
            Vector6::new(dp.x, dp.y, dp.z, dth.x, dth.y, dth.z)
        };
        let mut best: Option<(f64, usize, Vector6<f64>)> = None;
        for (i, c) in m.candidates.iter().enumerate() {
            let r = residual(c);
            let d2 = r.dot(&chol.solve(&r));
            if best.as_ref().is_none_or(|b| d2 < b.0) {
                best = Some((d2, i, r));
            }
        }
        let (d2, idx, r) = best.ok_or(Rejection::Numerical("no candidate pose"))?;
        if !d2.is_finite() {
            return Err(Rejection::Numerical("non-finite Mahalanobis distance"));
        }
        if d2 > self.params.mahalanobis_gate_chi2 {
            return Err(Rejection::Gated {
                mahalanobis_d2: d2,
                gate: self.params.mahalanobis_gate_chi2,
            });
        }
        // K = P Hᵀ S⁻¹.
        let k: SMatrix<f64, 12, 6> = chol.solve(&pht.transpose()).transpose();
        let dx = k * r;
        let mut ikh = Cov12::identity();
        for (j, c) in IDX.iter().enumerate() {
            for i in 0..12 {
                ikh[(i, *c)] -= k[(i, j)];
            }
        }
        let p = ikh * s.p * ikh.transpose() + k * r_eff * k.transpose();
        inject(&mut s, &dx, p)?;
        s.last_accepted_s = m.stamp_s;
        s.accepted_since_init = s.accepted_since_init.saturating_add(1);
        Ok((s, d2, idx))
    }

    fn sanitise(&mut self, m: &PoseMeasurement) -> Result<Clean, Rejection> {
        if !m.stamp_s.is_finite() {
            return Err(Rejection::Invalid(format!(
                "stamp {} s is not finite",
                m.stamp_s
            )));
        }
        if let Some(i) = m.covariance.iter().position(|v| !v.is_finite()) {
            return Err(Rejection::Invalid(format!(
                "covariance[{i}] = {} is not finite",
                m.covariance[i]
            )));
        }
        let primary = match check_pose(&m.pose) {
            Ok((p, q, renorm)) => {
                if renorm {
                    self.counters.renormalised_quaternions += 1;
                }
                (p, q)
            }
            Err(e) => return Err(Rejection::Invalid(format!("pose: {e}"))),
        };
        let mut candidates = vec![primary];
        for e in &m.equivalent_poses {
            match check_pose(e) {
                Ok((p, q, _)) => {
                    // Skip the primary if the list repeats it.
                    let same = (p - primary.0).norm() < 1e-9 && q.angle_to(&primary.1) < 1e-9;
                    if !same {
                        candidates.push((p, q));
                    }
                }
                Err(_) => self.counters.dropped_equivalent_poses += 1,
            }
        }
        let mut r = Matrix6::from_row_slice(&m.covariance);
        symmetrise(&mut r);
        for i in 0..6 {
            let floor = if i < 3 {
                self.params.min_position_variance_m2
            } else {
                self.params.min_rotation_variance_rad2
            };
            if r[(i, i)] < floor {
                r[(i, i)] = floor;
                self.counters.floored_variances += 1;
            }
        }
        let position_only = (3..6).all(|i| r[(i, i)] >= UNMEASURED_ROTATION_VARIANCE_RAD2);
        uninformative(&r, position_only, self.params.max_measurement_std_m)
            .map_err(Rejection::Uninformative)?;
        if position_only {
            // The attitude is not measured: its orientation, equivalents and correlations mean nothing.
            candidates.truncate(1);
            for i in 0..3 {
                for j in 3..6 {
                    r[(i, j)] = 0.0;
                    r[(j, i)] = 0.0;
                }
            }
        }
        if r.cholesky().is_none() {
            r = Matrix6::from_diagonal(&r.diagonal());
            self.counters.repaired_covariances += 1;
        }
        let stabilised = m.odom_from_reference.is_some();
        if let Some(t) = &m.odom_from_reference {
            let finite = t
                .translation
                .vector
                .iter()
                .chain(t.rotation.coords.iter())
                .all(|v| v.is_finite());
            let n = t.rotation.coords.norm();
            if !finite || (n - 1.0).abs() > 1e-6 {
                return Err(Rejection::Invalid(format!(
                    "odom_from_reference is not a finite rigid transform (quaternion norm {n})"
                )));
            }
            // Into odom: p' = t + R p, q' = R q; the rotation error (left, reference axes) rotates by R.
            for c in &mut candidates {
                c.0 = (t * nalgebra::Point3::from(c.0)).coords;
                c.1 = t.rotation * c.1;
            }
            let rm: Matrix3<f64> = *t.rotation.to_rotation_matrix().matrix();
            let mut b = Matrix6::zeros();
            b.fixed_view_mut::<3, 3>(0, 0).copy_from(&rm);
            b.fixed_view_mut::<3, 3>(3, 3).copy_from(&rm);
            r = b * r * b.transpose();
            symmetrise(&mut r);
        }
        Ok(Clean {
            stamp_s: m.stamp_s,
            candidates,
            r,
            stabilised,
            position_only,
        })
    }

    /// The estimate predicted to `t_s` (never before the state time: earlier requests get the state itself).
    /// `None` before the first measurement. Does not change the filter.
    pub fn estimate(&self, t_s: f64) -> Option<Estimate> {
        let s = self.state.as_ref()?;
        let t = if t_s.is_finite() {
            t_s.max(s.t_s)
        } else {
            s.t_s
        };
        let pred = self.predict(s, t);
        let since = t - s.last_accepted_s;
        let status = if since > self.params.reinit_timeout_s {
            Status::Lost
        } else if !s.converged {
            Status::Initialising
        } else if since > self.params.coasting_after_s {
            Status::Coasting
        } else {
            Status::Tracking
        };
        Some(Estimate {
            stamp_s: t,
            status,
            time_since_measurement_s: since,
            state: pred.x,
            covariance: pred.p,
            reference_rate_radps: self.model.reference_rate(),
            body_from_reference: self.body_from_reference,
            stabilised: s.stabilised,
            attitude_valid: s.attitude_measured,
        })
    }

    /// The estimate predicted to `t_s` and expressed in the reference frame (`scanner_optical_frame`) at
    /// `t_s`: for a stabilised track `platform` must be the platform's motion at `t_s` (see
    /// [`PlatformTrack::motion_at`](crate::PlatformTrack::motion_at)), and `None` is returned without it;
    /// an unstabilised track ignores `platform`. `None` before the first measurement.
    pub fn estimate_in_reference(
        &self,
        t_s: f64,
        platform: Option<&PlatformMotion>,
    ) -> Option<Estimate> {
        let e = self.estimate(t_s)?;
        if !e.stabilised {
            return Some(e);
        }
        Some(e.to_reference(platform?))
    }
}

/// Injects the error-state correction `dx` into the nominal state and resets the covariance `p` (global
/// attitude error: `G = I + [δθ/2]×`), symmetrised; fails when `p` is not finite and positive on the
/// diagonal.
fn inject(s: &mut State, dx: &nalgebra::SVector<f64, 12>, mut p: Cov12) -> Result<(), Rejection> {
    let dth = Vector3::new(dx[6], dx[7], dx[8]);
    s.x.position_m += Vector3::new(dx[0], dx[1], dx[2]);
    s.x.velocity_mps += Vector3::new(dx[3], dx[4], dx[5]);
    s.x.attitude = UnitQuaternion::new_normalize((so3::exp(&dth) * s.x.attitude).into_inner());
    s.x.inertial_rate_radps += Vector3::new(dx[9], dx[10], dx[11]);
    let mut g = Cov12::identity();
    g.fixed_view_mut::<3, 3>(6, 6)
        .copy_from(&(Matrix3::identity() + so3::skew(&(dth * 0.5))));
    p = g * p * g.transpose();
    symmetrise(&mut p);
    if p.iter().any(|v| !v.is_finite()) || (0..12).any(|i| p[(i, i)] <= 0.0) {
        return Err(Rejection::Numerical(
            "updated covariance not positive definite",
        ));
    }
    s.p = p;
    Ok(())
}

/// Why the (symmetric, floored) measurement covariance `r` carries no usable information, if it does
/// not: the position 1σ exceeds `max_std_m` in every direction (the smallest eigenvalue of the position
/// block), or a full pose (`!position_only`) has its attitude 1σ above π rad in every direction — an
/// attitude error beyond π is no attitude (rotations wrap at π), yet it is not marked unmeasured.
fn uninformative(r: &Matrix6<f64>, position_only: bool, max_std_m: f64) -> Result<(), String> {
    let smallest = |offset: usize| {
        let block: Matrix3<f64> = r.fixed_view::<3, 3>(offset, offset).into_owned();
        block.symmetric_eigenvalues().min().max(0.0).sqrt()
    };
    let position_sigma_m = smallest(0);
    if position_sigma_m > max_std_m {
        return Err(format!(
            "position 1-sigma is at least {position_sigma_m:e} m in every direction, above max_measurement_std_m = {max_std_m} m"
        ));
    }
    if !position_only {
        let attitude_sigma_rad = smallest(3);
        if attitude_sigma_rad > std::f64::consts::PI {
            return Err(format!(
                "attitude 1-sigma is at least {attitude_sigma_rad:e} rad in every direction, above pi (rotation variances of {UNMEASURED_ROTATION_VARIANCE_RAD2:e} rad^2 or more on all axes mark the attitude unmeasured)"
            ));
        }
    }
    Ok(())
}

/// Checks a pose: finite, non-degenerate quaternion. Returns the unit quaternion and whether it was
/// renormalised (norm off 1 by more than 1e-3).
fn check_pose(p: &Pose) -> Result<(Vector3<f64>, UnitQuaternion<f64>, bool), String> {
    if p.position_m.iter().any(|v| !v.is_finite()) {
        return Err(format!(
            "position {:?} is not finite",
            p.position_m.as_slice()
        ));
    }
    let q = p.orientation;
    if q.coords.iter().any(|v| !v.is_finite()) {
        return Err(format!(
            "orientation {:?} is not finite",
            q.coords.as_slice()
        ));
    }
    let n = q.norm();
    if n < 1e-6 {
        return Err(format!(
            "orientation quaternion has norm {n:e} (not a rotation)"
        ));
    }
    Ok((
        p.position_m,
        UnitQuaternion::new_normalize(q),
        (n - 1.0).abs() > 1e-3,
    ))
}
