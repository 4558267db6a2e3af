//! Platform motion: the pose `odom_from_reference` of the measurement frame (`scanner_optical_frame`) in
//! the chaser's non-rotating local frame `odom`, and its time history.
//!
//! The filter runs in a platform-stabilised frame (the axes and origin of `odom`) when measurements carry
//! `odom_from_reference` (ERIM 1988: the vehicle's roll, pitch and yaw are taken into account). A target
//! at constant inertial velocity then moves at constant velocity in the filter state, whatever the
//! platform does; the outputs are expressed in the reference frame again at the output time with
//! [`Estimate::to_reference`](crate::Estimate::to_reference), which needs the platform's pose and its
//! angular and linear velocity at that time: [`PlatformTrack::motion_at`].
//!
//! Interpolation policy of [`PlatformTrack::motion_at`]: the three samples nearest `t` (the newest three
//! when `t` is past the newest) define a quadratic in the rotation vector relative to the middle sample
//! and in the translation (Lagrange form); pose, angular velocity (`J_l(φ) φ̇`, odom axes) and linear
//! velocity are that quadratic and its derivative at `t`. This is exact to O(jerk·Δt³) in the pose and
//! O(jerk·Δt²) in the rates (Δt the sample spacing): for the docking scenario's platform (3–4 mrad at
//! 0.03–0.07 Hz, 10 Hz samples) below 1e-9 rad and 1e-7 rad/s, where a two-sample difference would be off
//! by half the angular acceleration times Δt (4e-5 rad/s = 0.002 °/s, a large part of Table 1's
//! 0.003 °/s bearing-rate budget). With two samples it is linear, with one constant (rates zero).
//! Extrapolation past the newest sample is allowed up to `max_extrapolation_s`; earlier than the oldest
//! sample, or later than that, is `None` (the caller counts it).

use std::collections::VecDeque;

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};

use crate::so3;

/// Pose and velocity of the reference frame in `odom` at one time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlatformMotion {
    /// `odom_from_reference` (rotation and the reference origin in odom) .
    pub odom_from_reference: Isometry3<f64>,
    /// Angular velocity of the reference frame relative to odom, odom axes \[rad/s\].
    pub angular_velocity_radps: Vector3<f64>,
    /// Velocity of the reference origin relative to odom, odom axes \[m/s\].
    pub linear_velocity_mps: Vector3<f64>,
}

impl PlatformMotion {
    /// A platform at rest at `odom_from_reference`.
    pub fn at_rest(odom_from_reference: Isometry3<f64>) -> Self {
        Self {
            odom_from_reference,
            angular_velocity_radps: Vector3::zeros(),
            linear_velocity_mps: Vector3::zeros(),
        }
    }
}

/// Why a platform sample was refused or a query failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PlatformError {
    /// NaN or infinite stamp or pose.
    #[error("platform pose sample has a non-finite value")]
    NonFinite,
    /// Older than the newest sample held (samples must come in stamp order).
    #[error("platform pose sample at {stamp_s} s is older than the newest held ({newest_s} s)")]
    OutOfOrder {
        /// The sample's stamp \[s\].
        stamp_s: f64,
        /// The newest stamp held \[s\].
        newest_s: f64,
    },
}

/// Time history of `odom_from_reference` (e.g. from TF `odom → base_link` composed with the static
/// `base_link → scanner_optical_frame`), bounded in length and age.
#[derive(Debug, Clone, PartialEq)]
pub struct PlatformTrack {
    samples: VecDeque<(f64, Isometry3<f64>)>,
    history_s: f64,
    max_extrapolation_s: f64,
}

impl PlatformTrack {
    /// Keeps samples up to `history_s` older than the newest (at least three are always kept) and
    /// extrapolates up to `max_extrapolation_s` past the newest.
    pub fn new(history_s: f64, max_extrapolation_s: f64) -> Self {
        Self {
            samples: VecDeque::new(),
            history_s: history_s.max(0.0),
            max_extrapolation_s: max_extrapolation_s.max(0.0),
        }
    }

    /// Number of samples held.
    pub fn len(&self) -> usize {
        self.samples.len()
    }

    /// True before the first sample.
    pub fn is_empty(&self) -> bool {
        self.samples.is_empty()
    }

    /// Stamp of the newest sample \[s\].
    pub fn newest_s(&self) -> Option<f64> {
        self.samples.back().map(|s| s.0)
    }

    /// Forgets every sample.
    pub fn clear(&mut self) {
        self.samples.clear();
    }

    /// Changes how long samples are kept (as in [`Self::new`]): a shorter history drops the samples now
    /// too old at once; a longer one keeps every later sample for longer (those already dropped do not
    /// come back).
    pub fn set_history_s(&mut self, history_s: f64) {
        self.history_s = history_s.max(0.0);
        self.prune();
    }

    fn prune(&mut self) {
        let Some(&(newest_s, _)) = self.samples.back() else {
            return;
        };
        while self.samples.len() > 3
            && self
                .samples
                .front()
                .is_some_and(|s| s.0 < newest_s - self.history_s)
        {
            self.samples.pop_front();
        }
    }

    /// Adds a sample. A sample with the stamp of the newest replaces it.
    ///
    /// # Errors
    /// [`PlatformError::NonFinite`], [`PlatformError::OutOfOrder`]; the track is then unchanged.
    pub fn push(
        &mut self,
        stamp_s: f64,
        odom_from_reference: Isometry3<f64>,
    ) -> Result<(), PlatformError> {
        if !stamp_s.is_finite() || !finite_iso(&odom_from_reference) {
            return Err(PlatformError::NonFinite);
        }
        if let Some(&(newest_s, _)) = self.samples.back() {
            if (stamp_s - newest_s).abs() <= 1e-9 {
                self.samples.pop_back();
            } else if stamp_s < newest_s {
                return Err(PlatformError::OutOfOrder { stamp_s, newest_s });
            }
        }
        self.samples.push_back((stamp_s, odom_from_reference));
        self.prune();
        Ok(())
    }

    /// Pose and velocity at `t_s` (module documentation: the interpolation policy); `None` when empty,
    /// before the oldest sample, or more than `max_extrapolation_s` past the newest.
    pub fn motion_at(&self, t_s: f64) -> Option<PlatformMotion> {
        let n = self.samples.len();
        let (first, last) = (self.samples.front()?.0, self.samples.back()?.0);
        if !t_s.is_finite() || t_s < first - 1e-9 || t_s > last + self.max_extrapolation_s {
            return None;
        }
        if n == 1 {
            return Some(PlatformMotion::at_rest(self.samples[0].1));
        }
        // Index of the first sample after t (n when past the newest).
        let after = self.samples.partition_point(|s| s.0 <= t_s);
        let idx: Vec<usize> = if n == 2 {
            vec![0, 1]
        } else {
            // Three consecutive samples around t: the nearest pair and the nearer neighbour.
            let hi = after.clamp(1, n - 1);
            let lo = hi - 1;
            let start = if hi + 1 >= n {
                n - 3
            } else if lo == 0 {
                0
            } else {
                let d_prev = t_s - self.samples[lo - 1].0;
                let d_next = self.samples[hi + 1].0 - t_s;
                if d_prev <= d_next { lo - 1 } else { lo }
            };
            vec![start, start + 1, start + 2]
        };
        let base = self.samples[idx[idx.len() / 2]].1;
        let ts: Vec<f64> = idx.iter().map(|&i| self.samples[i].0).collect();
        let phis: Vec<Vector3<f64>> = idx
            .iter()
            .map(|&i| so3::log(&(self.samples[i].1.rotation * base.rotation.inverse())))
            .collect();
        let xs: Vec<Vector3<f64>> = idx
            .iter()
            .map(|&i| self.samples[i].1.translation.vector)
            .collect();
        let (phi, phi_dot) = lagrange(&ts, &phis, t_s);
        let (x, x_dot) = lagrange(&ts, &xs, t_s);
        let rotation = so3::exp(&phi) * base.rotation;
        Some(PlatformMotion {
            odom_from_reference: Isometry3::from_parts(Translation3::from(x), rotation),
            // Exp(φ) R0 with φ(t): ω = J_l(φ) φ̇, J_l(φ) = J_r(φ)ᵀ.
            angular_velocity_radps: so3::right_jacobian(&phi).transpose() * phi_dot,
            linear_velocity_mps: x_dot,
        })
    }
}

/// Why the platform motion at a time is not available from [`PlatformTransforms`].
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum AttitudeUnavailable {
    /// No transform with the platform frame as parent has been received.
    #[error("no TF from the platform frame '{0}' received")]
    NoPlatformTf(String),
    /// Platform TF arrives, but no chain of static transforms joins it to the reference frame.
    #[error(
        "no TF chain {platform} -> {reference}: the static transforms below '{platform}' are missing"
    )]
    NoChain {
        /// Platform frame.
        platform: String,
        /// Reference frame.
        reference: String,
    },
    /// The time is outside the platform samples held (older than the history or too far past the newest).
    #[error(
        "platform attitude at {t_s:.3} s not available (samples {oldest_s:.3} .. {newest_s:.3} s)"
    )]
    OutOfRange {
        /// Requested time \[s\].
        t_s: f64,
        /// Oldest sample held \[s\].
        oldest_s: f64,
        /// Newest sample held \[s\].
        newest_s: f64,
    },
}

/// The part of a TF tree the filter needs: time-varying transforms `platform → D` (e.g. `odom →
/// base_link`) and the static chain `D → … → reference` (e.g. `base_link → scanner_link →
/// scanner_optical_frame`), giving `odom_from_reference(t)` with its velocities.
#[derive(Debug, Clone)]
pub struct PlatformTransforms {
    platform: String,
    reference: String,
    /// child -> (parent, parent_from_child).
    statics: std::collections::HashMap<String, (String, Isometry3<f64>)>,
    /// child of the platform frame -> track of `platform_from_child`.
    dynamic: std::collections::HashMap<String, PlatformTrack>,
    history_s: f64,
    max_extrapolation_s: f64,
}

impl PlatformTransforms {
    /// For TF from `platform` (odom) to `reference` (scanner_optical_frame).
    pub fn new(platform: &str, reference: &str, history_s: f64, max_extrapolation_s: f64) -> Self {
        Self {
            platform: platform.to_string(),
            reference: reference.to_string(),
            statics: Default::default(),
            dynamic: Default::default(),
            history_s,
            max_extrapolation_s,
        }
    }

    /// Adds a static transform `parent_from_child` (a later one for the same child replaces it).
    ///
    /// # Errors
    /// [`PlatformError::NonFinite`].
    pub fn add_static(
        &mut self,
        parent: &str,
        child: &str,
        parent_from_child: Isometry3<f64>,
    ) -> Result<(), PlatformError> {
        if !finite_iso(&parent_from_child) {
            return Err(PlatformError::NonFinite);
        }
        self.statics
            .insert(child.to_string(), (parent.to_string(), parent_from_child));
        Ok(())
    }

    /// Adds a time-varying transform; only those whose parent is the platform frame are kept (returns
    /// `Ok(false)` for others).
    ///
    /// # Errors
    /// Those of [`PlatformTrack::push`].
    pub fn add_dynamic(
        &mut self,
        stamp_s: f64,
        parent: &str,
        child: &str,
        parent_from_child: Isometry3<f64>,
    ) -> Result<bool, PlatformError> {
        if parent != self.platform {
            return Ok(false);
        }
        let (h, x) = (self.history_s, self.max_extrapolation_s);
        self.dynamic
            .entry(child.to_string())
            .or_insert_with(|| PlatformTrack::new(h, x))
            .push(stamp_s, parent_from_child)?;
        Ok(true)
    }

    /// Newest platform sample \[s\] (any child).
    pub fn newest_s(&self) -> Option<f64> {
        self.dynamic
            .values()
            .filter_map(PlatformTrack::newest_s)
            .max_by(f64::total_cmp)
    }

    /// Changes how long the time-varying samples are kept, for every track ([`PlatformTrack::set_history_s`]).
    pub fn set_history_s(&mut self, history_s: f64) {
        self.history_s = history_s;
        for t in self.dynamic.values_mut() {
            t.set_history_s(history_s);
        }
    }

    /// How long the time-varying samples are kept \[s\].
    pub fn history_s(&self) -> f64 {
        self.history_s
    }

    /// Forgets the time-varying samples (the static transforms stay).
    pub fn clear_dynamic(&mut self) {
        self.dynamic.clear();
    }

    /// The platform track and the static `D_from_reference` joining it to the reference frame.
    fn chain(&self) -> Result<(&PlatformTrack, Isometry3<f64>), AttitudeUnavailable> {
        if self.dynamic.is_empty() {
            return Err(AttitudeUnavailable::NoPlatformTf(self.platform.clone()));
        }
        let mut frame = self.reference.clone();
        let mut d_from_ref = Isometry3::identity();
        for _ in 0..64 {
            if let Some(track) = self.dynamic.get(&frame) {
                return Ok((track, d_from_ref));
            }
            match self.statics.get(&frame) {
                Some((parent, iso)) => {
                    d_from_ref = iso * d_from_ref;
                    frame = parent.clone();
                }
                None => break,
            }
        }
        Err(AttitudeUnavailable::NoChain {
            platform: self.platform.clone(),
            reference: self.reference.clone(),
        })
    }

    /// `odom_from_reference` with its velocities at `t_s` (interpolation policy: [`PlatformTrack`]).
    ///
    /// # Errors
    /// [`AttitudeUnavailable`] saying what is missing.
    pub fn motion_at(&self, t_s: f64) -> Result<PlatformMotion, AttitudeUnavailable> {
        let (track, s) = self.chain()?;
        let m = track
            .motion_at(t_s)
            .ok_or_else(|| AttitudeUnavailable::OutOfRange {
                t_s,
                oldest_s: track.samples.front().map_or(f64::NAN, |x| x.0),
                newest_s: track.newest_s().unwrap_or(f64::NAN),
            })?;
        // odom_from_reference = odom_from_D(t) * D_from_reference: the reference origin is on a lever
        // arm R_D s about D's origin.
        let lever = m.odom_from_reference.rotation * s.translation.vector;
        Ok(PlatformMotion {
            odom_from_reference: m.odom_from_reference * s,
            angular_velocity_radps: m.angular_velocity_radps,
            linear_velocity_mps: m.linear_velocity_mps + m.angular_velocity_radps.cross(&lever),
        })
    }
}

fn finite_iso(t: &Isometry3<f64>) -> bool {
    t.translation
        .vector
        .iter()
        .chain(t.rotation.coords.iter())
        .all(|v| v.is_finite())
}

/// Value and derivative at `t` of the Lagrange polynomial through `(ts[k], ys[k])` (2 or 3 points).
fn lagrange(ts: &[f64], ys: &[Vector3<f64>], t: f64) -> (Vector3<f64>, Vector3<f64>) {
    let mut y = Vector3::zeros();
    let mut dy = Vector3::zeros();
    for k in 0..ts.len() {
        let mut l = 1.0;
        let mut dl = 0.0;
        let mut denom = 1.0;
        for m in 0..ts.len() {
            if m == k {
                continue;
            }
            denom *= ts[k] - ts[m];
        }
        // l(t) = Π (t - t_m) / denom; dl = Σ_m Π_{j≠m} (t - t_j) / denom.
        for m in 0..ts.len() {
            if m == k {
                continue;
            }
            let prod: f64 = ts
                .iter()
                .enumerate()
                .filter(|(j, _)| *j != k && *j != m)
                .map(|(_, tj)| t - tj)
                .product();
            dl += prod;
            l *= t - ts[m];
        }
        y += ys[k] * (l / denom);
        dy += ys[k] * (dl / denom);
    }
    (y, dy)
}

/// Rotation of `odom_from_reference` as a unit quaternion, for callers that have only the attitude.
pub fn attitude_only(odom_from_reference: UnitQuaternion<f64>) -> Isometry3<f64> {
    Isometry3::from_parts(Translation3::identity(), odom_from_reference)
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;
    use approx::assert_relative_eq;

    /// Law: after `set_history_s` the transforms hold exactly the samples a buffer built with that history
    /// holds for the samples that came after the change; a shorter history drops the old ones at once.
    #[test]
    fn history_can_be_resized() {
        let iso = Isometry3::identity();
        let mut pt = PlatformTransforms::new("odom", "base_link", 3.0, 0.3);
        for k in 0..=100 {
            pt.add_dynamic(0.1 * k as f64, "odom", "base_link", iso)
                .unwrap();
        }
        assert!(
            pt.motion_at(6.0).is_err(),
            "4 s before the newest, history 3 s"
        );
        pt.set_history_s(12.0);
        assert_eq!(pt.history_s(), 12.0);
        let mut fresh = PlatformTransforms::new("odom", "base_link", 12.0, 0.3);
        for k in 101..=200 {
            pt.add_dynamic(0.1 * k as f64, "odom", "base_link", iso)
                .unwrap();
            fresh
                .add_dynamic(0.1 * k as f64, "odom", "base_link", iso)
                .unwrap();
        }
        assert!(
            pt.motion_at(10.5).is_ok(),
            "9.5 s before the newest, history 12 s"
        );
        assert_eq!(pt.dynamic["base_link"].len(), 121, "8 s to 20 s");
        pt.set_history_s(1.0);
        assert!(pt.motion_at(18.5).is_err());
        assert!(pt.motion_at(19.5).is_ok());
        // Shrunk: as a buffer built with 1 s from the start.
        fresh.set_history_s(1.0);
        assert_eq!(pt.dynamic["base_link"], fresh.dynamic["base_link"]);
        assert_eq!(pt.dynamic["base_link"].len(), 11);
    }

    /// The docking scenario's platform: roll/pitch/yaw sinusoids, scanner on a lever arm.
    fn platform(t: f64) -> Isometry3<f64> {
        let w = |a: f64, f: f64, ph: f64| a * (std::f64::consts::TAU * f * t + ph).sin();
        let q = UnitQuaternion::from_euler_angles(
            w(0.003, 0.05, 0.0),
            w(0.004, 0.07, 1.0),
            w(0.003, 0.03, 2.0),
        );
        Isometry3::from_parts(Translation3::identity(), q)
            * Isometry3::from_parts(
                Translation3::new(0.6, 0.0, 0.45),
                UnitQuaternion::from_euler_angles(
                    -std::f64::consts::FRAC_PI_2,
                    0.0,
                    -std::f64::consts::FRAC_PI_2,
                ),
            )
    }

    #[test]
    fn quadratic_interpolation_recovers_pose_and_rates_of_a_smooth_platform() {
        let mut track = PlatformTrack::new(2.0, 0.3);
        for k in 0..=30 {
            let t = 0.1 * k as f64;
            track.push(t, platform(t)).unwrap();
        }
        // History bounded by age.
        assert!(track.len() <= 22, "{}", track.len());
        // Lagrange remainder: |error| <= J/6 |Π (t - t_k)| and its derivative <= J/6 |d/dt Π (t - t_k)|,
        // J the largest third derivative of the rotation vector (Σ amplitude (2πf)³) and, for the
        // translation, J times the 0.75 m lever arm; 1.5 for the higher-order terms.
        let tau = std::f64::consts::TAU;
        let jerk = 0.003 * (tau * 0.05f64).powi(3)
            + 0.004 * (tau * 0.07f64).powi(3)
            + 0.003 * (tau * 0.03f64).powi(3);
        for (t, ks) in [
            (1.23, [1.1, 1.2, 1.3]),
            (1.5, [1.4, 1.5, 1.6]),
            (2.97, [2.8, 2.9, 3.0]),
            (3.0, [2.8, 2.9, 3.0]),
            (3.15, [2.8, 2.9, 3.0]),
            (3.29, [2.8, 2.9, 3.0]),
        ] {
            let m = track.motion_at(t).unwrap();
            let truth = platform(t);
            let pi: f64 = ks.iter().map(|k| (t - k).abs()).product();
            let dpi =
                (t - ks[0]) * (t - ks[1]) + (t - ks[0]) * (t - ks[2]) + (t - ks[1]) * (t - ks[2]);
            let bound = jerk / 6.0 * pi * 1.5 + 1e-11;
            let rate_bound = jerk / 6.0 * dpi.abs() * 1.5 + 2e-7;
            let h = 1e-5;
            let (a, b) = (platform(t - h), platform(t + h));
            let w = so3::log(&(b.rotation * a.rotation.inverse())) / (2.0 * h);
            let v = (b.translation.vector - a.translation.vector) / (2.0 * h);
            let ang = m.odom_from_reference.rotation.angle_to(&truth.rotation);
            let dx = (m.odom_from_reference.translation.vector - truth.translation.vector).norm();
            let dw = (m.angular_velocity_radps - w).norm();
            assert!(ang < bound, "t {t}: {ang:e} vs {bound:e}");
            assert!(dx < bound * 0.75 + 1e-11, "t {t}: {dx:e} vs {bound:e}");
            assert!(
                dw < rate_bound,
                "t {t}: rate error {dw:e} vs {rate_bound:e}"
            );
            assert!((m.linear_velocity_mps - v).norm() < rate_bound * 0.75 + 1e-7);
            if t < 2.9 {
                // Interpolating inside the samples: rates to 2e-7 rad/s (1e-5 °/s).
                assert!(dw < 2e-7, "t {t}: {dw:e}");
            }
        }
        assert!(
            track.motion_at(3.31).is_none(),
            "beyond max_extrapolation_s"
        );
        assert!(
            track.motion_at(0.5).is_none(),
            "before the oldest sample held"
        );
    }

    #[test]
    fn tf_chain_composes_dynamic_platform_and_static_mount_with_lever_arm_velocity() {
        let base_from_optical = Isometry3::from_parts(
            Translation3::new(0.6, 0.0, 0.45),
            UnitQuaternion::from_euler_angles(
                -std::f64::consts::FRAC_PI_2,
                0.0,
                -std::f64::consts::FRAC_PI_2,
            ),
        );
        let mut tf = PlatformTransforms::new("odom", "scanner_optical_frame", 2.0, 0.3);
        assert!(matches!(
            tf.motion_at(0.0),
            Err(AttitudeUnavailable::NoPlatformTf(_))
        ));
        for k in 0..=20 {
            let t = 0.1 * k as f64;
            let odom_from_base = platform(t) * base_from_optical.inverse();
            assert!(
                tf.add_dynamic(t, "odom", "base_link", odom_from_base)
                    .unwrap()
            );
        }
        assert!(
            !tf.add_dynamic(0.0, "map", "odom", Isometry3::identity())
                .unwrap()
        );
        assert!(matches!(
            tf.motion_at(1.0),
            Err(AttitudeUnavailable::NoChain { .. })
        ));
        let scanner_from_optical =
            Isometry3::from_parts(Translation3::identity(), base_from_optical.rotation);
        let base_from_scanner = base_from_optical * scanner_from_optical.inverse();
        tf.add_static("base_link", "scanner_link", base_from_scanner)
            .unwrap();
        tf.add_static(
            "scanner_link",
            "scanner_optical_frame",
            scanner_from_optical,
        )
        .unwrap();
        let t = 1.37;
        let m = tf.motion_at(t).unwrap();
        let h = 1e-5;
        let (a, b) = (platform(t - h), platform(t + h));
        let v = (b.translation.vector - a.translation.vector) / (2.0 * h);
        assert!(
            m.odom_from_reference
                .rotation
                .angle_to(&platform(t).rotation)
                < 1e-8
        );
        assert_relative_eq!(
            m.odom_from_reference.translation.vector,
            platform(t).translation.vector,
            epsilon = 1e-8
        );
        assert_relative_eq!(m.linear_velocity_mps, v, epsilon = 1e-6);
        assert!(matches!(
            tf.motion_at(2.5),
            Err(AttitudeUnavailable::OutOfRange { .. })
        ));
    }

    #[test]
    fn out_of_order_and_non_finite_samples_are_refused() {
        let mut track = PlatformTrack::new(1.0, 0.1);
        assert!(track.motion_at(0.0).is_none());
        track.push(1.0, platform(1.0)).unwrap();
        let m = track.motion_at(1.05).unwrap();
        assert_eq!(m.angular_velocity_radps, Vector3::zeros());
        assert_eq!(
            track.push(0.5, platform(0.5)),
            Err(PlatformError::OutOfOrder {
                stamp_s: 0.5,
                newest_s: 1.0
            })
        );
        assert_eq!(
            track.push(f64::NAN, platform(0.5)),
            Err(PlatformError::NonFinite)
        );
        // Same stamp replaces.
        track.push(1.0, Isometry3::identity()).unwrap();
        assert_eq!(track.len(), 1);
        assert_eq!(
            track.motion_at(1.0).unwrap().odom_from_reference,
            Isometry3::identity()
        );
    }
}
