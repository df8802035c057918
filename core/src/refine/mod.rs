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
//! * Storage is the caller's (two grids: the older scan's, the target, and the newer's):
//!   [`RefineConfig::storage_len`] floats.
//!
//! A refinement that cannot be trusted is not applied: the result says why and the network's
//! pose stands ([`Refined::applied`]).

pub mod deskew;
pub mod gauss_newton;
pub mod grid;
pub mod observability;

use crate::error::Error;
use crate::pose::RelativePose;
use gauss_newton::{accumulate, apply, normalized_hessian, self_hessian, solve, Gates, Transform};
use grid::{build, Planes, SensorGrid, CELL_FLOATS};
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
        }
    }

    /// Projective refinement on `sensor`'s grid.
    pub fn projective(sensor: SensorGrid, iterations: u8, stride: u16) -> RefineConfig {
        RefineConfig {
            mode: Refinement::Projective { iterations, stride },
            ..Self::off(sensor)
        }
    }

    /// Floats of storage: two grids of `CELL_FLOATS` per cell (0 when off).
    pub fn storage_len(&self) -> usize {
        match self.mode {
            Refinement::Off => 0,
            Refinement::Projective { .. } => 2 * self.sensor.cells() * CELL_FLOATS,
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
                    && (!self.deskew || self.sensor.wraps());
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

/// The refiner: the two grids and the configuration.
pub struct Refiner<B> {
    cfg: RefineConfig,
    storage: B,
    /// Which half holds the older (target) scan; the other is the newer scan's.
    target_half: usize,
    has_target: bool,
}

impl<B: AsRef<[f32]> + AsMut<[f32]>> Refiner<B> {
    /// A refiner over `storage` (at least [`RefineConfig::storage_len`] floats).
    pub fn new(cfg: RefineConfig, storage: B) -> Result<Self, Error> {
        cfg.validate()?;
        if storage.as_ref().len() < cfg.storage_len() {
            return Err(Error::BufferSize);
        }
        Ok(Refiner {
            cfg,
            storage,
            target_half: 0,
            has_target: false,
        })
    }

    /// The configuration.
    pub fn config(&self) -> &RefineConfig {
        &self.cfg
    }

    /// Whether refinement is on.
    pub fn enabled(&self) -> bool {
        self.cfg.mode != Refinement::Off
    }

    /// Forgets the older scan.
    pub fn reset(&mut self) {
        self.has_target = false;
    }

    fn half(&self, h: usize) -> Planes<'_> {
        let cells = self.cfg.sensor.cells();
        let n = cells * CELL_FLOATS;
        Planes::new(
            self.storage.as_ref().get(h * n..(h + 1) * n).unwrap_or(&[]),
            cells,
        )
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

    /// Makes the prepared grid the target of the next frame.
    pub fn commit(&mut self) {
        if self.enabled() {
            self.target_half = 1 - self.target_half;
            self.has_target = true;
        }
    }

    /// Registers the prepared (newer, k) grid against the target (older, k−1), started from
    /// `seed` (eq. 1: k−1 → k). Not applied (the seed returned) when a [`Fallback`] applies.
    pub fn refine(&self, seed: &RelativePose) -> Refined {
        let not_applied =
            |fallback, inlier_fraction, min_eigenvalue, residual_m, self_hessian| Refined {
                relative: *seed,
                fallback: Some(fallback),
                residual_m,
                inlier_fraction,
                min_eigenvalue,
                self_hessian,
            };
        let Refinement::Projective { iterations, stride } = self.cfg.mode else {
            return not_applied(Fallback::NoTarget, 0.0, 0.0, 0.0, None);
        };
        if !self.has_target {
            return not_applied(Fallback::NoTarget, 0.0, 0.0, 0.0, None);
        }
        let (target, source) = (self.half(self.target_half), self.half(1 - self.target_half));
        let gates = Gates {
            max_distance: self.cfg.max_distance,
            huber: self.cfg.huber,
        };
        // A = seed⁻¹: frame k → frame k−1.
        let r_t = seed.rotation.matrix().transpose();
        let mut a: Transform = (r_t, -(r_t * seed.translation));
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
            let step = solve(&n);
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
            return not_applied(Fallback::NoTarget, 0.0, 0.0, 0.0, None);
        };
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
        // Degeneracy is a property of the terrain, not of the seed: judged on the newer
        // scan's own Hessian (what the registration has once aligned).
        let own = self_hessian(&self.cfg.sensor, &source, usize::from(stride));
        let self_hessian = normalized_hessian(&own).map(|h| {
            let mean_range_m = (own.range_sum / f64::from(own.matched)) as f32;
            SelfHessian::new(h, own.matched, mean_range_m)
        });
        let eig = self_hessian.map_or(0.0, |h| h.min_eigenvalue() as f32);
        if n.sources == 0 {
            return not_applied(Fallback::NoPoints, inliers, eig, residual, self_hessian);
        }
        if eig.is_nan() || eig < self.cfg.min_eigenvalue {
            return not_applied(Fallback::Degenerate, inliers, eig, residual, self_hessian);
        }
        if inliers < self.cfg.min_inlier_fraction {
            return not_applied(Fallback::FewInliers, inliers, eig, residual, self_hessian);
        }
        if !solved {
            return not_applied(Fallback::Singular, inliers, eig, residual, self_hessian);
        }
        // Back to eq. 1 (k−1 → k), the rotation re-orthonormalized after the f32 updates.
        let Ok(r) = crate::so3::nearest_rotation(&a.0.transpose()) else {
            return not_applied(Fallback::Singular, inliers, eig, residual, self_hessian);
        };
        let t = -(r * a.1);
        if !(t.iter().all(|v| v.is_finite()) && residual.is_finite()) {
            return not_applied(Fallback::Singular, inliers, eig, residual, self_hessian);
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

#[cfg(feature = "std")]
impl Refiner<std::vec::Vec<f32>> {
    /// A refiner that owns its storage (allocated here, once).
    pub fn with_owned_storage(cfg: RefineConfig) -> Result<Self, Error> {
        cfg.validate()?;
        Refiner::new(cfg, crate::owned::filled(cfg.storage_len(), f32::NAN)?)
    }
}
