//! obstacle_avoidance: keeps the telerobot's arms clear of the workspace, of free-flying objects and of
//! each other, from the same scanning laser range images the docking pipeline uses (ERIM 1988,
//! section 5: collision avoidance "between controlled multiple robots, between the robots and their
//! workspaces, and between free-flying objects").
//!
//! Pure library, no middleware:
//! - [`robot`]: URDF loading (urdf-rs parsing, our own mesh resolver, STL/OBJ, capsules), FK;
//! - [`joint_state`]: merging partial JointState updates by name;
//! - [`occupancy`]: sparse voxel log-odds map from range images with ray clearing and a self filter;
//! - [`distance`]: link-to-occupancy distances with closest points;
//! - [`checker`]: per-link status, self-collision with a generated allowed-collision matrix,
//!   predictive trajectory checks;
//! - [`params`]: the node's typed parameters;
//! - [`ObstacleAvoidance`]: the node's state machine tying them together (the ROS binary only converts
//!   messages).

#![warn(missing_docs)]

pub mod checker;
pub mod distance;
pub mod error;
pub mod joint_state;
pub mod occupancy;
pub mod params;
pub mod robot;
pub mod urdf_xml;

use std::path::{Path, PathBuf};
use std::sync::Arc;

use nalgebra::{Isometry3, Point3};

pub use checker::{
    AllowReason, AllowedCollisionMatrix, CheckConfig, Checker, ClearanceReport, ClearanceStatus,
    LinkClearance, Trajectory, TrajectoryPoint, TrajectoryVerdict,
};
pub use distance::{ObstacleHit, ObstacleIndex, PlacedLink, UnknownSpace};
pub use error::{Error, Result};
pub use joint_state::{JointStateStats, JointStateTracker, UpdateSummary};
pub use occupancy::{CellState, InsertStats, OccupancyConfig, OccupancyMap, RangeScan, SelfFilter};
pub use params::Params;
pub use robot::{JointPositions, MeshResolver, RobotModel};

/// Finds a relative file (e.g. the default `urdf/fts_telerobot.urdf`) from `start` or any directory
/// above it, so the node works when started from the repository root or a subdirectory. Absolute
/// paths are returned as they are.
pub fn find_upwards(path: &Path, start: &Path) -> Option<PathBuf> {
    if path.is_absolute() {
        return path.is_file().then(|| path.to_path_buf());
    }
    start
        .ancestors()
        .map(|d| d.join(path))
        .find(|p| p.is_file())
}

/// Counters of the node state for `/diagnostics`.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Counters {
    /// Scans integrated.
    pub scans: u64,
    /// Scans rejected (inconsistent arrays).
    pub scans_rejected: u64,
    /// Sum of the per-scan insertion counters.
    pub insert: InsertStats,
    /// Trajectories checked.
    pub trajectories: u64,
    /// Trajectories refused (invalid).
    pub trajectories_rejected: u64,
}

fn add(a: &mut InsertStats, b: &InsertStats) {
    a.hits += b.hits;
    a.no_return += b.no_return;
    a.below_min_range += b.below_min_range;
    a.too_noisy += b.too_noisy;
    a.self_filtered += b.self_filtered;
    a.beyond_range += b.beyond_range;
    a.occupied_updates += b.occupied_updates;
    a.free_updates += b.free_updates;
    a.capacity_dropped += b.capacity_dropped;
    a.rays_merged += b.rays_merged;
    a.cells_walked += b.cells_walked;
    a.bricks_skipped += b.bricks_skipped;
    a.bricks_evicted += b.bricks_evicted;
    a.bricks_forgotten += b.bricks_forgotten;
}

/// A trajectory check on a snapshot of the node's state ([`ObstacleAvoidance::trajectory_check`]).
#[derive(Debug, Clone)]
pub struct TrajectoryCheck {
    checker: Arc<Checker>,
    index: Arc<ObstacleIndex>,
    current: JointPositions,
    unknown_as_occupied: bool,
}

impl TrajectoryCheck {
    /// The verdict on `traj` (from the joint positions of the snapshot).
    pub fn run(&self, traj: &Trajectory) -> Result<TrajectoryVerdict> {
        self.checker
            .check_trajectory(&self.index, traj, &self.current, self.unknown_as_occupied)
    }
}

/// The node's state: robot, joint state, occupancy, and the cached obstacle index (both
/// read-only once built, shared with [`TrajectoryCheck`]s).
#[derive(Debug, Clone)]
pub struct ObstacleAvoidance {
    params: Params,
    checker: Arc<Checker>,
    joints: JointStateTracker,
    map: OccupancyMap,
    scanner: usize,
    index: Option<Arc<ObstacleIndex>>,
    counters: Counters,
}

impl ObstacleAvoidance {
    /// From a loaded model and validated parameters.
    ///
    /// # Errors
    /// Invalid parameters, or `base_frame` / `scanner_frame` not links of the model.
    pub fn new(model: RobotModel, params: Params) -> Result<Self> {
        params.validate()?;
        let scanner =
            model
                .link_index(&params.scanner_frame)
                .ok_or_else(|| Error::UnknownFrame {
                    frame: params.scanner_frame.clone(),
                    parameter: "scanner_frame",
                    robot: model.name().to_owned(),
                })?;
        let joints = JointStateTracker::new(&model);
        let checker = Arc::new(Checker::new(
            model,
            &params.base_frame,
            params.check_config(),
        )?);
        Ok(Self {
            map: OccupancyMap::new(params.occupancy_config()),
            params,
            checker,
            joints,
            scanner,
            index: None,
            counters: Counters::default(),
        })
    }

    /// Loads the URDF named by `params.urdf_path` (searched upwards from `cwd`), with
    /// `params.package_paths` and `extra_roots` (e.g. `AMENT_PREFIX_PATH` entries) for `package://`.
    pub fn load(params: Params, cwd: &Path, extra_roots: &[PathBuf]) -> Result<Self> {
        params.validate()?;
        let path =
            find_upwards(Path::new(&params.urdf_path), cwd).ok_or_else(|| Error::UrdfRead {
                path: PathBuf::from(&params.urdf_path),
                message: if Path::new(&params.urdf_path).is_absolute() {
                    "no such file".to_string()
                } else {
                    format!("not found in {} or any directory above it", cwd.display())
                },
            })?;
        let mut resolver = MeshResolver::for_urdf_file(&path);
        for (n, d) in params.packages() {
            resolver = resolver.with_package(n, d);
        }
        resolver.search_roots.extend(extra_roots.iter().cloned());
        let model = RobotModel::load(&path, &resolver)?;
        Self::new(model, params)
    }

    /// Parameters.
    pub fn params(&self) -> &Params {
        &self.params
    }
    /// The checker (model, ACM, margins).
    pub fn checker(&self) -> &Checker {
        &self.checker
    }
    /// The occupancy map.
    pub fn map(&self) -> &OccupancyMap {
        &self.map
    }
    /// Joint state.
    pub fn joints(&self) -> &JointStateTracker {
        &self.joints
    }
    /// Counters.
    pub fn counters(&self) -> &Counters {
        &self.counters
    }

    /// Merges a JointState message.
    pub fn update_joint_state(
        &mut self,
        names: &[String],
        positions: &[f64],
    ) -> Result<UpdateSummary> {
        let model = self.checker.model();
        self.joints.update(model, names, positions)
    }

    /// `base_from_link` at the current joint state.
    pub fn link_poses(&self) -> Vec<Isometry3<f64>> {
        self.checker.link_poses(self.joints.positions())
    }

    /// Pose of the scanner optical frame in the base frame (URDF FK at the current joint state).
    pub fn base_from_scanner(&self) -> Isometry3<f64> {
        self.link_poses()[self.scanner]
    }

    /// Integrates a range scan at the current joint state.
    pub fn insert_scan(&mut self, scan: &RangeScan<'_>) -> Result<InsertStats> {
        let poses = self.link_poses();
        let filter = SelfFilter::new(
            self.checker.model(),
            &poses,
            self.params.self_filter_padding_m,
        );
        match self.map.insert_scan(scan, &poses[self.scanner], &filter) {
            Ok(st) => {
                self.counters.scans += 1;
                add(&mut self.counters.insert, &st);
                self.index = None;
                Ok(st)
            }
            Err(e) => {
                self.counters.scans_rejected += 1;
                Err(e)
            }
        }
    }

    /// The obstacle index of the current occupancy, built when the cached one is stale.
    fn ensure_index(&mut self) -> Arc<ObstacleIndex> {
        if let Some(idx) = self
            .index
            .as_ref()
            .filter(|_| !self.params.unknown_as_occupied)
        {
            return Arc::clone(idx);
        }
        let idx = if self.params.unknown_as_occupied {
            let poses = self.link_poses();
            let filter = SelfFilter::new(
                self.checker.model(),
                &poses,
                self.params.self_filter_padding_m,
            );
            let w = |v: &[f64]| Point3::new(v[0] as f32, v[1] as f32, v[2] as f32);
            ObstacleIndex::build(
                &self.map,
                Some(UnknownSpace {
                    min: w(&self.params.workspace_min_m),
                    max: w(&self.params.workspace_max_m),
                    exclude: &filter,
                }),
            )
        } else {
            ObstacleIndex::build(&self.map, None)
        };
        Arc::clone(self.index.insert(Arc::new(idx)))
    }

    /// The obstacle index (rebuilt after each scan; in unknown-as-occupied mode at every call, since
    /// the robot's own volume is excluded at its current pose).
    pub fn index(&mut self) -> Arc<ObstacleIndex> {
        self.ensure_index()
    }

    /// Full check at the current joint state.
    pub fn report(&mut self) -> ClearanceReport {
        let idx = self.ensure_index();
        self.checker.check(
            &idx,
            self.joints.positions(),
            self.params.unknown_as_occupied,
        )
    }

    /// Predictive check of a trajectory from the current joint state.
    pub fn check_trajectory(&mut self, traj: &Trajectory) -> Result<TrajectoryVerdict> {
        let check = self.trajectory_check();
        let result = check.run(traj);
        self.count_trajectory(&result);
        result
    }

    /// What a trajectory check needs, taken now (the robot, the current joint positions and the
    /// obstacle index of the current occupancy): it can run on another thread while this state
    /// goes on integrating scans and joint states. Count its result with
    /// [`ObstacleAvoidance::count_trajectory`].
    pub fn trajectory_check(&mut self) -> TrajectoryCheck {
        TrajectoryCheck {
            index: self.ensure_index(),
            checker: Arc::clone(&self.checker),
            current: self.joints.positions().clone(),
            unknown_as_occupied: self.params.unknown_as_occupied,
        }
    }

    /// Counts the result of a [`TrajectoryCheck`] in [`Counters`].
    pub fn count_trajectory(&mut self, result: &Result<TrajectoryVerdict>) {
        match result {
            Ok(_) => self.counters.trajectories += 1,
            Err(_) => self.counters.trajectories_rejected += 1,
        }
    }
}
