//! The local map (issue #19, item 2): a fixed-capacity voxel hash of recent points and a
//! normal per voxel, in the frame of the first scan after a reset (M), that each scan is registered
//! against ([`super::scan_to_map`]) before it is added to it.
//!
//! Why: a pair of VLP-16 sweeps samples the ground on sixteen rings that move with the
//! sensor, so frame-to-frame matching pairs each ring with itself one sweep earlier. The map
//! keeps the points of earlier sweeps, taken from other places, where they were first seen:
//! a scan then registers against a surface sampled from many positions, and the drift of
//! the map is the drift of its first sweeps, not one step per frame.
//!
//! * **Voxels.** Cubes of [`LocalMapConfig::voxel_m`], keyed by their integer coordinates,
//!   in an open-addressing table of [`LocalMapConfig::slots`] slots (a power of two; linear
//!   probing, at most [`MAX_PROBES`] from a key's home slot, removal by backward shift, so no
//!   tombstones). Each holds up to [`LocalMapConfig::points_per_voxel`] points; a point
//!   closer than `voxel / √points` to one already there is not added (the points of a voxel
//!   spread over it, as KISS-ICP's map does). Its normal is the plane of its points
//!   ([`plane_normal`]) once they span one, the first scan's grid normal until then. A full
//!   table, or a key whose probe run is exhausted, drops the point: the map never grows.
//! * **Eviction.** After each insertion every slot is visited once: a voxel farther than
//!   [`LocalMapConfig::max_range_m`] from the sensor, or not seen for more than
//!   [`LocalMapConfig::max_age_frames`] frames, is removed.
//! * **Storage.** The caller's floats: per slot the key (three integers, exact in f32 below
//!   2²³), the frame stamp of its last sighting (modulo 2²⁴), the point count, the normal,
//!   then the points. NaN key: an empty slot. [`LocalMapConfig::storage_len`] floats in all.
//!
//! The cost of a frame is bounded by the configuration alone: the insertion does one probe
//! run per inserted cell, the eviction one pass over the slots, and a nearest-neighbour query
//! ([`LocalMap::nearest`]) reads at most eight voxels.

use libm::{floorf, sqrtf};

/// Floats of a slot's header: the key (3), the stamp, the count, the voxel's normal (3).
pub const HEADER_FLOATS: usize = 8;
/// Floats per point: x, y, z.
pub const POINT_FLOATS: usize = 3;
/// A voxel's points give its normal once they are this many and spread over a plane:
/// the smallest eigenvalue of their covariance under [`FLATNESS`] of the middle one, and
/// the middle one over [`SPREAD`] of the largest (not a line).
pub const PCA_MIN_POINTS: usize = 3;
/// See [`PCA_MIN_POINTS`].
pub const FLATNESS: f32 = 0.1;
/// See [`PCA_MIN_POINTS`].
pub const SPREAD: f32 = 0.01;
/// The longest probe run: a key is found within this many slots of its home or not at all.
pub const MAX_PROBES: usize = 32;
/// The most slots a map may have (2²⁰: 235 MB at 16 points a voxel).
pub const MAX_SLOTS: u32 = 1 << 20;
/// The most points a voxel may hold.
pub const MAX_POINTS_PER_VOXEL: u8 = 16;
/// Stamps are frame counts modulo this (exact in f32).
const STAMP_MODULUS: u32 = 1 << 24;
/// Voxel coordinates beyond this magnitude are refused (exact in f32).
const MAX_KEY: f32 = 8_388_608.0;

/// The local map's configuration, fixed at init.
#[derive(Copy, Clone, Debug, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct LocalMapConfig {
    /// Voxel side, metres.
    pub voxel_m: f32,
    /// Table slots: a power of two, 64 to [`MAX_SLOTS`]. The table is full at 7/8 of them.
    pub slots: u32,
    /// Points a voxel holds, 1 to [`MAX_POINTS_PER_VOXEL`].
    pub points_per_voxel: u8,
    /// Voxels farther than this from the sensor are evicted, metres.
    pub max_range_m: f32,
    /// Voxels not seen for more than this many frames are evicted (1 to 2²³).
    pub max_age_frames: u32,
    /// Gauss–Newton iterations of the registration against the map (1–16).
    pub iterations: u8,
    /// Every `insert_stride`-th cell of a scan's grid is added to the map (1–64).
    pub insert_stride: u16,
}

impl LocalMapConfig {
    /// Floats per slot.
    pub fn slot_floats(&self) -> usize {
        HEADER_FLOATS + POINT_FLOATS * usize::from(self.points_per_voxel)
    }

    /// Floats of storage.
    pub fn storage_len(&self) -> usize {
        self.slots as usize * self.slot_floats()
    }

    /// Bytes of storage (the memory bound the header states).
    pub fn storage_bytes(&self) -> usize {
        self.storage_len() * core::mem::size_of::<f32>()
    }

    /// Whether the parameters are in range.
    pub fn is_valid(&self) -> bool {
        self.voxel_m.is_finite()
            && self.voxel_m > 0.0
            && self.slots.is_power_of_two()
            && (64..=MAX_SLOTS).contains(&self.slots)
            && (1..=MAX_POINTS_PER_VOXEL).contains(&self.points_per_voxel)
            && self.max_range_m.is_finite()
            && self.max_range_m > 0.0
            && (1..STAMP_MODULUS / 2).contains(&self.max_age_frames)
            && (1..=super::MAX_ITERATIONS).contains(&self.iterations)
            && (1..=super::MAX_STRIDE).contains(&self.insert_stride)
    }

    /// The fewest squared distance between two points of a voxel: `(voxel / √points)²`.
    fn min_spacing2(&self) -> f32 {
        self.voxel_m * self.voxel_m / f32::from(self.points_per_voxel)
    }
}

/// A voxel key: integer coordinates held as exact f32.
type Key = [f32; 3];

/// The voxel holding `p` (`None` for a non-finite point or one beyond the key range).
fn key_of(p: [f32; 3], inv_voxel: f32) -> Option<Key> {
    let k = p.map(|v| floorf(v * inv_voxel));
    k.iter().all(|v| v.abs() < MAX_KEY).then_some(k)
}

/// The home slot of `k` (a multiplicative mix of the three integers).
fn home(k: &Key, mask: usize) -> usize {
    let [x, y, z] = k.map(|v| v as i32 as u32 as u64);
    let h = x.wrapping_mul(0x9E37_79B9_7F4A_7C15)
        ^ y.wrapping_mul(0xC2B2_AE3D_27D4_EB4F)
        ^ z.wrapping_mul(0x1656_67B1_9E37_79F9);
    ((h ^ (h >> 29)) as usize) & mask
}

/// The map's state beside its storage: the configuration, the occupied slots, the frame
/// stamp and the sensor's pose in M of the last scan added.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct LocalMap {
    cfg: LocalMapConfig,
    occupied: usize,
    stamp: u32,
    /// The last added scan's frame in M: `p_M = R p + t`.
    pose: super::gauss_newton::Transform,
    has_scan: bool,
}

/// A point of the map and its normal, with its squared distance to the query.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct Neighbour {
    /// Squared distance to the query, m².
    pub distance2: f32,
    /// The map point (M).
    pub point: [f32; 3],
    /// Its unit normal (M).
    pub normal: [f32; 3],
}

impl LocalMap {
    /// An empty map of `cfg` (whose storage the caller clears with [`LocalMap::clear`]).
    pub fn new(cfg: LocalMapConfig) -> LocalMap {
        LocalMap {
            cfg,
            occupied: 0,
            stamp: 0,
            pose: (nalgebra::Matrix3::identity(), nalgebra::Vector3::zeros()),
            has_scan: false,
        }
    }

    /// The configuration.
    pub fn config(&self) -> &LocalMapConfig {
        &self.cfg
    }

    /// Whether a scan has been added since the last clear.
    pub fn has_scan(&self) -> bool {
        self.has_scan
    }

    /// Occupied voxels.
    pub fn voxels(&self) -> usize {
        self.occupied
    }

    /// The last added scan's pose in M.
    pub fn pose(&self) -> &super::gauss_newton::Transform {
        &self.pose
    }

    /// Empties the map (every slot of `data`): one pass over the storage.
    pub fn clear(&mut self, data: &mut [f32]) {
        data.fill(f32::NAN);
        self.occupied = 0;
        self.stamp = 0;
        self.pose = (nalgebra::Matrix3::identity(), nalgebra::Vector3::zeros());
        self.has_scan = false;
    }

    fn mask(&self) -> usize {
        self.cfg.slots as usize - 1
    }

    fn slot<'d>(&self, data: &'d [f32], s: usize) -> &'d [f32] {
        let n = self.cfg.slot_floats();
        data.get(s * n..(s + 1) * n).unwrap_or(&[])
    }

    fn slot_mut<'d>(&self, data: &'d mut [f32], s: usize) -> &'d mut [f32] {
        let n = self.cfg.slot_floats();
        data.get_mut(s * n..(s + 1) * n).unwrap_or(&mut [])
    }

    /// The key of slot `s` (`None`: empty).
    fn key_at(&self, data: &[f32], s: usize) -> Option<Key> {
        match self.slot(data, s) {
            [x, y, z, ..] if !x.is_nan() => Some([*x, *y, *z]),
            _ => None,
        }
    }

    /// The slot holding `k`, if any.
    fn find(&self, data: &[f32], k: &Key) -> Option<usize> {
        let mask = self.mask();
        let mut s = home(k, mask);
        for _ in 0..MAX_PROBES {
            match self.key_at(data, s) {
                None => return None,
                Some(found) if found == *k => return Some(s),
                Some(_) => s = (s + 1) & mask,
            }
        }
        None
    }

    /// The nearest map point to `q` (M) within `max_distance2`: among the eight voxels
    /// around `q` with `search` (a cube of one voxel centred on `q`, so that the nearest
    /// point within half a voxel is always found), or in `q`'s own voxel alone.
    pub fn nearest(
        &self,
        data: &[f32],
        q: [f32; 3],
        search: bool,
        max_distance2: f32,
    ) -> Option<Neighbour> {
        let inv = 1.0 / self.cfg.voxel_m;
        let shift = if search { 0.5 } else { 0.0 };
        let base = key_of(q.map(|v| v - shift * self.cfg.voxel_m), inv)?;
        let corners = if search { 8 } else { 1 };
        let mut best: Option<Neighbour> = None;
        for corner in 0..corners {
            let k = [
                base[0] + (corner & 1) as f32,
                base[1] + ((corner >> 1) & 1) as f32,
                base[2] + ((corner >> 2) & 1) as f32,
            ];
            let Some(s) = self.find(data, &k) else {
                continue;
            };
            let slot = self.slot(data, s);
            let count = slot.get(4).map_or(0, |c| *c as usize);
            let normal = [5, 6, 7].map(|i| slot.get(i).copied().unwrap_or(f32::NAN));
            let points = slot.get(HEADER_FLOATS..).unwrap_or(&[]);
            for p in points.chunks_exact(POINT_FLOATS).take(count) {
                let [x, y, z] = [0, 1, 2].map(|i| p.get(i).copied().unwrap_or(f32::NAN));
                let d2 =
                    (q[0] - x) * (q[0] - x) + (q[1] - y) * (q[1] - y) + (q[2] - z) * (q[2] - z);
                if d2 <= max_distance2 && best.is_none_or(|b| d2 < b.distance2) {
                    best = Some(Neighbour {
                        distance2: d2,
                        point: [x, y, z],
                        normal,
                    });
                }
            }
        }
        best
    }

    /// Adds point `p` with normal `n` (both M) seen at the current stamp. Returns whether it
    /// was stored (not: too close to a point of its voxel, the voxel full, the table full or
    /// the probe run exhausted); the voxel's stamp is renewed whenever it exists.
    fn insert(&mut self, data: &mut [f32], p: [f32; 3], n: [f32; 3]) -> bool {
        let Some(k) = key_of(p, 1.0 / self.cfg.voxel_m) else {
            return false;
        };
        let mask = self.mask();
        let capacity = usize::from(self.cfg.points_per_voxel);
        let full_table = self.occupied >= self.cfg.slots as usize / 8 * 7;
        let spacing2 = self.cfg.min_spacing2();
        let stamp = self.stamp as f32;
        let mut s = home(&k, mask);
        for _ in 0..MAX_PROBES {
            match self.key_at(data, s) {
                None => {
                    if full_table {
                        return false;
                    }
                    // The scan's own normal until the voxel's points give one.
                    let slot = self.slot_mut(data, s);
                    for (dst, v) in slot
                        .iter_mut()
                        .zip([k[0], k[1], k[2], stamp, 1.0].into_iter().chain(n).chain(p))
                    {
                        *dst = v;
                    }
                    self.occupied += 1;
                    return true;
                }
                Some(found) if found == k => {
                    let slot = self.slot_mut(data, s);
                    let (header, points) = slot.split_at_mut(HEADER_FLOATS.min(slot.len()));
                    if let Some(st) = header.get_mut(3) {
                        *st = stamp;
                    }
                    let count = header.get(4).map_or(capacity, |c| *c as usize);
                    if count >= capacity {
                        return false;
                    }
                    let crowded = points.chunks_exact(POINT_FLOATS).take(count).any(|m| {
                        let d2: f32 = p.iter().zip(m).map(|(a, b)| (a - b) * (a - b)).sum();
                        // NaN counts as crowded: nothing is added to a broken slot.
                        d2.is_nan() || d2 < spacing2
                    });
                    if crowded {
                        return false;
                    }
                    if let Some(dst) =
                        points.get_mut(count * POINT_FLOATS..(count + 1) * POINT_FLOATS)
                    {
                        for (d, v) in dst.iter_mut().zip(p) {
                            *d = v;
                        }
                    }
                    if let Some(c) = header.get_mut(4) {
                        *c = (count + 1) as f32;
                    }
                    if let Some(normal) = plane_normal(points, count + 1) {
                        if let Some(dst) = header.get_mut(5..8) {
                            dst.copy_from_slice(&normal);
                        }
                    }
                    return true;
                }
                Some(_) => s = (s + 1) & mask,
            }
        }
        false
    }

    /// Empties slot `hole` and shifts the later entries of its probe run back (linear
    /// probing's deletion without tombstones: an entry moves only towards its home).
    fn remove(&mut self, data: &mut [f32], mut hole: usize) {
        let mask = self.mask();
        let n = self.cfg.slot_floats();
        let mut j = hole;
        for _ in 0..self.cfg.slots {
            j = (j + 1) & mask;
            let Some(k) = self.key_at(data, j) else {
                break;
            };
            let h = home(&k, mask);
            // The entry at j may fill the hole when the hole lies on its probe run [h, j).
            if (hole.wrapping_sub(h) & mask) < (j.wrapping_sub(h) & mask) {
                data.copy_within(j * n..(j + 1) * n, hole * n);
                hole = j;
            }
        }
        if let Some(x) = self.slot_mut(data, hole).first_mut() {
            *x = f32::NAN;
        }
        self.occupied = self.occupied.saturating_sub(1);
    }

    /// Removes the voxels farther than the range from `centre` or older than the age limit:
    /// one pass over the slots (a slot refilled by a removal's shift is looked at again).
    fn evict(&mut self, data: &mut [f32], centre: [f32; 3]) {
        let slots = self.cfg.slots as usize;
        let (range, voxel) = (self.cfg.max_range_m, self.cfg.voxel_m);
        let max_age = self.cfg.max_age_frames;
        let mut s = 0;
        for _ in 0..2 * slots {
            if s >= slots {
                break;
            }
            let slot = self.slot(data, s);
            let stale = match slot {
                [x, y, z, stamp, ..] if !x.is_nan() => {
                    let c = [*x, *y, *z].map(|v| (v + 0.5) * voxel);
                    let d = [c[0] - centre[0], c[1] - centre[1], c[2] - centre[2]];
                    let dist2 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
                    let far = dist2.is_nan() || dist2 > range * range;
                    let age = self.stamp.wrapping_sub(*stamp as u32) % STAMP_MODULUS;
                    far || age > max_age
                }
                _ => false,
            };
            if stale {
                self.remove(data, s);
            } else {
                s += 1;
            }
        }
    }

    /// Adds every `insert_stride`-th cell of `grid` that has a normal, seen from `pose`
    /// (the scan's frame in M), renews the stamps, then evicts. The map's pose becomes
    /// `pose`. Returns the points stored.
    pub fn add_scan(
        &mut self,
        data: &mut [f32],
        grid: &super::grid::Planes<'_>,
        cells: usize,
        pose: &super::gauss_newton::Transform,
    ) -> usize {
        self.stamp = (self.stamp + 1) % STAMP_MODULUS;
        let (r, t) = pose;
        let mut stored = 0;
        for i in (0..cells).step_by(usize::from(self.cfg.insert_stride)) {
            let Some((p, n)) = grid.point_normal(i) else {
                continue;
            };
            let pm = r * nalgebra::Vector3::new(p[0], p[1], p[2]) + t;
            let nm = r * nalgebra::Vector3::new(n[0], n[1], n[2]);
            stored += usize::from(self.insert(data, pm.into(), nm.into()));
        }
        self.evict(data, (*t).into());
        self.pose = *pose;
        self.has_scan = true;
        stored
    }
}

/// The unit normal of the plane through the first `count` points of `points` (x, y, z
/// each): the eigenvector of the smallest eigenvalue of their covariance (closed form,
/// Smith's trigonometric eigenvalues, then the cross product of two rows of `C − λ I`).
/// `None` for fewer than [`PCA_MIN_POINTS`] points or points not spread over a plane.
pub fn plane_normal(points: &[f32], count: usize) -> Option<[f32; 3]> {
    if count < PCA_MIN_POINTS {
        return None;
    }
    let pts = points.get(..count * POINT_FLOATS)?;
    let c = covariance(pts, count);
    let [xx, xy, xz, yy, yz, zz] = c;
    let q = (xx + yy + zz) / 3.0;
    let off = xy * xy + xz * xz + yz * yz;
    let p2 = (xx - q) * (xx - q) + (yy - q) * (yy - q) + (zz - q) * (zz - q) + 2.0 * off;
    let p = sqrtf(p2 / 6.0);
    if p.is_nan() || p <= 0.0 {
        return None;
    }
    let b = [
        (xx - q) / p,
        xy / p,
        xz / p,
        (yy - q) / p,
        yz / p,
        (zz - q) / p,
    ];
    let det = b[0] * (b[3] * b[5] - b[4] * b[4]) - b[1] * (b[1] * b[5] - b[4] * b[2])
        + b[2] * (b[1] * b[4] - b[3] * b[2]);
    let phi = libm::acosf((det / 2.0).clamp(-1.0, 1.0)) / 3.0;
    let largest = q + 2.0 * p * libm::cosf(phi);
    let smallest = q + 2.0 * p * libm::cosf(phi + 2.0 * core::f32::consts::FRAC_PI_3);
    let middle = 3.0 * q - largest - smallest;
    if !(smallest <= FLATNESS * middle && middle >= SPREAD * largest) {
        return None;
    }
    // Rows of C − λ I; the normal is orthogonal to all three.
    let rows = [
        [xx - smallest, xy, xz],
        [xy, yy - smallest, yz],
        [xz, yz, zz - smallest],
    ];
    let cross = |a: [f32; 3], b: [f32; 3]| {
        [
            a[1] * b[2] - a[2] * b[1],
            a[2] * b[0] - a[0] * b[2],
            a[0] * b[1] - a[1] * b[0],
        ]
    };
    let candidates = [
        cross(rows[0], rows[1]),
        cross(rows[0], rows[2]),
        cross(rows[1], rows[2]),
    ];
    let norm2 = |v: &[f32; 3]| v[0] * v[0] + v[1] * v[1] + v[2] * v[2];
    let best = candidates.into_iter().fold(
        [0.0f32; 3],
        |a, v| if norm2(&v) > norm2(&a) { v } else { a },
    );
    let len = sqrtf(norm2(&best));
    (len > 0.0 && len.is_finite()).then(|| best.map(|v| v / len))
}

/// The covariance of the `count` points in `pts` (x, y, z each), its upper triangle: xx,
/// xy, xz, yy, yz, zz.
fn covariance(pts: &[f32], count: usize) -> [f32; 6] {
    let inv = 1.0 / count as f32;
    let mut mean = [0.0f32; 3];
    for p in pts.chunks_exact(POINT_FLOATS) {
        for (m, v) in mean.iter_mut().zip(p) {
            *m += v * inv;
        }
    }
    let mut c = [0.0f32; 6];
    for p in pts.chunks_exact(POINT_FLOATS) {
        let mut d = [f32::NAN; 3];
        for ((d, v), m) in d.iter_mut().zip(p).zip(mean) {
            *d = v - m;
        }
        let terms = [
            d[0] * d[0],
            d[0] * d[1],
            d[0] * d[2],
            d[1] * d[1],
            d[1] * d[2],
            d[2] * d[2],
        ];
        for (ci, t) in c.iter_mut().zip(terms) {
            *ci += t * inv;
        }
    }
    c
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cfg(slots: u32) -> LocalMapConfig {
        LocalMapConfig {
            voxel_m: 1.0,
            slots,
            points_per_voxel: 4,
            max_range_m: 100.0,
            max_age_frames: 10,
            iterations: 4,
            insert_stride: 1,
        }
    }

    fn map(slots: u32) -> (LocalMap, std::vec::Vec<f32>) {
        let c = cfg(slots);
        let mut data = std::vec![0.0; c.storage_len()];
        let mut m = LocalMap::new(c);
        m.clear(&mut data);
        (m, data)
    }

    const UP: [f32; 3] = [0.0, 0.0, 1.0];

    #[test]
    fn a_point_is_found_from_the_eight_voxels_around_the_query() {
        let (mut m, mut data) = map(64);
        assert!(m.insert(&mut data, [0.95, 0.95, 0.95], UP));
        // The query is in the next voxel on every axis; the search still finds it.
        let q = [1.05, 1.05, 1.05];
        let found = m.nearest(&data, q, true, 1.0).map(|n| n.point);
        assert_eq!(found, Some([0.95, 0.95, 0.95]));
        // Its own voxel alone does not hold it.
        assert_eq!(m.nearest(&data, q, false, 1.0), None);
        // Beyond the gate: none.
        assert_eq!(m.nearest(&data, q, true, 0.01), None);
    }

    #[test]
    fn a_voxel_keeps_spread_points_up_to_its_capacity() {
        let (mut m, mut data) = map(64);
        assert!(m.insert(&mut data, [0.1, 0.1, 0.1], UP));
        // Closer than 1/√4 = 0.5 m to the first: refused.
        assert!(!m.insert(&mut data, [0.2, 0.1, 0.1], UP));
        assert!(m.insert(&mut data, [0.7, 0.1, 0.1], UP));
        assert!(m.insert(&mut data, [0.1, 0.7, 0.1], UP));
        assert!(m.insert(&mut data, [0.7, 0.7, 0.7], UP));
        // Full at four.
        assert!(!m.insert(&mut data, [0.1, 0.1, 0.7], UP));
        assert_eq!(m.voxels(), 1);
    }

    #[test]
    fn removal_keeps_every_colliding_key_findable() {
        // Many keys in a small table: long probe runs that wrap around.
        let (mut m, mut data) = map(64);
        let keys: std::vec::Vec<[f32; 3]> = (0..48).map(|i| [i as f32 + 0.5, 0.5, 0.5]).collect();
        for k in &keys {
            m.insert(&mut data, *k, UP);
        }
        let stored: std::vec::Vec<_> = keys
            .iter()
            .filter(|k| m.nearest(&data, **k, false, 0.1).is_some())
            .copied()
            .collect();
        assert!(stored.len() >= 40, "{} of 48 stored", stored.len());
        assert!(m.voxels() == stored.len());
        // Evict by range from x = 0: the voxels centred beyond 24 m go.
        m.cfg.max_range_m = 24.0;
        m.evict(&mut data, [0.0, 0.5, 0.5]);
        for k in &stored {
            let kept = m.nearest(&data, *k, false, 0.1).is_some();
            let near = k[0] <= 24.0;
            assert_eq!(kept, near, "{k:?}");
        }
        assert_eq!(m.voxels(), stored.iter().filter(|k| k[0] <= 24.0).count());
    }

    #[test]
    fn a_voxel_not_seen_for_longer_than_the_age_is_evicted() {
        let (mut m, mut data) = map(64);
        m.insert(&mut data, [0.5, 0.5, 0.5], UP);
        m.insert(&mut data, [5.5, 0.5, 0.5], UP);
        for _ in 0..10 {
            m.stamp += 1;
            // Only the second is seen again.
            m.insert(&mut data, [5.6, 0.5, 0.5], UP);
            m.evict(&mut data, [0.0; 3]);
        }
        assert!(m.nearest(&data, [0.5, 0.5, 0.5], false, 0.1).is_some());
        m.stamp += 1;
        m.insert(&mut data, [5.6, 0.5, 0.5], UP);
        m.evict(&mut data, [0.0; 3]);
        assert!(m.nearest(&data, [0.5, 0.5, 0.5], false, 0.1).is_none());
        assert!(m.nearest(&data, [5.5, 0.5, 0.5], false, 0.1).is_some());
        assert_eq!(m.voxels(), 1);
    }

    #[test]
    fn the_normal_of_spread_points_is_their_plane_and_a_line_gives_none() {
        // Points on the plane x + 2y + 2z = 1 (normal (1, 2, 2)/3).
        let on_plane = |u: f32, v: f32| [1.0 - 2.0 * u - 2.0 * v, u, v];
        let pts: std::vec::Vec<f32> = [(0.0, 0.0), (0.3, 0.0), (0.0, 0.4), (0.2, 0.3), (0.1, 0.1)]
            .iter()
            .flat_map(|&(u, v)| on_plane(u, v))
            .collect();
        let n = plane_normal(&pts, 5).map(|n| n.map(|v| v.abs()));
        let want = [1.0 / 3.0, 2.0 / 3.0, 2.0 / 3.0];
        assert!(
            n.is_some_and(|n| n.iter().zip(want).all(|(a, b)| (a - b).abs() < 1e-4)),
            "{n:?}"
        );
        let line: std::vec::Vec<f32> = (0..4).flat_map(|i| [i as f32 * 0.1, 0.0, 0.0]).collect();
        assert_eq!(plane_normal(&line, 4), None);
        assert_eq!(plane_normal(&pts, 2), None);
    }

    #[test]
    fn a_voxel_takes_its_points_normal_once_they_span_a_plane() {
        let (mut m, mut data) = map(64);
        let scan_normal = [0.0, 0.6, 0.8];
        m.insert(&mut data, [0.1, 0.1, 0.5], scan_normal);
        let normal = |m: &LocalMap, data: &[f32]| {
            m.nearest(data, [0.1, 0.1, 0.5], false, 1.0)
                .map(|n| n.normal)
        };
        assert_eq!(normal(&m, &data), Some(scan_normal));
        m.insert(&mut data, [0.8, 0.1, 0.5], scan_normal);
        m.insert(&mut data, [0.1, 0.8, 0.5], scan_normal);
        // Three points of the plane z = 0.5: its normal replaces the scan's.
        assert!(normal(&m, &data).is_some_and(|n| (n[2].abs() - 1.0).abs() < 1e-5));
    }

    #[test]
    fn a_full_table_drops_points_and_stays_usable() {
        let (mut m, mut data) = map(64);
        let stored = (0..200)
            .filter(|i| m.insert(&mut data, [*i as f32 + 0.5, 0.5, 0.5], UP))
            .count();
        // The table stops at 7/8 of its 64 slots (fewer if a probe run ran out first).
        assert!((48..=56).contains(&stored), "{stored}");
        assert!(!m.insert(&mut data, [300.5, 0.5, 0.5], UP));
        assert!(!m.insert(&mut data, [f32::NAN, 0.0, 0.0], UP));
        assert!(!m.insert(&mut data, [1e9, 0.0, 0.0], UP));
        assert!(m.nearest(&data, [f32::NAN, 0.0, 0.0], true, 1.0).is_none());
        m.clear(&mut data);
        assert_eq!(m.voxels(), 0);
        assert!(m.insert(&mut data, [0.5, 0.5, 0.5], UP));
    }
}
