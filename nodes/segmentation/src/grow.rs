//! Grouping (VISTA phase 2, first half): flat pixels that are adjacent and co-planar (or lie on
//! one smooth surface) grow into regions; each region gets the lowest-order model that explains
//! it within noise (plane, cylinder, sphere: variable order after Besl and Jain); a smooth
//! region that no single model explains is split by plane-seeded growing; adjacent regions split
//! by noise are merged when their union is still explained by one model; regions below the
//! size threshold are noise; finally surfaces reclaim the boundary pixels that fit them.

use crate::fit::{fit_cylinder, fit_plane, fit_sphere, FitData, SurfaceFit, SurfaceModel};
use crate::frame::{Cloud, RangeFrame};
use crate::local::{jump_threshold, LocalFits, STATE_FLAT};
use crate::SegmentationParams;
use nalgebra::{Matrix3, Vector3};
use std::collections::BTreeMap;

/// A surface region: its pixels and its fit.
#[derive(Clone, Debug)]
pub struct Region {
    /// Pixel indices (row-major), ascending.
    pub pixels: Vec<u32>,
    /// Pixels the fit was computed from (the flat core), ascending.
    pub core: Vec<u32>,
    /// Model fit of the core.
    pub fit: SurfaceFit,
}

/// Result of grouping.
#[derive(Clone, Debug)]
pub struct Grouping {
    /// Region of every pixel: 0 none, k for `regions[k - 1]`.
    pub labels: Vec<u32>,
    /// The surfaces.
    pub regions: Vec<Region>,
    /// Regions below `min_surface_pixels`, reported as noise.
    pub noise_regions: u32,
    /// Pixels of those noise regions not reclaimed by a surface.
    pub noise_pixels: u32,
}

/// One contact between two labelled pixels along a row or column, across at most
/// `adjacency_max_gap_px` unlabelled valid pixels.
#[derive(Clone, Copy, Debug)]
pub struct Contact {
    /// Pixel of the first surface.
    pub a: u32,
    /// Pixel of the second surface.
    pub b: u32,
    /// Unlabelled pixels between them.
    pub gap: u32,
    /// True when the contact runs along a row (horizontal neighbours).
    pub horizontal: bool,
}

/// Contacts between differently labelled pixels, keyed by (smaller label, larger label); the
/// contact's `a` pixel belongs to the smaller label.
pub fn contacts(labels: &[u32], valid: &[bool], w: usize, h: usize, max_gap: usize) -> BTreeMap<(u32, u32), Vec<Contact>> {
    let mut out: BTreeMap<(u32, u32), Vec<Contact>> = BTreeMap::new();
    let mut scan = |idx: &mut dyn Iterator<Item = usize>, horizontal: bool| {
        let mut last: Option<usize> = None;
        let mut gap = 0usize;
        for p in idx {
            if !valid[p] {
                last = None;
                continue;
            }
            let l = labels[p];
            if l == 0 {
                gap += 1;
                if gap > max_gap {
                    last = None;
                }
                continue;
            }
            if let Some(q) = last {
                let lq = labels[q];
                if lq != l {
                    let (key, a, b) = if lq < l { ((lq, l), q, p) } else { ((l, lq), p, q) };
                    out.entry(key).or_default().push(Contact { a: a as u32, b: b as u32, gap: gap as u32, horizontal });
                }
            }
            last = Some(p);
            gap = 0;
        }
    };
    for i in 0..h {
        scan(&mut (i * w..(i + 1) * w), true);
    }
    for j in 0..w {
        scan(&mut (0..h).map(|i| i * w + j), false);
    }
    out
}

/// True when the ranges across a contact jump (an occluding step).
pub fn contact_is_jump(frame: &RangeFrame, params: &SegmentationParams, c: &Contact) -> bool {
    let (a, b) = (c.a as usize, c.b as usize);
    let (ra, rb) = (frame.range_m[a] as f64, frame.range_m[b] as f64);
    let (row, col) = (a / frame.width, a % frame.width);
    let (paz, pel) = frame.pixel_pitch_rad(row, col);
    let pitch = if c.horizontal { paz } else { pel };
    (ra - rb).abs() > jump_threshold(params, ra.min(rb), frame.sigma(a), frame.sigma(b), pitch, c.gap as f64 + 1.0)
}

pub(crate) struct Ctx<'a> {
    pub frame: &'a RangeFrame,
    pub cloud: &'a Cloud,
    pub local: &'a LocalFits,
    pub params: &'a SegmentationParams,
}

impl Ctx<'_> {
    fn fit_data(&self, pixels: &[u32]) -> (Vec<Vector3<f64>>, Vec<Vector3<f64>>, Vec<f64>) {
        let pts = pixels.iter().map(|&p| self.cloud.points[p as usize]).collect();
        let rays = pixels.iter().map(|&p| self.cloud.rays[p as usize]).collect();
        let sig = pixels.iter().map(|&p| self.frame.sigma(p as usize)).collect();
        (pts, rays, sig)
    }

    /// Lowest-order accepted model of the pixels, or `None`.
    pub fn fit_best(&self, pixels: &[u32]) -> Option<SurfaceFit> {
        let (pts, rays, sig) = self.fit_data(pixels);
        let data = FitData { points: &pts, rays: &rays, sigmas: &sig, floor_m: self.params.residual_floor_m };
        let f = self.params.model_accept_factor;
        let plane = fit_plane(&data)?;
        if plane.accepted(f) {
            return Some(plane);
        }
        let normals: Vec<Vector3<f64>> = pixels.iter().map(|&p| self.local.normals[p as usize]).collect();
        let mut best: Option<SurfaceFit> = None;
        if self.params.fit_cylinders
            && let Some(c) = fit_cylinder(&data, &normals, self.params.max_curved_radius_m, self.params.max_fit_iterations)
            && c.accepted(f)
        {
            best = Some(c);
        }
        if self.params.fit_spheres
            && let Some(s) = fit_sphere(&data, self.params.max_curved_radius_m, self.params.max_fit_iterations)
            && s.accepted(f)
            && best.as_ref().is_none_or(|b| s.rms_m < b.rms_m)
        {
            best = Some(s);
        }
        best
    }

    /// Plane fit regardless of acceptance.
    pub fn fit_plane_any(&self, pixels: &[u32]) -> Option<SurfaceFit> {
        let (pts, rays, sig) = self.fit_data(pixels);
        fit_plane(&FitData { points: &pts, rays: &rays, sigmas: &sig, floor_m: self.params.residual_floor_m })
    }

    #[inline]
    fn var_perp(&self, p: usize, n: &Vector3<f64>) -> f64 {
        let s = self.frame.sigma(p) * n.dot(&self.cloud.rays[p]);
        s * s + self.params.residual_floor_m * self.params.residual_floor_m
    }

    fn jump_between(&self, p: usize, q: usize) -> bool {
        let w = self.frame.width;
        let (a, b) = if p < q { (p, q) } else { (q, p) };
        if b == a + 1 && a / w == b / w { self.local.jump_right[a] } else if b == a + w { self.local.jump_down[a] } else { true }
    }

    fn neighbours(&self, p: usize) -> impl Iterator<Item = usize> + use<> {
        let (w, h) = (self.frame.width, self.frame.height);
        let (i, j) = (p / w, p % w);
        [
            (j > 0).then(|| p - 1),
            (j + 1 < w).then(|| p + 1),
            (i > 0).then(|| p - w),
            (i + 1 < h).then(|| p + w),
        ]
        .into_iter()
        .flatten()
    }

    /// Smooth pairwise connection between two adjacent flat pixels.
    fn smooth(&self, p: usize, q: usize, cos_tau: f64) -> bool {
        let (np, nq) = (self.local.normals[p], self.local.normals[q]);
        if np.dot(&nq) < cos_tau || self.jump_between(p, q) {
            return false;
        }
        let d = self.cloud.points[q] - self.cloud.points[p];
        let k = self.params.grow_distance_sigma_factor;
        let tol2 = k * k * (self.local.expected_m2[p] + self.local.expected_m2[q]);
        let dp = np.dot(&d);
        let dq = nq.dot(&d);
        dp * dp <= tol2 && dq * dq <= tol2
    }
}

/// Plane-seeded region growing inside `pixels` (a smooth component no single model fits).
fn split_planes(ctx: &Ctx, pixels: &[u32], member: &mut [u32], tag: u32) -> Vec<Vec<u32>> {
    let mut order: Vec<u32> = pixels.to_vec();
    order.sort_by(|&a, &b| {
        let ra = ctx.local.residual_m2[a as usize] / ctx.local.expected_m2[a as usize];
        let rb = ctx.local.residual_m2[b as usize] / ctx.local.expected_m2[b as usize];
        ra.total_cmp(&rb).then(a.cmp(&b))
    });
    let cos_tau = ctx.params.grow_normal_angle_rad.cos();
    let k = ctx.params.grow_distance_sigma_factor;
    let mut pieces = Vec::new();
    let mut stack = Vec::new();
    for &seed in &order {
        if member[seed as usize] != tag {
            continue;
        }
        let s = seed as usize;
        let mut n = ctx.local.normals[s];
        let mut d = n.dot(&ctx.cloud.points[s]);
        let mut piece = vec![seed];
        member[s] = 0;
        let (mut sw, mut sx, mut sxx) = (0.0, Vector3::zeros(), Matrix3::zeros());
        let mut next_refit = 16usize;
        let add = |p: usize, sw: &mut f64, sx: &mut Vector3<f64>, sxx: &mut Matrix3<f64>| {
            let x = ctx.cloud.points[p] - ctx.cloud.points[s];
            *sw += 1.0;
            *sx += x;
            *sxx += x * x.transpose();
        };
        add(s, &mut sw, &mut sx, &mut sxx);
        stack.clear();
        stack.push(s);
        while let Some(p) = stack.pop() {
            for q in ctx.neighbours(p) {
                if member[q] != tag || ctx.jump_between(p, q) {
                    continue;
                }
                let dist = n.dot(&ctx.cloud.points[q]) - d;
                if dist * dist > k * k * ctx.var_perp(q, &n) || ctx.local.normals[q].dot(&n) < cos_tau {
                    continue;
                }
                member[q] = 0;
                piece.push(q as u32);
                add(q, &mut sw, &mut sx, &mut sxx);
                stack.push(q);
                if piece.len() >= next_refit {
                    next_refit *= 2;
                    let m = sx / sw;
                    let cov = sxx / sw - m * m.transpose();
                    let eig = cov.symmetric_eigen();
                    let mut nn = eig.eigenvectors.column(eig.eigenvalues.imin()).into_owned();
                    let c = ctx.cloud.points[s] + m;
                    if nn.dot(&c) > 0.0 {
                        nn = -nn;
                    }
                    n = nn;
                    d = n.dot(&c);
                }
            }
        }
        piece.sort_unstable();
        pieces.push(piece);
    }
    pieces
}

struct UnionFind(Vec<usize>);
impl UnionFind {
    fn find(&mut self, mut x: usize) -> usize {
        while self.0[x] != x {
            self.0[x] = self.0[self.0[x]];
            x = self.0[x];
        }
        x
    }
}

/// Grouping of phase-1 states into surfaces.
pub(crate) fn group(ctx: &Ctx) -> Grouping {
    let (w, h) = (ctx.frame.width, ctx.frame.height);
    let n = w * h;
    let p = ctx.params;
    let min_px = p.min_surface_pixels as usize;
    let cos_tau = p.grow_normal_angle_rad.cos();

    // 1. Smooth components of flat pixels.
    let mut comp = vec![0u32; n];
    let mut comps: Vec<Vec<u32>> = Vec::new();
    let mut stack = Vec::new();
    for s in 0..n {
        if ctx.local.states[s] != STATE_FLAT || comp[s] != 0 {
            continue;
        }
        let tag = comps.len() as u32 + 1;
        comp[s] = tag;
        let mut pix = vec![s as u32];
        stack.clear();
        stack.push(s);
        while let Some(a) = stack.pop() {
            for b in ctx.neighbours(a) {
                if comp[b] == 0 && ctx.local.states[b] == STATE_FLAT && ctx.smooth(a, b, cos_tau) {
                    comp[b] = tag;
                    pix.push(b as u32);
                    stack.push(b);
                }
            }
        }
        pix.sort_unstable();
        comps.push(pix);
    }

    // 2. Model per component; split the ones no model explains.
    let mut noise_regions = 0u32;
    let mut noise_pix: Vec<u32> = Vec::new();
    let mut regions: Vec<Region> = Vec::new();
    for (ci, pix) in comps.iter().enumerate() {
        if pix.len() < min_px {
            noise_regions += 1;
            noise_pix.extend_from_slice(pix);
            continue;
        }
        if let Some(fit) = ctx.fit_best(pix) {
            regions.push(Region { pixels: pix.clone(), core: pix.clone(), fit });
            continue;
        }
        for piece in split_planes(ctx, pix, &mut comp, ci as u32 + 1) {
            if piece.len() < min_px {
                noise_regions += 1;
                noise_pix.extend_from_slice(&piece);
                continue;
            }
            let fit = ctx.fit_best(&piece).or_else(|| ctx.fit_plane_any(&piece));
            if let Some(fit) = fit {
                regions.push(Region { pixels: piece.clone(), core: piece, fit });
            } else {
                noise_regions += 1;
                noise_pix.extend_from_slice(&piece);
            }
        }
    }

    // 3. Merge adjacent regions whose union one model explains (surfaces split by noise, facets
    //    of one curved surface).
    let label_of = |regions: &[Region]| {
        let mut labels = vec![0u32; n];
        for (k, r) in regions.iter().enumerate() {
            for &q in &r.pixels {
                labels[q as usize] = k as u32 + 1;
            }
        }
        labels
    };
    let cos_merge = p.merge_normal_angle_rad.cos();
    // Before boundary pixels are reclaimed, cores are separated by the discontinuity band too.
    let core_gap = p.adjacency_max_gap_px as usize + 2 * p.window_radius_px as usize + 1;
    loop {
        let labels = label_of(&regions);
        let cts = contacts(&labels, &ctx.cloud.valid, w, h, core_gap);
        let mut pairs: Vec<((u32, u32), usize)> = cts
            .iter()
            .filter(|(_, v)| {
                let jumps = v.iter().filter(|c| contact_is_jump(ctx.frame, p, c)).count();
                2 * jumps < v.len()
            })
            .filter(|((a, b), v)| {
                // Normals of the two fits where they meet.
                let c = &v[v.len() / 2];
                let (ra, rb) = (&regions[*a as usize - 1], &regions[*b as usize - 1]);
                let na = ra.fit.model.normal_at(&ctx.cloud.points[c.a as usize]);
                let nb = rb.fit.model.normal_at(&ctx.cloud.points[c.b as usize]);
                na.dot(&nb) >= cos_merge
            })
            .map(|(k, v)| (*k, v.len()))
            .collect();
        pairs.sort_by(|x, y| y.1.cmp(&x.1).then(x.0.cmp(&y.0)));
        let mut uf = UnionFind((0..regions.len()).collect());
        let mut merged_any = false;
        let mut touched = vec![false; regions.len()];
        let mut new_fits: BTreeMap<usize, SurfaceFit> = BTreeMap::new();
        for ((a, b), _) in pairs {
            let (a, b) = (a as usize - 1, b as usize - 1);
            if touched[a] || touched[b] {
                continue;
            }
            let mut core: Vec<u32> = regions[a].core.iter().chain(&regions[b].core).copied().collect();
            core.sort_unstable();
            if let Some(fit) = ctx.fit_best(&core) {
                let (ra, rb) = (uf.find(a), uf.find(b));
                uf.0[rb] = ra;
                touched[a] = true;
                touched[b] = true;
                new_fits.insert(ra, fit);
                merged_any = true;
            }
        }
        if !merged_any {
            break;
        }
        let mut groups: BTreeMap<usize, Vec<usize>> = BTreeMap::new();
        for k in 0..regions.len() {
            let r = uf.find(k);
            groups.entry(r).or_default().push(k);
        }
        let old = std::mem::take(&mut regions);
        for (root, members) in groups {
            if members.len() == 1 {
                regions.push(old[root].clone());
                continue;
            }
            let mut pixels: Vec<u32> = members.iter().flat_map(|&m| old[m].pixels.iter().copied()).collect();
            let mut core: Vec<u32> = members.iter().flat_map(|&m| old[m].core.iter().copied()).collect();
            pixels.sort_unstable();
            core.sort_unstable();
            let fit = new_fits.remove(&root).unwrap_or_else(|| old[root].fit.clone());
            regions.push(Region { pixels, core, fit });
        }
        regions.sort_by_key(|r| r.pixels[0]);
    }

    // 3b. Planes split by an occluder: two regions both occluded (step contacts, the other
    //     surface in front) by the same surface, whose union is one accepted plane.
    loop {
        let labels = label_of(&regions);
        let cts = contacts(&labels, &ctx.cloud.valid, w, h, core_gap);
        let mut occluded_by: BTreeMap<u32, Vec<u32>> = BTreeMap::new();
        for (&(a, b), v) in &cts {
            let jumps = v.iter().filter(|c| contact_is_jump(ctx.frame, p, c)).count();
            if 2 * jumps <= v.len() || v.len() < p.min_edge_pixels as usize {
                continue;
            }
            let a_front = v.iter().filter(|c| ctx.frame.range_m[c.a as usize] < ctx.frame.range_m[c.b as usize]).count();
            let (front, back) = if 2 * a_front >= v.len() { (a, b) } else { (b, a) };
            occluded_by.entry(front).or_default().push(back);
        }
        let mut merged = None;
        'search: for backs in occluded_by.values() {
            for (x, &a) in backs.iter().enumerate() {
                for &b in &backs[x + 1..] {
                    let (ra, rb) = (&regions[a as usize - 1], &regions[b as usize - 1]);
                    let (SurfaceModel::Plane { normal: na, .. }, SurfaceModel::Plane { normal: nb, .. }) = (ra.fit.model, rb.fit.model)
                    else {
                        continue;
                    };
                    if na.dot(&nb) < cos_merge || cts.contains_key(&(a.min(b), a.max(b))) {
                        continue;
                    }
                    let mut core: Vec<u32> = ra.core.iter().chain(&rb.core).copied().collect();
                    core.sort_unstable();
                    if let Some(fit) = ctx.fit_best(&core)
                        && matches!(fit.model, SurfaceModel::Plane { .. })
                    {
                        merged = Some((a as usize - 1, b as usize - 1, core, fit));
                        break 'search;
                    }
                }
            }
        }
        let Some((a, b, core, fit)) = merged else { break };
        let mut pixels: Vec<u32> = regions[a].pixels.iter().chain(&regions[b].pixels).copied().collect();
        pixels.sort_unstable();
        regions[a] = Region { pixels, core, fit };
        regions.remove(b);
        regions.sort_by_key(|r| r.pixels[0]);
    }

    // 4. Reclaim boundary pixels (non-flat, or noise) that fit a neighbouring surface.
    let mut labels = label_of(&regions);
    let kb = p.boundary_sigma_factor;
    for _ in 0..p.boundary_growth_px {
        let mut claims: Vec<(usize, u32)> = Vec::new();
        for q in 0..n {
            if labels[q] != 0 || !ctx.cloud.valid[q] {
                continue;
            }
            let x = ctx.cloud.points[q];
            let mut best: Option<(f64, u32)> = None;
            for nb in ctx.neighbours(q) {
                let l = labels[nb];
                if l == 0 || ctx.jump_between(q, nb) {
                    continue;
                }
                let model: &SurfaceModel = &regions[l as usize - 1].fit.model;
                let dist = model.distance(&x);
                let score = dist * dist / ctx.var_perp(q, &model.normal_at(&x));
                if score <= kb * kb && best.is_none_or(|(s, _)| score < s) {
                    best = Some((score, l));
                }
            }
            if let Some((_, l)) = best {
                claims.push((q, l));
            }
        }
        if claims.is_empty() {
            break;
        }
        for (q, l) in claims {
            labels[q] = l;
            regions[l as usize - 1].pixels.push(q as u32);
        }
    }
    for r in &mut regions {
        r.pixels.sort_unstable();
    }
    let noise_pixels = noise_pix.iter().filter(|&&q| labels[q as usize] == 0).count() as u32;
    Grouping { labels, regions, noise_regions, noise_pixels }
}
