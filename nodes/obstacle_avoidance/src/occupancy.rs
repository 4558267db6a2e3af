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
//! (fixed point, see `OccupancyMap::clear_ray`) sets a bit in a local copy of the current brick's
//! 512-bit "crossed this scan" mask; the hash is consulted only when a ray enters a new brick, and
//! a brick whose mask is already full is skipped (exact). Pixels are cleared coarse to fine so that
//! most rays find the bricks near the scanner full. After all rays, each marked cell gets its one
//! miss update in a pass over the marked bricks (cells are read once per scan, not once per ray).
//! With [`OccupancyConfig::discretize`] (default) a return ending in an already hit voxel casts no
//! ray of its own (OctoMap's approximation of the same name).
//! With [`OccupancyConfig::bracketed_start_voxels`] (default 1 voxel) a finer ray starts where the
//! coarser rays bracketing it in the image, cleared before it, are that far apart.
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
/// Fixed-point scale of the ray parameter in the traversal (voxels × 2^32): integer additions
/// are exact, so a face's crossing computed as `t + k·Δt` equals the one reached by k steps.
const T_SCALE: f64 = 4_294_967_296.0;
/// A boundary that is never reached (rays are capped at half of it).
const T_NEVER: u64 = 1 << 62;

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
    /// One clearing ray per end voxel and scan (OctoMap's `discretize`): a return that ends in a
    /// voxel an earlier return of the same scan already hit adds no ray of its own (its hit is
    /// merged as before). A standard approximation: cells only such a return would have crossed
    /// stay as they were (bounded in the tests; the README gives the measured fraction). Default
    /// true.
    pub discretize: bool,
    /// Bracketed start [voxels] (0: off, exact). Rays are cleared coarse to fine; a finer ray has
    /// two (same row or column) or four (diagonal) already cleared coarser neighbours in the image
    /// that bracket it. Near the scanner they are closer together than a voxel, so the cells it
    /// crosses there were crossed by them: it starts where they are this many voxels apart (never
    /// beyond where the shortest of them ends; image border and coarsest rays exempt). An
    /// approximation: a cell whose corner only the finer ray clips stays as it was (bounded in the
    /// tests; the README gives the measured fraction). Default 1.0; larger spans leave whole cells
    /// between the brackets of the coarse passes.
    pub bracketed_start_voxels: f32,
}

fn logit(p: f64) -> f32 {
    (p / (1.0 - p)).ln() as f32
}

impl OccupancyConfig {
    /// The same configuration with [`OccupancyConfig::discretize`] set to `on`.
    pub fn with_discretize(mut self, on: bool) -> Self {
        self.discretize = on;
        self
    }

    /// The same configuration with [`OccupancyConfig::bracketed_start_voxels`] set to `voxels`
    /// (0: off).
    pub fn with_bracketed_start(mut self, voxels: f32) -> Self {
        self.bracketed_start_voxels = voxels;
        self
    }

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
            discretize: true,
            bracketed_start_voxels: 1.0,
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
    /// Returns whose clearing was merged into an earlier ray ending in the same voxel
    /// ([`OccupancyConfig::discretize`]; counted among `hits`).
    pub rays_merged: u64,
    /// Rays that started past the scanner, inside the cleared span of the coarser rays
    /// bracketing them ([`OccupancyConfig::bracketed_start_voxels`]).
    pub rays_bracketed: u64,
    /// Cells walked by the voxel traversal (one per ray and crossed cell, outside skipped bricks).
    pub cells_walked: u64,
    /// Bricks a ray crossed without walking them (every cell already marked in this scan).
    pub bricks_skipped: u64,
    /// Bricks evicted after the scan to respect `max_bricks`.
    pub bricks_evicted: u64,
    /// Bricks forgotten by decay after the scan.
    pub bricks_forgotten: u64,
}

/// Padded robot shapes at one configuration, in the map frame: the self filter.
#[derive(Clone)]
pub struct SelfFilter {
    links: Vec<FilterLink>,
    /// Per link: padded bounding sphere as centre and squared radius, packed for the first test.
    spheres: Vec<[f32; 4]>,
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
            .collect::<Vec<FilterLink>>();
        let spheres = links
            .iter()
            .map(|l| [l.center.x, l.center.y, l.center.z, l.radius * l.radius])
            .collect();
        Self {
            links,
            spheres,
            padding_m: pad,
        }
    }

    /// An empty filter (nothing removed).
    pub fn none() -> Self {
        Self {
            links: Vec::new(),
            spheres: Vec::new(),
            padding_m: 0.0,
        }
    }

    /// True if `p` is within the padding of any robot shape (or inside one).
    pub fn contains(&self, p: &Point3<f32>) -> bool {
        // Every bounding sphere first, without an early exit (the loop vectorizes): most returns
        // are far from the robot.
        let near = self.spheres.iter().fold(false, |near, s| {
            let (dx, dy, dz) = (p.x - s[0], p.y - s[1], p.z - s[2]);
            near | (dx * dx + dy * dy + dz * dz <= s[3])
        });
        near && self.links.iter().any(|l| {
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
    /// `(key, slot)` pairs: one cache line per lookup.
    cache: Vec<(u64, u32)>,
    /// Per brick slot: cells a ray of the current scan crossed (bit `i` is cell `i`), all zero
    /// between scans. Marking a 64-byte mask instead of reading 4 KiB of cells keeps the DDA in L1;
    /// the miss updates are applied afterwards, brick by brick ([`OccupancyMap::apply_free`]).
    touched: Vec<[u64; 8]>,
    /// Per brick slot: 0 if its `touched` mask is zero, 1 if it is listed in `touched_slots`, 2 if
    /// the mask is also full (every cell marked: rays skip the brick). Zero between scans.
    touch_state: Vec<u8>,
    /// Slots with a non-zero `touched` mask.
    touched_slots: Vec<u32>,
    /// Skip bricks whose `touched` mask is full (always on; off only to test that it is exact).
    skip_full_bricks: bool,
}

const CACHE_SIZE: usize = 4096;
/// Values of `OccupancyMap::touch_state`.
const UNTOUCHED: u8 = 0;
const LISTED: u8 = 1;
const FULL: u8 = 2;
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
            cache: vec![(EMPTY_KEY, 0); CACHE_SIZE],
            touched: Vec::new(),
            touch_state: Vec::new(),
            touched_slots: Vec::new(),
            skip_full_bricks: true,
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
            floor_i32(p.x * self.inv_res),
            floor_i32(p.y * self.inv_res),
            floor_i32(p.z * self.inv_res),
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

    /// `exp(-(now - t) / tau)`, 1 for `t >= now` or without decay.
    #[inline]
    fn decay_factor(&self, t: f32, now: f32) -> f32 {
        let dt = now - t;
        let tau = self.cfg.decay_time_constant_s;
        if dt <= 0.0 || !tau.is_finite() {
            1.0
        } else {
            (-dt / tau).exp()
        }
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

    #[inline(always)]
    fn brick_mut(&mut self, bk: [i32; 3]) -> Option<u32> {
        let key = pack(bk);
        let slot = cache_slot(key);
        let (k, v) = self.cache[slot];
        if k == key {
            return Some(v);
        }
        let b = self.brick_lookup_or_create(bk, key)?;
        self.cache[slot] = (key, b);
        Some(b)
    }

    #[inline(never)]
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
                self.touch_state.push(UNTOUCHED);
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
        // One ray per pixel (length 0: nothing to clear), cleared in coarse-to-fine order below.
        let mut rays = std::mem::take(&mut self.rays);
        rays.clear();
        rays.resize(scan.width * scan.height, [0.0; 4]);
        let hit_norm = res / (2.0 * std::f32::consts::PI).sqrt();
        // (t, decay factor) of the last decayed cell: most cells were last updated by the same
        // earlier scan.
        let mut decay = (f32::NAN, 1.0f32);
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
                            rays[k] = [d.x, d.y, d.z, cfg.max_integration_range_m];
                            continue;
                        }
                        let p = origin + d * r;
                        let clear = (r - cfg.clearing_sigma_factor * sigma - 0.5 * res).max(0.0);
                        if filter.contains(&p) {
                            st.self_filtered += 1;
                            rays[k] = [d.x, d.y, d.z, clear];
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
                                        // The image border keeps its rays: their cells at the
                                        // edge of the field of view have no outer neighbours.
                                        let border = row == 0
                                            || col == 0
                                            || row + 1 == scan.height
                                            || col + 1 == scan.width;
                                        if cfg.discretize && !border {
                                            st.rays_merged += 1;
                                        } else {
                                            rays[k] = [d.x, d.y, d.z, clear];
                                        }
                                        continue;
                                    }
                                    let l0 = if c.t == 0.0 {
                                        0.0
                                    } else {
                                        if c.t != decay.0 {
                                            decay = (c.t, self.decay_factor(c.t, now));
                                        }
                                        c.l * decay.1
                                    };
                                    l_new = (l0 + w * cfg.l_hit).clamp(cfg.l_min, cfg.l_max);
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
                        rays[k] = [d.x, d.y, d.z, clear];
                    }
                }
            }
        }
        let o = [
            origin.x * self.inv_res,
            origin.y * self.inv_res,
            origin.z * self.inv_res,
        ];
        // Coarse to fine (every 8th pixel of every 8th row first, then 4th, 2nd, all): the sparse
        // early rays mark most cells of the bricks they share with their neighbours, so the later
        // (dense) rays find those bricks full and skip them. The union, hence the map, does not
        // depend on the order (with `bracketed_start_voxels` 0).
        let span_m = cfg.bracketed_start_voxels * res;
        for stride in [8, 4, 2, 1] {
            for tr in (0..scan.height).step_by(TILE) {
                for tc in (0..scan.width).step_by(TILE) {
                    for row in (tr..(tr + TILE).min(scan.height)).step_by(stride) {
                        let coarser_row = row % (2 * stride) == 0;
                        for col in (tc..(tc + TILE).min(scan.width)).step_by(stride) {
                            if stride < 8 && coarser_row && col % (2 * stride) == 0 {
                                continue;
                            }
                            let ray = rays[row * scan.width + col];
                            let d = [ray[0], ray[1], ray[2]];
                            let start = if stride < 8 && span_m > 0.0 && ray[3] > 0.0 {
                                bracketed_start(
                                    &rays,
                                    scan.width,
                                    scan.height,
                                    (row, col),
                                    stride,
                                    span_m,
                                )
                                .min(ray[3])
                            } else {
                                0.0
                            };
                            let from = if start > 0.0 {
                                st.rays_bracketed += 1;
                                let t = start * self.inv_res;
                                [o[0] + d[0] * t, o[1] + d[1] * t, o[2] + d[2] * t]
                            } else {
                                o
                            };
                            self.clear_ray(from, d, (ray[3] - start) * self.inv_res, &mut st);
                        }
                    }
                }
            }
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
                } else if cfg.discretize {
                    st.rays_merged += 1;
                    continue;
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
            self.clear_ray(o, [ray[0], ray[1], ray[2]], ray[3] * self.inv_res, &mut st);
        }
        self.apply_free(now, &mut st);
        self.maintain(&mut st);
        st
    }

    /// Amanatides–Woo traversal in voxel units from `o` along unit `d` for `len` voxels, marking
    /// every crossed cell (every cell whose entry parameter is below `len`) in the per-scan
    /// `touched` masks; the log-odds update is applied once per cell by
    /// [`OccupancyMap::apply_free`].
    ///
    /// # Performance
    /// - The ray parameter is fixed point ([`T_SCALE`]): the loop-carried state is three integer
    ///   boundary times and the cell's index inside its brick, all in registers; the axis is
    ///   selected without branches (the choice is data dependent and would mispredict).
    /// - The inner loop runs to the earlier of the ray's end and the brick's exit (the first face
    ///   crossing, `tb`); the brick lookup, the mask flush and the exit times are updated only
    ///   when the ray leaves a brick.
    /// - A brick whose per-scan mask is already full (every one of its 512 cells crossed by an
    ///   earlier ray of this scan) is skipped: the state at its exit face is computed directly
    ///   (at most 7 crossings per axis). Exact: the cells it would have marked are marked.
    #[inline]
    fn clear_ray(&mut self, o: [f32; 3], d: [f32; 3], len: f32, st: &mut InsertStats) {
        if len.is_nan() || len <= 0.0 {
            return;
        }
        let len_t = (f64::from(len) * T_SCALE).min((T_NEVER / 2) as f64) as u64;
        let mut bk = [0i32; 3];
        let mut l = [0i32; 3];
        // Next boundary crossing, crossing spacing and crossing of the brick's exit face per axis.
        let mut t = [T_NEVER; 3];
        let mut dt = [T_NEVER; 3];
        let mut tb = [T_NEVER; 3];
        let mut s = [0i32; 3];
        for a in 0..3 {
            let oa = f64::from(o[a]);
            let ix = floor_i32(o[a]);
            bk[a] = ix >> BRICK_SHIFT;
            l[a] = ix & (BRICK - 1);
            let da = f64::from(d[a]);
            if da.abs() > 1e-9 {
                let inv = T_SCALE / da.abs();
                let (frac, to_face) = if da > 0.0 {
                    (f64::from(ix + 1) - oa, BRICK - 1 - l[a])
                } else {
                    (oa - f64::from(ix), l[a])
                };
                s[a] = if da > 0.0 { 1 } else { -1 };
                dt[a] = inv.min(T_NEVER as f64) as u64;
                t[a] = (frac * inv).min(T_NEVER as f64) as u64;
                tb[a] = t[a]
                    .saturating_add(dt[a].saturating_mul(to_face as u64))
                    .min(T_NEVER);
            }
        }
        let stride = [s[0], s[1] * BRICK, s[2] * BRICK * BRICK];
        let mut li = l[0] | (l[1] << BRICK_SHIFT) | (l[2] << (2 * BRICK_SHIFT));
        let mut slot = self.enter_brick(bk);
        let mut mask = [0u64; 8];
        let mut steps = 0u64;
        let mut walked = 0u64;
        let mut skipped = 0u64;
        let mut dropped = 0u64;
        'ray: loop {
            let texit = tb[0].min(tb[1]).min(tb[2]);
            if self.skip_full_bricks && slot.is_some_and(|sl| self.touch_state[sl] == FULL) {
                skipped += 1;
                if texit >= len_t {
                    break 'ray;
                }
                // Leave through face `a` (the lowest axis on a tie, as the DDA steps it first);
                // other axes take their crossings before the exit (at the exit too if lower).
                let a = if tb[0] == texit {
                    0
                } else if tb[1] == texit {
                    1
                } else {
                    2
                };
                for b in 0..3 {
                    if b == a {
                        continue;
                    }
                    while t[b] < texit || (b < a && t[b] == texit) {
                        t[b] += dt[b];
                        li += stride[b];
                    }
                }
                // The face crossing is the last of axis `a` in the brick (`tb` was computed as
                // `t + k·Δt`, exactly what k steps give).
                t[a] = texit + dt[a];
                li = with_local(li, a, if s[a] > 0 { 0 } else { BRICK - 1 });
                bk[a] += s[a];
                tb[a] = tb[a]
                    .saturating_add(dt[a].saturating_mul(BRICK as u64))
                    .min(T_NEVER);
                slot = self.enter_brick(bk);
                continue 'ray;
            }
            let tend = texit.min(len_t);
            let [mut tx, mut ty, mut tz] = t;
            let [dx, dy, dz] = dt;
            let mut n = 0u64;
            // Marks of the current z slice (one mask word: x and y steps stay in it, a z step
            // leaves it for good, so the word is stored, not read back, in the loop).
            let mut cur = mask[(li >> 6) as usize & 7];
            let mut keep = u64::MAX;
            loop {
                cur = (cur & keep) | (1u64 << (li & 63));
                mask[(li >> 6) as usize & 7] = cur;
                n += 1;
                // x on ties with y or z, y on ties with z. Sign bits of wrapping differences
                // (every time is below 2^63) instead of comparisons: selects in this chain are
                // compiled to a data-dependent branch that mispredicts.
                let sxy = (ty.wrapping_sub(tx) as i64 >> 63) as u64; // ty < tx
                let sxz = (tz.wrapping_sub(tx) as i64 >> 63) as u64; // tz < tx
                let syz = (tz.wrapping_sub(ty) as i64 >> 63) as u64; // tz < ty
                let mx = !(sxy | sxz);
                let my = sxy & !syz;
                let mz = !(mx | my);
                let tmin = (tx & mx) | (ty & my) | (tz & mz);
                if tmin >= tend {
                    break;
                }
                keep = !mz;
                tx += dx & mx;
                ty += dy & my;
                tz += dz & mz;
                li += (stride[0] & mx as i32) + (stride[1] & my as i32) + (stride[2] & mz as i32);
            }
            steps += n;
            t = [tx, ty, tz];
            let a = if tx <= ty && tx <= tz {
                0
            } else if ty <= tz {
                1
            } else {
                2
            };
            if t[a] >= len_t {
                break 'ray;
            }
            t[a] += dt[a];
            let la = ((li >> (BRICK_SHIFT * a as i32)) & (BRICK - 1)) + s[a];
            if (0..BRICK).contains(&la) {
                // A step inside the brick at the exit time of another axis (a tie).
                li += stride[a];
                continue 'ray;
            }
            self.flush_mask(slot, &mut mask, steps, &mut walked, &mut dropped);
            steps = 0;
            li = with_local(li, a, la & (BRICK - 1));
            bk[a] += s[a];
            tb[a] = tb[a]
                .saturating_add(dt[a].saturating_mul(BRICK as u64))
                .min(T_NEVER);
            slot = self.enter_brick(bk);
        }
        self.flush_mask(slot, &mut mask, steps, &mut walked, &mut dropped);
        st.cells_walked += walked;
        st.bricks_skipped += skipped;
        st.capacity_dropped += dropped;
    }

    /// ORs a ray's marks in brick slot `slot` into the scan's mask and clears `mask`; `steps`
    /// cells were walked in the brick (lost if the brick could not be stored).
    #[inline(always)]
    fn flush_mask(
        &mut self,
        slot: Option<usize>,
        mask: &mut [u64; 8],
        steps: u64,
        walked: &mut u64,
        dropped: &mut u64,
    ) {
        *walked += steps;
        match slot {
            Some(s) => {
                if steps == 0 {
                    return;
                }
                let t = &mut self.touched[s];
                let mut all = u64::MAX;
                for (w, m) in t.iter_mut().zip(mask.iter_mut()) {
                    *w |= std::mem::take(m);
                    all &= *w;
                }
                let state = &mut self.touch_state[s];
                if *state == UNTOUCHED {
                    self.touched_slots.push(s as u32);
                }
                *state = if all == u64::MAX { FULL } else { LISTED };
            }
            None => {
                *dropped += steps;
                *mask = [0; 8];
            }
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
            self.touch_state[s] = UNTOUCHED;
            self.bricks[s].last_seen = now;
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

    /// The slot of brick `bk` for a ray entering it (`last_seen` is set for every marked brick by
    /// [`OccupancyMap::apply_free`]: a ray marks at least the cell it enters a brick by).
    #[inline(always)]
    fn enter_brick(&mut self, bk: [i32; 3]) -> Option<usize> {
        self.brick_mut(bk).map(|b| b as usize)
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
            self.cache.fill((EMPTY_KEY, 0));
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

/// Range [m] from which the ray of pixel `(row, col)`, cleared in the pass of `stride` (< 8), needs
/// clearing: its coarser neighbours (two in its row or column, or four diagonal: cleared in an
/// earlier pass) bracket it, and up to where each opposite pair is `span_m` apart, and none of them
/// has ended, the cells it crosses are theirs (up to corner clips; see
/// [`OccupancyConfig::bracketed_start_voxels`]). 0 at the image border, for a neighbour without a
/// ray (no return, merged) and for a ray not between its neighbours. `rays` holds
/// `[direction, clearing length m]` per pixel, row-major.
fn bracketed_start(
    rays: &[[f32; 4]],
    width: usize,
    height: usize,
    (row, col): (usize, usize),
    stride: usize,
    span_m: f32,
) -> f32 {
    let s = stride;
    let (odd_row, odd_col) = (row % (2 * s) != 0, col % (2 * s) != 0);
    if (odd_row && row + s >= height) || (odd_col && col + s >= width) {
        return 0.0;
    }
    let at = |r: usize, c: usize| rays[r * width + c];
    let pairs = if odd_row && odd_col {
        [
            (at(row - s, col - s), at(row + s, col + s)),
            (at(row - s, col + s), at(row + s, col - s)),
        ]
    } else if odd_row {
        [(at(row - s, col), at(row + s, col)); 2]
    } else {
        [(at(row, col - s), at(row, col + s)); 2]
    };
    let me = at(row, col);
    let dist2 = |a: &[f32; 4], b: &[f32; 4]| {
        (a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)
    };
    let mut start = f32::INFINITY;
    for (a, b) in &pairs {
        // Unit directions: a and b are `chord` m apart per m of range.
        let chord2 = dist2(a, b);
        if !(dist2(&me, a) <= chord2 && dist2(&me, b) <= chord2) {
            return 0.0;
        }
        start = start.min(a[3]).min(b[3]).min(span_m / chord2.sqrt());
    }
    start.max(0.0)
}

/// `x.floor() as i32` without the libm call (the baseline x86-64 target has no rounding
/// instruction): the same value for every input, NaN and saturation included.
#[inline]
fn floor_i32(x: f32) -> i32 {
    let t = x as i32;
    t.saturating_sub(i32::from(x < t as f32))
}

/// Brick-local cell index `li` with its coordinate along axis `a` replaced by `c`.
#[inline]
fn with_local(li: i32, a: usize, c: i32) -> i32 {
    let sh = BRICK_SHIFT * a as i32;
    (li & !((BRICK - 1) << sh)) | (c << sh)
}

#[inline]
fn local(v: [i32; 3]) -> usize {
    ((v[0] & 7) | ((v[1] & 7) << 3) | ((v[2] & 7) << 6)) as usize
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// The bracketed start against its definition on a regular fan: twice the pixel spacing
    /// between the brackets, so `span / (2 · spacing)`; the shortest bracket caps it; zero at the
    /// border, next to a pixel without a ray, and for a ray outside its brackets.
    #[test]
    fn bracketed_start_follows_the_brackets() {
        let (w, h) = (16usize, 16usize);
        let step = 0.01f32; // rad between pixels
        let fan = |len: &dyn Fn(usize, usize) -> f32| -> Vec<[f32; 4]> {
            let mut rays = vec![[0.0; 4]; w * h];
            for r in 0..h {
                for c in 0..w {
                    let (az, el) = ((c as f32 - 8.0) * step, (r as f32 - 8.0) * step);
                    let d = Vector3::new(el.cos() * az.sin(), -el.sin(), el.cos() * az.cos());
                    rays[r * w + c] = [d.x, d.y, d.z, len(r, c)];
                }
            }
            rays
        };
        let rays = fan(&|_, _| 100.0);
        let span = 0.05;
        // Pass of stride 1: odd row and even column, bracketed by the rows above and below.
        let chord = |a: usize, b: usize| {
            let (p, q) = (rays[a], rays[b]);
            ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2) + (p[2] - q[2]).powi(2)).sqrt()
        };
        let got = bracketed_start(&rays, w, h, (5, 6), 1, span);
        let want = span / chord(4 * w + 6, 6 * w + 6);
        assert!((got - want).abs() < 1e-3 * want, "{got} vs {want}");
        assert!((want - span / (2.0 * step)).abs() < 0.01 * want);
        // Odd row and column: the wider of the two diagonals decides.
        let got = bracketed_start(&rays, w, h, (5, 7), 1, span);
        let want = (span / chord(4 * w + 6, 6 * w + 8)).min(span / chord(4 * w + 8, 6 * w + 6));
        assert!((got - want).abs() < 1e-3 * want, "{got} vs {want}");
        // Stride 2: brackets 2 pixels away on each side.
        let got = bracketed_start(&rays, w, h, (6, 4), 2, span);
        let want = span / chord(4 * w + 4, 8 * w + 4);
        assert!((got - want).abs() < 1e-3 * want, "{got} vs {want}");
        // The shortest bracket caps the start.
        let short = fan(&|r, c| if (r, c) == (6, 6) { 0.3 } else { 100.0 });
        assert_eq!(bracketed_start(&short, w, h, (5, 6), 1, span), 0.3);
        assert_eq!(bracketed_start(&short, w, h, (5, 7), 1, span), 0.3);
        // A bracket without a ray (no return, merged) or past the border: walk from the scanner.
        let hole = fan(&|r, c| if (r, c) == (4, 6) { 0.0 } else { 100.0 });
        assert_eq!(bracketed_start(&hole, w, h, (5, 6), 1, span), 0.0);
        let mut zero = rays.clone();
        zero[6 * w + 6] = [0.0; 4];
        assert_eq!(bracketed_start(&zero, w, h, (5, 6), 1, span), 0.0);
        assert_eq!(bracketed_start(&rays, w, h, (15, 6), 1, span), 0.0);
        assert_eq!(bracketed_start(&rays, w, h, (6, 15), 1, span), 0.0);
        // A ray that is not between its brackets.
        let mut off = rays.clone();
        off[5 * w + 6] = rays[2 * w + 6];
        assert_eq!(bracketed_start(&off, w, h, (5, 6), 1, span), 0.0);
    }

    /// The inline floor equals the library's on ordinary, integral, tiny, huge and NaN inputs.
    #[test]
    fn floor_i32_is_floor() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let mut xs: Vec<f32> = (0..100_000)
            .map(|_| rng.random_range(-1e4f32..1e4))
            .collect();
        xs.extend([
            0.0,
            -0.0,
            1.0,
            -1.0,
            -0.5,
            0.5,
            1e-30,
            -1e-30,
            2.5e9,
            -2.5e9,
            f32::MAX,
            f32::MIN,
            f32::INFINITY,
            f32::NEG_INFINITY,
            f32::NAN,
            -2_147_483_648.0,
        ]);
        for x in xs {
            assert_eq!(floor_i32(x), x.floor() as i32, "{x}");
        }
    }

    /// Skipping full bricks is exact: a dense fan of rays (which fills bricks, so later rays skip
    /// them) leaves the same cells in the same state as the plain voxel walk.
    #[test]
    fn skipping_full_bricks_is_exact() {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let mut skipping_trials = 0;
        for trial in 0..20 {
            let o = Point3::new(
                rng.random_range(-1.0f32..1.0),
                rng.random_range(-1.0f32..1.0),
                rng.random_range(-1.0f32..1.0),
            );
            let axis = Vector3::new(
                rng.random_range(-1.0f32..1.0),
                rng.random_range(-1.0f32..1.0),
                rng.random_range(-1.0f32..1.0),
            )
            .normalize();
            let pts: Vec<Point3<f32>> = (0..4000)
                .map(|_| {
                    let d = (axis
                        + Vector3::new(
                            rng.random_range(-0.5f32..0.5),
                            rng.random_range(-0.5f32..0.5),
                            rng.random_range(-0.5f32..0.5),
                        ))
                    .normalize();
                    o + d * rng.random_range(0.2f32..3.0)
                })
                .collect();
            let mut a = OccupancyMap::new(OccupancyConfig::default());
            let mut b = OccupancyMap::new(OccupancyConfig::default());
            b.skip_full_bricks = false;
            let sa = a.insert_points(&o, &pts, 1.0);
            let sb = b.insert_points(&o, &pts, 1.0);
            if sa.bricks_skipped > 0 {
                skipping_trials += 1;
                assert!(sa.cells_walked < sb.cells_walked);
            }
            assert_eq!(sa.free_updates, sb.free_updates, "trial {trial}");
            let mut cells = Vec::new();
            b.for_each_brick(|bv| cells.extend(bv.cells()));
            for (v, state) in cells {
                assert_eq!(a.state(v), state, "trial {trial}: cell {v:?}");
            }
        }
        assert!(
            skipping_trials >= 10,
            "only {skipping_trials} trials skipped bricks"
        );
    }
}
