//! Range-derived occupancy in the robot frame (`base_link`): a sparse voxel hash map with log-odds
//! occupied / free / unknown cells, free space cleared along every ray by a 3D DDA (Amanatides & Woo),
//! per-row attitude correction from ScanInfo, range sigma folded into the update, points on the robot
//! removed by a padded self filter, and bounded memory with decay of cells that are not re-observed.
//!
//! Paper, section 5: collision avoidance "between the robots and their workspaces, and between
//! free-flying objects" from the same range images the docking pipeline uses.
//!
//! # Layout
//! Cells are grouped in bricks of 8×8×8 voxels (40 cm at the default 5 cm) stored densely; bricks are
//! kept in a hash map keyed by brick coordinates (sparse: only observed space is stored). A DDA step
//! sets a bit in a local copy of the current brick's 512-bit "crossed this scan" mask; the hash is
//! consulted only when a ray enters a new brick. After all rays, each marked cell gets its one miss
//! update in a pass over the marked bricks (cells are read once per scan, not once per ray).
//!
//! # Update model (per scan, as OctoMap's `insertPointCloud`)
//! - Each cell is updated at most once per scan; occupied wins over free within a scan.
//! - A hit adds `w · l_hit` to the endpoint cell, with `w = min(1, voxel / (√(2π) σ))`: the probability
//!   that a surface with Gaussian range error σ lies in the endpoint voxel.
//! - Free space is cleared from the scanner to `range − k σ − voxel/2` (k = `clearing_sigma_factor`), so a
//!   noisy return does not carve into the surface it came from.
//! - Returns beyond `max_integration_range_m` clear free space to that range and add no hit. Pixels
//!   without a return (NaN) clear nothing: an AMCW scanner loses dark surfaces, and absence of a
//!   return is not evidence of free space.
//! - Decay: a cell's log-odds relax towards 0 (unknown) as `L · exp(−Δt / τ)` from its last
//!   observation (applied lazily when the cell is read or updated). Bricks not observed for
//!   `τ · ln(L_max / L_forget)` are forgotten (every cell is then unknown).
//! - Memory: at most `max_bricks` bricks (4 KiB each). When full, the least recently observed bricks
//!   are evicted after the scan; cells that did not fit during a scan are counted in
//!   [`InsertStats::capacity_dropped`].

use std::collections::HashMap;
use std::hash::{BuildHasherDefault, Hasher};

use nalgebra::{Isometry3, Matrix3, Point3, UnitQuaternion, Vector3};
use parry3d::shape::SharedShape;

use crate::error::{Error, Result};
use crate::robot::{Iso32, RobotModel};

/// Voxels per brick edge.
pub const BRICK: i32 = 8;
const BRICK_SHIFT: i32 = 3;
const BRICK_CELLS: usize = 512;

/// Occupancy update parameters (log-odds form). Build with [`OccupancyConfig::from_probabilities`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OccupancyConfig {
    /// Voxel edge [m].
    pub voxel_size_m: f32,
    /// Returns closer than this are ignored [m] (counted).
    pub min_range_m: f32,
    /// Rays are integrated up to this range [m].
    pub max_integration_range_m: f32,
    /// Returns with a larger range sigma are ignored [m] (counted).
    pub max_range_sigma_m: f32,
    /// Free space stops this many sigmas before the return.
    pub clearing_sigma_factor: f32,
    /// Log-odds added by a hit.
    pub l_hit: f32,
    /// Log-odds added by a miss (negative).
    pub l_miss: f32,
    /// Lower clamp.
    pub l_min: f32,
    /// Upper clamp.
    pub l_max: f32,
    /// A cell is occupied when its log-odds exceed this.
    pub l_occupied: f32,
    /// A cell whose |log-odds| falls below this is unknown again.
    pub l_forget: f32,
    /// Decay time constant [s] (infinite: no decay).
    pub decay_time_constant_s: f32,
    /// Maximum number of bricks kept.
    pub max_bricks: usize,
}

fn logit(p: f64) -> f32 {
    (p / (1.0 - p)).ln() as f32
}

impl OccupancyConfig {
    /// From probabilities (OctoMap's defaults are hit 0.7, miss 0.4, clamp 0.12..0.97, threshold 0.5).
    #[allow(clippy::too_many_arguments)]
    pub fn from_probabilities(
        voxel_size_m: f64,
        min_range_m: f64,
        max_integration_range_m: f64,
        max_range_sigma_m: f64,
        clearing_sigma_factor: f64,
        hit: f64,
        miss: f64,
        clamp_min: f64,
        clamp_max: f64,
        occupied: f64,
        decay_time_constant_s: f64,
        max_bricks: usize,
    ) -> Self {
        Self {
            voxel_size_m: voxel_size_m as f32,
            min_range_m: min_range_m as f32,
            max_integration_range_m: max_integration_range_m as f32,
            max_range_sigma_m: max_range_sigma_m as f32,
            clearing_sigma_factor: clearing_sigma_factor as f32,
            l_hit: logit(hit),
            l_miss: logit(miss),
            l_min: logit(clamp_min),
            l_max: logit(clamp_max),
            l_occupied: logit(occupied),
            l_forget: 0.05,
            decay_time_constant_s: if decay_time_constant_s > 0.0 {
                decay_time_constant_s as f32
            } else {
                f32::INFINITY
            },
            max_bricks,
        }
    }
}

impl Default for OccupancyConfig {
    fn default() -> Self {
        Self::from_probabilities(
            0.05, 0.3, 6.0, 0.10, 2.0, 0.7, 0.4, 0.12, 0.97, 0.5, 30.0, 16384,
        )
    }
}

/// State of a cell.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CellState {
    /// Never observed, or decayed.
    Unknown,
    /// Observed free.
    Free,
    /// Observed occupied.
    Occupied,
}

#[derive(Debug, Clone, Copy, Default)]
struct Cell {
    /// Log-odds at time `t`.
    l: f32,
    /// Time of the last update, relative to the map epoch [s] (0: never; updates are at t >= 1).
    t: f32,
}

#[derive(Debug, Clone)]
struct Brick {
    coords: [i32; 3],
    last_seen: f32,
    last_hit: f32,
}

/// Fast hasher for packed brick keys.
#[derive(Default)]
struct KeyHasher(u64);
impl Hasher for KeyHasher {
    fn finish(&self) -> u64 {
        self.0
    }
    fn write(&mut self, bytes: &[u8]) {
        for b in bytes {
            self.0 =
                (self.0.rotate_left(5) ^ u64::from(*b)).wrapping_mul(0x51_7c_c1_b7_27_22_0a_95);
        }
    }
    fn write_u64(&mut self, k: u64) {
        let h = k.wrapping_mul(0x9E37_79B9_7F4A_7C15);
        self.0 = h ^ (h >> 29);
    }
}

fn pack(c: [i32; 3]) -> u64 {
    let m = 0x1F_FFFF_u64;
    ((c[0] as u64 & m) << 42) | ((c[1] as u64 & m) << 21) | (c[2] as u64 & m)
}

/// A range image with its ScanInfo angular model (see `msgs/fts_msgs/msg/ScanInfo.msg`).
#[derive(Debug, Clone, Copy)]
pub struct RangeScan<'a> {
    /// Columns.
    pub width: usize,
    /// Rows (row 0 top).
    pub height: usize,
    /// Row-major ranges [m], NaN or non-positive for no return.
    pub range_m: &'a [f32],
    /// Row-major 1-sigma range noise [m] (None: taken as 0).
    pub range_sigma_m: Option<&'a [f32]>,
    /// Azimuth of each column [rad], positive right.
    pub column_azimuth_rad: &'a [f64],
    /// Elevation of each row [rad], positive up.
    pub row_elevation_rad: &'a [f64],
    /// Per-row rotation of a vector measured at the row's time into the optical frame at the stamp.
    pub row_reference_from_scanner: &'a [UnitQuaternion<f64>],
    /// header.stamp [s].
    pub stamp_s: f64,
}

impl RangeScan<'_> {
    /// Checks that the arrays fit together and hold finite angles.
    pub fn validate(&self) -> Result<()> {
        let n = self.width * self.height;
        let bad = |m: String| Err(Error::InvalidScan(m));
        if self.width == 0 || self.height == 0 {
            return bad(format!("empty image {}x{}", self.width, self.height));
        }
        if self.range_m.len() != n {
            return bad(format!(
                "range has {} pixels, expected {}x{} = {n}",
                self.range_m.len(),
                self.width,
                self.height
            ));
        }
        if let Some(s) = self.range_sigma_m
            && s.len() != n
        {
            return bad(format!("range_sigma has {} pixels, expected {n}", s.len()));
        }
        if self.column_azimuth_rad.len() != self.width {
            return bad(format!(
                "column_azimuth_rad has {} entries, width is {}",
                self.column_azimuth_rad.len(),
                self.width
            ));
        }
        if self.row_elevation_rad.len() != self.height {
            return bad(format!(
                "row_elevation_rad has {} entries, height is {}",
                self.row_elevation_rad.len(),
                self.height
            ));
        }
        if self.row_reference_from_scanner.len() != self.height {
            return bad(format!(
                "row_reference_from_scanner has {} entries, height is {}",
                self.row_reference_from_scanner.len(),
                self.height
            ));
        }
        if let Some(a) = self
            .column_azimuth_rad
            .iter()
            .chain(self.row_elevation_rad)
            .find(|a| !a.is_finite())
        {
            return bad(format!("non-finite angle {a}"));
        }
        if let Some(q) = self
            .row_reference_from_scanner
            .iter()
            .find(|q| !q.coords.iter().all(|v| v.is_finite()))
        {
            return bad(format!("non-finite row quaternion {q:?}"));
        }
        if !self.stamp_s.is_finite() {
            return bad(format!("non-finite stamp {}", self.stamp_s));
        }
        Ok(())
    }

    /// Unit direction of pixel (row, col) in the optical frame at the row's time.
    pub fn direction(&self, row: usize, col: usize) -> Vector3<f64> {
        let (az, el) = (self.column_azimuth_rad[col], self.row_elevation_rad[row]);
        Vector3::new(el.cos() * az.sin(), -el.sin(), el.cos() * az.cos())
    }
}

/// Counters of one scan insertion (every pixel lands in exactly one of the first six).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct InsertStats {
    /// Pixels with a return integrated as a hit.
    pub hits: u64,
    /// Pixels without a return (NaN, non-positive range): nothing cleared.
    pub no_return: u64,
    /// Returns closer than `min_range_m`.
    pub below_min_range: u64,
    /// Returns with sigma above `max_range_sigma_m` (or non-finite sigma).
    pub too_noisy: u64,
    /// Returns on the robot (self filter): free space cleared up to them, no hit.
    pub self_filtered: u64,
    /// Returns beyond `max_integration_range_m`: free space cleared to that range.
    pub beyond_range: u64,
    /// Cells that got a hit update.
    pub occupied_updates: u64,
    /// Cells that got a miss update.
    pub free_updates: u64,
    /// Cell updates lost because the map was full.
    pub capacity_dropped: u64,
    /// Bricks evicted after the scan to respect `max_bricks`.
    pub bricks_evicted: u64,
    /// Bricks forgotten by decay after the scan.
    pub bricks_forgotten: u64,
}

/// Padded robot shapes at one configuration, in the map frame: the self filter.
#[derive(Clone)]
pub struct SelfFilter {
    links: Vec<FilterLink>,
    padding_m: f32,
}

#[derive(Clone)]
struct FilterLink {
    center: Point3<f32>,
    radius: f32,
    shapes: Vec<(Iso32, SharedShape)>,
}

impl SelfFilter {
    /// From FK poses `base_from_link` (indexed like the model's links) and a padding [m].
    pub fn new(model: &RobotModel, base_from_link: &[Isometry3<f64>], padding_m: f64) -> Self {
        let pad = padding_m as f32;
        let links = model
            .links()
            .iter()
            .zip(base_from_link)
            .filter_map(|(l, pose)| {
                let bs = l.bounding_sphere?;
                let p32: Iso32 = pose.cast::<f32>();
                Some(FilterLink {
                    center: p32 * bs.center,
                    radius: bs.radius + pad,
                    shapes: l
                        .shapes
                        .iter()
                        .map(|s| (p32 * s.link_from_shape, s.shape.clone()))
                        .collect(),
                })
            })
            .collect();
        Self {
            links,
            padding_m: pad,
        }
    }

    /// An empty filter (nothing removed).
    pub fn none() -> Self {
        Self {
            links: Vec::new(),
            padding_m: 0.0,
        }
    }

    /// True if `p` is within the padding of any robot shape (or inside one).
    pub fn contains(&self, p: &Point3<f32>) -> bool {
        self.links.iter().any(|l| {
            (p - l.center).norm_squared() <= l.radius * l.radius
                && l.shapes
                    .iter()
                    .any(|(iso, s)| s.distance_to_point(iso, p, true) <= self.padding_m)
        })
    }

    /// True if the axis-aligned box may intersect the padded robot (bounding spheres).
    pub fn may_intersect_aabb(&self, min: &Point3<f32>, max: &Point3<f32>) -> bool {
        self.links.iter().any(|l| {
            let c = l.center.coords;
            let q = c.sup(&min.coords).inf(&max.coords);
            (c - q).norm_squared() <= l.radius * l.radius
        })
    }
}

/// The occupancy map.
#[derive(Debug, Clone)]
pub struct OccupancyMap {
    cfg: OccupancyConfig,
    inv_res: f32,
    index: HashMap<u64, u32, BuildHasherDefault<KeyHasher>>,
    bricks: Vec<Brick>,
    /// Cells of brick slot `b` are `cells[b * 512 .. (b + 1) * 512]`, x fastest.
    cells: Vec<Cell>,
    free_slots: Vec<u32>,
    epoch_s: Option<f64>,
    now: f32,
    rays: Vec<[f32; 4]>,
    /// Direct-mapped cache of brick lookups in front of the hash map (cleared whenever bricks are
    /// removed): neighbouring rays cross the same bricks, so most lookups hit it.
    cache_keys: Vec<u64>,
    cache_vals: Vec<u32>,
    /// Per brick slot: cells a ray of the current scan crossed (bit `i` is cell `i`), all zero
    /// between scans. Marking a 64-byte mask instead of reading 4 KiB of cells keeps the DDA in L1;
    /// the miss updates are applied afterwards, brick by brick ([`OccupancyMap::apply_free`]).
    touched: Vec<[u64; 8]>,
    /// Slots with a non-zero `touched` mask.
    touched_slots: Vec<u32>,
}

const CACHE_SIZE: usize = 4096;
const EMPTY_KEY: u64 = u64::MAX;

#[inline]
fn cache_slot(key: u64) -> usize {
    let h = key.wrapping_mul(0x9E37_79B9_7F4A_7C15);
    (h >> 52) as usize & (CACHE_SIZE - 1)
}

impl OccupancyMap {
    /// An empty map.
    pub fn new(cfg: OccupancyConfig) -> Self {
        Self {
            inv_res: 1.0 / cfg.voxel_size_m,
            cfg,
            index: HashMap::default(),
            bricks: Vec::new(),
            cells: Vec::new(),
            free_slots: Vec::new(),
            epoch_s: None,
            now: 1.0,
            rays: Vec::new(),
            cache_keys: vec![EMPTY_KEY; CACHE_SIZE],
            cache_vals: vec![0; CACHE_SIZE],
            touched: Vec::new(),
            touched_slots: Vec::new(),
        }
    }

    /// The configuration.
    pub fn config(&self) -> &OccupancyConfig {
        &self.cfg
    }
    /// Voxel edge [m].
    pub fn voxel_size(&self) -> f32 {
        self.cfg.voxel_size_m
    }
    /// Bricks in use.
    pub fn brick_count(&self) -> usize {
        self.index.len()
    }
    /// Approximate memory held by cells [bytes].
    pub fn memory_bytes(&self) -> usize {
        self.cells.len() * std::mem::size_of::<Cell>()
            + self.bricks.len() * std::mem::size_of::<Brick>()
    }

    /// Map time [s since epoch] of an absolute stamp (the epoch is set by the first scan).
    fn rel_time(&mut self, stamp_s: f64) -> f32 {
        let e = *self.epoch_s.get_or_insert(stamp_s - 1.0);
        ((stamp_s - e) as f32).max(1.0)
    }

    /// Voxel coordinates of a point in the map frame.
    pub fn voxel_of(&self, p: &Point3<f32>) -> [i32; 3] {
        [
            (p.x * self.inv_res).floor() as i32,
            (p.y * self.inv_res).floor() as i32,
            (p.z * self.inv_res).floor() as i32,
        ]
    }

    /// Centre of voxel `v`.
    pub fn voxel_center(&self, v: [i32; 3]) -> Point3<f32> {
        let r = self.cfg.voxel_size_m;
        Point3::new(
            (v[0] as f32 + 0.5) * r,
            (v[1] as f32 + 0.5) * r,
            (v[2] as f32 + 0.5) * r,
        )
    }

    fn decayed(&self, c: &Cell, now: f32) -> f32 {
        if c.t == 0.0 {
            return 0.0;
        }
        let dt = (now - c.t).max(0.0);
        if dt == 0.0 || !self.cfg.decay_time_constant_s.is_finite() {
            c.l
        } else {
            c.l * (-dt / self.cfg.decay_time_constant_s).exp()
        }
    }

    fn classify(&self, l: f32) -> CellState {
        if l.abs() < self.cfg.l_forget {
            CellState::Unknown
        } else if l > self.cfg.l_occupied {
            CellState::Occupied
        } else {
            CellState::Free
        }
    }

    /// State of voxel `v` at the time of the last scan.
    pub fn state(&self, v: [i32; 3]) -> CellState {
        let bk = [
            v[0] >> BRICK_SHIFT,
            v[1] >> BRICK_SHIFT,
            v[2] >> BRICK_SHIFT,
        ];
        match self.index.get(&pack(bk)) {
            None => CellState::Unknown,
            Some(&b) => {
                let c = &self.cells[b as usize * BRICK_CELLS + local(v)];
                self.classify(self.decayed(c, self.now))
            }
        }
    }

    /// State of the voxel containing point `p`.
    pub fn state_at(&self, p: &Point3<f32>) -> CellState {
        self.state(self.voxel_of(p))
    }

    /// Map time of the last scan [s since epoch].
    pub fn now(&self) -> f32 {
        self.now
    }

    #[inline]
    fn brick_mut(&mut self, bk: [i32; 3]) -> Option<u32> {
        let key = pack(bk);
        let slot = cache_slot(key);
        if self.cache_keys[slot] == key {
            return Some(self.cache_vals[slot]);
        }
        let b = self.brick_lookup_or_create(bk, key)?;
        self.cache_keys[slot] = key;
        self.cache_vals[slot] = b;
        Some(b)
    }

    fn brick_lookup_or_create(&mut self, bk: [i32; 3], key: u64) -> Option<u32> {
        if let Some(&b) = self.index.get(&key) {
            return Some(b);
        }
        if self.index.len() >= self.cfg.max_bricks {
            return None;
        }
        let brick = Brick {
            coords: bk,
            last_seen: 0.0,
            last_hit: 0.0,
        };
        let slot = match self.free_slots.pop() {
            Some(s) => {
                self.bricks[s as usize] = brick;
                let base = s as usize * BRICK_CELLS;
                self.cells[base..base + BRICK_CELLS].fill(Cell::default());
                s
            }
            None => {
                self.bricks.push(brick);
                self.touched.push([0; 8]);
                self.cells
                    .resize(self.bricks.len() * BRICK_CELLS, Cell::default());
                (self.bricks.len() - 1) as u32
            }
        };
        self.index.insert(key, slot);
        Some(slot)
    }

    /// Integrates one range scan. `base_from_optical` is the optical frame's pose in the map frame at
    /// the scan stamp (from the URDF FK); `filter` removes returns on the robot.
    ///
    /// # Errors
    /// Inconsistent scan arrays ([`RangeScan::validate`]).
    pub fn insert_scan(
        &mut self,
        scan: &RangeScan<'_>,
        base_from_optical: &Isometry3<f64>,
        filter: &SelfFilter,
    ) -> Result<InsertStats> {
        scan.validate()?;
        let now = self.rel_time(scan.stamp_s);
        if now > self.now {
            self.now = now;
        }
        let now = self.now;
        let cfg = self.cfg;
        let res = cfg.voxel_size_m;
        let mut st = InsertStats::default();
        let origin: Point3<f32> = Point3::from(base_from_optical.translation.vector.cast::<f32>());
        let rot_base = base_from_optical.rotation;
        let (sa, ca): (Vec<f32>, Vec<f32>) = scan
            .column_azimuth_rad
            .iter()
            .map(|a| (a.sin() as f32, a.cos() as f32))
            .unzip();
        let mut rays = std::mem::take(&mut self.rays);
        rays.clear();
        let hit_norm = res / (2.0 * std::f32::consts::PI).sqrt();
        let rows: Vec<(f32, f32, Matrix3<f32>)> = (0..scan.height)
            .map(|row| {
                let el = scan.row_elevation_rad[row];
                let q = rot_base * scan.row_reference_from_scanner[row];
                (
                    el.sin() as f32,
                    el.cos() as f32,
                    q.to_rotation_matrix().into_inner().cast::<f32>(),
                )
            })
            .collect();
        // Pixels in 16 x 16 tiles: the rays of a tile form a thin cone whose cells stay in cache
        // while its neighbours re-traverse them (row order would cycle through a whole fan).
        const TILE: usize = 16;
        for tr in (0..scan.height).step_by(TILE) {
            for tc in (0..scan.width).step_by(TILE) {
                for (row, &(se, ce, m)) in rows.iter().enumerate().skip(tr).take(TILE) {
                    for col in tc..(tc + TILE).min(scan.width) {
                        let k = row * scan.width + col;
                        let r = scan.range_m[k];
                        if !(r.is_finite() && r > 0.0) {
                            st.no_return += 1;
                            continue;
                        }
                        if r < cfg.min_range_m {
                            st.below_min_range += 1;
                            continue;
                        }
                        let sigma = scan.range_sigma_m.map_or(0.0, |s| s[k]);
                        if !(sigma.is_finite() && sigma >= 0.0) || sigma > cfg.max_range_sigma_m {
                            st.too_noisy += 1;
                            continue;
                        }
                        let d_opt = Vector3::new(ce * sa[col], -se, ce * ca[col]);
                        let d = m * d_opt;
                        if r > cfg.max_integration_range_m {
                            st.beyond_range += 1;
                            rays.push([d.x, d.y, d.z, cfg.max_integration_range_m]);
                            continue;
                        }
                        let p = origin + d * r;
                        let clear = (r - cfg.clearing_sigma_factor * sigma - 0.5 * res).max(0.0);
                        if filter.contains(&p) {
                            st.self_filtered += 1;
                            rays.push([d.x, d.y, d.z, clear]);
                            continue;
                        }
                        st.hits += 1;
                        let w = if sigma > hit_norm {
                            hit_norm / sigma
                        } else {
                            1.0
                        };
                        let v = self.voxel_of(&p);
                        let bk = [
                            v[0] >> BRICK_SHIFT,
                            v[1] >> BRICK_SHIFT,
                            v[2] >> BRICK_SHIFT,
                        ];
                        match self.brick_mut(bk) {
                            Some(b) => {
                                let l_new;
                                {
                                    let c = self.cells[b as usize * BRICK_CELLS + local(v)];
                                    if c.t == now {
                                        rays.push([d.x, d.y, d.z, clear]);
                                        continue;
                                    }
                                    l_new = (self.decayed(&c, now) + w * cfg.l_hit)
                                        .clamp(cfg.l_min, cfg.l_max);
                                }
                                self.cells[b as usize * BRICK_CELLS + local(v)] =
                                    Cell { l: l_new, t: now };
                                let br = &mut self.bricks[b as usize];
                                br.last_seen = now;
                                br.last_hit = now;
                                st.occupied_updates += 1;
                            }
                            None => st.capacity_dropped += 1,
                        }
                        rays.push([d.x, d.y, d.z, clear]);
                    }
                }
            }
        }
        let o = [
            origin.x * self.inv_res,
            origin.y * self.inv_res,
            origin.z * self.inv_res,
        ];
        for ray in &rays {
            self.clear_ray(
                o,
                [ray[0], ray[1], ray[2]],
                ray[3] * self.inv_res,
                now,
                &mut st,
            );
        }
        self.apply_free(now, &mut st);
        self.rays = rays;
        self.maintain(&mut st);
        Ok(st)
    }

    /// Inserts points with a common sensor origin, all in the map frame (no self filter, sigma 0):
    /// a lower-level entry point for tests and point clouds.
    pub fn insert_points(
        &mut self,
        origin: &Point3<f32>,
        points: &[Point3<f32>],
        stamp_s: f64,
    ) -> InsertStats {
        let now = self.rel_time(stamp_s);
        if now > self.now {
            self.now = now;
        }
        let now = self.now;
        let cfg = self.cfg;
        let mut st = InsertStats::default();
        let mut rays = Vec::with_capacity(points.len());
        for p in points {
            let dv = p - origin;
            let r = dv.norm();
            if !(r.is_finite() && r > 0.0) {
                st.no_return += 1;
                continue;
            }
            let d = dv / r;
            if r > cfg.max_integration_range_m {
                st.beyond_range += 1;
                rays.push([d.x, d.y, d.z, cfg.max_integration_range_m]);
                continue;
            }
            st.hits += 1;
            let v = self.voxel_of(p);
            let bk = [
                v[0] >> BRICK_SHIFT,
                v[1] >> BRICK_SHIFT,
                v[2] >> BRICK_SHIFT,
            ];
            if let Some(b) = self.brick_mut(bk) {
                let c = self.cells[b as usize * BRICK_CELLS + local(v)];
                if c.t != now {
                    let l = (self.decayed(&c, now) + cfg.l_hit).clamp(cfg.l_min, cfg.l_max);
                    self.cells[b as usize * BRICK_CELLS + local(v)] = Cell { l, t: now };
                    let br = &mut self.bricks[b as usize];
                    br.last_seen = now;
                    br.last_hit = now;
                    st.occupied_updates += 1;
                }
            } else {
                st.capacity_dropped += 1;
            }
            rays.push([d.x, d.y, d.z, (r - 0.5 * cfg.voxel_size_m).max(0.0)]);
        }
        let o = [
            origin.x * self.inv_res,
            origin.y * self.inv_res,
            origin.z * self.inv_res,
        ];
        for ray in &rays {
            self.clear_ray(
                o,
                [ray[0], ray[1], ray[2]],
                ray[3] * self.inv_res,
                now,
                &mut st,
            );
        }
        self.apply_free(now, &mut st);
        self.maintain(&mut st);
        st
    }

    /// Amanatides–Woo traversal in voxel units from `o` along unit `d` for `len` voxels, marking
    /// every crossed cell in the per-scan `touched` masks (the log-odds update is applied once per
    /// cell by [`OccupancyMap::apply_free`]). The cell index inside the current brick is stepped
    /// incrementally and the brick's mask is held in a local copy; the brick is looked up only
    /// when the ray leaves it.
    #[inline]
    fn clear_ray(&mut self, o: [f32; 3], d: [f32; 3], len: f32, now: f32, st: &mut InsertStats) {
        if len <= 0.0 {
            return;
        }
        let mut ix = [
            o[0].floor() as i32,
            o[1].floor() as i32,
            o[2].floor() as i32,
        ];
        let mut step = [0i32; 3];
        let mut tmax = [f32::INFINITY; 3];
        let mut tdelta = [f32::INFINITY; 3];
        for a in 0..3 {
            if d[a] > 1e-9 {
                step[a] = 1;
                tdelta[a] = 1.0 / d[a];
                tmax[a] = ((ix[a] + 1) as f32 - o[a]) / d[a];
            } else if d[a] < -1e-9 {
                step[a] = -1;
                tdelta[a] = -1.0 / d[a];
                tmax[a] = (ix[a] as f32 - o[a]) / d[a];
            }
        }
        const STRIDE: [i32; 3] = [1, 8, 64];
        let mut lc = [ix[0] & 7, ix[1] & 7, ix[2] & 7];
        let mut li = (lc[0] | (lc[1] << 3) | (lc[2] << 6)) as usize;
        let mut slot: Option<usize> = self.enter_brick(ix, now);
        let mut mask = [0u64; 8];
        let mut dropped = 0u64;
        loop {
            if slot.is_some() {
                mask[li >> 6] |= 1u64 << (li & 63);
            } else {
                dropped += 1;
            }
            // Axis of the nearest boundary, selected without branches (the choice is data
            // dependent and would mispredict about half of the time).
            let a01 = usize::from(tmax[1] < tmax[0]);
            let a = if tmax[2] < tmax[a01] { 2 } else { a01 };
            if tmax[a] >= len {
                break;
            }
            ix[a] += step[a];
            tmax[a] += tdelta[a];
            let nl = lc[a] + step[a];
            if (0..BRICK).contains(&nl) {
                lc[a] = nl;
                li = (li as i32 + step[a] * STRIDE[a]) as usize;
            } else {
                lc[a] = nl & 7;
                li = (lc[0] | (lc[1] << 3) | (lc[2] << 6)) as usize;
                if let Some(s) = slot {
                    self.flush_mask(s, &mut mask);
                }
                slot = self.enter_brick(ix, now);
            }
        }
        if let Some(s) = slot {
            self.flush_mask(s, &mut mask);
        }
        st.capacity_dropped += dropped;
    }

    /// ORs a ray's marks in brick slot `s` into the scan's mask (and clears `mask`).
    #[inline]
    fn flush_mask(&mut self, s: usize, mask: &mut [u64; 8]) {
        let t = &mut self.touched[s];
        if *t == [0; 8] {
            self.touched_slots.push(s as u32);
        }
        for (w, m) in t.iter_mut().zip(mask.iter_mut()) {
            *w |= std::mem::take(m);
        }
    }

    /// Applies one miss update to every cell marked in this scan that no hit of this scan updated
    /// (occupied wins), brick by brick in slot order, and clears the marks.
    fn apply_free(&mut self, now: f32, st: &mut InsertStats) {
        let mut slots = std::mem::take(&mut self.touched_slots);
        slots.sort_unstable();
        let cfg = self.cfg;
        let tau = cfg.decay_time_constant_s;
        // (t, exp(-(now - t) / tau)) of the last decayed cell: most cells were last updated by the
        // same earlier scan.
        let mut decay = (f32::NAN, 1.0f32);
        let mut updates = 0u64;
        for &s in &slots {
            let s = s as usize;
            let marks = std::mem::take(&mut self.touched[s]);
            let cells = &mut self.cells[s * BRICK_CELLS..(s + 1) * BRICK_CELLS];
            for (w, mut bits) in marks.into_iter().enumerate() {
                while bits != 0 {
                    let i = (w << 6) | bits.trailing_zeros() as usize;
                    bits &= bits - 1;
                    let c = &mut cells[i];
                    if c.t == now {
                        continue;
                    }
                    let l0 = if c.t == 0.0 {
                        0.0
                    } else {
                        if c.t != decay.0 {
                            let dt = now - c.t;
                            let f = if dt <= 0.0 || !tau.is_finite() {
                                1.0
                            } else {
                                (-dt / tau).exp()
                            };
                            decay = (c.t, f);
                        }
                        c.l * decay.1
                    };
                    c.l = (l0 + cfg.l_miss).clamp(cfg.l_min, cfg.l_max);
                    c.t = now;
                    updates += 1;
                }
            }
        }
        st.free_updates += updates;
        slots.clear();
        self.touched_slots = slots;
    }

    #[inline]
    fn enter_brick(&mut self, ix: [i32; 3], now: f32) -> Option<usize> {
        let b = self.brick_mut([
            ix[0] >> BRICK_SHIFT,
            ix[1] >> BRICK_SHIFT,
            ix[2] >> BRICK_SHIFT,
        ])?;
        self.bricks[b as usize].last_seen = now;
        Some(b as usize)
    }

    /// Forgets fully decayed bricks and evicts the least recently observed ones above 90 % of
    /// capacity (down to 75 %).
    fn maintain(&mut self, st: &mut InsertStats) {
        let now = self.now;
        let cfg = self.cfg;
        let forget_after = if cfg.decay_time_constant_s.is_finite() {
            cfg.decay_time_constant_s * (cfg.l_max.max(-cfg.l_min) / cfg.l_forget).ln()
        } else {
            f32::INFINITY
        };
        let mut drop: Vec<u64> = Vec::new();
        for &b in self.index.values() {
            let br = &self.bricks[b as usize];
            if now - br.last_seen > forget_after {
                drop.push(pack(br.coords));
            }
        }
        st.bricks_forgotten += drop.len() as u64;
        if !drop.is_empty() || self.index.len() > cfg.max_bricks * 9 / 10 {
            self.cache_keys.fill(EMPTY_KEY);
        }
        for k in drop {
            if let Some(b) = self.index.remove(&k) {
                self.free_slots.push(b);
            }
        }
        let high = cfg.max_bricks * 9 / 10;
        if self.index.len() > high {
            let target = cfg.max_bricks * 3 / 4;
            let mut by_age: Vec<(f32, u64)> = self
                .index
                .values()
                .map(|&b| {
                    let br = &self.bricks[b as usize];
                    (br.last_seen, pack(br.coords))
                })
                .collect();
            by_age.sort_by(|a, b| a.0.total_cmp(&b.0));
            let n = self.index.len() - target;
            for (_, k) in by_age.into_iter().take(n) {
                if let Some(b) = self.index.remove(&k) {
                    self.free_slots.push(b);
                    st.bricks_evicted += 1;
                }
            }
        }
    }

    /// Every brick with its voxel-coordinate origin, for index building.
    pub(crate) fn for_each_brick(&self, mut f: impl FnMut(BrickView<'_>)) {
        for &b in self.index.values() {
            let br = &self.bricks[b as usize];
            f(BrickView {
                map: self,
                brick: br,
                slot: b as usize,
            });
        }
    }

    /// True if brick `bk` (brick coordinates) is stored.
    pub(crate) fn brick_view(&self, bk: [i32; 3]) -> Option<BrickView<'_>> {
        self.index.get(&pack(bk)).map(|&b| BrickView {
            map: self,
            brick: &self.bricks[b as usize],
            slot: b as usize,
        })
    }

    /// Centres of all occupied voxels (brute-force enumeration; used by tests and markers).
    pub fn occupied_voxels(&self) -> Vec<[i32; 3]> {
        let mut out = Vec::new();
        self.for_each_brick(|bv| {
            for (v, s) in bv.cells() {
                if s == CellState::Occupied {
                    out.push(v);
                }
            }
        });
        out.sort_unstable();
        out
    }

    /// Marks voxel `v` occupied at the current map time (tests, benches, synthetic obstacles).
    pub fn set_occupied(&mut self, v: [i32; 3]) -> bool {
        let bk = [
            v[0] >> BRICK_SHIFT,
            v[1] >> BRICK_SHIFT,
            v[2] >> BRICK_SHIFT,
        ];
        let now = self.now;
        let l = self.cfg.l_max;
        match self.brick_mut(bk) {
            Some(b) => {
                self.cells[b as usize * BRICK_CELLS + local(v)] = Cell { l, t: now };
                let br = &mut self.bricks[b as usize];
                br.last_seen = now;
                br.last_hit = now;
                true
            }
            None => false,
        }
    }

    /// Marks voxel `v` free at the current map time.
    pub fn set_free(&mut self, v: [i32; 3]) -> bool {
        let bk = [
            v[0] >> BRICK_SHIFT,
            v[1] >> BRICK_SHIFT,
            v[2] >> BRICK_SHIFT,
        ];
        let now = self.now;
        let l = self.cfg.l_min;
        match self.brick_mut(bk) {
            Some(b) => {
                self.cells[b as usize * BRICK_CELLS + local(v)] = Cell { l, t: now };
                self.bricks[b as usize].last_seen = now;
                true
            }
            None => false,
        }
    }
}

/// Read access to one brick.
pub(crate) struct BrickView<'a> {
    map: &'a OccupancyMap,
    brick: &'a Brick,
    slot: usize,
}

impl BrickView<'_> {
    /// Brick coordinates.
    pub(crate) fn coords(&self) -> [i32; 3] {
        self.brick.coords
    }
    /// True if the brick had a hit recently enough to hold occupied cells.
    pub(crate) fn may_hold_occupied(&self) -> bool {
        let m = self.map;
        let cfg = &m.cfg;
        if self.brick.last_hit == 0.0 {
            return false;
        }
        if !cfg.decay_time_constant_s.is_finite() {
            return true;
        }
        // l_max * exp(-dt/tau) must still exceed both thresholds.
        let thr = cfg.l_occupied.max(cfg.l_forget).max(1e-6);
        m.now - self.brick.last_hit <= cfg.decay_time_constant_s * (cfg.l_max / thr).ln()
    }
    /// Every cell with its voxel coordinates and state.
    pub(crate) fn cells(&self) -> impl Iterator<Item = ([i32; 3], CellState)> + '_ {
        let base = [
            self.brick.coords[0] << BRICK_SHIFT,
            self.brick.coords[1] << BRICK_SHIFT,
            self.brick.coords[2] << BRICK_SHIFT,
        ];
        let now = self.map.now;
        let cells = &self.map.cells[self.slot * BRICK_CELLS..(self.slot + 1) * BRICK_CELLS];
        cells.iter().enumerate().map(move |(i, c)| {
            let i = i as i32;
            let v = [
                base[0] + (i & 7),
                base[1] + ((i >> 3) & 7),
                base[2] + (i >> 6),
            ];
            (v, self.map.classify(self.map.decayed(c, now)))
        })
    }
}

#[inline]
fn local(v: [i32; 3]) -> usize {
    ((v[0] & 7) | ((v[1] & 7) << 3) | ((v[2] & 7) << 6)) as usize
}
