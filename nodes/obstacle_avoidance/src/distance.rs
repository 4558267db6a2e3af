//! Distance from robot links to occupied (optionally unknown) space.
//!
//! Obstacles are the voxel cubes themselves (edge = voxel size), not their centres. The index holds the
//! obstacle cells of the map grouped by brick (8³ voxels), with each brick's bounding box; bricks whose
//! 512 cells are all obstacles are kept as a single box.
//!
//! A query for one link (its shapes placed in the map frame, with a bounding sphere):
//! 1. bricks are ordered by a lower bound (bounding sphere to brick box);
//! 2. inside a brick each cell centre is culled against the bounding sphere, then its point distance to
//!    the link's shapes `d_c` is taken (parry point projection). `d_c` bounds the cube distance from
//!    above and `d_c − half_diagonal` from below, so only cells whose lower bound beats the best upper
//!    bound are kept, and bricks stop being visited once their lower bound exceeds it;
//! 3. the surviving cells, in lower-bound order, get the exact shape-to-cube distance (parry GJK) until
//!    the lower bound exceeds the best exact distance;
//! 4. closest points come from parry's `contact` on the winning cube.
//!
//! The result equals the brute-force minimum over every obstacle cube (see the property tests).

use nalgebra::{Point3, Vector3};
use parry3d::query;
use parry3d::shape::{Cuboid, Shape};

use crate::occupancy::{BRICK, CellState, OccupancyMap, SelfFilter};
use crate::robot::Iso32;

/// Best exact result: (distance, obstacle box centre, half extents, unknown, shape index).
type BestBox = (f32, Point3<f32>, Vector3<f32>, bool, usize);

/// Unknown space treated as occupied, inside a box of the map frame.
#[derive(Clone, Copy)]
pub struct UnknownSpace<'a> {
    /// Box minimum corner [m].
    pub min: Point3<f32>,
    /// Box maximum corner [m].
    pub max: Point3<f32>,
    /// Cells inside the padded robot are never counted as unknown obstacles (the robot hides them).
    pub exclude: &'a SelfFilter,
}

#[derive(Debug, Clone, Copy)]
struct IndexBrick {
    min: Point3<f32>,
    max: Point3<f32>,
    full: bool,
    /// Every cell of this brick is unknown (for labelling).
    unknown: bool,
    start: u32,
    end: u32,
}

/// Obstacle cells of an occupancy map, ready for distance queries.
#[derive(Debug, Clone)]
pub struct ObstacleIndex {
    half: f32,
    half_diag: f32,
    bricks: Vec<IndexBrick>,
    cells: Vec<Point3<f32>>,
    unknown_flag: Vec<bool>,
    occupied: usize,
    unknown: usize,
}

/// The closest obstacle to a link.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ObstacleHit {
    /// Distance [m] (0 when touching or penetrating).
    pub distance: f32,
    /// Closest point on the link [m, map frame].
    pub point_on_link: Point3<f32>,
    /// Closest point on the obstacle [m, map frame].
    pub point_on_obstacle: Point3<f32>,
    /// True if the obstacle is unknown space.
    pub unknown: bool,
    /// Index of the link shape that is closest.
    pub shape: usize,
}

/// A link placed in the map frame for queries.
pub struct PlacedLink<'a> {
    /// Shapes with their map-frame poses.
    pub shapes: Vec<(Iso32, &'a dyn Shape)>,
    /// Bounding sphere centre [m].
    pub center: Point3<f32>,
    /// Bounding sphere radius [m].
    pub radius: f32,
}

impl ObstacleIndex {
    /// An index without obstacles.
    pub fn empty(voxel_size: f32) -> Self {
        let half = voxel_size / 2.0;
        Self {
            half,
            half_diag: half * 3f32.sqrt(),
            bricks: Vec::new(),
            cells: Vec::new(),
            unknown_flag: Vec::new(),
            occupied: 0,
            unknown: 0,
        }
    }

    /// From explicit obstacle voxel centres (tests, benches): cubes of edge `voxel_size`.
    pub fn from_centers(voxel_size: f32, centers: &[Point3<f32>]) -> Self {
        let mut idx = Self::empty(voxel_size);
        let b = voxel_size * BRICK as f32;
        let mut sorted: Vec<([i32; 3], Point3<f32>)> = centers
            .iter()
            .map(|c| {
                (
                    [
                        (c.x / b).floor() as i32,
                        (c.y / b).floor() as i32,
                        (c.z / b).floor() as i32,
                    ],
                    *c,
                )
            })
            .collect();
        sorted.sort_by_key(|a| a.0);
        let mut k = 0;
        while k < sorted.len() {
            let key = sorted[k].0;
            let start = idx.cells.len() as u32;
            let mut mn = Point3::new(f32::INFINITY, f32::INFINITY, f32::INFINITY);
            let mut mx = Point3::new(f32::NEG_INFINITY, f32::NEG_INFINITY, f32::NEG_INFINITY);
            while k < sorted.len() && sorted[k].0 == key {
                let c = sorted[k].1;
                mn = mn.inf(&c);
                mx = mx.sup(&c);
                idx.cells.push(c);
                idx.unknown_flag.push(false);
                k += 1;
            }
            let h = Vector3::repeat(idx.half);
            idx.bricks.push(IndexBrick {
                min: mn - h,
                max: mx + h,
                full: false,
                unknown: false,
                start,
                end: idx.cells.len() as u32,
            });
        }
        idx.occupied = idx.cells.len();
        idx
    }

    /// Builds the index of the map's occupied cells, plus unknown cells inside `unknown` if given.
    pub fn build(map: &OccupancyMap, unknown: Option<UnknownSpace<'_>>) -> Self {
        let res = map.voxel_size();
        let mut idx = Self::empty(res);
        let bsize = res * BRICK as f32;
        let h = Vector3::repeat(idx.half);
        let in_region = |u: &UnknownSpace<'_>, c: &Point3<f32>| {
            c.x >= u.min.x
                && c.y >= u.min.y
                && c.z >= u.min.z
                && c.x <= u.max.x
                && c.y <= u.max.y
                && c.z <= u.max.z
        };
        let brick_box = |bk: [i32; 3]| {
            let mn = Point3::new(
                bk[0] as f32 * bsize,
                bk[1] as f32 * bsize,
                bk[2] as f32 * bsize,
            );
            (mn, mn + Vector3::repeat(bsize))
        };
        let push_brick = |idx: &mut ObstacleIndex, bk: [i32; 3], cells: &[(Point3<f32>, bool)]| {
            if cells.is_empty() {
                return;
            }
            let (bmin, bmax) = brick_box(bk);
            let all_unknown = cells.iter().all(|c| c.1);
            if cells.len() == (BRICK * BRICK * BRICK) as usize {
                idx.bricks.push(IndexBrick {
                    min: bmin,
                    max: bmax,
                    full: true,
                    unknown: all_unknown,
                    start: 0,
                    end: 0,
                });
            } else {
                let start = idx.cells.len() as u32;
                let mut mn = Point3::new(f32::INFINITY, f32::INFINITY, f32::INFINITY);
                let mut mx = Point3::new(f32::NEG_INFINITY, f32::NEG_INFINITY, f32::NEG_INFINITY);
                for (c, u) in cells {
                    mn = mn.inf(c);
                    mx = mx.sup(c);
                    idx.cells.push(*c);
                    idx.unknown_flag.push(*u);
                }
                idx.bricks.push(IndexBrick {
                    min: mn - h,
                    max: mx + h,
                    full: false,
                    unknown: all_unknown,
                    start,
                    end: idx.cells.len() as u32,
                });
            }
            for (_, u) in cells {
                if *u {
                    idx.unknown += 1;
                } else {
                    idx.occupied += 1;
                }
            }
        };
        let mut scratch: Vec<(Point3<f32>, bool)> = Vec::with_capacity(512);
        map.for_each_brick(|bv| {
            let bk = bv.coords();
            let (bmin, bmax) = brick_box(bk);
            let region = unknown.filter(|u| {
                bmax.x >= u.min.x
                    && bmax.y >= u.min.y
                    && bmax.z >= u.min.z
                    && bmin.x <= u.max.x
                    && bmin.y <= u.max.y
                    && bmin.z <= u.max.z
            });
            if region.is_none() && !bv.may_hold_occupied() {
                return;
            }
            let check_excl = region.is_some_and(|u| u.exclude.may_intersect_aabb(&bmin, &bmax));
            scratch.clear();
            for (v, s) in bv.cells() {
                match s {
                    CellState::Occupied => scratch.push((map.voxel_center(v), false)),
                    CellState::Unknown => {
                        if let Some(u) = &region {
                            let c = map.voxel_center(v);
                            if in_region(u, &c) && !(check_excl && u.exclude.contains(&c)) {
                                scratch.push((c, true));
                            }
                        }
                    }
                    CellState::Free => {}
                }
            }
            push_brick(&mut idx, bk, &scratch);
        });
        if let Some(u) = unknown {
            let lo = [
                (u.min.x / bsize).floor() as i32,
                (u.min.y / bsize).floor() as i32,
                (u.min.z / bsize).floor() as i32,
            ];
            let hi = [
                (u.max.x / bsize).floor() as i32,
                (u.max.y / bsize).floor() as i32,
                (u.max.z / bsize).floor() as i32,
            ];
            for bx in lo[0]..=hi[0] {
                for by in lo[1]..=hi[1] {
                    for bz in lo[2]..=hi[2] {
                        let bk = [bx, by, bz];
                        if map.brick_view(bk).is_some() {
                            continue;
                        }
                        let (bmin, bmax) = brick_box(bk);
                        let check_excl = u.exclude.may_intersect_aabb(&bmin, &bmax);
                        scratch.clear();
                        for i in 0..(BRICK * BRICK * BRICK) {
                            let v = [
                                bx * BRICK + (i & 7),
                                by * BRICK + ((i >> 3) & 7),
                                bz * BRICK + (i >> 6),
                            ];
                            let c = map.voxel_center(v);
                            if in_region(&u, &c) && !(check_excl && u.exclude.contains(&c)) {
                                scratch.push((c, true));
                            }
                        }
                        push_brick(&mut idx, bk, &scratch);
                    }
                }
            }
        }
        idx
    }

    /// Occupied cells indexed.
    pub fn occupied_count(&self) -> usize {
        self.occupied
    }
    /// Unknown cells indexed (unknown-as-occupied mode).
    pub fn unknown_count(&self) -> usize {
        self.unknown
    }
    /// True if nothing is indexed.
    pub fn is_empty(&self) -> bool {
        self.bricks.is_empty()
    }
    /// Half voxel edge [m].
    pub fn half_voxel(&self) -> f32 {
        self.half
    }

    /// Every obstacle cube centre with its unknown flag (full bricks expanded), for brute force and
    /// markers.
    pub fn cube_centers(&self) -> Vec<(Point3<f32>, bool)> {
        let mut out = Vec::with_capacity(self.occupied + self.unknown);
        let e = 2.0 * self.half;
        for b in &self.bricks {
            if b.full {
                for i in 0..(BRICK * BRICK * BRICK) {
                    let off = Vector3::new(
                        ((i & 7) as f32 + 0.5) * e,
                        (((i >> 3) & 7) as f32 + 0.5) * e,
                        ((i >> 6) as f32 + 0.5) * e,
                    );
                    out.push((b.min + off, b.unknown));
                }
            } else {
                for k in b.start..b.end {
                    out.push((self.cells[k as usize], self.unknown_flag[k as usize]));
                }
            }
        }
        out
    }

    /// Closest obstacle within `max_dist` of the link, or None.
    pub fn closest(&self, link: &PlacedLink<'_>, max_dist: f32) -> Option<ObstacleHit> {
        if link.shapes.is_empty() {
            return None;
        }
        let c = link.center;
        let r = link.radius;
        // Best-first over bricks: a min-heap keyed by the lower bound (non-negative f32 bit
        // patterns order like the floats), built in O(n); only the bricks visited are popped.
        let r2 = (max_dist + r).max(0.0).powi(2);
        let mut heap: std::collections::BinaryHeap<std::cmp::Reverse<(u32, u32)>> = self
            .bricks
            .iter()
            .enumerate()
            .filter_map(|(i, b)| {
                let q = c.coords.sup(&b.min.coords).inf(&b.max.coords);
                let d2 = (c.coords - q).norm_squared();
                (d2 < r2).then(|| std::cmp::Reverse(((d2.sqrt() - r).max(0.0).to_bits(), i as u32)))
            })
            .collect::<Vec<_>>()
            .into();

        // Best exact result so far: (distance, obstacle cube/box centre, half extents, unknown, shape).
        let mut best: Option<BestBox> = None;
        let mut ub = max_dist;
        let mut cand: Vec<(f32, u32)> = Vec::new();
        let hd = self.half_diag;
        let half = Vector3::repeat(self.half);
        while let Some(std::cmp::Reverse((lb_bits, bi))) = heap.pop() {
            if f32::from_bits(lb_bits) >= ub {
                break;
            }
            let b = &self.bricks[bi as usize];
            if b.full {
                let he = (b.max - b.min) * 0.5;
                let center = b.min + he;
                if let Some((d, s)) = exact(link, &center, &he) {
                    if best.is_none_or(|x| d < x.0) {
                        best = Some((d, center, he, b.unknown, s));
                    }
                    ub = ub.min(d);
                }
                continue;
            }
            for k in b.start..b.end {
                let p = self.cells[k as usize];
                let dc = (p - c).norm() - r - hd;
                if dc >= ub {
                    continue;
                }
                let mut dp = f32::INFINITY;
                for (iso, s) in &link.shapes {
                    let d = s.distance_to_point(iso, &p, true);
                    if d < dp {
                        dp = d;
                    }
                }
                let lbc = dp - hd;
                if lbc < ub {
                    cand.push((lbc, k));
                    ub = ub.min(dp);
                }
            }
        }
        cand.sort_unstable_by_key(|c| c.0.max(0.0).to_bits());
        for &(lbc, k) in &cand {
            let bd = best.map_or(f32::INFINITY, |x| x.0);
            if lbc >= bd || lbc >= ub {
                break;
            }
            let p = self.cells[k as usize];
            if let Some((d, s)) = exact(link, &p, &half)
                && d < bd
            {
                best = Some((d, p, half, self.unknown_flag[k as usize], s));
            }
        }
        let (d, center, he, unknown, s) = best?;
        if d > max_dist {
            return None;
        }
        let (iso, shape) = &link.shapes[s];
        let cube = Cuboid::new(he);
        let cube_iso = Iso32::translation(center.x, center.y, center.z);
        let (pl, po) = closest_pair(iso, *shape, &cube_iso, &cube, d).unwrap_or_else(|| {
            let proj = shape.project_point(iso, &center, true);
            (proj.point, center)
        });
        Some(ObstacleHit {
            distance: d.max(0.0),
            point_on_link: pl,
            point_on_obstacle: po,
            unknown,
            shape: s,
        })
    }

    /// Brute force: minimum exact distance from the link to every obstacle cube (reference for tests).
    pub fn closest_brute_force(&self, link: &PlacedLink<'_>) -> Option<f32> {
        let half = Vector3::repeat(self.half);
        self.cube_centers()
            .iter()
            .filter_map(|(p, _)| exact(link, p, &half).map(|x| x.0))
            .min_by(f32::total_cmp)
    }
}

/// Exact distance from the link's shapes to an axis-aligned box; (distance, shape index).
fn exact(link: &PlacedLink<'_>, center: &Point3<f32>, half: &Vector3<f32>) -> Option<(f32, usize)> {
    let cube = Cuboid::new(*half);
    let iso = Iso32::translation(center.x, center.y, center.z);
    let mut best: Option<(f32, usize)> = None;
    for (i, (siso, s)) in link.shapes.iter().enumerate() {
        if let Some(d) = shape_distance(siso, *s, &iso, &cube)
            && best.is_none_or(|b| d < b.0)
        {
            best = Some((d, i));
        }
    }
    best
}

/// Closest points of two shapes at distance `d`: GJK closest points when separated, the contact
/// points (deepest penetration) when touching or intersecting.
pub(crate) fn closest_pair(
    iso1: &Iso32,
    g1: &dyn Shape,
    iso2: &Iso32,
    g2: &dyn Shape,
    d: f32,
) -> Option<(Point3<f32>, Point3<f32>)> {
    if d > 0.0 {
        let margin = d * 1.01 + 1e-4;
        let cp = match (g1.as_cuboid(), g2.as_cuboid()) {
            // parry 0.25's cuboid-cuboid closest points come from SAT (not Euclidean): use GJK.
            (Some(c1), Some(c2)) => Ok(query::details::closest_points_support_map_support_map(
                &iso1.inv_mul(iso2),
                c1,
                c2,
                margin,
            )
            .transform_by(iso1, iso2)),
            _ => query::closest_points(iso1, g1, iso2, g2, margin),
        };
        if let Ok(query::ClosestPoints::WithinMargin(a, b)) = cp {
            return Some((a, b));
        }
    }
    match query::contact(iso1, g1, iso2, g2, d.max(0.0) + 1e-3) {
        Ok(Some(c)) => Some((c.point1, c.point2)),
        _ => None,
    }
}

/// Euclidean distance between two shapes (0 when intersecting).
///
/// parry 0.25's `distance` of two cuboids is computed from separating axes (SAT), which is not the
/// Euclidean distance when the closest features are edges or vertices (it overestimated the distance
/// by up to a centimetre in our brute-force tests); cuboid pairs therefore go through GJK like every
/// other convex pair.
pub(crate) fn shape_distance(
    iso1: &Iso32,
    g1: &dyn Shape,
    iso2: &Iso32,
    g2: &dyn Shape,
) -> Option<f32> {
    if let (Some(c1), Some(c2)) = (g1.as_cuboid(), g2.as_cuboid()) {
        return Some(query::details::distance_support_map_support_map(
            &iso1.inv_mul(iso2),
            c1,
            c2,
        ));
    }
    query::distance(iso1, g1, iso2, g2).ok()
}
