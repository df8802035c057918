//! Geometric refinement (DESIGN.md, "The frame path": the optional refinement stage): a fixed
//! number of Gauss–Newton iterations of point-to-plane registration between scan k−1 and
//! scan k on the full-resolution points, started from the network's pose (or an IMU rotation
//! prior), and the integrity figures behind the health word.
//!
//! Why: the projection throws resolution away (at 1,200 m a plane cell is metres wide), while
//! the scans themselves resolve centimetres. The network gives what geometry lacks (a pose
//! from no guess, over large motion and self-similar terrain); the refinement gives the last
//! centimetres.
//!
//! * Association is projective ([`grid`]): both sensors' scans are organized by the sensor
//!   model, so a point's match is searched in its cell of the older scan and the eight
//!   neighbours. No kd-tree, no allocation, no data-dependent loop length.
//! * Normals come from grid neighbours; weights are Huber's ([`gauss_newton`]).
//! * The iteration count and the subsampling stride are fixed at init: the cost per frame is
//!   bounded and nearly constant.
//! * Storage is the caller's (two grids: the older scan's, the target, and the newer's, then
//!   the local map's voxels where [`BackEnd`] uses it): [`RefineConfig::storage_len`] floats.
//! * Each step may be restricted to the directions the matches constrain
//!   ([`RefineConfig::remap_eigenvalue`], [`gauss_newton::solve_remapped`]): along the others
//!   the seed, the network's pose, stands (the VLP-16 profile; issue #19).
//! * What the newer scan registers against is the older scan, the local map of earlier scans
//!   ([`local_map`], [`scan_to_map`]) or both ([`RefineConfig::back_end`]); every profile
//!   uses the older scan by default, and each user-facing configuration selects the others
//!   (the C configuration's `refine_back_end`, the CLI's and the verification's
//!   `--refine-back-end`, Python's `back_end`). The map's measurements are in
//!   models/train/results/drone-remapping-and-local-map.md.
//!
//! A refinement that cannot be trusted is not applied: the result says why and the network's
//! pose stands ([`Refined::applied`]).

mod chunk_cells;
pub mod deskew;
pub mod gauss_newton;
pub mod grid;
pub mod local_map;
pub mod observability;
mod row_normals;
pub mod scan_to_map;
mod spinning_cell;

use crate::error::Error;
use crate::pose::RelativePose;
use gauss_newton::{
    accumulate, apply, normalized_hessian, self_hessian, solve_remapped, Gates, Transform,
};
use grid::{build, Planes, SensorGrid, CELL_FLOATS};
use local_map::{LocalMap, LocalMapConfig};
use observability::SelfHessian;

/// Whether and how to refine.
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum Refinement {
    /// No refinement: the network's pose is the answer.
    Off,
    /// Projective point-to-plane: `iterations` Gauss–Newton steps over every `stride`-th
    /// cell of the newer scan's grid.
    Projective {
        /// Gauss–Newton iterations (1–16).
        iterations: u8,
        /// Subsampling stride over the grid cells (1–64).
        stride: u16,
    },
}

/// What the newer scan is registered against (issue #19, item 2).
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum BackEnd {
    /// The older scan alone (projective association on the sensor grid).
    FrameToFrame,
    /// The local map alone ([`local_map`], [`scan_to_map`]), seeded by the network's pose.
    LocalMap,
    /// The older scan, then the local map seeded by that result.
    Both,
}

impl BackEnd {
    /// Every back end, in the order of their names.
    pub const ALL: [BackEnd; 3] = [BackEnd::FrameToFrame, BackEnd::LocalMap, BackEnd::Both];

    /// The name the CLI, the verification campaigns and Python use: `pair`, `map`, `both`.
    pub const fn name(self) -> &'static str {
        match self {
            BackEnd::FrameToFrame => "pair",
            BackEnd::LocalMap => "map",
            BackEnd::Both => "both",
        }
    }

    /// The back end of [`BackEnd::name`] `name`.
    pub fn from_name(name: &str) -> Option<BackEnd> {
        BackEnd::ALL.into_iter().find(|b| b.name() == name)
    }

    /// Whether the local map is kept and registered against.
    pub fn uses_map(self) -> bool {
        matches!(self, BackEnd::LocalMap | BackEnd::Both)
    }
}

/// [`BackEnd::from_name`], for command-line parsers.
impl core::str::FromStr for BackEnd {
    type Err = &'static str;

    fn from_str(s: &str) -> Result<BackEnd, Self::Err> {
        BackEnd::from_name(s).ok_or("not a back end: pair, map or both")
    }
}

/// The local map's configuration where a profile sets none: 10 cm voxels, 2¹⁵ slots of 8
/// points (4 MiB), evicted beyond 30 m or after 100 frames unseen, 6 iterations, every
/// cell added.
pub const DEFAULT_LOCAL_MAP: LocalMapConfig = LocalMapConfig {
    voxel_m: 0.1,
    slots: 1 << 15,
    points_per_voxel: 8,
    max_range_m: 30.0,
    max_age_frames: 100,
    iterations: 6,
    insert_stride: 1,
};

/// The most Gauss–Newton iterations a [`Refinement::Projective`] may ask for.
pub const MAX_ITERATIONS: u8 = 16;
/// The largest subsampling stride a [`Refinement::Projective`] may ask for.
pub const MAX_STRIDE: u16 = 64;

/// Iterations that search the 3 × 3 neighbourhood of the projected cell; later ones, seeded
/// within a cell by then, match in the projected cell alone (a ninth of the cost).
pub const SEARCH_ITERATIONS: u8 = 2;

/// The default [`RefineConfig::min_inlier_fraction`].
pub const MIN_INLIER_FRACTION: f32 = 0.3;
/// The default [`RefineConfig::min_eigenvalue`]: a flat plane gives 0 and smooth, self-similar
/// motion a value near it, real terrain well above; the limit sits between the two (the
/// measurements behind it are in models/MODEL_CARD.md).
pub const DEGENERACY_LIMIT: f32 = 5e-6;

/// The refinement's configuration, fixed at init.
#[derive(Copy, Clone, Debug, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct RefineConfig {
    /// Off or projective.
    pub mode: Refinement,
    /// The sensor's grid.
    pub sensor: SensorGrid,
    /// A match farther than this many cell footprints is none.
    pub max_distance: f32,
    /// Huber's k, in cell footprints.
    pub huber: f32,
    /// Below this fraction of the sampled points matched, the refinement is not applied.
    pub min_inlier_fraction: f32,
    /// Below this smallest normalized Hessian eigenvalue the geometry is degenerate (flat or
    /// self-similar terrain) and the refinement is not applied.
    pub min_eigenvalue: f32,
    /// Deskew each newer scan before its grid is built ([`deskew`]), with the network's pose
    /// of the pair as the constant velocity over the sweep. Spinning grids only.
    pub deskew: bool,
    /// Each Gauss–Newton step keeps only the directions whose normalized eigenvalue is at
    /// least this ([`gauss_newton::solve_remapped`]); along the others the seed stands.
    /// 0: the full step.
    pub remap_eigenvalue: f32,
    /// The older scan, the local map or both ([`BackEnd`]).
    pub back_end: BackEnd,
    /// The local map (read when [`BackEnd::uses_map`]).
    pub map: LocalMapConfig,
}

impl RefineConfig {
    /// Refinement off, on `sensor`'s grid.
    pub fn off(sensor: SensorGrid) -> RefineConfig {
        RefineConfig {
            mode: Refinement::Off,
            sensor,
            max_distance: 3.0,
            huber: 0.1,
            min_inlier_fraction: MIN_INLIER_FRACTION,
            min_eigenvalue: DEGENERACY_LIMIT,
            deskew: false,
            remap_eigenvalue: 0.0,
            back_end: BackEnd::FrameToFrame,
            map: DEFAULT_LOCAL_MAP,
        }
    }

    /// Projective refinement on `sensor`'s grid.
    pub fn projective(sensor: SensorGrid, iterations: u8, stride: u16) -> RefineConfig {
        RefineConfig {
            mode: Refinement::Projective { iterations, stride },
            ..Self::off(sensor)
        }
    }

    /// Floats of storage: two grids of `CELL_FLOATS` per cell, then the local map's
    /// ([`LocalMapConfig::storage_len`]) when it is used (0 when off).
    pub fn storage_len(&self) -> usize {
        match self.mode {
            Refinement::Off => 0,
            Refinement::Projective { .. } => self.grids_len() + self.map_len(),
        }
    }

    fn grids_len(&self) -> usize {
        2 * self.sensor.cells() * CELL_FLOATS
    }

    fn map_len(&self) -> usize {
        if self.back_end.uses_map() {
            self.map.storage_len()
        } else {
            0
        }
    }

    /// Checks the ranges.
    pub fn validate(&self) -> Result<(), Error> {
        match self.mode {
            Refinement::Off => Ok(()),
            Refinement::Projective { iterations, stride } => {
                let ok = (1..=MAX_ITERATIONS).contains(&iterations)
                    && (1..=MAX_STRIDE).contains(&stride)
                    && self.sensor.is_valid()
                    && self.max_distance.is_finite()
                    && self.max_distance > 0.0
                    && self.huber.is_finite()
                    && self.huber > 0.0
                    && (0.0..=1.0).contains(&self.min_inlier_fraction)
                    && (0.0..=1.0).contains(&self.min_eigenvalue)
                    && (!self.deskew || self.sensor.wraps())
                    && (0.0..=1.0).contains(&self.remap_eigenvalue)
                    && (!self.back_end.uses_map() || self.map.is_valid());
                if ok {
                    Ok(())
                } else {
                    Err(Error::InvalidConfig)
                }
            }
        }
    }
}

/// Why a refinement was not applied.
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum Fallback {
    /// No older scan to register against (a reset frame) or refinement off.
    NoTarget,
    /// No valid point in the newer scan's grid (all invalid, or none on the grid).
    NoPoints,
    /// Too few points matched ([`RefineConfig::min_inlier_fraction`]): little overlap, or a
    /// bad seed.
    FewInliers,
    /// The normal equations were singular or gave non-finite values.
    Singular,
    /// Degenerate geometry ([`RefineConfig::min_eigenvalue`]), judged before the inliers:
    /// a flat or self-similar scene gives no trustworthy match whatever the seed.
    Degenerate,
}

/// One refinement's result and integrity figures.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct Refined {
    /// The refined relative pose (eq. 1), or the seed when not applied.
    pub relative: RelativePose,
    /// `None` when applied; else why not.
    pub fallback: Option<Fallback>,
    /// Root of the Huber-weighted mean squared point-to-plane residual of the last
    /// iteration, metres.
    pub residual_m: f32,
    /// Matched over sampled valid points, last iteration.
    pub inlier_fraction: f32,
    /// The smallest eigenvalue of the normalized 6 × 6 Gauss–Newton Hessian at alignment,
    /// from the newer scan's own points and normals ([`gauss_newton::self_hessian`], then
    /// [`gauss_newton::normalized_hessian`], [`SelfHessian::min_eigenvalue`]).
    pub min_eigenvalue: f32,
    /// That normalized Hessian, decomposed (model frame; `None` where there was none), for
    /// the per-axis figures of [`observability::observability`].
    pub self_hessian: Option<SelfHessian>,
}

impl Refined {
    /// Whether the refined pose was applied.
    pub fn applied(&self) -> bool {
        self.fallback.is_none()
    }
}

/// The refiner: the two grids, the local map and the configuration.
pub struct Refiner<B> {
    cfg: RefineConfig,
    storage: B,
    /// Which half holds the older (target) scan; the other is the newer scan's.
    target_half: usize,
    has_target: bool,
    /// The local map's state (its voxels are in `storage`, after the grids).
    map: LocalMap,
}

impl<B: AsRef<[f32]> + AsMut<[f32]>> Refiner<B> {
    /// A refiner over `storage` (at least [`RefineConfig::storage_len`] floats). The map's
    /// part of it is cleared here.
    pub fn new(cfg: RefineConfig, storage: B) -> Result<Self, Error> {
        cfg.validate()?;
        if storage.as_ref().len() < cfg.storage_len() {
            return Err(Error::BufferSize);
        }
        let mut r = Refiner {
            cfg,
            storage,
            target_half: 0,
            has_target: false,
            map: LocalMap::new(cfg.map),
        };
        r.clear_map();
        Ok(r)
    }

    /// The configuration.
    pub fn config(&self) -> &RefineConfig {
        &self.cfg
    }

    /// Whether refinement is on.
    pub fn enabled(&self) -> bool {
        self.cfg.mode != Refinement::Off
    }

    /// The local map's state (empty unless [`BackEnd::uses_map`]).
    pub fn local_map(&self) -> &LocalMap {
        &self.map
    }

    /// Forgets the older scan and empties the local map (one pass over its storage).
    pub fn reset(&mut self) {
        self.has_target = false;
        self.clear_map();
    }

    fn uses_map(&self) -> bool {
        self.enabled() && self.cfg.back_end.uses_map()
    }

    fn clear_map(&mut self) {
        if !self.uses_map() {
            return;
        }
        let (g, m) = (self.cfg.grids_len(), self.cfg.map_len());
        let data = self.storage.as_mut().get_mut(g..g + m).unwrap_or(&mut []);
        self.map.clear(data);
    }

    fn half(&self, h: usize) -> Planes<'_> {
        let cells = self.cfg.sensor.cells();
        let n = cells * CELL_FLOATS;
        Planes::new(
            self.storage.as_ref().get(h * n..(h + 1) * n).unwrap_or(&[]),
            cells,
        )
    }

    fn map_data(&self) -> &[f32] {
        let (g, m) = (self.cfg.grids_len(), self.cfg.map_len());
        self.storage.as_ref().get(g..g + m).unwrap_or(&[])
    }

    /// Builds the newer scan's grid from `points` (sensor frame) into the spare half; the
    /// target is untouched until [`Refiner::commit`]. Returns the cells filled.
    pub fn prepare(&mut self, points: &[[f32; 3]]) -> usize {
        self.prepare_deskewed(points, None)
    }

    /// [`Refiner::prepare`], each point first brought from its firing instant to the stamp
    /// by `sweep` ([`deskew`]; `None`: as given).
    pub fn prepare_deskewed(
        &mut self,
        points: &[[f32; 3]],
        sweep: Option<&deskew::SweepMotion>,
    ) -> usize {
        if !self.enabled() {
            return 0;
        }
        let n = self.cfg.sensor.cells() * CELL_FLOATS;
        let spare = 1 - self.target_half;
        let sensor = self.cfg.sensor;
        match self.storage.as_mut().get_mut(spare * n..(spare + 1) * n) {
            Some(grid) => build(&sensor, points, grid, sweep),
            None => 0,
        }
    }

    /// [`Refiner::prepare`] from a scan already organized on this refiner's grid by
    /// [`grid::build`] (the `rse` modality's images are made from one, issue #21): copied
    /// into the spare half instead of built a second time. The caller ensures that it was
    /// built on this refiner's sensor grid from the same points, with no deskew. Returns
    /// whether it was taken (not when the refinement is off or the length differs).
    pub fn prepare_organized(&mut self, organized: &[f32]) -> bool {
        if !self.enabled() {
            return false;
        }
        let n = self.cfg.sensor.cells() * CELL_FLOATS;
        let spare = 1 - self.target_half;
        match self.storage.as_mut().get_mut(spare * n..(spare + 1) * n) {
            Some(grid) if grid.len() == organized.len() => {
                grid.copy_from_slice(organized);
                true
            }
            _ => false,
        }
    }

    /// Makes the prepared grid the target of the next frame. With the local map, the
    /// prepared scan starts the map anew (its pose relative to the map's scans unknown);
    /// [`Refiner::commit_with`] adds it at its estimated pose instead.
    pub fn commit(&mut self) {
        if self.enabled() {
            self.target_half = 1 - self.target_half;
            self.has_target = true;
            if self.uses_map() {
                self.clear_map();
                self.add_target_to_map(&(
                    nalgebra::Matrix3::identity(),
                    nalgebra::Vector3::zeros(),
                ));
            }
        }
    }

    /// [`Refiner::commit`] of a scan whose final relative pose (eq. 1, k−1 → k, the frame
    /// of the grid) is `relative`: with the local map, the scan is added to it at the
    /// previous scan's pose in M composed with `relative`⁻¹, then the map is evicted.
    pub fn commit_with(&mut self, relative: &RelativePose) {
        if !self.uses_map() || !self.map.has_scan() {
            self.commit();
            return;
        }
        self.target_half = 1 - self.target_half;
        self.has_target = true;
        let pose = scan_to_map::compose(self.map.pose(), &inverse_of(relative));
        // Re-orthonormalized, so that f32 round-off does not build up along the sequence.
        let r = crate::so3::nearest_rotation(&pose.0).map_or(pose.0, |r| *r.matrix());
        self.add_target_to_map(&(r, pose.1));
    }

    fn add_target_to_map(&mut self, pose: &Transform) {
        let cells = self.cfg.sensor.cells();
        let n = cells * CELL_FLOATS;
        let (g, m) = (self.cfg.grids_len(), self.cfg.map_len());
        let storage = self.storage.as_mut();
        let (grids, rest) = storage.split_at_mut(g.min(storage.len()));
        let grid = Planes::new(
            grids
                .get(self.target_half * n..(self.target_half + 1) * n)
                .unwrap_or(&[]),
            cells,
        );
        let data = rest.get_mut(..m).unwrap_or(&mut []);
        self.map.add_scan(data, &grid, cells, pose);
    }

    /// Registers the prepared (newer, k) scan, started from `seed` (eq. 1: k−1 → k), as the
    /// configuration's [`BackEnd`] says: against the target (older, k−1) grid, the local
    /// map, or the target then the map (seeded by the pair's result where it was applied).
    /// Not applied (the seed returned) when a [`Fallback`] applies; with both, the map's
    /// result where it was applied, else the pair's.
    pub fn refine(&self, seed: &RelativePose) -> Refined {
        match self.cfg.back_end {
            BackEnd::FrameToFrame => self.refine_pair(seed),
            BackEnd::LocalMap => self.refine_map(seed),
            BackEnd::Both => {
                let pair = self.refine_pair(seed);
                let seed = if pair.applied() { pair.relative } else { *seed };
                let map = self.refine_map(&seed);
                if map.applied() || !pair.applied() {
                    map
                } else {
                    pair
                }
            }
        }
    }

    /// The registration against the older scan.
    fn refine_pair(&self, seed: &RelativePose) -> Refined {
        let Refinement::Projective { iterations, stride } = self.cfg.mode else {
            return not_applied(seed, Fallback::NoTarget, 0.0, 0.0, 0.0, None);
        };
        if !self.has_target {
            return not_applied(seed, Fallback::NoTarget, 0.0, 0.0, 0.0, None);
        }
        let (target, source) = (self.half(self.target_half), self.half(1 - self.target_half));
        let gates = self.gates();
        // A = seed⁻¹: frame k → frame k−1.
        let mut a = inverse_of(seed);
        let mut last = None;
        let mut solved = true;
        for it in 0..iterations {
            let search = it < SEARCH_ITERATIONS;
            let n = accumulate(
                &self.cfg.sensor,
                &source,
                &target,
                &a,
                usize::from(stride),
                &gates,
                search,
            );
            let step = solve_remapped(&n, self.cfg.remap_eigenvalue);
            last = Some(n);
            match step {
                Some(d) => a = apply(&a, &d),
                None => {
                    solved = false;
                    break;
                }
            }
        }
        let Some(n) = last else {
            return not_applied(seed, Fallback::NoTarget, 0.0, 0.0, 0.0, None);
        };
        // Degeneracy is a property of the terrain, not of the seed: judged on the newer
        // scan's own Hessian (what the registration has once aligned).
        let own = self_hessian(&self.cfg.sensor, &source, usize::from(stride));
        let self_hessian = normalized_hessian(&own).map(|h| {
            let mean_range_m = (own.range_sum / f64::from(own.matched)) as f32;
            SelfHessian::new(h, own.matched, mean_range_m)
        });
        self.judged(seed, &n, solved, &a, self_hessian)
    }

    /// The registration against the local map: the seed composed onto the previous scan's
    /// pose in M, [`LocalMapConfig::iterations`] Gauss–Newton steps, the result taken back
    /// to the pair (eq. 1). Its Hessian, at the last iteration, is the one the integrity
    /// figures read: what the map constrains.
    fn refine_map(&self, seed: &RelativePose) -> Refined {
        let Refinement::Projective { stride, .. } = self.cfg.mode else {
            return not_applied(seed, Fallback::NoTarget, 0.0, 0.0, 0.0, None);
        };
        if !self.uses_map() || !self.map.has_scan() {
            return not_applied(seed, Fallback::NoTarget, 0.0, 0.0, 0.0, None);
        }
        let source = self.half(1 - self.target_half);
        let data = self.map_data();
        let gates = self.gates();
        let step = self.cfg.sensor.angular_step();
        let previous = *self.map.pose();
        let mut pose = scan_to_map::compose(&previous, &inverse_of(seed));
        let mut last = None;
        let mut solved = true;
        for it in 0..self.cfg.map.iterations {
            let n = scan_to_map::accumulate(
                &self.map,
                data,
                &source,
                self.cfg.sensor.cells(),
                &pose,
                usize::from(stride),
                &gates,
                step,
                it < SEARCH_ITERATIONS,
            );
            let d = solve_remapped(&n, self.cfg.remap_eigenvalue);
            last = Some(n);
            match d {
                Some(d) => pose = scan_to_map::apply_about_sensor(&pose, &d),
                None => {
                    solved = false;
                    break;
                }
            }
        }
        let Some(n) = last else {
            return not_applied(seed, Fallback::NoTarget, 0.0, 0.0, 0.0, None);
        };
        let hessian = normalized_hessian(&n).map(|h| {
            let mean_range_m = (n.range_sum / f64::from(n.matched)) as f32;
            SelfHessian::new(h, n.matched, mean_range_m)
        });
        let a = scan_to_map::between(&previous, &pose);
        self.judged(seed, &n, solved, &a, hessian)
    }

    fn gates(&self) -> Gates {
        Gates {
            max_distance: self.cfg.max_distance,
            huber: self.cfg.huber,
        }
    }

    /// The integrity tests of a registration whose last pass is `n` and whose estimate is
    /// `a` (frame k → frame k−1), with the Hessian that judges degeneracy: the refined pose,
    /// or the seed and why not.
    fn judged(
        &self,
        seed: &RelativePose,
        n: &gauss_newton::NormalEquations,
        solved: bool,
        a: &Transform,
        self_hessian: Option<SelfHessian>,
    ) -> Refined {
        let inliers = if n.sources > 0 {
            n.matched as f32 / n.sources as f32
        } else {
            0.0
        };
        let residual = if n.weight > 0.0 {
            libm::sqrt(n.weighted_sq / n.weight) as f32
        } else {
            0.0
        };
        let eig = self_hessian.map_or(0.0, |h| h.min_eigenvalue() as f32);
        let fail = |f| not_applied(seed, f, inliers, eig, residual, self_hessian);
        if n.sources == 0 {
            return fail(Fallback::NoPoints);
        }
        if eig.is_nan() || eig < self.cfg.min_eigenvalue {
            return fail(Fallback::Degenerate);
        }
        if inliers < self.cfg.min_inlier_fraction {
            return fail(Fallback::FewInliers);
        }
        if !solved {
            return fail(Fallback::Singular);
        }
        // Back to eq. 1 (k−1 → k), the rotation re-orthonormalized after the f32 updates.
        let Ok(r) = crate::so3::nearest_rotation(&a.0.transpose()) else {
            return fail(Fallback::Singular);
        };
        let t = -(r * a.1);
        if !(t.iter().all(|v| v.is_finite()) && residual.is_finite()) {
            return fail(Fallback::Singular);
        }
        Refined {
            relative: RelativePose {
                rotation: r,
                translation: t,
            },
            fallback: None,
            residual_m: residual,
            inlier_fraction: inliers,
            min_eigenvalue: eig,
            self_hessian,
        }
    }
}

/// `seed⁻¹` as a [`Transform`]: frame k → frame k−1.
fn inverse_of(seed: &RelativePose) -> Transform {
    let r_t = seed.rotation.matrix().transpose();
    (r_t, -(r_t * seed.translation))
}

/// The seed, unrefined, with the figures of the attempt.
fn not_applied(
    seed: &RelativePose,
    fallback: Fallback,
    inlier_fraction: f32,
    min_eigenvalue: f32,
    residual_m: f32,
    self_hessian: Option<SelfHessian>,
) -> Refined {
    Refined {
        relative: *seed,
        fallback: Some(fallback),
        residual_m,
        inlier_fraction,
        min_eigenvalue,
        self_hessian,
    }
}

#[cfg(feature = "std")]
impl Refiner<std::vec::Vec<f32>> {
    /// A refiner that owns its storage (allocated here, once).
    pub fn with_owned_storage(cfg: RefineConfig) -> Result<Self, Error> {
        cfg.validate()?;
        Refiner::new(cfg, crate::owned::filled(cfg.storage_len(), f32::NAN)?)
    }
}
