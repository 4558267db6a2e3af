//! Clearance checks of the robot at a configuration and along a trajectory: per-link distance to
//! occupied space, self-collision between links with an allowed-collision matrix generated from the
//! URDF, and a predictive check of a joint trajectory.
//!
//! Paper, section 5: collision avoidance "between controlled multiple robots" (the two arms and the
//! body), "between the robots and their workspaces, and between free-flying objects" (occupancy).
//!
//! # Allowed-collision matrix (as MoveIt's setup assistant, without random sampling)
//! A pair of links is never checked when
//! - **adjacent**: a link and its nearest ancestor that has collision geometry (links without geometry,
//!   such as the arm mounts' frames, are skipped over), since the shapes of jointed neighbours touch
//!   at the joint by design;
//! - **rigid**: both links are connected by fixed joints only (they cannot move relative to each other,
//!   so any contact is permanent and uninformative);
//! - **default-pose**: the pair already intersects at the default configuration (zero, clamped into
//!   the limits).
//!
//! MoveIt additionally samples random configurations to find "always" and "never" colliding pairs; we
//! do not, so every other pair is checked (a superset of MoveIt's checks: conservative).

use nalgebra::{Isometry3, Point3};
use parry3d::shape::Shape;

use crate::distance::{ObstacleIndex, PlacedLink};
use crate::error::{Error, Result};
use crate::robot::{Iso32, JointKind, JointPositions, RobotModel};

/// Why a pair is not checked.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum AllowReason {
    /// Parent and child (skipping links without geometry).
    Adjacent,
    /// Connected by fixed joints only.
    Rigid,
    /// Already intersecting at the default configuration.
    DefaultPose,
}

/// Allowed-collision matrix over links.
#[derive(Debug, Clone)]
pub struct AllowedCollisionMatrix {
    n: usize,
    reason: Vec<Option<AllowReason>>,
}

impl AllowedCollisionMatrix {
    /// Generates the matrix from the model (see the module documentation); pairs closer than
    /// `default_pose_margin_m` at the default configuration are allowed too (they would otherwise
    /// raise stop at the robot's home pose, e.g. the two fingers of a closed gripper).
    pub fn from_model(model: &RobotModel, default_pose_margin_m: f64) -> Self {
        let n = model.links().len();
        let mut m = Self {
            n,
            reason: vec![None; n * n],
        };
        let has_geom = |l: usize| !model.links()[l].shapes.is_empty();
        // Rigid groups: representative = topmost link reachable through fixed joints.
        let mut rigid_root: Vec<usize> = (0..n).collect();
        for &ji in model.joint_order() {
            let j = &model.joints()[ji];
            if j.kind == JointKind::Fixed {
                rigid_root[j.child] = rigid_root[j.parent];
            }
        }
        for a in 0..n {
            for b in (a + 1)..n {
                if rigid_root[a] == rigid_root[b] {
                    m.set(a, b, AllowReason::Rigid);
                }
            }
        }
        for l in 0..n {
            if !has_geom(l) {
                continue;
            }
            let mut p = model.parent_link(l);
            while let Some(pl) = p {
                if has_geom(pl) {
                    if m.get(l, pl).is_none() {
                        m.set(l, pl, AllowReason::Adjacent);
                    }
                    break;
                }
                p = model.parent_link(pl);
            }
        }
        let poses = model.forward_kinematics(&model.default_positions());
        for a in 0..n {
            for b in (a + 1)..n {
                if !has_geom(a) || !has_geom(b) || m.get(a, b).is_some() {
                    continue;
                }
                if let Some(d) = link_pair_distance(model, &poses, a, b)
                    && f64::from(d.0) <= default_pose_margin_m
                {
                    m.set(a, b, AllowReason::DefaultPose);
                }
            }
        }
        m
    }

    fn set(&mut self, a: usize, b: usize, r: AllowReason) {
        self.reason[a * self.n + b] = Some(r);
        self.reason[b * self.n + a] = Some(r);
    }

    /// Why the pair is allowed, or None if it is checked.
    pub fn get(&self, a: usize, b: usize) -> Option<AllowReason> {
        self.reason[a * self.n + b]
    }

    /// All allowed pairs (a < b) with their reason.
    pub fn allowed_pairs(&self) -> Vec<(usize, usize, AllowReason)> {
        let mut out = Vec::new();
        for a in 0..self.n {
            for b in (a + 1)..self.n {
                if let Some(r) = self.get(a, b) {
                    out.push((a, b, r));
                }
            }
        }
        out
    }
}

/// Exact distance between two links' shapes at `poses` (root frame), and the closest points.
fn link_pair_distance(
    model: &RobotModel,
    poses: &[Isometry3<f64>],
    a: usize,
    b: usize,
) -> Option<(f32, Point3<f32>, Point3<f32>)> {
    let la = &model.links()[a];
    let lb = &model.links()[b];
    let pa: Iso32 = poses[a].cast();
    let pb: Iso32 = poses[b].cast();
    let mut best: Option<(f32, Iso32, &dyn Shape, Iso32, &dyn Shape)> = None;
    for sa in &la.shapes {
        let ia = pa * sa.link_from_shape;
        for sb in &lb.shapes {
            let ib = pb * sb.link_from_shape;
            if let Some(d) =
                crate::distance::shape_distance(&ia, sa.shape.as_ref(), &ib, sb.shape.as_ref())
                && best.as_ref().is_none_or(|x| d < x.0)
            {
                best = Some((d, ia, sa.shape.as_ref(), ib, sb.shape.as_ref()));
            }
        }
    }
    let (d, ia, sa, ib, sb) = best?;
    let (p1, p2) = crate::distance::closest_pair(&ia, sa, &ib, sb, d).unwrap_or((
        Point3::from(ia.translation.vector),
        Point3::from(ib.translation.vector),
    ));
    Some((d.max(0.0), p1, p2))
}

/// Closest other link: (distance, point on this link, point on the other, other link index).
type PairHit = (f64, Point3<f64>, Point3<f64>, usize);

/// Clearance status of a link.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum ClearanceStatus {
    /// Farther than the warning margin.
    Clear = 0,
    /// Inside the warning margin.
    Warning = 1,
    /// Inside the stop margin.
    Stop = 2,
    /// Touching or penetrating.
    Collision = 3,
}

/// Margins and limits of the checks.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CheckConfig {
    /// Warning margin to occupied space [m].
    pub warning_margin_m: f64,
    /// Stop margin to occupied space [m].
    pub stop_margin_m: f64,
    /// Warning margin between links [m].
    pub self_warning_margin_m: f64,
    /// Stop margin between links [m].
    pub self_stop_margin_m: f64,
    /// Distances to occupied space beyond this are reported as +inf [m]. Link-to-link distances are
    /// searched up to `min(query_radius_m, 2 * max(self margins))`.
    pub query_radius_m: f64,
    /// Check self-collision.
    pub self_collision: bool,
    /// Largest number of trajectory samples checked (longer trajectories are refused, not thinned).
    pub max_trajectory_samples: usize,
    /// Trajectory sampling: no point of any link moves more than this between samples [m]
    /// (half a voxel).
    pub max_sample_motion_m: f64,
}

impl Default for CheckConfig {
    fn default() -> Self {
        Self {
            warning_margin_m: 0.30,
            stop_margin_m: 0.10,
            self_warning_margin_m: 0.10,
            self_stop_margin_m: 0.03,
            query_radius_m: 1.0,
            self_collision: true,
            max_trajectory_samples: 20_000,
            max_sample_motion_m: 0.025,
        }
    }
}

/// Clearance of one link (mirrors `fts_msgs/LinkClearance`).
#[derive(Debug, Clone, PartialEq)]
pub struct LinkClearance {
    /// Link name.
    pub link_name: String,
    /// Status.
    pub status: ClearanceStatus,
    /// Minimum distance [m]; +inf when nothing is within the query radius.
    pub distance_m: f64,
    /// Closest point on the link [m, base frame] (NaN when nothing is within the query radius).
    pub point_on_link: Point3<f64>,
    /// Closest point on the obstacle [m, base frame].
    pub point_on_obstacle: Point3<f64>,
    /// "occupancy", "unknown", or the other link's name.
    pub obstacle: String,
    /// True for a self-collision entry.
    pub self_collision: bool,
}

/// One check (mirrors `fts_msgs/ObstacleReport`).
#[derive(Debug, Clone, PartialEq)]
pub struct ClearanceReport {
    /// Per link with geometry: clearance to occupied (and optionally unknown) space.
    pub links: Vec<LinkClearance>,
    /// Per link with checked pairs: clearance to the closest other link.
    pub self_collisions: Vec<LinkClearance>,
    /// Any link inside a stop margin (or colliding).
    pub stop: bool,
    /// Smallest distance over both lists [m] (+inf if none within the query radius).
    pub min_clearance_m: f64,
    /// Link with that distance ("" if none).
    pub closest_link: String,
    /// Occupied cells in the index.
    pub occupied_voxels: usize,
    /// Unknown space counted as occupied.
    pub unknown_as_occupied: bool,
}

impl ClearanceReport {
    /// The worst entry over both lists.
    pub fn worst(&self) -> Option<&LinkClearance> {
        self.links
            .iter()
            .chain(&self.self_collisions)
            .max_by(|a, b| {
                a.status
                    .cmp(&b.status)
                    .then(b.distance_m.total_cmp(&a.distance_m))
            })
    }
}

/// A joint trajectory (mirrors `trajectory_msgs/JointTrajectory`; velocities are not used: the path
/// between points is linear in joint space).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Trajectory {
    /// Joint names of every point's positions.
    pub joint_names: Vec<String>,
    /// Points.
    pub points: Vec<TrajectoryPoint>,
}

/// One trajectory point.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct TrajectoryPoint {
    /// Positions [rad or m], in `joint_names` order.
    pub positions: Vec<f64>,
    /// Time from the trajectory start [s].
    pub time_from_start_s: f64,
}

/// Answer to a trajectory check (mirrors `fts_msgs/TrajectoryVerdict`).
#[derive(Debug, Clone, PartialEq)]
pub struct TrajectoryVerdict {
    /// No sample raised stop.
    pub collision_free: bool,
    /// Time of the first sample that raised stop [s], -1 if none.
    pub first_collision_time_s: f64,
    /// Link of that sample ("" if none).
    pub first_colliding_link: String,
    /// Its obstacle ("occupancy", "unknown" or a link).
    pub obstacle: String,
    /// Smallest clearance over all samples [m].
    pub min_clearance_m: f64,
    /// Samples checked.
    pub samples_checked: u32,
    /// Human-readable summary.
    pub reason: String,
}

/// The checker: model, allowed-collision matrix, margins, and per-joint motion bounds.
#[derive(Debug, Clone)]
pub struct Checker {
    model: RobotModel,
    acm: AllowedCollisionMatrix,
    cfg: CheckConfig,
    base: usize,
    /// Links with geometry.
    geom_links: Vec<usize>,
    /// Checked self pairs.
    pairs: Vec<(usize, usize)>,
    /// Upper bound of the speed of any link point per unit joint velocity [m/rad or m/m].
    reach: Vec<f64>,
}

impl Checker {
    /// Builds the checker. `base` is the report frame (normally `base_link`).
    pub fn new(model: RobotModel, base_frame: &str, cfg: CheckConfig) -> Result<Self> {
        let base = model
            .link_index(base_frame)
            .ok_or_else(|| Error::UnknownFrame {
                frame: base_frame.to_owned(),
                parameter: "base_frame",
                robot: model.name().to_owned(),
            })?;
        let acm = AllowedCollisionMatrix::from_model(&model, cfg.self_stop_margin_m);
        let geom_links: Vec<usize> = (0..model.links().len())
            .filter(|&l| !model.links()[l].shapes.is_empty())
            .collect();
        let mut pairs = Vec::new();
        for (i, &a) in geom_links.iter().enumerate() {
            for &b in &geom_links[i + 1..] {
                if acm.get(a, b).is_none() {
                    pairs.push((a, b));
                }
            }
        }
        let reach = joint_reach(&model);
        Ok(Self {
            model,
            acm,
            cfg,
            base,
            geom_links,
            pairs,
            reach,
        })
    }

    /// The model.
    pub fn model(&self) -> &RobotModel {
        &self.model
    }
    /// The allowed-collision matrix.
    pub fn acm(&self) -> &AllowedCollisionMatrix {
        &self.acm
    }
    /// The margins.
    pub fn config(&self) -> &CheckConfig {
        &self.cfg
    }
    /// The checked self-collision pairs.
    pub fn self_pairs(&self) -> &[(usize, usize)] {
        &self.pairs
    }
    /// Index of the report frame link.
    pub fn base(&self) -> usize {
        self.base
    }

    /// `base_from_link` of every link.
    pub fn link_poses(&self, q: &JointPositions) -> Vec<Isometry3<f64>> {
        self.model.poses_in_frame(q, self.base)
    }

    /// Every link with geometry placed at `poses` (`base_from_link`), with its index.
    pub fn placed_links(&self, poses: &[Isometry3<f64>]) -> Vec<(usize, PlacedLink<'_>)> {
        self.geom_links
            .iter()
            .filter_map(|&l| {
                let link = &self.model.links()[l];
                let p32: Iso32 = poses[l].cast();
                let bs = link.bounding_sphere?;
                Some((
                    l,
                    PlacedLink {
                        shapes: link
                            .shapes
                            .iter()
                            .map(|s| (p32 * s.link_from_shape, s.shape.as_ref()))
                            .collect(),
                        center: p32 * bs.center,
                        radius: bs.radius,
                    },
                ))
            })
            .collect()
    }

    fn status(&self, d: f64, warn: f64, stop: f64) -> ClearanceStatus {
        if d <= 0.0 {
            ClearanceStatus::Collision
        } else if d < stop {
            ClearanceStatus::Stop
        } else if d < warn {
            ClearanceStatus::Warning
        } else {
            ClearanceStatus::Clear
        }
    }

    /// Full check at configuration `q` against `index`.
    pub fn check(
        &self,
        index: &ObstacleIndex,
        q: &JointPositions,
        unknown_as_occupied: bool,
    ) -> ClearanceReport {
        let poses = self.link_poses(q);
        self.check_poses(index, &poses, unknown_as_occupied)
    }

    /// Full check with precomputed `base_from_link` poses.
    pub fn check_poses(
        &self,
        index: &ObstacleIndex,
        poses: &[Isometry3<f64>],
        unknown_as_occupied: bool,
    ) -> ClearanceReport {
        let nan = Point3::new(f64::NAN, f64::NAN, f64::NAN);
        let qr = self.cfg.query_radius_m as f32;
        let mut links = Vec::with_capacity(self.geom_links.len());
        for (l, placed) in self.placed_links(poses) {
            let link = &self.model.links()[l];
            let entry = match index.closest(&placed, qr) {
                Some(h) => {
                    let d = f64::from(h.distance);
                    LinkClearance {
                        link_name: link.name.clone(),
                        status: self.status(d, self.cfg.warning_margin_m, self.cfg.stop_margin_m),
                        distance_m: d,
                        point_on_link: h.point_on_link.cast(),
                        point_on_obstacle: h.point_on_obstacle.cast(),
                        obstacle: if h.unknown { "unknown" } else { "occupancy" }.to_owned(),
                        self_collision: false,
                    }
                }
                None => LinkClearance {
                    link_name: link.name.clone(),
                    status: ClearanceStatus::Clear,
                    distance_m: f64::INFINITY,
                    point_on_link: nan,
                    point_on_obstacle: nan,
                    obstacle: if unknown_as_occupied {
                        "unknown"
                    } else {
                        "occupancy"
                    }
                    .to_owned(),
                    self_collision: false,
                },
            };
            links.push(entry);
        }

        let mut self_collisions = Vec::new();
        if self.cfg.self_collision {
            // Per link: closest other link among checked pairs.
            let n = self.model.links().len();
            let mut best: Vec<Option<PairHit>> = vec![None; n];
            let mut involved = vec![false; n];
            let sq = self.cfg.query_radius_m.min(
                self.cfg
                    .self_warning_margin_m
                    .max(self.cfg.self_stop_margin_m)
                    * 2.0,
            );
            let spheres: Vec<Option<(Point3<f64>, f64)>> = self
                .model
                .links()
                .iter()
                .zip(poses)
                .map(|(l, p)| {
                    l.bounding_sphere
                        .map(|b| (p * b.center.cast::<f64>(), f64::from(b.radius)))
                })
                .collect();
            for &(a, b) in &self.pairs {
                involved[a] = true;
                involved[b] = true;
                let (Some((ca, ra)), Some((cb, rb))) = (spheres[a], spheres[b]) else {
                    continue;
                };
                if (ca - cb).norm() - ra - rb > sq {
                    continue;
                }
                if let Some((d, p1, p2)) = link_pair_distance(&self.model, poses, a, b) {
                    let d = f64::from(d);
                    if d > sq {
                        continue;
                    }
                    let (p1, p2) = (p1.cast::<f64>(), p2.cast::<f64>());
                    if best[a].is_none_or(|x| d < x.0) {
                        best[a] = Some((d, p1, p2, b));
                    }
                    if best[b].is_none_or(|x| d < x.0) {
                        best[b] = Some((d, p2, p1, a));
                    }
                }
            }
            for l in 0..n {
                if !involved[l] {
                    continue;
                }
                let name = self.model.links()[l].name.clone();
                self_collisions.push(match best[l] {
                    Some((d, pl, po, other)) => LinkClearance {
                        link_name: name,
                        status: self.status(
                            d,
                            self.cfg.self_warning_margin_m,
                            self.cfg.self_stop_margin_m,
                        ),
                        distance_m: d,
                        point_on_link: pl,
                        point_on_obstacle: po,
                        obstacle: self.model.links()[other].name.clone(),
                        self_collision: true,
                    },
                    None => LinkClearance {
                        link_name: name,
                        status: ClearanceStatus::Clear,
                        distance_m: f64::INFINITY,
                        point_on_link: nan,
                        point_on_obstacle: nan,
                        obstacle: String::new(),
                        self_collision: true,
                    },
                });
            }
        }

        let mut min = f64::INFINITY;
        let mut closest = String::new();
        let mut stop = false;
        for e in links.iter().chain(&self_collisions) {
            if e.distance_m < min {
                min = e.distance_m;
                closest = e.link_name.clone();
            }
            stop |= e.status >= ClearanceStatus::Stop;
        }
        ClearanceReport {
            links,
            self_collisions,
            stop,
            min_clearance_m: min,
            closest_link: closest,
            occupied_voxels: index.occupied_count(),
            unknown_as_occupied,
        }
    }

    /// Upper bound of how far any link point moves between two configurations [m].
    pub fn motion_bound(&self, qa: &JointPositions, qb: &JointPositions) -> f64 {
        let mut total = 0.0;
        for (ji, j) in self.model.joints().iter().enumerate() {
            if j.kind == JointKind::Fixed {
                continue;
            }
            let dq = match j.mimic {
                Some(m) => m.multiplier * (qb.0[m.source] - qa.0[m.source]),
                None => qb.0[ji] - qa.0[ji],
            };
            total += self.reach[ji] * dq.abs();
        }
        total
    }

    /// Predictive check of a trajectory from `current` (joints not in the trajectory stay at
    /// `current`). If the first point is later than t = 0, the path starts from `current` at t = 0.
    /// Samples are dense enough that no link point moves more than `max_sample_motion_m` between
    /// them; the first sample that raises stop is reported.
    ///
    /// # Errors
    /// Unknown, duplicate or dependent joint names, ragged or non-finite positions, times that are not
    /// finite and increasing, or more samples than `max_trajectory_samples`.
    pub fn check_trajectory(
        &self,
        index: &ObstacleIndex,
        traj: &Trajectory,
        current: &JointPositions,
        unknown_as_occupied: bool,
    ) -> Result<TrajectoryVerdict> {
        let bad = |m: String| Err(Error::InvalidTrajectory(m));
        if traj.points.is_empty() {
            return bad("no points".into());
        }
        if traj.joint_names.is_empty() {
            return bad("no joint_names".into());
        }
        let mut idx = Vec::with_capacity(traj.joint_names.len());
        for n in &traj.joint_names {
            let Some(ji) = self.model.joint_index(n) else {
                return bad(format!("unknown joint '{n}'"));
            };
            if !self.model.joints()[ji].is_independent() {
                return bad(format!(
                    "joint '{n}' is fixed or a mimic joint and cannot be commanded"
                ));
            }
            if idx.contains(&ji) {
                return bad(format!("joint '{n}' listed twice"));
            }
            idx.push(ji);
        }
        let mut waypoints: Vec<(f64, JointPositions)> = Vec::with_capacity(traj.points.len() + 1);
        let mut prev_t = f64::NEG_INFINITY;
        for (k, p) in traj.points.iter().enumerate() {
            if p.positions.len() != idx.len() {
                return bad(format!(
                    "point {k} has {} positions for {} joints",
                    p.positions.len(),
                    idx.len()
                ));
            }
            if !p.time_from_start_s.is_finite() || p.time_from_start_s < 0.0 {
                return bad(format!(
                    "point {k} time_from_start {} s is not finite and >= 0",
                    p.time_from_start_s
                ));
            }
            if p.time_from_start_s <= prev_t {
                return bad(format!(
                    "point {k} time_from_start {} s does not increase",
                    p.time_from_start_s
                ));
            }
            prev_t = p.time_from_start_s;
            let mut q = current.clone();
            for (&ji, &v) in idx.iter().zip(&p.positions) {
                if !v.is_finite() {
                    return bad(format!(
                        "point {k} position of '{}' is {v}",
                        self.model.joints()[ji].name
                    ));
                }
                q.0[ji] = v;
            }
            self.model.resolve_mimics(&mut q);
            waypoints.push((p.time_from_start_s, q));
        }
        if waypoints[0].0 > 0.0 {
            let mut q0 = current.clone();
            self.model.resolve_mimics(&mut q0);
            waypoints.insert(0, (0.0, q0));
        }
        // Sample counts first, so an over-long trajectory is refused before any work.
        let step = self.cfg.max_sample_motion_m;
        let mut counts = Vec::with_capacity(waypoints.len());
        let mut total = 1usize;
        for w in waypoints.windows(2) {
            let n = (self.motion_bound(&w[0].1, &w[1].1) / step).ceil().max(1.0) as usize;
            counts.push(n);
            total = total.saturating_add(n);
        }
        if total > self.cfg.max_trajectory_samples {
            return bad(format!(
                "needs {total} samples (no link point may move more than {step} m between samples), more than max_trajectory_samples = {}",
                self.cfg.max_trajectory_samples
            ));
        }
        let mut samples = 0u32;
        let mut min_clear = f64::INFINITY;
        let mut check_at = |t: f64, q: &JointPositions| -> Option<TrajectoryVerdict> {
            samples += 1;
            let r = self.check(index, q, unknown_as_occupied);
            min_clear = min_clear.min(r.min_clearance_m);
            if r.stop {
                let w = r.worst()?;
                return Some(TrajectoryVerdict {
                    collision_free: false,
                    first_collision_time_s: t,
                    first_colliding_link: w.link_name.clone(),
                    obstacle: w.obstacle.clone(),
                    min_clearance_m: min_clear,
                    samples_checked: samples,
                    reason: format!(
                        "at t = {t:.3} s link '{}' is {:.3} m from {} ({:?})",
                        w.link_name, w.distance_m, w.obstacle, w.status
                    ),
                });
            }
            None
        };
        if let Some(v) = check_at(waypoints[0].0, &waypoints[0].1) {
            return Ok(v);
        }
        for (w, &n) in waypoints.windows(2).zip(&counts) {
            let (ta, qa) = (&w[0].0, &w[0].1);
            let (tb, qb) = (&w[1].0, &w[1].1);
            for i in 1..=n {
                let s = i as f64 / n as f64;
                let q = JointPositions(
                    qa.0.iter()
                        .zip(&qb.0)
                        .map(|(a, b)| a + s * (b - a))
                        .collect(),
                );
                if let Some(v) = check_at(ta + s * (tb - ta), &q) {
                    return Ok(v);
                }
            }
        }
        Ok(TrajectoryVerdict {
            collision_free: true,
            first_collision_time_s: -1.0,
            first_colliding_link: String::new(),
            obstacle: String::new(),
            min_clearance_m: min_clear,
            samples_checked: samples,
            reason: format!("{samples} samples clear of the stop margins"),
        })
    }
}

/// Per joint: an upper bound of the distance from the joint axis to any collision point below it
/// (revolute/continuous) or 1 (prismatic: points move exactly as far as the joint).
fn joint_reach(model: &RobotModel) -> Vec<f64> {
    let joints = model.joints();
    let links = model.links();
    // extent[l]: max distance from link l's frame origin to any collision point of l or below it.
    let mut extent = vec![0.0_f64; links.len()];
    for (l, link) in links.iter().enumerate() {
        if let Some(b) = link.bounding_sphere {
            extent[l] = f64::from(b.center.coords.norm() + b.radius);
        }
    }
    for &ji in model.joint_order().iter().rev() {
        let j = &joints[ji];
        let ext_joint = match (j.kind, j.limits) {
            (JointKind::Prismatic, Some((lo, hi))) => lo.abs().max(hi.abs()),
            _ => 0.0,
        };
        let through = j.parent_from_joint.translation.vector.norm() + ext_joint + extent[j.child];
        if through > extent[j.parent] {
            extent[j.parent] = through;
        }
    }
    joints
        .iter()
        .map(|j| match j.kind {
            JointKind::Prismatic => 1.0,
            JointKind::Fixed => 0.0,
            _ => extent[j.child],
        })
        .collect()
}
