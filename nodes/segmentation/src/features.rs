//! VISTA phase 2, second half: the composite symbolic feature map. Surfaces with their
//! parameters, area from the pixel footprints, area-weighted centroid and boundary polygon;
//! edges between adjacent surfaces (convex roof, concave roof, occluding step) with their 3D
//! line clipped to the visible extent and dihedral angle; vertices where three surfaces meet
//! along roof edges; the adjacency graph.

use crate::SegmentationParams;
use crate::fit::{SurfaceFit, SurfaceModel};
use crate::frame::{Cloud, RangeFrame};
use crate::grow::{Contact, Grouping, JumpTest};
use nalgebra::{Matrix3, Vector3};
use std::collections::BTreeMap;

/// Kind of an edge (the codes of `Edge.msg`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum EdgeKind {
    /// Orientation crease, surfaces bending away from the sensor (an outside corner).
    ConvexRoof,
    /// Orientation crease, an inside corner.
    ConcaveRoof,
    /// Range discontinuity: one surface occludes the other.
    OccludingStep,
}

impl EdgeKind {
    /// `Edge.msg` type code.
    pub fn code(self) -> u8 {
        match self {
            EdgeKind::ConvexRoof => 0,
            EdgeKind::ConcaveRoof => 1,
            EdgeKind::OccludingStep => 2,
        }
    }
}

/// One surface of the feature map.
#[derive(Clone, Debug)]
pub struct SurfaceFeature {
    /// Id (= its value in the label image).
    pub id: u32,
    /// Fit of the surface (model, covariance, residuals).
    pub fit: SurfaceFit,
    /// Unit outward normal at the centroid.
    pub normal: Vector3<f64>,
    /// Area-weighted centroid on the surface [m].
    pub centroid: Vector3<f64>,
    /// Visible area from the pixel footprints [m^2].
    pub area_m2: f64,
    /// Outer boundary polygon, ordered, on the surface [m].
    pub boundary: Vec<Vector3<f64>>,
    /// Boundary polygon in image coordinates (row, column).
    pub boundary_px: Vec<(u32, u32)>,
    /// Pixels of the surface.
    pub pixel_count: u32,
    /// Mean reflectance 0..1.
    pub mean_reflectance: f32,
    /// Ids of adjacent surfaces (sorted).
    pub adjacent_surface_ids: Vec<u32>,
}

/// One edge of the feature map.
#[derive(Clone, Debug)]
pub struct EdgeFeature {
    /// Id.
    pub id: u32,
    /// Kind.
    pub kind: EdgeKind,
    /// First surface (smaller id).
    pub surface_a: u32,
    /// Second surface.
    pub surface_b: u32,
    /// For steps: the surface in front; for roofs 0.
    pub occluding_surface: u32,
    /// Start of the visible segment [m].
    pub start: Vector3<f64>,
    /// End of the visible segment [m].
    pub end: Vector3<f64>,
    /// Unit direction start -> end.
    pub direction: Vector3<f64>,
    /// Angle between the outward normals where the surfaces meet [rad].
    pub dihedral_angle_rad: f64,
    /// Contact pixels supporting the edge.
    pub pixel_count: u32,
}

/// One vertex of the feature map.
#[derive(Clone, Debug)]
pub struct VertexFeature {
    /// Id.
    pub id: u32,
    /// Position [m].
    pub position: Vector3<f64>,
    /// Covariance of the position [m^2].
    pub covariance: Matrix3<f64>,
    /// The surfaces meeting there (sorted).
    pub surface_ids: Vec<u32>,
    /// The edges meeting there (sorted).
    pub edge_ids: Vec<u32>,
}

/// Footprint area of pixel `p` on a surface with unit normal `n` [m^2].
pub fn pixel_area_m2(frame: &RangeFrame, cloud: &Cloud, p: usize, n: &Vector3<f64>) -> f64 {
    let (row, col) = (p / frame.width, p % frame.width);
    let (daz, del) = frame.pixel_pitch_rad(row, col);
    let r = frame.range_m[p] as f64;
    let cos_el = frame.row_elevation_rad[row].cos();
    let cos_inc = n.dot(&cloud.ray(p)).abs().max(0.05);
    r * r * daz * del * cos_el / cos_inc
}

/// Outer boundary of the 8-connected pixel set containing `start` (its first pixel in raster
/// order), traced clockwise by Moore-neighbour tracing, as (row, col).
pub fn trace_boundary(
    labels: &[u32],
    w: usize,
    h: usize,
    start: usize,
    label: u32,
) -> Vec<(i64, i64)> {
    const DIRS: [(i64, i64); 8] = [
        (0, -1),
        (-1, -1),
        (-1, 0),
        (-1, 1),
        (0, 1),
        (1, 1),
        (1, 0),
        (1, -1),
    ];
    let inside = |r: i64, c: i64| {
        r >= 0
            && c >= 0
            && (r as usize) < h
            && (c as usize) < w
            && labels[r as usize * w + c as usize] == label
    };
    let s = ((start / w) as i64, (start % w) as i64);
    let mut out = vec![s];
    let mut cur = s;
    let mut back = 0usize; // direction from cur to the backtrack pixel (west of start is outside)
    let mut first_move: Option<usize> = None;
    let limit = 4 * labels.len() + 16;
    for _ in 0..limit {
        let mut found = None;
        for k in 1..=8 {
            let d = (back + k) % 8;
            let (r, c) = (cur.0 + DIRS[d].0, cur.1 + DIRS[d].1);
            if inside(r, c) {
                found = Some(d);
                break;
            }
        }
        let Some(d) = found else { break };
        if cur == s {
            match first_move {
                None => first_move = Some(d),
                Some(f) if f == d => break,
                _ => {}
            }
        }
        let prev = (cur.0 + DIRS[(d + 7) % 8].0, cur.1 + DIRS[(d + 7) % 8].1);
        let next = (cur.0 + DIRS[d].0, cur.1 + DIRS[d].1);
        let rel = (prev.0 - next.0, prev.1 - next.1);
        back = DIRS.iter().position(|&x| x == rel).unwrap_or(0);
        cur = next;
        if cur == s && first_move.is_some() {
            // Continue once more to test Jacob's criterion on the next move.
            continue;
        }
        out.push(cur);
    }
    out
}

fn point_segment_distance(p: (f64, f64), a: (f64, f64), b: (f64, f64)) -> f64 {
    let (dx, dy) = (b.0 - a.0, b.1 - a.1);
    let l2 = dx * dx + dy * dy;
    let t = if l2 > 0.0 {
        (((p.0 - a.0) * dx + (p.1 - a.1) * dy) / l2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    let (qx, qy) = (a.0 + t * dx - p.0, a.1 + t * dy - p.1);
    (qx * qx + qy * qy).sqrt()
}

fn douglas_peucker(pts: &[(i64, i64)], lo: usize, hi: usize, tol: f64, keep: &mut [bool]) {
    if hi <= lo + 1 {
        return;
    }
    let f = |k: usize| (pts[k].0 as f64, pts[k].1 as f64);
    let (mut best, mut bi) = (-1.0, lo);
    for k in lo + 1..hi {
        let d = point_segment_distance(f(k), f(lo), f(hi));
        if d > best {
            best = d;
            bi = k;
        }
    }
    if best > tol {
        keep[bi] = true;
        douglas_peucker(pts, lo, bi, tol, keep);
        douglas_peucker(pts, bi, hi, tol, keep);
    }
}

/// Simplifies a closed polygon (Douglas-Peucker, split at the vertex farthest from the first).
pub fn simplify_closed(pts: &[(i64, i64)], tol: f64) -> Vec<(i64, i64)> {
    if pts.len() <= 3 {
        return pts.to_vec();
    }
    let (mut far, mut fd) = (0usize, -1.0);
    for (k, p) in pts.iter().enumerate() {
        let d = ((p.0 - pts[0].0).pow(2) + (p.1 - pts[0].1).pow(2)) as f64;
        if d > fd {
            fd = d;
            far = k;
        }
    }
    let mut closed = pts.to_vec();
    closed.push(pts[0]);
    let mut keep = vec![false; closed.len()];
    keep[0] = true;
    keep[far] = true;
    douglas_peucker(&closed, 0, far, tol, &mut keep);
    douglas_peucker(&closed, far, closed.len() - 1, tol, &mut keep);
    closed.pop();
    pts.iter()
        .zip(&keep)
        .filter(|(_, k)| **k)
        .map(|(p, _)| *p)
        .collect()
}

/// Line through points (centroid and principal direction).
fn pca_line(points: &[Vector3<f64>]) -> (Vector3<f64>, Vector3<f64>) {
    let c = points.iter().sum::<Vector3<f64>>() / points.len().max(1) as f64;
    let mut s = Matrix3::zeros();
    for p in points {
        let d = p - c;
        s += d * d.transpose();
    }
    let eig = s.symmetric_eigen();
    (
        c,
        eig.eigenvectors.column(eig.eigenvalues.imax()).into_owned(),
    )
}

/// Contacts between differently labelled pixels: the same as [`crate::grow::contacts`] (same
/// pairs, same contacts in the same order in each list), found in one sweep down the rows that
/// carries the state of every column's scan (sequential memory; the column-by-column scan
/// strides through the image), the vertical contacts then put in the column-major order of the
/// column scans by a counting sort on the column.
pub fn edge_contacts(
    labels: &[u32],
    valid: &[bool],
    w: usize,
    h: usize,
    max_gap: usize,
) -> BTreeMap<(u32, u32), Vec<Contact>> {
    /// No labelled pixel that a contact could start from.
    const NONE: u32 = u32::MAX;
    let mut out: BTreeMap<(u32, u32), Vec<Contact>> = BTreeMap::new();
    // Consecutive contacts are mostly of one pair: they are collected in a run and moved into
    // the map when the pair changes.
    let mut run_key = (0u32, 0u32);
    let mut run: Vec<Contact> = Vec::new();
    let mut push = |key: (u32, u32), c: Contact| {
        if key != run_key {
            if !run.is_empty() {
                out.entry(run_key).or_default().append(&mut run);
            }
            run_key = key;
        }
        run.push(c);
    };
    let contact = |q: usize, lq: u32, p: usize, l: u32, gap: u32, horizontal: bool| {
        let (key, a, b) = if lq < l {
            ((lq, l), q, p)
        } else {
            ((l, lq), p, q)
        };
        (
            key,
            Contact {
                a: a as u32,
                b: b as u32,
                gap,
                horizontal,
            },
        )
    };
    // Per column: last labelled pixel of the column scan (NONE) and unlabelled pixels since.
    let mut last_v = vec![NONE; w];
    let mut gap_v = vec![0u32; w];
    let mut vertical: Vec<((u32, u32), Contact)> = Vec::new();
    let max_gap = max_gap.min(u32::MAX as usize - 1) as u32;
    for i in 0..h {
        let row = i * w;
        let mut last = NONE;
        let mut gap = 0u32;
        let mut j = 0;
        // Pixels before this column go one by one (a group of eight that failed the tests
        // below is not tested again from each of its pixels).
        let mut single_until = 0;
        while j < w {
            let p = row + j;
            // Eight pixels inside one surface (each valid and labelled as its left and upper
            // neighbours, which are valid): no contact, and the scans' state is the last of
            // them (tested without branches, most pixels are such).
            if j >= single_until && i > 0 && j > 0 && j + 8 <= w {
                let (l, v) = (&labels[p - 1..p + 8], &valid[p - 1..p + 8]);
                let (lu, vu) = (&labels[p - w..p - w + 8], &valid[p - w..p - w + 8]);
                let mut inside = v[0];
                for k in 0..8 {
                    inside &= v[k + 1]
                        & vu[k]
                        & (l[k + 1] != 0)
                        & (l[k + 1] == l[k])
                        & (l[k + 1] == lu[k]);
                }
                if inside {
                    // Each column's last labelled pixel is now this row's; its gap stays 0
                    // (the pixel above was labelled).
                    for (k, lv) in last_v[j..j + 8].iter_mut().enumerate() {
                        *lv = (p + k) as u32;
                    }
                    last = (p + 7) as u32;
                    gap = 0;
                    j += 8;
                    continue;
                }
                if !v[1..].iter().fold(false, |a, &x| a | x) {
                    // Eight pixels without return: the scans start anew after them.
                    last_v[j..j + 8].fill(NONE);
                    last = NONE;
                    j += 8;
                    continue;
                }
                single_until = j + 8;
            }
            // One pixel at a time (`j` the column, the loop's counter already past it).
            let col = j;
            j += 1;
            let j = col;
            if !valid[p] {
                last = NONE;
                last_v[j] = NONE;
                continue;
            }
            let l = labels[p];
            if l == 0 {
                gap += 1;
                if gap > max_gap {
                    last = NONE;
                }
                gap_v[j] += 1;
                if gap_v[j] > max_gap {
                    last_v[j] = NONE;
                }
                continue;
            }
            if last != NONE {
                let q = last as usize;
                let lq = labels[q];
                if lq != l {
                    let (key, c) = contact(q, lq, p, l, gap, true);
                    push(key, c);
                }
            }
            last = p as u32;
            gap = 0;
            if last_v[j] != NONE {
                let q = last_v[j] as usize;
                let lq = labels[q];
                if lq != l {
                    vertical.push(contact(q, lq, p, l, gap_v[j], false));
                }
            }
            last_v[j] = p as u32;
            gap_v[j] = 0;
        }
    }
    // Column-major order (stable: rows ascending within a column), as the column scans.
    let mut start = vec![0usize; w + 1];
    for (_, c) in &vertical {
        start[c.b as usize % w + 1] += 1;
    }
    for j in 0..w {
        start[j + 1] += start[j];
    }
    let mut order = vec![0u32; vertical.len()];
    for (k, (_, c)) in vertical.iter().enumerate() {
        let j = c.b as usize % w;
        order[start[j]] = k as u32;
        start[j] += 1;
    }
    for &k in &order {
        let (key, c) = vertical[k as usize];
        push(key, c);
    }
    if !run.is_empty() {
        out.entry(run_key).or_default().append(&mut run);
    }
    out
}

/// Distinct non-zero labels of one block of the image, up to [`BlockLabels::CAP`] (beyond, the
/// block is marked full): a summary from which the vertex search tells, without reading the
/// pixels, that no window near the block can hold three surfaces.
#[derive(Clone, Copy, Debug, Default)]
struct BlockLabels {
    labels: [u32; BlockLabels::CAP],
    len: u8,
    full: bool,
}

impl BlockLabels {
    const CAP: usize = 3;

    #[inline]
    fn add(&mut self, l: u32) {
        if self.full || self.labels[..self.len as usize].contains(&l) {
            return;
        }
        if (self.len as usize) < Self::CAP {
            self.labels[self.len as usize] = l;
            self.len += 1;
        } else {
            self.full = true;
        }
    }
}

/// Pixels whose window of half size `rad` holds at least three distinct non-zero labels and
/// which lie on a surface boundary (a 4-neighbour in the image carries another label), with the
/// triples of those labels (ascending): `junctions[[a, b, c]]` lists, in raster order, the
/// pixels whose window holds a, b and c. Only blocks of `block` x `block` pixels (`block >=
/// rad`) whose block and 8 neighbour blocks hold three labels between them are searched; the
/// others cannot contain such a window.
fn junction_pixels(
    labels: &[u32],
    w: usize,
    h: usize,
    rad: usize,
    block: usize,
    blocks: &[BlockLabels],
) -> BTreeMap<[u32; 3], Vec<usize>> {
    let (nbw, nbh) = (w.div_ceil(block), h.div_ceil(block));
    // Candidate blocks: three labels among the block and its 8 neighbours (or a block with
    // more than `BlockLabels::CAP`). The labels of the 3 x 3 blocks are united separably,
    // rows of three then columns of three, as sets of at most two labels (`MANY`: three or
    // more): union is associative, and a set that reached three stays there.
    const MANY: [u32; 2] = [u32::MAX; 2];
    let unite = |a: [u32; 2], b: [u32; 2]| -> [u32; 2] {
        if a == MANY || b == MANY {
            return MANY;
        }
        let mut out = a;
        for l in b {
            if l == 0 || out.contains(&l) {
                continue;
            }
            if out[0] == 0 {
                out[0] = l;
            } else if out[1] == 0 {
                out[1] = l;
            } else {
                return MANY;
            }
        }
        out
    };
    let sets: Vec<[u32; 2]> = blocks
        .iter()
        .map(|b| match (b.full, b.len) {
            (false, 0) => [0, 0],
            (false, 1) => [b.labels[0], 0],
            (false, 2) => [b.labels[0], b.labels[1]],
            _ => MANY,
        })
        .collect();
    let mut across = vec![[0u32; 2]; nbw * nbh];
    for bi in 0..nbh {
        let row = &sets[bi * nbw..(bi + 1) * nbw];
        for bj in 0..nbw {
            let (lo, hi) = (bj.saturating_sub(1), (bj + 2).min(nbw));
            across[bi * nbw + bj] = row[lo..hi].iter().fold([0, 0], |a, &b| unite(a, b));
        }
    }
    let mut candidate = vec![false; nbw * nbh];
    for bi in 0..nbh {
        for bj in 0..nbw {
            let around = (bi.saturating_sub(1)..(bi + 2).min(nbh))
                .fold([0, 0], |a, ni| unite(a, across[ni * nbw + bj]));
            candidate[bi * nbw + bj] = around == MANY;
        }
    }
    let rad = rad as i64;
    let mut junctions: BTreeMap<[u32; 3], Vec<usize>> = BTreeMap::new();
    let mut v: Vec<u32> = Vec::new();
    for i in 0..h {
        let brow = (i / block) * nbw;
        for bj in 0..nbw {
            if !candidate[brow + bj] {
                continue;
            }
            for j in bj * block..((bj + 1) * block).min(w) {
                let p = i * w + j;
                let l = labels[p];
                if l == 0 {
                    continue;
                }
                let boundary = (j + 1 < w && labels[p + 1] != l)
                    || (i + 1 < h && labels[p + w] != l)
                    || (j > 0 && labels[p - 1] != l)
                    || (i > 0 && labels[p - w] != l);
                if !boundary {
                    continue;
                }
                // Distinct labels of the window, ascending (a window holds only a few).
                v.clear();
                let (r0, r1) = ((i as i64 - rad).max(0), (i as i64 + rad).min(h as i64 - 1));
                let (c0, c1) = ((j as i64 - rad).max(0), (j as i64 + rad).min(w as i64 - 1));
                for r in r0..=r1 {
                    let line = &labels[r as usize * w..(r as usize + 1) * w];
                    for &q in &line[c0 as usize..=c1 as usize] {
                        if q != 0 && !v.contains(&q) {
                            v.push(q);
                        }
                    }
                }
                if v.len() < 3 {
                    continue;
                }
                v.sort_unstable();
                for a in 0..v.len() {
                    for b in a + 1..v.len() {
                        for c in b + 1..v.len() {
                            junctions.entry([v[a], v[b], v[c]]).or_default().push(p);
                        }
                    }
                }
            }
        }
    }
    junctions
}

/// One image row's data for the features' area sums.
struct RowPixels<'a> {
    range: &'a [f32],
    refl: &'a [f32],
    points: &'a [Vector3<f32>],
    rays: &'a [Vector3<f32>],
    /// Per column, the azimuth pitch [rad] (`pixel_area_m2`'s column factor).
    col_pitch: &'a [f64],
    /// The row's factor of `pixel_area_m2` (elevation pitch x cos(elevation)).
    row_factor: f64,
}

impl RowPixels<'_> {
    /// `acc` (area [m^2], area-weighted point sum, reflectance sum, reflectance count) plus the
    /// pixels of columns `run` of one surface, `surface(point)` giving each pixel's surface
    /// point and normal (as `pixel_area_m2`). A non-finite reflectance adds +0, which changes
    /// no sum (they start at +0 and so never are -0), and is not counted.
    #[inline(always)]
    fn add_areas(
        &self,
        mut acc: (f64, Vector3<f64>, f64, usize),
        run: std::ops::Range<usize>,
        surface: impl Fn(Vector3<f64>) -> (Vector3<f64>, Vector3<f64>),
    ) -> (f64, Vector3<f64>, f64, usize) {
        for q in run {
            let (x, n) = surface(self.points[q].cast());
            let range = self.range[q] as f64;
            let cos_inc = n.dot(&self.rays[q].cast()).abs().max(0.05);
            let area = range * range * self.col_pitch[q] * self.row_factor / cos_inc;
            acc.0 += area;
            acc.1 += x * area;
            let fin = self.refl[q].is_finite();
            acc.2 += if fin { self.refl[q] as f64 } else { 0.0 };
            acc.3 += fin as usize;
        }
        acc
    }
}

/// Builds the feature map of a grouping.
pub(crate) fn build(
    frame: &RangeFrame,
    cloud: &Cloud,
    params: &SegmentationParams,
    grouping: &Grouping,
) -> (Vec<SurfaceFeature>, Vec<EdgeFeature>, Vec<VertexFeature>) {
    let (w, h) = (frame.width, frame.height);
    let labels = &grouping.labels;
    let rad = params.vertex_window_px as usize;
    // Blocks of the vertex search's summary: at least the window's half size, so that a
    // window lies within the 3 x 3 blocks around its pixel's block.
    let block = rad.max(4);
    let nbw = w.div_ceil(block);
    let mut blocks = vec![BlockLabels::default(); nbw * h.div_ceil(block)];
    // Per-row and per-column factors of `pixel_area_m2` (no trigonometry per pixel).
    let row_factor: Vec<f64> = (0..h)
        .map(|i| frame.pixel_pitch_rad(i, 0).1 * frame.row_elevation_rad[i].cos())
        .collect();
    let col_pitch: Vec<f64> = (0..w).map(|j| frame.pixel_pitch_rad(0, j).0).collect();
    let col_block: Vec<u32> = (0..w).map(|j| (j / block) as u32).collect();
    let models: Vec<SurfaceModel> = grouping.regions.iter().map(|r| r.fit.model).collect();
    // Areas (as `pixel_area_m2`), area-weighted centroids and reflectances of all surfaces in
    // one raster pass over the labels (sequential memory, not a gather through each region's
    // pixel list), which also summarises the labels of each block for the vertex search.
    let mut sums = vec![(0.0f64, Vector3::<f64>::zeros(), 0.0f64, 0usize); models.len()];
    for (i, &rf_i) in row_factor.iter().enumerate() {
        let row = i * w;
        let brow = (i / block) * nbw;
        let px = RowPixels {
            range: &frame.range_m[row..row + w],
            refl: &frame.reflectance[row..row + w],
            points: &cloud.points[row..row + w],
            rays: &cloud.rays[row..row + w],
            col_pitch: &col_pitch,
            row_factor: rf_i,
        };
        let line = &labels[row..row + w];
        let mut j = 0;
        while j < w {
            let l = line[j];
            if l == 0 {
                // Eight pixels without a surface from here are passed over with one test.
                j += if j + 8 <= w && line[j..j + 8].iter().fold(0, |a, &l| a | l) == 0 {
                    8
                } else {
                    1
                };
                continue;
            }
            // The run of label l from column j: its blocks once each, its pixels in order.
            let mut e = j + 1;
            while e < w && line[e] == l {
                e += 1;
            }
            for b in col_block[j]..=col_block[e - 1] {
                blocks[brow + b as usize].add(l);
            }
            let run = j..e;
            j = e;
            let Some(model) = models.get(l as usize - 1) else {
                continue;
            };
            // The run summed with the model matched once (planes, most surfaces, inline: the
            // same arithmetic as `project` and `normal_at`) and the sums held in registers.
            let s = &mut sums[l as usize - 1];
            *s = match *model {
                SurfaceModel::Plane { normal, offset_m } => px.add_areas(*s, run, |p| {
                    (p - normal * (normal.dot(&p) - offset_m), normal)
                }),
                ref m => px.add_areas(*s, run, |p| {
                    let x = m.project(&p);
                    (x, m.normal_at(&x))
                }),
            };
        }
    }
    let mut surfaces: Vec<SurfaceFeature> = grouping
        .regions
        .iter()
        .enumerate()
        .map(|(k, r)| {
            let id = k as u32 + 1;
            let model = r.fit.model;
            let (area, cw, refl, nrefl) = sums[k];
            let centroid = model.project(&(cw / area.max(1e-300)));
            let normal = model.normal_at(&centroid);
            let ring = trace_boundary(labels, w, h, r.first as usize, id);
            let simple = simplify_closed(&ring, params.polygon_tolerance_px);
            let boundary = simple
                .iter()
                .map(|&(i, j)| model.project(&cloud.point(i as usize * w + j as usize)))
                .collect();
            SurfaceFeature {
                id,
                fit: r.fit.clone(),
                normal,
                centroid,
                area_m2: area,
                boundary,
                boundary_px: simple.iter().map(|&(i, j)| (i as u32, j as u32)).collect(),
                pixel_count: r.pixels.len() as u32,
                mean_reflectance: if nrefl > 0 {
                    (refl / nrefl as f64) as f32
                } else {
                    f32::NAN
                },
                adjacent_surface_ids: Vec::new(),
            }
        })
        .collect();

    // Edges.
    let cts = edge_contacts(
        labels,
        &cloud.valid,
        w,
        h,
        params.adjacency_max_gap_px as usize,
    );
    let mut edges: Vec<EdgeFeature> = Vec::new();
    let mut edge_of: BTreeMap<(u32, u32), usize> = BTreeMap::new();
    let jump_test = JumpTest::new(frame, params);
    // The two surface points of each contact (projections of its pixels), reused.
    let mut mids: Vec<(Vector3<f64>, Vector3<f64>)> = Vec::new();
    let mut support: Vec<Vector3<f64>> = Vec::new();
    for (&(la, lb), list) in &cts {
        if (list.len() as u32) < params.min_edge_pixels {
            continue;
        }
        let (sa, sb) = (&surfaces[la as usize - 1], &surfaces[lb as usize - 1]);
        let (ma, mb): (SurfaceModel, SurfaceModel) = (sa.fit.model, sb.fit.model);
        let is_step = 2 * jump_test.count(list) > list.len();
        mids.clear();
        mids.extend(list.iter().map(|c| {
            (
                ma.project(&cloud.point(c.a as usize)),
                mb.project(&cloud.point(c.b as usize)),
            )
        }));
        let (na, nb) = {
            let (mut na, mut nb) = (Vector3::zeros(), Vector3::zeros());
            for (pa, pb) in &mids {
                na += ma.normal_at(pa);
                nb += mb.normal_at(pb);
            }
            (na.normalize(), nb.normalize())
        };
        let dihedral = na.dot(&nb).clamp(-1.0, 1.0).acos();
        support.clear();
        let (kind, occluding): (EdgeKind, u32) = if is_step {
            let a_front = list
                .iter()
                .filter(|c| frame.range_m[c.a as usize] < frame.range_m[c.b as usize])
                .count();
            let a_is_front = 2 * a_front >= list.len();
            let front = if a_is_front { la } else { lb };
            support.extend(mids.iter().map(|m| if a_is_front { m.0 } else { m.1 }));
            (EdgeKind::OccludingStep, front)
        } else {
            let s = ma.distance(&sb.centroid) + mb.distance(&sa.centroid);
            let kind = if s < 0.0 {
                EdgeKind::ConvexRoof
            } else {
                EdgeKind::ConcaveRoof
            };
            support.extend(mids.iter().map(|(pa, pb)| (pa + pb) * 0.5));
            (kind, 0)
        };
        let (origin, dir) = match (ma, mb, is_step) {
            (
                SurfaceModel::Plane {
                    normal: n1,
                    offset_m: d1,
                },
                SurfaceModel::Plane {
                    normal: n2,
                    offset_m: d2,
                },
                false,
            ) if n1.cross(&n2).norm() > 0.05 => {
                let u = n1.cross(&n2);
                let p0 = (n2.cross(&u) * d1 + u.cross(&n1) * d2) / u.norm_squared();
                (p0, u.normalize())
            }
            _ => pca_line(&support),
        };
        let (mut tmin, mut tmax) = (f64::INFINITY, f64::NEG_INFINITY);
        for p in &support {
            let t = (p - origin).dot(&dir);
            tmin = tmin.min(t);
            tmax = tmax.max(t);
        }
        let id = edges.len() as u32 + 1;
        edge_of.insert((la, lb), edges.len());
        edges.push(EdgeFeature {
            id,
            kind,
            surface_a: la,
            surface_b: lb,
            occluding_surface: occluding,
            start: origin + dir * tmin,
            end: origin + dir * tmax,
            direction: dir,
            dihedral_angle_rad: dihedral,
            pixel_count: list.len() as u32,
        });
    }
    for e in &edges {
        surfaces[e.surface_a as usize - 1]
            .adjacent_surface_ids
            .push(e.surface_b);
        surfaces[e.surface_b as usize - 1]
            .adjacent_surface_ids
            .push(e.surface_a);
    }
    for s in &mut surfaces {
        s.adjacent_surface_ids.sort_unstable();
        s.adjacent_surface_ids.dedup();
    }

    // Vertices: image windows where three surfaces meet, all three pairs joined by roof edges.
    let junctions = junction_pixels(labels, w, h, rad, block, &blocks);
    let rad = rad as i64;
    let mut vertices = Vec::new();
    for (tri, pix) in junctions {
        let pairs = [(tri[0], tri[1]), (tri[0], tri[2]), (tri[1], tri[2])];
        let eids: Option<Vec<usize>> = pairs.iter().map(|k| edge_of.get(k).copied()).collect();
        let Some(eids) = eids else { continue };
        if eids
            .iter()
            .any(|&e| edges[e].kind == EdgeKind::OccludingStep)
        {
            continue;
        }
        let pts: Vec<Vector3<f64>> = pix.iter().map(|&p| cloud.point(p)).collect();
        let mean = pts.iter().sum::<Vector3<f64>>() / pts.len() as f64;
        let mut scatter = Matrix3::zeros();
        for p in &pts {
            let d = p - mean;
            scatter += d * d.transpose();
        }
        scatter /= pts.len() as f64;
        let models: Vec<&SurfaceFeature> = tri.iter().map(|&s| &surfaces[s as usize - 1]).collect();
        let planes: Option<Vec<(Vector3<f64>, f64, &SurfaceFit)>> = models
            .iter()
            .map(|s| match s.fit.model {
                SurfaceModel::Plane { normal, offset_m } => Some((normal, offset_m, &s.fit)),
                _ => None,
            })
            .collect();
        let mut position = mean;
        let mut covariance = scatter;
        if let Some(pl) = planes {
            let nmat = Matrix3::from_rows(&[
                pl[0].0.transpose(),
                pl[1].0.transpose(),
                pl[2].0.transpose(),
            ]);
            if nmat.determinant().abs() > 0.05
                && let Some(inv) = nmat.try_inverse()
            {
                let x = inv * Vector3::new(pl[0].1, pl[1].1, pl[2].1);
                // Accept the intersection if it lies near the junction seen in the image.
                let r = x.norm();
                let (paz, pel) = frame.pixel_pitch_rad(h / 2, w / 2);
                let tol =
                    3.0 * (rad as f64 + 1.0) * r * paz.max(pel) + 3.0 * scatter.trace().sqrt();
                if (x - mean).norm() <= tol {
                    position = x;
                    // delta(n_k . x - d_k) = x . dn_k - dd_k, propagated through N^-1.
                    let mut dvar = Matrix3::zeros();
                    for (k, (_, _, fit)) in pl.iter().enumerate() {
                        let jrow = nalgebra::Vector4::new(x.x, x.y, x.z, -1.0);
                        let cov4 = fit.covariance.fixed_view::<4, 4>(0, 0).into_owned();
                        dvar[(k, k)] = (jrow.transpose() * cov4 * jrow)[(0, 0)];
                    }
                    covariance = inv * dvar * inv.transpose();
                }
            }
        }
        let mut edge_ids: Vec<u32> = eids.iter().map(|&e| edges[e].id).collect();
        edge_ids.sort_unstable();
        vertices.push(VertexFeature {
            id: vertices.len() as u32 + 1,
            position,
            covariance,
            surface_ids: tri.to_vec(),
            edge_ids,
        });
    }
    (surfaces, edges, vertices)
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use crate::grow::{contact_is_jump, contacts};
    use crate::synthetic::{Camera, Primitive, Scene, render};
    use crate::{frame, grow, local};
    use rand::rngs::StdRng;
    use rand::{Rng, SeedableRng};

    /// The feature map as built before the fast paths (per-pixel vertex search over the whole
    /// image, column-by-column contact scans): the reference the fast [`build`] must equal.
    fn build_reference(
        frame: &RangeFrame,
        cloud: &Cloud,
        params: &SegmentationParams,
        grouping: &Grouping,
    ) -> (Vec<SurfaceFeature>, Vec<EdgeFeature>, Vec<VertexFeature>) {
        let (w, h) = (frame.width, frame.height);
        let labels = &grouping.labels;
        // Per-row and per-column factors of `pixel_area_m2` (no trigonometry per pixel).
        let row_factor: Vec<f64> = (0..h)
            .map(|i| frame.pixel_pitch_rad(i, 0).1 * frame.row_elevation_rad[i].cos())
            .collect();
        let col_pitch: Vec<f64> = (0..w).map(|j| frame.pixel_pitch_rad(0, j).0).collect();
        // Areas (as `pixel_area_m2`), area-weighted centroids and reflectances of all surfaces in
        // one raster pass over the labels (sequential memory, not a gather through each region's
        // pixel list).
        let mut sums =
            vec![(0.0f64, Vector3::<f64>::zeros(), 0.0f64, 0usize); grouping.regions.len()];
        for (i, &rf_i) in row_factor.iter().enumerate() {
            for (j, &cp_j) in col_pitch.iter().enumerate() {
                let q = i * w + j;
                let l = labels[q];
                if l == 0 {
                    continue;
                }
                let Some(r) = grouping.regions.get(l as usize - 1) else {
                    continue;
                };
                let model = &r.fit.model;
                let x = model.project(&cloud.point(q));
                let range = frame.range_m[q] as f64;
                let cos_inc = model.normal_at(&x).dot(&cloud.ray(q)).abs().max(0.05);
                let a = range * range * cp_j * rf_i / cos_inc;
                let s = &mut sums[l as usize - 1];
                s.0 += a;
                s.1 += x * a;
                let rf = frame.reflectance[q];
                if rf.is_finite() {
                    s.2 += rf as f64;
                    s.3 += 1;
                }
            }
        }
        let mut surfaces: Vec<SurfaceFeature> = grouping
            .regions
            .iter()
            .enumerate()
            .map(|(k, r)| {
                let id = k as u32 + 1;
                let model = r.fit.model;
                let (area, cw, refl, nrefl) = sums[k];
                let centroid = model.project(&(cw / area.max(1e-300)));
                let normal = model.normal_at(&centroid);
                let ring = trace_boundary(labels, w, h, r.first as usize, id);
                let simple = simplify_closed(&ring, params.polygon_tolerance_px);
                let boundary = simple
                    .iter()
                    .map(|&(i, j)| model.project(&cloud.point(i as usize * w + j as usize)))
                    .collect();
                SurfaceFeature {
                    id,
                    fit: r.fit.clone(),
                    normal,
                    centroid,
                    area_m2: area,
                    boundary,
                    boundary_px: simple.iter().map(|&(i, j)| (i as u32, j as u32)).collect(),
                    pixel_count: r.pixels.len() as u32,
                    mean_reflectance: if nrefl > 0 {
                        (refl / nrefl as f64) as f32
                    } else {
                        f32::NAN
                    },
                    adjacent_surface_ids: Vec::new(),
                }
            })
            .collect();

        // Edges.
        let cts = contacts(
            labels,
            &cloud.valid,
            w,
            h,
            params.adjacency_max_gap_px as usize,
        );
        let mut edges: Vec<EdgeFeature> = Vec::new();
        let mut edge_of: BTreeMap<(u32, u32), usize> = BTreeMap::new();
        for (&(la, lb), list) in &cts {
            if (list.len() as u32) < params.min_edge_pixels {
                continue;
            }
            let (sa, sb) = (&surfaces[la as usize - 1], &surfaces[lb as usize - 1]);
            let (ma, mb): (SurfaceModel, SurfaceModel) = (sa.fit.model, sb.fit.model);
            let jumps = list
                .iter()
                .filter(|c| contact_is_jump(frame, params, c))
                .count();
            let is_step = 2 * jumps > list.len();
            let mid = |c: &Contact| {
                let pa = ma.project(&cloud.point(c.a as usize));
                let pb = mb.project(&cloud.point(c.b as usize));
                (pa, pb)
            };
            let (na, nb) = {
                let (mut na, mut nb) = (Vector3::zeros(), Vector3::zeros());
                for c in list {
                    let (pa, pb) = mid(c);
                    na += ma.normal_at(&pa);
                    nb += mb.normal_at(&pb);
                }
                (na.normalize(), nb.normalize())
            };
            let dihedral = na.dot(&nb).clamp(-1.0, 1.0).acos();
            let (kind, occluding, support): (EdgeKind, u32, Vec<Vector3<f64>>) = if is_step {
                let a_front = list
                    .iter()
                    .filter(|c| frame.range_m[c.a as usize] < frame.range_m[c.b as usize])
                    .count();
                let a_is_front = 2 * a_front >= list.len();
                let front = if a_is_front { la } else { lb };
                let pts = list
                    .iter()
                    .map(|c| if a_is_front { mid(c).0 } else { mid(c).1 })
                    .collect();
                (EdgeKind::OccludingStep, front, pts)
            } else {
                let s = ma.distance(&sb.centroid) + mb.distance(&sa.centroid);
                let kind = if s < 0.0 {
                    EdgeKind::ConvexRoof
                } else {
                    EdgeKind::ConcaveRoof
                };
                let pts = list.iter().map(|c| {
                    let (pa, pb) = mid(c);
                    (pa + pb) * 0.5
                });
                (kind, 0, pts.collect())
            };
            let (origin, dir) = match (ma, mb, is_step) {
                (
                    SurfaceModel::Plane {
                        normal: n1,
                        offset_m: d1,
                    },
                    SurfaceModel::Plane {
                        normal: n2,
                        offset_m: d2,
                    },
                    false,
                ) if n1.cross(&n2).norm() > 0.05 => {
                    let u = n1.cross(&n2);
                    let p0 = (n2.cross(&u) * d1 + u.cross(&n1) * d2) / u.norm_squared();
                    (p0, u.normalize())
                }
                _ => pca_line(&support),
            };
            let (mut tmin, mut tmax) = (f64::INFINITY, f64::NEG_INFINITY);
            for p in &support {
                let t = (p - origin).dot(&dir);
                tmin = tmin.min(t);
                tmax = tmax.max(t);
            }
            let id = edges.len() as u32 + 1;
            edge_of.insert((la, lb), edges.len());
            edges.push(EdgeFeature {
                id,
                kind,
                surface_a: la,
                surface_b: lb,
                occluding_surface: occluding,
                start: origin + dir * tmin,
                end: origin + dir * tmax,
                direction: dir,
                dihedral_angle_rad: dihedral,
                pixel_count: list.len() as u32,
            });
        }
        for e in &edges {
            surfaces[e.surface_a as usize - 1]
                .adjacent_surface_ids
                .push(e.surface_b);
            surfaces[e.surface_b as usize - 1]
                .adjacent_surface_ids
                .push(e.surface_a);
        }
        for s in &mut surfaces {
            s.adjacent_surface_ids.sort_unstable();
            s.adjacent_surface_ids.dedup();
        }

        // Vertices: image windows where three surfaces meet, all three pairs joined by roof edges.
        let rad = params.vertex_window_px as i64;
        let mut junctions: BTreeMap<[u32; 3], Vec<usize>> = BTreeMap::new();
        let mut v: Vec<u32> = Vec::new();
        for i in 0..h {
            for j in 0..w {
                let p = i * w + j;
                let l = labels[p];
                if l == 0 {
                    continue;
                }
                let boundary = [(0i64, 1i64), (1, 0), (0, -1), (-1, 0)]
                    .iter()
                    .any(|&(di, dj)| {
                        let (r, c) = (i as i64 + di, j as i64 + dj);
                        r >= 0
                            && c >= 0
                            && (r as usize) < h
                            && (c as usize) < w
                            && labels[r as usize * w + c as usize] != l
                    });
                if !boundary {
                    continue;
                }
                // Distinct labels of the window, ascending (a window holds only a few).
                v.clear();
                for di in -rad..=rad {
                    for dj in -rad..=rad {
                        let (r, c) = (i as i64 + di, j as i64 + dj);
                        if r >= 0 && c >= 0 && (r as usize) < h && (c as usize) < w {
                            let q = labels[r as usize * w + c as usize];
                            if q != 0 && !v.contains(&q) {
                                v.push(q);
                            }
                        }
                    }
                }
                if v.len() < 3 {
                    continue;
                }
                v.sort_unstable();
                for a in 0..v.len() {
                    for b in a + 1..v.len() {
                        for c in b + 1..v.len() {
                            junctions.entry([v[a], v[b], v[c]]).or_default().push(p);
                        }
                    }
                }
            }
        }
        let mut vertices = Vec::new();
        for (tri, pix) in junctions {
            let pairs = [(tri[0], tri[1]), (tri[0], tri[2]), (tri[1], tri[2])];
            let eids: Option<Vec<usize>> = pairs.iter().map(|k| edge_of.get(k).copied()).collect();
            let Some(eids) = eids else { continue };
            if eids
                .iter()
                .any(|&e| edges[e].kind == EdgeKind::OccludingStep)
            {
                continue;
            }
            let pts: Vec<Vector3<f64>> = pix.iter().map(|&p| cloud.point(p)).collect();
            let mean = pts.iter().sum::<Vector3<f64>>() / pts.len() as f64;
            let mut scatter = Matrix3::zeros();
            for p in &pts {
                let d = p - mean;
                scatter += d * d.transpose();
            }
            scatter /= pts.len() as f64;
            let models: Vec<&SurfaceFeature> =
                tri.iter().map(|&s| &surfaces[s as usize - 1]).collect();
            let planes: Option<Vec<(Vector3<f64>, f64, &SurfaceFit)>> = models
                .iter()
                .map(|s| match s.fit.model {
                    SurfaceModel::Plane { normal, offset_m } => Some((normal, offset_m, &s.fit)),
                    _ => None,
                })
                .collect();
            let mut position = mean;
            let mut covariance = scatter;
            if let Some(pl) = planes {
                let nmat = Matrix3::from_rows(&[
                    pl[0].0.transpose(),
                    pl[1].0.transpose(),
                    pl[2].0.transpose(),
                ]);
                if nmat.determinant().abs() > 0.05
                    && let Some(inv) = nmat.try_inverse()
                {
                    let x = inv * Vector3::new(pl[0].1, pl[1].1, pl[2].1);
                    // Accept the intersection if it lies near the junction seen in the image.
                    let r = x.norm();
                    let (paz, pel) = frame.pixel_pitch_rad(h / 2, w / 2);
                    let tol =
                        3.0 * (rad as f64 + 1.0) * r * paz.max(pel) + 3.0 * scatter.trace().sqrt();
                    if (x - mean).norm() <= tol {
                        position = x;
                        // delta(n_k . x - d_k) = x . dn_k - dd_k, propagated through N^-1.
                        let mut dvar = Matrix3::zeros();
                        for (k, (_, _, fit)) in pl.iter().enumerate() {
                            let jrow = nalgebra::Vector4::new(x.x, x.y, x.z, -1.0);
                            let cov4 = fit.covariance.fixed_view::<4, 4>(0, 0).into_owned();
                            dvar[(k, k)] = (jrow.transpose() * cov4 * jrow)[(0, 0)];
                        }
                        covariance = inv * dvar * inv.transpose();
                    }
                }
            }
            let mut edge_ids: Vec<u32> = eids.iter().map(|&e| edges[e].id).collect();
            edge_ids.sort_unstable();
            vertices.push(VertexFeature {
                id: vertices.len() as u32 + 1,
                position,
                covariance,
                surface_ids: tri.to_vec(),
                edge_ids,
            });
        }
        (surfaces, edges, vertices)
    }

    /// Junction pixels by the exhaustive search (every boundary pixel of the image).
    fn junction_pixels_reference(
        labels: &[u32],
        w: usize,
        h: usize,
        rad: usize,
    ) -> BTreeMap<[u32; 3], Vec<usize>> {
        let rad = rad as i64;
        let mut junctions: BTreeMap<[u32; 3], Vec<usize>> = BTreeMap::new();
        for i in 0..h {
            for j in 0..w {
                let p = i * w + j;
                let l = labels[p];
                if l == 0 {
                    continue;
                }
                let boundary = [(0i64, 1i64), (1, 0), (0, -1), (-1, 0)]
                    .iter()
                    .any(|&(di, dj)| {
                        let (r, c) = (i as i64 + di, j as i64 + dj);
                        r >= 0
                            && c >= 0
                            && (r as usize) < h
                            && (c as usize) < w
                            && labels[r as usize * w + c as usize] != l
                    });
                if !boundary {
                    continue;
                }
                let mut v: Vec<u32> = Vec::new();
                for di in -rad..=rad {
                    for dj in -rad..=rad {
                        let (r, c) = (i as i64 + di, j as i64 + dj);
                        if r >= 0 && c >= 0 && (r as usize) < h && (c as usize) < w {
                            let q = labels[r as usize * w + c as usize];
                            if q != 0 && !v.contains(&q) {
                                v.push(q);
                            }
                        }
                    }
                }
                v.sort_unstable();
                for a in 0..v.len() {
                    for b in a + 1..v.len() {
                        for c in b + 1..v.len() {
                            junctions.entry([v[a], v[b], v[c]]).or_default().push(p);
                        }
                    }
                }
            }
        }
        junctions
    }

    /// A random label image: Voronoi cells of `cells` random seeds (labels 1..=cells), with
    /// unlabelled specks and invalid pixels sprinkled in, so that windows of 1 to 6 labels,
    /// gaps and breaks in the scans all occur.
    fn random_labels(rng: &mut StdRng, w: usize, h: usize, cells: usize) -> (Vec<u32>, Vec<bool>) {
        let seeds: Vec<(f64, f64)> = (0..cells)
            .map(|_| {
                (
                    rng.random::<f64>() * h as f64,
                    rng.random::<f64>() * w as f64,
                )
            })
            .collect();
        let mut labels = vec![0u32; w * h];
        let mut valid = vec![true; w * h];
        for i in 0..h {
            for j in 0..w {
                let p = i * w + j;
                let (mut best, mut bd) = (0, f64::INFINITY);
                for (k, &(si, sj)) in seeds.iter().enumerate() {
                    let d = (si - i as f64).powi(2) + (sj - j as f64).powi(2);
                    if d < bd {
                        bd = d;
                        best = k as u32 + 1;
                    }
                }
                let u: f64 = rng.random();
                if u < 0.05 {
                    valid[p] = false;
                } else if u < 0.15 {
                    labels[p] = 0;
                } else {
                    labels[p] = best;
                }
            }
        }
        (labels, valid)
    }

    /// Contacts of one pair as (a, b, gap, horizontal).
    type PairContacts = ((u32, u32), Vec<(u32, u32, u32, bool)>);

    fn contacts_as_tuples(m: &BTreeMap<(u32, u32), Vec<Contact>>) -> Vec<PairContacts> {
        m.iter()
            .map(|(k, v)| {
                (
                    *k,
                    v.iter().map(|c| (c.a, c.b, c.gap, c.horizontal)).collect(),
                )
            })
            .collect()
    }

    /// The row-sweep contacts equal the row-then-column scans of `grow::contacts`, list order
    /// included (the edge sums depend on it), on random label images of odd sizes, every gap.
    #[test]
    fn edge_contacts_equal_the_row_and_column_scans() {
        let mut rng = StdRng::seed_from_u64(11);
        for (w, h, cells) in [
            (37usize, 23usize, 9usize),
            (64, 64, 40),
            (1, 17, 2),
            (19, 1, 3),
            (130, 90, 5),
            (33, 40, 1),
        ] {
            let (labels, valid) = random_labels(&mut rng, w, h, cells);
            // The same cells without noise except in one quadrant, with a band without
            // return and a band unlabelled (the sweep's eight-pixel fast paths: runs inside
            // one surface and runs without return, next to every kind of pixel).
            let (mut clean, mut clean_valid) = (labels.clone(), valid.clone());
            for i in 0..h {
                for j in 0..w {
                    let p = i * w + j;
                    let quiet = i < h / 2 || j < w / 2;
                    if quiet {
                        // A hole takes its left (else upper) neighbour's label.
                        clean_valid[p] = true;
                        if clean[p] == 0 {
                            clean[p] = if j > 0 {
                                clean[p - 1]
                            } else if i > 0 {
                                clean[p - w]
                            } else {
                                1
                            };
                        }
                    }
                    if (h / 4..h / 4 + 3).contains(&i)
                        || (w / 3..w / 3 + 11).contains(&j) && i % 5 == 0
                    {
                        clean_valid[p] = false;
                    }
                    if (w / 5..w / 5 + 9).contains(&j) && i % 3 == 1 {
                        clean[p] = 0;
                    }
                }
            }
            for (labels, valid) in [(&labels, &valid), (&clean, &clean_valid)] {
                for gap in [0usize, 1, 3, 16] {
                    let fast = edge_contacts(labels, valid, w, h, gap);
                    let brute = contacts(labels, valid, w, h, gap);
                    assert!(!brute.is_empty() || cells < 2 || w * h < 40);
                    assert_eq!(
                        contacts_as_tuples(&fast),
                        contacts_as_tuples(&brute),
                        "{w}x{h} gap {gap}"
                    );
                }
            }
        }
    }

    /// The block-filtered vertex search finds exactly the junction pixels (same triples, same
    /// pixels in the same order) as the search over every boundary pixel, for every window
    /// size the parameters allow.
    #[test]
    fn junction_search_near_junctions_equals_the_exhaustive_search() {
        let mut rng = StdRng::seed_from_u64(5);
        for (w, h, cells) in [(61usize, 47usize, 30usize), (128, 96, 12), (5, 70, 6)] {
            let (labels, _) = random_labels(&mut rng, w, h, cells);
            for rad in [1usize, 2, 3, 5, 16] {
                let block = rad.max(4);
                let nbw = w.div_ceil(block);
                let mut blocks = vec![BlockLabels::default(); nbw * h.div_ceil(block)];
                for i in 0..h {
                    for j in 0..w {
                        let l = labels[i * w + j];
                        if l != 0 {
                            blocks[(i / block) * nbw + j / block].add(l);
                        }
                    }
                }
                let fast = junction_pixels(&labels, w, h, rad, block, &blocks);
                let brute = junction_pixels_reference(&labels, w, h, rad);
                assert!(
                    !brute.is_empty(),
                    "{w}x{h} rad {rad}: the test needs junctions"
                );
                assert_eq!(fast, brute, "{w}x{h} rad {rad}");
            }
        }
    }

    fn feature_map_debug(
        f: &(Vec<SurfaceFeature>, Vec<EdgeFeature>, Vec<VertexFeature>),
    ) -> (String, String, String) {
        (
            format!("{:?}", f.0),
            format!("{:?}", f.1),
            format!("{:?}", f.2),
        )
    }

    /// The fast feature map equals the reference bit for bit (Debug prints every float in
    /// shortest round-trip form) on synthetic scenes of planes, a cylinder and a sphere and on
    /// a scanner_driver frame of the docking approach.
    #[test]
    fn build_equals_the_reference_build() {
        let params = SegmentationParams::default();
        let mut scenes = vec![Scene::box_on_wall()];
        let mut strut = Scene::box_on_wall();
        strut.primitives.push(Primitive::Cylinder {
            base: Vector3::new(-1.5, -1.0, 3.5),
            axis: Vector3::new(0.3, 1.0, 0.1).normalize(),
            radius_m: 0.12,
            length_m: 2.5,
            id: 30,
        });
        strut.primitives.push(Primitive::Sphere {
            center: Vector3::new(0.9, 0.6, 3.2),
            radius_m: 0.35,
            id: 31,
        });
        scenes.push(strut);
        let mut frames: Vec<RangeFrame> = scenes
            .iter()
            .map(|s| render(s, &Camera::default(), &mut StdRng::seed_from_u64(3)).frame)
            .collect();
        frames.push(scanner_frame());
        let mut vertices = 0;
        for f in &frames {
            let cloud = frame::back_project(f);
            let lf = local::local_fits(f, &cloud, &params);
            let ctx = grow::Ctx {
                frame: f,
                cloud: &cloud,
                local: &lf,
                params: &params,
            };
            let g = grow::group(&ctx, &mut grow::Scratch::default());
            let fast = build(f, &cloud, &params, &g);
            let reference = build_reference(f, &cloud, &params, &g);
            assert!(fast.0.len() >= 3 && !fast.1.is_empty());
            vertices += fast.2.len();
            assert_eq!(feature_map_debug(&fast), feature_map_debug(&reference));
        }
        assert!(vertices > 0, "the scenes must exercise the vertex search");
    }

    /// A scanner_driver frame of `docking_approach` at t = 300 s, 256 x 256.
    fn scanner_frame() -> RangeFrame {
        crate::eval_scanner::docking_approach_frame(256, 256).unwrap()
    }
}
